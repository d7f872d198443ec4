"""Speed of the MuJoCo engine, each figure next to the same model stepped with no callbacks.

``python scripts/bench_mujoco.py [--quick] [--variants]`` prints a table and then one JSON object;
``run(quick)`` returns the dict (``scripts/bench.py`` collects it; ``--variants``: the plant-variant rows
only). Every timing is the median of several repeats (the machine may be shared). RK4, ``callback``
friction unless a row says otherwise.

"No callbacks" is the engine's own limit: the same compiled model and the same step loop
(``mj_forward`` + ``mj_RungeKutta``) with MuJoCo's callbacks unset, so the difference is what the
Python callbacks, the control law, the friction law and the recording cost.
"""

from __future__ import annotations

import statistics
import time

import mujoco

from smc_mujoco.servo.params import UncertaintyBox
from smc_mujoco.servo.scenario import SCENARIOS
from smc_mujoco.sim.mujoco import engine as mujoco_engine

TARGET_BATCH = 1.2e6  # plant-steps/s for the 1000-plant batch


def _bare_rate(model: mujoco.MjModel, n_steps: int) -> float:
    """Steps/s of ``model`` in the engine's step loop with no callbacks installed."""
    assert mujoco.get_mjcb_passive() is None and mujoco.get_mjcb_control() is None
    data = mujoco.MjData(model)
    t0 = time.perf_counter()
    for _ in range(n_steps):
        mujoco.mj_forward(model, data)
        mujoco.mj_RungeKutta(model, data, 4)
    return n_steps / (time.perf_counter() - t0)


