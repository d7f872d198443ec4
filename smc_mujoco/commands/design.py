"""``smc-mujoco design``: the paper's gain design (Appendix A / B, Eq. 35)."""

from __future__ import annotations

import argparse
import math

from smc_mujoco.commands.common import e0_arg, float_arg, print_json


def add(sub: argparse._SubParsersAction) -> None:
    """Declare the command and its options."""
    p = sub.add_parser("design", help="the paper's gain design (Appendix A / B, Eq. 35), or your file's")
    p.add_argument(
        "--case", help="A (atan, permissible error), B (sgn, initial condition), C (atan on B's set)"
    )
    p.add_argument(
        "--config", metavar="FILE.toml",
        help="experiment file: its case, box, lambda, e_per, beta, alpha, e0 and reference bounds; flags override",
    )  # fmt: skip
    p.add_argument("--lambda", dest="lam", type=float_arg("--lambda"), help="slope lambda of s, 1/s (default 25)")
    p.add_argument(
        "--e-per", dest="e_per", type=float_arg("--e-per"), help="permissible |e1|, rad (default pi/3600)"
    )
    p.add_argument("--beta", type=float_arg("--beta"), help="Eq. 19 factor, > 1 (default 1.25)")
    p.add_argument(
        "--alpha",
        type=float_arg("--alpha"),
        default=None,
        help="margin over the bound before rounding up, >= 1 (default 1.01)",
    )
    p.add_argument("--e0", type=e0_arg, help="initial error for B/C, E1,E2 (default 0.035,0)")
    p.add_argument(
        "--rel", type=float_arg("--rel"), help="relative half-width of the uncertainty box (default 0.2)"
    )
    p.add_argument(
        "--param", action="append", metavar="NAME=VALUE", help="nominal plant parameter override; repeatable"
    )
    p.add_argument(
        "--sample-rate", dest="sample_rate", type=float_arg("--sample-rate"),
        help="a sampled controller's rate, Hz: suggest the largest hold period that keeps the sets, with its proof "
        "or a run that falsifies the rate",
    )  # fmt: skip
    p.add_argument(
        "--discretization", metavar="NAME", help="the sampled law: explicit (default) or implicit (sgn, sat)"
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")


_DESIGN_ROWS = ("lam", "e_per", "delta", "beta", "alpha", "F_max", "e2_max", "h", "k_bound", "k", "gamma")


def run(args: argparse.Namespace) -> int:
    """Run the command; returns the exit code."""
    from smc_mujoco.theory.design import design_case

    exp, case, kw = _inputs(args)
    d = design_case(case, **kw)
    box, lam, e_per, e0 = kw["box"], kw["lam"], kw["e_per"], kw["e0"]
    out = d.as_dict()
    out["unrounded"] = {"h": d.h, "k": d.k_bound, "gamma": d.gamma}
    out["rounded"] = {"k": d.k, "gamma": round(d.gamma) if math.isfinite(d.gamma) else None}
    used = None
    if args.config is not None and not any(v is not None for v in (args.case, args.param, args.rel, args.lam,
                                                                     args.e_per, args.beta, args.alpha, args.e0)):
        sc = exp.scenario  # what simulate, check and certify run for this file: its k and gamma, designed or given
        used = {"k": sc.k, "gamma": None if sc.law == "sgn" else sc.gamma}
        out["used"] = used
    if args.sample_rate is not None:
        out["hold"] = _hold_advice(args, d, exp if args.config is not None else None, box, lam, e_per, e0,
                                   used).as_dict()  # fmt: skip
    if args.json:
        print_json(out)
        return 0
    _print_design(args, d, used, out)
    return 0


def _pick(flag: object, value: object) -> object:
    return value if flag is None else flag


def _inputs(args: argparse.Namespace):
    """``(experiment or None, case, design_case's keywords)``: the paper's rule with the flags over its
    defaults, or the ``--config`` file's controller, box and signal with the flags over them."""
    import dataclasses

    from smc_mujoco.errors import UsageError
    from smc_mujoco.servo.params import UncertaintyBox, parse_param_overrides
    from smc_mujoco.servo.reference import AD_MAX, VD_MAX
    from smc_mujoco.theory.design import DEFAULT_ALPHA

    pick = _pick
    exp = None
    if args.config is None:
        if args.case is None:
            raise UsageError("give --case A|B|C (the paper's rule) or --config FILE.toml (your experiment)")
        box = UncertaintyBox(nominal=parse_param_overrides(args.param), rel=pick(args.rel, 0.2))
        case, lam, e_per = args.case, pick(args.lam, 25.0), pick(args.e_per, math.pi / 3600)
        beta, alpha, e0 = pick(args.beta, 1.25), pick(args.alpha, DEFAULT_ALPHA), pick(args.e0, (0.035, 0.0))
        vd_max, ad_max = VD_MAX, AD_MAX
    else:
        from smc_mujoco.sim.experiment import read_experiment

        exp = read_experiment(args.config)
        c = exp.controller
        case = pick(args.case, c.case)
        if not case:
            raise UsageError(f"{args.config}: [controller] case is none; give --case A|B|C or a case in the file")
        box = exp.box
        if args.param:
            box = dataclasses.replace(box, nominal=parse_param_overrides(args.param, box.nominal))
        if args.rel is not None:
            box = dataclasses.replace(box, rel=args.rel)
        lam, e_per = pick(args.lam, c.lam), pick(args.e_per, c.e_per)
        beta, alpha = pick(args.beta, c.beta), pick(args.alpha, c.alpha)
        e0 = pick(args.e0, c.design_e0 if c.design_e0 is not None else exp.start.e0)
        vd_max, ad_max = exp.signal.bounds()
    return exp, case, dict(box=box, lam=lam, e_per=e_per, beta=beta, alpha=alpha, e0=e0,
                           reference_bounds=(vd_max, ad_max))  # fmt: skip


def _print_design(args: argparse.Namespace, d, used: dict | None, out: dict) -> None:
    """The design as text: the computed rows beside the paper's, the gains the file's runs use, the hold advice."""
    print(
        f"case {d.case}: {d.law} law, lambda = {d.lam:g} 1/s, attractive (Eq. 6/16): {'yes' if d.attractive else 'NO'}"
    )
    print(f"{'':10}{'computed':>14}{'paper':>12}")
    for key in _DESIGN_ROWS:
        value = getattr(d, key)
        if isinstance(value, float) and math.isnan(value):
            continue
        paper = d.paper.get(key)
        ptext = f"{paper:.6g}" if paper is not None else "-"
        print(f"{key:10}{value:>14.6g}{ptext:>12}")
    if used is not None:
        print(f"{'k used':10}{used['k']:>14.6g}{'':>12}  (the file's runs)")
        if used["gamma"] is not None:
            print(f"{'gamma used':10}{used['gamma']:>14.6g}{'':>12}  (the file's runs)")
    elif d.case != "B":
        print(f"{'gamma rnd':10}{round(d.gamma):>14d}{'141':>12}  (rounded as the paper's scenarios use it)")
    if "hold" in out:
        print(f"sampled at {args.sample_rate:g} Hz: {out['hold']['text']}")


def _hold_advice(args: argparse.Namespace, d, exp, box, lam: float, e_per: float, e0, used):
    """``--sample-rate``'s advice for the designed gains (:func:`smc_mujoco.studies.hold_advice.advise`)."""
    import shlex

    from smc_mujoco.servo.scenario import get_scenario
    from smc_mujoco.studies.hold_advice import advise

    gamma = None if d.case == "B" else float(round(d.gamma))
    disc = args.discretization or (exp.controller.discretization if exp is not None else "explicit")
    if exp is not None and used is not None:  # the file's own runs
        sc, words = exp.scenario, [f"--config {shlex.quote(args.config)}"]
    else:
        base = exp.scenario if exp is not None else get_scenario({"A": "A-origin", "B": "B-1", "C": "C-1"}[d.case])
        start = base.e0 if d.case == "A" else tuple(e0)
        sc = base.replace(k=d.k, **({} if gamma is None else {"gamma": gamma}), lam=lam, e_per=e_per, e0=start,
                          design_e0=tuple(e0), plant=box.nominal, box=box)  # fmt: skip
        words = [f"--config {shlex.quote(args.config)}" if exp is not None else f"--scenario {base.name}",
                 f"--k {d.k!r}", *([] if gamma is None else [f"--gamma {gamma!r}"]), f"--lambda {lam!r}",
                 f"--e-per {e_per!r}", *(f"--param {shlex.quote(p)}" for p in args.param or [])]  # fmt: skip
    return advise(sc.replace(sample_rate=args.sample_rate, discretization=disc), " ".join(words))
