"""The ledger's data: a :class:`Claim` with its engine :class:`Column` s and its :class:`BoxSummary`.

Every claim has one quantity with a unit and, where it is a bound, the bound in that unit; each
column's ``value`` and the box's ``worst_value`` are that quantity. Verdicts: ``holds`` (the
statement is true in that model, within the stated tolerance), ``fails`` (a bound or an invariance
is violated), ``not reproduced`` (a number the paper reads off a figure that the model does not
give; the model is not tuned to match), ``not run``. Margins are relative (dimensionless), >= 0
exactly when the column holds: (bound - value) / bound, or -1 where a condition besides the bound
fails (docs/claims.md says which). A claim's verdict is the worst of its columns and its box, its
margin the smallest; its ``value`` is the headline column's (:data:`HEADLINE`) and ``margin_pct``
that value's distance to the bound in percent of the bound.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from smc_mujoco.files import jsonable
from smc_mujoco.printed import PAPER_SHORT
from smc_mujoco.sim.trajectory import Trajectory

if TYPE_CHECKING:
    from smc_mujoco.studies.ledger.runs import BoxBatch, Runs

#: Engine columns of the simulated claims, in display order.
ENGINE_LABELS: tuple[str, ...] = ("ode", "mujoco/callback", "mujoco/native")
#: The column whose value a claim shows first: the nominal ODE, else the analytic check, else the design.
HEADLINE: tuple[str, ...] = ("ode", "analytic", "design")
VERDICTS: tuple[str, ...] = ("holds", "fails", "not reproduced", "not run")
#: A column's verdict may also be ``undecided`` (a proof whose budget ran out): it does not change the claim's.
COLUMN_VERDICTS: tuple[str, ...] = (*VERDICTS, "undecided")
#: From worst to best: a claim's verdict is the first of these among its columns and box.
_SEVERITY: tuple[str, ...] = ("fails", "not reproduced", "holds")


def verdict_of(margin: float, *, fail_word: str = "fails") -> str:
    """``holds`` for a margin >= 0, else ``fail_word``; a non-finite margin fails.

    Args:
        margin: the relative margin (dimensionless).
        fail_word: the verdict below 0 (``fails`` or ``not reproduced``).

    Returns:
        the verdict.
    """
    if not math.isfinite(margin):
        return "fails"
    return "holds" if margin >= 0 else fail_word


def worst_verdict(verdicts: Sequence[str]) -> str:
    """The worst of ``verdicts`` in the order fails < not reproduced < holds; ``not run`` if none of those."""
    present = [v for v in verdicts if v in _SEVERITY]
    return min(present, key=_SEVERITY.index) if present else "not run"


@dataclass(frozen=True)
class Column:
    """One engine's (or the design's, or the analytic check's) result for a claim.

    Attributes:
        value: the measured value (its unit is the claim's), or a dict of them; None if not run.
        margin: relative margin, >= 0 when it holds; None where there is no verdict to measure.
        verdict: one of :data:`COLUMN_VERDICTS`.
        values: the numbers behind the value, by name.
        why: why the column did not run.
    """

    value: Any
    margin: float | None
    verdict: str
    values: dict[str, Any] = field(default_factory=dict)
    why: str | None = None

    @classmethod
    def measured(
        cls, value: Any, margin: float, values: dict[str, Any] | None = None, *, fail_word: str = "fails"
    ) -> Column:
        """A column whose verdict follows its margin (see :func:`verdict_of`).

        Args:
            value: the measured value.
            margin: relative margin.
            values: the numbers behind the value.
            fail_word: the verdict below 0.
        """
        return cls(value, float(margin), verdict_of(float(margin), fail_word=fail_word), values or {})

    @classmethod
    def skipped(cls, why: str) -> Column:
        """A column that did not run, and ``why``.

        Args:
            why: the reason, one sentence.
        """
        return cls(None, None, "not run", {}, why)

    def as_dict(self) -> dict[str, Any]:
        """The column as report.json writes it."""
        d = {"value": self.value, "values": self.values, "margin": self.margin, "verdict": self.verdict}
        if self.why is not None:
            d["why"] = self.why
        return d


@dataclass(frozen=True)
class BoxSummary:
    """A claim over the ODE box batch: how many runs hold and the worst one.

    Attributes:
        engine: the engine of the box runs (``ode``).
        n_runs: runs over the box (the nominal rows excluded).
        n_vertices: box vertices per scenario.
        n_samples: random box samples per scenario.
        fraction_holds: fraction of the runs with margin >= 0.
        worst_margin: the smallest margin (dimensionless).
        worst_value: the worst run's value, in the claim's unit.
        worst_scenario: the worst run's scenario.
        worst_plant: the worst run's plant parameters (SI units, see ServoParams).
        worst_kind: ``vertex``, ``sample`` or ``search`` (found by the box search).
        worst_index: the plant's index among the box plants (for ``search``: among the search's plants).
        verdict: ``holds`` if every run (sampled or searched) holds, else the claim's fail word.
        found_by: ``sampling`` or ``search``: which found the worst plant (see
            :mod:`smc_mujoco.studies.ledger.search`).
        search: the box search (:class:`smc_mujoco.studies.ledger.search.BoxSearch` as a dict), or
            ``{"why": ...}`` when none ran; None before :func:`~smc_mujoco.studies.ledger.search.with_search`.
        row_plants: the plant index of each row the claim was checked on (not written to report.json).
        row_margins: the margin of each of those rows (not written to report.json).
    """

    engine: str
    n_runs: int
    n_vertices: int
    n_samples: int
    fraction_holds: float
    worst_margin: float
    worst_value: Any
    worst_scenario: str
    worst_plant: dict[str, float]
    worst_kind: str
    worst_index: int
    verdict: str
    found_by: str = "sampling"
    search: dict[str, Any] | None = None
    row_plants: tuple[int, ...] = field(default=(), repr=False, compare=False)
    row_margins: tuple[float, ...] = field(default=(), repr=False, compare=False)

    def as_dict(self) -> dict[str, Any]:
        """The summary as report.json writes it (the per-row arrays left out)."""
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if not f.name.startswith("row_")}
        return jsonable(d)

    @classmethod
    def over(
        cls, batch: Any, rows: NDArray[np.intp], margins: NDArray[np.float64], values: NDArray[Any], *,
        n_vertices: int, n_plants: int, fail_word: str = "fails",
    ) -> BoxSummary:  # fmt: skip
        """The summary of ``rows`` of a box batch.

        Args:
            batch: the :class:`smc_mujoco.studies.ledger.runs.BoxBatch`.
            rows: (R,) the batch rows the claim is checked on.
            margins: (R,) their margins.
            values: (R,) their values.
            n_vertices: vertices among the box plants.
            n_plants: box plants (vertices + samples).
            fail_word: the verdict when a run fails.
        """
        ok = margins >= 0
        w = int(np.argmin(margins))
        r = int(rows[w])
        pi = batch.plant_index[r]
        return cls(
            engine="ode", n_runs=int(len(rows)), n_vertices=n_vertices, n_samples=n_plants - n_vertices,
            fraction_holds=float(ok.mean()), worst_margin=float(margins[w]), worst_value=jsonable(values[w]),
            worst_scenario=batch.scenarios[r].name, worst_plant=batch.scenarios[r].plant.as_dict(),
            worst_kind="vertex" if pi < n_vertices else "sample", worst_index=int(pi),
            verdict="holds" if bool(ok.all()) else fail_word,
            row_plants=tuple(int(batch.plant_index[q]) for q in rows), row_margins=tuple(float(x) for x in margins),
        )  # fmt: skip



def box_search_of(box: Mapping[str, Any] | None) -> dict[str, Any] | None:
    """The box search a report.json box records (its ``search`` with ``evaluations``), or None when the box was
    not searched (``search`` then holds only ``why``) or there is no box."""
    search = box.get("search") if box else None
    return search if isinstance(search, dict) and "evaluations" in search else None

@dataclass(frozen=True)
class Claim:
    """One of the paper's claims, checked.

    Attributes:
        id: the claim's number, 1..10.
        key: a short stable name.
        title: one line.
        statement: what the paper says.
        source: where (equation, figure, appendix).
        paper_value: the paper's number(s) or a short form of the statement.
        tolerance: how the check allows for rounding, figure reading or discretisation.
        quantity: what the margin is relative to.
        unit: the unit of the claim's quantity (``""`` for a ratio).
        bound: the upper bound on the quantity in that unit (None where the claim states no bound).
        columns: label -> :class:`Column` (design, analytic, the engine columns).
        box: the ODE box summary, or None.
        notes: sentences the report prints under the claim.
        details: further numbers (studies, per-case tables).
    """

    id: int
    key: str
    title: str
    statement: str
    source: str
    paper_value: Any
    tolerance: str
    quantity: str
    unit: str
    bound: float | None
    columns: dict[str, Column]
    box: BoxSummary | None = None
    notes: tuple[str, ...] = ()
    details: dict[str, Any] = field(default_factory=dict)

    @property
    def verdict(self) -> str:
        """The worst verdict of the columns and the box (see :func:`worst_verdict`)."""
        sims = [c.verdict for c in self.columns.values()]
        if self.box is not None:
            sims.append(self.box.verdict)
        return worst_verdict(sims)

    @property
    def margin(self) -> float | None:
        """The smallest margin of the columns and the box; None if none has one."""
        ms = [c.margin for c in self.columns.values() if c.margin is not None]
        if self.box is not None:
            ms.append(self.box.worst_margin)
        return min(ms) if ms else None

    @property
    def value(self) -> Any:
        """The headline column's value (see :data:`HEADLINE`); None if none of those columns has one."""
        for lab in HEADLINE:
            if lab in self.columns and self.columns[lab].value is not None:
                return self.columns[lab].value
        return None

    @property
    def margin_pct(self) -> float | None:
        """(bound - value) / bound of the headline value, in percent; None without a bound or a value."""
        v = self.value
        if self.bound is None or not isinstance(v, (int, float)) or isinstance(v, bool):
            return None
        return 100.0 * (self.bound - float(v)) / self.bound

    def as_dict(self) -> dict[str, Any]:
        """The claim as report.json writes it (see docs/report-schema.json)."""
        return {
            "id": self.id,
            "key": self.key,
            "title": self.title,
            "source": self.source,
            "paper": self.statement,
            "paper_value": jsonable(self.paper_value),
            "paper_short": PAPER_SHORT.get(self.id, ""),
            "tolerance": self.tolerance,
            "quantity": self.quantity,
            "unit": self.unit,
            "bound": jsonable(self.bound),
            "value": jsonable(self.value),
            "verdict": self.verdict,
            "margin": jsonable(self.margin),
            "margin_pct": jsonable(self.margin_pct),
            "columns": jsonable({lab: c.as_dict() for lab, c in self.columns.items()}),
            "box": self.box.as_dict() if self.box is not None else None,
            "details": jsonable(self.details),
            "notes": list(self.notes),
        }


