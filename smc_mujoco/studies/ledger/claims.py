"""The paper's ten claims, one evaluator each: ``Runs -> Claim``.

Columns: ``design``, ``analytic`` (:mod:`smc_mujoco.theory.invariance`), ``ode``, ``mujoco/callback``,
``mujoco/native`` (nominal plant), and the ODE over the ±20 % box. Each claim measures one quantity in
one unit against a bound in that unit; a column that could not run says ``not run`` and why. The
tolerances below are the tool's own (``docs/claims.md`` explains each), the paper's numbers come
from :mod:`smc_mujoco.printed`. To add a claim: write an evaluator and append it to :data:`CLAIMS`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import numpy as np

from smc_mujoco.files import format_value
from smc_mujoco.printed import FIG_E1_MAX, FIG_E2_MAX, PAPER_DESIGNS, TRACK_T, U_AFTER, U_BOUND
from smc_mujoco.servo.scenario import SCENARIOS
from smc_mujoco.sim.metrics import settling_time
from smc_mujoco.sim.trajectory import Trajectory
from smc_mujoco.studies.ledger import measures as ms
from smc_mujoco.studies.ledger.model import Claim, Column, box_summary, engine_columns
from smc_mujoco.studies.ledger.runs import FLAGGED_NAME, Runs
from smc_mujoco.studies.ledger.tolerances import H_RTOL, PERIODIC_RTOL, TRACK_FRAC, TRACK_READ_TOL
from smc_mujoco.theory.design import design_case
from smc_mujoco.theory.sets import EXIT_TOL

#: Claim 6: "driven to the origin": tail max |e1| below this fraction of Omega's e1 bound (at the default step).
ORIGIN_FRAC = 1e-3
#: Claim 8: TV(u)/T of C-1 must be below this fraction of B-1's (same engine, same plant).
TV_RATIO_MAX = 1e-2

_A = ("A-origin", "A-edge-pos", "A-edge-neg")
_B = ("B-1", "B-2", "B-3")


def _sci(x: float) -> str:
    """A printed bound as the paper writes it: 1.5e-4."""
    return f"{x:.1e}".replace("e-0", "e-")


def claim1_design(runs: Runs) -> Claim:
    """Claim 1: the design numbers h, k, γ, δ computed from the paper's data match the printed ones."""
    del runs  # the design needs no simulation
    rows, exact = {}, []
    for case in ("A", "B", "C"):
        d = design_case(case)
        p = d.paper
        row: dict[str, Any] = {"h": d.h, "k_bound": d.k_bound, "k": d.k}
        if "h" in p:
            row["h_rel_diff"] = abs(d.h - p["h"]) / p["h"]
        exact.append(d.k == p["k"])
        if math.isfinite(d.gamma):
            row["gamma"] = d.gamma
            row["gamma_rounded"] = round(d.gamma)
            exact.append(round(d.gamma) == p["gamma"])
        if math.isfinite(d.delta):
            row["delta"] = d.delta
            exact.append(abs(d.delta - p["delta"]) <= 1e-15)
        row["paper"] = p
        rows[case] = row
    rel = max(r["h_rel_diff"] for r in rows.values() if "h_rel_diff" in r)
    # k, γ and δ are checked for equality: any miss fails the column whatever h gives
    design = Column.measured(rel, 1 - rel / H_RTOL if all(exact) else -1.0, rows)
    return Claim(
        id=1, key="design", title="Design numbers h, k, γ, δ (Appendices A, B; Eq. 35)", source="App. A/B, Eq. 35",
        statement="A: h = 32.55, k = 42, γ = 141, δ = π/144; B: h = 44.15, k = 45; C: k = 57",
        paper_value={c: PAPER_DESIGNS[c] for c in ("A", "B", "C")},
        tolerance=f"h within {H_RTOL:.1%} (the paper rounds intermediate terms); k and γ equal after rounding; "
        "δ exact",
        quantity="largest |h computed - h printed| / h printed over cases A and B", unit="", bound=H_RTOL,
        columns={"design": design}, details=rows,
        notes=(f"h for case B is {rows['B']['h']:.4f} unrounded against the printed {PAPER_DESIGNS['B']['h']:g} "
               "(Appendix B rounds max|F| to 22.2 before adding).",),
    )  # fmt: skip


