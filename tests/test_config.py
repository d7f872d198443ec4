"""``--config FILE.toml`` on the commands: the file's scenario, flags over it, the file's run options."""

from __future__ import annotations

import argparse
import json

import pytest

from smc_mujoco.cli import main
from smc_mujoco.commands.common import experiment_from_args, run_option
from smc_mujoco.errors import UsageError
from smc_mujoco.sim.experiment import read_experiment

OWN = """
[plant]
J = 0.5
Fc = 10.0
[box]
rel = 0.2
TL = [1.0, 3.0]
[controller]
case = "A"
law = "atan"
k = "design"
gamma = "design"
[run]
duration = 0.2
dt = 0.0002
tail_from = 0.1
"""


def _numbers(text: str) -> dict:
    data = json.loads(text)
    return {k: v for k, v in data.items() if "wall" not in k and "per_s" not in k and k != "rrd"}


def _run(capsys, *argv: str) -> str:
    assert main(list(argv)) == 0
    return capsys.readouterr().out


def _args(**given: object) -> argparse.Namespace:
    base = dict(scenario=None, config=None, param=None, law=None, k=None, gamma=None, lam=None, e0=None,
                u_max=None, sample_rate=None, duration=None)  # fmt: skip
    return argparse.Namespace(**{**base, **given})


def test_the_template_runs_as_the_papers_a_origin(tmp_path, capsys):
    path = tmp_path / "a.toml"
    assert main(["init", str(path)]) == 0
    capsys.readouterr()
    both = json.loads(_run(capsys, "simulate", "--config", str(path), "--duration", "0.3", "--json"))  # engine both
    by_file = _numbers(json.dumps(both["engines"]["ode"]))
    by_name = _numbers(_run(capsys, "simulate", "--scenario", "A-origin", "--duration", "0.3", "--json"))
    assert by_file == by_name
    assert by_file["duration"] == 0.3  # the flag over the file's 5 s
    assert both["engine"] == "both" and both["agreement"]["max_abs_delta_e1"] < 1e-15  # measured 1.1e-17 rad


def test_a_flag_is_applied_as_if_written_in_the_file(tmp_path):
    """--param J=0.8 re-designs k over the box about J = 0.8, as the edited file does."""
    path = tmp_path / "own.toml"
    path.write_text(OWN)
    edited = tmp_path / "edited.toml"
    edited.write_text(OWN.replace("J = 0.5", "J = 0.8").replace("case = ", "lambda = 30.0\ncase = "))
    exp = experiment_from_args(_args(config=str(path), param=["J=0.8"], lam=30.0))
    want = read_experiment(edited)
    assert exp.scenario.replace(name="x") == want.scenario.replace(name="x")
    assert exp.gains == want.gains
    assert exp.gains.k != read_experiment(path).gains.k  # the design did follow the heavier rotor
    assert exp.box.lower("TL") == 1.0 and exp.box.upper("J") == pytest.approx(0.96, rel=1e-15)


def test_run_options_come_from_the_file_unless_a_flag_is_given(tmp_path):
    path = tmp_path / "own.toml"
    path.write_text(OWN)
    exp = read_experiment(path)
    assert run_option(_args(dt=None), "dt", exp, None) == 0.0002
    assert run_option(_args(dt=0.001), "dt", exp, None) == 0.001
    assert run_option(_args(tail_from=None), "tail_from", exp, 1.0) == 0.1
    assert run_option(_args(engine=None), "engine", exp, "ode") == "ode"  # "both": the command's own
    assert run_option(_args(friction=None), "friction", None, "callback") == "callback"


def test_the_files_step_and_tail_window_reach_the_engine(tmp_path, capsys):
    path = tmp_path / "own.toml"
    path.write_text(OWN)
    sc = read_experiment(path).scenario
    by_file = _numbers(_run(capsys, "simulate", "--config", str(path), "--json"))
    assert by_file["dt"] == 0.0002 and by_file["steps"] == 1000
    from smc_mujoco.sim.engines import simulate
    from smc_mujoco.sim.metrics import summary

    direct = summary(simulate(sc, dt=0.0002, tail_from=0.1))
    assert by_file["tail_max_abs_e1"] == direct["tail_max_abs_e1"]


def _strip(obj):
    if isinstance(obj, dict):
        return {k: _strip(v) for k, v in obj.items() if "wall" not in k and "per_s" not in k}
    if isinstance(obj, list):
        return [_strip(v) for v in obj]
    return obj


def test_montecarlo_takes_the_plant_and_controller_flags(capsys):
    from smc_mujoco.files import jsonable
    from smc_mujoco.servo.scenario import get_scenario
    from smc_mujoco.studies.montecarlo import run_montecarlo

    common = ("montecarlo", "--scenario", "A-origin", "--n", "2", "--seed", "1", "--duration", "0.1", "--json")
    base = _strip(json.loads(_run(capsys, *common)))
    heavy = _strip(json.loads(_run(capsys, *common, "--param", "J=0.3", "--k", "60")))
    sc = get_scenario("A-origin")
    sc = sc.replace(plant=sc.plant.replace(J=0.3), k=60.0, duration=0.1)
    direct = _strip(json.loads(json.dumps(jsonable(run_montecarlo(sc, n=2, seed=1, duration=0.1)))))
    assert heavy == direct
    assert heavy != base


def test_design_reads_the_files_case_box_and_reference(tmp_path, capsys):
    path = tmp_path / "own.toml"
    path.write_text(OWN.replace('gamma = "design"', 'gamma = "design"\n[reference]\nkind = "sine"\namplitude = 0.1'))
    gains = read_experiment(path).gains
    out = json.loads(_run(capsys, "design", "--config", str(path), "--json"))
    assert (out["k"], out["h"], out["gamma"]) == (gains.k, gains.h, gains.gamma)
    paper = json.loads(_run(capsys, "design", "--case", "A", "--json"))
    assert paper["k"] == 42.0 and out["h"] != paper["h"]


def test_a_flag_the_model_gives_is_refused_with_from_model(tmp_path):
    (tmp_path / "m.xml").write_text(
        '<mujoco><worldbody><body><inertial pos="0 0 0" mass="1" diaginertia="0.3 0.3 0.3"/>'
        '<joint name="a" type="hinge" axis="0 0 1" damping="0.5" frictionloss="5"/></body></worldbody>'
        '<actuator><motor joint="a"/></actuator></mujoco>'
    )
    path = tmp_path / "m.toml"
    path.write_text('[model]\nfile = "m.xml"\nfrom_model = true\n')
    with pytest.raises(UsageError, match=r"--param J is read from the model while .* from_model = true"):
        experiment_from_args(_args(config=str(path), param=["J=0.4"]))
    exp = experiment_from_args(_args(config=str(path), param=["TL=1.5"]))
    assert exp.scenario.plant.J == pytest.approx(0.3, rel=1e-12) and exp.scenario.plant.TL == 1.5


def test_invariance_of_the_template_is_the_papers(tmp_path, capsys):
    path = tmp_path / "a.toml"
    assert main(["init", str(path)]) == 0
    capsys.readouterr()
    argv = ("--points", "11", "--phases", "50", "--json")
    by_file = json.loads(_run(capsys, "invariance", "--config", str(path), *argv))
    by_name = json.loads(_run(capsys, "invariance", "--scenario", "A-origin", *argv))
    assert by_file == by_name
