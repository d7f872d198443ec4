"""``smc-mujoco check``: the ledger of any design, in both engines and over its box."""

from __future__ import annotations

import json
import math

import pytest

from smc_mujoco.cli import main
from smc_mujoco.studies.ledger import runs as ledger_runs
from smc_mujoco.studies.ledger.report import ledger

#: A design of one's own: a plant unlike Table 1, designed gains, a sine reference, a per-parameter box.
OWN = """
[plant]
J = 0.5
Fc = 10.0
TL = 1.0
[box]
rel = 0.2
TL = [0.5, 2.0]
J = [0.45, 0.6]
[controller]
case = "A"
law = "atan"
k = "design"
gamma = "design"
u_max = 60.0
[reference]
kind = "sine"
amplitude = 0.05
frequency = 2.0
[run]
duration = 3.0
"""


def _check(capsys, *argv: str) -> tuple[int, dict]:
    code = main(["check", *argv, "--json"])
    out, _ = capsys.readouterr()
    return code, json.loads(out)


def _claims(report: dict) -> dict[str, dict]:
    return {c["key"]: c for c in report["claims"]}


def test_init_edit_check_a_design_of_ones_own(tmp_path, capsys):
    path = tmp_path / "mine.toml"
    assert main(["init", str(path)]) == 0
    text = path.read_text()
    for table in ("[plant]", "[box]", "[controller]", "[reference]", "[run]"):  # the edit: own tables replace init's
        assert table in text
    path.write_text(OWN)
    capsys.readouterr()
    code, rep = _check(capsys, str(path), "--out", str(tmp_path / "out"), "--n", "4")
    assert code == 0
    c = _claims(rep)
    assert rep["design"]["reference"] == "sine" and rep["settings"]["period_s"] == 0.5
    assert rep["design"]["box"]["ranges"] == {"J": [0.45, 0.6], "TL": [0.5, 2.0]}
    assert rep["engines"] == {"ode": "run", "mujoco/callback": "run"}
    agree = c["engines-agree"]["columns"]["mujoco/callback"]
    assert agree["verdict"] == "holds" and agree["values"]["max_abs_delta_e1"] < 1e-14  # rounding
    inv = c["invariance"]
    assert inv["columns"]["ode"]["value"] == pytest.approx(inv["columns"]["mujoco/callback"]["value"], rel=1e-9)
    assert inv["box"]["n_runs"] == 2 ** 5 + 4 and inv["verdict"] == "holds"
    # the analytic check and the proof take the file's sine over its period (0.5 s), not Eq. 29
    assert inv["columns"]["analytic"]["verdict"] == "holds" and inv["columns"]["proof"]["verdict"] == "holds"
    assert inv["columns"]["proof"]["values"]["Delta"]["margin"] > 1.0  # measured 1.312 N m at u_max = 60 N m
    att = c["attractiveness"]["columns"]["design"]["values"]
    w = 2 * math.pi * 2.0
    assert (att["vd_max"], att["ad_max"]) == (w * 0.05, w * w * 0.05)
    assert c["control-bound"]["bound"] == 60.0
    assert c["control-bound"]["notes"] == ["Vacuous for the design: the controller clips u to u_max = 60 N m, so this "
                                           "holds by construction; it checks the implementation (the clip in both "
                                           "engines)."]  # fmt: skip
    assert c["periodic"]["verdict"] == "holds"
    out = tmp_path / "out"
    assert {p.name for p in out.iterdir()} == {"report.json", "report.md", "report.html", "mine.rrd", "figures"}
    assert sorted(p.name for p in (out / "figures").iterdir()) == ["phase.png", "tracking.png"]
    assert json.loads((out / "report.json").read_text())["claims"][1]["key"] == "invariance"
    assert "| 2 | Gamma, Delta hold the error" in (out / "report.md").read_text()


