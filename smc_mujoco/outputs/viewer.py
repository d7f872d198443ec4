"""Opening a recording in the rerun viewer (``smc-mujoco view FILE``).

Nothing here runs unless asked: :func:`open_in_viewer` starts the viewer binary that ships with
``rerun-sdk`` as a detached process, and only when :func:`has_display` finds a screen; otherwise
the command prints how to open the file. No gRPC connection is made from this process.
"""

from __future__ import annotations

import os
import shlex
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

from smc_mujoco.errors import UsageError


@dataclass(frozen=True)
class RecordingInfo:
    """What a readable ``.rrd`` holds.

    Attributes:
        path: the file.
        application_id: the recording's application id (``smc-mujoco`` for ours).
        recording_ids: ids of the recordings in the file.
        has_blueprint: whether a blueprint is embedded.
        size_bytes: file size.
    """

    path: Path
    application_id: str
    recording_ids: tuple[str, ...]
    has_blueprint: bool
    size_bytes: int


def check_recording(path: str | os.PathLike[str]) -> RecordingInfo:
    """Check that ``path`` is a readable rerun recording.

    Raises:
        UsageError: the file is missing, not a ``.rrd``, or not a readable recording (one line).
    """
    p = Path(path)
    if p.suffix != ".rrd":
        raise UsageError(f"FILE={str(p)!r} is not a rerun recording; a .rrd file is required")
    if not p.is_file():
        raise UsageError(f"FILE={str(p)!r} does not exist; give the path of a .rrd file")
    if not os.access(p, os.R_OK):
        raise UsageError(f"FILE={str(p)!r} is not readable")
    from rerun.chunk import RrdReader

    try:
        reader = RrdReader(p)
        recs = reader.recordings()
        bps = reader.blueprints()
    except (RuntimeError, ValueError, OSError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise UsageError(f"FILE={str(p)!r} is not a readable rerun recording ({first})") from None
    if not recs:
        raise UsageError(f"FILE={str(p)!r} holds no recording (only {len(bps)} blueprint(s))")
    return RecordingInfo(
        path=p,
        application_id=recs[0].application_id,
        recording_ids=tuple(r.recording_id for r in recs),
        has_blueprint=bool(bps),
        size_bytes=p.stat().st_size,
    )


def has_display() -> bool:
    """Whether a viewer window can open: always on macOS and Windows, else an X11 or Wayland display."""
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def viewer_executable() -> str:
    """The rerun viewer binary: the one bundled with rerun-sdk, else ``rerun`` on PATH.

    Raises:
        UsageError: no viewer binary is installed.
    """
    try:
        import rerun_cli

        exe = Path(rerun_cli.__file__).parent / ("rerun.exe" if sys.platform == "win32" else "rerun")
        if exe.is_file():
            return str(exe)
    except ImportError:
        pass
    found = shutil.which("rerun")
    if found:
        return found
    raise UsageError("no rerun viewer binary found; install rerun-sdk (pip install 'rerun-sdk==0.41.*')")


def open_command(path: str | os.PathLike[str]) -> str:
    """The shell command a user types to open ``path``: ``rerun FILE``."""
    return f"rerun {shlex.quote(str(path))}"


def open_in_viewer(path: str | os.PathLike[str]) -> int:
    """Start the viewer on ``path`` as a detached process; returns its pid."""
    exe = viewer_executable()
    proc = subprocess.Popen(
        [exe, str(path)],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    return int(proc.pid)
