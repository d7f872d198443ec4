"""The analytic engine: fixed-step RK4 of the closed loop (Eq. 26-28), compiled with numba.

The controller is evaluated at every RK4 stage (a continuous-time controller, as in the
paper's analysis) or, with ``Scenario.sample_rate``, held between samples (zero-order hold).
Friction is Eq. 27 (``callback``) or its Karnopp exact-stick variant (``karnopp``). The
kernel runs a batch of plants, each with its own parameters, gains and initial state, in
blocks of :data:`LANES` plants stepped together stage by stage, the blocks in parallel
(``prange``); a batch of one block runs without threads. It records every ``stride``-th step
and keeps exact per-step statistics. A plant's bits do not depend on its batch.

The step loop runs in chunks of :data:`CHUNK` steps so that the reference table stays small,
Ctrl-C is honoured between chunks and a divergence stops the run at once.
"""

from __future__ import annotations

import math
import time
import types
from collections.abc import Callable, Iterator, Sequence

import numpy as np
from numba import njit, prange
from numpy.typing import NDArray

from smc_mujoco.servo.control import sampled_control, smc_control
from smc_mujoco.servo.friction import karnopp, stribeck
from smc_mujoco.servo.names import ODE_FRICTION_MODES
from smc_mujoco.servo.reference import reference, reference_table
from smc_mujoco.servo.references import PaperReference, Reference
from smc_mujoco.servo.scenario import Scenario, shared_reference
from smc_mujoco.sim.batch import V_LIMIT, accumulate, accumulate_rows, prepare
from smc_mujoco.sim.trajectory import Trajectory

CHUNK = 1 << 16
#: Plants a thread steps together, stage by stage (see :func:`_rk4_chunk`).
LANES = 8

_MODE_CALLBACK, _MODE_KARNOPP = 0, 1


@njit(cache=True, inline="always")
def _friction(mode, v, applied, Fs, Fc, vs, sigma, band):
    if mode == _MODE_KARNOPP:
        return karnopp(v, applied, Fs, Fc, vs, sigma, band)
    return stribeck(v, Fs, Fc, vs, sigma)


