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
compiled pieces of :mod:`smc_mujoco.sim.variants.kernels`, the ODE kernel's own. The guard (the one
place that sets MuJoCo's callbacks and handles cfunc pointers) installs them as numba cfuncs that MuJoCo
calls directly, or as Python callbacks calling the same kernels on the same arrays (the same bits; a
Python frame per call): :meth:`~smc_mujoco.sim.mujoco.callbacks.CallbackGuard.install_variant_kernels`.
"""

from __future__ import annotations

import mujoco
import numpy as np
from numba import njit
from numpy.typing import NDArray

from smc_mujoco.servo.reference import desired
from smc_mujoco.sim.mujoco.callbacks import CallbackGuard, VariantArrays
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


@njit(cache=True)
def _passive_checked(qpos, qvel, act, qfrc, p, flags, lay, scratch):
    """:func:`_passive` for the cfuncs, which cannot pass an exception on: 0, or 1 where it raised."""
    try:
        _passive(qpos, qvel, act, qfrc, p, flags, lay, scratch)
    except Exception:  # noqa: BLE001 - the guard raises it after the step
        return 1
    return 0


@njit(cache=True)
def _control_checked(t, qpos, qvel, act, ctrl, p, flags, lay, hold_u, scratch, ref, scale):  # noqa: PLR0913 - numba kernel of a MuJoCo callback: flat arrays are its calling convention
    """:func:`_control` for the cfuncs: 0, or 1 where it raised."""
    try:
        _control(t, qpos, qvel, act, ctrl, p, flags, lay, hold_u, scratch, ref, scale)
    except Exception:  # noqa: BLE001 - the guard raises it after the step
        return 1
    return 0


def install(
    guard: CallbackGuard,
    model: mujoco.MjModel,
    data: mujoco.MjData,
    *,
    p: NDArray[np.float64],
    flags: NDArray[np.int64],
    lay: NDArray[np.int64],
    ref: NDArray[np.float64] | None = None,
    callbacks: str = "auto",
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Install the variant's callbacks for ``model`` / ``data`` through ``guard``.

    Args:
        guard: an entered guard.
        model: the variant model (the motor is actuator 0; its timestep h is the reference table's).
        data: its data.
        p: (N_PARAMS,) parameters (:func:`smc_mujoco.sim.variants.packing.pack`).
        flags: (N_FLAGS,) switches.
        lay: (:data:`N_LAYOUT`,) the model's layout.
        ref: (M, 2) the reference's (x_d, v_d) on the half-step grid t = j h / 2, or None / (0, 2) for Eq. 29.
        callbacks: ``"auto"`` (the C-level callbacks where MuJoCo's callbacks were unset when the guard was
            entered, else the Python ones), ``"python"`` or ``"native"``: the same kernels, the same bits
            (:meth:`~smc_mujoco.sim.mujoco.callbacks.CallbackGuard.install_variant_kernels`).

    Returns:
        ``(hold_u, scratch)``: (1,) the sampled controller's held demand (the step loop writes it),
        and (2,) the demand u and the friction F of the latest callbacks (the step loop reads them).

    Raises:
        UsageError: ``callbacks="native"`` while MuJoCo's callbacks are set in this process.
    """
    hold_u = np.zeros(1)
    scratch = np.zeros(2)
    act = data.act if data.act.shape[0] else np.zeros(1)  # no activation: the kernels never read it
    ref = np.zeros((0, 2)) if ref is None else np.ascontiguousarray(ref, dtype=np.float64)
    scale = 2.0 / model.opt.timestep
    qpos, qvel = data.qpos, data.qvel
    _passive(qpos, qvel, act, data.qfrc_passive.copy(), p, flags, lay, scratch)  # compile before the clock starts
    _control(0.0, qpos, qvel, act, data.ctrl.copy(), p, flags, lay, hold_u, scratch, ref, scale)
    arrays = VariantArrays(passive=_passive, control=_control, passive_checked=_passive_checked,
                           control_checked=_control_checked, act=act, p=p, flags=flags, lay=lay, hold_u=hold_u,
                           scratch=scratch, ref=ref, scale=scale)  # fmt: skip
    guard.install_variant_kernels(model, data, kind=callbacks, arrays=arrays)
    return hold_u, scratch


__all__ = ["N_LAYOUT", "install", "load_state", "measured_state"]
