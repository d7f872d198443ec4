"""The paper's report.md sections after the claims: claim 3's readings, the engines' agreement, the analytic
invariance check (:func:`smc_mujoco.studies.ledger.report.format_markdown` appends them)."""

from __future__ import annotations

from typing import Any

from smc_mujoco.files import format_value as _fmt


def set_symbols() -> dict[str, str]:
    """Set name -> the paper's symbol (Theta -> Θ, Gamma -> Γ, Delta -> Δδ, Omega -> Ω), from the sets' labels."""
    from smc_mujoco.servo.scenario import SCENARIOS
    from smc_mujoco.theory.sets import sets_for

    return {st.name: st.label.split(" = ")[0] for sc in ("B-1", "C-1") for st in sets_for(SCENARIOS[sc])}


def readings_section(report: dict[str, Any]) -> list[str]:
    """Claim 3's readings section, when the run has one."""
    out: list[str] = []
    if report.get("readings"):
        from smc_mujoco.studies.readings import ReadingRow, ReadingsStudy

        r = report["readings"]
        rows = tuple(ReadingRow(**w) for w in r["rows"])
        study = ReadingsStudy(rows, r["engine_max_abs_e1"], r["engine_max_abs_e2"], r["verdict"], r["seconds"])
        out += ["## Claim 3 readings (each plausible reading of the paper, run once in the ODE)", "", study.markdown()]
    return out


def agreement_section(report: dict[str, Any]) -> list[str]:
    """The engine agreement section, when MuJoCo columns ran."""
    out: list[str] = []
    if report["engine_agreement"]:
        out += ["## Engine agreement (relative difference of max|e1| against the ODE)", ""]
        for lab, per in report["engine_agreement"].items():
            out.append(f"- {lab}: " + ", ".join(f"{n} {_fmt(v['max_abs_e1_rel_diff'])}" for n, v in per.items()))
        out.append("")
    return out


def _k_needed(r: dict[str, Any]) -> str:
    """The invariance table's critical gain: the number, or ``none`` with its reason."""
    return _fmt(r["k_critical"]) if "k_critical_why" not in r else f"none ({r['k_critical_why']})"


def invariance_section(report: dict[str, Any]) -> list[str]:
    """The analytic invariance check's table."""
    sym = set_symbols()
    out: list[str] = []
    out += ["## Analytic invariance check (Lyapunov conditions on the sets' faces)", ""]
    out.append(
        "| design | k (N m) | holds | k needed (N m) | paper's bound (N m) | worst face | torque surplus (N m) "
        "| at (e1, e2, t, vertex) |"
    )
    out.append("|---|---|---|---|---|---|---|---|")
    for name, r in report["invariance"].items():
        w = r["worst"]
        out.append(
            f"| {name} | {_fmt(r['k'])} | {_fmt(r['holds'])} | {_k_needed(r)} | {_fmt(r['k_bound'])} | "
            f"{sym.get(w['set'], w['set'])} {w['face']} | {_fmt(w['margin_N_m'])} | "
            f"({_fmt(w['e1'])}, {_fmt(w['e2'])}, {_fmt(w['t'])}, {w['vertex']}) |"
        )
    out.append("")
    return out
