"""Monte Carlo over the uncertainty box: many plants and initial states, in chunks, on one machine or a cluster.

:func:`run_montecarlo` draws ``n`` plants uniformly from the scenario's box (plus its vertices, 32 for
the paper's ±20 % box) and, for each, an initial error uniformly inside the scenario's starting set (Δδ for case A,
Ω for B and C; uniform in the set's (e1, s) box), runs them and reports, per set, the fraction of runs
that stayed inside, the worst margin, the worst plant and margin quantiles.

The work is split into seeded chunks (:mod:`smc_mujoco.studies.mc_chunks`), each a pure function of its
task, so this process, a ``LocalCluster`` or a remote cluster (:mod:`smc_mujoco.studies.distributed`)
give bit-identical rows for the same seed and chunk size; the summary (:mod:`smc_mujoco.studies.mc_summary`)
does not depend on the chunks' order. With ``out`` the rows stream into a Parquet dataset
(:mod:`smc_mujoco.studies.dataset`) and the summary is computed from it; ``resume`` continues such a
dataset without redoing its finished chunks.
"""

from __future__ import annotations

import contextlib
import dataclasses
import errno
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from smc_mujoco.errors import OutputError, SimulationError, UsageError, require_choice, require_positive
from smc_mujoco.servo.scenario import Scenario
from smc_mujoco.sim.budget import Estimate, available_cores, require
from smc_mujoco.sim.timestep import choose_dt
from smc_mujoco.studies.mc_chunks import (
    PLANT_COLUMNS,
    SAMPLE_DT,
    ChunkTask,
    McSettings,
    chunk_inputs,
    chunk_layout,
    chunk_tasks,
    draw_initial_errors,
    errors_from_unit,
    plants_from_unit,
    run_chunk,
    run_columns,
)
from smc_mujoco.studies.mc_summary import QUANTILES, Summary, format_result, replay_command, worst_rows
from smc_mujoco.theory.sets import start_set

__all__ = [
    "DEFAULT_CHUNK_SIZE", "DEFAULT_DURATION", "PLANT_COLUMNS", "QUANTILES", "SAMPLE_DT", "ChunkTask", "McSettings",
    "Summary", "chunk_inputs", "chunk_layout", "chunk_tasks", "draw_initial_errors", "errors_from_unit",
    "format_result", "plants_from_unit", "replay_command", "require_count", "run_chunk", "run_columns",
    "run_montecarlo", "settings_of", "start_set", "worst_rows",
]  # fmt: skip

#: Default horizon cap, s: the sets are decided within the first periods of the 1 s reference.
DEFAULT_DURATION = 2.0
#: Sampled plants per chunk by default: one batch of this size holds ~150 MB of recording per second simulated.
DEFAULT_CHUNK_SIZE = 2000


# -------------------------------------------------------------------------------------------- the run


def _estimate(todo: list[tuple[int, ChunkTask]], *, engine: str, workers: int, steps: int, stride: int) -> Estimate:
    """The chunks still to run, as one estimate: each worker holds one chunk's recordings at a time."""
    largest = max((t.n_runs for _, t in todo), default=0)
    cores = workers if workers > 1 else available_cores()  # a worker runs one numba thread, this process all
    return Estimate("montecarlo run", sum(t.n_runs for _, t in todo), steps, steps // stride + 1,
                    largest * min(workers, max(1, len(todo))), engine, cores)  # fmt: skip


