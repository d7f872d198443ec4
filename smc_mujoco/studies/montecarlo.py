"""Monte Carlo over the uncertainty box: many plants and initial states, in chunks, on one machine or a cluster.

:func:`run_montecarlo` draws ``n`` plants uniformly from the scenario's ±20 % box (plus its 32
vertices) and, for each, an initial error uniformly inside the scenario's starting set (Delta_delta
for case A, Omega for B and C; uniform in the set's (e1, s) box), runs them and reports, per set,
the fraction of runs that stayed inside, the worst margin, the worst plant and margin quantiles.
Membership over the run is exact (every integration step, from the engine's per-step statistics),
so the recording may be decimated.

The work is split into chunks (:func:`chunk_layout`): chunk 0 holds the 32 vertices, chunks 1, 2, ...
``chunk_size`` sampled plants each. Chunk ``k`` draws its plants, then its initial errors, from its own
generator ``default_rng(SeedSequence(seed).spawn(n_chunks)[k])``, and :func:`run_chunk` (a pure function
of the chunk's :class:`ChunkTask`) runs it as one batch in the chosen engine and returns one row per run.
The rows therefore do not depend on where or in which order the chunks run: this process, a
``LocalCluster`` or a remote cluster (:mod:`smc_mujoco.studies.distributed`) give bit-identical rows for
the same seed and chunk size. With ``out`` the rows stream into a Parquet dataset
(:mod:`smc_mujoco.studies.dataset`) and the summary is computed from it; ``resume`` continues such a
dataset without redoing its finished chunks.
"""

from __future__ import annotations

import math
import shlex
import time
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from smc_mujoco.errors import SimulationError, UsageError, require_choice, require_positive
from smc_mujoco.sim.scenario import SCENARIOS, Scenario
from smc_mujoco.sim.timestep import choose_dt
from smc_mujoco.theory.sets import EXIT_TOL, ErrorSet, sets_for, start_set, theta

#: Default horizon cap, s: the sets are decided within the first periods of the 1 s reference.
DEFAULT_DURATION = 2.0
#: Spacing of the recorded samples (first exit / entry times, reaching time), s.
SAMPLE_DT = 1e-3
#: Sampled plants per chunk by default: one batch of this size holds ~150 MB of recording per second simulated.
DEFAULT_CHUNK_SIZE = 2000
#: Probabilities of the margin quantiles in the summary.
QUANTILES: tuple[float, ...] = (0.0, 0.001, 0.01, 0.1, 0.5)
#: Plant parameters, in the dataset's column order.
PLANT_COLUMNS: tuple[str, ...] = ("J", "Fs", "Fc", "vs", "sigma", "TL")


def errors_from_unit(st: ErrorSet, u_e1: NDArray[np.float64], u_s: NDArray[np.float64]) -> NDArray[np.float64]:
    """Initial errors (e1, e2), (n, 2), from unit coordinates in the set's (e1, s) box, each (n,) in [0, 1]."""
    e1 = st.e1_max * (2.0 * u_e1 - 1.0)
    s = st.s_lo + (st.s_hi - st.s_lo) * u_s
    return np.stack([e1, s - st.lam * e1], axis=1)


def draw_initial_errors(st: ErrorSet, n: int, rng: np.random.Generator) -> NDArray[np.float64]:
    """``n`` initial errors (e1, e2) uniform in the set's (e1, s) box, (n, 2). Faces have measure zero."""
    u_e1 = rng.random(n)
    return errors_from_unit(st, u_e1, rng.random(n))


def plants_from_unit(scenario: Scenario, u: NDArray[np.float64]) -> list:
    """Plants of the scenario's box from unit coordinates, (n, len(box.names)) in [0, 1]: lower + (upper - lower) u."""
    box = scenario.box
    lo = np.array([box.lower(k) for k in box.names])
    hi = np.array([box.upper(k) for k in box.names])
    vals = lo + (hi - lo) * u
    return [box.nominal.replace(**{k: float(v) for k, v in zip(box.names, row, strict=True)}) for row in vals]


def boundary_layer(scenario: Scenario) -> float | None:
    """The boundary layer delta = lambda e_per of cases A and C (Eq. 24 with the paper's e_per), rad/s."""
    return scenario.lam * math.pi / 3600 if scenario.case in ("A", "C") else None


