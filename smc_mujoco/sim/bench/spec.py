"""The ``[bench]`` table of an experiment file: the pendulum, its drive, and how the identification fits it.

:data:`BENCH_KEYS` lists every key with the comment the writer prints beside it (the experiment
reader refuses any other); :func:`parse_bench` checks them through the reader's ``Table`` (one-line
errors naming the file, table, key, value and what is allowed) into a :class:`BenchSpec`. The
``[identified]`` table (:data:`IDENTIFIED_KEYS`, :class:`IdentifiedSpec`) is what ``identify`` writes
into ``identified.toml`` to say where its plant came from.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from smc_mujoco.errors import UsageError

#: The friction models an identification compares (see docs/identify.md).
FRICTION_MODELS: tuple[str, ...] = ("coulomb", "stribeck", "load-stribeck", "lugre")
#: The drives a bench may have (:mod:`smc_mujoco.servo.drive`).
DRIVES: tuple[str, ...] = ("voltage", "torque")
#: Standard gravity, m/s^2.
STANDARD_GRAVITY = 9.80665

#: Every key of [bench], with its comment.
BENCH_KEYS: dict[str, str] = {
    "mass": "pendulum mass, kg (> 0)",
    "length": "distance of the mass from the pivot, m (> 0)",
    "inertia": 'load inertia about the pivot, kg m^2 (>= mass length^2) or "point" (mass length^2)',
    "gravity": "gravity, m/s^2 (>= 0)",
    "drive": 'the servo\'s drive: "voltage" (firmware PWM P loop, a DC motor) | "torque" (a current loop: torque kt i)',
    "kp": 'firmware gain: a number > 0 or "log" (each log\'s own kp)',
    "vin": 'supply voltage, V: a number > 0, "log" (each log\'s vin) or "measured" (per sample)',
    "counts": "encoder counts per turn (> 0)",
    "kp_divisor": "the firmware's divisor of kp (> 0)",
    "pwm_limit": "PWM value of a full duty (> 0)",
    "duty_max": "limit of the duty, 0 < . <= 1",
    "kd": "torque drive: current per rad/s, A s/rad (>= 0)",
    "current_limit": "torque drive: current limit, A (> 0)",
    "dt": "integration step of the replays, s (> 0)",
    "models": f"friction models to fit, any of {', '.join(FRICTION_MODELS)}",
    "holdout_trajectories": "trajectories held out of the fixed split's training (validated on)",
    "holdout_gains": "gains kp held out of the fixed split's training (validated on)",
    "kt": "[lower, upper] of the torque constant searched, N m/A",
    "R": "[lower, upper] of the winding resistance searched, ohm",
    "armature": "[lower, upper] of the rotor's reflected inertia searched, kg m^2",
    "offset": "[lower, upper] of the encoder offset searched (reading with the arm hanging down), rad",
    "vs": "[lower, upper] of the Stribeck velocity searched, rad/s",
    "friction_max": "largest stiction or Coulomb level searched, N m (> 0)",
    "viscous_max": "largest viscous (and LuGre bristle damping) coefficient searched, N m s/rad (> 0)",
    "mu_max": "largest load-dependent growth of a friction level searched, N m per N m (> 0)",
    "budget": "CMA-ES evaluations of a fixed-split fit (>= 20); a left-out trajectory's fold gets half, --quick 1/8",
}

#: Every key of [identified], with its comment.
IDENTIFIED_KEYS: dict[str, str] = {
    "logs": "the logs the plant was identified from",
    "model": f"the friction model the plant takes its friction from, one of {', '.join(FRICTION_MODELS)}",
    "heldout_mae": "its held-out mean absolute position error (fixed split, ODE), rad",
    "folds": "folds whose spread gives the box",
}

_SEARCH_DEFAULTS: dict[str, tuple[float, float]] = {
    "kt": (0.05, 3.0),
    "R": (0.5, 20.0),
    "armature": (1e-5, 0.05),
    "offset": (-0.1, 0.1),
    "vs": (0.005, 2.0),
}


@dataclass(frozen=True)
class BenchSpec:
    """The [bench] table: a pendulum on the servo's shaft, its drive, and the identification's settings.

    Attributes:
        mass: pendulum mass m, kg.
        length: distance l of the mass from the pivot, m.
        inertia: load inertia about the pivot, kg m^2 (>= m l^2; the mass is a point for m l^2).
        gravity: g, m/s^2.
        drive: "voltage" or "torque".
        kp: firmware gain, or None for each log's own.
        vin: supply voltage, V; "log" (each log's) or "measured" (each sample's).
        counts: encoder counts per turn.
        kp_divisor: the firmware's divisor of kp.
        pwm_limit: PWM value of a full duty.
        duty_max: the duty's limit.
        kd: torque drive's gain on velocity, A s/rad.
        current_limit: torque drive's limit, A.
        dt: integration step, s.
        models: friction models to fit, in this order.
        holdout_trajectories: trajectories the fixed split validates on (None: the default rule).
        holdout_gains: gains the fixed split validates on (None: the default rule).
        search: [lower, upper] searched for kt (N m/A), R (ohm), armature (kg m^2), offset (rad), vs (rad/s).
        friction_max: largest dry friction level searched, N m.
        viscous_max: largest viscous coefficient searched, N m s/rad.
        mu_max: largest load-dependent growth searched.
        budget: CMA-ES evaluations per fit.
    """

    mass: float
    length: float
    inertia: float
    gravity: float = STANDARD_GRAVITY
    drive: str = "voltage"
    kp: float | None = None
    vin: float | str = "log"
    counts: float = 4096.0
    kp_divisor: float = 256.0
    pwm_limit: float = 885.0
    duty_max: float = 1.0
    kd: float = 0.0
    current_limit: float = math.inf
    dt: float = 1e-3
    models: tuple[str, ...] = FRICTION_MODELS
    holdout_trajectories: tuple[str, ...] | None = None
    holdout_gains: tuple[float, ...] | None = None
    search: tuple[tuple[str, tuple[float, float]], ...] = tuple(_SEARCH_DEFAULTS.items())
    friction_max: float | None = None
    viscous_max: float | None = None
    mu_max: float = 1.0
    budget: int = 1000

    @property
    def mgl(self) -> float:
        """The pendulum's gravity torque amplitude m g l, N m."""
        return self.mass * self.gravity * self.length

    @property
    def bob_inertia(self) -> float:
        """The inertia about the mass's own centre, kg m^2 (what the MJCF's body carries besides m l^2).

        MuJoCo refuses a moving body without inertia, so a point mass gets :data:`POINT_INERTIA`, in both
        engines.
        """
        return max(self.inertia - self.mass * self.length**2, POINT_INERTIA)

    @property
    def load_inertia(self) -> float:
        """J_L: the load's inertia about the pivot as both engines take it, kg m^2 (m l^2 + the bob's)."""
        return self.mass * self.length**2 + self.bob_inertia

    def bounds(self, name: str) -> tuple[float, float]:
        """[lower, upper] searched for ``name`` (kt, R, armature, offset, vs)."""
        return dict(self.search)[name]

    @property
    def dry_max(self) -> float:
        """Largest stiction or Coulomb level searched, N m (default: m g l, the bench's own torque scale)."""
        return self.mgl if self.friction_max is None else self.friction_max

    @property
    def viscous_top(self) -> float:
        """Largest viscous coefficient searched, N m s/rad (default: m g l per rad/s)."""
        return self.mgl if self.viscous_max is None else self.viscous_max


