"""Rerun recordings of finished runs: one ``.rrd`` per scenario, every engine overlaid.

:func:`write_recording` takes one or more single-plant :class:`~smc_mujoco.sim.trajectory.Trajectory`
objects of the same scenario (one per engine or friction mode) and writes a file that
``rerun FILE`` opens in the intended layout (the blueprint from :func:`build_blueprint` is
embedded). Nothing here runs inside a simulation loop: whole signals go in with
``send_columns``.

Entities (``<run>`` is the run's label with ``/`` replaced by ``-``, e.g. ``mujoco-callback``):

- ``/timeseries/<signal>/<run>`` for the signals of :data:`SIGNALS` (x, v, e1, e2, s, u,
  friction), plus ``/timeseries/x/reference`` and ``/timeseries/v/reference`` (Eq. 29);
- ``/phase/plane/...``: the error phase plane in scaled coordinates (lambda e1, e2), both in
  rad/s, so that the 2D view's 1:1 aspect shows the sets undistorted (``/phase/plane`` carries a
  static y flip, since the 2D view's y axis points down; the logged values are the true ones):
  set boundaries ``sets/<name>``, the switching line ``switching_line``, hand-drawn ``grid``,
  ``axes``, ``ticks``, ``titles`` and the sets' names ``notes``; each run's path ``path/<run>``
  (static), its start ``start/<run>`` and its current state ``state/<run>`` (on the timeline);
- ``/arm/...``: the rotor arm of each run, turned by x about the hinge axis z (true angle; a
  protractor ``/arm/scale`` marks degrees, since |x| stays below about 2 degrees);
- ``/summary``: a Markdown table of the runs' maxima and set verdicts;
- recording properties ``scenario``, ``plant``, ``gains``, ``run_<run>``, ``decimation``, ``versions``.

Decimation: a signal with more than ``max_points`` samples keeps, per time bin, its minimum
and maximum (:mod:`smc_mujoco.outputs.decimate`): every time series has exactly
``decimated_length(n, max_points)`` rows, the phase path and the moving state
``decimated_length(n, max_points, k=2)`` (e1 and e2 binned together), the arm the rows of x.
"""

from __future__ import annotations

import math
import os
import uuid
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from smc_mujoco.errors import UsageError
from smc_mujoco.outputs.decimate import minmax_indices
from smc_mujoco.outputs.files import atomic_path, format_value, stopped_writing, versions
from smc_mujoco.printed import PAPER_FIGURES
from smc_mujoco.sim.scenario import Scenario
from smc_mujoco.sim.trajectory import Trajectory

APP_ID = "smc-mujoco"
TIMELINE = "time"
#: Root of the phase-plane entities (it carries the y flip, see :func:`_log_phase`).
PHASE = "phase/plane"

#: Default budget of samples per recorded signal (see the module docstring).
DEFAULT_MAX_POINTS = 4000

#: Recorded time series: (entity name, Trajectory attribute, view title).
SIGNALS: tuple[tuple[str, str, str], ...] = (
    ("x", "x", "position x and x_d (rad)"),
    ("v", "v", "velocity v and v_d (rad/s)"),
    ("e1", "e1", "e1 = x - x_d (rad)"),
    ("e2", "e2", "e2 = v - v_d (rad/s)"),
    ("s", "s", "s = e2 + lambda e1 (rad/s)"),
    ("u", "u", "control u (N m)"),
    ("friction", "friction", "friction torque F(v) (N m)"),
)

#: Colours of the runs, in order (RGB).
RUN_COLORS: tuple[tuple[int, int, int], ...] = (
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
)
REFERENCE_COLOR = (170, 170, 170)

#: Colours of the invariant sets by name (RGB).
SET_COLORS: dict[str, tuple[int, int, int]] = {
    "Theta": (188, 128, 255),
    "Gamma": (120, 200, 230),
    "Delta": (60, 220, 120),
    "Omega": (255, 90, 90),
}
_SET_FALLBACK_COLOR = (230, 200, 80)

#: Points per edge of a set's boundary polygon (the edges are straight: 1 gives the bare corners).
BOUNDARY_POINTS = 1

