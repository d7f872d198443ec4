"""The box column searched, not only sampled: CMA-ES over the ±20 % box for each claim's worst plant.

The box batches sample the box (its 32 vertices and seeded random plants). For every claim with a
box summary, :func:`search_boxes` then searches the box for a plant with a smaller margin: each
candidate generation is simulated as box batches of the groups the claim reads (the same scenarios,
step, stride, tail window and horizon as the sampled batches, the plant the only change) and the
claim's own evaluator computes their margins, so a searched margin is the sampled one's computation
on another plant. The search starts from the sampled worst plant, runs it again first (a plant's
bits do not depend on its batch, so that run reproduces the sampled worst margin exactly), then runs
CMA-ES (``cma``) in the box's unit cube, restarted with a doubled population when it stops, until
``budget`` plants. :func:`with_search` writes the result into the claim's box: which of sampling and
search found the worst plant, and the verdict over both.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from smc_mujoco.errors import UsageError
from smc_mujoco.servo.params import ServoParams
from smc_mujoco.servo.scenario import Scenario
from smc_mujoco.studies.ledger.claims import CLAIMS
from smc_mujoco.studies.ledger.model import BoxSummary, Claim, worst_verdict
from smc_mujoco.studies.ledger.runs import BoxBatch
from smc_mujoco.studies.mc_chunks import plants_from_unit

#: Plants the search may run per claim (the sampled worst plant's rerun included).
DEFAULT_BUDGET = 64
#: CMA-ES population of the first run (restarts double it).
POPSIZE = 9
#: Smallest nonzero budget: the sampled worst plant's rerun and one generation.
MIN_BUDGET = 1 + POPSIZE
#: Initial CMA-ES step, in unit-cube coordinates.
SIGMA0 = 0.2

#: The paper ledger's runs or a design's (:class:`smc_mujoco.studies.ledger.design_runs.DesignRuns`): both have
#: ``box`` (a dict of :class:`BoxBatch` or one), ``box_plants`` and ``n_vertices``.
AnyRuns = Any
Evaluator = Callable[[AnyRuns], Claim]


@dataclass(frozen=True)
class BoxSearch:
    """The worst plant the search found for one claim.

    Attributes:
        budget: plants the search could run.
        evaluations: plants it ran (the sampled worst plant's rerun included).
        generations: batches it ran.
        start_margin: the margin of the sampled worst plant as the search ran it again (equal to the
            sampled worst margin: the check that the search measures what the sampling measured).
        worst_margin: the smallest margin found.
        worst_value: its value, in the claim's unit.
        worst_scenario: its scenario.
        worst_plant: its plant parameters (SI units).
        worst_evaluation: its index among the search's plants (0: the sampled worst plant).
        verdict: the claim's box verdict over the searched plants.
        seed: CMA-ES's seed.
        wall_s: the search's wall-clock time, s.
    """

    budget: int
    evaluations: int
    generations: int
    start_margin: float
    worst_margin: float
    worst_value: Any
    worst_scenario: str
    worst_plant: dict[str, float]
    worst_evaluation: int
    verdict: str
    seed: int
    wall_s: float


def require_search_budget(budget: int, *, flag: str = "--search-plants") -> int:
    """``budget`` if it is 0 (no search) or at least :data:`MIN_BUDGET`; else a UsageError naming it.

    Args:
        budget: plants the box search may run per claim.
        flag: the command-line flag that gave it, as the message names it.
    """
    if budget != 0 and budget < MIN_BUDGET:
        raise UsageError(
            f"{flag} {budget!r} must be 0 (no search) or >= {MIN_BUDGET} (the sampled worst plant and one "
            "CMA-ES generation)"
        )
    return budget


class _ReadBatch:
    """A :class:`BoxBatch` that remembers which scenarios were asked for by name."""

    def __init__(self, batch: BoxBatch, names: list[str]) -> None:
        self._batch, self._names = batch, names

    def __getattr__(self, attr: str) -> Any:
        return getattr(self._batch, attr)

    def _note(self, name: str) -> None:
        if name not in self._names:
            self._names.append(name)

    def rows(self, name: str) -> NDArray[np.intp]:
        self._note(name)
        return self._batch.rows(name)

    def nominal_row(self, name: str) -> int:
        self._note(name)
        return self._batch.nominal_row(name)


class _Reads(dict):
    """A dict of box batches that remembers which were read, and which of their scenarios by name."""

    def __init__(self, data: Mapping[str, BoxBatch]) -> None:
        super().__init__(data)
        self.read: dict[str, list[str]] = {}

    def __getitem__(self, key: str) -> _ReadBatch:
        return _ReadBatch(super().__getitem__(key), self.read.setdefault(key, []))


def groups_read(evaluate: Evaluator, runs: AnyRuns) -> dict[str, tuple[str, ...]]:
    """The box groups ``evaluate`` reads, in the order it reads them, each with the scenarios it reads by name
    (empty: it asked for none by name, so all of them); empty for a design's single box batch."""
    if not isinstance(runs.box, Mapping):
        return {}
    probe = _Reads(runs.box)
    evaluate(dataclasses.replace(runs, box=probe))
    return {g: tuple(names) for g, names in probe.read.items()}


Reads = dict[str, tuple[str, ...]]


def _rebox(runs: AnyRuns, groups: Reads, plants: list[ServoParams]) -> AnyRuns:
    """``runs`` with the box batches the claim reads run again at ``plants`` (and the nominal plant)."""
    if isinstance(runs.box, BoxBatch):
        box: Any = search_batch(runs.box, plants)
    else:
        box = {**runs.box, **{g: search_batch(runs.box[g], plants, names) for g, names in groups.items()}}
    return dataclasses.replace(runs, box=box, box_plants=list(plants), n_vertices=0)


def _boxed_scenario(runs: AnyRuns, groups: Reads) -> Scenario:
    """A scenario of the box the claim reads (its ``box`` is what the search spans)."""
    batch = runs.box if isinstance(runs.box, BoxBatch) else runs.box[next(iter(groups))]
    return batch.scenarios[0]


def search_batch(batch: BoxBatch, plants: list[ServoParams], names: tuple[str, ...] = ()) -> BoxBatch:
    """``batch``'s scenarios (those in ``names``; all when empty) at their nominal plant and at ``plants``,
    simulated as ``batch`` was (step, stride, tail window, horizon)."""
    from smc_mujoco.sim.ode import simulate

    names = names or tuple(dict.fromkeys(sc.name for sc in batch.scenarios))
    rows = []
    for name in names:  # each scenario's nominal row first, as in the sampled batch (claim 9 reads it)
        sc = batch.scenarios[batch.nominal_row(name)]
        rows.extend([sc, *(sc.replace(plant=p, box=sc.box) for p in plants)])
    tr = simulate(rows, dt=batch.traj.dt, stride=batch.traj.stride, tail_from=batch.traj.tail_from)
    return BoxBatch(batch.group, tuple(rows), tr, (-1, *range(len(plants))) * len(names))


def plant_margins(evaluate: Evaluator, runs: AnyRuns, groups: Reads,
                  plants: list[ServoParams]) -> tuple[NDArray[np.float64], BoxSummary]:  # fmt: skip
    """Each plant's margin (the smallest over the claim's box rows at that plant) and the claim's box summary."""
    claim = evaluate(_rebox(runs, groups, plants))
    box = claim.box
    assert box is not None, f"claim {claim.id} has no box"
    per = np.full(len(plants), np.inf)
    np.minimum.at(per, np.asarray(box.row_plants, dtype=np.intp), np.asarray(box.row_margins, dtype=np.float64))
    return per, box


def search_claim(evaluate: Evaluator, runs: AnyRuns, *, budget: int = DEFAULT_BUDGET, seed: int = 0,
                 popsize: int = POPSIZE, claim: Claim | None = None) -> BoxSearch | None:  # fmt: skip
    """Search the box for the plant with the smallest margin of the claim ``evaluate`` computes.

    Args:
        evaluate: the claim's evaluator (one of :data:`smc_mujoco.studies.ledger.claims.CLAIMS`).
        runs: the ledger's runs or a design's (their box batches are the sampling the search starts from).
        budget: plants to run, the sampled worst plant's rerun included (>= 1 + ``popsize``).
        seed: CMA-ES's seed.
        popsize: CMA-ES's first population.
        claim: ``evaluate(runs)`` when the caller has it already.

    Returns:
        the :class:`BoxSearch`, or None for a claim without a box.
    """
    import cma

    t0 = time.perf_counter()
    sampled = (claim if claim is not None else evaluate(runs)).box
    if sampled is None:
        return None
    groups = groups_read(evaluate, runs)
    boxed = _boxed_scenario(runs, groups)
    box = boxed.box
    start = runs.box_plants[sampled.worst_index]
    per, best_box = plant_margins(evaluate, runs, groups, [start])
    start_margin = float(per[0])
    best, best_at = start_margin, 0
    evaluations, generations, restarts, pop = 1, 1, 0, popsize
    x0 = np.clip(box.to_unit(start), 0.02, 0.98)  # strictly inside for CMA's bound transform
    while budget - evaluations >= pop:
        es = cma.CMAEvolutionStrategy(
            x0, SIGMA0, {"bounds": [0.0, 1.0], "popsize": pop, "seed": seed + 1 + restarts, "verbose": -9},
        )  # fmt: skip
        while not es.stop() and budget - evaluations >= pop:
            X = np.array(es.ask())
            per, gen_box = plant_margins(evaluate, runs, groups, plants_from_unit(boxed, np.clip(X, 0.0, 1.0)))
            j = int(np.argmin(per))
            if per[j] < best:
                best, best_at, best_box = float(per[j]), evaluations + j, gen_box
                x0 = np.clip(X[j], 0.02, 0.98)
            evaluations += len(X)
            generations += 1
            es.tell(X.tolist(), per.tolist())
        restarts += 1
        pop *= 2
    return BoxSearch(
        budget=budget, evaluations=evaluations, generations=generations, start_margin=start_margin,
        worst_margin=best, worst_value=best_box.worst_value, worst_scenario=best_box.worst_scenario,
        worst_plant=best_box.worst_plant, worst_evaluation=best_at, verdict=best_box.verdict, seed=seed,
        wall_s=time.perf_counter() - t0,
    )  # fmt: skip


def search_boxes(runs: AnyRuns, *, budget: int = DEFAULT_BUDGET, seed: int = 0,
                 progress: Callable[[str], None] | None = None,
                 claims: Sequence[Evaluator] = CLAIMS) -> dict[Any, BoxSearch]:  # fmt: skip
    """:func:`search_claim` for every claim of ``claims`` with a box; claim id -> its search.

    Args:
        runs: the paper ledger's :class:`Runs` or a design's
            :class:`smc_mujoco.studies.ledger.design_runs.DesignRuns` (with ``claims`` its ``DESIGN_CLAIMS``).
        budget: plants per claim (see :func:`search_claim`).
        seed: CMA-ES's seed.
        progress: called with one line per claim.
        claims: the evaluators.
    """
    out: dict[Any, BoxSearch] = {}
    for evaluate in claims:
        claim = evaluate(runs)
        found = search_claim(evaluate, runs, budget=budget, seed=seed, claim=claim)
        if found is None:
            continue
        out[claim.id] = found
        if progress is not None:
            progress(f"box search, claim {claim.id}: {found.evaluations} plants, worst margin {found.worst_margin:.4g} "
                     f"(sampled {found.start_margin:.4g}), {found.wall_s:.1f} s")  # fmt: skip
    return out


def with_search(claim: Claim, search: BoxSearch | None, why: str) -> Claim:
    """``claim`` with its box search: the worst of sampling and search, which found it, and both verdicts.

    Args:
        claim: an evaluated claim.
        search: its :class:`BoxSearch`, or None when none ran.
        why: why none ran (ignored when ``search`` is given).
    """
    box = claim.box
    if box is None:
        return claim
    if search is None:
        return dataclasses.replace(claim, box=dataclasses.replace(box, found_by="sampling", search={"why": why}))
    record = dataclasses.asdict(search)
    if search.worst_margin < box.worst_margin:
        new = dataclasses.replace(
            box, worst_margin=search.worst_margin, worst_value=search.worst_value,
            worst_scenario=search.worst_scenario, worst_plant=search.worst_plant, worst_kind="search",
            worst_index=search.worst_evaluation, found_by="search", search=record,
            verdict=worst_verdict([box.verdict, search.verdict]),
        )  # fmt: skip
    else:
        new = dataclasses.replace(box, found_by="sampling", search=record,
                                  verdict=worst_verdict([box.verdict, search.verdict]))  # fmt: skip
    return dataclasses.replace(claim, box=new)
