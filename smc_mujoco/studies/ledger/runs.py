"""The simulations the claims ledger is evaluated on, collected once: :func:`collect_runs`.

The seven paper scenarios plus one design below the Eq. 16 bound (:func:`flagged_design`) in every
engine column; ODE batches over the ±20 % box (its 32 vertices and seeded random samples); the
step-size study of claim 6 and the gain study of claim 10; the analytic invariance check. The
MuJoCo columns run in worker processes while the ODE batches run here, the numba threads throttled
so that neither side spins against the other.
"""

from __future__ import annotations

import concurrent.futures
import concurrent.futures.process
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from smc_mujoco.errors import SimulationError, UsageError
from smc_mujoco.interrupts import deferred_signals
from smc_mujoco.printed import U_AFTER
from smc_mujoco.servo.params import ServoParams, UncertaintyBox
from smc_mujoco.servo.reference import PERIOD
from smc_mujoco.servo.scenario import SCENARIOS, Scenario
from smc_mujoco.sim.timestep import choose_dt
from smc_mujoco.sim.trajectory import Trajectory
from smc_mujoco.studies.ledger.model import ENGINE_LABELS
from smc_mujoco.studies.ledger.proofs import Proofs, collect_proofs
from smc_mujoco.studies.ledger.sweeps import GainStudy, StepPoint, run_gain_study, run_step_study
from smc_mujoco.studies.ledger.tolerances import BOX_SAMPLE_DT
from smc_mujoco.theory.design import atan_gain_bound, design_case
from smc_mujoco.theory.invariance import InvarianceReport, check_invariance
from smc_mujoco.theory.sets import EXIT_TOL

#: Claim 10: the gain of the flagged design, as a fraction of the Eq. 16 bound.
LOW_K_FRAC = 0.88
#: Recorded-sample spacing of the nominal batches, s (the box batches': :data:`.tolerances.BOX_SAMPLE_DT`).
NOMINAL_SAMPLE_DT = 1e-4

FLAGGED_NAME = "A-origin-low-k"

#: The box batches: scenarios, the tail start of their statistics (s). Claim 9 reads C-1's tail from 0.05 s.
BOX_GROUPS: dict[str, tuple[tuple[str, ...], float]] = {
    "A": (("A-origin", "A-edge-pos", "A-edge-neg"), 1.0),
    "B": (("B-1", "B-2", "B-3"), 1.0),
    "C": (("C-1",), U_AFTER),
}


@dataclass(frozen=True)
class BoxBatch:
    """One ODE batch over the box: row ``r`` runs ``scenarios[r]``; each scenario's first row is the nominal plant.

    Attributes:
        group: the group's name (a key of :data:`BOX_GROUPS`).
        scenarios: (N,) the scenario of each row.
        traj: the batch's trajectory, N plants.
        plant_index: (N,) -1 for the nominal plant, 0..n_vertices-1 for a vertex, then the random samples.
    """

    group: str
    scenarios: tuple[Scenario, ...]
    traj: Trajectory
    plant_index: tuple[int, ...]

    def rows(self, name: str) -> NDArray[np.intp]:
        """Rows of scenario ``name`` over the box (the nominal row excluded)."""
        return np.array([r for r, sc in enumerate(self.scenarios) if sc.name == name and self.plant_index[r] >= 0])

    def nominal_row(self, name: str) -> int:
        """The nominal plant's row of scenario ``name``."""
        return next(r for r, sc in enumerate(self.scenarios) if sc.name == name and self.plant_index[r] < 0)


