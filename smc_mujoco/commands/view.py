"""``smc-mujoco view``: open a rerun recording in the viewer, or say how."""

from __future__ import annotations

import argparse


def add(sub: argparse._SubParsersAction) -> None:
    """Declare the command and its options."""
    p = sub.add_parser("view", help="open a rerun recording (.rrd) in the viewer, or say how to")
    p.add_argument("file", metavar="FILE", help="a .rrd file written by simulate --rrd or paper")
    p.add_argument("--print", dest="print_only", action="store_true", help="only print how to open it")


def run(args: argparse.Namespace) -> int:
    """Run the command; returns the exit code."""
    from smc_mujoco.outputs.viewer import check_recording, has_display, open_command, open_in_viewer

    info = check_recording(args.file)
    if args.print_only or not has_display():
        why = "" if args.print_only else "no display found; "
        print(f"{why}open the recording with:  {open_command(info.path)}")
        return 0
    pid = open_in_viewer(info.path)
    print(f"opened {info.path} in the rerun viewer (pid {pid})")
    return 0
