"""A model file's own physics: inertia (bodies and armature), damping, frictionloss and gear of the driven hinge."""

from __future__ import annotations

from pathlib import Path

import mujoco
import pytest

from smc_mujoco.errors import UsageError
from smc_mujoco.servo.params import NOMINAL
from smc_mujoco.sim.mujoco.physics import read_servo_physics

ROOT = Path(__file__).resolve().parent.parent


def servo_xml(*, inertia=0.2, damping=0.65, frictionloss=16.69, armature=0.0, gear=1.0, extra="", joint="hinge",
              actuator=None) -> str:  # fmt: skip
    act = actuator if actuator is not None else f'<motor name="motor" joint="{joint}" gear="{gear}"/>'
    return f"""<mujoco>
  <option gravity="0 0 0"/>
  <worldbody>
    <body name="rotor">
      <inertial pos="0 0 0" mass="1" diaginertia="{inertia} {inertia} {inertia}"/>
      <joint name="{joint}" type="hinge" axis="0 0 1" damping="{damping}" frictionloss="{frictionloss}"
             armature="{armature}"/>
      {extra}
    </body>
  </worldbody>
  <actuator>{act}</actuator>
</mujoco>
"""


def write(tmp_path: Path, text: str, name: str = "servo.xml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_the_project_model_holds_table_1():
    ph = read_servo_physics(ROOT / "models" / "servo.xml")
    assert (ph.J, ph.sigma, ph.Fc, ph.armature, ph.gear) == (0.2, 0.65, 16.69, 0.0, 1.0)
    assert (ph.joint, ph.actuator) == ("hinge", "motor")
    assert ph.servo_params(NOMINAL) == NOMINAL


def test_a_different_inertia_damping_and_frictionloss(tmp_path):
    ph = read_servo_physics(write(tmp_path, servo_xml(inertia=0.5, damping=1.2, frictionloss=3.0)))
    assert (ph.J, ph.sigma, ph.Fc) == (0.5, 1.2, 3.0)
    assert ph.servo_params(NOMINAL) == NOMINAL.replace(J=0.5, sigma=1.2, Fc=3.0)


def test_an_extra_body_on_the_rotor_adds_its_inertia_about_the_hinge(tmp_path):
    # a 2 kg point-like mass 0.3 m off the axis with its own 0.01 kg m^2: 0.2 + 0.01 + 2 * 0.3^2 (parallel axes)
    extra = '<body pos="0.3 0 0"><inertial pos="0 0 0" mass="2" diaginertia="0.01 0.01 0.01"/></body>'
    ph = read_servo_physics(write(tmp_path, servo_xml(extra=extra)))
    assert ph.J == pytest.approx(0.2 + 0.01 + 2 * 0.09, rel=1e-14)


def test_armature_is_part_of_the_inertia(tmp_path):
    ph = read_servo_physics(write(tmp_path, servo_xml(armature=0.05)))
    assert ph.armature == 0.05
    assert ph.J == pytest.approx(0.25, rel=1e-14)


def test_the_gear_refers_the_plant_to_the_motor_command(tmp_path):
    path = write(tmp_path, servo_xml(inertia=0.4, damping=1.0, frictionloss=0.0, gear=2.0))
    ph = read_servo_physics(path)
    assert ph.gear == 2.0
    plant = ph.servo_params(NOMINAL)
    assert (plant.J, plant.sigma, plant.Fc, plant.Fs, plant.TL, plant.vs) == (0.2, 0.5, 0.0, NOMINAL.Fs / 2, 1.0, 0.01)
    # MuJoCo agrees: a command u at rest accelerates the hinge by gear u / J = u / J_command
    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    data.ctrl[0] = 3.0
    mujoco.mj_forward(model, data)
    assert data.qacc[0] == pytest.approx(3.0 / plant.J, rel=1e-12)
    assert data.actuator_force[0] * ph.gear == pytest.approx(6.0, rel=1e-15)


def test_other_names_and_other_joints_are_fine(tmp_path):
    text = servo_xml(joint="shaft", actuator='<motor name="drive" joint="shaft"/>',
                     extra='<body pos="0.2 0 0"><joint type="slide" axis="1 0 0"/>'
                           '<inertial pos="0 0 0" mass="0.5" diaginertia="0.001 0.001 0.001"/></body>')  # fmt: skip
    ph = read_servo_physics(write(tmp_path, text))
    assert (ph.joint, ph.actuator) == ("shaft", "drive")
    assert ph.J == pytest.approx(0.2 + 0.001 + 0.5 * 0.04, rel=1e-14)  # the slide held still


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ('<mujoco><worldbody><body><freejoint/><geom size="0.1"/></body></worldbody></mujoco>',
         r"has no hinge joint; the servo needs a hinge and a motor acting on it"),
        (servo_xml(actuator=""), r"has no actuator acting on a hinge; the servo needs a motor on its hinge"),
        (servo_xml(actuator='<position name="pos" joint="hinge" kp="10"/>'),
         r"actuator 'pos' on the hinge is not a motor"),
        (servo_xml(actuator='<motor name="a" joint="hinge"/><motor name="b" joint="hinge"/>'),
         r"has 2 actuators on hinges \('a', 'b'\); the servo takes one motor"),
        (servo_xml(gear=-1.0), r"motor 'motor' has gear=-1.0; the servo needs a gear > 0"),
        ("<mujoco><worldbody>", r"is not a valid MJCF model"),
    ],
)  # fmt: skip
def test_models_the_servo_cannot_use_are_refused_in_one_line(tmp_path, text, match):
    with pytest.raises(UsageError, match=match) as info:
        read_servo_physics(write(tmp_path, text))
    assert "\n" not in str(info.value)


def test_a_missing_model_file(tmp_path):
    with pytest.raises(UsageError, match=r"model file '.*nothere.xml' does not exist"):
        read_servo_physics(tmp_path / "nothere.xml")
