"""Every study takes the experiment file: its reference, start, variant and friction, and replays that run as printed.

The newcomer servo of the reliability issue (J 0.002 kg m^2, Fs 0.08, Fc 0.05, vs 0.02, sigma 0.004, T_L 0.03 N m,
a 1 Hz 0.2 rad sine, designed k and gamma): check, robustness, montecarlo and falsify read the same design and
agree at tau_e = 0.
"""

from __future__ import annotations

import json
import shlex

import pytest

from smc_mujoco.cli import main
from smc_mujoco.sim.experiment import parse_experiment
from smc_mujoco.theory.certify import certify

NEWCOMER = """
[plant]
J = 0.002
Fs = 0.08
Fc = 0.05
vs = 0.02
sigma = 0.004
TL = 0.03
[controller]
case = "A"
law = "atan"
k = "design"
gamma = "design"
[reference]
kind = "sine"
amplitude = 0.2
frequency = 1.0
[run]
duration = 1.0
"""


@pytest.fixture()
def newcomer(tmp_path):
    path = tmp_path / "newcomer.toml"
    path.write_text(NEWCOMER, encoding="utf-8")
    return path


def _json(capsys, argv: list[str], code: int | tuple[int, ...] = 0) -> dict:
    got = main([*argv, "--json"])
    assert got in (code if isinstance(code, tuple) else (code,)), capsys.readouterr().err
    return json.loads(capsys.readouterr().out)


def _replays_as_printed(capsys, command: str, field: str, value: float) -> None:
    """The printed replay runs as printed and gives the study's number."""
    assert command.startswith("smc-mujoco simulate --config ")
    got = _json(capsys, [*shlex.split(command)[1:], "--quiet"])
    for key in field.split("."):
        got = got[key]
    assert got == pytest.approx(value, rel=1e-12, abs=1e-300)


def test_the_newcomers_studies_read_its_design_and_agree(newcomer, tmp_path, capsys):
    exp = parse_experiment(NEWCOMER, source="newcomer.toml")
    assert exp.gains.k_bound < exp.gains.k <= 1.25 * exp.gains.k_bound  # rounded relative to the bound
    assert exp.scenario.gamma == exp.gains.gamma  # the runs use the designed gamma itself, not a rounded one
    mc = _json(capsys, ["montecarlo", "--config", str(newcomer), "--n", "16", "--quiet"])
    delta = mc["sets"]["Delta"]
    assert delta["stayed_inside"] == 1.0
    _replays_as_printed(capsys, delta["worst"]["replay"], "sets.Delta.min_margin", delta["worst_margin"])
    fz = _json(capsys, ["falsify", "--config", str(newcomer), "--objective", "set_margin:Delta",
                        "--search-plants", "64", "--quiet"])  # fmt: skip
    w = fz["worst"]
    assert w["value"] >= 0  # the search over the box and Delta finds no start that leaves it either
    _replays_as_printed(capsys, w["replay"], w["replay_field"], w["value"] * w["replay_scale"])
    rb = _json(capsys, ["robustness", "--config", str(newcomer), "--vary", "tau_e=0,1e-4", "--quiet"])
    at0 = rb["points"][0]
    assert at0["values"] == {"tau_e": 0.0} and at0["holds"]["invariant"]  # the file's sine and start: it holds
    out = tmp_path / "check"
    report = _json(capsys, ["check", str(newcomer), "--out", str(out), "--n", "4", "--search-plants", "0"], (0, 1))
    inv = next(c for c in report["claims"] if c["key"] == "invariance")
    assert inv["columns"]["ode"]["verdict"] == "holds" and inv["columns"]["proof"]["verdict"] == "holds"
    # check and robustness run the same start over the same vertices: the same worst margin of Delta, up to their
    # steps (measured 0.256921 against 0.256949)
    assert inv["box"]["worst_margin"] == pytest.approx(at0["margins"]["invariant"], rel=1e-3)


