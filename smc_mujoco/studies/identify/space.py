"""The search space of a fit: the unit cube CMA-ES moves in, mapped onto a model's parameters.

Each fitted parameter has a range (from the ``[bench]`` table) and a scale: positive parameters that
span decades are searched on a log scale, the others linearly. A voltage drive's kt, R and the viscous
sigma are searched through what the dynamics tell apart: the torque per volt ``kt / R`` (N m/V), the
total damping ``D = kt^2 / R + sigma`` (N m s/rad: with torque enabled the back-EMF and the viscous
friction act alike) and the viscous share ``sigma / D`` (only the torque-off phases, where the bridge is
open and the back-EMF gone, see it). Searched as kt, R and sigma, the fit crawls along the ridges where
a larger kt with a larger R, or more back-EMF with less viscous friction, gives the same motion.
LuGre's bristle stiffness sigma0 is searched below the largest value RK4 integrates stably at the
replay's step, ``2 min(Fs, Fc) / (h v_top)`` (the bristle rate sigma0 |v| / g(v) times h kept under 2),
over three decades; its range thus moves with the candidate's friction levels.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from smc_mujoco.sim.bench.logs import MeasuredLog
from smc_mujoco.sim.bench.plant import BenchPlant, fitted_names
from smc_mujoco.sim.bench.spec import BenchSpec

#: Parameters searched on a log scale.
LOG_SCALE = frozenset({"kt", "torque_per_volt", "damping", "armature", "vs", "sigma0"})
#: Decades of sigma0 below its stable limit that are searched.
SIGMA0_DECADES = 3.0
#: The smallest friction level LuGre is searched with, as a share of the largest (its g(v) must stay > 0).
LUGRE_FLOOR = 1e-3


def top_speed(logs: Sequence[MeasuredLog]) -> float:
    """1.5 times the largest speed between two samples of the logs, rad/s (at least 1)."""
    v = max(float(np.max(np.abs(np.diff(lg.position) / np.diff(lg.t)))) for lg in logs)
    return max(1.5 * v, 1.0)


@dataclass(frozen=True)
class Space:
    """The unit cube of one model's fit on one bench.

    Attributes:
        model: the friction model.
        names: the cube's coordinates, in order (the fitted parameters, with ``torque_per_volt``,
            ``damping`` and ``viscous_share`` for a voltage drive's kt, R and sigma).
        ranges: (lower, upper) of each (sigma0: the decades below its limit, handled apart).
        bench: the bench.
        v_top: the speed sigma0's limit is taken at, rad/s.
    """

    model: str
    names: tuple[str, ...]
    ranges: tuple[tuple[float, float], ...]
    bench: BenchSpec
    v_top: float

    @property
    def dim(self) -> int:
        """The cube's dimension."""
        return len(self.names)

    def plant(self, x: Sequence[float] | NDArray[np.float64]) -> BenchPlant:
        """The plant at the cube's point ``x`` (clipped into [0, 1])."""
        x = np.clip(np.asarray(x, dtype=np.float64), 0.0, 1.0)
        values: dict[str, float] = {}
        for name, (lo, hi), xi in zip(self.names, self.ranges, x, strict=True):
            if name == "sigma0":
                continue
            values[name] = float(lo * (hi / lo) ** xi if name in LOG_SCALE else lo + (hi - lo) * xi)
        if "sigma0" in self.names:
            xi = x[self.names.index("sigma0")]
            limit = self.sigma0_limit(values["Fs"], values["Fc"])
            values["sigma0"] = float(limit * 10.0 ** (-SIGMA0_DECADES * (1 - xi)))
        if "torque_per_volt" in values:
            g, D, share = values.pop("torque_per_volt"), values.pop("damping"), values.pop("viscous_share")
            emf = max((1.0 - share) * D, 1e-300)
            values["kt"], values["R"], values["sigma"] = emf / g, emf / (g * g), share * D
        else:
            values["R"] = 1.0
        return BenchPlant(model=self.model, **values)

    def point(self, plant: BenchPlant) -> NDArray[np.float64]:
        """The cube's point of ``plant`` (the inverse of :meth:`plant`, clipped into [0, 1])."""
        x = []
        D = plant.kt**2 / plant.R + plant.sigma
        derived = {"torque_per_volt": plant.kt / plant.R, "damping": D, "viscous_share": plant.sigma / D}
        for name, (lo, hi) in zip(self.names, self.ranges, strict=True):
            v = derived[name] if name in derived else float(getattr(plant, name))
            if name == "sigma0":
                limit = self.sigma0_limit(plant.Fs, plant.Fc)
                x.append(1.0 + math.log10(max(v, 1e-300) / limit) / SIGMA0_DECADES)
            elif name in LOG_SCALE:
                x.append(math.log(max(v, 1e-300) / lo) / math.log(hi / lo))
            else:
                x.append((v - lo) / (hi - lo))
        return np.clip(np.array(x), 0.0, 1.0)

    def sigma0_limit(self, Fs: float, Fc: float) -> float:
        """The largest bristle stiffness RK4 integrates stably at the step, N m/rad."""
        return 2.0 * min(Fs, Fc) / (self.bench.dt * self.v_top)


def search_space(model: str, bench: BenchSpec, logs: Sequence[MeasuredLog]) -> Space:
    """The unit cube of ``model`` on ``bench`` (ranges from [bench], sigma0's limit from the logs' speed)."""
    names = fitted_names(model, bench.drive)
    if bench.drive == "voltage":
        names = ("torque_per_volt", "damping") + tuple(n for n in names[2:] if n != "sigma") + ("viscous_share",)
    (kt_lo, kt_hi), (r_lo, r_hi) = bench.bounds("kt"), bench.bounds("R")
    dry_lo = LUGRE_FLOOR * bench.dry_max if model == "lugre" else 0.0
    fixed = {
        "Fs": (dry_lo, bench.dry_max), "Fc": (dry_lo, bench.dry_max), "sigma": (0.0, bench.viscous_top),
        "mu_s": (0.0, bench.mu_max), "mu_c": (0.0, bench.mu_max), "sigma0": (0.0, 1.0),
        "sigma1": (0.0, bench.viscous_top), "torque_per_volt": (kt_lo / r_hi, kt_hi / r_lo),
        "damping": (kt_lo**2 / r_hi, kt_hi**2 / r_lo + bench.viscous_top), "viscous_share": (0.0, 1.0),
    }  # fmt: skip
    ranges = tuple(fixed[n] if n in fixed else bench.bounds(n) for n in names)
    return Space(model=model, names=names, ranges=ranges, bench=bench, v_top=top_speed(logs))
