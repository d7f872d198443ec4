"""The soundness property: no "proved" that a simulation of the same design leaves, no "falsified" whose replay stays.

hypothesis draws designs over :data:`smc_mujoco.studies.soundness.DESIGN_SPACE` (plants of any scale, boxes of 1-3
parameters, the four laws, gains from 0.3 to 1.6 times the case's bound, Eq. 29 / sine / profile / move references,
e_per and lambda) with a fixed seed and a bounded number of examples; scripts/soundness.py runs the same check
over many more designs (docs/certify.md).
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from smc_mujoco.errors import UsageError
from smc_mujoco.servo.scenario import SCENARIOS
from smc_mujoco.sim.experiment import parse_experiment
from smc_mujoco.studies.soundness import BOX_NAMES, DESIGN_CHOICES, DESIGN_SPACE, check_soundness, design_from

FOLDER = Path(tempfile.mkdtemp(prefix="smc-soundness-"))  # the profiles hypothesis draws; one folder per session


@st.composite
def designs(draw):
    p = {k: draw(st.floats(lo, hi, allow_nan=False)) for k, (lo, hi) in DESIGN_SPACE.items()}
    p.update({k: draw(st.sampled_from(v)) for k, v in DESIGN_CHOICES.items()})
    p["names"] = tuple(draw(st.lists(st.sampled_from(BOX_NAMES), min_size=1, max_size=3, unique=True)))
    try:
        return design_from(p, FOLDER)
    except UsageError:  # a design the tool refuses up front (s(0) = 0 for case B, say) has no verdict to test
        assume(False)


@settings(max_examples=14, derandomize=True, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])  # fmt: skip
@given(designs())
def test_no_verdict_is_contradicted_by_a_simulation(sc):
    res = check_soundness(sc, budget=1500, n_plants=2, n_starts=2, n_phases=1, duration=0.15)
    assert res.contradictions == 0, (res.design, [o for o in res.outcomes if o.contradiction])


SINE = """
[reference]
kind = "sine"
amplitude = {a}
frequency = {f}
"""


def test_the_property_sees_proofs_and_falsifications_and_finds_none_contradicted():
    """The check is not vacuous: a proved design runs hundreds of plants, a falsified one's replay leaves."""
    slow = parse_experiment(SINE.format(a=0.1, f=0.5), source="slow.toml").scenario
    fast = parse_experiment(SINE.format(a=0.05, f=20.0), source="fast.toml").scenario
    b_atan = SCENARIOS["B-1"].replace(law="atan", gamma=141.0, k=57.0)
    got = {}
    for name, sc in (("slow", slow), ("fast", fast), ("b_atan", b_atan)):
        res = check_soundness(sc.replace(box=sc.box.__class__(nominal=sc.plant, names=("J", "TL"))), n_plants=1)
        got[name] = {o.name: o for o in res.outcomes}
        assert res.contradictions == 0
    assert got["slow"]["Delta"].verdict == "proved" and got["slow"]["Delta"].runs >= 100
    assert got["fast"]["Delta"].verdict == "falsified" and got["fast"]["Delta"].worst_margin < -1  # measured -283
    assert got["b_atan"]["Theta"].verdict == "falsified" and got["b_atan"]["Theta"].worst_margin < 0
    assert got["b_atan"]["Omega"].verdict == "proved"


def test_an_unsound_proof_is_caught(monkeypatch):
    """A prover that says "proved" for the 20 Hz sine (which leaves Delta in 3 ms) is a contradiction."""
    from smc_mujoco.theory import certify as prover

    fast = parse_experiment(SINE.format(a=0.05, f=20.0), source="fast.toml").scenario
    fast = fast.replace(box=fast.box.__class__(nominal=fast.plant, names=("J",)))
    real = prover.certify

    def lying(sc, **kw):
        cert = real(sc, **kw)
        sets = [s.__class__(s.exact, "proved", s.faces, s.kinematic, 1.0, s.seconds) for s in cert.sets]
        return cert.__class__(cert.scenario, cert.law, cert.convention, cert.plants, sets, cert.ref)

    monkeypatch.setattr(prover, "certify", lying)
    res = check_soundness(fast, n_plants=0, n_phases=0)
    assert res.contradictions == 2 and all(o.worst_margin < -1 for o in res.outcomes)


