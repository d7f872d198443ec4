"""A measured servo bench in both engines: a pendulum on the servo's shaft, driven by its firmware loop.

:mod:`~smc_mujoco.sim.bench.spec` reads the ``[bench]`` table of an experiment file (the pendulum,
the drive, the identification's settings); :mod:`~smc_mujoco.sim.bench.logs` reads measured logs
(JSON as the XL330 logs, or CSV of t, position, goal position); :mod:`~smc_mujoco.sim.bench.plant`
holds the parameters an identification fits and packs them for the kernels; the compiled equations of
:mod:`~smc_mujoco.sim.bench.kernels` are integrated with RK4 by :mod:`~smc_mujoco.sim.bench.ode` and by
MuJoCo in :mod:`~smc_mujoco.sim.bench.mujoco` (a model generated for the bench, the drive and friction
in the callbacks), so that a replayed log gives the same trajectory in both, to rounding.
"""
