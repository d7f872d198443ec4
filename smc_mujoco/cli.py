"""The ``smc-mujoco`` command line: parses, runs the one command asked for, turns errors into exit codes.

Each command is a module of :mod:`smc_mujoco.commands` with ``add(subparsers)`` (its options;
cheap to import, so ``--help`` loads neither numba nor mujoco) and ``run(args) -> int``.
User errors (:class:`UsageError`, bad options) print one line on stderr and exit 2; a failed
simulation or a write the machine refused (:class:`OutputError`: a full disk, a file size limit,
an I/O error, a permission) exits 3 with one line that lists the files completed before it;
Ctrl-C exits 130 and SIGTERM 143, both through the same path (the running command cleans up as
for Ctrl-C and lists what is complete); a closed stdout (``| head``) ends quietly with 141, the
code of a process that SIGPIPE ended; anything else is a bug and keeps its traceback (exit 70: a
command's exit 1 says that a verdict failed).
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import importlib
import os
import signal
import sys
import warnings
from collections.abc import Iterator, Sequence
from typing import Any

from smc_mujoco.commands import COMMANDS
from smc_mujoco.commands.common import PROG, warn
from smc_mujoco.errors import OutputError, SimulationError, UsageError, floating_point_notes
from smc_mujoco.interrupts import sigterm_as_ctrl_c, terminated_by


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit 2)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise UsageError(message.replace("\n", " "))


def build_parser() -> argparse.ArgumentParser:
    """The full parser (every subcommand)."""
    from smc_mujoco import __version__

    parser = _Parser(
        prog=PROG, description="Invariant sets of sliding-mode control on a MuJoCo servo and an analytic ODE."
    )
    parser.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMANDS:
        module = importlib.import_module(f"smc_mujoco.commands.{name.replace('-', '_')}")
        module.add(sub)
        sub.choices[name].set_defaults(_run=module.run)
    return parser


def _join_negative_values(argv: list[str]) -> list[str]:
    """Let ``--e0 -0.035,1.75`` through: argparse would read the value as an option."""
    out: list[str] = []
    i = 0
    while i < len(argv):
        a = argv[i]
        if a in ("--e0",) and i + 1 < len(argv) and argv[i + 1].startswith("-"):
            out.append(f"{a}={argv[i + 1]}")
            i += 2
            continue
        out.append(a)
        i += 1
    return out


STDOUT = "<stdout>"


class _GuardedStdout:
    """sys.stdout for the duration of a command: a write or flush that fails raises OutputError("<stdout>")."""

    def __init__(self, stream: Any) -> None:
        self._stream = stream

    def write(self, text: str) -> int:
        try:
            return self._stream.write(text)
        except OSError as exc:
            raise OutputError(STDOUT, exc.errno or errno.EIO, exc.strerror or str(exc)) from None

    def flush(self) -> None:
        try:
            self._stream.flush()
        except OSError as exc:
            raise OutputError(STDOUT, exc.errno or errno.EIO, exc.strerror or str(exc)) from None

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)


def _silence(stream: Any) -> None:
    """Point the file descriptor of a failed stdout at /dev/null, so that the flush at exit cannot fail again.

    This is what the :mod:`signal` documentation advises for a closed pipe (its note on SIGPIPE).
    Streams without a descriptor of their own (captured output) are left alone.
    """
    try:
        fd = stream.fileno()
    except (AttributeError, OSError, ValueError):
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, fd)
    finally:
        os.close(devnull)


# rerun logs a failed file write on stderr itself, then reports it to us, which say it in one line; and
# a recording stream that a signal drops before it was saved ("Dropping data in MemorySink") is the
# temporary that Ctrl-C or SIGTERM removes, which the run's last line already accounts for
_RERUN_LOG = "warn,re_log_encoding::rrd=off,re_sdk::recording_stream=off,re_sdk::log_sink=off"


@contextlib.contextmanager
def _rerun_write_errors_unlogged(command: str) -> Iterator[None]:
    """While a command that writes recordings runs, keep rerun's own write-error log lines off stderr.

    rerun reads ``RUST_LOG`` when it is first imported; a value the user set is left alone, and
    ``view`` (whose viewer inherits the environment) keeps rerun's own logging.
    """
    if command == "view" or "RUST_LOG" in os.environ:
        yield
        return
    os.environ["RUST_LOG"] = _RERUN_LOG
    try:
        yield
    finally:
        os.environ.pop("RUST_LOG", None)


def _completed() -> str:
    from smc_mujoco.commands.common import finished_outputs

    return finished_outputs()


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    argv = _join_negative_values(list(sys.argv[1:] if argv is None else argv))
    files = sys.modules.get("smc_mujoco.files")
    if files is not None:
        files.forget_completed()
    stdout = sys.stdout
    sys.stdout = _GuardedStdout(stdout)
    try:
        with sigterm_as_ctrl_c():  # SIGTERM takes Ctrl-C's path: the command's cleanup runs
            return _run(argv)
    finally:
        sys.stdout = stdout


@contextlib.contextmanager
def _design_warnings_as_lines() -> Iterator[None]:
    """The theory's :class:`~smc_mujoco.theory.caveats.DesignWarning` s as ``smc-mujoco: warning: ...`` lines on
    stderr, each message once per command; other warnings as Python shows them. Restored on the way out."""
    from smc_mujoco.theory.caveats import DesignWarning

    shown: set[str] = set()
    with warnings.catch_warnings():
        warnings.simplefilter("always", DesignWarning)
        default = warnings.showwarning

        def show(message, category, filename, lineno, file=None, line=None):  # noqa: ANN001
            if issubclass(category, DesignWarning):
                text = str(message)
                if text not in shown:
                    shown.add(text)
                    print(f"{PROG}: warning: {text}", file=sys.stderr)
                return
            default(message, category, filename, lineno, file, line)

        warnings.showwarning = show
        yield


def _run(argv: list[str]) -> int:
    with _design_warnings_as_lines():
        return _run_command(argv)


def _run_command(argv: list[str]) -> int:
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        if getattr(args, "_run", None) is None:
            parser.print_help(sys.stderr)
            return 2
        with _rerun_write_errors_unlogged(args.command), floating_point_notes(warn):
            code = int(args._run(args))
        sys.stdout.flush()  # a full device or a closed pipe shows here, not in the flush at exit
        return code
    except UsageError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    except SimulationError as exc:
        print(f"{PROG}: simulation failed: {exc}", file=sys.stderr)
        return 3
    except KeyboardInterrupt as exc:
        detail = f": {exc}" if str(exc) else ""
        signum = terminated_by()
        if signum is not None:
            print(f"{PROG}: terminated{detail}", file=sys.stderr)
            return 128 + signum
        print(f"{PROG}: interrupted{detail}", file=sys.stderr)
        return 130
    except OutputError as exc:
        if exc.filename == STDOUT:
            _silence(sys.stdout._stream if isinstance(sys.stdout, _GuardedStdout) else sys.stdout)
            if exc.errno == errno.EPIPE:
                return 128 + signal.SIGPIPE  # the reader has gone: nothing to say, and nowhere to say it
        done = _completed()
        listed = "" if exc.filename == STDOUT and done.startswith("nothing") else f"; {done}"
        print(f"{PROG}: output failed: {exc}{listed}", file=sys.stderr)
        return 3
    except OSError as exc:
        from smc_mujoco.files import fault_code

        code = fault_code(exc)
        if code is None:
            raise
        # a write outside the outputs (a library's cache, say) that the machine refused
        where = f" on {exc.filename!r}" if exc.filename else ""
        print(f"{PROG}: I/O failed{where}: {os.strerror(code)}; {_completed()}", file=sys.stderr)
        return 3


#: The exit code of an internal error (a bug), sysexits' EX_SOFTWARE: not 1, which says that a verdict fails.
INTERNAL_ERROR = 70


def console_main() -> None:
    """The ``smc-mujoco`` console command and ``python -m smc_mujoco``: :func:`main`, then exit with its code.

    An interrupted or terminated run (exit 130, 143) has already cleaned up (complete files kept,
    temporaries removed, worker processes ended) and said so; it then ends at once, so that nothing of
    the interpreter's shutdown (joining the threads of a process pool whose workers were just ended)
    can change its exit status. An internal error keeps its traceback (for a report) and exits
    :data:`INTERNAL_ERROR`, so that exit 1 means a failed verdict and nothing else.
    """
    try:
        code = main()
    except Exception:
        import traceback

        traceback.print_exc()
        print(f"{PROG}: internal error (a bug; please report it with the traceback above)", file=sys.stderr)
        code = INTERNAL_ERROR
    if code in (128 + signal.SIGINT, 128 + signal.SIGTERM):
        with contextlib.suppress(OSError, ValueError):
            sys.stdout.flush()
            sys.stderr.flush()
        os._exit(code)
    raise SystemExit(code)
