"""The MuJoCo callbacks of the plant variants (``models/servo_*.xml``), installed through the guard.

MuJoCo calls them at each of the four RK4 stages of every step, as the paper engine's:

* ``mjcb_passive`` adds the friction at the load and the constant load torque ``-F - T_L0`` to the
  load's generalized forces (the gravity part of T_L is MuJoCo's own gravity; the shaft is the
  joint's own stiffness and damping);
* ``mjcb_control`` writes the motor command u / N (the continuous law at the stage, or the sampled
  controller's held value) and, where the variant has them, the rates of the states MuJoCo integrates
  as actuator activations: LuGre's bristle deflection z (an ``integrator`` actuator of gain 0 whose
  control is z') and the super-twisting integral w (the same, with control -k2 sgn s).

So MuJoCo's RK4 integrates z and w with the rest of the state, stage by stage. The kernels are the
compiled pieces of :mod:`smc_mujoco.sim.variants.kernels`, the ODE kernel's own. They are Python
callbacks installed with :meth:`~smc_mujoco.sim.mujoco.callbacks.CallbackGuard.install` (the one
place that sets MuJoCo's callbacks); the guard's C-level path serves the paper's kernels only.
"""

from __future__ import annotations

import mujoco
import numpy as np
from numba import njit
from numpy.typing import NDArray

from smc_mujoco.servo.reference import desired
from smc_mujoco.sim.mujoco.callbacks import CallbackGuard
from smc_mujoco.sim.variants import kernels as kn

# layout columns: two-mass (0/1), activation address of z and of w (-1: none), actuator id of z and of w
L_TWO, L_ZADR, L_WADR, L_ZACT, L_WACT = range(5)
N_LAYOUT = 5


@njit(cache=True)
def load_state(qpos, qvel, lay):
    """The load's angle and velocity: joint 0 (rigid), or motor + shaft joints (two-mass)."""
    if lay[L_TWO]:
        return qpos[0] + qpos[1], qvel[0] + qvel[1]
    return qpos[0], qvel[0]


@njit(cache=True)
def measured_state(qpos, qvel, flags, lay):
    """What the controller measures: the motor's joint (collocated) or the load."""
    if flags[kn.F_COLLOC]:
        return qpos[0], qvel[0]
    return load_state(qpos, qvel, lay)


@njit(cache=True)
def _passive(qpos, qvel, act, qfrc, p, flags, lay, scratch):
    x, v = load_state(qpos, qvel, lay)
    z = zdot = 0.0
    if flags[kn.F_LUGRE]:
        z = act[lay[L_ZADR]]
        zdot = kn.bristle_rate(v, z, p)
    F = kn.friction(v, z, zdot, p, flags[kn.F_LUGRE])
    qfrc[0] += -F - p[kn.P_TL]
    if lay[L_TWO]:
        qfrc[1] += -F - p[kn.P_TL]  # the load turns with both joints
    scratch[1] = F


@njit(cache=True)
def _control(t, qpos, qvel, act, ctrl, p, flags, lay, hold_u, scratch, ref, scale):  # noqa: PLR0913 - numba kernel of a MuJoCo callback: flat arrays are its calling convention
    law = flags[kn.F_LAW]
    if flags[kn.F_SAMPLED]:
        u = hold_u[0]
    else:
        xd, vd = desired(t, ref, scale)
        xc, vc = measured_state(qpos, qvel, flags, lay)
        s = (vc - vd) + p[kn.P_LAM] * (xc - xd)
        w = act[lay[L_WADR]] if law == kn.STW else 0.0
        u = kn.law_u(s, w, p, law)
        if law == kn.STW:
            ctrl[lay[L_WACT]] = -p[kn.P_K2] * np.sign(s)
    ctrl[0] = u / p[kn.P_N]
    if flags[kn.F_LUGRE]:
        x, v = load_state(qpos, qvel, lay)
        ctrl[lay[L_ZACT]] = kn.bristle_rate(v, act[lay[L_ZADR]], p)
    scratch[0] = u


def install(
    guard: CallbackGuard,
    model: mujoco.MjModel,
    data: mujoco.MjData,
    *,
    p: NDArray[np.float64],
    flags: NDArray[np.int64],
    lay: NDArray[np.int64],
    ref: NDArray[np.float64] | None = None,
    scale: float = 0.0,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Install the variant's callbacks for ``model`` / ``data`` through ``guard``.

    Args:
        guard: an entered guard.
        model: the variant model (the motor is actuator 0).
        data: its data.
        p: (N_PARAMS,) parameters (:func:`smc_mujoco.sim.variants.packing.pack`).
        flags: (N_FLAGS,) switches.
        lay: (:data:`N_LAYOUT`,) the model's layout.
        ref: (M, 2) the reference's (x_d, v_d) on the half-step grid, or None / (0, 2) for Eq. 29.
        scale: 2 / h, the row of ``ref`` per second.

    Returns:
        ``(hold_u, scratch)``: (1,) the sampled controller's held demand (the step loop writes it),
        and (2,) the demand u and the friction F of the latest callbacks (the step loop reads them).
    """
    hold_u = np.zeros(1)
    scratch = np.zeros(2)
    qpos, qvel, act, ctrl, qfrc = data.qpos, data.qvel, data.act, data.ctrl, data.qfrc_passive
    if act.shape[0] == 0:
        act = np.zeros(1)  # no activation: the kernels never read it
    _passive(qpos, qvel, act, qfrc.copy(), p, flags, lay, scratch)  # compile before the clock starts
    ref = np.zeros((0, 2)) if ref is None else ref
    _control(0.0, qpos, qvel, act, ctrl.copy(), p, flags, lay, hold_u, scratch, ref, scale)

    def passive(m: mujoco.MjModel, d: mujoco.MjData) -> None:
        _passive(qpos, qvel, act, qfrc, p, flags, lay, scratch)

    def control(m: mujoco.MjModel, d: mujoco.MjData) -> None:
        _control(d.time, qpos, qvel, act, ctrl, p, flags, lay, hold_u, scratch, ref, scale)

    guard.install(model, passive=passive, control=control)
    return hold_u, scratch


__all__ = ["N_LAYOUT", "install", "load_state", "measured_state"]
