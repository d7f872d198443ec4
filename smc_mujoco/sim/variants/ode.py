"""The analytic engine of a plant variant: fixed-step RK4 of the extended state, compiled with numba.

The same step rule as :mod:`smc_mujoco.sim.ode`: the controller at every RK4 stage (continuous)
or sampled at the start of each controller period and held (zero-order hold), the reference on the
half-step grid. With the variant's defaults the arithmetic is the paper kernel's, operation for
operation, so the reductions give its bits (``tests/test_variants.py``). The step is the paper
engine's rule, shortened where the variant adds a faster mode (:func:`~smc_mujoco.sim.variants.packing.fast_rate`).

Several plants that share a time grid and a reference run as one batch: one compiled call steps them
all, a plant per thread (``prange``), each plant through :func:`_run` as it runs alone, so its bits do
not depend on its batch or the thread count; a batch of one runs :func:`_run` without threads.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit, prange
from numpy.typing import NDArray

from smc_mujoco.errors import SimulationError, UsageError
from smc_mujoco.servo.reference import desired_at, reference_grid
from smc_mujoco.servo.reference import reference_table as paper_table
from smc_mujoco.servo.references import PaperReference
from smc_mujoco.servo.scenario import Scenario, shared_reference
from smc_mujoco.sim.batch import V_LIMIT, Batch, accumulate_rows, prepare
from smc_mujoco.sim.trajectory import Trajectory
from smc_mujoco.sim.variants import kernels as kn
from smc_mujoco.sim.variants.packing import Packed, pack, variant_dt
from smc_mujoco.sim.variants.variant import Variant

#: Every step's records of one batch call at most, bytes: a Monte Carlo chunk of thousands of plants runs in
#: calls of this size (each a plant per thread), which bounds the call's buffer and the wait for Ctrl-C.
BATCH_BYTES = 1 << 26


@njit(cache=True)
def _measured(y, flags):
    """The angle and velocity the controller measures: the motor's (collocated) or the load's."""
    if flags[kn.F_COLLOC]:
        return y[kn.X_M], y[kn.V_M]
    return y[kn.X_L], y[kn.V_L]


@njit(cache=True)
def _stage(y, xd, vd, u_hold, p, flags, out):
    """Derivative of the state at one RK4 stage into ``out``; returns the demand u and the friction F."""
    law = flags[kn.F_LAW]
    xc, vc = _measured(y, flags)
    wdot = 0.0
    if flags[kn.F_SAMPLED]:
        u = u_hold
    else:
        s = (vc - vd) + p[kn.P_LAM] * (xc - xd)
        u = kn.law_u(s, y[kn.W_I], p, law)
        if law == kn.STW:
            wdot = -p[kn.P_K2] * np.sign(s)
    N = p[kn.P_N]
    if flags[kn.F_LAG]:
        T = N * y[kn.T_M]
        out[kn.T_M] = (u / N - y[kn.T_M]) / p[kn.P_TAU]  # the electrical state of Eq. 1
    else:
        T = N * (u / N)
        out[kn.T_M] = 0.0
    v = y[kn.V_L]
    zdot = 0.0
    if flags[kn.F_LUGRE]:
        zdot = kn.bristle_rate(v, y[kn.Z_B], p)
    F = kn.friction(v, y[kn.Z_B], zdot, p, flags[kn.F_LUGRE])
    TL = p[kn.P_TL]
    if p[kn.P_MGL] != 0.0:  # without gravity, + 0 sin x would add nothing but a sine per stage
        TL = TL + p[kn.P_MGL] * math.sin(y[kn.X_L])
    out[kn.X_L] = v
    if flags[kn.F_RIGID]:
        out[kn.V_L] = (T - F - TL) / p[kn.P_JL]  # Eq. 26
        out[kn.X_M] = 0.0
        out[kn.V_M] = 0.0
    else:
        tau_s = p[kn.P_K] * (y[kn.X_M] - y[kn.X_L]) + p[kn.P_D] * (y[kn.V_M] - y[kn.V_L])
        out[kn.X_M] = y[kn.V_M]
        out[kn.V_M] = (T - tau_s) / p[kn.P_JM]
        out[kn.V_L] = (tau_s - F - TL) / p[kn.P_JL]
    out[kn.Z_B] = zdot
    out[kn.W_I] = wdot
    return u, F


@njit(cache=True)
def _run(y, p, flags, sp, noise, h, n_steps, zoh, ref, rec_x, rec_v, rec_u, rec_f):  # noqa: PLR0913 - numba kernel: flat scalars and arrays are its calling convention
    """Step one plant ``n_steps`` times; records (n_steps + 1,) the load's x, v, the demand u and F at each
    step's state. ``ref``: the reference's (x_d, v_d) on the half-step grid, (2 n_steps + 1, 2), or (0, 2) for
    Eq. 29. Returns the first bad step (-1: none)."""
    half = 0.5 * h
    sixth = h / 6.0
    n_s = kn.N_STATE  # a compile-time trip count: the stage loops unroll
    k1 = np.empty(n_s)
    k2 = np.empty(n_s)
    k3 = np.empty(n_s)
    k4 = np.empty(n_s)
    y2 = np.empty(n_s)
    ss = np.zeros(3)
    buf = np.zeros(int(sp[kn.S_DELAY]) + 1)
    u_hold = 0.0
    law = flags[kn.F_LAW]
    for n in range(n_steps + 1):
        xd1, vd1 = desired_at(2 * n, half, ref)
        if flags[kn.F_SAMPLED] and n % zoh == 0:
            xc, vc = _measured(y, flags)
            u_hold = kn.sample_control(xc, vc, xd1, vd1, n // zoh, ss, buf, noise, sp, p, law)
        u1, F1 = _stage(y, xd1, vd1, u_hold, p, flags, k1)
        rec_x[n] = y[kn.X_L]
        rec_v[n] = y[kn.V_L]
        rec_u[n] = u1
        rec_f[n] = F1
        if n == n_steps:
            break
        xd2, vd2 = desired_at(2 * n + 1, half, ref)
        xd4, vd4 = desired_at(2 * n + 2, half, ref)
        for j in range(n_s):
            y2[j] = y[j] + half * k1[j]
        _stage(y2, xd2, vd2, u_hold, p, flags, k2)
        for j in range(n_s):
            y2[j] = y[j] + half * k2[j]
        _stage(y2, xd2, vd2, u_hold, p, flags, k3)
        for j in range(n_s):
            y2[j] = y[j] + h * k3[j]
        _stage(y2, xd4, vd4, u_hold, p, flags, k4)
        for j in range(n_s):
            y[j] = y[j] + sixth * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
        if not (math.isfinite(y[kn.X_L]) and math.isfinite(y[kn.V_L]) and abs(y[kn.V_L]) < V_LIMIT
                and math.isfinite(y[kn.V_M]) and math.isfinite(y[kn.T_M]) and math.isfinite(y[kn.Z_B])):  # fmt: skip
            return n + 1
    return -1


@njit(cache=True, parallel=True)
def _run_batch(Y, P, FL, SP, NOISE, h, n_steps, zoh, ref, rec, bad):  # noqa: PLR0913 - numba kernel: flat scalars and arrays are its calling convention
    """:func:`_run` of every plant of a batch, the plants spread over threads; row i of each 2-D array is plant i's.

    Args:
        Y: (N, N_STATE) initial states, stepped in place.
        P: (N, N_PARAMS) parameters; FL: (N, N_FLAGS) flags; SP: (N, N_SENSOR) sensor parameters.
        NOISE: (N, n_samples + 1) angle noise per controller sample, rad.
        h, n_steps, zoh, ref: the batch's step (s), steps, steps per sample and reference table (:func:`_run`).
        rec: (4, N, n_steps + 1) each plant's records x, v, u, F, written.
        bad: (N,) int64 each plant's first bad step (-1: none), written.
    """
    for i in prange(Y.shape[0]):
        bad[i] = _run(Y[i], P[i], FL[i], SP[i], NOISE[i], h, n_steps, zoh, ref, rec[0, i], rec[1, i], rec[2, i],
                      rec[3, i])  # fmt: skip


def reference_table(b: Batch) -> NDArray[np.float64]:
    """The batch's reference on the half-step grid, (2 n_steps + 1, 2); (0, 2) for Eq. 29 (evaluated in the kernels)."""
    signal = shared_reference(b.scenarios)
    if isinstance(signal, PaperReference):
        return np.zeros((0, 2))
    signal.covers(b.n_steps * b.dt)
    return np.ascontiguousarray(signal.table(0, b.n_steps, b.dt))


