"""The ledger's proof column and claim 3's readings: interval proofs and stated hypotheses beside the simulations.

:func:`collect_proofs` runs, once per ledger, the interval-arithmetic prover on the sets that
claims 2, 5, 6 and 8 rely on (:func:`smc_mujoco.theory.critical.ledger_proofs`), brackets the
critical gain of case A's Δδ for claim 10 (:func:`smc_mujoco.theory.critical.critical_gain`) and
runs the readings study of claim 3 (:func:`smc_mujoco.studies.readings.run_readings`);
:func:`with_proofs` adds the results to the claims. The proofs are for the continuous-time closed
loop with Eq. 27's sgn(0) = 0 at v = 0 (docs/certify.md says what they cover and what not).

A proof column's ``value`` is the proof's verdict (``proved`` / ``falsified`` / ``undecided``), its
``margin`` the smallest proven torque surplus over the gain k (dimensionless, < 0 for a
counterexample), its ``verdict`` ``holds`` / ``fails`` / ``undecided``; an undecided proof does not
change the claim's verdict. Claim 10's proof column is in the claim's own unit: the proved bracket
[k_lo, k_hi] of the critical gain, its value k_hi.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from smc_mujoco.servo.scenario import SCENARIOS, Scenario
from smc_mujoco.studies.ledger.model import Claim, Column

#: Claim id -> (the scenarios whose sets it reads, the set).
PROOF_SETS: dict[int, tuple[tuple[str, ...], str]] = {
    2: (("A-origin", "A-edge-pos", "A-edge-neg"), "Delta"),
    5: (("B-1", "B-2", "B-3"), "Theta"),
    6: (("B-1", "B-2", "B-3"), "Omega"),
    8: (("C-1",), "Delta"),
}
#: Width of claim 10's critical-gain bracket, N m.
BRACKET_WIDTH = 0.01
_PROOF_VERDICT = {"proved": "holds", "falsified": "fails", "undecided": "undecided"}


@dataclass(frozen=True)
class Proofs:
    """What the ledger proves besides what it simulates.

    Attributes:
        sets: scenario name -> set name -> ``{verdict, margin, boxes, seconds}`` (margin: N m).
        gains: scenario name -> its gain k, N m (the proofs' margins are read relative to it).
        bracket: claim 10's critical gain of case A's Δδ (a :class:`~smc_mujoco.theory.critical.CriticalGain`).
        readings: claim 3's readings study (a :class:`~smc_mujoco.studies.readings.ReadingsStudy`), or None.
        seconds: wall time of each part, s.
    """

    sets: dict[str, dict[str, dict[str, Any]]]
    gains: dict[str, float]
    bracket: Any
    readings: Any
    seconds: dict[str, float]


def collect_proofs(
    scenarios: Sequence[Scenario], *, readings: bool = True, progress: Callable[[str], None] | None = None
) -> Proofs:
    """Prove the sets of ``scenarios``, bracket case A's critical gain and (optionally) run claim 3's readings.

    Args:
        scenarios: the ledger's nominal scenarios (those without a design case are skipped by the prover).
        readings: run the readings study of claim 3 (about ten seconds).
        progress: called with one line per stage.
    """
    from smc_mujoco.theory.critical import critical_gain, ledger_proofs

    seconds: dict[str, float] = {}
    t0 = time.perf_counter()
    sets = ledger_proofs(list(scenarios))
    seconds["proofs"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    bracket = critical_gain(SCENARIOS["A-origin"], set_name="Delta", width=BRACKET_WIDTH)
    seconds["critical_gain"] = time.perf_counter() - t0
    if progress is not None:
        progress(f"interval proofs of {len(sets)} designs and the critical gain: "
                 f"{seconds['proofs'] + seconds['critical_gain']:.1f} s")  # fmt: skip
    study = None
    if readings:
        from smc_mujoco.studies.readings import run_readings

        t0 = time.perf_counter()
        study = run_readings()
        seconds["readings"] = time.perf_counter() - t0
        if progress is not None:
            progress(f"claim 3 readings, {len(study.rows)} readings: {seconds['readings']:.1f} s")
    return Proofs(sets, {sc.name: sc.k for sc in scenarios}, bracket, study, seconds)


def proof_column(proofs: Proofs, names: Sequence[str], set_name: str) -> Column:
    """The proof column of a claim on ``set_name`` of the scenarios ``names``: the worst of their proofs.

    Args:
        proofs: the ledger's proofs.
        names: the scenarios the claim reads.
        set_name: the set ("Theta", "Gamma", "Delta", "Omega").
    """
    found = [(n, proofs.sets[n][set_name]) for n in names if set_name in proofs.sets.get(n, {})]
    if not found:
        return Column.skipped(f"no proof of {set_name} for {', '.join(names)}")
    order = ("falsified", "undecided", "proved")
    worst_name, worst = min(found, key=lambda x: (order.index(x[1]["verdict"]), x[1]["margin"]))
    margins = [p["margin"] / proofs.gains[n] for n, p in found if p["verdict"] != "undecided"]
    values = {n: {"verdict": p["verdict"], "margin_N_m": p["margin"], "boxes": p["boxes"]} for n, p in found}
    values["convention"] = "Eq. 27, sgn(0) = 0 at v = 0; continuous-time control"
    values["worst"] = worst_name
    margin = min(margins) if worst["verdict"] != "undecided" else None
    return Column(worst["verdict"], margin, _PROOF_VERDICT[worst["verdict"]], values)


def bracket_column(proofs: Proofs, bound: float) -> Column:
    """Claim 10's proof column: the proved bracket of the critical gain, against the Eq. 16 ``bound`` (N m).

    Args:
        proofs: the ledger's proofs.
        bound: the Eq. 16 bound, N m.
    """
    b = proofs.bracket
    values = {"k_lo": b.k_lo, "k_hi": b.k_hi, "width": b.width, "k_eq16": bound,
              "eq16_over_k_hi": bound / b.k_hi, "seconds": b.seconds}  # fmt: skip
    return Column.measured(b.k_hi, 1 - b.k_hi / bound, values)


def with_proofs(claim: Claim, proofs: Proofs | None) -> Claim:
    """``claim`` with its proof column (claims 2, 5, 6, 8, 10) and claim 3's readings; unchanged without proofs.

    Args:
        claim: an evaluated claim.
        proofs: the ledger's proofs, or None when they were not run.
    """
    if proofs is None:
        return claim
    if claim.id in PROOF_SETS:
        names, set_name = PROOF_SETS[claim.id]
        return dataclasses.replace(claim, columns={**claim.columns, "proof": proof_column(proofs, names, set_name)})
    if claim.id == 10:
        b = proofs.bracket
        note = (f"Proved bracket of the critical gain of Δδ over the whole box: k_lo = {b.k_lo:.4f} N m (checked "
                f"counterexample) < k* ≤ k_hi = {b.k_hi:.4f} N m (proved); Eq. 16's {claim.bound:.2f} N m is "
                f"{100 * (claim.bound / b.k_hi - 1):.1f} % above k_hi, the paper's k = 42 N m "
                f"{100 * (42.0 / b.k_hi - 1):.1f} % above it.")  # fmt: skip
        return dataclasses.replace(
            claim, columns={**claim.columns, "proof": bracket_column(proofs, claim.bound)}, notes=(*claim.notes, note)
        )
    if claim.id == 3 and proofs.readings is not None:
        r = proofs.readings
        return dataclasses.replace(
            claim, notes=(*claim.notes, r.verdict + " (the readings table: report.md, section Claim 3 readings)"),
            details={**claim.details, "readings": r.as_dict()},
        )
    return claim
