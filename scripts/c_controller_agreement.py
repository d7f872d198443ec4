"""The compiled controller against the Python law over whole runs: ``python scripts/c_controller_agreement.py``.

For each case (a paper scenario over its horizon, continuous, sampled, or sampled under a sensor model) it runs
MuJoCo with the Python law, MuJoCo with the ``export-c`` code compiled and called from the control callback, and
the ODE engine, and prints the largest |dx| of the compiled controller's run against each, whether the bits are
equal, and the wall times; then one JSON object. ``--duration`` shortens every run.
"""

from __future__ import annotations

import argparse
import json
import platform
import time


def cases():
    from smc_mujoco.servo.scenario import SCENARIOS
    from smc_mujoco.sim.variants.variant import Variant

    sensors = Variant(encoder_counts=4096, velocity="filter", velocity_tau=1e-3, delay=1, noise_std=2e-5, seed=3)
    return [
        ("A-origin", SCENARIOS["A-origin"], None),
        ("B-1", SCENARIOS["B-1"], None),
        ("C-1", SCENARIOS["C-1"], None),
        ("B-1 at 2 kHz", SCENARIOS["B-1"].replace(sample_rate=2000.0), None),
        ("B-1 at 2 kHz, encoder 4096 + filter 1 ms + delay 1 + noise 2e-5 rad",
         SCENARIOS["B-1"].replace(sample_rate=2000.0), sensors),
        ("A-origin at 2 kHz, the same sensors", SCENARIOS["A-origin"].replace(sample_rate=2000.0), sensors),
    ]  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    import numpy as np

    from smc_mujoco.sim import engines

    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--duration", type=float, default=None, help="horizon of every run, s (default: the scenario's)")
    args = ap.parse_args(argv)
    rows = []
    for label, sc, var in cases():
        common = dict(duration=args.duration, warn=False, variant=var)
        t0 = time.perf_counter()
        py = engines.simulate(sc, engine="mujoco", **common)
        t1 = time.perf_counter()
        c = engines.simulate(sc, engine="mujoco", controller="c", **common)
        t2 = time.perf_counter()
        ode = engines.simulate(sc, engine="ode", **common)
        rows.append({
            "case": label, "duration_s": float(c.t[-1]), "steps": int(c.x.shape[1] - 1),
            "max_dx_vs_mujoco_python_rad": float(np.abs(c.x - py.x).max()),
            "bits_equal_vs_mujoco_python": bool(np.array_equal(c.x, py.x) and np.array_equal(c.u, py.u)),
            "max_dx_vs_ode_rad": float(np.abs(c.x - ode.x).max()),
            "wall_mujoco_python_s": t1 - t0, "wall_mujoco_c_s": t2 - t1,
        })  # fmt: skip
        r = rows[-1]
        print(f"{label:<70} {r['duration_s']:4.1f} s  vs MuJoCo/Python {r['max_dx_vs_mujoco_python_rad']:.3g} rad "
              f"(bits equal: {r['bits_equal_vs_mujoco_python']})  vs ODE {r['max_dx_vs_ode_rad']:.3g} rad  "
              f"wall {r['wall_mujoco_python_s']:.1f} s / {r['wall_mujoco_c_s']:.1f} s", flush=True)  # fmt: skip
    print(json.dumps({"machine": platform.platform(), "rows": rows}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
