"""The MuJoCo callbacks of the bench (:mod:`smc_mujoco.sim.bench.mujoco`), installed through the guard.

MuJoCo calls them at each of the four RK4 stages of every step, as the servo engine's:

* ``mjcb_passive`` adds the friction ``-F`` to the hinge's generalized force (gravity, the pendulum's
  inertia and the armature are MuJoCo's own);
* ``mjcb_control`` writes the drive's torque to the motor (gear 1) and, for LuGre, the bristle rate z'
  to the ``integrator`` actuator of gain 0 whose activation is z, so that MuJoCo's RK4 integrates z with
  the rest of the state.

A model may hold several pendulums (plant i is joint i and motor i), each replaying its own log: the
callbacks loop over them. Each reads its replay's input table on the half-step grid: the stage at time t
is row ``round(2 t / h)``, the row the ODE kernel reads at that stage. The kernels are
:mod:`smc_mujoco.sim.bench.kernels`' own (the drive, gravity and friction laws of the ODE twin); they run
as Python callbacks installed with :meth:`~smc_mujoco.sim.mujoco.callbacks.CallbackGuard.install`.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from numba import njit
from numpy.typing import NDArray

from smc_mujoco.sim.bench import kernels as kn
from smc_mujoco.sim.mujoco.callbacks import CallbackGuard


@njit(cache=True)
def _forces(t, qpos, qvel, act, tabs, scale, kps, P, model, drive, zadr, scratch):  # noqa: PLR0913 - numba kernel of a MuJoCo callback: flat arrays are its calling convention
    """The drive's torque, the friction and z' of every plant at this stage into ``scratch`` (N, 3)."""
    j = min(max(int(t * scale + 0.5), 0), tabs.shape[1] - 1)
    for i in range(qpos.shape[0]):
        row = tabs[i, j]
        q, v = qpos[i], qvel[i]
        z = act[zadr[i]] if zadr[i] >= 0 else 0.0
        tau_m = kn.drive_torque(q, v, row[kn.GOAL], row[kn.ENABLE], row[kn.VIN], kps[i], P[i], drive)
        F, zdot = kn.friction_torque(v, z, tau_m, kn.gravity_torque(q, P[i]), P[i], model)
        scratch[i, 0], scratch[i, 1], scratch[i, 2] = tau_m, F, zdot


@njit(cache=True)
def _passive(t, qpos, qvel, act, qfrc, tabs, scale, kps, P, model, drive, zadr, scratch):  # noqa: PLR0913 - numba kernel of a MuJoCo callback: flat arrays are its calling convention
    _forces(t, qpos, qvel, act, tabs, scale, kps, P, model, drive, zadr, scratch)
    for i in range(qpos.shape[0]):
        qfrc[i] += -scratch[i, 1]


@njit(cache=True)
def _control(t, qpos, qvel, act, ctrl, tabs, scale, kps, P, model, drive, zadr, zact, scratch):  # noqa: PLR0913 - numba kernel of a MuJoCo callback: flat arrays are its calling convention
    _forces(t, qpos, qvel, act, tabs, scale, kps, P, model, drive, zadr, scratch)
    for i in range(qpos.shape[0]):
        ctrl[i] = scratch[i, 0]
        if zact[i] >= 0:
            ctrl[zact[i]] = scratch[i, 2]


@dataclass(frozen=True)
class BenchArrays:
    """The bench kernels' inputs for one model of N pendulums.

    Attributes:
        tabs: (N, 2 n_steps + 1, 3) each replay's inputs on the half-step grid.
        h: the step, s.
        kps: (N,) the firmware gains.
        P: (N, N_PARAMS) the parameter rows.
        model_id, drive_id: the kernels' ids of the friction model and the drive.
        bristles: (N,) the actuator whose activation is plant i's LuGre z, or -1.
    """

    tabs: NDArray[np.float64]
    h: float
    kps: NDArray[np.float64]
    P: NDArray[np.float64]
    model_id: int
    drive_id: int
    bristles: NDArray[np.int64]


def install(
    guard: CallbackGuard, model: mujoco.MjModel, data: mujoco.MjData, arrays: BenchArrays
) -> NDArray[np.float64]:
    """Install the bench's callbacks for ``model`` / ``data`` (N pendulums: plant i is joint i, motor i).

    Args:
        guard: an entered guard.
        model: the bench model.
        data: its data.
        arrays: the replays' input tables, step, gains, parameter rows, kernel ids and bristle actuators.

    Returns:
        (N, 3) the drive's torque, the friction and z' of each plant at the latest callback (the step loop
        reads them).
    """
    tabs, h, kps, P, model_id, drive_id, bristles = (arrays.tabs, arrays.h, arrays.kps, arrays.P, arrays.model_id,
                                                     arrays.drive_id, arrays.bristles)  # fmt: skip
    n = tabs.shape[0]
    scratch = np.zeros((n, 3))
    scale = 2.0 / h
    zadr = np.array([int(model.actuator_actadr[b]) if b >= 0 else -1 for b in bristles], dtype=np.int64)
    zact = np.ascontiguousarray(bristles, dtype=np.int64)
    qpos, qvel, ctrl, qfrc = data.qpos, data.qvel, data.ctrl, data.qfrc_passive
    act = data.act if data.act.shape[0] else np.zeros(1)
    # compiled (or loaded from the cache) before the clock starts
    _passive(0.0, qpos, qvel, act, qfrc.copy(), tabs, scale, kps, P, model_id, drive_id, zadr, scratch)
    _control(0.0, qpos, qvel, act, ctrl.copy(), tabs, scale, kps, P, model_id, drive_id, zadr, zact, scratch)

    def passive(m: mujoco.MjModel, d: mujoco.MjData) -> None:
        _passive(d.time, qpos, qvel, act, qfrc, tabs, scale, kps, P, model_id, drive_id, zadr, scratch)

    def control(m: mujoco.MjModel, d: mujoco.MjData) -> None:
        _control(d.time, qpos, qvel, act, ctrl, tabs, scale, kps, P, model_id, drive_id, zadr, zact, scratch)

    guard.install(model, passive=passive, control=control)
    return scratch


__all__ = ["BenchArrays", "install"]