#: The inertia about its own centre that a point mass takes (MuJoCo needs one > 0), kg m^2.
POINT_INERTIA = 1e-10


@dataclass(frozen=True)
class IdentifiedSpec:
    """The [identified] table: where an identified plant came from.

    Attributes:
        logs: the logs it was identified from (as the identify command was given them).
        model: the friction model its Eq. 27 parameters come from.
        heldout_mae: held-out mean absolute position error of that model (fixed split, ODE), rad.
        folds: the folds whose spread makes the box.
    """

    logs: str = ""
    model: str = ""
    heldout_mae: float = math.nan
    folds: int = 0


def _range(t: Any, key: str, default: tuple[float, float], *, positive: bool) -> tuple[float, float]:
    lo, hi = t.pair(key, default, "[lower, upper]")
    if not lo < hi or (positive and lo <= 0):
        raise UsageError(f"{t.where} {key}=[{lo!r}, {hi!r}] must have {'0 < ' if positive else ''}lower < upper")
    return lo, hi


def parse_bench(t: Any) -> BenchSpec:
    """The [bench] table read through the experiment reader's ``Table`` ``t`` (see the module docstring).

    Raises:
        UsageError: a missing mass or length, a key of the other drive, a value out of range.
    """
    for key in ("mass", "length"):
        if key not in t:
            raise UsageError(f"{t.where} needs {key} ({BENCH_KEYS[key]})")
    mass = t.number("mass", 0.0, low=0.0, strict=True)
    length = t.number("length", 0.0, low=0.0, strict=True)
    inertia = t.number("inertia", "point", low=0.0, strict=True, words=("point",))
    if inertia == "point":
        inertia = mass * length**2
    elif inertia < mass * length**2 * (1 - 1e-12):
        raise UsageError(
            f"{t.where} inertia={inertia!r} is below mass length^2 = {mass * length**2:.6g} kg m^2; the load's "
            "inertia about the pivot includes its mass at its length"
        )
    drive = t.choice("drive", "voltage", DRIVES)
    others = ("kd", "current_limit") if drive == "voltage" else ("vin", "counts", "kp_divisor", "pwm_limit", "duty_max")
    for key in others:
        if key in t:
            raise UsageError(f'{t.where} {key} does not apply to drive="{drive}"; remove it')
    kp = t.number("kp", "log", low=0.0, strict=True, words=("log",))
    models = t.names("models", FRICTION_MODELS, FRICTION_MODELS)
    if not models:
        raise UsageError(f"{t.where} models=[] must name at least one of {', '.join(FRICTION_MODELS)}")
    search = tuple(
        (k, _range(t, k, d, positive=k != "offset")) for k, d in _SEARCH_DEFAULTS.items()
    )  # fmt: skip
    return BenchSpec(
        mass=mass, length=length, inertia=inertia, gravity=t.number("gravity", STANDARD_GRAVITY, low=0.0),
        drive=drive, kp=None if kp == "log" else kp,
        vin=t.number("vin", "log", low=0.0, strict=True, words=("log", "measured")),
        counts=t.number("counts", 4096.0, low=0.0, strict=True),
        kp_divisor=t.number("kp_divisor", 256.0, low=0.0, strict=True),
        pwm_limit=t.number("pwm_limit", 885.0, low=0.0, strict=True),
        duty_max=_duty(t), kd=t.number("kd", 0.0, low=0.0),
        current_limit=t.number("current_limit", math.inf, low=0.0, strict=True, inf=True),
        dt=t.number("dt", 1e-3, low=0.0, strict=True), models=models,
        holdout_trajectories=_strings(t, "holdout_trajectories"), holdout_gains=_gains(t),
        search=search, friction_max=_opt(t, "friction_max"), viscous_max=_opt(t, "viscous_max"),
        mu_max=t.number("mu_max", 1.0, low=0.0, strict=True), budget=t.integer("budget", 1000, low=20),
    )  # fmt: skip


