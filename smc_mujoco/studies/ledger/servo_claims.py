"""A design's servo claims: the bounds of an experiment file's [metrics] table on the metrics of its moves.

Each bound the file gives (:data:`smc_mujoco.sim.servo_metrics.METRIC_KEYS`, e.g. ``settling_time_max``)
becomes one claim of ``check``, after the design's seven (:mod:`smc_mujoco.studies.ledger.design_claims`):
its value is the worst of that metric over the moves of the step or move reference
(:func:`smc_mujoco.sim.servo_metrics.move_metrics`), in each engine at the nominal plant and over the
box's runs (the worst plant named, searched as the other claims are). The margin is
``(bound - value) / bound``; a bound of 0 (``overshoot_max = 0``) holds only a value of 0 (margin 0) and
fails any other (margin -1); a metric a move does not reach (never at 90 %, never settled within its dwell,
a move the run does not finish) is inf and fails (margin -1).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from smc_mujoco.servo.moves import PiecewiseReference
from smc_mujoco.sim.servo_metrics import BOUNDED, METRIC_KEYS, METRICS, MetricBounds, move_metrics, worst
from smc_mujoco.sim.trajectory import Trajectory
from smc_mujoco.studies.ledger.design_claims import DESIGN_CLAIMS, ClaimText, design_box, design_claim, design_columns
from smc_mujoco.studies.ledger.design_runs import DesignRuns
from smc_mujoco.studies.ledger.model import Claim, Column

_TITLES = {
    "rise_time": "10-90 % rise time of every move", "settling_time_2": "2 % settling time after every move",
    "settling_time_5": "5 % settling time after every move", "overshoot_pct": "overshoot of every move",
    "steady_state_error": "steady-state error at the end of every dwell", "dwell_error": "holding error in every dwell",
}  # fmt: skip


def metric_margin(value: float, bound: float) -> float:
    """``(bound - value) / bound``; for a bound of 0, 0 when the value is 0 too and -1 otherwise; -1 for inf.

    Args:
        value: the worst metric over the moves (its unit is the bound's).
        bound: the file's bound (>= 0).
    """
    if not math.isfinite(value):
        return -1.0
    if bound == 0.0:
        return 0.0 if value <= 0.0 else -1.0
    return (bound - value) / bound


def _evaluator(claim_id: int, key: str, bound: float) -> Callable[[DesignRuns], Claim]:
    metric = BOUNDED[key]
    unit = METRICS[metric]

    def claim(runs: DesignRuns) -> Claim:
        ref = runs.scenario.reference
        title = f"{_TITLES[metric]} ≤ {bound:g} {unit}"
        statement, source = f"{key} = {bound:g} {unit} ([metrics] of the experiment file)", "[metrics]"
        tol = ("the worst move; times at the recorded samples (nominal: every step; box: every stride), "
               "crossings interpolated linearly")  # fmt: skip
        if not isinstance(ref, PiecewiseReference):
            why = f"the reference is {ref.kind!r}, not a step or a move: it has no moves to measure"
            cols = {lab: Column.skipped(why) for lab in runs.engines}
            return design_claim(ClaimText(claim_id, key, title, statement, source, tol, metric, unit), bound, cols)

        def per(t: np.ndarray, x: np.ndarray, e1: np.ndarray) -> tuple[float, int | None, list[dict[str, Any]]]:
            rows = move_metrics(t, x, e1, ref.moves())
            value, at = worst(rows, metric)
            return value, at, rows

        def fn(tr: Trajectory):
            value, at, rows = per(tr.t, tr.x[0], tr.e1[0])
            why = [f"move {k + 1}: {r['why']}" for k, r in enumerate(rows) if r.get("why")]
            values = {"move": None if at is None else at + 1, "per_move": [r.get(metric) for r in rows], "why": why}
            return value, metric_margin(value, bound), values

        box = None
        if runs.box is not None:
            tr = runs.box.traj
            vals = np.array([per(tr.t, tr.x[r], tr.e1[r])[0] for r in range(tr.x.shape[0])])
            box = design_box(runs, np.array([metric_margin(v, bound) for v in vals]), vals)
        text = ClaimText(claim_id, key, title, statement, source, tol, f"worst {metric} over the moves", unit)
        return design_claim(text, bound, design_columns(runs, fn), box)

    claim.__name__ = f"claim_{key}"
    return claim


def servo_claims(bounds: MetricBounds | None) -> list[Callable[[DesignRuns], Claim]]:
    """One evaluator per bound of the [metrics] table, numbered after :data:`DESIGN_CLAIMS` (8, 9, ...).

    Args:
        bounds: the experiment's [metrics] table (None: no claims).
    """
    given = bounds.as_dict() if bounds is not None else {}
    keys = [k for k in METRIC_KEYS if k in given]
    return [_evaluator(len(DESIGN_CLAIMS) + 1 + i, k, given[k]) for i, k in enumerate(keys)]
