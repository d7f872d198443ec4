"""The MuJoCo engine's callback kernels: numba loops over all plants of a batch model.

MuJoCo calls two process-global callbacks at each of the four RK4 stages of every step:

* ``mjcb_passive`` adds the friction and the load torque to ``qfrc_passive`` (Eq. 27 via
  :func:`smc_mujoco.servo.friction.stribeck`, or its parts, depending on the friction mode):
  :func:`passive_kernel`;
* ``mjcb_control`` writes the sliding-mode torque (:func:`smc_mujoco.servo.control.sampled_control` on
  s = e2 + lambda e1 with the reference of :func:`smc_mujoco.servo.reference.reference`, or a
  reference table of another reference on the RK4 half-step grid) to ``ctrl``: :func:`control_kernel`.

A reference other than Eq. 29 comes as the table the ODE kernel reads, ``(x_d, v_d)`` at
``t = j h / 2``: MuJoCo's RK4 calls the callbacks at ``t = n h + c h`` with ``c`` in (0, 1/2, 1/2, 1),
which is ``j h / 2`` up to rounding, so the row ``j = round(2 t / h)`` is the one the ODE reads at that
stage, and both engines track the same bits of the reference. The same kernels run as Python callbacks
and as C-level ones (:mod:`smc_mujoco.sim.mujoco.cfuncs`); :mod:`smc_mujoco.sim.mujoco.callbacks`
installs them.
"""

from __future__ import annotations

from numba import njit

from smc_mujoco.servo.control import sampled_control
from smc_mujoco.servo.friction import karnopp, stribeck, stribeck_residual
from smc_mujoco.servo.reference import desired

#: Friction mode ids as the kernels take them: Eq. 27 whole, Karnopp, or the Stribeck residual
#: beside MuJoCo's own dry friction (native and native-soft differ only in the model's solver settings).
MODE_CALLBACK, MODE_KARNOPP, MODE_NATIVE = 0, 1, 2
MODE_IDS = {"callback": MODE_CALLBACK, "karnopp": MODE_KARNOPP, "native": MODE_NATIVE, "native-soft": MODE_NATIVE}


@njit(cache=True)
def control_kernel(t, qpos, qvel, ctrl, laws, G, ref, scale):
    """u_i = sampled_control(s_i, e2_i) for every plant at time ``t``; G: (N, 6) [k, gamma, lam, u_max,
    Ts_implicit, J_n] (the law, or its implicit form at a sample of an implicit sampled controller).

    ``ref``: (M, 2) reference table on the half-step grid, or (0, 2) for Eq. 29; ``scale``: 2 / h.
    """
    xd, vd = desired(t, ref, scale)
    for i in range(qpos.shape[0]):
        e2 = qvel[i] - vd
        ctrl[i] = sampled_control(e2 + G[i, 2] * (qpos[i] - xd), e2, laws[i], G[i, 0], G[i, 1], G[i, 2], G[i, 3],
                                  G[i, 4], G[i, 5])  # fmt: skip


@njit(cache=True)
def passive_kernel(mode, hold, t, qpos, qvel, ctrl, qfrc, laws, G, P, band, ref, scale):  # noqa: PLR0913 - numba kernel of the Python and the C-ABI (cfunc) callbacks: flat arrays are their layout
    """Add ``-F - T_L`` to ``qfrc`` for every plant; P: (N, 6) [J, Fs, Fc, vs, sigma, TL].

    F is Eq. 27 (callback), its Stribeck residual (native: frictionloss and damping do the
    rest) or Karnopp's friction, which needs the stage's control: the held one when ``hold``
    (sampled controller between samples), else the law at this stage's state. ``ref``, ``scale``: as
    :func:`control_kernel`.
    """
    xd = vd = 0.0
    if mode == MODE_KARNOPP and not hold:
        xd, vd = desired(t, ref, scale)
    for i in range(qvel.shape[0]):
        v = qvel[i]
        Fs, Fc, vsb, sig, TL = P[i, 1], P[i, 2], P[i, 3], P[i, 4], P[i, 5]
        if mode == MODE_CALLBACK:
            F = stribeck(v, Fs, Fc, vsb, sig)
        elif mode == MODE_NATIVE:
            F = stribeck_residual(v, Fs, Fc, vsb)
        else:
            if hold:
                u = ctrl[i]
            else:
                u = sampled_control((v - vd) + G[i, 2] * (qpos[i] - xd), v - vd, laws[i], G[i, 0], G[i, 1], G[i, 2],
                                    G[i, 3], G[i, 4], G[i, 5])  # fmt: skip
            F = karnopp(v, u - TL, Fs, Fc, vsb, sig, band[i])
        qfrc[i] += -F - TL
