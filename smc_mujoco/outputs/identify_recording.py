"""The rerun recording of an identification: measured and simulated traces overlaid, log by log.

One ``.rrd`` with, for each log (``<log>`` its name), the entities

- ``/logs/<log>/position/measured``, ``.../position/goal`` and ``.../position/<model>`` (ODE) and
  ``.../position/<model>-mujoco`` (MuJoCo, wider, drawn below), rad;
- ``/logs/<log>/velocity/measured`` and ``.../velocity/<model>``, rad/s;
- ``/logs/<log>/error/<model>``: simulated minus measured position at the log's samples, rad;
- ``/summary``: the report's table of held-out errors (Markdown);

on the timeline ``time`` (s from the log's first sample), every model's fit the fixed split's. The
blueprint opens one tab per log, held-out logs first, each with its three views stacked. Signals go
in whole with ``send_columns``; long ones are decimated with min/max per time bin
(:func:`smc_mujoco.outputs.decimate.minmax_indices`).
"""

from __future__ import annotations

import os
import uuid
from pathlib import Path
from typing import Any

import numpy as np

from smc_mujoco.errors import UsageError
from smc_mujoco.files import atomic_path, stopped_writing
from smc_mujoco.outputs.decimate import minmax_indices
from smc_mujoco.outputs.identify_figures import MEASURED, MODEL_COLORS, measured_velocity
from smc_mujoco.outputs.recording import APP_ID, RRD_FOOTER, entity_name
from smc_mujoco.outputs.rerun_scene import TIMELINE
from smc_mujoco.outputs.style import INK_ON_DARK, REFERENCE_COLOR, rgb
from smc_mujoco.studies.identify.study import IdentifyStudy


def _send(rec: Any, rr: Any, path: str, t: np.ndarray, y: np.ndarray, max_points: int | None) -> None:
    idx = minmax_indices(y, max_points)
    rec.send_columns(path, indexes=[rr.TimeColumn(TIMELINE, duration=t[idx])],
                     columns=rr.Scalars.columns(scalars=y[idx]))  # fmt: skip


def _style(rec: Any, rr: Any, path: str, color: str, name: str, width: float) -> None:
    rec.log(path, rr.SeriesLines(colors=[rgb(color)], names=[name], widths=[width]), static=True)


def build_blueprint(study: IdentifyStudy) -> Any:
    """One tab per log (held-out logs first), each with position, velocity and error stacked."""
    import rerun.blueprint as rrb

    held = set(study.split.validate)
    order = sorted(study.logs, key=lambda lg: (lg.name not in held, lg.name))
    tabs = []
    for lg in order:
        base = f"/logs/{entity_name(lg.name)}"
        tabs.append(rrb.Vertical(
            rrb.TimeSeriesView(origin=f"{base}/position", name=f"{lg.label}: position (rad)"),
            rrb.TimeSeriesView(origin=f"{base}/velocity", name="velocity (rad/s)"),
            rrb.TimeSeriesView(origin=f"{base}/error", name="simulated - measured (rad)"),
            name=f"{lg.label}{' (held out)' if lg.name in held else ''}",
        ))  # fmt: skip
    return rrb.Blueprint(
        rrb.Horizontal(rrb.Tabs(*tabs), rrb.TextDocumentView(origin="/summary", name="summary"),
                       column_shares=[3, 1]),  # fmt: skip
        rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed", timeline=TIMELINE, play_state="paused"),
    )  # fmt: skip


def _log_run(rec: Any, rr: Any, study: IdentifyStudy, i: int, max_points: int | None) -> None:
    lg = study.logs[i]
    base = f"logs/{entity_name(lg.name)}"
    for path, y, color, name in ((f"{base}/position/measured", lg.position, INK_ON_DARK, "measured"),
                                 (f"{base}/position/goal", lg.goal, REFERENCE_COLOR, "goal"),
                                 (f"{base}/velocity/measured", measured_velocity(lg), INK_ON_DARK, "measured")):
        _style(rec, rr, path, color if color != MEASURED else INK_ON_DARK, name, 3.0)
        _send(rec, rr, path, lg.t, y, max_points)
    for model, ms in study.models.items():
        col = MODEL_COLORS.get(model, "#888888")
        slug = entity_name(model)
        ode = ms.replays["ode"][i]
        if "mujoco" in ms.replays:
            mj = ms.replays["mujoco"][i]
            _style(rec, rr, f"{base}/position/{slug}-mujoco", col, f"{model} (MuJoCo)", 3.5)
            _send(rec, rr, f"{base}/position/{slug}-mujoco", mj.t, mj.q, max_points)
        for path, t, y, name in ((f"{base}/position/{slug}", ode.t, ode.q, model),
                                 (f"{base}/velocity/{slug}", ode.t, ode.v, model),
                                 (f"{base}/error/{slug}", lg.t, ode.q_samples - lg.position, model)):
            _style(rec, rr, path, col, name, 1.5)
            _send(rec, rr, path, t, y, max_points)


#: Samples kept per signal: the logs' own rate (about 190 samples/s over 6 s) needs no more.
MAX_POINTS = 1500


def write_identify_recording(path: str | os.PathLike[str], study: IdentifyStudy, *, summary: str,
                             max_points: int | None = MAX_POINTS) -> Path:  # fmt: skip
    """Write the recording of the module docstring, atomically, with its blueprint embedded.

    Args:
        path: target ``.rrd`` file.
        study: the finished study.
        summary: Markdown shown beside the plots (the report's table).
        max_points: per-signal sample budget; None keeps every sample.

    Raises:
        UsageError: a path that does not end in ``.rrd`` or a folder that cannot be written.
    """
    import rerun as rr

    target = Path(path)
    if target.suffix != ".rrd":
        raise UsageError(f"recording path {str(target)!r} must end in .rrd")
    with atomic_path(target) as tmp:
        rec = rr.RecordingStream(APP_ID, recording_id=f"identify-{uuid.uuid4().hex[:12]}")
        try:
            rec.save(tmp, default_blueprint=build_blueprint(study))
            rec.send_recording_name(f"identify: {len(study.logs)} logs, {', '.join(study.models)}")
            rec.send_property("bench", rr.AnyValues(mass=study.bench.mass, length=study.bench.length,
                                                    inertia=study.bench.load_inertia, dt=study.bench.dt))  # fmt: skip
            for i in range(len(study.logs)):
                _log_run(rec, rr, study, i, max_points)
            rec.log("summary", rr.TextDocument(summary, media_type=rr.MediaType.MARKDOWN), static=True)
            try:
                rec.flush()
            except RuntimeError as exc:
                raise stopped_writing(tmp, target, str(exc)) from None
        finally:
            rec.disconnect()
        with open(tmp, "rb") as fh:
            fh.seek(max(0, os.fstat(fh.fileno()).st_size - 16))
            if RRD_FOOTER not in fh.read():
                raise stopped_writing(tmp, target, "the recording has no end marker")
    return target