def finish(b: Batch, rec: list[NDArray[np.float64]], *, engine: str, wall_s: float,
           ref: NDArray[np.float64]) -> Trajectory:  # fmt: skip
    """The :class:`Trajectory` of one plant from its per-step records x, v, u, F, each (n_steps + 1,).

    The statistics are every step's (:func:`~smc_mujoco.sim.batch.accumulate_rows`) on the load's errors;
    ``ref`` is :func:`reference_table`'s.
    """
    n = np.arange(b.n_steps + 1)
    if ref.shape[0]:
        xd, vd = ref[2 * n, 0].copy(), ref[2 * n, 1].copy()
    else:
        xd, vd = reference_grid((2 * n) * (0.5 * b.dt))
    e1 = (rec[0] - xd)[:, None]
    e2 = (rec[1] - vd)[:, None]
    s = e2 + b.G[0, 2] * e1
    stats = b.new_stats()
    u = rec[2][:, None]
    accumulate_rows(stats, u[0].copy(), e1, e2, s, u, 0, b.tail_step)
    keep = slice(None, None, b.stride)
    return b.trajectory([r[keep][None, :] for r in rec], stats, engine=engine, wall_s=wall_s,
                        reference=(xd[keep], vd[keep]))  # fmt: skip


def simulate(
    scenario: Scenario | Sequence[Scenario],
    variant: Variant,
    *,
    dt: float | None = None,
    duration: float | None = None,
    stride: int = 1,
    tail_from: float = 1.0,
) -> Trajectory:
    """Simulate scenarios under a plant variant with fixed-step RK4 (the ODE engine).

    Args:
        scenario: one scenario or several (run as batches, :func:`simulate_each`; stacked in this order).
        variant: the plant variant.
        dt: step, s; None for :func:`~smc_mujoco.sim.variants.packing.variant_dt`.
        duration: horizon, s; None for the scenarios' own.
        stride: record every ``stride``-th step (statistics use every step).
        tail_from: start of the tail window of the ``tail_*`` statistics, s.

    Returns:
        a :class:`Trajectory` of the load (x, v), the demand u and the friction at the load.

    Raises:
        UsageError: bad options, sensor effects without a sampled controller, or several scenarios on
            different time grids.
        SimulationError: a state that stopped being finite or passed V_LIMIT.
    """
    many = [scenario] if isinstance(scenario, Scenario) else list(scenario)
    return stack(simulate_each(many, variant, dt=dt, duration=duration, stride=stride, tail_from=tail_from))