def claim2_delta_invariant(runs: Runs) -> Claim:
    """Claim 2: the A scenarios stay in Δδ at every integration step (exact per-step statistics)."""
    delta = ms.set_of(SCENARIOS["A-origin"], "Delta")

    def fn(tr: Trajectory):
        m = delta.stats_margin(ms.stats_of(tr, [runs.index(n) for n in _A]))
        return 1 - float(m.min()), float(m.min()) + EXIT_TOL, {n: 1 - float(x) for n, x in zip(_A, m, strict=True)}

    b = runs.box["A"]
    rows = ms.rows_of(b, _A)
    m = delta.stats_margin(ms.stats_of(b.traj, rows))
    return Claim(
        id=2, key="delta-invariant", title="A-* stay in Δδ for all t", source="Eq. 32",
        statement="Δδ = {|e1| < π/3600, |s| ≤ π/144} is positively invariant",
        paper_value="Δδ = {|e1| < π/3600, |s| ≤ π/144}",
        tolerance=f"the closure of Δδ at every integration step (exact per-step stats), up to {EXIT_TOL:g} of the "
        "half-width",
        quantity="largest of max|e1| / (π/3600) and max|s| / (π/144) over every step of the three A scenarios "
        "(fraction of Δδ's half-width)",
        unit="", bound=1.0, columns=engine_columns(runs, fn), box=box_summary(runs, b, rows, m + EXIT_TOL, 1 - m),
        notes=("A-edge-pos and A-edge-neg start exactly on Δδ's open face |e1| = π/3600 (value 1 at t = 0, margin "
               "0); the verdict is on the closure, and the start is reported, not hidden (`smc-mujoco simulate "
               "--scenario A-edge-pos --json` gives it as starts_on_boundary).",),
    )  # fmt: skip


def claim3_figure_maxima(runs: Runs) -> Claim:
    """Claim 3: A-origin's maxima of |e1| and |e2| against the ones Figs. 2b / 3b print."""
    i = runs.index("A-origin")

    def fn(tr: Trajectory):
        e1, e2 = float(tr.stats["max_abs_e1"][i]), float(tr.stats["max_abs_e2"][i])
        m = min(1 - e1 / FIG_E1_MAX, 1 - e2 / FIG_E2_MAX)
        return e1, m, {"max_abs_e1": e1, "max_abs_e2": e2, "ratio_e1": e1 / FIG_E1_MAX, "ratio_e2": e2 / FIG_E2_MAX}

    cols = engine_columns(runs, fn, fail_word="not reproduced")
    b = runs.box["A"]
    rows = b.rows("A-origin")
    e1, e2 = b.traj.stats["max_abs_e1"][rows], b.traj.stats["max_abs_e2"][rows]
    notes = ()
    if "ode" in runs.nominal:
        v = cols["ode"].values
        notes = (
            f"Not reproduced: the ODE gives max|e1| = {v['max_abs_e1']:.3g} rad ({v['ratio_e1']:.2f}x the printed "
            f"{_sci(FIG_E1_MAX)}) and max|e2| = {v['max_abs_e2']:.3g} rad/s ({v['ratio_e2']:.2f}x "
            f"{_sci(FIG_E2_MAX)}). The model is the paper's (Eq. 26-31, Table 1); nothing is tuned to match. "
            "Both stay far inside Δδ (claim 2).",
        )
    return Claim(
        id=3, key="fig2-3-maxima", title="A-origin: max |e1| ≤ 1.5e-4 rad, max |e2| ≤ 6.5e-3 rad/s",
        source="Fig. 2b / 3b",
        statement="the position error does not exceed 1.5e-4 rad, the velocity error 6.5e-3 rad/s",
        paper_value={"max_abs_e1": FIG_E1_MAX, "max_abs_e2": FIG_E2_MAX},
        tolerance="value ≤ the printed maximum (no tolerance: the figure states a bound)",
        quantity="max|e1| of A-origin (max|e2| against 6.5e-3 rad/s is in the column's values and in its margin)",
        unit="rad", bound=FIG_E1_MAX, columns=cols,
        box=box_summary(runs, b, rows, np.minimum(1 - e1 / FIG_E1_MAX, 1 - e2 / FIG_E2_MAX), e1, "not reproduced"),
        notes=notes,
    )  # fmt: skip


