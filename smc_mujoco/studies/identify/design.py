"""From data to design: the identified servo as an experiment file that ``check`` runs.

The plant of ``identified.toml`` is the paper's (Eq. 26-27) with the identified numbers:

* J = the load's inertia about the pivot + the armature;
* Fs, Fc, vs from the best Stribeck fit (:data:`DESIGN_MODELS`, lowest held-out MAE of the fixed split):
  Eq. 27's levels, for the load-dependent form those at the median torque the gear train carried over
  the logged motion;
* sigma = the viscous friction + the motor's back-EMF damping kt^2 / R (a voltage drive): the control u
  of the design is the torque at stall of the commanded voltage, ``kt V / R``, so the back-EMF term is
  the plant's;
* T_L: the pendulum's gravity torque ``m g l sin(q - q0)`` over the logged positions, its range in the
  box and its middle as the nominal;
* u_max: the drive's stall torque at the logged supply (median), ``kt vin duty_max / R``.

The box spans the spread of J, Fs, Fc, vs and sigma over the folds (the fixed split and each left-out
trajectory) and, for the load-dependent form, the levels over the logged range of the gear train's
torque. The controller is case A's atan design (App. A) on that box, ``k = "design"`` and
``gamma = "design"`` with the bench file's lambda, e_per, beta and alpha: the project's one design rule
(Eq. 19-20, k rounded up to two significant digits), which ``check`` applies again on reading the file.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from smc_mujoco.servo.friction import gear_torque
from smc_mujoco.servo.params import PARAM_NAMES, ServoParams, UncertaintyBox
from smc_mujoco.sim.bench.ode import BenchReplay
from smc_mujoco.sim.bench.plant import BenchPlant, log_supply, stall_torque
from smc_mujoco.sim.bench.spec import BenchSpec, IdentifiedSpec
from smc_mujoco.sim.experiment import Experiment, build_experiment
from smc_mujoco.sim.experiment_schema import ControllerSpec, ModelSpec, RunSpec
from smc_mujoco.studies.identify.study import IdentifyStudy

#: The fits the design's Eq. 27 may come from, the best held-out one first.
DESIGN_MODELS: tuple[str, ...] = ("stribeck", "load-stribeck")


@dataclass(frozen=True)
class IdentifiedPlant:
    """The identified servo as the design sees it.

    Attributes:
        model: the fit its friction comes from.
        plant: the nominal plant (Eq. 26-27, SI units).
        ranges: parameter -> (lower, upper) of the box.
        u_max: the stall torque, N m.
        transmitted: (min, median, max) torque the gear train carried over the logged motion, N m.
        heldout_mae: the model's held-out MAE (fixed split, ODE), rad.
    """

    model: str
    plant: ServoParams
    ranges: dict[str, tuple[float, float]]
    u_max: float
    transmitted: tuple[float, float, float]
    heldout_mae: float


def heldout_mae(study: IdentifyStudy, model: str, engine: str = "ode") -> float:
    """The mean MAE of the fixed split's held-out logs, rad."""
    held = set(study.split.validate)
    return float(np.mean([r.mae for r in study.models[model].replays[engine] if r.log in held]))


def design_model(study: IdentifyStudy) -> str:
    """The best held-out fit among :data:`DESIGN_MODELS` (any model where none of them was fitted)."""
    pool = [m for m in DESIGN_MODELS if m in study.models] or list(study.models)
    return min(pool, key=lambda m: heldout_mae(study, m))


def transmitted_torques(replays: list[BenchReplay], plant: BenchPlant, bench: BenchSpec) -> np.ndarray:
    """The gear train's torque at every step of the replays, N m (:func:`~smc_mujoco.servo.friction.gear_torque`)."""
    q = np.concatenate([r.q for r in replays])
    tau_m = np.concatenate([r.tau_m for r in replays])
    tau_g = -bench.mgl * np.sin(q - plant.offset)
    return np.array([gear_torque(a, b, bench.load_inertia, plant.armature) for a, b in zip(tau_m, tau_g, strict=True)])


