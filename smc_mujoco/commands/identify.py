"""``smc-mujoco identify --config bench.toml --logs LOGS --out DIR``: friction from measured logs, checked, designed on.

Every friction model of the bench's ``[bench]`` table is fitted with CMA-ES on the fixed split and on
each left-out trajectory, replayed on every log in the ODE and in MuJoCo, and ranked by its held-out
error; the best Stribeck fit becomes ``identified.toml`` (an experiment file ``check`` runs) and the
bench's MJCF. DIR gets report.md, report.json, report.html, figures/, identify.rrd, identified.toml
and bench.xml.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any


def add(sub: argparse._SubParsersAction) -> None:
    """Declare the command and its options."""
    p = sub.add_parser(
        "identify",
        help="fit friction models to measured servo logs (CMA-ES, both engines, held-out validation) and write the "
        "identified servo as an experiment file",
    )  # fmt: skip
    p.add_argument("--config", required=True, metavar="FILE.toml", help="experiment file with a [bench] table")
    p.add_argument("--logs", required=True, nargs="+", metavar="PATH",
                   help="log files (.json, .csv) or folders of them")  # fmt: skip
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--quick", action="store_true", help="an eighth of [bench] budget's CMA-ES evaluations (for CI)")
    p.add_argument("--seed", type=int, default=0, help="seed of the CMA-ES searches (default 0)")
    p.add_argument("--no-mujoco", dest="no_mujoco", action="store_true", help="replay in the ODE only")
    p.add_argument("--json", action="store_true", help="print report.json's content instead of the table")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")


def _inputs(args: argparse.Namespace) -> tuple[Any, list[Any]]:
    """The experiment and its logs, checked (and the output folder's path) before anything is written."""
    from smc_mujoco.errors import UsageError
    from smc_mujoco.files import require_creatable_dir
    from smc_mujoco.sim.bench.logs import read_logs
    from smc_mujoco.sim.bench.plant import check_logs
    from smc_mujoco.sim.experiment import read_experiment
    from smc_mujoco.studies.identify.folds import fixed_split

    if args.seed < 0:
        raise UsageError(f"--seed {args.seed!r} must be an integer >= 0")
    exp = read_experiment(args.config)
    if exp.bench is None:
        raise UsageError(f"{args.config}: identify needs a [bench] table (the pendulum and the drive; see "
                         "docs/identify.md)")  # fmt: skip
    require_creatable_dir(args.out)  # before the fits, not after them
    logs = read_logs(args.logs)
    check_logs(logs, exp.bench)
    fixed_split(logs, exp.bench)  # a split that holds nothing out, refused before the fits
    return exp, logs


def _write(out: Path, study: Any, exp: Any, logs_arg: str, say: Any) -> dict[str, Any]:
    """Every output file; returns report.json's content."""
    import json

    from smc_mujoco.files import write_text
    from smc_mujoco.outputs.identify_figures import write_identify_figures
    from smc_mujoco.outputs.identify_html import write_identify_html
    from smc_mujoco.outputs.identify_recording import write_identify_recording
    from smc_mujoco.sim.bench.mujoco import bench_xml
    from smc_mujoco.sim.experiment_writer import experiment_to_toml
    from smc_mujoco.studies.identify.design import identified_experiment, identified_plant
    from smc_mujoco.studies.identify.report import format_markdown, identify_report, main_table

    ip = identified_plant(study)
    design = identified_experiment(study, exp, logs=logs_arg, out_dir=out)
    files: dict[str, Any] = {"identified": "identified.toml", "mjcf": "bench.xml", "recording": "identify.rrd",
                             "markdown": "report.md", "json": "report.json"}  # fmt: skip
    report = identify_report(study, ip, source=exp.source, logs=logs_arg, files=files)
    figures = write_identify_figures(out / "figures", study, report, ip.transmitted[1])
    files["figures"] = [str(p.relative_to(out)) for p in figures]
    report["files"] = files
    say(f"wrote {len(figures)} figures")
    summary = "\n".join(main_table(report) + ["", report["ranking_text"]])
    write_identify_recording(out / "identify.rrd", study, summary=summary)
    write_text(out / "bench.xml", bench_xml(study.models[ip.model].split.plant, study.bench))
    write_text(out / "identified.toml", experiment_to_toml(design))
    write_text(out / "report.json", json.dumps(report, indent=2, allow_nan=False) + "\n")
    write_text(out / "report.md", format_markdown(report))
    write_identify_html(out, report, figures=files["figures"], recordings=["identify.rrd"])
    return report


def run(args: argparse.Namespace) -> int:
    """Run the command; returns the exit code."""
    import time

    from smc_mujoco.commands.common import finished_outputs, print_json
    from smc_mujoco.files import ensure_dir
    from smc_mujoco.progress import bar, stage_printer
    from smc_mujoco.studies.identify.folds import leave_one_trajectory_out
    from smc_mujoco.studies.identify.report import main_table
    from smc_mujoco.studies.identify.study import run_identification, total_evaluations

    exp, logs = _inputs(args)
    say = stage_printer("identify", quiet=args.quiet)
    n_folds = len(leave_one_trajectory_out(logs))
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        with bar(total_evaluations(exp.bench, n_folds, quick=args.quick), "identify", unit="evaluation",
                 quiet=args.quiet) as b:  # fmt: skip
            study = run_identification(exp.bench, logs, quick=args.quick, seed=args.seed, mujoco=not args.no_mujoco,
                                       say=say, progress=b.update)  # fmt: skip
        out = Path(ensure_dir(args.out))
        study.timings["fits and replays"] = time.perf_counter() - t0
        study.timings["fits and replays, CPU"] = time.process_time() - c0
        report = _write(out, study, exp, " ".join(args.logs), say)
    except KeyboardInterrupt:
        raise KeyboardInterrupt(finished_outputs(args.out)) from None
    say(f"wrote {out / 'report.md'}, report.json, report.html, identify.rrd, identified.toml, bench.xml "
        f"in {time.perf_counter() - t0:.1f} s")  # fmt: skip
    if args.json:
        print_json(report)
    else:
        print("\n".join(main_table(report)))
        print(report["ranking_text"])
        e = report["engines"]
        if e["max_abs_dq_rad"] is not None:
            print(f"engines: max |q_MuJoCo - q_ODE| = {e['max_abs_dq_rad']:.2g} rad over {e['replays']} replays")
        print(f"identified plant ({report['identified']['model']}): {out / 'identified.toml'}; "
              f"check it with: smc-mujoco check {out / 'identified.toml'} --out {out / 'check'}")  # fmt: skip
    return 0
