"""The ``smc-mujoco`` command line.

Every subcommand is a ``_cmd_<name>(args) -> int`` plus an ``_add_<name>(subparsers)`` that
declares its options; :data:`_COMMANDS` lists them. User errors (:class:`UsageError`, bad
options) print one line on stderr and exit 2; a failed simulation exits 3 with one line;
anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable, Sequence

from .errors import SimulationError, UsageError

PROG = "smc-mujoco"


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit 2)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise UsageError(message.replace("\n", " "))


def _float_arg(name: str) -> Callable[[str], float]:
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name}={text!r} is not a number") from None
        return value

    return parse


def _e0_arg(text: str) -> tuple[float, float]:
    parts = text.split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        e1, e2 = (float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--e0 {text!r} is malformed; expected E1,E2 (two numbers, rad and rad/s)"
        ) from None
    if not (math.isfinite(e1) and math.isfinite(e2)):
        raise argparse.ArgumentTypeError(f"--e0 {text!r} is not finite; E1 and E2 must be finite numbers")
    return e1, e2


def _json_default(obj: object) -> object:
    try:
        import numpy as np

        if isinstance(obj, np.generic):
            return obj.item()
        if isinstance(obj, np.ndarray):
            return obj.tolist()
    except ImportError:  # pragma: no cover
        pass
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def _clean(obj: object) -> object:
    """Non-finite floats become None, so the JSON is strict."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    return obj


def print_json(obj: object) -> None:
    """Print ``obj`` as one strict JSON object (NaN and inf as null)."""
    print(json.dumps(_clean(obj), default=_json_default, allow_nan=False))


# --------------------------------------------------------------------------- simulate


def _add_simulate(sub: argparse._SubParsersAction) -> None:
    from .control import LAWS
    from .friction import FRICTION_MODES

    p = sub.add_parser("simulate", help="simulate one scenario with one engine")
    p.add_argument(
        "--scenario", required=True, help="scenario name (A-origin, A-edge-pos, A-edge-neg, B-1, B-2, B-3, C-1)"
    )
    p.add_argument("--engine", default="ode", help="ode (default) or mujoco")
    p.add_argument("--friction", default="callback", help=f"friction mode: {', '.join(FRICTION_MODES)}")
    p.add_argument("--duration", type=_float_arg("--duration"), help="horizon, s (default: the scenario's, 5 s)")
    p.add_argument("--dt", type=_float_arg("--dt"), help="integration step, s (default: from the RK4 bound)")
    p.add_argument("--law", help=f"control law: {', '.join(LAWS)} (default: the scenario's)")
    p.add_argument("--k", type=_float_arg("--k"), help="gain k, N m")
    p.add_argument("--gamma", type=_float_arg("--gamma"), help="slope gamma of the smooth laws, s/rad")
    p.add_argument("--lambda", dest="lam", type=_float_arg("--lambda"), help="slope lambda of s, 1/s")
    p.add_argument("--e0", type=_e0_arg, help="initial error E1,E2 (rad, rad/s)")
    p.add_argument("--u-max", dest="u_max", type=_float_arg("--u-max"), help="actuator limit |u| <= U, N m")
    p.add_argument(
        "--sample-rate",
        dest="sample_rate",
        type=_float_arg("--sample-rate"),
        help="sampled controller rate, Hz (zero-order hold)",
    )
    p.add_argument(
        "--param",
        action="append",
        metavar="NAME=VALUE",
        help="plant parameter override (J, Fs, Fc, vs, sigma, TL); repeatable",
    )
    p.add_argument(
        "--tail-from",
        dest="tail_from",
        type=_float_arg("--tail-from"),
        default=1.0,
        help="start of the tail window, s (default 1)",
    )
    p.add_argument("--model", help="MuJoCo model file for --engine mujoco (default: the project's models/servo.xml)")
    p.add_argument("--rrd", help="write a rerun recording to this path")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def scenario_from_args(args: argparse.Namespace):
    """The scenario named by ``--scenario`` with the command-line overrides applied."""
    from .errors import require_finite
    from .params import parse_param_overrides
    from .scenarios import get_scenario

    sc = get_scenario(args.scenario)
    changes: dict[str, object] = {}
    if getattr(args, "param", None):
        changes["plant"] = parse_param_overrides(args.param, sc.plant)
    for name in ("law", "k", "gamma", "lam", "e0", "duration", "u_max", "sample_rate"):
        value = getattr(args, name, None)
        if value is not None:
            changes[name] = value
    if getattr(args, "tail_from", None) is not None:
        require_finite("--tail-from", args.tail_from)
    if changes.get("law") not in (None, "sgn") and "gamma" not in changes and sc.law == "sgn":
        changes["gamma"] = 141.0
    return sc.replace(**changes) if changes else sc


