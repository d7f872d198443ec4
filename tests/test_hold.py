"""The hold bound every sampled run states, its warning beyond it, and what the proofs say of the implicit law."""

from __future__ import annotations

import json

import numpy as np
import pytest

from smc_mujoco.cli import main
from smc_mujoco.errors import UsageError
from smc_mujoco.servo.params import NOMINAL
from smc_mujoco.servo.scenario import get_scenario
from smc_mujoco.sim import ode
from smc_mujoco.sim.experiment import parse_experiment, template
from smc_mujoco.studies.discretization import compare, markdown, ratios, sampled_markdown, sampled_report
from smc_mujoco.theory.certify import certify, law_of
from smc_mujoco.theory.enclosures import enclosure_of
from smc_mujoco.theory.hold import BOUND_RTOL, IMPLICIT_NOT_COVERED, hold_bound
from smc_mujoco.theory.regions import exact_sets, plants_of
from smc_mujoco.theory.sampled import implicit_saturates, prove_held, prove_held_implicit


@pytest.fixture
def own(tmp_path):
    """The ``smc-mujoco init`` template (case A, atan), shortened: an own design."""
    path = tmp_path / "own.toml"
    path.write_text(template().replace("duration = 5.0", "duration = 0.2"))
    return path


def test_beyond_the_hold_bound_a_simulate_warns_on_stderr_and_in_json(own, capsys):
    assert main(["simulate", "--config", str(own), "--sample-rate", "2000", "--json"]) == 0
    out, err = capsys.readouterr()
    warnings = [ln for ln in err.splitlines() if ln.startswith("smc-mujoco: warning: ")]
    beyond = [ln for ln in warnings if "is beyond the hold bound proved for Delta" in ln]
    assert len(beyond) == 1, err
    bound = json.loads(out)["hold_bound"]
    assert bound["verdict"] == "beyond" and bound["set_name"] == "Delta"
    # the bisection's bracket: proved below 5e-4 s, the smallest failed period above it (measured 1.58e-05 s)
    assert 0.0 < bound["proved_period"] < 5e-4
    assert bound["proved_period"] < bound["failed_period"] <= (1 + BOUND_RTOL) * bound["proved_period"]


def test_within_the_hold_bound_the_bound_is_stated_without_a_warning(capsys):
    assert main(["simulate", "--scenario", "B-1", "--sample-rate", "2000", "--duration", "0.2", "--engine", "ode"]) == 0
    out, err = capsys.readouterr()
    assert "hold bound: sample_rate=2000 Hz (hold 0.0005 s) is within the hold bound proved for Omega" in out
    assert "hold bound" not in err and "beyond" not in err


def test_a_continuous_run_states_no_hold_bound(capsys):
    assert main(["simulate", "--scenario", "B-1", "--duration", "0.05", "--engine", "ode", "--json"]) == 0
    assert "hold_bound" not in json.loads(capsys.readouterr().out)
    assert hold_bound(get_scenario("B-1")) is None


def test_the_implicit_law_is_proved_only_where_its_torque_saturates_in_the_band():
    sc = get_scenario("B-1").replace(sample_rate=2000.0, discretization="implicit")
    cert = certify(sc, budget=2000)
    got = {p.name: p for p in cert.sets}
    assert got["Theta"].verdict == "not covered"  # a one-sided set: the held law crosses s = 0
    assert got["Omega"].verdict == "proved" and "the implicit law" in got["Omega"].covers
    assert cert.as_dict()["discretization"] == "implicit"
    assert hold_bound(sc).verdict == "within" and "proved for the implicit law" in hold_bound(sc).line()
    # a nominal inertia 20 times smaller puts Omega's faces (|s| = 0.875) inside the deadbeat region
    # |s~| < k Ts / J_n = 45 * 5e-4 / 0.01 = 2.25 rad/s: the band argument does not carry over
    st = next(s for s in exact_sets(sc) if s.name == "Omega")
    args = (st, law_of(sc), plants_of(sc.box), enclosure_of(sc.reference), 5e-4)
    ok, gap = implicit_saturates(*args, 0.01)
    assert not ok and gap < -1.0
    res = prove_held_implicit(*args, 0.01, budget=2000)
    assert res.verdict == "not covered" and "deadbeat region" in res.reason
    assert prove_held(*args, budget=2000).verdict == "proved"  # the explicit law's proof, never reused for it


def test_no_run_from_omega_leaves_it_under_the_proved_implicit_law():
    sc = get_scenario("B-1").replace(sample_rate=2000.0, discretization="implicit", duration=0.5)
    n = NOMINAL
    plants = [n, n.replace(J=0.8 * n.J, Fs=1.2 * n.Fs, Fc=1.2 * n.Fc, sigma=1.2 * n.sigma, TL=1.2 * n.TL),
              n.replace(J=1.2 * n.J, Fs=0.8 * n.Fs, Fc=0.8 * n.Fc, sigma=0.8 * n.sigma, TL=0.8 * n.TL)]  # fmt: skip
    starts = [(0.035, -0.001), (-0.035, 0.001), (0.0, 0.874), (0.01, -1.124)]  # |s| <= 0.874 < 0.875
    batch = [sc.replace(plant=p, box=sc.box, e0=e0, design_e0=sc.design_e0) for p in plants for e0 in starts]
    tr = ode.simulate(batch)
    assert np.all(tr.stats["max_abs_s"] < 0.875) and np.all(tr.stats["max_abs_e1"] <= 0.035 + 1e-12)
    assert tr.n_plants == len(batch)


