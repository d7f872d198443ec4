"""The ledger as report.json content (:func:`ledger`), as Markdown (:func:`format_markdown`) and as a
terminal table (:func:`format_table`); :func:`write_report` writes the files.

``docs/report-schema.json`` describes report.json, ``docs/claims.md`` each check.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from smc_mujoco.outputs.files import format_value, jsonable
from smc_mujoco.printed import PAPER_FIGURES, PAPER_TITLE
from smc_mujoco.studies.ledger.claims import evaluate
from smc_mujoco.studies.ledger.model import ENGINE_LABELS, VERDICTS
from smc_mujoco.studies.ledger.runs import Runs

SCHEMA_VERSION = 1


def ledger(runs: Runs) -> dict[str, Any]:
    """The report.json content: settings, provenance, the ten claims, engine agreement, invariance checks.

    Args:
        runs: the simulations (see :func:`smc_mujoco.studies.ledger.runs.collect_runs`).

    Returns:
        a dict of plain JSON values (strict: no NaN or infinity).
    """
    from smc_mujoco.outputs.files import versions

    claims = [c.as_dict() for c in evaluate(runs)]
    agreement = {}
    if "ode" in runs.nominal:
        ode = runs.nominal["ode"]
        for lab in ENGINE_LABELS[1:]:
            if lab in runs.nominal:
                tr = runs.nominal[lab]
                per = {}
                for i, sc in enumerate(runs.scenarios):
                    a, b = float(ode.stats["max_abs_e1"][i]), float(tr.stats["max_abs_e1"][i])
                    ta, tb = float(ode.stats["tail_max_abs_e1"][i]), float(tr.stats["tail_max_abs_e1"][i])
                    per[sc.name] = {
                        "max_abs_e1_rel_diff": abs(b - a) / a,
                        "tail_max_abs_e1_rel_diff": abs(tb - ta) / ta,
                    }
                agreement[lab] = per
    inv = {
        name: {
            "holds": r.holds, "k": r.k, "k_critical": r.k_critical, "k_bound": r.k_bound,
            "worst": {"set": r.worst.set_name, "face": r.worst.face, "margin_N_m": r.worst.worst_margin,
                      "rel_margin": r.worst.rel_margin, "e1": r.worst.e1, "e2": r.worst.e2, "t": r.worst.t,
                      "vertex": r.worst.vertex, "plant": r.worst.plant},
            "n_plants": r.n_plants, "n_phase": r.n_phase, "n_points": r.n_points,
        }
        for name, r in runs.invariance.items()
    }  # fmt: skip
    counts = {v: sum(1 for c in claims if c["verdict"] == v) for v in VERDICTS}
    return jsonable(
        {
            "schema_version": SCHEMA_VERSION,
            "tool": "smc-mujoco",
            "paper": PAPER_TITLE,
            "provenance": versions(),
            "settings": runs.settings,
            "engines": {
                lab: ("run" if lab in runs.nominal else f"not run: {runs.not_run.get(lab, 'not requested')}")
                for lab in ENGINE_LABELS
            },
            "scenarios": [
                {
                    "name": sc.name,
                    "case": sc.case,
                    "law": sc.law,
                    "k": sc.k,
                    "gamma": sc.gamma if sc.law != "sgn" else None,
                    "e0": list(sc.e0),
                    "figures": PAPER_FIGURES.get(sc.name, ""),
                }
                for sc in runs.scenarios
            ],  # fmt: skip
            "claims": claims,
            "summary": counts,
            "engine_agreement": agreement,
            "invariance": inv,
            "timings_s": runs.timings,
        }
    )


_fmt = format_value


_SHORT = {"holds": "holds", "fails": "FAILS", "not reproduced": "NOT REPRODUCED", "not run": "not run", "n/a": "n/a"}


def _cell(col: dict[str, Any] | None) -> str:
    if col is None:
        return "-"
    if col["verdict"] in ("not run",):
        return "not run"
    return f"{_fmt(col['value'])} ({_SHORT[col['verdict']]})"


def _first_cell(c: dict[str, Any]) -> str:
    col = c["columns"].get("design") or c["columns"].get("analytic")
    return _cell(col) if col else "-"


def format_table(report: dict[str, Any]) -> str:
    """The ledger as a fixed-width table for a terminal (values with their verdicts, box = ODE over the box).

    Args:
        report: the content of report.json.
    """
    heads = ["#", "claim", "paper", "design/analytic", "ode", "mujoco/callback", "mujoco/native", "box", "verdict"]
    rows = []
    for c in report["claims"]:
        box = c["box"]
        btxt = f"{box['fraction_holds']:.0%} of {box['n_runs']}" if box else "-"
        cells = [_cell(c["columns"].get(lab)) for lab in ENGINE_LABELS]
        rows.append([str(c["id"]), c["key"], c["paper_short"], _first_cell(c), *cells, btxt, c["verdict"]])
    widths = [max(len(h), *(len(r[k]) for r in rows)) for k, h in enumerate(heads)]
    widths = [min(w, 26) for w in widths]
    line = "  ".join(h.ljust(w) for h, w in zip(heads, widths, strict=True))
    out = [line, "-" * len(line)]
    for r in rows:
        out.append("  ".join(x[:w].ljust(w) for x, w in zip(r, widths, strict=True)))
    out.append("-" * len(line))
    out.append(", ".join(f"{n} {v}" for v, n in report["summary"].items() if n))
    return "\n".join(out)


def _md(text: str) -> str:
    """A Markdown table cell: a literal | would end the cell."""
    return text.replace("|", "\\|")


def format_markdown(report: dict[str, Any]) -> str:
    """report.md: the ledger table, then each claim's statement, tolerance, numbers and notes.

    Args:
        report: the content of report.json.
    """
    out = [
        "# Claims ledger",
        "",
        f"Paper: *{report['paper']}*. Generated by smc-mujoco {report['provenance'].get('smc_mujoco', '?')} "
        f"(numpy {report['provenance'].get('numpy', '?')}, numba {report['provenance'].get('numba', '?')}, "
        f"mujoco {report['provenance'].get('mujoco', '?')}).",
        "",
        f"Nominal runs: {report['settings']['duration_nominal_s']:g} s, "
        f"dt = {report['settings']['dt_nominal_s']:.3g} s. "
        f"Box: ±{report['settings']['box_rel']:.0%} on {', '.join(report['settings']['box_parameters'])}, "
        f"{report['settings']['n_vertices']} vertices + {report['settings']['n_samples']} samples (seed "
        f"{report['settings']['seed']}), ODE, {report['settings']['duration_box_s']:g} s.",
        "",
        "| # | claim | paper | design / analytic | ODE | MuJoCo callback | MuJoCo native | box (ODE): holds, worst "
        "| verdict | margin |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for c in report["claims"]:
        cells = [_first_cell(c), *(_cell(c["columns"].get(lab)) for lab in ENGINE_LABELS)]
        box = c["box"]
        btxt = f"{box['fraction_holds']:.0%} of {box['n_runs']}, {_fmt(box['worst_value'])}" if box else "-"
        out.append(
            "| "
            + " | ".join(_md(x) for x in [str(c["id"]), c["title"], f"{c['source']}: {c['paper_short']}", *cells, btxt])
            + f" | **{c['verdict']}** | {_fmt(c['margin'])} |"
        )
    out += ["", "Verdicts: holds / fails / not reproduced (a figure's number the model does not give) / not run.", ""]
    for c in report["claims"]:
        out += [
            f"## {c['id']}. {c['title']} ({c['source']})",
            "",
            f"Paper: {c['paper']}.",
            "",
            f"Tolerance: {c['tolerance']}.",
            "",
        ]
        out.append(f"Margin: {c['quantity']}.")
        out.append("")
        for lab, col in c["columns"].items():
            extra = f" — {col['why']}" if col.get("why") else ""
            vals = col.get("values") or {}
            vtxt = "; ".join(f"{k}: {_fmt(v)}" for k, v in vals.items() if not isinstance(v, dict))
            out.append(f"- **{lab}**: {_fmt(col['value'])}, {col['verdict']}{extra}" + (f" ({vtxt})" if vtxt else ""))
        if c["box"]:
            b = c["box"]
            out.append(
                f"- **box (ODE)**: {b['fraction_holds']:.1%} of {b['n_runs']} runs hold; worst {b['worst_scenario']} "
                f"({b['worst_kind']} {b['worst_index']}): value {_fmt(b['worst_value'])}, "
                f"margin {_fmt(b['worst_margin'])}, "
                f"plant {_fmt(b['worst_plant'])}"
            )
        for n in c["notes"]:
            out.append(f"- {n}")
        study = c["details"].get("study") if isinstance(c["details"], dict) else None
        if study:
            out += [
                "",
                "| k (N m) | k / bound | flagged | analytic check | runs in Delta | worst run |",
                "|---|---|---|---|---|---|",
            ]
            for r in study:
                out.append(
                    f"| {_fmt(r['k'])} | {r['k_over_bound']:.2f} | {_fmt(r['flagged'])} | "
                    f"{'passes' if r['analytic_holds'] else 'fails'} | {r['fraction_in_delta']:.0%} of {r['runs']} | "
                    f"{r['worst_run']} |"
                )
        out.append("")
    if report["engine_agreement"]:
        out += ["## Engine agreement (relative difference of max|e1| against the ODE)", ""]
        for lab, per in report["engine_agreement"].items():
            out.append(f"- {lab}: " + ", ".join(f"{n} {_fmt(v['max_abs_e1_rel_diff'])}" for n, v in per.items()))
        out.append("")
    out += ["## Analytic invariance check (Lyapunov conditions on the sets' faces)", ""]
    out.append(
        "| design | k | holds | k needed | paper's bound | worst face | torque surplus (N m) | at (e1, e2, t, vertex) |"
    )
    out.append("|---|---|---|---|---|---|---|---|")
    for name, r in report["invariance"].items():
        w = r["worst"]
        out.append(
            f"| {name} | {_fmt(r['k'])} | {_fmt(r['holds'])} | {_fmt(r['k_critical'])} | {_fmt(r['k_bound'])} | "
            f"{w['set']} {w['face']} | {_fmt(w['margin_N_m'])} | "
            f"({_fmt(w['e1'])}, {_fmt(w['e2'])}, {_fmt(w['t'])}, {w['vertex']}) |"
        )
    out.append("")
    return "\n".join(out)


def write_report(out_dir: str | os.PathLike[str], report: dict[str, Any]) -> tuple[Path, Path]:
    """Write ``report.json`` and ``report.md`` into ``out_dir`` atomically.

    Args:
        out_dir: the folder (created if missing).
        report: the content of report.json (see :func:`ledger`).

    Returns:
        the paths of report.json and report.md.
    """
    import json

    from smc_mujoco.outputs.files import ensure_dir, write_text

    d = ensure_dir(out_dir)
    pj = write_text(Path(d) / "report.json", json.dumps(report, indent=2, allow_nan=False) + "\n")
    pm = write_text(Path(d) / "report.md", format_markdown(report))
    return pj, pm
