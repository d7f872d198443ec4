"""``smc-mujoco view``: open rerun recordings in the viewer, serve them in rerun's web viewer, or say how."""

from __future__ import annotations

import argparse
import shlex
from pathlib import Path


def add(sub: argparse._SubParsersAction) -> None:
    """Declare the command and its options."""
    p = sub.add_parser(
        "view", help="open rerun recordings (.rrd) in the viewer or, with --web, in a browser; or say how to"
    )
    p.add_argument(
        "file", metavar="FILE", help="a .rrd file written by simulate --rrd or paper, or a folder: every .rrd in it"
    )
    p.add_argument("--print", dest="print_only", action="store_true", help="only print how to open it")
    p.add_argument(
        "--web",
        action="store_true",
        help="serve the recordings in rerun's web viewer on 127.0.0.1, print its URL and run until Ctrl-C",
    )


def run(args: argparse.Namespace) -> int:
    """Run the command; returns the exit code."""
    from smc_mujoco.outputs import viewer

    infos = viewer.recordings_in(args.file)
    paths = [i.path for i in infos]
    if args.web:
        return _serve(paths)
    if not viewer.has_display():
        print(f"no display found; open it in a browser with:  {viewer.web_command(args.file)}")
        return 0
    if args.print_only:
        how = (
            viewer.open_command(paths[0])
            if len(paths) == 1
            else " ".join(["rerun", *map(shlex.quote, map(str, paths))])
        )
        print(f"open the recording with:  {how}")
        return 0
    pid = viewer.open_in_viewer(paths[0]) if len(paths) == 1 else viewer.open_recordings(paths)
    print(f"opened {', '.join(str(p) for p in paths)} in the rerun viewer (pid {pid})")
    return 0


def _serve(paths: list[Path]) -> int:
    """Serve ``paths`` in the web viewer until Ctrl-C (exit 0) or until the server exits (its code).

    Ctrl-C is how the user stops the server it serves; SIGTERM is someone else ending the run, which
    exits 143 as every command does (the server is stopped either way).
    """
    from smc_mujoco.interrupts import terminated_by
    from smc_mujoco.outputs.viewer import WebViewer

    names = ", ".join(p.name for p in paths)
    with WebViewer(paths) as web:
        print(f"rerun's web viewer serves {names}; open in a browser (Ctrl-C stops it):", flush=True)
        print(f"  {web.url}", flush=True)
        try:
            code = web.wait()
        except KeyboardInterrupt:
            if terminated_by() is not None:
                raise KeyboardInterrupt("the web viewer was stopped") from None
            print("stopped", flush=True)
            return 0
    return code