def warn(message: str) -> None:
    """One warning line on stderr (the run goes on)."""
    print(f"{PROG}: warning: {message}", file=sys.stderr)


def check_scenario(sc) -> None:
    """Warn when the gain misses its case's attractiveness condition or e(0) starts outside its sets."""
    from .design import gain_check

    check = gain_check(sc)
    if check is not None and not check.ok:
        warn(
            f"k={sc.k:g} does not meet {check.condition}: k must exceed {check.k_needed:.4g} N m for case {sc.case} "
            f"(h = {check.h:.4g}); the sets of the paper are not guaranteed"
        )
    from .sets import sets_for

    starts_in = {"A": ("Delta",), "B": ("Theta", "Omega"), "C": ("Omega",)}.get(sc.case, ())
    for st in sets_for(sc):
        if st.name in starts_in and not bool(st.in_closure(sc.e0[0], sc.e0[1])):
            warn(f"e0={sc.e0[0]:g},{sc.e0[1]:g} is outside {st.name} ({st.label}); its invariance says nothing here")


def _cmd_simulate(args: argparse.Namespace) -> int:
    from . import engines
    from .metrics import summary
    from .recording import write_recording
    from .sets import set_fields

    sc = scenario_from_args(args)
    check_scenario(sc)
    from .errors import require_choice

    require_choice("engine", args.engine, engines.ENGINES)
    options = {"model_path": args.model} if args.model else {}
    if args.model and args.engine != "mujoco":
        raise UsageError(f"--model {args.model!r} applies to --engine mujoco only (the ODE engine has no model file)")
    traj = engines.simulate(
        sc, engine=args.engine, friction=args.friction, dt=args.dt, tail_from=args.tail_from, **options
    )
    delta = sc.lam * math.pi / 3600 if sc.case in ("A", "C") else None  # Eq. 24 with the paper's e_per
    result = summary(traj, delta=delta)
    result.update(set_fields(traj, sc))
    if args.rrd:
        result["rrd"] = str(write_recording(args.rrd, [traj], scenario=sc))
    if args.json:
        print_json(result)
    else:
        width = max(len(k) for k in result)
        for key, value in result.items():
            if isinstance(value, dict):
                continue
            text = f"{value:.6g}" if isinstance(value, float) else str(value)
            print(f"{key:<{width}}  {text}")
        for name, v in result.get("sets", {}).items():
            if v.get("inside"):
                verdict = "stayed inside"
            elif v.get("first_entry") is not None and v.get("stays_after_entry"):
                verdict = f"entered at {v['first_entry']:.4g} s and stayed"
            elif v.get("first_exit") is not None:
                verdict = f"LEFT at {v['first_exit']:.4g} s"
            else:
                verdict = "LEFT between samples"
            print(
                f"set {name:<6} {verdict:<30}  "
                f"min margin {v.get('min_margin', float('nan')):+.4g}   {v.get('label', '')}"
            )
    return 0


# --------------------------------------------------------------------------- design


