"""The parameters of a bench that an identification fits, and the kernels' arrays made from them and a log.

A :class:`BenchPlant` is one friction model's parameters with the drive's and the rig's (kt, R,
armature, encoder offset). :func:`pack` turns it and the :class:`~smc_mujoco.sim.bench.spec.BenchSpec`
into the parameter row of :mod:`smc_mujoco.sim.bench.kernels`; :func:`replay_inputs` turns a
:class:`~smc_mujoco.sim.bench.logs.MeasuredLog` into the input table, gain, step count and initial
state of its replay.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from smc_mujoco.errors import UsageError
from smc_mujoco.servo.drive import duty_per_rad
from smc_mujoco.sim.bench import kernels as kn
from smc_mujoco.sim.bench.logs import MeasuredLog
from smc_mujoco.sim.bench.spec import FRICTION_MODELS, BenchSpec

#: The kernels' id of each friction model.
MODEL_IDS: dict[str, int] = {"coulomb": kn.COULOMB, "stribeck": kn.STRIBECK, "load-stribeck": kn.LOAD,
                             "lugre": kn.LUGRE}  # fmt: skip
#: The friction parameters each model fits (besides the drive's and the rig's, :func:`fitted_names`).
MODEL_PARAMS: dict[str, tuple[str, ...]] = {
    "coulomb": ("Fc", "sigma"),
    "stribeck": ("Fs", "Fc", "vs", "sigma"),
    "load-stribeck": ("Fs", "Fc", "vs", "sigma", "mu_s", "mu_c"),
    "lugre": ("Fs", "Fc", "vs", "sigma", "sigma0", "sigma1"),
}
#: The SI unit of every parameter.
UNITS: dict[str, str] = {
    "kt": "N m/A", "R": "ohm", "armature": "kg m^2", "offset": "rad", "Fs": "N m", "Fc": "N m", "vs": "rad/s",
    "sigma": "N m s/rad", "mu_s": "N m/N m", "mu_c": "N m/N m", "sigma0": "N m/rad", "sigma1": "N m s/rad",
}  # fmt: skip


def fitted_names(model: str, drive: str) -> tuple[str, ...]:
    """Every parameter a fit of ``model`` on a bench with ``drive`` searches, in order."""
    rig = ("kt", "R", "armature", "offset") if drive == "voltage" else ("kt", "armature", "offset")
    return rig + MODEL_PARAMS[model]


@dataclass(frozen=True)
class BenchPlant:
    """One friction model's parameters with the drive's and the rig's.

    Attributes:
        model: one of :data:`~smc_mujoco.sim.bench.spec.FRICTION_MODELS`.
        kt: torque constant, N m/A (= V s/rad).
        R: winding resistance, ohm (the voltage drive's; 1 for the torque drive, unused).
        armature: the rotor's reflected inertia J_a, kg m^2.
        offset: the encoder's reading with the arm hanging straight down, rad.
        Fs: stiction level, N m (coulomb: unused, Fs = Fc).
        Fc: Coulomb level, N m.
        vs: Stribeck velocity, rad/s (coulomb: unused).
        sigma: viscous coefficient, N m s/rad.
        mu_s: growth of Fs per N m the gear train carries (load-stribeck).
        mu_c: growth of Fc per N m the gear train carries (load-stribeck).
        sigma0: LuGre's bristle stiffness, N m/rad.
        sigma1: LuGre's bristle damping, N m s/rad.
    """

    model: str
    kt: float
    R: float
    armature: float
    offset: float
    Fs: float = 0.0
    Fc: float = 0.0
    vs: float = 1.0
    sigma: float = 0.0
    mu_s: float = 0.0
    mu_c: float = 0.0
    sigma0: float = 0.0
    sigma1: float = 0.0

    def __post_init__(self) -> None:
        if self.model not in FRICTION_MODELS:
            raise UsageError(f"model={self.model!r} is not known; allowed: {', '.join(FRICTION_MODELS)}")
        for name in ("kt", "R", "vs"):
            if not (getattr(self, name) > 0 and math.isfinite(getattr(self, name))):
                raise UsageError(f"{name}={getattr(self, name)!r} must be a finite number > 0")
        for name in ("armature", "Fs", "Fc", "sigma", "mu_s", "mu_c", "sigma0", "sigma1"):
            if not (getattr(self, name) >= 0 and math.isfinite(getattr(self, name))):
                raise UsageError(f"{name}={getattr(self, name)!r} must be a finite number >= 0")
        if self.model == "lugre" and min(self.Fs, self.Fc) <= 0:
            raise UsageError(f"LuGre needs Fs > 0 and Fc > 0 (g(v) > 0); got Fs={self.Fs!r}, Fc={self.Fc!r}")

    @property
    def levels(self) -> tuple[float, float]:
        """``(Fs, Fc)`` as the model uses them without load (Coulomb: both Fc)."""
        return (self.Fc, self.Fc) if self.model == "coulomb" else (self.Fs, self.Fc)

    def values(self, names: tuple[str, ...]) -> list[float]:
        """The values of ``names``, in order."""
        return [float(getattr(self, n)) for n in names]

    def replace(self, **changes: float | str) -> BenchPlant:
        """A copy with some fields changed."""
        return dataclasses.replace(self, **changes)


def stall_torque(plant: BenchPlant, bench: BenchSpec, vin: float) -> float:
    """The drive's torque at rest and full command, N m: ``kt vin duty_max / R`` (voltage) or ``kt i_max``.

    A torque drive without a limit has none; it is then taken as the pendulum's m g l.
    """
    if bench.drive == "voltage":
        return plant.kt * vin * bench.duty_max / plant.R
    return plant.kt * bench.current_limit if math.isfinite(bench.current_limit) else bench.mgl


def stick_band(plant: BenchPlant, bench: BenchSpec, h: float, vin: float) -> float:
    """Karnopp's band half-width, rad/s: ``2 h F_top / J``, twice the velocity one step's friction can change.

    ``F_top`` is the largest level the model can reach (with the gear train carrying the stall torque and
    the pendulum's weight, for load-stribeck), so that a joint coming to rest lands inside the band.
    """
    J = bench.load_inertia + plant.armature
    top = max(plant.levels)
    if plant.model == "load-stribeck":
        top += max(plant.mu_s, plant.mu_c) * (stall_torque(plant, bench, vin) + bench.mgl)
    return max(2.0 * h * top / J, 1e-9)


def pack(plant: BenchPlant, bench: BenchSpec, h: float, vin_top: float) -> NDArray[np.float64]:
    """The kernels' parameter row (:data:`~smc_mujoco.sim.bench.kernels.N_PARAMS`,) of a plant on a bench.

    Args:
        plant: the parameters.
        bench: the bench.
        h: the replay's step, s (the stick's stopping time is one step).
        vin_top: the largest supply voltage of the logs, V (for the stick band).
    """
    p = np.zeros(kn.N_PARAMS)
    Fs, Fc = plant.levels
    p[[kn.KT, kn.RES, kn.ARM, kn.Q0, kn.FS, kn.FC, kn.VS, kn.SIG]] = (
        plant.kt, plant.R, plant.armature, plant.offset, Fs, Fc, plant.vs, plant.sigma,
    )  # fmt: skip
    p[[kn.MUS, kn.MUC, kn.S0, kn.S1]] = plant.mu_s, plant.mu_c, plant.sigma0, plant.sigma1
    e_g = duty_per_rad(bench.counts, bench.kp_divisor, bench.pwm_limit) if bench.drive == "voltage" else 0.0
    p[[kn.JL, kn.MGL, kn.EG, kn.DMAX, kn.KD, kn.IMAX]] = (
        bench.load_inertia, bench.mgl, e_g, bench.duty_max, bench.kd, bench.current_limit,
    )  # fmt: skip
    p[kn.BAND] = stick_band(plant, bench, h, vin_top)
    p[kn.TSTOP] = h
    return p


@dataclass(frozen=True, eq=False)
class ReplayInputs:
    """What a replay of one log takes.

    Attributes:
        tab: (2 n_steps + 1, 3) goal (rad), torque enable (1/0) and supply (V) on the half-step grid.
        kp: the firmware gain.
        n_steps: integration steps (the grid covers the last sample).
        y0: (3,) initial state: the first sample's position and speed (0 without one), no bristle deflection.
        h: step, s.
    """

    tab: NDArray[np.float64]
    kp: float
    n_steps: int
    y0: NDArray[np.float64]
    h: float


def log_gain(log: MeasuredLog, bench: BenchSpec) -> float:
    """The log's firmware gain: the bench's kp if it gives one, else the log's own.

    Raises:
        UsageError: neither states one.
    """
    if bench.kp is not None:
        return bench.kp
    if log.kp is None:
        raise UsageError(f"{log.source} states no kp (a CSV log has none); give [bench] kp")
    return log.kp


def log_supply(log: MeasuredLog, bench: BenchSpec) -> NDArray[np.float64] | float:
    """The supply voltage of a log's replay, V: a number, or (n,) per sample for ``vin = "measured"``.

    Raises:
        UsageError: the log lacks what ``vin`` asks for.
    """
    if bench.drive != "voltage":
        return 0.0
    if bench.vin == "log":
        if log.vin is None:
            raise UsageError(f'{log.source} states no vin; give [bench] vin (V) or vin = "measured"')
        return log.vin
    if bench.vin == "measured":
        if log.volts is None:
            raise UsageError(f'{log.source} has no input_volts; vin = "measured" needs them (or give vin in V)')
        return log.volts
    return float(bench.vin)


def replay_inputs(log: MeasuredLog, bench: BenchSpec, h: float) -> ReplayInputs:
    """The replay's inputs: each sample's goal, enable and supply held from its time to the next sample's.

    Raises:
        UsageError: no gain or supply for the log (see :func:`log_gain`, :func:`log_supply`).
    """
    n_steps = max(1, math.ceil(log.duration / h - 1e-9))
    grid = np.arange(2 * n_steps + 1) * (0.5 * h)
    idx = np.searchsorted(log.t, grid, side="right") - 1
    supply = log_supply(log, bench)
    tab = np.empty((grid.size, 3))
    tab[:, kn.GOAL] = log.goal[idx]
    tab[:, kn.ENABLE] = log.enable[idx].astype(np.float64)
    tab[:, kn.VIN] = supply[idx] if isinstance(supply, np.ndarray) else supply
    v0 = float(log.speed[0]) if log.speed is not None else 0.0
    return ReplayInputs(tab=tab, kp=log_gain(log, bench), n_steps=n_steps,
                        y0=np.array([log.position[0], v0, 0.0]), h=h)  # fmt: skip


def supply_top(logs: list[MeasuredLog], bench: BenchSpec) -> float:
    """The largest supply voltage of the logs' replays, V (0 for the torque drive)."""
    tops = [np.max(s) if isinstance(s := log_supply(lg, bench), np.ndarray) else s for lg in logs]
    return float(max(tops, default=0.0))


def check_logs(logs: list[MeasuredLog], bench: BenchSpec) -> None:
    """Refuse, before any fit, a log of another bench or one without the gain or supply the bench needs.

    Raises:
        UsageError: a log whose stated mass or length is not the bench's, or :func:`log_gain` /
            :func:`log_supply` refusing it.
    """
    for lg in logs:
        for key, stated, given in (("mass", lg.mass, bench.mass), ("length", lg.length, bench.length)):
            if stated is not None and not math.isclose(stated, given, rel_tol=1e-9):
                raise UsageError(
                    f"{lg.source} states {key}={stated:g}, the bench's [bench] {key} is {given:g}; a log of another "
                    "bench cannot be fitted with this one"
                )
        log_gain(lg, bench)
        log_supply(lg, bench)
