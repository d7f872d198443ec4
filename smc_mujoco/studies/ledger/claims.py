"""The claims ledger: each of the paper's ten claims, evaluated in both models and across the box.

:func:`collect_runs` simulates what the claims need (the seven paper scenarios plus one design
below the Eq. 16 bound in every engine column; ODE batches over the ±20 % box: its 32 vertices
and seeded random samples; a step-size study; the analytic invariance check), :func:`ledger` turns
the runs into ``report.json`` content, :func:`format_table` / :func:`format_markdown` into text.

Columns: ``design`` (numbers from :mod:`smc_mujoco.theory.design`), ``analytic`` (:mod:`smc_mujoco.theory.invariance`),
``ode``, ``mujoco/callback`` and ``mujoco/native`` (nominal plant). A column whose engine could not run
says ``not run`` and why; nothing is estimated in its place.

Verdicts: ``holds`` (the statement is true in that model, within the stated tolerance), ``fails``
(a bound or an invariance is violated), ``not reproduced`` (a number the paper reads off a figure
that the model does not give; the model is not tuned to match), ``not run``, ``n/a``. Margins are
relative (dimensionless), >= 0 exactly when the claim holds; each claim says what it is relative to.
``docs/claims.md`` describes each check, ``docs/report-schema.json`` the file.
"""

from __future__ import annotations

import concurrent.futures
import concurrent.futures.process
import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from smc_mujoco.errors import SimulationError, UsageError
from smc_mujoco.outputs.files import format_value, jsonable
from smc_mujoco.printed import (
    FIG_E1_MAX,
    FIG_E2_MAX,
    PAPER_DESIGNS,
    PAPER_FIGURES,
    PAPER_SHORT,
    PAPER_TITLE,
    TRACK_T,
    U_AFTER,
    U_BOUND,
)  # fmt: skip
from smc_mujoco.servo.params import ServoParams, UncertaintyBox
from smc_mujoco.servo.reference import PERIOD
from smc_mujoco.sim.scenario import SCENARIOS, Scenario
from smc_mujoco.sim.timestep import choose_dt
from smc_mujoco.sim.trajectory import Trajectory
from smc_mujoco.theory.design import atan_gain_bound, design_case
from smc_mujoco.theory.invariance import InvarianceReport, check_invariance
from smc_mujoco.theory.sets import EXIT_TOL, ErrorSet, sets_for

SCHEMA_VERSION = 1
#: Engine columns of the simulated claims, in display order.
ENGINE_LABELS: tuple[str, ...] = ("ode", "mujoco/callback", "mujoco/native")
VERDICTS: tuple[str, ...] = ("holds", "fails", "not reproduced", "not run", "n/a")

# Tolerances (docs/claims.md explains each).
#: Claim 1: computed vs printed h may differ by the paper's rounding of intermediate terms.
H_RTOL = 2e-3
#: Claim 4: periodicity error max|e(t) - e(t - 1 s)| over the last period, relative to the orbit's amplitude.
PERIODIC_RTOL = 1e-3
#: Claim 6: "driven to the origin": tail max |e1| below this fraction of Omega's e1 bound (at the default step).
ORIGIN_FRAC = 1e-3
#: Claim 7: tracking band (fraction of the initial error; 5 % = 3 time constants 1/lambda) and the
#: allowance on the paper's 0.12 s, read off Fig. 6.
TRACK_FRAC, TRACK_READ_TOL = 0.05, 0.10
#: Claim 8: TV(u)/T of C-1 must be below this fraction of B-1's (same engine, same plant).
TV_RATIO_MAX = 1e-2
#: Claim 10: the gain of the flagged design, as a fraction of the Eq. 16 bound, and the gains of the study.
LOW_K_FRAC = 0.88
GAIN_STUDY_FRACS: tuple[float, ...] = (0.6, 0.8, 0.88, 0.95)
#: Claim 6: steps of the step-size study, s.
STEP_STUDY_DT: tuple[float, ...] = (4e-5, 2e-5, 1e-5, 5e-6)

#: Sampling of the analytic check in the ledger: points per face and reference phases (2 ms apart).
INV_POINTS, INV_PHASES = 61, 500
#: Recorded-sample spacing of the box batches, s (their statistics are exact over every step anyway).
BOX_SAMPLE_DT = 1e-3
NOMINAL_SAMPLE_DT = 1e-4

FLAGGED_NAME = "A-origin-low-k"


# ------------------------------------------------------------------------------------------ runs


@dataclass(frozen=True)
class BoxBatch:
    """One ODE batch over the box: row ``r`` runs ``scenarios[r]``; each scenario's first row is the nominal plant."""

    group: str
    scenarios: tuple[Scenario, ...]
    traj: Trajectory
    plant_index: tuple[int, ...]  # -1: nominal, 0..31: vertex, 32..: sample

    def rows(self, name: str) -> NDArray[np.intp]:
        """Rows of scenario ``name`` over the box (the nominal row excluded)."""
        return np.array([r for r, sc in enumerate(self.scenarios) if sc.name == name and self.plant_index[r] >= 0])

    def nominal_row(self, name: str) -> int:
        """The nominal plant's row of scenario ``name``."""
        return next(r for r, sc in enumerate(self.scenarios) if sc.name == name and self.plant_index[r] < 0)


