"""The servo's physics as a model file states it: inertia, damping, dry friction and gear of the driven hinge.

A user's MJCF may carry more bodies on the rotor, armature, damping and frictionloss on the hinge, and a
gear on the motor. :func:`read_servo_physics` reads the numbers the paper's plant (Eq. 26) needs from it,
so the design, the sets and the ODE counterpart can use the model's own values instead of Table 1's.

How the gear enters: a motor applies the joint torque ``gear * ctrl``. With the controller writing its
output u (N m) to ``ctrl``, the hinge obeys ``J x'' = gear u - F(x') - T_L``; divided by the gear this is
Eq. 26 for the plant ``(J / gear) x'' = u - F / gear - T_L / gear``: every torque and the inertia are
referred to the motor command (:meth:`ModelPhysics.servo_params`). With gear 1 both readings coincide.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from smc_mujoco.errors import UsageError
from smc_mujoco.servo.params import ServoParams


@dataclass(frozen=True)
class ModelPhysics:
    """The driven hinge of a model file, in joint units (before the gear is taken into account).

    Attributes:
        path: the model file.
        joint: name of the hinge the motor drives ("" when unnamed).
        actuator: name of that motor ("" when unnamed).
        J: joint-space inertia at the hinge at the reference pose ``qpos0`` (0 for a hinge), armature
            included: every body the hinge carries, kg m^2.
        sigma: the hinge's viscous damping, N m s/rad.
        Fc: the hinge's dry friction (frictionloss), N m.
        armature: the hinge's armature (already inside ``J``), kg m^2.
        gear: joint torque per unit of motor command (the motor's gear), N m per N m.
    """

    path: str
    joint: str
    actuator: str
    J: float
    sigma: float
    Fc: float
    armature: float
    gear: float

    def servo_params(self, base: ServoParams) -> ServoParams:
        """The plant the controller sees: ``base`` with J, sigma, Fc from the model, all referred to the command.

        ``base`` supplies what a model file does not state (Fs, vs, T_L, as joint torques); J, sigma, Fc,
        Fs and T_L are divided by :attr:`gear` (see the module's docstring), vs is kept.

        Args:
            base: the plant whose Fs, vs and TL complete the model's values.
        """
        g = self.gear
        return base.replace(J=self.J / g, sigma=self.sigma / g, Fc=self.Fc / g, Fs=base.Fs / g, TL=base.TL / g)


def _name(model: mujoco.MjModel, kind: mujoco.mjtObj, i: int) -> str:
    return mujoco.mj_id2name(model, kind, i) or ""


def read_servo_physics(path: str | os.PathLike[str]) -> ModelPhysics:
    """Read the driven hinge's inertia, damping, dry friction and gear from an MJCF file.

    The model needs a hinge joint and exactly one motor acting on a hinge (a joint-transmission actuator
    with fixed gain 1, no bias and no activation dynamics, as ``<motor>`` declares). The inertia is the
    diagonal entry of the joint-space inertia matrix at the hinge (``mj_makeM`` at ``qpos0``, no forward
    dynamics, so no callback is called): the bodies the hinge carries plus its armature, with any other
    joint held still.

    Args:
        path: the MJCF file.

    Returns:
        the hinge's physics in joint units.

    Raises:
        UsageError: a missing or malformed file, or one without a hinge or without a motor on one.
    """
    p = Path(path)
    where = f"model file {str(p)!r}"
    if not p.is_file():
        raise UsageError(f"{where} does not exist; give an MJCF file with a hinge and a motor on it")
    from smc_mujoco.sim.mujoco.log import mujoco_warnings

    try:
        with mujoco_warnings(where):  # MuJoCo's own handler would write MUJOCO_LOG.TXT into the working folder
            model = mujoco.MjModel.from_xml_path(str(p))
    except ValueError as exc:
        raise UsageError(f"{where} is not a valid MJCF model: {' '.join(str(exc).split())}") from None
    hinges = [j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
    if not hinges:
        raise UsageError(f"{where} has no hinge joint; the servo needs a hinge and a motor acting on it")
    motors = [
        a
        for a in range(model.nu)
        if model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT and int(model.actuator_trnid[a, 0]) in hinges
    ]
    if not motors:
        raise UsageError(f"{where} has no actuator acting on a hinge; the servo needs a motor on its hinge")
    if len(motors) > 1:
        names = ", ".join(repr(_name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a)) for a in motors)
        raise UsageError(f"{where} has {len(motors)} actuators on hinges ({names}); the servo takes one motor")
    a = motors[0]
    act = _name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a) or f"#{a}"
    if not (
        model.actuator_gaintype[a] == mujoco.mjtGain.mjGAIN_FIXED
        and model.actuator_gainprm[a, 0] == 1.0
        and model.actuator_biastype[a] == mujoco.mjtBias.mjBIAS_NONE
        and model.actuator_dyntype[a] == mujoco.mjtDyn.mjDYN_NONE
    ):
        raise UsageError(
            f"{where}: actuator {act!r} on the hinge is not a motor (fixed gain 1, no bias, no dynamics); "
            "the servo needs a motor"
        )
    gear = float(model.actuator_gear[a, 0])
    if not (math.isfinite(gear) and gear > 0):
        raise UsageError(f"{where}: motor {act!r} has gear={gear!r}; the servo needs a gear > 0")
    j = int(model.actuator_trnid[a, 0])
    dof = int(model.jnt_dofadr[j])
    data = mujoco.MjData(model)
    data.qpos[:] = model.qpos0
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    mujoco.mj_makeM(model, data)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    J = float(M[dof, dof])
    if not J > 0:
        raise UsageError(f"{where}: the hinge carries no inertia (J = {J!r}); give its bodies mass or armature")
    return ModelPhysics(
        path=str(p),
        joint=_name(model, mujoco.mjtObj.mjOBJ_JOINT, j),
        actuator=_name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a),
        J=J,
        sigma=float(model.dof_damping[dof]),
        Fc=float(model.dof_frictionloss[dof]),
        armature=float(model.dof_armature[dof]),
        gear=gear,
    )
