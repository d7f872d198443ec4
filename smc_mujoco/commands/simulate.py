"""``smc-mujoco simulate``: one scenario, one engine, metrics and set verdicts."""

from __future__ import annotations

import argparse

from smc_mujoco.commands.common import (
    check_scenario,
    e0_arg,
    float_arg,
    max_points_arg,
    print_json,
    scenario_from_args,
)  # fmt: skip
from smc_mujoco.errors import UsageError


def add(sub: argparse._SubParsersAction) -> None:
    """Declare the command and its options."""
    from smc_mujoco.servo.names import FRICTION_MODES, LAWS

    p = sub.add_parser("simulate", help="simulate one scenario with one engine")
    p.add_argument(
        "--scenario", required=True, help="scenario name (A-origin, A-edge-pos, A-edge-neg, B-1, B-2, B-3, C-1)"
    )
    p.add_argument("--engine", default="ode", help="ode (default) or mujoco")
    p.add_argument("--friction", default="callback", help=f"friction mode: {', '.join(FRICTION_MODES)}")
    p.add_argument("--duration", type=float_arg("--duration"), help="horizon, s (default: the scenario's, 5 s)")
    p.add_argument("--dt", type=float_arg("--dt"), help="integration step, s (default: from the RK4 bound)")
    p.add_argument("--law", help=f"control law: {', '.join(LAWS)} (default: the scenario's)")
    p.add_argument("--k", type=float_arg("--k"), help="gain k, N m")
    p.add_argument("--gamma", type=float_arg("--gamma"), help="slope gamma of the smooth laws, s/rad")
    p.add_argument("--lambda", dest="lam", type=float_arg("--lambda"), help="slope lambda of s, 1/s")
    p.add_argument("--e0", type=e0_arg, help="initial error E1,E2 (rad, rad/s)")
    p.add_argument("--u-max", dest="u_max", type=float_arg("--u-max"), help="actuator limit |u| <= U, N m")
    p.add_argument(
        "--sample-rate",
        dest="sample_rate",
        type=float_arg("--sample-rate"),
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
        type=float_arg("--tail-from"),
        default=1.0,
        help="start of the tail window, s (default 1)",
    )
    p.add_argument("--model", help="MuJoCo model file for --engine mujoco (default: the project's models/servo.xml)")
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

    p.add_argument("--out", type=export_arg, help="write the trajectory to FILE.parquet, FILE.csv or FILE.npz")


def run(args: argparse.Namespace) -> int:
    """Run the command; returns the exit code."""
    from smc_mujoco.outputs.recording import write_recording
    from smc_mujoco.sim import engines
    from smc_mujoco.sim.metrics import summary
    from smc_mujoco.theory.design import boundary_layer
    from smc_mujoco.theory.sets import set_fields

    sc = scenario_from_args(args)
    check_scenario(sc)
    from smc_mujoco.errors import require_choice

    require_choice("engine", args.engine, engines.ENGINES)
    options = {"model_path": args.model} if args.model else {}
    if args.model and args.engine != "mujoco":
        raise UsageError(f"--model {args.model!r} applies to --engine mujoco only (the ODE engine has no model file)")
    from smc_mujoco.outputs.progress import run_progress

    if args.rrd:  # an unwritable recording is refused before the run, not after it
        from pathlib import Path

        from smc_mujoco.outputs.files import ensure_dir

        ensure_dir(Path(args.rrd).parent)
    with run_progress("simulate", f"{args.engine} ({args.friction})", quiet=args.quiet, lines=args.json) as p:
        traj = engines.simulate(
            sc, engine=args.engine, friction=args.friction, dt=args.dt, tail_from=args.tail_from, progress=p, **options
        )
    delta = boundary_layer(sc.lam) if sc.case in ("A", "C") else None
    result = summary(traj, delta=delta)
    result.update(set_fields(traj, sc))
    if args.rrd:
        points = {} if args.max_points is None else {"max_points": args.max_points or None}
        result["rrd"] = str(write_recording(args.rrd, [traj], scenario=sc, **points))
    from smc_mujoco.studies.compare import exit_note
    from smc_mujoco.theory.sets import sets_for

    for st in sets_for(sc):
        why = exit_note(sc.law, st, traj.stats)
        if why and st.name in result.get("sets", {}):
            result["sets"][st.name]["why"] = why
    if args.out:  # before anything is printed: a refused write leaves stdout empty
        from smc_mujoco.outputs.export import write_trajectory

        write_trajectory(args.out, {args.engine: traj})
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
                + (f"  <- {v['why']}" if v.get("why") else "")
            )
    return 0
