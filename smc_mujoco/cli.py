"""The ``smc-mujoco`` command line: parses, runs the one command asked for, turns errors into exit codes.

Each command is a module of :mod:`smc_mujoco.commands` with ``add(subparsers)`` (its options;
cheap to import, so ``--help`` loads neither numba nor mujoco) and ``run(args) -> int``.
User errors (:class:`UsageError`, bad options) print one line on stderr and exit 2; a failed
simulation exits 3 with one line; Ctrl-C exits 130; anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from smc_mujoco.commands import COMMANDS
from smc_mujoco.commands.common import PROG
from smc_mujoco.errors import SimulationError, UsageError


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
        module = importlib.import_module(f"smc_mujoco.commands.{name}")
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


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    argv = _join_negative_values(list(sys.argv[1:] if argv is None else argv))
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        if getattr(args, "_run", None) is None:
            parser.print_help(sys.stderr)
            return 2
        return int(args._run(args))
    except UsageError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    except SimulationError as exc:
        print(f"{PROG}: simulation failed: {exc}", file=sys.stderr)
        return 3
    except KeyboardInterrupt as exc:
        detail = f": {exc}" if str(exc) else ""
        print(f"{PROG}: interrupted{detail}", file=sys.stderr)
        return 130
