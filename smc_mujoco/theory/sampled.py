"""Invariance under a sampled controller: the largest zero-order-hold period for which a set is proved.

With the controller sampled every T seconds and held in between (exact sampling, no delay), s drifts
between samples by at most ``D = T M``, where M bounds |s'| over the set for every plant, phase and held
torque (proved with arb). The set ``{|e1| <= a, |s| <= c}`` stays invariant when, on each side, the
condition of Eq. 5 / 16 holds over the whole band ``c - 2D <= s <= c`` with the torque held from
``s = c - D``:

* a sample with ``s_k <= c - D`` cannot reach ``s = c`` before the next sample (``|s - s_k| < D``);
* a sample with ``s_k > c - D`` holds a torque at least as strong as ``u(c - D)`` (the law is monotone),
  and until the next sample s stays above ``s_k - D > c - 2D``: in the band, where ``s' < 0``, so s
  never exceeds ``s_k <= c``;
* the e1 faces do not involve the control (Eq. 23 as in the continuous case).

The band condition is sufficient, not necessary: a period that fails it is "not proved", never falsified.

The argument is made for the explicit law ``u_k = law(s_k)``. For the implicit law of
:func:`smc_mujoco.servo.control.implicit_control` (:func:`prove_held_implicit`) it carries over where the
implicit torque is saturated throughout the band. The implicit law is bounded by k, so the drift bound D
and the first bullet hold as they are. The second bullet needs every sample with ``s_k > c - D`` to hold a
torque at least as strong as ``u(c - D)``; the implicit torque depends on the predicted
``s~ = s_k + T lambda e2_k >= c - D - T lambda max|e2|`` (``max|e2| <= max|s| + lambda max|e1|`` over the
set, where the sample lies by induction), and it is ``-k`` (as strong as any torque of the law) once
``s~ >= k T / J_n`` (sgn) or ``gamma s~ >= 1 + T k gamma / J_n`` (sat), with J_n the design's nominal
inertia. So the set is proved for the implicit law when the band condition holds (as for the explicit
law) **and** ``c - D - T lambda max|e2|`` exceeds that threshold on every s face (checked with arb). Where
it does not (Δδ's faces ``|s| = lambda e_per`` lie inside the deadbeat region at the rates of interest,
where the implicit torque is weaker than ``u(c - D)``) the set is ``not covered``, never proved with the
explicit law's proof.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import asdict, dataclass
from fractions import Fraction

from flint import arb

from smc_mujoco.errors import UsageError
from smc_mujoco.servo.scenario import Scenario
from smc_mujoco.theory.certify import N_PHASE0, SetProof, coverage, law_of
from smc_mujoco.theory.enclosures import RefEnclosure, enclosure_of
from smc_mujoco.theory.intervals import PAPER_ENCLOSURE, Face, Law, Plants, box_bound, lower, precision, upper
from smc_mujoco.theory.regions import ExactSet, exact_sets, faces_of, kinematic_proofs, plants_of

#: Sub-bands per side (the band's width is split so that the enclosure need not span it at once).
N_BANDS = 8


def drift_rate(st: ExactSet, law: Law, plants: Plants, ref: RefEnclosure = PAPER_ENCLOSURE) -> float:
    """A proven upper bound M of |s'| over the set, every plant, phase and torque the law gives in it, rad/s^2.

    ``|s'| <= (k + F + |T_L|) / J + |a_d| + lam |e2|`` with ``|F| <= max(Fs, Fc) + sigma (|e2| + max |v_d|)``
    and the reference's proven bounds of |v_d| and |a_d| (:meth:`RefEnclosure.bounds_upper`).
    """
    vd_max, ad_max = ref.bounds_upper()
    with precision():
        c = max(abs(st.s_lo), abs(st.s_hi))
        e2 = arb(float(c)) + arb(law.lam) * arb(float(st.e1_reach()))  # |e2| <= |s| + lam |e1|
        hi = {n: arb(plants.bounds[n][1]) for n in plants.bounds}
        F = (hi["Fs"] if hi["Fs"] > hi["Fc"] else hi["Fc"]) + hi["sigma"] * (e2 + arb(vd_max))  # w in [0, 1]
        TL = arb(max(abs(plants.bounds["TL"][0]), abs(plants.bounds["TL"][1])))
        acc = (arb(law.k) + F + TL) / arb(plants.bounds["J"][0])  # |u| <= k for every law
        return upper(acc + arb(ad_max) + arb(law.lam) * e2)


def _band_proved(face: Face, law: Law, plants: Plants, D: Fraction, budget: int) -> tuple[bool, float, int]:
    """The band condition on one side: (proved, smallest bound N m, boxes evaluated)."""
    sd = face.side
    lo, hi = (face.c - 2 * D, face.c) if sd > 0 else (face.c, face.c + 2 * D)
    held = face.c - sd * D
    worst, used = math.inf, 0
    for i in range(N_BANDS):
        b = Face(face.name, lo + (hi - lo) * i / N_BANDS, sd, sd, face.e1, lo + (hi - lo) * (i + 1) / N_BANDS, held,
                 t=face.t, ref=face.ref)  # fmt: skip
        stack = [(face.e1[0], face.e1[1], c, d) for c, d in face.ref.cuts(N_PHASE0)]
        while stack:
            if used >= budget:
                return False, worst, used
            a, bb_, c, d = stack.pop()
            r = box_bound((a, bb_), (c, d), b, law, plants, "eq27")
            used += 1
            if r.bound > 0:
                worst = min(worst, r.bound)
                continue
            me, mt = 0.5 * (a + bb_), 0.5 * (c + d)
            if r.spread_e1 >= r.spread_t and a < me < bb_:
                stack += [(a, me, c, d), (me, bb_, c, d)]
            elif c < mt < d:
                stack += [(a, bb_, c, mt), (a, bb_, mt, d)]
            else:
                return False, worst, used
    return True, worst, used


@dataclass(frozen=True)
class SampledResult:
    """The largest proved zero-order-hold period of one set.

    Attributes:
        scenario, set_name: where; drift_rate: the proven bound M of |s'|, rad/s^2.
        period_proved: the largest period tried that is proved, s (0: none).
        period_failed: the smallest period tried that is not proved, s.
        rate_hz: 1 / period_proved, Hz.
        steps: ``[(period, proved), ...]``; seconds: wall time.
    """

    scenario: str
    set_name: str
    drift_rate: float
    period_proved: float
    period_failed: float
    rate_hz: float
    steps: list[tuple[float, bool]]
    seconds: float

    def as_dict(self) -> dict[str, object]:
        """Plain dict for JSON."""
        return asdict(self)


def largest_period(
    scenario: Scenario, *, set_name: str = "Delta", rtol: float = 0.02, budget: int = 4000
) -> SampledResult:
    """Bisect the hold period T (on a log scale) between a proved and a not-proved one to ``rtol``.

    Args:
        scenario: controller, case and box (its own sample_rate is ignored: T is what is searched).
        set_name: the set.
        rtol: relative width of the final bracket.
        budget: box evaluations per side and period.
    """
    t0 = time.perf_counter()
    st = next((s for s in exact_sets(scenario) if s.name == set_name), None)
    if st is None or st.e1_max is None or st.sliding:
        raise UsageError(f"set {set_name!r} is not a bounded set of scenario {scenario.name!r} without a sliding face")
    law, plants, ref = law_of(scenario), plants_of(scenario.box), enclosure_of(scenario.reference)
    if not all(k.proved for k in kinematic_proofs(st)):
        raise UsageError(f"{set_name}'s e1 faces do not hold; no sampling period can help")
    M = drift_rate(st, law, plants, ref)
    steps: list[tuple[float, bool]] = []

    def proved(T: float) -> bool:
        D = Fraction(T) * Fraction(M)
        ok = all(_band_proved(f, law, plants, D, budget)[0] for f in faces_of(st, ref))
        steps.append((T, ok))
        return ok

    cap = float(max(abs(st.s_lo), abs(st.s_hi))) / (2 * M)  # there the band spans half the set
    T = cap / 64
    if proved(T):
        lo, hi = T, 2 * T
        while hi <= cap and proved(hi):
            lo, hi = hi, 2 * hi
        if hi > cap:
            return SampledResult(scenario.name, set_name, M, lo, math.nan, 1.0 / lo, steps, time.perf_counter() - t0)
    else:
        hi, lo = T, T / 8
        while not proved(lo):
            hi, lo = lo, lo / 8
            if lo < 1e-12:
                return SampledResult(scenario.name, set_name, M, 0.0, hi, math.inf, steps, time.perf_counter() - t0)
    while hi > lo * (1 + rtol):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if proved(mid) else (lo, mid)
    return SampledResult(scenario.name, set_name, M, lo, hi, 1.0 / lo, steps, time.perf_counter() - t0)


def prove_held(st: ExactSet, law: Law, plants: Plants, ref: RefEnclosure, period: float, *, budget: int) -> SetProof:
    """The set under a zero-order hold of ``period`` s: "proved" by the band condition, else "not covered".

    The band condition is sufficient, not necessary, so a period it fails at is not a counterexample. A set
    with a sliding face (Theta under sgn) is not covered: a held sgn law chatters across s = 0 by about
    ``period`` times |s'|, which leaves the one-sided set.

    Args:
        st: the set; law, plants, ref: the controller, the box, the reference.
        period: the hold period, s.
        budget: box evaluations per side.
    """
    t0 = time.perf_counter()
    held = f"the controller held over {period:.6g} s"
    if st.sliding or (st.s_lo == 0) != (st.s_hi == 0) or st.s_lo == st.s_hi:
        why = f"{held}: a one-sided set's face s = 0 is crossed between samples (the held law chatters across it)"
        return SetProof(st, "not covered", [], [], math.nan, time.perf_counter() - t0, reason=why)
    kin = kinematic_proofs(st)
    if not all(k.proved for k in kin):
        return SetProof(st, "falsified", [], kin, math.nan, time.perf_counter() - t0)
    M = drift_rate(st, law, plants, ref)
    D = Fraction(period) * Fraction(M)
    results = [_band_proved(f, law, plants, D, budget) for f in faces_of(st, ref)]
    if all(ok for ok, _, _ in results):
        margin = min(b for _, b, _ in results)
        return SetProof(st, "proved", [], kin, margin, time.perf_counter() - t0, covers=coverage(st, ref, law, period))
    why = (f"{held}: the band condition (|s'| <= {M:.4g} rad/s^2 between samples) fails; "
           "certify --largest-period gives the longest period it proves")  # fmt: skip
    return SetProof(st, "not covered", [], kin, math.nan, time.perf_counter() - t0, reason=why)


def implicit_saturates(st: ExactSet, law: Law, plants: Plants, ref: RefEnclosure, period: float,
                       J_n: float) -> tuple[bool, float]:  # fmt: skip
    """Whether the implicit law's torque is -k throughout the band of every s face (see the module docstring).

    Args:
        st: the set; law, plants, ref: the controller, the box, the reference.
        period: the hold period T, s.
        J_n: the design's nominal inertia, kg m^2.

    Returns:
        ``(saturated, margin)``: margin is a proven lower bound of ``min_faces(c - D - T lambda max|e2|)`` minus
        the threshold (``k T / J_n`` for sgn, ``(1 + T k gamma / J_n) / gamma`` for sat), rad/s.
    """
    M = drift_rate(st, law, plants, ref)
    with precision():
        T, lam, k = arb(period), arb(law.lam), arb(law.k)
        c_max = max(abs(st.s_lo), abs(st.s_hi))
        e2 = arb(float(c_max)) + lam * arb(float(st.e1_reach()))  # |e2| <= |s| + lam |e1| over the set
        if law.law == "sgn":
            need = k * T / arb(J_n)
        else:
            need = (1 + T * k * arb(law.gamma) / arb(J_n)) / arb(law.gamma)
        worst = math.inf
        for face in faces_of(st, ref):
            gap = abs(arb(face.c.numerator) / arb(face.c.denominator)) - T * arb(M) - T * lam * e2 - need
            worst = min(worst, lower(gap))
    return worst > 0, worst


def prove_held_implicit(st: ExactSet, law: Law, plants: Plants, ref: RefEnclosure, period: float, J_n: float, *,
                        budget: int) -> SetProof:  # fmt: skip
    """The set under the implicit law held over ``period``: "proved" by the band condition and
    :func:`implicit_saturates`, else "not covered" (with the reason).

    Args:
        st: the set; law, plants, ref: the controller (sgn or sat), the box, the reference.
        period: the hold period, s.
        J_n: the design's nominal inertia the implicit law predicts with, kg m^2.
        budget: box evaluations per side.
    """
    t0 = time.perf_counter()
    if law.law not in ("sgn", "sat"):
        raise UsageError(f"law={law.law!r} has no implicit form; allowed: sgn, sat")
    res = prove_held(st, law, plants, ref, period, budget=budget)
    if res.verdict != "proved":
        return res
    ok, gap = implicit_saturates(st, law, plants, ref, period, J_n)
    if ok:
        covers = f"{res.covers}; the implicit law (saturated in the band by {gap:.4g} rad/s)"
        return dataclasses.replace(res, covers=covers, seconds=time.perf_counter() - t0)
    why = (f"the implicit law held over {period:.6g} s: its torque is not saturated throughout the band (the "
           f"predicted s~ falls {-gap:.4g} rad/s inside the deadbeat region |s~| < k T / J_n), where it is weaker "
           "than the held torque the band condition assumes")  # fmt: skip
    return SetProof(st, "not covered", [], res.kinematic, math.nan, time.perf_counter() - t0, reason=why)
