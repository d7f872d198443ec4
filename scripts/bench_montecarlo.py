"""Monte Carlo throughput: ``smc-mujoco montecarlo`` in both engines, against one plant in the same run.

``python scripts/bench_montecarlo.py [--quick]`` prints a table and one JSON object; ``run(quick)``
returns the dict for ``scripts/bench.py``. Timings are medians over repeats (the machine may be
shared). The baseline is the same scenario with one plant in the ODE engine, measured here, so the
ratios say what batching buys; the end-to-end row runs the console command itself (start-up included).
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import subprocess
import sys
import time

from smc_mujoco.servo.scenario import SCENARIOS
from smc_mujoco.sim.ode import simulate
from smc_mujoco.studies.montecarlo import run_montecarlo

SCENARIO = "A-origin"


def _median(values: list[float]) -> float:
    return statistics.median(values)


def baseline(repeats: int, duration: float) -> dict[str, float]:
    """One A-origin plant in the ODE engine at the default step: plant-steps per second."""
    sc = SCENARIOS[SCENARIO].replace(duration=duration)
    simulate(sc, duration=0.01)  # compile / load the cache
    walls, steps = [], 0
    for _ in range(repeats):
        t0 = time.perf_counter()
        tr = simulate(sc, stride=100)
        walls.append(time.perf_counter() - t0)
        steps = tr.steps
    med = _median(walls)
    return {"n_runs": 1, "steps": steps, "median_wall_s": med, "plant_steps_per_s": steps / med}


def batch(engine: str, n: int, repeats: int, duration: float) -> dict[str, float]:
    """``run_montecarlo`` with ``n`` samples + 32 vertices; wall of the whole call (draws and verdicts included)."""
    sc = SCENARIOS[SCENARIO]
    run_montecarlo(sc, engine=engine, n=2, duration=0.01)  # warm up
    walls, res = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = run_montecarlo(sc, engine=engine, n=n, seed=0, duration=duration)
        walls.append(time.perf_counter() - t0)
    med = _median(walls)
    return {
        "engine": engine,
        "n_runs": res["n_runs"],
        "steps": res["steps"],
        "median_wall_s": med,
        "plant_steps_per_s": res["n_runs"] * res["steps"] / med,
        "stayed_inside_delta": res["sets"]["Delta"]["stayed_inside"],
    }


def end_to_end(n: int) -> dict[str, float] | None:
    """The console command as a user types it (one run; start-up and import included)."""
    exe = shutil.which("smc-mujoco")
    cmd = [exe] if exe else [sys.executable, "-m", "smc_mujoco"]
    cmd += ["montecarlo", "--scenario", SCENARIO, "--engine", "ode", "--n", str(n), "--json"]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        return {"failed": proc.returncode, "stderr": proc.stderr.strip()[-300:]}
    return {"n_runs": json.loads(proc.stdout)["n_runs"], "wall_s": wall}


def run(quick: bool = False) -> dict[str, object]:
    """Measure and print; returns every figure."""
    n = 200 if quick else 1000
    duration = 2.0
    reps = 1 if quick else 3
    out: dict[str, object] = {"scenario": SCENARIO, "n": n, "duration_s": duration}
    base = baseline(3 if quick else 5, duration)
    out["baseline_ode_single"] = base
    ode = batch("ode", n, reps, duration)
    out["ode"] = ode
    try:
        import smc_mujoco.sim.mujoco.engine  # noqa: F401

        mj = batch("mujoco", n, 1 if quick else 2, duration)
        out["mujoco"] = mj
    except ImportError as exc:
        out["mujoco"] = {"not_run": str(exc)}
        mj = None
    out["end_to_end_ode"] = end_to_end(n)

    rows = [("ode, 1 plant (baseline)", base), (f"ode, {ode['n_runs']} runs", ode)]
    if mj is not None:
        rows.append((f"mujoco, {mj['n_runs']} runs", mj))
    print(f"{'case':28}{'wall s':>10}{'plant-steps/s':>16}{'x baseline':>12}")
    for name, r in rows:
        ratio = r["plant_steps_per_s"] / base["plant_steps_per_s"]
        print(f"{name:28}{r['median_wall_s']:>10.3f}{r['plant_steps_per_s']:>16.3g}{ratio:>12.2f}")
    e2e = out["end_to_end_ode"]
    if e2e and "wall_s" in e2e:
        print(f"{'smc-mujoco montecarlo (CLI)':28}{e2e['wall_s']:>10.3f}")
    out["ratios"] = {
        "ode_batch_vs_single": ode["plant_steps_per_s"] / base["plant_steps_per_s"],
        **({"mujoco_batch_vs_ode_batch": mj["plant_steps_per_s"] / ode["plant_steps_per_s"]} if mj else {}),
    }
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="n = 200 and one repeat instead of n = 1000 and three")
    args = ap.parse_args(argv)
    print(json.dumps(run(quick=args.quick), indent=1, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