def eq27(plant: BenchPlant, bench: BenchSpec, transmitted: float) -> dict[str, float]:
    """J, Fs, Fc, vs and sigma of Eq. 26-27 for one fit (levels at the gear train's torque ``transmitted``)."""
    Fs, Fc = plant.levels
    if plant.model == "load-stribeck":
        Fs, Fc = Fs + plant.mu_s * transmitted, Fc + plant.mu_c * transmitted
    emf = plant.kt**2 / plant.R if bench.drive == "voltage" else 0.0
    return {"J": bench.load_inertia + plant.armature, "Fs": Fs, "Fc": Fc, "vs": plant.vs, "sigma": plant.sigma + emf}


def identified_plant(study: IdentifyStudy) -> IdentifiedPlant:
    """The identified servo (see the module docstring)."""
    bench = study.bench
    model = design_model(study)
    ms = study.models[model]
    T = transmitted_torques(ms.replays["ode"], ms.split.plant, bench)
    t_lo, t_mid, t_hi = float(T.min()), float(np.median(T)), float(T.max())
    nominal = eq27(ms.split.plant, bench, t_mid)
    values = {k: [v] for k, v in nominal.items()}
    for f in ms.fits:
        for t in (t_lo, t_mid, t_hi) if model == "load-stribeck" else (t_mid,):
            for k, v in eq27(f.plant, bench, t).items():
                values[k].append(v)
    ranges = {k: (float(min(v)), float(max(v))) for k, v in values.items()}
    q = np.concatenate([lg.position for lg in study.logs])
    TL = bench.mgl * np.sin(q - ms.split.plant.offset)  # T_L opposes u: the gravity torque is -T_L (Eq. 26)
    ranges["TL"] = (float(TL.min()), float(TL.max()))
    supplies = [np.median(s) if isinstance(s := log_supply(lg, bench), np.ndarray) else s for lg in study.logs]
    u_max = float(stall_torque(ms.split.plant, bench, float(np.median(supplies))))
    if bench.drive == "torque" and not math.isfinite(bench.current_limit):
        u_max = math.inf  # a current loop without a limit: no actuator limit
    plant = ServoParams(**{k: float(v) for k, v in nominal.items()}, TL=0.5 * (ranges["TL"][0] + ranges["TL"][1]))
    return IdentifiedPlant(model=model, plant=plant, ranges=ranges, u_max=u_max, transmitted=(t_lo, t_mid, t_hi),
                           heldout_mae=float(heldout_mae(study, model)))  # fmt: skip


def identified_experiment(study: IdentifyStudy, source: Experiment, *, logs: str, out_dir: Path) -> Experiment:
    """``identified.toml``'s experiment: the identified plant and box, case A's design on it.

    Args:
        study: the finished study.
        source: the bench's experiment file (its lambda, e_per, beta, alpha, reference, start and run horizon).
        logs: the logs as the command was given them (for [identified]).
        out_dir: the folder ``identified.toml`` goes to (a reference profile's path is made relative to it).

    Raises:
        UsageError: a design the rules cannot make (a box the plant's checks refuse).
    """
    ip = identified_plant(study)
    box = UncertaintyBox(nominal=ip.plant, rel=0.0, names=(), ranges={n: ip.ranges[n] for n in PARAM_NAMES})
    c = source.controller
    controller = ControllerSpec(case="A", law="atan", k="design", gamma="design", lam=c.lam, u_max=ip.u_max,
                                sample_rate=c.sample_rate, e_per=c.e_per, beta=c.beta, alpha=c.alpha)  # fmt: skip
    run = RunSpec(name=f"identified-{ip.model}", duration=source.run.duration, friction="karnopp", engine="both",
                  dt=None, tail_from=source.run.tail_from)  # fmt: skip
    reference = source.reference
    if reference.kind == "file":
        reference = replace(reference, file=os.path.relpath(source.base_dir / reference.file, out_dir))
    exp = build_experiment(ip.plant, box, controller, reference, source.start, run, ModelSpec(), base_dir=out_dir,
                           source=str(out_dir / "identified.toml"))  # fmt: skip
    folds = 1 + len(study.folds)
    return replace(exp, identified=IdentifiedSpec(logs=logs, model=ip.model, heldout_mae=ip.heldout_mae, folds=folds))
