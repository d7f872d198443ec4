"""compare: both engines at the same step, differences over every step, metrics and set verdicts side by side."""

from __future__ import annotations

import json
import re

import pytest

from smc_mujoco.cli import main
from smc_mujoco.servo.scenario import SCENARIOS
from smc_mujoco.studies.compare import (
    METRIC_FIELDS,
    THETA_SGN_NOTE,
    compare,
    format_table,
    theta_exit_explained,
)
from smc_mujoco.theory.sets import sets_for


def test_callback_mode_differences_are_rounding():
    r = compare("A-origin", duration=0.3)
    assert (r["scenario"], r["friction"], r["ode_friction"]) == ("A-origin", "callback", "callback")
    assert r["steps"] * r["dt"] == pytest.approx(0.3)
    # The same RK4 in both engines: measured e1 1.1e-17 rad (one or two ulps of x ~ 0.03 rad), e2 1.4e-15 rad/s,
    # u 4.2e-12 N m (e2's rounding through the law's slope k gamma / pi ~ 2000), F 6.7e-13 N m; bounds ~100x.
    assert r["max_abs_delta_e1"] <= 1e-15 and r["max_abs_delta_e2"] <= 1e-13
    assert r["max_abs_delta_u"] <= 5e-10 and r["max_abs_delta_friction"] <= 1e-10
    assert set(r["metrics"]) == set(METRIC_FIELDS)
    row = r["metrics"]["max_abs_e1"]
    assert row["delta"] == row["mujoco"] - row["ode"] and abs(row["delta"]) <= 1e-15
    assert r["metrics"]["tail_max_abs_e1"] == {"ode": None, "mujoco": None, "delta": None}  # no tail in 0.3 s
    assert set(r["sets"]) == {"Gamma", "Delta"} and r["verdicts_agree"]


def test_native_mode_is_compared_with_the_papers_law():
    r = compare(SCENARIOS["B-1"], friction="native", duration=0.2)
    assert r["ode_friction"] == "callback"
    assert 1e-8 < r["max_abs_delta_e1"] < 2e-6  # measured 5.1e-7 rad
    assert r["max_abs_delta_friction"] > 1.0  # frictionloss holds up to Fc where Eq. 27 gives 0 at rest
    assert r["sets"]["Omega"]["agree"] and r["sets"]["Omega"]["mujoco_inside"]


def test_karnopp_mode_compares_with_the_odes_karnopp():
    r = compare("C-1", friction="karnopp", duration=0.2)
    assert r["ode_friction"] == "karnopp" and r["max_abs_delta_e1"] <= 1e-15  # measured 6.9e-18 rad


def test_table_lists_every_metric():
    text = format_table(compare("C-1", duration=0.1, dt=2e-5))
    assert "dt = 2e-05 s" in text and "max |delta e1|" in text
    for key in METRIC_FIELDS:
        assert key in text