Measure = Callable[[Trajectory], tuple[Any, float, dict[str, Any]]]


def engine_columns(runs: Runs, fn: Measure, *, fail_word: str = "fails") -> dict[str, Column]:
    """The engine columns: ``fn(traj) -> (value, margin, values)`` on each nominal batch, or why it did not run.

    Args:
        runs: the ledger's runs.
        fn: the claim's measurement of one nominal batch.
        fail_word: the verdict of a negative margin.
    """
    cols = {}
    for lab in ENGINE_LABELS:
        if lab in runs.nominal:
            value, margin, values = fn(runs.nominal[lab])
            cols[lab] = Column.measured(value, margin, values, fail_word=fail_word)
        else:
            cols[lab] = Column.skipped(runs.not_run.get(lab, "not requested"))
    return cols


def box_summary(
    runs: Runs, batch: BoxBatch, rows: NDArray[np.intp], margins: NDArray[np.float64], values: NDArray[Any],
    fail_word: str = "fails",
) -> BoxSummary:  # fmt: skip
    """:meth:`BoxSummary.over` with the box's sizes taken from ``runs`` (arguments as there)."""
    return BoxSummary.over(
        batch, rows, margins, values, n_vertices=runs.n_vertices, n_plants=len(runs.box_plants), fail_word=fail_word
    )
