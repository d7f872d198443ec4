"""Counterexamples of a face: where the invariance condition fails, found in floats and proved with arb.

The branch and bound of :mod:`smc_mujoco.theory.certify` proposes a box centre whose float margin is negative;
:func:`check_point` proves it with intervals, and :func:`worst_point` replaces it by the worst point a global
float search (:func:`float_search`, a grid of the face at the box's vertex plants, then Nelder-Mead) finds and
arb confirms, so a replay from it leaves the set clearly. On a piecewise reference the search keeps clear of the
knots (:func:`piece_interior`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from smc_mujoco.theory.intervals import Face, Law, Plants, float_margin, point_margin, upper


@dataclass(frozen=True)
class Counterexample:
    """A point of a face where the condition fails, proved with intervals.

    Attributes:
        e1, e2: the point, rad and rad/s; t: the reference phase, s.
        plant: the plant (a vertex of the box), SI units.
        margin_upper: an upper bound of the margin there, N m (< 0).
    """

    e1: float
    e2: float
    t: float
    plant: dict[str, float]
    margin_upper: float



def box_vertices(plants: Plants, box_names: tuple[str, ...]) -> list[dict[str, float]]:
    """The box's corner plants at the float box's own edges (plants the simulations can run).

    Args:
        plants: the plant box (outward-rounded intervals).
        box_names: the parameters that vary; the others sit at their interval's centre.
    """
    import itertools

    out = []
    for corner in itertools.product((0, 1), repeat=len(box_names)):
        p = {n: 0.5 * (lo + hi) for n, (lo, hi) in plants.bounds.items()}
        for n, c in zip(box_names, corner, strict=True):
            lo, hi = plants.bounds[n]
            p[n] = math.nextafter(hi, -math.inf) if c else math.nextafter(lo, math.inf)
        out.append(p)
    return out


def float_search(face: Face, law: Law, vertices: list[dict[str, float]], *, refine: bool = True):
    """The float pre-screen: the worst ``(margin, e1, t, plant)`` over a grid of the face and the vertices.

    Args:
        face: the face, with its e1 extent and reference enclosure.
        law: the controller.
        vertices: the plants to try (:func:`box_vertices`).
        refine: polish the grid's worst point with Nelder-Mead (inside its piece's guard, :func:`piece_interior`).
    """
    from scipy.optimize import minimize

    u = float(law.torque(face.c, face.approach).mid())
    e1 = np.linspace(face.e1[0], face.e1[1], 41)[:, None]
    t_lo, t_hi = face.t
    knots = face.ref.knots
    if knots:  # a piecewise reference: every piece sampled inside its guard (see _piece_interior)
        pieces = list(zip(knots[:-1], knots[1:], strict=True))
        m = max(3, 4000 // len(pieces) + 1)
        t = np.unique(np.concatenate([np.linspace(*piece_interior(a, b), m) for a, b in pieces if a < b]))[None, :]
    else:
        t = np.linspace(t_lo, t_hi, 4001)[None, :]
    best = (math.inf, 0.0, 0.0, vertices[0])
    for p in vertices:
        m = float_margin(e1, t, face, law, p, u)
        j = int(np.argmin(m))
        if m.flat[j] < best[0]:
            best = (float(m.flat[j]), float(e1[j // t.size, 0]), float(t[0, j % t.size]), p)
    if refine:
        m0, x0, t0, p = best
        lo, hi = face.e1
        if knots:  # the refinement stays in the grid point's piece, inside its guard
            i = min(len(knots) - 2, max(0, int(np.searchsorted(knots, t0, side="right")) - 1))
            t_lo, t_hi = piece_interior(knots[i], knots[i + 1])

        def f(z):
            return float(float_margin(np.clip(z[0], lo, hi), np.clip(z[1], t_lo, t_hi), face, law, p, u))

        r = minimize(f, [x0, t0], method="Nelder-Mead", options={"xatol": 1e-13, "fatol": 1e-12, "maxiter": 800})
        if r.fun < m0:
            best = (float(r.fun), float(np.clip(r.x[0], lo, hi)), float(np.clip(r.x[1], t_lo, t_hi)), p)
    return best


#: The share of a reference piece's length kept clear at each end by the counterexample search.
KNOT_GUARD = 0.01


def piece_interior(a: float, b: float) -> tuple[float, float]:
    """The piece ``[a, b]`` (s) less :data:`KNOT_GUARD` of its length at each end.

    Args:
        a, b: the piece's knots, s (a < b).

    At a knot a_d may jump (a trapezoid's phases, a spline's third derivative): the proof takes each piece on
    its closed interval, so a face may fail at a knot with the left piece's a_d, an instant the engines leave at
    once for the right piece. A counterexample that far inside its piece fails over an interval of times, so
    its replay runs in the failing regime for a share of the piece before the jump and shows the exit.
    """
    g = KNOT_GUARD * (b - a)
    return a + g, b - g


def worst_point(face: Face, law: Law, vertices: list[dict[str, float]], ce: Counterexample) -> Counterexample:
    """The face's worst checked point: the global float search's, where arb confirms it, else ``ce``.

    Args:
        face: the face; law: the controller; vertices: the plants to try.
        ce: the counterexample found so far (a box centre of the branch and bound).

    A replay from the worst point leaves the set clearly; a point just past the threshold may leave it by
    less than a simulation resolves.
    """
    m0, x0, t0, p0 = float_search(face, law, vertices)
    worse = check_point(face, law, x0, t0, p0) if m0 < 0 else None
    return worse if worse is not None and worse.margin_upper < ce.margin_upper else ce


def check_point(face: Face, law: Law, e1: float, t: float, plant: dict[str, float]) -> Counterexample | None:
    """The point as a counterexample when arb proves its margin < 0 (None otherwise).

    Args:
        face: the face; law: the controller.
        e1: the point's e1 on the face, rad; t: the reference phase, s; plant: the plant, SI units.
    """
    m = point_margin(e1, t, plant, face, law)
    hi = upper(m)
    if hi < 0:
        e2 = float(face.c) - law.lam * e1
        return Counterexample(e1=e1, e2=e2, t=t, plant=dict(plant), margin_upper=hi)
    return None