def test_a_variant_in_the_file_runs_everywhere_and_leaves_the_proof_uncovered(tmp_path, capsys):
    path = tmp_path / "lag.toml"
    path.write_text('[variant]\ntau_e = 0.002\n[run]\nduration = 0.3\n', encoding="utf-8")
    sim = _json(capsys, ["simulate", "--config", str(path), "--engine", "ode", "--quiet"])
    ideal = _json(capsys, ["simulate", "--scenario", "A-origin", "--duration", "0.3", "--quiet"])
    # the motor lag is in the run: measured max|e1| 2.287e-4 rad against the ideal plant's 2.085e-4
    assert sim["max_abs_e1"] > 1.05 * ideal["max_abs_e1"]
    cmp = _json(capsys, ["compare", "--config", str(path)])
    assert cmp["max_abs_delta_e1"] < 1e-9  # both engines run the variant
    cert = _json(capsys, ["certify", "--config", str(path)], 1)
    assert {s["verdict"] for s in cert["sets"].values()} == {"not covered"}
    assert "variant" in cert["sets"]["Delta"]["reason"]
    report = _json(capsys, ["check", str(path), "--out", str(tmp_path / "c"), "--n", "0", "--no-mujoco"],
                   (0, 1))  # fmt: skip
    inv = next(c for c in report["claims"] if c["key"] == "invariance")
    assert inv["columns"]["proof"]["why"].startswith("not covered")
    assert report["settings"]["variant"] == {"tau_e": 0.002}


def test_a_bad_variant_key_is_one_line(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text('[variant]\ntau_e = -1.0\n', encoding="utf-8")
    assert main(["simulate", "--config", str(path)]) == 2
    err = capsys.readouterr().err
    want = f"smc-mujoco: error: {path}: [variant] tau_e=-1.0 is not allowed; allowed: a finite number >= 0"
    assert err.strip() == want


def test_check_friction_adds_the_column_and_holds_the_design_to_it(newcomer, tmp_path, capsys):
    report = _json(capsys, ["check", str(newcomer), "--out", str(tmp_path / "c"), "--n", "0", "--search-plants", "0",
                            "--friction", "karnopp", "--duration", "0.3"], (0, 1))  # fmt: skip
    assert report["engines"]["mujoco/karnopp"] == "run" and report["settings"]["friction"] == "karnopp"
    ctrl = next(c for c in report["claims"] if c["key"] == "control-bound")
    assert set(ctrl["columns"]) >= {"ode", "mujoco/callback", "mujoco/karnopp"}


def test_simulate_runs_the_files_engines(newcomer, capsys):
    both = _json(capsys, ["simulate", "--config", str(newcomer), "--duration", "0.2", "--quiet"])  # [run] engine both
    assert both["engine"] == "both" and set(both["engines"]) == {"ode", "mujoco"}
    assert both["agreement"]["max_abs_delta_e1"] < 1e-12
    assert both["engines"]["mujoco"]["engine"] == "mujoco"


def test_a_tampered_certificate_is_refused(tmp_path, capsys):
    from smc_mujoco.servo.scenario import SCENARIOS
    from smc_mujoco.theory.certificate import check_certificate, write_certificate

    path = write_certificate(tmp_path / "a.json", certify(SCENARIOS["A-origin"]))

    def tampered(change):
        data = json.loads(path.read_text())
        change(data)
        out = tmp_path / "t.json"
        out.write_text(json.dumps(data))
        return check_certificate(out)

    res = tampered(lambda d: d["design"].update(k=50.0))  # a valid proof of a stronger design, but not this one's
    assert not res.ok and any("edited after the proof" in p for p in res.problems)
    res = tampered(lambda d: d["design"].update(law="bang"))
    assert not res.ok and any("law 'bang' is not one the prover knows" in p for p in res.problems)
    res = tampered(lambda d: d["sets"][1]["faces"][0].update(margin=500.0))
    assert not res.ok and any("stated margin 500.0 N m is not its boxes' smallest bound" in p for p in res.problems)
    ok = check_certificate(path, design=SCENARIOS["A-origin"])
    assert ok.ok and ok.design["k"] == 42.0 and ok.design["law"] == "atan"
    other = check_certificate(path, design=SCENARIOS["A-origin"].replace(k=45.0))
    assert not other.ok and any("the design is not A-origin's" in p for p in other.problems)
    assert main(["certify", "--check", str(path)]) == 0
    shown = capsys.readouterr().out
    assert "design: atan, k = 42 N m, gamma = 141, lambda = 25" in shown and "reference: Eq. 29" in shown
