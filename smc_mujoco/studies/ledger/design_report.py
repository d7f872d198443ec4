"""A design's ledger as report.json content (:func:`design_report`) and as report.md
(:func:`format_design_markdown`).
"""

from __future__ import annotations

from typing import Any

from smc_mujoco.files import format_value, jsonable
from smc_mujoco.studies.ledger.design_claims import design_claims
from smc_mujoco.studies.ledger.design_runs import DESIGN_ENGINES, DesignRuns
from smc_mujoco.theory.sets import case_sets


def design_report(runs: DesignRuns, *, source: str = "", searches: dict[Any, Any] | None = None,
                  search_why: str = "no box search was requested",
                  identified: dict[str, Any] | None = None,
                  baseline: dict[str, Any] | None = None, extra: tuple[Any, ...] = ()) -> dict[str, Any]:  # fmt: skip
    """The report.json content of a design's ledger.

    Args:
        runs: the design's simulations.
        source: the experiment file it came from (for the report's header).
        searches: claim id -> its box search (:func:`smc_mujoco.studies.ledger.search.search_boxes` with
            ``DESIGN_CLAIMS``); None: none ran.
        search_why: why no search ran, for the claims without one.
        identified: the experiment's [identified] table (logs, model, heldout_mae, folds) when its plant was
            identified from measured logs; None otherwise.
        baseline: the baseline beside the design
            (:func:`smc_mujoco.studies.ledger.design_baseline.baseline_report`); None: none was asked for.
        extra: more claim evaluators after the design's (the [metrics] bounds,
            :func:`smc_mujoco.studies.ledger.servo_claims.servo_claims`).
    """
    from smc_mujoco.files import versions
    from smc_mujoco.studies.ledger.search import with_search

    sc = runs.scenario
    claims = []
    for c in [*design_claims(runs), *(evaluate(runs) for evaluate in extra)]:
        d = with_search(c, (searches or {}).get(c.id), search_why).as_dict()
        d["paper_short"] = ""  # the paper's short texts belong to its own ten claims
        claims.append(d)
    counts = {v: sum(1 for c in claims if c["verdict"] == v) for v in ("holds", "fails", "not reproduced", "not run")}
    cs = case_sets(sc)
    return jsonable({
        "schema_version": 1, "tool": "smc-mujoco check", "source": source, "provenance": versions(),
        "design": {
            "name": sc.name, "case": sc.case, "law": sc.law, "k": sc.k, "gamma": sc.gamma if sc.law != "sgn" else None,
            "lambda": sc.lam, "e0": list(sc.e0), "u_max": sc.u_max, "sample_rate": sc.sample_rate,
            "discretization": sc.discretization,
            "plant": sc.plant.as_dict(), "reference": sc.reference.kind, "reference_bounds": list(sc.reference_bounds),
            "box": {"rel": sc.box.rel, "names": list(sc.box.names),
                    "ranges": {n: [lo, hi] for n, lo, hi in sc.box.ranges}},
            "sets": [] if cs is None else [{"name": st.name, "label": st.label} for st in cs.sets],
            "h": None if cs is None else cs.design.h, "identified": identified,
        },
        "settings": runs.settings,
        "engines": {lab: "run" if lab in runs.nominal else f"not run: {runs.not_run.get(lab, '')}"
                    for lab in runs.engines},
        "claims": claims, "summary": counts, "timings_s": runs.timings,
    } | ({"baseline": baseline} if baseline is not None else {}))  # fmt: skip


