"""What both engines share around their stepping: the batch, its statistics, its divergence error.

:func:`prepare` checks the options and turns a list of scenarios into one :class:`Batch`: the
common step and horizon (:func:`smc_mujoco.sim.timestep.choose_dt`), the per-plant parameter,
law and gain arrays the kernels take, the initial states, the record stride, the controller's
hold period and the tail window. An engine then only steps it, keeps the per-step statistics
with :func:`accumulate` (inside its kernel) or :func:`accumulate_rows` (over a chunk of recorded
steps), and hands its records to :meth:`Batch.trajectory`.

The statistics of one plant live in a row of :data:`~smc_mujoco.sim.trajectory.STAT_KEYS`
columns. Maxima and minima do not depend on how the steps are chunked, and TV(u) is summed step
by step in order, so a plant gets the same bits alone, in a batch, or with another chunk length.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import NDArray

from smc_mujoco.errors import SimulationError, UsageError, require_choice
from smc_mujoco.servo.params import params_array
from smc_mujoco.servo.scenario import Scenario
from smc_mujoco.sim.budget import Estimate, available_cores, require
from smc_mujoco.sim.timestep import choose_dt
from smc_mujoco.sim.timestep import stick_band as stick_band_rule
from smc_mujoco.sim.trajectory import STAT_KEYS, Trajectory

#: A velocity beyond this (rad/s) is taken as divergence, in both engines.
V_LIMIT = 1e6

# Columns of a statistics row (the order of STAT_KEYS); numba reads them as compile-time constants.
MAX_ABS_E1 = STAT_KEYS.index("max_abs_e1")
MAX_ABS_E2 = STAT_KEYS.index("max_abs_e2")
MAX_ABS_S = STAT_KEYS.index("max_abs_s")
MAX_ABS_U = STAT_KEYS.index("max_abs_u")
MIN_S = STAT_KEYS.index("min_s")
MAX_S = STAT_KEYS.index("max_s")
TAIL_E1 = STAT_KEYS.index("tail_max_abs_e1")
TAIL_E2 = STAT_KEYS.index("tail_max_abs_e2")
TAIL_S = STAT_KEYS.index("tail_max_abs_s")
TAIL_U = STAT_KEYS.index("tail_max_abs_u")
TV_U = STAT_KEYS.index("tv_u")
N_STATS = len(STAT_KEYS)
_TAIL_KEYS = STAT_KEYS[TAIL_E1 : TAIL_U + 1]


@dataclass(frozen=True)
class Batch:
    """A batch of closed loops ready to step: one step, one horizon, one array row per plant.

    Attributes:
        scenarios: (N,) the scenarios, in the order of the result's leading axis.
        friction: the friction mode (checked against the engine's modes).
        dt: integration step, s.
        n_steps: integration steps over the horizon.
        stride: integration steps between recorded samples (>= 1).
        n_rec: recorded samples per plant, ``n_steps // stride + 1``.
        tail_from: start of the tail window of the ``tail_*`` statistics, s.
        tail_step: first step inside the tail window.
        zoh: steps per controller period of a sampled controller (zero-order hold); 0: continuous.
        P: (N, 6) plant parameters [J, Fs, Fc, vs, sigma, TL] (:func:`params_array`).
        laws: (N,) int64 control law ids.
        G: (N, 6) gains [k (N m), gamma (s/rad), lambda (1/s), u_max (N m), Ts_implicit (s), J_n (kg m^2)]:
            the period of an implicit sampled controller (0: explicit or continuous) and the design's nominal
            inertia it predicts with (:func:`smc_mujoco.servo.control.sampled_control`).
        band: (N,) Karnopp stick band half-widths, rad/s (read in karnopp mode only).
        x0: (N,) initial positions, rad.
        v0: (N,) initial velocities, rad/s.
    """

    scenarios: tuple[Scenario, ...]
    friction: str
    dt: float
    n_steps: int
    stride: int
    n_rec: int
    tail_from: float
    tail_step: int
    zoh: int
    P: NDArray[np.float64]
    laws: NDArray[np.int64]
    G: NDArray[np.float64]
    band: NDArray[np.float64]
    x0: NDArray[np.float64]
    v0: NDArray[np.float64]

    @property
    def n_plants(self) -> int:
        """Number of plants N."""
        return len(self.scenarios)

    def part(self, i0: int, i1: int) -> Batch:
        """Plants ``i0 .. i1 - 1`` as a batch of their own (same step, horizon, stride and window)."""
        return dataclasses.replace(
            self, scenarios=self.scenarios[i0:i1], P=self.P[i0:i1].copy(), laws=self.laws[i0:i1].copy(),
            G=self.G[i0:i1].copy(), band=self.band[i0:i1].copy(), x0=self.x0[i0:i1].copy(), v0=self.v0[i0:i1].copy(),
        )  # fmt: skip

    def new_stats(self) -> NDArray[np.float64]:
        """(N, :data:`N_STATS`) statistics before the first sample: the identity of each reduction."""
        st = np.full((self.n_plants, N_STATS), -np.inf)
        st[:, MIN_S] = np.inf
        st[:, TV_U] = 0.0
        return st

    def diverged(self, i: int, step: int, x: float, v: float, *, last_finite: bool) -> SimulationError:
        """The error for plant ``i`` whose state stopped being finite or passed :data:`V_LIMIT` at ``step``.

        Args:
            i: the plant.
            step: the first step whose state is bad.
            x: position, rad: the bad state's, or with ``last_finite`` the state one step before.
            v: velocity, rad/s (as ``x``).
            last_finite: ``x``, ``v`` are the last finite state (at ``step - 1``), not the bad one.
        """
        h = self.dt
        if last_finite:
            state = f"last finite state at t = {(step - 1) * h:.6g} s: x = {x:.6g} rad, v = {v:.6g} rad/s"
        else:
            state = f"x = {x:.6g} rad, v = {v:.6g} rad/s"
        return SimulationError(
            f"{self.scenarios[i].name}: the state diverged at t = {step * h:.6g} s (step {step}, dt = {h:.3g} s), "
            f"{state}; a step that is too long for this plant and gain, or a gain too small to hold the load"
        )

    def trajectory(
        self,
        records: Sequence[NDArray[np.float64]],
        stats: NDArray[np.float64],
        *,
        engine: str,
        wall_s: float,
        reference: tuple[NDArray[np.float64], NDArray[np.float64]],
    ) -> Trajectory:
        """The :class:`Trajectory` of the finished batch.

        Args:
            records: x (rad), v (rad/s), u (N m), friction (N m), each (N, n_rec).
            stats: (N, :data:`N_STATS`) statistics over every step (an empty tail becomes NaN here).
            engine: ``"ode"`` or ``"mujoco"``.
            wall_s: wall-clock time of the stepping, s.
            reference: (x_d, v_d) at the recorded steps, each (n_rec,), as the engine evaluated them.
        """
        out = {key: stats[:, c].copy() for c, key in enumerate(STAT_KEYS)}
        if self.tail_step > self.n_steps:
            for key in _TAIL_KEYS:
                out[key][:] = np.nan
        x, v, u, friction = records
        return Trajectory(
            t=(np.arange(self.n_rec) * self.stride) * self.dt,
            x=x,
            v=v,
            u=u,
            friction=friction,
            lam=self.G[:, 2].copy(),
            stats=out,
            names=tuple(sc.name for sc in self.scenarios),
            engine=engine,
            friction_mode=self.friction,
            dt=self.dt,
            stride=self.stride,
            steps=self.n_steps,
            tail_from=self.tail_from,
            wall_s=wall_s,
            reference=reference,
        )


def prepare(
    scenarios: Scenario | Sequence[Scenario],
    *,
    friction: str,
    modes: Sequence[str],
    dt: float | None,
    duration: float | None,
    stride: int,
    tail_from: float,
    stick_band: float | None,
    engine: str = "ode",
) -> Batch:
    """Check an engine's options and prepare the batch (see :func:`smc_mujoco.sim.ode.simulate`).

    Args:
        scenarios: one scenario or a batch.
        friction: the friction mode, one of ``modes``.
        modes: the friction modes the engine offers.
        dt: step, s; None for the rule of :mod:`smc_mujoco.sim.timestep`.
        duration: horizon, s; None for the scenarios' own.
        stride: record every ``stride``-th step (an integer >= 1).
        tail_from: start of the tail window, s.
        stick_band: Karnopp band half-width, rad/s; None for each plant's own
            (:func:`smc_mujoco.sim.timestep.stick_band`).
        engine: the engine that will run the batch, for its time estimate (:mod:`smc_mujoco.sim.budget`).

    Raises:
        UsageError: an unknown friction mode, a bad stride, step, horizon or stick band, a batch
            that mixes sampled and continuous controllers, or a batch too large for memory or for a day's
            run (:func:`smc_mujoco.sim.budget.require`).
    """
    batch = (scenarios,) if isinstance(scenarios, Scenario) else tuple(scenarios)
    require_choice("friction", friction, modes)
    if not isinstance(stride, (int, np.integer)) or stride < 1:
        raise UsageError(f"stride={stride!r} must be an integer >= 1")
    h, n_steps = choose_dt(batch, dt, duration)
    n_rec = n_steps // stride + 1
    require(Estimate("recording", len(batch), n_steps, n_rec, len(batch), engine, available_cores()))
    zoh = 0
    if any(sc.sample_rate is not None for sc in batch):
        if any(sc.sample_rate is None for sc in batch):
            raise UsageError("a batch mixes sampled and continuous controllers; simulate them separately")
        zoh = round((1.0 / batch[0].sample_rate) / h)  # choose_dt has made the period a whole number of steps
    return Batch(
        scenarios=batch,
        friction=friction,
        dt=h,
        n_steps=n_steps,
        stride=int(stride),
        n_rec=n_rec,
        tail_from=tail_from,
        tail_step=math.ceil(tail_from / h - 1e-9),
        zoh=zoh,
        P=params_array([sc.plant for sc in batch]),
        laws=np.array([sc.law_id for sc in batch], dtype=np.int64),
        G=np.array([[sc.k, sc.gamma, sc.lam, sc.u_max, sc.implicit_period, sc.implicit_J] for sc in batch],
                   dtype=np.float64),  # fmt: skip
        band=stick_band_rule(batch, h, stick_band),
        x0=np.array([sc.x0[0] for sc in batch], dtype=np.float64),
        v0=np.array([sc.x0[1] for sc in batch], dtype=np.float64),
    )


@njit(cache=True, inline="always")
def accumulate(st, e1, e2, s, u, u_prev, tail):
    """Add one step's sample to a plant's statistics row ``st`` (:data:`N_STATS`,).

    ``e1`` (rad), ``e2`` (rad/s), ``s`` (rad/s) and ``u`` (N m) at the step; ``u_prev`` the control
    of the step before (``u`` itself for the first sample); ``tail``: the step is in the tail window.
    """
    a1, a2, as_, au = abs(e1), abs(e2), abs(s), abs(u)
    st[MAX_ABS_E1] = max(st[MAX_ABS_E1], a1)
    st[MAX_ABS_E2] = max(st[MAX_ABS_E2], a2)
    st[MAX_ABS_S] = max(st[MAX_ABS_S], as_)
    st[MAX_ABS_U] = max(st[MAX_ABS_U], au)
    st[MIN_S] = min(st[MIN_S], s)
    st[MAX_S] = max(st[MAX_S], s)
    if tail:
        st[TAIL_E1] = max(st[TAIL_E1], a1)
        st[TAIL_E2] = max(st[TAIL_E2], a2)
        st[TAIL_S] = max(st[TAIL_S], as_)
        st[TAIL_U] = max(st[TAIL_U], au)
    st[TV_U] += abs(u - u_prev)


@njit(cache=True)
def accumulate_rows(stats, u_prev, e1, e2, s, u, n0, tail_step):
    """Add the samples of steps ``n0 .. n0 + c - 1`` of every plant to ``stats``.

    Args:
        stats: (N, N_STATS) statistics, updated in place.
        u_prev: (N,) control of the step before ``n0`` (for ``n0 = 0``: ``u[0]``), updated to ``u[c - 1]``.
        e1, e2, s, u: (c, N) samples, rad, rad/s, rad/s, N m: row j is step ``n0 + j``.
        n0: the first row's step.
        tail_step: first step inside the tail window.
    """
    for i in range(stats.shape[0]):
        st = stats[i]
        up = u_prev[i]
        for j in range(e1.shape[0]):
            accumulate(st, e1[j, i], e2[j, i], s[j, i], u[j, i], up, n0 + j >= tail_step)
            up = u[j, i]
        u_prev[i] = up
