"""Monte Carlo over the uncertainty box: many plants and initial states in one batch.

:func:`run_montecarlo` draws ``n`` plants uniformly from the scenario's ±20 % box (plus its 32
vertices) and, for each, an initial error uniformly inside the scenario's starting set (Delta_delta
for case A, Omega for B and C; uniform in the set's (e1, s) box), runs them as one batch in either
engine and reports, per set, the fraction of runs that stayed inside, the worst margin and the worst
plant. Membership over the run is exact (every integration step, from the engine's per-step
statistics), so the recording may be decimated. The same seed gives bit-identical numbers.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
from numpy.typing import NDArray

from smc_mujoco.errors import UsageError, require_choice, require_positive
from smc_mujoco.sim.scenario import Scenario
from smc_mujoco.sim.timestep import choose_dt
from smc_mujoco.theory.sets import EXIT_TOL, ErrorSet, sets_for, theta

#: Default horizon cap, s: the sets are decided within the first periods of the 1 s reference.
DEFAULT_DURATION = 2.0
#: Spacing of the recorded samples (first exit / entry times), s.
SAMPLE_DT = 1e-3


def start_set(scenario: Scenario) -> ErrorSet:
    """The set the initial errors are drawn from: Delta_delta (case A) or Omega (cases B and C)."""
    sets = {s.name: s for s in sets_for(scenario)}
    if scenario.case == "A":
        return sets["Delta"]
    if "Omega" in sets:
        return sets["Omega"]
    raise UsageError(f"scenario {scenario.name!r} has no design case, so no set to draw initial states from")


def draw_initial_errors(st: ErrorSet, n: int, rng: np.random.Generator) -> NDArray[np.float64]:
    """``n`` initial errors (e1, e2) uniform in the set's (e1, s) box, (n, 2). Faces have measure zero."""
    e1 = st.e1_max * (2.0 * rng.random(n) - 1.0)
    s = st.s_lo + (st.s_hi - st.s_lo) * rng.random(n)
    return np.stack([e1, s - st.lam * e1], axis=1)


def run_montecarlo(
    scenario: Scenario,
    *,
    engine: str = "ode",
    friction: str = "callback",
    n: int = 1000,
    seed: int = 0,
    duration: float | None = None,
    dt: float | None = None,
) -> dict[str, Any]:
    """Run ``n`` sampled plants plus the 32 vertices, each from its own drawn initial error, as one batch.

    Args:
        scenario: controller, case (its sets) and box.
        engine: "ode" or "mujoco".
        friction: the engine's friction mode.
        n: random plants besides the vertices (>= 0).
        seed: seeds both the plants and the initial errors.
        duration: horizon, s (default: the scenario's, capped at :data:`DEFAULT_DURATION`).
        dt: step, s (default: the engines' rule for the whole batch).

    Returns:
        a JSON-ready dict: settings, per-set results (``sets``), wall time and plant-steps per second.
    """
    from smc_mujoco.sim import engines

    require_choice("engine", engine, engines.ENGINES)
    if not isinstance(n, (int, np.integer)) or n < 0:
        raise UsageError(f"n={n!r} must be an integer >= 0")
    T = min(scenario.duration, DEFAULT_DURATION) if duration is None else require_positive("duration", duration)
    box = scenario.box
    plants = box.vertices() + box.sample(int(n), seed=seed)
    kinds = ["vertex"] * (len(plants) - int(n)) + ["sample"] * int(n)
    st0 = start_set(scenario)
    # a stream of its own for the initial errors, so changing n keeps the first draws' plants
    e0 = draw_initial_errors(st0, len(plants), np.random.default_rng([seed, 1]))
    batch = [
        scenario.replace(plant=p, box=box, e0=(float(a), float(b)), duration=T)
        for p, (a, b) in zip(plants, e0, strict=True)
    ]
    h, _ = choose_dt(batch, dt, T)
    stride = max(1, round(SAMPLE_DT / h))
    t0 = time.perf_counter()
    traj = _simulate(batch, engine=engine, friction=friction, dt=dt, duration=T, stride=stride)
    wall = time.perf_counter() - t0
    N = len(batch)

    results: dict[str, Any] = {}
    for st in sets_for(scenario):
        if st.name == "Theta":
            continue  # per run, from its own e(0): below
        results[st.name] = _set_result(st, traj, batch, kinds)
    if scenario.case == "B":
        results["Theta"] = _theta_result(traj, batch, kinds)
    steps = traj.steps * N
    return {
        "scenario": scenario.name,
        "engine": engine,
        "friction": traj.friction_mode,
        "n_samples": int(n),
        "n_vertices": len(plants) - int(n),
        "n_runs": N,
        "seed": int(seed),
        "start_set": st0.label,
        "duration": traj.duration,
        "dt": traj.dt,
        "steps": traj.steps,
        "stride": traj.stride,
        "sets": results,
        "wall_s": wall,
        "sim_wall_s": traj.wall_s,
        "plant_steps_per_s": steps / wall if wall > 0 else math.nan,
    }


def _simulate(batch: list[Scenario], *, engine: str, **options: Any):
    """The engine's batch run; MuJoCo with its C-level callbacks (bit-identical, faster) where it can."""
    from smc_mujoco.sim import engines

    if engine == "mujoco":
        try:
            return engines.simulate(batch, engine=engine, callbacks="native", **options)
        except UsageError as exc:
            if "callbacks" not in str(exc):
                raise
    return engines.simulate(batch, engine=engine, **options)


def _worst(i: int, batch: list[Scenario], kinds: list[str], margin: float) -> dict[str, Any]:
    return {
        "index": i,
        "kind": kinds[i],
        "margin": float(margin),
        "plant": batch[i].plant.as_dict(),
        "e0": list(batch[i].e0),
    }


