"""The implicit discrete-time SMC: its formula, both engines, the flag and key, its errors and what the proofs say."""

from __future__ import annotations

import math

import numpy as np
import pytest

from smc_mujoco.errors import UsageError
from smc_mujoco.servo.control import SAT, SGN, implicit_control, sampled_control, smc_control
from smc_mujoco.servo.params import NOMINAL, UncertaintyBox
from smc_mujoco.servo.scenario import Scenario, get_scenario
from smc_mujoco.sim import ode
from smc_mujoco.sim.batch import prepare
from smc_mujoco.sim.experiment import experiment_to_toml, parse_experiment, template
from smc_mujoco.sim.mujoco import engine as mj
from smc_mujoco.sim.variants import mujoco as vm
from smc_mujoco.sim.variants import ode as vo
from smc_mujoco.sim.variants.variant import Variant

# a design of round numbers for the hand computations: k = 45 N m, lambda = 25 1/s, Ts = 0.5 ms, J_n = 0.01 kg m^2
K, LAM, TS, JN, GAM = 45.0, 25.0, 5e-4, 0.01, 141.0


def test_implicit_sgn_is_the_deadbeat_torque_near_zero_at_hand_computed_points():
    # s~ = 0.01 + 5e-4 * 25 * 0.2 = 0.0125 rad/s; J_n s~ / Ts = 0.01 * 0.0125 / 5e-4 = 0.25 N m (inside [-45, 45])
    assert implicit_control(0.01, 0.2, SGN, K, 0.0, LAM, TS, JN, math.inf) == pytest.approx(-0.25, rel=1e-12)
    # s~ = -0.02 + 5e-4 * 25 * (-0.4) = -0.025 rad/s; torque 0.01 * 0.025 / 5e-4 = 0.5 N m, pushing s up
    assert implicit_control(-0.02, -0.4, SGN, K, 0.0, LAM, TS, JN, math.inf) == pytest.approx(0.5, rel=1e-12)


def test_implicit_sat_at_a_hand_computed_point():
    # s~ = 0.0125 rad/s; 1 + Ts k gamma / J_n = 1 + 5e-4 * 45 * 141 / 0.01 = 318.25;
    # u = -45 * 141 * 0.0125 / 318.25 = -0.249214... N m
    got = implicit_control(0.01, 0.2, SAT, K, GAM, LAM, TS, JN, math.inf)
    assert got == pytest.approx(-45.0 * 141.0 * 0.0125 / 318.25, rel=1e-12)
    assert got == pytest.approx(-0.2492144540, rel=1e-9)


@pytest.mark.parametrize("law", [SGN, SAT])
def test_far_from_the_surface_the_implicit_law_is_minus_k_sgn(law):
    # s~ = 3 rad/s: the deadbeat torque 0.01 * 3 / 5e-4 = 60 N m exceeds k, sat's argument 141 * 3 / 318 > 1
    for s in (3.0, -3.0, 50.0):
        got = implicit_control(s, 0.0, law, K, GAM, LAM, TS, JN, math.inf)
        assert got == -K * math.copysign(1.0, s)
        assert got == smc_control(s, SGN, K, GAM, math.inf)


def test_in_the_linear_regime_the_predicted_s_of_the_nominal_plant_is_zero_for_sgn():
    # nominal plant without friction or load, one period: s_{k+1} = s~ + Ts u / J_n (Euler of s' = u / J_n)
    for s, e2 in ((0.01, 0.2), (-0.003, 0.05), (0.0, -0.1)):
        u = implicit_control(s, e2, SGN, K, 0.0, LAM, TS, JN, math.inf)
        s_next = s + TS * LAM * e2 + TS * u / JN
        assert abs(s_next) <= 1e-15  # rounding of three products of order 1e-2


@pytest.mark.parametrize("s", [0.01, -0.5, 2.0, -7.0])
def test_implicit_sat_solves_its_backward_euler_equation(s):
    # s_{k+1} = s~ - (Ts / J_n) k sat(gamma s_{k+1}) with s_{k+1} = s~ + Ts u / J_n, in both regimes
    e2 = 0.3
    u = implicit_control(s, e2, SAT, K, GAM, LAM, TS, JN, math.inf)
    st = s + TS * LAM * e2
    s_next = st + TS * u / JN
    assert s_next == pytest.approx(st - TS / JN * K * min(max(GAM * s_next, -1.0), 1.0), abs=1e-12)


