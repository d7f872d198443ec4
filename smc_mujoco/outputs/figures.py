"""PNG figures like the paper's Figs. 2-9, every engine overlaid (matplotlib, Agg, no pyplot).

:func:`write_paper_figures` takes ``runs[scenario_name][label] = Trajectory`` (single-plant runs;
labels such as ``"ode"``, ``"mujoco/callback"``, ``"mujoco/native"``) and writes one PNG per
paper figure whose scenarios are present (:data:`PAPER_FIGURE_SPECS`). Files are written atomically.

Colours, dash patterns and widths come from :mod:`smc_mujoco.outputs.style` (the recordings use the
same); the phase planes are drawn in the scaled coordinates (lambda e1, e2) of
:mod:`smc_mujoco.outputs.phase_plane`, framed and ticked as in the recordings, with e1 in rad on the
top axis for comparison with the paper's (e1, e2) plots.

Long signals are decimated for drawing with :func:`smc_mujoco.outputs.decimate.minmax_indices` (the
minimum and maximum of every time bin are kept, so peaks and chattering envelopes are drawn
exactly), after cutting to the plotted window, so a 0.05 s zoom keeps its full resolution.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from smc_mujoco.errors import UsageError
from smc_mujoco.files import atomic_path, ensure_dir
from smc_mujoco.outputs.decimate import minmax_indices
from smc_mujoco.outputs.phase_plane import phase_frame, phase_geometry, tick_text
from smc_mujoco.outputs.style import REFERENCE_COLOR, SET_COLORS, SET_DASHES, SET_FILL_ALPHA, SET_WIDTHS, run_styles
from smc_mujoco.printed import FIG_E1_MAX, FIG_E2_MAX, TRACK_T, U_BOUND
from smc_mujoco.servo.scenario import SCENARIOS, Scenario
from smc_mujoco.sim.trajectory import Trajectory
from smc_mujoco.theory.sets import sets_for

#: Resolution of every figure, dots per inch (figure sizes are in inches, so pixels = size x DPI).
DPI = 100

#: Points kept per drawn signal (per plotted window).
PLOT_POINTS = 3000

_TEXT_BOX = {"facecolor": "white", "alpha": 0.85, "lw": 0, "pad": 1.5}  # guide labels stay legible over lines


@dataclass(frozen=True)
class FigureSpec:
    """One of the paper's figures.

    Attributes:
        number: the paper's figure number.
        filename: PNG name.
        scenarios: the scenarios it needs (all must be present in ``runs``).
        size: (width, height), inches.
        caption: what it shows.
    """

    number: int
    filename: str
    scenarios: tuple[str, ...]
    size: tuple[float, float]
    caption: str


#: The paper's Figs. 2-9 as this module draws them.
PAPER_FIGURE_SPECS: tuple[FigureSpec, ...] = (
    FigureSpec(2, "fig2_position.png", ("A-origin",), (11.0, 4.2), "position and its error, e(0) = (0, 0)"),
    FigureSpec(3, "fig3_velocity.png", ("A-origin",), (11.0, 4.2), "velocity and its error, e(0) = (0, 0)"),
    FigureSpec(4, "fig4_phase.png", ("A-origin",), (6.0, 5.2), "error phase plane, e(0) = (0, 0)"),
    FigureSpec(5, "fig5_phase.png", ("A-edge-pos", "A-edge-neg"), (11.0, 4.8), "error phase plane from the edge of Δδ"),
    FigureSpec(6, "fig6_response.png", ("B-1",), (11.0, 4.2), "response from e(0) = (0.035, 0), sgn law"),
    FigureSpec(7, "fig7_phase.png", ("B-1", "B-2", "B-3"), (15.0, 4.8), "error phase plane, sgn law, three starts"),
    FigureSpec(8, "fig8_phase.png", ("C-1",), (11.0, 4.8), "error phase plane, atan law with k = 57: full and zoom"),
    FigureSpec(9, "fig9_control.png", ("C-1",), (11.0, 4.2), "control action of Eq. 35: 1 s and 0.05 s"),
)


def new_figure(size: tuple[float, float]) -> Any:
    """A matplotlib figure on the Agg canvas (no display, no pyplot state), constrained layout, :data:`DPI`.

    Args:
        size: (width, height), inches.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def save_png(fig: Any, path: Path) -> Path:
    """Write ``fig`` to ``path`` as PNG at :data:`DPI`, atomically (:func:`smc_mujoco.files.atomic_path`).

    Args:
        fig: the figure (:func:`new_figure`).
        path: the file to write.

    Returns:
        ``path``.
    """
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=DPI)
    return path