def _add_design(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("design", help="the paper's gain design (Appendix A / B, Eq. 35)")
    p.add_argument(
        "--case", required=True, help="A (atan, permissible error), B (sgn, initial condition), C (atan on B's set)"
    )
    p.add_argument(
        "--lambda", dest="lam", type=_float_arg("--lambda"), default=25.0, help="slope lambda of s, 1/s (default 25)"
    )
    p.add_argument(
        "--e-per",
        dest="e_per",
        type=_float_arg("--e-per"),
        default=math.pi / 3600,
        help="permissible |e1|, rad (default pi/3600)",
    )
    p.add_argument("--beta", type=_float_arg("--beta"), default=1.25, help="Eq. 19 factor, > 1 (default 1.25)")
    p.add_argument(
        "--alpha",
        type=_float_arg("--alpha"),
        default=None,
        help="margin over the bound before rounding up, >= 1 (default 1.01)",
    )
    p.add_argument("--e0", type=_e0_arg, default=(0.035, 0.0), help="initial error for B/C, E1,E2 (default 0.035,0)")
    p.add_argument(
        "--rel", type=_float_arg("--rel"), default=0.2, help="relative half-width of the uncertainty box (default 0.2)"
    )
    p.add_argument(
        "--param", action="append", metavar="NAME=VALUE", help="nominal plant parameter override; repeatable"
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")


_DESIGN_ROWS = ("lam", "e_per", "delta", "beta", "alpha", "F_max", "e2_max", "h", "k_bound", "k", "gamma")


def _cmd_design(args: argparse.Namespace) -> int:
    from .design import DEFAULT_ALPHA, design_case
    from .params import UncertaintyBox, parse_param_overrides

    box = UncertaintyBox(nominal=parse_param_overrides(args.param), rel=args.rel)
    alpha = DEFAULT_ALPHA if args.alpha is None else args.alpha
    d = design_case(args.case, box=box, lam=args.lam, e_per=args.e_per, beta=args.beta, alpha=alpha, e0=args.e0)
    out = d.as_dict()
    out["unrounded"] = {"h": d.h, "k": d.k_bound, "gamma": d.gamma}
    out["rounded"] = {"k": d.k, "gamma": round(d.gamma) if math.isfinite(d.gamma) else None}
    if args.json:
        print_json(out)
        return 0
    print(
        f"case {d.case}: {d.law} law, lambda = {d.lam:g} 1/s, attractive (Eq. 6/16): {'yes' if d.attractive else 'NO'}"
    )
    print(f"{'':10}{'computed':>14}{'paper':>12}")
    for key in _DESIGN_ROWS:
        value = getattr(d, key)
        if isinstance(value, float) and math.isnan(value):
            continue
        paper = d.paper.get(key)
        ptext = f"{paper:.6g}" if paper is not None else "-"
        print(f"{key:10}{value:>14.6g}{ptext:>12}")
    if d.case != "B":
        print(f"{'gamma used':10}{round(d.gamma):>14d}{'141':>12}")
    return 0


# --------------------------------------------------------------------------- view


def _add_view(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("view", help="open a rerun recording (.rrd) in the viewer, or say how to")
    p.add_argument("file", metavar="FILE", help="a .rrd file written by simulate --rrd or paper")
    p.add_argument("--print", dest="print_only", action="store_true", help="only print how to open it")


def _cmd_view(args: argparse.Namespace) -> int:
    from .viewer import check_recording, has_display, open_command, open_in_viewer

    info = check_recording(args.file)
    if args.print_only or not has_display():
        why = "" if args.print_only else "no display found; "
        print(f"{why}open the recording with:  {open_command(info.path)}")
        return 0
    pid = open_in_viewer(info.path)
    print(f"opened {info.path} in the rerun viewer (pid {pid})")
    return 0


# --------------------------------------------------------------------------- compare


def _add_compare(sub: argparse._SubParsersAction) -> None:
    from .mujoco_engine import MUJOCO_FRICTION_MODES

    p = sub.add_parser("compare", help="one scenario in both engines at the same step: differences and metrics")
    p.add_argument("--scenario", required=True, help="scenario name (A-origin, ..., C-1)")
    p.add_argument("--friction", default="callback", help=f"MuJoCo friction mode: {', '.join(MUJOCO_FRICTION_MODES)}")
    p.add_argument("--dt", type=_float_arg("--dt"), help="step of both engines, s (default: from the RK4 bound)")
    p.add_argument("--duration", type=_float_arg("--duration"), help="horizon, s (default: the scenario's, 5 s)")
    p.add_argument("--model", help="MuJoCo model file (default: models/servo.xml)")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def _cmd_compare(args: argparse.Namespace) -> int:
    from .compare import compare, format_table

    sc = scenario_from_args(args)
    result = compare(sc, friction=args.friction, dt=args.dt, model_path=args.model)
    if args.json:
        print_json(result)
    else:
        print(format_table(result))
    return 0


# --------------------------------------------------------------------------- paper


def _add_paper(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("paper", help="every paper scenario in both engines: ledger, recordings, figures")
    p.add_argument("--out", default="paper-results", help="output folder (default: paper-results)")
    p.add_argument("--quick", action="store_true", help="3 s horizons and 8 box samples instead of 5 s and 32")
    p.add_argument("--samples", type=int, default=None, help="random box samples besides the 32 vertices")
    p.add_argument("--seed", type=int, default=0, help="seed of the box samples (default 0)")
    p.add_argument("--no-mujoco", dest="no_mujoco", action="store_true", help="ODE columns only")
    p.add_argument("--json", action="store_true", help="print report.json instead of the table")


def _cmd_paper(args: argparse.Namespace) -> int:
    from .claims import ENGINE_LABELS, format_table, stderr_progress
    from .paper import run_paper

    if args.samples is not None and args.samples < 0:
        raise UsageError(f"--samples {args.samples!r} must be >= 0")
    engines = ("ode",) if args.no_mujoco else ENGINE_LABELS
    try:
        report = run_paper(
            args.out, quick=args.quick, n_samples=args.samples, seed=args.seed, engines=engines,
            progress=stderr_progress("paper"), parallel=True,
        )  # fmt: skip
    except KeyboardInterrupt:
        raise KeyboardInterrupt(_finished_outputs(args.out)) from None
    if args.json:
        print_json(report)
    else:
        print(format_table(report))
        print(f"written to {args.out}: report.json, report.md, {len(report['outputs']['recordings'])} recordings, "
              f"{len(report['outputs']['figures'])} figures")  # fmt: skip
    return 0


def _finished_outputs(folder: str) -> str:
    """What an interrupted run left in ``folder``: only complete files exist there (atomic writes)."""
    from pathlib import Path

    root = Path(folder)
    done = sorted(str(p.relative_to(root)) for p in root.rglob("*") if p.is_file() and not p.name.endswith(".part"))
    if not done:
        return f"nothing was written to {folder}"
    report = "report.json" in done
    return f"{len(done)} complete file(s) in {folder} ({', '.join(done[:4])}{', ...' if len(done) > 4 else ''})" + (
        "" if report else "; no report was written"
    )


# --------------------------------------------------------------------------- invariance


def _add_invariance(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "invariance", help="analytic check of the sets' Lyapunov conditions over the box; exit 1 if one fails"
    )
    p.add_argument("--scenario", required=True, help="scenario name (A-origin, ..., C-1): its sets and controller")
    p.add_argument("--k", type=_float_arg("--k"), help="gain k, N m")
    p.add_argument("--gamma", type=_float_arg("--gamma"), help="slope gamma of the smooth laws, s/rad")
    p.add_argument("--e0", type=_e0_arg, help="initial error E1,E2 (rad, rad/s): Theta's for case B")
    p.add_argument("--param", action="append", metavar="NAME=VALUE", help="nominal plant override (box: ±20 %%)")
    p.add_argument("--points", type=int, default=101, help="points per face (default 101)")
    p.add_argument("--phases", type=int, default=1000, help="reference phases over one period (default 1000)")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def _cmd_invariance(args: argparse.Namespace) -> int:
    from .invariance import check_invariance, format_report

    rep = check_invariance(scenario_from_args(args), n_points=args.points, n_phase=args.phases)
    if args.json:
        print_json(rep.as_dict())
    else:
        print(format_report(rep))
    return 0 if rep.holds else 1


# --------------------------------------------------------------------------- montecarlo


def _add_montecarlo(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("montecarlo", help="N sampled plants + the 32 box vertices, initial errors drawn in the set")
    p.add_argument("--scenario", required=True, help="scenario name (A-origin, ..., C-1)")
    p.add_argument("--engine", default="ode", help="ode (default) or mujoco")
    p.add_argument("--friction", default="callback", help="friction mode of the engine (default callback)")
    p.add_argument("--n", type=int, default=1000, help="random plants besides the 32 vertices (default 1000)")
    p.add_argument("--seed", type=int, default=0, help="seed of plants and initial errors (default 0)")
    p.add_argument("--duration", type=_float_arg("--duration"), help="horizon, s (default: the scenario's, at most 2)")
    p.add_argument("--dt", type=_float_arg("--dt"), help="integration step, s (default: from the RK4 bound)")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def _cmd_montecarlo(args: argparse.Namespace) -> int:
    from .montecarlo import format_result, run_montecarlo
    from .scenarios import get_scenario

    sc = get_scenario(args.scenario)
    if args.n < 0:
        raise UsageError(f"--n {args.n!r} must be >= 0")
    res = run_montecarlo(
        sc, engine=args.engine, friction=args.friction, n=args.n, seed=args.seed, duration=args.duration, dt=args.dt
    )
    if args.json:
        print_json(res)
    else:
        print(format_result(res))
    return 0


# --------------------------------------------------------------------------- main

_COMMANDS: list[tuple[Callable[[argparse._SubParsersAction], None], Callable[[argparse.Namespace], int]]] = [
    (_add_simulate, _cmd_simulate),
    (_add_design, _cmd_design),
    (_add_view, _cmd_view),
    (_add_compare, _cmd_compare),
    (_add_paper, _cmd_paper),
    (_add_montecarlo, _cmd_montecarlo),
    (_add_invariance, _cmd_invariance),
]


def build_parser() -> argparse.ArgumentParser:
    """The full parser (every subcommand)."""
    from . import __version__

    parser = _Parser(
        prog=PROG, description="Invariant sets of sliding-mode control on a MuJoCo servo and an analytic ODE."
    )
    parser.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for add, cmd in _COMMANDS:
        before = set(sub.choices)
        add(sub)
        for name in set(sub.choices) - before:
            sub.choices[name].set_defaults(_run=cmd)
    return parser


def _join_negative_values(argv: list[str]) -> list[str]:
    """Let ``--e0 -0.035,1.75`` through: argparse would read the value as an option."""
    out: list[str] = []
    i = 0
    while i < len(argv):
        a = argv[i]
        if a in ("--e0",) and i + 1 < len(argv) and argv[i + 1].startswith("-"):
            out.append(f"{a}={argv[i + 1]}")
            i += 2
            continue
        out.append(a)
        i += 1
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    argv = _join_negative_values(list(sys.argv[1:] if argv is None else argv))
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        if getattr(args, "_run", None) is None:
            parser.print_help(sys.stderr)
            return 2
        return int(args._run(args))
    except UsageError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    except SimulationError as exc:
        print(f"{PROG}: simulation failed: {exc}", file=sys.stderr)
        return 3
    except KeyboardInterrupt as exc:
        detail = f": {exc}" if str(exc) else ""
        print(f"{PROG}: interrupted{detail}", file=sys.stderr)
        return 130