def _measure(scenarios, *, dt: float, duration: float, friction: str, callbacks: str, repeats: int) -> dict:
    """Engine and bare model, alternated in each repeat (so both see the same machine load); medians.

    The engine's figure is its own ``wall_s`` (the step loop, not the model build); the bare model
    is the same compiled model, stepped as many steps by the same loop with no callbacks.
    """
    scenarios = list(scenarios)
    # one thread, as the bare model is stepped: the ratio is the callbacks' cost (threads: see threaded())
    opts = {"dt": dt, "friction": friction, "callbacks": callbacks, "threads": 1}
    mujoco_engine.simulate(scenarios, duration=10 * dt, **opts)  # compile the kernels
    model = mujoco_engine.build_model(mujoco_engine.load_servo_spec(), scenarios, friction=friction, dt=dt)
    rates, bares, setups = [], [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        traj = mujoco_engine.simulate(scenarios, duration=duration, stride=100, **opts)
        setups.append(time.perf_counter() - t0 - traj.wall_s)
        rates.append(traj.steps / traj.wall_s)
        bares.append(_bare_rate(model, traj.steps))
    n = len(scenarios)
    rate, bare = statistics.median(rates), statistics.median(bares)
    return {"n_plants": n, "steps": traj.steps, "steps_per_s": rate, "bare_steps_per_s": bare,
            "plant_steps_per_s": n * rate, "bare_plant_steps_per_s": n * bare, "ratio": rate / bare,
            "median_setup_s": statistics.median(setups)}  # fmt: skip


def single(*, friction: str, duration: float, repeats: int, callbacks: str) -> dict[str, float]:
    """One A-origin plant at dt = 1e-5."""
    sc = SCENARIOS["A-origin"]
    return _measure([sc], dt=1e-5, duration=duration, friction=friction, callbacks=callbacks, repeats=repeats)


def _box_scenarios(n_plants: int) -> list:
    """``n_plants`` A-origin plants drawn from the ±20 % box (seed 1): the batch both batch benches step."""
    box = UncertaintyBox()
    sc = SCENARIOS["A-origin"]
    return [sc.replace(name=f"mc{i}", plant=p, box=box) for i, p in enumerate(box.sample(n_plants, seed=1))]


def batch(n_plants: int, *, duration: float, repeats: int, callbacks: str) -> dict[str, float]:
    """``n_plants`` A-origin plants drawn from the ±20 % box, one MjModel, dt = 2e-5, callback friction."""
    scs = _box_scenarios(n_plants)
    return _measure(scs, dt=2e-5, duration=duration, friction="callback", callbacks=callbacks, repeats=repeats)


def threaded(n_plants: int, *, duration: float, repeats: int) -> dict[str, object]:
    """The 1000-plant batch (cfunc callbacks) on 1 thread and on every core, alternated; medians.

    Each thread steps its own model of a contiguous share of the plants; the results are checked
    bit for bit against the one-thread run.
    """
    import os

    import numpy as np

    scs = _box_scenarios(n_plants)
    cores = max(2, os.cpu_count() or 1)
    opts = {"dt": 2e-5, "friction": "callback", "callbacks": "native", "stride": 100}
    mujoco_engine.simulate(scs, duration=10 * opts["dt"], **opts)  # compile the kernels
    walls: dict[int, list[float]] = {1: [], cores: []}
    runs = {}
    for _ in range(repeats):
        for n in walls:
            runs[n] = mujoco_engine.simulate(scs, duration=duration, threads=n, **opts)
            walls[n].append(runs[n].wall_s)
    same = all(np.array_equal(getattr(runs[1], f), getattr(runs[cores], f)) for f in ("x", "v", "u", "friction"))
    rate = {n: n_plants * runs[1].steps / statistics.median(w) for n, w in walls.items()}
    return {"n_plants": n_plants, "steps": runs[1].steps, "threads": cores, "plant_steps_per_s_1": rate[1],
            f"plant_steps_per_s_{cores}": rate[cores], "speedup": rate[cores] / rate[1],
            "bit_identical": same}  # fmt: skip


#: The plant variants measured: (key, label, scenario, the variant's fields).
VARIANT_CASES = (
    ("variant_lag", "motor lag tau_e = 2e-3 s, A-origin", "A-origin", {"tau_e": 2e-3}),
    ("variant_lugre", "LuGre friction, A-origin", "A-origin", {"friction": "lugre"}),
)


def variant(name: str, changes: dict, *, duration: float, repeats: int) -> dict[str, object]:
    """One plant under a variant (:mod:`smc_mujoco.sim.variants.mujoco`): its Python callbacks, its cfuncs and the
    bare model, one after another in each repeat (so all three see the same machine load); medians.

    The figures are the runs' own ``wall_s`` (the step loop) and the same compiled model stepped as many steps by
    the bare loop; the two kinds' results are checked bit for bit.
    """
    import os

    import numpy as np

    from smc_mujoco.sim.mujoco.callbacks import CallbackGuard
    from smc_mujoco.sim.variants import mujoco as variant_engine
    from smc_mujoco.sim.variants.variant import Variant

    sc, var = SCENARIOS[name], Variant(**changes)
    kinds = ("python", "native")
    dt = [variant_engine.simulate(sc, var, duration=0.01, callbacks=k).dt for k in kinds][0]  # compile both
    with CallbackGuard() as guard:  # the variant's model, compiled as the engine compiles it
        model = guard.compile(variant_engine.build_spec(sc, var, dt, continuous_stw=False))
    walls: dict[str, list[float]] = {k: [] for k in kinds}
    bares: list[float] = []
    load = [os.getloadavg()[0]]
    for _ in range(repeats):
        runs = {k: variant_engine.simulate(sc, var, duration=duration, stride=100, callbacks=k) for k in kinds}
        for k in kinds:
            walls[k].append(runs[k].wall_s)
        bares.append(runs["python"].steps / _bare_rate(model, runs["python"].steps))
    load.append(os.getloadavg()[0])
    py_run, cf_run = runs["python"], runs["native"]
    same = all(np.array_equal(getattr(py_run, f), getattr(cf_run, f)) for f in ("x", "v", "u", "friction"))
    py, cf, bare = (statistics.median(w) for w in (walls["python"], walls["native"], bares))
    return {"scenario": name, "variant": changes, "duration_s": duration, "steps": runs["python"].steps,
            "python_wall_s": py, "cfunc_wall_s": cf, "bare_wall_s": bare, "speedup": py / cf,
            "load_1min": load, "bit_identical": same}  # fmt: skip


def run_variants(quick: bool = False) -> dict[str, object]:
    """The plant-variant rows: each :data:`VARIANT_CASES` entry over 1 s (0.2 s ``quick``), Python against cfunc."""
    rep, duration = (3, 0.2) if quick else (5, 1.0)
    res = {key: variant(name, changes, duration=duration, repeats=rep) for key, _, name, changes in VARIANT_CASES}
    print(f"Plant variants in MuJoCo (RK4, 1 plant, {duration:g} s; wall of the step loop, medians of {rep} runs)")
    print(f"  {'':40}{'steps':>8}{'python':>10}{'cfunc':>10}{'bare':>10}{'speedup':>9}")
    for key, label, _, _ in VARIANT_CASES:
        r = res[key]
        print(f"  {label:40}{r['steps']:8d}{r['python_wall_s']:9.3f}s{r['cfunc_wall_s']:9.3f}s"
              f"{r['bare_wall_s']:9.3f}s{r['speedup']:8.2f}x  bit-identical: {r['bit_identical']}")  # fmt: skip
    return res


def run(quick: bool = False) -> dict[str, object]:
    """All MuJoCo-engine measurements; ``quick`` uses fewer repeats and shorter runs."""
    rep = 3 if quick else 5
    t1, tb = (0.2, 0.02) if quick else (0.5, 0.05)
    res: dict[str, object] = {
        "single_callback": single(friction="callback", duration=t1, repeats=rep, callbacks="python"),
        "single_native": single(friction="native", duration=t1, repeats=rep, callbacks="python"),
        "single_callback_cfunc": single(friction="callback", duration=t1, repeats=rep, callbacks="native"),
        "single_callback_default": single(friction="callback", duration=t1, repeats=rep, callbacks="auto"),
        "batch_1000": batch(1000, duration=tb, repeats=rep, callbacks="python"),
        "batch_1000_cfunc": batch(1000, duration=tb, repeats=rep, callbacks="native"),
    }
    res["batch_1000_threads"] = threaded(1000, duration=tb, repeats=rep)
    for key in ("batch_1000", "batch_1000_cfunc"):
        res[key]["meets_target"] = res[key]["plant_steps_per_s"] >= TARGET_BATCH
    print(f"MuJoCo engine (RK4; medians of {rep} runs; python, cfunc, default: callbacks='python', 'native', 'auto')")
    print(f"  {'':40}{'engine':>12}{'no callbacks':>14}{'ratio':>7}")
    rows = (
        ("single_callback", "1 plant, callback friction, python", "steps_per_s", "bare_steps_per_s"),
        ("single_native", "1 plant, native friction, python", "steps_per_s", "bare_steps_per_s"),
        ("single_callback_cfunc", "1 plant, callback friction, cfunc", "steps_per_s", "bare_steps_per_s"),
        ("single_callback_default", "1 plant, callback friction, default", "steps_per_s", "bare_steps_per_s"),
        ("batch_1000", "1000 plants, python, plant-steps/s", "plant_steps_per_s", "bare_plant_steps_per_s"),
        ("batch_1000_cfunc", "1000 plants, cfunc, plant-steps/s", "plant_steps_per_s", "bare_plant_steps_per_s"),
    )
    for key, label, rate, bare in rows:
        r = res[key]
        note = ""
        if "meets_target" in r:
            note = f"  target >= {TARGET_BATCH:.1e}: {'met' if r['meets_target'] else 'NOT met'}"
        print(f"  {label:40}{r[rate]:12.3e}{r[bare]:14.3e}{r['ratio']:7.2f}{note}")
    th = res["batch_1000_threads"]
    n = th["threads"]
    print(f"  1000 plants, cfunc, 1 thread {th['plant_steps_per_s_1']:.3e} plant-steps/s, {n} threads "
          f"{th[f'plant_steps_per_s_{n}']:.3e} (x{th['speedup']:.2f}, target >= 1.8; "
          f"bit-identical: {th['bit_identical']})")
    print(f"  model build + setup for 1000 plants: {res['batch_1000']['median_setup_s']:.2f} s")
    res.update(run_variants(quick))
    return res


def main(argv: list[str] | None = None) -> int:
    """Print the table and the JSON; ``--quick`` for a short run, ``--variants`` for the plant variants' rows only."""
    import json
    import sys

    args = sys.argv[1:] if argv is None else argv
    measure = run_variants if "--variants" in args else run
    print(json.dumps(measure(quick="--quick" in args), default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
