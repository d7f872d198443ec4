"""``smc-mujoco check FILE.toml --out DIR``: the ledger of any design, in both engines and over its box."""

from __future__ import annotations

import argparse

from smc_mujoco.commands.common import (
    add_controller_args,
    add_plant_controller_args,
    float_arg,
    max_points_arg,
    print_json,
    seed_arg,
)  # fmt: skip
from smc_mujoco.commands.renamed import add_renamed


def add(sub: argparse._SubParsersAction) -> None:
    """Declare the command and its options."""
    p = sub.add_parser(
        "check",
        help="the ledger of your design (an experiment file): each claim of the theory with a verdict and a margin, "
        "in both engines and over the box; exit 1 if one fails",
    )  # fmt: skip
    p.add_argument("file", metavar="FILE.toml", help="the experiment file (smc-mujoco init writes one)")
    p.add_argument(
        "--out", required=True, metavar="DIR", help="folder for report.md, report.json, the recording and figures/"
    )
    p.add_argument("--n", type=int, default=16, help="random box samples besides the vertices (default 16)")
    p.add_argument("--seed", type=seed_arg, default=0, help="seed of the box samples and of the box search (default 0)")
    add_renamed(
        p, "--search-plants", "--search-budget", dest="search_budget", type=int, default=64, metavar="N",
        help="plants the CMA-ES box search may run per claim, from the sampled worst plant (default 64; 0: none)",
    )  # fmt: skip
    p.add_argument("--duration", type=float_arg("--duration"), help="horizon, s (default: the file's [run] duration)")
    p.add_argument("--dt", type=float_arg("--dt"), help="step of every run, s (default: the file's, else the RK4 rule)")
    p.add_argument("--no-mujoco", dest="no_mujoco", action="store_true", help="the ODE only (no MuJoCo column)")
    p.add_argument("--friction", help="a MuJoCo friction mode whose column is added beside callback (default: the "
                                      "file's [run] friction): the claims then hold the design to it too")  # fmt: skip
    add_plant_controller_args(p)
    add_controller_args(p)  # the MuJoCo columns' controller; the ODE column stays the Python law
    p.add_argument(
        "--max-points", dest="max_points", type=max_points_arg, default=None, metavar="N",
        help="samples kept per recorded signal (0 = every step; default 4000)",
    )  # fmt: skip
    p.add_argument("--baseline", default="none", metavar="{none,pid}",
                   help="a conventional loop run over the same runs beside the design: pid (pole placement on the "
                        "nominal plant, anti-windup); its column goes into report.md/html/json (default none)")
    p.add_argument("--baseline-bandwidth", dest="baseline_bandwidth", type=float_arg("--baseline-bandwidth"),
                   metavar="RAD_S", help="the PID's closed-loop bandwidth, rad/s (default: the design's lambda)")
    p.add_argument("--json", action="store_true", help="print report.json's content instead of the table")


def format_check_table(report: dict) -> str:
    """The design ledger for a terminal: one row per claim (value of the nominal ODE, bound, margin, box, verdict).

    Args:
        report: the content of report.json (:func:`smc_mujoco.studies.ledger.design_report.design_report`).
    """
    from smc_mujoco.files import format_value
    from smc_mujoco.studies.ledger.report import box_cell, margin_cell, unit_label, worst_from

    head = ("#", "claim", "value", "unit", "bound", "margin", "box (ODE)", "worst from", "MuJoCo", "verdict")
    rows = []
    for c in report["claims"]:
        mj = c["columns"].get("mujoco/callback")
        mtxt = "-" if mj is None else "not run" if mj["verdict"] == "not run" else format_value(mj["value"])
        rows.append((
            str(c["id"]), c["key"], format_value(c["value"]), unit_label(c["unit"]),
            "-" if c["bound"] is None else f"≤ {format_value(c['bound'])}", margin_cell(c, short=True), box_cell(c),
            worst_from(c["box"]), mtxt,
            c["verdict"].upper() if c["verdict"] == "fails" else c["verdict"],
        ))  # fmt: skip
    widths = [max(len(h), *(len(r[k]) for r in rows)) for k, h in enumerate(head)]
    line = "  ".join(h.ljust(w) for h, w in zip(head, widths, strict=True)).rstrip()
    out = [line, "-" * len(line)]
    out += ["  ".join(x.ljust(w) for x, w in zip(r, widths, strict=True)).rstrip() for r in rows]
    out += ["-" * len(line), ", ".join(f"{n} {v}" for v, n in report["summary"].items() if n)]
    b = report.get("baseline")
    if b:
        out.append(baseline_line(b))
    return "\n".join(out)


