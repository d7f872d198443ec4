"""The sets of a scenario as exact rationals, their faces and the plant box, for the interval proofs.

:func:`smc_mujoco.theory.sets.sets_for` builds each set from floats; here the same design relations are
kept exact (``delta = lam e_per`` of Eq. 24, ``s0 = e2(0) + lam e1(0)`` and ``e1_max = max(|e1(0)|,
|s0| / lam)`` of Eq. 10-11, Omega's ``s_max = |s0|``), computed in rational arithmetic from the same
float inputs. The float sets differ from these by at most one rounding, but that rounding matters at a
corner: Omega's float ``s_max = 0.8750000000000001`` exceeds ``25 x 0.035`` by 2.8e-17, so its float
corner has e2 > 0 and would leave through the e1 face.

The Eq. 21-23 conditions on the e1 faces are plant-free: ``d(e1^2/2)/dt = e1 (s - lam e1)`` is linear
in s, so on ``e1 = +-e1_max`` its largest value over the face is at a corner and the condition is the
exact inequality ``lam e1_max >= max(s_hi, -s_lo)``, checked here in rationals; on Gamma's strip
``|e1| >= delta / lam`` it holds identically (``|e1| (delta - lam |e1|) <= 0``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

from smc_mujoco.servo.params import PARAM_NAMES, UncertaintyBox
from smc_mujoco.servo.scenario import Scenario
from smc_mujoco.theory.design import theta_bounds
from smc_mujoco.theory.enclosures import RefEnclosure
from smc_mujoco.theory.intervals import PAPER_ENCLOSURE, Face, Plants, down, up


@dataclass(frozen=True)
class ExactSet:
    """One set as a box in (e1, s) with exact rational bounds.

    Attributes:
        name: "Theta", "Gamma", "Delta" or "Omega".
        lam: slope of s, 1/s (the float, exactly).
        e1_max: half-width in e1, rad; None for Gamma.
        e1_extent: the e1 half-width over which Gamma's faces are proved, rad (Gamma only).
        s_lo, s_hi: the interval of s, rad/s.
        sliding: Theta under the sgn law: the closed face s = 0 must be a sliding surface (Eq. 5-9).
    """

    name: str
    lam: Fraction
    e1_max: Fraction | None
    e1_extent: Fraction | None
    s_lo: Fraction
    s_hi: Fraction
    sliding: bool = False

    def e1_reach(self) -> Fraction:
        """Half-width in e1 of the faces to prove, rad."""
        return self.e1_max if self.e1_max is not None else self.e1_extent  # type: ignore[return-value]

    def as_dict(self) -> dict[str, object]:
        """The bounds as exact strings ("p/q") and floats, for the certificate."""
        out: dict[str, object] = {"name": self.name, "lam": str(self.lam), "sliding": self.sliding}
        for key in ("e1_max", "e1_extent", "s_lo", "s_hi"):
            q = getattr(self, key)
            out[key] = None if q is None else str(q)
        return out

    @staticmethod
    def from_dict(d: dict[str, object]) -> ExactSet:
        """Inverse of :meth:`as_dict`."""

        def q(key: str) -> Fraction | None:
            return None if d[key] is None else Fraction(str(d[key]))

        return ExactSet(
            name=str(d["name"]), lam=Fraction(str(d["lam"])), e1_max=q("e1_max"), e1_extent=q("e1_extent"),
            s_lo=q("s_lo"), s_hi=q("s_hi"), sliding=bool(d["sliding"]),
        )  # fmt: skip


def _theta_exact(e0: tuple[float, float], lam: Fraction) -> tuple[Fraction, Fraction]:
    """``(s0, e1_max)`` of Eq. 10-11 in exact arithmetic."""
    e1, e2 = Fraction(e0[0]), Fraction(e0[1])
    s0 = e2 + lam * e1
    return s0, max(abs(e1), abs(s0) / lam)


def exact_sets(scenario: Scenario) -> list[ExactSet]:
    """The sets :func:`~smc_mujoco.theory.sets.sets_for` gives, with exact bounds (same order)."""
    lam = Fraction(scenario.lam)
    out: list[ExactSet] = []
    if scenario.case not in ("A", "B", "C"):
        return out
    if scenario.case in ("B", "C"):
        s0, e1m = _theta_exact(scenario.design_e0, lam)  # the design's e(0) (Appendix B: (0.035, 0))
        out.append(ExactSet("Omega", lam, e1m, None, -abs(s0), abs(s0)))
    if scenario.case == "B":
        s0, e1m = _theta_exact(scenario.theta_start, lam)
        lo, hi = (Fraction(0), s0) if s0 >= 0 else (s0, Fraction(0))
        out.insert(0, ExactSet("Theta", lam, e1m, None, lo, hi, sliding=scenario.law == "sgn"))
    if scenario.case in ("A", "C"):
        e_per = Fraction(scenario.e_per)
        delta = lam * e_per  # Eq. 24
        if scenario.case == "A":
            extent = Fraction(2.0 * scenario.e_per)
        else:
            extent = Fraction(theta_bounds(scenario.design_e0, scenario.lam).e1_max)  # Omega's, as the float sets
        out.append(ExactSet("Gamma", lam, None, extent, -delta, delta))
        out.append(ExactSet("Delta", lam, e_per, None, -delta, delta))
    return out


def faces_of(st: ExactSet, ref: RefEnclosure = PAPER_ENCLOSURE) -> list[Face]:
    """The s faces whose condition ``side s' < 0`` the set's invariance needs, from the set's definition.

    Every face of the box in (e1, s) that is not an e1 face: s = s_hi from below, s = s_lo from above, and a
    one-sided set's face on s = 0 (Theta's closed face). There the condition depends on the law: under sgn
    (a ``sliding`` set) the state must reach s = 0 from inside and not cross it from outside (Eq. 5-9); under
    a smooth law u(0) = 0 and s' must point into the set from s = 0 (``side`` the outer side).

    Args:
        st: the set.
        ref: the reference whose phases the faces span (its :attr:`~RefEnclosure.domain`).
    """
    a = st.e1_reach()
    e1 = (-up(a), up(a))
    t = ref.domain

    def face(name: str, c: Fraction, side: int) -> Face:
        return Face(name, c, side, side, e1, t=t, ref=ref)

    faces: list[Face] = []
    if st.s_hi > 0:
        faces.append(face(f"s = {float(st.s_hi):+.6g}", st.s_hi, 1))
    if st.s_lo < 0:
        faces.append(face(f"s = {float(st.s_lo):+.6g}", st.s_lo, -1))
    if st.s_lo == 0 == st.s_hi:  # Theta of an e(0) on s = 0, the segment itself: s' must point to it from both sides
        faces.append(face("s = 0 (from above)", Fraction(0), 1))
        faces.append(face("s = 0 (from below)", Fraction(0), -1))
    elif (st.s_lo == 0) != (st.s_hi == 0):
        inner = 1 if st.s_hi > 0 else -1
        if st.sliding:
            faces.append(face("s = 0 (reached from inside)", Fraction(0), inner))
            faces.append(face("s = 0 (not crossed from outside)", Fraction(0), -inner))
        else:
            faces.append(face("s = 0 (not left through)", Fraction(0), -inner))
    return faces


@dataclass(frozen=True)
class KinematicProof:
    """Eq. 21-23 on the e1 faces (or Gamma's strip), proved in exact rational arithmetic.

    Attributes:
        face: e.g. ``"e1 = +-0.000873"`` or ``"strip |e1| >= delta/lam"``.
        margin: ``lam e1_max - max(s_hi, -s_lo)``, rad/s (>= 0: proved); 0 on the strip (an identity).
        proved: whether it holds.
    """

    face: str
    margin: float
    proved: bool


def kinematic_proofs(st: ExactSet) -> list[KinematicProof]:
    """The plant-free conditions of the set, exactly."""
    if st.e1_max is None:
        # |e1| (s - lam |e1|) <= |e1| (delta - lam |e1|) <= 0 for |e1| >= delta / lam: no rounding involved
        return [KinematicProof("strip |e1| >= delta/lam", 0.0, st.s_hi == -st.s_lo)]
    gap = st.lam * st.e1_max - max(st.s_hi, -st.s_lo)
    return [KinematicProof(f"e1 = +-{float(st.e1_max):.6g}", down(gap), gap >= 0)]


def plants_of(box: UncertaintyBox) -> Plants:
    """The box's float edges, each widened outward by one ulp so that it contains the real +-rel box."""
    bounds: dict[str, tuple[float, float]] = {}
    for n in PARAM_NAMES:
        lo, hi = box.lower(n), box.upper(n)
        if n in box.names:
            lo, hi = math.nextafter(lo, -math.inf), math.nextafter(hi, math.inf)
        bounds[n] = (lo, hi)
    return Plants(bounds)
