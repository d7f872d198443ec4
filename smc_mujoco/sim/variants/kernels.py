"""The compiled equations of a plant variant, shared by its ODE kernel and its MuJoCo callbacks.

One implementation of each piece (the stage's control, LuGre's bristle rate, the sampled controller
with its sensors) so that the two engines evaluate the same arithmetic. Parameter and flag layouts
are the columns below (:func:`pack` fills them from a scenario and a variant).

State of the ODE kernel (:data:`N_STATE`,): ``[x_m, v_m, x, v, T, z, w]``: motor angle and velocity
(two-mass only), load angle and velocity, motor torque (motor lag only), bristle deflection (LuGre
only), super-twisting integral (continuous super-twisting only).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from smc_mujoco.servo.control import sampled_control, smc_control
from smc_mujoco.servo.friction import lugre as lugre_friction
from smc_mujoco.servo.friction import lugre_rate, stribeck
from smc_mujoco.servo.names import LAWS

#: Law id of the super-twisting algorithm (after the paper's laws' ids).
STW = max(LAWS.values()) + 1

# parameter columns
P_JM, P_JL, P_N, P_TAU, P_K, P_D, P_MGL, P_FS, P_FC, P_VS, P_SIG, P_TL = range(12)
P_S0, P_S1, P_k, P_GAM, P_LAM, P_UMAX, P_K1, P_K2 = range(12, 20)
# the period of an implicit sampled controller (s; 0: explicit) and the design's nominal inertia (kg m^2)
P_TSI, P_JN = 20, 21
N_PARAMS = 22
# flag columns
F_RIGID, F_COLLOC, F_LUGRE, F_LAW, F_LAG, F_SAMPLED = range(6)
N_FLAGS = 6
# sensor columns: quantum (rad, 0: none), velocity mode, filter weight, controller period (s), delay (samples)
S_Q, S_VEL, S_ALPHA, S_TS, S_DELAY = range(5)
N_SENSOR = 5
VEL_EXACT, VEL_DIFF, VEL_FILTER = 0, 1, 2
# state indices
X_M, V_M, X_L, V_L, T_M, Z_B, W_I = range(7)
N_STATE = 7


@njit(cache=True)
def law_u(s, w, p, law):
    """The control demand (load side), N m: the paper's law (Eq. 3, 13) or super-twisting with integral ``w``."""
    if law == STW:
        u = -p[P_K1] * math.sqrt(abs(s)) * np.sign(s) + w
        if p[P_UMAX] < np.inf:
            u = min(max(u, -p[P_UMAX]), p[P_UMAX])
        return u
    return smc_control(s, law, p[P_k], p[P_GAM], p[P_UMAX])


@njit(cache=True)
def bristle_rate(v, z, p):
    """LuGre's ``z' = v - sigma0 |v| z / g(v)``, rad/s, with ``g(v) = Fc + (Fs - Fc) exp(-(v / vs)^2)``."""
    return lugre_rate(v, z, p[P_FS], p[P_FC], p[P_VS], p[P_S0])


@njit(cache=True)
def friction(v, z, zdot, p, lugre):
    """Friction torque at the load, N m: Eq. 27, or LuGre ``sigma0 z + sigma1 z' + sigma v``."""
    if lugre:
        return lugre_friction(v, z, zdot, p[P_S0], p[P_S1], p[P_SIG])
    return stribeck(v, p[P_FS], p[P_FC], p[P_VS], p[P_SIG])


@njit(cache=True)
def sample_control(xc, vc, xd, vd, k, ss, buf, noise, sp, p, law):  # noqa: PLR0913 - numba kernel: flat scalars and arrays are its calling convention
    """The sampled controller at its ``k``-th sample: sensors, law, delay; returns the applied demand, N m.

    Args:
        xc, vc: the measured body's true angle (rad) and velocity (rad/s) at the sample.
        xd, vd: the reference at the sample (Eq. 29).
        k: the sample's index (0 at t = 0).
        ss: (3,) the controller's memory [last measured angle, velocity estimate, super-twisting w], updated.
        buf: (delay + 1,) ring of computed demands, updated.
        noise: (>= k + 1,) angle noise per sample, rad.
        sp: (:data:`N_SENSOR`,) sensor parameters.
        p: (:data:`N_PARAMS`,) plant and gains.
        law: the law id.
    """
    y = xc + noise[k]
    q = sp[S_Q]
    if q > 0.0:
        y = math.floor(y / q + 0.5) * q  # the encoder's nearest count
    mode = int(sp[S_VEL])
    Ts = sp[S_TS]
    if mode == VEL_EXACT or k == 0:
        v_est = vc  # the estimators start from the true initial velocity
    elif mode == VEL_DIFF:
        v_est = (y - ss[0]) / Ts
    else:
        v_est = ss[1] + sp[S_ALPHA] * ((y - ss[0]) / Ts - ss[1])  # backward-Euler first-order filter
    ss[0] = y
    ss[1] = v_est
    s = (v_est - vd) + p[P_LAM] * (y - xd)
    if law == STW:
        u = law_u(s, ss[2], p, law)
    else:  # the paper's laws, explicit or implicit (the one implementation both engines call)
        u = sampled_control(s, v_est - vd, law, p[P_k], p[P_GAM], p[P_LAM], p[P_UMAX], p[P_TSI], p[P_JN])
    if law == STW:
        ss[2] += -p[P_K2] * np.sign(s) * Ts  # w' = -k2 sgn s, held over the period
    d = int(sp[S_DELAY])
    buf[k % (d + 1)] = u
    if k < d:
        return 0.0  # nothing has reached the motor yet
    return buf[(k - d) % (d + 1)]