def baseline_line(b: dict) -> str:
    """One line for a terminal: the baseline's worst max|e1| and TV(u)/T beside the design's, or why it did not run.

    Args:
        b: report.json's ``baseline`` entry (:func:`smc_mujoco.studies.ledger.design_baseline.baseline_report`).
    """
    from smc_mujoco.files import format_value

    if b["status"] != "run":
        return f"baseline {b['kind']}: {b['status']}"
    pid, smc = b["pid"], b["smc"]

    def worst(loop: dict, key: str) -> str:
        return format_value(loop[key]["worst"])

    return (f"baseline {b['kind']} over the same {b['n_runs']} runs (worst): max|e1| {worst(pid, 'max_abs_e1')} rad "
            f"(SMC {worst(smc, 'max_abs_e1')}), TV(u)/T {worst(pid, 'tv_u_per_s')} N m/s (SMC "
            f"{worst(smc, 'tv_u_per_s')}); report.md has the table")


def run(args: argparse.Namespace) -> int:
    """Run the command; returns the exit code."""
    import dataclasses
    import json
    from pathlib import Path

    from smc_mujoco.files import ensure_dir, output_in, write_text
    from smc_mujoco.progress import stage_printer

    exp, sc, options, extra = _validated(args)
    out = Path(ensure_dir(args.out))
    rrd_path = output_in(out, sc.name, ".rrd")  # a name that would leave --out is refused before any run
    say = stage_printer("check", quiet=args.json)
    from smc_mujoco.studies.ledger.design_report import design_report, format_design_markdown
    from smc_mujoco.studies.ledger.design_runs import MujocoColumns, collect_design_runs

    columns = MujocoColumns(
        run=options["mujoco"], model_path=str(exp.model_path) if exp.model_path else None,
        from_model=exp.model.from_model, friction=options["friction"], controller=options.get("controller", "python"),
        cc=options.get("cc"),
    )  # fmt: skip
    runs = collect_design_runs(sc, n_samples=args.n, seed=args.seed, dt=options["dt"], tail_from=exp.run.tail_from,
                               progress=say, variant=exp.variant, mujoco=columns)  # fmt: skip
    searches, why = _search(args, exp, runs, extra, say)
    ident = None if exp.identified is None else dataclasses.asdict(exp.identified)
    baseline = None
    if args.baseline != "none":
        from smc_mujoco.studies.ledger.design_baseline import baseline_report

        baseline = baseline_report(runs, kind=args.baseline, bandwidth=args.baseline_bandwidth)
        say(f"baseline {args.baseline}: {baseline['status']}")
    report = design_report(runs, source=str(args.file), searches=searches, search_why=why, identified=ident,
                           baseline=baseline, extra=extra)  # fmt: skip
    _add_sampled(report, sc)
    from smc_mujoco.outputs.design_figures import write_design_figures
    from smc_mujoco.outputs.recording import write_recording

    labels = list(runs.nominal)
    points = {} if args.max_points is None else {"max_points": args.max_points or None}
    rrd = write_recording(rrd_path, [runs.nominal[lab] for lab in labels], scenario=sc, labels=labels,
                          **points)  # fmt: skip
    figures = write_design_figures(out / "figures", runs.nominal, sc)
    report["files"] = {"recording": rrd.name, "figures": [str(p.relative_to(out)) for p in figures]}
    write_text(out / "report.json", json.dumps(report, indent=2, allow_nan=False) + "\n")
    write_text(out / "report.md", format_design_markdown(report))
    from smc_mujoco.outputs.report_html import write_report_html

    write_report_html(out, report, figures=report["files"]["figures"], recordings=[rrd.name])
    say(f"wrote {out / 'report.md'}, report.html, report.json, {rrd.name}, {len(figures)} figures")
    if args.json:
        print_json(report)
    else:
        print(format_check_table(report))
    return 1 if report["summary"]["fails"] else 0