def require_count(name: str, value: object, minimum: int) -> int:
    """``value`` as an int >= ``minimum``, or UsageError."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise UsageError(f"{name}={value!r} must be an integer >= {minimum}")
    return int(value)


def settings_of(scenario: Scenario, settings: McSettings) -> dict[str, Any]:
    """What decides the rows of a run (the manifest's settings; a resume must repeat them exactly).

    The design's own e_per, design e(0) and reference are recorded where they are not the paper's, so a
    dataset of a paper scenario keeps the settings it always had.
    """
    box = scenario.box
    controller = {k: getattr(scenario, k) for k in ("case", "law", "k", "gamma", "lam", "u_max", "sample_rate")}
    paper = Scenario("paper", "A", "atan", 1.0, 1.0, (0.0, 0.0))
    for key in ("e_per", "design_e0"):
        if getattr(scenario, key) != getattr(paper, key):
            controller[key] = getattr(scenario, key)
    extra: dict[str, Any] = {}
    if scenario.reference != paper.reference:
        from smc_mujoco.theory.enclosures import reference_record

        extra["reference"] = reference_record(scenario.reference)
    s = settings
    if s.variant is not None:
        extra["variant"] = dataclasses.asdict(s.variant)
    return extra | {
        "scenario": scenario.name,
        "controller": controller,
        # ranges only where the box has some, so that a dataset of a box without them resumes as before
        "box": {"rel": box.rel, "names": list(box.names), "nominal": box.nominal.as_dict()}
        | ({"ranges": [list(r) for r in box.ranges]} if box.ranges else {}),
        "engine": s.engine,
        "friction": s.friction,
        "n": s.n,
        "seed": s.seed,
        "chunk_size": s.chunk_size,
        "duration": s.duration,
        "dt": s.dt,
    }


def run_montecarlo(  # noqa: PLR0913 - public entry point, one keyword-only option per flag of its command (see CONTRIBUTING.md)
    scenario: Scenario, *, engine: str = "ode", friction: str = "callback", n: int = 1000, seed: int = 0,
    duration: float | None = None, dt: float | None = None, chunk_size: int = DEFAULT_CHUNK_SIZE, workers: int = 1,
    scheduler: str | None = None, out: str | Path | None = None, resume: str | Path | None = None,
    quiet: bool = True, stage_lines: bool = False, variant: Any = None,
) -> dict[str, Any]:  # fmt: skip
    """Run ``n`` sampled plants plus the box's vertices, each from its own drawn initial error, in chunks.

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
        variant: a plant variant every run takes (an experiment's [variant]; None: the servo of Eq. 26); the ODE
            engine steps a chunk's plants as one batch, MuJoCo one plant after another.

    Returns:
        a JSON-ready dict: settings, per-set results (``sets``), margin quantiles, wall time and
        plant-steps per second.

    Raises:
        UsageError: bad settings, an unreachable scheduler, a dataset that is not one or was made otherwise.
        SimulationError: chunks that failed on every try, with their indices and seeds (the others are kept).
    """
    from smc_mujoco.progress import stage_printer
    from smc_mujoco.sim import engines
    from smc_mujoco.studies.distributed import require_workers

    require_choice("engine", engine, engines.ENGINES)
    n = require_count("n", n, 0)
    chunk_size = require_count("chunk_size", chunk_size, 1)
    seed = require_count("seed", seed, 0)
    require_workers(workers)
    T = min(scenario.duration, DEFAULT_DURATION) if duration is None else require_positive("duration", duration)
    st0 = start_set(scenario)
    h, n_steps = choose_dt([scenario.replace(duration=T)], dt, T)
    run = McSettings(engine=engine, friction=friction, n=n, seed=int(seed), chunk_size=chunk_size, duration=T, dt=dt,
                     variant=variant)  # fmt: skip
    settings = settings_of(scenario, run)
    tasks = chunk_tasks(scenario, run)
    say = stage_printer("montecarlo", quiet=quiet)
    summary = Summary(scenario)
    t_start = time.perf_counter()
    with contextlib.ExitStack() as held:  # the dataset's lock, from the first look at it to the summary
        disk = _Disk(held, out=out, resume=resume, settings=settings, tasks=tasks)
        todo = [(t.index, t) for t in tasks if t.index not in disk.done]
        job = _Job(tasks, todo, disk, summary, say, quiet or stage_lines, stage_lines)
        est = _estimate(todo, engine=engine, workers=workers, steps=n_steps, stride=max(1, round(SAMPLE_DT / h)))
        if scheduler is None:  # a cluster's cores are known once it answers (below), still before anything is written
            require(est, say)
        try:
            ran = _on_cluster(job, workers, scheduler, est, t_start)
        except KeyboardInterrupt:
            raise disk.interrupted() from None
        folder, done = disk.folder, disk.done
        if ran.failures:
            raise _failed(ran.failures, tasks, seed, len(done), folder)
        quantiles = _summarize(summary, folder, say)
    facts = {"dt": h, "steps": n_steps, "stride": max(1, round(SAMPLE_DT / h)), "friction": friction} | ran.facts
    return _result(scenario, settings, st0.label, job, ran, quantiles, facts, n_steps * ran.runs_now)


@dataclass(frozen=True)
class _Job:
    """A run's chunks and where they go.

    Attributes:
        tasks: every chunk of the run; ``todo`` the ``(index, task)`` of those not yet done.
        disk: the dataset (or none) the chunks go to; ``summary`` the running summary.
        say: the stage printer; ``quiet``: no per-chunk progress; ``stage_lines``: a line per stage.
    """

    tasks: list[ChunkTask]
    todo: list[tuple[int, ChunkTask]]
    disk: _Disk
    summary: Summary
    say: Callable[[str], None]
    quiet: bool
    stage_lines: bool


class _Ran(NamedTuple):
    """What running the chunks left: start-up time (s), where they ran, then :func:`_run_chunks`'s results."""

    startup: float
    where: str
    failures: list
    facts: dict[str, Any]
    sim_wall: float
    runs_now: int
    wall: float


def _on_cluster(job: _Job, workers: int, scheduler: str | None, est: Estimate, t_start: float) -> _Ran:
    """Start the cluster, check the estimate against its cores, create the dataset and run the chunks to do."""
    from smc_mujoco.studies.distributed import ChunkRunner

    with ChunkRunner(workers, scheduler) as runner:
        if scheduler is not None:
            require(dataclasses.replace(est, cores=runner.parallelism), job.say)
        startup, where = time.perf_counter() - t_start, runner.where
        job.disk.create()  # once the cluster is there: a refusal before leaves nothing
        done = job.disk.done
        if job.stage_lines or done:
            job.say(f"{len(job.todo)} of {len(job.tasks)} chunks to run ({len(done)} done in {job.disk.folder}) on "
                    f"{where}" if done else f"{len(job.tasks)} chunks on {where}")  # fmt: skip
        return _Ran(startup, where, *_run_chunks(runner, job.todo, job.disk, job.summary, quiet=job.quiet))


def _result(scenario: Scenario, settings: dict[str, Any], start_label: str, job: _Job, ran: _Ran,
            quantiles: dict[str, Any], facts: dict[str, Any], plant_steps: int) -> dict[str, Any]:  # fmt: skip
    """The JSON-ready result of :func:`run_montecarlo` (``settings``: :func:`settings_of`'s; ``plant_steps``:
    the steps run here, plants times steps)."""
    n = settings["n"]
    replay = {"engine": settings["engine"], "friction": settings["friction"], "duration": settings["duration"],
              "dt": facts["dt"]}  # fmt: skip
    folder, wall = job.disk.folder, ran.wall
    return {
        "scenario": scenario.name,
        "engine": settings["engine"],
        "friction": facts["friction"],
        "n_samples": n,
        "n_vertices": scenario.box.n_vertices,
        "n_runs": scenario.box.n_vertices + n,
        "seed": settings["seed"],
        "start_set": start_label,
        "duration": facts["steps"] * facts["dt"],
        "dt": facts["dt"],
        "steps": facts["steps"],
        "stride": facts["stride"],
        "sets": (sets := job.summary.sets_result(replay)),
        "verdict": "fails" if any(r.get("verdict") == "fails" for r in sets.values()) else "holds",
        "margin_quantiles": quantiles,
        "chunk_size": settings["chunk_size"],
        "n_chunks": len(job.tasks),
        "chunks_run": len(job.todo),
        "chunks_resumed": len(job.tasks) - len(job.todo),
        "where": ran.where,
        "dataset": str(folder) if folder is not None else None,
        "startup_wall_s": ran.startup,
        "wall_s": wall,
        "sim_wall_s": ran.sim_wall,
        "plant_steps_per_s": plant_steps / wall if wall > 0 and plant_steps else math.nan,
    }


def _summarize(summary: Summary, folder: Path | None, say) -> dict[str, Any]:
    """The margin quantiles; with a dataset, the summary is taken from its files (one chunk, one column at a time)."""
    from smc_mujoco.studies import dataset

    if folder is None:
        return summary.quantiles()
    say(f"summary from the dataset in {folder}")
    for cols in dataset.iter_chunks(folder):
        summary.add(cols, keep_margins=False)
    names = [st.name for st in summary.sets] + (["Theta"] if summary.scenario.case == "B" else [])
    column = {nm: f"{nm}_margin" if nm != "Theta" else "Theta_bounds_margin" for nm in names}
    return summary.quantiles({nm: dataset.read_column(folder, col) for nm, col in column.items()})


class _Disk:
    """Where a run's chunks go: nothing, a new dataset (``out``) or one taken up (``resume``), locked while in use.

    Args:
        held: the run's exit stack (it holds the folder's lock until the run ends).
        out: folder of a new dataset, or None.
        resume: folder of a dataset to continue, or None.
        settings: the run's settings (:func:`settings_of`).
        tasks: every chunk of the run.
    """

    def __init__(self, held: contextlib.ExitStack, *, out: str | Path | None, resume: str | Path | None,
                 settings: dict[str, Any], tasks: list[ChunkTask]) -> None:  # fmt: skip
        from smc_mujoco.files import folder_lock
        from smc_mujoco.studies import dataset

        self.held, self.settings, self.n_chunks = held, settings, len(tasks)
        self.folder: Path | None = None
        self.new = resume is None and out is not None
        self.done: dict[int, dict[str, Any]] = {}
        if resume is not None:
            if out is not None and Path(out) != Path(resume):
                raise UsageError(
                    f"--out {str(out)!r} and --resume {str(resume)!r} differ; --resume writes into its folder"
                )
            dataset.read_manifest(resume)  # a folder, and a dataset: before the lock makes a file in it
            self.folder = Path(resume)
            held.enter_context(folder_lock(self.folder, what=f"--resume {str(resume)!r}"))
            self.done = dataset.resume_chunks(self.folder, settings, {t.index: t.n_runs for t in tasks})
        elif out is not None:
            self.folder = dataset.check_out(out)

    def create(self) -> None:
        """Write the manifest of the chunks verified done: a new dataset's folder is made and locked first."""
        from smc_mujoco.files import ensure_dir, folder_lock
        from smc_mujoco.studies import dataset

        if self.folder is None:
            return
        if self.new:
            ensure_dir(self.folder)
            self.held.enter_context(folder_lock(self.folder, what=f"--out {str(self.folder)!r}"))
            dataset.check_out(self.folder)  # another run may have finished a dataset here since the first look
        dataset.write_manifest(self.folder, self.settings, self.done, self.n_chunks)

    def add(self, k: int, cols: dict[str, Any]) -> None:
        """Write chunk ``k`` and the manifest that lists it."""
        from smc_mujoco.studies import dataset

        assert self.folder is not None
        try:
            self.done[k] = dataset.write_chunk(self.folder, k, cols, self.settings)
            dataset.write_manifest(self.folder, self.settings, self.done, self.n_chunks)
        except OutputError as exc:  # a full disk: what is done stays, and the way on is --resume
            raise OutputError(
                str(exc.filename), exc.errno or errno.EIO,
                f"{exc.strerror}; the chunks written before it are kept: make room and continue with "
                f"--resume {self.folder}",
            ) from None

    def interrupted(self) -> KeyboardInterrupt:
        """The interruption, with what is complete on disk and how to go on."""
        from smc_mujoco.studies import dataset

        if self.folder is None:
            return KeyboardInterrupt()
        if not (self.folder / dataset.MANIFEST).is_file():  # stopped before the cluster was up: nothing to resume
            return KeyboardInterrupt(f"nothing was written to {self.folder}")
        return KeyboardInterrupt(
            f"{len(self.done)} of {self.n_chunks} chunks are complete in {self.folder}; "
            f"continue with --resume {self.folder}"
        )


def _run_chunks(runner, todo: list[tuple[int, ChunkTask]], disk: _Disk, summary: Summary, *, quiet: bool):
    """Run ``todo`` on ``runner``; each chunk goes to the dataset (or the summary) as it comes.

    Returns:
        ``(failures, facts, sim_wall, runs_now, wall)``: the chunks that failed on every try, the last chunk's
        facts, the engines' own wall time, the runs done now and the wall time of the loop.
    """
    from smc_mujoco.progress import bar
    from smc_mujoco.studies.distributed import ChunkFailure

    failures: list[ChunkFailure] = []
    facts: dict[str, Any] = {}
    sim_wall, runs_now = 0.0, 0
    t0 = time.perf_counter()
    with bar(len(todo), "montecarlo", unit="chunk", quiet=quiet) as progress:
        for k, res in runner.map(run_chunk, todo):
            if isinstance(res, ChunkFailure):
                failures.append(res)
                continue
            cols, facts = res
            sim_wall += facts["sim_wall_s"]
            runs_now += len(cols["run"])
            if disk.folder is not None:
                disk.add(k, cols)
            else:
                summary.add(cols)
            progress.update(1)
            elapsed = time.perf_counter() - t0
            progress.set_postfix_str(f"{runs_now / elapsed:.3g} runs/s" if elapsed > 0 else "")
    return failures, facts, sim_wall, runs_now, time.perf_counter() - t0


def _failed(failures: list, tasks: list[ChunkTask], seed: int, n_done: int, folder: Path | None) -> SimulationError:
    """The error for chunks that failed on every try: the first with its runs and seed, the others counted."""
    f = failures[0]
    more = (f" and {len(failures) - 1} other chunk(s) ({', '.join(str(x.index) for x in failures[1:6])})"
            if len(failures) > 1 else "")  # fmt: skip
    kept = f"; the {n_done} finished chunks are in {folder}, rerun with --resume {folder}" if folder else ""
    first, last = tasks[f.index].first_run, tasks[f.index].first_run + tasks[f.index].n_runs - 1
    return SimulationError(
        f"chunk {f.index} (runs {first}..{last}, seed {seed}: SeedSequence({seed}).spawn({len(tasks)})[{f.index}])"
        f"{more} failed on every try: {f.error}{kept}"
    )