@njit(cache=True, parallel=True)
def _rk4_chunk(
    xs, vs_, uh, ulast, f1, stats, fail, P, laws, G, ref, n0, n1, h, stride, zoh, tail_step, mode, bands,
    rec_x, rec_v, rec_u, rec_f,
):  # fmt: skip
    """Advance every plant from step n0 to n1 (global step indices).

    Shapes: xs, vs_, uh, ulast, f1: (N,); stats: (N, N_STATS); fail: (N,) int64 (-1 while healthy,
    else the step at which the state stopped being finite or |v| passed V_LIMIT);
    P: (N, 6) [J, Fs, Fc, vs, sigma, TL]; laws: (N,) int64; G: (N, 6) [k, gamma, lam, u_max, Ts_implicit, J_n]
    (the control at a state is :func:`sampled_control`: the law, or its implicit form for a sampled controller);
    bands: (N,) Karnopp band half-widths (unused in callback mode);
    ref: (2 (n1 - n0) + 1, 2) reference (x_d, v_d) on the half-step grid from t = n0 h;
    rec_*: (N, n_rec) outputs, written at steps that are multiples of ``stride``.
    ``uh``, ``ulast`` and ``f1`` carry each plant's held control, last control and the friction at
    its state (stage 1 of the next step) from one chunk to the next.

    Each thread takes a block of :data:`LANES` plants and runs one RK4 stage for all of them
    before the next: the lanes' friction and control laws (exp, atan) are independent, so the
    processor overlaps them instead of waiting on one plant's chain of dependent stages. Every
    lane does the arithmetic of a plant alone, in the same order, so its bits do not depend on
    the batch.
    """
    N = xs.shape[0]
    half = 0.5 * h
    sixth = h / 6.0
    for b in prange((N + LANES - 1) // LANES):
        i0 = b * LANES
        m = min(LANES, N - i0)
        x = np.empty(LANES)
        v = np.empty(LANES)
        u_hold = np.empty(LANES)
        u_prev = np.empty(LANES)
        u_cur = np.empty(LANES)
        fr = np.empty(LANES)
        a1 = np.empty(LANES)
        a2 = np.empty(LANES)
        a3 = np.empty(LANES)
        x2 = np.empty(LANES)
        v2 = np.empty(LANES)
        x3 = np.empty(LANES)
        v3 = np.empty(LANES)
        alive = np.zeros(LANES, dtype=np.bool_)
        n_alive = 0
        for q in range(m):
            i = i0 + q
            x[q] = xs[i]
            v[q] = vs_[i]
            u_hold[q] = uh[i]
            u_prev[q] = ulast[i]
            fr[q] = f1[i]
            if fail[i] < 0:
                alive[q] = True
                n_alive += 1
                # control at the current state; carried from the end of one step to stage 1 of the next
                e2q = v[q] - ref[0, 1]
                u_cur[q] = sampled_control(e2q + G[i, 2] * (x[q] - ref[0, 0]), e2q, laws[i], G[i, 0], G[i, 1], G[i, 2],
                                           G[i, 3], G[i, 4], G[i, 5])  # fmt: skip
        for n in range(n0, n1):
            if n_alive == 0:
                break
            j = 2 * (n - n0)
            xd1, vd1, xd2, vd2 = ref[j + 1, 0], ref[j + 1, 1], ref[j + 2, 0], ref[j + 2, 1]
            sample = zoh > 0 and n % zoh == 0  # a sampled controller samples at this step
            resample = zoh == 0 or (n + 1) % zoh == 0  # the next state's u is the law's, not the held one
            in_tail = n + 1 >= tail_step
            record = (n + 1) % stride == 0
            # stage 1 (t_n): the friction at the state was computed at the end of the step before
            for q in range(m):
                if alive[q]:
                    i = i0 + q
                    if zoh > 0:
                        if sample:
                            u_hold[q] = u_cur[q]
                        u1 = u_hold[q]
                    else:
                        u1 = u_cur[q]
                    a1[q] = (u1 - fr[q] - P[i, 5]) / P[i, 0]
                    x2[q] = x[q] + half * v[q]
                    v2[q] = v[q] + half * a1[q]
            # stage 2 (t_n + h/2)
            for q in range(m):
                if alive[q]:
                    i = i0 + q
                    TL = P[i, 5]
                    if zoh > 0:
                        u2 = u_hold[q]
                    else:
                        u2 = smc_control((v2[q] - vd1) + G[i, 2] * (x2[q] - xd1), laws[i], G[i, 0], G[i, 1], G[i, 3])
                    F = _friction(mode, v2[q], u2 - TL, P[i, 1], P[i, 2], P[i, 3], P[i, 4], bands[i])
                    a2[q] = (u2 - F - TL) / P[i, 0]
                    x3[q] = x[q] + half * v2[q]
                    v3[q] = v[q] + half * a2[q]
            # stage 3 (t_n + h/2)
            for q in range(m):
                if alive[q]:
                    i = i0 + q
                    TL = P[i, 5]
                    if zoh > 0:
                        u3 = u_hold[q]
                    else:
                        u3 = smc_control((v3[q] - vd1) + G[i, 2] * (x3[q] - xd1), laws[i], G[i, 0], G[i, 1], G[i, 3])
                    F = _friction(mode, v3[q], u3 - TL, P[i, 1], P[i, 2], P[i, 3], P[i, 4], bands[i])
                    a3[q] = (u3 - F - TL) / P[i, 0]
            # stage 4 (t_n + h) and the update
            for q in range(m):
                if alive[q]:
                    i = i0 + q
                    J, Fs, Fc, vsb, sig, TL = P[i, 0], P[i, 1], P[i, 2], P[i, 3], P[i, 4], P[i, 5]
                    law, k, gam, lam, umax = laws[i], G[i, 0], G[i, 1], G[i, 2], G[i, 3]
                    x4 = x[q] + h * v3[q]
                    v4 = v[q] + h * a3[q]
                    if zoh > 0:
                        u4 = u_hold[q]
                    else:
                        u4 = smc_control((v4 - vd2) + lam * (x4 - xd2), law, k, gam, umax)
                    a4 = (u4 - _friction(mode, v4, u4 - TL, Fs, Fc, vsb, sig, bands[i]) - TL) / J
                    xn = x[q] + sixth * (v[q] + 2.0 * v2[q] + 2.0 * v3[q] + v4)
                    vn = v[q] + sixth * (a1[q] + 2.0 * a2[q] + 2.0 * a3[q] + a4)
                    x[q] = xn
                    v[q] = vn
                    if not (math.isfinite(xn) and math.isfinite(vn) and abs(vn) < V_LIMIT):
                        fail[i] = n + 1
                        alive[q] = False
                        n_alive -= 1
                        continue
                    # the new state at t_{n+1}: statistics, recording, and stage 1's friction of the next step
                    e1 = xn - xd2
                    e2 = vn - vd2
                    s = e2 + lam * e1
                    u_cur[q] = sampled_control(s, e2, law, k, gam, lam, umax, G[i, 4], G[i, 5])
                    u = u_cur[q] if resample else u_hold[q]
                    accumulate(stats[i], e1, e2, s, u, u_prev[q], in_tail)
                    u_prev[q] = u
                    # the control of stage 1 of the next step is this u (held or not), so is its friction
                    fr[q] = _friction(mode, vn, u - TL, Fs, Fc, vsb, sig, bands[i])
                    if record:
                        r = (n + 1) // stride
                        if r < rec_x.shape[1]:
                            rec_x[i, r] = xn
                            rec_v[i, r] = vn
                            rec_u[i, r] = u
                            rec_f[i, r] = fr[q]
        for q in range(m):
            i = i0 + q
            xs[i] = x[q]
            vs_[i] = v[q]
            uh[i] = u_hold[q]
            ulast[i] = u_prev[q]
            f1[i] = fr[q]


def _renamed(fn: types.FunctionType, name: str) -> types.FunctionType:
    """``fn`` under another name: numba's cache keys compiled code by the function's name and
    signature, not by its options, so a serial and a parallel build of one function need two names."""
    copy = types.FunctionType(fn.__code__, fn.__globals__, name, fn.__defaults__, fn.__closure__)
    copy.__qualname__ = name
    return copy


#: The same kernel compiled without threads, for a batch that fills one block of lanes.
_rk4_chunk_serial = njit(cache=True)(_renamed(_rk4_chunk.py_func, "_rk4_chunk_serial"))


class ReferenceChunks:
    """A batch's reference, chunk by chunk on the RK4 half-step grid ``(2 n0 + j) h / 2``, and its (x_d, v_d) at the
    recorded steps, read off the same tables (``(2 n) (h / 2)`` is ``n h`` exactly). Both ODE kernels, the
    sliding-mode batch and the PID baseline, step through it.

    Args:
        signal: the reference (Eq. 29 goes through its compiled table, as it always has).
        h: the step, s.
        n_steps: the steps of the run.
        stride: record every ``stride``-th step.
        n_rec: the recorded samples (``n_steps // stride + 1``).

    Attributes:
        start: ``(x_d(0), v_d(0))``.
        recorded: (n_rec, 2) ``(x_d, v_d)`` at the recorded steps, filled as the chunks are taken.
    """

    def __init__(self, signal: Reference, h: float, n_steps: int, stride: int, n_rec: int) -> None:
        paper = isinstance(signal, PaperReference)
        if not paper:
            signal.covers(n_steps * h)
        self.signal = None if paper else signal
        self.start = (reference(0.0)[:2]) if paper else tuple(float(v) for v in signal.evaluate(0.0)[:2])
        self.h, self.n_steps, self.stride = h, n_steps, stride
        self.recorded = np.empty((n_rec, 2))
        self.recorded[0] = self.start
        self._table = np.empty((2 * CHUNK + 1, 2))

    def __iter__(self) -> Iterator[tuple[int, int, NDArray[np.float64]]]:
        """``(n0, n1, table)`` per chunk: steps n0..n1 and their (2 (n1 - n0) + 1, 2) table (one buffer, reused)."""
        h, st, ref = self.h, self.stride, self._table
        for n0 in range(0, self.n_steps, CHUNK):
            n1 = min(n0 + CHUNK, self.n_steps)
            if self.signal is None:
                reference_table(2 * n0, 2 * (n1 - n0) + 1, 0.5 * h, ref)
            else:
                ref[: 2 * (n1 - n0) + 1] = self.signal.table(n0, n1 - n0, h)
            recorded = np.arange((n0 // st + 1) * st, n1 + 1, st)
            self.recorded[recorded // st] = ref[2 * (recorded - n0)]
            yield n0, n1, ref

    def columns(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(x_d, v_d)`` at the recorded steps, as a trajectory takes them."""
        return self.recorded[:, 0], self.recorded[:, 1]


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
    chunks = ReferenceChunks(shared_reference(b.scenarios), h, n_steps, b.stride, b.n_rec)
    xd0, vd0 = chunks.start
    e1, e2 = xs - xd0, vs - vd0
    s = e2 + G[:, 2] * e1
    u0 = np.array([sampled_control(s[i], e2[i], laws[i], *G[i, :2], *G[i, 2:]) for i in range(N)])
    F0 = np.array([_friction(mode, vs[i], u0[i] - P[i, 5], *P[i, 1:5], band[i]) for i in range(N)])
    for a, val in zip(rec, (xs, vs, u0, F0), strict=True):
        a[:, 0] = val
    stats = b.new_stats()
    ulast = u0.copy()
    accumulate_rows(stats, ulast, e1[None], e2[None], s[None], u0[None], 0, b.tail_step)
    uh = u0.copy()
    f1 = F0.copy()
    fail = np.full(N, -1, dtype=np.int64)

    kernel = _rk4_chunk if N > LANES else _rk4_chunk_serial  # one block of lanes: no threads to start
    t_start = time.perf_counter()
    for n0, n1, ref in chunks:
        kernel(
            xs, vs, uh, ulast, f1, stats, fail, P, laws, G, ref, n0, n1, h, b.stride, b.zoh, b.tail_step, mode, band,
            *rec,
        )  # fmt: skip
        if (fail >= 0).any():
            i = int(np.flatnonzero(fail >= 0)[0])
            raise b.diverged(i, int(fail[i]), float(xs[i]), float(vs[i]), last_finite=False)
        if progress is not None:
            progress(n1 / n_steps)
    wall = time.perf_counter() - t_start
    return b.trajectory(rec, stats, engine="ode", wall_s=wall, reference=chunks.columns())
