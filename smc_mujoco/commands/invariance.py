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

    sc = scenario_from_args(args)
    rep = check_invariance(sc, n_points=args.points, n_phase=args.phases)
    held = _held_note(sc)
    if args.json:
        print_json({**rep.as_dict(), **({"sampled": held} if held else {})})
    else:
        print(format_report(rep))
        if held:
            print(f"sampled controller: {held['verdict']}: {held['text']}")
    return 0 if rep.holds else 1


def _held_note(sc) -> dict[str, str] | None:
    """What the continuous conditions say of a sampled controller (None: a continuous one).

    The conditions checked are the continuous law's; a held law is covered by the hold bound
    (:mod:`smc_mujoco.theory.hold`: the explicit law's largest period, the implicit law at its own period).
    """
    if sc.sample_rate is None:
        return None
    from smc_mujoco.theory.hold import hold_bound

    bound = hold_bound(sc)
    text = "the conditions above are the continuous law's" + (f"; {bound.line()}" if bound is not None else "")
    verdict = "continuous law only" if bound is None else f"continuous law only; hold bound {bound.verdict}"
    return {"verdict": verdict, "text": text}
