"""The tables and keys of an experiment file, what each allows and the checks that read them.

:data:`KEYS` is the one list of keys: the reader refuses any other (a typo is never ignored), and
:func:`smc_mujoco.sim.experiment_writer.experiment_to_toml` prints each key's comment (unit, allowed values)
from it. Every check raises
:class:`~smc_mujoco.errors.UsageError` with one line naming the file, the table, the key, the value and
what is allowed.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from smc_mujoco.errors import PLAIN_NAME, UsageError, plain_name_problem
from smc_mujoco.servo.moves import MOVE_KEY_DOCS
from smc_mujoco.servo.names import FRICTION_MODES, LAWS
from smc_mujoco.servo.params import PARAM_NAMES, PARAM_UNITS
from smc_mujoco.sim.bench.spec import BENCH_KEYS, IDENTIFIED_KEYS
from smc_mujoco.sim.servo_metrics import METRIC_KEYS

if TYPE_CHECKING:
    pass

#: The sets a start may be drawn in (Eq. 11, 17, 25, 34).
START_SETS: tuple[str, ...] = ("Delta", "Gamma", "Theta", "Omega")
#: The design cases whose rules ``"design"`` applies (Appendix A, Appendix B, Eq. 35); "none": no case.
CASES: tuple[str, ...] = ("A", "B", "C", "none")
#: Engines a run may name ("both": the ODE and MuJoCo, compared).
RUN_ENGINES: tuple[str, ...] = ("ode", "mujoco", "both")

_PLANT_DOCS = {
    "J": "rotor inertia about the hinge, kg m^2 (> 0)",
    "Fs": "stiction level of Eq. 27, N m (>= 0)",
    "Fc": "Coulomb level of Eq. 27, N m (>= 0)",
    "vs": "Stribeck velocity, rad/s (> 0)",
    "sigma": "viscous coefficient, N m s/rad (>= 0)",
    "TL": "load torque, N m (any sign; +2 opposes u)",
}

#: Every table and key an experiment file may hold, with the comment the template prints beside it.
KEYS: dict[str, dict[str, str]] = {
    "plant": dict(_PLANT_DOCS),
    "box": {
        "rel": "relative half-width for the parameters in vary, 0 <= rel < 1 (0.2: the paper's ±20 %)",
        "vary": f"parameters that vary by rel, any of {', '.join(PARAM_NAMES)}",
        **{n: f"[lower, upper] range of {n}, {PARAM_UNITS[n]} (replaces rel for {n})" for n in PARAM_NAMES},
    },
    "controller": {
        "case": "design case whose sets are checked: A (App. A) | B (App. B) | C (Eq. 35) | none "
        "(default: A for atan, B for sgn)",
        "law": f"control law: {' | '.join(LAWS)}",
        "k": 'gain, N m: a number > 0 or "design" (the case\'s rule: App. A, App. B or Eq. 35)',
        "gamma": 'slope of the smooth laws, s/rad: a number > 0 or "design" (Eq. 20); sgn ignores it (0 allowed)',
        "lambda": "slope of s = e2 + lambda e1, 1/s (> 0)",
        "u_max": "actuator limit |u| <= u_max, N m (> 0; inf: none)",
        "sample_rate": 'controller rate, Hz (> 0, zero-order hold) or "continuous"',
        "discretization": "sampled controller: explicit (u = law(s_k)) | implicit (backward Euler; sgn, sat only)",
        "e_per": "permissible |e1| of Eq. 24 (cases A, C): Delta = {|e1| < e_per, |s| <= lambda e_per}, rad (> 0)",
        "design_e0": "initial error [e1, e2] the case B/C design covers (Omega, h), [rad, rad/s] (default: [start] e0)",
        "beta": "factor of Eq. 19 (> 1)",
        "alpha": "margin of Eq. 18 before rounding the gain up to 2 significant digits (>= 1)",
    },
    "reference": {
        "kind": 'desired trajectory: "paper" (Eq. 29) | "sine" | "file" (CSV of t, x_d) | "step" | "move" '
        "(point-to-point with dwells)",
        "amplitude": "sine amplitude, or step height, rad",
        "frequency": "sine frequency, Hz (> 0)",
        "offset": "sine offset, rad",
        "phase": "sine phase at t = 0, rad (x_d = offset + amplitude sin(2 pi frequency t + phase))",
        "file": "CSV of t (s), x_d (rad), t increasing from <= 0; relative to this file",
        **MOVE_KEY_DOCS,
    },
    "start": {
        "e0": "initial error [e1, e2], [rad, rad/s]",
        "set": f"draw n starts in a set: {' | '.join(START_SETS)} (e0 still fixes Theta's s(0))",
        "n": "number of starts drawn in set (>= 1)",
        "seed": "seed of the starts drawn in set (integer >= 0)",
    },
    "run": {
        "name": "name of the experiment (scenario name in outputs)",
        "duration": "horizon, s (> 0)",
        "friction": f"friction mode: {' | '.join(FRICTION_MODES)}",
        "engine": f"engines: {' | '.join(RUN_ENGINES)}",
        "dt": 'integration step, s (> 0) or "auto" (from the RK4 bound)',
        "tail_from": "start of the tail window of the tail metrics, s (>= 0)",
    },
    "model": {
        "file": "MJCF of your servo (a hinge and a motor on it), relative to this file",
        "from_model": "true: J, sigma and Fc come from the model file (not from [plant])",
    },
    "variant": {
        "tau_e": "motor electrical time constant L/R, s (>= 0; 0: the torque follows the command)",
        "gear": "gear ratio N, motor angle / load angle (> 0)",
        "armature": "rotor inertia on the motor shaft, kg m^2 (>= 0; reflected as N^2 J_r)",
        "shaft_k": "shaft stiffness, N m/rad (> 0; inf: rigid)",
        "shaft_d": "shaft damping, N m s/rad (>= 0)",
        "load_share": "fraction of J on the load side of the shaft (0 < . < 1; two-mass only)",
        "collocated": "true: the controller measures the motor angle (two-mass only)",
        "mgl": "gravity torque amplitude m g l of a load arm, N m (>= 0)",
        "arm_length": "distance of the arm's centre of mass from the hinge, m (> 0)",
        "encoder_counts": "encoder counts per revolution (integer >= 0; 0: exact angle; needs sample_rate)",
        "velocity": 'velocity the sampled controller uses: "exact" | "difference" | "filter"',
        "velocity_tau": "time constant of the velocity filter, s (> 0 for filter)",
        "noise_std": "measurement noise on the angle, rad (>= 0; needs sample_rate)",
        "seed": "seed of the noise (integer >= 0)",
        "delay": "controller samples between measurement and control (integer >= 0; needs sample_rate)",
        "friction": 'friction law: "stribeck" (Eq. 27) | "lugre"',
        "sigma0": "LuGre bristle stiffness, N m/rad (> 0)",
        "sigma1": "LuGre bristle damping, N m s/rad (>= 0)",
        "law": 'control law in place of [controller] law: "" | "super-twisting"',
        "k1": "super-twisting proportional gain, N m (rad/s)^-1/2 (> 0 for super-twisting)",
        "k2": "super-twisting integral gain, N m/s (> 0 for super-twisting)",
    },
    "metrics": METRIC_KEYS,
    "bench": BENCH_KEYS,
    "identified": IDENTIFIED_KEYS,
}
#: Tables an experiment file holds only when it needs them: a measured bench (``identify``), and where an
#: identified plant came from (``identified.toml``).
OPTIONAL_TABLES: tuple[str, ...] = ("bench", "identified")


@dataclass(frozen=True)
class ControllerSpec:
    """The [controller] table as given (``"design"`` kept for k and gamma).

    Attributes:
        case: "A", "B", "C" or "" (none).
        law: "sgn", "atan", "sat" or "tanh".
        k: gain, N m, or "design".
        gamma: slope of the smooth laws, s/rad, or "design".
        lam: slope lambda of s, 1/s.
        u_max: actuator limit, N m (inf: none).
        sample_rate: controller rate, Hz; None: continuous.
        e_per: permissible |e1| of Eq. 24, rad.
        beta: factor of Eq. 19.
        alpha: margin of Eq. 18.
        design_e0: the initial error (e1, e2) the case B/C design is made for, (rad, rad/s); None: [start] e0.
        discretization: a sampled controller's discretisation, "explicit" or "implicit" (sgn and sat).
    """

    case: str
    law: str
    k: float | str
    gamma: float | str
    lam: float
    u_max: float
    sample_rate: float | None
    e_per: float
    beta: float
    alpha: float
    design_e0: tuple[float, float] | None = None
    discretization: str = "explicit"


@dataclass(frozen=True)
class ReferenceSpec:
    """The [reference] table.

    Attributes:
        kind: "paper", "sine" or "file".
        amplitude: sine amplitude, rad.
        frequency: sine frequency, Hz.
        offset: sine offset, rad.
        file: the CSV profile as written in the file ("" unless kind = "file").
        phase: sine phase at t = 0, rad.
        params: a step's or a move's keys as given, ``((key, value), ...)`` (:mod:`smc_mujoco.servo.moves`).
    """

    kind: str = "paper"
    amplitude: float = 0.0
    frequency: float = 1.0
    offset: float = 0.0
    file: str = ""
    phase: float = 0.0
    params: tuple[tuple[str, object], ...] = ()


@dataclass(frozen=True)
class StartSpec:
    """The [start] table.

    Attributes:
        e0: initial error (e1, e2), (rad, rad/s); with ``set`` it also fixes Theta's s(0) (Eq. 11).
        set: the set to draw ``n`` starts in, or "" for the single start ``e0``.
        n: number of starts drawn in ``set``.
        seed: seed of those draws.
    """

    e0: tuple[float, float] = (0.0, 0.0)
    set: str = ""
    n: int = 1
    seed: int = 0


@dataclass(frozen=True)
class RunSpec:
    """The [run] table.

    Attributes:
        name: experiment name.
        duration: horizon, s.
        friction: friction mode.
        engine: "ode", "mujoco" or "both".
        dt: integration step, s; None: from the RK4 bound.
        tail_from: start of the tail window, s.
    """

    name: str = "experiment"
    duration: float = 5.0
    friction: str = "callback"
    engine: str = "both"
    dt: float | None = None
    tail_from: float = 1.0


@dataclass(frozen=True)
class ModelSpec:
    """The [model] table.

    Attributes:
        file: the MJCF as written in the file ("": the project's models/servo.xml).
        from_model: whether J, sigma and Fc come from the model file.
    """

    file: str = ""
    from_model: bool = False


def toml_value(v: object) -> str:
    """``v`` written as a TOML value (strings quoted, booleans lower case, inf as ``inf``)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)  # a TOML basic string: JSON's escapes are TOML's
    if isinstance(v, float):
        return "inf" if v == math.inf else "-inf" if v == -math.inf else repr(v)
    if isinstance(v, (tuple, list)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    return str(v)


class Table:
    """The values of one table of one file, checked key by key with messages that name both."""

    def __init__(self, source: str, name: str, raw: object) -> None:
        self.where = f"{source}: [{name}]"
        if not isinstance(raw, dict):
            raise UsageError(f"{source}: [{name}] must be a table, not {raw!r}")
        allowed = KEYS[name]
        for key in raw:
            if key not in allowed:
                raise UsageError(f"{self.where} key {key!r} is not known; allowed: {', '.join(allowed)}")
        self.raw = raw

    def __contains__(self, key: str) -> bool:
        return key in self.raw

    def bad(self, key: str, value: object, allowed: str) -> UsageError:
        """The error for ``key = value`` (the place is added by :meth:`get`): what is allowed instead."""
        return UsageError(f"{key}={toml_value(value)} is not allowed; allowed: {allowed}")

    def get(self, key: str, default: object, check: Callable[[object], object]) -> object:
        """``check(value)`` for a key that is present, ``default`` otherwise; a check's UsageError gets the place."""
        if key not in self.raw:
            return default
        try:
            return check(self.raw[key])
        except UsageError as exc:
            raise UsageError(f"{self.where} {exc}") from None

    def number(self, key: str, default: float, *, low: float = -math.inf, strict: bool = False,
               high: float = math.inf, inf: bool = False, words: tuple[str, ...] = ()) -> float | str:  # fmt: skip
        """A finite float in [low, high) (``(low, high)`` when ``strict``), ``inf`` if allowed, or one of ``words``."""
        cond = ("> " if strict else ">= ") + f"{low:g}" if low > -math.inf else ""
        cond += (" and " if cond else "") + f"< {high:g}" if high < math.inf else ""
        allowed = f"a finite number{' ' + cond if cond else ''}" + (" or inf" if inf else "")
        allowed += "".join(f' or "{w}"' for w in words)

        def check(v: object) -> float | str:
            if isinstance(v, str) and v in words:
                return v
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise self.bad(key, v, allowed)
            x = float(v)
            if inf and x == math.inf:
                return x
            if not math.isfinite(x) or x < low or (strict and x == low) or x >= high:
                raise self.bad(key, v, allowed)
            return x

        return self.get(key, default, check)

    def choice(self, key: str, default: str, options: tuple[str, ...]) -> str:
        """A string among ``options``."""

        def check(v: object) -> str:
            if not isinstance(v, str) or v not in options:
                raise self.bad(key, v, " | ".join(f'"{o}"' for o in options))
            return v

        return self.get(key, default, check)

    def plain_name(self, key: str, default: str) -> str:
        """A plain name (:data:`smc_mujoco.errors.PLAIN_NAME`): it names files inside an output folder.

        Args:
            key: the key in the table.
            default: the name when the key is not given.
        """

        def check(v: object) -> str:
            why = plain_name_problem(v)
            if why is not None:
                raise UsageError(f"{key}={toml_value(v)} is {why}; allowed: {PLAIN_NAME}")
            return str(v)

        return self.get(key, default, check)

    def text(self, key: str, default: str) -> str:
        """Any string."""

        def check(v: object) -> str:
            if not isinstance(v, str):
                raise self.bad(key, v, "a string")
            return v

        return self.get(key, default, check)

    def flag(self, key: str, default: bool) -> bool:
        """A boolean."""

        def check(v: object) -> bool:
            if not isinstance(v, bool):
                raise self.bad(key, v, "true or false")
            return v

        return self.get(key, default, check)

    def integer(self, key: str, default: int, *, low: int) -> int:
        """An integer >= low."""

        def check(v: object) -> int:
            if isinstance(v, bool) or not isinstance(v, int) or v < low:
                raise self.bad(key, v, f"an integer >= {low}")
            return v

        return self.get(key, default, check)

    def pair(self, key: str, default: tuple[float, float] | None, what: str) -> tuple[float, float] | None:
        """Two finite numbers ``[a, b]``."""

        def check(v: object) -> tuple[float, float]:
            ok = isinstance(v, list) and len(v) == 2
            ok = ok and all(not isinstance(x, bool) and isinstance(x, (int, float)) and math.isfinite(x) for x in v)
            if not ok:
                raise self.bad(key, v, f"two finite numbers {what}")
            return float(v[0]), float(v[1])

        return self.get(key, default, check)

    def names(self, key: str, default: tuple[str, ...], options: tuple[str, ...]) -> tuple[str, ...]:
        """A list of distinct strings among ``options``."""

        def check(v: object) -> tuple[str, ...]:
            ok = isinstance(v, list) and all(isinstance(x, str) and x in options for x in v)
            if not ok or len(set(v)) < len(v):
                raise self.bad(key, v, f"a list of distinct names among {', '.join(options)}")
            return tuple(v)

        return self.get(key, default, check)


def default_name(source: str) -> str:
    """The experiment's name when [run] name is not given: the file's stem if it is a plain name, else "experiment".

    Args:
        source: the experiment file's name.
    """
    stem = Path(source).stem
    return stem if plain_name_problem(stem) is None else "experiment"
