"""smc-mujoco: invariant sets of sliding-mode control, checked on a MuJoCo servo and an analytic ODE.

Modules follow the paper: :mod:`params` (Table 1, the ±20 % box), :mod:`friction` (Eq. 27),
:mod:`reference` (Eq. 29), :mod:`control` (Eq. 3, 13, 14), :mod:`design` (Eq. 6, 16-20, App. A/B),
:mod:`ode` (the analytic engine), :mod:`scenarios` (Section 7) and :mod:`cli`.
Importing the package does no work.
"""

__version__ = "0.1.0"