def claim4_limit_orbit(runs: Runs) -> Claim:
    """Claim 4: the A scenarios settle on one periodic orbit inside Δδ."""
    delta = ms.set_of(SCENARIOS["A-origin"], "Delta")

    def fn(tr: Trajectory):
        rows = [runs.index(n) for n in _A]
        per = ms.periodicity(tr, rows)
        m = np.minimum(1 - per / PERIODIC_RTOL, ms.last_period_margin(tr, rows, delta))
        # the three starts reach the same orbit: compare their last periods
        e = tr.e1[rows, -ms.period_samples(tr) :]
        spread = float(np.abs(e - e[0]).max() / max(np.abs(e[0]).max(), 1e-300))
        vals = {n: float(x) for n, x in zip(_A, per, strict=True)} | {"same_orbit_spread": spread}
        return float(per.max()), float(m.min()), vals

    b = runs.box["A"]
    rows = ms.rows_of(b, _A)
    per = ms.periodicity(b.traj, rows)
    m = np.minimum(1 - per / PERIODIC_RTOL, ms.last_period_margin(b.traj, rows, delta))
    return Claim(
        id=4, key="omega-limit-orbit", title="The error settles on a periodic orbit inside Δδ",
        source="Fig. 4 / 5", statement="the state reaches the ω-limit set, a limit cycle inside Δδ",
        paper_value="periodic, inside Δδ",
        tolerance=f"max|e(t) - e(t - 1 s)| over the last period ≤ {PERIODIC_RTOL:g} of the orbit's amplitude "
        "(e1 and e2), and the last period inside Δδ (else the margin is Δδ's, negative)",
        quantity="periodicity error: max|e(t) - e(t - 1 s)| over the last period / the orbit's amplitude, the "
        "larger of e1 and e2", unit="",
        bound=PERIODIC_RTOL, columns=engine_columns(runs, fn), box=box_summary(runs, b, rows, m, per),
    )  # fmt: skip


def claim5_theta_bounds(runs: Runs) -> Claim:
    """Claim 5: the B scenarios under sgn keep |s| ≤ |s(0)| and the Eq. 10 / Eq. 12 bounds."""

    def fn(tr: Trajectory):
        m, ratio, vals = ms.theta_margins(
            tr, [runs.index(n) for n in _B], [ms.set_of(SCENARIOS[n], "Theta") for n in _B]
        )
        return float(ratio.max()), float(m.min()), dict(zip(_B, vals, strict=True))

    b = runs.box["B"]
    rows = ms.rows_of(b, _B)
    m, ratio, _ = ms.theta_margins(b.traj, rows, [ms.set_of(SCENARIOS[b.scenarios[r].name], "Theta") for r in rows])
    return Claim(
        id=5, key="theta-bounds",
        title="Θ under sgn (k > h): |s| ≤ |s(0)|, sign kept until s = 0, Eq. 10 and Eq. 12 bounds",
        source="Eq. 7-12",
        statement="|s(t)| < |s(0)|; sgn(s) = sgn(s(0)) until s = 0; |e1| ≤ max(|e1(0)|, |s(0)|/λ); "
        "|e2| ≤ max(|e2(0)|, |s(0)|)",
        paper_value="Eq. 10, Eq. 12 from each e(0)",
        tolerance=f"bounds at every step (exact stats) up to {EXIT_TOL:g} relative (e(0) lies on them); |s| "
        "strictly decreasing at every recorded sample until s first reaches 0 (else margin -1)",
        quantity="largest of max|s| / |s(0)|, max|e1| / Eq. 10's bound and max|e2| / Eq. 12's bound over B-1..3",
        unit="", bound=1.0, columns=engine_columns(runs, fn), box=box_summary(runs, b, rows, m, ratio),
        notes=(
            "Eq. 12 as printed, max(|e2(0)|, |s(0)|), is not a bound on Θ (its corner has |e2| = |s0| + λ e1_max = "
            "1.75 for B-1, what Appendix B uses); the trajectories nevertheless respect it. Both are reported.",
            "The discrete sgn law crosses s = 0 by a chatter of order k dt / J (see chatter_after_reaching), so the "
            "one-sided Θ of Eq. 11 is left through its closed face s = 0 at the reaching time; the paper's "
            "(Filippov) solution slides on it. The analytic check confirms the sliding condition on both sides.",
        ),
    )  # fmt: skip


