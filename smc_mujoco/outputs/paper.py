"""``smc-mujoco paper``: every scenario in both engines, the ledger, recordings and figures.

Writes into one folder: ``report.json``, ``report.md`` and ``report.html`` (the ledger,
:mod:`smc_mujoco.studies.ledger.report`), ``<scenario>.rrd`` (every engine overlaid) and
``figures/*.png`` (the paper's figures). Each file is written atomically, so an interrupted run
leaves complete files or none; the report is written last and lists the other outputs by their
names relative to the folder.
"""

from __future__ import annotations

import dataclasses
import functools
import os
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from smc_mujoco.files import ensure_dir, output_in
from smc_mujoco.outputs.decimate import DEFAULT_MAX_POINTS
from smc_mujoco.outputs.report_html import write_report_html
from smc_mujoco.studies.ledger.model import ENGINE_LABELS
from smc_mujoco.studies.ledger.report import ledger, write_report
from smc_mujoco.studies.ledger.runs import collect_runs
from smc_mujoco.studies.ledger.search import DEFAULT_BUDGET, search_boxes


def run_paper(  # noqa: PLR0913 - public entry point, one keyword-only option per flag of its command (see CONTRIBUTING.md)
    out_dir: str | os.PathLike[str],
    *,
    quick: bool = False,
    n_samples: int | None = None,
    seed: int = 0,
    engines: Sequence[str] = ENGINE_LABELS,
    recordings: bool = True,
    figures: bool = True,
    progress: Callable[[str], None] | None = None,
    parallel: bool = False,
    max_points: int | None = DEFAULT_MAX_POINTS,
    search_budget: int | None = None,
) -> dict[str, Any]:
    """Run the paper's scenarios, evaluate the ledger and write every output into ``out_dir``.

    Args:
        out_dir: output folder (created; UsageError if it cannot be written).
        quick: shorter horizons and fewer box samples (see
            :func:`smc_mujoco.studies.ledger.runs.collect_runs`).
        n_samples: random box samples besides the 32 vertices.
        seed: seed of the box samples.
        engines: engine columns to run.
        recordings: write ``<scenario>.rrd`` files.
        figures: write ``figures/*.png``.
        progress: called with one line per stage.
        parallel: run the MuJoCo columns in worker processes (see
            :func:`smc_mujoco.studies.ledger.runs.collect_runs`).
        max_points: samples per signal in the recordings (min/max decimation); None or 0: every sample.
        search_budget: plants the box search may run per claim (:mod:`smc_mujoco.studies.ledger.search`);
            None: its default, 0 under ``quick``; 0: no search.

    Returns:
        the report (the content of ``report.json``).
    """
    t0 = time.perf_counter()
    if search_budget is None:
        search_budget = 0 if quick else DEFAULT_BUDGET
    _require_budget(quick=quick, n_samples=n_samples, search_budget=search_budget, say=progress)
    out = ensure_dir(out_dir)
    searcher = (functools.partial(search_boxes, budget=search_budget, seed=seed, progress=progress)
                if search_budget > 0 else None)  # fmt: skip
    runs = collect_runs(quick=quick, n_samples=n_samples, seed=seed, engines=engines, progress=progress,
                        parallel=parallel, box_search=searcher)  # fmt: skip
    if searcher is None:
        why = "--quick runs no box search" if quick else "the box search was turned off (budget 0)"
        runs = dataclasses.replace(runs, box_search_why=why)
    report = ledger(runs)
    per_scenario = {
        sc.name: {lab: tr.plant(i) for lab, tr in runs.nominal.items()} for i, sc in enumerate(runs.scenarios)
    }
    written: dict[str, list[str]] = {"recordings": [], "figures": []}
    if recordings and runs.nominal:
        written["recordings"] = _write_recordings(out, runs, per_scenario, max_points, progress)
    if figures and runs.nominal:
        written["figures"] = _write_figures(out, runs, per_scenario, progress)
    report["outputs"] = {**written, "skipped": {}}
    report["timings_s"]["paper_total"] = time.perf_counter() - t0
    # report.html before report.json: the JSON, written last, says the run is complete
    write_report_html(out, report, figures=written["figures"], recordings=written["recordings"])
    write_report(out, report)
    _say(progress, f"report.json, report.md written; total {report['timings_s']['paper_total']:.1f} s")
    return report


def _write_recordings(out: Path, runs: Any, per_scenario: dict[str, dict[str, Any]], max_points: int | None,
                      progress: Callable[[str], None] | None) -> list[str]:  # fmt: skip
    """``<scenario>.rrd`` of each scenario, every engine column in it; returns the file names."""
    from smc_mujoco.outputs.recording import write_recording

    t = time.perf_counter()
    names = []
    for sc in runs.scenarios:
        labels = list(per_scenario[sc.name])
        path = write_recording(
            output_in(out, sc.name, ".rrd"),
            [per_scenario[sc.name][lab] for lab in labels],
            scenario=sc,
            labels=labels,
            max_points=max_points,
        )
        names.append(path.name)
    _say(progress, f"{len(names)} recordings: {time.perf_counter() - t:.1f} s")
    return names


def _write_figures(out: Path, runs: Any, per_scenario: dict[str, dict[str, Any]],
                   progress: Callable[[str], None] | None) -> list[str]:  # fmt: skip
    """The paper's figures under ``figures/``; returns their paths relative to ``out``."""
    from smc_mujoco.outputs.figures import write_paper_figures

    t = time.perf_counter()
    paths = write_paper_figures(out / "figures", per_scenario, scenarios={s.name: s for s in runs.scenarios})
    _say(progress, f"{len(paths)} figures: {time.perf_counter() - t:.1f} s")
    return [str(Path(p).relative_to(out)) for p in paths]


def _say(progress: Callable[[str], None] | None, text: str) -> None:
    if progress is not None:
        progress(text)


def _require_budget(*, quick: bool, n_samples: int | None, search_budget: int, say) -> None:
    """The part of the ledger that grows with ``--n`` and ``--search-plants``: the box batches (every
    scenario at each plant, one batch per group held at once) and the searches (each claim's budget of
    runs at the box's step), refused before anything runs when it does not fit (the rest is a fixed minute)."""
    from smc_mujoco.servo.scenario import SCENARIOS
    from smc_mujoco.sim.budget import Estimate, available_cores, require
    from smc_mujoco.sim.timestep import choose_dt
    from smc_mujoco.studies.ledger.claims import CLAIMS
    from smc_mujoco.studies.ledger.runs import BOX_GROUPS
    from smc_mujoco.studies.ledger.tolerances import BOX_SAMPLE_DT

    n = (8 if quick else 32) if n_samples is None else int(n_samples)
    T_box = 2.0 if quick else 3.0
    plant_steps, runs, held, samples = 0.0, 0, 0, 0
    for g, (names, _) in BOX_GROUPS.items():
        dur = max(T_box, 3.0) if g == "A" else T_box
        rows = [SCENARIOS[name].replace(duration=dur) for name in names]
        h, steps = choose_dt(rows, None, dur)
        m = len(names) * (1 + SCENARIOS[names[0]].box.n_vertices + n)
        runs, plant_steps = runs + m, plant_steps + m * steps + search_budget * len(CLAIMS) / 3 * steps
        if m > held:
            held, samples = m, steps // max(1, round(BOX_SAMPLE_DT / h)) + 1
    runs += search_budget * len(CLAIMS)
    what = "paper run (its box batches and searches)"
    require(Estimate(what, runs, round(plant_steps / runs), samples, held, "ode", available_cores()), say)
