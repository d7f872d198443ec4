"""Rerun recordings of finished runs: one ``.rrd`` per scenario, every engine overlaid.

:func:`write_recording` takes one or more single-plant :class:`~smc_mujoco.sim.trajectory.Trajectory`
objects of the same scenario (one per engine or friction mode) and writes a file that
``rerun FILE`` opens in the intended layout (the blueprint from :func:`build_blueprint` is
embedded). Nothing here runs inside a simulation loop: whole signals go in with
``send_columns``. The phase plane and the arm are drawn by :mod:`smc_mujoco.outputs.rerun_scene`,
in the colours of :mod:`smc_mujoco.outputs.style`; the set verdicts of the summary come from
:func:`smc_mujoco.sim.verdicts.set_fields`.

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

import os
import uuid
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from smc_mujoco.errors import UsageError
from smc_mujoco.files import atomic_path, format_value, jsonable, stopped_writing, versions
from smc_mujoco.outputs.decimate import DEFAULT_MAX_POINTS, minmax_indices
from smc_mujoco.outputs.phase_plane import PhaseFrame, phase_geometry
from smc_mujoco.outputs.rerun_scene import REFERENCE_RGB, TIMELINE, Run, log_arm, log_phase
from smc_mujoco.outputs.style import run_styles
from smc_mujoco.printed import PAPER_FIGURES
from smc_mujoco.servo.scenario import Scenario
from smc_mujoco.sim.trajectory import Trajectory
from smc_mujoco.sim.verdicts import set_fields
from smc_mujoco.theory.sets import sets_for

APP_ID = "smc-mujoco"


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


def default_label(traj: Trajectory) -> str:
    """``"ode"`` for the ODE with Eq. 27 friction, else ``"<engine>/<friction mode>"``."""
    if traj.engine == "ode" and traj.friction_mode == "callback":
        return "ode"
    return f"{traj.engine}/{traj.friction_mode}"


def entity_name(label: str) -> str:
    """The entity-path component of a run label (``/`` would nest, other odd characters would be escaped)."""
    out = "".join(c if (c.isalnum() or c in "-_.") else "-" for c in label.replace("/", "-"))
    return out or "run"


def _runs(trajs: Sequence[Trajectory], labels: Sequence[str] | None) -> list[Run]:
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
    styles = run_styles(names)
    return [Run(tr, name, slug, styles[name]) for tr, name, slug in zip(trajs, names, slugs, strict=True)]


# --------------------------------------------------------------------------- layout


def build_blueprint(scenario: Scenario, frame: PhaseFrame | None = None) -> Any:
    """The viewer layout: the seven time series on the left, phase plane and arm on the right.

    Args:
        scenario: the scenario (names the views).
        frame: the phase plane's drawn extent (:func:`smc_mujoco.outputs.phase_plane.phase_frame`);
            None lets the viewer fit.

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


# --------------------------------------------------------------------------- data


def _send_series(
    rec: Any, rr: Any, path: str, t: NDArray[np.float64], y: NDArray[np.float64], max_points: int | None
) -> int:
    idx = minmax_indices(y, max_points)
    rec.send_columns(
        path, indexes=[rr.TimeColumn(TIMELINE, duration=t[idx])], columns=rr.Scalars.columns(scalars=y[idx])
    )
    return len(idx)


def _log_series(rec: Any, rr: Any, runs: list[Run], max_points: int | None) -> dict[str, int]:
    rows: dict[str, int] = {}
    ref = runs[0].traj
    for name, attr in (("x", "xd"), ("v", "vd")):
        path = f"timeseries/{name}/reference"
        rec.log(path, rr.SeriesLines(colors=[REFERENCE_RGB], names=[f"{name}_d (Eq. 29)"], widths=[2.0]), static=True)
        rows[path] = _send_series(rec, rr, path, ref.t, getattr(ref, attr), max_points)
    for r in runs:
        for name, attr, _ in SIGNALS:
            path = f"timeseries/{name}/{r.slug}"
            rec.log(path, rr.SeriesLines(colors=[r.color], names=[r.label], widths=[r.style.width]), static=True)
            rows[path] = _send_series(rec, rr, path, r.traj.t, getattr(r.traj, attr)[0], max_points)
    return rows


_fmt = format_value


def summary_markdown(
    scenario: Scenario,
    trajs: Sequence[Trajectory],
    labels: Sequence[str],
    verdicts: Sequence[dict[str, dict[str, Any]]],
) -> str:
    """A Markdown summary of the scenario and each run: gains, plant, maxima and set verdicts.

    Args:
        scenario: the scenario the runs share.
        trajs: single-plant trajectories, one per run.
        labels: one display name per run.
        verdicts: per run, ``{set name: verdict}`` as
            :func:`smc_mujoco.sim.verdicts.set_fields` gives them (its ``"sets"`` entry); this
            function only formats them.
    """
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
    if any(verdicts):
        lines += [
            "",
            "| run | set | stayed inside | min margin | first exit (s) | first entry (s) |",
            "|---|---|---|---|---|---|",
        ]
        for lab, by_set in zip(labels, verdicts, strict=True):
            for v in by_set.values():
                lines.append(
                    f"| {lab} | {v['label']} | {_fmt(v['inside'])} | {_fmt(v['min_margin'])} | "
                    f"{_fmt(v['first_exit'])} | {_fmt(v['first_entry'])} |"
                )
        lines += ["", "margins: 1 at a set's centre, 0 on its boundary, < 0 outside (fraction of the half-width)"]
    return "\n".join(lines)


def _log_properties(rec: Any, rr: Any, scenario: Scenario, runs: list[Run], max_points: int | None) -> None:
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
    rec.send_property("versions", rr.AnyValues(**{k.replace("-", "_"): v for k, v in jsonable(versions()).items()}))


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
    geo = phase_geometry(scenario.lam, sets_for(scenario), [r.traj for r in runs])
    verdicts = [set_fields(r.traj, scenario)["sets"] for r in runs]
    with atomic_path(target) as tmp:
        rec = rr.RecordingStream(APP_ID, recording_id=f"{scenario.name}-{uuid.uuid4().hex[:12]}")
        try:
            rec.save(tmp, default_blueprint=build_blueprint(scenario, geo.frame))
            rec.send_recording_name(f"{scenario.name} ({', '.join(r.label for r in runs)})")
            _log_properties(rec, rr, scenario, runs, max_points)
            _log_series(rec, rr, runs, max_points)
            log_phase(rec, rr, runs, geo, max_points)
            log_arm(rec, rr, runs, max_points)
            text = summary_markdown(scenario, [r.traj for r in runs], [r.label for r in runs], verdicts)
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
            if RRD_FOOTER not in fh.read():
                raise stopped_writing(tmp, target, "the recording has no end marker")
    return target


RRD_FOOTER = b"RRF2FOOT"
"""The magic of the footer that rerun (0.41) writes last, followed by its 4-byte version."""
