"""Worst-case search: objectives, seeding, CMA-ES over the box and start set, replay, the Monte Carlo comparison."""

from __future__ import annotations

import json
import shlex

import numpy as np
import pytest

from smc_mujoco import cli
from smc_mujoco.errors import UsageError
from smc_mujoco.servo.scenario import SCENARIOS
from smc_mujoco.studies.falsify import corners, falsify, latin_hypercube, parse_objective
from smc_mujoco.theory.sets import start_set

SC = SCENARIOS["A-origin"]


def replay(res: dict, capsys) -> dict:
    """Run the worst run's replay command through the CLI; its ``simulate --json``."""
    cmd = shlex.split(res["worst"]["replay"])
    assert cmd[:2] == ["smc-mujoco", "simulate"]
    capsys.readouterr()
    assert cli.main([*cmd[1:], "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_objectives_name_their_column_and_direction():
    e1 = parse_objective("max_abs_e1", SC)
    assert (e1.column, e1.largest, e1.scale) == ("max_abs_e1", True, 1.0)
    m = parse_objective("set_margin:Delta", SC)
    assert (m.column, m.largest, m.replay_field) == ("Delta_margin", False, "sets.Delta.min_margin")
    s = parse_objective("max_abs_s_over_delta", SC)
    assert s.column == "max_abs_s" and s.scale == pytest.approx(25.0 * np.pi / 3600, rel=1e-15)
    d = parse_objective("set_drop:Gamma", SC)
    cols = {"Gamma_start_margin": np.array([1.0, 0.5]), "Gamma_margin": np.array([0.25, 0.5])}
    assert d.values(cols, 1.0).tolist() == [0.75, 0.0]
    t = parse_objective("reaching_time", SC)
    assert t.values({"reaching_time": np.array([0.01, np.nan])}, 0.5).tolist() == [0.01, 1.0]
    assert parse_objective("set_margin:Theta", SCENARIOS["B-1"]).column == "Theta_margin"


def test_bad_objectives_and_budgets_are_usage_errors():
    with pytest.raises(UsageError, match=r"--objective 'max_e' is not known; allowed: max_abs_e1"):
        parse_objective("max_e", SC)
    with pytest.raises(UsageError, match=r"set 'Omega' is not one of A-origin's sets; allowed: Gamma, Delta"):
        parse_objective("set_margin:Omega", SC)
    with pytest.raises(UsageError, match=r"needs a boundary layer delta \(cases A and C\); B-1 is case B"):
        parse_objective("max_abs_s_over_delta", SCENARIOS["B-1"])
    with pytest.raises(UsageError, match=r"Theta is each run's own set; use set_margin:Theta"):
        parse_objective("set_drop:Theta", SCENARIOS["B-1"])
    with pytest.raises(UsageError, match=r"--search-plants=63 must be an integer >= 64"):
        falsify(SC, "max_abs_e1", 63)


def test_seeding_points_fill_the_cube():
    c = corners(3)
    assert c.shape == (8, 3) and {tuple(r) for r in c} == {(a, b, d) for a in (0, 1) for b in (0, 1) for d in (0, 1)}
    pts = latin_hypercube(50, 7, np.random.default_rng(1))
    assert pts.shape == (50, 7) and pts.min() >= 0 and pts.max() < 1
    # one point in each of the 50 strata of every axis
    assert all(sorted(np.floor(pts[:, j] * 50).astype(int)) == list(range(50)) for j in range(7))


def test_the_search_beats_sampling_on_the_approach_to_delta_and_replays_exactly(capsys):
    res = falsify(SC, "set_drop:Delta", 160, duration=0.3, seed=2)
    w = res["worst"]
    assert res["evaluations"] <= 160 and res["cma_runs"] >= 1
    # the history only gets worse (larger drop) as the search goes on
    best = [h[1] for h in res["history"]]
    assert best == sorted(best) and best[-1] == w["value"]
    mc = res["montecarlo"]
    assert mc["n_runs"] == 160 and res["search_is_worse"] and w["value"] > mc["worst"]["value"]
    got = replay(res, capsys)
    # one plant alone runs the batch kernel's arithmetic: the same bits
    assert got["sets"]["Delta"]["start_margin"] - got["sets"]["Delta"]["min_margin"] == w["value"]
    again = falsify(SC, "set_drop:Delta", 160, duration=0.3, seed=2, compare=False)
    assert again["worst"]["value"] == w["value"] and again["worst"]["point"] == w["point"]


def test_max_abs_e1_is_worst_at_a_corner_and_the_search_finds_it(capsys):
    # 512 runs hold the 128 corners of the 5 plant parameters x (e1, s) of the start set
    res = falsify(SC, "max_abs_e1", 512, duration=0.3, seed=0)
    w = res["worst"]
    e1_max = start_set(SC).e1_max
    # the largest |e1| of any run is its start on the face |e1| = pi/3600: no run's error grows past its start
    assert w["at_corner"] and w["stage"] == "corner" and w["value"] == e1_max
    assert abs(w["e0"][0]) == e1_max
    assert res["montecarlo"]["worst"]["value"] < e1_max and res["search_is_worse"]
    got = replay(res, capsys)
    assert got["max_abs_e1"] == w["value"]


def test_a_generation_split_over_a_local_cluster_gives_the_same_search():
    one = falsify(SC, "max_abs_u", 96, duration=0.2, seed=5, compare=False)
    two = falsify(SC, "max_abs_u", 96, duration=0.2, seed=5, compare=False, workers=2)
    assert "LocalCluster" in two["where"]
    assert two["history"] == one["history"] and two["worst"]["point"] == one["worst"]["point"]


def test_cli_json(capsys):
    args = ["falsify", "--scenario", "A-origin", "--objective", "set_margin:Gamma", "--search-plants", "64"]
    args += ["--duration", "0.2"]
    assert cli.main([*args, "--json", "--quiet"]) == 0
    out, err = capsys.readouterr()
    res = json.loads(out)
    assert err == "" and res["objective"] == "set_margin:Gamma" and res["worse_is"] == "smaller"
    assert res["worst"]["value"] <= res["montecarlo"]["worst"]["value"]
    assert res["worst"]["replay"].startswith("smc-mujoco simulate --scenario A-origin --engine ode --duration 0.2 --dt")