# -------------------------------------------------------------------------------------------- chunks


def chunk_layout(n: int, chunk_size: int) -> list[tuple[str, int, int]]:
    """``(kind, first run, runs)`` of each chunk: the 32 vertices, then ``n`` samples ``chunk_size`` at a time."""
    out = [("vertex", 0, 32)]
    for first in range(0, n, chunk_size):
        out.append(("sample", 32 + first, min(chunk_size, n - first)))
    return out


@dataclass(frozen=True)
class ChunkTask:
    """Everything one chunk needs; :func:`run_chunk` is a pure function of it.

    Attributes:
        index: the chunk's index.
        seed: the run's root seed (the chunk's generator is the ``index``-th spawn of it, passed in ``chunk_seed``).
        chunk_seed: this chunk's own seed sequence.
        scenario: controller, case and box.
        engine: "ode" or "mujoco".
        friction: the engine's friction mode.
        duration: horizon, s.
        dt: step, s (None: the engines' rule, the same for every chunk since it depends on the box only).
        kind: "vertex" (the box's corners), "sample" (drawn) or "given" (``points``).
        first_run: run index of the chunk's first row.
        n_runs: rows in the chunk.
        points: for "given": (n_runs, len(box.names) + 2) unit coordinates (plant, then e1 and s of the start set).
    """

    index: int
    seed: int
    chunk_seed: np.random.SeedSequence | None
    scenario: Scenario
    engine: str
    friction: str
    duration: float
    dt: float | None
    kind: str
    first_run: int
    n_runs: int
    points: NDArray[np.float64] | None = None


def chunk_tasks(
    scenario: Scenario, *, engine: str, friction: str, n: int, seed: int, chunk_size: int, duration: float,
    dt: float | None,
) -> list[ChunkTask]:
    """The chunks of a Monte Carlo run, their seeds spawned from ``seed``."""
    layout = chunk_layout(n, chunk_size)
    seeds = np.random.SeedSequence(seed).spawn(len(layout))
    return [
        ChunkTask(k, seed, ss, scenario, engine, friction, duration, dt, kind, first, m)
        for k, ((kind, first, m), ss) in enumerate(zip(layout, seeds, strict=True))
    ]


def chunk_inputs(task: ChunkTask) -> tuple[list, NDArray[np.float64]]:
    """The chunk's plants and initial errors (n_runs, 2), from its own generator (plants first)."""
    from smc_mujoco.studies.distributed import injected_failure

    injected_failure(task.index)
    sc, st0 = task.scenario, start_set(task.scenario)
    d = len(sc.box.names)
    if task.kind == "given":
        u = np.asarray(task.points, dtype=np.float64)
        return plants_from_unit(sc, u[:, :d]), errors_from_unit(st0, u[:, d], u[:, d + 1])
    rng = np.random.default_rng(task.chunk_seed)
    plants = sc.box.vertices() if task.kind == "vertex" else plants_from_unit(sc, rng.random((task.n_runs, d)))
    return plants, draw_initial_errors(st0, len(plants), rng)


def run_chunk(task: ChunkTask) -> tuple[dict[str, NDArray[Any]], dict[str, Any]]:
    """Run one chunk as one batch; returns its per-run columns (each (n_runs,)) and the run's facts.

    The facts: ``dt``, ``steps``, ``stride``, ``friction`` (the engine's mode) and ``sim_wall_s``.
    """
    plants, e0 = chunk_inputs(task)
    sc = task.scenario
    batch = [
        sc.replace(plant=p, box=sc.box, e0=(float(a), float(b)), duration=task.duration)
        for p, (a, b) in zip(plants, e0, strict=True)
    ]
    h, _ = choose_dt(batch, task.dt, task.duration)
    stride = max(1, round(SAMPLE_DT / h))
    traj = _simulate(
        batch, engine=task.engine, friction=task.friction, dt=task.dt, duration=task.duration, stride=stride
    )
    m = len(batch)
    cols: dict[str, NDArray[Any]] = {
        "run": task.first_run + np.arange(m, dtype=np.int64),
        "chunk": np.full(m, task.index, dtype=np.int64),
        "row": np.arange(m, dtype=np.int64),
        "seed": np.full(m, task.seed, dtype=np.int64),
        "kind": np.array([task.kind] * m, dtype=str),
    }
    for name in PLANT_COLUMNS:
        cols[name] = np.array([getattr(p, name) for p in plants], dtype=np.float64)
    cols["e0_e1"] = np.ascontiguousarray(e0[:, 0])
    cols["e0_e2"] = np.ascontiguousarray(e0[:, 1])
    cols.update(run_columns(traj, batch, sc))
    facts = {"dt": traj.dt, "steps": traj.steps, "stride": traj.stride, "friction": traj.friction_mode,
             "sim_wall_s": traj.wall_s}  # fmt: skip
    return cols, facts


