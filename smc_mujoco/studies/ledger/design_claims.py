"""The ledger of any design: the claims the theory makes for every design, checked in both engines and over the box.

:func:`collect_design_runs` simulates one scenario (an experiment file's, or the paper's) at its nominal
plant in the ODE and in MuJoCo (callback friction: the same ODE, so the engines must agree to rounding)
and, in the ODE, at every vertex of its box and at seeded samples in it. :func:`design_claims` turns
those runs into :class:`~smc_mujoco.studies.ledger.model.Claim` s, with the columns and the box summary
of the paper's ledger:

1. ``attractiveness``: the case's condition (Eq. 6 for sgn, Eq. 16 and its analogues for the smooth laws)
   with the actuator limit: the torque the law can give at the set's edge, min(k phi(gamma delta), u_max),
   must exceed h (the bound of Eq. 6 over the box, with the reference's own bounds on v_d and a_d);
2. ``invariance``: every set of the design that holds e(0) holds the error at every integration step
   (exact per-step statistics), with the analytic check of the faces'
   Lyapunov conditions and the interval proof over the whole box where they apply;
3. ``reaching``: every set of the design that does not hold e(0) is reached and not left again;
4. ``periodic``: the smooth laws settle on an orbit with the reference's period;
5. ``control-bound``: |u| <= u_max (or <= k without a limit);
6. ``chattering``: TV(u)/T, reported (the theory states no bound);
7. ``engines-agree``: MuJoCo (callback) against the ODE, to rounding.

The runs come from :mod:`smc_mujoco.studies.ledger.design_runs`, the report from
:mod:`smc_mujoco.studies.ledger.design_report`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from smc_mujoco.files import format_value
from smc_mujoco.servo.scenario import Scenario
from smc_mujoco.sim.trajectory import Trajectory
from smc_mujoco.studies.ledger.design_runs import AGREE_RTOL, DesignRuns
from smc_mujoco.studies.ledger.measures import periodicity
from smc_mujoco.studies.ledger.model import BoxSummary, Claim, Column
from smc_mujoco.studies.ledger.tolerances import PERIODIC_RTOL
from smc_mujoco.theory.sets import EXIT_TOL, ErrorSet, case_sets


def design_columns(
    runs: DesignRuns, fn: Callable[[Trajectory], tuple[Any, float, dict[str, Any]]]
) -> dict[str, Column]:
    """One column per engine of the design's ledger: ``fn`` of its nominal run, or why it did not run.

    Args:
        runs: the design's simulations.
        fn: trajectory -> (value, margin, values) of the claim.
    """
    cols = {}
    for lab in runs.engines:
        if lab in runs.nominal:
            value, margin, values = fn(runs.nominal[lab])
            cols[lab] = Column.measured(value, margin, values)
        else:
            cols[lab] = Column.skipped(runs.not_run.get(lab, "not requested"))
    return cols


def design_box(runs: DesignRuns, margins: np.ndarray, values: np.ndarray) -> BoxSummary | None:
    """The box summary of per-row margins and values (row 0, the nominal plant, excluded); None without a box.

    Args:
        runs: the design's simulations.
        margins: (rows,) each row's margin.
        values: (rows,) each row's value.
    """
    if runs.box is None:
        return None
    rows = np.arange(1, len(runs.box.scenarios))
    return BoxSummary.over(
        runs.box, rows, np.asarray(margins)[rows], np.asarray(values)[rows],
        n_vertices=runs.n_vertices, n_plants=len(runs.box_plants),
    )  # fmt: skip


def _stats(tr: Trajectory) -> dict[str, np.ndarray]:
    return {k: np.asarray(v) for k, v in tr.stats.items()}


def _split_sets(sc: Scenario) -> tuple[list[ErrorSet], list[ErrorSet]]:
    """The design's sets that hold e(0) (invariance is claimed) and those that do not (reaching is claimed)."""
    cs = case_sets(sc)
    if cs is None:
        return [], []
    inside = [st for st in cs.sets if bool(st.in_closure(sc.e0[0], sc.e0[1]))]
    return inside, [st for st in cs.sets if st not in inside]


