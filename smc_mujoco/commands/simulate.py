"""``smc-mujoco simulate``: one scenario, one engine, metrics and set verdicts."""

from __future__ import annotations

import argparse

from smc_mujoco.commands.common import (
    add_controller_args,
    add_model_args,
    add_plant_controller_args,
    add_source_args,
    experiment_from_args,
    float_arg,
    max_points_arg,
    model_options,
    print_json,
    run_option,
    scenario_from_args,
    variant_of,
)  # fmt: skip
from smc_mujoco.commands.renamed import add_renamed
from smc_mujoco.errors import UsageError


def add(sub: argparse._SubParsersAction) -> None:
    """Declare the command and its options."""
    from smc_mujoco.servo.names import FRICTION_MODES

    p = sub.add_parser("simulate", help="simulate one scenario with one engine")
    add_source_args(p)
    p.add_argument("--engine", help="ode (default; or the file's [run] engine), mujoco or both (the two, compared)")
    p.add_argument("--friction", help=f"friction mode: {', '.join(FRICTION_MODES)} (default callback)")
    p.add_argument("--duration", type=float_arg("--duration"), help="horizon, s (default: the scenario's, 5 s)")
    p.add_argument("--dt", type=float_arg("--dt"), help="integration step, s (default: from the RK4 bound)")
    add_plant_controller_args(p)
    p.add_argument(
        "--reference", metavar="KIND:KEY=VALUE,...",
        help="the reference in place of the scenario's (or the file's [reference]): paper, "
        "sine:amplitude=A,frequency=F, step:amplitude=A,t_step=T[,rise=R] or "
        "move:distance=D,v_max=V,a_max=A[,dwell=S,profile=s-curve,jerk=J,repeat=N,back_and_forth=true]; "
        "a step or a move prints its servo metrics",
    )  # fmt: skip
    p.add_argument(
        "--tail-from", dest="tail_from", type=float_arg("--tail-from"), help="start of the tail window, s (default 1)"
    )
    add_model_args(p)
    add_controller_args(p)
    p.add_argument("--rrd", help="write a rerun recording to this path")
    p.add_argument(
        "--max-points",
        dest="max_points",
        type=max_points_arg,
        default=None,
        metavar="N",
        help="samples kept per recorded signal (min/max per time bin; 0 = every step; default 4000)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object (progress: one stderr line)")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    from smc_mujoco.outputs.export import export_arg

    add_renamed(p, "--trajectory", "--out", type=export_arg("--trajectory"), old_type=export_arg("--out"),
                metavar="FILE", help="write the trajectory to FILE.parquet, FILE.csv or FILE.npz")  # fmt: skip


def run(args: argparse.Namespace) -> int:
    """Run the command; returns the exit code."""
    from smc_mujoco.errors import require_choice
    from smc_mujoco.outputs.recording import write_recording
    from smc_mujoco.sim import engines
    from smc_mujoco.theory.hold import hold_bound

    exp, sc = _experiment_and_scenario(args)
    given = args.engine or (exp.run.engine if exp is not None else "ode")
    engine = require_choice("engine", given, (*engines.ENGINES, "both"))
    if args.model and engine == "ode" and not args.from_model:
        raise UsageError(
            f"--model {args.model!r} applies to --engine mujoco only (the ODE engine has no model file; "
            "with --from-model it takes the model's J, sigma and Fc)"
        )
    if args.rrd:  # an unwritable recording is refused before the run, not after it
        from pathlib import Path

        from smc_mujoco.files import ensure_dir

        ensure_dir(Path(args.rrd).parent)
    names = ("ode", "mujoco") if engine == "both" else (engine,)
    runs = {name: _simulate_one(args, exp, sc, name, both=engine == "both") for name in names}
    result = _results(runs) if engine == "both" else runs[engine][1]
    bound = hold_bound(sc)
    if bound is not None:  # the sampled controller's proved hold bound, or why none covers it
        result["hold_bound"] = bound.as_dict()
    if args.rrd:
        points = {} if args.max_points is None else {"max_points": args.max_points or None}
        trajs = [tr for tr, _ in runs.values()]
        result["rrd"] = str(write_recording(args.rrd, trajs, scenario=sc, labels=list(runs), **points))
    if args.trajectory:  # before anything is printed: a refused write leaves stdout empty
        from smc_mujoco.outputs.export import write_trajectory

        write_trajectory(args.trajectory, {name: tr for name, (tr, _) in runs.items()})
    if args.json:
        print_json(result)
    else:
        _print_runs(runs, result, bound)
    return 0