def format_design_markdown(report: dict[str, Any]) -> str:
    """report.md of a design's ledger: the table, then each claim with its columns, box and notes.

    Args:
        report: the content of report.json (:func:`design_report`).
    """
    from smc_mujoco.studies.ledger.report import (
        margin_cell,
        search_sentence,
        unit_label,
        with_unit,
        worst_from,
    )

    d, st = report["design"], report["settings"]
    out = [
        f"# Design ledger: {d['name']}",
        "",
        f"Case {d['case'] or 'none'}, {d['law']} law, k = {format_value(d['k'])} N m"
        + (f", γ = {format_value(d['gamma'])} s/rad" if d["gamma"] is not None else "")
        + f", λ = {format_value(d['lambda'])} 1/s, u_max = {format_value(d['u_max'])} N m, e(0) = {d['e0']}; "
        f"reference {d['reference']} (max|v_d| = {format_value(d['reference_bounds'][0])} rad/s, "
        f"max|a_d| = {format_value(d['reference_bounds'][1])} rad/s²); plant {format_value(d['plant'])}.",
        "",
        *_identified_lines(d.get("identified")),
        f"Runs: {st['duration_s']:g} s, dt = {st['dt_s']:.3g} s; box: {st['n_vertices']} vertices + "
        f"{st['n_samples']} samples (seed {st['seed']}), ODE. Source: {report['source'] or '-'}.",
        *([f"MuJoCo's controller: {st['controller']}; the ODE column is the Python law.", ""]
          if st.get("controller") else [""]),
        "| # | claim | unit | bound | ODE | MuJoCo callback | box (ODE): holds, worst | margin | verdict |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for c in report["claims"]:
        u, box = c["unit"], c["box"]
        btxt = (f"{box['fraction_holds']:.0%} of {box['n_runs']}, {with_unit(box['worst_value'], u)} "
                f"({worst_from(box)})" if box else "—")  # fmt: skip
        cell = {lab: c["columns"].get(lab) for lab in DESIGN_ENGINES}
        txt = {}
        for lab, col in cell.items():
            txt[lab] = "—" if col is None else "not run" if col.get("why") else with_unit(col["value"], u)
        bound = "—" if c["bound"] is None else f"≤ {with_unit(c['bound'], u)}"
        row = [str(c["id"]), c["title"], unit_label(u), bound, txt["ode"], txt["mujoco/callback"], btxt,
               margin_cell(c), f"**{c['verdict']}**"]  # fmt: skip
        out.append("| " + " | ".join(x.replace("|", "\\|") for x in row) + " |")
    out.append("")
    for c in report["claims"]:
        u = c["unit"]
        out += [f"## {c['id']}. {c['title']} ({c['source']})", "", f"Statement: {c['paper']}.", "",
                f"Tolerance: {c['tolerance']}. Quantity: {c['quantity']} ({u or 'dimensionless'}).", ""]  # fmt: skip
        for lab, col in c["columns"].items():
            extra = f" — {col['why']}" if col.get("why") else ""
            vals = "; ".join(f"{k}: {format_value(v)}" for k, v in (col.get("values") or {}).items()
                             if not isinstance(v, dict))  # fmt: skip
            out.append(f"- **{lab}**: {with_unit(col['value'], u)}, {col['verdict']}{extra}"
                       + (f" ({vals})" if vals else ""))  # fmt: skip
        if c["box"]:
            b = c["box"]
            out.append(f"- **box (ODE)**: {b['fraction_holds']:.1%} of {b['n_runs']} runs hold; worst "
                       f"{b['worst_kind']} {b['worst_index']}: value {with_unit(b['worst_value'], u)}, margin "
                       f"{format_value(b['worst_margin'])}, plant {format_value(b['worst_plant'])}. "
                       f"{search_sentence(b)}")  # fmt: skip
        out += [f"- {n}" for n in c["notes"]]
        out.append("")
    from smc_mujoco.studies.discretization import sampled_markdown

    out += sampled_markdown(report.get("sampled"))
    out.append(", ".join(f"{n} {v}" for v, n in report["summary"].items() if n))
    out.append("")
    from smc_mujoco.studies.ledger.baseline_table import baseline_markdown

    out += baseline_markdown(report.get("baseline"))
    return "\n".join(out)


def _identified_lines(ident: dict[str, Any] | None) -> list[str]:
    """The header's sentence on where an identified plant came from (none for a plant given by hand)."""
    if not ident:
        return []
    return [
        f"Identified plant: from the measured logs {ident['logs']} by smc-mujoco identify, friction of the "
        f"{ident['model']} fit (held-out MAE {format_value(ident['heldout_mae'])} rad), box from the spread over "
        f"{ident['folds']} folds.",
        "",
    ]