@dataclass(frozen=True)
class Runs:
    """Everything the claims are evaluated on (see :func:`collect_runs`).

    Attributes:
        scenarios: the nominal scenarios, in the row order of every nominal batch.
        nominal: engine label -> the nominal batch of that column.
        not_run: engine label -> why the column did not run.
        box_plants: the box's vertices, then its random samples.
        n_vertices: how many of ``box_plants`` are vertices.
        box: group -> its :class:`BoxBatch`.
        step_study: claim 6's study, one point per step of :data:`smc_mujoco.studies.ledger.sweeps.STEP_STUDY_DT`.
        gain_study: claim 10's study.
        invariance: scenario name -> its analytic invariance check.
        settings: the run's settings as written into report.json.
        timings: stage -> wall-clock seconds.
        proofs: the interval proofs and claim 3's readings (:mod:`smc_mujoco.studies.ledger.proofs`), or None.
        box_search: claim id -> its box search (:class:`smc_mujoco.studies.ledger.search.BoxSearch`).
        box_search_why: why there is no box search, when there is none.
    """

    scenarios: list[Scenario]
    nominal: dict[str, Trajectory]
    not_run: dict[str, str]
    box_plants: list[ServoParams]
    n_vertices: int
    box: dict[str, BoxBatch]
    step_study: tuple[StepPoint, ...]
    gain_study: GainStudy
    invariance: dict[str, InvarianceReport]
    settings: dict[str, Any]
    timings: dict[str, float] = field(default_factory=dict)
    proofs: Proofs | None = None
    box_search: dict[int, Any] = field(default_factory=dict)
    box_search_why: str = "no box search was requested"

    def index(self, name: str) -> int:
        """Row of scenario ``name`` in the nominal batches."""
        return [s.name for s in self.scenarios].index(name)


def flagged_design() -> Scenario:
    """A-origin with k below the Eq. 16 bound (:data:`LOW_K_FRAC` of it): the design claim 10 shows."""
    d = design_case("A")
    bound = atan_gain_bound(d.h, d.gamma, d.delta)
    return SCENARIOS["A-origin"].replace(name=FLAGGED_NAME, k=float(round(LOW_K_FRAC * bound, 1)))


def _engine_batch(label: str, scenarios: list[Scenario], options: dict[str, Any]) -> Trajectory:
    """Run one nominal batch in the engine named by ``label`` ("ode", "mujoco/<friction>").

    MuJoCo runs with the engine's default callbacks (``auto``: the C-level ones where this process allows
    them, bit-identical to the Python ones and a few times faster).
    """
    from smc_mujoco.sim import engines

    engine, _, friction = label.partition("/")
    return engines.simulate(scenarios, engine=engine, friction=friction or "callback", warn=False, **options)


def _ode_threads(*, reserve: int) -> Callable[[], None]:
    """Leave ``reserve`` cores to the MuJoCo workers while the ODE batches run here; returns the undo.

    Oversubscribed numba threads spin against the workers: on 2 cores with 2 workers, one ODE thread
    finishes the whole ledger sooner than two.
    """
    if reserve <= 0:
        return lambda: None
    import os

    import numba

    before = numba.get_num_threads()
    numba.set_num_threads(max(1, min(before, (os.cpu_count() or 1) - reserve)))
    return lambda: numba.set_num_threads(before)


def _period_dt(scenarios: Sequence[Scenario], sample_dt: float) -> tuple[float, int]:
    """A step no longer than the default whose recorded samples divide the reference period exactly."""
    h0, _ = choose_dt(list(scenarios), None, max(sc.duration for sc in scenarios))
    stride = max(1, round(sample_dt / h0))
    m = math.ceil(PERIOD / (h0 * stride) - 1e-9) * stride  # steps per period, a multiple of stride
    return PERIOD / m, stride


def _say(progress: Callable[[str], None] | None, text: str) -> None:
    if progress is not None:
        progress(text)


