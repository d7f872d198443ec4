"""``smc-mujoco export-c FILE.toml --out DIR``: the designed controller as dependency-free C99 code."""

from __future__ import annotations

import argparse

from smc_mujoco.commands.common import add_plant_controller_args


def add(sub: argparse._SubParsersAction) -> None:
    """Declare the command and its options."""
    from smc_mujoco.commands.common import SCENARIO_NAMES

    p = sub.add_parser(
        "export-c",
        help="write the designed controller (law, gains, discretisation, sensor model, u_max) as C99 source and "
        "header with a README, to compile for the bench; simulate/check --controller c run it in MuJoCo's loop",
    )  # fmt: skip
    p.add_argument("file", metavar="FILE.toml", nargs="?", default=None,
                   help="the experiment file (smc-mujoco init writes one)")  # fmt: skip
    p.add_argument("--scenario", default=None, help=f"a paper scenario instead of a file ({SCENARIO_NAMES})")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="folder for smc_controller.h, smc_controller.c and README.txt")  # fmt: skip
    add_plant_controller_args(p, e0=False)
    p.add_argument("--json", action="store_true", help="print the files written and the design as one JSON object")


def run(args: argparse.Namespace) -> int:
    """Run the command; returns the exit code."""
    import dataclasses

    from smc_mujoco.commands.common import experiment_from_args, print_json, scenario_from_args, variant_of
    from smc_mujoco.outputs.c_export import write_controller
    from smc_mujoco.sim.c_law import controller_spec

    args.config = args.file
    exp = experiment_from_args(args, neither="give FILE.toml (your experiment) or --scenario NAME (a paper scenario)")
    sc = scenario_from_args(args, experiment=exp)
    spec = controller_spec(sc, variant_of(exp))  # every refusal before the folder is made
    source = f"the experiment file {args.file}" if args.file else f"the paper's scenario {sc.name}"
    paths = write_controller(args.out, spec, source=source)
    if args.json:
        print_json({"files": [str(p) for p in paths], "controller": dataclasses.asdict(spec)})
    else:
        print(f"wrote {', '.join(str(p) for p in paths)}: {spec.law}, k = {spec.k:.6g} N m, "
              f"{'continuous' if spec.Ts is None else f'Ts = {spec.Ts:.6g} s'}, {spec.discretization}")  # fmt: skip
    return 0
