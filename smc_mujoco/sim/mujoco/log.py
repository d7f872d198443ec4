"""MuJoCo's warning handler, process-global like its callbacks: set in one place and always put back.

Without a handler of its own, MuJoCo prints each warning on stdout and appends it to ``MUJOCO_LOG.TXT``
in the working folder. :func:`mujoco_warnings` (used by :class:`~smc_mujoco.sim.mujoco.callbacks.CallbackGuard`
around every simulation, and around reading a model file) collects them instead and says each once.
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Iterator

import mujoco


@contextlib.contextmanager
def mujoco_warnings(where: str = "MuJoCo") -> Iterator[None]:
    """While the block runs, each of MuJoCo's warnings becomes one ``smc-mujoco: warning:`` line on stderr.

    Without a handler of its own, MuJoCo prints a warning ("XML contains a 'NaN'", "Nan, Inf or huge
    value in QACC") and appends it to ``MUJOCO_LOG.TXT`` in the working folder. Here each distinct text
    is said once, when the block ends (not from inside MuJoCo's C code), and no file is written; the
    handler that was set before is put back, also on an exception.

    Args:
        where: what the lines name as the source (``"model file 'my.xml'"``).
    """
    texts: list[str] = []

    def collect(message: object) -> None:
        text = " ".join(str(message).split())
        if text not in texts:
            texts.append(text)

    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(collect)
    try:
        yield
    finally:
        mujoco.set_mju_user_warning(previous)
        for text in texts:
            print(f"smc-mujoco: warning: {where}: {text}", file=sys.stderr)
