"""Interval proofs of the sets' invariance: soundness of the enclosure, verdicts, certificates, critical gain."""

from __future__ import annotations

import json
import math
from fractions import Fraction

import numpy as np
import pytest

from smc_mujoco.cli import main
from smc_mujoco.errors import UsageError
from smc_mujoco.servo.scenario import SCENARIOS
from smc_mujoco.studies.replay import replay
from smc_mujoco.theory.certificate import check_certificate, write_certificate
from smc_mujoco.theory.certify import certify, law_of, prove_face
from smc_mujoco.theory.critical import critical_gain, ledger_proofs
from smc_mujoco.theory.intervals import box_bound, float_margin, lower, point_margin, upper
from smc_mujoco.theory.invariance import check_invariance
from smc_mujoco.theory.regions import exact_sets, faces_of, kinematic_proofs, plants_of
from smc_mujoco.theory.sets import sets_for

A = SCENARIOS["A-origin"]


def _random_plants(sc, n, rng):
    """Plants drawn from the box, the vertices included (the float edges themselves)."""
    out = [p.as_dict() for p in sc.box.vertices()]
    out += [p.as_dict() for p in sc.box.sample(n, seed=int(rng.integers(1 << 30)))]
    return out


@pytest.mark.parametrize("name", ["A-origin", "B-1", "B-3", "C-1"])
def test_box_bound_is_below_the_margin_at_every_sampled_point(name):
    """Soundness: the proven bound of a box never exceeds the float margin anywhere in it (any plant)."""
    sc = SCENARIOS[name]
    law, plants = law_of(sc), plants_of(sc.box)
    rng = np.random.default_rng(7)
    pl = _random_plants(sc, 32, rng)
    n_straddle = 0
    for st in exact_sets(sc):
        for face in faces_of(st):
            u = float(law.torque(face.c, face.approach).mid())
            for _ in range(12):
                e = np.sort(rng.uniform(*face.e1, 2))
                if rng.random() < 0.5:  # small boxes, where the bounds are tight
                    e = e[0] + np.array([0.0, 1e-3 * (face.e1[1] - face.e1[0])])
                t0 = rng.uniform(0, 0.99)
                t = (t0, t0 + rng.choice([1e-4, 1e-2, 3e-2]))
                bb = box_bound((e[0], e[1]), t, face, law, plants, "eq27")
                ee = np.linspace(e[0], e[1], 15)[:, None]
                tt = np.linspace(*t, 41)[None, :]
                vd = np.sin(10 * np.pi * tt) * np.sin(2 * np.pi * tt)
                v = float(face.c) - law.lam * ee + vd
                n_straddle += bool(v.min() < 0 < v.max())
                worst = min(float(float_margin(ee, tt, face, law, p, u).min()) for p in pl)
                assert bb.bound <= worst + 1e-9 * (1 + abs(worst)), (name, st.name, face.name, e, t)
    assert n_straddle > 0  # boxes across the friction jump at v = 0 were among them


def test_stick_convention_is_weaker_than_eq27_across_v_zero():
    """At v = 0 'stick' allows F in [-Fs, Fs] (which contains Eq. 27's 0): its bound can only be lower.

    The one-sided limits of Eq. 27 at v = 0 are +-Fs already, so next to v = 0 the pieces v < 0 and v > 0
    reach the stick interval's ends and the proofs' conclusions do not change.
    """
    face = faces_of(exact_sets(A)[1])[0]  # Delta, s = +delta: e2 in [0, 2 delta], v = 0 where v_d = -e2
    law, plants = law_of(A), plants_of(A.box)
    box = ((face.e1[0], face.e1[1]), (0.5, 0.5 + 1 / 64))  # v_d crosses zero at t = 0.5
    b27 = box_bound(*box, face, law, plants, "eq27")
    bst = box_bound(*box, face, law, plants, "stick")
    assert bst.bound <= b27.bound
    stick = certify(A, convention="stick")
    assert [s.verdict for s in stick.sets] == ["proved", "proved"]
    assert stick.as_dict()["convention_text"].startswith("F(0) in [-Fs, Fs]")


