"""A conventional baseline beside a design's ledger (``smc-mujoco check --baseline pid``).

:func:`baseline_report` tunes the PID of :mod:`smc_mujoco.servo.pid` on the design's nominal plant
(pole placement, a triple pole at -omega, omega = the design's lambda unless given), runs it with
:func:`smc_mujoco.sim.baseline.simulate_pid` over exactly the rows of the design's box batch (the
nominal plant, the box's vertices and samples: the same plants, starts, reference, step, actuator
limit, sample rate and tail window as the sliding-mode runs) and measures both loops the same way:
max|e1| over the whole run and over the tail, TV(u)/T, max|u|, each at the nominal plant and worst over
the rows (which plant), and whether each of the design's sets is kept. A verdict on a set is about the
runs checked only ("stays inside in every run checked"); nothing here is proved for the baseline.

The baseline runs in the ODE engine only: the MuJoCo column is ``not covered`` (its control callback
is the sliding-mode law's).
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from smc_mujoco.errors import SimulationError, UsageError, require_choice
from smc_mujoco.studies.ledger.design_runs import DesignRuns
from smc_mujoco.theory.sets import EXIT_TOL, case_sets

#: The baselines ``check --baseline`` offers.
BASELINES: tuple[str, ...] = ("none", "pid")
#: RK4's stability bound on the real axis, |lambda h| < 2.785 (the bound :mod:`smc_mujoco.sim.timestep` uses).
RK4_REAL_BOUND = 2.785
#: The quantities compared: key, label, unit.
METRICS: tuple[tuple[str, str, str], ...] = (
    ("max_abs_e1", "max|e1|, whole run", "rad"),
    ("tail_max_abs_e1", "max|e1|, steady state (t ≥ tail_from)", "rad"),
    ("tv_u_per_s", "TV(u)/T", "N m/s"),
    ("max_abs_u", "max|u|", "N m"),
)
MUJOCO_WHY = ("not covered: the baseline runs in the ODE engine only (MuJoCo's control callback is the "
              "sliding-mode law's)")  # fmt: skip


def require_baseline(name: str, bandwidth: float | None) -> str:
    """Check ``--baseline`` and ``--baseline-bandwidth`` before anything runs.

    Args:
        name: the baseline, one of :data:`BASELINES`.
        bandwidth: the PID's closed-loop bandwidth, rad/s (None: the design's lambda).

    Raises:
        UsageError: an unknown baseline, or a bandwidth that is not a positive finite number.
    """
    require_choice("--baseline", name, BASELINES)
    if bandwidth is not None and not (math.isfinite(bandwidth) and bandwidth > 0):
        raise UsageError(f"--baseline-bandwidth {bandwidth!r} must be a positive finite number of rad/s")
    return name


def _rows_stats(stats: dict[str, Any], duration: float) -> dict[str, np.ndarray]:
    out = {k: np.asarray(stats[k], dtype=np.float64) for k in ("max_abs_e1", "tail_max_abs_e1", "max_abs_u")}
    out["tv_u_per_s"] = np.asarray(stats["tv_u"], dtype=np.float64) / duration
    return out


def loop_summary(stats: dict[str, Any], duration: float, plants: list[dict[str, float]]) -> dict[str, Any]:
    """Each metric of one loop: its value at row 0 (the nominal plant) and its worst (largest) over every row.

    Args:
        stats: a trajectory's per-step statistics, each (N,) (``max_abs_e1`` rad, ``tv_u`` N m, ...).
        duration: the runs' horizon, s (TV(u)/T divides by it).
        plants: (N,) each row's plant parameters.
    """
    vals = _rows_stats(stats, duration)
    out: dict[str, Any] = {}
    for key, _, _ in METRICS:
        v = vals[key]
        i = int(np.nanargmax(v)) if np.isfinite(v).any() else 0
        out[key] = {"nominal": float(v[0]), "worst": float(v[i]), "worst_row": i, "worst_plant": plants[i],
                    "values": [float(x) for x in v]}  # fmt: skip
    return out


def set_verdicts(runs: DesignRuns, traj: Any) -> list[dict[str, Any]]:
    """For each of the design's sets: does every run checked keep it (e(0) inside) or reach it and stay?

    Args:
        runs: the design's runs (its scenario's sets, and which of them hold e(0)).
        traj: a trajectory over the rows of the comparison (its statistics' s is the design's).

    Returns:
        one dict per set: name, label, claim (``stays`` or ``reached``), ``n_ok`` of ``n_runs``, verdict text.
    """
    from smc_mujoco.studies.ledger.measures import entry_and_stay

    sc = runs.scenario
    cs = case_sets(sc)
    if cs is None:
        return []
    n = len(traj.names)
    out = []
    for st in cs.sets:
        if bool(st.in_closure(sc.e0[0], sc.e0[1])):
            ok = st.stats_margin({k: np.asarray(v) for k, v in traj.stats.items()}) + EXIT_TOL >= 0
            claim, good, bad = "stays", "stays inside in every run checked", "leaves it in {} of {} runs"
        else:
            _, ok = entry_and_stay(traj, np.arange(n), st)
            claim, good = "reached", "reached and not left in every run checked"
            bad = "not reached or left in {} of {} runs"
        k = int(np.count_nonzero(ok))
        out.append({"name": st.name, "label": st.label, "claim": claim, "n_ok": k, "n_runs": n,
                    "verdict": good if k == n else bad.format(n - k, n)})  # fmt: skip
    return out


def baseline_report(runs: DesignRuns, *, kind: str = "pid", bandwidth: float | None = None) -> dict[str, Any]:
    """The baseline beside the design: its rule, gains, runs over the design's rows and the comparison.

    Args:
        runs: the design's runs (:func:`smc_mujoco.studies.ledger.design_runs.collect_design_runs`).
        kind: the baseline (only ``"pid"``).
        bandwidth: the PID's closed-loop bandwidth omega, rad/s (None: the design's lambda).

    Returns:
        report.json's ``baseline`` entry: ``status`` is ``"run"`` or ``"not run: why"``.
    """
    from smc_mujoco.servo.pid import RULE, closed_loop_poles, tune_pid
    from smc_mujoco.sim.baseline import simulate_pid

    require_choice("baseline", kind, BASELINES[1:])
    sc = runs.scenario
    omega = float(bandwidth) if bandwidth is not None else float(sc.lam)
    gains = tune_pid(sc.plant.J, sc.plant.sigma, omega)
    poles = closed_loop_poles(gains, sc.plant.J, sc.plant.sigma)
    out: dict[str, Any] = {
        "kind": kind, "law": "u = sat(-(Kp e1 + Ki z + Kd e2), u_max), z' = e1", "rule": RULE,
        "omega_from": "given (--baseline-bandwidth)" if bandwidth is not None else "the design's lambda",
        "gains": gains.as_dict(), "poles_nominal": [[float(p.real), float(p.imag)] for p in poles],
        "anti_windup": "conditional integration: z stops while u is clipped at u_max and e1 drives it further out",
        "controller": "continuous (evaluated at every RK4 stage)" if sc.sample_rate is None else
        f"sampled at {sc.sample_rate:g} Hz (zero-order hold; integrator by forward Euler at each sample)",
        "u_max": sc.u_max, "engines": {"ode": "run", "mujoco/callback": MUJOCO_WHY}, "status": "run",
    }  # fmt: skip
    if runs.variant is not None:
        why = "not covered: the baseline's kernel integrates Eq. 26's plant; this design's [variant] is not in it"
        return out | {"status": f"not run: {why}", "engines": {"ode": why, "mujoco/callback": MUJOCO_WHY}}
    rows = list(runs.box.scenarios) if runs.box is not None else [sc]
    smc = runs.box.traj if runs.box is not None else runs.nominal["ode"]
    st = runs.settings
    h = float(st["dt_s"])
    fastest = max(float(np.abs(closed_loop_poles(gains, r.plant.J, r.plant.sigma)).max()) for r in rows)
    out["step"] = {"dt_s": h, "fastest_linear_pole_per_s": fastest, "rk4_bound": RK4_REAL_BOUND}
    if fastest * h >= RK4_REAL_BOUND:
        return out | {"status": f"not run: dt = {h:.3g} s is too long for the PID's fastest linear pole "
                      f"({fastest:.4g} 1/s): RK4 needs |p| dt < {RK4_REAL_BOUND}"}
    t0 = time.perf_counter()
    try:
        pid = simulate_pid(rows, gains, dt=h, duration=sc.duration, stride=int(st["box_stride"]),
                           tail_from=float(st["tail_from_s"]))  # fmt: skip
    except (UsageError, SimulationError) as exc:
        return out | {"status": f"not run: {type(exc).__name__}: {exc}"}
    out["wall_s"] = time.perf_counter() - t0
    plants = [r.plant.as_dict() for r in rows]
    kinds = ["nominal"] + ["vertex" if j < runs.n_vertices else "sample" for j in range(len(rows) - 1)]
    out |= {
        "n_runs": len(rows), "row_kinds": kinds,
        "smc": loop_summary(smc.stats, sc.duration, plants), "pid": loop_summary(pid.traj.stats, sc.duration, plants),
        "sets": {"smc": set_verdicts(runs, smc), "pid": set_verdicts(runs, pid.traj)},
    }  # fmt: skip
    return out