def _experiment_and_scenario(args: argparse.Namespace):
    """``(experiment or None, scenario)`` from the flags, with ``--reference`` in place of the file's or the
    scenario's reference."""
    exp = experiment_from_args(args)
    signal = None
    if args.reference:
        from smc_mujoco.sim.reference_flag import reference_from_flag, with_reference

        spec, signal = reference_from_flag(args.reference)
        exp = with_reference(exp, spec) if exp is not None else None
    sc = scenario_from_args(args, experiment=exp)
    if signal is not None and exp is None:
        from smc_mujoco.commands.common import check_scenario

        sc = sc.replace(reference=signal)
        check_scenario(sc)
    return exp, sc


def _print_runs(runs: dict, result: dict, bound) -> None:
    """Each engine's result as text, the friction note, the hold bound and the engines' agreement."""
    for name, (_, res) in runs.items():
        if len(runs) > 1:
            print(f"--- {name}")
        _print_result(res)
        if "servo_metrics" in res:
            from smc_mujoco.sim.servo_metrics import format_servo_metrics

            print("\n".join(format_servo_metrics(res["servo_metrics"])))
    note = next((res["friction_note"] for _, res in runs.values() if "friction_note" in res), None)
    if note:
        print(note)
    if bound is not None:
        print(f"hold bound: {bound.line()}")
    if len(runs) > 1:
        print(f"--- MuJoCo - ODE: max |de1| {result['agreement']['max_abs_delta_e1']:.3g} rad, "
              f"max |de2| {result['agreement']['max_abs_delta_e2']:.3g} rad/s")  # fmt: skip


def _simulate_one(args: argparse.Namespace, exp, sc, engine: str, *, both: bool):
    """One engine's trajectory and its result (metrics, set verdicts and why a set was left).

    In a run of both engines the ODE takes Eq. 27 (``callback``) where the friction mode is MuJoCo's own.
    """
    from smc_mujoco.progress import run_progress
    from smc_mujoco.sim import engines
    from smc_mujoco.sim.metrics import summary
    from smc_mujoco.sim.verdicts import set_fields
    from smc_mujoco.studies.compare import exit_note
    from smc_mujoco.theory.design import boundary_layer
    from smc_mujoco.theory.sets import sets_for

    variant = variant_of(exp)
    options = {} if variant is not None else model_options(args, exp, engine)
    if args.controller != "python" or args.cc is not None:  # the ODE column of --engine both stays the Python law
        from smc_mujoco.errors import require_choice

        require_choice("controller", args.controller, engines.CONTROLLERS)
        if engine == "mujoco":
            options.update(controller=args.controller, cc=args.cc)
        elif not both:
            raise UsageError("--controller c runs in MuJoCo's control callback; give --engine mujoco (or both)")
    friction = run_option(args, "friction", exp, "callback")
    if both and engine == "ode" and friction not in ("callback", "karnopp"):
        friction = "callback"
    with run_progress("simulate", f"{engine} ({friction})", quiet=args.quiet, lines=args.json) as p:
        traj = engines.simulate(
            sc, engine=engine, friction=friction, dt=run_option(args, "dt", exp, None),
            tail_from=run_option(args, "tail_from", exp, 1.0), progress=None if variant else p, warn=False,
            variant=variant, **options,
        )  # fmt: skip
    delta = boundary_layer(sc.lam, sc.e_per) if sc.case in ("A", "C") else None
    result = summary(traj, delta=delta)
    result.update(set_fields(traj, sc))
    for st in sets_for(sc):
        why = exit_note(sc.law, st, traj.stats)
        if why and st.name in result.get("sets", {}):
            result["sets"][st.name]["why"] = why
    from smc_mujoco.sim.reference_flag import servo_fields

    result.update(servo_fields(traj, sc.reference, friction))
    return traj, result


def _results(runs: dict) -> dict:
    """Both engines' results: the ODE's at the top level, each engine's under ``engines``, their agreement."""
    import numpy as np

    (a, ra), (b, rb) = runs["ode"], runs["mujoco"]
    out = dict(ra)
    out["engine"] = "both"
    out["engines"] = {"ode": ra, "mujoco": rb}
    out["agreement"] = {"max_abs_delta_e1": float(np.abs(b.e1 - a.e1).max()),
                        "max_abs_delta_e2": float(np.abs(b.e2 - a.e2).max())}  # fmt: skip
    return out


def _print_result(result: dict) -> None:
    """The metrics, one per line, then one line per set."""
    width = max(len(k) for k in result if k != "friction_note")
    for key, value in result.items():
        if isinstance(value, dict) or key == "friction_note":  # the note is one line after the metrics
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
            + (f"  <- {v['why']}" if v.get("why") else "")
        )
