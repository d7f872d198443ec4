"""Monte Carlo's chunks: the draws, one chunk's task, and the per-run columns a chunk returns.

Chunk 0 holds the box's vertices (32 for the paper's box), chunks 1, 2, ... ``chunk_size`` sampled plants each
(:func:`chunk_layout`). Chunk ``k`` draws its plants, then its initial errors, from its own generator
``default_rng(SeedSequence(seed).spawn(n_chunks)[k])``, and :func:`run_chunk` (a pure function of the
chunk's :class:`ChunkTask`) runs it as one batch in the chosen engine and returns one row per run, so the
rows do not depend on where or in which order the chunks run. Membership over a run is exact (every
integration step, from the engine's per-step statistics), so the recording may be decimated.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from smc_mujoco.servo.params import PARAM_NAMES
from smc_mujoco.servo.scenario import Scenario
from smc_mujoco.sim.timestep import choose_dt
from smc_mujoco.theory.design import boundary_layer
from smc_mujoco.theory.sets import EXIT_TOL, ErrorSet, sets_for, start_set, theta

#: Spacing of the recorded samples (first exit / entry times, reaching time), s.
SAMPLE_DT = 1e-3
#: Plant parameters, in the dataset's column order (the parameter order of :mod:`smc_mujoco.servo.params`).
PLANT_COLUMNS: tuple[str, ...] = PARAM_NAMES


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
    """Plants of the scenario's box from unit coordinates, (n, len(box.varying)) in [0, 1]: lower + (upper - lower) u.

    Every parameter that varies counts: those ``rel`` widens and those with a range of their own.
    """
    return scenario.box.from_unit(u)


# -------------------------------------------------------------------------------------------- chunks


def chunk_layout(n: int, chunk_size: int, n_vertices: int = 32) -> list[tuple[str, int, int]]:
    """``(kind, first run, runs)`` of each chunk: the box's ``n_vertices`` vertices, then ``n`` samples
    ``chunk_size`` at a time."""
    out = [("vertex", 0, n_vertices)]
    for first in range(0, n, chunk_size):
        out.append(("sample", n_vertices + first, min(chunk_size, n - first)))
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
        points: for "given": (n_runs, len(box.varying) + 2) unit coordinates (plant, then e1 and s of the start set).
        variant: the plant variant every run takes (:mod:`smc_mujoco.sim.variants`; None: the servo of Eq. 26).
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
    variant: Any = None


@dataclass(frozen=True)
class McSettings:
    """What decides a Monte Carlo run's rows besides its scenario (the manifest's settings,
    :func:`smc_mujoco.studies.montecarlo.settings_of`).

    Attributes:
        engine: "ode" or "mujoco".
        friction: the engine's friction mode.
        n: random plants besides the box's vertices (>= 0).
        seed: root of every chunk's seed (plants and initial errors).
        chunk_size: sampled plants per chunk (>= 1); part of the seeding, so of the results.
        duration: horizon, s.
        dt: step, s; None for the engines' rule.
        variant: a plant variant every run takes (None: the servo of Eq. 26).
    """

    engine: str
    friction: str
    n: int
    seed: int
    chunk_size: int
    duration: float
    dt: float | None
    variant: Any = None


def chunk_tasks(scenario: Scenario, settings: McSettings) -> list[ChunkTask]:
    """The chunks of a Monte Carlo run of ``scenario``, their seeds spawned from ``settings.seed``."""
    s = settings
    layout = chunk_layout(s.n, s.chunk_size, scenario.box.n_vertices)
    seeds = np.random.SeedSequence(s.seed).spawn(len(layout))
    return [
        ChunkTask(k, s.seed, ss, scenario, s.engine, s.friction, s.duration, s.dt, kind, first, m, variant=s.variant)
        for k, ((kind, first, m), ss) in enumerate(zip(layout, seeds, strict=True))
    ]


def chunk_inputs(task: ChunkTask) -> tuple[list, NDArray[np.float64]]:
    """The chunk's plants and initial errors (n_runs, 2), from its own generator (plants first)."""
    from smc_mujoco.studies.distributed import injected_failure

    injected_failure(task.index)
    sc, st0 = task.scenario, start_set(task.scenario)
    d = len(sc.box.varying)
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
    from smc_mujoco.sim import engines

    plants, e0 = chunk_inputs(task)
    sc = task.scenario
    batch = [
        sc.replace(plant=p, box=sc.box, e0=(float(a), float(b)), duration=task.duration)
        for p, (a, b) in zip(plants, e0, strict=True)
    ]
    h, _ = choose_dt(batch, task.dt, task.duration)
    stride = max(1, round(SAMPLE_DT / h))
    # callbacks="auto": MuJoCo's C-level callbacks where this process has none set (the same bits, faster)
    traj = engines.simulate(
        batch, engine=task.engine, friction=task.friction, dt=task.dt, duration=task.duration, stride=stride,
        warn=False, variant=task.variant,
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
    delta = boundary_layer(scenario.lam, scenario.e_per) if scenario.case in ("A", "C") else None  # Eq. 24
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
