"""Metrics of a trajectory: maxima, tail maxima, reaching time, total variation of u.

Maxima and TV(u) come from the engine's per-step statistics (exact even when the
recording is decimated); times come from the recorded samples.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from smc_mujoco.errors import require_choice
from smc_mujoco.sim.trajectory import Trajectory

#: The recorded errors :func:`settling_time` measures.
SETTLING_SIGNALS: tuple[str, ...] = ("e1", "e2", "s")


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


def settling_time(traj: Trajectory, tol: float, signal: str = "e1") -> NDArray[np.float64]:
    """Time after which |signal| stays <= tol until the end of the record, per plant, s (NaN if never).

    The time is the first recorded sample after the last one outside the band (t[0] if never outside).

    Args:
        traj: the trajectory.
        tol: the band on |signal|, in the signal's unit (rad for e1, rad/s for e2 and s).
        signal: the recorded error it measures: "e1", "e2" or "s".

    Returns:
        (N,) times.
    """
    require_choice("signal", signal, SETTLING_SIGNALS)
    outside = np.abs(getattr(traj, signal)) > tol
    last = outside.shape[1] - 1 - np.argmax(outside[:, ::-1], axis=1)
    out = np.where(outside.any(axis=1), traj.t[np.minimum(last + 1, traj.t.size - 1)], traj.t[0])
    out[outside[:, -1]] = np.nan  # still outside at the end: never settles
    return out.astype(np.float64)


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
