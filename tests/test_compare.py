"""compare: both engines at the same step, differences over every step, metrics and set verdicts side by side."""

from __future__ import annotations

import json

import pytest

from smc_mujoco.cli import main
from smc_mujoco.sim.scenario import SCENARIOS
from smc_mujoco.studies.compare import METRIC_FIELDS, compare, format_table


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