def test_exact_sets_round_to_the_float_sets():
    for sc in SCENARIOS.values():
        for ex, fl in zip(exact_sets(sc), sets_for(sc), strict=True):
            assert ex.name == fl.name
            for q, f in ((ex.s_lo, fl.s_lo), (ex.s_hi, fl.s_hi)):
                assert abs(float(q) - f) <= 2 * math.ulp(abs(f) or 1.0)
            if ex.e1_max is not None:
                assert abs(float(ex.e1_max) - fl.e1_max) <= 2 * math.ulp(fl.e1_max)


def test_omega_corner_is_exact_where_its_float_is_not():
    """Omega's float s_max = 0.8750000000000001 > 25 x 0.035; kept exact, the corner condition holds with 0."""
    om = next(s for s in sets_for(SCENARIOS["B-1"]) if s.name == "Omega")
    assert Fraction(om.s_hi) > 25 * Fraction(om.e1_max)
    ex = next(s for s in exact_sets(SCENARIOS["B-1"]) if s.name == "Omega")
    (k,) = kinematic_proofs(ex)
    assert k.proved and k.margin == 0.0


@pytest.mark.parametrize(
    ("name", "sets"),
    [("A-origin", ("Gamma", "Delta")), ("B-1", ("Theta", "Omega")), ("B-2", ("Theta", "Omega")),
     ("B-3", ("Theta", "Omega")), ("C-1", ("Omega", "Gamma", "Delta"))],
)  # fmt: skip
def test_paper_sets_are_proved_and_their_certificates_check(tmp_path, name, sets):
    cert = certify(SCENARIOS[name])
    assert [s.name for s in cert.sets] == list(sets)
    for s in cert.sets:
        assert s.verdict == "proved", (name, s.name)
        assert s.margin > 0
        assert all(f.uncovered == 0.0 for f in s.faces)
    path = write_certificate(tmp_path / "c.json", cert)
    res = check_certificate(path)
    assert res.ok, res.problems
    assert res.sets == dict.fromkeys(sets, "proved")
    assert res.boxes == sum(len(f.boxes) for s in cert.sets for f in s.faces)


def test_proven_margin_is_below_the_sampled_one():
    """The proof's margin is a lower bound: the sampled check's worst face margin cannot be smaller."""
    cert = certify(A)
    sampled = check_invariance(A)
    for s in cert.sets:
        worst = min(c.worst_margin for c in sampled.checks if c.set_name == s.name and c.units == "N m")
        assert 0 < s.margin <= worst


@pytest.fixture(scope="module")
def a_certificate(tmp_path_factory):
    path = tmp_path_factory.mktemp("cert") / "a.json"
    write_certificate(path, certify(A))
    return path


def _altered(tmp_path, src, change):
    data = json.loads(src.read_text())
    change(data)
    out = tmp_path / "altered.json"
    out.write_text(json.dumps(data))
    return check_certificate(out)


def _face(data):
    return data["sets"][1]["faces"][0]  # Delta, s = +delta


def test_altered_bound_fails(tmp_path, a_certificate):
    def change(d):
        _face(d)["boxes"][3][4] *= 1.5

    res = _altered(tmp_path, a_certificate, change)
    assert not res.ok and res.sets["Delta"] == "invalid" and res.sets["Gamma"] == "proved"
    assert any("claims" in p and "re-evaluated" in p for p in res.problems)


def test_dropped_box_fails(tmp_path, a_certificate):
    res = _altered(tmp_path, a_certificate, lambda d: _face(d)["boxes"].pop(5))
    assert not res.ok and any("gap" in p or "nothing covers" in p for p in res.problems)


def test_shifted_box_fails(tmp_path, a_certificate):
    def change(d):
        b = _face(d)["boxes"][2]
        w = b[3] - b[2]
        b[2], b[3] = b[2] + 0.25 * w, b[3] + 0.25 * w

    res = _altered(tmp_path, a_certificate, change)
    assert not res.ok and res.problems


