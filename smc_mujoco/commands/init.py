"""``smc-mujoco init FILE.toml``: write an experiment file to edit, the paper's case A with every key commented."""

from __future__ import annotations

import argparse


def add(sub: argparse._SubParsersAction) -> None:
    """Declare the command and its options."""
    p = sub.add_parser(
        "init", help="write an experiment file (the paper's case A, every key commented) to edit for your design"
    )
    p.add_argument("file", metavar="FILE.toml", help="the experiment file to write")
    p.add_argument("--force", action="store_true", help="overwrite FILE.toml if it exists")


def run(args: argparse.Namespace) -> int:
    """Run the command; returns the exit code."""
    from pathlib import Path

    from smc_mujoco.errors import UsageError
    from smc_mujoco.files import write_text
    from smc_mujoco.sim.experiment import template

    path = Path(args.file)
    if path.suffix.lower() != ".toml":
        raise UsageError(f"FILE={args.file!r} must end in .toml (an experiment file)")
    if path.is_dir():
        raise UsageError(f"FILE={args.file!r} is a folder; give a file name ending in .toml")
    if path.exists() and not args.force:
        raise UsageError(f"FILE={args.file!r} exists; pass --force to overwrite it")
    write_text(path, template())
    print(f"wrote {path}: the paper's A-origin; edit it for your design")
    return 0
