"""``report.html``: the claims ledger as one self-contained page, for a browser.

The page holds everything it shows: the figures are embedded as base64 ``data:`` URIs, the
style sheet is inline, there is no script and nothing is fetched from a network. It is rendered
from ``templates/report.html.j2`` by Jinja2 with autoescaping on, so a claim's text (``k < ...``)
is shown, never interpreted. The template holds layout only: every number reaches it as text
from :func:`cell_text` (which uses the package's one table-cell formatter,
:func:`smc_mujoco.files.format_value`).

What the page shows, from a ``report.json`` dict (``docs/report-schema.json``): the ledger table
(one row per claim; the unit, value, bound and margin in percent of the bound when a claim
carries ``unit`` / ``value`` / ``bound`` / ``margin_pct``; one column per engine or check present
in any claim's ``columns``, a ``proof`` column included; the box; the verdict coloured, its
tolerance on hover and as a numbered footnote), each claim's statement and notes, the figures,
links to the recordings with the command that opens each one, the settings and the versions.
"""

from __future__ import annotations

import base64
import mimetypes
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from smc_mujoco.errors import UsageError
from smc_mujoco.files import format_value, write_text

#: Columns in the order they are shown; a column not listed here follows them in the order met.
COLUMN_ORDER: tuple[str, ...] = ("design", "analytic", "proof", "ode", "mujoco/callback", "mujoco/native")

#: Column headings (a column not listed is headed by its key).
COLUMN_HEADINGS: dict[str, str] = {
    "design": "design",
    "analytic": "analytic check",
    "proof": "proof",
    "ode": "ODE",
    "mujoco/callback": "MuJoCo callback",
    "mujoco/native": "MuJoCo native",
}

#: The CSS class of each verdict (its colour); any other verdict gets ``v-other``.
VERDICT_CLASSES: dict[str, str] = {
    "holds": "v-holds",
    "proved": "v-holds",
    "fails": "v-fails",
    "falsified": "v-fails",
    "not reproduced": "v-notrep",
    "undecided": "v-notrep",
    "not run": "v-notrun",
    "n/a": "v-notrun",
}

_TEMPLATE = "report.html.j2"


@dataclass(frozen=True)
class Cell:
    """One table cell, ready for the template.

    Attributes:
        text: what the cell shows.
        css: CSS class (a verdict colour, or "" for none).
        title: text shown on hover ("" for none).
    """

    text: str
    css: str = ""
    title: str = ""


def cell_text(value: object, *, percent: bool = False) -> str:
    """A number, bool, dict or text as a table cell (the one place the page's numbers are formatted).

    Args:
        value: the value (None shows as "-").
        percent: show a number as a signed percentage (``+12.5 %``); ``value`` is already in percent.
    """
    if percent and isinstance(value, (int, float)) and not isinstance(value, bool):
        return f"{'+' if value >= 0 else ''}{format_value(float(value))} %"
    return format_value(value)


def verdict_class(verdict: object) -> str:
    """The CSS class that colours ``verdict``."""
    return VERDICT_CLASSES.get(str(verdict), "v-other")


def column_keys(claims: Sequence[Mapping[str, Any]]) -> list[str]:
    """Every column key present in any claim, in :data:`COLUMN_ORDER`, then in the order met."""
    seen: list[str] = []
    for c in claims:
        for key in c.get("columns", {}):
            if key not in seen:
                seen.append(key)
    known = [k for k in COLUMN_ORDER if k in seen]
    return known + [k for k in seen if k not in COLUMN_ORDER]


def _column_cell(col: Mapping[str, Any] | None) -> Cell:
    if col is None:
        return Cell("-")
    verdict = str(col.get("verdict", ""))
    why = str(col.get("why", ""))
    if verdict == "not run":
        return Cell("not run", verdict_class(verdict), why)
    value = col.get("value")
    if not verdict:
        return Cell(cell_text(value), "", why)
    text = verdict if value == verdict else f"{cell_text(value)} ({verdict})"  # a proof's value is its verdict
    return Cell(text, verdict_class(verdict), why)


