"""The identification study: every friction model fitted on every fold, replayed on every log in both engines.

For each fold (the fixed split, then one per left-out trajectory) the models are fitted in the order of
:data:`~smc_mujoco.sim.bench.spec.FRICTION_MODELS`, each richer one starting from the simpler one it
contains, fitted on the same fold's training logs (:data:`NESTED`: Stribeck from Coulomb with Fs = Fc,
load-Stribeck and LuGre from Stribeck), so that a richer model starts where the simpler one ended and
no fold sees another fold's held-out logs. Then the fixed split's fit of each model is replayed on
every log and each fold's fit on the logs it held out, in the ODE and in MuJoCo (all logs of one model
in one MuJoCo model), and the two engines' positions are compared step by step.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from smc_mujoco.sim.bench import mujoco as bench_mujoco
from smc_mujoco.sim.bench import ode as bench_ode
from smc_mujoco.sim.bench.logs import MeasuredLog
from smc_mujoco.sim.bench.ode import BenchReplay, LogSet
from smc_mujoco.sim.bench.plant import BenchPlant, supply_top
from smc_mujoco.sim.bench.spec import FRICTION_MODELS, BenchSpec
from smc_mujoco.studies.identify.fit import Fit, fit
from smc_mujoco.studies.identify.folds import Fold, fixed_split, leave_one_trajectory_out
from smc_mujoco.studies.identify.space import search_space

#: The simpler model each model starts from when both are fitted.
NESTED: dict[str, str] = {"stribeck": "coulomb", "load-stribeck": "stribeck", "lugre": "stribeck"}
#: The share of the budget each left-out-trajectory fold gets (the fixed split gets all of it).
FOLD_SHARE = 0.5
#: ``--quick`` divides the budget by this.
QUICK_DIVISOR = 8
ENGINES = ("ode", "mujoco")


@dataclass
class ModelStudy:
    """One friction model over every fold.

    Attributes:
        model: the friction model.
        split: the fixed split's fit.
        folds: fold name -> that fold's fit (leave-one-trajectory-out).
        replays: engine -> the fixed split's fit replayed on every log, in the study's log order.
        fold_replays: engine -> each log replayed by the fit of the fold that held it out.
    """

    model: str
    split: Fit
    folds: dict[str, Fit] = field(default_factory=dict)
    replays: dict[str, list[BenchReplay]] = field(default_factory=dict)
    fold_replays: dict[str, list[BenchReplay]] = field(default_factory=dict)

    @property
    def fits(self) -> list[Fit]:
        """Every fit of the model: the fixed split's, then the folds'."""
        return [self.split, *self.folds.values()]


@dataclass
class IdentifyStudy:
    """The whole study (see the module docstring).

    Attributes:
        bench: the bench.
        logs: the logs, sorted by name.
        split: the fixed split.
        folds: the leave-one-trajectory-out folds.
        models: model -> its study, in :data:`FRICTION_MODELS` order.
        vin_top: the largest supply voltage of the logs, V (the stick band's).
        budget: CMA-ES evaluations of a fixed-split fit (a fold's: :data:`FOLD_SHARE` of it).
        quick: whether the budget was cut for ``--quick``.
        seed: the fits' seed.
        timings: wall times of the stages, s.
    """

    bench: BenchSpec
    logs: list[MeasuredLog]
    split: Fold
    folds: list[Fold]
    models: dict[str, ModelStudy]
    vin_top: float
    budget: int
    quick: bool
    seed: int
    timings: dict[str, float] = field(default_factory=dict)

    def log_index(self, name: str) -> int:
        """The position of log ``name`` in :attr:`logs`."""
        return [lg.name for lg in self.logs].index(name)

    def agreement(self) -> float:
        """max |q_ODE - q_MuJoCo| over every step of every replay, rad (NaN when MuJoCo did not run)."""
        worst = math.nan
        for ms in self.models.values():
            for key in ("replays", "fold_replays"):
                runs = getattr(ms, key)
                if "mujoco" not in runs:
                    continue
                for a, b in zip(runs["ode"], runs["mujoco"], strict=True):
                    d = float(np.max(np.abs(a.q - b.q)))
                    worst = d if math.isnan(worst) else max(worst, d)
        return worst


def nested_start(model: str, fits: dict[str, Fit], bench: BenchSpec, logs: Sequence[MeasuredLog]) -> BenchPlant | None:
    """The warm start of ``model`` from the fit of the simpler model it contains, or None."""
    parent = NESTED.get(model)
    if parent not in fits:
        return None
    p = fits[parent].plant
    if model == "stribeck":
        lo, hi = bench.bounds("vs")
        return p.replace(model="stribeck", Fs=p.Fc, vs=math.sqrt(lo * hi))
    if model == "load-stribeck":
        return p.replace(model="load-stribeck")
    floor = 1e-3 * bench.dry_max
    Fs, Fc = max(p.Fs, floor), max(p.Fc, floor)
    s0 = search_space("lugre", bench, logs).sigma0_limit(Fs, Fc) * 10**-1.5
    return p.replace(model="lugre", Fs=Fs, Fc=Fc, sigma0=s0, sigma1=0.0)


def fit_fold(
    fold: Fold, study_logs: Sequence[MeasuredLog], bench: BenchSpec, *, budget: int, seed: int, vin_top: float,
    progress: Callable[[int], None] | None = None,
) -> dict[str, Fit]:  # fmt: skip
    """Every model of the bench fitted on the fold's training logs (nested warm starts)."""
    by_name = {lg.name: lg for lg in study_logs}
    train = LogSet([by_name[n] for n in fold.train], bench, vin_top=vin_top)
    fits: dict[str, Fit] = {}
    for model in [m for m in FRICTION_MODELS if m in bench.models]:
        space = search_space(model, bench, study_logs)
        start = nested_start(model, fits, bench, study_logs)
        done = [0]

        def tick(evals: int, done: list[int] = done) -> None:
            if progress is not None:
                progress(evals - done[0])
            done[0] = evals

        fits[model] = fit(space, train, budget=budget, seed=seed, start=start, progress=tick)
    return fits


def replay_all(logs: Sequence[MeasuredLog], plants: Sequence[BenchPlant], bench: BenchSpec, *, vin_top: float,
               mujoco: bool) -> dict[str, list[BenchReplay]]:  # fmt: skip
    """Each log replayed with its plant in the ODE and (``mujoco``) in MuJoCo, all logs in one MuJoCo model."""
    out = {"ode": [bench_ode.replay(lg, pl, bench, vin_top=vin_top) for lg, pl in zip(logs, plants, strict=True)]}
    if mujoco:
        out["mujoco"] = bench_mujoco.replay_batch(logs, plants, bench, vin_top=vin_top)
    return out


def run_identification(
    bench: BenchSpec, logs: Sequence[MeasuredLog], *, quick: bool = False, seed: int = 0, mujoco: bool = True,
    say: Callable[[str], None] = lambda text: None, progress: Callable[[int], None] | None = None,
) -> IdentifyStudy:  # fmt: skip
    """Fit every model on the fixed split and on each left-out trajectory, then replay them in both engines.

    Args:
        bench: the bench (its models, budget, split).
        logs: the logs.
        quick: divide the budget by :data:`QUICK_DIVISOR`.
        seed: the fits' seed.
        mujoco: replay in MuJoCo too.
        say: one line per stage.
        progress: called with the evaluations done since the last call.

    Raises:
        UsageError: a split without training or held-out logs, a log without the gain or supply the bench needs.
        SimulationError: a replay of a fitted plant that diverged.
    """
    logs = sorted(logs, key=lambda lg: lg.name)
    split, folds = fixed_split(logs, bench), leave_one_trajectory_out(logs)
    budget = max(20, bench.budget // QUICK_DIVISOR) if quick else bench.budget
    vin_top = supply_top(logs, bench)
    study = IdentifyStudy(bench=bench, logs=logs, split=split, folds=folds, models={}, vin_top=vin_top,
                          budget=budget, quick=quick, seed=seed)  # fmt: skip
    t0 = time.perf_counter()
    say(f"fixed split: {len(split.train)} training, {len(split.validate)} held-out logs; {budget} evaluations a model")
    for model, f in fit_fold(split, logs, bench, budget=budget, seed=seed, vin_top=vin_top, progress=progress).items():
        study.models[model] = ModelStudy(model=model, split=f)
        say(f"{model}: training MAE {f.objective * 1e3:.2f} mrad, {f.evaluations} evaluations, {f.wall_s:.1f} s")
    fold_budget = max(20, int(budget * FOLD_SHARE))
    for fold in folds:
        fits = fit_fold(fold, logs, bench, budget=fold_budget, seed=seed, vin_top=vin_top, progress=progress)
        for model, f in fits.items():
            study.models[model].folds[fold.name] = f
        say(f"{fold.name}: " + ", ".join(f"{m} {f.objective * 1e3:.2f}" for m, f in fits.items()) + " mrad (training)")
    study.timings["fits"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    owner = {n: fold.name for fold in folds for n in fold.validate}
    for ms in study.models.values():
        ms.replays = replay_all(logs, [ms.split.plant] * len(logs), bench, vin_top=vin_top, mujoco=mujoco)
        if folds:
            plants = [ms.folds[owner[lg.name]].plant for lg in logs]
            ms.fold_replays = replay_all(logs, plants, bench, vin_top=vin_top, mujoco=mujoco)
    study.timings["replays"] = time.perf_counter() - t0
    say(f"replays: {len(logs)} logs x {len(study.models)} models x {1 + bool(folds)} fits in "
        f"{'both engines' if mujoco else 'the ODE'}, {study.timings['replays']:.1f} s")  # fmt: skip
    return study


def total_evaluations(bench: BenchSpec, n_folds: int, *, quick: bool) -> int:
    """The most evaluations a study of ``bench`` with ``n_folds`` folds runs (for a progress bar)."""
    budget = max(20, bench.budget // QUICK_DIVISOR) if quick else bench.budget
    return len(bench.models) * (budget + n_folds * max(20, int(budget * FOLD_SHARE)))
