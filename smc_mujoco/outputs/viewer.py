"""Opening a recording in the rerun viewer (``smc-mujoco view FILE``).

Nothing here runs unless asked: :func:`open_in_viewer` starts the viewer binary that ships with
``rerun-sdk`` as a detached process, and only when :func:`has_display` finds a screen; otherwise
the command prints how to open the file. No gRPC connection is made from this process.
:class:`WebViewer` serves recordings in rerun's own web viewer on 127.0.0.1 (the viewer binary's
``--serve-web``), for a browser on this machine or through a forwarded port.
"""

from __future__ import annotations

import collections
import os
import re
import shlex
import shutil
import subprocess
import sys
import threading
import time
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


# --------------------------------------------------------------------------- folders and the web viewer


def recordings_in(path: str | os.PathLike[str]) -> list[RecordingInfo]:
    """The recordings ``path`` names: the file itself, or every ``.rrd`` directly in a folder (sorted).

    Raises:
        UsageError: a folder without ``.rrd`` files, or a file that :func:`check_recording` refuses.
    """
    p = Path(path)
    if not p.is_dir():
        return [check_recording(p)]
    files = sorted(q for q in p.iterdir() if q.suffix == ".rrd" and q.is_file())
    if not files:
        raise UsageError(f"folder {str(p)!r} holds no .rrd recording; give a .rrd file or a folder with some")
    return [check_recording(q) for q in files]


def web_command(target: str | os.PathLike[str]) -> str:
    """The command that serves ``target`` (a file or folder) in rerun's web viewer: works without a display."""
    return f"smc-mujoco view {shlex.quote(str(target))} --web"


def open_recordings(paths: list[Path]) -> int:
    """Start one viewer on every file of ``paths`` as a detached process; returns its pid."""
    proc = subprocess.Popen(
        [viewer_executable(), *(str(p) for p in paths)],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    return int(proc.pid)


#: The viewer binary's start-up line that gives the web viewer's address with the gRPC server to connect to.
_WEB_URL = re.compile(r"connect at (http://\S+)")
_ANSI = re.compile(r"\x1b\[[0-9;]*m")


class WebViewer:
    """rerun's own web viewer serving recordings on 127.0.0.1 (``rerun FILE... --serve-web``).

    The viewer binary hosts the web viewer's files over HTTP and the recordings over gRPC, each on
    a free port of 127.0.0.1; :attr:`url` opens the one with the other. Use as a context manager,
    or call :meth:`stop`: the server runs until then (or until it exits by itself).

    Args:
        paths: the ``.rrd`` files to serve.
        timeout: seconds to wait for the server to say where it listens.

    Raises:
        UsageError: the viewer binary is missing, exits, or does not report its address in time
            (its last output line is quoted).
    """

    def __init__(self, paths: list[Path], *, timeout: float = 30.0) -> None:
        cmd = [viewer_executable(), *(str(p) for p in paths), "--serve-web", "--bind", "127.0.0.1"]
        cmd += ["--web-viewer-port", "0", "--port", "0"]  # 0: the system picks a free port
        self.process = subprocess.Popen(
            cmd,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
            errors="replace",
        )
        self._lines: collections.deque[str] = collections.deque(maxlen=20)
        self._found = threading.Event()
        self._url = ""
        self._reader: threading.Thread | None = None
        deadline = time.monotonic() + timeout
        try:
            # the server keeps logging on stderr: read it to the end so that it never blocks on a full pipe
            self._reader = threading.Thread(target=self._read, name="rerun-web-stderr", daemon=True)
            self._reader.start()
            while not self._found.wait(0.1):
                if self.process.poll() is not None or time.monotonic() > deadline:
                    self.stop()  # also reads its output to the end
                    last = self._lines[-1] if self._lines else "no output"
                    raise UsageError(f"rerun's web viewer did not start ({last})")
        except BaseException:
            self.stop()  # Ctrl-C or SIGTERM while the server starts: it goes with the run
            raise

    def _read(self) -> None:
        assert self.process.stderr is not None
        for raw in self.process.stderr:
            line = _ANSI.sub("", raw).strip()
            self._lines.append(line)
            m = _WEB_URL.search(line)
            if m and not self._found.is_set():
                # rerun prints its gRPC address as localhost, which a browser may resolve to ::1 while the server
                # listens on 127.0.0.1 only: one spelling, the address it binds
                self._url = m[1].replace("localhost", "127.0.0.1")
                self._found.set()

    @property
    def url(self) -> str:
        """The address to open in a browser: the web viewer, connected to the recordings' gRPC server."""
        return self._url

    def wait(self) -> int:
        """Block until the server exits; returns its exit code."""
        return int(self.process.wait())

    def stop(self, timeout: float = 10.0) -> int | None:
        """Stop the server (terminate, then kill after ``timeout`` s); returns its exit code."""
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        if self._reader is not None and self._reader.ident is not None:  # started
            self._reader.join(timeout)
        if self.process.stderr is not None:
            self.process.stderr.close()
        return self.process.returncode

    def __enter__(self) -> WebViewer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
