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


def seed_arg(text: str) -> int:
    """``--seed N``: an integer >= 0 (the root of numpy's ``SeedSequence``, which takes no negative entropy)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--seed {text!r} is not an integer; give an integer >= 0") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"--seed {value} must be an integer >= 0 (the root of the runs' seeds)")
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


SCENARIO_NAMES = "A-origin, A-edge-pos, A-edge-neg, B-1, B-2, B-3, C-1"


def add_source_args(p: argparse.ArgumentParser, *, scenario_help: str | None = None) -> None:
    """``--scenario NAME`` or ``--config FILE.toml``: the two alternative sources of a scenario.

    Args:
        p: the command's parser.
        scenario_help: the help text of ``--scenario`` (default: the paper's scenario names).
    """
    p.add_argument("--scenario", default=None, help=scenario_help or f"the paper's scenario ({SCENARIO_NAMES})")
    p.add_argument(
        "--config", metavar="FILE.toml", default=None,
        help="experiment file (smc-mujoco init writes one); the flags given override its values",
    )  # fmt: skip


def add_plant_controller_args(p: argparse.ArgumentParser, *, e0: bool = True) -> None:
    """The plant and controller flags every simulating command takes; each defaults to None ("not given").

    Args:
        p: the command's parser.
        e0: declare ``--e0`` too (montecarlo draws its starts and has none).
    """
    from smc_mujoco.servo.names import LAWS

    p.add_argument(
        "--param", action="append", metavar="NAME=VALUE",
        help="plant parameter override (J, Fs, Fc, vs, sigma, TL); repeatable",
    )  # fmt: skip
    p.add_argument("--law", help=f"control law: {', '.join(LAWS)} (default: the scenario's)")
    p.add_argument("--k", type=float_arg("--k"), help="gain k, N m")
    p.add_argument("--gamma", type=float_arg("--gamma"), help="slope gamma of the smooth laws, s/rad")
    p.add_argument("--lambda", dest="lam", type=float_arg("--lambda"), help="slope lambda of s, 1/s")
    if e0:
        p.add_argument("--e0", type=e0_arg, help="initial error E1,E2 (rad, rad/s)")
    p.add_argument("--u-max", dest="u_max", type=float_arg("--u-max"), help="actuator limit |u| <= U, N m")
    p.add_argument(
        "--sample-rate", dest="sample_rate", type=float_arg("--sample-rate"),
        help="sampled controller rate, Hz (zero-order hold)",
    )  # fmt: skip


def experiment_from_args(args: argparse.Namespace, *, neither: str | None = None):
    """The experiment of ``--config`` with the command-line flags applied; None for ``--scenario``.

    A flag replaces the file's value as if it were written in the file, so what follows from it is
    computed again: ``k = "design"`` is designed for the overridden plant, lambda and box, and a box
    given by ``rel`` follows an overridden plant (ranges given in the file stay as given).

    Args:
        args: the parsed command line (``scenario``, ``config`` and any plant and controller flags).
        neither: the message when neither ``--scenario`` nor ``--config`` is given (default: the common one).

    Raises:
        UsageError: both or neither of ``--scenario`` and ``--config``; a bad file; a flag the file's
            ``from_model`` contradicts; a bad value.
    """
    import dataclasses

    from smc_mujoco.errors import UsageError

    scenario, config = getattr(args, "scenario", None), getattr(args, "config", None)
    if scenario is not None and config is not None:
        raise UsageError(
            f"--scenario {scenario!r} and --config {config!r} are alternatives; give one of them"
        )
    if scenario is None and config is None:
        raise UsageError(neither or "give --scenario NAME (a paper scenario) or --config FILE.toml (your experiment)")
    if config is None:
        return None
    from smc_mujoco.servo.params import parse_param_overrides
    from smc_mujoco.sim.experiment import build_experiment, read_experiment

    exp = read_experiment(config)
    plant = exp.plant
    if getattr(args, "param", None):
        given = [item.partition("=")[0].strip() for item in args.param]
        clash = [n for n in ("J", "sigma", "Fc") if n in given]
        if (exp.model.from_model or getattr(args, "from_model", False)) and clash:
            raise UsageError(
                f"--param {clash[0]} is read from the model while {config!r} says [model] from_model = true; "
                "drop the flag or set from_model = false"
            )
        plant = parse_param_overrides(args.param, exp.plant)
    controller = {
        key: getattr(args, key) for key in ("law", "k", "gamma", "lam", "u_max", "sample_rate")
        if getattr(args, key, None) is not None
    }  # fmt: skip
    start = exp.start
    if getattr(args, "e0", None) is not None:
        start = dataclasses.replace(start, e0=args.e0)
    run = exp.run
    if getattr(args, "duration", None) is not None:
        run = dataclasses.replace(run, duration=args.duration)
    model = exp.model
    if getattr(args, "model", None):
        from pathlib import Path

        model = dataclasses.replace(model, file=str(Path(args.model).resolve()))
    if getattr(args, "from_model", False):
        model = dataclasses.replace(model, from_model=True)
        if not model.file:
            raise UsageError("--from-model needs --model FILE (your MJCF) or [model] file in the experiment file")
    if plant == exp.plant and not controller and start is exp.start and run is exp.run and model is exp.model:
        return exp
    box = dataclasses.replace(exp.box, nominal=plant) if plant != exp.plant else exp.box
    return build_experiment(
        plant, box, dataclasses.replace(exp.controller, **controller), exp.reference, start, run, model,
        base_dir=exp.base_dir, source=exp.source,
    )  # fmt: skip


def scenario_from_args(args: argparse.Namespace, *, experiment=None, neither: str | None = None):
    """The scenario of ``--scenario`` or ``--config`` with the command-line overrides applied.

    Args:
        args: the parsed command line.
        experiment: the experiment already read by :func:`experiment_from_args` (its scenario is returned);
            None reads ``--config`` here, or takes ``--scenario``.
        neither: the message when neither source is given.
    """
    from smc_mujoco.errors import require_finite

    if getattr(args, "tail_from", None) is not None:
        require_finite("--tail-from", args.tail_from)
    exp = experiment if experiment is not None else experiment_from_args(args, neither=neither)
    if exp is not None:
        return exp.scenario
    from smc_mujoco.servo.params import parse_param_overrides
    from smc_mujoco.sim.scenario import get_scenario
    from smc_mujoco.theory.design import PAPER_GAMMA

    sc = get_scenario(args.scenario)
    changes: dict[str, object] = {}
    plant = sc.plant
    if getattr(args, "from_model", False):
        from smc_mujoco.errors import UsageError

        if not getattr(args, "model", None):
            raise UsageError("--from-model needs --model FILE (your MJCF): J, sigma and Fc are read from it")
        clash = [n for n in ("J", "sigma", "Fc") if any(i.partition("=")[0].strip() == n for i in args.param or [])]
        if clash:
            raise UsageError(f"--param {clash[0]} is read from the model with --from-model; drop one of them")
        from smc_mujoco.sim.mujoco.physics import read_servo_physics

        changes["plant"] = plant = read_servo_physics(args.model).servo_params(plant)
    if getattr(args, "param", None):
        changes["plant"] = parse_param_overrides(args.param, plant)
    for name in ("law", "k", "gamma", "lam", "e0", "duration", "u_max", "sample_rate"):
        value = getattr(args, name, None)
        if value is not None:
            changes[name] = value
    if changes.get("law") not in (None, "sgn") and "gamma" not in changes and sc.law == "sgn":
        changes["gamma"] = PAPER_GAMMA  # a smooth law in place of case B's sgn takes Appendix A's slope
    return sc.replace(**changes) if changes else sc


def add_model_args(p: argparse.ArgumentParser) -> None:
    """``--model FILE`` and ``--from-model``: the MuJoCo model and whether its own physics is used.

    Args:
        p: the command's parser.
    """
    p.add_argument("--model", help="MuJoCo model file (default: the project's models/servo.xml)")
    p.add_argument(
        "--from-model", dest="from_model", action="store_true",
        help="use the model file's own physics: J (bodies and armature), sigma (damping), Fc (frictionloss), gear",
    )  # fmt: skip


def model_options(args: argparse.Namespace, exp, engine: str) -> dict[str, object]:
    """The engine's ``model_path`` and ``from_model`` options from the flags and the experiment file.

    Args:
        args: the parsed command line (``model``, ``from_model``).
        exp: the experiment of ``--config``, or None.
        engine: "ode" or "mujoco" (the ODE engine takes neither option).
    """
    if engine != "mujoco":
        return {}
    model = args.model or (exp.model_path if exp is not None else None)
    from_model = bool(getattr(args, "from_model", False) or (exp is not None and exp.model.from_model))
    out: dict[str, object] = {"model_path": model} if model else {}
    if from_model:
        out["from_model"] = True
    return out


def run_option(args: argparse.Namespace, name: str, exp, default: object) -> object:
    """A run option: the flag when given, else the experiment file's ``[run]`` value, else ``default``.

    Args:
        args: the parsed command line (the flag is ``args.<name>``, None when not given).
        name: the option (engine, friction, dt, tail_from).
        exp: the experiment of ``--config``, or None.
        default: the command's own default.
    """
    value = getattr(args, name, None)
    if value is not None:
        return value
    if exp is not None:
        value = getattr(exp.run, name)
        if name == "engine" and value == "both":
            return default  # a command that runs one engine takes its own default
        return default if value is None else value
    return default


def warn(message: str) -> None:
    """One warning line on stderr (the run goes on)."""
    print(f"{PROG}: warning: {message}", file=sys.stderr)


#: A gain within this fraction above what its condition needs is said to have no margin.
NO_MARGIN = 0.01


def check_scenario(sc) -> None:
    """One warning line for each thing the theory does not cover in this run (the run goes on).

    * the gain misses its case's attractiveness condition (Eq. 6 / 16), or meets it within
      :data:`NO_MARGIN` (1 %) of what it needs;
    * the actuator limit is below the gain (u_max < k): the law saturates before it reaches k, so the
      condition proved with k does not hold with the torque the actuator gives;
    * e(0) lies outside the case's starting set.

    Args:
        sc: the scenario to run.
    """
    from smc_mujoco.theory.design import gain_check

    check = gain_check(sc)
    if check is not None and not check.ok:
        warn(
            f"k={sc.k:g} does not meet {check.condition}: k must exceed {check.k_needed:.4g} N m for case {sc.case} "
            f"(h = {check.h:.4g}); the sets of the paper are not guaranteed"
        )
    elif check is not None and sc.k < (1.0 + NO_MARGIN) * check.k_needed:
        warn(
            f"k={sc.k:g} meets {check.condition} with no margin: it needs {check.k_needed:.4g} N m "
            f"({100 * (sc.k / check.k_needed - 1):.2g} % below k, less than {100 * NO_MARGIN:g} %); "
            "a plant slightly outside the box breaks it"
        )
    if sc.u_max < sc.k:
        need = f" (h = {check.h:.4g} N m)" if check is not None else ""
        warn(
            f"u_max={sc.u_max:g} N m is below k={sc.k:g} N m: the actuator saturates before the law reaches its gain, "
            f"so the design's condition, proved for k, fails under saturation{need}"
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
