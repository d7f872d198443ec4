"""Model variants for the readings study: the closed loop of Eq. 26-31 with one element read differently.

The engines implement the paper as the package reads it; a reading of the paper that differs in one
element (the friction's form, the sign of a_d, the law's constant, the integrator) needs a right-hand
side the engines do not have. They are written here, compiled with numba, and reuse the package's own
reference (Eq. 29), friction (Eq. 27) and control law (Eq. 14) where the reading leaves them unchanged,
so that the unchanged reading repeats the ODE engine's arithmetic step for step.

A variant is a small integer vector ``flags`` (see the ``F_*`` indices) and a float vector ``p``
(``[J, Fs, Fc, vs, sigma, TL, k, gamma, lam]``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from smc_mujoco.servo.control import smc_control
from smc_mujoco.servo.elementary import atan, exp, tanh
from smc_mujoco.servo.friction import stribeck
from smc_mujoco.servo.reference import reference

#: Indices into ``flags``.
F_FRICTION, F_LOAD, F_LAW, F_REF, F_HOLD = 0, 1, 2, 3, 4
#: Friction forms: Eq. 27, its negative, additive (Fc + Fs w) sgn v + sigma v, exp(-|v/vs|) for exp(-(v/vs)^2).
FR_EQ27, FR_NEG, FR_ADD, FR_ABS = 0, 1, 2, 3
#: Load: constant T_L, or T_L sgn(v).
LD_CONST, LD_SGN = 0, 1
#: Laws: the package's law id (sgn 0, atan 1, sat 2, tanh 3) or atan without 2/pi; sat and tanh with 2k/pi.
LW_SGN, LW_ATAN, LW_ATAN_NO_2PI, LW_TANH_2PI, LW_SAT_2PI = 0, 1, 10, 11, 12
#: Reference: the package's (a_d = dv_d/dt); the error equation with a_d as printed; the reference whose a_d is
#: the printed one (v_d and x_d integrated from it).
RF_OWN, RF_PRINTED_ERR, RF_PRINTED_REF = 0, 1, 2

_PI = math.pi


@njit(cache=True)
def _friction(form, v, Fs, Fc, vs, sig):
    if form == FR_EQ27:
        return stribeck(v, Fs, Fc, vs, sig)
    if form == FR_NEG:
        return -stribeck(v, Fs, Fc, vs, sig)
    sg = 0.0 if v == 0.0 else (1.0 if v > 0.0 else -1.0)
    if form == FR_ADD:
        w = exp(-((v / vs) ** 2))
        return (Fc + Fs * w) * sg + sig * v
    w = exp(-abs(v / vs))
    return (Fs * w + Fc * (1.0 - w) + sig * abs(v)) * sg


@njit(cache=True)
def _control(law, s, k, gam):
    if law == LW_ATAN_NO_2PI:
        return -k * atan(gam * s)
    if law == LW_TANH_2PI:
        return -(2.0 * k / _PI) * tanh(gam * s)
    if law == LW_SAT_2PI:
        return -(2.0 * k / _PI) * min(max(gam * s, -1.0), 1.0)
    return smc_control(s, law, k, gam, np.inf)


@njit(cache=True)
def printed_reference(t):
    """``(x_d, v_d, a_d)`` whose a_d is the printed ``10 pi cos(10 pi t) sin(2 pi t) - 2 pi sin(10 pi t) cos(2 pi t)``.

    ``a_d = 4 pi sin(12 pi t) - 6 pi sin(8 pi t)``; integrated from rest at 0: ``v_d = -cos(12 pi t)/3 +
    3 cos(8 pi t)/4 - 5/12`` and ``x_d = -sin(12 pi t)/(36 pi) + 3 sin(8 pi t)/(32 pi) - 5 t/12``.
    """
    a8, a12 = 8.0 * _PI * t, 12.0 * _PI * t
    xd = -math.sin(a12) / (36.0 * _PI) + 3.0 * math.sin(a8) / (32.0 * _PI) - 5.0 * t / 12.0
    vd = -math.cos(a12) / 3.0 + 0.75 * math.cos(a8) - 5.0 / 12.0
    ad = 4.0 * _PI * math.sin(a12) - 6.0 * _PI * math.sin(a8)
    return xd, vd, ad


@njit(cache=True)
def _ref(mode, t):
    if mode == RF_PRINTED_REF:
        return printed_reference(t)
    xd, vd, ad = reference(t)
    if mode == RF_PRINTED_ERR:
        ad = ad - 4.0 * _PI * math.sin(10.0 * _PI * t) * math.cos(2.0 * _PI * t)  # the printed minus sign
    return xd, vd, ad


@njit(cache=True)
def _errors(flags, y, t):
    """(e1, e2, v_d, a_d) at state y: plant state (x, v), or the error state itself for RF_PRINTED_ERR."""
    xd, vd, ad = _ref(flags[F_REF], t)
    if flags[F_REF] == RF_PRINTED_ERR:
        return y[0], y[1], vd, ad
    return y[0] - xd, y[1] - vd, vd, ad


@njit(cache=True)
def _stage(flags, p, y, t):
    """(u, dy/dt) at state y and time t: the control from the state (Eq. 14), then Eq. 26 (plant state) or
    Eq. 28 (error state); the reference is evaluated once."""
    e1, e2, vd, ad = _errors(flags, y, t)
    u = _control(flags[F_LAW], e2 + p[8] * e1, p[6], p[7])
    return u, _accel(flags, p, y, _velocity(flags, y, e2, vd), ad, u)


@njit(cache=True)
def _accel(flags, p, y, v, ad, u):
    """dy/dt for the control u at velocity v."""
    tl = p[5] if flags[F_LOAD] == LD_CONST else p[5] * (0.0 if v == 0.0 else (1.0 if v > 0.0 else -1.0))
    acc = (u - _friction(flags[F_FRICTION], v, p[1], p[2], p[3], p[4]) - tl) / p[0]
    if flags[F_REF] == RF_PRINTED_ERR:
        return y[1], acc - ad
    return y[1], acc


@njit(cache=True)
def _held(flags, p, y, t, u):
    """dy/dt for a held control u."""
    e1, e2, vd, ad = _errors(flags, y, t)
    return _accel(flags, p, y, _velocity(flags, y, e2, vd), ad, u)


@njit(cache=True)
def _velocity(flags, y, e2, vd):
    """The joint velocity: the state's own for the plant state (no rounding through e2), e2 + v_d otherwise."""
    return e2 + vd if flags[F_REF] == RF_PRINTED_ERR else y[1]