_ARM_LENGTH = 1.0  # m (display geometry only)
_ARM_SPACING = 0.12  # m between the stacked arms of the runs


@dataclass(frozen=True)
class _Run:
    """One single-plant trajectory with its display name."""

    traj: Trajectory
    label: str
    slug: str
    color: tuple[int, int, int]


def default_label(traj: Trajectory) -> str:
    """``"ode"`` for the ODE with Eq. 27 friction, else ``"<engine>/<friction mode>"``."""
    if traj.engine == "ode" and traj.friction_mode == "callback":
        return "ode"
    return f"{traj.engine}/{traj.friction_mode}"


def entity_name(label: str) -> str:
    """The entity-path component of a run label (``/`` would nest, other odd characters would be escaped)."""
    out = "".join(c if (c.isalnum() or c in "-_.") else "-" for c in label.replace("/", "-"))
    return out or "run"


def _runs(trajs: Sequence[Trajectory], labels: Sequence[str] | None) -> list[_Run]:
    if len(trajs) == 0:
        raise UsageError("write_recording needs at least one trajectory")
    for i, tr in enumerate(trajs):
        if tr.n_plants != 1:
            raise UsageError(f"trajectory {i} has {tr.n_plants} plants; pass single-plant runs (Trajectory.plant(i))")
    if labels is None:
        names = [default_label(tr) for tr in trajs]
        seen: dict[str, int] = {}
        for i, name in enumerate(names):
            seen[name] = seen.get(name, 0) + 1
            if seen[name] > 1:
                names[i] = f"{name}#{seen[name]}"
    else:
        names = [str(lab) for lab in labels]
        if len(names) != len(trajs):
            raise UsageError(f"labels has {len(names)} entries for {len(trajs)} trajectories; give one per trajectory")
    slugs = [entity_name(n) for n in names]
    if len(set(slugs)) != len(slugs) or "reference" in slugs:
        raise UsageError(f"labels={names!r} must be distinct (after '/' -> '-') and not 'reference'")
    return [
        _Run(tr, name, slug, RUN_COLORS[i % len(RUN_COLORS)])
        for i, (tr, name, slug) in enumerate(zip(trajs, names, slugs, strict=True))
    ]


# --------------------------------------------------------------------------- layout


def build_blueprint(scenario: Scenario, frame: PhaseFrame | None = None) -> Any:
    """The viewer layout: the seven time series on the left, phase plane and arm on the right.

    Args:
        scenario: the scenario (names the views).
        frame: the phase plane's drawn extent (from :func:`phase_geometry`); None lets the viewer fit.

    Returns:
        a ``rerun.blueprint.Blueprint``.
    """
    import rerun.blueprint as rrb

    bounds = None
    if frame is not None:
        # the view sees the plane after the y flip; leave room for the tick labels and titles
        m = 1.2 * frame.step
        bounds = rrb.VisualBounds2D(x_range=[frame.x0 - m, frame.x1 + 0.5 * m], y_range=[-frame.y1 - m, -frame.y0 + m])
    series = [
        rrb.TimeSeriesView(origin=f"/timeseries/{name}", name=title, plot_legend=rrb.PlotLegend(visible=True))
        for name, _, title in SIGNALS
    ]
    phase = rrb.Spatial2DView(
        origin="/phase",
        name=f"{scenario.name}: phase plane (lambda e1, e2), rad/s, lambda = {scenario.lam:g} 1/s",
        visual_bounds=bounds,
    )
    arm = rrb.Spatial3DView(
        origin="/arm",
        name="rotor arm (turns with x, true angle)",
        eye_controls=rrb.EyeControls3D(position=[0.55, -0.9, 0.7], look_target=[0.6, 0.0, 0.15], eye_up=[0, 0, 1]),
    )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Grid(*series, rrb.TextDocumentView(origin="/summary", name="summary"), grid_columns=2, name="signals"),
            rrb.Vertical(phase, arm, row_shares=[2, 1]),
            column_shares=[3, 2],
        ),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed", timeline=TIMELINE, play_state="paused"),
    )


# --------------------------------------------------------------------------- geometry


