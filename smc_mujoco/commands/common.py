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


def e0_arg(text: str, flag: str = "--e0") -> tuple[float, float]:
    parts = text.split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        e1, e2 = (float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{flag} {text!r} is malformed; expected E1,E2 (two numbers, rad and rad/s)"
        ) from None
    if not (math.isfinite(e1) and math.isfinite(e2)):
        raise argparse.ArgumentTypeError(f"{flag} {text!r} is not finite; E1 and E2 must be finite numbers")
    return e1, e2


def theta_e0_arg(text: str) -> tuple[float, float]:
    """``--theta-e0 E1,E2``: as ``--e0``."""
    return e0_arg(text, "--theta-e0")


def print_json(obj: object) -> None:
    """Print ``obj`` as one strict JSON object (NaN and inf as null)."""
    from smc_mujoco.files import jsonable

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
    from smc_mujoco.servo.names import DISCRETIZATIONS, LAWS

    p.add_argument(
        "--param", action="append", metavar="NAME=VALUE",
        help="plant parameter override (J, Fs, Fc, vs, sigma, TL); repeatable",
    )  # fmt: skip
    p.add_argument("--law", help=f"control law: {', '.join(LAWS)} (default: the scenario's)")
    p.add_argument("--k", type=float_arg("--k"), help="gain k, N m")
    p.add_argument("--gamma", type=float_arg("--gamma"), help="slope gamma of the smooth laws, s/rad")
    p.add_argument("--lambda", dest="lam", type=float_arg("--lambda"), help="slope lambda of s, 1/s")
    p.add_argument(
        "--e-per", dest="e_per", type=float_arg("--e-per"),
        help="permissible |e1| of the design, rad: Delta = {|e1| < e_per, |s| <= lambda e_per} (default pi/3600)",
    )  # fmt: skip
    if e0:
        p.add_argument("--e0", type=e0_arg, help="initial error E1,E2 (rad, rad/s)")
        p.add_argument(
            "--t0", type=float_arg("--t0"),
            help="reference time at the start, s: the run tracks x_d(t + T0) (a replay starts at a proof's phase)",
        )  # fmt: skip
        p.add_argument(
            "--theta-e0", dest="theta_e0", type=theta_e0_arg,
            help="the initial error E1,E2 whose Theta (Eq. 11) the run is judged against (default: --e0)",
        )  # fmt: skip
    p.add_argument("--u-max", dest="u_max", type=float_arg("--u-max"), help="actuator limit |u| <= U, N m")
    p.add_argument(
        "--sample-rate", dest="sample_rate", type=float_arg("--sample-rate"),
        help="sampled controller rate, Hz (zero-order hold)",
    )  # fmt: skip
    p.add_argument(
        "--discretization", metavar="NAME",
        help=f"a sampled controller's law: {' or '.join(DISCRETIZATIONS)} (u = law(s_k), the default; backward Euler "
        "of sgn and sat, see docs/sampled.md)",
    )  # fmt: skip
    p.add_argument(
        "--law-inertia", dest="law_inertia", type=float_arg("--law-inertia"), metavar="J",
        help="the inertia the implicit law predicts with, kg m^2 (default: the box's nominal J; a replay gives it)",
    )  # fmt: skip


#: The controller flags that replace an experiment file's [controller] keys (the attribute names of ``args``).
_CONTROLLER_FLAGS = ("law", "k", "gamma", "lam", "u_max", "sample_rate", "discretization", "e_per")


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
        key: getattr(args, key) for key in _CONTROLLER_FLAGS
        if getattr(args, key, None) is not None
    }  # fmt: skip
    start = exp.start
    if getattr(args, "e0", None) is not None:
        start = dataclasses.replace(start, e0=args.e0)
        if exp.controller.design_e0 is None and exp.controller.case in ("B", "C"):
            # --e0 moves where the run starts, not what the design covers: Omega and h stay the file's
            controller["design_e0"] = exp.start.e0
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
    built = build_experiment(
        plant, box, dataclasses.replace(exp.controller, **controller), exp.reference, start, run, model,
        base_dir=exp.base_dir, source=exp.source, variant=exp.variant,
    )  # fmt: skip
    return dataclasses.replace(built, bench=exp.bench, identified=exp.identified)


