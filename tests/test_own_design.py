"""A design of one's own is judged with its own reference, sets and start: "proved" is never false for it.

Each test is a case where the tool used to judge a user's file against the paper's Eq. 29 and pi/3600
(measured on the earlier tree: a 20 Hz sine "proved" that leaves Delta after 3.2 ms, Theta "proved" under a
smooth law, e_per ignored by every set).
"""

from __future__ import annotations

import json
import shlex
import warnings

import numpy as np
import pytest

from smc_mujoco.cli import main
from smc_mujoco.servo.scenario import SCENARIOS
from smc_mujoco.sim import engines
from smc_mujoco.sim.experiment import parse_experiment
from smc_mujoco.theory.caveats import DesignWarning
from smc_mujoco.theory.certify import certify
from smc_mujoco.theory.design import design_case, round_gain
from smc_mujoco.theory.sets import sets_for

SINE = """
[reference]
kind = "sine"
amplitude = {a}
frequency = {f}
"""

E_PER = """
[controller]
case = "A"
law = "atan"
k = "design"
gamma = "design"
lambda = 40.0
e_per = 1e-4
[run]
duration = 0.3
"""


def _write(tmp_path, name: str, text: str):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _json(capsys, argv: list[str], code: int = 0) -> dict:
    assert main([*argv, "--json"]) == code
    return json.loads(capsys.readouterr().out)


def test_a_fast_sine_is_falsified_with_a_witness_whose_replay_leaves(tmp_path, capsys):
    path = _write(tmp_path, "fast.toml", SINE.format(a=0.05, f=20.0))
    out = _json(capsys, ["certify", "--config", str(path)], code=1)
    for name in ("Gamma", "Delta"):
        s = out["sets"][name]
        assert s["verdict"] == "falsified" and s["counterexample"]["margin_upper"] < -100  # measured -174.6 N m
        r = s["replay"]
        assert r["left"] and r["command"].startswith(f"smc-mujoco simulate --config {path} ")
        assert "--t0 " in r["command"]  # the replay starts at the counterexample's phase
        # the printed replay runs as printed and gives the same exit and margin
        sim = _json(capsys, shlex.split(r["command"])[1:])
        assert sim["sets"][name]["first_exit"] == r["first_exit"]
        assert sim["sets"][name]["min_margin"] == pytest.approx(r["min_margin"], rel=1e-12)
    assert out["reference"]["kind"] == "sine" and out["reference"]["domain"] == [0.0, 0.05]
    # the sampled check agrees: the faces fail, exit 1
    rep = _json(capsys, ["invariance", "--config", str(path)], code=1)
    assert not rep["holds"] and rep["worst"]["worst_margin"] < -100


def test_a_slow_sine_is_proved_over_its_period_and_a_montecarlo_stays_inside(tmp_path, capsys):
    path = _write(tmp_path, "slow.toml", SINE.format(a=0.1, f=0.5))
    out = _json(capsys, ["certify", "--config", str(path)])
    assert out["sets"]["Delta"]["verdict"] == "proved" and out["sets"]["Delta"]["margin"] > 10  # measured 10.58 N m
    assert out["reference"]["domain"] == [0.0, 2.0] and "t in [0, 2] s" in out["sets"]["Delta"]["covers"]
    assert "|e1| <= 0.00174533 rad" in out["sets"]["Gamma"]["covers"]  # the strip is proved where it is clipped
    mc = _json(capsys, ["montecarlo", "--config", str(path), "--n", "48", "--duration", "1", "--quiet"])
    assert mc["sets"]["Delta"]["stayed_inside"] == 1.0 and mc["n_runs"] == 48 + 32


def test_theta_under_a_smooth_law_is_not_proved_and_its_replay_leaves():
    sc = SCENARIOS["B-1"].replace(law="atan", gamma=141.0, k=57.0)
    cert = certify(sc)
    theta = next(s for s in cert.sets if s.name == "Theta")
    assert theta.verdict == "falsified"
    face = next(f for f in theta.faces if f.counterexample is not None)
    assert face.face.name == "s = 0 (not left through)"  # u = 0 there: s' = -(F + T_L)/J - a_d + lambda e2
    from smc_mujoco.studies.replay import replay

    r = replay(sc, "Theta", face.counterexample)
    assert r["left"] and r["min_margin"] < 0
    assert next(s for s in cert.sets if s.name == "Omega").verdict == "proved"


