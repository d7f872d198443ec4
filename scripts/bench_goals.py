"""The speed goals in one run: ``python scripts/bench_goals.py [--quick]`` (also a section of ``scripts/bench.py``).

One row per goal of docs/speed.md's table, each with its baseline measured in the same run, wall and CPU-time
rates side by side where threads are involved, and the machine (CPU model, SIMD flags, cores). Medians of
repeats; the figures of a shared machine move between runs, the ratios inside one run much less.
"""

from __future__ import annotations

import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))


def machine() -> dict[str, object]:
    """The CPU model, the SIMD flags that matter to the kernels, the cores and the Python."""
    model, flags = platform.processor() or "unknown", set()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.startswith("model name") and model in ("unknown", "x86_64", ""):
                    model = line.split(":", 1)[1].strip()
                elif line.startswith("flags"):
                    flags = set(line.split(":", 1)[1].split())
    except OSError:
        pass
    simd = [f for f in ("sse4_2", "avx", "avx2", "fma", "avx512f") if f in flags]
    return {"cpu": model, "simd": simd, "cores": os.cpu_count(), "python": platform.python_version()}


def ode_batch(n_plants: int, duration: float, repeats: int) -> dict[str, float]:
    """1000 box plants (A-origin gains) at dt = 1e-5 on every thread; baseline: 50 of them one call each."""
    import numba
    from bench_identify import median_times as _timed
    from bench_ode import box_batch

    from smc_mujoco.sim.ode import simulate

    scs = box_batch(n_plants)
    simulate(scs[:100], dt=1e-5, duration=0.01, stride=1000)
    simulate(scs[0], dt=1e-5, duration=0.01, stride=1000)
    steps = round(duration / 1e-5)
    wall, cpu = _timed(lambda: simulate(scs, dt=1e-5, duration=duration, stride=1000), repeats)
    one_wall, one_cpu = _timed(lambda: [simulate(sc, dt=1e-5, duration=duration, stride=1000) for sc in scs[:50]],
                               repeats)  # fmt: skip
    work = n_plants * steps
    return {"threads": numba.get_num_threads(), "wall_rate": work / wall, "cpu_rate": work / cpu,
            "baseline_wall_rate": 50 * steps / one_wall, "baseline_cpu_rate": 50 * steps / one_cpu}  # fmt: skip


def _cli(*args: str) -> float:
    """Wall seconds of ``smc-mujoco ARGS`` as a user types it (start-up and imports included)."""
    exe = shutil.which("smc-mujoco")
    cmd = ([exe] if exe else [sys.executable, "-m", "smc_mujoco"]) + list(args)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False, env={**os.environ, "CI": "1"})
    wall = time.perf_counter() - t0
    if proc.returncode not in (0, 1):  # 1: a verdict that fails, which is a result, not an error
        raise RuntimeError(f"{' '.join(args)} failed ({proc.returncode}): {proc.stderr.strip()[-300:]}")
    return wall


def commands(quick: bool) -> dict[str, float]:
    """robustness's tau_e sweep, ``paper --quick`` and (unless quick) ``paper``, each once after a warm-up."""
    out: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        vary = ["robustness", "--scenario", "A-origin", "--vary", "tau_e=0:5e-3:11", "--out", f"{tmp}/rob"]
        _cli(*vary[:4], "tau_e=0:5e-3:2", "--out", f"{tmp}/warm")  # numba's cache and the imports
        out["robustness_tau_e_s"] = _cli(*vary)
        out["paper_quick_s"] = _cli("paper", "--quick", "--out", f"{tmp}/pq")
        if not quick:
            out["paper_s"] = _cli("paper", "--out", f"{tmp}/paper")
    return out


