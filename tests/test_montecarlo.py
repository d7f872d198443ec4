"""Monte Carlo over the box: seeded draws inside the set, exact verdicts, reproducibility, CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest

from smc_mujoco import cli
from smc_mujoco.errors import UsageError
from smc_mujoco.sim.scenario import SCENARIOS
from smc_mujoco.studies.montecarlo import draw_initial_errors, run_montecarlo, start_set


def test_initial_errors_lie_inside_the_start_set():
    st = start_set(SCENARIOS["B-2"])
    assert st.name == "Omega"
    e0 = draw_initial_errors(st, 2000, np.random.default_rng(3))
    assert st.contains(e0[:, 0], e0[:, 1]).all()
    # uniform in (e1, s): both coordinates fill their intervals
    s = e0[:, 1] + st.lam * e0[:, 0]
    assert s.min() < -0.8 and s.max() > 0.8 and np.abs(e0[:, 0]).max() > 0.034
    assert start_set(SCENARIOS["A-edge-pos"]).name == "Delta"


def test_same_seed_gives_bit_identical_numbers_and_another_seed_does_not():
    sc = SCENARIOS["A-origin"]
    a = run_montecarlo(sc, n=16, seed=7, duration=0.5)
    b = run_montecarlo(sc, n=16, seed=7, duration=0.5)
    c = run_montecarlo(sc, n=16, seed=8, duration=0.5)
    assert a["sets"] == b["sets"]
    assert a["sets"]["Delta"]["worst_margin"] != c["sets"]["Delta"]["worst_margin"]
    assert a["n_runs"] == 48 and a["n_vertices"] == 32


def test_paper_gains_keep_every_run_inside_delta():
    res = run_montecarlo(SCENARIOS["A-edge-neg"], n=40, seed=1, duration=1.0)
    d = res["sets"]["Delta"]
    assert d["started_inside"] == 1.0 and d["stayed_inside"] == 1.0 and d["n_left"] == 0
    assert d["earliest_exit"] is None and d["worst_margin"] >= 0
    assert res["plant_steps_per_s"] > 0 and res["steps"] * res["n_runs"] > 0


def test_a_gain_below_the_bound_loses_runs_and_names_the_worst_plant():
    sc = SCENARIOS["A-origin"].replace(k=25.0)
    res = run_montecarlo(sc, n=8, seed=0, duration=1.0)
    d = res["sets"]["Delta"]
    assert d["stayed_inside"] < 1.0 and d["n_left"] >= 1 and d["worst_margin"] < 0
    assert d["earliest_exit"] is not None and 0 < d["earliest_exit"] <= 1.0
    assert set(d["worst"]["plant"]) == {"J", "Fs", "Fc", "vs", "sigma", "TL"}
    assert d["worst"]["kind"] in ("vertex", "sample")


def test_c1_runs_enter_delta_from_omega():
    res = run_montecarlo(SCENARIOS["C-1"], n=8, seed=0, duration=1.0)
    assert res["sets"]["Omega"]["stayed_inside"] == 1.0
    assert res["sets"]["Delta"]["entered_and_stayed"] == 1.0


def test_b_reports_each_runs_own_theta():
    res = run_montecarlo(SCENARIOS["B-1"], n=8, seed=0, duration=1.2)
    th = res["sets"]["Theta"]
    assert th["bounds_hold_s0_above_chatter"] == 1.0
    assert res["sets"]["Omega"]["stayed_inside"] == 1.0


def test_bad_arguments_are_usage_errors():
    with pytest.raises(UsageError):
        run_montecarlo(SCENARIOS["A-origin"], n=-1)
    with pytest.raises(UsageError):
        run_montecarlo(SCENARIOS["A-origin"], engine="nope")
    with pytest.raises(UsageError):
        run_montecarlo(SCENARIOS["A-origin"].replace(case=""), n=1)


def test_cli_json(capsys):
    assert cli.main(["montecarlo", "--scenario", "A-origin", "--n", "4", "--duration", "0.3", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["scenario"] == "A-origin" and res["n_runs"] == 36 and res["sets"]["Delta"]["stayed_inside"] == 1.0
    assert cli.main(["montecarlo", "--scenario", "A-origin", "--n", "x"]) == 2


def test_mujoco_batch_agrees_with_the_ode():
    sc = SCENARIOS["A-origin"]
    a = run_montecarlo(sc, engine="ode", n=2, seed=5, duration=0.1)
    b = run_montecarlo(sc, engine="mujoco", n=2, seed=5, duration=0.1)
    # callback friction in MuJoCo under RK4 is the same arithmetic as the ODE kernel
    assert b["sets"]["Delta"]["worst_margin"] == pytest.approx(a["sets"]["Delta"]["worst_margin"], abs=1e-9)
    assert b["sets"]["Delta"]["worst"]["index"] == a["sets"]["Delta"]["worst"]["index"]