def _box_cell(box: Mapping[str, Any] | None) -> Cell:
    from smc_mujoco.studies.ledger.model import box_search_of

    if not box:
        return Cell("-")
    searched = box_search_of(box) is not None
    search = box.get("search") if isinstance(box.get("search"), dict) else {}
    text = f"{box['fraction_holds']:.0%} of {box['n_runs']}, worst: {box.get('worst_kind', '?')}"
    if not searched:
        text += " (no search)"
    title = (
        f"ODE over the box: worst {box.get('worst_scenario', '?')} ({box.get('worst_kind', '?')} "
        f"{box.get('worst_index', '?')}), value {cell_text(box.get('worst_value'))}, "
        f"margin {cell_text(box.get('worst_margin'))}; "
        + (f"box search: {search['evaluations']} plants, worst margin {cell_text(search['worst_margin'])}"
           if searched else f"not searched: {search.get('why', 'no search')}")
    )  # fmt: skip
    return Cell(text, verdict_class(box.get("verdict")), title)


def _optional_heads(claims: Sequence[Mapping[str, Any]]) -> list[tuple[str, str]]:
    """The claim-level quantity columns present in any claim: (key, heading)."""
    wanted = (("unit", "unit"), ("value", "value"), ("bound", "bound"))
    return [(k, h) for k, h in wanted if any(k in c for c in claims)]


def _rows(report: Mapping[str, Any]) -> tuple[list[Cell], list[dict[str, Any]]]:
    from smc_mujoco.studies.ledger.report import unit_label

    claims = report["claims"]
    keys = column_keys(claims)
    extra = _optional_heads(claims)
    engines = report.get("engines", {})
    heads = [Cell("#"), Cell("claim"), Cell("paper")]
    heads += [Cell(h) for _, h in extra]
    heads += [Cell(COLUMN_HEADINGS.get(k, k), title=str(engines.get(k, ""))) for k in keys]
    heads += [Cell("box", title="the ODE over the uncertainty box: share of runs that hold")]
    heads += [Cell("verdict"), Cell("margin")]
    rows = []
    for c in claims:
        cells = [Cell(str(c["id"])), Cell(str(c["title"]), title=str(c.get("source", "")))]
        cells.append(Cell(f"{c.get('source', '')}: {c.get('paper_short', '')}", title=str(c.get("paper", ""))))
        for key, _ in extra:
            if key == "unit":  # a pure ratio has the unit "", which the ledger's tables write as 1
                cells.append(Cell(unit_label(str(c.get(key) or ""))))
            else:
                cells.append(Cell(cell_text(c.get(key))))
        cells += [_column_cell(c["columns"].get(k)) for k in keys]
        cells.append(_box_cell(c.get("box")))
        if "margin_pct" in c:
            on = " (value = bound)" if c.get("bound") is not None and c.get("value") == c["bound"] else ""
            margin = Cell(cell_text(c["margin_pct"], percent=True) + on, title="margin in percent of the bound")
        else:
            margin = Cell(cell_text(c.get("margin")), title=str(c.get("quantity", "")))
        rows.append(
            {
                "id": c["id"],
                "cells": cells,
                "verdict": Cell(str(c["verdict"]), verdict_class(c["verdict"]), f"tolerance: {c.get('tolerance', '')}"),
                "margin": margin,
            }
        )
    return heads, rows


def _details(report: Mapping[str, Any]) -> list[dict[str, Any]]:
    out = []
    for c in report["claims"]:
        out.append(
            {
                "id": c["id"],
                "title": str(c["title"]),
                "source": str(c.get("source", "")),
                "paper": str(c.get("paper", "")),
                "tolerance": str(c.get("tolerance", "")),
                "quantity": str(c.get("quantity", "")),
                "verdict": Cell(str(c["verdict"]), verdict_class(c["verdict"])),
                "notes": [str(n) for n in c.get("notes", [])],
            }
        )
    return out


_FIG_NAME = re.compile(r"fig(\d+)_")


def _caption(path: Path) -> str:
    """The paper's caption of a figure written by :mod:`smc_mujoco.outputs.figures`, else its file name."""
    from smc_mujoco.outputs.figures import PAPER_FIGURE_SPECS

    for spec in PAPER_FIGURE_SPECS:
        if spec.filename == path.name:
            return f"Fig. {spec.number}: {spec.caption}"
    m = _FIG_NAME.match(path.name)
    return f"Fig. {m[1]}: {path.stem}" if m else path.stem


def data_uri(path: Path) -> str:
    """An image file as a ``data:`` URI, so that a page embeds it and fetches nothing.

    Args:
        path: the image (.png, .svg, .jpg).

    Raises:
        UsageError: the file is not an image, or cannot be read.
    """
    mime, _ = mimetypes.guess_type(path.name)
    if mime is None or not mime.startswith("image/"):
        raise UsageError(f"figure {str(path)!r} is not an image file (.png, .svg, .jpg)")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise UsageError(f"figure {str(path)!r} cannot be read: {exc.strerror or exc}") from None
    return f"data:{mime};base64,{base64.b64encode(data).decode('ascii')}"


