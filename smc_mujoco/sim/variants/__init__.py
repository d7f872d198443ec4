"""Plant variants beyond the paper's idealisations, in both engines.

:mod:`~smc_mujoco.sim.variants.variant` describes a variant (motor lag, gear and rotor inertia,
a compliant shaft, a load arm with gravity, encoder and velocity estimate, noise, delay, LuGre
friction, the super-twisting law); :mod:`~smc_mujoco.sim.variants.packing` gives its step and packs it
into the kernels' arrays, :mod:`~smc_mujoco.sim.variants.ode` integrates it with RK4 in a compiled kernel
(plants on one grid as one batch) and :mod:`~smc_mujoco.sim.variants.mujoco` drives the MuJoCo models
``models/servo_*.xml`` with the same equations.
"""