@njit(cache=True)
def rk4(flags, p, y0, h, n):
    """Fixed-step RK4 with the ODE engine's stage layout (u from the state at each stage, or held).

    Args:
        flags: (5,) int64 variant; flags[F_HOLD] > 0 holds u for that many steps (zero-order hold).
        p: (9,) parameters; y0: (2,) initial state; h: step, s; n: steps.

    Returns:
        ``(t, e1, e2, u, ok)``: (n + 1,) arrays at every step and whether the run stayed finite.
    """
    t_out = np.empty(n + 1)
    e1o, e2o, uo = np.empty(n + 1), np.empty(n + 1), np.empty(n + 1)
    y = y0.copy()
    e1, e2, _, _ = _errors(flags, y, 0.0)
    u_cur = _control(flags[F_LAW], e2 + p[8] * e1, p[6], p[7])
    u_hold = u_cur
    t_out[0], e1o[0], e2o[0], uo[0] = 0.0, e1, e2, u_cur
    hold = flags[F_HOLD]
    half = 0.5 * h
    yt = np.empty(2)
    for k in range(n):
        t0, tm, t1 = k * h, (2 * k + 1) * half, (k + 1) * h
        if hold > 0 and k % hold == 0:
            u_hold = u_cur
        a1 = _held(flags, p, y, t0, u_hold if hold > 0 else u_cur)
        yt[0], yt[1] = y[0] + half * a1[0], y[1] + half * a1[1]
        a2 = _held(flags, p, yt, tm, u_hold) if hold > 0 else _stage(flags, p, yt, tm)[1]
        yt[0], yt[1] = y[0] + half * a2[0], y[1] + half * a2[1]
        a3 = _held(flags, p, yt, tm, u_hold) if hold > 0 else _stage(flags, p, yt, tm)[1]
        yt[0], yt[1] = y[0] + h * a3[0], y[1] + h * a3[1]
        a4 = _held(flags, p, yt, t1, u_hold) if hold > 0 else _stage(flags, p, yt, t1)[1]
        y[0] = y[0] + h / 6.0 * (a1[0] + 2.0 * a2[0] + 2.0 * a3[0] + a4[0])
        y[1] = y[1] + h / 6.0 * (a1[1] + 2.0 * a2[1] + 2.0 * a3[1] + a4[1])
        if not (math.isfinite(y[0]) and math.isfinite(y[1]) and abs(y[1]) < 1e6):
            return t_out[: k + 1], e1o[: k + 1], e2o[: k + 1], uo[: k + 1], False
        e1, e2, _, _ = _errors(flags, y, t1)
        u_cur = _control(flags[F_LAW], e2 + p[8] * e1, p[6], p[7])
        t_out[k + 1], e1o[k + 1], e2o[k + 1] = t1, e1, e2
        uo[k + 1] = u_cur if hold == 0 or (k + 1) % hold == 0 else u_hold
    return t_out, e1o, e2o, uo, True


