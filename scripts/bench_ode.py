"""Speed and accuracy of the analytic engine, against scipy's solve_ivp in the same run.

Prints a table and returns a dict (``run(quick)``); ``scripts/bench.py`` collects it.
Every timing is the median of several repeats (the machine may be shared).
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from smc_mujoco.servo.control import smc_control
from smc_mujoco.servo.friction import stribeck
from smc_mujoco.servo.params import UncertaintyBox
from smc_mujoco.servo.reference import reference
from smc_mujoco.servo.scenario import SCENARIOS
from smc_mujoco.sim.ode import simulate
from smc_mujoco.sim.timestep import max_loop_gain


def _median_wall(fn, repeats: int) -> float:
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        walls.append(time.perf_counter() - t0)
    return statistics.median(walls)


def single(repeats: int) -> dict[str, float]:
    """One A-origin trajectory over 5 s at dt = 1e-5: through ``simulate`` and in its step loop, the same runs."""
    sc = SCENARIOS["A-origin"]
    simulate(sc, dt=1e-5, duration=0.01)  # compile
    calls, loops = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        traj = simulate(sc, dt=1e-5)
        calls.append(time.perf_counter() - t0)
        loops.append(traj.wall_s)
    steps = traj.steps
    call, loop = statistics.median(calls), statistics.median(loops)
    return {"steps": steps, "median_wall_s": call, "steps_per_s": steps / call, "loop_steps_per_s": steps / loop,
            "overhead": call / loop - 1.0}  # fmt: skip


def box_batch(n_plants: int) -> list:
    box = UncertaintyBox()
    sc = SCENARIOS["A-origin"]
    return [sc.replace(plant=p, box=box) for p in box.sample(n_plants, seed=1)]


def batch(n_plants: int, duration: float, repeats: int) -> dict[str, object]:
    """A batch of perturbed plants (A-origin gains) in one kernel call, on 1 thread and on all, alternated.

    The baseline, in the same run, is the same plants one ``simulate`` call each (the first
    ``n_single`` of them, on one thread): what the batch's lanes and threads add.
    """
    import numba

    scs = box_batch(n_plants)
    simulate(scs[:20], dt=1e-5, duration=0.01, stride=1000)
    steps = round(duration / 1e-5)
    threads = numba.config.NUMBA_NUM_THREADS
    per: dict[int, list[float]] = {1: [], threads: []}
    try:
        for _ in range(repeats):
            for nt in per:
                numba.set_num_threads(nt)
                per[nt].append(simulate(scs, dt=1e-5, duration=duration, stride=1000).wall_s)
        numba.set_num_threads(1)
        n_single = min(n_plants, 100)
        one_by_one = _median_wall(
            lambda: [simulate(sc, dt=1e-5, duration=duration, stride=1000) for sc in scs[:n_single]], repeats
        )
    finally:
        numba.set_num_threads(threads)
    rate = {nt: n_plants * steps / statistics.median(w) for nt, w in per.items()}
    single_rate = n_single * steps / one_by_one
    return {
        "n_plants": n_plants,
        "steps": steps,
        "threads": threads,
        "plant_steps_per_s": rate[threads],
        "plant_steps_per_s_1_thread": rate[1],
        "thread_speedup": rate[threads] / rate[1],
        "one_by_one_plant_steps_per_s": single_rate,
        "lanes_speedup_1_thread": rate[1] / single_rate,
    }


def _scipy_run(rtol: float, horizon: float):
    from scipy.integrate import solve_ivp

    sc = SCENARIOS["A-origin"]
    p = sc.plant

    def rhs(t, y):
        x, v = y
        xd, vd, _ = reference(t)
        u = smc_control((v - vd) + sc.lam * (x - xd), sc.law_id, sc.k, sc.gamma, sc.u_max)
        return (v, (u - stribeck(v, p.Fs, p.Fc, p.vs, p.sigma) - p.TL) / p.J)

    t0 = time.perf_counter()
    sol = solve_ivp(rhs, (0.0, horizon), [0.0, 0.0], method="RK45", rtol=rtol, atol=rtol * 1e-3)
    wall = time.perf_counter() - t0
    xd, _, _ = reference(sol.t)
    return wall, float(np.abs(sol.y[0] - xd).max()), int(sol.nfev)


def versus_scipy(repeats: int, *, rtol: float = 1e-4, horizon: float = 5.0) -> dict[str, object]:
    """Default ``simulate`` of A-origin against solve_ivp (RK45, ``rtol``) over the same ``horizon`` seconds.

    Both are timed over the whole horizon (scipy's step-size search near t = 0 is part of its cost,
    and is not inflated by a shorter horizon); ours through ``simulate`` (not only its step loop).
    Accuracy: max |e1| against a 2.5e-6 s RK4 reference over the horizon.
    """
    sc = SCENARIOS["A-origin"].replace(duration=horizon)
    ref = float(simulate(sc, dt=2.5e-6).stats["max_abs_e1"][0])
    runs = [_scipy_run(rtol, horizon) for _ in range(repeats)]
    scipy_wall = statistics.median(r[0] for r in runs)
    ours = simulate(sc)  # compiled, and at this size
    ours_wall = _median_wall(lambda: simulate(sc), max(repeats, 7))
    return {
        "horizon_s": horizon,
        "rtol": rtol,
        "reference_max_abs_e1": ref,
        "scipy_wall_s": scipy_wall,
        "scipy_nfev": runs[0][2],
        "scipy_rel_err": abs(runs[0][1] - ref) / ref,
        "ours_default_dt": ours.dt,
        "ours_steps": ours.steps,
        "ours_wall_s": ours_wall,
        "ours_rel_err": abs(float(ours.stats["max_abs_e1"][0]) - ref) / ref,
        "speedup": scipy_wall / ours_wall,
    }


def versus_scipy_equal_accuracy(ours: dict[str, object], *, horizon: float = 5.0) -> dict[str, object]:
    """solve_ivp at the loosest of rtol 1e-5, 1e-6, 1e-7 whose max|e1| error is no larger than the default
    ``simulate``'s (one run each: they take seconds), against the default ``simulate``'s wall from
    :func:`versus_scipy`."""
    ref = ours["reference_max_abs_e1"]
    tried = []
    for rtol in (1e-5, 1e-6, 1e-7):
        wall, e1, nfev = _scipy_run(rtol, horizon)
        err = abs(e1 - ref) / ref
        tried.append({"rtol": rtol, "wall_s": wall, "rel_err": err, "nfev": nfev})
        if err <= ours["ours_rel_err"]:
            break
    last = tried[-1]
    return {"tried": tried, "rtol": last["rtol"], "scipy_wall_s": last["wall_s"], "scipy_rel_err": last["rel_err"],
            "ours_rel_err": ours["ours_rel_err"], "speedup": last["wall_s"] / ours["ours_wall_s"],
            "accuracy_matched": last["rel_err"] <= ours["ours_rel_err"]}  # fmt: skip


def step_accuracy() -> list[dict[str, float]]:
    """Relative change of the metrics at h L = 0.5, 1, 2 against a 2.5e-6 s reference."""
    out = []
    for name in ("A-origin", "C-1"):
        sc = SCENARIOS[name]
        L = max_loop_gain(sc)
        fine = simulate(sc, dt=2.5e-6).stats
        for hl in (0.5, 1.0, 2.0):
            st = simulate(sc, dt=hl / L).stats
            row = {"scenario": name, "hL": hl, "dt": hl / L}
            for key in ("max_abs_e1", "max_abs_e2", "tail_max_abs_e1", "tv_u"):
                row[key] = abs(st[key][0] - fine[key][0]) / abs(fine[key][0])
            out.append(row)
    return out


def run(quick: bool = False) -> dict[str, object]:
    """All ODE measurements; ``quick`` uses fewer repeats and a shorter batch."""
    rep = 3 if quick else 7
    res = {
        "single": single(rep),
        "batch_1000": batch(1000, 0.05 if quick else 0.2, 3 if quick else 5),
        "vs_scipy": versus_scipy(3),
        "step_accuracy": step_accuracy(),
    }
    res["vs_scipy_equal_accuracy"] = versus_scipy_equal_accuracy(res["vs_scipy"])
    s, b, v = res["single"], res["batch_1000"], res["vs_scipy"]
    print("ODE engine (RK4, numba; medians)")
    print(f"  single A-origin 5 s, dt 1e-5: simulate {s['steps_per_s']:10.3e} steps/s, its step loop "
          f"{s['loop_steps_per_s']:10.3e} (overhead {100 * s['overhead']:.0f} %)")  # fmt: skip
    print(f"  batch of 1000 plants: {b['plant_steps_per_s']:10.3e} plant-steps/s on {b['threads']} threads "
          f"(target >= 2e7), {b['plant_steps_per_s_1_thread']:10.3e} on 1 (x{b['thread_speedup']:.2f}); one plant "
          f"per call {b['one_by_one_plant_steps_per_s']:10.3e} (lanes x{b['lanes_speedup_1_thread']:.2f})")  # fmt: skip
    print(f"  A-origin {v['horizon_s']:g} s: solve_ivp RK45 rtol {v['rtol']:.0e} {v['scipy_wall_s']:.3f} s "
          f"({v['scipy_nfev']} rhs calls, max|e1| error {v['scipy_rel_err']:.1e}); default simulate "
          f"{v['ours_wall_s']:.4f} s (dt {v['ours_default_dt']:.2e}, error {v['ours_rel_err']:.1e}) -> "
          f"{v['speedup']:.0f}x (target >= 100x)")  # fmt: skip
    q = res["vs_scipy_equal_accuracy"]
    print(f"  at equal accuracy: solve_ivp RK45 rtol {q['rtol']:.0e} {q['scipy_wall_s']:.3f} s (max|e1| error "
          f"{q['scipy_rel_err']:.1e}, ours {q['ours_rel_err']:.1e}) -> {q['speedup']:.0f}x"
          + ("" if q["accuracy_matched"] else " (scipy still less accurate at rtol 1e-7)"))  # fmt: skip
    print("  default-step accuracy (relative change against dt = 2.5e-6):")
    for row in res["step_accuracy"]:
        print(
            f"    {row['scenario']:9} hL={row['hL']:<4} max|e1| {row['max_abs_e1']:.1e}"
            f"  max|e2| {row['max_abs_e2']:.1e}"
            f"  tail|e1| {row['tail_max_abs_e1']:.1e}  TV(u) {row['tv_u']:.1e}"
        )
    return res


if __name__ == "__main__":
    import json
    import sys

    print(json.dumps(run("--quick" in sys.argv), default=float))