def _box_batches(
    plants: list[ServoParams], duration: float, timings: dict[str, float], progress: Callable[[str], None] | None
) -> dict[str, BoxBatch]:
    """The ODE batches over the box, one per group of :data:`BOX_GROUPS`: every scenario at its nominal plant
    and at each of ``plants``, ``duration`` s (3 s at least for group A: claim 4 compares the last period
    with the one before, both after the first)."""
    p_index = (-1, *range(len(plants)))
    batches: dict[str, BoxBatch] = {}
    for g, (names, tail) in BOX_GROUPS.items():
        dur = max(duration, 3.0) if g == "A" else duration
        t0 = time.perf_counter()
        rows = [
            SCENARIOS[n].replace(plant=p, box=SCENARIOS[n].box, duration=dur)
            for n in names
            for p in [SCENARIOS[n].plant, *plants]
        ]
        hg, sg = _period_dt(rows, BOX_SAMPLE_DT)
        tr = _engine_batch("ode", rows, {"dt": hg, "stride": sg, "tail_from": tail})
        batches[g] = BoxBatch(g, tuple(rows), tr, p_index * len(names))
        timings[f"ode box {g}"] = time.perf_counter() - t0
        _say(progress, f"ode box {g}: {len(rows)} runs x {dur:g} s, {tr.steps} steps, {timings[f'ode box {g}']:.1f} s")
    return batches


def _new_pool(workers: int) -> concurrent.futures.ProcessPoolExecutor:
    """A ``spawn`` process pool of ``workers`` workers; none starts before the first submit."""
    import multiprocessing

    from smc_mujoco.interrupts import ignore_ctrl_c

    # a Ctrl-C at the terminal reaches the workers too: the run acts on it here and ends them
    return concurrent.futures.ProcessPoolExecutor(
        max_workers=workers, mp_context=multiprocessing.get_context("spawn"), initializer=ignore_ctrl_c
    )


def _start_columns(
    pool: concurrent.futures.ProcessPoolExecutor, labels: list[str], scenarios: list[Scenario], options: dict[str, Any]
) -> dict[str, Any]:
    """Submit one MuJoCo column per worker; returns label -> (start time, future)."""
    return {lab: (time.perf_counter(), pool.submit(_engine_batch, lab, scenarios, options)) for lab in labels}


def _finish_column(
    lab: str,
    futures: dict[str, Any],
    scenarios: list[Scenario],
    options: dict[str, Any],
    timings: dict[str, float],
    progress: Callable[[str], None] | None,
) -> Trajectory:
    """The MuJoCo column ``lab``: its worker's result, or run here if it has no worker or the worker broke."""
    t0 = time.perf_counter()
    if lab in futures:
        started, fut = futures[lab]
        if not fut.done():
            _say(progress, f"waiting for {lab} (started {time.perf_counter() - started:.0f} s ago)")
        try:
            result = fut.result()
            timings[lab] = time.perf_counter() - started
            return result
        except concurrent.futures.process.BrokenProcessPool:
            _say(progress, f"{lab}: worker process failed; running it here")
    result = _engine_batch(lab, scenarios, options)
    timings[lab] = time.perf_counter() - t0
    return result


@dataclass(frozen=True)
class _Plan:
    """What :func:`collect_runs` was asked for, resolved: horizons (s), the nominal step (s), the box sampling."""

    quick: bool
    n_samples: int
    seed: int
    proofs: bool
    T: float
    T_box: float
    h: float
    stride: int


def _checked_samples(engines: Sequence[str], n_samples: int | None, quick: bool) -> int:
    """The number of random box samples, after checking the engine columns and the count."""
    for lab in engines:
        if lab not in ENGINE_LABELS:
            raise UsageError(f"engine column {lab!r} is not known; allowed: {', '.join(ENGINE_LABELS)}")
    n_samples = (8 if quick else 32) if n_samples is None else int(n_samples)
    if n_samples < 0:
        raise UsageError(f"n_samples={n_samples!r} must be >= 0")
    return n_samples


def _timed(timings: dict[str, float], key: str, run: Callable[[], Any]) -> Any:
    """``run()``, its wall time stored under ``timings[key]``, s."""
    t0 = time.perf_counter()
    result = run()
    timings[key] = time.perf_counter() - t0
    return result


def _settings(plan: _Plan, box: UncertaintyBox, n_vertices: int) -> dict[str, Any]:
    """The settings the report prints: horizons, steps and the box sampling."""
    return {
        "quick": plan.quick,
        "duration_nominal_s": plan.T,
        "duration_box_s": plan.T_box,
        "dt_nominal_s": plan.h,
        "sample_dt_nominal_s": plan.h * plan.stride,
        "n_vertices": n_vertices,
        "n_samples": plan.n_samples,
        "seed": plan.seed,
        "box_rel": box.rel,
        "box_parameters": list(box.varying),
        "exit_tol": EXIT_TOL,
    }


