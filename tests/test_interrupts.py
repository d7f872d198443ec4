"""Ctrl-C and SIGTERM held while worker processes start: delivered once the block ends, the second at once."""

from __future__ import annotations

import os
import signal
import subprocess
import sys

import pytest

from smc_mujoco.interrupts import deferred_signals, sigterm_as_ctrl_c, terminated_by


@pytest.fixture
def own_handlers():
    """SIGINT and SIGTERM raise KeyboardInterrupt naming the signal, as the command line's handlers do."""
    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}

    def handler(signum, frame):
        raise KeyboardInterrupt(f"delivered {signal.Signals(signum).name}")

    for s in before:
        signal.signal(s, handler)
    yield handler
    for s, h in before.items():
        signal.signal(s, h)


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_in_the_block_is_delivered_when_it_ends(own_handlers, signum):
    ran = []
    with pytest.raises(KeyboardInterrupt, match=f"^delivered {signum.name}$"):
        with deferred_signals():
            os.kill(os.getpid(), signum)
            ran.append("after the signal")  # the block is not cut short
    assert ran == ["after the signal"]
    assert signal.getsignal(signal.SIGINT) is own_handlers and signal.getsignal(signal.SIGTERM) is own_handlers


def test_a_second_signal_acts_at_once(own_handlers):
    ran = []
    with pytest.raises(KeyboardInterrupt, match="^delivered SIGINT$"):  # as the first one
        with deferred_signals():
            os.kill(os.getpid(), signal.SIGINT)
            ran.append("held")
            os.kill(os.getpid(), signal.SIGTERM)
            ran.append("not reached")
    assert ran == ["held"]
    assert signal.getsignal(signal.SIGINT) is own_handlers and signal.getsignal(signal.SIGTERM) is own_handlers


def test_the_second_signal_delivers_the_first(own_handlers):
    """SIGTERM held, then Ctrl-C: the run ends as SIGTERM would have ended it (exit 143, not 130)."""
    with pytest.raises(KeyboardInterrupt, match="^delivered SIGTERM$"):
        with deferred_signals():
            os.kill(os.getpid(), signal.SIGTERM)
            os.kill(os.getpid(), signal.SIGINT)


def test_a_block_that_raises_while_a_signal_is_held(own_handlers):
    with pytest.raises(KeyboardInterrupt, match="^delivered SIGINT$") as got:
        with deferred_signals():
            os.kill(os.getpid(), signal.SIGINT)
            raise OSError("the start failed")
    assert isinstance(got.value.__context__, OSError) and str(got.value.__context__) == "the start failed"
    assert signal.getsignal(signal.SIGINT) is own_handlers


def test_a_default_handler_gets_the_default_action_after_the_block():
    """With SIGTERM's default in place, the held signal ends the process, but only once the block is done."""
    code = (
        "import os, signal, sys\n"
        "from smc_mujoco.interrupts import deferred_signals\n"
        "signal.signal(signal.SIGTERM, signal.SIG_DFL)\n"
        "with deferred_signals():\n"
        "    os.kill(os.getpid(), signal.SIGTERM)\n"
        "    print('the block ended', flush=True)\n"
        "print('not reached', flush=True)\n"
    )
    got = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert got.returncode == -signal.SIGTERM, got.stderr
    assert got.stdout == "the block ended\n"


def test_sigterm_as_ctrl_c_says_which_signal_it_was():
    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(KeyboardInterrupt, match="^$"):  # the same bare KeyboardInterrupt as Ctrl-C
        with sigterm_as_ctrl_c():
            os.kill(os.getpid(), signal.SIGTERM)
    assert terminated_by() == signal.SIGTERM
    assert signal.getsignal(signal.SIGTERM) is before
    with pytest.raises(KeyboardInterrupt, match="^a Ctrl-C$"):
        with sigterm_as_ctrl_c():
            raise KeyboardInterrupt("a Ctrl-C")
    assert terminated_by() is None  # a new block forgets the SIGTERM of the last one


def test_no_signal_no_interrupt_and_handlers_restored(own_handlers):
    with deferred_signals():
        assert signal.getsignal(signal.SIGINT) is not own_handlers  # held while the block runs
    assert signal.getsignal(signal.SIGINT) is own_handlers and signal.getsignal(signal.SIGTERM) is own_handlers


def test_an_ignored_signal_stays_ignored(own_handlers):
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    with deferred_signals():
        assert signal.getsignal(signal.SIGTERM) == signal.SIG_IGN  # not replaced by the hold
        os.kill(os.getpid(), signal.SIGTERM)
    assert signal.getsignal(signal.SIGTERM) == signal.SIG_IGN


def test_ctrl_c_while_the_local_cluster_starts_closes_it(own_handlers, monkeypatch):
    """The signal lands inside LocalCluster's constructor; the cluster is built, then closed with its workers."""
    import distributed
    from distributed.core import Status

    from smc_mujoco.studies.distributed import ChunkRunner

    built = []

    class Interrupted(distributed.LocalCluster):
        def __init__(self, *args, **kwargs):
            os.kill(os.getpid(), signal.SIGINT)
            super().__init__(*args, **kwargs)
            built.append(self)

    monkeypatch.setattr(distributed, "LocalCluster", Interrupted)
    with pytest.raises(KeyboardInterrupt, match="^delivered SIGINT$"):
        with ChunkRunner(2):
            pytest.fail("the block ran although the start was interrupted")
    assert len(built) == 1 and built[0].status == Status.closed
    assert not built[0].workers  # its worker processes are gone with it
