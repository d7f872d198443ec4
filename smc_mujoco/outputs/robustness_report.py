"""The outputs of a robustness sweep: report.md, report.json, the frontier figure, the first failing run.

Every file is written atomically (:func:`smc_mujoco.files.atomic_path`); report.json goes
through :func:`smc_mujoco.files.jsonable`; the figure's colours are the palette of
:mod:`smc_mujoco.outputs.style`.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from smc_mujoco.files import atomic_path, ensure_dir, format_value, jsonable, write_text

#: One colour per claim (Okabe-Ito, :data:`smc_mujoco.outputs.style.OKABE_ITO`).
CLAIM_COLOURS = {
    "invariant": "orange", "reaching": "sky blue", "max_e1": "bluish green", "control": "reddish purple",
    "tv": "vermillion", "engines": "blue",
}  # fmt: skip


def public(res: dict[str, Any]) -> dict[str, Any]:
    """The result without its private (non-JSON) keys."""
    return {k: v for k, v in res.items() if not k.startswith("_")}


def markdown(res: dict[str, Any]) -> str:
    """report.md: the settings, the frontier table, the margins at every sweep point."""
    names = ", ".join(f"{v['name']} ({v['unit']})" for v in res["vary"])
    lines = [
        f"# Robustness of {res['scenario']}: {names}",
        "",
        f"Engine {res['engine']}, {res['plants']} plants (nominal and box vertices), horizon {res['duration']:g} s.",
        f"Fixed at every point: {', '.join(f'{k}={v}' for k, v in res['fixed'].items()) or 'nothing'}.",
        "A claim holds at a point when its margin is >= 0 (see `smc_mujoco.studies.robustness`).",
        "",
        "Verdict: " + ("every claim holds at every swept point." if res.get("verdict") == "holds" else
                       f"a claim fails at {_point(res['first_failing']['values'])} (exit 1)."),  # fmt: skip
        "",
        "## Frontier",
        "",
        "| claim | outer | status | last holds | first fails | tolerance |",
        "|---|---|---|---|---|---|",
    ]
    for row in res["frontier"]:
        outer = ", ".join(f"{k}={format_value(v)}" for k, v in row["outer"].items()) or "-"
        lines.append(
            f"| {row['claim']} | {outer} | {row['status']} | {format_value(row.get('last_holds'))} | "
            f"{format_value(row.get('first_fails'))} | {format_value(row.get('tolerance'))} |"
        )
    lines += ["", "## Margins at the sweep points", ""]
    head = [v["name"] for v in res["vary"]] + list(res["claims"])
    lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for p in res["points"]:
        cells = [format_value(p["values"][n]) for n in head[: len(res["vary"])]]
        cells += [f"{p['margins'][c]:.3g}" if math.isfinite(p["margins"][c]) else "-" for c in res["claims"]]
        lines.append("| " + " | ".join(cells) + " |")
    ff = res["first_failing"]
    lines += ["", f"First failing point: {ff['values'] if ff else 'none'}.", ""]
    return "\n".join(lines)


def frontier_figure(res: dict[str, Any], path: Path) -> Path:
    """Margin against the varied parameter, one line per claim, the zero line marked (PNG)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from smc_mujoco.outputs.style import OKABE_ITO

    fig = Figure(figsize=(7.0, 4.0), dpi=120, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    xs = [r["value"] for r in res["curve"]]
    for c in res["claims"]:
        ys = [r["margins"][c] for r in res["curve"]]
        ax.plot(xs, [max(y, -2.0) if math.isfinite(y) else math.nan for y in ys], marker="o", ms=3,
                color=OKABE_ITO[CLAIM_COLOURS[c]], label=c)  # fmt: skip
    ax.axhline(0.0, color="#808080", lw=1.0, ls="--", label="holds above")
    finite = [x for x in xs if math.isfinite(x)]
    if finite and min(finite) > 0 and max(finite) / min(finite) > 100:
        ax.set_xscale("log")
    v = res["vary"][0]
    ax.set_xlabel(f"{v['name']} ({v['unit']})")
    ax.set_ylabel("margin (clipped at -2)")
    ax.set_title(f"{res['scenario']}: claims against {v['name']}")
    ax.legend(fontsize=8)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    return path


def write_outputs(res: dict[str, Any], out: str | Path) -> list[Path]:
    """Write report.md, report.json, frontier.png and (if a point fails) first_failing.rrd into ``out``."""
    from smc_mujoco.outputs.recording import write_recording

    folder = ensure_dir(out)
    written = []
    if res["_first_failing"] is not None:
        ff = res["_first_failing"]
        written.append(write_recording(folder / "first_failing.rrd", [ff["traj"]], scenario=ff["scenario"],
                                       labels=["ode"]))  # fmt: skip
    written.append(frontier_figure(res, folder / "frontier.png"))
    written.append(write_text(folder / "report.json", json.dumps(jsonable(public(res)), indent=1) + "\n"))
    written.append(write_text(folder / "report.md", markdown(res)))
    return written


def _point(values: dict[str, Any]) -> str:
    return ", ".join(f"{k} = {format_value(v)}" for k, v in values.items())