def _ode_side(
    scenarios: list[Scenario], plan: _Plan, timings: dict[str, float], progress: Callable[[str], None] | None
) -> dict[str, Any]:
    """The box batches, the step and gain studies, the invariance check and the proofs: the fields of
    :class:`Runs` that do not depend on the engine columns."""
    box = UncertaintyBox()
    verts = box.vertices()
    plants = verts + box.sample(plan.n_samples, seed=plan.seed)
    batches = _box_batches(plants, plan.T_box, timings, progress)

    step_study = _timed(timings, "ode step study", lambda: run_step_study(plan.T_box))
    gain_study = _timed(timings, "ode gain study", lambda: run_gain_study(verts, plan.T_box))
    _say(progress, f"ode step and gain studies: {timings['ode step study'] + timings['ode gain study']:.1f} s")

    # the command's own sampling (check_invariance's defaults), so that the report's k_critical is the
    # number `smc-mujoco invariance` prints, not a coarser estimate of it
    inv = _timed(timings, "invariance", lambda: {sc.name: check_invariance(sc) for sc in scenarios})
    _say(progress, f"analytic invariance check, {len(inv)} designs: {timings['invariance']:.1f} s")
    proved = collect_proofs(scenarios, readings=not plan.quick, progress=progress) if plan.proofs else None
    if proved is not None:
        timings.update({f"proof {k}": v for k, v in proved.seconds.items()})
    return dict(
        scenarios=scenarios, box_plants=plants, n_vertices=len(verts), box=batches, step_study=step_study,
        gain_study=gain_study, invariance=inv, settings=_settings(plan, box, len(verts)), proofs=proved,
    )  # fmt: skip


def _ode_nominal(
    scenarios: list[Scenario], plan: _Plan, options: dict[str, Any], timings: dict[str, float],
    progress: Callable[[str], None] | None,
) -> Trajectory:  # fmt: skip
    """The ODE column of the nominal batch."""
    traj = _timed(timings, "ode nominal", lambda: _engine_batch("ode", scenarios, options))
    took = timings["ode nominal"]
    _say(progress, f"ode: {len(scenarios)} scenarios x {plan.T:g} s, dt = {plan.h:.3g} s, {took:.1f} s")
    return traj


def _search(
    box_search: Callable[[Runs], dict[int, Any]] | None, so_far: Runs, timings: dict[str, float],
    progress: Callable[[str], None] | None,
) -> dict[int, Any]:  # fmt: skip
    """The box search on the runs so far; {} when none was asked for."""
    if box_search is None:
        return {}
    searched = _timed(timings, "ode box search", lambda: box_search(so_far))
    _say(progress, f"box search, {len(searched)} claims: {timings['ode box search']:.1f} s")
    return searched


def _mujoco_columns(
    mj_labels: list[str], futures: dict[str, Any], scenarios: list[Scenario], options: dict[str, Any], runs: Runs,
    progress: Callable[[str], None] | None,
) -> None:  # fmt: skip
    """Each MuJoCo column into ``runs.nominal`` (or why it did not run into ``runs.not_run``)."""
    T = runs.settings["duration_nominal_s"]
    for lab in mj_labels:
        try:
            runs.nominal[lab] = _finish_column(lab, futures, scenarios, options, runs.timings, progress)
            _say(progress, f"{lab}: {len(scenarios)} scenarios x {T:g} s, {runs.timings[lab]:.1f} s")
        except (UsageError, SimulationError, ImportError, OSError) as exc:
            runs.not_run[lab] = f"{type(exc).__name__}: {exc}"
            _say(progress, f"{lab}: not run ({runs.not_run[lab]})")


