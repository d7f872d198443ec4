"""The names a user chooses from: control laws and friction modes.

Plain data, cheap to import (the command line's help texts read them without loading numba).
"""

from __future__ import annotations

#: Integer ids of the control laws, as the compiled kernels take them (see :mod:`smc_mujoco.servo.control`).
SGN, ATAN, SAT, TANH = 0, 1, 2, 3
LAWS: dict[str, int] = {"sgn": SGN, "atan": ATAN, "sat": SAT, "tanh": TANH}

#: How a sampled controller discretises its law: ``explicit`` evaluates the law at the sample's s;
#: ``implicit`` solves the discrete closed loop for the predicted s (backward Euler, see
#: :func:`smc_mujoco.servo.control.implicit_control`).
DISCRETIZATIONS: tuple[str, ...] = ("explicit", "implicit")
#: The laws with an implicit form.
IMPLICIT_LAWS: tuple[str, ...] = ("sgn", "sat")

#: Friction modes. ``callback``: Eq. 27 exactly, with sgn(0) = 0, so a body at rest feels no
#: friction (the paper's law). ``karnopp``: Eq. 27 outside a velocity band |v| < band; inside
#: it the friction balances the applied torque up to the stiction level Fs (exact stick).
#: ``native`` / ``native-soft``: MuJoCo's own dry friction (frictionloss) plus the Stribeck
#: residual; only the MuJoCo engine offers them.
FRICTION_MODES: tuple[str, ...] = ("callback", "karnopp", "native", "native-soft")
#: How the MuJoCo engine runs its callbacks: ``native`` (compiled C-level cfuncs), ``python`` (Python functions,
#: which hold the GIL), ``auto`` (native where the mode allows it).
CALLBACK_KINDS: tuple[str, ...] = ("auto", "python", "native")
#: The friction modes of the ODE engine (the first two of :data:`FRICTION_MODES`).
ODE_FRICTION_MODES: tuple[str, ...] = FRICTION_MODES[:2]