def test_cli_compare_json_and_bad_options(capsys, tmp_path):
    assert main(["compare", "--scenario", "B-1", "--duration", "0.05", "--dt", "1e-5", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["dt"] == 1e-5 and r["steps"] == 5000 and r["max_abs_delta_e1"] <= 1e-15  # measured 6.9e-18 rad
    for argv, needle in [
        (["--friction", "glue"], "friction='glue'"),
        (["--model", str(tmp_path / "none.xml")], "does not exist"),
        (["--dt", "-1"], "dt="),
    ]:
        code = main(["compare", "--scenario", "B-1", "--duration", "0.05", *argv])
        err = capsys.readouterr().err
        assert code == 2 and err.count("\n") == 1 and needle in err, err


# --------------------------------------------------------------------------- Theta under sgn, and progress


def test_theta_left_under_sgn_says_why_and_which_claim_covers_it(capsys):
    r = compare("B-1", duration=0.05)
    th = r["sets"]["Theta"]
    assert r["law"] == "sgn" and not th["ode_inside"] and not th["mujoco_inside"]
    assert th["ode_worst_face"] == th["mujoco_worst_face"] == "s_lo"  # B-1 starts at s0 = 0.875 > 0: face s = 0
    assert th["why"] == THETA_SGN_NOTE and "claim 5" in THETA_SGN_NOTE
    assert "why" not in r["sets"]["Omega"]  # Omega is two-sided: the chatter stays inside it
    (line,) = [x for x in format_table(r).splitlines() if x.lstrip().startswith("Θ")]
    assert "ode LEFT" in line and line.endswith(f"<- {THETA_SGN_NOTE}")


def test_a_real_exit_is_not_explained_away():
    sc = SCENARIOS["B-1"]
    th = next(st for st in sets_for(sc) if st.name == "Theta")
    assert th.s_lo == 0.0 and th.s_hi > 0
    assert theta_exit_explained("sgn", th, "s_lo")
    assert not theta_exit_explained("sgn", th, "s_hi")  # through |s| = |s0|: Theta's bound broken
    assert not theta_exit_explained("sgn", th, "e1")  # Eq. 10's bound broken
    assert not theta_exit_explained("atan", th, "s_lo")  # no chatter without sgn
    om = next(st for st in sets_for(sc) if st.name == "Omega")
    assert not theta_exit_explained("sgn", om, "s_lo")
    # the atan law from the same start: a boundary layer, not chatter, so no note
    r = compare(sc.replace(law="atan", gamma=141.0), duration=0.05)
    assert "why" not in r["sets"]["Theta"]


def test_simulate_says_why_in_the_theta_line_and_in_json(capsys):
    assert main(["simulate", "--scenario", "B-3", "--duration", "0.2", "--quiet"]) == 0
    out, err = capsys.readouterr()
    (line,) = [x for x in out.splitlines() if x.startswith("set Theta")]
    assert "LEFT at" in line and line.endswith(f"<- {THETA_SGN_NOTE}") and err == ""
    assert main(["simulate", "--scenario", "B-3", "--duration", "0.2", "--json", "--quiet"]) == 0
    sets = json.loads(capsys.readouterr().out)["sets"]
    assert sets["Theta"]["why"] == THETA_SGN_NOTE and "why" not in sets["Omega"]


STAGE = re.compile(r"^\[(compare|simulate)\] (ode|mujoco) \([a-z-]+\)(, \d+ steps)?: \d+\.\d s$")


@pytest.mark.parametrize("json_flag", [["--json"], []])
def test_compare_progress_is_a_line_per_engine_off_a_terminal(capsys, json_flag):
    assert main(["compare", "--scenario", "B-1", "--duration", "0.05", *json_flag]) == 0
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 2 and all(STAGE.match(x) for x in err), err
    assert err[0].startswith("[compare] mujoco (callback): ")
    assert err[1].startswith("[compare] ode (callback), 5000 steps: ")


def test_quiet_silences_progress_and_a_terminal_gets_a_bar(capsys, monkeypatch):
    for argv in (["compare", "--scenario", "B-1"], ["simulate", "--scenario", "B-1", "--engine", "mujoco"]):
        assert main([*argv, "--duration", "0.05", "--quiet"]) == 0
        assert capsys.readouterr().err == ""
    assert main(["simulate", "--scenario", "B-1", "--duration", "0.05", "--json"]) == 0
    (line,) = capsys.readouterr().err.splitlines()
    assert STAGE.match(line) and line.startswith("[simulate] ode (callback): ")
    import smc_mujoco.progress as progress

    monkeypatch.setattr(progress, "is_terminal", lambda: True)
    assert main(["simulate", "--scenario", "B-1", "--duration", "0.05"]) == 0
    err = capsys.readouterr().err
    assert "[simulate] ode (callback): 100%|" in err and not STAGE.search(err.splitlines()[-1])
    assert main(["simulate", "--scenario", "B-1", "--duration", "0.05", "--json"]) == 0  # --json: the line, no bar
    err = capsys.readouterr().err
    assert "%|" not in err and STAGE.match(err.strip())
