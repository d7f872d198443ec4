"""``smc-mujoco montecarlo``: sampled plants and box vertices, initial errors drawn in the set, in chunks.

One process by default; ``--workers N`` runs the chunks on an embedded Dask LocalCluster, ``--scheduler``
on an existing cluster; ``--out DIR`` streams the runs into a Parquet dataset that ``--resume DIR`` continues.
"""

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
from smc_mujoco.errors import UsageError


def add(sub: argparse._SubParsersAction) -> None:
    """Declare the command and its options."""
    p = sub.add_parser(
        "montecarlo",
        help="N sampled plants + the box's vertices, initial errors drawn in the set; exit 1 if a run leaves its set",
    )
    add_source_args(p)
    add_plant_controller_args(p, e0=False)
    p.add_argument("--engine", help="ode (default; or the file's [run] engine) or mujoco")
    p.add_argument("--friction", help="friction mode of the engine (default: the file's [run] friction, else callback)")
    p.add_argument(
        "--n", type=int, default=1000, help="random plants besides the box's vertices (32 in the paper's; default 1000)"
    )
    p.add_argument("--seed", type=seed_arg, default=0, help="seed of plants and initial errors (default 0)")
    p.add_argument("--duration", type=float_arg("--duration"), help="horizon, s (default: the scenario's, at most 2)")
    p.add_argument("--dt", type=float_arg("--dt"), help="integration step, s (default: from the RK4 bound)")
    p.add_argument(
        "--chunk-size", dest="chunk_size", type=int, default=2000,
        help="sampled plants per chunk, one batch each (default 2000; part of the seeding)",
    )  # fmt: skip
    add_worker_options(p)
    p.add_argument("--out", metavar="DIR", help="write one row per run into a Parquet dataset in this folder")
    p.add_argument("--resume", help="continue the dataset in this folder (the same settings as the run that made it)")
    p.add_argument(
        "--figures", metavar="DIR",
        help="draw the dataset (--out or --resume) as PNGs in DIR: ECDFs of the margins, margin vs plant",
    )  # fmt: skip
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.add_argument("--json", action="store_true", help="print one JSON object (progress: stage lines on stderr)")


def run(args: argparse.Namespace) -> int:
    """Run the command; returns the exit code."""
    from smc_mujoco.studies.montecarlo import format_result, run_montecarlo

    exp = experiment_from_args(args)
    sc = scenario_from_args(args, experiment=exp)
    engine, friction = run_option(args, "engine", exp, "ode"), run_option(args, "friction", exp, "callback")
    if args.n < 0:
        raise UsageError(f"--n {args.n!r} must be >= 0")
    if args.chunk_size < 1:
        raise UsageError(f"--chunk-size {args.chunk_size!r} must be >= 1 (sampled plants per chunk)")
    check_worker_options(args)
    if args.figures and not (args.out or args.resume):
        raise UsageError(f"--figures {args.figures!r} draws the run's dataset; give --out DIR (or --resume DIR) too")
    res = run_montecarlo(
        sc, engine=engine, friction=friction, n=args.n, seed=args.seed, duration=args.duration, dt=args.dt,
        chunk_size=args.chunk_size, workers=args.workers, scheduler=args.scheduler, out=args.out, resume=args.resume,
        quiet=args.quiet, stage_lines=args.json, variant=exp.variant if exp is not None else None,
    )  # fmt: skip
    if args.figures:
        from smc_mujoco.outputs.mc_figures import write_mc_figures

        write_mc_figures(res["dataset"], args.figures, sc.box.varying)
    if args.json:
        print_json({**res, **hold_bound_fields(sc)})
    else:
        print(format_result(res))
        if hold_bound_fields(sc):
            print(f"hold bound: {hold_bound_fields(sc)['hold_bound']['text']}")
    return 1 if res["verdict"] == "fails" else 0
