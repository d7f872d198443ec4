"""``smc-mujoco robustness``: claims swept over a plant variant's parameter, and where each stops holding.

The design swept is a paper scenario (``--scenario``) or an experiment file (``--config FILE.toml``).
"""

from __future__ import annotations

import argparse

from smc_mujoco.commands.common import (
    add_source_args,
    experiment_from_args,
    float_arg,
    hold_bound_fields,
    print_json,
    scenario_from_args,
)


def add(sub: argparse._SubParsersAction) -> None:
    """Declare the command and its options."""
    p = sub.add_parser(
        "robustness",
        help="sweep a non-ideality (motor lag, shaft, encoder, delay...) to its frontier; exit 1 if a claim fails",
    )
    add_source_args(p)
    p.add_argument("--vary", action="append", default=[], metavar="NAME=V1,V2|START:STOP:N",
                   help="parameter and values (once or twice): tau_e, shaft_k, encoder_counts, delay, sample_rate, ...")
    p.add_argument("--with", dest="fixed", action="append", default=[], metavar="NAME=VALUE",
                   help="a variant field fixed at every point, e.g. shaft_d=0.5, collocated=1 (repeatable)")
    p.add_argument("--engine", default="ode", help="ode (default) or both (adds MuJoCo on the nominal plant)")
    p.add_argument("--duration", type=float_arg("--duration"),
                   help="horizon of every run, s (default: the --config file's [run] duration, else 1)")  # fmt: skip
    p.add_argument("--out", metavar="DIR", help="folder for report.md, report.json, frontier.png, first_failing.rrd")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")


def run(args: argparse.Namespace) -> int:
    """Run the command; returns the exit code."""
    from smc_mujoco.errors import UsageError, require_positive
    from smc_mujoco.outputs.robustness_report import markdown, public, write_outputs
    from smc_mujoco.progress import stage_printer
    from smc_mujoco.studies.robustness import parse_vary, parse_with, run_robustness

    exp = experiment_from_args(args)
    sc = scenario_from_args(args, experiment=exp)
    if not 1 <= len(args.vary) <= 2:
        raise UsageError(f"--vary was given {len(args.vary)} times; give it once or twice")
    vary = [parse_vary(v) for v in args.vary]
    fixed = parse_with(args.fixed, [n for n, _ in vary], exp.variant if exp is not None else None)
    given = args.duration if args.duration is not None else sc.duration if exp is not None else 1.0
    duration = require_positive("--duration", given)
    say = stage_printer("robustness", quiet=args.quiet or args.json)
    done = [0]

    def tick(n: int) -> None:
        done[0] += n
        say(f"{done[0]} points simulated")

    res = run_robustness(sc, vary, engine=args.engine, duration=duration, fixed=fixed, progress=tick,
                         say=say)  # fmt: skip
    if args.out:
        for path in write_outputs(res, args.out):
            say(f"wrote {path}")
    if args.json:
        print_json({**public(res), **hold_bound_fields(sc)})
    else:
        print(markdown(res))
        if hold_bound_fields(sc):
            print(f"hold bound: {hold_bound_fields(sc)['hold_bound']['text']}")
    return 1 if res["verdict"] == "fails" else 0  # a claim fails at a swept point