def _window(t: NDArray[np.float64], t0: float, t1: float) -> slice:
    i0 = int(np.searchsorted(t, t0 - 1e-12, side="left"))
    i1 = int(np.searchsorted(t, t1 + 1e-12, side="right"))
    return slice(i0, max(i1, i0 + 1))


def plot_series(
    ax: Any, t: NDArray[np.float64], y: NDArray[np.float64], window: tuple[float, float] | None, **kw: Any
) -> None:
    """Plot ``y`` against ``t``, decimated to :data:`PLOT_POINTS` by min/max (every peak kept).

    Args:
        ax: the matplotlib axes.
        t: (n,) times, s.
        y: (n,) values.
        window: (t0, t1) to draw, s; None for the whole series.
        kw: matplotlib line keywords.
    """
    sl = _window(t, *window) if window else slice(None)
    tt, yy = t[sl], y[sl]
    idx = minmax_indices(yy, PLOT_POINTS)
    ax.plot(tt[idx], yy[idx], **kw)


def _styles(labels: Sequence[str]) -> dict[str, dict[str, Any]]:
    """matplotlib keywords of each run's line (:func:`smc_mujoco.outputs.style.run_styles`)."""
    return {
        lab: {"color": st.color, "ls": st.dash, "lw": st.width, "zorder": 4 + st.order}
        for lab, st in run_styles(labels).items()
    }


def time_panel(
    ax: Any,
    runs: Mapping[str, Trajectory],
    attr: str,
    *,
    ylabel: str,
    ref: str | None = None,
    window: tuple[float, float] | None = None,
    stat: tuple[str, str] | None = None,
) -> None:
    """Signal ``attr`` of every run against time.

    Args:
        ax: the matplotlib axes.
        runs: label -> trajectory (plant 0 is drawn), in legend order.
        attr: the :class:`~smc_mujoco.sim.trajectory.Trajectory` attribute to draw (``"x"``, ``"e1"``, ``"u"``).
        ylabel: the axis label, with its unit.
        ref: add the reference (``"xd"`` or ``"vd"``).
        window: (t0, t1) to draw, s; None for the whole run.
        stat: (key of :attr:`Trajectory.stats`, unit): each run's value goes into its legend entry
            (per-step statistics, exact even when the recording is strided).
    """
    styles = _styles(list(runs))
    first = next(iter(runs.values()))
    if ref is not None:
        plot_series(ax, first.t, getattr(first, ref), window, color=REFERENCE_COLOR, lw=3.0,
                    label=f"{ref[0]}_d (Eq. 29)")
    for lab, tr in runs.items():
        text = lab if stat is None else f"{lab}: max |{attr}| = {float(tr.stats[stat[0]][0]):.3g} {stat[1]}"
        plot_series(ax, tr.t, getattr(tr, attr)[0], window, label=text, **styles[lab])
    ax.set_xlabel("t (s)")
    ax.set_ylabel(ylabel)
    if window:
        ax.set_xlim(*window)
    else:
        ax.set_xlim(float(first.t[0]), float(first.t[-1]))
    ax.grid(True, alpha=0.3)
    # below the axes: the traces fill the panel, a legend inside would hide them
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2, fontsize=8, frameon=False)


def _bound_lines(ax: Any, bound: float, text: str) -> None:
    for b in (bound, -bound):
        ax.axhline(b, color="k", ls=":", lw=0.9)
    ax.text(0.99, 0.98, text, transform=ax.transAxes, ha="right", va="top", fontsize=8, bbox=_TEXT_BOX)