def claim6_omega_to_origin(runs: Runs) -> Claim:
    """Claim 6: the B scenarios stay in Ω and their error goes to the origin (shrinking with the step)."""
    om = ms.set_of(SCENARIOS["B-1"], "Omega")
    tol = ORIGIN_FRAC * om.e1_max

    def fn(tr: Trajectory):
        rows = [runs.index(n) for n in _B]
        mo = om.stats_margin(ms.stats_of(tr, rows)) + EXIT_TOL
        tail = tr.stats["tail_max_abs_e1"][rows]
        vals = {
            n: {"omega_margin": float(a), "tail_max_abs_e1": float(t)} for n, a, t in zip(_B, mo, tail, strict=True)
        }
        return float(tail.max()), float(np.minimum(mo, 1 - tail / tol).min()), vals

    b = runs.box["B"]
    rows = ms.rows_of(b, _B)
    mo = om.stats_margin(ms.stats_of(b.traj, rows)) + EXIT_TOL
    tail = b.traj.stats["tail_max_abs_e1"][rows]
    box = box_summary(runs, b, rows, np.minimum(mo, 1 - tail / tol), tail)
    st = runs.step_study
    ratios = [st[j].tail_max_abs_e1 / st[j + 1].tail_max_abs_e1 for j in range(len(st) - 1)]
    slope = float(np.polyfit(np.log([x.dt for x in st]), np.log([x.tail_max_abs_e1 for x in st]), 1)[0])
    pairs = ", ".join(f"{x.tail_max_abs_e1:.3g} at {x.dt:g} s" for x in st)
    notes = [
        f"B-1's tail max|e1| against the step h: {pairs} "
        f"(slope {slope:.2f} in log-log): the residual is the discrete sgn law's chatter, shrinking with h, "
        "not a limit set of the continuous system."
    ]
    if slope < 0.5:
        # the study runs in the ODE: its verdict goes to the box, which every report has
        box = dataclasses.replace(box, verdict="fails")
        notes.append("The tail error does not shrink with the step: the error is not driven to the origin.")
    return Claim(
        id=6, key="omega-to-origin", title="B-* stay in Ω and are driven to the origin", source="Eq. 34 / Fig. 7",
        statement="Ω = {|s| < 0.875, |e1| ≤ 0.035} is positively invariant and the error goes to the origin",
        paper_value="Ω = {|s| < 0.875, |e1| ≤ 0.035}; e → 0",
        tolerance=f"the closure of Ω at every step (else the margin is Ω's, negative); tail (t ≥ 1 s) max|e1| ≤ "
        f"{ORIGIN_FRAC:g} x 0.035 = {tol:.3g} rad, and shrinking with the step (step study)",
        quantity="tail (t ≥ 1 s) max|e1| over B-1..3", unit="rad", bound=tol,
        columns=engine_columns(runs, fn), box=box, notes=tuple(notes),
        details={"step_study": [dataclasses.asdict(x) for x in st], "halving_ratios": ratios, "loglog_slope": slope},
    )  # fmt: skip


def claim7_tracking_time(runs: Runs) -> Claim:
    """Claim 7: B-1 tracks the reference within about 0.12 s (Fig. 6)."""
    sc = SCENARIOS["B-1"]
    e1_tol = TRACK_FRAC * abs(sc.e0[0])
    e2_tol = TRACK_FRAC * abs(sc.e0[1] + sc.lam * sc.e0[0])
    limit = TRACK_T * (1 + TRACK_READ_TOL)
    i = runs.index("B-1")

    def fn(tr: Trajectory):
        t1, t2 = ms.tracking_times(tr, [i], e1_tol, e2_tol)
        t = float(np.maximum(t1, t2)[0])
        t2pct = float(max(settling_time(tr, 0.02 * abs(sc.e0[0]))[i], 0.0))
        return t, 1 - t / limit, {"t_e1": float(t1[0]), "t_e2": float(t2[0]), "t_e1_2pct": t2pct}

    b = runs.box["B"]
    rows = b.rows("B-1")
    t = np.maximum(*ms.tracking_times(b.traj, rows, e1_tol, e2_tol))
    return Claim(
        id=7, key="tracking-time", title="B-1 tracks the reference within about 0.12 s", source="Fig. 6",
        statement="position and velocity track the desired response after a period not exceeding 0.12 s",
        paper_value=TRACK_T,
        tolerance=f"tracking = |e1| ≤ {TRACK_FRAC:.0%} of |e1(0)| and |e2| ≤ {TRACK_FRAC:.0%} of |s(0)| from then "
        f"on (3 time constants of the sliding motion e1' = -λ e1); time ≤ 0.12 s + {TRACK_READ_TOL:.0%} "
        "(read off a figure)",
        quantity="tracking time of B-1", unit="s", bound=limit, columns=engine_columns(runs, fn),
        box=box_summary(runs, b, rows, np.where(np.isfinite(t), 1 - t / limit, -1.0), t),
        notes=("On s = 0 the error obeys e1' = -λ e1 whatever the plant, so the time is ln(1/0.05)/λ = 0.12 s "
               "after the reaching time; the reaching phase (a few ms) adds the rest.",),
    )  # fmt: skip


