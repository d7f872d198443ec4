"""The baseline's engine: fixed-step RK4 of the servo of Eq. 26 under the PID of :mod:`smc_mujoco.servo.pid`.

The sliding-mode kernels of :mod:`smc_mujoco.sim.ode` have no controller state; the PID has one (its
integrator z), so it gets this small kernel of its own. Everything else is the ODE engine's: the batch
(:func:`smc_mujoco.sim.batch.prepare`: step, horizon, plants, initial states, the controller's hold
period), Eq. 27's friction (:func:`smc_mujoco.servo.friction.stribeck`), the reference on the same
half-step table, the exact per-step statistics (:func:`smc_mujoco.sim.batch.accumulate`, with the
design's s = e2 + lambda e1 so that its sets' margins read off them) and the :class:`Trajectory`.

A continuous controller (``sample_rate`` None) is evaluated at every RK4 stage and its integrator is a
fourth state of the RK4 step. A sampled one holds u between samples (zero-order hold) and updates z at
each sample by forward Euler, z += T e1 (the usual digital PID), with the same clamping.
Friction is Eq. 27 only (the ``callback`` mode); the plants run in parallel (``prange``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from smc_mujoco.servo.friction import stribeck
from smc_mujoco.servo.pid import PidGains, integrator_rate, pid_control
from smc_mujoco.servo.scenario import Scenario, shared_reference
from smc_mujoco.sim.batch import V_LIMIT, accumulate, accumulate_rows, prepare
from smc_mujoco.sim.ode import ReferenceChunks
from smc_mujoco.sim.trajectory import Trajectory

#: Friction modes the baseline's kernel offers.
BASELINE_FRICTION_MODES: tuple[str, ...] = ("callback",)


@njit(cache=True, inline="always")
def _rates(x, v, z, xd, vd, P, K, um, aw):  # noqa: PLR0913 - numba kernel: flat scalars and arrays are its calling convention
    """(v', z', u) of plant row P under gains row K at the state (x, v, z) and reference (xd, vd)."""
    e1 = x - xd
    w, u = pid_control(e1, v - vd, z, K[0], K[1], K[2], um)
    a = (u - stribeck(v, P[1], P[2], P[3], P[4]) - P[5]) / P[0]
    return a, integrator_rate(e1, w, um, aw), u


@njit(cache=True, parallel=True)
def _pid_chunk(xs, vs_, zs, uh, ulast, stats, fail, P, K, lam, umax, ref, n0, n1, h, stride, zoh, tail_step, aw,  # noqa: PLR0913, PLR0915 - the PID baseline's parallel numba kernel: flat arrays are its ABI, one loop body its speed
               rec_x, rec_v, rec_u, rec_f, rec_z):  # fmt: skip
    """Advance every plant from step n0 to n1 (global step indices).

    Shapes: xs, vs_, zs, uh, ulast: (N,); stats: (N, N_STATS); fail: (N,) int64 (-1 while healthy); P: (N, 6)
    [J, Fs, Fc, vs, sigma, TL]; K: (N, 3) [Kp, Ki, Kd]; lam, umax: (N,); ref: (2 (n1 - n0) + 1, 2) (x_d, v_d)
    on the half-step grid from t = n0 h; rec_*: (N, n_rec), written at multiples of ``stride``.
    """
    half, sixth = 0.5 * h, h / 6.0
    for i in prange(xs.shape[0]):
        if fail[i] >= 0:
            continue
        x, v, z, u_hold, u_prev, um = xs[i], vs_[i], zs[i], uh[i], ulast[i], umax[i]
        Pi, Ki = P[i], K[i]
        for n in range(n0, n1):
            j = 2 * (n - n0)
            xd0, vd0, xd1, vd1 = ref[j, 0], ref[j, 1], ref[j + 1, 0], ref[j + 1, 1]
            xd2, vd2 = ref[j + 2, 0], ref[j + 2, 1]
            if zoh > 0:
                if n % zoh == 0:  # the sample: u from the state, then the integrator's forward-Euler step
                    e1s = x - xd0
                    w, u_hold = pid_control(e1s, v - vd0, z, Ki[0], Ki[1], Ki[2], um)
                    z += zoh * h * integrator_rate(e1s, w, um, aw)
                a1 = (u_hold - stribeck(v, Pi[1], Pi[2], Pi[3], Pi[4]) - Pi[5]) / Pi[0]
                v2 = v + half * a1
                a2 = (u_hold - stribeck(v2, Pi[1], Pi[2], Pi[3], Pi[4]) - Pi[5]) / Pi[0]
                v3 = v + half * a2
                a3 = (u_hold - stribeck(v3, Pi[1], Pi[2], Pi[3], Pi[4]) - Pi[5]) / Pi[0]
                v4 = v + h * a3
                a4 = (u_hold - stribeck(v4, Pi[1], Pi[2], Pi[3], Pi[4]) - Pi[5]) / Pi[0]
                xn = x + sixth * (v + 2.0 * v2 + 2.0 * v3 + v4)
                vn = v + sixth * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
                zn = z
            else:
                a1, r1, _ = _rates(x, v, z, xd0, vd0, Pi, Ki, um, aw)
                x2, v2, z2 = x + half * v, v + half * a1, z + half * r1
                a2, r2, _ = _rates(x2, v2, z2, xd1, vd1, Pi, Ki, um, aw)
                x3, v3, z3 = x + half * v2, v + half * a2, z + half * r2
                a3, r3, _ = _rates(x3, v3, z3, xd1, vd1, Pi, Ki, um, aw)
                x4, v4, z4 = x + h * v3, v + h * a3, z + h * r3
                a4, r4, _ = _rates(x4, v4, z4, xd2, vd2, Pi, Ki, um, aw)
                xn = x + sixth * (v + 2.0 * v2 + 2.0 * v3 + v4)
                vn = v + sixth * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
                zn = z + sixth * (r1 + 2.0 * r2 + 2.0 * r3 + r4)
            x, v, z = xn, vn, zn
            if not (math.isfinite(xn) and math.isfinite(vn) and math.isfinite(zn) and abs(vn) < V_LIMIT):
                fail[i] = n + 1
                break
            e1, e2 = xn - xd2, vn - vd2
            if zoh == 0 or (n + 1) % zoh == 0:  # the control at the new state (a sampled one samples it next)
                u = pid_control(e1, e2, z, Ki[0], Ki[1], Ki[2], um)[1]
            else:
                u = u_hold
            accumulate(stats[i], e1, e2, e2 + lam[i] * e1, u, u_prev, n + 1 >= tail_step)
            u_prev = u
            if (n + 1) % stride == 0:
                r = (n + 1) // stride
                if r < rec_x.shape[1]:
                    rec_x[i, r], rec_v[i, r], rec_u[i, r], rec_z[i, r] = xn, vn, u, zn
                    rec_f[i, r] = stribeck(vn, Pi[1], Pi[2], Pi[3], Pi[4])
        xs[i], vs_[i], zs[i], uh[i], ulast[i] = x, v, z, u_hold, u_prev


@dataclass(frozen=True)
class PidRun:
    """A batch of PID closed loops.

    Attributes:
        traj: the trajectory (x, v, u, friction, the reference and the per-step statistics; s in the
            statistics is the design's e2 + lambda e1).
        z: (N, n_rec) the integrator state at the recorded samples, rad s.
        anti_windup: whether the integrator was clamped.
    """

    traj: Trajectory
    z: np.ndarray
    anti_windup: bool


def simulate_pid(
    scenarios: Scenario | Sequence[Scenario], gains: PidGains, *, dt: float | None = None,
    duration: float | None = None, stride: int = 1, tail_from: float = 1.0, anti_windup: bool = True,
) -> PidRun:  # fmt: skip
    """Simulate a batch of the scenarios' plants, starts and reference under one PID with RK4.

    Each row keeps its scenario's plant, initial state, reference, u_max, sample rate and lambda (the
    last only for the statistics' s); its sliding-mode law and gains are not used.

    Args:
        scenarios: one scenario or a batch (the result's leading axis, in this order).
        gains: the PID's gains (:func:`smc_mujoco.servo.pid.tune_pid`), the same for every row.
        dt: step, s; None for the rule of :mod:`smc_mujoco.sim.timestep` (the sliding-mode runs' step).
        duration: horizon, s; None for the scenarios' own.
        stride: record every ``stride``-th step (the statistics still take every step).
        tail_from: start of the tail window of the ``tail_*`` statistics, s.
        anti_windup: clamp the integrator while the limit clips u (conditional integration).

    Raises:
        UsageError: bad options (see :func:`smc_mujoco.sim.batch.prepare`).
        SimulationError: a state that stopped being finite, with the plant, time and state.
    """
    b = prepare(scenarios, friction="callback", modes=BASELINE_FRICTION_MODES, dt=dt, duration=duration,
                stride=stride, tail_from=tail_from, stick_band=None)  # fmt: skip
    N, h, n_steps, P = b.n_plants, b.dt, b.n_steps, b.P
    K = np.tile(np.array([gains.kp, gains.ki, gains.kd], dtype=np.float64), (N, 1))
    lam, umax = b.G[:, 2].copy(), b.G[:, 3].copy()
    chunks = ReferenceChunks(shared_reference(b.scenarios), h, n_steps, b.stride, b.n_rec)
    xd0, vd0 = chunks.start
    xs, vs, zs = b.x0.copy(), b.v0.copy(), np.zeros(N)
    e1, e2 = xs - xd0, vs - vd0
    u0 = np.array([pid_control(e1[i], e2[i], 0.0, gains.kp, gains.ki, gains.kd, umax[i])[1] for i in range(N)])
    rec = [np.empty((N, b.n_rec)) for _ in range(5)]
    for a, val in zip(rec, (xs, vs, u0, stribeck(vs, P[:, 1], P[:, 2], P[:, 3], P[:, 4]), zs), strict=True):
        a[:, 0] = val
    stats = b.new_stats()
    ulast = u0.copy()
    accumulate_rows(stats, ulast, e1[None], e2[None], (e2 + lam * e1)[None], u0[None], 0, b.tail_step)
    uh, fail = u0.copy(), np.full(N, -1, dtype=np.int64)
    t_start = time.perf_counter()
    for n0, n1, ref in chunks:
        _pid_chunk(xs, vs, zs, uh, ulast, stats, fail, P, K, lam, umax, ref, n0, n1, h, b.stride, b.zoh,
                   b.tail_step, bool(anti_windup), *rec)  # fmt: skip
        if (fail >= 0).any():
            i = int(np.flatnonzero(fail >= 0)[0])
            raise b.diverged(i, int(fail[i]), float(xs[i]), float(vs[i]), last_finite=False)
    wall = time.perf_counter() - t_start
    traj = b.trajectory(rec[:4], stats, engine="ode", wall_s=wall, reference=chunks.columns())
    return PidRun(traj=traj, z=rec[4], anti_windup=bool(anti_windup))
