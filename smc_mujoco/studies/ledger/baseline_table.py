"""The baseline's table beside a design's ledger, as text cells for report.md and report.html.

One place turns report.json's ``baseline`` entry (:func:`smc_mujoco.studies.ledger.design_baseline.baseline_report`)
into the sentences and the table both reports show, so the two cannot disagree; numbers go through
:func:`smc_mujoco.files.format_value`.
"""

from __future__ import annotations

import math
from typing import Any

from smc_mujoco.files import format_value

#: The table's column headings.
HEADS: tuple[str, ...] = ("quantity", "unit", "SMC (design), nominal", "PID baseline, nominal",
                          "SMC, worst over the runs (plant)", "PID, worst over the runs (plant)")  # fmt: skip


def _limit(u_max: float | None) -> str:
    """The actuator limit as text (report.json writes an infinite one as null)."""
    if u_max is None or not math.isfinite(u_max):
        return "none (inf)"
    return f"{format_value(u_max)} N m"


def _plant(p: dict[str, float]) -> str:
    return ", ".join(f"{k} = {format_value(v)}" for k, v in p.items())


def _worst(m: dict[str, Any], kinds: list[str]) -> str:
    row = m["worst_row"]
    return f"{format_value(m['worst'])} (row {row}, {kinds[row]}: {_plant(m['worst_plant'])})"


def baseline_lines(b: dict[str, Any]) -> list[str]:
    """The sentences above the table: the law, the rule with its inputs and gains, anti-windup, engines.

    Args:
        b: report.json's ``baseline`` entry.
    """
    g = b["gains"]
    poles = ", ".join(f"{format_value(re)}{'' if abs(im) < 1e-9 * max(1.0, abs(re)) else f' {im:+.3g}j'}"
                      for re, im in b["poles_nominal"])  # fmt: skip
    lines = [
        f"Law: {b['law']}; {b['controller']}; u_max = {_limit(b['u_max'])} (the design's).",
        f"Tuning rule: {b['rule']}: Kd = 3 ω J - σ, Kp = 3 ω² J, Ki = ω³ J with J = {format_value(g['J'])} kg m², "
        f"σ = {format_value(g['sigma'])} N m s/rad, ω = {format_value(g['omega'])} rad/s ({b['omega_from']}); "
        f"Kp = {format_value(g['kp'])} N m/rad, Ki = {format_value(g['ki'])} N m/(rad s), "
        f"Kd = {format_value(g['kd'])} N m s/rad; closed-loop poles on the nominal linear plant: {poles} 1/s.",
        f"Anti-windup: {b['anti_windup']}.",
        "Engines: " + "; ".join(f"{k}: {v}" for k, v in b["engines"].items()) + ".",
    ]
    if b["status"] != "run":
        lines.append(f"Baseline {b['status']}.")
    else:
        lines.append(f"Runs: the design's {b['n_runs']} rows (nominal, vertices, samples): the same plants, starts, "
                     f"reference, step (dt = {b['step']['dt_s']:.3g} s) and tail window as the SMC's box batch, "
                     f"ODE; {format_value(b['wall_s'])} s.")  # fmt: skip
    return lines


def baseline_table(b: dict[str, Any]) -> list[list[str]]:
    """The comparison's rows (cells under :data:`HEADS`): the metrics, then one row per design set.

    Args:
        b: report.json's ``baseline`` entry that ran (``status == "run"``).
    """
    from smc_mujoco.studies.ledger.design_baseline import METRICS

    kinds = b["row_kinds"]
    rows = []
    for key, label, unit in METRICS:
        s, p = b["smc"][key], b["pid"][key]
        rows.append([label, unit, format_value(s["nominal"]), format_value(p["nominal"]), _worst(s, kinds),
                     _worst(p, kinds)])  # fmt: skip
    for s, p in zip(b["sets"]["smc"], b["sets"]["pid"], strict=True):
        what = "kept" if s["claim"] == "stays" else "reached and kept"
        rows.append([f"{s['label']} {what}", "runs", f"{s['n_ok']} of {s['n_runs']}", f"{p['n_ok']} of {p['n_runs']}",
                     s["verdict"], p["verdict"]])  # fmt: skip
    return rows


def baseline_markdown(b: dict[str, Any] | None) -> list[str]:
    """report.md's baseline section (none without a baseline).

    Args:
        b: report.json's ``baseline`` entry, or None.
    """
    if not b:
        return []
    out = [f"## Baseline: {b['kind'].upper()} on the same plant", ""]
    out += [f"- {line}" for line in baseline_lines(b)]
    out.append("")
    if b["status"] == "run":
        out += ["| " + " | ".join(HEADS) + " |", "|" + "---|" * len(HEADS)]
        out += ["| " + " | ".join(c.replace("|", "\\|") for c in r) + " |" for r in baseline_table(b)]
        out += ["", "A verdict on a set is about the runs listed only; nothing is proved for the baseline.", ""]
    return out