def claim8_no_chatter(runs: Runs) -> Claim:
    """Claim 8: C-1 (atan law) enters Δδ, stays, and its control varies far less than B-1's (sgn)."""
    delta = ms.set_of(SCENARIOS["C-1"], "Delta")
    i, j = runs.index("C-1"), runs.index("B-1")

    def fn(tr: Trajectory):
        t_in, stays = ms.entry_and_stay(tr, [i], delta)
        tv, tv_b = float(tr.stats["tv_u"][i] / tr.duration), float(tr.stats["tv_u"][j] / tr.duration)
        m = 1 - tv / (TV_RATIO_MAX * tv_b) if stays[0] else -1.0
        vals = {
            "first_entry": float(t_in[0]), "stays": bool(stays[0]),
            "tail_max_abs_e1": float(tr.stats["tail_max_abs_e1"][i]),
            "tail_max_abs_e1_B1": float(tr.stats["tail_max_abs_e1"][j]),
            "tv_per_s": tv, "tv_per_s_B1": tv_b, "bound": TV_RATIO_MAX * tv_b, "tv_ratio": tv / tv_b,
        }  # fmt: skip
        return tv, m, vals

    b, bb = runs.box["C"], runs.box["B"]
    rows, rows_b = b.rows("C-1"), bb.rows("B-1")  # the same plant order
    _, stays = ms.entry_and_stay(b.traj, rows, delta)
    tv, tv_b = b.traj.stats["tv_u"][rows] / b.traj.duration, bb.traj.stats["tv_u"][rows_b] / bb.traj.duration
    ode = runs.nominal.get("ode")
    return Claim(
        id=8, key="c1-delta-no-chatter", title="C-1 enters Δδ (not the origin), stays, and does not chatter",
        source="Eq. 35 / Fig. 8",
        statement="the atan law regulates the error to Δδ, not the origin, without chattering",
        paper_value="enters Δδ, stays; TV(u) ≪ B-1's",
        tolerance=f"first entry into the closure of Δδ recorded, no recorded exit after it (else margin -1); "
        f"TV(u)/T below {TV_RATIO_MAX:g} of B-1's (same engine, same plant: each column and box run has its own "
        "bound)",
        quantity="TV(u)/T of C-1, the control's total variation per second", unit="N m/s",
        bound=TV_RATIO_MAX * float(ode.stats["tv_u"][j] / ode.duration) if ode is not None else None,
        columns=engine_columns(runs, fn),
        box=box_summary(runs, b, rows, np.where(stays, 1 - tv / (TV_RATIO_MAX * tv_b), -1.0), tv),
    )  # fmt: skip


def claim9_control_bound(runs: Runs) -> Claim:
    """Claim 9: C-1's control stays within ±42 N m after 0.05 s (Fig. 9)."""
    i = runs.index("C-1")

    def fn(tr: Trajectory):
        u = float(np.abs(tr.u[i, tr.t >= U_AFTER - 1e-12]).max())
        return u, 1 - u / U_BOUND, {"max_abs_u_after": u, "max_abs_u": float(tr.stats["max_abs_u"][i])}

    b = runs.box["C"]
    rows = b.rows("C-1")
    u = b.traj.stats["tail_max_abs_u"][rows]  # the C batch's tail starts at 0.05 s
    exact = float(b.traj.stats["tail_max_abs_u"][b.nominal_row("C-1")])  # the box batch's nominal plant
    return Claim(
        id=9, key="c1-control-bound", title="C-1: |u| ≤ 42 N m after 0.05 s", source="Fig. 9",
        statement="the control lies between ±42 N m after a time not exceeding 0.05 s", paper_value=U_BOUND,
        tolerance="max |u| over t ≥ 0.05 s ≤ 42 N m (box: exact over every step; engine columns: every recorded "
        "sample, 1e-4 s apart)",
        quantity="max|u| of C-1 over t ≥ 0.05 s", unit="N m", bound=U_BOUND, columns=engine_columns(runs, fn),
        box=box_summary(runs, b, rows, 1 - u / U_BOUND, u), details={"ode_nominal_exact": exact},
    )  # fmt: skip


