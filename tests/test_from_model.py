"""Your MJCF's own physics: its bodies, armature, damping, frictionloss and gear in the design and both engines."""

from __future__ import annotations

import numpy as np
import pytest

from smc_mujoco.errors import UsageError
from smc_mujoco.servo.scenario import SCENARIOS
from smc_mujoco.sim.engines import simulate
from smc_mujoco.sim.experiment import read_experiment
from smc_mujoco.theory.design import design_case
from smc_mujoco.theory.sets import case_sets

#: A rotor of two bodies (a disc and an arm welded to it) with armature, damping and dry friction.
MJCF = """<mujoco model="my servo">
  <worldbody>
    <body name="rotor">
      <joint name="axis" type="hinge" axis="0 0 1" damping="1.2" frictionloss="9.0" armature="0.05"/>
      <geom type="cylinder" size="0.1 0.02" mass="4"/>
      <body name="arm" pos="0.2 0 0"><geom type="box" size="0.1 0.02 0.02" mass="1.5"/></body>
    </body>
  </worldbody>
  <actuator><motor name="drive" joint="axis" gear="{gear}"/></actuator>
</mujoco>
"""
#: disc 4 * 0.1^2 / 2, arm 1.5 (0.2^2 + (0.2^2 + 0.04^2) / 12), armature 0.05
J_FILE = 4 * 0.01 / 2 + 1.5 * (0.04 + (0.04 + 0.0016) / 12) + 0.05

EXP = """
[controller]
case = "A"
law = "atan"
k = "design"
gamma = "design"
[reference]
kind = "sine"
amplitude = 0.05
frequency = 2.0
[run]
duration = 0.4
[model]
file = "my_servo.xml"
from_model = true
"""


def _experiment(tmp_path, gear):
    (tmp_path / "my_servo.xml").write_text(MJCF.format(gear=gear))
    (tmp_path / "exp.toml").write_text(EXP)
    return read_experiment(tmp_path / "exp.toml")


@pytest.mark.parametrize("gear", [1.0, 2.5])
def test_the_design_and_the_sets_are_those_of_the_files_values(tmp_path, gear):
    exp = _experiment(tmp_path, gear)
    p = exp.scenario.plant
    assert p.J == pytest.approx(J_FILE / gear, rel=1e-12)
    assert (p.sigma, p.Fc) == pytest.approx((1.2 / gear, 9.0 / gear), rel=1e-15)
    vd, ad = exp.signal.bounds()
    d = design_case("A", box=exp.box, reference_bounds=(vd, ad))
    assert (exp.scenario.k, exp.gains.h) == (d.k, d.h)
    assert case_sets(exp.scenario).design.h == d.h
    assert d.h != design_case("A", reference_bounds=(vd, ad)).h  # not Table 1's plant


@pytest.mark.parametrize("gear", [1.0, 2.5])
def test_mujoco_with_the_files_physics_is_the_ode_of_its_values(tmp_path, gear):
    exp = _experiment(tmp_path, gear)
    a = simulate(exp.scenario, engine="ode")
    b = simulate(exp.scenario, engine="mujoco", model_path=exp.model_path, from_model=True)
    np.testing.assert_allclose(b.e1, a.e1, atol=1e-14, rtol=0)
    np.testing.assert_allclose(b.e2, a.e2, atol=1e-12, rtol=0)
    np.testing.assert_allclose(b.u, a.u, atol=1e-9, rtol=0)
    # the recorded friction is referred to the motor command, as the ODE's; the file's frictionloss is
    # zeroed in the built model (Eq. 27 in the callback counts Fc once)
    np.testing.assert_allclose(b.friction, a.friction, atol=1e-9, rtol=0)


def test_the_built_model_keeps_the_files_bodies_and_gear_and_zeroes_its_friction(tmp_path):
    import mujoco

    from smc_mujoco.sim.mujoco.model import build_model, load_servo_spec
    from smc_mujoco.sim.mujoco.physics import read_servo_physics

    exp = _experiment(tmp_path, 2.5)
    physics = read_servo_physics(exp.model_path)
    spec = load_servo_spec(exp.model_path, from_model=True)
    m = build_model(spec, [exp.scenario] * 2, friction="callback", dt=1e-4, physics=physics)
    assert m.nbody == 1 + 2 * 2 and m.nu == 2  # the disc and the arm of each copy
    np.testing.assert_array_equal(m.actuator_gear[:, 0], [2.5, 2.5])
    np.testing.assert_array_equal(m.dof_armature, [0.05, 0.05])
    np.testing.assert_array_equal(m.dof_damping, [0.0, 0.0])
    np.testing.assert_array_equal(m.dof_frictionloss, [0.0, 0.0])
    native = build_model(spec, [exp.scenario], friction="native", dt=1e-4, physics=physics)
    assert (native.dof_damping[0], native.dof_frictionloss[0]) == (1.2, 9.0)  # MuJoCo's own dry friction
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    assert np.diag(M) == pytest.approx([J_FILE, J_FILE], rel=1e-12)


def test_a_plant_that_is_not_the_files_is_refused(tmp_path):
    exp = _experiment(tmp_path, 1.0)
    other = exp.scenario.replace(plant=exp.scenario.plant.replace(J=0.3))
    with pytest.raises(UsageError, match=r"J=0.3 is not the model file's J=0.1352"):
        simulate(other, engine="mujoco", model_path=exp.model_path, from_model=True, duration=0.01)
    with pytest.raises(UsageError, match="from_model=True applies to the mujoco engine only"):
        simulate(exp.scenario, engine="ode", from_model=True)


def test_karnopp_with_a_gear_is_refused(tmp_path):
    exp = _experiment(tmp_path, 2.5)
    with pytest.raises(UsageError, match="friction='karnopp' needs gear 1"):
        simulate(exp.scenario, engine="mujoco", model_path=exp.model_path, from_model=True, friction="karnopp")


def test_a_model_with_a_second_joint_is_refused(tmp_path):
    (tmp_path / "two.xml").write_text(
        '<mujoco><worldbody><body><joint name="a" type="hinge"/><geom size="0.1" mass="1"/>'
        '<body pos="0.3 0 0"><joint name="b" type="hinge"/><geom size="0.1" mass="1"/></body></body></worldbody>'
        '<actuator><motor joint="a"/></actuator></mujoco>'
    )
    sc = SCENARIOS["A-origin"]
    with pytest.raises(UsageError, match="needs the hinge as its only joint"):
        simulate(sc, engine="mujoco", model_path=tmp_path / "two.xml", from_model=True, duration=0.01)


def test_the_command_line_reads_the_files_physics(tmp_path, capsys, monkeypatch):
    import json

    from smc_mujoco.cli import main

    exp = _experiment(tmp_path, 1.0)
    monkeypatch.chdir(tmp_path)
    argv = ["simulate", "--scenario", "A-origin", "--model", "my_servo.xml", "--from-model", "--duration", "0.2"]
    assert main([*argv, "--json"]) == 0
    ode = json.loads(capsys.readouterr().out)
    assert main([*argv, "--engine", "mujoco", "--json"]) == 0
    mj = json.loads(capsys.readouterr().out)
    assert mj["max_abs_e1"] == pytest.approx(ode["max_abs_e1"], abs=1e-14)
    sc = SCENARIOS["A-origin"].replace(plant=SCENARIOS["A-origin"].plant.replace(J=J_FILE, sigma=1.2, Fc=9.0))
    assert ode["max_abs_e1"] == pytest.approx(float(np.max(np.abs(simulate(sc, duration=0.2).e1))), abs=0)
    assert exp.physics.J == pytest.approx(J_FILE, rel=1e-12)
