"""Progress on stderr: a bar with rate and ETA on a terminal, one line per stage otherwise, nothing when quiet.

One library (tqdm) behind two calls, so every long command reports the same way:
:func:`stage` for a step whose length is unknown, :func:`bar` for counted work (chunks, runs).
With ``quiet`` (``--quiet``, or ``--json`` where a command's stdout is data) nothing is printed.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any


def is_terminal() -> bool:
    """Whether stderr is an interactive terminal (bars are drawn only there)."""
    return bool(getattr(sys.stderr, "isatty", lambda: False)())


def stage_printer(prefix: str, *, quiet: bool = False) -> Callable[[str], None]:
    """A function that prints one ``[prefix] text`` line per stage on stderr (nothing when ``quiet``)."""

    def say(text: str) -> None:
        if not quiet:
            print(f"[{prefix}] {text}", file=sys.stderr, flush=True)

    return say


@contextmanager
def bar(total: int, desc: str, *, unit: str = "run", quiet: bool = False) -> Iterator[Any]:
    """A counter of ``total`` items: ``with bar(n, "montecarlo") as b: ... b.update(k)``.

    On a terminal it is a tqdm bar (done / total, items per second, ETA); elsewhere it prints one line
    when it starts and one when it ends (with the elapsed time); with ``quiet`` it prints nothing.
    """
    if quiet:
        yield _Silent()
        return
    if is_terminal():
        from tqdm import tqdm

        with tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, dynamic_ncols=True, leave=True) as t:
            yield t
        return
    t0 = time.perf_counter()
    print(f"[{desc}] {total} {unit}s", file=sys.stderr, flush=True)
    counter = _Silent()
    yield counter
    dt = time.perf_counter() - t0
    print(f"[{desc}] {counter.n} of {total} {unit}s done in {dt:.1f} s", file=sys.stderr, flush=True)


class _Silent:
    """The bar's interface without output: counts what is done."""

    def __init__(self) -> None:
        self.n = 0

    def update(self, k: int = 1) -> None:
        self.n += k

    def set_postfix_str(self, text: str) -> None:
        del text


@contextmanager
def run_progress(
    prefix: str, what: str, *, quiet: bool = False, lines: bool = False
) -> Iterator[Callable[[float], None]]:
    """Progress of one run whose engine reports the fraction done (its ``progress`` callback).

    On a terminal (unless ``lines``): a tqdm bar in percent with the elapsed time and ETA, left on
    screen when done. Otherwise (not a terminal, or ``lines`` as under ``--json``) one line
    ``[prefix] what: 12.3 s`` when the run ends. With ``quiet`` nothing. A run that raises prints no line.

    Args:
        prefix: the command, e.g. ``"compare"``.
        what: what runs, e.g. ``"mujoco (callback), 500000 steps"``.
        quiet: print nothing (``--quiet``).
        lines: never draw a bar, only the line (``--json``: stdout is data, stderr stays terse).
    """
    if quiet:
        yield lambda fraction: None
        return
    if is_terminal() and not lines:
        from tqdm import tqdm

        fmt = "{desc}: {percentage:3.0f}%|{bar}| {elapsed}<{remaining}"
        with tqdm(total=100, desc=f"[{prefix}] {what}", file=sys.stderr, dynamic_ncols=True, bar_format=fmt) as t:

            def update(fraction: float) -> None:
                t.update(max(0, round(100 * fraction) - t.n))

            yield update
        return
    t0 = time.perf_counter()
    yield lambda fraction: None
    print(f"[{prefix}] {what}: {time.perf_counter() - t0:.1f} s", file=sys.stderr, flush=True)
