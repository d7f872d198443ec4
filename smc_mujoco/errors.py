"""The error types the CLI turns into one line: bad input, a failed simulation, a refused write.

A :class:`UsageError` names the bad value and what is allowed. The CLI turns it into one
line on stderr and exit code 2; a :class:`SimulationError` or an :class:`OutputError` into one
line and exit code 3; anything else is an internal error and keeps its traceback.
"""

from __future__ import annotations

import contextlib
import math
import re
import sys
import warnings
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path


class UsageError(ValueError):
    """Bad input from the user: one line, the value, what is allowed."""


class SimulationError(RuntimeError):
    """A simulation that failed (divergence, NaN, unstable step), with where and why.

    Raised by the engines; the CLI reports it in one line with exit code 3.
    """


class OutputError(OSError):
    """A write that the machine refused (disk full, quota, file size limit, I/O error, permission).

    Raised by :func:`smc_mujoco.files.atomic_path` with the file that could not be
    written; the CLI reports it in one line with exit code 3 (a failure of the run, not of the
    input) and lists the files that were complete before it.

    Args:
        path: the file that could not be written (``"<stdout>"`` for standard output).
        code: the ``errno`` value (``errno.ENOSPC``, ...).
        cause: what went wrong, in words (the ``strerror``).
    """

    def __init__(self, path: str, code: int, cause: str) -> None:
        super().__init__(code, cause, path)

    def __str__(self) -> str:
        where = "to standard output" if self.filename == "<stdout>" else repr(str(self.filename))
        return f"cannot write {where}: {self.strerror}"


def require_finite(name: str, value: float) -> float:
    """Return ``float(value)``; raise UsageError if it is not a finite number."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise UsageError(f"{name}={value!r} is not a number; a finite number is required") from None
    if not math.isfinite(x):
        raise UsageError(f"{name}={value!r} is not finite; a finite number is required")
    return x


def require_positive(name: str, value: float) -> float:
    """Return ``float(value)``; raise UsageError unless it is finite and > 0."""
    x = require_finite(name, value)
    if x <= 0.0:
        raise UsageError(f"{name}={value!r} must be > 0")
    return x


def require_nonnegative(name: str, value: float) -> float:
    """Return ``float(value)``; raise UsageError unless it is finite and >= 0."""
    x = require_finite(name, value)
    if x < 0.0:
        raise UsageError(f"{name}={value!r} must be >= 0")
    return x


def require_choice(name: str, value: str, allowed: Iterable[str]) -> str:
    """Return ``value`` if it is one of ``allowed``; otherwise a UsageError listing them."""
    allowed = list(allowed)
    if value not in allowed:
        raise UsageError(f"{name}={value!r} is not known; allowed: {', '.join(allowed)}")
    return value


#: Longest output name, bytes: with a suffix and a temporary's ``.<name>.<writer>.part`` around it, a file
#: name stays well under the 255 bytes a filesystem allows.
MAX_NAME_BYTES = 100

#: What a plain name is, in words (the "allowed" part of the message).
PLAIN_NAME = (
    "a plain name: one path component, not empty, without '/' or '\\', not starting with '.', "
    f"without control characters, at most {MAX_NAME_BYTES} bytes"
)


def plain_name_problem(value: object) -> str | None:
    """What keeps ``value`` from being a plain output name (:data:`PLAIN_NAME`), or None if it is one.

    Args:
        value: the name to check (anything: a TOML value may be of any type).
    """
    if not isinstance(value, str):
        return "not a string"
    if value == "":
        return "empty"
    if value in (".", ".."):
        return "a folder, not a name"
    if "/" in value or "\\" in value:
        return "a path, not a name"
    if value.startswith("."):
        return "hidden (it starts with '.')"
    if any(ord(c) < 32 or ord(c) == 127 for c in value):
        return "a name with a control character"
    if len(value.encode("utf-8", "surrogatepass")) > MAX_NAME_BYTES:
        return f"longer than {MAX_NAME_BYTES} bytes"
    return None


def require_plain_name(name: str, value: object) -> str:
    """``value`` if it is a plain name (one path component that names a file inside an output folder).

    Args:
        name: what the value is, for the message (``"[run] name"``).
        value: the name to check.

    Raises:
        UsageError: naming the value, why it is not plain and what is allowed.
    """
    why = plain_name_problem(value)
    if why is not None:
        raise UsageError(f"{name}={value!r} is {why}; allowed: {PLAIN_NAME}")
    return str(value)


def unreadable_value(exc: BaseException) -> str:
    """What a parser (json, tomllib) that gave up without a syntax error met, in words, for a one-line message.

    Python's parsers recurse into nested arrays and tables (``RecursionError`` past about a thousand
    levels) and refuse to convert an integer of more than 4300 digits (``ValueError``).

    Args:
        exc: the parser's exception.
    """
    if isinstance(exc, RecursionError):
        return "arrays or tables nested too deep to be read (past the parser's recursion limit)"
    m = re.search(r"value has (\d+) digits", str(exc))
    if m:
        return f"an integer of {m[1]} digits cannot be read (at most {sys.get_int_max_str_digits()} digits)"
    return str(exc).splitlines()[0] if str(exc) else type(exc).__name__


_FLOAT_KINDS = {
    "overflow": "numbers beyond the float range (±1.8e308) became ±inf",
    "invalid value": "an undefined operation (inf - inf, 0 · inf, 0 / 0) gave NaN",
    "divide by zero": "a division by zero gave ±inf",
    "underflow": "numbers below the float range (4.9e-324) became 0",
}


@contextlib.contextmanager
def floating_point_notes(say: Callable[[str], None]) -> Iterator[None]:
    """While the block runs, numpy's floating-point RuntimeWarnings become one line each, by kind and module.

    numpy warns with the source line that overflowed ("RuntimeWarning: overflow encountered in multiply"
    and the code beneath it). Inside the tool such a value is checked where it matters (a diverging state
    is a :class:`SimulationError`, a margin of -inf is "far outside"), so what the user needs is one line
    saying that it happened and where, once: ``say`` gets it. Other warnings are shown as before. The
    warning filters and ``warnings.showwarning`` are put back when the block ends.

    Args:
        say: prints one line (the CLI's warning printer).
    """
    seen: set[tuple[str, str]] = set()
    previous = warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None):
        text = str(message)
        kind = next((k for k in _FLOAT_KINDS if text.startswith(k)), None)
        if not issubclass(category, RuntimeWarning) or kind is None:
            return previous(message, category, filename, lineno, file, line)
        module = _module_of(filename)
        if (kind, module) not in seen:
            seen.add((kind, module))
            say(f"{_FLOAT_KINDS[kind]} in {module}; the results it reaches say so (inf or nan)")
        return None

    with warnings.catch_warnings():
        warnings.simplefilter("always", RuntimeWarning)  # every place once (by the seen set), not numpy's once
        warnings.showwarning = show
        yield


def _module_of(filename: str) -> str:
    """``smc_mujoco.theory.sets`` for ``.../smc_mujoco/theory/sets.py``; a library's top package otherwise."""
    parts = Path(filename).with_suffix("").parts
    if "smc_mujoco" in parts:
        return ".".join(parts[len(parts) - 1 - parts[::-1].index("smc_mujoco") :])
    if "site-packages" in parts:
        return parts[parts.index("site-packages") + 1]
    return Path(filename).name
