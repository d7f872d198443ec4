"""The bench's analytic engine: fixed-step RK4 of :mod:`smc_mujoco.sim.bench.kernels`, compiled with numba.

:func:`replay` runs one log closed loop (the log's goal through the firmware loop, torque-off phases
free) and returns a :class:`BenchReplay`; :class:`LogSet` stacks a set of logs once so that a fit
evaluates a whole CMA-ES population on all of them in one parallel call (:meth:`LogSet.errors`).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from smc_mujoco.errors import SimulationError
from smc_mujoco.sim.bench import kernels as kn
from smc_mujoco.sim.bench.logs import MeasuredLog
from smc_mujoco.sim.bench.plant import MODEL_IDS, BenchPlant, pack, replay_inputs, supply_top
from smc_mujoco.sim.bench.spec import BenchSpec

DRIVE_IDS = {"voltage": kn.VOLTAGE, "torque": kn.TORQUE}


@dataclass(frozen=True, eq=False)
class BenchReplay:
    """One log replayed by one engine.

    Attributes:
        engine: "ode" or "mujoco".
        log: the log's name.
        model: the friction model.
        t: (n_steps + 1,) step times, s.
        q: (n_steps + 1,) position, rad.
        v: (n_steps + 1,) velocity, rad/s.
        z: (n_steps + 1,) LuGre's bristle deflection, rad (0 for the other models).
        tau_m: (n_steps + 1,) the drive's torque, N m.
        friction: (n_steps + 1,) the friction torque, N m.
        q_samples: (n,) the position at the log's sample times (linear between steps), rad.
        mae: mean absolute error of the position against the log's, rad.
        rms: root mean square of that error, rad.
        wall_s: the stepping's wall time, s.
    """

    engine: str
    log: str
    model: str
    t: NDArray[np.float64]
    q: NDArray[np.float64]
    v: NDArray[np.float64]
    z: NDArray[np.float64]
    tau_m: NDArray[np.float64]
    friction: NDArray[np.float64]
    q_samples: NDArray[np.float64]
    mae: float
    rms: float
    wall_s: float


def finish(engine: str, log: MeasuredLog, model: str, h: float, rec: NDArray[np.float64], wall: float) -> BenchReplay:
    """The :class:`BenchReplay` of a record (n_steps + 1, 5) of q, v, z, tau_m, F (shared by both engines)."""
    t = np.arange(rec.shape[0]) * h
    q_s = np.interp(log.t, t, rec[:, 0])
    mae, rms = kn.position_errors(np.ascontiguousarray(rec[:, 0]), h, log.t, log.position)
    return BenchReplay(engine=engine, log=log.name, model=model, t=t, q=rec[:, 0].copy(), v=rec[:, 1].copy(),
                       z=rec[:, 2].copy(), tau_m=rec[:, 3].copy(), friction=rec[:, 4].copy(), q_samples=q_s,
                       mae=float(mae), rms=float(rms), wall_s=wall)  # fmt: skip


def diverged(log: MeasuredLog, model: str, step: int, h: float) -> SimulationError:
    """The error of a replay whose state stopped being finite at ``step``."""
    return SimulationError(
        f"the replay of {log.name} ({model}) diverged at t = {step * h:.6g} s (step {step}); the parameters or "
        f"the step dt = {h:g} s do not give a stable bench"
    )


def replay(log: MeasuredLog, plant: BenchPlant, bench: BenchSpec, *, vin_top: float | None = None) -> BenchReplay:
    """Replay one log in the ODE engine: RK4 at the bench's dt, the log's goal into the firmware loop.

    Args:
        log: the measured log.
        plant: the parameters.
        bench: the bench.
        vin_top: the largest supply of the logs the plant was fitted on, V (sets the stick band; None: this
            log's).

    Raises:
        UsageError: the log lacks a gain or supply the bench needs.
        SimulationError: a state that stopped being finite.
    """
    h = bench.dt
    inp = replay_inputs(log, bench, h)
    p = pack(plant, bench, h, supply_top([log], bench) if vin_top is None else vin_top)
    rec = np.empty((inp.n_steps + 1, 5))
    t0 = time.perf_counter()
    bad = kn.rk4_replay(inp.y0, inp.tab, inp.kp, p, MODEL_IDS[plant.model], DRIVE_IDS[bench.drive], h,
                        inp.n_steps, rec)  # fmt: skip
    wall = time.perf_counter() - t0
    if bad >= 0:
        raise diverged(log, plant.model, bad, h)
    return finish("ode", log, plant.model, h, rec, wall)


class LogSet:
    """Logs stacked for :func:`~smc_mujoco.sim.bench.kernels.population_errors` (built once per fit).

    Args:
        logs: the logs.
        bench: the bench.
        vin_top: the largest supply voltage, V, for the stick band (None: these logs').
    """

    def __init__(self, logs: Sequence[MeasuredLog], bench: BenchSpec, vin_top: float | None = None) -> None:
        self.logs = list(logs)
        self.bench = bench
        self.h = bench.dt
        inputs = [replay_inputs(lg, bench, self.h) for lg in self.logs]
        self.vin_top = supply_top(self.logs, bench) if vin_top is None else vin_top
        self.y0s = np.array([inp.y0 for inp in inputs])
        self.tabs = np.ascontiguousarray(np.concatenate([inp.tab for inp in inputs]))
        self.tab_off = np.cumsum([0] + [inp.tab.shape[0] for inp in inputs]).astype(np.int64)
        self.n_steps = np.array([inp.n_steps for inp in inputs], dtype=np.int64)
        self.kps = np.array([inp.kp for inp in inputs])
        self.ts = np.concatenate([lg.t for lg in self.logs])
        self.qs = np.concatenate([lg.position for lg in self.logs])
        self.s_off = np.cumsum([0] + [lg.t.size for lg in self.logs]).astype(np.int64)

    @property
    def steps(self) -> int:
        """Integration steps of one evaluation on every log."""
        return int(self.n_steps.sum())

    def errors(self, rows: NDArray[np.float64], model: str) -> NDArray[np.float64]:
        """(K, L, 2) MAE and RMS (rad) of each parameter row (K, N_PARAMS) on each log; inf where one diverged."""
        rows = np.ascontiguousarray(np.atleast_2d(rows), dtype=np.float64)
        out = np.empty((rows.shape[0], len(self.logs), 2))
        kn.population_errors(rows, MODEL_IDS[model], DRIVE_IDS[self.bench.drive], self.h, self.y0s, self.tabs,
                             self.tab_off, self.n_steps, self.kps, self.ts, self.qs, self.s_off, out)  # fmt: skip
        return out

    def rows(self, plants: Sequence[BenchPlant]) -> NDArray[np.float64]:
        """The parameter rows of ``plants`` on this set (their stick bands from its largest supply)."""
        return np.array([pack(pl, self.bench, self.h, self.vin_top) for pl in plants])


def simulated_log(log: MeasuredLog, plant: BenchPlant, bench: BenchSpec, *, noise: float = 0.0,
                  seed: int = 0, vin_top: float | None = None) -> MeasuredLog:  # fmt: skip
    """The log as the bench would have measured it with ``plant``: its positions (and speeds) replaced by a replay's.

    The goal, torque enable, supply and sample times stay; the positions are the ODE replay's at the sample
    times, plus seeded Gaussian noise of standard deviation ``noise`` (rad). A log made so from known
    parameters is what a test of an identification fits.

    Args:
        log: the log whose inputs drive the replay.
        plant: the parameters to simulate.
        bench: the bench.
        noise: standard deviation of the position noise, rad (>= 0).
        seed: the noise's seed.
        vin_top: as :func:`replay`.
    """
    import dataclasses

    r = replay(log, plant, bench, vin_top=vin_top)
    q = r.q_samples + (noise * np.random.default_rng(seed).standard_normal(log.t.size) if noise > 0 else 0.0)
    speed = None if log.speed is None else np.interp(log.t, r.t, r.v)
    return dataclasses.replace(log, position=q, speed=speed)
