"""The one error type for bad user input.

A :class:`UsageError` names the bad value and what is allowed. The CLI turns it into one
line on stderr and exit code 2; anything else is an internal error and keeps its traceback.
"""

from __future__ import annotations

import math
from collections.abc import Iterable


class UsageError(ValueError):
    """Bad input from the user: one line, the value, what is allowed."""


class SimulationError(RuntimeError):
    """A simulation that failed (divergence, NaN, unstable step), with where and why.

    Raised by the engines; the CLI reports it in one line with exit code 3.
    """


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