def _validated(args: argparse.Namespace):
    """Every option checked and the run estimated before --out is made (a refusal leaves nothing).

    Returns ``(experiment, scenario, run options of collect_design_runs, the [metrics] claims)``.
    """
    from smc_mujoco.commands.common import experiment_from_args, scenario_from_args
    from smc_mujoco.commands.renamed import given_as
    from smc_mujoco.errors import UsageError, require_choice
    from smc_mujoco.progress import stage_printer
    from smc_mujoco.servo.names import FRICTION_MODES
    from smc_mujoco.sim.engines import CONTROLLERS
    from smc_mujoco.studies.ledger.design_baseline import require_baseline
    from smc_mujoco.studies.ledger.design_runs import require_design_budget
    from smc_mujoco.studies.ledger.search import require_search_budget
    from smc_mujoco.studies.ledger.servo_claims import servo_claims

    if args.n < 0:
        raise UsageError(f"--n {args.n!r} must be >= 0 (random box samples besides the vertices)")
    require_search_budget(args.search_budget, flag=given_as(args, "--search-plants"))
    require_baseline(args.baseline, args.baseline_bandwidth)
    args.config, args.scenario = args.file, None
    exp = experiment_from_args(args)
    sc = scenario_from_args(args, experiment=exp)
    friction = require_choice("friction", args.friction or exp.run.friction, FRICTION_MODES)
    controller = require_choice("controller", args.controller, CONTROLLERS)
    if controller == "c" and (args.no_mujoco or exp.run.engine == "ode"):
        raise UsageError("--controller c runs in MuJoCo's control callback; check needs its MuJoCo column for it")
    options: dict[str, object] = {
        "dt": args.dt if args.dt is not None else exp.run.dt,
        "mujoco": not args.no_mujoco and exp.run.engine != "ode",
        "friction": friction,
    }
    if controller == "c":
        options.update(controller="c", cc=args.cc)
    extra = tuple(servo_claims(exp.metrics))  # the [metrics] bounds on the moves' servo metrics
    require_design_budget(sc, n_samples=args.n, dt=options["dt"], search_budget=args.search_budget,
                          mujoco=options["mujoco"], say=stage_printer("check", quiet=args.json),
                          baseline=args.baseline != "none", extra_claims=len(extra))  # fmt: skip
    return exp, sc, options, extra


def _search(args: argparse.Namespace, exp, runs, extra: tuple, say):
    """The box search over the design's box (or why it did not run): ``(searches or None, why)``."""
    if exp.variant is not None:
        return None, "the box search runs the servo of Eq. 26; this design runs under its [variant]"
    if runs.box is None:
        return None, "the design has no uncertainty box"
    if not args.search_budget:
        return None, "the box search was turned off (--search-plants 0)"
    import time

    from smc_mujoco.studies.ledger.design_claims import DESIGN_CLAIMS
    from smc_mujoco.studies.ledger.search import search_boxes

    t0 = time.perf_counter()
    searches = search_boxes(runs, budget=args.search_budget, seed=args.seed, progress=say,
                            claims=(*DESIGN_CLAIMS, *extra))  # fmt: skip
    runs.timings["ode box search"] = time.perf_counter() - t0
    return searches, "the box search was turned off (--search-plants 0)"


def _add_sampled(report: dict, sc) -> None:
    """Add report.json's ``sampled`` section (hold bound, explicit against implicit) for a sampled controller."""
    if sc.sample_rate is None:
        return
    import time

    from smc_mujoco.files import jsonable
    from smc_mujoco.studies.discretization import sampled_report

    t0 = time.perf_counter()
    report["sampled"] = jsonable(sampled_report(sc))
    report["timings_s"]["sampled comparison"] = time.perf_counter() - t0
