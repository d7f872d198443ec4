"""The ledger's proof column: the prover's verdicts beside the simulations, claim 10's proved bracket, claim 3's
readings sentence, and how a proof's verdict enters a claim's."""

from __future__ import annotations

import pytest

from smc_mujoco.studies.ledger.model import Claim, Column
from smc_mujoco.studies.ledger.proofs import PROOF_SETS, Proofs, proof_column, with_proofs
from smc_mujoco.theory.critical import CriticalGain


def _claim(report, cid):
    return next(c for c in report["claims"] if c["id"] == cid)


def test_the_invariance_claims_carry_a_proof_and_it_is_proved(quick_report):
    for cid, (names, set_name) in PROOF_SETS.items():
        col = _claim(quick_report, cid)["columns"]["proof"]
        assert (col["value"], col["verdict"]) == ("proved", "holds"), cid
        assert col["margin"] > 0, cid
        assert sorted(n for n in col["values"] if n in names) == sorted(names)
        for n in names:
            assert quick_report["proofs"]["sets"][n][set_name]["verdict"] == "proved"
    assert "sgn(0) = 0" in quick_report["proofs"]["convention"]


def test_claim_10_brackets_the_critical_gain_within_a_hundredth_below_eq16(quick_report):
    c = _claim(quick_report, 10)
    v = c["columns"]["proof"]["values"]
    assert v["k_lo"] < v["k_hi"] <= v["k_lo"] + 0.01
    assert v["k_hi"] < c["bound"] < 42.0  # Eq. 16's 40.69 N m is sufficient, not necessary
    assert c["columns"]["proof"]["value"] == v["k_hi"]
    assert any(f"k_hi = {v['k_hi']:.4f} N m (proved)" in n for n in c["notes"])


def test_quick_ledger_skips_the_readings_and_says_so_by_a_null(quick_report):
    assert quick_report["readings"] is None
    assert "readings" not in _claim(quick_report, 3)["details"]


def _proofs(verdicts: dict[str, tuple[str, float]]) -> Proofs:
    sets = {n: {"Delta": {"verdict": v, "margin": m, "boxes": 10, "seconds": 0.1}} for n, (v, m) in verdicts.items()}
    bracket = CriticalGain("A-origin", "Delta", 37.5, 37.508, 37.503, 40.69, [], 1.0)
    return Proofs(sets, {n: 42.0 for n in verdicts}, bracket, None, {})


def test_the_worst_proof_of_a_claims_scenarios_is_its_column():
    p = _proofs({"A-origin": ("proved", 2.6), "A-edge-pos": ("falsified", -1.6), "A-edge-neg": ("undecided", 0.0)})
    col = proof_column(p, ("A-origin", "A-edge-pos", "A-edge-neg"), "Delta")
    assert (col.value, col.verdict, col.values["worst"]) == ("falsified", "fails", "A-edge-pos")
    assert col.margin == pytest.approx(-1.6 / 42.0, rel=0, abs=1e-15)
    col = proof_column(p, ("A-origin", "A-edge-neg"), "Delta")
    assert (col.value, col.verdict, col.margin) == ("undecided", "undecided", None)
    assert proof_column(p, ("B-1",), "Theta").verdict == "not run"


def _claim2(columns):
    return Claim(id=2, key="delta-invariant", title="t", statement="s", source="Eq. 32", paper_value=None,
                 tolerance="", quantity="", unit="", bound=1.0, columns=columns)  # fmt: skip


def test_a_falsified_proof_fails_the_claim_and_an_undecided_one_does_not_change_it():
    ok = {"ode": Column.measured(0.5, 0.5)}
    falsified = _proofs({n: ("falsified", -1.0) for n in PROOF_SETS[2][0]})
    assert with_proofs(_claim2(ok), falsified).verdict == "fails"
    undecided = _proofs({n: ("undecided", 0.0) for n in PROOF_SETS[2][0]})
    assert with_proofs(_claim2(ok), undecided).verdict == "holds"
    assert with_proofs(_claim2(ok), None).columns.keys() == {"ode"}
