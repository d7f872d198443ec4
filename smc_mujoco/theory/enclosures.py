"""The reference as the proofs see it: enclosures of v_d, a_d and a_d' over a time interval, and the time
domain a proof covers.

A proof of invariance (:mod:`smc_mujoco.theory.certify`) needs, for every box of phases t, balls that
contain ``v_d(t)``, ``a_d(t)`` and ``a_d'(t)`` (the last for the mean-value form). Each of the project's
references (:mod:`smc_mujoco.servo.references`) has one here, built by :func:`enclosure_of`:

* Eq. 29 (period 1 s): the products of sines of :func:`paper_balls`; the domain is one period, [0, 1] s.
* a sine ``offset + A sin(2 pi f t + phase)`` (period 1/f): exact trigonometric enclosures; the domain is one
  period, [0, 1/f] s (rounded up), which covers every phase.
* a recorded profile (a C2 cubic spline through the samples): on each spline piece v_d, a_d and a_d' are
  polynomials in ``t - t_i`` with the spline's own float coefficients, enclosed exactly; the domain is the
  profile from t = 0 to its last sample (it is not periodic), and the proof's phase boxes never straddle
  a knot (:meth:`RefEnclosure.cuts` starts from the knots).
* a step with a rise or a move (:mod:`smc_mujoco.servo.moves`): its polynomial pieces, enclosed exactly
  (:mod:`smc_mujoco.theory.move_enclosures`); the domain is t = 0 to its last knot (the reference rests after
  it, as on its last piece), the boxes never straddle a knot. An ideal step (rise = 0) is not covered.

:meth:`RefEnclosure.floats` gives the same quantities in floats, from the engines' own reference code, for
the float pre-screen that proposes counterexamples. :meth:`RefEnclosure.record` is what a certificate stores
(kind and parameters, or the profile's file and its SHA-256).
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path

import numpy as np
from flint import arb
from numpy.typing import NDArray

from smc_mujoco.errors import UsageError
from smc_mujoco.servo.moves import PiecewiseReference, reference_from_params
from smc_mujoco.servo.references import (
    PaperReference,
    ProfileReference,
    Reference,
    ShiftedReference,
    SineReference,
    read_profile,
)  # fmt: skip


def paper_balls(t: arb) -> tuple[arb, arb, arb]:
    """``(v_d, a_d, a_d')`` of Eq. 29 over the ball t (a_d with the sign of the derivative of v_d)."""
    pi = arb.pi()
    s1, c1 = (2 * t).sin_pi(), (2 * t).cos_pi()
    s5, c5 = (10 * t).sin_pi(), (10 * t).cos_pi()
    vd = s5 * s1
    ad = 10 * pi * c5 * s1 + 2 * pi * s5 * c1
    jd = pi * pi * (40 * c5 * c1 - 104 * s5 * s1)
    return vd, ad, jd


def _up(q: Fraction) -> float:
    f = float(q)
    return f if Fraction(f) >= q else math.nextafter(f, math.inf)


def _upper(x: arb) -> float:
    m, r = float(x.mid()), float(x.rad())
    return (m + r) + 8.0 * math.ulp(max(abs(m), r))


def _hull(a: arb, b: arb) -> arb:
    return a.union(b)


def float_down(x: arb) -> float:
    """A float <= the exact (zero-radius) arb x.

    Args:
        x: an exact ball (a rational's or a float's arb).
    """
    f = float(x)
    return f if arb(f) <= x else math.nextafter(f, -math.inf)


def float_up(x: arb) -> float:
    """A float >= the exact (zero-radius) arb x.

    Args:
        x: an exact ball (a rational's or a float's arb).
    """
    f = float(x)
    return f if arb(f) >= x else math.nextafter(f, math.inf)


@dataclass(frozen=True, eq=False)
class RefEnclosure:
    """One reference for the proofs (see the module docstring).

    Attributes:
        kind: "paper", "sine", "file", "step" or "move".
        domain: the phases t the proof covers, s: one period of a periodic reference, [0, end] of a profile.
        periodic: whether covering :attr:`domain` covers every t (the reference repeats with that period).
        source: the servo reference it encloses.
        knots: a profile's breakpoints inside the domain (its ends included); () otherwise.
    """

    kind: str
    domain: tuple[float, float]
    periodic: bool
    source: Reference
    knots: tuple[float, ...] = field(default=())

    # ---------------------------------------------------------------- enclosures
    def balls(self, t: arb) -> tuple[arb, arb, arb]:
        """Balls containing ``(v_d, a_d, a_d')`` for every t in the ball ``t`` (rad/s, rad/s^2, rad/s^3)."""
        ref = self.source
        if isinstance(ref, PaperReference):
            return paper_balls(t)
        if isinstance(ref, SineReference):
            return _sine_balls(ref, t)
        if isinstance(ref, PiecewiseReference):
            from smc_mujoco.theory.move_enclosures import piecewise_balls

            return piecewise_balls(ref, t)
        return _profile_balls(ref, t)

    def floats(self, t: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(v_d, a_d)`` at times t in floats, from the engines' own reference (pre-screen only)."""
        _, vd, ad = self.source.evaluate(np.asarray(t, dtype=np.float64))
        return np.asarray(vd), np.asarray(ad)

    def cuts(self, n: int) -> list[tuple[float, float]]:
        """The first phase boxes of a proof: at least ``n`` intervals tiling :attr:`domain`, none across a knot."""
        t0, t1 = self.domain
        if not self.knots:
            edges = [t0 + (t1 - t0) * i / n for i in range(n)] + [t1]
            return list(zip(edges[:-1], edges[1:], strict=True))
        pieces = list(zip(self.knots[:-1], self.knots[1:], strict=True))
        per = max(1, math.ceil(n / len(pieces)))
        out = []
        for a, b in pieces:
            edges = [a + (b - a) * i / per for i in range(per)] + [b]
            out += [(x, y) for x, y in zip(edges[:-1], edges[1:], strict=True) if x < y]
        return out

    def bounds_upper(self) -> tuple[float, float]:
        """Proven upper bounds of ``max |v_d|`` and ``max |a_d|`` over the domain (rad/s, rad/s^2)."""
        ref = self.source
        if isinstance(ref, PaperReference):
            return 1.0, _upper(12 * arb.pi())
        if isinstance(ref, SineReference):
            w = 2 * arb.pi() * arb(ref.frequency)
            a = abs(arb(ref.amplitude))
            return _upper(a * w), _upper(a * w * w)
        vmax = amax = 0.0
        split = 64 if isinstance(ref, PiecewiseReference) else 1  # a quintic's Horner form is tight on short balls
        for a, b in zip(self.knots[:-1], self.knots[1:], strict=True):
            edges = [a + (b - a) * i / split for i in range(split)] + [b]
            for lo, hi in zip(edges[:-1], edges[1:], strict=True):
                vd, ad, _ = self.balls(arb(lo).union(arb(hi)))
                vmax, amax = max(vmax, _upper(abs(vd))), max(amax, _upper(abs(ad)))
        return vmax, amax

    # ---------------------------------------------------------------- words and records
    def describe(self) -> str:
        """What the domain covers, in words."""
        t0, t1 = self.domain
        if self.kind == "paper":
            return "Eq. 29 over its period, t in [0, 1] s (every t)"
        if self.kind == "sine":
            return f"the sine over its period, t in [0, {t1:.6g}] s (every t)"
        if isinstance(self.source, PiecewiseReference):
            return (f"the {self.kind} over t in [{t0:g}, {t1:.6g}] s (its {len(self.knots) - 1} pieces; "
                    "x_d rests after it, as on its last piece)")  # fmt: skip
        name, pieces = Path(self.source.source).name, len(self.knots) - 1
        return f"the profile {name} over t in [{t0:g}, {t1:.6g}] s (its {pieces} pieces)"

    def record(self) -> dict[str, object]:
        """The reference as a certificate stores it: kind and parameters, or the file and its SHA-256."""
        ref = self.source
        out: dict[str, object] = {"kind": self.kind, "domain": list(self.domain), "periodic": self.periodic}
        if isinstance(ref, SineReference):
            out.update(amplitude=ref.amplitude, frequency=ref.frequency, offset=ref.offset, phase=ref.phase)
        if isinstance(ref, PiecewiseReference):
            out.update(ref.params())
        if isinstance(ref, ProfileReference):
            out.update(file=str(ref.source), sha256=file_sha256(ref.source), samples=int(ref.t.size))
        return out


def reference_record(reference: Reference) -> dict[str, object]:
    """What names a reference exactly (kind and parameters, or a profile's file and SHA-256, and a shift t0)."""
    if isinstance(reference, ShiftedReference):
        return {**reference_record(reference.base), "t0": reference.t0}
    return enclosure_of(reference).record()


def file_sha256(path: str | Path) -> str:
    """The SHA-256 of a file's bytes, hex (UsageError for a file that cannot be read)."""
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError as exc:
        raise UsageError(f"reference file {str(path)!r} cannot be read: {exc.strerror or exc}") from None


def _sine_balls(ref: SineReference, t: arb) -> tuple[arb, arb, arb]:
    """``v_d = A w cos(theta)``, ``a_d = -A w^2 sin(theta)``, ``a_d' = -A w^3 cos(theta)``, theta = w t + phase."""
    f, A, ph = arb(ref.frequency), arb(ref.amplitude), arb(ref.phase)
    w = 2 * arb.pi() * f
    c0, s0 = (2 * f * t).cos_pi(), (2 * f * t).sin_pi()
    c = c0 * ph.cos() - s0 * ph.sin()
    s = s0 * ph.cos() + c0 * ph.sin()
    return A * w * c, -A * w * w * s, -A * w * w * w * c


def _piece_balls(coef: NDArray[np.float64], x: arb) -> tuple[arb, arb, arb]:
    """On one spline piece ``x_d = c0 x^3 + c1 x^2 + c2 x + c3`` (x = t - t_i): (v_d, a_d, a_d') over the ball x."""
    c0, c1, c2 = (arb(float(c)) for c in coef[:3])
    return (3 * c0 * x + 2 * c1) * x + c2, 6 * c0 * x + 2 * c1, 6 * c0


def _profile_balls(ref: ProfileReference, t: arb) -> tuple[arb, arb, arb]:
    """The spline's pieces that the ball t meets, each on its part of t, joined (a hull where t spans knots)."""
    sp = ref._spline  # scipy's CubicSpline: x (knots) and c (4, pieces), the coefficients the engines evaluate
    knots, coef = sp.x, sp.c
    lo, hi = float_down(t.lower()), float_up(t.upper())
    # An arb ball's radius is rounded outward (a 30-bit magnitude), so a ball built from a box that ends on the
    # profile's last sample reaches past it by ~1e-9 of its size. Those points are no phases of the profile and
    # no box holds them: the enclosure is taken on the profile's part of the ball. A ball that truly lies
    # outside it (more than the rounding) is an error.
    slack = 1e-8 * (1.0 + max(abs(float(knots[0])), abs(float(knots[-1]))))
    if knots[0] - slack <= lo < knots[0]:
        lo = float(knots[0])
    if knots[-1] < hi <= knots[-1] + slack:
        hi = float(knots[-1])
    if lo < knots[0] or hi > knots[-1]:
        raise UsageError(
            f"t in [{lo!r}, {hi!r}] s lies outside the profile {ref.source} "
            f"([{float(knots[0])!r}, {float(knots[-1])!r}])"
        )
    last = len(knots) - 2  # the last piece (a point on the last knot belongs to it)
    i0 = min(last, max(0, int(np.searchsorted(knots, lo, side="right")) - 1))
    i1 = min(last, max(i0, int(np.searchsorted(knots, hi, side="left")) - 1))
    out = None
    for i in range(i0, i1 + 1):
        a, b = max(lo, knots[i]), min(hi, knots[i + 1])
        part = arb(a).union(arb(b)) if a < b else arb(a)
        balls = _piece_balls(coef[:, i], part - arb(float(knots[i])))
        out = balls if out is None else tuple(_hull(x, y) for x, y in zip(out, balls, strict=True))
    return out  # type: ignore[return-value]


def enclosure_of(reference: Reference) -> RefEnclosure:
    """The proofs' view of a servo reference (see the module docstring).

    Args:
        reference: Eq. 29, a sine or a profile (:mod:`smc_mujoco.servo.references`).
    """
    if isinstance(reference, ShiftedReference):
        if isinstance(reference.base, PaperReference):  # periodic: the period covers every shift
            return enclosure_of(reference.base)
        raise UsageError("a profile seen from a later time (a replay's reference) is not a reference proofs cover")
    if isinstance(reference, PaperReference):
        return RefEnclosure("paper", (0.0, 1.0), True, reference)
    if isinstance(reference, PiecewiseReference):
        from smc_mujoco.theory.move_enclosures import check_covered

        check_covered(reference)
        knots = tuple(float(k) for k in reference.knots)
        return RefEnclosure(reference.kind, (0.0, reference.end), False, reference, knots)
    if isinstance(reference, SineReference):
        return RefEnclosure("sine", (0.0, _up(1 / Fraction(reference.frequency))), True, reference)
    end = reference.end
    if end <= 0:
        raise UsageError(f"the profile {reference.source} ends at t = {end!r} s; a proof needs t > 0")
    inner = [float(x) for x in reference.t if 0.0 < x < end]
    return RefEnclosure("file", (0.0, end), False, reference, tuple([0.0, *inner, end]))


def enclosure_from_record(record: dict, *, base: Path) -> RefEnclosure:
    """The enclosure a certificate's reference record names; the profile's file must still have its SHA-256.

    Args:
        record: :meth:`RefEnclosure.record`'s output as read from the certificate.
        base: folder a relative profile file name refers to (the certificate's).

    Raises:
        UsageError: an unknown kind, a missing profile file, or one whose bytes differ from the recorded hash.
    """
    kind = record.get("kind")
    if kind == "paper":
        return enclosure_of(PaperReference())
    if kind == "sine":
        return enclosure_of(SineReference(float(record["amplitude"]), float(record["frequency"]),
                                          float(record["offset"]), float(record.get("phase", 0.0))))  # fmt: skip
    if kind in ("step", "move"):
        keys = ("amplitude", "t_step", "rise") if kind == "step" else ("distance", "v_max", "a_max", "profile", "jerk",
                                                                         "dwell", "repeat", "back_and_forth")
        return enclosure_of(reference_from_params(str(kind), {k: record[k] for k in keys if k in record}))
    if kind == "file":
        path = Path(str(record["file"]))
        path = path if path.is_absolute() else base / path
        if not path.is_file():
            raise UsageError(f"the certificate's reference file {str(path)!r} does not exist; it cannot be checked")
        got = file_sha256(path)
        if got != record.get("sha256"):
            raise UsageError(f"the reference file {str(path)!r} differs from the one proved (SHA-256 {got[:12]}... "
                             f"is not {str(record.get('sha256'))[:12]}...)")  # fmt: skip
        return enclosure_of(read_profile(path))
    raise UsageError(f"the certificate's reference kind {kind!r} is not known; allowed: paper, sine, file, step, move")
