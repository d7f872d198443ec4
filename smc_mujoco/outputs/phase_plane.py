"""The error phase plane as every output draws it: scaled coordinates, the sets' polygons, a frame, ticks.

Recordings and figures show the plane in the scaled coordinates ``(lambda e1, e2)``, both in rad/s:
there the switching line s = e2 + lambda e1 = 0 (Eq. 3 / 30) is the diagonal ``Y = -X`` and each set,
a box in (e1, s), is a parallelogram that a 1:1 view shows undistorted. This module turns the
sets of :mod:`smc_mujoco.theory.sets` and the runs' errors into those coordinates and frames them
on a 1-2-5 grid; the drawing (rerun entities, matplotlib axes) is left to the callers.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from smc_mujoco.errors import UsageError
from smc_mujoco.sim.trajectory import Trajectory
from smc_mujoco.theory.sets import ErrorSet

#: Points per edge of a set's boundary polygon (the edges are straight: 1 gives the bare corners).
BOUNDARY_POINTS = 1


def boundary(st: ErrorSet, n: int = BOUNDARY_POINTS, *, e1_extent: float | None = None) -> NDArray[np.float64]:
    """Closed polygon of a set's boundary in (e1, e2): ``n`` points per edge, the first point repeated last.

    Args:
        st: the set.
        n: points per edge (>= 1).
        e1_extent: half-width in e1 to clip to, rad; default the set's own (see
            :meth:`~smc_mujoco.theory.sets.ErrorSet.e1_limit`: Gamma, a strip, needs one).

    Returns:
        (4 n + 1, 2) array of (e1 rad, e2 rad/s).
    """
    if not isinstance(n, (int, np.integer)) or n < 1:
        raise UsageError(f"n={n!r} must be an integer >= 1 (points per edge)")
    c = st.corners(e1_extent=e1_extent)
    f = np.arange(n)[:, None] / n
    edges = [c[i] + f * (c[(i + 1) % 4] - c[i]) for i in range(4)]
    return np.vstack([*edges, c[:1]])


def scaled(e1: NDArray[np.float64], e2: NDArray[np.float64], lam: float) -> NDArray[np.float64]:
    """The scaled coordinates (lambda e1, e2).

    Args:
        e1: (n,) position errors, rad.
        e2: (n,) velocity errors, rad/s.
        lam: slope lambda of s, 1/s.

    Returns:
        (n, 2) array, rad/s.
    """
    return np.stack([lam * np.asarray(e1, dtype=np.float64), np.asarray(e2, dtype=np.float64)], axis=1)


def nice_step(span: float, target: int = 8) -> float:
    """A 1-2-5 step giving about ``target`` ticks over ``span``.

    Args:
        span: the extent to cover (> 0), in the unit of the step.
        target: the number of steps wanted.
    """
    raw = span / max(target, 1)
    mag = 10.0 ** math.floor(math.log10(raw))
    for m in (1.0, 2.0, 5.0, 10.0):
        if raw <= m * mag:
            return m * mag
    return 10.0 * mag


@dataclass(frozen=True)
class PhaseFrame:
    """The drawn extent of the phase plane in scaled coordinates (lambda e1, e2), on grid lines.

    Attributes:
        x0, x1: extent of lambda e1, rad/s.
        y0, y1: extent of e2, rad/s.
        step: grid and tick step on both axes, rad/s.
    """

    x0: float
    x1: float
    y0: float
    y1: float
    step: float

    def ticks(self, lo: float, hi: float) -> NDArray[np.float64]:
        """Multiples of ``step`` in [lo, hi] (both rad/s): the grid lines and ticks of one axis."""
        k0, k1 = math.ceil(lo / self.step - 1e-9), math.floor(hi / self.step + 1e-9)
        return np.arange(k0, k1 + 1) * self.step

    def switching_line(self) -> NDArray[np.float64]:
        """The ends of s = 0, i.e. ``Y = -X``, clipped to the frame: (2, 2)."""
        lo_x, hi_x = max(self.x0, -self.y1), min(self.x1, -self.y0)
        return np.array([[lo_x, -lo_x], [hi_x, -hi_x]])


def phase_frame(points: Sequence[NDArray[np.float64]]) -> PhaseFrame:
    """A frame around ``points``: half a 1-2-5 step of margin, snapped outwards to the grid so that the
    frame ends on grid lines.

    Args:
        points: (M_i, 2) arrays in scaled coordinates, rad/s (non-finite rows are ignored).
    """
    finite = [p[np.all(np.isfinite(p), axis=1)] for p in points if len(p)]
    allp = np.concatenate(finite) if finite else np.zeros((1, 2))
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    span = float(max(hi[0] - lo[0], hi[1] - lo[1], 1e-9))
    step = nice_step(span)
    pad = 0.5 * step
    x0, y0 = (np.floor((lo - pad) / step) * step).tolist()
    x1, y1 = (np.ceil((hi + pad) / step) * step).tolist()
    return PhaseFrame(x0, x1, y0, y1, step)


def tick_text(v: float, step: float) -> str:
    """A tick label with as many decimals as the 1-2-5 ``step`` needs (one significant digit).

    Args:
        v: the tick's value.
        step: the grid step the ticks are multiples of.
    """
    if abs(v) < 1e-9 * step:
        return "0"
    if 1e-3 <= step and abs(v) < 1e4:
        return f"{v:.{max(0, -math.floor(math.log10(step)))}f}"
    return f"{v:.2g}"


@dataclass(frozen=True)
class PhaseGeometry:
    """What the phase plane shows, in scaled coordinates (lambda e1, e2), rad/s.

    Attributes:
        lam: the lambda of the scaling, 1/s.
        paths: one (n_i, 2) array per run, every recorded sample.
        sets: ``(set, (4 BOUNDARY_POINTS + 1, 2) closed polygon)`` per set; Gamma clipped to its
            drawing extent.
        frame: the drawn extent and grid step around the sets and the whole paths.
    """

    lam: float
    paths: tuple[NDArray[np.float64], ...]
    sets: tuple[tuple[ErrorSet, NDArray[np.float64]], ...]
    frame: PhaseFrame


def phase_geometry(lam: float, sets: Sequence[ErrorSet], trajs: Sequence[Trajectory]) -> PhaseGeometry:
    """Scale the runs' errors and the sets to (lambda e1, e2) and frame them.

    Args:
        lam: slope lambda of s, 1/s (the scenario's).
        sets: the sets to draw (:func:`smc_mujoco.theory.sets.sets_for`).
        trajs: single-plant trajectories (plant 0 of each is used).
    """
    paths = tuple(scaled(tr.e1[0], tr.e2[0], lam) for tr in trajs)
    polys = tuple((st, scaled(*boundary(st).T, lam)) for st in sets)
    return PhaseGeometry(lam, paths, polys, phase_frame([p for _, p in polys] + list(paths)))
