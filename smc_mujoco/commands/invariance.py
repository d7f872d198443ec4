"""``smc-mujoco invariance``: the analytic check of the sets' Lyapunov conditions over the box."""

from __future__ import annotations

import argparse

from smc_mujoco.commands.common import add_plant_controller_args, add_source_args, print_json, scenario_from_args


def add(sub: argparse._SubParsersAction) -> None:
    """Declare the command and its options."""
    p = sub.add_parser(
        "invariance", help="analytic check of the sets' Lyapunov conditions over the box; exit 1 if one fails"
    )
    add_source_args(p)
    add_plant_controller_args(p)
    p.add_argument("--points", type=int, default=101, help="points per face (default 101)")
    p.add_argument("--phases", type=int, default=1000, help="reference phases over one period (default 1000)")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def run(args: argparse.Namespace) -> int:
    """Run the command; returns the exit code."""
    from smc_mujoco.theory.invariance import check_invariance, format_report

    rep = check_invariance(scenario_from_args(args), n_points=args.points, n_phase=args.phases)
    if args.json:
        print_json(rep.as_dict())
    else:
        print(format_report(rep))
    return 0 if rep.holds else 1
