"""The ledger as report.json content (:func:`ledger`), as Markdown (:func:`format_markdown`) and as a
terminal table (:func:`format_table`); :func:`write_report` writes the files.

``docs/report-schema.json`` describes report.json, ``docs/claims.md`` each check.
"""

from __future__ import annotations

import os
import textwrap
from pathlib import Path
from typing import Any

from smc_mujoco.files import format_value, jsonable
from smc_mujoco.printed import PAPER_FIGURES, PAPER_TITLE
from smc_mujoco.studies.ledger.claims import CLAIMS
from smc_mujoco.studies.ledger.model import ENGINE_LABELS, VERDICTS, box_search_of
from smc_mujoco.studies.ledger.proofs import with_proofs
from smc_mujoco.studies.ledger.report_sections import agreement_section, invariance_section, readings_section
from smc_mujoco.studies.ledger.runs import Runs
from smc_mujoco.studies.ledger.search import with_search

SCHEMA_VERSION = 2


def ledger(runs: Runs) -> dict[str, Any]:
    """The report.json content: settings, provenance, the ten claims, engine agreement, invariance checks.

    Args:
        runs: the simulations (see :func:`smc_mujoco.studies.ledger.runs.collect_runs`).

    Returns:
        a dict of plain JSON values (strict: no NaN or infinity).
    """
    from smc_mujoco.files import versions

    claims = []
    for evaluate in CLAIMS:
        claim = with_proofs(evaluate(runs), runs.proofs)
        claims.append(with_search(claim, runs.box_search.get(claim.id), runs.box_search_why).as_dict())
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
            **({"k_critical_why": r.k_critical_why} if r.k_critical_why else {}),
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
            "proofs": None
            if runs.proofs is None
            else {
                "sets": runs.proofs.sets,
                "critical_gain": runs.proofs.bracket.as_dict(),
                "convention": "Eq. 27, sgn(0) = 0 at v = 0; continuous-time control",
            },
            "readings": None if runs.proofs is None or runs.proofs.readings is None else runs.proofs.readings.as_dict(),
            "timings_s": runs.timings,
        }
    )


_fmt = format_value

#: The terminal table's width limit, characters.
TABLE_WIDTH = 100
_LOUD = {"fails": "FAILS", "not reproduced": "NOT REPRODUCED"}


def with_unit(v: Any, unit: str) -> str:
    return f"{_fmt(v)} {unit}" if unit and v is not None else _fmt(v)


def unit_label(unit: str) -> str:
    """The unit column's text: the claim's unit, or ``1`` (SI's unit of a dimensionless quantity) for a ratio."""
    return unit or "1"


def percent_text(x: float | None) -> str:
    return "-" if x is None else f"{x:.1f} %"


def margin_cell(c: dict[str, Any], *, short: bool = False) -> str:
    """A claim's margin in percent, said as such where its value is its bound exactly: a run that starts on a
    set's face (claim 2's edge starts) or a ratio that is 1 by definition at t = 0 (claim 5's max|s| / |s(0)|),
    not a margin that rounds to 0 %. ``short``: the terminal table's form (``= bound``)."""
    on = c.get("bound") is not None and c.get("value") is not None and c["value"] == c["bound"]
    if on:
        return "= bound" if short else f"{percent_text(c['margin_pct'])} (value = bound)"
    return percent_text(c["margin_pct"])


def _mujoco_agreement(c: dict[str, Any]) -> str:
    """Whether both MuJoCo columns give the ODE's verdict: same / differs / not run; - without engine columns."""
    cols = c["columns"]
    if "ode" not in cols:
        return "-"
    mj = [cols[lab]["verdict"] for lab in ENGINE_LABELS[1:] if lab in cols and cols[lab]["verdict"] != "not run"]
    if not mj:
        return "not run"
    return "same" if all(v == cols["ode"]["verdict"] for v in mj) else "differs"


def box_cell(c: dict[str, Any]) -> str:
    b = c["box"]
    return f"{b['fraction_holds']:.0%} of {b['n_runs']}" if b else "-"