@dataclass
class Runs:
    """Everything the claims are evaluated on (see :func:`collect_runs`)."""

    scenarios: list[Scenario]
    nominal: dict[str, Trajectory]
    not_run: dict[str, str]
    box_plants: list[ServoParams]
    n_vertices: int
    box: dict[str, BoxBatch]
    step_study: list[dict[str, float]]
    gain_study: dict[str, Any]
    invariance: dict[str, InvarianceReport]
    settings: dict[str, Any]
    timings: dict[str, float] = field(default_factory=dict)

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

    MuJoCo runs with its C-level callbacks (the same kernels, bit-identical, a few times faster)
    and falls back to the Python ones where this process already has callbacks installed.
    """
    from smc_mujoco.sim import engines

    engine, _, friction = label.partition("/")
    if engine != "mujoco":
        return engines.simulate(scenarios, engine=engine, friction=friction or "callback", **options)
    try:
        return engines.simulate(scenarios, engine=engine, friction=friction, callbacks="native", **options)
    except UsageError as exc:
        if "callbacks" not in str(exc):
            raise
        return engines.simulate(scenarios, engine=engine, friction=friction, callbacks="python", **options)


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


def collect_runs(
    *,
    quick: bool = False,
    n_samples: int | None = None,
    seed: int = 0,
    engines: Sequence[str] = ENGINE_LABELS,
    progress: Callable[[str], None] | None = None,
    parallel: bool = False,
) -> Runs:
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

    Returns:
        the :class:`Runs`.
    """
    t_all = time.perf_counter()
    for lab in engines:
        if lab not in ENGINE_LABELS:
            raise UsageError(f"engine column {lab!r} is not known; allowed: {', '.join(ENGINE_LABELS)}")
    n_samples = (8 if quick else 32) if n_samples is None else int(n_samples)
    if n_samples < 0:
        raise UsageError(f"n_samples={n_samples!r} must be >= 0")
    T = 3.0 if quick else 5.0
    T_box = 2.0 if quick else 3.0
    scenarios = [sc.replace(duration=T) for sc in SCENARIOS.values()] + [flagged_design().replace(duration=T)]
    h, stride = _period_dt(scenarios, NOMINAL_SAMPLE_DT)
    nominal_opts = {"dt": h, "stride": stride, "tail_from": 1.0}
    timings: dict[str, float] = {}
    nominal: dict[str, Trajectory] = {}
    not_run: dict[str, str] = {}

    # MuJoCo columns: start them first, in worker processes, so they overlap the ODE batches
    mj_labels = [lab for lab in engines if lab.startswith("mujoco")]
    futures = {}
    pool = None
    if mj_labels:
        try:
            import smc_mujoco.sim.mujoco.engine  # noqa: F401
        except ImportError as exc:
            for lab in mj_labels:
                not_run[lab] = f"the MuJoCo engine is not available ({exc})"
            mj_labels = []
    if mj_labels and parallel:
        import multiprocessing

        pool = concurrent.futures.ProcessPoolExecutor(
            max_workers=len(mj_labels), mp_context=multiprocessing.get_context("spawn")
        )
        for lab in mj_labels:
            futures[lab] = (time.perf_counter(), pool.submit(_engine_batch, lab, scenarios, nominal_opts))
        _say(progress, f"started {', '.join(mj_labels)}: {len(scenarios)} scenarios x {T:g} s in worker processes")
    threads = _ode_threads(reserve=len(futures))
    try:
        if "ode" in engines:
            t0 = time.perf_counter()
            nominal["ode"] = _engine_batch("ode", scenarios, nominal_opts)
            timings["ode nominal"] = time.perf_counter() - t0
            _say(progress, f"ode: {len(scenarios)} scenarios x {T:g} s, dt = {h:.3g} s, {timings['ode nominal']:.1f} s")

        box = UncertaintyBox()
        verts = box.vertices()
        plants = verts + box.sample(n_samples, seed=seed)
        p_index = (-1, *range(len(plants)))
        batches: dict[str, BoxBatch] = {}
        groups = {
            # claim 4 compares the last period with the one before, both after the first: 3 s at least
            "A": (["A-origin", "A-edge-pos", "A-edge-neg"], max(T_box, 3.0), 1.0),
            "B": (["B-1", "B-2", "B-3"], T_box, 1.0),
            "C": (["C-1"], T_box, U_AFTER),
        }
        for g, (names, dur, tail) in groups.items():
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
            _say(
                progress,
                f"ode box {g}: {len(rows)} runs x {dur:g} s, {tr.steps} steps, {timings[f'ode box {g}']:.1f} s",
            )

        t0 = time.perf_counter()
        step_study = _step_study(T_box)
        timings["ode step study"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        gain_study = _gain_study(verts, T_box)
        timings["ode gain study"] = time.perf_counter() - t0
        _say(progress, f"ode step and gain studies: {timings['ode step study'] + timings['ode gain study']:.1f} s")

        t0 = time.perf_counter()
        inv = {sc.name: check_invariance(sc, n_points=INV_POINTS, n_phase=INV_PHASES) for sc in scenarios}
        timings["invariance"] = time.perf_counter() - t0
        _say(progress, f"analytic invariance check, {len(inv)} designs: {timings['invariance']:.1f} s")

        for lab in mj_labels:
            t0 = time.perf_counter()
            try:
                result = None
                if pool is not None:
                    started, fut = futures[lab]
                    if not fut.done():
                        _say(progress, f"waiting for {lab} (started {time.perf_counter() - started:.0f} s ago)")
                    try:
                        result = fut.result()
                        timings[lab] = time.perf_counter() - started
                    except concurrent.futures.process.BrokenProcessPool:
                        _say(progress, f"{lab}: worker process failed; running it here")
                if result is not None:
                    nominal[lab] = result
                else:
                    nominal[lab] = _engine_batch(lab, scenarios, nominal_opts)
                    timings[lab] = time.perf_counter() - t0
                _say(progress, f"{lab}: {len(scenarios)} scenarios x {T:g} s, {timings[lab]:.1f} s")
            except (UsageError, SimulationError, ImportError, OSError) as exc:
                not_run[lab] = f"{type(exc).__name__}: {exc}"
                _say(progress, f"{lab}: not run ({not_run[lab]})")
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
    settings = {
        "quick": quick,
        "duration_nominal_s": T,
        "duration_box_s": T_box,
        "dt_nominal_s": h,
        "sample_dt_nominal_s": h * stride,
        "n_vertices": len(verts),
        "n_samples": n_samples,
        "seed": seed,
        "box_rel": box.rel,
        "box_parameters": list(box.names),
        "exit_tol": EXIT_TOL,
    }
    return Runs(
        scenarios=scenarios, nominal=nominal, not_run=not_run, box_plants=plants, n_vertices=len(verts), box=batches,
        step_study=step_study, gain_study=gain_study, invariance=inv, settings=settings, timings=timings,
    )  # fmt: skip


def _step_study(duration: float) -> list[dict[str, float]]:
    """Claim 6: B-1's tail error against the step (the sgn law's chatter scales with h)."""
    from smc_mujoco.sim.ode import simulate

    out = []
    for dt in STEP_STUDY_DT:
        tr = simulate(SCENARIOS["B-1"].replace(duration=duration), dt=dt, stride=1000, tail_from=1.0)
        out.append(
            {
                "dt": dt,
                "tail_max_abs_e1": float(tr.stats["tail_max_abs_e1"][0]),
                "tail_max_abs_s": float(tr.stats["tail_max_abs_s"][0]),
            }
        )
    return out


def _gain_study(vertices: list[ServoParams], duration: float) -> dict[str, Any]:
    """Claim 10: A-origin and A-edge-neg with gains below the Eq. 16 bound, nominal + every vertex."""
    from smc_mujoco.sim.ode import simulate

    d = design_case("A")
    bound = atan_gain_bound(d.h, d.gamma, d.delta)
    delta = next(s for s in sets_for(SCENARIOS["A-origin"]) if s.name == "Delta")
    rows: list[Scenario] = []
    keys: list[tuple[float, str, int]] = []
    for frac in GAIN_STUDY_FRACS:
        k = float(round(frac * bound, 1))
        for name in ("A-origin", "A-edge-neg"):
            base = SCENARIOS[name]
            for vi, p in enumerate([base.plant, *vertices]):
                rows.append(base.replace(k=k, plant=p, box=base.box, duration=duration, name=f"{name}-k{k:g}"))
                keys.append((k, name, vi - 1))
    tr = simulate(rows, duration=min(duration, 2.0), stride=1000, tail_from=1.0)
    margin = delta.stats_margin(tr.stats)
    study = []
    for frac in GAIN_STUDY_FRACS:
        k = float(round(frac * bound, 1))
        sel = [r for r, key in enumerate(keys) if key[0] == k]
        worst = min(sel, key=lambda r: margin[r])
        inv = check_invariance(SCENARIOS["A-origin"].replace(k=k), n_points=41, n_phase=250)
        study.append(
            {
                "k": k,
                "k_over_bound": k / bound,
                "flagged": not (k > bound),
                "analytic_holds": inv.holds,
                "analytic_worst_margin": inv.worst.worst_margin,
                "runs": len(sel),
                "fraction_in_delta": float(np.mean(margin[sel] >= -EXIT_TOL)),
                "worst_delta_margin": float(margin[worst]),
                "worst_run": f"{keys[worst][1]} vertex {keys[worst][2]}"
                if keys[worst][2] >= 0
                else f"{keys[worst][1]} nominal",
            }
        )
    return {"bound": bound, "h": d.h, "gamma": d.gamma, "delta": d.delta, "study": study}


# ------------------------------------------------------------------------------------------ metrics


def _set(sc: Scenario, name: str) -> ErrorSet:
    return next(s for s in sets_for(sc) if s.name == name)


def _settle(t: NDArray[np.float64], a: NDArray[np.float64], tol: float | NDArray[np.float64]) -> NDArray[np.float64]:
    """Per row, the first recorded time after which |a| stays <= tol (NaN if it is outside at the end)."""
    out_ = np.abs(a) > np.asarray(tol).reshape(-1, 1)
    last = out_.shape[1] - 1 - np.argmax(out_[:, ::-1], axis=1)
    res = np.where(out_.any(axis=1), t[np.minimum(last + 1, t.size - 1)], t[0])
    res[out_[:, -1]] = np.nan
    return res


def _periodicity(traj: Trajectory, rows: NDArray[np.intp] | list[int]) -> NDArray[np.float64]:
    """max|e(t) - e(t - 1 s)| over the last period over the orbit's amplitude, max of e1 and e2, per row."""
    step = traj.dt * traj.stride
    P = round(PERIOD / step)
    if abs(P * step - PERIOD) > 1e-9 or traj.t.size < 2 * P + 1:
        return np.full(len(rows), np.nan)
    out = []
    for e in (traj.e1[rows], traj.e2[rows]):
        last, prev = e[:, -P:], e[:, -2 * P : -P]
        amp = np.abs(last).max(axis=1)
        out.append(np.abs(last - prev).max(axis=1) / np.where(amp > 0, amp, 1.0))
    return np.maximum(out[0], out[1])


def _monotone_until_reaching(traj: Trajectory, rows: Sequence[int], s0_sign: float) -> NDArray[np.bool_]:
    """|s| strictly decreasing at every recorded sample until it reaches the chatter band (Eq. 7-9), per row.

    The discrete sgn law crosses s = 0 between samples and chatters about it, so "reaching" is the first
    sample with ``s sgn(s0) <= band``, the band being the run's exact tail max |s| (t >= tail_from).
    """
    res = []
    for r in rows:
        band = float(traj.stats["tail_max_abs_s"][r])
        band = band if math.isfinite(band) else 0.0
        s = traj.s[r] * s0_sign
        hit = np.flatnonzero(s <= band)
        end = int(hit[0]) if hit.size else s.size
        res.append(bool(end >= 1 and np.all(np.diff(s[:end]) < 0)))
    return np.array(res)


def _verdict(margin: float, *, fail_word: str = "fails") -> str:
    if not math.isfinite(margin):
        return "fails"
    return "holds" if margin >= 0 else fail_word


def _worst_verdict(verdicts: Sequence[str]) -> str:
    order = ["fails", "not reproduced", "holds"]
    present = [v for v in verdicts if v in order]
    return min(present, key=order.index) if present else "not run"


def _plant_dict(p: ServoParams) -> dict[str, float]:
    return p.as_dict()


# ------------------------------------------------------------------------------------------ claims


@dataclass
class _Claim:
    id: int
    key: str
    title: str
    source: str
    paper: str
    paper_value: Any
    tolerance: str
    quantity: str
    columns: dict[str, dict[str, Any]] = field(default_factory=dict)
    box: dict[str, Any] | None = None
    details: dict[str, Any] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    fail_word: str = "fails"

    def column(self, label: str, value: Any, margin: float, values: dict[str, Any] | None = None) -> None:
        self.columns[label] = {
            "value": value,
            "values": values or {},
            "margin": float(margin),
            "verdict": _verdict(float(margin), fail_word=self.fail_word),
        }

    def skip(self, label: str, why: str, verdict: str = "not run") -> None:
        self.columns[label] = {"value": None, "values": {}, "margin": None, "verdict": verdict, "why": why}

    def set_box(
        self, batch: BoxBatch, rows: NDArray[np.intp], margins: NDArray[np.float64], values: NDArray[Any], runs: Runs
    ) -> None:
        ok = margins >= 0
        w = int(np.argmin(margins))
        r = int(rows[w])
        pi = batch.plant_index[r]
        self.box = {
            "engine": "ode",
            "n_runs": int(len(rows)),
            "n_vertices": runs.n_vertices,
            "n_samples": len(runs.box_plants) - runs.n_vertices,
            "fraction_holds": float(ok.mean()),
            "worst_margin": float(margins[w]),
            "worst_value": jsonable(values[w]),
            "worst_scenario": batch.scenarios[r].name,
            "worst_plant": _plant_dict(batch.scenarios[r].plant),
            "worst_kind": "vertex" if pi < runs.n_vertices else "sample",
            "worst_index": int(pi),
            "verdict": "holds" if bool(ok.all()) else self.fail_word,
        }

    def as_dict(self) -> dict[str, Any]:
        sims = [c["verdict"] for c in self.columns.values()]
        if self.box is not None:
            sims.append(self.box["verdict"])
        return {
            "id": self.id,
            "key": self.key,
            "title": self.title,
            "source": self.source,
            "paper": self.paper,
            "paper_value": jsonable(self.paper_value),
            "paper_short": PAPER_SHORT.get(self.id, ""),
            "tolerance": self.tolerance,
            "quantity": self.quantity,
            "verdict": _worst_verdict(sims),
            "margin": jsonable(self._headline_margin()),
            "columns": jsonable(self.columns),
            "box": jsonable(self.box),
            "details": jsonable(self.details),
            "notes": list(self.notes),
        }

    def _headline_margin(self) -> float | None:
        ms = [c["margin"] for lab, c in self.columns.items() if c.get("margin") is not None]
        if self.box is not None:
            ms.append(self.box["worst_margin"])
        return min(ms) if ms else None


def _engines(runs: Runs, c: _Claim, fn: Callable[[Trajectory], tuple[Any, float, dict[str, Any]]]) -> None:
    """Fill the engine columns of ``c`` with ``fn(traj) -> (value, margin, values)`` on the nominal batches."""
    for lab in ENGINE_LABELS:
        if lab in runs.nominal:
            value, margin, values = fn(runs.nominal[lab])
            c.column(lab, value, margin, values)
        else:
            c.skip(lab, runs.not_run.get(lab, "not requested"))


def _claim1(runs: Runs) -> _Claim:
    c = _Claim(
        1, "design", "Design numbers h, k, gamma, delta (Appendices A, B; Eq. 35)", "App. A/B, Eq. 35",
        "A: h = 32.55, k = 42, gamma = 141, delta = pi/144; B: h = 44.15, k = 45; C: k = 57",
        {"A": PAPER_DESIGNS["A"], "B": PAPER_DESIGNS["B"], "C": PAPER_DESIGNS["C"]},
        f"h within {H_RTOL:.1%} (the paper rounds intermediate terms); k and gamma equal after rounding; delta exact",
        "relative difference computed vs printed",
    )  # fmt: skip
    rows = {}
    margins = []
    for case in ("A", "B", "C"):
        d = design_case(case)
        p = d.paper
        row: dict[str, Any] = {"h": d.h, "k_bound": d.k_bound, "k": d.k}
        if "h" in p:
            rel = abs(d.h - p["h"]) / p["h"]
            margins.append(1 - rel / H_RTOL)
            row["h_rel_diff"] = rel
        margins.append(0.0 if d.k == p["k"] else -1.0)
        if math.isfinite(d.gamma):
            row["gamma"] = d.gamma
            row["gamma_rounded"] = round(d.gamma)
            margins.append(0.0 if round(d.gamma) == p["gamma"] else -1.0)
        if math.isfinite(d.delta):
            row["delta"] = d.delta
            margins.append(0.0 if abs(d.delta - p["delta"]) <= 1e-15 else -1.0)
        row["paper"] = p
        rows[case] = row
    m = min(margins)
    c.columns["design"] = {
        "value": {k: v["k"] for k, v in rows.items()},
        "values": rows,
        "margin": m,
        "verdict": _verdict(m),
    }
    c.details = rows
    c.notes.append(
        f"h for case B is {rows['B']['h']:.4f} unrounded against the printed 44.15 "
        "(Appendix B rounds max|F| to 22.2 before adding)."
    )
    return c


def _claim2(runs: Runs) -> _Claim:
    names = ["A-origin", "A-edge-pos", "A-edge-neg"]
    c = _Claim(
        2, "delta-invariant", "A-* stay in Delta_delta for all t", "Eq. 32",
        "Delta_delta = {|e1| < pi/3600, |s| <= pi/144} is positively invariant", "Δδ = {|e1| < π/3600, |s| ≤ π/144}",
        f"closure of Delta, margin >= -{EXIT_TOL:g} of the half-width, at every integration step "
        "(exact per-step stats)",
        "smallest Delta margin over every step and the three A scenarios (fraction of the half-width)",
    )  # fmt: skip
    delta = _set(SCENARIOS["A-origin"], "Delta")

    def fn(tr: Trajectory):
        rows = [runs.index(n) for n in names]
        m = delta.stats_margin({k: v[rows] for k, v in tr.stats.items()})
        vals = {n: float(x) for n, x in zip(names, m, strict=True)}
        return float(m.min()), float(m.min()) + EXIT_TOL, vals

    _engines(runs, c, fn)
    b = runs.box["A"]
    rows = np.concatenate([b.rows(n) for n in names])
    m = delta.stats_margin({k: v[rows] for k, v in b.traj.stats.items()})
    c.set_box(b, rows, m + EXIT_TOL, m, runs)
    c.notes.append(
        "A-edge-pos and A-edge-neg start exactly on Delta's open face |e1| = pi/3600 (margin 0 at t = 0); "
        "the verdict is on the closure, and the start is reported, not hidden (sets.set_fields: starts_on_boundary)."
    )
    return c


def _claim3(runs: Runs) -> _Claim:
    c = _Claim(
        3, "fig2-3-maxima", "A-origin: max |e1| <= 1.5e-4 rad, max |e2| <= 6.5e-3 rad/s", "Fig. 2b / 3b",
        "the position error does not exceed 1.5e-4 rad, the velocity error 6.5e-3 rad/s",
        {"max_abs_e1": FIG_E1_MAX, "max_abs_e2": FIG_E2_MAX},
        "value <= the printed maximum (no tolerance: the figure states a bound)",
        "1 - value / printed bound, the smaller of e1 and e2",
        fail_word="not reproduced",
    )  # fmt: skip
    i = runs.index("A-origin")

    def fn(tr: Trajectory):
        e1, e2 = float(tr.stats["max_abs_e1"][i]), float(tr.stats["max_abs_e2"][i])
        m = min(1 - e1 / FIG_E1_MAX, 1 - e2 / FIG_E2_MAX)
        return e1, m, {"max_abs_e1": e1, "max_abs_e2": e2, "ratio_e1": e1 / FIG_E1_MAX, "ratio_e2": e2 / FIG_E2_MAX}

    _engines(runs, c, fn)
    b = runs.box["A"]
    rows = b.rows("A-origin")
    e1, e2 = b.traj.stats["max_abs_e1"][rows], b.traj.stats["max_abs_e2"][rows]
    c.set_box(b, rows, np.minimum(1 - e1 / FIG_E1_MAX, 1 - e2 / FIG_E2_MAX), e1, runs)
    if "ode" in runs.nominal:
        v = c.columns["ode"]["values"]
        c.notes.append(
            f"Not reproduced: the ODE gives max|e1| = {v['max_abs_e1']:.3g} rad ({v['ratio_e1']:.2f}x the printed "
            f"1.5e-4) and max|e2| = {v['max_abs_e2']:.3g} rad/s ({v['ratio_e2']:.2f}x 6.5e-3). The model is the "
            "paper's (Eq. 26-31, Table 1); nothing is tuned to match. Both stay far inside Delta (claim 2)."
        )
    return c


def _claim4(runs: Runs) -> _Claim:
    names = ["A-origin", "A-edge-pos", "A-edge-neg"]
    c = _Claim(
        4, "omega-limit-orbit", "The error settles on a periodic orbit inside Delta_delta", "Fig. 4 / 5",
        "the state reaches the omega-limit set, a limit cycle inside Delta_delta", "periodic, inside Δδ",
        f"max|e(t) - e(t - 1 s)| over the last period <= {PERIODIC_RTOL:g} of the orbit's amplitude (e1 and e2), "
        "and the last period inside Delta",
        "min(1 - periodicity error / tolerance, Delta margin over the last period)",
    )  # fmt: skip
    delta = _set(SCENARIOS["A-origin"], "Delta")

    def last_period_margin(tr: Trajectory, rows) -> NDArray[np.float64]:
        P = round(PERIOD / (tr.dt * tr.stride))
        return delta.margin(tr.e1[rows, -P:], tr.e2[rows, -P:]).min(axis=1)

    def fn(tr: Trajectory):
        rows = [runs.index(n) for n in names]
        per = _periodicity(tr, rows)
        dm = last_period_margin(tr, rows)
        m = np.minimum(1 - per / PERIODIC_RTOL, dm)
        # the three starts reach the same orbit: compare their last periods
        P = round(PERIOD / (tr.dt * tr.stride))
        e = tr.e1[rows, -P:]
        spread = float(np.abs(e - e[0]).max() / max(np.abs(e[0]).max(), 1e-300))
        vals = {n: float(x) for n, x in zip(names, per, strict=True)} | {"same_orbit_spread": spread}
        return float(per.max()), float(m.min()), vals

    _engines(runs, c, fn)
    b = runs.box["A"]
    rows = np.concatenate([b.rows(n) for n in names])
    per = _periodicity(b.traj, rows)
    m = np.minimum(1 - per / PERIODIC_RTOL, last_period_margin(b.traj, rows))
    c.set_box(b, rows, m, per, runs)
    return c


def _claim5(runs: Runs) -> _Claim:
    names = ["B-1", "B-2", "B-3"]
    c = _Claim(
        5, "theta-bounds", "Theta under sgn (k > h): |s| <= |s(0)|, sign kept until s = 0, Eq. 10 and Eq. 12 bounds",
        "Eq. 7-12", "|s(t)| < |s(0)|; sgn(s) = sgn(s(0)) until s = 0; |e1| <= max(|e1(0)|, |s(0)|/lam); "
        "|e2| <= max(|e2(0)|, |s(0)|)", "Eq. 10, Eq. 12 from each e(0)",
        f"bounds at every step (exact stats) up to {EXIT_TOL:g} relative (e(0) lies on them); |s| strictly "
        "decreasing at every recorded sample until s first reaches 0",
        "smallest relative margin of the three bounds (-1 if |s| is not monotone before reaching)",
    )  # fmt: skip

    def margins(tr: Trajectory, rows, scs: Sequence[Scenario]):
        out, vals = [], []
        for r, sc in zip(rows, scs, strict=True):
            th = _set(sc, "Theta")
            s0 = abs(th.s_hi - th.s_lo)
            st = {k: float(v[r]) for k, v in tr.stats.items()}
            ms = (s0 - st["max_abs_s"]) / s0
            me1 = (th.e1_max - st["max_abs_e1"]) / th.e1_max
            me2_12 = (th.e2_max_eq12 - st["max_abs_e2"]) / th.e2_max_eq12
            me2_geo = (th.e2_max - st["max_abs_e2"]) / th.e2_max
            mono = bool(_monotone_until_reaching(tr, [r], 1.0 if th.s_hi > 0 else -1.0)[0])
            m = min(ms, me1, me2_12) + EXIT_TOL
            out.append(m if mono else -1.0)
            vals.append(
                {
                    "max_abs_s": st["max_abs_s"], "s0": s0, "max_abs_e1": st["max_abs_e1"], "e1_bound_eq10": th.e1_max,
                    "max_abs_e2": st["max_abs_e2"], "e2_bound_eq12": th.e2_max_eq12, "e2_bound_geometric": th.e2_max,
                    "margin_e2_geometric": me2_geo, "monotone_until_reaching": mono,
                    "chatter_after_reaching": st["tail_max_abs_s"],
                }
            )  # fmt: skip
        return np.array(out), vals

    def fn(tr: Trajectory):
        rows = [runs.index(n) for n in names]
        m, vals = margins(tr, rows, [SCENARIOS[n] for n in names])
        return float(m.min()) - EXIT_TOL, float(m.min()), dict(zip(names, vals, strict=True))

    _engines(runs, c, fn)
    b = runs.box["B"]
    rows = np.concatenate([b.rows(n) for n in names])
    m, _ = margins(b.traj, rows, [SCENARIOS[b.scenarios[r].name] for r in rows])
    c.set_box(b, rows, m, m, runs)
    c.notes.append(
        "Eq. 12 as printed, max(|e2(0)|, |s(0)|), is not a bound on Theta (its corner has |e2| = |s0| + lam e1_max = "
        "1.75 for B-1, what Appendix B uses); the trajectories nevertheless respect it. Both are reported."
    )
    c.notes.append(
        "The discrete sgn law crosses s = 0 by a chatter of order k dt / J (see chatter_after_reaching), so the "
        "one-sided Theta of Eq. 11 is left through its closed face s = 0 at the reaching time; the paper's "
        "(Filippov) solution slides on it. The analytic check confirms the sliding condition on both sides."
    )
    return c


def _claim6(runs: Runs) -> _Claim:
    names = ["B-1", "B-2", "B-3"]
    om = _set(SCENARIOS["B-1"], "Omega")
    tol = ORIGIN_FRAC * om.e1_max
    c = _Claim(
        6, "omega-to-origin", "B-* stay in Omega and are driven to the origin", "Eq. 34 / Fig. 7",
        "Omega = {|s| < 0.875, |e1| <= 0.035} is positively invariant and the error goes to the origin",
        "Ω = {|s| < 0.875, |e1| ≤ 0.035}; e → 0",
        f"closure of Omega at every step; tail (t >= 1 s) max|e1| <= {ORIGIN_FRAC:g} x 0.035 = {tol:.3g} rad, "
        "and shrinking with the step (step study)",
        "min(Omega margin, 1 - tail max|e1| / tolerance)",
    )  # fmt: skip

    def fn(tr: Trajectory):
        rows = [runs.index(n) for n in names]
        mo = om.stats_margin({k: v[rows] for k, v in tr.stats.items()}) + EXIT_TOL
        tail = tr.stats["tail_max_abs_e1"][rows]
        m = np.minimum(mo, 1 - tail / tol)
        vals = {
            n: {"omega_margin": float(a), "tail_max_abs_e1": float(b)} for n, a, b in zip(names, mo, tail, strict=True)
        }
        return float(tail.max()), float(m.min()), vals

    _engines(runs, c, fn)
    b = runs.box["B"]
    rows = np.concatenate([b.rows(n) for n in names])
    mo = om.stats_margin({k: v[rows] for k, v in b.traj.stats.items()}) + EXIT_TOL
    tail = b.traj.stats["tail_max_abs_e1"][rows]
    c.set_box(b, rows, np.minimum(mo, 1 - tail / tol), tail, runs)
    st = runs.step_study
    ratios = [st[j]["tail_max_abs_e1"] / st[j + 1]["tail_max_abs_e1"] for j in range(len(st) - 1)]
    slope = float(np.polyfit(np.log([x["dt"] for x in st]), np.log([x["tail_max_abs_e1"] for x in st]), 1)[0])
    c.details = {"step_study": st, "halving_ratios": ratios, "loglog_slope": slope}
    pairs = ", ".join(f"{x['tail_max_abs_e1']:.3g} at {x['dt']:g} s" for x in st)
    c.notes.append(
        f"B-1's tail max|e1| against the step h: {pairs} "
        f"(slope {slope:.2f} in log-log): the residual is the discrete sgn law's chatter, shrinking with h, "
        "not a limit set of the continuous system."
    )
    if slope < 0.5:
        # the study runs in the ODE: its verdict goes to the box, which every report has
        assert c.box is not None
        c.box["verdict"] = "fails"
        c.notes.append("The tail error does not shrink with the step: the error is not driven to the origin.")
    return c


def _claim7(runs: Runs) -> _Claim:
    c = _Claim(
        7, "tracking-time", "B-1 tracks the reference within about 0.12 s", "Fig. 6",
        "position and velocity track the desired response after a period not exceeding 0.12 s", TRACK_T,
        f"tracking = |e1| <= {TRACK_FRAC:.0%} of |e1(0)| and |e2| <= {TRACK_FRAC:.0%} of |s(0)| from then on "
        f"(3 time constants of the sliding motion e1' = -lam e1); time <= 0.12 s + {TRACK_READ_TOL:.0%} "
        "(read off a figure)",
        "1 - settling time / (0.12 s x 1.1)",
    )  # fmt: skip
    sc = SCENARIOS["B-1"]
    e1_tol = TRACK_FRAC * abs(sc.e0[0])
    e2_tol = TRACK_FRAC * abs(sc.e0[1] + sc.lam * sc.e0[0])
    limit = TRACK_T * (1 + TRACK_READ_TOL)

    def times(tr: Trajectory, rows) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        t1 = _settle(tr.t, tr.e1[rows], e1_tol)
        t2 = _settle(tr.t, tr.e2[rows], e2_tol)
        return np.maximum(t1, t2), t1, t2

    def fn(tr: Trajectory):
        i = runs.index("B-1")
        t, t1, t2 = times(tr, [i])
        t2pct = float(max(_settle(tr.t, tr.e1[[i]], 0.02 * abs(sc.e0[0]))[0], 0.0))
        return float(t[0]), float(1 - t[0] / limit), {"t_e1": float(t1[0]), "t_e2": float(t2[0]), "t_e1_2pct": t2pct}

    _engines(runs, c, fn)
    b = runs.box["B"]
    rows = b.rows("B-1")
    t, _, _ = times(b.traj, rows)
    m = np.where(np.isfinite(t), 1 - t / limit, -1.0)
    c.set_box(b, rows, m, t, runs)
    c.notes.append(
        "On s = 0 the error obeys e1' = -lam e1 whatever the plant, so the time is ln(1/0.05)/lam = 0.12 s after "
        "the reaching time; the reaching phase (a few ms) adds the rest."
    )
    return c


def _claim8(runs: Runs) -> _Claim:
    c = _Claim(
        8, "c1-delta-no-chatter", "C-1 enters Delta_delta (not the origin), stays, and does not chatter",
        "Eq. 35 / Fig. 8", "the atan law regulates the error to Delta_delta, not the origin, without chattering",
        "enters Δδ, stays; TV(u) ≪ B-1's",
        f"first entry into the closure of Delta recorded, no recorded exit after it; TV(u)/T below {TV_RATIO_MAX:g} "
        "of B-1's (same engine, same plant)",
        "1 - TV ratio / tolerance if it enters and stays, else -1",
    )  # fmt: skip
    sc = SCENARIOS["C-1"]
    delta = _set(sc, "Delta")

    def stay(tr: Trajectory, rows) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        m = delta.margin(tr.e1[rows], tr.e2[rows]) >= -EXIT_TOL
        entered = m.any(axis=1)
        first = np.argmax(m, axis=1)
        stays = np.array([bool(entered[j] and m[j, first[j] :].all()) for j in range(len(rows))])
        t_in = np.where(entered, tr.t[first], np.nan)
        return t_in, stays

    def fn(tr: Trajectory):
        i, j = runs.index("C-1"), runs.index("B-1")
        t_in, stays = stay(tr, [i])
        ratio = float(tr.stats["tv_u"][i] / tr.stats["tv_u"][j])
        m = 1 - ratio / TV_RATIO_MAX if stays[0] else -1.0
        vals = {
            "first_entry": float(t_in[0]), "stays": bool(stays[0]),
            "tail_max_abs_e1": float(tr.stats["tail_max_abs_e1"][i]),
            "tail_max_abs_e1_B1": float(tr.stats["tail_max_abs_e1"][j]),
            "tv_per_s": float(tr.stats["tv_u"][i] / tr.duration),
            "tv_per_s_B1": float(tr.stats["tv_u"][j] / tr.duration), "tv_ratio": ratio,
        }  # fmt: skip
        return ratio, m, vals

    _engines(runs, c, fn)
    b, bb = runs.box["C"], runs.box["B"]
    rows = b.rows("C-1")
    rows_b = bb.rows("B-1")  # same plant order
    t_in, stays = stay(b.traj, rows)
    ratio = (b.traj.stats["tv_u"][rows] / b.traj.duration) / (bb.traj.stats["tv_u"][rows_b] / bb.traj.duration)
    c.set_box(b, rows, np.where(stays, 1 - ratio / TV_RATIO_MAX, -1.0), ratio, runs)
    return c


def _claim9(runs: Runs) -> _Claim:
    c = _Claim(
        9, "c1-control-bound", "C-1: |u| <= 42 N m after 0.05 s", "Fig. 9",
        "the control lies between ±42 N m after a time not exceeding 0.05 s", U_BOUND,
        "max |u| over t >= 0.05 s <= 42 N m (box: exact over every step; engine columns: every recorded sample, "
        "1e-4 s apart)",
        "1 - max|u| / 42",
    )  # fmt: skip

    def fn(tr: Trajectory):
        i = runs.index("C-1")
        u = float(np.abs(tr.u[i, tr.t >= U_AFTER - 1e-12]).max())
        return u, 1 - u / U_BOUND, {"max_abs_u_after": u, "max_abs_u": float(tr.stats["max_abs_u"][i])}

    _engines(runs, c, fn)
    b = runs.box["C"]
    rows = b.rows("C-1")
    u = b.traj.stats["tail_max_abs_u"][rows]  # the C batch's tail starts at 0.05 s
    c.set_box(b, rows, 1 - u / U_BOUND, u, runs)
    if "ode" in runs.nominal:
        r = b.nominal_row("C-1")
        c.details["ode_nominal_exact"] = float(b.traj.stats["tail_max_abs_u"][r])
    return c


def _claim10(runs: Runs) -> _Claim:
    g = runs.gain_study
    bound = g["bound"]
    c = _Claim(
        10, "eq16-gain-bound", "k > pi h / (2 atan(gamma delta)) makes Gamma attractive; below it the tool flags it",
        "Eq. 16-18", "Gamma = {|s| < delta} is attractive when k > pi h / (2 atan(gamma delta))",
        bound,
        "design flagged (Design.attractive False) for every k below the bound; the analytic check passes for the "
        "paper's k = 42 and fails below the gain it finds necessary",
        "analytic: worst torque surplus on the faces over k (N m / k); simulated: Delta margin of the flagged design",
    )  # fmt: skip
    flagged = next(s for s in runs.scenarios if s.name == FLAGGED_NAME)
    inv_paper, inv_low = runs.invariance["A-origin"], runs.invariance[FLAGGED_NAME]
    d = design_case("A")
    flags_ok = all(r["flagged"] == (r["k"] < bound) for r in g["study"])
    analytic_ok = inv_paper.holds and all(r["analytic_holds"] == (r["k"] > inv_paper.k_critical) for r in g["study"])
    m = 0.0 if (flags_ok and analytic_ok and d.attractive) else -1.0
    c.columns["design"] = {
        "value": bound, "values": {"h": d.h, "gamma": d.gamma, "delta": d.delta, "paper_k": d.k,
        "paper_k_attractive": d.attractive,
        "flagged_k": flagged.k, "flagged_k_attractive": bool(flagged.k > bound)}, "margin": m, "verdict": _verdict(m),
    }  # fmt: skip
    c.columns["analytic"] = {
        "value": inv_paper.k_critical,
        "values": {
            "k_critical": inv_paper.k_critical, "paper_k_holds": inv_paper.holds,
            "paper_k_worst_margin": inv_paper.worst.worst_margin, "flagged_k_holds": inv_low.holds,
            "flagged_k_worst_margin": inv_low.worst.worst_margin,
            "flagged_k_worst_where": {"set": inv_low.worst.set_name, "face": inv_low.worst.face, "e1": inv_low.worst.e1,
                                      "e2": inv_low.worst.e2, "t": inv_low.worst.t, "vertex": inv_low.worst.vertex},
        },
        "margin": inv_paper.worst.rel_margin, "verdict": "holds" if analytic_ok else "fails",
    }  # fmt: skip
    delta = _set(SCENARIOS["A-origin"], "Delta")
    for lab in ENGINE_LABELS:
        if lab in runs.nominal:
            tr = runs.nominal[lab]
            i = runs.index(FLAGGED_NAME)
            mm = float(delta.stats_margin({k: v[[i]] for k, v in tr.stats.items()})[0])
            c.columns[lab] = {
                "value": mm,
                "values": {"k": flagged.k, "delta_margin": mm, "max_abs_e1": float(tr.stats["max_abs_e1"][i])},
                "margin": None, "verdict": "n/a",
                "why": "informative: a flagged design need not leave Delta (the bound is sufficient, not necessary)",
            }  # fmt: skip
        else:
            c.skip(lab, runs.not_run.get(lab, "not requested"))
    c.details = g
    lo = [r for r in g["study"] if r["fraction_in_delta"] < 1]
    c.notes.append(
        f"Eq. 16 bound {bound:.2f} N m; the analytic check needs only k > {inv_paper.k_critical:.2f} N m on the box "
        f"(the bound adds up worst cases that do not occur together). Flagged design k = {flagged.k:g}: analytic "
        f"check {'passes' if inv_low.holds else 'fails'}; "
        + (
            f"simulated runs leave Delta from k = {max(r['k'] for r in lo):g} down."
            if lo
            else "every simulated run of the study stays in Delta."
        )
    )
    return c


CLAIMS: tuple[Callable[[Runs], _Claim], ...] = (
    _claim1, _claim2, _claim3, _claim4, _claim5, _claim6, _claim7, _claim8, _claim9, _claim10,
)  # fmt: skip


# ------------------------------------------------------------------------------------------ report


def ledger(runs: Runs) -> dict[str, Any]:
    """The report.json content: settings, provenance, the ten claims, engine agreement, invariance checks."""
    from smc_mujoco.outputs.files import versions

    claims = [fn(runs).as_dict() for fn in CLAIMS]
    agreement = {}
    if "ode" in runs.nominal:
        ode = runs.nominal["ode"]
        for lab in ENGINE_LABELS[1:]:
            if lab in runs.nominal:
                tr = runs.nominal[lab]
                per = {}
                for i, sc in enumerate(runs.scenarios):
                    a, b = float(ode.stats["max_abs_e1"][i]), float(tr.stats["max_abs_e1"][i])
                    ta, tb = float(ode.stats["tail_max_abs_e1"][i]), float(tr.stats["tail_max_abs_e1"][i])
                    per[sc.name] = {
                        "max_abs_e1_rel_diff": abs(b - a) / a,
                        "tail_max_abs_e1_rel_diff": abs(tb - ta) / ta,
                    }
                agreement[lab] = per
    inv = {
        name: {
            "holds": r.holds, "k": r.k, "k_critical": r.k_critical, "k_bound": r.k_bound,
            "worst": {"set": r.worst.set_name, "face": r.worst.face, "margin_N_m": r.worst.worst_margin,
                      "rel_margin": r.worst.rel_margin, "e1": r.worst.e1, "e2": r.worst.e2, "t": r.worst.t,
                      "vertex": r.worst.vertex, "plant": r.worst.plant},
            "n_plants": r.n_plants, "n_phase": r.n_phase, "n_points": r.n_points,
        }
        for name, r in runs.invariance.items()
    }  # fmt: skip
    counts = {v: sum(1 for c in claims if c["verdict"] == v) for v in VERDICTS}
    return jsonable(
        {
            "schema_version": SCHEMA_VERSION,
            "tool": "smc-mujoco",
            "paper": PAPER_TITLE,
            "provenance": versions(),
            "settings": runs.settings,
            "engines": {
                lab: ("run" if lab in runs.nominal else f"not run: {runs.not_run.get(lab, 'not requested')}")
                for lab in ENGINE_LABELS
            },
            "scenarios": [
                {
                    "name": sc.name,
                    "case": sc.case,
                    "law": sc.law,
                    "k": sc.k,
                    "gamma": sc.gamma if sc.law != "sgn" else None,
                    "e0": list(sc.e0),
                    "figures": PAPER_FIGURES.get(sc.name, ""),
                }
                for sc in runs.scenarios
            ],  # fmt: skip
            "claims": claims,
            "summary": counts,
            "engine_agreement": agreement,
            "invariance": inv,
            "timings_s": runs.timings,
        }
    )


_fmt = format_value


_SHORT = {"holds": "holds", "fails": "FAILS", "not reproduced": "NOT REPRODUCED", "not run": "not run", "n/a": "n/a"}


def _cell(col: dict[str, Any] | None) -> str:
    if col is None:
        return "-"
    if col["verdict"] in ("not run",):
        return "not run"
    return f"{_fmt(col['value'])} ({_SHORT[col['verdict']]})"




def _first_cell(c: dict[str, Any]) -> str:
    col = c["columns"].get("design") or c["columns"].get("analytic")
    return _cell(col) if col else "-"


def format_table(report: dict[str, Any]) -> str:
    """The ledger as a fixed-width table for a terminal (values with their verdicts, box = ODE over the box)."""
    heads = ["#", "claim", "paper", "design/analytic", "ode", "mujoco/callback", "mujoco/native", "box", "verdict"]
    rows = []
    for c in report["claims"]:
        box = c["box"]
        btxt = f"{box['fraction_holds']:.0%} of {box['n_runs']}" if box else "-"
        cells = [_cell(c["columns"].get(lab)) for lab in ENGINE_LABELS]
        rows.append([str(c["id"]), c["key"], c["paper_short"], _first_cell(c), *cells, btxt, c["verdict"]])
    widths = [max(len(h), *(len(r[k]) for r in rows)) for k, h in enumerate(heads)]
    widths = [min(w, 26) for w in widths]
    line = "  ".join(h.ljust(w) for h, w in zip(heads, widths, strict=True))
    out = [line, "-" * len(line)]
    for r in rows:
        out.append("  ".join(x[:w].ljust(w) for x, w in zip(r, widths, strict=True)))
    out.append("-" * len(line))
    out.append(", ".join(f"{n} {v}" for v, n in report["summary"].items() if n))
    return "\n".join(out)


def _md(text: str) -> str:
    """A Markdown table cell: a literal | would end the cell."""
    return text.replace("|", "\\|")


def format_markdown(report: dict[str, Any]) -> str:
    """report.md: the ledger table, then each claim's statement, tolerance, numbers and notes."""
    out = [
        "# Claims ledger",
        "",
        f"Paper: *{report['paper']}*. Generated by smc-mujoco {report['provenance'].get('smc_mujoco', '?')} "
        f"(numpy {report['provenance'].get('numpy', '?')}, numba {report['provenance'].get('numba', '?')}, "
        f"mujoco {report['provenance'].get('mujoco', '?')}).",
        "",
        f"Nominal runs: {report['settings']['duration_nominal_s']:g} s, "
        f"dt = {report['settings']['dt_nominal_s']:.3g} s. "
        f"Box: ±{report['settings']['box_rel']:.0%} on {', '.join(report['settings']['box_parameters'])}, "
        f"{report['settings']['n_vertices']} vertices + {report['settings']['n_samples']} samples (seed "
        f"{report['settings']['seed']}), ODE, {report['settings']['duration_box_s']:g} s.",
        "",
        "| # | claim | paper | design / analytic | ODE | MuJoCo callback | MuJoCo native | box (ODE): holds, worst "
        "| verdict | margin |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for c in report["claims"]:
        cells = [_first_cell(c), *(_cell(c["columns"].get(lab)) for lab in ENGINE_LABELS)]
        box = c["box"]
        btxt = f"{box['fraction_holds']:.0%} of {box['n_runs']}, {_fmt(box['worst_value'])}" if box else "-"
        out.append(
            "| "
            + " | ".join(_md(x) for x in [str(c["id"]), c["title"], f"{c['source']}: {c['paper_short']}", *cells, btxt])
            + f" | **{c['verdict']}** | {_fmt(c['margin'])} |"
        )
    out += ["", "Verdicts: holds / fails / not reproduced (a figure's number the model does not give) / not run.", ""]
    for c in report["claims"]:
        out += [
            f"## {c['id']}. {c['title']} ({c['source']})",
            "",
            f"Paper: {c['paper']}.",
            "",
            f"Tolerance: {c['tolerance']}.",
            "",
        ]
        out.append(f"Margin: {c['quantity']}.")
        out.append("")
        for lab, col in c["columns"].items():
            extra = f" — {col['why']}" if col.get("why") else ""
            vals = col.get("values") or {}
            vtxt = "; ".join(f"{k}: {_fmt(v)}" for k, v in vals.items() if not isinstance(v, dict))
            out.append(f"- **{lab}**: {_fmt(col['value'])}, {col['verdict']}{extra}" + (f" ({vtxt})" if vtxt else ""))
        if c["box"]:
            b = c["box"]
            out.append(
                f"- **box (ODE)**: {b['fraction_holds']:.1%} of {b['n_runs']} runs hold; worst {b['worst_scenario']} "
                f"({b['worst_kind']} {b['worst_index']}): value {_fmt(b['worst_value'])}, "
                f"margin {_fmt(b['worst_margin'])}, "
                f"plant {_fmt(b['worst_plant'])}"
            )
        for n in c["notes"]:
            out.append(f"- {n}")
        study = c["details"].get("study") if isinstance(c["details"], dict) else None
        if study:
            out += [
                "",
                "| k (N m) | k / bound | flagged | analytic check | runs in Delta | worst run |",
                "|---|---|---|---|---|---|",
            ]
            for r in study:
                out.append(
                    f"| {_fmt(r['k'])} | {r['k_over_bound']:.2f} | {_fmt(r['flagged'])} | "
                    f"{'passes' if r['analytic_holds'] else 'fails'} | {r['fraction_in_delta']:.0%} of {r['runs']} | "
                    f"{r['worst_run']} |"
                )
        out.append("")
    if report["engine_agreement"]:
        out += ["## Engine agreement (relative difference of max|e1| against the ODE)", ""]
        for lab, per in report["engine_agreement"].items():
            out.append(f"- {lab}: " + ", ".join(f"{n} {_fmt(v['max_abs_e1_rel_diff'])}" for n, v in per.items()))
        out.append("")
    out += ["## Analytic invariance check (Lyapunov conditions on the sets' faces)", ""]
    out.append(
        "| design | k | holds | k needed | paper's bound | worst face | torque surplus (N m) | at (e1, e2, t, vertex) |"
    )
    out.append("|---|---|---|---|---|---|---|---|")
    for name, r in report["invariance"].items():
        w = r["worst"]
        out.append(
            f"| {name} | {_fmt(r['k'])} | {_fmt(r['holds'])} | {_fmt(r['k_critical'])} | {_fmt(r['k_bound'])} | "
            f"{w['set']} {w['face']} | {_fmt(w['margin_N_m'])} | "
            f"({_fmt(w['e1'])}, {_fmt(w['e2'])}, {_fmt(w['t'])}, {w['vertex']}) |"
        )
    out.append("")
    return "\n".join(out)


def write_report(out_dir: Any, report: dict[str, Any]) -> tuple[Any, Any]:
    """Write ``report.json`` and ``report.md`` into ``out_dir`` atomically; returns both paths."""
    import json
    from pathlib import Path

    from smc_mujoco.outputs.files import ensure_dir, write_text

    d = ensure_dir(out_dir)
    pj = write_text(Path(d) / "report.json", json.dumps(report, indent=2, allow_nan=False) + "\n")
    pm = write_text(Path(d) / "report.md", format_markdown(report))
    return pj, pm


def stderr_progress(prefix: str) -> Callable[[str], None]:
    """A progress printer: one line per stage on stderr, flushed."""

    def say(text: str) -> None:
        print(f"[{prefix}] {text}", file=sys.stderr, flush=True)

    return say