# Dormand-Prince 5(4) tableau (the pair of MATLAB's ode45 and scipy's RK45)
_C = np.array([0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0])
_A = np.array([
    [0.0, 0.0, 0.0, 0.0, 0.0],
    [1 / 5, 0.0, 0.0, 0.0, 0.0],
    [3 / 40, 9 / 40, 0.0, 0.0, 0.0],
    [44 / 45, -56 / 15, 32 / 9, 0.0, 0.0],
    [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0.0],
    [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656],
])  # fmt: skip
_B = np.array([35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84])
_E = np.array([-71 / 57600, 0.0, 71 / 16695, -71 / 1920, 17253 / 339200, -22 / 525, 1 / 40])


@njit(cache=True)
def _f(flags, p, y, t):
    return np.array(_stage(flags, p, y, t)[1])


@njit(cache=True)
def _u_at(flags, p, y, t):
    return _stage(flags, p, y, t)[0]


@njit(cache=True)
def dopri45(flags, p, y0, t_end, rtol, atol, max_steps):
    """Variable-step Dormand-Prince 5(4) with scipy RK45's step control (safety 0.9, factors 0.2-10).

    Returns:
        ``(t, e1, e2, u, ok)`` at the accepted steps (the initial state included).
    """
    t_out, e1o, e2o, uo = np.empty(max_steps), np.empty(max_steps), np.empty(max_steps), np.empty(max_steps)
    y = y0.copy()
    t = 0.0
    f0 = _f(flags, p, y, t)
    # initial step as scipy's select_initial_step (order 4 error estimator)
    scale = atol + np.abs(y) * rtol
    d0, d1 = np.sqrt(np.mean((y / scale) ** 2)), np.sqrt(np.mean((f0 / scale) ** 2))
    h0 = 1e-6 if d0 < 1e-5 or d1 < 1e-5 else 0.01 * d0 / d1
    f1 = _f(flags, p, y + h0 * f0, t + h0)
    d2 = np.sqrt(np.mean(((f1 - f0) / scale) ** 2)) / h0
    h1 = max(1e-6, h0 * 1e-3) if d1 <= 1e-15 and d2 <= 1e-15 else (0.01 / max(d1, d2)) ** (1 / 5)
    h = min(100 * h0, h1)
    e1, e2, _, _ = _errors(flags, y, t)
    t_out[0], e1o[0], e2o[0], uo[0] = t, e1, e2, _u_at(flags, p, y, t)
    n = 1
    K = np.empty((7, 2))
    while t < t_end and n < max_steps:
        h = min(h, t_end - t)
        while True:
            K[0] = f0
            for i in range(1, 6):
                dy = np.zeros(2)
                for j in range(i):
                    dy += _A[i, j] * K[j]
                K[i] = _f(flags, p, y + h * dy, t + _C[i] * h)
            y_new = y + h * (_B[0] * K[0] + _B[2] * K[2] + _B[3] * K[3] + _B[4] * K[4] + _B[5] * K[5])
            f_new = _f(flags, p, y_new, t + h)
            K[6] = f_new
            err = np.zeros(2)
            for j in range(7):
                err += _E[j] * K[j]
            sc = atol + np.maximum(np.abs(y), np.abs(y_new)) * rtol
            en = np.sqrt(np.mean((h * err / sc) ** 2))
            if en < 1.0:
                fac = 10.0 if en == 0.0 else min(10.0, 0.9 * en ** (-0.2))
                t, y, f0 = t + h, y_new, f_new
                h = h * fac
                break
            h = h * max(0.2, 0.9 * en ** (-0.2))
            if h < 1e-14:
                return t_out[:n], e1o[:n], e2o[:n], uo[:n], False
        if not (np.isfinite(y).all() and abs(y[1]) < 1e6):
            return t_out[:n], e1o[:n], e2o[:n], uo[:n], False
        e1, e2, _, _ = _errors(flags, y, t)
        t_out[n], e1o[n], e2o[n], uo[n] = t, e1, e2, _u_at(flags, p, y, t)
        n += 1
    return t_out[:n], e1o[:n], e2o[:n], uo[:n], t >= t_end
