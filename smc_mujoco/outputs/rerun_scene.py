"""The recordings' spatial views: the error phase plane (2D) and the rotor arm (3D).

:func:`log_phase` draws the plane of :mod:`smc_mujoco.outputs.phase_plane` (scaled coordinates
(lambda e1, e2), both rad/s) with the furniture the 2D view lacks (grid, axes, ticks, titles), the
sets' outlines and names, s = 0, and per run its path, start and moving state; :func:`log_arm`
turns a rotor arm per run (and one for the reference) by x. Colours and widths come from
:mod:`smc_mujoco.outputs.style`. Entity paths are listed in :mod:`smc_mujoco.outputs.recording`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from smc_mujoco.outputs.decimate import minmax_indices
from smc_mujoco.outputs.phase_plane import PhaseGeometry, tick_text
from smc_mujoco.outputs.style import REFERENCE_COLOR, SET_COLORS, SET_WIDTHS, RunStyle, rgb
from smc_mujoco.sim.trajectory import Trajectory

#: The recordings' timeline.
TIMELINE = "time"
#: Root of the phase-plane entities (it carries the y flip, see :func:`log_phase`).
PHASE = "phase/plane"
#: The reference's colour in the viewer (RGB).
REFERENCE_RGB = rgb(REFERENCE_COLOR)

_ARM_LENGTH = 1.0  # m (display geometry only)
_ARM_SPACING = 0.12  # m between the stacked arms of the runs


@dataclass(frozen=True)
class Run:
    """One recorded run: a single-plant trajectory, its display name, entity name and style.

    Attributes:
        traj: the trajectory (one plant).
        label: display name (``"ode"``, ``"mujoco/callback"``).
        slug: the label as an entity-path component.
        style: how it is drawn (:mod:`smc_mujoco.outputs.style`).
    """

    traj: Trajectory
    label: str
    slug: str
    style: RunStyle

    @property
    def color(self) -> tuple[int, int, int]:
        """The run's colour on the viewer's dark background (RGB)."""
        return rgb(self.style.color_on_dark())


def log_phase(rec: Any, rr: Any, runs: list[Run], geo: PhaseGeometry, max_points: int | None) -> dict[str, int]:
    """Log the phase plane under ``/phase/plane``: furniture, sets, s = 0, each run's path and state.

    Args:
        rec: the ``rerun.RecordingStream`` to log to.
        rr: the ``rerun`` module (imported by the caller, so that importing this module stays light).
        runs: the runs, in the order of ``geo.paths``.
        geo: the scaled plane (:func:`smc_mujoco.outputs.phase_plane.phase_geometry`).
        max_points: sample budget of each path and moving state (None: every sample).

    Returns:
        ``{entity path: rows on the timeline}`` of each moving state.
    """
    # the 2D view's y axis points down: one static flip keeps the logged data in true (lambda e1, e2)
    rec.log(PHASE, rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)
    _log_furniture(rec, rr, geo)
    _log_sets(rec, rr, geo)
    pairs = zip(runs, geo.paths, strict=True)
    return {f"{PHASE}/state/{r.slug}": _log_run(rec, rr, r, pts, max_points) for r, pts in pairs}


def _log_furniture(rec: Any, rr: Any, geo: PhaseGeometry) -> None:
    """The plane's grid, axes, ticks and titles."""
    lam = geo.lam
    frame = geo.frame
    step = frame.step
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
    tick_txt = [tick_text(x, step) for x in xs] + [tick_text(y, step) for y in ys]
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


def _log_sets(rec: Any, rr: Any, geo: PhaseGeometry) -> None:
    """s = 0, each set's outline, and their names."""
    frame = geo.frame
    step = frame.step
    line = frame.switching_line()
    rec.log(
        f"{PHASE}/switching_line",
        rr.LineStrips2D([line], colors=[230, 230, 230], radii=rr.Radius.ui_points(1.0), draw_order=2.0),
        static=True,
    )
    notes_pos, notes_txt, notes_col = [line[0] + 0.9 * (line[1] - line[0])], ["s = 0"], [(230, 230, 230)]
    for st, poly in geo.sets:
        color = rgb(SET_COLORS[st.name])
        rec.log(
            f"{PHASE}/sets/{st.name}",
            rr.LineStrips2D(
                [poly],
                colors=[color],
                radii=rr.Radius.ui_points(SET_WIDTHS[st.name]),
                draw_order=3.0 + 0.1 / SET_WIDTHS[st.name],  # the narrower outline on top
            ),
            static=True,
        )
        # the set's name at its highest corner: labels at polygon centres would pile up at the origin
        top = poly[int(np.argmax(poly[:, 1]))].copy()
        # nested sets can share a corner (Theta is half of Omega for B-2): stack their names
        while any(np.allclose(top, q) for q in notes_pos):
            top[1] += 0.35 * step
        notes_pos.append(top)
        notes_txt.append(st.label)
        notes_col.append(color)
    rec.log(
        f"{PHASE}/notes",
        rr.Points2D(notes_pos, labels=notes_txt, colors=notes_col, radii=rr.Radius.ui_points(2.0), show_labels=True),
        static=True,
    )


def _log_run(rec: Any, rr: Any, r: Run, pts: np.ndarray, max_points: int | None) -> int:
    """One run's path, start and moving state; returns the moving state's rows on the timeline."""
    idx = minmax_indices(pts.T, max_points)
    p = pts[idx]
    # the ODE thin and on top, as in the figures (rerun draws no dash patterns)
    rec.log(
        f"{PHASE}/path/{r.slug}",
        rr.LineStrips2D(
            [p],
            colors=[r.color],
            radii=rr.Radius.ui_points(0.5 * r.style.width),
            draw_order=4.0 + 0.1 * r.style.order,
        ),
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
    return len(idx)


def log_arm(rec: Any, rr: Any, runs: list[Run], max_points: int | None) -> dict[str, int]:
    """Log the rotor arms under ``/arm``: a protractor, the reference's arm and one arm per run, turned by x.

    Args:
        rec: the ``rerun.RecordingStream`` to log to.
        rr: the ``rerun`` module.
        runs: the runs (the first one's reference x_d turns the reference arm).
        max_points: sample budget of each arm's rotation (None: every sample).

    Returns:
        ``{entity path: rows on the timeline}`` of each arm.
    """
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
    arms = [("reference", "x_d (reference)", REFERENCE_RGB, runs[0].traj.t, runs[0].traj.xd)]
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