def test_implicit_law_is_bounded_by_k_monotone_and_clipped_by_u_max():
    grid = np.linspace(-5.0, 5.0, 2001)
    for law in (SGN, SAT):
        u = np.array([implicit_control(s, 0.0, law, K, GAM, LAM, TS, JN, math.inf) for s in grid])
        assert np.all(np.abs(u) <= K)
        assert np.all(np.diff(u) <= 0.0)  # non-increasing in s~ (here s~ = s)
        assert implicit_control(5.0, 0.0, law, K, GAM, LAM, TS, JN, 10.0) == -10.0
    assert sampled_control(0.01, 0.2, SGN, K, 0.0, LAM, math.inf, 0.0, JN) == -K  # Ts_implicit 0: the explicit law


def _b1(rate: float = 2000.0, disc: str = "implicit", **kw) -> Scenario:
    return get_scenario("B-1").replace(**{"sample_rate": rate, "discretization": disc, "duration": 0.3, **kw})


@pytest.mark.parametrize("law", ["sgn", "sat"])
def test_engines_agree_to_rounding_under_the_implicit_law(law):
    sc = _b1(law=law, gamma=141.0)
    a, b = ode.simulate(sc), mj.simulate(sc)
    # measured over 5 s on B-1: 7.2e-18 rad (sgn); the bound is the rounding level
    assert np.abs(a.x - b.x).max() <= 1e-15
    assert np.abs(a.u - b.u).max() <= 1e-9  # a torque of order 1 N m whose s differs by rounding


def test_variant_engines_take_the_same_implicit_law():
    sc = _b1(duration=0.1)
    var = Variant(velocity="difference")
    a, b = vo.simulate(sc, var), vm.simulate(sc, var)
    assert np.abs(a.x - b.x).max() <= 1e-12  # the variants' engines' own agreement level (tests/test_variants.py)
    explicit = vo.simulate(sc.replace(discretization="explicit"), var)
    assert a.stats["tv_u"][0] < 0.1 * explicit.stats["tv_u"][0]  # the law is in use: far less chattering


def test_implicit_removes_most_chattering_of_sgn_on_b1():
    ex, im = ode.simulate(_b1(disc="explicit")), ode.simulate(_b1())
    assert im.stats["tv_u"][0] < 0.1 * ex.stats["tv_u"][0]  # the 10x; measured 290x over 5 s
    assert ex.stats["max_abs_e1"][0] == pytest.approx(im.stats["max_abs_e1"][0], rel=1e-12)  # both start at 0.035


def test_the_implicit_law_predicts_with_the_nominal_inertia_not_the_plant_s():
    box = UncertaintyBox(nominal=NOMINAL, rel=0.2)
    heavy = _b1(plant=NOMINAL.replace(J=1.2 * NOMINAL.J), box=box, e0=(0.0, 0.01))
    b = prepare(heavy, friction="callback", modes=("callback",), dt=None, duration=None, stride=1,
                tail_from=0.1, stick_band=None)  # fmt: skip
    assert b.G[0, 5] == NOMINAL.J and b.G[0, 4] == 1.0 / 2000.0
    tr = ode.simulate(heavy)
    s0 = 0.01  # e0 = (0, 0.01): s = e2
    want = implicit_control(s0, 0.01, SGN, 45.0, 0.0, 25.0, 5e-4, NOMINAL.J, math.inf)
    assert tr.u[0, 0] == want
    assert want != implicit_control(s0, 0.01, SGN, 45.0, 0.0, 25.0, 5e-4, 1.2 * NOMINAL.J, math.inf)


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"discretization": "backward"}, r"discretization='backward' is not known; allowed: explicit, implicit"),
        ({"discretization": "implicit"}, r"discretization='implicit' needs a sampled controller"),
        ({"discretization": "implicit", "sample_rate": 2000.0, "law": "atan", "gamma": 141.0},
         r"discretization='implicit' has no form for law='atan'; allowed: sgn, sat"),
        ({"discretization": "implicit", "sample_rate": 2000.0, "law": "tanh", "gamma": 141.0},
         r"has no form for law='tanh'"),
    ],
)
def test_bad_discretizations_are_usage_errors(changes, match):
    with pytest.raises(UsageError, match=match):
        get_scenario("B-1").replace(**changes)


def test_implicit_super_twisting_is_a_usage_error():
    with pytest.raises(UsageError, match=r"discretization='implicit' has no form for the super-twisting law"):
        vo.simulate(_b1(duration=0.01), Variant(law="super-twisting", k1=1.0, k2=1.0))


