"""The robustness sweep: parsing --vary, the claims' margins, the frontier's bisection, the outputs."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from smc_mujoco.cli import main
from smc_mujoco.errors import UsageError
from smc_mujoco.servo.scenario import get_scenario
from smc_mujoco.studies import robustness as rb


def test_parse_vary_lists_and_ranges():
    assert rb.parse_vary("tau_e=0:5e-3:11") == ("tau_e", pytest.approx(list(np.arange(11) * 5e-4), abs=1e-18))
    assert rb.parse_vary("delay=0,1,2,3") == ("delay", [0, 1, 2, 3])
    assert rb.parse_vary("encoder_counts=4096:1024:4") == ("encoder_counts", [4096, 3072, 2048, 1024])
    name, vals = rb.parse_vary("shaft_k=inf,1e4,1e3")
    assert name == "shaft_k" and vals[0] == math.inf and vals[2] == 1e3
    with pytest.raises(UsageError, match="delay takes integers >= 0"):
        rb.parse_vary("delay=0,0.5")
    with pytest.raises(UsageError, match="the values must be finite numbers"):
        rb.parse_vary("tau_e=0,inf")


def test_sensor_parameters_sample_a_continuous_design():
    sc, var = rb.configure(get_scenario("A-origin"), "delay", 2)
    assert sc.sample_rate == rb.SENSOR_RATE and var.delay == 2
    sc, var = rb.configure(get_scenario("A-origin"), "tau_e", 1e-3)
    assert sc.sample_rate is None and var.tau_e == 1e-3


def _margins_at(sc, name, value, res):
    sc2, var = rb.configure(sc, name, value)
    m, _ = rb.evaluate(sc2, var, engine="ode", duration=res["duration"])
    return rb.margins(m, res["ideal"], res["k_bound"])


def test_the_frontier_is_bisected_to_its_tolerance():
    sc = get_scenario("A-origin")
    res = rb.run_robustness(sc, [("tau_e", [0.0, 2e-3])], duration=0.2)
    first = res["points"][0]["margins"]
    # the first point is the paper's plant itself: each ratio claim sits at 1 - 1/FACTOR
    assert first["max_e1"] == pytest.approx(1.0 - 1.0 / rb.FACTOR, abs=1e-15)
    assert first["tv"] == pytest.approx(1.0 - 1.0 / rb.FACTOR, abs=1e-15)
    tv = next(r for r in res["frontier"] if r["claim"] == "tv")
    assert tv["status"] == "bracketed" and tv["bracket"] == [0.0, 2e-3]
    lo, hi = tv["last_holds"], tv["first_fails"]
    assert 0.0 < lo < hi < 2e-3 and hi - lo <= rb.REFINE * 2e-3
    # the bracket is real: the claim holds at its lower end and fails at its upper one
    assert _margins_at(sc, "tau_e", lo, res)["tv"] >= 0.0
    assert _margins_at(sc, "tau_e", hi, res)["tv"] < 0.0
    assert res["first_failing"] == {"values": {"tau_e": 2e-3}}


def test_integer_frontier_ends_on_adjacent_values():
    sc = get_scenario("A-origin")
    res = rb.run_robustness(sc, [("delay", [0, 6])], duration=0.2)
    for row in res["frontier"]:
        if row["status"] == "bracketed":
            assert row["first_fails"] - row["last_holds"] == 1
            assert isinstance(row["last_holds"], int)
    assert any(r["status"] == "bracketed" for r in res["frontier"])


def test_two_parameters_give_a_grid_and_brackets():
    res = rb.run_robustness(get_scenario("A-origin"), [("tau_e", [0.0, 3e-3]), ("mgl", [0.0, 1.0])], duration=0.1)
    assert [p["values"] for p in res["points"]] == [
        {"tau_e": 0.0, "mgl": 0.0}, {"tau_e": 3e-3, "mgl": 0.0},
        {"tau_e": 0.0, "mgl": 1.0}, {"tau_e": 3e-3, "mgl": 1.0},
    ]  # fmt: skip
    assert {tuple(r["outer"].values()) for r in res["frontier"]} == {(0.0,), (1.0,)}
    assert all("tolerance" not in r for r in res["frontier"])


def test_engines_claim_runs_mujoco_on_the_nominal_plant():
    res = rb.run_robustness(get_scenario("A-origin"), [("shaft_k", [math.inf, 2000.0])], engine="both", duration=0.05)
    assert res["claims"][-1] == "engines"
    for p in res["points"]:
        assert p["metrics"]["agree"] <= rb.AGREE
        assert p["holds"]["engines"] is True


def test_command_writes_its_report(tmp_path, capsys):
    out = tmp_path / "rob"
    code = main(["robustness", "--scenario", "A-origin", "--vary", "tau_e=0,2e-3", "--duration", "0.1", "--out",
                 str(out), "--json", "--quiet"])  # fmt: skip
    assert code == 1  # a claim fails at tau_e = 2 ms (its first failing point is recorded)
    captured = capsys.readouterr()
    assert captured.err == ""
    printed = json.loads(captured.out)
    assert sorted(p.name for p in out.iterdir()) == ["first_failing.rrd", "frontier.png", "report.json", "report.md"]
    assert json.loads((out / "report.json").read_text()) == printed
    assert (out / "frontier.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    md = (out / "report.md").read_text()
    assert "| tv | - | bracketed |" in md


def test_a_decreasing_integer_sweep_is_bisected_too():
    res = rb.run_robustness(get_scenario("A-origin"), [("encoder_counts", [65536, 1024])], duration=0.2)
    inv = next(r for r in res["frontier"] if r["claim"] == "invariant")
    assert inv["status"] == "bracketed"
    assert inv["last_holds"] - inv["first_fails"] == 1


def test_the_ideal_of_a_sensor_sweep_is_the_sampled_controller():
    # delay = 0 on the sampled controller is the ideal itself: the ratio claims sit at 1 - 1/FACTOR
    res = rb.run_robustness(get_scenario("A-origin"), [("delay", [0, 1])], duration=0.1)
    assert res["points"][0]["margins"]["tv"] == pytest.approx(1.0 - 1.0 / rb.FACTOR, abs=1e-15)
    assert res["points"][0]["margins"]["max_e1"] == pytest.approx(1.0 - 1.0 / rb.FACTOR, abs=1e-15)


def test_fixed_fields_start_every_point():
    fixed = rb.parse_with(["shaft_d=0.5", "collocated=1", "load_share=0.25"], ["shaft_k"])
    assert (fixed.shaft_d, fixed.collocated, fixed.load_share) == (0.5, True, 0.25)
    sc, var = rb.configure(get_scenario("A-origin"), "shaft_k", 1e4, fixed)
    assert (var.shaft_k, var.shaft_d, var.collocated) == (1e4, 0.5, True)
    res = rb.run_robustness(get_scenario("A-origin"), [("shaft_k", [1e6, 1e5])], duration=0.05, fixed=fixed)
    assert res["fixed"] == {"shaft_d": 0.5, "collocated": True, "load_share": 0.25}