def _set_result(st: ErrorSet, traj, batch: list[Scenario], kinds: list[str]) -> dict[str, Any]:
    """Fractions and worst case for one fixed set; runs that start outside it are judged on entering and staying."""
    exact = st.stats_margin(traj.stats)
    start = st.margin(traj.e1[:, 0], traj.e2[:, 0])
    started_in = start >= -EXIT_TOL
    stayed = exact >= -EXIT_TOL
    out: dict[str, Any] = {"label": st.label, "started_inside": float(started_in.mean())}
    if started_in.any():
        idx = np.flatnonzero(started_in)
        w = int(idx[np.argmin(exact[idx])])
        exits = st.first_exit(traj)[idx]
        drop = exact[idx] - start[idx]  # <= 0; how much closer to the boundary than its start a run came
        out.update(
            stayed_inside=float(stayed[idx].mean()),
            n_left=int((~stayed[idx]).sum()),
            worst_margin=float(exact[w]),
            largest_drop_from_start=float(-drop.min()),
            worst=_worst(w, batch, kinds, exact[w]),
            earliest_exit=float(np.nanmin(exits)) if np.isfinite(exits).any() else None,
        )
    if (~started_in).any():
        idx = np.flatnonzero(~started_in)
        m = st.margin(traj.e1[idx], traj.e2[idx]) >= -EXIT_TOL
        entered = m.any(axis=1)
        first = np.argmax(m, axis=1)
        stays = np.array([bool(entered[j] and m[j, first[j] :].all()) for j in range(idx.size)])
        t_in = np.where(entered, traj.t[first], np.nan)
        out.update(
            entered_and_stayed=float(stays.mean()),
            latest_entry=float(np.nanmax(t_in)) if np.isfinite(t_in).any() else None,
        )
    return out


def _theta_result(traj, batch: list[Scenario], kinds: list[str]) -> dict[str, Any]:
    """Each run's own Theta (Eq. 11 from its e(0)): the one-sided set, and the bounds of Eq. 7 and Eq. 10."""
    N = len(batch)
    inside = np.empty(N)
    bounds = np.empty(N)
    for i, sc in enumerate(batch):
        th = theta(sc.e0, sc.lam)
        st = {k: v[i : i + 1] for k, v in traj.stats.items()}
        inside[i] = th.stats_margin(st)[0]
        s0 = abs(th.s_hi - th.s_lo)
        ms = (s0 - st["max_abs_s"][0]) / s0 if s0 > 0 else -st["max_abs_s"][0]
        bounds[i] = min(ms, (th.e1_max - st["max_abs_e1"][0]) / th.e1_half)
    w = int(np.argmin(bounds))
    # a run whose |s(0)| is below the discrete sgn law's chatter amplitude cannot keep |s| <= |s(0)|
    s0 = np.array([abs(sc.e0[1] + sc.lam * sc.e0[0]) for sc in batch])
    band = np.nan_to_num(traj.stats["tail_max_abs_s"], nan=0.0)
    clear = s0 > band
    return {
        "label": "Θ from each run's e(0) (Eq. 11)",
        "stayed_inside": float((inside >= -EXIT_TOL).mean()),
        "bounds_hold": float((bounds >= -EXIT_TOL).mean()),
        "bounds_hold_s0_above_chatter": float((bounds[clear] >= -EXIT_TOL).mean()) if clear.any() else None,
        "n_s0_within_chatter": int((~clear).sum()),
        "worst_margin": float(bounds[w]),
        "worst": _worst(w, batch, kinds, bounds[w]),
        "note": "stayed_inside: the one-sided set, whose closed face s = 0 the discrete sgn law's chatter crosses; "
        "bounds_hold: |s| <= |s(0)| (Eq. 7) and |e1| <= max(|e1(0)|, |s(0)|/lambda) (Eq. 10) at every step; "
        "bounds_hold_s0_above_chatter: the same among runs whose |s(0)| exceeds the chatter amplitude (tail max |s|)",
    }


def format_result(res: dict[str, Any]) -> str:
    """A few lines for people."""
    lines = [
        f"{res['scenario']} ({res['engine']}/{res['friction']}): {res['n_runs']} runs ({res['n_vertices']} vertices + "
        f"{res['n_samples']} samples, seed {res['seed']}), e(0) drawn in {res['start_set']}, {res['duration']:g} s, "
        f"dt = {res['dt']:.3g} s",
    ]
    for name, r in res["sets"].items():
        parts = [f"{name:6} {r['label']}"]
        if "stayed_inside" in r:
            parts.append(f"stayed inside {r['stayed_inside']:.1%}")
        if "bounds_hold" in r:
            parts.append(f"Eq. 7/10 bounds hold {r['bounds_hold']:.1%}")
            if r.get("bounds_hold_s0_above_chatter") is not None:
                parts.append(f"{r['bounds_hold_s0_above_chatter']:.1%} where |s(0)| exceeds the chatter")
        if "entered_and_stayed" in r:
            parts.append(f"entered and stayed {r['entered_and_stayed']:.1%}")
        if "worst_margin" in r:
            w = r["worst"]
            e0 = f"({w['e0'][0]:.4g}, {w['e0'][1]:.4g})"
            parts.append(f"worst margin {r['worst_margin']:.4g} ({w['kind']} {w['index']}, e0 = {e0})")
        lines.append("; ".join(parts))
    lines.append(
        f"wall {res['wall_s']:.2f} s, {res['plant_steps_per_s']:.3g} plant-steps/s "
        f"({res['steps']} steps x {res['n_runs']} runs)"
    )
    return "\n".join(lines)
