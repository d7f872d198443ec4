"""The MuJoCo servo model: the MJCF file, its check, and the batch model built from it with MjSpec.

The physics model is a hinge with the rotor's inertia J that MuJoCo integrates with RK4. A batch of
N scenarios is one MjModel with N independent hinges (copies of the servo attached to one parent
spec), each with its own inertia, friction settings and control range; plant i is joint i, dof i and
actuator i, which is the layout the callbacks' kernels index by.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from smc_mujoco.errors import UsageError
from smc_mujoco.servo.scenario import Scenario
from smc_mujoco.sim.mujoco.kernels import MODE_IDS, MODE_NATIVE

if TYPE_CHECKING:
    from smc_mujoco.sim.mujoco.physics import ModelPhysics

#: The servo model shipped with the project: the repository's ``models/servo.xml`` (a source
#: checkout or an editable install), else the copy a wheel carries as ``smc_mujoco/models``.
DEFAULT_MODEL = next(
    (
        p
        for p in (
            Path(__file__).resolve().parents[3] / "models" / "servo.xml",
            Path(__file__).resolve().parents[2] / "models" / "servo.xml",
        )
        if p.is_file()
    ),
    Path(__file__).resolve().parents[3] / "models" / "servo.xml",
)
#: Names the engine looks for in a model file.
JOINT_NAME = "hinge"
ACTUATOR_NAME = "motor"
#: Spacing of the plants of a batch on the floor, m (for the viewer only).
_SPACING = 0.6
#: Batches up to this size keep the model's geoms; larger ones (Monte Carlo) drop them: they are for
#: the eye only (explicit inertial, no contacts) and cost a quarter of MuJoCo's step at N = 1000.
VISUAL_MAX_PLANTS = 32


def _compile(spec: mujoco.MjSpec) -> mujoco.MjModel:
    return spec.compile()


def load_servo_spec(
    model_path: str | Path | None = None, *, compiler: Callable[[mujoco.MjSpec], mujoco.MjModel] = _compile,
    from_model: bool = False,
) -> mujoco.MjSpec:  # fmt: skip
    """Parse and check a servo model file.

    The file must compile and hold exactly one joint, a hinge called ``hinge``, and exactly one
    actuator, a motor called ``motor`` on that joint with gear 1 (u is the joint torque). A model
    whose own physics is used (``from_model``) may name them as it likes and have any gear > 0
    (:func:`smc_mujoco.sim.mujoco.physics.read_servo_physics` checks the motor); the engine still
    needs the hinge to be its only joint and the motor its only actuator (plant i is joint i).

    Args:
        model_path: MJCF file; None for :data:`DEFAULT_MODEL`.
        compiler: how to compile a spec (:meth:`CallbackGuard.compile` inside a guard).
        from_model: check the file for :func:`build_model`'s ``physics`` (names and gear free).

    Returns:
        the parsed spec.

    Raises:
        UsageError: a missing, unreadable or malformed file, or one without that structure.
    """
    path = Path(DEFAULT_MODEL if model_path is None else model_path)
    if not path.is_file():
        raise UsageError(f"model file {str(path)!r} does not exist; give an MJCF file like models/servo.xml")
    try:
        spec = mujoco.MjSpec.from_file(str(path))
        model = compiler(spec)
    except ValueError as exc:
        raise UsageError(f"model file {str(path)!r} is not a valid MJCF model: {_one_line(exc)}") from None
    if from_model:
        from smc_mujoco.sim.mujoco.physics import read_servo_physics

        read_servo_physics(path)  # a hinge and one motor on it, or the one-line error saying what is lacking
        if model.njnt != 1 or model.nu != 1:
            raise UsageError(
                f"model file {str(path)!r} does not fit the servo engine: it needs the hinge as its only joint and "
                f"the motor as its only actuator (found {model.njnt} joints, {model.nu} actuators)"
            )
        return spec
    joint, act = spec.joint(JOINT_NAME), spec.actuator(ACTUATOR_NAME)
    problems = []
    if joint is None or model.njnt != 1 or joint.type != mujoco.mjtJoint.mjJNT_HINGE:
        problems.append(f"exactly one joint, a hinge named {JOINT_NAME!r} (found {model.njnt} joints)")
    if act is None or model.nu != 1:
        problems.append(f"exactly one actuator, named {ACTUATOR_NAME!r} (found {model.nu})")
    elif not (
        model.actuator_trntype[0] == mujoco.mjtTrn.mjTRN_JOINT
        and act.target == JOINT_NAME
        and model.actuator_gear[0, 0] == 1.0
        and model.actuator_gaintype[0] == mujoco.mjtGain.mjGAIN_FIXED
        and model.actuator_gainprm[0, 0] == 1.0
        and model.actuator_biastype[0] == mujoco.mjtBias.mjBIAS_NONE
        and model.actuator_dyntype[0] == mujoco.mjtDyn.mjDYN_NONE
    ):
        problems.append(f"actuator {ACTUATOR_NAME!r} must be a motor on joint {JOINT_NAME!r} with gear 1")
    if problems:
        raise UsageError(f"model file {str(path)!r} does not fit the servo engine: it needs {'; '.join(problems)}")
    return spec


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())


def build_model(
    spec: mujoco.MjSpec,
    scenarios: Sequence[Scenario],
    *,
    friction: str,
    dt: float,
    compiler: Callable[[mujoco.MjSpec], mujoco.MjModel] = _compile,
    physics: ModelPhysics | None = None,
) -> mujoco.MjModel:
    """One MjModel with an independent copy of the servo for each scenario.

    With ``physics`` (the file's own, :func:`smc_mujoco.sim.mujoco.physics.read_servo_physics`) each copy
    keeps the file's bodies, inertias, armature and gear; every scenario's plant must be the one the
    file states (J, sigma, Fc referred to the motor command). A spring or a joint limit is removed (Eq. 26
    has neither). Its damping and frictionloss are zeroed
    in callback and karnopp modes, where the passive callback applies the whole of Eq. 27 with the
    file's sigma and Fc (so they are not counted twice), and kept in the native modes, where MuJoCo's
    dry friction is the file's frictionloss.

    The physics of each copy comes from its scenario, not from the file: inertia J about every
    axis through the hinge (explicit inertial, so the arm geoms add nothing), no armature,
    spring or joint limit; damping and frictionloss by the friction mode; a control range
    when the scenario has an actuator limit. The model gets RK4, ``dt``, no gravity, and (in
    callback and karnopp modes) no constraint solver; in the native modes a constraint solve per plant
    (:func:`independent_constraint_solves`). Plant i is joint i, dof i, actuator i.
    A batch of more than :data:`VISUAL_MAX_PLANTS` plants has no geoms on its rotors.

    Args:
        spec: a checked servo spec (:func:`load_servo_spec`); it is not modified.
        scenarios: (N,) the plants.
        friction: one of :data:`smc_mujoco.servo.names.FRICTION_MODES`.
        dt: timestep, s.
        compiler: how to compile a spec (:meth:`CallbackGuard.compile` inside a guard).
        physics: the file's physics to keep (None: each scenario's plant replaces it, as the paper's).

    Raises:
        UsageError: parameters MuJoCo cannot take (its compiler's message), or with ``physics`` a plant
            that is not the file's.
    """
    if physics is not None:
        _require_file_plants(scenarios, physics)
    soft = mujoco.MjSpec().worldbody.add_body().add_joint()  # MuJoCo's default friction solver settings
    base = _base_spec(spec, friction, dt)
    parent = base.copy()
    parent.delete(parent.actuators[0])  # the file's one actuator and the body its one joint moves
    parent.delete(parent.joints[0].parent)
    cols = max(1, math.ceil(math.sqrt(len(scenarios))))
    for i, sc in enumerate(scenarios):
        child = base.copy()
        if physics is not None:
            _keep_file_plant(child.joints[0], friction, soft)
        else:
            _set_paper_plant(child, sc, friction, soft, visual=len(scenarios) <= VISUAL_MAX_PLANTS)
        _limit(child.actuators[0], sc.u_max)
        frame = parent.worldbody.add_frame(pos=[_SPACING * (i % cols), _SPACING * (i // cols), 0.0])
        parent.attach(child, prefix=f"p{i}/", frame=frame)
    return _compiled_batch(compiler, parent, scenarios)


def _base_spec(spec: mujoco.MjSpec, friction: str, dt: float) -> mujoco.MjSpec:
    """A copy of ``spec`` with the batch's options: RK4, ``dt``, no gravity, the friction mode's solver."""
    # the options go on the copies too: attaching a spec whose options differ from the parent's warns
    base = spec.copy()
    base.option.timestep = dt
    base.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    base.option.gravity = [0.0, 0.0, 0.0]
    if MODE_IDS[friction] != MODE_NATIVE:
        base.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    else:
        independent_constraint_solves(base.option)
    return base


def _keep_file_plant(joint: Any, friction: str, soft: Any) -> None:
    """The file's joint, without spring or stop; its damping and frictionloss by the friction mode."""
    joint.stiffness = [0.0, 0.0, 0.0]  # Eq. 26 has no spring and no stop: neither has the ODE
    joint.limited = mujoco.mjtLimited.mjLIMITED_FALSE
    if MODE_IDS[friction] != MODE_NATIVE:
        joint.damping = [0.0, 0.0, 0.0]
        joint.frictionloss = 0.0
    elif friction == "native-soft":
        joint.solref_friction = soft.solref_friction
        joint.solimp_friction = soft.solimp_friction


def _set_paper_plant(child: mujoco.MjSpec, sc: Scenario, friction: str, soft: Any, *, visual: bool) -> None:
    """The copy's rotor as the scenario's plant: inertia J about the hinge, no armature, spring or stop,
    damping and frictionloss by the friction mode; no geoms unless ``visual``."""
    joint = child.joints[0]
    body = joint.parent
    body.explicitinertial = True
    body.ipos = joint.pos
    body.iquat = [1.0, 0.0, 0.0, 0.0]
    body.inertia = [sc.plant.J] * 3
    body.fullinertia = [math.nan] * 6
    joint.armature = 0.0
    joint.stiffness = [0.0, 0.0, 0.0]
    joint.limited = mujoco.mjtLimited.mjLIMITED_FALSE
    if MODE_IDS[friction] == MODE_NATIVE:
        joint.damping = [sc.plant.sigma, 0.0, 0.0]
        joint.frictionloss = sc.plant.Fc
        if friction == "native-soft":
            joint.solref_friction = soft.solref_friction
            joint.solimp_friction = soft.solimp_friction
    else:
        joint.damping = [0.0, 0.0, 0.0]
        joint.frictionloss = 0.0
    if not visual:
        for geom in list(body.geoms):
            child.delete(geom)


def _compiled_batch(
    compiler: Callable[[mujoco.MjSpec], mujoco.MjModel], parent: mujoco.MjSpec, scenarios: Sequence[Scenario]
) -> mujoco.MjModel:
    """The batch spec compiled, checked to lay plant i out as joint i, dof i, actuator i."""
    try:
        model = compiler(parent)
    except ValueError as exc:
        names = ", ".join(sorted({sc.name for sc in scenarios}))
        raise UsageError(f"MuJoCo cannot take the parameters of {names}: {_one_line(exc)}") from None
    N = len(scenarios)
    ids = np.arange(N)
    if not (
        model.njnt == N
        and model.nu == N
        and np.array_equal(model.jnt_qposadr, ids)
        and np.array_equal(model.jnt_dofadr, ids)
        and np.array_equal(model.actuator_trnid[:, 0], ids)
    ):  # pragma: no cover - guaranteed by the construction above
        raise RuntimeError("batch model: plants are not laid out as joint i / dof i / actuator i")
    return model


def independent_constraint_solves(option: mujoco.MjOption) -> None:
    """Make each plant's constraint solve its own, so a plant in a batch steps as it does alone.

    The native friction modes hand every plant's frictionloss row to MuJoCo's constraint solver. Two
    things couple the plants of one model there. Without islands the solver solves all rows as one
    problem, so its iterations and rounding depend on the batch. With islands (MuJoCo's default since
    3.3.6) each plant is an island and is solved alone, but the warm start is still chosen once for the
    whole model: ``warmstart()`` in engine_forward.c keeps ``qacc_warmstart`` or ``qacc_smooth`` by
    comparing their total cost over every row. Measured on a batch of 5 mixed plants against their single
    runs, max |x| difference: 8.3e-13 rad on MuJoCo 4.1.0 and 1.7e-18 on 4.0.1 with the defaults;
    0 on 3.10.0, 3.17.0, 4.0.1 and 4.1.0 with islands on and the warm start off. Every solve then starts
    from its own plant's unconstrained acceleration and converges to the solver's tolerance as before.
    The Jacobian is sparse at every batch size: by default MuJoCo takes the dense one below 60 dofs and
    the sparse one above, whose rounding differs (2.4e-17 rad between a 130-plant batch and its parts).

    Args:
        option: the spec's or the model's options, changed in place.
    """
    option.disableflags = (option.disableflags | int(mujoco.mjtDisableBit.mjDSBL_WARMSTART)) & ~int(
        mujoco.mjtDisableBit.mjDSBL_ISLAND
    )
    option.jacobian = mujoco.mjtJacobian.mjJAC_SPARSE


def _limit(act: mujoco.MjsActuator, u_max: float) -> None:
    """The actuator limit |ctrl| <= u_max (none for inf)."""
    if math.isfinite(u_max):
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.ctrlrange = [-u_max, u_max]
    else:
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE


def _require_file_plants(scenarios: Sequence[Scenario], physics: ModelPhysics) -> None:
    """Every plant must be the file's: its inertia, damping and dry friction are what MuJoCo steps."""
    for sc in scenarios:
        want = physics.servo_params(sc.plant)
        for name in ("J", "sigma", "Fc"):
            got, need = getattr(sc.plant, name), getattr(want, name)
            if not math.isclose(got, need, rel_tol=1e-12, abs_tol=1e-300):
                raise UsageError(
                    f"{sc.name}: {name}={got!r} is not the model file's {name}={need!r}; with the file's own physics "
                    "MuJoCo steps the file's values, so the plant must take them (from_model)"
                )