def test_experiment_key_round_trips_and_the_template_prints_it():
    assert 'discretization = "explicit"' in template()
    text = template().replace('discretization = "explicit"', 'discretization = "implicit"')
    text = text.replace('law = "atan"', 'law = "sat"').replace("sample_rate = \"continuous\"", "sample_rate = 2000.0")
    exp = parse_experiment(text, source="t.toml")
    assert exp.controller.discretization == "implicit" and exp.scenario.discretization == "implicit"
    assert exp.scenario.implicit_period == 1.0 / 2000.0
    again = parse_experiment(experiment_to_toml(exp), source="t.toml")
    assert again.controller == exp.controller and again.scenario == exp.scenario


def test_bad_experiment_key_names_the_table_and_the_choices():
    with pytest.raises(UsageError, match=r"\[controller\] discretization.*\"explicit\" \| \"implicit\""):
        parse_experiment('[controller]\ndiscretization = "forward"\n', source="t.toml")
    with pytest.raises(UsageError, match=r"t.toml.*discretization='implicit' has no form for law='atan'"):
        parse_experiment('[controller]\nsample_rate = 1000\ndiscretization = "implicit"\n', source="t.toml")


def test_cli_flag_overrides_the_file_and_reaches_the_run(tmp_path, capsys):
    import json

    from smc_mujoco.cli import main

    cfg = tmp_path / "b.toml"
    cfg.write_text('[controller]\nlaw = "sgn"\ncase = "B"\nk = 45\nsample_rate = 2000\n[start]\ne0 = [0.035, 0]\n'
                   '[run]\nduration = 0.3\ntail_from = 0.2\n')  # fmt: skip
    tv = {}
    for disc in ("explicit", "implicit"):
        assert main(["simulate", "--config", str(cfg), "--discretization", disc, "--json"]) == 0
        out = json.loads(capsys.readouterr().out)
        tv[disc] = out["tv_u_per_s"]
        assert out["hold_bound"]["discretization"] == disc
    assert tv["implicit"] < 0.1 * tv["explicit"]
    assert main(["simulate", "--scenario", "B-1", "--discretization", "implicit", "--duration", "0.1"]) == 2
    assert "discretization='implicit' needs a sampled controller" in capsys.readouterr().err


def test_a_studys_replay_command_keeps_the_implicit_law(capsys):
    import json
    import shlex

    from smc_mujoco.cli import main
    from smc_mujoco.studies.mc_chunks import PLANT_COLUMNS
    from smc_mujoco.studies.mc_summary import replay_command

    sc = _b1(duration=0.2)
    tr = ode.simulate(sc)
    plant = {n: getattr(sc.plant, n) for n in PLANT_COLUMNS}
    cmd = replay_command(sc, plant, sc.e0, engine="ode", friction="callback", duration=0.2, dt=tr.dt)
    assert "--discretization implicit" in cmd
    assert main([*shlex.split(cmd)[1:], "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert got["tv_u_per_s"] == float(tr.stats["tv_u"][0]) / tr.duration  # the same run, bit for bit


def test_a_replay_of_an_off_nominal_plant_keeps_the_designs_inertia(capsys):
    """A study's plant J off the nominal: the replay's --param J moves the box, --law-inertia keeps the law's J_n."""
    import json
    import shlex

    from smc_mujoco.cli import main
    from smc_mujoco.studies.mc_chunks import PLANT_COLUMNS
    from smc_mujoco.studies.mc_summary import replay_command

    sc = _b1(duration=0.2)
    run = sc.replace(plant=sc.plant.replace(J=sc.plant.J * 1.2), box=sc.box)  # a box plant: the box stays nominal
    assert run.implicit_J == sc.plant.J
    tr = ode.simulate(run)
    plant = {n: getattr(run.plant, n) for n in PLANT_COLUMNS}
    cmd = replay_command(sc, plant, sc.e0, engine="ode", friction="callback", duration=0.2, dt=tr.dt)
    assert f"--law-inertia {sc.plant.J!r}" in cmd
    assert main([*shlex.split(cmd)[1:], "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert got["tv_u_per_s"] == float(tr.stats["tv_u"][0]) / tr.duration  # the same run, bit for bit
    without = shlex.split(cmd.replace(f" --law-inertia {sc.plant.J!r}", ""))  # the law would predict with 1.2 J
    assert main([*without[1:], "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["tv_u_per_s"] != got["tv_u_per_s"]