def run_columns(traj, batch: list[Scenario], scenario: Scenario) -> dict[str, NDArray[Any]]:
    """Every metric, set margin and verdict of each run of ``traj``, as columns (each (N,)).

    Metrics: the engine's per-step statistics, TV(u) per second and (cases A, C) the reaching time of
    the boundary layer (first recorded sample with |s| <= delta; NaN if never). Per fixed set ``S``:
    ``S_start_margin``, ``S_margin`` (exact smallest margin over every step), ``S_inside`` (stayed in the
    closure), ``S_first_exit`` and ``S_first_entry`` (recorded, s; NaN never), ``S_stays_after_entry``.
    Case B adds each run's own Theta (Eq. 11): ``Theta_margin``, ``Theta_inside``, ``Theta_bounds_margin``
    (Eq. 7 and Eq. 10), ``Theta_bounds_hold`` and ``Theta_s0_above_chatter``.
    """
    from smc_mujoco.sim.metrics import reaching_time

    cols: dict[str, NDArray[Any]] = {k: np.asarray(v, dtype=np.float64) for k, v in traj.stats.items()}
    cols["tv_u_per_s"] = traj.stats["tv_u"] / traj.duration
    delta = boundary_layer(scenario)
    if delta is not None:
        cols["reaching_time"] = reaching_time(traj, delta)
    for st in sets_for(scenario):
        if st.name == "Theta":
            continue
        exact = st.stats_margin(traj.stats)
        rec = st.margin(traj.e1, traj.e2)
        out_ = rec < -EXIT_TOL
        in_ = ~out_
        entered = in_.any(axis=1)
        first_in = np.argmax(in_, axis=1)
        after = np.arange(traj.t.size)[None, :] >= first_in[:, None]
        cols[f"{st.name}_start_margin"] = rec[:, 0].copy()
        cols[f"{st.name}_margin"] = exact
        cols[f"{st.name}_inside"] = exact >= -EXIT_TOL
        cols[f"{st.name}_first_exit"] = np.where(out_.any(axis=1), traj.t[np.argmax(out_, axis=1)], np.nan)
        cols[f"{st.name}_first_entry"] = np.where(entered, traj.t[first_in], np.nan)
        cols[f"{st.name}_stays_after_entry"] = entered & np.all(in_ | ~after, axis=1)
    if scenario.case == "B":
        cols.update(_theta_columns(traj, batch))
    return cols


def _theta_columns(traj, batch: list[Scenario]) -> dict[str, NDArray[Any]]:
    """Each run's own Theta (Eq. 11 from its e(0)): the one-sided set, and the bounds of Eq. 7 and Eq. 10."""
    N = len(batch)
    inside = np.empty(N)
    bounds = np.empty(N)
    for i, sc in enumerate(batch):
        th = theta(sc.e0, sc.lam)
        st = {k: v[i : i + 1] for k, v in traj.stats.items()}
        inside[i] = th.stats_margin(st)[0]
        s0 = abs(th.s_hi - th.s_lo)
        ms = (s0 - st["max_abs_s"][0]) / s0 if s0 > 0 else -st["max_abs_s"][0]
        bounds[i] = min(ms, (th.e1_max - st["max_abs_e1"][0]) / th.e1_half)  # Eq. 7, Eq. 10
    # a run whose |s(0)| is below the discrete sgn law's chatter amplitude cannot keep |s| <= |s(0)|
    s0 = np.array([abs(sc.e0[1] + sc.lam * sc.e0[0]) for sc in batch])
    band = np.nan_to_num(traj.stats["tail_max_abs_s"], nan=0.0)
    return {
        "Theta_margin": inside,
        "Theta_inside": inside >= -EXIT_TOL,
        "Theta_bounds_margin": bounds,
        "Theta_bounds_hold": bounds >= -EXIT_TOL,
        "Theta_s0_above_chatter": s0 > band,
    }


