"""``smc-mujoco compare``: one scenario in both engines at the same step."""

from __future__ import annotations

import argparse

from smc_mujoco.commands.common import float_arg, print_json, scenario_from_args


def add(sub: argparse._SubParsersAction) -> None:
    """Declare the command and its options."""
    from smc_mujoco.servo.names import FRICTION_MODES

    p = sub.add_parser("compare", help="one scenario in both engines at the same step: differences and metrics")
    p.add_argument("--scenario", required=True, help="scenario name (A-origin, ..., C-1)")
    p.add_argument("--friction", default="callback", help=f"MuJoCo friction mode: {', '.join(FRICTION_MODES)}")
    p.add_argument("--dt", type=float_arg("--dt"), help="step of both engines, s (default: from the RK4 bound)")
    p.add_argument("--duration", type=float_arg("--duration"), help="horizon, s (default: the scenario's, 5 s)")
    p.add_argument("--model", help="MuJoCo model file (default: models/servo.xml)")
    p.add_argument("--json", action="store_true", help="print one JSON object (progress: one stderr line per engine)")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")


def run(args: argparse.Namespace) -> int:
    """Run the command; returns the exit code."""
    from smc_mujoco.outputs.progress import run_progress
    from smc_mujoco.studies.compare import compare, format_table

    sc = scenario_from_args(args)

    def progress(what: str):
        return run_progress("compare", what, quiet=args.quiet, lines=args.json)

    result = compare(sc, friction=args.friction, dt=args.dt, model_path=args.model, progress=progress)
    if args.json:
        print_json(result)
    else:
        print(format_table(result))
    return 0