def simulate_each(
    scenarios: Sequence[Scenario],
    variant: Variant,
    *,
    dt: float | None = None,
    duration: float | None = None,
    stride: int = 1,
    tail_from: float = 1.0,
) -> list[Trajectory]:
    """Each scenario under a plant variant, its own trajectory; the plants that share a time grid and a reference
    run as one batch (one compiled call, a plant per thread), each with the bits of its run alone.

    Args:
        scenarios: the plants (each prepared on its own, as :func:`simulate` of one would).
        variant: the plant variant.
        dt: step, s; None for :func:`~smc_mujoco.sim.variants.packing.variant_dt`.
        duration: horizon, s; None for each scenario's own.
        stride: record every ``stride``-th step (statistics use every step).
        tail_from: start of the tail window of the ``tail_*`` statistics, s.

    Returns:
        one single-plant :class:`Trajectory` per scenario, in order (their grids may differ).

    Raises:
        UsageError: bad options, or sensor effects without a sampled controller.
        SimulationError: a state that stopped being finite or passed V_LIMIT, for the first such plant in order.
    """
    plants = [_prepared(sc, variant, dt, duration, stride, tail_from) for sc in scenarios]
    out: dict[int, Trajectory | SimulationError] = {}
    for members in _batches(plants):
        out.update(zip(members, _run_batch_of([plants[i] for i in members]), strict=True))
    for i in range(len(plants)):
        if isinstance(out[i], SimulationError):
            raise out[i]
    return [out[i] for i in range(len(plants)) if isinstance(out[i], Trajectory)]


@dataclass(frozen=True)
class _Plant:
    """One prepared plant: its batch of one, its packed arrays and its reference table (:func:`reference_table`)."""

    b: Batch
    pk: Packed
    ref: NDArray[np.float64]


