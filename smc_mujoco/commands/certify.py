"""``smc-mujoco certify``: interval proofs of the sets' invariance, their certificates, the critical gain."""

from __future__ import annotations

import argparse
import math

from smc_mujoco.commands.common import float_arg, print_json, scenario_from_args
from smc_mujoco.commands.renamed import add_renamed, given_as
from smc_mujoco.errors import UsageError


def add(sub: argparse._SubParsersAction) -> None:
    """Declare the command and its options."""
    p = sub.add_parser(
        "certify", help="prove the sets invariant with interval arithmetic (or find a checked counterexample)"
    )
    p.add_argument("--scenario", help="scenario name (A-origin, ..., C-1): its sets, controller and box")
    p.add_argument("--config", metavar="FILE.toml", help="experiment file (flags override it)")
    p.add_argument("--k", type=float_arg("--k"), help="gain k, N m")
    p.add_argument("--gamma", type=float_arg("--gamma"), help="slope gamma of the smooth laws, s/rad")
    p.add_argument("--convention", default="eq27", help="friction at v = 0: eq27 (F(0) = 0, default) or stick")
    add_renamed(p, "--proof-boxes", "--budget", dest="budget", type=int, default=20000, metavar="N",
                help="box evaluations per face (default 20000)")  # fmt: skip
    add_renamed(p, "--certificate", "--out", metavar="FILE", help="write the certificate (JSON) to FILE")
    p.add_argument("--check", metavar="FILE",
                   help="re-verify a certificate file; exit 0 only if it is valid (with --scenario or --config: "
                        "and the certificate is that design's)")  # fmt: skip
    p.add_argument("--friction", help="the friction mode the design runs with (default: the file's [run] friction, "
                                      "else callback); proofs cover callback (Eq. 27) only")  # fmt: skip
    p.add_argument("--critical-gain", dest="critical_gain", action="store_true",
                   help="bracket the smallest gain that proves the set (--set, default Delta) to 1e-4 N m")  # fmt: skip
    p.add_argument("--largest-period", dest="largest_period", action="store_true",
                   help="the largest zero-order-hold period for which the set (--set) is proved")  # fmt: skip
    p.add_argument("--set", dest="set_name", default="Delta",
                   help="the set for --critical-gain and --largest-period (default Delta)")  # fmt: skip
    p.add_argument("--json", action="store_true", help="print one JSON object")


def _check(args: argparse.Namespace) -> int:
    from smc_mujoco.theory.certificate import check_certificate

    if args.critical_gain or args.largest_period or args.certificate:
        raise UsageError(f"--check FILE re-verifies a file; give no {given_as(args, '--certificate')}, --critical-gain "
                         "or --largest-period")  # fmt: skip
    design = scenario_from_args(args) if args.scenario or args.config else None
    res = check_certificate(args.check, design=design)
    if args.json:
        print_json({"file": args.check, "valid": res.ok, "sets": res.sets, "boxes": res.boxes,
                    "problems": res.problems, "design": res.design,
                    "bound_to": None if design is None else design.name})  # fmt: skip
    else:
        whose = "" if design is None else f", {design.name}'s design"
        print(f"{args.check}: {'valid' if res.ok else 'INVALID'}{whose} ({res.boxes} boxes re-evaluated)")
        d = res.design
        if d:
            gamma = "" if d["law"] == "sgn" else f", gamma = {d['gamma']:g}"
            held = "continuous" if d["sample_period"] is None else f"held over {d['sample_period']:g} s"
            print(f"  design: {d['law']}, k = {d['k']:g} N m{gamma}, lambda = {d['lam']:g}, u_max = {d['u_max']:g}, "
                  f"{held}; friction at v = 0: {d['convention']}")  # fmt: skip
            box = ", ".join(f"{n} [{lo:.6g}, {hi:.6g}]" for n, (lo, hi) in d["plants"].items())
            print(f"  plants: {box}")
            print(f"  reference: {d['reference']}")
        for name, verdict in res.sets.items():
            print(f"  {name:6} {verdict}")
        for line in res.problems:
            print(f"  problem: {line}")
    return 0 if res.ok else 1


def replay_source(args: argparse.Namespace, sc) -> str:
    """How a printed replay command names the design: the same source and overrides as this command line."""
    if args.config:
        src = f"--config {args.config}"
        for flag, value in (("--k", args.k), ("--gamma", args.gamma)):
            if value is not None:
                src += f" {flag} {value!r}"
        return src
    return f"--scenario {sc.name} --k {sc.k!r}" + (f" --gamma {sc.gamma!r}" if sc.law != "sgn" else "")


def _critical(args: argparse.Namespace, sc, say) -> int:
    from smc_mujoco.theory.critical import critical_gain
    from smc_mujoco.theory.invariance import check_invariance

    res = critical_gain(sc, set_name=args.set_name, budget=args.budget, say=say, width=1e-4)
    sampled = max(
        (c.needed_k for c in check_invariance(sc).checks if c.set_name == args.set_name and math.isfinite(c.needed_k)),
        default=math.nan,
    )
    if args.json:
        print_json({**res.as_dict(), "k_sampled": sampled})
        return 0
    print(f"{sc.name} {args.set_name}: critical gain in ({res.k_lo:.4f}, {res.k_hi:.4f}] N m "
          f"(width {res.width:.4f}; {len(res.steps)} prover runs, {res.seconds:.1f} s)")  # fmt: skip
    print(f"  k_lo = {res.k_lo:.4f} N m: a checked counterexample; k_hi = {res.k_hi:.4f} N m: proved")
    print(f"  sampled check: {sampled:.4f} N m; Eq. 16's sufficient bound: {res.k_eq16:.4f} N m "
          f"({100 * (res.k_eq16 / res.k_hi - 1):.1f} % above k_hi)")  # fmt: skip
    return 0