def _nice_step(span: float, target: int = 8) -> float:
    """A 1-2-5 step giving about ``target`` ticks over ``span``."""
    raw = span / max(target, 1)
    mag = 10.0 ** math.floor(math.log10(raw))
    for m in (1.0, 2.0, 5.0, 10.0):
        if raw <= m * mag:
            return m * mag
    return 10.0 * mag


def set_boundaries(scenario: Scenario) -> list[tuple[str, str, NDArray[np.float64]]]:
    """Boundary polygons of the invariant sets that apply to ``scenario``.

    Args:
        scenario: the scenario (:func:`smc_mujoco.theory.sets.sets_for` decides which sets apply; Gamma,
            a strip, comes clipped to the e1 extent that module gives it).

    Returns:
        ``[(name, label, (4 BOUNDARY_POINTS + 1, 2) closed polygon in (e1 rad, e2 rad/s))]``; empty if
        the sets module is absent.
    """
    try:
        from smc_mujoco.theory import sets
    except ImportError:
        return []
    return [
        (st.name, st.label, np.asarray(st.boundary(n=BOUNDARY_POINTS), dtype=np.float64))
        for st in sets.sets_for(scenario)
    ]


@dataclass(frozen=True)
class PhaseFrame:
    """The drawn extent of the phase plane, scaled coordinates (lambda e1, e2), rad/s."""

    x0: float
    x1: float
    y0: float
    y1: float
    step: float

    def ticks(self, lo: float, hi: float) -> NDArray[np.float64]:
        """Multiples of ``step`` in [lo, hi]."""
        k0, k1 = math.ceil(lo / self.step - 1e-9), math.floor(hi / self.step + 1e-9)
        return np.arange(k0, k1 + 1) * self.step


def phase_frame(points: Sequence[NDArray[np.float64]]) -> PhaseFrame:
    """A frame around ``points`` ((M, 2) arrays in scaled coordinates) with 1-2-5 grid steps."""
    finite = [p[np.all(np.isfinite(p), axis=1)] for p in points if len(p)]
    allp = np.concatenate(finite) if finite else np.zeros((1, 2))
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    span = float(max(hi[0] - lo[0], hi[1] - lo[1], 1e-9))
    step = _nice_step(span)
    pad = 0.5 * step
    # snap outwards to the grid so the frame ends on grid lines
    x0, y0 = (np.floor((lo - pad) / step) * step).tolist()
    x1, y1 = (np.ceil((hi + pad) / step) * step).tolist()
    return PhaseFrame(x0, x1, y0, y1, step)


def _tick_text(v: float, step: float) -> str:
    """A tick value with as many decimals as the 1-2-5 ``step`` needs (one significant digit)."""
    if abs(v) < 1e-9 * step:
        return "0"
    if 1e-3 <= step and abs(v) < 1e4:
        return f"{v:.{max(0, -math.floor(math.log10(step)))}f}"
    return f"{v:.2g}"


# --------------------------------------------------------------------------- data


@dataclass(frozen=True)
class PhaseGeometry:
    """What the phase plane shows, in scaled coordinates (lambda e1, e2), rad/s.

    Attributes:
        paths: one (n_i, 2) array per run, every recorded sample.
        sets: ``(name, label, (M, 2) polygon)`` per set (see :func:`set_boundaries`), scaled.
        frame: the drawn extent and grid step.
    """

    paths: tuple[NDArray[np.float64], ...]
    sets: tuple[tuple[str, str, NDArray[np.float64]], ...]
    frame: PhaseFrame


def phase_geometry(scenario: Scenario, trajs: Sequence[Trajectory]) -> PhaseGeometry:
    """Scale the runs' errors and the scenario's sets to (lambda e1, e2) and frame them.

    Args:
        scenario: the scenario (its lambda and sets).
        trajs: single-plant trajectories.
    """
    lam = scenario.lam
    paths = tuple(np.stack([lam * tr.e1[0], tr.e2[0]], axis=1) for tr in trajs)
    sets_ = tuple((n, lab, np.stack([lam * p[:, 0], p[:, 1]], axis=1)) for n, lab, p in set_boundaries(scenario))
    return PhaseGeometry(paths, sets_, phase_frame([p for _, _, p in sets_] + list(paths)))


