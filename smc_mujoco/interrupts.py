"""Ctrl-C and SIGTERM held back while a group of processes is started, then delivered.

A signal that lands while worker processes are being started (a process pool's submit, a Dask
``LocalCluster`` being built) can leave them half-owned: started, but not yet recorded where the
command's cleanup finds them. :func:`deferred_signals` holds the first SIGINT or SIGTERM until the
block has ended, then hands it to the handler that was in place before (the command line's, which
raises :class:`KeyboardInterrupt`), so the cleanup sees every process the block started. A second
signal while the block runs is not held: a start that hangs can still be interrupted.

Signal handlers are process-global: this module and :mod:`smc_mujoco.cli` (which installs the
SIGTERM handler for a command's run) are the only places that set them, and both restore them.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from collections.abc import Iterator
from typing import Any

_HELD = (signal.SIGINT, signal.SIGTERM)


def _deliver(signum: int, handler: Any) -> None:
    """Act on ``signum`` as ``handler`` (the one in place before the block) would have."""
    if callable(handler):
        handler(signum, None)
    elif handler == signal.SIG_DFL:
        os.kill(os.getpid(), signum)  # the default action, now that the default is back


@contextlib.contextmanager
def deferred_signals() -> Iterator[None]:
    """Hold the first SIGINT or SIGTERM that arrives in the block; deliver it when the block ends.

    Outside the main thread (where Python cannot set handlers) the block runs as it is.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {signum: signal.getsignal(signum) for signum in _HELD}
    held: list[int] = []

    def hold(signum: int, frame: object) -> None:
        if held:  # the second one: do not wait any longer (and do not deliver the first one again)
            held.clear()
            _restore()
            _deliver(signum, previous[signum])
            return
        held.append(signum)

    def _restore() -> None:
        for signum, handler in previous.items():
            signal.signal(signum, handler if handler is not None else signal.SIG_DFL)

    for signum in _HELD:
        if previous[signum] != signal.SIG_IGN:
            signal.signal(signum, hold)
    try:
        yield
    finally:
        _restore()
        if held:
            _deliver(held[0], previous[held[0]])