def worst_from(box: dict[str, Any] | None) -> str:
    """Where the box's worst plant came from: ``vertex`` / ``sample`` (sampling) or ``search``; ``(no search)``
    appended when the box was not searched; ``-`` without a box."""
    if not box:
        return "-"
    return box["worst_kind"] if box_search_of(box) else f"{box['worst_kind']} (no search)"


def search_summary(report: dict[str, Any]) -> str:
    """One line on the box search over every claim: which of sampling and search found each worst plant."""
    boxes = {c["id"]: c["box"] for c in report["claims"] if c["box"]}
    if not boxes:
        return "No claim has a box."
    searched = {i: b for i, b in boxes.items() if box_search_of(b)}
    if not searched:
        why = next((b["search"].get("why") for b in boxes.values() if isinstance(b.get("search"), dict)), None)
        return f"Box: sampled only, not searched ({why or 'no search'})."
    by_search = [i for i, b in searched.items() if b["found_by"] == "search"]
    kinds = sorted({b["worst_kind"] for i, b in searched.items() if i not in by_search})
    most = max(b["search"]["evaluations"] for b in searched.values())
    text = f"Box search (CMA-ES, up to {most} plants a claim from the sampled worst): "
    if by_search:
        text += f"it found a worse plant than the sampling for claim{'s' if len(by_search) > 1 else ''} "
        text += ", ".join(str(i) for i in by_search) + "; "
        rest = len(searched) - len(by_search)
        text += f"for the other {rest} the sampling's worst ({' or '.join(kinds)}) stands." if rest else ""
    else:
        text += (f"none worse than the sampling's worst plant ({' or '.join(kinds)}) for any of the {len(searched)} "
                 "claims.")  # fmt: skip
    return text


def search_sentence(box: dict[str, Any]) -> str:
    """One sentence on the box search: what it ran and whether it found a worse plant than the sampling."""
    s = box_search_of(box)
    if s is None:
        why = box["search"].get("why") if isinstance(box.get("search"), dict) else None
        return f"Not searched ({why}): the worst plant is the sampling's." if why else "Not searched."
    if box.get("found_by") == "search":
        return (
            f"The CMA-ES search ({s['evaluations']} plants, from the sampled worst plant) found a worse plant than "
            f"the sampling: margin {_fmt(s['worst_margin'])} against {_fmt(s['start_margin'])}, plant "
            f"{_fmt(s['worst_plant'])}."
        )
    return (
        f"The CMA-ES search ({s['evaluations']} plants, from the sampled worst plant) found none worse: the sampling's "
        f"{box['worst_kind']} is the worst plant found, margin {_fmt(box['worst_margin'])}."
    )


def _verdict_cell(c: dict[str, Any]) -> str:
    """The claim's verdict, and the proof's where the claim has one (``holds, proved``)."""
    text = _LOUD.get(c["verdict"], c["verdict"])
    p = c["columns"].get("proof")
    if p is None or p["verdict"] == "not run":
        return text
    return f"{text}, {'proved' if c['id'] == 10 and p['verdict'] == 'holds' else p['value']}"


