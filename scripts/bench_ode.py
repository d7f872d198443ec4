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
from smc_mujoco.sim.ode import simulate
from smc_mujoco.sim.scenario import SCENARIOS
from smc_mujoco.sim.timestep import max_loop_gain


def _median_wall(fn, repeats: int) -> float:
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        walls.append(time.perf_counter() - t0)
    return statistics.median(walls)


def single(repeats: int) -> dict[str, float]:
    """Kernel throughput for one A-origin trajectory at a fixed step (after compilation)."""
    sc = SCENARIOS["A-origin"]
    simulate(sc, dt=1e-5, duration=0.01)  # compile
    walls = [simulate(sc, dt=1e-5).wall_s for _ in range(repeats)]
    steps = round(5.0 / 1e-5)
    return {"steps": steps, "median_wall_s": statistics.median(walls), "steps_per_s": steps / statistics.median(walls)}


def batch(n_plants: int, duration: float, repeats: int) -> dict[str, float]:
    """A batch of perturbed plants (A-origin gains) in one parallel kernel call."""
    box = UncertaintyBox()
    sc = SCENARIOS["A-origin"]
    scs = [sc.replace(plant=p, box=box) for p in box.sample(n_plants, seed=1)]
    simulate(scs[:2], dt=1e-5, duration=0.01, stride=1000)
    walls = [simulate(scs, dt=1e-5, duration=duration, stride=1000).wall_s for _ in range(repeats)]
    steps = round(duration / 1e-5)
    med = statistics.median(walls)
    return {"n_plants": n_plants, "steps": steps, "median_wall_s": med, "plant_steps_per_s": n_plants * steps / med}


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


def versus_scipy(horizon: float, repeats: int) -> dict[str, object]:
    """Default ``simulate`` of A-origin against solve_ivp (RK45) at the loosest rtol within 0.1 %.

    Accuracy is judged on max |e1| over ``horizon`` seconds against a 2.5e-6 s RK4 reference.
    """
    sc = SCENARIOS["A-origin"]
    ref = float(simulate(sc, dt=2.5e-6, duration=horizon).stats["max_abs_e1"][0])
    rows = []
    chosen = None
    for rtol in (1e-3, 3e-4, 1e-4, 3e-5):
        wall, m, nfev = _scipy_run(rtol, horizon)
        err = abs(m - ref) / ref
        rows.append({"rtol": rtol, "wall_s": wall, "max_abs_e1": m, "rel_err": err, "nfev": nfev})
        if err < 1e-3:
            chosen = rtol
            break
    if chosen is None:
        return {"rows": rows, "chosen_rtol": None}
    scipy_wall = statistics.median([_scipy_run(chosen, horizon)[0] for _ in range(repeats)]) / horizon
    ours = simulate(sc, duration=horizon)  # compile at this size
    ours_err = abs(float(ours.stats["max_abs_e1"][0]) - ref) / ref
    walls = [simulate(sc).wall_s / 5.0 for _ in range(max(repeats, 5))]
    ours_wall = statistics.median(walls)
    return {
        "horizon_s": horizon,
        "reference_max_abs_e1": ref,
        "rows": rows,
        "chosen_rtol": chosen,
        "scipy_wall_per_sim_s": scipy_wall,
        "ours_default_dt": ours.dt,
        "ours_rel_err": ours_err,
        "ours_wall_per_sim_s": ours_wall,
        "speedup": scipy_wall / ours_wall,
    }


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
        "batch_1000": batch(1000, 0.2 if quick else 0.5, 3),
        "vs_scipy": versus_scipy(0.5 if quick else 1.0, 3),
        "step_accuracy": step_accuracy(),
    }
    s, b, v = res["single"], res["batch_1000"], res["vs_scipy"]
    print("ODE engine (RK4, numba)")
    print(f"  single A-origin, dt 1e-5      {s['steps_per_s']:12.3e} steps/s        (target >= 2.5e6)")
    print(f"  batch of 1000 plants          {b['plant_steps_per_s']:12.3e} plant-steps/s  (target >= 1e7)")
    if v.get("chosen_rtol"):
        print(f"  solve_ivp RK45 rtol {v['chosen_rtol']:.0e}      {v['scipy_wall_per_sim_s']:12.4f} s per simulated s")
        print(
            f"  simulate (default dt {v['ours_default_dt']:.2e})  {v['ours_wall_per_sim_s']:12.4f} s per simulated s"
            f"  -> {v['speedup']:.0f}x faster (target >= 100x); max|e1| error {v['ours_rel_err']:.1e}"
        )
    for row in v["rows"]:
        print(
            f"    rtol {row['rtol']:.0e}: max|e1| rel. error {row['rel_err']:.2e}, "
            f"{row['nfev']} rhs calls, {row['wall_s']:.2f} s"
        )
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
