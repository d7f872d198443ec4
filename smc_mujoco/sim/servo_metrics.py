"""The usual servo metrics of a step or a move, per move, and their bounds ([metrics] of an experiment file).

For each move of the reference (:meth:`smc_mujoco.servo.moves.PiecewiseReference.moves`: from ``x_from`` to
``x_to`` over ``[start, end]``, then a dwell to ``hold_until``) and one plant's recorded samples:

* ``rise_time``: from the first time the position x covers 10 % of the distance to the first time it covers
  90 % (crossing times interpolated linearly between samples), s; looked for in ``[start, hold_until)``.
* ``settling_time_2`` / ``settling_time_5``: time after the move's end from which ``|x - x_to|`` stays within
  2 % / 5 % of ``|distance|`` until the end of the dwell, s (0: inside from the end on; None: still outside at
  the dwell's last sample). Resolution: one recorded sample.
* ``overshoot_pct``: the largest excursion of x past x_to in the move's direction, in % of ``|distance|``
  (0 when it never passes it), over ``[start, hold_until)``.
* ``steady_state_error``: mean |e1| over the last :data:`STEADY_FRACTION` of the dwell, rad.
* ``dwell_error``: max |e1| over the dwell ``[end, hold_until)``, rad.

The dwell of the last move ends with the run. A move the run does not reach the end of has no metrics (the
reason is given). Times are those of the recorded samples, so a decimated recording (``stride``) limits the
resolution; the engines record every step unless told otherwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

#: Fraction of a dwell, at its end, over which the steady-state error is averaged.
STEADY_FRACTION = 0.1
#: The settling bands, % of the distance.
BANDS: tuple[int, ...] = (2, 5)
#: The metrics of one move, in report order, with their units.
METRICS: dict[str, str] = {
    "rise_time": "s", "settling_time_2": "s", "settling_time_5": "s", "overshoot_pct": "%",
    "steady_state_error": "rad", "dwell_error": "rad",
}  # fmt: skip
#: The [metrics] table of an experiment file: the bound on each metric (the worst over the moves), with its comment.
METRIC_KEYS: dict[str, str] = {
    "rise_time_max": "bound on the 10-90 % rise time of every move, s (> 0)",
    "settling_time_max": "bound on the 2 % settling time after every move's end, s (> 0)",
    "settling_time_5_max": "bound on the 5 % settling time after every move's end, s (> 0)",
    "overshoot_max": "bound on the overshoot of every move, % of its distance (>= 0)",
    "steady_state_error_max": "bound on the mean |e1| over the last 10 % of every dwell, rad (> 0)",
    "dwell_error_max": "bound on max |e1| during every dwell, rad (> 0)",
}
#: Bound key -> the metric it bounds.
BOUNDED: dict[str, str] = {
    "rise_time_max": "rise_time", "settling_time_max": "settling_time_2", "settling_time_5_max": "settling_time_5",
    "overshoot_max": "overshoot_pct", "steady_state_error_max": "steady_state_error", "dwell_error_max": "dwell_error",
}  # fmt: skip
#: Example bounds the template writes (commented out).
METRIC_EXAMPLES: dict[str, float] = {
    "rise_time_max": 0.3, "settling_time_max": 0.2, "settling_time_5_max": 0.1, "overshoot_max": 5.0,
    "steady_state_error_max": 1e-3, "dwell_error_max": 5e-3,
}  # fmt: skip


@dataclass(frozen=True)
class MetricBounds:
    """The [metrics] table: bound key (:data:`METRIC_KEYS`) -> bound, only those given.

    Attributes:
        bounds: ``((key, bound), ...)`` in :data:`METRIC_KEYS` order; units as the keys' comments say.
    """

    bounds: tuple[tuple[str, float], ...] = ()

    def as_dict(self) -> dict[str, float]:
        """Bound key -> bound."""
        return dict(self.bounds)


def parse_metric_bounds(table) -> MetricBounds | None:
    """The [metrics] table of an experiment file (None when it gives no bound).

    Args:
        table: the reader's :class:`~smc_mujoco.sim.experiment_schema.Table` of [metrics] (its checks name the key,
            the value and what is allowed: a finite number > 0, >= 0 for ``overshoot_max``).
    """
    got = tuple((k, float(table.number(k, 0.0, low=0.0, strict=k != "overshoot_max"))) for k in METRIC_KEYS
                if k in table)  # fmt: skip
    return MetricBounds(got) if got else None


def metric_rows(bounds: MetricBounds | None) -> list[tuple[str, object, bool]]:
    """The experiment writer's [metrics] rows ``(key, value, written as a comment)``: the bounds given, examples.

    Args:
        bounds: the [metrics] table (None: none given).
    """
    given = bounds.as_dict() if bounds is not None else {}
    return [(k, given.get(k, METRIC_EXAMPLES[k]), k not in given) for k in METRIC_KEYS]


def _crossing(t: NDArray[np.float64], p: NDArray[np.float64], level: float) -> float | None:
    """First time the samples ``p`` reach ``level`` (linear between samples), or None."""
    hit = np.flatnonzero(p >= level)
    if hit.size == 0:
        return None
    k = int(hit[0])
    if k == 0 or p[k] == p[k - 1]:
        return float(t[k])
    return float(t[k - 1] + (level - p[k - 1]) * (t[k] - t[k - 1]) / (p[k] - p[k - 1]))


def _settling(t: NDArray[np.float64], err: NDArray[np.float64], band: float, end: float) -> float | None:
    """Time after ``end`` from which ``err <= band`` at every sample of ``t`` (from ``end``), or None."""
    out = np.flatnonzero(err > band)
    if out.size == 0:
        return 0.0
    k = int(out[-1])
    if k == t.size - 1:
        return None
    return max(0.0, float(t[k + 1]) - end)


def move_metrics(t: NDArray[np.float64], x: NDArray[np.float64], e1: NDArray[np.float64], moves) -> list[dict]:
    """The metrics of each move (see the module docstring) of one plant's recorded samples.

    Args:
        t: (n,) sample times, s.
        x: (n,) position, rad.
        e1: (n,) tracking error x - x_d, rad.
        moves: the reference's moves (:class:`smc_mujoco.servo.moves.Move`).

    Returns:
        one dict per move: ``start``, ``end``, ``distance`` (s, s, rad), each metric of :data:`METRICS`
        (None where it is not defined) and ``why`` (why a move has none, else absent).
    """
    out = []
    t_end = float(t[-1])
    for m in moves:
        row: dict[str, object] = {"start": m.start, "end": m.end, "distance": m.distance}
        if m.end > t_end:
            why = f"the run ends at {t_end:g} s, before the move ends at {m.end:g} s"
            row.update({k: None for k in METRICS}, why=why)
            out.append(row)
            continue
        D, hold = m.distance, min(m.hold_until, t_end)
        last = (t == t_end) if hold == t_end else np.zeros_like(t, dtype=bool)  # the run's last sample ends its dwell
        span = (t >= m.start) & ((t < hold) | last)
        dwell = (t >= m.end) & ((t < hold) | last)
        ts, p = t[span], (x[span] - m.x_from) / D
        t10 = _crossing(ts, p, 0.1)
        t90 = _crossing(ts[ts >= t10], p[ts >= t10], 0.9) if t10 is not None else None
        row["rise_time"] = None if t90 is None else t90 - t10
        row["overshoot_pct"] = max(0.0, float((p.max() - 1.0) * 100.0)) if p.size else None
        err = np.abs(x[dwell] - m.x_to)
        for b in BANDS:
            row[f"settling_time_{b}"] = _settling(t[dwell], err, b / 100.0 * abs(D), m.end) if err.size else None
        td = t[dwell]
        tail = dwell & (t >= m.end + (1.0 - STEADY_FRACTION) * (hold - m.end))
        if not tail.any() and td.size:
            tail = dwell & (t == td[-1])
        row["steady_state_error"] = float(np.abs(e1[tail]).mean()) if tail.any() else None
        row["dwell_error"] = float(np.abs(e1[dwell]).max()) if dwell.any() else None
        out.append(row)
    return out


def worst(rows: list[dict], metric: str) -> tuple[float, int | None]:
    """The worst (largest) value of ``metric`` over the moves and the move's index (0-based).

    A metric that is None for a move (never reached 90 %, never settled, a move the run does not finish)
    counts as inf: no bound holds it.

    Args:
        rows: :func:`move_metrics`'s output.
        metric: one of :data:`METRICS`.
    """
    if not rows:
        return math.nan, None
    vals = [math.inf if r.get(metric) is None else float(r[metric]) for r in rows]  # type: ignore[arg-type]
    k = int(np.argmax(vals))
    return vals[k], k


def servo_metrics(traj, reference, i: int = 0) -> dict[str, object]:
    """The ``simulate`` fields of plant ``i``: its moves' metrics and the worst of each.

    Args:
        traj: the :class:`~smc_mujoco.sim.trajectory.Trajectory`.
        reference: its step or move reference (:mod:`smc_mujoco.servo.moves`).
        i: the plant's row.
    """
    rows = move_metrics(traj.t, traj.x[i], traj.e1[i], reference.moves())
    summary = {}
    for k in METRICS:
        v, at = worst(rows, k)
        summary[k] = {"value": v if math.isfinite(v) else None, "move": at}
    return {"moves": rows, "worst": summary}


def format_servo_metrics(result: dict[str, object]) -> list[str]:
    """Text lines of :func:`servo_metrics`'s output: one line per move, the units in the header.

    Args:
        result: :func:`servo_metrics`'s output.
    """

    def cell(v: object, scale: float = 1.0) -> str:
        return "-" if v is None else f"{float(v) * scale:.4g}"  # type: ignore[arg-type]

    lines = ["move  start s  distance rad  rise s  settle 2% s  settle 5% s  overshoot %  steady e1 rad  dwell e1 rad"]
    for k, r in enumerate(result["moves"]):  # type: ignore[arg-type]
        if r.get("why"):
            lines.append(f"{k + 1:<4}  {r['start']:<7.4g}  {r['distance']:<12.4g}  {r['why']}")
            continue
        lines.append(
            f"{k + 1:<4}  {r['start']:<7.4g}  {r['distance']:<12.4g}  {cell(r['rise_time']):<6}  "
            f"{cell(r['settling_time_2']):<11}  {cell(r['settling_time_5']):<11}  {cell(r['overshoot_pct']):<11}  "
            f"{cell(r['steady_state_error']):<13}  {cell(r['dwell_error'])}"
        )
    return lines
