"""The result of a simulation, shared by both engines.

A :class:`Trajectory` holds a batch of ``n_plants`` closed-loop runs on one time grid:
arrays have shape ``(n_plants, n_samples)``, the time axis ``(n_samples,)``. Besides the
recorded samples it carries per-step statistics (``stats``) that the engine accumulated at
every integration step, so maxima and TV(u) stay exact when the recording is decimated.
"""

from __future__ import annotations

from dataclasses import InitVar, dataclass, field

import numpy as np
from numpy.typing import NDArray

from smc_mujoco.servo.reference import reference_grid

#: Keys of :attr:`Trajectory.stats`, each an (n_plants,) array.
STAT_KEYS: tuple[str, ...] = (
    "max_abs_e1",
    "max_abs_e2",
    "max_abs_s",
    "max_abs_u",
    "min_s",
    "max_s",
    "tail_max_abs_e1",
    "tail_max_abs_e2",
    "tail_max_abs_s",
    "tail_max_abs_u",
    "tv_u",
)


@dataclass(frozen=True)
class Trajectory:
    """Closed-loop signals of a batch of plants.

    Attributes:
        t: (n,) sample times, s.
        x, v: (N, n) joint position (rad) and velocity (rad/s).
        u: (N, n) control torque at the sampled state (the held value under a sampled controller), N m.
        friction: (N, n) friction torque at the sampled state, N m.
        lam: (N,) slope lambda of each plant's switching function, 1/s.
        xd, vd: (n,) reference position and velocity (Eq. 29).
        e1, e2, s: (N, n) errors x - x_d, v - v_d and s = e2 + lambda e1.
        stats: per-step statistics (see :data:`STAT_KEYS`), each (N,), over every integration step.
        names: (N,) scenario name of each plant.
        engine: ``"ode"`` or ``"mujoco"``.
        friction_mode: see :data:`smc_mujoco.servo.names.FRICTION_MODES`.
        dt: integration step, s.
        stride: integration steps between recorded samples.
        steps: integration steps taken.
        tail_from: start of the "tail" window of the ``tail_*`` statistics, s.
        wall_s: wall-clock time of the simulation, s.
        reference: (x_d, v_d) at ``t``, each (n,), if the engine has them already (they must be
            :func:`smc_mujoco.servo.reference.reference` at ``t``, bit for bit); None: computed here.
    """

    t: NDArray[np.float64]
    x: NDArray[np.float64]
    v: NDArray[np.float64]
    u: NDArray[np.float64]
    friction: NDArray[np.float64]
    lam: NDArray[np.float64]
    stats: dict[str, NDArray[np.float64]]
    names: tuple[str, ...]
    engine: str
    friction_mode: str
    dt: float
    stride: int
    steps: int
    tail_from: float
    wall_s: float = 0.0
    reference: InitVar[tuple[NDArray[np.float64], NDArray[np.float64]] | None] = None
    xd: NDArray[np.float64] = field(init=False)
    vd: NDArray[np.float64] = field(init=False)
    e1: NDArray[np.float64] = field(init=False)
    e2: NDArray[np.float64] = field(init=False)
    s: NDArray[np.float64] = field(init=False)

    def __post_init__(self, reference: tuple[NDArray[np.float64], NDArray[np.float64]] | None) -> None:
        if reference is None:
            xd, vd = reference_grid(np.asarray(self.t, dtype=np.float64))
        else:
            xd, vd = reference
        e1 = self.x - xd[None, :]
        e2 = self.v - vd[None, :]
        object.__setattr__(self, "xd", xd)
        object.__setattr__(self, "vd", vd)
        object.__setattr__(self, "e1", e1)
        object.__setattr__(self, "e2", e2)
        object.__setattr__(self, "s", e2 + self.lam[:, None] * e1)

    @property
    def n_plants(self) -> int:
        """Number of plants in the batch."""
        return int(self.x.shape[0])

    @property
    def duration(self) -> float:
        """Simulated time, s."""
        return float(self.steps * self.dt)

    def plant(self, i: int) -> Trajectory:
        """The ``i``-th plant as a batch of one."""
        sl = slice(i, i + 1)
        return Trajectory(
            t=self.t,
            x=self.x[sl],
            v=self.v[sl],
            u=self.u[sl],
            friction=self.friction[sl],
            lam=self.lam[sl],
            stats={k: a[sl] for k, a in self.stats.items()},
            names=(self.names[i],),
            engine=self.engine,
            friction_mode=self.friction_mode,
            dt=self.dt,
            stride=self.stride,
            steps=self.steps,
            tail_from=self.tail_from,
            wall_s=self.wall_s,
            reference=(self.xd, self.vd),
        )


def stats_from_samples(
    t: NDArray[np.float64],
    e1: NDArray[np.float64],
    e2: NDArray[np.float64],
    s: NDArray[np.float64],
    u: NDArray[np.float64],
    *,
    tail_from: float,
) -> dict[str, NDArray[np.float64]]:
    """Per-plant :data:`STAT_KEYS` from (N, n) samples of every step (an engine that records all).

    The tail window is ``t >= tail_from``; an empty tail gives NaN there.
    """
    tail = t >= tail_from - 1e-12

    def tmax(a: NDArray[np.float64]) -> NDArray[np.float64]:
        if not tail.any():
            return np.full(a.shape[0], np.nan)
        return np.abs(a[:, tail]).max(axis=1)

    return {
        "max_abs_e1": np.abs(e1).max(axis=1),
        "max_abs_e2": np.abs(e2).max(axis=1),
        "max_abs_s": np.abs(s).max(axis=1),
        "max_abs_u": np.abs(u).max(axis=1),
        "min_s": s.min(axis=1),
        "max_s": s.max(axis=1),
        "tail_max_abs_e1": tmax(e1),
        "tail_max_abs_e2": tmax(e2),
        "tail_max_abs_s": tmax(s),
        "tail_max_abs_u": tmax(u),
        "tv_u": np.abs(np.diff(u, axis=1)).sum(axis=1),
    }