def _figures(out: Path, figures: Sequence[str]) -> list[dict[str, str]]:
    items = []
    for name in figures:
        p = out / name
        items.append({"name": str(name), "caption": _caption(p), "src": data_uri(p)})
    return items


def _baseline(report: Mapping[str, Any]) -> dict[str, Any] | None:
    """The baseline's sentences and table (:mod:`smc_mujoco.studies.ledger.baseline_table`), or None without one."""
    from smc_mujoco.studies.ledger.baseline_table import HEADS, baseline_lines, baseline_table

    b = report.get("baseline")
    if not b:
        return None
    rows = baseline_table(b) if b["status"] == "run" else []
    return {"title": f"Baseline: {str(b['kind']).upper()} on the same plant", "lines": baseline_lines(b),
            "heads": list(HEADS), "rows": rows}  # fmt: skip


def _design_settings(s: Mapping[str, Any]) -> list[tuple[str, str]]:
    """The settings of a design's ledger (``smc-mujoco check``)."""
    return [
        ("runs", f"{cell_text(s['duration_s'])} s, dt = {cell_text(s['dt_s'])} s, "
                 f"tail from {cell_text(s['tail_from_s'])} s"),
        ("box (ODE)", f"{s['n_vertices']} vertices + {s['n_samples']} samples (seed {s['seed']})"),
    ]


def _settings(report: Mapping[str, Any]) -> list[tuple[str, str]]:
    s = report.get("settings", {})
    if not s:
        return []
    if "duration_nominal_s" not in s:  # a design's ledger
        rows = _design_settings(s)
        rows += [(label, str(state)) for label, state in report.get("engines", {}).items()]
        return rows
    rows = [
        ("nominal runs", f"{cell_text(s['duration_nominal_s'])} s, dt = {cell_text(s['dt_nominal_s'])} s"),
        (
            "box (ODE)",
            f"±{s['box_rel']:.0%} on {', '.join(s['box_parameters'])}: {s['n_vertices']} vertices + "
            f"{s['n_samples']} samples (seed {s['seed']}), {cell_text(s['duration_box_s'])} s",
        ),
        ("quick", cell_text(bool(s["quick"]))),
    ]
    for label, state in report.get("engines", {}).items():
        rows.append((label, str(state)))
    total = report.get("timings_s", {}).get("paper_total")
    if total is not None:
        rows.append(("wall time", f"{cell_text(float(total))} s"))
    return rows


def render_report_html(
    report: Mapping[str, Any], *, figures: Sequence[str] = (), recordings: Sequence[str] = (), base: Path
) -> str:
    """The page as text (see :func:`write_report_html`; ``base`` is the folder the names are relative to)."""
    from jinja2 import Environment, PackageLoader, StrictUndefined

    env = Environment(
        loader=PackageLoader("smc_mujoco.outputs", "templates"),
        autoescape=True,
        undefined=StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
    )
    heads, rows = _rows(report)
    summary = ", ".join(f"{n} {v}" for v, n in report.get("summary", {}).items() if n)
    return env.get_template(_TEMPLATE).render(
        paper=str(report.get("paper", "")),
        tool=str(report.get("tool", "smc-mujoco")),
        summary=summary,
        heads=heads,
        rows=rows,
        details=_details(report),
        figures=_figures(base, figures),
        recordings=[{"href": str(r), "command": f"smc-mujoco view {r} --web"} for r in recordings],
        settings=_settings(report),
        baseline=_baseline(report),
        versions=[(str(k), str(v)) for k, v in report.get("provenance", {}).items()],
    )


def write_report_html(
    out_dir: str | os.PathLike[str],
    report: Mapping[str, Any],
    *,
    figures: Sequence[str],
    recordings: Sequence[str],
) -> Path:
    """Write ``out_dir/report.html``: the ledger, figures, recordings and versions on one page.

    Args:
        out_dir: the report's folder (created if missing).
        report: the content of ``report.json`` (``docs/report-schema.json``).
        figures: image files to embed, relative to ``out_dir`` (``report["outputs"]["figures"]``).
        recordings: ``.rrd`` files to link, relative to ``out_dir`` (``report["outputs"]["recordings"]``).

    Returns:
        the path written (atomically, through :func:`smc_mujoco.files.write_text`).

    Raises:
        UsageError: a figure that is not an image or cannot be read, or a folder that cannot be written.
    """
    out = Path(out_dir)
    html = render_report_html(report, figures=figures, recordings=recordings, base=out)
    return write_text(out / "report.html", html)
