"""Speed of the MuJoCo engine, each figure next to the same model stepped with no callbacks.

``python scripts/bench_mujoco.py [--quick]`` prints a table and then one JSON object; ``run(quick)``
returns the dict (``scripts/bench.py`` collects it). Every timing is the median of several repeats
(the machine may be shared). RK4, ``callback`` friction unless a row says otherwise.

"No callbacks" is the engine's own limit: the same compiled model and the same step loop
(``mj_forward`` + ``mj_RungeKutta``) with MuJoCo's callbacks unset, so the difference is what the
Python callbacks, the control law, the friction law and the recording cost.
"""

from __future__ import annotations

import statistics
import time

import mujoco

from smc_mujoco import mujoco_engine
from smc_mujoco.params import UncertaintyBox
from smc_mujoco.scenarios import SCENARIOS

TARGET_BATCH = 1.2e6  # plant-steps/s for the 1000-plant batch


def _bare_steps_per_s(model: mujoco.MjModel, n_steps: int, repeats: int) -> float:
    """Steps/s of ``model`` in the engine's step loop with no callbacks installed (median)."""
    assert mujoco.get_mjcb_passive() is None and mujoco.get_mjcb_control() is None
    data = mujoco.MjData(model)
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n_steps):
            mujoco.mj_forward(model, data)
            mujoco.mj_RungeKutta(model, data, 4)
        rates.append(n_steps / (time.perf_counter() - t0))
    return statistics.median(rates)


def _engine(scenarios, *, dt: float, duration: float, friction: str, repeats: int) -> dict[str, float]:
    """Median steps/s of mujoco_engine.simulate (its own wall_s: the step loop, not the model build)."""
    mujoco_engine.simulate(scenarios, dt=dt, duration=10 * dt, friction=friction)  # compile the kernels
    walls, builds = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        traj = mujoco_engine.simulate(scenarios, dt=dt, duration=duration, friction=friction, stride=100)
        builds.append(time.perf_counter() - t0 - traj.wall_s)
        walls.append(traj.wall_s)
    steps = traj.steps
    return {"steps": steps, "median_wall_s": statistics.median(walls), "steps_per_s": steps / statistics.median(walls),
            "median_setup_s": statistics.median(builds)}  # fmt: skip


def single(*, friction: str, duration: float, repeats: int) -> dict[str, float]:
    """One A-origin plant at dt = 1e-5."""
    sc = SCENARIOS["A-origin"]
    res = _engine(sc, dt=1e-5, duration=duration, friction=friction, repeats=repeats)
    model = mujoco_engine.build_model(mujoco_engine.load_servo_spec(), [sc], friction=friction, dt=1e-5)
    res["bare_steps_per_s"] = _bare_steps_per_s(model, 20_000, repeats)
    res["ratio"] = res["steps_per_s"] / res["bare_steps_per_s"]
    return res


def batch(n_plants: int, *, duration: float, repeats: int) -> dict[str, float]:
    """``n_plants`` A-origin plants drawn from the ±20 % box, one MjModel, dt = 2e-5."""
    box = UncertaintyBox()
    sc = SCENARIOS["A-origin"]
    scs = [sc.replace(name=f"mc{i}", plant=p, box=box) for i, p in enumerate(box.sample(n_plants, seed=1))]
    res = _engine(scs, dt=2e-5, duration=duration, friction="callback", repeats=repeats)
    model = mujoco_engine.build_model(mujoco_engine.load_servo_spec(), scs, friction="callback", dt=2e-5)
    bare = _bare_steps_per_s(model, 200, repeats)
    res.update(
        n_plants=n_plants,
        plant_steps_per_s=n_plants * res["steps_per_s"],
        bare_plant_steps_per_s=n_plants * bare,
        ratio=res["steps_per_s"] / bare,
    )
    return res


def run(quick: bool = False) -> dict[str, object]:
    """All MuJoCo-engine measurements; ``quick`` uses fewer repeats and shorter runs."""
    rep = 3 if quick else 5
    res: dict[str, object] = {
        "single_callback": single(friction="callback", duration=0.2 if quick else 0.5, repeats=rep),
        "single_native": single(friction="native", duration=0.2 if quick else 0.5, repeats=rep),
        "batch_1000": batch(1000, duration=0.02 if quick else 0.05, repeats=rep),
    }
    b = res["batch_1000"]
    res["batch_1000_meets_target"] = b["plant_steps_per_s"] >= TARGET_BATCH
    print("MuJoCo engine (RK4, Python callbacks at every stage; medians of", rep, "runs)")
    print(f"  {'':32}{'engine':>14}{'no callbacks':>14}{'ratio':>8}")
    for key, label in (
        ("single_callback", "1 plant, callback, steps/s"),
        ("single_native", "1 plant, native, steps/s"),
    ):
        r = res[key]
        print(f"  {label:32}{r['steps_per_s']:14.3e}{r['bare_steps_per_s']:14.3e}{r['ratio']:8.2f}")
    print(
        f"  {'1000 plants, plant-steps/s':32}{b['plant_steps_per_s']:14.3e}{b['bare_plant_steps_per_s']:14.3e}"
        f"{b['ratio']:8.2f}   (target >= {TARGET_BATCH:.1e}: {'met' if res['batch_1000_meets_target'] else 'NOT met'})"
    )
    print(f"  model build + setup for 1000 plants: {b['median_setup_s']:.2f} s")
    return res


def main(argv: list[str] | None = None) -> int:
    """Print the table and the JSON; ``--quick`` for a short run."""
    import json
    import sys

    args = sys.argv[1:] if argv is None else argv
    print(json.dumps(run(quick="--quick" in args), default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