def _simulate(batch: list[Scenario], *, engine: str, **options: Any):
    """The engine's batch run; MuJoCo with its C-level callbacks (bit-identical, faster) where it can."""
    from smc_mujoco.sim import engines

    if engine == "mujoco":
        try:
            return engines.simulate(batch, engine=engine, callbacks="native", **options)
        except UsageError as exc:
            if "callbacks" not in str(exc):
                raise
    return engines.simulate(batch, engine=engine, **options)


# -------------------------------------------------------------------------------------------- summary

_ROW_KEYS: tuple[str, ...] = ("run", "chunk", "row", "seed", "kind", *PLANT_COLUMNS, "e0_e1", "e0_e2")


def _lexmin(values: NDArray[np.float64], runs: NDArray[np.int64]) -> int:
    """Position of the smallest value, ties to the smallest run index (so any chunk order gives the same)."""
    v = values.min()
    ties = np.flatnonzero(values == v)
    return int(ties[np.argmin(runs[ties])])


def _nan_reduce(fn, current: float, values: NDArray[np.float64]) -> float:
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return current
    x = float(fn(finite))
    return x if math.isnan(current) else float(fn([current, x]))


class Summary:
    """Fractions, worst cases and margins over runs, accumulated chunk by chunk in any order.

    The result does not depend on how the runs are split into chunks or on their order (counts add,
    minima break ties by run index), so the summary of a dataset read from disk equals the one taken
    while the chunks came in.

    Args:
        scenario: the run's scenario (its sets).
    """

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.sets = [st for st in sets_for(scenario) if st.name != "Theta"]
        self.n = 0
        self.acc: dict[str, dict[str, Any]] = {
            st.name: {"n_in": 0, "n_stayed": 0, "worst": None, "drop": -math.inf, "exit": math.nan, "n_out": 0,
                      "n_out_stays": 0, "entry": math.nan}  # fmt: skip
            for st in self.sets
        }
        self.theta: dict[str, Any] = {"inside": 0, "hold": 0, "n_clear": 0, "clear_hold": 0, "worst": None}
        self.margins: dict[str, list[NDArray[np.float64]]] = {}

    def _keep_worst(self, slot: dict[str, Any], cols: dict[str, NDArray[Any]], idx: NDArray[np.int64],
                    margin: NDArray[np.float64]) -> None:  # fmt: skip
        j = idx[_lexmin(margin[idx], cols["run"][idx])]
        key = (float(margin[j]), int(cols["run"][j]))
        if slot["worst"] is None or key < slot["worst"][0]:
            slot["worst"] = (key, {k: cols[k][j] for k in _ROW_KEYS})

    def add(self, cols: dict[str, NDArray[Any]], *, keep_margins: bool = True) -> None:
        """Take in one chunk's columns (as :func:`run_chunk` returns them or a chunk file holds them)."""
        self.n += len(cols["run"])
        for st in self.sets:
            a = self.acc[st.name]
            start, exact = cols[f"{st.name}_start_margin"], cols[f"{st.name}_margin"]
            started_in = start >= -EXIT_TOL
            if keep_margins:
                self.margins.setdefault(st.name, []).append(exact)
            idx = np.flatnonzero(started_in)
            if idx.size:
                a["n_in"] += idx.size
                a["n_stayed"] += int((exact[idx] >= -EXIT_TOL).sum())
                self._keep_worst(a, cols, idx, exact)
                a["drop"] = max(a["drop"], float((start[idx] - exact[idx]).max()))
                a["exit"] = _nan_reduce(np.min, a["exit"], cols[f"{st.name}_first_exit"][idx])
            out = np.flatnonzero(~started_in)
            if out.size:
                a["n_out"] += out.size
                a["n_out_stays"] += int(cols[f"{st.name}_stays_after_entry"][out].sum())
                a["entry"] = _nan_reduce(np.max, a["entry"], cols[f"{st.name}_first_entry"][out])
        if self.scenario.case == "B":
            t = self.theta
            bounds, clear = cols["Theta_bounds_margin"], cols["Theta_s0_above_chatter"].astype(bool)
            if keep_margins:
                self.margins.setdefault("Theta", []).append(bounds)
            t["inside"] += int((cols["Theta_margin"] >= -EXIT_TOL).sum())
            t["hold"] += int((bounds >= -EXIT_TOL).sum())
            t["n_clear"] += int(clear.sum())
            t["clear_hold"] += int((bounds[clear] >= -EXIT_TOL).sum())
            self._keep_worst(t, cols, np.arange(bounds.size), bounds)

    def sets_result(self, replay: dict[str, Any]) -> dict[str, Any]:
        """Per set, the keys of ``run_montecarlo(...)["sets"]``; ``replay`` holds the replay command's settings."""
        out: dict[str, Any] = {}
        n = max(self.n, 1)
        for st in self.sets:
            a = self.acc[st.name]
            r: dict[str, Any] = {"label": st.label, "started_inside": a["n_in"] / n}
            if a["n_in"]:
                r.update(
                    stayed_inside=a["n_stayed"] / a["n_in"],
                    n_left=a["n_in"] - a["n_stayed"],
                    worst_margin=a["worst"][0][0],
                    largest_drop_from_start=a["drop"],
                    worst=self._worst(a["worst"], replay),
                    earliest_exit=None if math.isnan(a["exit"]) else a["exit"],
                )
            if a["n_out"]:
                r.update(
                    entered_and_stayed=a["n_out_stays"] / a["n_out"],
                    latest_entry=None if math.isnan(a["entry"]) else a["entry"],
                )
            out[st.name] = r
        if self.scenario.case == "B":
            t = self.theta
            out["Theta"] = {
                "label": "Θ from each run's e(0) (Eq. 11)",
                "stayed_inside": t["inside"] / n,
                "bounds_hold": t["hold"] / n,
                "bounds_hold_s0_above_chatter": t["clear_hold"] / t["n_clear"] if t["n_clear"] else None,
                "n_s0_within_chatter": self.n - t["n_clear"],
                "worst_margin": t["worst"][0][0],
                "worst": self._worst(t["worst"], replay),
                "note": "stayed_inside: the one-sided set, whose closed face s = 0 the discrete sgn law's chatter "
                "crosses; bounds_hold: |s| <= |s(0)| (Eq. 7) and |e1| <= max(|e1(0)|, |s(0)|/lambda) (Eq. 10) at "
                "every step; bounds_hold_s0_above_chatter: the same among runs whose |s(0)| exceeds the chatter "
                "amplitude (tail max |s|)",
            }
        return out

    def _worst(self, slot: tuple[tuple[float, int], dict[str, Any]], replay: dict[str, Any]) -> dict[str, Any]:
        (margin, run), row = slot
        plant = {k: float(row[k]) for k in PLANT_COLUMNS}
        e0 = (float(row["e0_e1"]), float(row["e0_e2"]))
        return {
            "index": run,
            "kind": str(row["kind"]),
            "margin": margin,
            "plant": plant,
            "e0": list(e0),
            "chunk": int(row["chunk"]),
            "row": int(row["row"]),
            "seed": int(row["seed"]),
            "replay": replay_command(self.scenario, plant, e0, **replay),
        }

    def quantiles(self, margins: dict[str, NDArray[np.float64]] | None = None) -> dict[str, dict[str, float]]:
        """Margin quantiles per set (:data:`QUANTILES`), from ``margins`` or the margins kept by :meth:`add`."""
        if margins is None:
            margins = {k: np.concatenate(v) for k, v in self.margins.items()}
        return {k: {f"{q:g}": float(np.quantile(v, q)) for q in QUANTILES} for k, v in margins.items() if v.size}


