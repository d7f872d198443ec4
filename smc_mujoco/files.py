"""Writing output files so that a reader finds complete files or none.

Every file the tool writes goes through :func:`atomic_path`: the data are written to a
temporary name in the same folder, synced, and renamed over the target only when complete,
so an exception, Ctrl-C or SIGTERM leaves no half-written report or recording behind.

A write the machine refuses (:data:`FAULTS`: a full disk, a quota, the file size limit, an
I/O error, a permission) becomes one :class:`~smc_mujoco.errors.OutputError` naming the
target, whichever library did the writing (matplotlib, rerun, pyarrow write the temporary
path themselves). The temporary name carries the writer's identity,
``.<name>.<pid>-<start stamp>@<host>.part``, so that a later run into the folder can tell the
leftovers of a killed writer (its pid gone, or reused by a process that started at another
time) from the files a live writer is still writing, and remove only the former; a folder shared
with another machine (or container) keeps that machine's temporaries, whose pids mean nothing here.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import math
import os
import platform
import re
import sys
from collections.abc import Iterator
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from smc_mujoco.errors import OutputError, UsageError, require_plain_name

FAULTS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EIO, errno.EACCES, errno.EPERM, errno.EROFS})
"""errno values that mean the machine refused a write (not a bug, not bad input)."""

_TEMPORARY = re.compile(r"^\.(?P<name>.+)\.(?P<pid>\d+)(?:-(?P<stamp>\d+)(?:@(?P<host>[0-9a-f]{8}))?)?\.part$")
_COMPLETED: list[Path] = []
_SWEPT: set[tuple[int, str]] = set()


def ensure_dir(path: str | os.PathLike[str]) -> Path:
    """Create the folder ``path`` (and parents) or raise UsageError saying why it cannot be.

    The first time a process writes into a folder, the temporaries left there by writers that
    are gone are removed (one warning line on stderr says which).
    """
    p = Path(path)
    for part in (p, *p.parents):
        if part.exists() and not part.is_dir():
            raise UsageError(f"output folder {str(p)!r} cannot be created: {str(part)!r} is a file, not a folder")
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"output folder {str(p)!r} cannot be created: {exc.strerror or exc}") from None
    if not os.access(p, os.W_OK):
        raise UsageError(f"output folder {str(p)!r} is not writable")
    remove_stale_temporaries(p)
    return p


def output_in(folder: str | os.PathLike[str], name: str, suffix: str = "") -> Path:
    """``folder / (name + suffix)`` for a plain ``name``, so that the file lands inside ``folder``.

    Args:
        folder: the output folder.
        name: a name from the input (a scenario's or an experiment's): one path component.
        suffix: the file's extension (``".rrd"``).

    Raises:
        UsageError: ``name`` is not a plain name (a path, ``..``, empty, hidden, ...).
    """
    require_plain_name("output name", name)
    return Path(folder) / f"{name}{suffix}"


def require_creatable_dir(path: str | os.PathLike[str]) -> Path:
    """Refuse, before any work, an output folder that :func:`ensure_dir` could not create; creates nothing.

    Raises:
        UsageError: a part of ``path`` is a file, or the nearest existing folder is not writable.
    """
    p = Path(path)
    for part in (p, *p.parents):
        if part.exists() and not part.is_dir():
            raise UsageError(f"output folder {str(p)!r} cannot be created: {str(part)!r} is a file, not a folder")
        if part.is_dir():
            if not os.access(part, os.W_OK):
                raise UsageError(f"output folder {str(p)!r} cannot be created: {str(part)!r} is not writable")
            break
    return p


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; sync it and rename it onto ``path`` if the block succeeds.

    On any exception (KeyboardInterrupt included) the temporary file is removed and the
    exception propagates; ``path`` itself is never left half-written. An :class:`OSError` whose
    errno is in :data:`FAULTS` (raised by the block, the sync or the rename) comes out as an
    :class:`~smc_mujoco.errors.OutputError` naming ``path``.
    """
    target = Path(path)
    ensure_dir(target.parent if str(target.parent) else ".")
    if target.exists() and not target.is_file():
        # renaming over a device (/dev/null) or a folder would destroy it, not write to it
        raise UsageError(f"output {str(target)!r} exists and is not a regular file")
    tmp = target.with_name(f".{target.name}.{writer_identity()}.part")
    try:
        yield tmp
        if tmp.exists():
            # a disk that accepted the bytes into its cache may still refuse them here (EIO, ENOSPC)
            fd = os.open(tmp, os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
        os.replace(tmp, target)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        code = fault_code(exc)
        if code is not None and not isinstance(exc, OutputError):
            raise OutputError(str(target), code, os.strerror(code)) from None
        raise
    _COMPLETED.append(target)


def write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` to ``path`` atomically; returns the path."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def fault_code(exc: BaseException) -> int | None:
    """The errno of ``exc`` if it is a refused write (:data:`FAULTS`), else None.

    Libraries that wrap the system's error in their own message without setting ``errno``
    (pyarrow: ``"... Detail: [errno 28] No space left on device"``) are recognised by it.
    """
    if not isinstance(exc, OSError):
        return None
    if exc.errno in FAULTS:
        return exc.errno
    if exc.errno is None:
        m = re.search(r"\[errno (\d+)\]", str(exc), flags=re.IGNORECASE)
        if m and int(m[1]) in FAULTS:
            return int(m[1])
    return None


def stopped_writing(tmp: Path, target: Path, detail: str) -> OutputError:
    """The error for a library that stopped writing ``tmp`` without an errno (rerun's file sink).

    The cause is found by writing 64 KiB more to the temporary file (which is discarded
    anyway): a full disk, a file size limit or a failing device refuses it again, with its errno.

    Args:
        tmp: the temporary file the library was writing.
        target: the file it was meant to become (named in the error).
        detail: the library's own words, used when the probe write succeeds.
    """
    try:
        with open(tmp, "ab") as fh:
            fh.write(bytes(65536))
            fh.flush()
            os.fsync(fh.fileno())
    except OSError as exc:
        code = fault_code(exc)
        if code is not None:
            return OutputError(str(target), code, os.strerror(code))
    return OutputError(str(target), errno.EIO, f"the writer stopped before the end ({detail})")


def completed_outputs() -> list[Path]:
    """The files this process has completed through :func:`atomic_path`, oldest first, that still exist."""
    seen: dict[Path, None] = {}
    for p in _COMPLETED:
        if p.exists():
            seen[p] = None
    return list(seen)


def forget_completed() -> None:
    """Start a new list for :func:`completed_outputs` (the CLI calls it at the start of each command)."""
    _COMPLETED.clear()


def _start_stamp(pid: int) -> str | None:
    """When process ``pid`` started (clock ticks since boot, from /proc), or None if unknown or a zombie."""
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii", errors="replace") as fh:
            fields = fh.read().rpartition(")")[2].split()
    except OSError:
        return None
    # fields[0] is field 3 of proc(5) (the state), fields[19] field 22 (starttime)
    if len(fields) < 20 or fields[0] in ("Z", "X"):
        return None
    return fields[19]


@lru_cache(maxsize=1)
def _host() -> str:
    return hashlib.sha1(platform.node().encode()).hexdigest()[:8]


@lru_cache(maxsize=4)
def _identity(pid: int) -> str:
    return f"{pid}-{_start_stamp(pid) or 0}@{_host()}"


def writer_identity() -> str:
    """``<pid>-<start stamp>@<host>`` of this process: the part of a temporary name that says who writes it.

    The host is the first 8 hex digits of the SHA-1 of the machine's name.
    """
    return _identity(os.getpid())


def _writer_alive(pid: int, stamp: str | None, host: str | None) -> bool:
    """Whether the process that named a temporary ``pid``/``stamp``/``host`` may still be writing it."""
    if host is not None and host != _host():
        return True  # another machine's process: nothing here tells whether it runs
    if pid == os.getpid():
        return stamp is not None and f"{pid}-{stamp}@{_host()}" == writer_identity()
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass  # another user's process: it exists
    now = _start_stamp(pid)
    if now is None:
        # with /proc: a zombie (or just gone), it writes nothing more; without /proc the start
        # cannot be compared, and a live pid keeps its files
        return not Path("/proc/self").is_dir()
    return stamp is None or now == stamp


def remove_stale_temporaries(folder: str | os.PathLike[str]) -> list[str]:
    """Remove the temporaries in ``folder`` whose writer is gone; once per folder and process.

    A temporary is this module's ``.<name>.<pid>-<stamp>@<host>.part`` (or the older
    ``.<name>.<pid>.part``); it is stale when it was written on this machine and no process
    ``pid`` runs, or one runs that started at another time than ``stamp``. Fresh temporaries of a
    live writer are never touched. One warning line on stderr names what was removed.

    Args:
        folder: the output folder.

    Returns:
        the names removed.
    """
    key = (os.getpid(), os.path.realpath(folder))
    if key in _SWEPT:
        return []
    _SWEPT.add(key)
    removed = []
    with contextlib.suppress(OSError):
        for entry in os.scandir(folder):
            m = _TEMPORARY.match(entry.name)
            if m is None or not entry.is_file(follow_symlinks=False):
                continue
            if _writer_alive(int(m["pid"]), m["stamp"], m["host"]):
                continue
            with contextlib.suppress(OSError):
                os.unlink(entry.path)
                removed.append(entry.name)
    if removed:
        names = ", ".join(sorted(removed)[:4]) + (", ..." if len(removed) > 4 else "")
        print(
            f"smc-mujoco: warning: removed {len(removed)} stale temporary file(s) in {str(folder)!r} "
            f"left by a writer that is gone: {names}",
            file=sys.stderr,
        )
    return removed


@contextlib.contextmanager
def folder_lock(folder: str | os.PathLike[str], *, what: str, name: str = "_lock") -> Iterator[Path]:
    """Hold ``folder`` for this process while the block runs: a second writer is refused in one line.

    The lock is ``flock`` on the file ``name`` in the folder, which names its holder (pid, host, start
    time). The kernel lets it go with the process, so a killed writer (``kill -9``, a reboot) leaves
    nothing that blocks the next run; the file itself is removed when the block ends. A file system
    without locks (some network mounts) runs unlocked, as before.

    Args:
        folder: the folder (it exists).
        what: how the message names the folder (``"--resume 'D'"``).
        name: the lock file's name in the folder.

    Raises:
        UsageError: another process holds the folder (named, with what to do).
    """
    import fcntl
    import time

    path = Path(folder) / name
    while True:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise UsageError(f"{what}: the lock file {str(path)!r} cannot be made ({exc.strerror or exc})") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 200, 0).decode(errors="replace").strip() or "another process"
            os.close(fd)
            raise UsageError(
                f"{what} is being written by another run ({holder}); wait for it to end, or choose another folder"
            ) from None
        except OSError:  # no locks on this file system: go on without
            break
        try:  # the holder before may have removed the file between our open and our lock: lock the one named
            if os.stat(path).st_ino == os.fstat(fd).st_ino:
                break
        except FileNotFoundError:
            pass
        os.close(fd)
    with contextlib.suppress(OSError):  # a full disk keeps the lock, without the holder's name
        os.ftruncate(fd, 0)
        stamp = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime())
        os.pwrite(fd, f"pid {os.getpid()} on {platform.node() or 'this machine'}, since {stamp}\n".encode(), 0)
    try:
        yield path
    finally:
        with contextlib.suppress(OSError):
            os.unlink(path)
        os.close(fd)


def jsonable(x: Any) -> Any:
    """``x`` as plain Python for strict JSON: numpy scalars and arrays to Python, non-finite floats to None.

    The one sanitizer of the package: every JSON file and every ``--json`` output goes through it.
    """
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, np.bool_):
        return bool(x)
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else None
    return x


def versions() -> dict[str, str]:
    """Versions of the project and of the libraries that shape its numbers (for provenance)."""
    from importlib import metadata

    from smc_mujoco import __version__

    out = {"smc_mujoco": __version__, "python": platform.python_version()}
    for dist in ("numpy", "numba", "mujoco", "rerun-sdk", "matplotlib"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = "not installed"
    return out


def format_value(v: object) -> str:
    """A value as a table cell: None "-", bools yes/no, floats to 4 digits, dicts as "key value, ..."."""
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, dict):
        return ", ".join(f"{k} {format_value(x)}" for k, x in v.items())
    return str(v)