def _period(args: argparse.Namespace, sc) -> int:
    from smc_mujoco.theory.sampled import largest_period

    if sc.discretization == "implicit":
        from smc_mujoco.theory.hold import IMPLICIT_NOT_COVERED

        if args.json:
            print_json({"scenario": sc.name, "set_name": args.set_name, "verdict": "not covered",
                        "reason": IMPLICIT_NOT_COVERED.removeprefix("not covered: ")})  # fmt: skip
        else:
            print(f"{sc.name} {args.set_name} under the implicit law: {IMPLICIT_NOT_COVERED}")
        return 0
    res = largest_period(sc, set_name=args.set_name, budget=args.budget)
    if args.json:
        print_json(res.as_dict())
        return 0
    print(f"{sc.name} {args.set_name}: proved under a zero-order hold of period <= {res.period_proved:.4g} s "
          f"({res.rate_hz:.4g} Hz); not proved at {res.period_failed:.4g} s (|s'| <= {res.drift_rate:.4g} rad/s^2; "
          f"{len(res.steps)} periods tried, {res.seconds:.1f} s)")  # fmt: skip
    return 0


def run(args: argparse.Namespace) -> int:
    """Run the command; returns the exit code."""
    from smc_mujoco.progress import stage_printer

    if args.check:
        return _check(args)
    exp, sc, friction = _checked(args)
    if args.certificate:
        from pathlib import Path

        from smc_mujoco.files import ensure_dir

        ensure_dir(Path(args.certificate).parent if str(Path(args.certificate).parent) else ".")
    say = stage_printer("certify", quiet=args.json)
    if args.critical_gain:
        return _critical(args, sc, say)
    if args.largest_period:
        return _period(args, sc)
    from smc_mujoco.theory.certify import certify

    variant = None if exp is None or exp.variant is None else "[variant] of " + str(args.config)
    cert = certify(sc, convention=args.convention, budget=args.budget, say=say, friction=friction, variant=variant)
    out = cert.as_dict()
    for name, r in _replays(args, sc, cert, say).items():
        out["sets"][name]["replay"] = r
    if args.certificate:
        from smc_mujoco.theory.certificate import write_certificate

        source = {"config": str(args.config)} if args.config else {"scenario": sc.name}
        out["certificate"] = str(write_certificate(args.certificate, cert, source=source))
    if args.json:
        print_json(out)
    else:
        _print_certificate(args, sc, out)
    return 0 if all(s["verdict"] == "proved" for s in out["sets"].values()) else 1


def _checked(args: argparse.Namespace):
    """``(experiment or None, scenario, friction)`` from the flags, after checking the budget and convention."""
    neither = "give --scenario NAME, --config FILE.toml or --check FILE"
    if not args.scenario and not args.config:
        raise UsageError(neither)
    if args.budget < 1:
        raise UsageError(f"{given_as(args, '--proof-boxes')} {args.budget!r} must be >= 1 (box evaluations per face)")
    from smc_mujoco.errors import require_choice
    from smc_mujoco.theory.intervals import CONVENTIONS

    require_choice("convention", args.convention, CONVENTIONS)
    from smc_mujoco.commands.common import experiment_from_args
    from smc_mujoco.servo.names import FRICTION_MODES

    exp = experiment_from_args(args, neither=neither)
    sc = scenario_from_args(args, experiment=exp, neither=neither)
    friction = require_choice("friction", args.friction or (exp.run.friction if exp is not None else "callback"),
                              FRICTION_MODES)  # fmt: skip
    return exp, sc, friction


def _replays(args: argparse.Namespace, sc, cert, say) -> dict:
    """Set name -> the ODE replay of its first counterexample, for each set that has one."""
    from smc_mujoco.studies.replay import replay

    replays = {}
    for sp in cert.sets:
        ce = sp.counterexample
        if ce is not None:
            say(f"{sp.name}: replaying the counterexample from its point and phase in the ODE")
            replays[sp.name] = replay(sc, sp.name, ce, source=replay_source(args, sc), ref=cert.ref)
    return replays


def _print_certificate(args: argparse.Namespace, sc, out: dict) -> None:
    """The verdicts as text: one line per set, what it covers, why not, and a counterexample's replay."""
    gamma = "" if sc.law == "sgn" else f", gamma = {sc.gamma:g}"
    print(f"{sc.name}: {sc.law}, k = {sc.k:g} N m{gamma}, lambda = {sc.lam:g}; "
          f"friction at v = 0: {out['convention_text']}")  # fmt: skip
    print(f"  reference: {out['reference_text']}")
    for name, s in out["sets"].items():
        extra = f"margin >= {s['margin']:.4g} N m" if s["verdict"] == "proved" else ""
        if s["verdict"] == "undecided":
            extra = f"{100 * s['uncovered']:.3g} % of a face's (e1, t) area unproved"
        print(f"  {name:6} {s['verdict']:11} {extra:38} {s['boxes']:6d} boxes {s['seconds']:7.2f} s")
        if s["verdict"] == "proved":
            print(f"         covers {s['covers']}")
        if s["verdict"] == "not covered":
            print(f"         why: {s['reason']}")
        ce = s.get("counterexample")
        if ce:
            print(f"         fails at e1 = {ce['e1']:.6g} rad, e2 = {ce['e2']:.6g} rad/s, t = {ce['t']:.6g} s "
                  f"(margin <= {ce['margin_upper']:.4g} N m)")  # fmt: skip
            r = s["replay"]
            where = f"leaves {name} at t = {r['first_exit']:.4g} s" if r["left"] else f"stays in {name}"
            print(f"         replay ({where}): {r['command']}")
    if args.certificate:
        print(f"certificate: {out['certificate']}")
