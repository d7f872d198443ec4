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
One compiled implementation serves both engines.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from smc_mujoco.servo.names import ATAN, LAWS, SAT, SGN, TANH  # noqa: F401  (the ids the kernels take)

_TWO_OVER_PI = 2.0 / math.pi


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
        u, N m, shaped like ``s``.
    """
    if law == SGN:
        u = -k * np.sign(s)
    elif law == ATAN:
        u = -(_TWO_OVER_PI * k) * np.arctan(gamma * s)
    elif law == SAT:
        u = -k * np.minimum(np.maximum(gamma * s, -1.0), 1.0)
    else:
        u = -k * np.tanh(gamma * s)
    if u_max < np.inf:
        u = np.minimum(np.maximum(u, -u_max), u_max)
    return u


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