def test_weaker_design_in_the_file_fails(tmp_path, a_certificate):
    """A file that claims the same boxes for a lower gain fails: the bounds do not re-evaluate."""

    def change(d):
        d["design"]["k"] = 38.0

    res = _altered(tmp_path, a_certificate, change)
    assert not res.ok and any("re-evaluated" in p for p in res.problems)


def test_shrunk_set_fails(tmp_path, a_certificate):
    """A file that proves a smaller set than the scenario's is not the scenario's certificate."""

    def change(d):
        d["sets"][1]["set"]["s_hi"] = "1/64"

    res = _altered(tmp_path, a_certificate, change)
    assert not res.ok and any("the sets are not scenario A-origin's" in p for p in res.problems)


def test_dropped_face_fails(tmp_path, a_certificate):
    res = _altered(tmp_path, a_certificate, lambda d: d["sets"][1]["faces"].pop(1))
    assert not res.ok and any("is missing" in p for p in res.problems)


def test_unaltered_copy_checks(tmp_path, a_certificate):
    res = _altered(tmp_path, a_certificate, lambda d: None)
    assert res.ok and res.boxes > 0


def test_weak_gain_is_falsified_with_a_checked_point_whose_replay_leaves_delta():
    sc = A.replace(k=30.0)
    cert = certify(sc, only=("Delta",))
    (s,) = cert.sets
    assert s.verdict == "falsified"
    fp = next(f for f in s.faces if f.counterexample is not None)
    ce = fp.counterexample
    assert ce.margin_upper < 0
    # the point is on the face, its plant in the box, and the float margin agrees in sign
    assert abs(ce.e2 + sc.lam * ce.e1 - float(fp.face.c)) <= 1e-15
    for n in sc.box.names:
        assert sc.box.lower(n) <= ce.plant[n] <= sc.box.upper(n)
    u = float(law_of(sc).torque(fp.face.c, fp.face.approach).mid())
    assert float(float_margin(np.array(ce.e1), np.array(ce.t), fp.face, law_of(sc), ce.plant, u)) < 0
    r = replay(sc, "Delta", ce)
    assert r["left"] is True and r["first_exit"] is not None and r["min_margin"] < 0
    assert r["command"].startswith("smc-mujoco simulate --scenario A-origin --k 30.0")


