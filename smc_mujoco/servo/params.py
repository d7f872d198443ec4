"""Servo plant parameters (Table 1, Eq. 26-27) and the ±20 % uncertainty box (Appendix A).

The plant is ``J x'' = u - F(x') - T_L`` with the Stribeck friction ``F`` of Eq. 27.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from smc_mujoco.errors import UsageError, require_choice, require_finite, require_nonnegative, require_positive

#: Order of the columns of :func:`params_array`.
PARAM_NAMES: tuple[str, ...] = ("J", "Fs", "Fc", "vs", "sigma", "TL")

#: SI unit of each parameter (the experiment file's comments and error messages name them).
PARAM_UNITS: dict[str, str] = {
    "J": "kg m^2",
    "Fs": "N m",
    "Fc": "N m",
    "vs": "rad/s",
    "sigma": "N m s/rad",
    "TL": "N m",
}

#: Parameters the paper lets vary by ±20 % (Appendix A); ``vs`` may be added by the user.
UNCERTAIN_NAMES: tuple[str, ...] = ("J", "Fs", "Fc", "sigma", "TL")


@dataclass(frozen=True)
class ServoParams:
    """Physical parameters of the servo actuator (Table 1 nominal values by default).

    Attributes:
        J: rotor moment of inertia about the hinge, kg m^2 (> 0).
        Fs: stiction level of Eq. 27, N m (>= 0).
        Fc: Coulomb level of Eq. 27, N m (>= 0).
        vs: Stribeck velocity, rad/s (> 0).
        sigma: viscous friction coefficient, N m s/rad (>= 0).
        TL: constant external load torque, N m (any finite sign; the paper's is +2, opposing u).
    """

    J: float = 0.2
    Fs: float = 2.19
    Fc: float = 16.69
    vs: float = 0.01
    sigma: float = 0.65
    TL: float = 2.0

    def __post_init__(self) -> None:
        for name in ("J", "vs"):
            object.__setattr__(self, name, require_positive(name, getattr(self, name)))
        for name in ("Fs", "Fc", "sigma"):
            object.__setattr__(self, name, require_nonnegative(name, getattr(self, name)))
        object.__setattr__(self, "TL", require_finite("TL", self.TL))

    def replace(self, **changes: float) -> ServoParams:
        """Return a copy with some parameters changed (names checked, values validated)."""
        for name in changes:
            require_choice("parameter", name, PARAM_NAMES)
        return dataclasses.replace(self, **changes)

    def as_dict(self) -> dict[str, float]:
        """The parameters as ``{name: value}`` in :data:`PARAM_NAMES` order."""
        return {n: float(getattr(self, n)) for n in PARAM_NAMES}

    def as_array(self) -> NDArray[np.float64]:
        """The parameters as a (6,) array in :data:`PARAM_NAMES` order."""
        return np.array([getattr(self, n) for n in PARAM_NAMES], dtype=np.float64)


NOMINAL = ServoParams()


def params_array(plants: ServoParams | list[ServoParams] | tuple[ServoParams, ...]) -> NDArray[np.float64]:
    """Stack plants into a (n_plants, 6) array with columns :data:`PARAM_NAMES`."""
    if isinstance(plants, ServoParams):
        plants = [plants]
    return np.stack([p.as_array() for p in plants]).astype(np.float64)


def parse_param_overrides(items: list[str] | None, base: ServoParams = NOMINAL) -> ServoParams:
    """Apply ``NAME=VALUE`` strings (the CLI's ``--param``) to ``base``."""
    changes: dict[str, float] = {}
    for item in items or []:
        if "=" not in item:
            raise UsageError(
                f"--param {item!r} is malformed; expected NAME=VALUE with NAME in {', '.join(PARAM_NAMES)}"
            )
        name, _, text = item.partition("=")
        name = name.strip()
        require_choice("parameter", name, PARAM_NAMES)
        try:
            changes[name] = float(text)
        except ValueError:
            raise UsageError(f"--param {name}={text!r} is not a number") from None
    return base.replace(**changes)


@dataclass(frozen=True)
class UncertaintyBox:
    """A box of plants: each uncertain parameter in ``nominal * [1 - rel, 1 + rel]`` or in its own range.

    Attributes:
        nominal: the centre plant.
        rel: relative half-width of the box (0.2 for the paper's ±20 %), 0 <= rel < 1.
        names: the parameters that vary by ``rel`` (default: J, Fs, Fc, sigma, T_L as in Appendix A).
        ranges: per-parameter ranges ``(name, lower, upper)`` in the parameter's SI unit; a parameter with a
            range varies over it (whether or not it is in ``names``) instead of by ``rel``. Given as a mapping
            ``{name: (lower, upper)}`` or as such triples; stored as triples in :data:`PARAM_NAMES` order.
        follows_plant: True for the default box a :class:`~smc_mujoco.servo.scenario.Scenario` builds about its
            own plant (it is rebuilt when the plant changes); False for a box given explicitly. Not compared.
    """

    nominal: ServoParams = NOMINAL
    rel: float = 0.2
    names: tuple[str, ...] = UNCERTAIN_NAMES
    ranges: tuple[tuple[str, float, float], ...] = ()
    follows_plant: bool = field(default=False, compare=False, repr=False)

    def __post_init__(self) -> None:
        rel = require_nonnegative("rel", self.rel)
        if rel >= 1.0:
            raise UsageError(f"rel={self.rel!r} must be < 1 (J and vs must stay positive)")
        for n in self.names:
            require_choice("uncertain parameter", n, PARAM_NAMES)
        given = self.ranges.items() if isinstance(self.ranges, Mapping) else ((r[0], r[1:]) for r in self.ranges)
        ranges: dict[str, tuple[float, float]] = {}
        for name, bounds in given:
            require_choice("uncertain parameter", name, PARAM_NAMES)
            bounds = tuple(bounds)
            if len(bounds) != 2:
                raise UsageError(f"range of {name}={bounds!r} must be two numbers [lower, upper]")
            lo, hi = (require_finite(f"{name} lower", bounds[0]), require_finite(f"{name} upper", bounds[1]))
            if lo > hi:
                raise UsageError(f"range of {name}=[{lo!r}, {hi!r}] must have lower <= upper")
            self.nominal.replace(**{name: lo})  # both edges must be valid plants (J > 0, Fs >= 0, ...)
            self.nominal.replace(**{name: hi})
            ranges[name] = (lo, hi)
        object.__setattr__(self, "ranges", tuple((n, *ranges[n]) for n in PARAM_NAMES if n in ranges))

    @property
    def varying(self) -> tuple[str, ...]:
        """The parameters that vary: :attr:`names`, then those with a range only, in :data:`PARAM_NAMES` order."""
        ranged = [r[0] for r in self.ranges]
        return tuple(self.names) + tuple(n for n in ranged if n not in self.names)

    def _range(self, name: str) -> tuple[float, float] | None:
        for n, lo, hi in self.ranges:
            if n == name:
                return lo, hi
        return None

    def lower(self, name: str) -> float:
        """Lower edge of parameter ``name`` (the nominal value when it does not vary)."""
        r = self._range(name)
        if r is not None:
            return float(r[0])
        v = getattr(self.nominal, name)
        if name not in self.names:
            return float(v)
        return float(min(v * (1 - self.rel), v * (1 + self.rel)))

    def upper(self, name: str) -> float:
        """Upper edge of parameter ``name`` (the nominal value when it does not vary)."""
        r = self._range(name)
        if r is not None:
            return float(r[1])
        v = getattr(self.nominal, name)
        if name not in self.names:
            return float(v)
        return float(max(v * (1 - self.rel), v * (1 + self.rel)))

    def abs_max(self, name: str) -> float:
        """Largest magnitude of parameter ``name`` over the box."""
        return max(abs(self.lower(name)), abs(self.upper(name)))

    @property
    def n_vertices(self) -> int:
        """Corners of the box: 2**len(varying) (32 for the paper's five parameters)."""
        return 2 ** len(self.varying)

    def vertices(self) -> list[ServoParams]:
        """All 2**len(varying) corner plants (32 for the paper's box), in a fixed order."""
        names = self.varying
        out = []
        for corner in itertools.product((0, 1), repeat=len(names)):
            changes = {n: (self.upper(n) if c else self.lower(n)) for n, c in zip(names, corner, strict=True)}
            out.append(self.nominal.replace(**changes))
        return out

    def sample(self, n: int, *, seed: int = 0) -> list[ServoParams]:
        """``n`` plants drawn uniformly from the box with ``numpy.random.default_rng(seed)``.

        Columns follow :attr:`varying`, so a box without ranges draws exactly as before ranges existed.
        """
        if n < 0:
            raise UsageError(f"n={n!r} must be >= 0")
        names = self.varying
        rng = np.random.default_rng(seed)
        return self.from_unit(rng.random((n, len(names))), names)

    def bounds(self, names: tuple[str, ...] | None = None) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Lower and upper edges of the parameters ``names`` (default :attr:`varying`), each (len(names),)."""
        names = self.varying if names is None else names
        return np.array([self.lower(k) for k in names]), np.array([self.upper(k) for k in names])

    def from_unit(self, u: NDArray[np.float64], names: tuple[str, ...] | None = None) -> list[ServoParams]:
        """Plants at unit-cube coordinates ``u``, (n, len(names)) in [0, 1]: lower + (upper - lower) u per parameter
        of ``names`` (default :attr:`varying`), the others nominal."""
        names = self.varying if names is None else names
        lo, hi = self.bounds(names)
        vals = lo + (hi - lo) * np.asarray(u, dtype=np.float64)
        return [self.nominal.replace(**{k: float(v) for k, v in zip(names, row, strict=True)}) for row in vals]

    def to_unit(self, plant: ServoParams, names: tuple[str, ...] | None = None) -> NDArray[np.float64]:
        """The unit-cube coordinates of ``plant`` (the inverse of :meth:`from_unit`); a parameter whose edges
        coincide sits at 0."""
        names = self.varying if names is None else names
        lo, hi = self.bounds(names)
        width = np.where(hi > lo, hi - lo, 1.0)
        return (np.array([getattr(plant, k) for k in names]) - lo) / width
