"""The servo metrics on hand-made responses with known values, simulate's report of them and check's claims."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from smc_mujoco.servo.moves import Move
from smc_mujoco.sim.servo_metrics import move_metrics, servo_metrics, worst

DT = 1e-4
T = np.arange(0.0, 3.0 + DT / 2, DT)
TAU = 0.1
ONE = Move(0.0, 0.0, 0.0, 1.0, math.inf)  # an ideal step of 1 rad at 0: the move "ends" where it starts


def test_a_first_order_response_has_rise_tau_ln9_and_settles_at_tau_ln50():
    x = 1.0 - np.exp(-T / TAU)
    (row,) = move_metrics(T, x, x - 1.0, [ONE])
    # crossings interpolated linearly: the error is of order x'' DT^2 / 8 / x' ~ DT^2 / (8 TAU), far below 1e-6 s
    assert row["rise_time"] == pytest.approx(TAU * math.log(9.0), abs=1e-6)
    # settling: the first sample inside the band, so within one sample DT after the exact time
    for band, key in ((0.02, "settling_time_2"), (0.05, "settling_time_5")):
        exact = TAU * math.log(1.0 / band)
        assert exact <= row[key] <= exact + DT
    assert row["overshoot_pct"] == 0.0


def test_an_underdamped_response_overshoots_by_exp_of_minus_pi_zeta_over_sqrt():
    zeta, wn = 0.3, 20.0
    wd = wn * math.sqrt(1 - zeta**2)
    x = 1.0 - np.exp(-zeta * wn * T) * (np.cos(wd * T) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * T))
    (row,) = move_metrics(T, x, x - 1.0, [ONE])
    exact = 100.0 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2))
    # the sampled peak misses the true one by at most x'' (DT/2)^2 / 2 = wn^2 e^(...) DT^2 / 8: below 1e-5 (in %)
    assert row["overshoot_pct"] == pytest.approx(exact, abs=1e-5)


def test_dwell_errors_and_the_steady_state_are_read_in_their_windows():
    move = Move(0.0, 1.0, 0.0, 0.5, 2.0)
    nxt = Move(2.0, 2.5, 0.5, 0.0, math.inf)
    x = np.interp(T, [0.0, 1.0, 2.0, 2.5, 3.0], [0.0, 0.5, 0.5, 0.0, 0.0])
    e1 = np.zeros_like(T)
    e1[(T >= 1.2) & (T < 1.3)] = 3e-3  # a 3 mrad bump inside the first dwell [1, 2)
    e1[T >= 1.9] = 1e-4  # the last 10 % of that dwell: 1.9 s to 2 s
    e1[T >= 2.0] = 0.0
    e1[T >= 2.8] = -2e-4  # the second dwell [2.5, 3]: its last 10 % starts at 2.95 s
    rows = move_metrics(T, x, e1, [move, nxt])
    assert rows[0]["dwell_error"] == 3e-3 and rows[0]["steady_state_error"] == pytest.approx(1e-4, rel=1e-12)
    assert rows[1]["dwell_error"] == 2e-4 and rows[1]["steady_state_error"] == pytest.approx(2e-4, rel=1e-12)
    assert rows[1]["distance"] == -0.5 and rows[1]["rise_time"] == pytest.approx(0.4, abs=1e-9)  # 10 % to 90 % of 0.5 s


def test_a_response_that_never_settles_or_a_move_past_the_run_has_none():
    x = 1.0 - np.exp(-T / 10.0)  # tau = 10 s: at 3 s it has covered 26 %
    (row,) = move_metrics(T, x, x - 1.0, [ONE])
    assert row["rise_time"] is None and row["settling_time_2"] is None
    assert worst([row], "settling_time_2") == (math.inf, 0)  # no bound holds a move that never settles
    (late,) = move_metrics(T, x, x, [Move(2.0, 4.0, 0.0, 1.0, math.inf)])
    assert late["rise_time"] is None and "before the move ends at 4 s" in late["why"]


MOVE_FILE = """
[box]
vary = []
[reference]
kind = "move"
distance = 0.3
v_max = 1.5
a_max = 15.0
dwell = 0.3
[run]
duration = 1.0
engine = "ode"
"""


@pytest.fixture(scope="module")
def move_runs():
    from smc_mujoco.sim.experiment import parse_experiment
    from smc_mujoco.studies.ledger.design_runs import MujocoColumns, collect_design_runs

    exp = parse_experiment(MOVE_FILE, source="move.toml")
    return collect_design_runs(exp.scenario, n_samples=0, mujoco=MujocoColumns(run=False))


@pytest.mark.parametrize("key", ["rise_time_max", "steady_state_error_max", "dwell_error_max"])
def test_a_bound_just_above_the_worst_move_holds_and_just_below_fails(move_runs, key):
    from smc_mujoco.sim.servo_metrics import BOUNDED, MetricBounds
    from smc_mujoco.studies.ledger.servo_claims import servo_claims

    tr = move_runs.nominal["ode"]
    measured, _ = worst(move_metrics(tr.t, tr.x[0], tr.e1[0], move_runs.scenario.reference.moves()), BOUNDED[key])
    assert math.isfinite(measured) and measured > 0
    for factor, verdict in ((1 + 1e-9, "holds"), (1 - 1e-9, "fails")):
        (evaluate,) = servo_claims(MetricBounds(((key, measured * factor),)))
        claim = evaluate(move_runs)
        assert claim.id == 8 and claim.key == key and claim.bound == measured * factor
        col = claim.columns["ode"]
        assert col.value == measured and col.verdict == verdict
        assert col.margin == pytest.approx(1 - 1 / factor, rel=1e-6)


def test_a_zero_bound_holds_only_zero_and_a_missing_metric_fails():
    from smc_mujoco.studies.ledger.servo_claims import metric_margin

    assert metric_margin(0.0, 0.0) == 0.0 and metric_margin(1e-12, 0.0) == -1.0
    assert metric_margin(math.inf, 1.0) == -1.0 and metric_margin(0.25, 1.0) == 0.75


def test_the_claims_of_a_reference_without_moves_do_not_run(move_runs):
    import dataclasses

    from smc_mujoco.servo.references import PaperReference
    from smc_mujoco.sim.servo_metrics import MetricBounds
    from smc_mujoco.studies.ledger.servo_claims import servo_claims

    runs = dataclasses.replace(move_runs, scenario=move_runs.scenario.replace(reference=PaperReference()))
    (evaluate,) = servo_claims(MetricBounds((("overshoot_max", 5.0),)))
    col = evaluate(runs).columns["ode"]
    assert col.verdict == "not run" and "no moves to measure" in col.why


def test_simulate_prints_the_metrics_of_a_move_and_suggests_karnopp(capsys):
    from smc_mujoco.cli import main

    flag = "move:distance=0.3,v_max=1.5,a_max=15,dwell=0.3"
    assert main(["simulate", "--scenario", "A-origin", "--reference", flag, "--duration", "1", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "settle 2% s" in out and "--friction karnopp" in out
    assert main(["simulate", "--scenario", "A-origin", "--reference", flag, "--duration", "1", "--quiet", "--json",
                 "--friction", "karnopp"]) == 0  # fmt: skip
    got = json.loads(capsys.readouterr().out)
    assert "friction_note" not in got and len(got["servo_metrics"]["moves"]) == 1
    # x_d of the move itself: 10 % (0.03 rad) at sqrt(2 0.03 / 15) after its start, 90 % as long before its end
    rise = got["servo_metrics"]["moves"][0]["rise_time"]
    duration = 2 * 1.5 / 15 + (0.3 - 1.5**2 / 15) / 1.5  # accelerate, cruise, decelerate: 0.3 s
    exact = duration - 2 * math.sqrt(2 * 0.03 / 15)
    assert rise == pytest.approx(exact, abs=2e-3)  # the servo lags x_d by at most its max |e1| / v_max ~ 1 ms


def test_servo_metrics_report_the_worst_move():
    x = np.interp(T, [0.0, 1.0, 2.0, 2.2, 3.0], [0.0, 0.5, 0.5, 0.0, 0.0])

    class Tr:
        t, e1 = T, np.zeros((1, T.size))

    Tr.x = x[None]

    class Ref:
        @staticmethod
        def moves():
            return (Move(0.0, 1.0, 0.0, 0.5, 2.0), Move(2.0, 2.2, 0.5, 0.0, math.inf))

    got = servo_metrics(Tr, Ref)
    assert got["worst"]["rise_time"] == {"value": pytest.approx(0.8, abs=1e-9), "move": 0}


def test_check_lists_the_files_bounds_as_claims(tmp_path, capsys):
    from smc_mujoco.cli import main

    path = tmp_path / "move.toml"
    path.write_text(MOVE_FILE + "[metrics]\nrise_time_max = 0.05\ndwell_error_max = 0.01\n", encoding="utf-8")
    code = main(["check", str(path), "--out", str(tmp_path / "out"), "--n", "0", "--search-plants", "0",
                 "--no-mujoco", "--json"])  # fmt: skip
    report = json.loads(capsys.readouterr().out)
    claims = {c["key"]: c for c in report["claims"]}
    # the move's own 10-90 % rise is 0.3 s - 2 sqrt(2 0.03 / 15) = 0.17 s, so a 0.05 s bound fails; 10 mrad holds
    assert claims["rise_time_max"]["bound"] == 0.05 and claims["rise_time_max"]["verdict"] == "fails"
    assert claims["dwell_error_max"]["bound"] == 0.01 and claims["dwell_error_max"]["verdict"] == "holds"
    assert [c["id"] for c in report["claims"]][-2:] == [8, 9] and code == 1


def test_an_ideal_step_leaves_invariance_not_covered_and_is_judged_by_its_metrics():
    from smc_mujoco.sim.experiment import parse_experiment
    from smc_mujoco.studies.ledger.design_claims import claim_invariance
    from smc_mujoco.studies.ledger.design_runs import MujocoColumns, collect_design_runs

    text = '[box]\nvary = []\n[reference]\nkind = "step"\namplitude = 0.01\nt_step = 0.2\n[run]\nduration = 0.6\n'
    sc = parse_experiment(text, source="step.toml").scenario
    runs = collect_design_runs(sc, n_samples=0, mujoco=MujocoColumns(run=False))
    claim = claim_invariance(runs)
    # e1 jumps by 0.01 rad, 11 times Delta's half-width pi/3600: the run leaves the set, which no proof says it keeps
    assert {c.verdict for c in claim.columns.values()} == {"not run"}
    assert all("not covered: an ideal step" in c.why for c in claim.columns.values())
    tr = runs.nominal["ode"]
    (row,) = move_metrics(tr.t, tr.x[0], tr.e1[0], runs.scenario.reference.moves())
    # measured after the jump: the servo covers the step (rise and 2 % settling both found within the 0.4 s left)
    assert 0 < row["rise_time"] < 0.4 and row["settling_time_2"] is not None and row["settling_time_2"] < 0.4
