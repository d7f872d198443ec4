"""The analytic engine: fixed-step RK4 of the closed loop (Eq. 26-28), compiled with numba.

The controller is evaluated at every RK4 stage (a continuous-time controller, as in the
paper's analysis) or, with ``Scenario.sample_rate``, held between samples (zero-order hold).
Friction is Eq. 27 (``callback``) or its Karnopp exact-stick variant (``karnopp``). The
kernel runs a batch of plants in parallel (``prange``), each with its own parameters, gains
and initial state; it records every ``stride``-th step and keeps exact per-step statistics.

The step loop runs in chunks of :data:`CHUNK` steps so that the reference table stays small,
Ctrl-C is honoured between chunks and a divergence stops the run at once.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence

import numpy as np
from numba import njit, prange

from smc_mujoco.servo.control import smc_control
from smc_mujoco.servo.friction import karnopp, stribeck
from smc_mujoco.servo.names import ODE_FRICTION_MODES
from smc_mujoco.servo.reference import reference, reference_table
from smc_mujoco.sim.batch import V_LIMIT, accumulate, accumulate_rows, prepare
from smc_mujoco.sim.scenario import Scenario
from smc_mujoco.sim.trajectory import Trajectory

CHUNK = 1 << 16

_MODE_CALLBACK, _MODE_KARNOPP = 0, 1


@njit(cache=True, inline="always")
def _friction(mode, v, applied, Fs, Fc, vs, sigma, band):
    if mode == _MODE_KARNOPP:
        return karnopp(v, applied, Fs, Fc, vs, sigma, band)
    return stribeck(v, Fs, Fc, vs, sigma)


@njit(cache=True, parallel=True)
def _rk4_chunk(
    xs, vs_, uh, ulast, stats, fail, P, laws, G, ref, n0, n1, h, stride, zoh, tail_step, mode, bands,
    rec_x, rec_v, rec_u, rec_f,
):  # fmt: skip
    """Advance every plant from step n0 to n1 (global step indices).

    Shapes: xs, vs_, uh, ulast: (N,); stats: (N, 11); fail: (N,) int64 (-1 while healthy,
    else the step at which the state stopped being finite or |v| passed V_LIMIT);
    P: (N, 6) [J, Fs, Fc, vs, sigma, TL]; laws: (N,) int64; G: (N, 4) [k, gamma, lam, u_max];
    bands: (N,) Karnopp band half-widths (unused in callback mode);
    ref: (2 (n1 - n0) + 1, 2) reference (x_d, v_d) on the half-step grid from t = n0 h;
    rec_*: (N, n_rec) outputs, written at steps that are multiples of ``stride``.
    """
    N = xs.shape[0]
    half = 0.5 * h
    sixth = h / 6.0
    for i in prange(N):
        if fail[i] >= 0:
            continue
        J, Fs, Fc, vsb, sig, TL = P[i, 0], P[i, 1], P[i, 2], P[i, 3], P[i, 4], P[i, 5]
        law = laws[i]
        k, gam, lam, umax = G[i, 0], G[i, 1], G[i, 2], G[i, 3]
        band = bands[i]
        x = xs[i]
        v = vs_[i]
        u_hold = uh[i]
        u_prev = ulast[i]
        st = stats[i]
        # control at the current state; carried from the end of one step to stage 1 of the next
        u_cur = smc_control((v - ref[0, 1]) + lam * (x - ref[0, 0]), law, k, gam, umax)
        for n in range(n0, n1):
            j = 2 * (n - n0)
            # stage 1 (t_n)
            if zoh > 0:
                if n % zoh == 0:
                    u_hold = u_cur
                u1 = u_hold
            else:
                u1 = u_cur
            a1 = (u1 - _friction(mode, v, u1 - TL, Fs, Fc, vsb, sig, band) - TL) / J
            # stage 2 (t_n + h/2)
            x2 = x + half * v
            v2 = v + half * a1
            u2 = (
                u_hold if zoh > 0 else smc_control((v2 - ref[j + 1, 1]) + lam * (x2 - ref[j + 1, 0]), law, k, gam, umax)
            )
            a2 = (u2 - _friction(mode, v2, u2 - TL, Fs, Fc, vsb, sig, band) - TL) / J
            # stage 3 (t_n + h/2)
            x3 = x + half * v2
            v3 = v + half * a2
            u3 = (
                u_hold if zoh > 0 else smc_control((v3 - ref[j + 1, 1]) + lam * (x3 - ref[j + 1, 0]), law, k, gam, umax)
            )
            a3 = (u3 - _friction(mode, v3, u3 - TL, Fs, Fc, vsb, sig, band) - TL) / J
            # stage 4 (t_n + h)
            x4 = x + h * v3
            v4 = v + h * a3
            u4 = (
                u_hold if zoh > 0 else smc_control((v4 - ref[j + 2, 1]) + lam * (x4 - ref[j + 2, 0]), law, k, gam, umax)
            )
            a4 = (u4 - _friction(mode, v4, u4 - TL, Fs, Fc, vsb, sig, band) - TL) / J
            x = x + sixth * (v + 2.0 * v2 + 2.0 * v3 + v4)
            v = v + sixth * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
            if not (math.isfinite(x) and math.isfinite(v) and abs(v) < V_LIMIT):
                fail[i] = n + 1
                break
            # the new state at t_{n+1}: statistics and recording
            e1 = x - ref[j + 2, 0]
            e2 = v - ref[j + 2, 1]
            s = e2 + lam * e1
            u_cur = smc_control(s, law, k, gam, umax)
            u = u_cur if zoh == 0 or (n + 1) % zoh == 0 else u_hold
            accumulate(st, e1, e2, s, u, u_prev, n + 1 >= tail_step)
            u_prev = u
            if (n + 1) % stride == 0:
                r = (n + 1) // stride
                if r < rec_x.shape[1]:
                    rec_x[i, r] = x
                    rec_v[i, r] = v
                    rec_u[i, r] = u
                    rec_f[i, r] = _friction(mode, v, u - TL, Fs, Fc, vsb, sig, band)
        xs[i] = x
        vs_[i] = v
        uh[i] = u_hold
        ulast[i] = u_prev


def simulate(
    scenarios: Scenario | Sequence[Scenario],
    *,
    friction: str = "callback",
    dt: float | None = None,
    duration: float | None = None,
    stride: int = 1,
    tail_from: float = 1.0,
    stick_band: float | None = None,
    progress: Callable[[float], None] | None = None,
) -> Trajectory:
    """Simulate a batch of closed loops with fixed-step RK4.

    Args:
        scenarios: one scenario or a batch (leading axis of the result, in this order).
        friction: ``"callback"`` (Eq. 27, sgn(0) = 0) or ``"karnopp"`` (exact stick).
        dt: step, s; None for the rule of :mod:`smc_mujoco.sim.timestep`.
        duration: horizon, s; None for the scenarios' own.
        stride: record every ``stride``-th step (statistics still use every step).
        tail_from: start of the tail window of the ``tail_*`` statistics, s.
        stick_band: Karnopp band half-width, rad/s; None: each plant's own
            (:func:`smc_mujoco.sim.timestep.stick_band`), wide enough that one step cannot jump it.
        progress: called with the fraction done after each chunk.

    Returns:
        a :class:`Trajectory` with ``n_steps // stride + 1`` samples per plant.

    Raises:
        UsageError: bad options or a step that breaks the RK4 bound (see :func:`choose_dt`).
        SimulationError: a state that stopped being finite, with the plant, time and state.
    """
    b = prepare(
        scenarios, friction=friction, modes=ODE_FRICTION_MODES, dt=dt, duration=duration, stride=stride,
        tail_from=tail_from, stick_band=stick_band,
    )  # fmt: skip
    N, h, n_steps, P, laws, G, band = b.n_plants, b.dt, b.n_steps, b.P, b.laws, b.G, b.band
    mode = _MODE_KARNOPP if friction == "karnopp" else _MODE_CALLBACK
    xs, vs = b.x0.copy(), b.v0.copy()
    rec = [np.empty((N, b.n_rec)) for _ in range(4)]
    # the initial state is sample 0 and enters the statistics
    xd0, vd0, _ = reference(0.0)
    e1, e2 = xs - xd0, vs - vd0
    s = e2 + G[:, 2] * e1
    u0 = np.array([smc_control(s[i], laws[i], G[i, 0], G[i, 1], G[i, 3]) for i in range(N)])
    F0 = np.array([_friction(mode, vs[i], u0[i] - P[i, 5], *P[i, 1:5], band[i]) for i in range(N)])
    for a, val in zip(rec, (xs, vs, u0, F0), strict=True):
        a[:, 0] = val
    stats = b.new_stats()
    ulast = u0.copy()
    accumulate_rows(stats, ulast, e1[None], e2[None], s[None], u0[None], 0, b.tail_step)
    uh = u0.copy()
    fail = np.full(N, -1, dtype=np.int64)

    ref = np.empty((2 * CHUNK + 1, 2))
    t_start = time.perf_counter()
    for n0 in range(0, n_steps, CHUNK):
        n1 = min(n0 + CHUNK, n_steps)
        reference_table(2 * n0, 2 * (n1 - n0) + 1, 0.5 * h, ref)
        _rk4_chunk(
            xs, vs, uh, ulast, stats, fail, P, laws, G, ref, n0, n1, h, b.stride, b.zoh, b.tail_step, mode, band, *rec
        )
        if (fail >= 0).any():
            i = int(np.flatnonzero(fail >= 0)[0])
            raise b.diverged(i, int(fail[i]), float(xs[i]), float(vs[i]), last_finite=False)
        if progress is not None:
            progress(n1 / n_steps)
    return b.trajectory(rec, stats, engine="ode", wall_s=time.perf_counter() - t_start)
