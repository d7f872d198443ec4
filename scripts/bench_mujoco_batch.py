"""The project's thread pool against ``mujoco.batch.Batch``, bare models (no callbacks): which steps plants faster.

``python scripts/bench_mujoco_batch.py [--quick]`` (also a section of ``scripts/bench.py``). The engine puts a
batch's plants in one MjModel (one hinge per plant, each thread stepping its own model of a share of the
plants); ``mujoco.batch.Batch`` (MuJoCo >= 4.1) steps many simulations of a one-plant model on its own thread
pool. Both stepped with RK4 at dt = 2e-5, the same plant-steps, 1 and 2 threads, medians.
"""

from __future__ import annotations

import os
import statistics
import sys
import time

import mujoco


def _ours(n_plants: int, n_steps: int, threads: int) -> float:
    """Plant-steps/s of the engine's layout: ``threads`` models of n_plants / threads hinges, stepped in turn."""
    from concurrent.futures import ThreadPoolExecutor

    from smc_mujoco.servo.scenario import SCENARIOS
    from smc_mujoco.sim.mujoco import engine

    sc = SCENARIOS["A-origin"]
    share = n_plants // threads
    models = [engine.build_model(engine.load_servo_spec(), [sc] * share, friction="callback", dt=2e-5)
              for _ in range(threads)]  # fmt: skip
    datas = [mujoco.MjData(m) for m in models]

    def step(k: int) -> None:
        m, d = models[k], datas[k]
        for _ in range(n_steps):
            mujoco.mj_step(m, d)

    t0 = time.perf_counter()
    with ThreadPoolExecutor(threads) as pool:
        list(pool.map(step, range(threads)))
    return share * threads * n_steps / (time.perf_counter() - t0)


def _theirs(n_plants: int, n_steps: int, threads: int) -> float:
    """Plant-steps/s of ``mujoco.batch.Batch``: n_plants simulations of a one-hinge model on ``threads`` threads."""
    from mujoco import batch as mjbatch

    from smc_mujoco.servo.scenario import SCENARIOS
    from smc_mujoco.sim.mujoco import engine

    model = engine.build_model(engine.load_servo_spec(), [SCENARIOS["A-origin"]], friction="callback", dt=2e-5)
    b = mjbatch.Batch(model, nsim=n_plants, nthread=threads)
    t0 = time.perf_counter()
    b.step(nstep=n_steps)
    return n_plants * n_steps / (time.perf_counter() - t0)


def run(quick: bool = False) -> dict[str, object]:
    """Both layouts on 1 and 2 threads, alternated; medians."""
    try:
        from mujoco import batch  # noqa: F401
    except ImportError as exc:
        print(f"  mujoco.batch not available in MuJoCo {mujoco.__version__}: {exc}")
        return {"not_run": str(exc)}
    n, steps, rep = (1000, 200, 3) if quick else (1000, 1000, 5)
    out: dict[str, object] = {"n_plants": n, "steps": steps, "mujoco": mujoco.__version__}
    for threads in sorted({1, min(2, os.cpu_count() or 1)}):
        ours, theirs = [], []
        for _ in range(rep):
            ours.append(_ours(n, steps, threads))
            theirs.append(_theirs(n, steps, threads))
        out[f"ours_{threads}"], out[f"batch_{threads}"] = statistics.median(ours), statistics.median(theirs)
        print(f"  bare models, {n} plants, {threads} thread(s): one model of {n // threads} hinges per thread "
              f"{out[f'ours_{threads}']:.3e} plant-steps/s, mujoco.batch.Batch of one-hinge models "
              f"{out[f'batch_{threads}']:.3e} (x{out[f'batch_{threads}'] / out[f'ours_{threads}']:.2f})")
    return out


if __name__ == "__main__":
    import json

    print(json.dumps(run("--quick" in sys.argv), default=float))