def variant_of(exp):
    """The experiment's plant variant ([variant] table), or None (a paper scenario, or a file without one)."""
    return None if exp is None else exp.variant


def scenario_from_args(args: argparse.Namespace, *, experiment=None, neither: str | None = None):
    """The scenario of ``--scenario`` or ``--config`` with the command-line overrides applied; the theory's
    warnings for it are issued here, so every command that runs a design gives them (:func:`check_scenario`).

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
        sc = _start_overrides(args, exp.scenario)
        check_scenario(sc)
        return sc
    from smc_mujoco.servo.params import parse_param_overrides
    from smc_mujoco.servo.scenario import get_scenario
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
    for name in ("e0", "duration", *_CONTROLLER_FLAGS):
        value = getattr(args, name, None)
        if value is not None:
            changes[name] = value
    if changes.get("law") not in (None, "sgn") and "gamma" not in changes and sc.law == "sgn":
        changes["gamma"] = PAPER_GAMMA  # a smooth law in place of case B's sgn takes Appendix A's slope
    sc = _start_overrides(args, sc.replace(**changes) if changes else sc)
    check_scenario(sc)
    return sc


def _start_overrides(args: argparse.Namespace, sc):
    """``--t0`` (the reference seen from T0), ``--theta-e0`` (the start whose Theta judges the run) and
    ``--law-inertia`` (the implicit law's J_n) on ``sc``."""
    changes: dict[str, object] = {}
    if getattr(args, "law_inertia", None) is not None:
        if sc.implicit_period == 0.0:
            from smc_mujoco.errors import UsageError

            raise UsageError(f"--law-inertia {args.law_inertia!r} is the implicit law's J_n; it needs a sampled "
                             "controller with --discretization implicit")  # fmt: skip
        changes["law_inertia"] = args.law_inertia
    if getattr(args, "t0", None) is not None:
        from smc_mujoco.errors import require_finite
        from smc_mujoco.servo.references import shifted

        changes["reference"] = shifted(sc.reference, require_finite("--t0", args.t0))
    if getattr(args, "theta_e0", None) is not None:
        changes["theta_e0"] = args.theta_e0
    return sc.replace(**changes) if changes else sc


def add_controller_args(p: argparse.ArgumentParser) -> None:
    """``--controller python|c`` and ``--cc``: the MuJoCo loop's controller (``c``: ``export-c``'s code, compiled)."""
    p.add_argument("--controller", default="python",
                   help="MuJoCo's controller: python (the project's law, default) or c (the export-c code, compiled "
                        "at run time with the machine's C compiler and called from MuJoCo's control callback)")
    p.add_argument("--cc", default=None, help="the C compiler for --controller c (default: $CC, else cc or gcc)")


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


def check_scenario(sc) -> None:
    """Issue the theory's warnings for the run (:func:`smc_mujoco.theory.caveats.warn_design`); the run goes on.

    The command line prints each as one line, ``smc-mujoco: warning: ...`` (:mod:`smc_mujoco.cli`).

    Args:
        sc: the scenario to run.
    """
    from smc_mujoco.theory.caveats import warn_design

    warn_design(sc, stacklevel=2)


def hold_bound_fields(sc) -> dict[str, object]:
    """``{"hold_bound": ...}`` for a sampled design's JSON output (:mod:`smc_mujoco.theory.hold`), else ``{}``.

    Args:
        sc: the scenario the command ran.
    """
    from smc_mujoco.theory.hold import hold_bound

    bound = hold_bound(sc)
    return {} if bound is None else {"hold_bound": {**bound.as_dict(), "text": bound.line()}}


def finished_outputs(folder: str | None = None) -> str:
    """What a run that stopped early (Ctrl-C, SIGTERM, a refused write) completed, in words.

    Every output goes through :func:`smc_mujoco.files.atomic_path`, which records each
    file it completes; only those exist under their final names, so this lists them.

    Args:
        folder: the command's output folder: only its files are listed, by their names in it, and
            a missing ``report.json`` is said. None lists every file the command completed.
    """
    from pathlib import Path

    from smc_mujoco.files import completed_outputs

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
