"""Measurements on recorded trajectories that the claims need and :mod:`smc_mujoco.sim.metrics` does not give.

Each function works on rows of a batch and returns one number per row.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from smc_mujoco.servo.reference import PERIOD
from smc_mujoco.servo.scenario import Scenario
from smc_mujoco.sim.metrics import settling_time
from smc_mujoco.sim.trajectory import Trajectory
from smc_mujoco.theory.sets import EXIT_TOL, ErrorSet, sets_for

if TYPE_CHECKING:
    from smc_mujoco.studies.ledger.runs import BoxBatch


def set_of(sc: Scenario, name: str) -> ErrorSet:
    """The set ``name`` (Theta, Gamma, Delta, Omega) of scenario ``sc``."""
    return next(s for s in sets_for(sc) if s.name == name)


def rows_of(batch: BoxBatch, names: Sequence[str]) -> NDArray[np.intp]:
    """The box rows of every scenario in ``names``, scenario by scenario."""
    return np.concatenate([batch.rows(n) for n in names])


def stats_of(tr: Trajectory, rows: Sequence[int] | NDArray[np.intp]) -> dict[str, NDArray[np.float64]]:
    """The per-step statistics of ``rows`` only."""
    return {k: v[rows] for k, v in tr.stats.items()}


def period_samples(traj: Trajectory) -> int:
    """Recorded samples per reference period."""
    return round(PERIOD / (traj.dt * traj.stride))


def periodicity(
    traj: Trajectory, rows: NDArray[np.intp] | Sequence[int], period: float = PERIOD
) -> NDArray[np.float64]:
    """max|e(t) - e(t - P)| over the last period P over the orbit's amplitude, the larger of e1 and e2.

    Args:
        traj: the batch.
        rows: the rows to measure.
        period: the reference's period P, s (default: Eq. 29's, 1 s).

    Returns:
        (len(rows),) dimensionless; NaN where the samples do not divide the period or fewer than two
        periods are recorded.
    """
    step = traj.dt * traj.stride
    P = round(period / step)
    if abs(P * step - period) > 1e-9 * period or traj.t.size < 2 * P + 1:
        return np.full(len(rows), np.nan)
    out = []
    for e in (traj.e1[rows], traj.e2[rows]):
        last, prev = e[:, -P:], e[:, -2 * P : -P]
        amp = np.abs(last).max(axis=1)
        out.append(np.abs(last - prev).max(axis=1) / np.where(amp > 0, amp, 1.0))
    return np.maximum(out[0], out[1])


def last_period_margin(
    traj: Trajectory, rows: NDArray[np.intp] | Sequence[int], where: ErrorSet
) -> NDArray[np.float64]:
    """The smallest margin of set ``where`` over the last recorded period, per row (fraction of the half-width)."""
    P = period_samples(traj)
    return where.margin(traj.e1[rows, -P:], traj.e2[rows, -P:]).min(axis=1)


def monotone_until_reaching(traj: Trajectory, rows: Sequence[int], s0_sign: float) -> NDArray[np.bool_]:
    """|s| strictly decreasing at every recorded sample until it reaches the chatter band (Eq. 7-9), per row.

    The discrete sgn law crosses s = 0 between samples and chatters about it, so "reaching" is the first
    sample with ``s sgn(s0) <= band``, the band being the run's exact tail max |s| (t >= tail_from).

    Args:
        traj: the batch.
        rows: the rows to check.
        s0_sign: the sign of s(0), +1 or -1.

    Returns:
        (len(rows),) booleans.
    """
    res = []
    for r in rows:
        band = float(traj.stats["tail_max_abs_s"][r])
        band = band if math.isfinite(band) else 0.0
        s = traj.s[r] * s0_sign
        hit = np.flatnonzero(s <= band)
        end = int(hit[0]) if hit.size else s.size
        res.append(bool(end >= 1 and np.all(np.diff(s[:end]) < 0)))
    return np.array(res)


def entry_and_stay(
    traj: Trajectory, rows: NDArray[np.intp] | Sequence[int], where: ErrorSet
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """First recorded entry into the closure of ``where`` (up to EXIT_TOL), and whether no recorded exit follows.

    Args:
        traj: the batch.
        rows: the rows to check.
        where: the set.

    Returns:
        (len(rows),) entry times, s (NaN if never entered), and (len(rows),) booleans.
    """
    m = where.margin(traj.e1[rows], traj.e2[rows]) >= -EXIT_TOL
    entered = m.any(axis=1)
    first = np.argmax(m, axis=1)
    stays = np.array([bool(entered[j] and m[j, first[j] :].all()) for j in range(len(rows))])
    return np.where(entered, traj.t[first], np.nan), stays


def tracking_times(
    traj: Trajectory, rows: NDArray[np.intp] | Sequence[int], e1_tol: float, e2_tol: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Times after which |e1| <= e1_tol and |e2| <= e2_tol hold until the end of the record, per row (NaN if never).

    Both are :func:`smc_mujoco.sim.metrics.settling_time` of their error (the first recorded sample after
    the last one outside; t[0] if never outside).

    Args:
        traj: the batch.
        rows: the rows to measure.
        e1_tol: band on |e1|, rad.
        e2_tol: band on |e2|, rad/s.

    Returns:
        (len(rows),) e1 times and (len(rows),) e2 times, s.
    """
    t1 = settling_time(traj, e1_tol, "e1")[rows]
    t2 = settling_time(traj, e2_tol, "e2")[rows]
    return t1, t2


def theta_margins(
    tr: Trajectory, rows: Sequence[int] | NDArray[np.intp], thetas: Sequence[ErrorSet]
) -> tuple[NDArray[np.float64], NDArray[np.float64], list[dict[str, Any]]]:
    """Claim 5 per row: how close the run comes to Θ's three bounds (Eq. 7-12), and its margin.

    Args:
        tr: the batch.
        rows: the rows to check.
        thetas: each row's Θ (from its own e(0)).

    Returns:
        (len(rows),) margins (``1 - ratio + EXIT_TOL``, -1 if |s| is not monotone before reaching),
        (len(rows),) ratios (the largest of max|s| / |s(0)|, max|e1| / Eq. 10's bound, max|e2| / Eq. 12's
        bound, dimensionless) and one dict of numbers per row.
    """
    margins, ratios, vals = [], [], []
    for r, th in zip(rows, thetas, strict=True):
        s0 = abs(th.s_hi - th.s_lo)
        st = {k: float(v[r]) for k, v in tr.stats.items()}
        ratio = max(st["max_abs_s"] / s0, st["max_abs_e1"] / th.e1_max, st["max_abs_e2"] / th.e2_max_eq12)
        mono = bool(monotone_until_reaching(tr, [r], 1.0 if th.s_hi > 0 else -1.0)[0])
        margins.append(1 - ratio + EXIT_TOL if mono else -1.0)
        ratios.append(ratio)
        vals.append(
            {
                "max_abs_s": st["max_abs_s"], "s0": s0, "max_abs_e1": st["max_abs_e1"], "e1_bound_eq10": th.e1_max,
                "max_abs_e2": st["max_abs_e2"], "e2_bound_eq12": th.e2_max_eq12, "e2_bound_geometric": th.e2_max,
                "margin_e2_geometric": (th.e2_max - st["max_abs_e2"]) / th.e2_max, "monotone_until_reaching": mono,
                "chatter_after_reaching": st["tail_max_abs_s"],
            }
        )  # fmt: skip
    return np.array(margins), np.array(ratios), vals