def test_a_start_outside_delta_is_reached_and_a_low_gain_fails(tmp_path, capsys):
    path = tmp_path / "reach.toml"
    path.write_text('[controller]\nlaw = "atan"\n[start]\ne0 = [0.003, 0.0]\n[run]\nduration = 1.0\n')
    code, rep = _check(capsys, str(path), "--out", str(tmp_path / "a"), "--n", "0", "--no-mujoco")
    c = _claims(rep)
    reach = c["reaching"]["columns"]["ode"]
    # s(0) = 25 * 0.003 rad/s lies outside Gamma too: Gamma is reached first, then Delta, and neither is left
    assert reach["verdict"] == "holds" and 0 < reach["values"]["t_Gamma"] < reach["values"]["t_Delta"] < 0.5
    assert reach["value"] == reach["values"]["t_Delta"]
    assert c["invariance"]["verdict"] == "not run"  # no set of the design holds e(0)
    assert code == 0
    code, rep = _check(capsys, str(path), "--out", str(tmp_path / "b"), "--n", "0", "--no-mujoco", "--k", "30")
    assert code == 1 and _claims(rep)["attractiveness"]["verdict"] == "fails"
    assert rep["engines"]["mujoco/callback"] == "not run: not requested"


@pytest.fixture(scope="module")
def paper_runs():
    return ledger_runs.collect_runs(quick=True, n_samples=2, engines=("ode",))


def test_check_of_the_papers_case_a_gives_the_papers_numbers(paper_runs, tmp_path, capsys):
    paper = {c["key"]: c for c in ledger(paper_runs)["claims"]}
    path = tmp_path / "a.toml"
    assert main(["init", str(path)]) == 0
    st = paper_runs.settings
    argv = ("--out", str(tmp_path / "out"), "--n", "0", "--no-mujoco", "--dt", repr(st["dt_nominal_s"]),
            "--duration", repr(st["duration_nominal_s"]))  # fmt: skip
    capsys.readouterr()
    _, rep = _check(capsys, str(path), *argv)
    mine = _claims(rep)
    design_a = paper["design"]["details"]["A"]
    att = mine["attractiveness"]["columns"]["design"]["values"]
    assert (att["h"], att["k"]) == (design_a["h"], design_a["k"])  # claim 1: h and k of case A
    inv = mine["invariance"]["columns"]
    assert inv["ode"]["values"]["Delta"] == paper["delta-invariant"]["columns"]["ode"]["values"]["A-origin"]  # claim 2
    assert inv["ode"]["values"]["max_abs_e1"] == paper["fig2-3-maxima"]["columns"]["ode"]["values"]["max_abs_e1"]
    assert inv["ode"]["values"]["max_abs_e2"] == paper["fig2-3-maxima"]["columns"]["ode"]["values"]["max_abs_e2"]
    assert inv["analytic"]["values"]["k_critical"] == paper_runs.invariance["A-origin"].k_critical
    assert inv["proof"]["values"]["Delta"]["verdict"] == paper_runs.proofs.sets["A-origin"]["Delta"]["verdict"]
    assert mine["control-bound"]["notes"] == []  # no actuator limit: |u| <= k is the law's, not a clip's


def test_a_design_still_settling_at_its_horizon_just_fails_the_periodic_claim(tmp_path, capsys):
    """lambda = 10 from e1(0) = 0.03 rad over 3 s: the last period still differs from the one before by about 3e-3
    of the orbit's amplitude (measured), three times the 1e-3 tolerance. A tolerance loosened 100x would pass it."""
    from smc_mujoco.sim.experiment import template

    text = (template().replace("lambda = 25.0 ", "lambda = 10.0 ").replace("e0 = [0.0, 0.0] ", "e0 = [0.03, 0.0] ")
            .replace("duration = 5.0 ", "duration = 3.0 "))  # fmt: skip
    path = tmp_path / "settling.toml"
    path.write_text(text)
    code, rep = _check(capsys, str(path), "--out", str(tmp_path / "out"), "--n", "0", "--search-plants", "0",
                       "--no-mujoco")  # fmt: skip
    per = _claims(rep)["periodic"]
    col = per["columns"]["ode"]
    assert code == 1 and per["verdict"] == "fails" and col["verdict"] == "fails"
    assert 2e-3 < col["value"] < 6e-3  # about 3.3e-3 (at 1 ms samples of the ODE with dt = 5e-5 s)
    assert col["margin"] == pytest.approx(1 - col["value"] / 1e-3, rel=1e-9)  # the tolerance: 1e-3 of the amplitude