def format_table(report: dict[str, Any], *, width: int = TABLE_WIDTH) -> str:
    """The ledger for a terminal: one row per claim, value and bound in the claim's unit, within ``width`` columns.

    The MuJoCo and box columns are dropped, in that order, when the table would be wider;
    report.md has the full table.

    Args:
        report: the content of report.json.
        width: the widest line allowed, characters.
    """
    cols: list[tuple[str, Any]] = [
        ("#", lambda c: str(c["id"])),
        ("claim", lambda c: c["key"]),
        ("value", lambda c: _fmt(c["value"])),
        ("unit", lambda c: unit_label(c["unit"])),
        ("bound", lambda c: "-" if c["bound"] is None else f"≤ {_fmt(c['bound'])}"),
        ("margin", lambda c: margin_cell(c, short=True)),
        ("box (ODE)", box_cell),
        ("MuJoCo", _mujoco_agreement),
        ("verdict", _verdict_cell),
    ]
    for drop in (None, "MuJoCo", "box (ODE)"):
        cols = [x for x in cols if x[0] != drop]
        rows = [[fn(c) for _, fn in cols] for c in report["claims"]]
        widths = [max(len(h), *(len(r[k]) for r in rows)) for k, (h, _) in enumerate(cols)]
        if sum(widths) + 2 * (len(widths) - 1) <= width:
            break
    line = "  ".join(h.ljust(w) for (h, _), w in zip(cols, widths, strict=True)).rstrip()
    out = [line, "-" * len(line)]
    out += ["  ".join(x.ljust(w) for x, w in zip(r, widths, strict=True)).rstrip() for r in rows]
    out.append("-" * len(line))
    out.append(", ".join(f"{n} {v}" for v, n in report["summary"].items() if n))
    out += textwrap.wrap(search_summary(report), width=max(60, min(width, len(line))))
    legend = (
        "value: nominal ODE (claim 1: the design, claim 10: the analytic check); margin: (bound - value) / bound, "
        "\"= bound\" where the value is the bound itself (a start on the set's face, or a ratio that is 1 at t = 0); "
        "MuJoCo: whether both MuJoCo columns give the ODE's verdict; proved / falsified / undecided: the "
        "interval proof of the claim's set over the whole box (claim 10: of the critical gain's bracket). Every "
        "column, value and note: report.md."
    )
    out += textwrap.wrap(legend, width=min(width, len(line)) if len(line) >= 60 else width)
    return "\n".join(out)


def _md(text: str) -> str:
    """A Markdown table cell: a literal | would end the cell."""
    return text.replace("|", "\\|")


def _md_cell(col: dict[str, Any] | None, unit: str) -> str:
    if col is None:
        return "—"
    if col["verdict"] == "not run":
        return "not run"
    return f"{with_unit(col['value'], unit)} ({col['verdict']})"


def _headline_cell(c: dict[str, Any]) -> str:
    for lab in ("ode", "analytic", "design"):
        if lab in c["columns"]:
            cell = _md_cell(c["columns"][lab], c["unit"])
            return cell if lab == "ode" else f"{cell}, {lab}"
    return "—"


def _proof_cell(c: dict[str, Any]) -> str:
    """The proof column: the prover's verdict, or claim 10's proved bracket of k."""
    p = c["columns"].get("proof")
    if p is None:
        return "—"
    if c["id"] == 10:
        v = p["values"]
        return f"k* in ({v['k_lo']:.4f}, {v['k_hi']:.4f}] N m"
    return str(p["value"])


def format_markdown(report: dict[str, Any]) -> str:
    """report.md: the ledger table, then each claim's statement, tolerance, numbers and notes.

    Args:
        report: the content of report.json.
    """
    out = _md_header(report)
    out += [_md_row(c) for c in report["claims"]]
    out += ["", "Verdicts: holds / fails / not reproduced (a figure's number the model does not give) / not run.", ""]
    for c in report["claims"]:
        out += _md_claim(c)
    out += readings_section(report)
    out += agreement_section(report)
    out += invariance_section(report)
    return "\n".join(out)


