"""Rigorous enclosures of the invariance margins with ball arithmetic (python-flint's ``arb``).

Everything a proof of :mod:`smc_mujoco.theory.certify` rests on, and what the checker of
:mod:`smc_mujoco.theory.certificate` re-runs: the sets as exact rationals, the plant box with outward
rounded float endpoints, and a lower bound of the torque margin over a box of (position on a face,
reference phase, plant). Every arb operation returns a ball that encloses the true value (outward
rounding, guaranteed enclosures of exp, atan, sin and cos), so a bound read off a ball's lower end is a
bound of the real-number function.

The margin on the face ``s = c`` approached from the side ``side`` (+1 above, -1 below) is the torque
surplus of Eq. 5 / 16, ``m = -side J s'`` with ``s' = (u - F - T_L) / J - a_d + lam e2`` (Eq. 30),
``e2 = c - lam e1`` and the friction F (Eq. 27) at ``v = e2 + v_d``. On such a face u is one number.
The condition ``side s' < 0`` holds on a box when the lower bound of m over it is > 0.

Friction is discontinuous at v = 0, so a box is cut into three pieces: v > 0 (Eq. 27's branch
``F+ = Fc + (Fs - Fc) w + sigma v``, w = exp(-(v/vs)^2), which extends smoothly to v <= 0), v < 0
(``F- = -(Fc + (Fs - Fc) w) + sigma v``) and v = 0, where F takes the values the convention allows:
``"eq27"``, F(0) = 0 (Eq. 27 with sgn(0) = 0, the engines' law), or ``"stick"``, any F in [-Fs, Fs]
(Karnopp's stick interval, which is also the Filippov set of the one-sided limits +-Fs). A piece enters
the bound only when v can take its sign in the box; each piece is bounded over the whole box (a
superset of where it applies), so the bound of the box is the smallest of its pieces' bounds.

Plant parameters: m is affine in (Fs, Fc, sigma, T_L, J) with coefficients whose sign is fixed on each
piece (``w > 0``, ``1 - w >= 0``, ``sgn(v)`` known) except J's, ``a_d - lam e2``. The smallest m over the
box is then taken at the endpoint the sign picks (a monotonicity argument: exact, not sampled); J stays
an interval where its coefficient's enclosure straddles 0, and vs stays an interval whenever the box
lets it vary. The bound of a piece is the better of the natural interval extension and the mean-value
form ``m(centre) + grad m(box) . (box - centre)`` (gradient enclosed over the whole box).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from fractions import Fraction
from typing import NamedTuple

import numpy as np
from flint import arb, ctx, fmpq
from numpy.typing import NDArray

from smc_mujoco.servo.references import PaperReference
from smc_mujoco.theory.enclosures import RefEnclosure, enclosure_of

#: Eq. 29's enclosure, the default reference of a face.
PAPER_ENCLOSURE: RefEnclosure = enclosure_of(PaperReference())

#: Working precision of every enclosure, bits (products of doubles are exact up to 106 bits).
PREC = 128

#: Conventions for the friction at v = 0 (see the module docstring).
CONVENTIONS: dict[str, str] = {
    "eq27": "F(0) = 0 (Eq. 27 with sgn(0) = 0)",
    "stick": "F(0) in [-Fs, Fs] (Karnopp's stick interval, the Filippov set of the one-sided limits)",
}

PARAM_ORDER: tuple[str, ...] = ("J", "Fs", "Fc", "vs", "sigma", "TL")


@contextmanager
def precision(bits: int = PREC) -> Iterator[None]:
    """Run a block at ``bits`` of working precision and restore the previous one."""
    old = ctx.prec
    ctx.prec = bits
    try:
        yield
    finally:
        ctx.prec = old


def _exact(x: arb) -> Fraction:
    """The exact value of an arb whose radius is zero (a dyadic number)."""
    m, e = x.man_exp()
    return Fraction(int(m)) * (Fraction(2) ** int(e))


def _float(q: Fraction) -> float:
    try:
        return float(q)
    except OverflowError:
        return math.inf if q > 0 else -math.inf


def down(q: Fraction) -> float:
    """The largest float <= q."""
    f = _float(q)
    return f if math.isinf(f) or Fraction(f) <= q else math.nextafter(f, -math.inf)


def up(q: Fraction) -> float:
    """The smallest float >= q."""
    f = _float(q)
    return f if math.isinf(f) or Fraction(f) >= q else math.nextafter(f, math.inf)


def lower(x: arb) -> float:
    """A float <= every point of the ball ``x`` (-inf for a ball that is not finite).

    ``fl(mid) - fl(rad)`` carries at most three roundings of size ulp(max(|mid|, rad)); eight such ulps
    are taken off, so the result is below the ball's lower end.
    """
    if not x.is_finite():
        return -math.inf
    m, r = float(x.mid()), float(x.rad())
    return (m - r) - 8.0 * math.ulp(max(abs(m), r))


def upper(x: arb) -> float:
    """A float >= every point of the ball ``x`` (+inf for a ball that is not finite)."""
    if not x.is_finite():
        return math.inf
    m, r = float(x.mid()), float(x.rad())
    return (m + r) + 8.0 * math.ulp(max(abs(m), r))


def square(x: arb) -> arb:
    """A ball containing x^2 for every x in the ball (midpoint-radius products lose the sign of a square)."""
    lo, hi = x.lower(), x.upper()
    l2, h2 = lo * lo, hi * hi
    if lo > 0 or hi < 0:
        return l2.union(h2)
    return arb(0).union(l2).union(h2)


def ball(lo: float, hi: float) -> arb:
    """A ball containing the float interval [lo, hi]."""
    return arb(lo) if lo == hi else arb(lo).union(arb(hi))


def rational(q: Fraction) -> arb:
    """A ball containing the rational q (exact when q is dyadic)."""
    return arb(fmpq(q.numerator, q.denominator))


def mag(x: arb) -> float:
    """A float >= every |point| of the ball ``x``."""
    return max(abs(lower(x)), abs(upper(x)))


# ------------------------------------------------------------------ the data of one proof


@dataclass(frozen=True)
class Plants:
    """The uncertainty box as float intervals, each one rounded outward so that it contains the real box.

    Attributes:
        bounds: ``{name: (lo, hi)}`` for J (kg m^2), Fs, Fc (N m), vs (rad/s), sigma (N m s/rad), T_L (N m).
    """

    bounds: dict[str, tuple[float, float]]

    def interval(self, name: str) -> arb:
        """The ball of parameter ``name``."""
        lo, hi = self.bounds[name]
        return ball(lo, hi)

    def end(self, name: str, low: bool) -> arb:
        """The lower (``low``) or upper end of parameter ``name``, a thin ball."""
        return arb(self.bounds[name][0 if low else 1])


@dataclass(frozen=True)
class Law:
    """The controller on one face: the torque there is a single number.

    Attributes:
        law: "sgn", "atan", "sat" or "tanh" (Eq. 3, 14 and the smooth variants).
        k: gain, N m.
        gamma: slope of the smooth laws, s/rad.
        lam: slope of s = e2 + lam e1, 1/s.
        u_max: actuator limit, N m (inf: none).
    """

    law: str
    k: float
    gamma: float
    lam: float
    u_max: float = math.inf

    def torque(self, c: Fraction, approach: int) -> arb:
        """u on s = c, N m; at c = 0 the one-sided limit from the side ``approach`` (sgn's jump)."""
        if c == 0:
            shape = arb(approach) if self.law == "sgn" else arb(0)
        elif self.law == "sgn":
            shape = arb(1 if c > 0 else -1)
        else:
            x = arb(self.gamma) * rational(c)
            if self.law == "atan":
                shape = 2 * x.atan() / arb.pi()  # Eq. 13
            elif self.law == "tanh":
                shape = x.tanh()
            else:
                shape = _clip(x, arb(1))
        u = -arb(self.k) * shape
        return _clip(u, arb(self.u_max)) if math.isfinite(self.u_max) else u


def _clip(x: arb, limit: arb) -> arb:
    """x clipped to [-limit, limit] (a ball; the hull where x straddles a limit)."""
    if x >= limit:
        return limit
    if x <= -limit:
        return -limit
    if x <= limit and x >= -limit:
        return x
    return x.union(limit if x > 0 else -limit)


@dataclass(frozen=True)
class Face:
    """One face s = c of a set, approached from ``side``; the condition is ``side s' < 0`` there.

    Attributes:
        name: e.g. ``"s = +0.02182"`` or ``"s = 0 (reached from inside)"``.
        c: the face's level of s, exact, rad/s.
        side: +1 or -1 (the side of the face on which the condition is taken).
        approach: the side from which u is taken at c = 0 (the sgn law's jump); equals ``side`` elsewhere.
        e1: the face's extent in e1, floats rounded outward, rad.
        c_hi: for a band ``c <= s <= c_hi`` instead of a face (a sampled controller's drift), rad/s.
        u_at: the level of s whose torque acts (held by a zero-order hold); None: u at s = c.
        t: the phases of the reference the face is proved over, s (the reference's domain).
        ref: the reference's enclosures (:mod:`smc_mujoco.theory.enclosures`); Eq. 29 by default. Not compared:
            a certificate binds the reference by its record.
    """

    name: str
    c: Fraction
    side: int
    approach: int
    e1: tuple[float, float]
    c_hi: Fraction | None = None
    u_at: Fraction | None = None
    t: tuple[float, float] = (0.0, 1.0)
    ref: RefEnclosure = field(default=PAPER_ENCLOSURE, compare=False, repr=False)

    def level(self) -> arb:
        """The ball of s on the face (or the band)."""
        if self.c_hi is None:
            return rational(self.c)
        return rational(self.c).union(rational(self.c_hi))


# ------------------------------------------------------------------ the margin on a box


def _plant_ends(piece: str, a4: arb, side: int, plants: Plants) -> dict[str, arb]:
    """The end of each parameter that makes m smallest on ``piece`` (its coefficient's sign times ``side``).

    ``a4 = a_d - lam e2`` over the box is J's coefficient; J stays the whole interval where it straddles 0.
    """
    low = side > 0  # on the side +1 face m grows with T_L, and on piece "+" with Fs, Fc and sigma
    ends = {"TL": plants.end("TL", low), "vs": plants.interval("vs")}
    if a4 >= 0:
        ends["J"] = plants.end("J", low)
    elif a4 <= 0:
        ends["J"] = plants.end("J", not low)
    else:
        ends["J"] = plants.interval("J")
    plus = piece == "+"
    for name in ("Fs", "Fc", "sigma"):
        ends[name] = plants.end(name, low if plus else not low)
    return ends


class _Where(NamedTuple):
    """What a margin is taken on: the face, the law, the friction convention at v = 0 and the law's torque there."""

    face: Face
    law: Law
    convention: str
    u: arb


def _piece(piece: str, e1: arb, t: arb, at: _Where, th: dict[str, arb], grad: bool):
    """m and (if ``grad``) its partial derivatives on one piece at balls e1 and t, for the plant ``th``."""
    face, law, convention, u = at
    lam = arb(law.lam)
    sd = face.side
    vd, ad, jd = face.ref.balls(t)
    e2 = face.level() - lam * e1
    if piece == "0":
        F = arb(0) if convention == "eq27" else -sd * th["Fs_hi"]
        dF = arb(0)
    else:
        vs = th["vs"]
        v = e2 + vd
        r = v / vs
        w = (-square(r)).exp()
        sgn = 1 if piece == "+" else -1
        F = sgn * (th["Fc"] + (th["Fs"] - th["Fc"]) * w) + th["sigma"] * v  # Eq. 27 on one side of v = 0
        dF = sgn * (th["Fs"] - th["Fc"]) * (-2 * r / vs) * w + th["sigma"]
    m = sd * (-u + F + th["TL"] + th["J"] * (ad - lam * e2))
    if not grad:
        return m, None, None
    dm_de1 = sd * (th["J"] * lam * lam - lam * dF)
    dm_dt = sd * (dF * ad + th["J"] * jd)
    return m, dm_de1, dm_dt


def velocity_range(e1: arb, t: arb, face: Face, law: Law) -> arb:
    """The ball of ``v = c - lam e1 + v_d(t)`` over the box."""
    vd, _, _ = face.ref.balls(t)
    return face.level() - arb(law.lam) * e1 + vd


@dataclass(frozen=True)
class BoxBound:
    """The proven lower bound of the margin over one box, and what splitting it would gain.

    Attributes:
        bound: a float <= m at every point of the box, every plant and every friction value the
            convention allows there, N m.
        piece: the piece ("+", "-", "0") that gave the bound.
        spread_e1, spread_t: |dm/de1| x width and |dm/dt| x width over the box, N m (where to split).
    """

    bound: float
    piece: str
    spread_e1: float
    spread_t: float


def box_bound(
    e1: tuple[float, float], t: tuple[float, float], face: Face, law: Law, plants: Plants, convention: str
) -> BoxBound:
    """The lower bound of the margin over ``e1 x t`` (floats, rad and s) for every plant of the box."""
    with precision():
        E, T = ball(*e1), ball(*t)
        u = law.torque(face.c if face.u_at is None else face.u_at, face.approach)
        v = velocity_range(E, T, face, law)
        pieces = [p for p, present in (("+", upper(v) > 0), ("-", lower(v) < 0), ("0", v.contains(0))) if present]
        ec = arb(0.5 * (e1[0] + e1[1])) if e1[0] != e1[1] else arb(e1[0])
        tc = arb(0.5 * (t[0] + t[1])) if t[0] != t[1] else arb(t[0])
        best = (math.inf, "+", 0.0, 0.0)
        _, ad, _ = face.ref.balls(T)
        a4 = ad - arb(law.lam) * (face.level() - arb(law.lam) * E)
        at = _Where(face, law, convention, u)
        for piece in pieces:
            th = _plant_ends(piece, a4, face.side, plants)
            th["Fs_hi"] = plants.end("Fs", False)
            m, g1, gt = _piece(piece, E, T, at, th, True)
            mc, _, _ = _piece(piece, ec, tc, at, th, False)
            mvf = mc + g1 * (E - ec) + gt * (T - tc)
            lo = max(lower(m), lower(mvf))
            if lo < best[0]:
                best = (lo, piece, mag(g1) * (e1[1] - e1[0]), mag(gt) * (t[1] - t[0]))
        return BoxBound(*best)


def point_margin(e1: float, t: float, plant: dict[str, float], face: Face, law: Law) -> arb:
    """The margin at one point, phase and plant, as a ball; Eq. 27 exactly (the sign of v must be proven).

    Returns:
        the ball of m; NaN-wide (not finite) when v's sign is not decided at this precision.
    """
    with precision():
        E, T = arb(e1), arb(t)
        v = velocity_range(E, T, face, law)
        if not (v > 0 or v < 0):
            return arb("nan")
        u = law.torque(face.c, face.approach)
        th = {n: arb(plant[n]) for n in PARAM_ORDER}
        m, _, _ = _piece("+" if v > 0 else "-", E, T, _Where(face, law, "eq27", u), th, False)
        return m


# ------------------------------------------------------------------ the float pre-screen


def float_margin(
    e1: NDArray[np.float64], t: NDArray[np.float64], face: Face, law: Law, plant: dict[str, float], u: float
) -> NDArray[np.float64]:
    """The margin in floats (Eq. 27 with sgn(0) = 0) at broadcast points e1, t for one plant, N m.

    Only orders work and proposes counterexamples; it proves nothing.
    """
    from smc_mujoco.servo.friction import stribeck

    vd, ad = face.ref.floats(np.asarray(t, dtype=np.float64))  # the engines' own reference
    e2 = float(face.c) - law.lam * e1
    v = e2 + vd
    F = stribeck(v, plant["Fs"], plant["Fc"], plant["vs"], plant["sigma"])  # Eq. 27, sgn(0) = 0
    return face.side * (-u + F + plant["TL"] + plant["J"] * (ad - law.lam * e2))
