"""The compiled equations of the bench, shared by its ODE kernel and its MuJoCo callbacks.

The pendulum on the servo's shaft, at the encoder's angle q (the firmware reads it; ``q0`` is its
reading with the arm hanging straight down)::

    J q'' = tau_m - m g l sin(q - q0) - F,        J = J_L + J_a

with the drive's torque ``tau_m`` (:mod:`smc_mujoco.servo.drive`: the goal position through the
firmware loop, zero with torque disabled), the load's inertia about the pivot J_L, the rotor's
reflected inertia (armature) J_a, and the friction F of one of four models
(:mod:`smc_mujoco.servo.friction`, one implementation each):

==============  =================================================================================
coulomb         Karnopp's stick with Fs = Fc: Coulomb + viscous
stribeck        Karnopp's stick on Eq. 27 (stiction Fs, Coulomb Fc, Stribeck velocity vs, viscous sigma)
load-stribeck   the same with levels growing with the gear train's torque: Fs + mu_s T, Fc + mu_c T
lugre           LuGre: a bristle state z, F = sigma0 z + sigma1 z' + sigma v (no stick band)
==============  =================================================================================

The stick: inside ``|v| < band`` the friction is Karnopp's ``clip(applied, -Fs, Fs)`` with the torque
that stops the joint within ``t_stop`` added to the applied one (``J v / t_stop``), so a joint held by
friction stops instead of creeping at the band's speed; ``band`` is wide enough that one step cannot
jump across it (:func:`smc_mujoco.sim.bench.plant.stick_band`).

A parameter row holds the fitted parameters and the bench's constants in the columns below
(:func:`smc_mujoco.sim.bench.plant.pack` fills it). The inputs of a replay are a table on the RK4
half-step grid ``t = j h / 2``: goal position, torque enable (1/0) and supply voltage, the log's
samples held from each sample's time to the next.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from smc_mujoco.servo.drive import torque_drive, voltage_drive
from smc_mujoco.servo.friction import gear_torque, karnopp, load_dependent, lugre, lugre_rate

# fitted parameters
KT, RES, ARM, Q0, FS, FC, VS, SIG, MUS, MUC, S0, S1 = range(12)
# the bench's constants
JL, MGL, EG, DMAX, KD, IMAX, BAND, TSTOP = range(12, 20)
N_PARAMS = 20
# friction models and drives (the ids the kernels take)
COULOMB, STRIBECK, LOAD, LUGRE = 0, 1, 2, 3
VOLTAGE, TORQUE = 0, 1
# columns of an input table
GOAL, ENABLE, VIN = 0, 1, 2
#: A velocity beyond this (rad/s) is taken as divergence.
V_LIMIT = 1e4


@njit(cache=True)
def drive_torque(q, v, goal, enable, vin, kp, p, drive):
    """The drive's torque at this state and input, N m."""
    if drive == VOLTAGE:
        return voltage_drive(q, v, goal, enable, vin, kp, p[EG], p[DMAX], p[KT], p[RES])
    return torque_drive(q, v, goal, enable, kp, p[KD], p[IMAX], p[KT])


@njit(cache=True)
def gravity_torque(q, p):
    """The pendulum's gravity torque ``-m g l sin(q - q0)``, N m."""
    return -p[MGL] * math.sin(q - p[Q0])


@njit(cache=True)
def friction_torque(v, z, tau_m, tau_g, p, model):
    """``(F, z')``: the friction torque (N m; the joint feels ``-F``) and LuGre's bristle rate (0 otherwise)."""
    if model == LUGRE:
        zdot = lugre_rate(v, z, p[FS], p[FC], p[VS], p[S0])
        return lugre(v, z, zdot, p[S0], p[S1], p[SIG]), zdot
    Fs, Fc = p[FS], p[FC]
    if model == COULOMB:
        Fs = Fc
    elif model == LOAD:
        Fs, Fc = load_dependent(Fs, Fc, p[MUS], p[MUC], gear_torque(tau_m, tau_g, p[JL], p[ARM]))
    stop = (p[JL] + p[ARM]) * v / p[TSTOP]
    return karnopp(v, tau_m + tau_g + stop, Fs, Fc, p[VS], p[SIG], p[BAND]), 0.0


@njit(cache=True)
def stage(q, v, z, row, kp, p, model, drive):
    """``(q'', z', tau_m, F)`` at one RK4 stage; ``row``: (3,) the input table's row (goal, enable, vin)."""
    tau_m = drive_torque(q, v, row[GOAL], row[ENABLE], row[VIN], kp, p, drive)
    tau_g = gravity_torque(q, p)
    F, zdot = friction_torque(v, z, tau_m, tau_g, p, model)
    return (tau_m + tau_g - F) / (p[JL] + p[ARM]), zdot, tau_m, F


@njit(cache=True)
def rk4_step(q, v, z, tab, j, kp, p, model, drive, h, a1, zd1):  # noqa: PLR0913 - numba kernel: flat scalars and arrays are its calling convention
    """One classical RK4 step from (q, v, z), whose stage 1 (``a1``, ``zd1``) is known; returns the new state.

    ``tab[j]``, ``tab[j + 1]``, ``tab[j + 2]`` are the inputs at the step's start, middle and end.
    """
    half = 0.5 * h
    q2, v2, z2 = q + half * v, v + half * a1, z + half * zd1
    a2, zd2, _, _ = stage(q2, v2, z2, tab[j + 1], kp, p, model, drive)
    q3, v3, z3 = q + half * v2, v + half * a2, z + half * zd2
    a3, zd3, _, _ = stage(q3, v3, z3, tab[j + 1], kp, p, model, drive)
    q4, v4, z4 = q + h * v3, v + h * a3, z + h * zd3
    a4, zd4, _, _ = stage(q4, v4, z4, tab[j + 2], kp, p, model, drive)
    sixth = h / 6.0
    return (q + sixth * (v + 2.0 * v2 + 2.0 * v3 + v4), v + sixth * (a1 + 2.0 * a2 + 2.0 * a3 + a4),
            z + sixth * (zd1 + 2.0 * zd2 + 2.0 * zd3 + zd4))  # fmt: skip