def test_a_replay_that_stays_is_caught(monkeypatch):
    """A "falsified" whose replay does not leave the set is a contradiction too."""
    from smc_mujoco.studies import replay as replayer

    sc = SCENARIOS["A-origin"].replace(k=30.0)
    sc = sc.replace(box=sc.box.__class__(nominal=sc.plant, names=("J",)))
    real = replayer.replay
    monkeypatch.setattr(replayer, "replay", lambda *a, **kw: {**real(*a, **kw), "min_margin": 0.5})
    res = check_soundness(sc)
    assert [o.contradiction for o in res.outcomes] == [True, True]
    assert math.isclose(res.outcomes[0].worst_margin, 0.5)


@pytest.mark.parametrize("kind", ["paper", "sine", "file", "move"])
def test_drawn_designs_build_for_every_reference_kind(kind):
    p = {k: 0.5 * (lo + hi) for k, (lo, hi) in DESIGN_SPACE.items()}
    p.update(reference=kind, law="atan", case="A", names=("J", "TL"))
    sc = design_from(p, FOLDER)
    assert sc.reference.kind == kind and sc.box.varying == ("J", "TL")
    assert sc.k == pytest.approx(soundness_bound(sc) * p["k_factor"], rel=1e-12)


def soundness_bound(sc):
    from smc_mujoco.theory.design import design_case

    vd, ad = sc.reference.bounds()
    return design_case("A", box=sc.box, lam=sc.lam, e_per=sc.e_per, reference_bounds=(vd, ad)).k_bound


@pytest.mark.parametrize("phase", [-1.0, 1.0])  # a trapezoid, an S-curve
def test_a_move_designs_proofs_are_run_against_and_hold(phase):
    """A point-to-point move's enclosure proves the case's sets, and runs from their closure stay (the move's
    pieces, its dwells and the rest after it, at the vertices and at random phases)."""
    p = {k: 0.5 * (lo + hi) for k, (lo, hi) in DESIGN_SPACE.items()}
    p.update(reference="move", law="atan", case="A", names=("J", "TL"), k_factor=1.2, phase=phase)
    sc = design_from(p, FOLDER)
    assert sc.reference.kind == "move" and sc.reference.params()["profile"] == ("s-curve" if phase > 0 else "trapezoid")
    res = check_soundness(sc, budget=1500, n_plants=2, n_starts=2, n_phases=2, duration=0.15)
    proved = [o for o in res.outcomes if o.verdict == "proved"]
    assert {o.name for o in proved} == {"Gamma", "Delta"} and all(o.runs > 0 for o in proved)
    assert res.contradictions == 0, [o for o in res.outcomes if o.contradiction]


def test_a_falsified_move_design_is_replayed_inside_the_failing_piece():
    """A triangle move's a_d jumps from +a_max to -a_max at its peak: Omega's face fails just before the jump,
    with the left piece's a_d. The counterexample search keeps clear of the knot, so the replay starts where the
    face fails over an interval and leaves at once (found by scripts/soundness.py --n 100 --seed 3: the search
    had put the counterexample on the knot, whose replay saw the right piece and stayed)."""
    from smc_mujoco.servo.moves import reference_from_params
    from smc_mujoco.servo.params import ServoParams, UncertaintyBox
    from smc_mujoco.servo.scenario import Scenario
    from smc_mujoco.theory.counterexamples import KNOT_GUARD

    plant = ServoParams(J=0.0013882153636886655, Fs=0.022044302020852433, Fc=0.06089959654097198,
                        vs=0.037367312002389276, sigma=0.010067860718191551, TL=0.005576489019370979)  # fmt: skip
    move = reference_from_params("move", {"distance": 0.08704516042830455, "v_max": 0.7810075243332611,
                                          "a_max": 7.007543556285114, "dwell": 0.05, "repeat": 2,
                                          "back_and_forth": True})  # fmt: skip
    e0 = (-0.011570193541380398, 0.12004829114042803)
    sc = Scenario("knot", "B", "sgn", 0.07940230688727949, 0.0, e0, plant=plant, lam=10.07177180303903,
                  duration=0.25, box=UncertaintyBox(nominal=plant, rel=0.0019465299370680865, names=("Fc",)),
                  reference=move, e_per=0.0001422702910243942, design_e0=e0)  # fmt: skip
    res = check_soundness(sc, budget=2000, duration=0.25, seed=3)
    omega = next(o for o in res.outcomes if o.name == "Omega")
    assert omega.verdict == "falsified" and omega.worst_margin < -0.5, omega  # measured: -1.187
    assert res.contradictions == 0
    t0 = float(omega.detail.split("--t0 ")[1].split()[0])
    peak = 0.05 + 0.7810075243332611 / 7.007543556285114  # the knot: end of the acceleration
    assert peak - 0.1 * 0.11 <= t0 < peak - KNOT_GUARD * 0.11 * 0.99  # inside the accelerating piece, clear of it
