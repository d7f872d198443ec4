"""``smc-mujoco compare``: one scenario in both engines at the same step."""

from __future__ import annotations

import argparse

from smc_mujoco.commands.common import (
    add_model_args,
    add_plant_controller_args,
    add_source_args,
    experiment_from_args,
    float_arg,
    model_options,
    print_json,
    run_option,
    scenario_from_args,
)  # fmt: skip


def add(sub: argparse._SubParsersAction) -> None:
    """Declare the command and its options."""
    from smc_mujoco.servo.names import FRICTION_MODES

    p = sub.add_parser("compare", help="one scenario in both engines at the same step: differences and metrics")
    add_source_args(p)
    p.add_argument("--friction", help=f"MuJoCo friction mode: {', '.join(FRICTION_MODES)} (default callback)")
    p.add_argument("--dt", type=float_arg("--dt"), help="step of both engines, s (default: from the RK4 bound)")
    p.add_argument("--duration", type=float_arg("--duration"), help="horizon, s (default: the scenario's, 5 s)")
    add_plant_controller_args(p)
    add_model_args(p)
    p.add_argument("--json", action="store_true", help="print one JSON object (progress: one stderr line per engine)")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")


def run(args: argparse.Namespace) -> int:
    """Run the command; returns the exit code."""
    from smc_mujoco.progress import run_progress
    from smc_mujoco.studies.compare import compare, format_table

    exp = experiment_from_args(args)
    sc = scenario_from_args(args, experiment=exp)

    def progress(what: str):
        return run_progress("compare", what, quiet=args.quiet, lines=args.json)

    from smc_mujoco.commands.common import variant_of

    variant = variant_of(exp)
    result = compare(
        sc, friction=run_option(args, "friction", exp, "callback"), dt=run_option(args, "dt", exp, None),
        progress=progress, variant=variant, **({} if variant is not None else model_options(args, exp, "mujoco")),
    )  # fmt: skip
    if args.json:
        print_json(result)
    else:
        print(format_table(result))
    return 0
