"""Sliding-mode control laws (Eq. 3, 13, 14) on the switching function s = e2 + lambda e1.

Every law is ``u = -k * phi(gamma * s)`` with a shape ``phi`` that tends to sgn:

========  ==========================================  =====================
law       u                                           paper
========  ==========================================  =====================
sgn       ``-k sgn(s)``                               Eq. 3
atan      ``-(2 k / pi) atan(gamma s)``               Eq. 13-14
sat       ``-k sat(gamma s)`` (boundary layer 1/gamma)  Slotine [9]
tanh      ``-k tanh(gamma s)``
========  ==========================================  =====================

An optional actuator limit clips u to ``[-u_max, u_max]`` (``u_max = inf``: no limit).
One compiled implementation serves both engines; atan and tanh are :mod:`smc_mujoco.servo.elementary`'s
(vectorisable, within 2 ulp), so a batch of plants compiles to SIMD arithmetic.

A sampled controller (period Ts, zero-order hold) evaluates its law once per period. ``explicit``
(the default) takes ``u_k = law(s_k)``. ``implicit`` (Acary and Brogliato, Systems & Control
Letters 59, 2010: backward Euler of the set-valued sgn) solves the discrete closed loop of the
nominal plant (inertia J_n, friction and load left out) for the torque: with the predicted switching
value ``s~ = s_k + Ts lambda e2_k``,

* sgn: ``u_k = -clip(J_n s~ / Ts, -k, k)``, the projection onto [-k, k] of the torque that brings the
  predicted s to 0 in one period (far from s = 0 it is ``-k sgn(s~)``);
* sat: ``u_k = -k sat(gamma s~ / (1 + Ts k gamma / J_n))``, the solution of
  ``s_{k+1} = s~ - (Ts / J_n) k sat(gamma s_{k+1})`` for ``sat(gamma s_{k+1})``;

then the actuator limit clips it as for every law (:func:`implicit_control`). Both satisfy
``|u_k| <= k`` and are monotone non-increasing in s~.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from smc_mujoco.servo.elementary import atan_scalar, clip_scalar, elementwise4, sign_scalar, tanh_scalar
from smc_mujoco.servo.names import ATAN, LAWS, SAT, SGN, TANH  # noqa: F401  (the ids the kernels take)

_TWO_OVER_PI = 2.0 / math.pi


@njit(cache=True, inline="always")
def law_torque(s, law, k, gamma, u_max):
    """:func:`smc_control` of a float ``s``: the form the engines' kernels inline (branch-free arithmetic per law)."""
    if law == SGN:
        u = -k * sign_scalar(s)
    elif law == ATAN:
        u = -(_TWO_OVER_PI * k) * atan_scalar(gamma * s)
    elif law == SAT:
        u = -k * clip_scalar(gamma * s, -1.0, 1.0)
    else:
        u = -k * tanh_scalar(gamma * s)
    return clip_scalar(u, -u_max, u_max)  # u_max = inf: u itself


_law = elementwise4("smc_control", law_torque)


@njit(cache=True)
def smc_control(s, law, k, gamma, u_max):
    """Control torque of the sliding-mode law ``law`` at switching value ``s``.

    Args:
        s: switching function, rad/s (scalar or array).
        law: one of SGN, ATAN, SAT, TANH (an int, not an array).
        k: gain, N m (> 0).
        gamma: slope of the smooth laws, s/rad (ignored by sgn).
        u_max: actuator limit, N m (``inf`` for none).

    Returns:
        u, N m, shaped like ``s`` (elementwise :func:`law_torque`).
    """
    return _law(s, law, k, gamma, u_max)


@njit(cache=True)
def implicit_control(s, e2, law, k, gamma, lam, Ts, J_n, u_max):
    """Torque of the implicit (backward-Euler) discretisation of the sgn or sat law at one sample.

    Args:
        s: switching value at the sample, s_k = e2_k + lambda e1_k, rad/s (scalar).
        e2: velocity error at the sample, rad/s (scalar).
        law: SGN or SAT (another id is taken as SAT; callers check, see :data:`smc_mujoco.servo.names.IMPLICIT_LAWS`).
        k: gain, N m (> 0).
        gamma: slope of sat, s/rad (ignored by sgn).
        lam: slope lambda of s, 1/s.
        Ts: controller period, s (> 0).
        J_n: the design's nominal inertia, kg m^2 (> 0).
        u_max: actuator limit, N m (``inf`` for none).

    Returns:
        u_k, N m: ``-clip(J_n s~ / Ts, -k, k)`` (sgn) or ``-k sat(gamma s~ / (1 + Ts k gamma / J_n))`` (sat)
        with ``s~ = s + Ts lambda e2``, then clipped to ``[-u_max, u_max]``.
    """
    st = s + Ts * lam * e2  # the predicted s of the next sample without control
    if law == SGN:
        u = -min(max(J_n * st / Ts, -k), k)
    else:
        u = -k * min(max(gamma * st / (1.0 + Ts * k * gamma / J_n), -1.0), 1.0)
    if u_max < np.inf:
        u = min(max(u, -u_max), u_max)
    return u


@njit(cache=True)
def sampled_control(s, e2, law, k, gamma, lam, u_max, Ts_implicit, J_n):
    """The control a sampled controller computes at a sample: explicit or implicit.

    Args:
        s: switching value at the sample, rad/s (scalar).
        e2: velocity error at the sample, rad/s (scalar).
        law: the law id.
        k: gain, N m.
        gamma: slope of the smooth laws, s/rad.
        lam: slope lambda of s, 1/s.
        u_max: actuator limit, N m.
        Ts_implicit: the period of an implicit controller, s; 0: explicit (``smc_control(s)``).
        J_n: the design's nominal inertia, kg m^2 (read by the implicit law only).

    Returns:
        u_k, N m.
    """
    if Ts_implicit > 0.0:
        return implicit_control(s, e2, law, k, gamma, lam, Ts_implicit, J_n, u_max)
    return smc_control(s, law, k, gamma, u_max)


def loop_gain(law: int, k: float, gamma: float, J: float) -> float:
    """Largest slope of ``s' = -(1/J) u(s)`` near s = 0, 1/s: the stiff mode RK4 must resolve.

    ``2 k gamma / (pi J)`` for atan, ``k gamma / J`` for sat and tanh; ``inf`` for sgn
    (a discontinuous law has no such bound, see :mod:`smc_mujoco.sim.ode`).
    """
    if law == SGN:
        return math.inf
    if law == ATAN:
        return 2.0 * k * gamma / (math.pi * J)
    return k * gamma / J
