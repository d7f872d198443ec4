"""The figures of one design (``smc-mujoco check``): tracking, errors, control and the phase plane with its sets.

The same panels as the paper's figures (:mod:`smc_mujoco.outputs.figures`), for any scenario: every
engine's run overlaid, the scenario's own reference, its design's sets.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

from smc_mujoco.errors import UsageError
from smc_mujoco.files import ensure_dir
from smc_mujoco.outputs.figures import new_figure, phase_panel, plot_series, save_png, time_panel
from smc_mujoco.outputs.style import REFERENCE_COLOR
from smc_mujoco.servo.scenario import Scenario
from smc_mujoco.sim.trajectory import Trajectory


def write_design_figures(
    fig_dir: str | os.PathLike[str], runs: Mapping[str, Trajectory], scenario: Scenario
) -> list[Path]:
    """Write ``tracking.png`` (x with x_d, e1, s, u against t) and ``phase.png`` (the error phase plane with the
    design's sets, and beside it a zoom into the design's smallest set with the last second of the runs).

    Args:
        fig_dir: output folder (created).
        runs: label -> single-plant trajectory of ``scenario``; every label is overlaid.
        scenario: the scenario they ran (its reference's kind, lambda and sets).

    Returns:
        the two PNG paths.

    Raises:
        UsageError: no run, a multi-plant trajectory or an unwritable folder.
    """
    if not runs or any(tr.n_plants != 1 for tr in runs.values()):
        raise UsageError("the design's figures need at least one single-plant run")
    d = Path(ensure_dir(fig_dir))
    first = next(iter(runs.values()))
    fig = new_figure((11.0, 7.5))
    (a, b), (c, e) = fig.subplots(2, 2)
    time_panel(a, runs, "x", ylabel="x (rad)")
    plot_series(a, first.t, first.xd, None, color=REFERENCE_COLOR, lw=3.0, zorder=1,
            label=f"x_d ({scenario.reference.kind})")  # fmt: skip
    a.legend(loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2, fontsize=8, frameon=False)
    a.set_title("a) position and desired position", fontsize=10)
    time_panel(b, runs, "e1", ylabel="e1 (rad)", stat=("max_abs_e1", "rad"))
    b.set_title("b) position error", fontsize=10)
    time_panel(c, runs, "s", ylabel="s = e2 + λ e1 (rad/s)", stat=("max_abs_s", "rad/s"))
    c.set_title("c) switching function", fontsize=10)
    time_panel(e, runs, "u", ylabel="u (N m)", stat=("max_abs_u", "N m"))
    e.set_title("d) control torque", fontsize=10)
    tracking = save_png(fig, d / "tracking.png")
    fig = new_figure((13.0, 6.0))
    full, zoom = fig.subplots(1, 2)
    phase_panel(full, scenario, runs, title=f"a) {scenario.name}: error phase plane and the design's sets")
    inner = innermost_set(scenario)
    if inner is None:
        zoom.set_visible(False)
    else:
        phase_panel(zoom, scenario, runs, zoom=inner, title=f"b) zoom: {inner} and the last 1 s of the runs")
    return [tracking, save_png(fig, d / "phase.png")]


def innermost_set(scenario: Scenario) -> str | None:
    """The name of the design's smallest bounded set (the one a zoom frames): Δδ, else Θ or Ω; None without one."""
    from smc_mujoco.theory.sets import sets_for

    bounded = [st for st in sets_for(scenario) if st.bounded]
    if not bounded:
        return None
    return min(bounded, key=lambda st: st.e1_max * max(st.s_hi - st.s_lo, 1e-300)).name