def _log_phase(
    rec: Any, rr: Any, scenario: Scenario, runs: list[_Run], geo: PhaseGeometry, max_points: int | None
) -> dict[str, int]:
    lam = scenario.lam
    frame = geo.frame
    step = frame.step
    # the 2D view's y axis points down: one static flip keeps the logged data in true (lambda e1, e2)
    rec.log(PHASE, rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)

    # hand-drawn grid, axes, ticks and titles: the 2D view draws none
    xs, ys = frame.ticks(frame.x0, frame.x1), frame.ticks(frame.y0, frame.y1)
    grid = [[[x, frame.y0], [x, frame.y1]] for x in xs] + [[[frame.x0, y], [frame.x1, y]] for y in ys]
    rec.log(
        f"{PHASE}/grid",
        rr.LineStrips2D(grid, colors=[55, 55, 55], radii=rr.Radius.ui_points(0.5), draw_order=0.0),
        static=True,
    )
    axes = []
    if frame.y0 <= 0.0 <= frame.y1:
        axes.append([[frame.x0, 0.0], [frame.x1, 0.0]])
    if frame.x0 <= 0.0 <= frame.x1:
        axes.append([[0.0, frame.y0], [0.0, frame.y1]])
    rec.log(
        f"{PHASE}/axes",
        rr.LineStrips2D(axes, colors=[150, 150, 150], radii=rr.Radius.ui_points(1.0), draw_order=1.0),
        static=True,
    )
    tick_pos = [[x, frame.y0 - 0.3 * step] for x in xs] + [[frame.x0 - 0.45 * step, y] for y in ys]
    tick_txt = [_tick_text(x, step) for x in xs] + [_tick_text(y, step) for y in ys]
    rec.log(
        f"{PHASE}/ticks",
        rr.Points2D(
            tick_pos, labels=tick_txt, colors=[200, 200, 200], radii=rr.Radius.ui_points(0.1), show_labels=True
        ),
        static=True,
    )
    rec.log(
        f"{PHASE}/titles",
        rr.Points2D(
            [[0.5 * (frame.x0 + frame.x1), frame.y0 - 0.8 * step], [frame.x0, frame.y1 + 0.45 * step]],
            labels=[f"lambda e1 = {lam:g} e1 (rad/s)", "e2 = v - v_d (rad/s)"],
            colors=[235, 235, 235],
            radii=rr.Radius.ui_points(0.1),
            show_labels=True,
        ),
        static=True,
    )
    # s = 0 is e2 = -lambda e1, i.e. the line Y = -X in scaled coordinates, clipped to the frame
    lo_x, hi_x = max(frame.x0, -frame.y1), min(frame.x1, -frame.y0)
    line = np.array([[lo_x, -lo_x], [hi_x, -hi_x]])
    rec.log(
        f"{PHASE}/switching_line",
        rr.LineStrips2D([line], colors=[230, 230, 230], radii=rr.Radius.ui_points(1.0), draw_order=2.0),
        static=True,
    )
    notes_pos, notes_txt, notes_col = [line[0] + 0.9 * (line[1] - line[0])], ["s = 0"], [(230, 230, 230)]
    for name, label, poly in geo.sets:
        color = SET_COLORS.get(name, _SET_FALLBACK_COLOR)
        rec.log(
            f"{PHASE}/sets/{name}",
            rr.LineStrips2D([poly], colors=[color], radii=rr.Radius.ui_points(2.0), draw_order=3.0),
            static=True,
        )
        # the set's name at its highest corner: labels at polygon centres would pile up at the origin
        top = poly[int(np.argmax(poly[:, 1]))].copy()
        # nested sets can share a corner (Theta is half of Omega for B-2): stack their names
        while any(np.allclose(top, q) for q in notes_pos):
            top[1] += 0.35 * step
        notes_pos.append(top)
        notes_txt.append(label)
        notes_col.append(color)
    rec.log(
        f"{PHASE}/notes",
        rr.Points2D(notes_pos, labels=notes_txt, colors=notes_col, radii=rr.Radius.ui_points(2.0), show_labels=True),
        static=True,
    )

    rows: dict[str, int] = {}
    for r, pts in zip(runs, geo.paths, strict=True):
        idx = minmax_indices(pts.T, max_points)
        p = pts[idx]
        rec.log(
            f"{PHASE}/path/{r.slug}",
            rr.LineStrips2D([p], colors=[r.color], radii=rr.Radius.ui_points(1.0), draw_order=4.0),
            static=True,
        )
        rec.log(
            f"{PHASE}/start/{r.slug}",
            rr.Points2D([pts[0]], colors=[r.color], radii=rr.Radius.ui_points(4.0), draw_order=5.0),
            static=True,
        )
        rec.log(
            f"{PHASE}/state/{r.slug}",
            rr.Points2D.from_fields(
                colors=[r.color], radii=rr.Radius.ui_points(6.0), draw_order=6.0, labels=[r.label], show_labels=True
            ),
            static=True,
        )
        rec.send_columns(
            f"{PHASE}/state/{r.slug}",
            indexes=[rr.TimeColumn(TIMELINE, duration=r.traj.t[idx])],
            columns=rr.Points2D.columns(positions=p),
        )
        rows[f"{PHASE}/state/{r.slug}"] = len(idx)
    return rows


