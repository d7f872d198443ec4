"""Flags that were renamed: the old spelling keeps working for one release, with one warning line.

Importing this module loads neither numba nor mujoco, so ``--help`` stays fast.
"""

from __future__ import annotations

import argparse
import sys

PROG = "smc-mujoco"


#: What an old spelling of a renamed flag says on stderr, as a warning line, the first time it is given.
RENAMED = "{old} is now {new} (the old spelling goes in the next release)"


class _Spelled(argparse.Action):
    """Stores the value like ``store``, and records which spelling gave it (the last one given wins).

    ``renamed_to`` is None for the flag's own name; for an old spelling it is the flag's action, and the
    first use prints :data:`RENAMED` once.
    """

    def __init__(self, option_strings, dest, *, flag: str, renamed_to: argparse.Action | None = None, **kwargs):
        super().__init__(option_strings, dest, **kwargs)
        self.flag, self.renamed_to = flag, renamed_to

    def __call__(self, parser, namespace, values, option_string=None):  # noqa: ANN001
        setattr(namespace, self.dest, values)
        spelled = vars(namespace).setdefault("_spelled", {})
        if self.renamed_to is not None:
            noticed = vars(namespace).setdefault("_renamed_noticed", set())
            if option_string not in noticed:
                noticed.add(option_string)
                print(f"{PROG}: warning: {RENAMED.format(old=option_string, new=self.flag)}", file=sys.stderr)
            # the parser is built afresh for each command line, so a required flag given in its old spelling
            # is satisfied here rather than missing
            self.renamed_to.required = False
        spelled[self.flag] = option_string


def add_renamed(p: argparse.ArgumentParser, flag: str, old: str, *, old_type=None, **kwargs) -> argparse.Action:
    """Declare ``flag`` and keep its old spelling ``old`` working for one release (hidden from ``--help``).

    The old spelling stores the same value in the same place, prints :data:`RENAMED` once as a warning, and its
    bad values are refused as they were before; :func:`given_as` says which spelling a message should name.

    Args:
        p: the command's parser.
        flag: the flag's name, e.g. ``"--n"``.
        old: its old spelling, e.g. ``"--samples"``.
        old_type: the old spelling's ``type=`` where its error names the flag (default: ``kwargs["type"]``).
        kwargs: ``add_argument``'s options of the flag (a value-taking flag: ``type``, ``default``, ``dest`` ...).

    Returns:
        the flag's action.
    """
    action = p.add_argument(flag, action=_Spelled, flag=flag, **kwargs)
    p.add_argument(
        old, action=_Spelled, flag=flag, renamed_to=action, dest=action.dest, default=argparse.SUPPRESS,
        help=argparse.SUPPRESS, type=old_type or kwargs.get("type"), metavar=kwargs.get("metavar"),
    )  # fmt: skip
    return action


def given_as(args: argparse.Namespace, flag: str) -> str:
    """How the command line spelled ``flag``: its old spelling when that gave the value, else ``flag`` itself.

    Args:
        args: the parsed command line.
        flag: a flag declared with :func:`add_renamed`.
    """
    return getattr(args, "_spelled", {}).get(flag, flag)