def collect_runs(
    *, quick: bool = False, n_samples: int | None = None, seed: int = 0, engines: Sequence[str] = ENGINE_LABELS,
    progress: Callable[[str], None] | None = None, parallel: bool = False, proofs: bool = True,
    box_search: Callable[[Runs], dict[int, Any]] | None = None,
) -> Runs:  # fmt: skip
    """Simulate everything the ledger needs.

    Args:
        quick: 3 s nominal horizons (2 s for the B and C box batches) and 8 box samples, instead of 5 s
            (3 s) and 32; the A box batch always runs 3 s (claim 4 compares the last two periods after the first).
        n_samples: random box samples besides the 32 vertices (default 32, quick 8).
        seed: seed of the box samples.
        engines: engine columns to run (subset of :data:`ENGINE_LABELS`).
        progress: called with one line of text per stage (the CLI prints them on stderr).
        parallel: run the MuJoCo columns in worker processes (``spawn``) while the ODE batches run here
            (MuJoCo's callbacks are process-global, so one simulation per process). The calling
            script must guard its entry point (``if __name__ == "__main__":``), as the console command
            does; a pool that breaks anyway falls back to running the column here.
        proofs: run the interval proofs of the sets and the critical gain (a few seconds) and, unless
            ``quick``, claim 3's readings study (about ten seconds).
        box_search: called with the runs so far (the MuJoCo columns may still be running) to search the
            box for each claim's worst plant (:func:`smc_mujoco.studies.ledger.search.search_boxes`); None: no
            search, the box column is the sampling's alone.

    Returns:
        the :class:`Runs`.
    """
    t_all = time.perf_counter()
    n_samples = _checked_samples(engines, n_samples, quick)
    T = 3.0 if quick else 5.0
    T_box = 2.0 if quick else 3.0
    scenarios = [sc.replace(duration=T) for sc in SCENARIOS.values()] + [flagged_design().replace(duration=T)]
    h, stride = _period_dt(scenarios, NOMINAL_SAMPLE_DT)
    plan = _Plan(quick, n_samples, seed, proofs, T, T_box, h, stride)
    nominal_opts = {"dt": h, "stride": stride, "tail_from": 1.0}
    timings: dict[str, float] = {}
    nominal: dict[str, Trajectory] = {}
    not_run: dict[str, str] = {}

    # MuJoCo columns: start them first, in worker processes, so they overlap the ODE batches
    mj_labels = [lab for lab in engines if lab.startswith("mujoco")]
    # the pool and its workers start inside the try that ends them: a Ctrl-C or SIGTERM at any moment
    # after (even while the numba threads are set up) ends every worker; one during the start is held
    # until the pool holds every process it started (its workers and multiprocessing's resource tracker)
    pool: concurrent.futures.ProcessPoolExecutor | None = None
    futures: dict[str, Any] = {}
    threads: Callable[[], None] = lambda: None  # noqa: E731
    try:
        if mj_labels and parallel:
            with deferred_signals():
                pool = _new_pool(len(mj_labels))
                futures = _start_columns(pool, mj_labels, scenarios, nominal_opts)
            _say(progress, f"started {', '.join(mj_labels)}: {len(scenarios)} scenarios x {T:g} s in worker processes")
        threads = _ode_threads(reserve=len(futures))
        if "ode" in engines:
            nominal["ode"] = _ode_nominal(scenarios, plan, nominal_opts, timings, progress)
        fields = _ode_side(scenarios, plan, timings, progress)
        searched = _search(box_search, Runs(nominal=dict(nominal), not_run=dict(not_run), **fields), timings, progress)
        runs = Runs(
            nominal=nominal, not_run=not_run, timings=timings, box_search=searched,
            box_search_why="the box search ran" if box_search is not None else "no box search was requested", **fields,
        )  # fmt: skip
        _mujoco_columns(mj_labels, futures, scenarios, nominal_opts, runs, progress)
    except BaseException:
        if pool is not None:
            # Ctrl-C or an error here: do not wait a minute for the workers to finish their batches
            for proc in list(getattr(pool, "_processes", {}).values()):
                proc.terminate()
        raise
    finally:
        threads()
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
    timings["total"] = time.perf_counter() - t_all
    return runs
