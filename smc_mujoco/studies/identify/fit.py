"""One fit: CMA-ES on a model's unit cube, the objective the simulated-vs-measured position error.

The objective of a candidate is the mean over the training logs of each log's mean absolute position
error (every log counts the same, whatever its length), from replays in the ODE engine, a whole
population at once and in parallel over (candidate, log) pairs
(:meth:`smc_mujoco.sim.bench.ode.LogSet.errors`). A replay that diverges scores
:data:`DIVERGED` rad. The search is seeded, so a fit is reproducible.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from smc_mujoco.sim.bench.ode import LogSet
from smc_mujoco.sim.bench.plant import BenchPlant
from smc_mujoco.studies.identify.space import Space

#: The objective of a candidate whose replay diverged, rad (far above any error a bench shows).
DIVERGED = 100.0
#: CMA-ES's initial step in the unit cube, from the cube's centre and from a warm start.
SIGMA_COLD, SIGMA_WARM = 0.3, 0.03


@dataclass(frozen=True)
class Fit:
    """The result of one fit.

    Attributes:
        model: the friction model.
        plant: the best parameters found.
        train: the training logs' names.
        objective: the best objective: mean of the training logs' MAE, rad.
        evaluations: candidates evaluated.
        generations: CMA-ES generations.
        wall_s: wall time, s.
        cpu_s: CPU time of the process (every thread), s.
        stop: why each CMA-ES run stopped (``;`` between restarts).
    """

    model: str
    plant: BenchPlant
    train: tuple[str, ...]
    objective: float
    evaluations: int
    generations: int
    wall_s: float
    cpu_s: float
    stop: str


def fit(
    space: Space,
    logs: LogSet,
    *,
    budget: int,
    seed: int,
    start: BenchPlant | None = None,
    progress: Callable[[int], None] | None = None,
) -> Fit:
    """Fit ``space.model`` to ``logs`` with CMA-ES within ``budget`` evaluations.

    The first search starts from ``start`` (with a smaller step) or the cube's centre; one that converges
    before the budget is spent is followed by another from the centre with a new seed and twice the
    population (IPOP, Auger and Hansen 2005), until the budget is spent. The best candidate of all wins.

    Args:
        space: the model's unit cube.
        logs: the training logs, stacked.
        budget: the most candidates to evaluate.
        seed: CMA-ES's seed (the restarts take the next ones).
        start: a warm start (itself a candidate); None: the cube's centre.
        progress: called with the evaluations done after each generation.

    Returns:
        the best candidate found.
    """
    import cma

    pop0 = 4 + int(3 * np.log(space.dim))
    best_x, best_f = np.full(space.dim, 0.5), np.inf
    evals = gens = runs = 0
    stops: list[str] = []
    t0, c0 = time.perf_counter(), time.process_time()
    if start is not None:  # the warm start itself is a candidate: a search from it never ends worse
        best_x = space.point(start)
        best_f = float(_objective(space, logs, best_x[None])[0])
        evals = 1
    while evals + pop0 * 2**runs <= budget:
        pop = pop0 * 2**runs
        warm = start is not None and runs == 0
        es = cma.CMAEvolutionStrategy(
            best_x if warm else np.full(space.dim, 0.5), SIGMA_WARM if warm else SIGMA_COLD,
            {"bounds": [0.0, 1.0], "popsize": pop, "seed": seed + 1 + runs, "verbose": -9, "verb_log": 0,
             "verb_disp": 0, "maxfevals": budget - evals, "tolfun": 1e-7, "tolx": 1e-5},
        )  # fmt: skip
        while not es.stop() and evals + pop <= budget:
            X = np.clip(np.array(es.ask()), 0.0, 1.0)
            f = _objective(space, logs, X)
            es.tell(list(X), f.tolist())
            evals += len(X)
            gens += 1
            k = int(np.argmin(f))
            if f[k] < best_f:
                best_x, best_f = X[k], float(f[k])
            if progress is not None:
                progress(evals)
        stops.append(", ".join(es.stop()) or "budget")
        runs += 1
    return Fit(
        model=space.model, plant=space.plant(best_x), train=tuple(lg.name for lg in logs.logs), objective=best_f,
        evaluations=evals, generations=gens, wall_s=time.perf_counter() - t0, cpu_s=time.process_time() - c0,
        stop="; ".join(stops) or "budget",
    )  # fmt: skip


def _objective(space: Space, logs: LogSet, X: np.ndarray) -> np.ndarray:
    """(K,) the objective of the cube's points ``X`` (K, dim): each log's MAE, averaged over the logs."""
    err = logs.errors(logs.rows([space.plant(x) for x in X]), space.model)[:, :, 0]
    return np.where(np.isfinite(err), err, DIVERGED).mean(axis=1)
