"""The paper's invariant sets in the (e1, e2) error plane: Theta (Eq. 11), Gamma (Eq. 17),
Δδ (Eq. 15 / 25) and Omega (Eq. 34).

Every one of them is a box in the coordinates ``(e1, s)`` with ``s = e2 + lambda e1`` (Eq. 3 / 30):
an interval of e1 (unbounded for Gamma) times an interval of s, each face open or closed as the
paper prints it. In the (e1, e2) plane that box is a parallelogram. Only the switching function
ties the sets to the servo, so they apply unchanged to any plant of the form of Eq. 2.

Conventions, shared by every method:

* :meth:`ErrorSet.contains` is the set exactly as printed: a strict inequality (``|e1| < pi/3600``)
  excludes its face, a non-strict one (``|s| <= pi/144``) includes it. No tolerance.
* :meth:`ErrorSet.margin` is signed and dimensionless: for each coordinate (e1 and s), the distance to
  the nearest face divided by the set's half-width along that coordinate; the smallest over the
  coordinates. It is 1 at the centre, 0 on the boundary, negative outside (-0.1: outside by 10 % of
  the half-width).
* A verdict over a simulated trajectory (:mod:`smc_mujoco.sim.verdicts`, :meth:`ErrorSet.stats_margin`) is
  taken on the set's *closure* with the relative tolerance :data:`EXIT_TOL`: open or closed faces are below what a
  floating-point simulation resolves, and A-edge-pos, B-2 and B-3 start exactly on an open face. Such a
  start is reported, not hidden (``start_margin``, ``starts_on_boundary``, ``strict_after_start``).

:func:`case_sets` builds a case's design and sets once; :func:`sets_for` and :func:`start_set` read it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

from smc_mujoco.errors import UsageError, require_positive
from smc_mujoco.servo.params import UncertaintyBox
from smc_mujoco.servo.scenario import Scenario
from smc_mujoco.theory.design import Design, case_design, theta_bounds

#: Relative tolerance of trajectory verdicts: a state counts as having left a set when its margin is
#: below ``-EXIT_TOL`` (a fraction of the half-width; 1e-9 of pi/3600 rad is ~1e-12 rad, far above
#: rounding of e1 = x - x_d and far below any physical excursion).
EXIT_TOL = 1e-9

_SYMBOLS = {"Theta": "Θ", "Gamma": "Γ", "Delta": "Δδ", "Omega": "Ω"}


def _pretty(x: float) -> str:
    """``x`` as a short multiple of pi (``π/3600``, ``2π/144``) when it is one, else ``%.4g``."""
    if x == 0:
        return "0"
    if not math.isfinite(x) or not 1e-12 < abs(x) < 1e12:  # no short multiple of pi (and no overflow finding one)
        return f"{x:.4g}"
    frac = Fraction(abs(x) / math.pi).limit_denominator(10000)
    sign = "-" if x < 0 else ""
    if frac.numerator and abs(frac.numerator * math.pi / frac.denominator - abs(x)) <= 1e-12 * abs(x):
        num = "" if frac.numerator == 1 else str(frac.numerator)
        den = "" if frac.denominator == 1 else f"/{frac.denominator}"
        if frac.numerator < 100:
            return f"{sign}{num}π{den}"
    return f"{x:.4g}"


@dataclass(frozen=True)
class ErrorSet:
    """One of the paper's sets: ``{|e1| (<|<=) e1_max, s_lo (<|<=) s (<|<=) s_hi}`` with s = e2 + lam e1.

    Attributes:
        name: "Theta", "Gamma", "Delta" or "Omega".
        label: the set as a formula, e.g. ``"Δδ = {|e1| < π/3600, |s| ≤ π/144}"``.
        equation: where the paper defines it, e.g. ``"Eq. 15 / 25"``.
        lam: slope lambda of the switching function, 1/s.
        e1_max: half-width in e1, rad (``inf`` for Gamma).
        s_lo, s_hi: the interval of s, rad/s (``s_lo <= s_hi``).
        e1_strict: True for ``|e1| < e1_max``, False for ``|e1| <= e1_max``.
        s_lo_strict, s_hi_strict: whether the faces ``s = s_lo`` and ``s = s_hi`` are excluded.
        e1_extent: half-width in e1 to which :meth:`corners` clips an unbounded set, rad.
        e2_max_eq12: Theta only: Eq. 12's printed bound ``max(|e2(0)|, |s(0)|)``, rad/s (NaN otherwise).
    """

    name: str
    label: str
    equation: str
    lam: float
    e1_max: float
    s_lo: float
    s_hi: float
    e1_strict: bool
    s_lo_strict: bool
    s_hi_strict: bool
    e1_extent: float = math.nan
    e2_max_eq12: float = math.nan

    # ---------------------------------------------------------------- geometry
    @property
    def bounded(self) -> bool:
        """Whether the set is bounded in e1 (all but Gamma)."""
        return math.isfinite(self.e1_max)

    @property
    def s_half(self) -> float:
        """Half-width used to normalise s-margins, rad/s: the s-interval's; for a degenerate interval
        (Theta from an e(0) on s = 0) ``lam e1_max`` instead, and 1 rad/s if that is zero too (e(0) = 0)."""
        hw = 0.5 * (self.s_hi - self.s_lo)
        if hw > 0:
            return hw
        alt = self.lam * self.e1_max
        return alt if (math.isfinite(alt) and alt > 0) else 1.0

    @property
    def e1_half(self) -> float:
        """Half-width used to normalise e1-margins, rad (``e1_max``; ``1/lam`` rad if it is 0)."""
        return self.e1_max if self.e1_max > 0 else 1.0 / self.lam

    @property
    def e2_max(self) -> float:
        """Largest |e2| = |s - lam e1| over the set (the parallelogram's corner), rad/s; inf for Gamma."""
        return max(abs(self.s_lo), abs(self.s_hi)) + self.lam * self.e1_max

    def s_of(self, e1: ArrayLike, e2: ArrayLike) -> NDArray[np.float64]:
        """Switching function s = e2 + lam e1 (Eq. 3 / 30) with this set's lambda, rad/s."""
        return np.asarray(e2, dtype=np.float64) + self.lam * np.asarray(e1, dtype=np.float64)

    # ---------------------------------------------------------------- membership
    def face_margins(self, e1: ArrayLike, e2: ArrayLike) -> dict[str, NDArray[np.float64]]:
        """Signed distance to each face, normalised as in :meth:`margin` (> 0: on the inner side).

        Keys: ``"e1"`` (the pair of faces |e1| = e1_max, absent for Gamma), ``"s_hi"`` (s = s_hi),
        ``"s_lo"`` (s = s_lo). Arrays broadcast like ``e1`` and ``e2``.
        """
        e1a = np.asarray(e1, dtype=np.float64)
        s = self.s_of(e1, e2)
        out: dict[str, NDArray[np.float64]] = {}
        if self.bounded:
            out["e1"] = (self.e1_max - np.abs(e1a)) / self.e1_half
        out["s_hi"] = (self.s_hi - s) / self.s_half
        out["s_lo"] = (s - self.s_lo) / self.s_half
        return out

    def margin(self, e1: ArrayLike, e2: ArrayLike) -> NDArray[np.float64]:
        """Signed, dimensionless margin: > 0 inside, 0 on the boundary, < 0 outside.

        For e1 and for s, the distance to the nearest face over the half-width along that coordinate
        (``(e1_max - |e1|) / e1_max`` for a symmetric e1-interval); the smaller of the two.

        Args:
            e1: position error, rad (any shape).
            e2: velocity error, rad/s (broadcast with ``e1``).
        """
        faces = self.face_margins(e1, e2)
        return np.minimum.reduce(list(faces.values()))

    def contains(self, e1: ArrayLike, e2: ArrayLike) -> NDArray[np.bool_]:
        """Membership exactly as printed: strict faces excluded, closed faces included, no tolerance."""
        e1a = np.asarray(e1, dtype=np.float64)
        s = self.s_of(e1, e2)
        a = np.abs(e1a)
        ok = (a < self.e1_max) if self.e1_strict else (a <= self.e1_max)
        ok = ok & ((s > self.s_lo) if self.s_lo_strict else (s >= self.s_lo))
        ok = ok & ((s < self.s_hi) if self.s_hi_strict else (s <= self.s_hi))
        return np.asarray(ok, dtype=bool)

    def in_closure(self, e1: ArrayLike, e2: ArrayLike, *, tol: float = EXIT_TOL) -> NDArray[np.bool_]:
        """Membership of the closure, widened by ``tol`` (relative, see :meth:`margin`)."""
        return self.margin(e1, e2) >= -tol

    # ---------------------------------------------------------------- per-step stats
    def stats_margin(self, stats: dict[str, NDArray[np.float64]]) -> NDArray[np.float64]:
        """Exact smallest margin over every integration step, from a trajectory's per-step stats.

        The set is a box in (e1, s), so the worst step is bounded by ``max_abs_e1``, ``min_s`` and
        ``max_s``; the engines accumulate them at every step (the initial state included). Exact when
        the engine's lambda equals this set's (the stats' s is the engine's).

        Returns:
            (N,) margins.
        """
        parts = [
            (self.s_hi - np.asarray(stats["max_s"])) / self.s_half,
            (np.asarray(stats["min_s"]) - self.s_lo) / self.s_half,
        ]
        if self.bounded:
            parts.append((self.e1_max - np.asarray(stats["max_abs_e1"])) / self.e1_half)
        return np.minimum.reduce(parts)

    # ---------------------------------------------------------------- geometry of the faces
    def corners(self, *, e1_extent: float | None = None) -> NDArray[np.float64]:
        """The four corners in (e1, e2), counter-clockwise, (4, 2): rad, rad/s (Gamma clipped, see :meth:`e1_limit`)."""
        a = self.e1_limit(e1_extent)
        pts_es = [(-a, self.s_lo), (a, self.s_lo), (a, self.s_hi), (-a, self.s_hi)]
        return np.array([(e1, s - self.lam * e1) for e1, s in pts_es], dtype=np.float64)

    def e1_limit(self, e1_extent: float | None = None) -> float:
        """Half-width in e1 used for corners and face sampling, rad: ``e1_extent`` if given, else
        ``e1_max`` (bounded sets) or :attr:`e1_extent` (Gamma); UsageError for a strip without one."""
        if e1_extent is not None:
            return require_positive("e1_extent", e1_extent)
        if self.bounded:
            return self.e1_max
        if math.isfinite(self.e1_extent) and self.e1_extent > 0:
            return self.e1_extent
        raise UsageError(f"{self.name} is unbounded in e1; give e1_extent (rad) to clip it")


# -------------------------------------------------------------------- constructors


def theta(e0: tuple[float, float], lam: float) -> ErrorSet:
    """Theta of Eq. 11 for the initial error ``e0 = (e1(0), e2(0))``.

    ``{0 <= s sgn(s0) < |s0|, |e1| <= max(|e1(0)|, |s0| / lam)}``: the side of s = 0 the state starts
    on (Eq. 9), closed at s = 0 and open at s = s0, and Eq. 10's e1 bound. Note that e(0) itself lies
    on the open face s = s0. For s0 = 0 (read literally, an empty set) it is the segment s = 0.

    The e2 extent is reported twice: as Eq. 12 prints it (:attr:`e2_max_eq12`, ``max(|e2(0)|, |s0|)``)
    and as the parallelogram's corner (:attr:`e2_max`, ``|s0| + lam e1_max``, what Appendix B uses:
    1.75 for e(0) = (0.035, 0)). Eq. 12 is the smaller and does not bound the whole set.
    """
    tb = theta_bounds(e0, lam)
    s0 = tb.s0
    if s0 == 0:
        # Eq. 11 read literally is empty for s0 = 0; the state is on the manifold and (ideally) slides on it
        lo, hi, lo_strict, hi_strict = 0.0, 0.0, False, False
        text = "s = 0"
    elif s0 > 0:
        lo, hi, lo_strict, hi_strict = 0.0, s0, False, True
        text = f"0 ≤ s < {_pretty(s0)}"
    else:
        lo, hi, lo_strict, hi_strict = s0, 0.0, True, False
        text = f"{_pretty(s0)} < s ≤ 0"
    return ErrorSet(
        name="Theta", label=f"Θ = {{{text}, |e1| ≤ {_pretty(tb.e1_max)}}}", equation="Eq. 11", lam=float(lam),
        e1_max=tb.e1_max, s_lo=lo, s_hi=hi, e1_strict=False, s_lo_strict=lo_strict, s_hi_strict=hi_strict,
        e2_max_eq12=tb.e2_max_eq12,
    )  # fmt: skip


def gamma_strip(delta: float, lam: float, *, e1_extent: float = math.nan) -> ErrorSet:
    """Gamma of Eq. 17: the open strip ``{|s| < delta}`` (unbounded in e1).

    Args:
        delta: boundary layer, rad/s.
        lam: slope of s, 1/s.
        e1_extent: half-width in e1 for drawing, rad.
    """
    delta = require_positive("delta", delta)
    return ErrorSet(
        name="Gamma", label=f"Γ = {{|s| < {_pretty(delta)}}}", equation="Eq. 17", lam=float(lam),
        e1_max=math.inf, s_lo=-delta, s_hi=delta, e1_strict=True, s_lo_strict=True, s_hi_strict=True,
        e1_extent=float(e1_extent),
    )  # fmt: skip


def delta_set(e_per: float, delta: float, lam: float) -> ErrorSet:
    """Δδ of Eq. 15 / 25: ``{|e1| < e_per, |s| <= delta}`` with ``delta = lam e_per`` (Eq. 24)."""
    e_per = require_positive("e_per", e_per)
    delta = require_positive("delta", delta)
    return ErrorSet(
        name="Delta", label=f"Δδ = {{|e1| < {_pretty(e_per)}, |s| ≤ {_pretty(delta)}}}", equation="Eq. 15 / 25",
        lam=float(lam), e1_max=e_per, s_lo=-delta, s_hi=delta, e1_strict=True, s_lo_strict=False, s_hi_strict=False,
    )  # fmt: skip


def omega(s_max: float, e1_max: float, lam: float) -> ErrorSet:
    """Omega of Eq. 34: ``{|s| < s_max, |e1| <= e1_max}`` (0.875 and 0.035 in the paper)."""
    s_max = require_positive("s_max", s_max)
    e1_max = require_positive("e1_max", e1_max)
    return ErrorSet(
        name="Omega", label=f"Ω = {{|s| < {_pretty(s_max)}, |e1| ≤ {_pretty(e1_max)}}}", equation="Eq. 34",
        lam=float(lam), e1_max=e1_max, s_lo=-s_max, s_hi=s_max, e1_strict=False, s_lo_strict=True, s_hi_strict=True,
    )  # fmt: skip


@dataclass(frozen=True)
class CaseSets:
    """A scenario's design case: its design and the sets the paper claims for it, built once.

    Attributes:
        design: the case's gain design (Appendix A or B, from the scenario's box and lambda).
        sets: the sets in the order the paper states them (see :func:`case_sets`).
        start: the set the case's initial errors lie in and are drawn from: Δδ for case A,
            Omega for cases B and C.
    """

    design: Design
    sets: tuple[ErrorSet, ...]
    start: ErrorSet


def case_sets(scenario: Scenario) -> CaseSets | None:
    """The design and sets of the scenario's case (None for a scenario without one).

    * case A: Gamma and Δδ from Appendix A (delta = lam e_per, Eq. 24);
    * case B: Theta from *this* scenario's e(0) (Eq. 11) and Omega (Eq. 34), which is Theta's
      two-sided form for Appendix B's e(0) = (0.035, 0): ``{|s| < |s0|, |e1| <= e1_max}``;
    * case C: Omega, Gamma and Δδ (Eq. 35: both sets, Delta inside Omega).

    Cached per (case, box, lambda, e_per, the design's e(0), the reference's bounds; e(0) for case B): every
    caller shares one design and its sets. The design is the scenario's own
    (:func:`~smc_mujoco.theory.design.scenario_design`): delta = lambda e_per, Ω from the design's e(0), h
    with the reference's max |v_d|, max |a_d|.

    Args:
        scenario: the scenario (its case, box, lambda, e_per, e(0), design e(0) and reference).
    """
    if scenario.case not in ("A", "B", "C"):
        return None
    e0 = scenario.theta_start if scenario.case == "B" else None
    vd_max, ad_max = scenario.reference_bounds
    return _case_sets(
        scenario.case, scenario.box, scenario.lam, e0, vd_max, ad_max, scenario.e_per, scenario.design_e0
    )


@lru_cache(maxsize=256)
def _case_sets(
    case: str, box: UncertaintyBox, lam: float, e0: tuple[float, float] | None, vd_max: float, ad_max: float,
    e_per: float, design_e0: tuple[float, float],
) -> CaseSets:  # fmt: skip
    d = case_design(case, box, lam, design_e0, vd_max, ad_max, e_per)
    if case == "A":
        delta = delta_set(d.e_per, d.delta, lam)
        return CaseSets(d, (gamma_strip(d.delta, lam, e1_extent=2.0 * d.e_per), delta), start=delta)
    om = omega(abs(d.s0), d.e1_max, lam)
    if case == "B":  # Theta from the scenario's own e(0)
        return CaseSets(d, (theta(e0, lam), om), start=om)
    return CaseSets(d, (om, gamma_strip(d.delta, lam, e1_extent=d.e1_max), delta_set(d.e_per, d.delta, lam)), om)


def sets_for(scenario: Scenario) -> list[ErrorSet]:
    """The sets the paper claims for a scenario (:attr:`CaseSets.sets` of :func:`case_sets`; [] without a case).

    Args:
        scenario: the closed loop; its case, box, lambda and e(0) fix the sets.
    """
    cs = case_sets(scenario)
    return [] if cs is None else list(cs.sets)


def start_set(scenario: Scenario) -> ErrorSet:
    """The set ``scenario``'s case starts in (:attr:`CaseSets.start`): Δδ (A) or Omega (B, C).

    UsageError for a scenario without a design case (no set to draw initial errors from)."""
    cs = case_sets(scenario)
    if cs is None:
        raise UsageError(f"scenario {scenario.name!r} has no design case, so no set to draw initial states from")
    return cs.start
