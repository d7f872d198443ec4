"""Speed and step accuracy of the bench's replays, the work an identification repeats, on the XL330 logs.

Prints a table and returns a dict (``run(quick)``); ``scripts/bench.py`` collects it. Timings are medians of
repeats (the machine may be shared: its load average is printed with them), with CPU time beside wall time.

* one replay of one log, the ODE kernel alone (one thread), per friction model: steps/s;
* a CMA-ES population (12 candidates) on the fixed split's 9 training logs, as a fit evaluates it, on one
  thread and on all (the (candidate, log) pairs in parallel): plant-steps/s and the speedup;
* MuJoCo: the 16 logs one replay each against all 16 in one model (the study's way);
* the step: each model's mean MAE over the 16 logs at dt = 0.5, 1 (the default) and 2 ms against 0.25 ms.

``python scripts/bench_identify.py [--quick]``
"""

from __future__ import annotations

import dataclasses
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

LOGS = Path(__file__).resolve().parents[1] / "examples" / "xl330-pendulum" / "logs"


def _setup():
    from smc_mujoco.sim.bench.logs import read_logs
    from smc_mujoco.sim.bench.plant import BenchPlant
    from smc_mujoco.sim.bench.spec import BenchSpec

    logs = read_logs([LOGS])
    bench = BenchSpec(mass=0.49, length=0.1, inertia=0.49 * 0.1**2)
    base = dict(kt=0.35, R=3.5, armature=0.0017, offset=-0.02, Fs=0.02, Fc=0.012, vs=0.2, sigma=0.01)
    plants = {
        "coulomb": BenchPlant(model="coulomb", **base),
        "stribeck": BenchPlant(model="stribeck", **base),
        "load-stribeck": BenchPlant(model="load-stribeck", mu_s=0.3, mu_c=0.3, **base),
        "lugre": BenchPlant(model="lugre", sigma0=0.2, sigma1=0.01, **base),
    }
    return logs, bench, plants


def median_times(fn, repeats: int) -> tuple[float, float]:
    """Median wall and CPU time of ``fn()``, s."""
    walls, cpus = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    return statistics.median(walls), statistics.median(cpus)


def replay_speed(logs, bench, plants, repeats: int) -> dict[str, float]:
    """Steps/s of one ODE replay (the kernel's own wall time), per model."""
    from smc_mujoco.sim.bench.ode import replay

    out = {}
    for model, pl in plants.items():
        replay(logs[0], pl, bench)
        walls = [replay(logs[0], pl, bench).wall_s for _ in range(repeats)]
        out[model] = (round(logs[0].duration / bench.dt) + 1) / statistics.median(walls)
    return out


def population_speed(logs, bench, plants, repeats: int) -> dict[str, float]:
    """A population of 12 on the 9 training logs, on 1 thread and on all."""
    import numba

    from smc_mujoco.sim.bench.ode import LogSet

    train = [lg for lg in logs if lg.trajectory != "sin_time_square" and lg.kp != 200]
    ls = LogSet(train, bench)
    pl = plants["stribeck"]
    rows = ls.rows([pl.replace(kt=pl.kt * (1 + 0.01 * k)) for k in range(12)])
    ls.errors(rows, "stribeck")
    threads = numba.config.NUMBA_NUM_THREADS
    res: dict[str, float] = {"threads": threads, "steps_per_evaluation": ls.steps}
    try:
        for nt in (1, threads):
            numba.set_num_threads(nt)
            wall, cpu = median_times(lambda: ls.errors(rows, "stribeck"), repeats)
            res[f"plant_steps_per_s_{nt}"] = 12 * ls.steps / wall
            res[f"wall_s_{nt}"], res[f"cpu_s_{nt}"] = wall, cpu
    finally:
        numba.set_num_threads(threads)
    res["thread_speedup"] = res[f"plant_steps_per_s_{threads}"] / res["plant_steps_per_s_1"]
    return res


def mujoco_speed(logs, bench, plants, repeats: int) -> dict[str, float]:
    """The 16 logs in MuJoCo: one replay each against one model holding all of them."""
    from smc_mujoco.sim.bench import mujoco as bench_mujoco

    pl = plants["stribeck"]
    one, _ = median_times(lambda: [bench_mujoco.replay(lg, pl, bench) for lg in logs], max(1, repeats // 2))
    batch, _ = median_times(lambda: bench_mujoco.replay_batch(logs, [pl] * len(logs), bench), repeats)
    return {"one_by_one_wall_s": one, "batch_wall_s": batch, "batch_speedup": one / batch}


def step_accuracy(logs, bench, plants) -> dict[str, dict[str, float]]:
    """The largest change of a log's MAE at dt = 0.5, 1, 2 ms against 0.25 ms, per model, mrad."""
    from smc_mujoco.sim.bench.ode import LogSet

    out: dict[str, dict[str, float]] = {}
    for model, pl in plants.items():
        per = {}
        for dt in (2.5e-4, 5e-4, 1e-3, 2e-3):
            b = dataclasses.replace(bench, dt=dt)
            ls = LogSet(logs, b, vin_top=7.4)
            per[dt] = ls.errors(ls.rows([pl]), model)[0, :, 0]
        ref = per[2.5e-4]
        out[model] = {f"{1e3 * dt:g} ms": 1e3 * float(np.abs(v - ref).max()) for dt, v in per.items() if dt != 2.5e-4}
        out[model]["mean MAE at 0.25 ms"] = 1e3 * float(ref.mean())
    return out


def run(quick: bool = False) -> dict[str, object]:
    """All measurements; ``quick`` takes fewer repeats."""
    logs, bench, plants = _setup()
    rep = 3 if quick else 7
    res = {
        "load_average": list(os.getloadavg()),
        "replay_steps_per_s": replay_speed(logs, bench, plants, rep),
        "population": population_speed(logs, bench, plants, rep),
        "mujoco": mujoco_speed(logs, bench, plants, 3 if quick else 5),
        "step_accuracy_mrad": step_accuracy(logs, bench, plants),
    }
    p, m = res["population"], res["mujoco"]
    nt = p["threads"]
    load = ", ".join(f"{x:.2f}" for x in res["load_average"])
    print(f"bench replays on the XL330 logs (medians; load average {load})")
    print("  one ODE replay, one thread: "
          + ", ".join(f"{k} {v:.3g} steps/s" for k, v in res["replay_steps_per_s"].items()))  # fmt: skip
    print(f"  a population of 12 on 9 logs ({p['steps_per_evaluation']} steps each): {p['plant_steps_per_s_1']:.3g} "
          f"plant-steps/s on 1 thread ({p['wall_s_1']:.3f} s wall, {p['cpu_s_1']:.3f} s CPU), "
          f"{p[f'plant_steps_per_s_{nt}']:.3g} on {nt} ({p[f'wall_s_{nt}']:.3f} s wall, {p[f'cpu_s_{nt}']:.3f} s CPU; "
          f"x{p['thread_speedup']:.2f})")  # fmt: skip
    print(f"  MuJoCo, 16 logs: one replay each {m['one_by_one_wall_s']:.2f} s, one model {m['batch_wall_s']:.2f} s "
          f"(x{m['batch_speedup']:.1f})")  # fmt: skip
    print("  step: largest change of a log's MAE against dt = 0.25 ms, mrad")
    for model, row in res["step_accuracy_mrad"].items():
        print(f"    {model:14s} " + ", ".join(f"{k}: {v:.3f}" for k, v in row.items()))
    return res


if __name__ == "__main__":
    import json

    out = run(quick="--quick" in sys.argv[1:])
    print(json.dumps(out, default=float, indent=1))
