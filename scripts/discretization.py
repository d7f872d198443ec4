"""Explicit against implicit sampled SMC: the table of docs/sampled.md, both engines.

Usage:
    python scripts/discretization.py [--rates 1000,2000,5000,10000] [--config FILE.toml ...] [--engines ode,mujoco]
        [--json]

Runs B-1 (sgn, k = 45) and the ``smc-mujoco init`` template with the sat law (or the ``--config`` files
given) at each rate, explicit and implicit, in each engine, over the design's horizon (5 s), and prints
TV(u)/T, max|s| and max|e1| in the last second, max|e1| over the run and the engines' largest |dx|
(:mod:`smc_mujoco.studies.discretization`), then per design and rate the ratio of explicit to implicit
TV(u)/T. ``--json`` prints the rows as one JSON object instead.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time


def designs(configs: list[str]) -> list[tuple[str, object]]:
    """The designs to compare: the ``--config`` files, else B-1 and the template with the sat law."""
    from smc_mujoco.servo.scenario import get_scenario
    from smc_mujoco.sim.experiment import parse_experiment, read_experiment, template

    if configs:
        return [(c, read_experiment(c).scenario) for c in configs]
    own = parse_experiment(template(), source="template").scenario.replace(law="sat", name="template-sat")
    return [("B-1 (sgn, k = 45)", get_scenario("B-1")),
            ("smc-mujoco init template, law sat (k = 42, gamma = 141)", own)]  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    from smc_mujoco.files import jsonable
    from smc_mujoco.studies.discretization import RATES, compare, markdown, ratios

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rates", default=",".join(f"{r:g}" for r in RATES), help="controller rates, Hz, comma-separated")
    ap.add_argument("--config", action="append", default=[], metavar="FILE.toml", help="a design (repeatable)")
    ap.add_argument("--engines", default="ode,mujoco", help="engines, comma-separated (default ode,mujoco)")
    ap.add_argument("--json", action="store_true", help="print the rows as one JSON object")
    args = ap.parse_args(argv)
    rates = [float(r) for r in args.rates.split(",")]
    engines = [e.strip() for e in args.engines.split(",")]
    out = {"machine": f"{platform.machine()} {platform.system()}, python {platform.python_version()}", "designs": []}
    t0 = time.perf_counter()
    for title, sc in designs(args.config):
        rows = compare(sc, rates, engines=engines)
        out["designs"].append({"design": title, "rows": rows, "ratios": {f"{r:g}": v for r, v in ratios(rows).items()}})
    out["wall_s"] = time.perf_counter() - t0
    if args.json:
        print(json.dumps(jsonable(out), indent=1))
        return 0
    for d in out["designs"]:
        print(markdown(d["rows"], title=d["design"]))
        print()
        for rate, v in d["ratios"].items():
            print(f"- {float(rate) / 1000:g} kHz: explicit TV(u)/T / implicit = {v['tv_ratio']:.3g}; "
                  f"implicit - explicit max|e1| (last 1 s) = {v['tail_e1_change']:+.3g} rad")  # fmt: skip
        print()
    print(f"({out['wall_s']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
