"""All benchmarks: ``python scripts/bench.py [--quick] [--json PATH]``.

Runs each section that is present (the goals' table, ODE engine, MuJoCo engine, Monte Carlo, recording,
identification replays), prints its table, then one JSON object with every figure (also written to PATH if given).
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import platform
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

SECTIONS = ("bench_goals", "bench_ode", "bench_mujoco", "bench_mujoco_batch", "bench_montecarlo", "bench_recording",
            "bench_distributed", "bench_identify")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="fewer repeats, shorter runs")
    ap.add_argument("--json", help="also write the JSON to this file")
    ap.add_argument("--only", action="append", help="run only these sections (bench_ode, bench_mujoco, ...)")
    args = ap.parse_args(argv)
    from bench_goals import machine

    from smc_mujoco.files import versions, write_text

    out: dict[str, object] = {
        "machine": {"cpus": os.cpu_count(), "platform": platform.platform(), **machine()},
        "versions": versions(),
    }
    for name in SECTIONS:
        if args.only and name not in args.only:
            continue
        try:
            module = importlib.import_module(name)
        except ImportError as exc:
            print(f"[{name}] not available: {exc}")
            continue
        print(f"\n[{name}]")
        out[name] = module.run(quick=args.quick)
    text = json.dumps(out, default=float, indent=1)
    print(text)
    if args.json:
        write_text(args.json, text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