def mujoco_rows(quick: bool) -> dict[str, object]:
    """MuJoCo's 1000-plant batch (cfunc, 1 thread) against the bare model, and montecarlo in MuJoCo against the
    bare model's time for the same plant-steps on the same threads."""
    import bench_mujoco

    from smc_mujoco.servo.scenario import SCENARIOS
    from smc_mujoco.studies.montecarlo import run_montecarlo

    rep = 3 if quick else 5
    batch = bench_mujoco.batch(1000, duration=0.02 if quick else 0.05, repeats=rep, callbacks="native")
    n, duration = (200, 0.5) if quick else (1000, 2.0)
    sc = SCENARIOS["A-origin"]
    run_montecarlo(sc, engine="mujoco", n=2, duration=0.01)
    t0 = time.perf_counter()
    res = run_montecarlo(sc, engine="mujoco", n=n, seed=0, duration=duration)
    wall = time.perf_counter() - t0
    work = res["n_runs"] * res["steps"]
    threads = max(1, min(os.cpu_count() or 1, 2))
    bare_s = work / (batch["bare_plant_steps_per_s"] * threads)  # the bare model stepped on as many threads
    return {"batch_ratio": batch["ratio"], "batch_rate": batch["plant_steps_per_s"],
            "batch_bare_rate": batch["bare_plant_steps_per_s"], "mc_runs": res["n_runs"], "mc_wall_s": wall,
            "mc_rate": work / wall, "mc_bare_s": bare_s, "mc_vs_bare": wall / bare_s}  # fmt: skip


def run(quick: bool = False) -> dict[str, object]:
    """Every goal's row; prints the table."""
    from bench_ode import versus_scipy

    m = machine()
    ode = ode_batch(1000, 0.05 if quick else 0.2, 3 if quick else 5)
    vs = versus_scipy(3)
    mj = mujoco_rows(quick)
    cmd = commands(quick)
    print(f"Goals (machine: {m['cpu']}, {m['cores']} cores, SIMD {' '.join(m['simd'])}, Python {m['python']})")
    rows = [
        ("ODE batch, 1000 plants, all threads", f"{ode['wall_rate']:.3g} plant-steps/s wall, "
         f"{ode['cpu_rate']:.3g} per CPU-s ({ode['threads']} threads)", ">= 5e7",
         f"x{ode['wall_rate'] / ode['baseline_wall_rate']:.2f} vs 50 plants one call each "
         f"({ode['baseline_wall_rate']:.3g}/s)"),
        ("default simulate A-origin 5 s vs solve_ivp RK45 rtol 1e-4",
         f"{vs['ours_wall_s']:.4f} s vs {vs['scipy_wall_s']:.3f} s", ">= 100x", f"{vs['speedup']:.0f}x"),
        ("MuJoCo batch, 1000 plants, cfunc, 1 thread",
         f"{mj['batch_rate']:.3g} vs bare {mj['batch_bare_rate']:.3g} plant-steps/s", ">= 0.9",
         f"{mj['batch_ratio']:.2f}"),
        (f"montecarlo in MuJoCo, {mj['mc_runs']} runs", f"{mj['mc_wall_s']:.1f} s ({mj['mc_rate']:.3g} plant-steps/s)",
         "<= 1.15x bare", f"{mj['mc_vs_bare']:.2f}x the bare model's {mj['mc_bare_s']:.1f} s"),
        ("robustness A-origin tau_e=0:5e-3:11 (CLI)", f"{cmd['robustness_tau_e_s']:.1f} s", "<= 4 s", ""),
        ("paper --quick (CLI)", f"{cmd['paper_quick_s']:.1f} s", "<= 10 s", ""),
    ]  # fmt: skip
    if "paper_s" in cmd:
        rows.append(("paper (CLI)", f"{cmd['paper_s']:.1f} s", "<= 30 s", ""))
    for name, value, goal, ratio in rows:
        print(f"  {name:58} {value:58} {goal:14} {ratio}")
    return {"machine": m, "ode_batch": ode, "vs_scipy": vs, "mujoco": mj, "commands": cmd}


if __name__ == "__main__":
    import json

    print(json.dumps(run("--quick" in sys.argv), default=float))