def _md_header(report: dict[str, Any]) -> list[str]:
    """report.md's title, settings and the ledger table's head."""
    prov, st = report["provenance"], report["settings"]
    return [
        "# Claims ledger",
        "",
        f"Paper: *{report['paper']}*. Generated by smc-mujoco {prov.get('smc_mujoco', '?')} "
        f"(numpy {prov.get('numpy', '?')}, numba {prov.get('numba', '?')}, mujoco {prov.get('mujoco', '?')}).",
        "",
        f"Nominal runs: {st['duration_nominal_s']:g} s, dt = {st['dt_nominal_s']:.3g} s. "
        f"Box: ±{st['box_rel']:.0%} on {', '.join(st['box_parameters'])}, {st['n_vertices']} vertices + "
        f"{st['n_samples']} samples (seed {st['seed']}), ODE, {st['duration_box_s']:g} s.",
        "",
        "Each claim measures one quantity, in the unit shown, against the bound shown. Value: the nominal ODE "
        "run (claim 1: the design; claim 10: the analytic check). Margin: (bound - value) / bound of that value. "
        "A verdict is the worst over the columns and the box.",
        "",
        "| # | claim | paper | unit | bound | value | MuJoCo callback | MuJoCo native | box (ODE): holds, worst "
        "| proof | margin | verdict |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]


def _md_row(c: dict[str, Any]) -> str:
    """The ledger table's row of claim ``c``."""
    u = c["unit"]
    box = c["box"]
    btxt = (f"{box['fraction_holds']:.0%} of {box['n_runs']}, {with_unit(box['worst_value'], u)} "
            f"({worst_from(box)})" if box else "—")  # fmt: skip
    cells = [
        str(c["id"]), c["title"], f"{c['source']}: {c['paper_short']}", unit_label(u),
        "—" if c["bound"] is None else f"≤ {with_unit(c['bound'], u)}", _headline_cell(c),
        *(_md_cell(c["columns"].get(lab), u) for lab in ENGINE_LABELS[1:]), btxt, _proof_cell(c),
        margin_cell(c),
    ]  # fmt: skip
    return "| " + " | ".join(_md(x) for x in cells) + f" | **{c['verdict']}** |"


def _md_claim(c: dict[str, Any]) -> list[str]:
    """Claim ``c``'s section: statement, tolerance, numbers per column, the box, notes and its study."""
    u = c["unit"]
    bound = "no bound" if c["bound"] is None else f"bound {with_unit(c['bound'], u)}"
    out = [
        f"## {c['id']}. {c['title']} ({c['source']})",
        "",
        f"Paper: {c['paper']}.",
        "",
        f"Tolerance: {c['tolerance']}.",
        "",
        f"Quantity: {c['quantity']} ({u or 'dimensionless'}); {bound}. Value {with_unit(c['value'], u)}, margin "
        f"{percent_text(c['margin_pct'])} of the bound; smallest relative margin over every column and the box "
        f"{_fmt(c['margin'])}.",
        "",
    ]
    for lab, col in c["columns"].items():
        extra = f" — {col['why']}" if col.get("why") else ""
        vals = col.get("values") or {}
        vtxt = "; ".join(f"{k}: {_fmt(v)}" for k, v in vals.items() if not isinstance(v, dict))
        out.append(
            f"- **{lab}**: {with_unit(col['value'], u)}, {col['verdict']}{extra}" + (f" ({vtxt})" if vtxt else "")
        )
    if c["box"]:
        b = c["box"]
        out.append(
            f"- **box (ODE)**: {b['fraction_holds']:.1%} of {b['n_runs']} runs hold; worst {b['worst_scenario']} "
            f"({b['worst_kind']} {b['worst_index']}): value {with_unit(b['worst_value'], u)}, "
            f"margin {_fmt(b['worst_margin'])}, plant {_fmt(b['worst_plant'])}. {search_sentence(b)}"
        )
    out += [f"- {n}" for n in c["notes"]]
    study = c["details"].get("study") if isinstance(c["details"], dict) else None
    if study:
        out += [
            "",
            "| k (N m) | k / bound | flagged | analytic check | runs in Δδ | worst run |",
            "|---|---|---|---|---|---|",
        ]
        for r in study:
            out.append(
                f"| {_fmt(r['k'])} | {r['k_over_bound']:.2f} | {_fmt(r['flagged'])} | "
                f"{'passes' if r['analytic_holds'] else 'fails'} | {r['fraction_in_delta']:.0%} of {r['runs']} | "
                f"{r['worst_run']} |"
            )
    out.append("")
    return out


def write_report(out_dir: str | os.PathLike[str], report: dict[str, Any]) -> tuple[Path, Path]:
    """Write ``report.json`` and ``report.md`` into ``out_dir`` atomically.

    Args:
        out_dir: the folder (created if missing).
        report: the content of report.json (see :func:`ledger`).

    Returns:
        the paths of report.json and report.md.
    """
    import json

    from smc_mujoco.files import ensure_dir, write_text

    d = ensure_dir(out_dir)
    pj = write_text(Path(d) / "report.json", json.dumps(report, indent=2, allow_nan=False) + "\n")
    pm = write_text(Path(d) / "report.md", format_markdown(report))
    return pj, pm