def replay_command(
    scenario: Scenario, plant: dict[str, float], e0: tuple[float, float], *, engine: str, friction: str,
    duration: float, dt: float,
) -> str:
    """The ``smc-mujoco simulate`` command that runs one plant of a study alone (floats written exactly).

    The step is always written: ``simulate --param`` centres its box on the given plant, and the default
    step follows the box's smallest J, so without ``--dt`` the replay would take another step.
    """
    args = ["smc-mujoco", "simulate", "--scenario", scenario.name, "--engine", engine]
    if friction != "callback":
        args += ["--friction", friction]
    args += ["--duration", repr(float(duration)), "--dt", repr(float(dt))]
    base = SCENARIOS.get(scenario.name)
    if base is not None:
        flags = {"law": "--law", "k": "--k", "gamma": "--gamma", "lam": "--lambda", "u_max": "--u-max",
                 "sample_rate": "--sample-rate"}  # fmt: skip
        for field, flag in flags.items():
            value = getattr(scenario, field)
            if value != getattr(base, field) and value is not None:
                args += [flag, value if isinstance(value, str) else repr(float(value))]
    for name in PLANT_COLUMNS:
        if plant[name] != getattr(scenario.plant, name):
            args += ["--param", f"{name}={plant[name]!r}"]
    args.append(f"--e0={e0[0]!r},{e0[1]!r}")
    return shlex.join(args)