def test_e_per_makes_the_sets_everywhere(tmp_path, capsys):
    path = _write(tmp_path, "tight.toml", E_PER)
    sim = _json(capsys, ["simulate", "--config", str(path), "--quiet"])
    assert sim["delta"] == pytest.approx(0.004, rel=1e-12)
    assert sim["sets"]["Delta"]["label"] == "Δδ = {|e1| < 0.0001, |s| ≤ 0.004}"
    assert main(["certify", "--config", str(path), "--json"]) in (0, 1)
    out = json.loads(capsys.readouterr().out)
    assert out["law"]["k"] > 0 and set(out["sets"]) == {"Gamma", "Delta"}
    exp = parse_experiment(E_PER, source="tight.toml")
    (delta,) = [s for s in sets_for(exp.scenario) if s.name == "Delta"]
    assert (delta.e1_max, delta.s_hi) == (1e-4, pytest.approx(0.004, rel=1e-15))
    mc = _json(capsys, ["montecarlo", "--config", str(path), "--n", "4", "--duration", "0.05", "--quiet"])
    assert mc["sets"]["Delta"]["label"] == delta.label
    check = tmp_path / "check"
    assert main(["check", str(path), "--out", str(check), "--n", "2", "--search-plants", "0", "--no-mujoco",
                 "--duration", "0.2"]) in (0, 1)  # fmt: skip
    capsys.readouterr()
    report = json.loads((check / "report.json").read_text())
    labels = {s["name"]: s["label"] for s in report["design"]["sets"]}
    assert labels["Delta"] == delta.label


def test_designed_gains_round_relative_to_the_bound():
    assert round_gain(0.2366, 1.01) == 0.24  # 2 significant digits up: never a whole N m for a small servo
    assert (round_gain(40.69, 1.01), round_gain(44.12, 1.01), round_gain(56.25, 1.0)) == (42.0, 45.0, 57.0)
    assert round_gain(275.0, 1.01) == 280.0
    for case, k in (("A", 42.0), ("B", 45.0), ("C", 57.0)):
        assert design_case(case).k == k  # the paper's gains as before


def test_design_prints_the_gains_the_runs_use(tmp_path, capsys):
    text = SINE.format(a=0.05, f=2.0) + '[controller]\ncase = "A"\nk = "design"\ngamma = "design"\n'
    path = _write(tmp_path, "d.toml", text)
    exp = parse_experiment(text, source="d.toml")
    assert main(["design", "--config", str(path)]) == 0
    out = capsys.readouterr().out
    assert f"{exp.scenario.gamma:.6g}" in out.split("gamma used")[1].split("\n")[0]
    assert f"{exp.scenario.k:.6g}" in out.split("k used")[1].split("\n")[0]


def test_the_library_warns_as_the_commands_do():
    sc = SCENARIOS["A-origin"].replace(plant=SCENARIOS["A-origin"].plant.replace(Fs=30.0))
    with warnings.catch_warnings(record=True) as got:
        warnings.simplefilter("always")
        tr = engines.simulate(sc, duration=0.01)
    messages = [str(w.message) for w in got if issubclass(w.category, DesignWarning)]
    assert tr.steps > 0 and len(messages) == 1 and "does not meet k > pi h / (2 atan(gamma delta))" in messages[0]
    with warnings.catch_warnings(record=True) as quiet:
        warnings.simplefilter("always")
        engines.simulate(SCENARIOS["A-origin"], duration=0.01)
    assert not [w for w in quiet if issubclass(w.category, DesignWarning)]


def test_a_sampled_controller_is_proved_at_its_period_or_not_covered():
    # the band condition proves A-origin's Delta up to a hold of 1.58e-5 s (certify --largest-period, measured)
    a = certify(SCENARIOS["A-origin"].replace(sample_rate=100_000.0))
    assert [s.verdict for s in a.sets] == ["proved", "proved"] and a.sample_period == 1e-5
    assert "held over 1e-05 s" in a.sets[1].covers
    slow = certify(SCENARIOS["A-origin"].replace(sample_rate=20_000.0))
    assert [s.verdict for s in slow.sets] == ["not covered", "not covered"]
    assert "band condition" in slow.sets[1].reason
    b = certify(SCENARIOS["B-1"].replace(sample_rate=100_000.0))
    assert b.sets[0].name == "Theta" and b.sets[0].verdict == "not covered"  # a held sgn law crosses s = 0


def test_a_friction_mode_the_proof_does_not_model_is_not_covered():
    cert = certify(SCENARIOS["A-origin"], friction="native")
    assert {s.verdict for s in cert.sets} == {"not covered"}
    assert "not Eq. 27's law" in cert.sets[0].reason


def test_a_profile_reference_is_proved_over_its_whole_duration(tmp_path, capsys):
    t = np.linspace(-0.1, 3.0, 311)
    xd = 0.05 * np.sin(2 * np.pi * 0.5 * t) ** 2
    csv = tmp_path / "profile.csv"
    csv.write_text("t,x_d\n" + "".join(f"{float(a)!r},{float(b)!r}\n" for a, b in zip(t, xd, strict=True)))
    path = _write(tmp_path, "p.toml", '[reference]\nkind = "file"\nfile = "profile.csv"\n[run]\nduration = 3.0\n')
    cert_path = tmp_path / "p.cert.json"
    out = _json(capsys, ["certify", "--config", str(path), "--certificate", str(cert_path)])
    assert out["sets"]["Delta"]["verdict"] == "proved" and out["reference"]["domain"] == [0.0, 3.0]
    assert len(out["reference"]["sha256"]) == 64
    assert main(["certify", "--check", str(cert_path), "--config", str(path)]) == 0
    capsys.readouterr()
    csv.write_text(csv.read_text() + "3.01,0.0\n")  # the profile changed after the proof
    assert main(["certify", "--check", str(cert_path)]) == 1
    assert "differs from the one proved" in capsys.readouterr().out
