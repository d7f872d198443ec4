"""The critical gain of a set, bracketed by the prover, and the proof column of the ledger.

On an s face of the atan law the torque is ``-k phi``, so every face margin grows with k and the set's
invariance is monotone in k. :func:`critical_gain` brackets the threshold: ``k_hi`` is a gain for which
the prover proves the set invariant, ``k_lo`` one for which it finds a checked counterexample; the
bracket starts around the float pre-screen's estimate and is bisected with the prover until it is no
wider than ``width``.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass

from smc_mujoco.errors import UsageError
from smc_mujoco.servo.scenario import Scenario
from smc_mujoco.theory.certify import DEFAULT_BUDGET, certify, law_of
from smc_mujoco.theory.counterexamples import box_vertices, float_search
from smc_mujoco.theory.enclosures import enclosure_of
from smc_mujoco.theory.regions import exact_sets, faces_of, plants_of


@dataclass(frozen=True)
class CriticalGain:
    """The bracket of the critical gain of one set.

    Attributes:
        scenario, set_name: where it was computed.
        k_lo: largest gain tried with a checked counterexample, N m.
        k_hi: smallest gain tried that is proved, N m.
        estimate: the float pre-screen's estimate, N m (not a proof).
        k_eq16: the paper's sufficient bound (Eq. 16 at the design's h), N m.
        steps: ``[(k, verdict), ...]`` in the order tried.
        seconds: wall time, s.
    """

    scenario: str
    set_name: str
    k_lo: float
    k_hi: float
    estimate: float
    k_eq16: float
    steps: list[tuple[float, str]]
    seconds: float

    @property
    def width(self) -> float:
        """k_hi - k_lo, N m."""
        return self.k_hi - self.k_lo

    def as_dict(self) -> dict[str, object]:
        """Plain dict for JSON."""
        return {**asdict(self), "width": self.width}


def _estimate(scenario: Scenario, set_name: str) -> float:
    """The gain at which the pre-screen's worst point of the set's faces has zero margin, N m."""
    st = next(s for s in exact_sets(scenario) if s.name == set_name)
    law, plants = law_of(scenario), plants_of(scenario.box)
    vertices = box_vertices(plants, scenario.box.varying)
    need = -math.inf
    for f in faces_of(st, enclosure_of(scenario.reference)):
        m, *_ = float_search(f, law, vertices)
        phi = abs(float(law.torque(f.c, f.approach).mid())) / law.k  # the margin grows by phi per N m of k
        need = max(need, law.k - m / phi)
    return need


def critical_gain(
    scenario: Scenario, *, set_name: str = "Delta", width: float = 0.01, budget: int = DEFAULT_BUDGET, say=None
) -> CriticalGain:
    """Bracket the smallest gain that makes ``set_name`` invariant, for the scenario's law and box.

    Args:
        scenario: a scenario of a smooth law (atan, sat, tanh); its k is only the start of the search.
        set_name: the set ("Delta" by default).
        width: the bracket's largest width, N m.
        budget: box evaluations per face and prover call.
        say: progress printer (None: silent).
    """
    from smc_mujoco.theory.invariance import paper_bound

    if scenario.law == "sgn":
        raise UsageError("--critical-gain needs a smooth law (atan, sat, tanh); the sgn law's margin is not k phi")
    if set_name not in [s.name for s in exact_sets(scenario)]:
        raise UsageError(f"set {set_name!r} is not one of scenario {scenario.name!r}'s sets")
    if not (math.isfinite(width) and width > 0):
        raise UsageError(f"width={width!r} must be > 0 N m")
    t0 = time.perf_counter()
    est = _estimate(scenario, set_name)
    steps: list[tuple[float, str]] = []

    def verdict(k: float) -> str:
        v = certify(scenario.replace(k=k), budget=budget, only=(set_name,)).sets[0].verdict
        steps.append((k, v))
        if say:
            say(f"k = {k:.6f} N m: {v}")
        return v

    step = 0.4 * width
    lo, hi = est - step, est + step
    while verdict(lo) != "falsified":  # the estimate comes from a real point, so this loop ends at once
        hi, lo = lo, lo - 4 * step
    while (v := verdict(hi)) != "proved":
        if v == "undecided":
            raise UsageError(f"the prover ran out of budget={budget} at k={hi:.6g} N m; give a larger --proof-boxes")
        lo, hi = hi, hi + 4 * step
    while hi - lo > width:
        mid = 0.5 * (lo + hi)
        v = verdict(mid)
        if v == "undecided":
            raise UsageError(f"the prover ran out of budget={budget} at k={mid:.6g} N m; give a larger --proof-boxes")
        lo, hi = (mid, hi) if v == "falsified" else (lo, mid)
    return CriticalGain(
        scenario.name, set_name, lo, hi, est, paper_bound(scenario, scenario.box), steps, time.perf_counter() - t0
    )


_CACHE: dict[tuple, dict[str, dict[str, object]]] = {}


def ledger_proofs(scenarios: list[Scenario], *, budget: int = 2000) -> dict[str, dict[str, dict[str, object]]]:
    """The proof column of the ledger: per scenario and set, ``{verdict, margin, boxes, seconds}``.

    Claims 2 and 8 read Delta (A-*, C-1), 5 reads Theta and 6 Omega (B-*), 10 Delta of A. Results are
    cached per design (law, gains, box, case, e(0)) for the life of the process; a budget too small for a
    proof gives ``undecided`` rather than a slow run.

    Args:
        scenarios: the scenarios to prove (those without a design case are skipped).
        budget: box evaluations per face.
    """
    out: dict[str, dict[str, dict[str, object]]] = {}
    for sc in scenarios:
        if sc.case not in ("A", "B", "C"):
            continue
        key = (sc.case, sc.law, sc.k, sc.gamma, sc.lam, sc.u_max, sc.box, sc.theta_start if sc.case == "B" else None,
               sc.design_e0, sc.e_per, sc.reference, sc.sample_rate, budget)  # fmt: skip
        if key not in _CACHE:
            cert = certify(sc, budget=budget)
            _CACHE[key] = {
                s.name: {k: s.summary()[k] for k in ("verdict", "margin", "boxes", "seconds")}
                | ({"reason": s.reason} if s.reason else {})
                for s in cert.sets
            }
        out[sc.name] = _CACHE[key]
    return out
