"""Worst-case search: the plant of the box and the start in the set that come closest to breaking a claim.

:func:`falsify` searches the unit cube of ``len(box.varying) + 2`` coordinates (each plant parameter
that varies, by ``rel`` or by a range of its own, from its lower to its upper edge, then e1 and s
across the start set's (e1, s) box: the same map as Monte Carlo's draws) for the run with the worst
value of an objective:

* ``max_abs_e1``, ``max_abs_u``: largest max |e1| (rad) or max |u| (N m) over every step;
* ``max_abs_s_over_delta``: largest max |s| / delta (leaving Γ / Δδ when it exceeds 1; cases A, C);
* ``set_margin:SET``: most negative exact margin of SET (Gamma, Delta, Omega, Theta: each run's own);
* ``set_drop:SET``: largest approach to SET's boundary from the start, start margin - smallest margin (a run
  that starts on a face has margin 0 and can only show there whether it leaves);
* ``reaching_time``: latest first time with |s| <= delta (cases A, C; at the recording's 1 ms spacing;
  a run that never reaches counts as twice the horizon).

The budget (runs) is spent on the cube's 2**d corners (when the budget holds four times as many),
a Latin hypercube, then CMA-ES (``cma``) from the best point so far, restarted with a doubled
population when it stops; each generation is one batch run through the Monte Carlo chunk runner, so
it distributes like ``montecarlo``. For comparison it runs Monte Carlo over the same budget (the box's
vertices, 32 for the paper's, and the rest of the budget in samples, same seed) and reports its worst.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from smc_mujoco.errors import SimulationError, UsageError, require_positive
from smc_mujoco.servo.scenario import Scenario
from smc_mujoco.sim.budget import Estimate, available_cores, require
from smc_mujoco.sim.timestep import choose_dt
from smc_mujoco.studies.mc_chunks import PLANT_COLUMNS, SAMPLE_DT, ChunkTask, McSettings, chunk_tasks, run_chunk
from smc_mujoco.studies.mc_summary import broken_runs, replay_command, worst_rows
from smc_mujoco.studies.montecarlo import DEFAULT_CHUNK_SIZE, DEFAULT_DURATION, require_count
from smc_mujoco.theory.design import boundary_layer
from smc_mujoco.theory.sets import sets_for, start_set

#: Objectives by name; ``set_margin`` takes the set after a colon.
OBJECTIVES: tuple[str, ...] = (
    "max_abs_e1", "max_abs_s_over_delta", "set_margin:SET", "set_drop:SET", "reaching_time", "max_abs_u",
)  # fmt: skip
#: CMA-ES population (one batch per generation); restarts double it.
DEFAULT_POPSIZE = 24
#: Initial CMA-ES step, in unit-cube coordinates.
SIGMA0 = 0.25
#: Smallest budget: a Latin hypercube and two CMA-ES generations.
MIN_BUDGET = 64


@dataclass(frozen=True)
class Objective:
    """What the search makes worst.

    Attributes:
        name: as given (``set_margin:Delta``).
        column: the per-run column it reads (see :func:`smc_mujoco.studies.mc_chunks.run_columns`).
        largest: True when larger is worse (maxima, times); False for margins.
        scale: the column is divided by it (delta for ``max_abs_s_over_delta``, else 1).
        replay_field: where ``simulate --json`` shows the same value (a dotted path; for a drop, the
            start margin minus this field).
        unit: the value's unit.
        minus: a column subtracted from ``column`` first (the smallest margin, for a drop), or None.
        set_name: the set whose invariance the objective tests (:func:`broken_runs`), or None (no verdict).
    """

    name: str
    column: str
    largest: bool
    scale: float
    replay_field: str
    unit: str
    minus: str | None = None
    set_name: str | None = None

    def values(self, cols: dict[str, NDArray[Any]], duration: float) -> NDArray[np.float64]:
        """The objective of each run, (N,): the column over ``scale``; a never-reached time as 2 x ``duration``."""
        v = np.asarray(cols[self.column], dtype=np.float64)
        if self.minus is not None:
            v = v - np.asarray(cols[self.minus], dtype=np.float64)
        v = v / self.scale
        if self.column == "reaching_time":
            v = np.where(np.isnan(v), 2.0 * duration, v)
        return v


def parse_objective(text: str, scenario: Scenario) -> Objective:
    """The objective named ``text`` for ``scenario``; UsageError for an unknown one or one the case lacks."""
    name = text.strip()
    delta = boundary_layer(scenario.lam, scenario.e_per) if scenario.case in ("A", "C") else None  # Eq. 24
    if name in ("max_abs_e1", "max_abs_u"):
        return Objective(name, name, True, 1.0, name, "rad" if name == "max_abs_e1" else "N m")
    if name in ("max_abs_s_over_delta", "reaching_time"):
        if delta is None:
            raise UsageError(
                f"--objective {name} needs a boundary layer delta (cases A and C); "
                f"{scenario.name} is case {scenario.case}"
            )
        if name == "reaching_time":
            return Objective(name, "reaching_time", True, 1.0, "reaching_time", "s")
        return Objective(name, "max_abs_s", True, delta, "max_abs_s", "1 (max |s| / delta)", set_name="Gamma")
    head, sep, set_name = name.partition(":")
    if head in ("set_margin", "set_drop") and sep:
        names = [st.name for st in sets_for(scenario)]
        if set_name not in names:
            raise UsageError(
                f"--objective {name!r}: set {set_name!r} is not one of {scenario.name}'s sets; "
                f"allowed: {', '.join(names)}"
            )
        if head == "set_drop":
            if set_name == "Theta":
                raise UsageError(f"--objective {name!r}: Theta is each run's own set; use set_margin:Theta")
            return Objective(name, f"{set_name}_start_margin", True, 1.0, f"sets.{set_name}.min_margin",
                             "1 (margin)", minus=f"{set_name}_margin", set_name=set_name)  # fmt: skip
        return Objective(name, f"{set_name}_margin", False, 1.0, f"sets.{set_name}.min_margin", "1 (margin)",
                         set_name=set_name)  # fmt: skip
    raise UsageError(f"--objective {text!r} is not known; allowed: {', '.join(OBJECTIVES)}")


def corners(d: int) -> NDArray[np.float64]:
    """The 2**d corners of the unit cube, (2**d, d)."""
    return np.array(list(itertools.product((0.0, 1.0), repeat=d)), dtype=np.float64)


def latin_hypercube(n: int, d: int, rng: np.random.Generator) -> NDArray[np.float64]:
    """``n`` points of a Latin hypercube in the unit cube, (n, d): each axis cut in n strata, one point in each."""
    u = rng.random((n, d))
    perms = np.stack([rng.permutation(n) for _ in range(d)], axis=1)
    return (perms + u) / n


class _Evaluator:
    """Runs batches of unit-cube points through the chunk runner and keeps the worst run."""

    def __init__(self, runner, scenario: Scenario, objective: Objective, *, engine: str, friction: str,
                 duration: float, seed: int) -> None:  # fmt: skip
        self.runner = runner
        self.sc = scenario
        self.obj = objective
        self.engine, self.friction, self.duration, self.seed = engine, friction, duration, seed
        self.evaluations = 0
        self.batches = 0
        self.best: tuple[float, dict[str, Any]] | None = None
        self.history: list[tuple[int, float]] = []
        self.parts = max(1, getattr(runner, "parallelism", 1))
        self.covered = self.broken = 0  # runs the objective's set claims, and those that break it

    def __call__(self, points: NDArray[np.float64], stage: str) -> NDArray[np.float64]:
        """Objective values of ``points`` (m, d), worse = larger when ``largest`` else smaller."""
        m = len(points)
        edges = np.linspace(0, m, min(self.parts, m) + 1).astype(int)
        tasks = []
        for j, (a, b) in enumerate(itertools.pairwise(edges)):
            index = self.batches * self.parts + j
            tasks.append((index, ChunkTask(index, self.seed, None, self.sc, self.engine, self.friction,
                                           self.duration, None, "given", self.evaluations + a, b - a,
                                           np.ascontiguousarray(points[a:b]))))  # fmt: skip
        got: dict[int, dict[str, NDArray[Any]]] = {}
        for index, res in self.runner.map(run_chunk, tasks):
            if not isinstance(res, tuple):
                raise SimulationError(f"falsify: batch {self.batches} (chunk {index}) failed on every try: {res.error}")
            got[index] = res[0]
        cols = {k: np.concatenate([got[i][k] for i, _ in tasks]) for k in got[tasks[0][0]]}
        values = self.obj.values(cols, self.duration)
        if self.obj.set_name is not None:
            covered, broken = broken_runs(cols, self.obj.set_name)
            self.covered, self.broken = self.covered + covered, self.broken + broken
        key = -values if self.obj.largest else values
        j = int(np.argmin(key))
        if self.best is None or key[j] < (-self.best[0] if self.obj.largest else self.best[0]):
            row = {k: (v[j].item() if hasattr(v[j], "item") else v[j]) for k, v in cols.items()}
            row["stage"] = stage
            row["point"] = points[j].tolist()
            self.best = (float(values[j]), row)
        self.evaluations += m
        self.batches += 1
        self.history.append((self.evaluations, self.best[0]))
        return values


def _seed_points(budget: int, popsize: int, d: int, rng: np.random.Generator) -> list[tuple[str, NDArray]]:
    """The search's first points, (stage, (n, d) points in the unit cube): the corners when the budget
    holds four times as many runs, then a Latin hypercube."""
    seeds = []
    if budget >= 4 * 2**d:
        seeds.append(("corner", corners(d)))
    n_lhs = min(max(popsize, budget // 10), budget - sum(len(p) for _, p in seeds))
    seeds.append(("latin hypercube", latin_hypercube(n_lhs, d, rng)))
    return seeds


def _seed_search(ev: _Evaluator, seeds: list[tuple[str, NDArray]], where: str, say: Callable[[str], None]) -> None:
    """Run the first points, one batch per stage."""
    for stage, pts in seeds:
        say(f"{len(pts)} {stage} points on {where}")
        ev(pts, stage)


def _cma_runs(ev: _Evaluator, budget: int, popsize: int, seed: int, say: Callable[[str], None]) -> int:
    """CMA-ES from the worst point so far, restarted with a doubled population while the budget lasts;
    returns the number of CMA-ES runs."""
    import cma

    restarts, pop = 0, popsize
    cma_seed = int(np.random.SeedSequence(seed).spawn(2)[1].generate_state(1)[0]) % (2**31 - 2) + 1
    while budget - ev.evaluations >= pop:
        x0 = np.clip(np.asarray(ev.best[1]["point"]), 0.02, 0.98)  # strictly inside for CMA's bound transform
        es = cma.CMAEvolutionStrategy(
            x0, SIGMA0,
            {"bounds": [0.0, 1.0], "popsize": pop, "seed": cma_seed + restarts, "verbose": -9,
             "maxfevals": budget - ev.evaluations},
        )  # fmt: skip
        say(f"CMA-ES run {restarts + 1}: population {pop}, {budget - ev.evaluations} runs left")
        while not es.stop() and budget - ev.evaluations >= pop:
            X = es.ask()
            v = ev(np.clip(np.array(X), 0.0, 1.0), f"CMA-ES run {restarts + 1}")
            es.tell(X, (-v if ev.obj.largest else v).tolist())
        restarts += 1
        pop *= 2
    return restarts


def _worst(scenario: Scenario, obj: Objective, value: float, row: dict[str, Any], replay: dict[str, Any]) -> dict:
    """The report of the worst run: its value, point, plant, e(0), metrics and the command that replays it
    (``replay``: the engine, friction, duration and step it ran with)."""
    plant = {k: float(row[k]) for k in PLANT_COLUMNS}
    e0 = (float(row["e0_e1"]), float(row["e0_e2"]))
    return {
        "value": value,
        "stage": row["stage"],
        "point": row["point"],
        "at_corner": bool(np.all(np.minimum(np.abs(np.array(row["point"])), np.abs(1 - np.array(row["point"])))
                                 <= 1e-9)),  # fmt: skip
        "plant": plant,
        "e0": list(e0),
        "metrics": {k: row[k] for k in ("max_abs_e1", "max_abs_e2", "max_abs_s", "max_abs_u", "tv_u_per_s")},
        "replay": replay_command(scenario, plant, e0, **replay),
        "replay_field": obj.replay_field,
        "replay_scale": obj.scale,
    }


def falsify(  # noqa: PLR0913 - public entry point, one keyword-only option per flag of its command (see CONTRIBUTING.md)
    scenario: Scenario, objective: str, budget: int, *, duration: float | None = None, engine: str = "ode",
    friction: str = "callback", seed: int = 0, workers: int = 1, scheduler: str | None = None,
    popsize: int = DEFAULT_POPSIZE, compare: bool = True, quiet: bool = True,
) -> dict[str, Any]:  # fmt: skip
    """Search the box and the start set for the worst run of ``objective`` within ``budget`` runs.

    Args:
        scenario: controller, case (its sets, its start set) and box.
        objective: one of :data:`OBJECTIVES` (``set_margin:SET`` with a set of the scenario).
        budget: runs the search may spend (>= :data:`MIN_BUDGET`); Monte Carlo gets as many.
        duration: horizon, s (default: the scenario's, capped at 2 s as in ``montecarlo``).
        engine: "ode" or "mujoco".
        friction: the engine's friction mode.
        seed: seed of the Latin hypercube, of CMA-ES and of the Monte Carlo comparison.
        workers: worker processes (1: this process; > 1: an embedded LocalCluster).
        scheduler: address of an existing Dask scheduler instead of ``workers``.
        popsize: CMA-ES population of the first run (restarts double it).
        compare: also run Monte Carlo over the same budget.
        quiet: print no stage lines.

    Returns:
        a JSON-ready dict: the worst run (value, plant, e0, replay command), the search's history,
        Monte Carlo's worst over the same budget and how the two compare.
    """
    from smc_mujoco.errors import require_choice
    from smc_mujoco.progress import stage_printer
    from smc_mujoco.sim import engines
    from smc_mujoco.studies.distributed import ChunkRunner

    require_choice("engine", engine, engines.ENGINES)
    obj = parse_objective(objective, scenario)
    budget = require_count("--search-plants", budget, MIN_BUDGET)
    popsize = require_count("popsize", popsize, 4)
    seed = require_count("seed", seed, 0)
    T = min(scenario.duration, DEFAULT_DURATION) if duration is None else require_positive("duration", duration)
    st0 = start_set(scenario)
    h, n_steps = choose_dt([scenario.replace(duration=T)], None, T)  # the batch's step: the same for every plant
    d = len(scenario.box.varying) + 2
    rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(2)[0])
    say = stage_printer("falsify", quiet=quiet)
    # the search's batches, then Monte Carlo over as many runs; the largest batch is held at once
    batch = max(popsize, budget // 10, 2**d if budget >= 4 * 2**d else 0, min(budget, DEFAULT_CHUNK_SIZE))
    require(Estimate("falsify run", budget * (2 if compare else 1), n_steps, n_steps // max(1, round(SAMPLE_DT / h))
                     + 1, batch, engine, workers if workers > 1 else available_cores()), say)  # fmt: skip
    t0 = time.perf_counter()
    with ChunkRunner(workers, scheduler) as runner:
        ev = _Evaluator(runner, scenario, obj, engine=engine, friction=friction, duration=T, seed=int(seed))
        _seed_search(ev, _seed_points(budget, popsize, d, rng), runner.where, say)
        restarts = _cma_runs(ev, budget, popsize, seed, say)
        mc = _montecarlo_worst(runner, scenario, obj, engine=engine, friction=friction, budget=budget, duration=T,
                               seed=int(seed)) if compare else None  # fmt: skip
        where = runner.where
    value = ev.best[0]
    worst = _worst(scenario, obj, *ev.best, {"engine": engine, "friction": friction, "duration": T, "dt": h})
    out: dict[str, Any] = {
        "scenario": scenario.name,
        "engine": engine,
        "objective": obj.name,
        "unit": obj.unit,
        "worse_is": "larger" if obj.largest else "smaller",
        "budget": budget,
        "evaluations": ev.evaluations,
        "batches": ev.batches,
        "cma_runs": restarts,
        "duration": T,
        "seed": int(seed),
        "start_set": st0.label,
        "where": where,
        "worst": worst,
        "history": [list(h) for h in ev.history],
        "montecarlo": mc,
        "wall_s": time.perf_counter() - t0,
    }
    if mc is not None:
        diff = value - mc["worst"]["value"]
        out["search_minus_montecarlo"] = diff
        out["search_is_worse"] = bool(diff > 0 if obj.largest else diff < 0)
    out["verdict"] = _verdict(obj, ev.covered + (mc or {}).get("covered", 0), ev.broken + (mc or {}).get("broken", 0))
    return out


def _verdict(obj: Objective, covered: int, broken: int) -> dict[str, Any]:
    """``falsified`` when a run the objective's set claims breaks it, ``holds`` when none of them does, None
    (no claim: the objective has no bound, or no run started where the set claims anything)."""
    if obj.set_name is None or covered == 0:
        why = f"{obj.name} has no bound to break" if obj.set_name is None else f"no run started in {obj.set_name}"
        return {"verdict": None, "set": obj.set_name, "covered": covered, "broken": broken, "why": why}
    return {"verdict": "falsified" if broken else "holds", "set": obj.set_name, "covered": covered, "broken": broken}


def _montecarlo_worst(runner, scenario: Scenario, obj: Objective, *, engine: str, friction: str, budget: int,
                      duration: float, seed: int) -> dict[str, Any]:  # fmt: skip
    """Monte Carlo over ``budget`` runs (the box's vertices + samples, ``seed``): its worst run and its worst vertex.

    A box with more vertices than ``budget`` runs every vertex and no sample.
    """
    h, _ = choose_dt([scenario.replace(duration=duration)], None, duration)
    n = max(0, budget - scenario.box.n_vertices)
    tasks = chunk_tasks(scenario, McSettings(engine=engine, friction=friction, n=n, seed=seed,
                                             chunk_size=DEFAULT_CHUNK_SIZE, duration=duration, dt=None))  # fmt: skip
    chunks: list[dict[str, NDArray[Any]]] = []
    counts = np.zeros(2, dtype=np.int64)
    for index, res in runner.map(run_chunk, [(t.index, t) for t in tasks]):
        if not isinstance(res, tuple):
            raise SimulationError(f"falsify: Monte Carlo chunk {index} (seed {seed}) failed on every try: {res.error}")
        cols = res[0]
        cols["objective"] = obj.values(cols, duration)
        if obj.set_name is not None:
            counts = np.add(counts, broken_runs(cols, obj.set_name))
        chunks.append(cols)
    chunks.sort(key=lambda c: int(c["chunk"][0]))

    def pick(rows: list[dict[str, NDArray[Any]]]) -> dict[str, Any]:
        row = worst_rows(rows, "objective", largest=obj.largest)
        plant = {k: float(row[k]) for k in PLANT_COLUMNS}
        e0 = (float(row["e0_e1"]), float(row["e0_e2"]))
        return {
            "value": float(row["objective"]),
            "kind": str(row["kind"]),
            "run": int(row["run"]),
            "plant": plant,
            "e0": list(e0),
            "replay": replay_command(scenario, plant, e0, engine=engine, friction=friction, duration=duration, dt=h),
        }

    return {"n_runs": budget, "seed": seed, "worst": pick(chunks), "worst_vertex": pick(chunks[:1]),
            "covered": int(counts[0]), "broken": int(counts[1])}  # fmt: skip


def format_result(res: dict[str, Any]) -> str:
    """A few lines for people."""
    w = res["worst"]
    lines = [
        f"{res['scenario']} ({res['engine']}): worst {res['objective']} over {res['evaluations']} runs "
        f"({res['batches']} batches, {res['cma_runs']} CMA-ES runs) on {res['where']}: {w['value']:.10g} "
        f"[{res['unit']}, {res['worse_is']} is worse], found by the {w['stage']} stage"
        + (" at a corner of the box and start set" if w["at_corner"] else ""),
        f"  plant {', '.join(f'{k}={v:.6g}' for k, v in w['plant'].items())}; "
        f"e0 = ({w['e0'][0]:.6g}, {w['e0'][1]:.6g})",
        f"  replay: {w['replay']} --json  (field {w['replay_field']})",
    ]
    mc = res.get("montecarlo")
    if mc is not None:
        m, v = mc["worst"], mc["worst_vertex"]
        verdict = "the search is worse" if res["search_is_worse"] else "Monte Carlo is as bad or worse"
        lines += [
            f"Monte Carlo over {mc['n_runs']} runs (seed {mc['seed']}): worst {m['value']:.10g} "
            f"({m['kind']} {m['run']}); "
            f"worst vertex {v['value']:.10g}; search - Monte Carlo = {res['search_minus_montecarlo']:+.4g}: {verdict}",
            f"  replay: {m['replay']} --json",
        ]
    v = res["verdict"]
    if v["verdict"] is None:
        lines.append(f"verdict: none ({v['why']})")
    else:
        lines.append(f"verdict: {v['verdict']}: {v['broken']} of the {v['covered']} runs that {v['set']}'s claim "
                     "covers break it" + (" (the worst is replayed above)" if v["broken"] else ""))  # fmt: skip
    lines.append(f"wall {res['wall_s']:.1f} s")
    return "\n".join(lines)