def _send_series(
    rec: Any, rr: Any, path: str, t: NDArray[np.float64], y: NDArray[np.float64], max_points: int | None
) -> int:
    idx = minmax_indices(y, max_points)
    rec.send_columns(
        path, indexes=[rr.TimeColumn(TIMELINE, duration=t[idx])], columns=rr.Scalars.columns(scalars=y[idx])
    )
    return len(idx)


def _log_series(rec: Any, rr: Any, runs: list[_Run], max_points: int | None) -> dict[str, int]:
    rows: dict[str, int] = {}
    ref = runs[0].traj
    for name, attr in (("x", "xd"), ("v", "vd")):
        path = f"timeseries/{name}/reference"
        rec.log(path, rr.SeriesLines(colors=[REFERENCE_COLOR], names=[f"{name}_d (Eq. 29)"], widths=[2.0]), static=True)
        rows[path] = _send_series(rec, rr, path, ref.t, getattr(ref, attr), max_points)
    for r in runs:
        for name, attr, _ in SIGNALS:
            path = f"timeseries/{name}/{r.slug}"
            rec.log(path, rr.SeriesLines(colors=[r.color], names=[r.label], widths=[1.0]), static=True)
            rows[path] = _send_series(rec, rr, path, r.traj.t, getattr(r.traj, attr)[0], max_points)
    return rows


def _log_arm(rec: Any, rr: Any, runs: list[_Run], max_points: int | None) -> dict[str, int]:
    L = _ARM_LENGTH
    rec.log(
        "arm/base",
        rr.Cylinders3D(lengths=[0.1], radii=[0.06], centers=[[0, 0, -0.05]], colors=[[110, 110, 110]]),
        static=True,
    )
    # protractor: a tick every half degree out to 3 degrees, at the arm tip (|x| <= ~2 deg here)
    ticks = []
    for deg in np.arange(-3.0, 3.0 + 1e-9, 0.5):
        a = math.radians(deg)
        r0, r1 = (L * 1.02, L * (1.08 if deg % 1 == 0 else 1.05))
        ticks.append([[r0 * math.cos(a), r0 * math.sin(a), 0.0], [r1 * math.cos(a), r1 * math.sin(a), 0.0]])
    rec.log("arm/scale", rr.LineStrips3D(ticks, colors=[[200, 200, 200]], radii=rr.Radius.ui_points(1.0)), static=True)
    labels = [f"{d:+.0f} deg" for d in (-3, -2, -1, 0, 1, 2, 3)]
    pos = [
        [L * 1.13 * math.cos(math.radians(d)), L * 1.13 * math.sin(math.radians(d)), 0.0]
        for d in (-3, -2, -1, 0, 1, 2, 3)
    ]
    rec.log(
        "arm/scale_labels",
        rr.Points3D(pos, labels=labels, radii=rr.Radius.ui_points(0.1), colors=[[200, 200, 200]]),
        static=True,
    )

    rows: dict[str, int] = {}
    arms = [("reference", "x_d (reference)", REFERENCE_COLOR, runs[0].traj.t, runs[0].traj.xd)]
    arms += [(r.slug, r.label, r.color, r.traj.t, r.traj.x[0]) for r in runs]
    for level, (slug, label, color, t, x) in enumerate(arms):
        rec.log(f"arm/{slug}", rr.Transform3D(translation=[0.0, 0.0, level * _ARM_SPACING]), static=True)
        rec.log(
            f"arm/{slug}/rotor/link",
            rr.Boxes3D(
                half_sizes=[[L / 2, 0.015, 0.015]],
                centers=[[L / 2, 0, 0]],
                colors=[color],
                labels=[label],
                fill_mode="solid",
            ),
            static=True,
        )
        idx = minmax_indices(x, max_points)
        half = 0.5 * x[idx]
        zeros = np.zeros_like(half)
        quat = np.stack([zeros, zeros, np.sin(half), np.cos(half)], axis=1)  # about +z, xyzw
        rec.send_columns(
            f"arm/{slug}/rotor",
            indexes=[rr.TimeColumn(TIMELINE, duration=t[idx])],
            columns=rr.Transform3D.columns(quaternion=quat),
        )
        rows[f"arm/{slug}/rotor"] = len(idx)
    return rows


