"""Ctrl-C and SIGTERM: the one module that sets signal handlers, and always restores them.

Two things are done here.

* :func:`sigterm_as_ctrl_c`: while a command runs, SIGTERM raises :class:`KeyboardInterrupt` as
  Ctrl-C does, so that both take the same cleanup path (workers ended, temporaries removed,
  complete files listed); :func:`terminated_by` then says which signal it was.
* :func:`deferred_signals`: a signal that lands while worker processes are being started (a
  process pool, a Dask ``LocalCluster`` being built) could leave them half-owned: started, but not
  yet recorded where the cleanup finds them. The block holds the first SIGINT or SIGTERM until it
  has ended, then hands it to the handler that was in place before, so the cleanup sees every
  process the block started. A second signal while the block runs acts at once (a start that hangs
  can still be stopped), as the first one would have. Blocks are not meant to nest.

* :func:`ignore_ctrl_c`: a worker process the run starts (a Dask worker of the embedded cluster, a
  process pool's worker) ignores SIGINT for its lifetime. A Ctrl-C at the terminal reaches every process
  of the foreground group; the run acts on it in the main process and ends its workers, so a worker
  that raised KeyboardInterrupt itself would only add its traceback to the run's one line.

Handlers can be set in the main thread only; elsewhere both run their block as it is.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from collections.abc import Iterator
from typing import Any

_HELD = (signal.SIGINT, signal.SIGTERM)

#: The signals :func:`sigterm_as_ctrl_c` turned into KeyboardInterrupt during the current command.
_signalled: list[int] = []


def _in_main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def _on_sigterm(signum: int, frame: object) -> None:
    _signalled.append(signum)
    raise KeyboardInterrupt


@contextlib.contextmanager
def sigterm_as_ctrl_c() -> Iterator[None]:
    """While the block runs, SIGTERM raises KeyboardInterrupt; the handler before is put back after."""
    _signalled.clear()
    if not _in_main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous if previous is not None else signal.SIG_DFL)


def terminated_by() -> int | None:
    """The signal number if the last KeyboardInterrupt came from SIGTERM, None if it was Ctrl-C."""
    return _signalled[0] if _signalled else None


def _deliver(signum: int, handler: Any) -> None:
    """Act on ``signum`` as ``handler`` (the one in place before the block) would have."""
    if callable(handler):
        handler(signum, None)
    elif handler == signal.SIG_DFL:
        os.kill(os.getpid(), signum)  # the default action, now that the default is back


@contextlib.contextmanager
def deferred_signals() -> Iterator[None]:
    """Hold the first SIGINT or SIGTERM that arrives in the block; deliver it when the block ends.

    A signal whose handler is ignored, or was set outside Python (``None``), is left alone. If the
    block raises while a signal is held, the signal's KeyboardInterrupt is raised with the block's
    error as its context.
    """
    if not _in_main_thread():
        yield
        return
    previous = {signum: signal.getsignal(signum) for signum in _HELD}
    held: list[int] = []

    def restore() -> None:
        for signum, handler in previous.items():
            if signal.getsignal(signum) is hold:
                signal.signal(signum, handler)

    def hold(signum: int, frame: object) -> None:
        if not held:
            held.append(signum)
            return
        first = held.pop()  # the second one: act now, as the first one would have, and only once
        restore()
        _deliver(first, previous[first])

    for signum, handler in previous.items():
        if handler is not None and handler != signal.SIG_IGN:
            signal.signal(signum, hold)
    try:
        yield
    finally:
        restore()
        if held:
            first = held.pop()
            _deliver(first, previous[first])


def ignore_ctrl_c() -> None:
    """Ignore SIGINT in this process, for its lifetime: for worker processes, run as they start.

    The process pool's ``initializer`` and the embedded Dask cluster's worker preload call it; the main
    process, which ends the workers on Ctrl-C, never does. Outside the main thread it does nothing.
    """
    if _in_main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