def test_a_certificate_of_the_explicit_law_does_not_check_for_the_implicit_one(tmp_path):
    from smc_mujoco.theory.certificate import check_certificate, write_certificate

    sc = get_scenario("B-1").replace(sample_rate=2000.0)
    path = write_certificate(tmp_path / "c.json", certify(sc, budget=2000))
    res = check_certificate(path, design=sc.replace(discretization="implicit"))
    assert not res.ok and any("the proofs are for the explicit law" in p for p in res.problems)


def test_invariance_and_certify_commands_state_the_implicit_laws_coverage(tmp_path, capsys):
    cfg = tmp_path / "b.toml"
    cfg.write_text('[controller]\nlaw = "sgn"\ncase = "B"\nk = 45\nsample_rate = 2000\ndiscretization = "implicit"\n'
                   '[start]\ne0 = [0.035, 0]\n')  # fmt: skip
    main(["invariance", "--config", str(cfg), "--json"])
    assert json.loads(capsys.readouterr().out)["sampled"]["verdict"] == "continuous law only; hold bound within"
    assert main(["certify", "--config", str(cfg), "--largest-period", "--set", "Omega", "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert got["verdict"] == "not covered" and got["reason"] == IMPLICIT_NOT_COVERED.removeprefix("not covered: ")


def test_the_comparison_rows_and_check_section():
    sc = get_scenario("B-1").replace(duration=1.5)
    rows = compare(sc, (2000.0,), engines=("ode", "mujoco"))
    assert [(r["rate_hz"], r["discretization"]) for r in rows] == [(2000.0, "explicit"), (2000.0, "implicit")]
    assert all(r["agreement"] <= 1e-15 for r in rows)  # measured 1.5e-16 (explicit), 7.2e-18 (implicit) over 5 s
    r = ratios(rows)[2000.0]
    assert r["tv_ratio"] > 10.0  # the bar; measured 290 over 5 s
    table = markdown(rows)
    assert table.count("\n| 2 kHz |") == 4
    section = sampled_report(sc.replace(sample_rate=2000.0))
    assert section["hold_bound"]["verdict"] == "within"
    assert section["comparison"]["rows"][1]["ode"] == rows[1]["ode"]  # the same run, the same bits
    assert "## Sampled controller" in sampled_markdown(section)


def test_the_comparison_refuses_a_law_without_an_implicit_form():
    sc = parse_experiment(template(), source="t").scenario
    with pytest.raises(UsageError, match=r"law='atan' has no implicit form to compare; allowed: sgn, sat"):
        compare(sc, (1000.0,), engines=("ode",))
    assert sampled_report(sc.replace(sample_rate=1000.0))["comparison"] is None


def test_design_sample_rate_suggests_the_bound_and_a_falsifying_replay(own, capsys):
    import shlex

    assert main(["design", "--config", str(own), "--sample-rate", "2000", "--json"]) == 0
    hold = json.loads(capsys.readouterr().out)["hold"]
    assert hold["suggested_period"] == hold["bound"]["proved_period"] < 5e-4
    assert hold["suggested_rate_hz"] == pytest.approx(1.0 / hold["suggested_period"], rel=1e-12)
    assert hold["falsified"] and hold["replay"].startswith("smc-mujoco simulate --config ")
    # the replay leaves Delta, as the advice says
    assert main([*shlex.split(hold["replay"])[1:], "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["sets"]["Delta"]["inside"] is False


def test_design_sample_rate_within_the_bound_needs_no_run(capsys):
    assert main(["design", "--case", "B", "--sample-rate", "2000", "--json"]) == 0
    hold = json.loads(capsys.readouterr().out)["hold"]
    assert hold["bound"]["verdict"] == "within" and hold["runs"] == 0 and not hold["falsified"]
    assert hold["suggested_period"] >= 5e-4


def test_a_rate_above_the_step_rule_runs_one_step_per_period():
    from smc_mujoco.sim.timestep import choose_dt, default_dt

    sc = get_scenario("A-origin").replace(sample_rate=100000.0, duration=0.01)
    assert default_dt(sc) > 1e-5  # the RK4 rule alone would step past a sample
    h, n = choose_dt([sc], None, None)
    assert h == pytest.approx(1e-5, rel=1e-12) and n == 1000
    with pytest.raises(UsageError, match=r"dt=0.0001 is longer than the controller period 1e-05 s"):
        choose_dt([sc], 1e-4, None)


def test_check_reports_the_sampled_section(tmp_path, capsys):
    cfg = tmp_path / "b.toml"
    cfg.write_text('[controller]\nlaw = "sgn"\ncase = "B"\nk = 45\nsample_rate = 2000\n[start]\ne0 = [0.035, 0]\n'
                   '[run]\nname = "b1s"\nduration = 1.5\n')  # fmt: skip
    main(["check", str(cfg), "--out", str(tmp_path / "out"), "--n", "0", "--search-plants", "0", "--no-mujoco"])
    capsys.readouterr()
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    sampled = report["sampled"]
    assert sampled["rate_hz"] == 2000.0 and sampled["hold_bound"]["verdict"] == "within"
    rows = sampled["comparison"]["rows"]
    assert [r["discretization"] for r in rows] == ["explicit", "implicit"]
    assert sampled["comparison"]["ratios"]["tv_ratio"] > 10.0  # measured 279 over 2 s
    md = (tmp_path / "out" / "report.md").read_text()
    assert "## Sampled controller" in md and "| 2 kHz | implicit | ode |" in md


def test_montecarlo_states_the_hold_bound_in_json_and_warns_beyond_it(own, capsys):
    main(["montecarlo", "--config", str(own), "--sample-rate", "2000", "--n", "2", "--duration", "0.05", "--json"])
    out, err = capsys.readouterr()
    assert json.loads(out)["hold_bound"]["verdict"] == "beyond"
    assert sum("is beyond the hold bound proved for Delta" in ln for ln in err.splitlines()) == 1