def phase_panel(
    ax: Any,
    scenario: Scenario,
    runs: Mapping[str, Trajectory],
    *,
    zoom: str | None = None,
    title: str = "",
) -> None:
    """Error phase plane (lambda e1, e2) with the scenario's sets, s = 0 and every run.

    Args:
        ax: the matplotlib axes.
        scenario: the design whose sets are drawn (:func:`~smc_mujoco.theory.sets.sets_for`), and its lambda.
        runs: label -> trajectory (plant 0 is drawn), in legend order.
        zoom: None frames the sets and the whole paths (as the recordings do); ``"Delta"`` frames
            Δδ and the last 1 s of the paths (the paper's Fig. 8b: the omega-limit set).
        title: the panel's title.
    """
    styles = _styles(list(runs))
    geo = phase_geometry(scenario.lam, sets_for(scenario), list(runs.values()))
    for st, poly in geo.sets:
        color = SET_COLORS[st.name]
        # the narrower outline on top: Theta runs along Omega's edges
        w = SET_WIDTHS[st.name]
        ax.plot(poly[:, 0], poly[:, 1], color=color, ls=SET_DASHES[st.name], lw=w, zorder=2.0 + 1.0 / w, label=st.label)
        ax.fill(poly[:, 0], poly[:, 1], color=color, alpha=SET_FILL_ALPHA, lw=0, zorder=1.0)
    for lab, path in zip(runs, geo.paths, strict=True):
        idx = minmax_indices(path.T, 2 * PLOT_POINTS)
        ax.plot(path[idx, 0], path[idx, 1], label=lab, **styles[lab])
        ax.plot(path[0, 0], path[0, 1], "o", color=styles[lab]["color"], ms=5, zorder=styles[lab]["zorder"])
    frame = geo.frame
    if zoom is not None:
        tails = [p[tr.t >= tr.t[-1] - 1.0] for tr, p in zip(runs.values(), geo.paths, strict=True)]
        frame = phase_frame([poly for st, poly in geo.sets if st.name == zoom] + tails)
    line = frame.switching_line()
    # s = 0 in neutral grey, under the sets: Theta's closed face lies on it
    ax.plot(line[:, 0], line[:, 1], color="0.35", lw=1.0, ls=":", label="s = 0", zorder=1.5)
    ax.set_xlim(frame.x0, frame.x1)
    ax.set_ylim(frame.y0, frame.y1)
    xs, ys = frame.ticks(frame.x0, frame.x1), frame.ticks(frame.y0, frame.y1)
    ax.set_xticks(xs, [tick_text(v, frame.step) for v in xs])
    ax.set_yticks(ys, [tick_text(v, frame.step) for v in ys])
    ax.axhline(0, color="0.6", lw=0.6)
    ax.axvline(0, color="0.6", lw=0.6)
    lam = scenario.lam
    ax.set_xlabel(f"lambda e1 = {lam:g} e1 (rad/s)")
    ax.set_ylabel("e2 = v - v_d (rad/s)")
    top = ax.secondary_xaxis("top", functions=(lambda x: x / lam, lambda x: x * lam))
    top.set_xlabel("e1 = x - x_d (rad)", fontsize=8)
    top.tick_params(labelsize=7)
    ax.grid(True, alpha=0.3)
    ax.set_title(title, fontsize=10)
    # below the axes: inside, "best" still lands on a set's corner or the path (the sets fill the frame)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2, fontsize=7, frameon=False)


def _e0_text(sc: Scenario) -> str:
    return f"e(0) = ({sc.e0[0]:.4g}, {sc.e0[1]:.4g})"


# --------------------------------------------------------------------------- the paper's figures


def _fig2(fig: Any, runs: Mapping[str, Mapping[str, Trajectory]], scs: Mapping[str, Scenario]) -> None:
    r = runs["A-origin"]
    a, b = fig.subplots(1, 2)
    time_panel(a, r, "x", ylabel="x (rad)", ref="xd")
    a.set_title("a) position and desired position (Eq. 29)", fontsize=10)
    time_panel(b, r, "e1", ylabel="e1 (rad)", stat=("max_abs_e1", "rad"))
    _bound_lines(b, FIG_E1_MAX, f"paper: |e1| <= {FIG_E1_MAX:g} rad")
    b.set_title("b) position error", fontsize=10)


def _fig3(fig: Any, runs: Mapping[str, Mapping[str, Trajectory]], scs: Mapping[str, Scenario]) -> None:
    r = runs["A-origin"]
    a, b = fig.subplots(1, 2)
    time_panel(a, r, "v", ylabel="v (rad/s)", ref="vd")
    a.set_title("a) velocity and desired velocity (Eq. 29)", fontsize=10)
    time_panel(b, r, "e2", ylabel="e2 (rad/s)", stat=("max_abs_e2", "rad/s"))
    _bound_lines(b, FIG_E2_MAX, f"paper: |e2| <= {FIG_E2_MAX:g} rad/s")
    b.set_title("b) velocity error", fontsize=10)


def _fig4(fig: Any, runs: Mapping[str, Mapping[str, Trajectory]], scs: Mapping[str, Scenario]) -> None:
    phase_panel(fig.subplots(1, 1), scs["A-origin"], runs["A-origin"])


def _fig5(fig: Any, runs: Mapping[str, Mapping[str, Trajectory]], scs: Mapping[str, Scenario]) -> None:
    for ax, name, tag in zip(fig.subplots(1, 2), ("A-edge-pos", "A-edge-neg"), "ab", strict=True):
        phase_panel(ax, scs[name], runs[name], title=f"{tag}) {_e0_text(scs[name])}")


