"""The hold bound of a sampled controller: the largest zero-order-hold period proved for the design's start set.

Every command that runs a sampled controller states it (:func:`hold_bound`): the largest period that
:func:`smc_mujoco.theory.sampled.largest_period` proves for the start set of the design's case (Δδ for
case A, Ω for B and C), whether the controller's own period is within it (proved there directly with
:func:`~smc_mujoco.theory.sampled.prove_held`), and how long the proof took. Beyond it a command warns
(:mod:`smc_mujoco.theory.caveats`). The proof's budget is bounded (:data:`BOUND_BUDGET` box evaluations
per side and period, a bracket of :data:`BOUND_RTOL`) and its result cached per design, so a run pays for
it once (about 0.5 s on the 2-core development machine for the ``smc-mujoco init`` template and B-1).

The largest period is searched for the explicit law (``u_k = law(s_k)``). The implicit law of
:func:`smc_mujoco.servo.control.implicit_control` is proved at the controller's own period only, with the
band condition and its torque saturated throughout the band
(:func:`smc_mujoco.theory.sampled.prove_held_implicit`); where that fails it is ``not covered``, never
proved with the explicit law's proof.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from functools import lru_cache

from smc_mujoco.errors import UsageError

#: Box evaluations per side and period the hold bound's bisection may spend.
BOUND_BUDGET = 2000
#: Relative width of the hold bound's final bracket.
BOUND_RTOL = 0.05
#: A proof that takes longer than this (s) says its time in the line.
SLOW_PROOF_S = 1.0

#: Why the largest-period search does not cover the implicit law.
IMPLICIT_NOT_COVERED = (
    "not covered: the largest hold period is searched for the explicit law; the implicit law is proved at the "
    "design's own period only (certify), where the band condition holds and its torque is saturated in the band"
)


@dataclass(frozen=True)
class HoldBound:
    """The hold bound of one sampled design.

    Attributes:
        set_name: the start set the bound is for ("Delta" or "Omega").
        rate_hz: the controller's rate, Hz.
        period: its hold period 1 / rate_hz, s.
        discretization: "explicit" or "implicit".
        proved_period: the largest hold period proved, s (0.0: none; NaN: not covered).
        failed_period: the smallest period tried that is not proved, s (NaN: none failed up to the search's cap).
        verdict: "within" (the period is proved), "beyond" (it is not), "none proved" or "not covered" (the
            implicit law where :func:`~smc_mujoco.theory.sampled.prove_held_implicit` does not prove it).
        reason: why the period is not proved or not covered ("" when within).
        seconds: wall time of the proofs, s.
    """

    set_name: str
    rate_hz: float
    period: float
    discretization: str
    proved_period: float
    failed_period: float
    verdict: str
    reason: str
    seconds: float

    @property
    def largest_rate(self) -> float:
        """The smallest proved controller rate 1 / proved_period, Hz (inf: none proved; NaN: not covered)."""
        if math.isnan(self.proved_period):
            return math.nan
        return math.inf if self.proved_period == 0.0 else 1.0 / self.proved_period

    def as_dict(self) -> dict[str, object]:
        """Plain dict for JSON (with ``min_rate_hz``, the rate the bound asks for)."""
        return {**asdict(self), "min_rate_hz": self.largest_rate}

    def line(self) -> str:
        """The bound in one line of words."""
        took = f", proof {self.seconds:.2g} s" if self.seconds >= SLOW_PROOF_S else ""
        at = f"sample_rate={self.rate_hz:g} Hz (hold {self.period:.4g} s)"
        if self.discretization == "implicit":
            if self.verdict == "within":
                return f"{at}, discretization='implicit': {self.set_name} is proved for the implicit law at this hold"
            return f"{at}, discretization='implicit': {self.set_name} is not covered ({self.reason})"
        if self.verdict == "none proved":
            return f"{at}: no hold period is proved for {self.set_name} ({self.reason}{took})"
        bound = (f"the hold bound proved for {self.set_name} ({self.proved_period:.4g} s, "
                 f"rate >= {self.largest_rate:.4g} Hz{took})")  # fmt: skip
        if self.verdict == "within":
            return f"{at} is within {bound}"
        return (f"{at} is beyond {bound}: the band condition fails at this hold, so {self.set_name}'s invariance "
                "says nothing here (certify --largest-period)")  # fmt: skip


def hold_bound(sc) -> HoldBound | None:
    """The hold bound of the scenario's sampled controller (None: a continuous one, or no design case).

    Args:
        sc: the scenario (:class:`~smc_mujoco.servo.scenario.Scenario`); its design e(0) and box, not its start.
    """
    if sc.sample_rate is None or sc.case not in ("A", "B", "C"):
        return None
    base = sc.replace(e0=sc.design_e0, theta_e0=None, name="hold", duration=1.0, discretization="explicit")
    return _bound_cached(base, sc.discretization)


@lru_cache(maxsize=64)
def _bound_cached(sc, discretization: str) -> HoldBound:
    import time

    from smc_mujoco.theory.certify import law_of
    from smc_mujoco.theory.enclosures import enclosure_of
    from smc_mujoco.theory.regions import exact_sets, plants_of
    from smc_mujoco.theory.sampled import largest_period, prove_held, prove_held_implicit
    from smc_mujoco.theory.sets import case_sets

    t0 = time.perf_counter()
    name = case_sets(sc).start.name
    period = 1.0 / sc.sample_rate
    head = (name, sc.sample_rate, period, discretization)
    try:
        st = next(s for s in exact_sets(sc) if s.name == name)
        args = (st, law_of(sc), plants_of(sc.box), enclosure_of(sc.reference), period)
        if discretization == "implicit":
            at = prove_held_implicit(*args, sc.implicit_J, budget=BOUND_BUDGET)
            ok = at.verdict == "proved"
            return HoldBound(*head, period if ok else math.nan, math.nan, "within" if ok else "not covered",
                             "" if ok else at.reason or f"{name}'s e1 faces do not hold", time.perf_counter() - t0)
        at = prove_held(*args, budget=BOUND_BUDGET)
        res = largest_period(sc, set_name=name, rtol=BOUND_RTOL, budget=BOUND_BUDGET)
    except (UsageError, StopIteration) as exc:
        why = str(exc) or f"{name} is not a set of the design"
        return HoldBound(*head, 0.0, math.nan, "none proved", why, time.perf_counter() - t0)
    seconds = time.perf_counter() - t0
    if at.verdict == "proved":
        return HoldBound(*head, max(res.period_proved, period), res.period_failed, "within", "", seconds)
    why = at.reason or f"{name}'s e1 faces do not hold"
    verdict = "beyond" if res.period_proved > 0.0 else "none proved"
    return HoldBound(*head, res.period_proved, res.period_failed, verdict, why, seconds)


__all__ = ["BOUND_BUDGET", "BOUND_RTOL", "IMPLICIT_NOT_COVERED", "HoldBound", "hold_bound"]