class ClaimText(NamedTuple):
    """What a claim says, as the report prints it (:class:`Claim`'s fields of the same names)."""

    id: int
    key: str
    title: str
    statement: str
    source: str
    tolerance: str
    quantity: str
    unit: str


def design_claim(text: ClaimText, bound: float | None, columns: dict[str, Column], box: BoxSummary | None = None,
                 notes: tuple[str, ...] = (), details: dict[str, Any] | None = None) -> Claim:  # fmt: skip
    """A claim of the design's ledger with its evaluation (its paper value is its statement).

    Args:
        text: what it says (id, key, title, statement, source, tolerance, quantity, unit).
        bound: the bound it is held to (None: none).
        columns: one per engine (:func:`design_columns`).
        box: over the box (:func:`design_box`; None: no box).
        notes: sentences for report.md.
        details: numbers beside the verdict.
    """
    return Claim(
        **text._asdict(), paper_value=text.statement, bound=bound, columns=columns, box=box, notes=notes,
        details=details or {},
    )  # fmt: skip


# --------------------------------------------------------------------------- the claims


def claim_attractiveness(runs: DesignRuns) -> Claim:
    """The case's attractiveness condition, with the actuator limit: min(k phi(gamma delta), u_max) > h."""
    from smc_mujoco.theory.design import gain_check

    sc = runs.scenario
    check = gain_check(sc)
    statement = "min(k φ(γδ), u_max) > h: the torque the law gives at the set's edge exceeds the bound of Eq. 6"
    if check is None:
        col = Column.skipped("the scenario has no design case (A, B or C): the theory states no condition")
        vals: dict[str, Any] = {}
    else:
        torque = sc.k * check.h / check.k_needed if math.isfinite(check.k_needed) else 0.0  # k phi(gamma delta)
        give = min(torque, sc.u_max)
        ratio = check.h / give if give > 0 else math.inf
        vd_max, ad_max = sc.reference_bounds
        vals = {"h": check.h, "k": sc.k, "k_needed": check.k_needed, "u_max": sc.u_max, "edge_torque": torque,
                "condition": check.condition, "vd_max": vd_max, "ad_max": ad_max}  # fmt: skip
        col = Column.measured(ratio, 1.0 - ratio if math.isfinite(ratio) else -1.0, vals)
    return design_claim(
        ClaimText(1, "attractiveness", "Attractiveness condition with the actuator limit (Eq. 6 / 16)", statement,
        "Eq. 6, 16, App. A/B", "strict inequality; h over the whole box with the reference's max|v_d|, max|a_d|",
        "h / min(k φ(γδ), u_max): the bound over the torque the (saturated) law gives at the set's edge", ""), 1.0,
        {"design": col}, details=vals,
    )  # fmt: skip


def claim_invariance(runs: DesignRuns) -> Claim:
    """Every design set that holds e(0) holds the error at every integration step (and analytically, and proved)."""
    sc = runs.scenario
    inside, _ = _split_sets(sc)
    names = [st.name for st in inside]
    if not inside:
        why = "no design case" if case_sets(sc) is None else "e(0) lies in none of the design's sets"
        return design_claim(
            ClaimText(2, "invariance", "The design's sets that hold e(0) are invariant", "no set holds e(0)",
            "Eq. 7-12, 15-25",
            "-", "-", ""), 1.0, {lab: Column.skipped(why) for lab in runs.engines},
        )  # fmt: skip

    jump = _jump(sc)
    if jump:  # the run leaves the sets at the jump, which the theory does not claim they survive
        return design_claim(
            ClaimText(2, "invariance", f"{', '.join(names)} hold the error for all t (e(0) inside)",
            "not covered: " + jump,
            "Eq. 7-12, 15-25", "-", "-", ""), 1.0, {lab: Column.skipped(f"not covered: {jump}") for lab in
                                                     (*runs.engines, "analytic", "proof")},
        )  # fmt: skip

    def margins(stats: dict[str, np.ndarray]) -> np.ndarray:
        return np.minimum.reduce([st.stats_margin(stats) for st in inside])

    def fn(tr: Trajectory):
        st = _stats(tr)
        m = float(margins(st)[0])
        vals = {n: 1 - float(s.stats_margin(st)[0]) for n, s in zip(names, inside, strict=True)}
        vals |= {"max_abs_e1": float(st["max_abs_e1"][0]), "max_abs_e2": float(st["max_abs_e2"][0])}
        return 1 - m, m + EXIT_TOL, vals

    cols = design_columns(runs, fn)
    cols["analytic"] = _analytic_column(sc, runs.variant)
    cols["proof"] = _proof_column(sc, names, runs.variant)
    box = None
    if runs.box is not None:
        m = margins(_stats(runs.box.traj))
        box = design_box(runs, m + EXIT_TOL, 1 - m)
    return design_claim(
        ClaimText(2, "invariance", f"{', '.join(names)} hold the error for all t (e(0) inside)",
        f"{'; '.join(st.label for st in inside)} positively invariant", "Eq. 7-12, 15-25, 34",
        f"the closure at every integration step (exact per-step stats), up to {EXIT_TOL:g} of the half-width",
        "largest fraction of the sets' half-widths reached over every step", ""), 1.0, cols, box,
    )  # fmt: skip