def test_replay_command_leaves_delta_when_run(capsys):
    sc = A.replace(k=30.0)
    ce = next(f.counterexample for f in certify(sc, only=("Delta",)).sets[0].faces if f.counterexample)
    cmd = replay(sc, "Delta", ce)["command"].split()[1:]
    assert main([*cmd, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["sets"]["Delta"]["inside"] is False


def test_point_margin_refuses_v_zero_and_decides_elsewhere():
    """A counterexample must sit on one side of the friction jump: at v = 0 the point margin is not finite."""
    face = faces_of(exact_sets(A)[1])[0]  # s = +delta, delta = 25 e_per exactly
    law, plant = law_of(A), A.plant.as_dict()
    e_per = float(exact_sets(A)[1].e1_max)
    assert not point_margin(e_per, 0.0, plant, face, law).is_finite()  # v = delta - 25 e_per + v_d(0) = 0
    m = point_margin(0.0, 0.0, plant, face, law)  # v = delta > 0
    u = float(law.torque(face.c, 1).mid())
    ref = float(float_margin(np.array(0.0), np.array(0.0), face, law, plant, u))
    assert lower(m) <= ref <= upper(m) and upper(m) - lower(m) < 1e-12


def test_small_budget_is_undecided_with_the_uncovered_area():
    sc = A.replace(k=37.506)
    st = exact_sets(sc)[1]
    face = faces_of(st)[1]  # s = -delta, the face that sets the critical gain
    fp = prove_face(face, law_of(sc), plants_of(sc.box), budget=3, box_names=sc.box.names)
    assert fp.verdict == "undecided"
    assert 0 < fp.uncovered < 1
    assert fp.evaluated == 3


def test_critical_gain_bracket():
    res = critical_gain(A)
    assert res.k_hi - res.k_lo <= 0.01
    verdicts = dict(res.steps)
    assert verdicts[res.k_lo] == "falsified" and verdicts[res.k_hi] == "proved"
    sampled = max(c.needed_k for c in check_invariance(A).checks if c.set_name == "Delta" and c.units == "N m")
    assert sampled <= res.k_hi  # sampling only finds points, so it cannot exceed what the proof needs
    assert res.k_hi < res.k_eq16  # Eq. 16 is sufficient, not necessary
    assert res.k_eq16 == pytest.approx(40.694, abs=1e-3)


def test_ledger_proofs_cover_the_paper_and_are_cached():
    scs = list(SCENARIOS.values())
    first = ledger_proofs(scs)
    assert set(first) == set(SCENARIOS)
    assert set(first["B-2"]) == {"Theta", "Omega"} and set(first["C-1"]) == {"Omega", "Gamma", "Delta"}
    for sets in first.values():
        for v in sets.values():
            assert v["verdict"] == "proved" and v["margin"] > 0 and v["boxes"] >= 64
    again = ledger_proofs(scs)
    assert again["A-origin"]["Delta"] is first["A-origin"]["Delta"]


def test_bad_budget_and_convention():
    with pytest.raises(UsageError, match="budget=0 must be an integer >= 1"):
        certify(A, budget=0)
    with pytest.raises(UsageError, match="convention='x' is not known; allowed: eq27, stick"):
        certify(A, convention="x")


def test_cli_proves_and_checks(tmp_path, capsys):
    out = tmp_path / "a.json"
    assert main(["certify", "--scenario", "B-3", "--certificate", str(out), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["sets"]["Theta"]["verdict"] == "proved" and data["convention"] == "eq27"
    assert main(["certify", "--check", str(out)]) == 0
    assert "valid" in capsys.readouterr().out
    raw = json.loads(out.read_text())
    raw["sets"][0]["faces"][0]["boxes"][0][4] += 100.0
    out.write_text(json.dumps(raw))
    assert main(["certify", "--check", str(out)]) == 1
    assert "INVALID" in capsys.readouterr().out


def test_cli_falsified_exits_1(capsys):
    assert main(["certify", "--scenario", "A-origin", "--k", "30"]) == 1
    text = capsys.readouterr().out
    assert "falsified" in text and "replay (leaves Delta" in text


def test_cli_critical_gain_json(capsys):
    assert main(["certify", "--scenario", "A-origin", "--critical-gain", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert 0 < d["k_hi"] - d["k_lo"] <= 1e-4  # the CLI narrows the bracket to 1e-4 N m
    # sampling finds a lower bound of the gain needed: never above the proved k_hi, and here 1.05e-3 N m below
    # k_lo (measured: 37.50296 against (37.50401, 37.50409]): the sampled faces miss the worst point
    assert d["k_lo"] - 0.01 < d["k_sampled"] <= d["k_hi"]


def test_bound_helpers_round_outward():
    from flint import arb

    x = arb(1) / 3
    assert Fraction(lower(x)) < Fraction(1, 3) < Fraction(upper(x))


def test_largest_hold_period_is_bracketed_and_below_the_drift_bound():
    from smc_mujoco.theory.sampled import largest_period

    res = largest_period(A, rtol=0.25)
    assert 0 < res.period_proved < res.period_failed <= 1.25 * res.period_proved
    assert dict(res.steps)[res.period_proved] is True and dict(res.steps)[res.period_failed] is False
    # the drift of s over one period must stay well inside the boundary layer delta = 0.0218 rad/s
    assert res.period_proved * res.drift_rate < 0.0218 / 2
    with pytest.raises(UsageError, match="set 'Theta' is not a bounded set of scenario 'A-origin'"):
        largest_period(A, set_name="Theta")
