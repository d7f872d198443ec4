"""Metrics of a trajectory: maxima, tail maxima, reaching time, total variation of u.

Maxima and TV(u) come from the engine's per-step statistics (exact even when the
recording is decimated); times come from the recorded samples.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from smc_mujoco.sim.trajectory import Trajectory


def reaching_time(traj: Trajectory, delta: float) -> NDArray[np.float64]:
    """First recorded time at which |s| <= delta, per plant, s (NaN if never).

    Args:
        traj: the trajectory.
        delta: the boundary layer, rad/s (> 0).

    Returns:
        (N,) times.
    """
    inside = np.abs(traj.s) <= delta
    first = np.argmax(inside, axis=1)
    out = traj.t[first].astype(np.float64)
    out[~inside.any(axis=1)] = np.nan
    return out


def settling_time(traj: Trajectory, tol_e1: float) -> NDArray[np.float64]:
    """Time after which |e1| stays <= tol_e1 until the end of the record, per plant, s (NaN if never)."""
    out = np.full(traj.n_plants, np.nan)
    for i in range(traj.n_plants):
        outside = np.flatnonzero(np.abs(traj.e1[i]) > tol_e1)
        if outside.size == 0:
            out[i] = traj.t[0]
        elif outside[-1] + 1 < traj.t.size:
            out[i] = traj.t[outside[-1] + 1]
    return out


def summary(traj: Trajectory, i: int = 0, *, delta: float | None = None) -> dict[str, float | int | str | None]:
    """The scalar metrics of plant ``i`` as a flat dict (the ``simulate --json`` fields).

    Args:
        traj: the simulated batch.
        i: the plant's row in ``traj``.
        delta: the boundary layer, rad/s; with it the result adds ``reaching_time``, the first time
            |s| <= delta (None: left out).
    """
    st = {k: float(v[i]) for k, v in traj.stats.items()}

    def num(x: float) -> float | None:
        return x if math.isfinite(x) else None

    out: dict[str, float | int | str | None] = {
        "scenario": traj.names[i],
        "engine": traj.engine,
        "friction": traj.friction_mode,
        "dt": traj.dt,
        "duration": traj.duration,
        "steps": traj.steps,
        "max_abs_e1": st["max_abs_e1"],
        "max_abs_e2": st["max_abs_e2"],
        "max_abs_s": st["max_abs_s"],
        "max_abs_u": st["max_abs_u"],
        "tail_from": traj.tail_from,
        "tail_max_abs_e1": num(st["tail_max_abs_e1"]),
        "tail_max_abs_e2": num(st["tail_max_abs_e2"]),
        "tail_max_abs_s": num(st["tail_max_abs_s"]),
        "tail_max_abs_u": num(st["tail_max_abs_u"]),
        "tv_u_per_s": st["tv_u"] / traj.duration,
        "wall_s": traj.wall_s,
    }
    if delta is not None:
        out["delta"] = delta
        out["reaching_time"] = num(float(reaching_time(traj.plant(i), delta)[0]))
    return out
