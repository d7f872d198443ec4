"""Writing output files so that a reader finds complete files or none.

Every file the tool writes goes through :func:`atomic_path`: the data are written to a
temporary name in the same folder and renamed over the target only when complete, so an
exception or Ctrl-C leaves no half-written report or recording behind.
"""

from __future__ import annotations

import contextlib
import math
import os
import platform
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from smc_mujoco.errors import UsageError


def ensure_dir(path: str | os.PathLike[str]) -> Path:
    """Create the folder ``path`` (and parents) or raise UsageError saying why it cannot be."""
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
    return p


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` if the block succeeds.

    On any exception (KeyboardInterrupt included) the temporary file is removed and the
    exception propagates; ``path`` itself is never left half-written.
    """
    target = Path(path)
    ensure_dir(target.parent if str(target.parent) else ".")
    tmp = target.with_name(f".{target.name}.{os.getpid()}.part")
    try:
        yield tmp
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise


def write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` to ``path`` atomically; returns the path."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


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
