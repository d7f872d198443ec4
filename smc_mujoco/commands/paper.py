"""``smc-mujoco paper``: every paper scenario in both engines: ledger, recordings, figures."""

from __future__ import annotations

import argparse

from smc_mujoco.commands.common import finished_outputs, max_points_arg, print_json, seed_arg
from smc_mujoco.commands.renamed import add_renamed, given_as
from smc_mujoco.errors import UsageError


def add(sub: argparse._SubParsersAction) -> None:
    """Declare the command and its options."""
    p = sub.add_parser("paper", help="every paper scenario in both engines: ledger, recordings, figures")
    p.add_argument("--out", default="paper-results", metavar="DIR", help="output folder (default: paper-results)")
    p.add_argument(
        "--quick", action="store_true",
        help="3 s horizons, 8 box samples instead of 32, the MuJoCo callback column only, no claim-3 readings",
    )  # fmt: skip
    add_renamed(p, "--n", "--samples", type=int, default=None, help="random box samples besides the 32 vertices")
    p.add_argument("--seed", type=seed_arg, default=0, help="seed of the box samples and of the box search (default 0)")
    add_renamed(
        p, "--search-plants", "--search-budget", dest="search_budget", type=int, default=None, metavar="N",
        help="plants the CMA-ES box search may run per claim (default 64; --quick: 0, no search)",
    )  # fmt: skip
    p.add_argument("--no-mujoco", dest="no_mujoco", action="store_true", help="ODE columns only")
    p.add_argument("--json", action="store_true", help="print report.json instead of the table")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p.add_argument(
        "--max-points", dest="max_points", type=max_points_arg, default=None, metavar="N",
        help="samples kept per recorded signal (min/max per time bin; 0 = every step; default 4000)",
    )  # fmt: skip


def run(args: argparse.Namespace) -> int:
    """Run the command; returns the exit code."""
    from smc_mujoco.outputs.paper import run_paper
    from smc_mujoco.progress import stage_printer
    from smc_mujoco.studies.ledger.model import ENGINE_LABELS
    from smc_mujoco.studies.ledger.report import format_table
    from smc_mujoco.studies.ledger.search import require_search_budget

    if args.n is not None and args.n < 0:
        raise UsageError(f"{given_as(args, '--n')} {args.n!r} must be >= 0")
    if args.search_budget is not None:
        require_search_budget(args.search_budget, flag=given_as(args, "--search-plants"))
    # --quick keeps one MuJoCo column, the one that must equal the ODE to rounding: the two columns run in
    # worker processes beside the ODE work, and on two cores the second one sets the pace
    engines = ("ode",) if args.no_mujoco else (ENGINE_LABELS[:2] if args.quick else ENGINE_LABELS)
    try:
        report = run_paper(
            args.out, quick=args.quick, n_samples=args.n, seed=args.seed, engines=engines,
            progress=stage_printer("paper", quiet=args.quiet), parallel=True, search_budget=args.search_budget,
            **({} if args.max_points is None else {"max_points": args.max_points or None}),
        )  # fmt: skip
    except KeyboardInterrupt:
        raise KeyboardInterrupt(finished_outputs(args.out)) from None
    if args.json:
        print_json(report)
    else:
        print(format_table(report))
        n_rec, n_fig = len(report["outputs"]["recordings"]), len(report["outputs"]["figures"])
        print(f"written to {args.out}: report.json, report.md, report.html, {n_rec} recordings, {n_fig} figures")
    return 1 if report["summary"].get("fails") else 0  # "not reproduced" (a figure's number) is not a failure
