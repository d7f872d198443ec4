"""The two parameter sweeps of the ledger: the step-size study (claim 6) and the gain study (claim 10).

Both run in the ODE engine and return frozen dataclasses that report.json writes as they are.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from smc_mujoco.servo.params import ServoParams
from smc_mujoco.servo.scenario import SCENARIOS, Scenario
from smc_mujoco.theory.design import atan_gain_bound, design_case
from smc_mujoco.theory.invariance import check_invariance
from smc_mujoco.theory.sets import EXIT_TOL, sets_for

#: Claim 10: the gains of the study, as fractions of the Eq. 16 bound.
GAIN_STUDY_FRACS: tuple[float, ...] = (0.6, 0.8, 0.88, 0.95)
#: Claim 6: steps of the step-size study, s.
STEP_STUDY_DT: tuple[float, ...] = (4e-5, 2e-5, 1e-5, 5e-6)


@dataclass(frozen=True)
class StepPoint:
    """B-1's tail errors (t >= 1 s) at one integration step.

    Attributes:
        dt: integration step, s.
        tail_max_abs_e1: max |e1| over the tail, rad.
        tail_max_abs_s: max |s| over the tail, rad/s.
    """

    dt: float
    tail_max_abs_e1: float
    tail_max_abs_s: float


@dataclass(frozen=True)
class GainPoint:
    """One gain of claim 10's study: the design flag, the analytic check and the runs over the box.

    Attributes:
        k: the gain, N m.
        k_over_bound: k over the Eq. 16 bound.
        flagged: whether the design is flagged (k not above the bound).
        analytic_holds: whether the analytic invariance check passes at this k.
        analytic_worst_margin: the check's worst torque surplus on the faces, N m.
        runs: simulated runs (A-origin and A-edge-neg, nominal and every vertex).
        fraction_in_delta: fraction of the runs that stay in the closure of Δδ.
        worst_delta_margin: the smallest Δδ margin of the runs (fraction of the half-width).
        worst_run: which run that is ("<scenario> vertex <i>" or "<scenario> nominal").
    """

    k: float
    k_over_bound: float
    flagged: bool
    analytic_holds: bool
    analytic_worst_margin: float
    runs: int
    fraction_in_delta: float
    worst_delta_margin: float
    worst_run: str


@dataclass(frozen=True)
class GainStudy:
    """Claim 10's study of gains below the Eq. 16 bound for case A.

    Attributes:
        bound: the Eq. 16 bound pi h / (2 atan(gamma delta)), N m.
        h: the design's friction-and-reference bound, N m.
        gamma: the atan law's slope, s/rad.
        delta: the boundary layer, rad/s.
        study: one point per gain of :data:`GAIN_STUDY_FRACS`, ascending.
    """

    bound: float
    h: float
    gamma: float
    delta: float
    study: tuple[GainPoint, ...]


def run_step_study(duration: float) -> tuple[StepPoint, ...]:
    """Claim 6: B-1's tail error against the step (the sgn law's chatter scales with h).

    Args:
        duration: simulated time of each run, s.

    Returns:
        one point per step of :data:`STEP_STUDY_DT`, in that order.
    """
    from smc_mujoco.sim.ode import simulate

    out = []
    for dt in STEP_STUDY_DT:
        tr = simulate(SCENARIOS["B-1"].replace(duration=duration), dt=dt, stride=1000, tail_from=1.0)
        out.append(StepPoint(dt, float(tr.stats["tail_max_abs_e1"][0]), float(tr.stats["tail_max_abs_s"][0])))
    return tuple(out)


def run_gain_study(vertices: list[ServoParams], duration: float) -> GainStudy:
    """Claim 10: A-origin and A-edge-neg with gains below the Eq. 16 bound, nominal + every vertex.

    Args:
        vertices: the box's vertices.
        duration: simulated time of each run, s (at most 2 s are simulated).

    Returns:
        the :class:`GainStudy`.
    """
    from smc_mujoco.sim.ode import simulate

    d = design_case("A")
    bound = atan_gain_bound(d.h, d.gamma, d.delta)
    delta = next(s for s in sets_for(SCENARIOS["A-origin"]) if s.name == "Delta")
    rows: list[Scenario] = []
    keys: list[tuple[float, str, int]] = []
    gains = [float(round(frac * bound, 1)) for frac in GAIN_STUDY_FRACS]
    for k in gains:
        for name in ("A-origin", "A-edge-neg"):
            base = SCENARIOS[name]
            for vi, p in enumerate([base.plant, *vertices]):
                rows.append(base.replace(k=k, plant=p, box=base.box, duration=duration, name=f"{name}-k{k:g}"))
                keys.append((k, name, vi - 1))
    tr = simulate(rows, duration=min(duration, 2.0), stride=1000, tail_from=1.0)
    margin = delta.stats_margin(tr.stats)
    study = []
    for k in gains:
        sel = [r for r, key in enumerate(keys) if key[0] == k]
        worst = min(sel, key=lambda r: margin[r])
        inv = check_invariance(SCENARIOS["A-origin"].replace(k=k), n_points=41, n_phase=250)
        name, vertex = keys[worst][1], keys[worst][2]
        study.append(
            GainPoint(
                k=k, k_over_bound=k / bound, flagged=not (k > bound), analytic_holds=inv.holds,
                analytic_worst_margin=inv.worst.worst_margin, runs=len(sel),
                fraction_in_delta=float(np.mean(margin[sel] >= -EXIT_TOL)), worst_delta_margin=float(margin[worst]),
                worst_run=f"{name} vertex {vertex}" if vertex >= 0 else f"{name} nominal",
            )
        )  # fmt: skip
    return GainStudy(bound=bound, h=d.h, gamma=d.gamma, delta=d.delta, study=tuple(study))
