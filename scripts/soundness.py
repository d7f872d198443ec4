"""The long run of the soundness property: many random designs, every verdict tried against simulations.

Usage:
    python scripts/soundness.py --n 300 [--seed 0] [--budget 2000] [--duration 0.25] [--json PATH]

Draws ``--n`` designs with :func:`smc_mujoco.studies.soundness.random_design` (plants of any scale, boxes of
1-3 parameters, the four laws, gains 0.3-1.6 times the case's bound, Eq. 29 / sine / profile references,
e_per and lambda), certifies each and tries to contradict every verdict
(:func:`smc_mujoco.studies.soundness.check_soundness`). Prints the table of docs/certify.md: designs tried,
sets proved, falsified, undecided and not covered, the runs simulated, and the contradictions (a proved set
that a run leaves, a falsified one whose replay stays), which must be 0.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import numpy as np


def main(argv: list[str] | None = None) -> int:
    from smc_mujoco.errors import SimulationError, UsageError
    from smc_mujoco.studies.soundness import check_soundness, random_design

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=300, help="designs to draw (default 300)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the draws (default 0)")
    ap.add_argument("--budget", type=int, default=2000, help="the prover's box evaluations per face (default 2000)")
    ap.add_argument("--duration", type=float, default=0.25, help="horizon of each run, s (default 0.25)")
    ap.add_argument("--json", metavar="PATH", help="also write every design's outcomes as JSON")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    verdicts: Counter[str] = Counter()
    rows, runs, skipped, bad = [], 0, 0, []
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="smc-soundness-") as tmp:
        for i in range(args.n):
            try:
                sc = random_design(rng, Path(tmp))
                res = check_soundness(sc, budget=args.budget, duration=args.duration, seed=args.seed + i)
            except (UsageError, SimulationError) as exc:  # a drawn design the tool refuses (a step past RK4's bound)
                skipped += 1
                rows.append({"design": i, "refused": str(exc)})
                continue
            for o in res.outcomes:
                verdicts[o.verdict] += 1
                runs += o.runs
                if o.contradiction:
                    bad.append((res.design, o))
            rows.append({"design": res.design, "seconds": res.seconds,
                         "outcomes": [vars(o) for o in res.outcomes]})  # fmt: skip
            if (i + 1) % 10 == 0:
                print(f"[soundness] {i + 1}/{args.n} designs, {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    wall = time.perf_counter() - t0
    print("| designs tried | refused | sets proved | falsified | undecided | not covered | runs | contradictions |")
    print("|---|---|---|---|---|---|---|---|")
    v = verdicts
    print(f"| {args.n - skipped} | {skipped} | {v['proved']} | {v['falsified']} | {v['undecided']} "
          f"| {v['not covered']} | {runs} | {len(bad)} |")
    print(f"\n`python scripts/soundness.py --n {args.n} --seed {args.seed} --budget {args.budget} "
          f"--duration {args.duration:g}`: {wall:.0f} s on {platform.processor() or platform.machine()}")
    for design, o in bad:
        print(f"CONTRADICTION: {design}: {o.name} {o.verdict}, margin {o.worst_margin:.4g} (tol {o.tol:.3g}) "
              f"at {o.detail}")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1, default=str) + "\n", encoding="utf-8")
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
