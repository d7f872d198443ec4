"""``report.html`` of an identification: its report.json as one self-contained page.

Rendered from ``templates/identify.html.j2`` by Jinja2 with autoescaping on, as the ledger's page
(:mod:`smc_mujoco.outputs.report_html`): the figures embedded as ``data:`` URIs, no script, nothing
fetched; the template holds layout only and every number reaches it as text formatted here.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from smc_mujoco.files import format_value, write_text
from smc_mujoco.outputs.report_html import data_uri

_TEMPLATE = "identify.html.j2"
#: What each figure shows, by its name's start.
CAPTIONS = {
    "heldout_": "measured against simulated position, velocity and the error over time, a held-out log",
    "friction": "the identified friction curves F(v) with the band of the folds' fits",
    "errors": "held-out MAE and RMS per model, fixed split and leave-one-trajectory-out",
}


def _mrad(x: Any) -> str:
    return "-" if x is None else f"{1e3 * float(x):.2f}"


def _model_rows(report: Mapping[str, Any]) -> tuple[list[str], list[dict[str, Any]]]:
    heads = ["model", "MAE ODE", "RMS ODE", "MAE MuJoCo", "RMS MuJoCo", "LOTO MAE ODE", "LOTO RMS ODE",
             "LOTO MAE MuJoCo", "LOTO RMS MuJoCo", "fits: wall s", "fits: CPU s", "evaluations"]  # fmt: skip
    best = report["ranking"][0] if report["ranking"] else None
    rows = []
    for m in report["models"]:
        h, lo = m["heldout"], m["loto"]
        cells = [m["model"]]
        for part in (h, lo):
            for eng in ("ode", "mujoco"):
                e = part.get(eng) or {}
                cells += [_mrad(e.get("mae")), _mrad(e.get("rms"))]
        cells = cells[:1] + cells[1:5] + cells[5:9]
        cells += [f"{m['fit']['wall_s']:.1f}", f"{m['fit']['cpu_s']:.1f}", str(m["fit"]["evaluations"])]
        rows.append({"cells": cells, "best": m["model"] == best})
    return heads, rows


def _param_rows(report: Mapping[str, Any]) -> list[list[str]]:
    rows = []
    for m in report["models"]:
        for n, s in m["spread"].items():
            rows.append([m["model"], n, s["unit"], f"{s['values']['split']:.4g}", f"{s['mean']:.4g}",
                         f"{s['std']:.3g}", f"{s['min']:.4g}", f"{s['max']:.4g}"])  # fmt: skip
    return rows


def _log_rows(report: Mapping[str, Any]) -> tuple[list[str], list[list[str]]]:
    models = report["models"]
    heads = ["log"] + [f"{m['model']} {what}" for what in ("MAE", "RMS") for m in models]
    rows = []
    for i, row in enumerate(models[0]["logs"] if models else []):
        cells = [f"{row['label']}{' *' if row['heldout'] else ''}"]
        for what in ("mae", "rms"):
            for m in models:
                r = m["logs"][i]
                cells.append(f"{_mrad(r['ode'][what])} / {_mrad((r.get('mujoco') or {}).get(what))}")
        rows.append(cells)
    return heads, rows


def _caption(name: str) -> str:
    stem = Path(name).name
    for start, text in CAPTIONS.items():
        if stem.startswith(start):
            return text
    return Path(name).stem


def render_identify_html(report: Mapping[str, Any], *, figures: Sequence[str], recordings: Sequence[str],
                         base: Path) -> str:  # fmt: skip
    """The page as text (see :func:`write_identify_html`)."""
    from jinja2 import Environment, PackageLoader, StrictUndefined

    env = Environment(loader=PackageLoader("smc_mujoco.outputs", "templates"), autoescape=True,
                      undefined=StrictUndefined, trim_blocks=True, lstrip_blocks=True)  # fmt: skip
    b, e, ip, st = report["bench"], report["engines"], report["identified"], report["settings"]
    heads, rows = _model_rows(report)
    log_heads, log_rows = _log_rows(report)
    agree = e["max_abs_dq_rad"]
    engines = ("MuJoCo was not run (--no-mujoco)." if agree is None else
               f"MuJoCo - ODE, position: {agree:.2g} rad at most over every step of {e['replays']} replays "
               f"({'within' if e['holds'] else 'beyond'} {e['bound_rad']:g} rad).")  # fmt: skip
    header = (f"{report['n_logs']} logs ({report['logs']}), bench {report['source']}: m = {b['mass_kg']:g} kg at "
              f"l = {b['length_m']:g} m, {b['drive']} drive, RK4 at dt = {b['dt_s']:g} s; fixed split "
              f"{len(report['split']['train'])} training / {len(report['split']['validate'])} held-out logs, "
              f"{len(report['folds'])} leave-one-trajectory-out folds.")  # fmt: skip
    identified = (f"Friction from the {ip['model']} fit (held-out MAE {_mrad(ip['heldout_mae'])} mrad); plant "
                  f"{format_value(ip['plant'])}; u_max = {ip['u_max']:.4g} N m (stall torque). Box: "
                  + ", ".join(f"{k} [{lo:.4g}, {hi:.4g}]" for k, (lo, hi) in ip["ranges"].items()) + ".")  # fmt: skip
    files = report.get("files", {})
    links = [{"href": files[k], "what": w} for k, w in (("identified", "the identified servo as an experiment file: "
             "smc-mujoco check it"), ("mjcf", "the bench's MuJoCo model"), ("markdown", "this report as Markdown"),
             ("json", "this report as JSON")) if files.get(k)]  # fmt: skip
    settings = [("budget", f"{st['budget']} evaluations a fixed-split fit" + (" (--quick)" if st["quick"] else "")),
                ("seed", str(st["seed"])), ("machine", f"{st['cpus']} CPUs, load average "
                 + ", ".join(f"{x:.2f}" for x in st["load_average"])),
                ("timings", f"{format_value(report['timings_s'])} s")]  # fmt: skip
    return env.get_template(_TEMPLATE).render(
        tool=str(report.get("tool", "smc-mujoco identify")), header=header, heads=heads, rows=rows,
        ranking=report["ranking_text"], engines=engines,
        engines_css="" if agree is None else ("v-holds" if e["holds"] else "v-fails"),
        identified=identified, links=links, param_heads=["model", "parameter", "unit", "fixed split", "mean", "std",
                                                         "min", "max"],
        param_rows=_param_rows(report), log_heads=log_heads, log_rows=log_rows,
        figures=[{"name": f, "caption": _caption(f), "src": data_uri(base / f)} for f in figures],
        recordings=[{"href": r, "command": f"smc-mujoco view {r} --web"} for r in recordings],
        settings=settings, versions=[(str(k), str(v)) for k, v in report.get("provenance", {}).items()],
    )  # fmt: skip


def write_identify_html(out_dir: str | os.PathLike[str], report: Mapping[str, Any], *, figures: Sequence[str],
                        recordings: Sequence[str]) -> Path:  # fmt: skip
    """Write ``out_dir/report.html`` (atomically) from the identification's report.json content.

    Args:
        out_dir: the report's folder.
        report: report.json's content (:func:`smc_mujoco.studies.identify.report.identify_report`).
        figures: image files to embed, relative to ``out_dir``.
        recordings: ``.rrd`` files to link, relative to ``out_dir``.
    """
    out = Path(out_dir)
    return write_text(out / "report.html", render_identify_html(report, figures=figures, recordings=recordings,
                                                                base=out))  # fmt: skip