# -------------------------------------------------------------------------------------------- the run


def require_count(name: str, value: object, minimum: int) -> int:
    """``value`` as an int >= ``minimum``, or UsageError."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise UsageError(f"{name}={value!r} must be an integer >= {minimum}")
    return int(value)


def settings_of(
    scenario: Scenario, *, engine: str, friction: str, n: int, seed: int, chunk_size: int, duration: float,
    dt: float | None,
) -> dict[str, Any]:
    """What decides the rows of a run (the manifest's settings; a resume must repeat them exactly)."""
    box = scenario.box
    return {
        "scenario": scenario.name,
        "controller": {k: getattr(scenario, k) for k in ("case", "law", "k", "gamma", "lam", "u_max", "sample_rate")},
        "box": {"rel": box.rel, "names": list(box.names), "nominal": box.nominal.as_dict()},
        "engine": engine,
        "friction": friction,
        "n": n,
        "seed": seed,
        "chunk_size": chunk_size,
        "duration": duration,
        "dt": dt,
    }


def run_montecarlo(
    scenario: Scenario,
    *,
    engine: str = "ode",
    friction: str = "callback",
    n: int = 1000,
    seed: int = 0,
    duration: float | None = None,
    dt: float | None = None,
    chunk_size: int = DEFAULT_CHUNK_SIZE,
    workers: int = 1,
    scheduler: str | None = None,
    out: str | Path | None = None,
    resume: str | Path | None = None,
    quiet: bool = True,
    stage_lines: bool = False,
) -> dict[str, Any]:
    """Run ``n`` sampled plants plus the 32 vertices, each from its own drawn initial error, in chunks.

    Args:
        scenario: controller, case (its sets) and box.
        engine: "ode" or "mujoco".
        friction: the engine's friction mode.
        n: random plants besides the vertices (>= 0).
        seed: root of every chunk's seed (plants and initial errors).
        duration: horizon, s (default: the scenario's, capped at :data:`DEFAULT_DURATION`).
        dt: step, s (default: the engines' rule, which depends on the box only).
        chunk_size: sampled plants per chunk (>= 1); part of the seeding, so of the results.
        workers: worker processes (1: this process; > 1: an embedded LocalCluster).
        scheduler: address of an existing Dask scheduler (``tcp://HOST:PORT``) instead of ``workers``.
        out: folder of a new Parquet dataset (one file per chunk and a manifest).
        resume: folder of an earlier run's dataset to continue (its settings must equal these).
        quiet: print no progress.
        stage_lines: progress as one line per stage even on a terminal (for ``--json``).

    Returns:
        a JSON-ready dict: settings, per-set results (``sets``), margin quantiles, wall time and
        plant-steps per second.

    Raises:
        UsageError: bad settings, an unreachable scheduler, a dataset that is not one or was made otherwise.
        SimulationError: chunks that failed on every try, with their indices and seeds (the others are kept).
    """
    from smc_mujoco.outputs.files import ensure_dir
    from smc_mujoco.outputs.progress import bar, stage_printer
    from smc_mujoco.sim import engines
    from smc_mujoco.studies import dataset
    from smc_mujoco.studies.distributed import ChunkFailure, ChunkRunner, require_workers

    require_choice("engine", engine, engines.ENGINES)
    n = require_count("n", n, 0)
    chunk_size = require_count("chunk_size", chunk_size, 1)
    require_workers(workers)
    T = min(scenario.duration, DEFAULT_DURATION) if duration is None else require_positive("duration", duration)
    st0 = start_set(scenario)
    h, n_steps = choose_dt([scenario.replace(duration=T)], dt, T)
    settings = settings_of(scenario, engine=engine, friction=friction, n=n, seed=int(seed), chunk_size=chunk_size,
                           duration=T, dt=dt)  # fmt: skip
    tasks = chunk_tasks(scenario, engine=engine, friction=friction, n=n, seed=int(seed), chunk_size=chunk_size,
                        duration=T, dt=dt)  # fmt: skip
    folder: Path | None = None
    done: set[int] = set()
    if resume is not None:
        if out is not None and Path(out) != Path(resume):
            raise UsageError(f"--out {str(out)!r} and --resume {str(resume)!r} differ; --resume writes into its folder")
        body = dataset.read_manifest(resume)
        dataset.check_settings(resume, body["settings"], settings)
        folder = Path(resume)
        done = dataset.done_chunks(folder) & set(range(len(tasks)))
    elif out is not None:
        folder = dataset.check_out(out)
    todo = [(t.index, t) for t in tasks if t.index not in done]

    say = stage_printer("montecarlo", quiet=quiet)
    summary = Summary(scenario)
    failures: list[ChunkFailure] = []
    facts: dict[str, Any] = {}
    sim_wall = 0.0
    runs_now = 0
    t_start = time.perf_counter()
    try:
        with ChunkRunner(workers, scheduler) as runner:
            startup = time.perf_counter() - t_start
            where = runner.where
            if folder is not None and resume is None:  # created once the cluster is there: a refusal leaves nothing
                ensure_dir(folder)
                dataset.write_manifest(folder, settings, done, len(tasks))
            if stage_lines or done:
                say(f"{len(todo)} of {len(tasks)} chunks to run ({len(done)} done in {folder}) on {where}"
                    if done else f"{len(tasks)} chunks on {where}")  # fmt: skip
            t0 = time.perf_counter()
            with bar(len(todo), "montecarlo", unit="chunk", quiet=quiet or stage_lines) as progress:
                for k, res in runner.map(run_chunk, todo):
                    if isinstance(res, ChunkFailure):
                        failures.append(res)
                        continue
                    cols, facts = res
                    sim_wall += facts["sim_wall_s"]
                    runs_now += len(cols["run"])
                    if folder is not None:
                        dataset.write_chunk(folder, k, cols)
                        done.add(k)
                        dataset.write_manifest(folder, settings, done, len(tasks))
                    else:
                        summary.add(cols)
                    progress.update(1)
                    elapsed = time.perf_counter() - t0
                    progress.set_postfix_str(f"{runs_now / elapsed:.3g} runs/s" if elapsed > 0 else "")
            wall = time.perf_counter() - t0
    except KeyboardInterrupt:
        if folder is None:
            raise
        raise KeyboardInterrupt(
            f"{len(done)} of {len(tasks)} chunks are complete in {folder}; continue with --resume {folder}"
        ) from None
    if failures:
        f = failures[0]
        more = f" and {len(failures) - 1} other chunk(s) ({', '.join(str(x.index) for x in failures[1:6])})" if len(
            failures) > 1 else ""  # fmt: skip
        kept = f"; the {len(done)} finished chunks are in {folder}, rerun with --resume {folder}" if folder else ""
        first, last = tasks[f.index].first_run, tasks[f.index].first_run + tasks[f.index].n_runs - 1
        raise SimulationError(
            f"chunk {f.index} (runs {first}..{last}, "
            f"seed {seed}: SeedSequence({seed}).spawn({len(tasks)})[{f.index}]){more} failed on every try: "
            f"{f.error}{kept}"
        )
    quantiles = None
    if folder is not None:
        say(f"summary from the dataset in {folder}")
        for cols in dataset.iter_chunks(folder):
            summary.add(cols, keep_margins=False)
        names = [st.name for st in summary.sets] + (["Theta"] if scenario.case == "B" else [])
        cols_q = {nm: dataset.read_column(folder, f"{nm}_margin" if nm != "Theta" else "Theta_bounds_margin")
                  for nm in names}  # fmt: skip
        quantiles = summary.quantiles(cols_q)
    else:
        quantiles = summary.quantiles()
    replay = {"engine": engine, "friction": friction, "duration": T, "dt": facts.get("dt", h)}
    N = 32 + n
    plant_steps = n_steps * runs_now
    return {
        "scenario": scenario.name,
        "engine": engine,
        "friction": facts.get("friction", friction),
        "n_samples": n,
        "n_vertices": 32,
        "n_runs": N,
        "seed": int(seed),
        "start_set": st0.label,
        "duration": facts.get("steps", n_steps) * facts.get("dt", h),
        "dt": facts.get("dt", h),
        "steps": facts.get("steps", n_steps),
        "stride": facts.get("stride", max(1, round(SAMPLE_DT / h))),
        "sets": summary.sets_result(replay),
        "margin_quantiles": quantiles,
        "chunk_size": chunk_size,
        "n_chunks": len(tasks),
        "chunks_run": len(todo),
        "chunks_resumed": len(tasks) - len(todo),
        "where": where,
        "dataset": str(folder) if folder is not None else None,
        "startup_wall_s": startup,
        "wall_s": wall,
        "sim_wall_s": sim_wall,
        "plant_steps_per_s": plant_steps / wall if wall > 0 and plant_steps else math.nan,
    }


def worst_rows(columns: Iterable[dict[str, NDArray[Any]]], value: str, *, largest: bool) -> dict[str, Any] | None:
    """The row with the largest (or smallest) finite ``value`` over chunks of columns, ties to the smallest run."""
    best: tuple[float, int] | None = None
    row: dict[str, Any] | None = None
    for cols in columns:
        v = np.asarray(cols[value], dtype=np.float64)
        v = -v if largest else v
        ok = np.flatnonzero(np.isfinite(v))
        if not ok.size:
            continue
        j = ok[_lexmin(v[ok], cols["run"][ok])]
        key = (float(v[j]), int(cols["run"][j]))
        if best is None or key < best:
            best, row = key, {k: (c[j].item() if hasattr(c[j], "item") else c[j]) for k, c in cols.items()}
    return row


def format_result(res: dict[str, Any]) -> str:
    """A few lines for people."""
    lines = [
        f"{res['scenario']} ({res['engine']}/{res['friction']}): {res['n_runs']} runs ({res['n_vertices']} vertices + "
        f"{res['n_samples']} samples, seed {res['seed']}), e(0) drawn in {res['start_set']}, {res['duration']:g} s, "
        f"dt = {res['dt']:.3g} s; {res['n_chunks']} chunks on {res['where']}",
    ]
    for name, r in res["sets"].items():
        parts = [f"{name:6} {r['label']}"]
        if "stayed_inside" in r:
            parts.append(f"stayed inside {r['stayed_inside']:.1%}")
        if "bounds_hold" in r:
            parts.append(f"Eq. 7/10 bounds hold {r['bounds_hold']:.1%}")
            if r.get("bounds_hold_s0_above_chatter") is not None:
                parts.append(f"{r['bounds_hold_s0_above_chatter']:.1%} where |s(0)| exceeds the chatter")
        if "entered_and_stayed" in r:
            parts.append(f"entered and stayed {r['entered_and_stayed']:.1%}")
        if "worst_margin" in r:
            w = r["worst"]
            e0 = f"({w['e0'][0]:.4g}, {w['e0'][1]:.4g})"
            parts.append(f"worst margin {r['worst_margin']:.4g} ({w['kind']} {w['index']}, e0 = {e0})")
        lines.append("; ".join(parts))
        if "worst" in r:
            lines.append(f"       replay: {r['worst']['replay']}")
    if res.get("dataset"):
        lines.append(f"dataset: {res['dataset']} ({res['chunks_run']} chunks run now, {res['chunks_resumed']} resumed)")
    rate = res["plant_steps_per_s"]
    lines.append(
        f"wall {res['wall_s']:.2f} s, {rate:.3g} plant-steps/s ({res['steps']} steps x {res['n_runs']} runs)"
        if rate == rate else f"wall {res['wall_s']:.2f} s (every chunk was already done)"
    )
    return "\n".join(lines)