def _jump(sc: Scenario) -> str:
    """Why the invariance of a reference that jumps (an ideal step) is not covered; "" for any other reference."""
    from smc_mujoco.errors import UsageError
    from smc_mujoco.servo.moves import PiecewiseReference
    from smc_mujoco.theory.move_enclosures import check_covered

    if not isinstance(sc.reference, PiecewiseReference):
        return ""
    try:
        check_covered(sc.reference)
    except UsageError as exc:
        return str(exc)
    return ""


def _analytic_column(sc: Scenario, variant=None) -> Column:
    from smc_mujoco.errors import UsageError
    from smc_mujoco.theory.invariance import check_invariance

    if variant is not None:
        return Column.skipped("not covered: the analytic check is of Eq. 26-30; the variant's extra state is not in it")
    try:
        rep = check_invariance(sc)
    except UsageError as exc:  # a reference the check cannot enclose (an ideal step): the reason, not a verdict
        return Column.skipped(f"not covered: {exc}")
    vals = {"k": rep.k, "k_critical": rep.k_critical, "k_bound": rep.k_bound, "worst_set": rep.worst.set_name,
            "worst_face": rep.worst.face, "worst_margin_N_m": rep.worst.worst_margin, "holds": rep.holds,
            **({"k_critical_why": rep.k_critical_why} if rep.k_critical_why else {})}  # fmt: skip
    if not math.isfinite(rep.k_critical):
        # no critical gain (an actuator limit, or a law whose face torque is not k phi): the worst face's torque
        # surplus over k decides, with the check's own verdict
        rel = rep.worst.rel_margin
        return Column.measured(1.0 - rel, rel if rep.holds else min(-1e-12, rel), vals)
    ratio = rep.k_critical / sc.k
    # the check's own verdict decides; the margin is the gain's surplus over the critical gain it found
    margin = 1 - ratio if rep.holds else min(-1e-12, 1 - ratio)
    return Column.measured(ratio, margin, vals)


def _proof_column(sc: Scenario, names: list[str], variant=None) -> Column:
    from smc_mujoco.errors import UsageError
    from smc_mujoco.theory.critical import ledger_proofs

    if variant is not None:
        return Column.skipped("not covered: the proof's model is Eq. 26-30; the variant's extra state is not in it")
    try:
        proved = ledger_proofs([sc]).get(sc.name, {})
    except UsageError as exc:
        return Column.skipped(f"no proof for this design: {exc}")
    found = {n: proved[n] for n in names if n in proved}
    if not found:
        return Column.skipped(f"no proof of {', '.join(names)} for this design")
    uncovered = [n for n in found if found[n]["verdict"] == "not covered"]
    if uncovered:
        return Column.skipped(f"not covered: {found[uncovered[0]].get('reason', '')}")
    order = ("falsified", "undecided", "proved")
    worst = min(found, key=lambda n: order.index(found[n]["verdict"]))
    w = found[worst]
    verdict = {"proved": "holds", "falsified": "fails", "undecided": "undecided"}[w["verdict"]]
    margin = None if w["verdict"] == "undecided" else float(w["margin"]) / sc.k
    return Column(w["verdict"], margin, verdict, {n: dict(p) for n, p in found.items()})