@njit(cache=True)
def _healthy(q, v, z):
    return math.isfinite(q) and math.isfinite(v) and math.isfinite(z) and abs(v) < V_LIMIT


@njit(cache=True)
def rk4_replay(y0, tab, kp, p, model, drive, h, n_steps, rec):  # noqa: PLR0913 - numba kernel: flat scalars and arrays are its calling convention
    """Classical RK4 of the bench over ``n_steps`` steps of ``h`` from ``y0`` = (q, v, z).

    Args:
        y0: (3,) initial state.
        tab: (2 n_steps + 1, 3) inputs on the half-step grid.
        kp: the firmware gain.
        p: (N_PARAMS,) parameter row.
        model, drive: the ids.
        h: step, s.
        n_steps: steps.
        rec: (n_steps + 1, 5) filled with q, v, z, tau_m, F at every step's state.

    Returns:
        the first step whose state is not finite or passed :data:`V_LIMIT`, or -1.
    """
    q, v, z = y0[0], y0[1], y0[2]
    for n in range(n_steps + 1):
        a1, zd1, tm, F = stage(q, v, z, tab[2 * n], kp, p, model, drive)
        rec[n, 0], rec[n, 1], rec[n, 2], rec[n, 3], rec[n, 4] = q, v, z, tm, F
        if n == n_steps:
            break
        q, v, z = rk4_step(q, v, z, tab, 2 * n, kp, p, model, drive, h, a1, zd1)
        if not _healthy(q, v, z):
            return n + 1
    return -1


@njit(cache=True)
def position_errors(rec_q, h, t, measured):
    """``(MAE, RMS)`` of the simulated position against the measured one at the sample times, rad.

    The simulated q at ``t`` is the linear interpolation of the steps around it (``rec_q``: every step's q).
    """
    n_max = rec_q.shape[0] - 1
    s1 = 0.0
    s2 = 0.0
    for i in range(t.shape[0]):
        x = t[i] / h
        n = min(int(x), n_max - 1)
        w = x - n
        e = rec_q[n] + w * (rec_q[n + 1] - rec_q[n]) - measured[i]
        s1 += abs(e)
        s2 += e * e
    m = t.shape[0]
    return s1 / m, math.sqrt(s2 / m)


@njit(cache=True)
def replay_errors(y0, tab, kp, p, model, drive, h, n_steps, t, measured):  # noqa: PLR0913 - numba kernel: flat scalars and arrays are its calling convention
    """``(MAE, RMS)`` of a replay against the measured positions (as :func:`position_errors` of
    :func:`rk4_replay`'s record, without keeping it); ``(inf, inf)`` if the replay diverged."""
    q, v, z = y0[0], y0[1], y0[2]
    s1 = 0.0
    s2 = 0.0
    i = 0
    m = t.shape[0]
    for n in range(n_steps):
        a1, zd1, _, _ = stage(q, v, z, tab[2 * n], kp, p, model, drive)
        qn, v, z = rk4_step(q, v, z, tab, 2 * n, kp, p, model, drive, h, a1, zd1)
        if not _healthy(qn, v, z):
            return np.inf, np.inf
        # the samples between this step and the next (the last step takes those at its end too)
        while i < m and (t[i] / h < n + 1 or n == n_steps - 1):
            w = t[i] / h - n
            e = q + w * (qn - q) - measured[i]
            s1 += abs(e)
            s2 += e * e
            i += 1
        q = qn
    return s1 / m, math.sqrt(s2 / m)


@njit(cache=True, parallel=True)
def population_errors(P, model, drive, h, y0s, tabs, tab_off, n_steps, kps, ts, qs, s_off, out):  # noqa: PLR0913 - numba kernel: flat scalars and arrays are its calling convention
    """MAE and RMS of every parameter row on every log, in parallel over (row, log) pairs.

    Args:
        P: (K, N_PARAMS) parameter rows.
        model, drive: the ids.
        h: step, s.
        y0s: (L, 3) initial states.
        tabs: (sum of 2 n_steps + 1, 3) the logs' input tables, stacked; ``tab_off``: (L + 1,) their offsets.
        n_steps: (L,) steps per log.
        kps: (L,) gains.
        ts, qs: the logs' sample times and measured positions, stacked; ``s_off``: (L + 1,) their offsets.
        out: (K, L, 2) filled with (MAE, RMS), rad; inf where the replay diverged.
    """
    K = P.shape[0]
    L = y0s.shape[0]
    for item in prange(K * L):
        k = item // L
        i = item % L
        mae, rms = replay_errors(y0s[i], tabs[tab_off[i] : tab_off[i + 1]], kps[i], P[k], model, drive, h, n_steps[i],
                                 ts[s_off[i] : s_off[i + 1]], qs[s_off[i] : s_off[i + 1]])  # fmt: skip
        out[k, i, 0] = mae
        out[k, i, 1] = rms