def _fig6(fig: Any, runs: Mapping[str, Mapping[str, Trajectory]], scs: Mapping[str, Scenario]) -> None:
    r = runs["B-1"]
    a, b = fig.subplots(1, 2)
    win = (0.0, 0.5)
    time_panel(a, r, "x", ylabel="x (rad)", ref="xd", window=win)
    a.set_title("a) position", fontsize=10)
    time_panel(b, r, "v", ylabel="v (rad/s)", ref="vd", window=win)
    b.set_title("b) velocity", fontsize=10)
    for ax in (a, b):
        ax.axvline(TRACK_T, color="k", ls=":", lw=0.9)
        ax.text(
            TRACK_T,
            0.02,
            f" paper: tracks by {TRACK_T:g} s",
            transform=ax.get_xaxis_transform(),
            fontsize=8,
        )


def _fig7(fig: Any, runs: Mapping[str, Mapping[str, Trajectory]], scs: Mapping[str, Scenario]) -> None:
    for ax, name, tag in zip(fig.subplots(1, 3), ("B-1", "B-2", "B-3"), "abc", strict=True):
        phase_panel(ax, scs[name], runs[name], title=f"{tag}) {_e0_text(scs[name])}")


def _fig8(fig: Any, runs: Mapping[str, Mapping[str, Trajectory]], scs: Mapping[str, Scenario]) -> None:
    a, b = fig.subplots(1, 2)
    phase_panel(a, scs["C-1"], runs["C-1"], title=f"a) full phase plot, {_e0_text(scs['C-1'])}")
    phase_panel(b, scs["C-1"], runs["C-1"], zoom="Delta", title="b) around the origin: Δδ and the last 1 s")


def _fig9(fig: Any, runs: Mapping[str, Mapping[str, Trajectory]], scs: Mapping[str, Scenario]) -> None:
    r = runs["C-1"]
    a, b = fig.subplots(1, 2)
    time_panel(a, r, "u", ylabel="u (N m)", window=(0.0, 1.0))
    a.set_title("a) 1 s", fontsize=10)
    time_panel(b, r, "u", ylabel="u (N m)", window=(0.0, 0.05))
    b.set_title("b) 0.05 s", fontsize=10)
    for ax in (a, b):
        _bound_lines(ax, U_BOUND, f"paper: |u| <= {U_BOUND:g} N m after 0.05 s")
    a.axvline(0.05, color="k", ls=":", lw=0.9)


_DRAW: dict[int, Callable[[Any, Mapping[str, Mapping[str, Trajectory]], Mapping[str, Scenario]], None]] = {
    2: _fig2,
    3: _fig3,
    4: _fig4,
    5: _fig5,
    6: _fig6,
    7: _fig7,
    8: _fig8,
    9: _fig9,
}


def _check_runs(runs: Mapping[str, Mapping[str, Trajectory]]) -> None:
    for name, by_label in runs.items():
        if not by_label:
            raise UsageError(f"runs[{name!r}] is empty; give at least one trajectory per scenario")
        for lab, tr in by_label.items():
            if tr.n_plants != 1:
                raise UsageError(f"runs[{name!r}][{lab!r}] has {tr.n_plants} plants; pass single-plant runs")


def write_paper_figures(
    fig_dir: str | os.PathLike[str],
    runs: Mapping[str, Mapping[str, Trajectory]],
    *,
    scenarios: Mapping[str, Scenario] | None = None,
) -> list[Path]:
    """Write the paper's Figs. 2-9 for the scenarios present in ``runs``.

    Args:
        fig_dir: output folder (created).
        runs: ``runs[scenario_name][label]`` = single-plant trajectory; every label is overlaid.
        scenarios: the scenarios by name, for their sets and lambda; default the paper's
            (:data:`smc_mujoco.servo.scenario.SCENARIOS`).

    Returns:
        the PNG paths written, in figure order. A figure whose scenarios are not all in ``runs``
        is skipped.

    Raises:
        UsageError: an empty run set, a multi-plant trajectory or an unwritable folder.
    """
    _check_runs(runs)
    scs = dict(SCENARIOS) if scenarios is None else dict(scenarios)
    out_dir = ensure_dir(fig_dir)
    written = []
    for spec in PAPER_FIGURE_SPECS:
        if not all(name in runs and name in scs for name in spec.scenarios):
            continue
        fig = new_figure(spec.size)
        _DRAW[spec.number](fig, runs, scs)
        fig.suptitle(f"Fig. {spec.number}: {spec.caption}", fontsize=12)
        written.append(save_png(fig, out_dir / spec.filename))
    return written