def claim_reaching(runs: DesignRuns) -> Claim:
    """Every design set that does not hold e(0) is reached and not left again; the time it takes."""
    from smc_mujoco.studies.ledger.measures import entry_and_stay

    sc = runs.scenario
    inside, outside = _split_sets(sc)
    if not outside:
        why = "no design case" if case_sets(sc) is None else "e(0) lies in every set of the design: nothing to reach"
        return design_claim(
            ClaimText(3, "reaching", "Reaching time into the design's sets", "every set holds e(0)", "Eq. 6, 13-16",
            "-", "-", "s"), sc.duration, {lab: Column.skipped(why) for lab in runs.engines},
        )  # fmt: skip
    names = [st.name for st in outside]

    def per_row(tr: Trajectory, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        times, ok = [], []
        for st in outside:
            t_in, stays = entry_and_stay(tr, rows, st)
            times.append(t_in)
            ok.append(stays)
        T = np.vstack(times)
        t = np.where(np.isnan(T).any(axis=0), np.inf, np.max(np.where(np.isnan(T), 0.0, T), axis=0))  # inf: never
        good = np.logical_and.reduce(ok)
        margin = np.where(good & np.isfinite(t), 1 - t / sc.duration, -1.0)
        return t, margin, dict(zip(names, times, strict=True))

    def fn(tr: Trajectory):
        t, m, each = per_row(tr, np.array([0]))
        return float(t[0]), float(m[0]), {f"t_{n}": float(v[0]) for n, v in each.items()} | {
            f"t_{st.name}": 0.0 for st in inside}

    cols = design_columns(runs, fn)
    box = None
    if runs.box is not None:
        rows = np.arange(len(runs.box.scenarios))
        t, m, _ = per_row(runs.box.traj, rows)
        box = design_box(runs, m, t)
    return design_claim(
        ClaimText(3, "reaching", f"{', '.join(names)} reached and not left again",
        "the sets are attractive and invariant",
        "Eq. 6, 13-16, 34", f"entry into the closure (up to {EXIT_TOL:g}) at a recorded sample and no recorded exit "
        "after it; the bound is the run's horizon", "the latest entry time over those sets", "s"), sc.duration,
        cols, box,
    )  # fmt: skip


def claim_periodic(runs: DesignRuns) -> Claim:
    """A smooth law settles on an orbit of the reference's period."""
    sc = runs.scenario
    P = runs.period
    why = None
    if sc.law == "sgn":
        why = "the sgn law slides: the theory claims no periodic orbit"
    elif P is None:
        why = "the reference is not periodic"
    elif sc.duration < 2 * P + 1.0:
        why = f"the horizon {sc.duration:g} s is shorter than 1 s + two periods ({2 * P:g} s)"

    def per(tr: Trajectory, rows: np.ndarray) -> np.ndarray:
        return periodicity(tr, rows, period=P)

    if why is not None:
        cols = {lab: Column.skipped(why) for lab in runs.engines}
        box = None
    else:
        def fn(tr: Trajectory):
            p = float(per(tr, np.array([0]))[0])
            return p, 1 - p / PERIODIC_RTOL if math.isfinite(p) else -1.0, {"period_s": P}

        cols = design_columns(runs, fn)
        box = None
        if runs.box is not None:
            p = per(runs.box.traj, np.arange(len(runs.box.scenarios)))
            box = design_box(runs, np.where(np.isfinite(p), 1 - p / PERIODIC_RTOL, -1.0), p)
    return design_claim(
        ClaimText(4, "periodic", "Periodic steady state with the reference's period",
        "the error settles on a periodic orbit",
        "Fig. 4 / 5 (ω-limit set)", f"max|e(t) - e(t - P)| over the last period ≤ {PERIODIC_RTOL:g} of the orbit's "
        "amplitude (e1 and e2)", "periodicity error over the last period / the orbit's amplitude", ""), PERIODIC_RTOL,
        cols, box,
    )  # fmt: skip


def claim_control_bound(runs: DesignRuns) -> Claim:
    """|u| stays within u_max (the actuator limit), or within k without one."""
    sc = runs.scenario
    bound = sc.u_max if math.isfinite(sc.u_max) else sc.k
    what = "u_max" if math.isfinite(sc.u_max) else "k (|u| ≤ k for every law)"

    def fn(tr: Trajectory):
        u = float(tr.stats["max_abs_u"][0])
        return u, 1 - u / bound, {"max_abs_u": u, "tail_max_abs_u": float(tr.stats["tail_max_abs_u"][0])}

    box = None
    if runs.box is not None:
        u = np.asarray(runs.box.traj.stats["max_abs_u"])
        box = design_box(runs, 1 - u / bound, u)
    notes = ()
    if math.isfinite(sc.u_max):  # the law's output is clipped to u_max: nothing about the design is tested
        notes = (f"Vacuous for the design: the controller clips u to u_max = {format_value(sc.u_max)} N m, so "
                 "this holds by construction; it checks the implementation (the clip in both engines).",)
    return design_claim(
        ClaimText(5, "control-bound", f"|u| ≤ {format_value(bound)} N m ({what})", f"|u(t)| ≤ {what}", "Eq. 2-5",
        "every step (exact per-step statistics)", "max|u| over every step", "N m"), bound, design_columns(runs, fn),
        box, notes,
    )  # fmt: skip


def claim_chattering(runs: DesignRuns) -> Claim:
    """TV(u)/T, the control's total variation per second: reported, the theory states no bound."""

    def fn(tr: Trajectory):
        tv = float(tr.stats["tv_u"][0]) / tr.duration
        return tv, 0.0, {"tv_u_per_s": tv}

    cols = {}
    for lab, col in design_columns(runs, fn).items():
        cols[lab] = col if col.verdict == "not run" else Column(col.value, None, "holds", col.values)
    return design_claim(
        ClaimText(6, "chattering", "Chattering: TV(u)/T", "smooth laws remove the chattering of sgn",
        "Eq. 3-5, Fig. 9",
        "reported for comparison between designs; no bound", "total variation of u over the run per second",
        "N m/s"), None, cols, notes=("No verdict: the theory bounds no total variation; compare designs by it.",),
    )  # fmt: skip


def claim_engines_agree(runs: DesignRuns) -> Claim:
    """MuJoCo (callback friction) is the ODE to rounding: max|Δe1| / max|e1| ≤ AGREE_RTOL."""
    col = Column.skipped(runs.not_run.get("mujoco/callback", "not requested"))
    if "ode" in runs.nominal and "mujoco/callback" in runs.nominal:
        a, b = runs.nominal["ode"], runs.nominal["mujoco/callback"]
        de1 = float(np.abs(b.e1 - a.e1).max())
        rel = de1 / max(float(np.abs(a.e1).max()), 1e-300)
        vals = {"max_abs_delta_e1": de1, "max_abs_delta_e2": float(np.abs(b.e2 - a.e2).max()),
                "max_abs_delta_u": float(np.abs(b.u - a.u).max())}  # fmt: skip
        col = Column.measured(rel, 1 - rel / AGREE_RTOL, vals)
    return design_claim(
        ClaimText(7, "engines-agree", "MuJoCo (callback friction) is the ODE to rounding",
        "both integrate Eq. 26 with RK4",
        "DESIGN.md", f"relative difference of e1 ≤ {AGREE_RTOL:g}", "max|e1_MuJoCo - e1_ODE| / max|e1_ODE|", ""),
        AGREE_RTOL, {"mujoco/callback": col},
    )  # fmt: skip


#: The design claims, in report order.
DESIGN_CLAIMS: tuple[Callable[[DesignRuns], Claim], ...] = (
    claim_attractiveness, claim_invariance, claim_reaching, claim_periodic, claim_control_bound, claim_chattering,
    claim_engines_agree,
)  # fmt: skip


def design_claims(runs: DesignRuns) -> list[Claim]:
    """Every claim of :data:`DESIGN_CLAIMS` evaluated on ``runs``."""
    return [evaluate(runs) for evaluate in DESIGN_CLAIMS]
