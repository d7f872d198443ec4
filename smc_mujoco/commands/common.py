"""What the commands share: argument parsers, the scenario built from flags, warnings, JSON output.

Importing this module loads neither numba nor mujoco, so ``--help`` stays fast.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable

PROG = "smc-mujoco"


def float_arg(name: str) -> Callable[[str], float]:
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name}={text!r} is not a number") from None
        return value

    return parse


def max_points_arg(text: str) -> int:
    """``--max-points N``: 0 (every step) or a sample budget of at least 6 (both ends and two bins)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--max-points {text!r} is not an integer") from None
    if value != 0 and value < 6:
        raise argparse.ArgumentTypeError(f"--max-points {value} must be 0 (every step) or an integer >= 6")
    return value


def e0_arg(text: str) -> tuple[float, float]:
    parts = text.split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        e1, e2 = (float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--e0 {text!r} is malformed; expected E1,E2 (two numbers, rad and rad/s)"
        ) from None
    if not (math.isfinite(e1) and math.isfinite(e2)):
        raise argparse.ArgumentTypeError(f"--e0 {text!r} is not finite; E1 and E2 must be finite numbers")
    return e1, e2


def print_json(obj: object) -> None:
    """Print ``obj`` as one strict JSON object (NaN and inf as null)."""
    from smc_mujoco.outputs.files import jsonable

    print(json.dumps(jsonable(obj), allow_nan=False))


def scenario_from_args(args: argparse.Namespace):
    """The scenario named by ``--scenario`` with the command-line overrides applied."""
    from smc_mujoco.errors import require_finite
    from smc_mujoco.servo.params import parse_param_overrides
    from smc_mujoco.sim.scenario import get_scenario
    from smc_mujoco.theory.design import PAPER_GAMMA

    sc = get_scenario(args.scenario)
    changes: dict[str, object] = {}
    if getattr(args, "param", None):
        changes["plant"] = parse_param_overrides(args.param, sc.plant)
    for name in ("law", "k", "gamma", "lam", "e0", "duration", "u_max", "sample_rate"):
        value = getattr(args, name, None)
        if value is not None:
            changes[name] = value
    if getattr(args, "tail_from", None) is not None:
        require_finite("--tail-from", args.tail_from)
    if changes.get("law") not in (None, "sgn") and "gamma" not in changes and sc.law == "sgn":
        changes["gamma"] = PAPER_GAMMA  # a smooth law in place of case B's sgn takes Appendix A's slope
    return sc.replace(**changes) if changes else sc


def warn(message: str) -> None:
    """One warning line on stderr (the run goes on)."""
    print(f"{PROG}: warning: {message}", file=sys.stderr)


def check_scenario(sc) -> None:
    """Warn when the gain misses its case's attractiveness condition or e(0) starts outside its sets."""
    from smc_mujoco.theory.design import gain_check

    check = gain_check(sc)
    if check is not None and not check.ok:
        warn(
            f"k={sc.k:g} does not meet {check.condition}: k must exceed {check.k_needed:.4g} N m for case {sc.case} "
            f"(h = {check.h:.4g}); the sets of the paper are not guaranteed"
        )
    from smc_mujoco.theory.sets import case_sets

    # Theta (case B) is built from e(0) itself and always holds it: the case's start set is the one to check
    cs = case_sets(sc)
    if cs is not None and not bool(cs.start.in_closure(sc.e0[0], sc.e0[1])):
        st = cs.start
        warn(f"e0={sc.e0[0]:g},{sc.e0[1]:g} is outside {st.name} ({st.label}); its invariance says nothing here")


def finished_outputs(folder: str | None = None) -> str:
    """What a run that stopped early (Ctrl-C, SIGTERM, a refused write) completed, in words.

    Every output goes through :func:`smc_mujoco.outputs.files.atomic_path`, which records each
    file it completes; only those exist under their final names, so this lists them.

    Args:
        folder: the command's output folder: only its files are listed, by their names in it, and
            a missing ``report.json`` is said. None lists every file the command completed.
    """
    from pathlib import Path

    from smc_mujoco.outputs.files import completed_outputs

    done = [str(p) for p in completed_outputs()]
    if folder is not None:
        root = Path(folder).resolve()
        done = [str(p.resolve().relative_to(root)) for p in map(Path, done) if p.resolve().is_relative_to(root)]
    where = f" in {folder}" if folder is not None else ""
    if not done:
        return f"nothing was written{' to ' + folder if folder is not None else ''}"
    names = ", ".join(done[:4]) + (", ..." if len(done) > 4 else "")
    tail = "" if folder is None or "report.json" in done else "; no report was written"
    return f"{len(done)} complete file(s){where} ({names}){tail}"


def add_worker_options(p: argparse.ArgumentParser) -> None:
    """``--workers`` and ``--scheduler``: where a chunked study (montecarlo, falsify) runs its chunks.

    Args:
        p: the command's parser.
    """
    p.add_argument("--workers", type=int, default=1, help="worker processes; > 1 starts a local Dask cluster")
    p.add_argument("--scheduler", help="run on an existing Dask cluster: its scheduler's tcp://HOST:PORT")


def check_worker_options(args: argparse.Namespace) -> None:
    """UsageError for ``--workers`` below 1 or given together with ``--scheduler``.

    Args:
        args: the parsed options of a command declared with :func:`add_worker_options`.
    """
    from smc_mujoco.errors import UsageError

    if args.workers < 1:
        raise UsageError(f"--workers {args.workers!r} must be >= 1 (worker processes)")
    if args.scheduler and args.workers != 1:
        raise UsageError(f"--workers {args.workers!r} and --scheduler both given; the cluster's workers run the chunks")
