"""Explicit against implicit discretisation of a sampled sliding-mode controller, in both engines.

For one design (its law sgn or sat) and each controller rate, the explicit law ``u_k = law(s_k)`` and the
implicit one (:func:`smc_mujoco.servo.control.implicit_control`) are run from the design's start over its
horizon, in the ODE engine and in MuJoCo (both at the same step, so the same samples), and compared on

* ``tv_u_per_s``: the total variation of the applied u over the run divided by the horizon, N m / s (the
  chattering the hold leaves: a torque that switches between -k and k at the rate f gives about 2 k f);
* ``tail_max_abs_s``: max |s| in the steady-state window, the last :data:`WINDOW` s of the run, rad/s;
* ``tail_max_abs_e1`` and ``max_abs_e1``: max |e1| in that window and over the whole run, rad;
* ``agreement``: max |x_MuJoCo - x_ODE| over the run, rad (the engines agree to rounding where it is ~1e-16).

:func:`compare` returns the rows, :func:`markdown` the table ``scripts/discretization.py`` prints and
``docs/sampled.md`` holds; ``check`` adds the rows of the file's own rate (:func:`check_section`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from smc_mujoco.errors import UsageError
from smc_mujoco.servo.names import DISCRETIZATIONS, IMPLICIT_LAWS

#: The rates of the comparison table, Hz.
RATES: tuple[float, ...] = (1000.0, 2000.0, 5000.0, 10000.0)
#: The steady-state window: the last this many seconds of the run, s.
WINDOW = 1.0
#: The metrics of a row, in the table's order.
METRICS = ("tv_u_per_s", "tail_max_abs_s", "tail_max_abs_e1", "max_abs_e1")


def compare(sc, rates: Sequence[float] = RATES, *, engines: Sequence[str] = ("ode", "mujoco"),
            window: float = WINDOW) -> list[dict[str, object]]:  # fmt: skip
    """Run the design at each rate, explicit and implicit, in each engine.

    Args:
        sc: the design (:class:`~smc_mujoco.servo.scenario.Scenario`, law sgn or sat); its own rate and
            discretisation are replaced.
        rates: controller rates, Hz (> 0).
        engines: "ode" and/or "mujoco".
        window: the steady-state window at the end of the run, s (0 < window < the horizon).

    Returns:
        one row per (rate, discretisation): ``{"rate_hz", "discretization", "<engine>": {metric: value},
        "agreement": max |x_MuJoCo - x_ODE| (rad, with both engines)}``.

    Raises:
        UsageError: a law without an implicit form, an unknown engine, a window outside the horizon.
    """
    from smc_mujoco.sim import engines as eng

    if sc.law not in IMPLICIT_LAWS:
        raise UsageError(f"law={sc.law!r} has no implicit form to compare; allowed: {', '.join(IMPLICIT_LAWS)}")
    for name in engines:
        if name not in eng.ENGINES:
            raise UsageError(f"engine={name!r} is not known; allowed: {', '.join(eng.ENGINES)}")
    if not 0.0 < window < sc.duration:
        raise UsageError(f"window={window!r} s must be > 0 and shorter than the horizon {sc.duration:g} s")
    rows = []
    for rate in rates:
        for disc in DISCRETIZATIONS:
            run = sc.replace(sample_rate=float(rate), discretization=disc)
            row: dict[str, object] = {"rate_hz": float(rate), "discretization": disc}
            trajs = {}
            for name in engines:
                tr = eng.simulate(run, engine=name, tail_from=sc.duration - window, warn=False)
                trajs[name] = tr
                row[name] = {"tv_u_per_s": float(tr.stats["tv_u"][0]) / tr.duration,
                             **{m: float(tr.stats[m][0]) for m in METRICS[1:]}}  # fmt: skip
            if len(trajs) == 2:
                a, b = trajs.values()
                row["agreement"] = float(np.abs(a.x - b.x).max())
            rows.append(row)
    return rows


def ratios(rows: list[dict[str, object]], engine: str = "ode") -> dict[float, dict[str, float]]:
    """Per rate: explicit TV(u)/T over implicit's, and implicit's steady max|e1| minus explicit's (rad).

    Args:
        rows: :func:`compare`'s rows.
        engine: whose metrics.
    """
    out: dict[float, dict[str, float]] = {}
    by = {(r["rate_hz"], r["discretization"]): r[engine] for r in rows if engine in r}
    for rate in sorted({r for r, _ in by}):
        ex, im = by.get((rate, "explicit")), by.get((rate, "implicit"))
        if ex is None or im is None:
            continue
        tv = ex["tv_u_per_s"] / im["tv_u_per_s"] if im["tv_u_per_s"] > 0 else float("inf")
        out[rate] = {"tv_ratio": tv, "tail_e1_change": im["tail_max_abs_e1"] - ex["tail_max_abs_e1"]}
    return out


def markdown(rows: list[dict[str, object]], *, title: str = "", window: float = WINDOW) -> str:
    """The rows as a markdown table, one line per (rate, discretisation, engine).

    Args:
        rows: :func:`compare`'s rows.
        title: a heading line above the table ("" for none).
        window: the steady-state window the rows were measured with, s (for the column heads).
    """
    head = ("| rate | law | engine | TV(u)/T (N m/s) | max\\|s\\| last "
            f"{window:g} s (rad/s) | max\\|e1\\| last {window:g} s (rad) | max\\|e1\\| run (rad) | "
            "max\\|x_MuJoCo - x_ODE\\| (rad) |")  # fmt: skip
    lines = [f"**{title}**", ""] if title else []
    lines += [head, "|" + "---|" * 8]
    for r in rows:
        for name in ("ode", "mujoco"):
            if name not in r:
                continue
            m = r[name]
            agree = f"{r['agreement']:.2g}" if "agreement" in r and name == "mujoco" else ""
            lines.append(
                f"| {r['rate_hz'] / 1000:g} kHz | {r['discretization']} | {name} | {m['tv_u_per_s']:.4g} | "
                f"{m['tail_max_abs_s']:.4g} | {m['tail_max_abs_e1']:.4g} | {m['max_abs_e1']:.4g} | {agree} |"
            )
    return "\n".join(lines)


def check_section(sc) -> dict[str, object] | None:
    """The comparison at the design's own rate in the ODE engine, for ``check``'s report (None: not asked).

    Only a sampled controller with a law that has an implicit form gets one.

    Args:
        sc: the design (:class:`~smc_mujoco.servo.scenario.Scenario`).
    """
    if sc.sample_rate is None or sc.law not in IMPLICIT_LAWS or sc.duration <= WINDOW:
        return None
    rows = compare(sc, (sc.sample_rate,), engines=("ode",))
    return {"rate_hz": sc.sample_rate, "law": sc.law, "file_discretization": sc.discretization,
            "window_s": WINDOW, "engine": "ode", "rows": rows, "ratios": ratios(rows)[sc.sample_rate]}  # fmt: skip


def sampled_report(sc) -> dict[str, object] | None:
    """report.json's ``sampled`` section of ``check``: the hold bound and the comparison (None: continuous).

    Args:
        sc: the design (:class:`~smc_mujoco.servo.scenario.Scenario`).
    """
    if sc.sample_rate is None:
        return None
    from smc_mujoco.theory.hold import hold_bound

    bound = hold_bound(sc)
    why = "" if sc.law in IMPLICIT_LAWS else f"the {sc.law} law has no implicit form (allowed: sgn, sat)"
    return {"rate_hz": sc.sample_rate, "discretization": sc.discretization,
            "hold_bound": None if bound is None else {**bound.as_dict(), "text": bound.line()},
            "comparison": check_section(sc), "comparison_why": why}  # fmt: skip


def sampled_markdown(section: dict[str, object] | None) -> list[str]:
    """report.md's lines of :func:`sampled_report`'s section (none for a continuous controller).

    Args:
        section: the ``sampled`` section of report.json, or None.
    """
    if not section:
        return []
    out = ["## Sampled controller", "",
           f"{section['rate_hz']:g} Hz, zero-order hold, {section['discretization']} discretisation."]  # fmt: skip
    bound = section.get("hold_bound")
    out.append(f"Hold bound: {bound['text']}." if bound else "Hold bound: not covered: the design has no case.")
    out.append("")
    comp = section.get("comparison")
    if comp:
        r = comp["ratios"]
        out += [markdown(comp["rows"], window=comp["window_s"]), "",
                f"Explicit TV(u)/T is {r['tv_ratio']:.3g} times implicit's; implicit's max|e1| in the last "
                f"{comp['window_s']:g} s is {r['tail_e1_change']:+.3g} rad from explicit's (ODE engine, the design's "
                "nominal plant; the box's runs use the file's discretisation).", ""]  # fmt: skip
    else:
        out += [f"Explicit against implicit: not run ({section.get('comparison_why') or 'no implicit form'}).", ""]
    return out


__all__ = ["METRICS", "RATES", "WINDOW", "check_section", "compare", "markdown", "ratios", "sampled_markdown",
           "sampled_report"]
