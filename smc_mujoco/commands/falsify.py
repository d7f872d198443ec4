"""``smc-mujoco falsify``: search the box and the start set for the run closest to breaking a claim."""

from __future__ import annotations

import argparse

from smc_mujoco.commands.common import (
    add_plant_controller_args,
    add_source_args,
    add_worker_options,
    check_worker_options,
    experiment_from_args,
    float_arg,
    hold_bound_fields,
    print_json,
    run_option,
    scenario_from_args,
    seed_arg,
)  # fmt: skip
from smc_mujoco.commands.renamed import add_renamed, given_as


def add(sub: argparse._SubParsersAction) -> None:
    """Declare the command and its options."""
    p = sub.add_parser("falsify", help="CMA-ES search of the box and start set for the worst run of an objective")
    add_source_args(p)
    add_plant_controller_args(p, e0=False)
    p.add_argument(
        "--objective", required=True,
        help="max_abs_e1, max_abs_s_over_delta, set_margin:SET (e.g. set_margin:Delta), set_drop:SET, reaching_time, "
        "max_abs_u",
    )  # fmt: skip
    add_renamed(
        p, "--search-plants", "--budget", dest="budget", type=int, required=True, metavar="N",
        help="runs (plants) the search may spend (>= 64); Monte Carlo gets as many",
    )  # fmt: skip
    p.add_argument("--duration", type=float_arg("--duration"), help="horizon, s (default: the scenario's, at most 2)")
    p.add_argument("--engine", help="ode (default; or the file's [run] engine) or mujoco")
    p.add_argument("--friction", help="friction mode of the engine (default: the file's [run] friction, else callback)")
    p.add_argument("--seed", type=seed_arg, default=0, help="seed of the search and of the Monte Carlo comparison")
    add_worker_options(p)
    p.add_argument("--quiet", action="store_true", help="no stage lines on stderr")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def run(args: argparse.Namespace) -> int:
    """Run the command; returns the exit code."""
    from smc_mujoco.errors import require_choice
    from smc_mujoco.sim.engines import ENGINES
    from smc_mujoco.studies.falsify import MIN_BUDGET, falsify, format_result, parse_objective
    from smc_mujoco.studies.montecarlo import require_count

    exp = experiment_from_args(args)
    sc = scenario_from_args(args, experiment=exp)
    check_worker_options(args)
    engine = require_choice("engine", run_option(args, "engine", exp, "ode"), ENGINES)
    parse_objective(args.objective, sc)  # refused before the plants, as falsify() does, so the flag is named as given
    require_count(given_as(args, "--search-plants"), args.budget, MIN_BUDGET)
    res = falsify(
        sc, args.objective, args.budget, duration=args.duration, engine=engine,
        friction=run_option(args, "friction", exp, "callback"), seed=args.seed, workers=args.workers,
        scheduler=args.scheduler, quiet=args.quiet,
    )  # fmt: skip
    if args.json:
        print_json({**res, **hold_bound_fields(sc)})
    else:
        print(format_result(res))
        if hold_bound_fields(sc):
            print(f"hold bound: {hold_bound_fields(sc)['hold_bound']['text']}")
    return 1 if res["verdict"]["verdict"] == "falsified" else 0