def claim10_gain_bound(runs: Runs) -> Claim:
    """Claim 10: the Eq. 16 gain bound is sufficient; the design flags gains below it, the analytic check agrees."""
    g, bound = runs.gain_study, runs.gain_study.bound
    flagged = next(s for s in runs.scenarios if s.name == FLAGGED_NAME)
    inv_paper, inv_low = runs.invariance["A-origin"], runs.invariance[FLAGGED_NAME]
    d = design_case("A")
    flags_ok = all(r.flagged == (r.k < bound) for r in g.study) and d.attractive
    analytic_ok = inv_paper.holds and all(r.analytic_holds == (r.k > inv_paper.k_critical) for r in g.study)
    k_crit, w = inv_paper.k_critical, inv_low.worst
    cols = {
        # the flags are checked for equality: no margin unless one is wrong
        "design": Column(bound, None if flags_ok else -1.0, "holds" if flags_ok else "fails", {
            "h": d.h, "gamma": d.gamma, "delta": d.delta, "paper_k": d.k, "paper_k_attractive": d.attractive,
            "flagged_k": flagged.k, "flagged_k_attractive": bool(flagged.k > bound)}),
        "analytic": Column.measured(k_crit, 1 - k_crit / bound if analytic_ok else -1.0, {
            "k_critical": k_crit, "paper_k_holds": inv_paper.holds,
            "paper_k_worst_margin": inv_paper.worst.worst_margin, "flagged_k_holds": inv_low.holds,
            "flagged_k_worst_margin": w.worst_margin,
            "flagged_k_worst_where": {"set": w.set_name, "face": w.face, "e1": w.e1, "e2": w.e2, "t": w.t,
                                      "vertex": w.vertex}}),
    }  # fmt: skip
    delta, i = ms.set_of(SCENARIOS["A-origin"], "Delta"), runs.index(FLAGGED_NAME)
    flagged_runs = {
        lab: {"k": flagged.k, "delta_value": 1 - float(delta.stats_margin(ms.stats_of(tr, [i]))[0]),
              "max_abs_e1": float(tr.stats["max_abs_e1"][i])}
        for lab, tr in runs.nominal.items()
    }  # fmt: skip
    lo = [r for r in g.study if r.fraction_in_delta < 1]
    note = (
        f"Eq. 16 bound {format_value(bound)} N m; the analytic check needs only k > {format_value(k_crit)} N m on "
        f"the box (the bound adds up worst cases that do not occur together). Flagged design k = {flagged.k:g}: "
        f"analytic check {'passes' if inv_low.holds else 'fails'}; "
        + (f"simulated runs leave Δδ from k = {max(r.k for r in lo):g} down." if lo
           else "every simulated run of the study stays in Δδ.")
        + " A flagged design need not leave Δδ (the bound is sufficient, not necessary): the nominal runs of the "
        "flagged design are in details.flagged_runs."
    )  # fmt: skip
    return Claim(
        id=10, key="eq16-gain-bound",
        title="k > π h / (2 atan(γ δ)) makes Γ attractive; below it the tool flags it",
        source="Eq. 16-18", statement="Γ = {|s| < δ} is attractive when k > π h / (2 atan(γ δ))",
        paper_value=bound,
        tolerance="design flagged (Design.attractive False) for every k below the bound; the analytic check passes "
        "for the paper's k = 42, fails below the gain it finds necessary, and that gain does not exceed the bound",
        quantity="k_critical: the smallest gain for which the analytic check's conditions hold on every face over "
        "the box (the Eq. 16 bound is sufficient when k_critical ≤ the bound)",
        unit="N m", bound=bound, columns=cols, details=dataclasses.asdict(g) | {"flagged_runs": flagged_runs},
        notes=(note,),
    )  # fmt: skip


#: The evaluators in claim order.
CLAIMS: tuple[Callable[[Runs], Claim], ...] = (
    claim1_design, claim2_delta_invariant, claim3_figure_maxima, claim4_limit_orbit, claim5_theta_bounds,
    claim6_omega_to_origin, claim7_tracking_time, claim8_no_chatter, claim9_control_bound, claim10_gain_bound,
)  # fmt: skip