_fmt = format_value


def summary_markdown(scenario: Scenario, trajs: Sequence[Trajectory], labels: Sequence[str]) -> str:
    """A Markdown summary of the scenario and each run: gains, plant, maxima and set verdicts."""
    sc = scenario
    lines = [
        f"## {sc.name}  ({PAPER_FIGURES.get(sc.name, 'no paper figure')})",
        "",
        f"law **{sc.law}**, k = {sc.k:g} N m, "
        + ("" if sc.law == "sgn" else f"gamma = {sc.gamma:g} s/rad, ")
        + f"lambda = {sc.lam:g} 1/s, "
        f"e(0) = ({sc.e0[0]:.6g} rad, {sc.e0[1]:.6g} rad/s), T = {sc.duration:g} s",
        "",
        "plant: " + ", ".join(f"{k} = {v:g}" for k, v in sc.plant.as_dict().items()),
        "",
        "| run | engine | friction | dt (s) | max abs e1 (rad) | max abs e2 (rad/s) | max abs u (N m) "
        "| TV(u)/T (N m/s) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for tr, lab in zip(trajs, labels, strict=True):
        st = {k: float(v[0]) for k, v in tr.stats.items()}
        lines.append(
            f"| {lab} | {tr.engine} | {tr.friction_mode} | {tr.dt:.3g} | {st['max_abs_e1']:.4g} | "
            f"{st['max_abs_e2']:.4g} | {st['max_abs_u']:.4g} | {st['tv_u'] / tr.duration:.4g} |"
        )
    try:
        from smc_mujoco.theory.sets import set_verdict, sets_for
    except ImportError:
        return "\n".join(lines)
    sets_ = sets_for(sc)
    if sets_:
        lines += [
            "",
            "| run | set | stayed inside | min margin | first exit (s) | first entry (s) |",
            "|---|---|---|---|---|---|",
        ]
        for tr, lab in zip(trajs, labels, strict=True):
            for st in sets_:
                v = set_verdict(tr, st)
                lines.append(
                    f"| {lab} | {st.label} | {_fmt(v['inside'])} | {_fmt(v['min_margin'])} | "
                    f"{_fmt(v['first_exit'])} | {_fmt(v['first_entry'])} |"
                )
        lines += ["", "margins: 1 at a set's centre, 0 on its boundary, < 0 outside (fraction of the half-width)"]
    return "\n".join(lines)


def _scalar(v: Any) -> Any:
    if isinstance(v, (bool, int, float, str)):
        return v
    if isinstance(v, np.generic):
        return v.item()
    return str(v)


def _log_properties(rec: Any, rr: Any, scenario: Scenario, runs: list[_Run], max_points: int | None) -> None:
    sc = scenario
    rec.send_property(
        "scenario",
        rr.AnyValues(
            name=sc.name,
            case=sc.case,
            law=sc.law,
            e0_e1=sc.e0[0],
            e0_e2=sc.e0[1],
            duration=sc.duration,
            u_max=sc.u_max,
            sample_rate=sc.sample_rate if sc.sample_rate is not None else 0.0,
            paper_figures=PAPER_FIGURES.get(sc.name, ""),
        ),
    )
    rec.send_property("plant", rr.AnyValues(**sc.plant.as_dict()))
    rec.send_property("gains", rr.AnyValues(k=sc.k, gamma=sc.gamma, lam=sc.lam))
    for r in runs:
        tr = r.traj
        rec.send_property(
            f"run_{r.slug}",
            rr.AnyValues(
                label=r.label,
                engine=tr.engine,
                friction_mode=tr.friction_mode,
                dt=tr.dt,
                stride=tr.stride,
                steps=tr.steps,
                samples=int(tr.t.size),
                wall_s=tr.wall_s,
                **{f"stat_{k}": float(v[0]) for k, v in tr.stats.items()},
            ),
        )
    rec.send_property(
        "decimation",
        rr.AnyValues(
            method="min/max per time bin (smc_mujoco.outputs.decimate.minmax_indices)",
            max_points=-1 if max_points is None else int(max_points),
        ),
    )
    rec.send_property("versions", rr.AnyValues(**{k.replace("-", "_"): _scalar(v) for k, v in versions().items()}))


def write_recording(
    path: str | os.PathLike[str],
    trajs: Sequence[Trajectory],
    *,
    scenario: Scenario,
    labels: Sequence[str] | None = None,
    max_points: int | None = DEFAULT_MAX_POINTS,
) -> Path:
    """Write one scenario's runs to a rerun file, atomically, with its blueprint embedded.

    Args:
        path: target ``.rrd`` file (its folder is created).
        trajs: single-plant trajectories of ``scenario``, one per engine / friction mode.
        scenario: the scenario they ran (names, sets, properties).
        labels: one display name per trajectory; default :func:`default_label`.
        max_points: per-signal sample budget (see the module docstring); None keeps every sample.

    Returns:
        the path written.

    Raises:
        UsageError: no trajectories, a batch of several plants, bad labels, a path that does not
            end in ``.rrd`` or a folder that cannot be written.
    """
    import rerun as rr

    target = Path(path)
    if target.suffix != ".rrd":
        raise UsageError(f"recording path {str(target)!r} must end in .rrd")
    if max_points is not None and (not isinstance(max_points, (int, np.integer)) or max_points < 6):
        raise UsageError(f"max_points={max_points!r} must be an integer >= 6 or None")
    runs = _runs(trajs, labels)
    geo = phase_geometry(scenario, [r.traj for r in runs])
    with atomic_path(target) as tmp:
        rec = rr.RecordingStream(APP_ID, recording_id=f"{scenario.name}-{uuid.uuid4().hex[:12]}")
        try:
            rec.save(tmp, default_blueprint=build_blueprint(scenario, geo.frame))
            rec.send_recording_name(f"{scenario.name} ({', '.join(r.label for r in runs)})")
            _log_properties(rec, rr, scenario, runs, max_points)
            _log_series(rec, rr, runs, max_points)
            _log_phase(rec, rr, scenario, runs, geo, max_points)
            _log_arm(rec, rr, runs, max_points)
            text = summary_markdown(scenario, [r.traj for r in runs], [r.label for r in runs])
            rec.log("summary", rr.TextDocument(text, media_type=rr.MediaType.MARKDOWN), static=True)
            try:
                rec.flush()
            except RuntimeError as exc:  # rerun's file writer died (full disk...); its errno is lost
                raise stopped_writing(tmp, target, str(exc)) from None
        finally:
            # the file must be closed before atomic_path renames it (or removes it on error)
            rec.disconnect()
        # a write refused at the very end (the footer) is only logged by rerun: a complete file ends in it
        with open(tmp, "rb") as fh:
            fh.seek(max(0, os.fstat(fh.fileno()).st_size - 16))
            if _RRD_FOOTER not in fh.read():
                raise stopped_writing(tmp, target, "the recording has no end marker")
    return target


_RRD_FOOTER = b"RRF2FOOT"
"""The magic of the footer that rerun (0.41) writes last, followed by its 4-byte version."""