def _prepared(sc: Scenario, var: Variant, dt: float | None, duration: float | None, stride: int,
              tail_from: float) -> _Plant:  # fmt: skip
    """``sc`` prepared and packed as its run alone prepares it."""
    b = prepare(sc, friction="callback", modes=("callback",), dt=variant_dt(sc, var, dt, duration),
                duration=duration, stride=stride, tail_from=tail_from, stick_band=None)  # fmt: skip
    return _Plant(b=b, pk=pack(sc, var, b), ref=reference_table(b))


def _batches(plants: list[_Plant]) -> list[list[int]]:
    """The plants' indices grouped into batches that share the step, the steps, the controller period and the
    reference (the kernel's common arguments), each batch in order and its records within :data:`BATCH_BYTES`."""
    out: list[list[int]] = []
    for i, pl in enumerate(plants):
        most = max(1, BATCH_BYTES // (4 * 8 * (pl.b.n_steps + 1)))  # x, v, u, F at every step
        grid = (pl.b.dt, pl.b.n_steps, pl.b.zoh)
        for members in out:
            first = plants[members[0]].b
            if (
                len(members) < most
                and (first.dt, first.n_steps, first.zoh) == grid
                and np.array_equal(plants[members[0]].ref, pl.ref)
            ):
                members.append(i)
                break
        else:
            out.append([i])
    return out


def _run_batch_of(plants: list[_Plant]) -> list[Trajectory | SimulationError]:
    """Step one batch (plants on one grid): each plant's trajectory, or its error where it diverged. A batch of
    one runs :func:`_run` without threads; a larger one evaluates Eq. 29 once into a table for all
    (:func:`paper_table`: the bits of the kernel's own evaluation)."""
    b0, n = plants[0].b, len(plants)
    ref = plants[0].ref
    if n > 1 and ref.shape[0] == 0:
        ref = np.empty((2 * b0.n_steps + 1, 2))
        paper_table(0, 2 * b0.n_steps + 1, 0.5 * b0.dt, ref)
    rec = np.empty((4, n, b0.n_steps + 1))
    bad = np.full(n, -1, dtype=np.int64)
    zoh = max(b0.zoh, 1)
    t0 = time.perf_counter()
    if n == 1:
        pk = plants[0].pk
        bad[0] = _run(pk.y0.copy(), pk.p, pk.flags, pk.sp, pk.noise, b0.dt, b0.n_steps, zoh, ref, *rec[:, 0])
    else:
        rows = [np.stack([getattr(pl.pk, f) for pl in plants]) for f in ("y0", "p", "flags", "sp", "noise")]
        _run_batch(*rows, b0.dt, b0.n_steps, zoh, ref, rec, bad)
    wall = (time.perf_counter() - t0) / n
    # each plant's records in a block of its own: a trajectory kept (a sweep keeps its nominal's) holds no other's
    return [finish(pl.b, list(rec[:, q].copy()), engine="ode", wall_s=wall, ref=ref) if bad[q] < 0 else
            pl.b.diverged(0, int(bad[q]), float(rec[0, q, bad[q] - 1]), float(rec[1, q, bad[q] - 1]), last_finite=True)
            for q, pl in enumerate(plants)]  # fmt: skip


def stack(trajs: Sequence[Trajectory]) -> Trajectory:
    """One trajectory of several single-plant trajectories on the same time grid (plants stacked in order).

    Raises:
        UsageError: trajectories on different time grids.
    """
    import dataclasses

    first = trajs[0]
    if len(trajs) == 1:
        return first
    if any(t.t.shape != first.t.shape or t.dt != first.dt for t in trajs):
        raise UsageError("these scenarios have different steps or horizons; simulate them separately")
    return dataclasses.replace(
        first,
        x=np.vstack([t.x for t in trajs]), v=np.vstack([t.v for t in trajs]), u=np.vstack([t.u for t in trajs]),
        friction=np.vstack([t.friction for t in trajs]), lam=np.concatenate([t.lam for t in trajs]),
        stats={k: np.concatenate([t.stats[k] for t in trajs]) for k in first.stats},
        names=tuple(n for t in trajs for n in t.names), wall_s=sum(t.wall_s for t in trajs),
        reference=(first.xd, first.vd),
    )  # fmt: skip