def _duty(t: Any) -> float:
    d = t.number("duty_max", 1.0, low=0.0, strict=True)
    if d > 1.0:
        raise UsageError(f"{t.where} duty_max={d!r} must lie in (0, 1]")
    return d


def _opt(t: Any, key: str) -> float | None:
    return t.number(key, 0.0, low=0.0, strict=True) if key in t else None


def _strings(t: Any, key: str) -> tuple[str, ...] | None:
    def check(v: object) -> tuple[str, ...]:
        if not isinstance(v, list) or not all(isinstance(x, str) and x for x in v):
            raise t.bad(key, v, "a list of trajectory names")
        return tuple(v)

    return t.get(key, None, check)


def _gains(t: Any) -> tuple[float, ...] | None:
    def check(v: object) -> tuple[float, ...]:
        ok = isinstance(v, list) and all(
            not isinstance(x, bool) and isinstance(x, (int, float)) and math.isfinite(x) and x > 0 for x in v
        )  # fmt: skip
        if not ok:
            raise t.bad("holdout_gains", v, "a list of gains > 0")
        return tuple(float(x) for x in v)

    return t.get("holdout_gains", None, check)


def parse_identified(t: Any) -> IdentifiedSpec:
    """The [identified] table read through the experiment reader's ``Table`` ``t``."""
    return IdentifiedSpec(
        logs=t.text("logs", ""), model=t.choice("model", "stribeck", FRICTION_MODELS),
        heldout_mae=t.number("heldout_mae", math.nan, low=0.0), folds=t.integer("folds", 0, low=0),
    )  # fmt: skip


def optional_tables(doc: dict[str, Any], tables: dict[str, Any]) -> dict[str, Any]:
    """``{"bench": BenchSpec | None, "identified": IdentifiedSpec | None}`` of a parsed experiment document.

    Args:
        doc: the TOML document (which tables it has).
        tables: table name -> the experiment reader's ``Table`` of it.
    """
    return {"bench": parse_bench(tables["bench"]) if "bench" in doc else None,
            "identified": parse_identified(tables["identified"]) if "identified" in doc else None}  # fmt: skip


def bench_rows(b: BenchSpec) -> list[tuple[str, object, bool]]:
    """The [bench] table as the experiment writer's rows (key, value, written as a comment), in
    :data:`BENCH_KEYS` order; the other drive's keys and the defaults a rule fills are written as comments."""
    torque = b.drive == "torque"
    held_t, held_g = b.holdout_trajectories, b.holdout_gains
    values: dict[str, tuple[object, bool]] = {
        "mass": (b.mass, False), "length": (b.length, False), "inertia": (b.inertia, False),
        "gravity": (b.gravity, False), "drive": (b.drive, False), "kp": ("log" if b.kp is None else b.kp, False),
        "vin": (b.vin, torque), "counts": (b.counts, torque), "kp_divisor": (b.kp_divisor, torque),
        "pwm_limit": (b.pwm_limit, torque), "duty_max": (b.duty_max, torque), "kd": (b.kd, not torque),
        "current_limit": (b.current_limit, not torque), "dt": (b.dt, False), "models": (list(b.models), False),
        "holdout_trajectories": (list(held_t or ["my_trajectory"]), held_t is None),
        "holdout_gains": (list(held_g or [100.0]), held_g is None),
        **{k: (list(v), False) for k, v in b.search},
        "friction_max": (b.dry_max, b.friction_max is None), "viscous_max": (b.viscous_top, b.viscous_max is None),
        "mu_max": (b.mu_max, False), "budget": (b.budget, False),
    }  # fmt: skip
    return [(k, *values[k]) for k in BENCH_KEYS]
