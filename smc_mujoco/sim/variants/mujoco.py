"""The MuJoCo engine of a plant variant: ``models/servo_*.xml`` driven by the variant's callbacks.

The model file gives the structure (one hinge, or the motor hinge and the shaft hinge of the
two-mass drive); the variant's parameters are set on it with MjSpec: the motor's filter dynamics
(``dyntype="filter"``, tau_e), its gear N and the hinge's armature N^2 J_r, the shaft joint's
stiffness K and damping D, the load's mass m and centre of mass l below the hinge under gravity
(m g l), and, for LuGre and the continuous super-twisting law, ``integrator`` actuators of gain 0
whose activations are the bristle deflection z and the integral w. MuJoCo's RK4 integrates all of it
with the callbacks of :mod:`smc_mujoco.sim.mujoco.variant_callbacks` at every stage, so in the
same step the result matches :mod:`smc_mujoco.sim.variants.ode` to rounding.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from pathlib import Path

import mujoco
import numpy as np

from smc_mujoco.errors import UsageError, require_choice
from smc_mujoco.servo.names import CALLBACK_KINDS
from smc_mujoco.servo.reference import desired_at
from smc_mujoco.servo.scenario import Scenario
from smc_mujoco.sim.batch import prepare
from smc_mujoco.sim.mujoco import variant_callbacks as vcb
from smc_mujoco.sim.mujoco.callbacks import CallbackGuard
from smc_mujoco.sim.trajectory import Trajectory
from smc_mujoco.sim.variants import kernels as kn
from smc_mujoco.sim.variants.ode import finish, reference_table, stack
from smc_mujoco.sim.variants.packing import pack, variant_dt
from smc_mujoco.sim.variants.variant import GRAVITY, Variant

#: The folder of the servo model files: the repository's ``models/`` or a wheel's ``smc_mujoco/models``.
MODELS = next(
    (p for p in (Path(__file__).resolve().parents[3] / "models", Path(__file__).resolve().parents[2] / "models")
     if (p / "servo_lag.xml").is_file()),
    Path(__file__).resolve().parents[3] / "models",
)  # fmt: skip


def model_file(var: Variant) -> Path:
    """The model file whose structure the variant needs: two-mass, gravity, geared or (else) lag."""
    if not var.rigid:
        name = "servo_twomass.xml"
    elif var.mgl > 0.0:
        name = "servo_gravity.xml"
    elif var.gear != 1.0 or var.armature > 0.0:
        name = "servo_geared.xml"
    else:
        name = "servo_lag.xml"
    return MODELS / name


def _set_inertia(body: mujoco.MjsBody, J: float, mass: float, com: float) -> None:
    """Explicit inertial: inertia ``J`` about the hinge axis with the centre of mass ``com`` m below it."""
    body.explicitinertial = True
    body.mass = mass
    body.ipos = [0.0, 0.0, -com]
    body.iquat = [1.0, 0.0, 0.0, 0.0]
    Ic = J - mass * com * com  # parallel axes: J about the hinge
    body.inertia = [Ic, Ic, Ic]
    body.fullinertia = [math.nan] * 6


def build_spec(sc: Scenario, var: Variant, dt: float, *, continuous_stw: bool) -> mujoco.MjSpec:
    """The variant's MjSpec for ``sc`` with step ``dt`` (see the module docstring).

    Raises:
        UsageError: a load arm whose m l^2 reaches the load inertia.
    """
    spec = mujoco.MjSpec.from_file(str(model_file(var)))
    spec.option.timestep = dt
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT | mujoco.mjtDisableBit.mjDSBL_CONTACT
    spec.option.gravity = [0.0, 0.0, -GRAVITY if var.mgl > 0.0 else 0.0]
    J_m, J_l = var.inertias(sc.plant.J)
    reflected = var.gear * var.gear * var.armature
    mass, com = 1.0, 0.0
    if var.mgl > 0.0:
        com = var.arm_length
        mass = var.mgl / (GRAVITY * com)
        if mass * com * com >= J_l - reflected * var.rigid:
            raise UsageError(
                f"mgl={var.mgl!r} N m with arm_length={var.arm_length!r} m puts m l^2 = {mass * com * com:.4g} kg m^2 "
                f"beyond the load inertia; use a shorter arm_length"
            )
    hinge = spec.joint("hinge")
    hinge.armature = reflected
    hinge.damping = [0.0, 0.0, 0.0]
    hinge.stiffness = [0.0, 0.0, 0.0]
    hinge.frictionloss = 0.0
    if var.rigid:
        _set_inertia(spec.body("load"), J_l - reflected, mass, com)
    else:
        _set_inertia(spec.body("rotor"), J_m - reflected, 1.0, 0.0)
        _set_inertia(spec.body("load"), J_l, mass, com)
        shaft = spec.joint("shaft")
        shaft.stiffness = [var.shaft_k, 0.0, 0.0]
        shaft.springref = 0.0
        shaft.damping = [var.shaft_d, 0.0, 0.0]
        shaft.armature = 0.0
        shaft.frictionloss = 0.0
    motor = spec.actuator("motor")
    motor.gear = [var.gear, 0.0, 0.0, 0.0, 0.0, 0.0]
    motor.gaintype = mujoco.mjtGain.mjGAIN_FIXED
    motor.gainprm = [1.0] + [0.0] * 9
    motor.biastype = mujoco.mjtBias.mjBIAS_NONE
    motor.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
    if var.tau_e > 0.0:
        motor.dyntype = mujoco.mjtDyn.mjDYN_FILTER  # tau_e T' = u / N - T: the electrical state of Eq. 1
        motor.dynprm = [var.tau_e] + [0.0] * 9
    else:
        motor.dyntype = mujoco.mjtDyn.mjDYN_NONE
    for name, wanted in (("bristle", var.friction == "lugre"), ("twist", continuous_stw)):
        if wanted:
            spec.add_actuator(
                name=name, target="hinge", trntype=mujoco.mjtTrn.mjTRN_JOINT, dyntype=mujoco.mjtDyn.mjDYN_INTEGRATOR,
                gaintype=mujoco.mjtGain.mjGAIN_FIXED, gainprm=[0.0] * 10, biastype=mujoco.mjtBias.mjBIAS_NONE,
                ctrllimited=mujoco.mjtLimited.mjLIMITED_FALSE, actlimited=mujoco.mjtLimited.mjLIMITED_FALSE,
            )  # fmt: skip
    return spec


def _layout(model: mujoco.MjModel, var: Variant) -> np.ndarray:
    lay = np.full(vcb.N_LAYOUT, -1, dtype=np.int64)
    lay[vcb.L_TWO] = 0 if var.rigid else 1
    for name, adr, act in (("bristle", vcb.L_ZADR, vcb.L_ZACT), ("twist", vcb.L_WADR, vcb.L_WACT)):
        i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, name)
        if i >= 0:
            lay[act] = i
            lay[adr] = model.actuator_actadr[i]
    return lay


def _model_at_start(guard: CallbackGuard, sc: Scenario, var: Variant, b, *, continuous_stw: bool):
    """``(model, data, layout)``: the variant's model compiled through ``guard``, its data at the batch's start.

    Raises:
        UsageError: parameters MuJoCo's compiler refuses.
    """
    spec = build_spec(sc, var, b.dt, continuous_stw=continuous_stw)
    try:
        model = guard.compile(spec)
    except ValueError as exc:
        why = " ".join(str(exc).split())
        raise UsageError(f"MuJoCo cannot take the variant of {sc.name}: {why}") from None
    data = mujoco.MjData(model)
    data.qpos[0] = b.x0[0]
    data.qvel[0] = b.v0[0]
    return model, data, _layout(model, var)


def _c_controller(sc: Scenario, variant: Variant, controller: str, Ts: float | None, cc: str | None):
    """The compiled C controller's ``step`` for a sampled controller (None for ``controller="python"``)."""
    if require_choice("controller", controller, ("python", "c")) == "python":
        return None
    if Ts is None:
        raise UsageError("--controller c under a [variant] needs a sampled controller; give sample_rate (Hz)")
    from smc_mujoco.sim.c_law import controller_spec
    from smc_mujoco.sim.mujoco.c_controller import compile_controller

    return compile_controller(controller_spec(sc, variant, Ts=Ts), cc=cc).step


def simulate(  # noqa: PLR0913 - public entry point, one keyword-only option per flag of its command (see CONTRIBUTING.md)
    scenario: Scenario | Sequence[Scenario],
    variant: Variant,
    *,
    dt: float | None = None,
    duration: float | None = None,
    stride: int = 1,
    tail_from: float = 1.0,
    controller: str = "python",
    cc: str | None = None,
    callbacks: str = "auto",
) -> Trajectory:
    """Simulate scenarios under a plant variant in MuJoCo (RK4, the callbacks at every stage).

    Same arguments and result as :func:`smc_mujoco.sim.variants.ode.simulate` (the step of
    :func:`~smc_mujoco.sim.variants.packing.variant_dt`, the load's x and v, the demand u, the friction).

    Args:
        scenario: one scenario or several (simulated one after another).
        variant: the plant variant.
        dt: step, s; None for the variant's rule.
        duration: horizon, s; None for the scenarios' own.
        stride: record every ``stride``-th step.
        tail_from: start of the tail window, s.
        controller: ``"python"`` (the kernels' sampled controller) or ``"c"`` (the exported C code with the sensor
            model, compiled; sampled only: called at each sample with the angle plus the plant's noise).
        cc: the C compiler for ``controller="c"`` (None: ``$CC``, else ``cc`` or ``gcc`` from PATH).
        callbacks: ``"auto"`` (the C-level callbacks where MuJoCo's callbacks are unset in this process, else the
            Python ones), ``"python"`` or ``"native"`` (numba cfuncs MuJoCo calls directly; needs MuJoCo's callbacks
            unset): the same kernels, the same bits.

    Raises:
        UsageError: bad options, sensor effects without a sampled controller, a load arm MuJoCo cannot hold,
            ``controller="c"`` continuous or with super-twisting, no C compiler, ``callbacks="native"`` while
            MuJoCo's callbacks are set.
        SimulationError: a state that stopped being finite, or another MuJoCo simulation in this process.
    """
    if not isinstance(scenario, Scenario):
        return stack([simulate(sc, variant, dt=dt, duration=duration, stride=stride, tail_from=tail_from,
                               controller=controller, cc=cc, callbacks=callbacks) for sc in scenario])  # fmt: skip
    require_choice("callbacks", callbacks, CALLBACK_KINDS)
    b = prepare(scenario, friction="callback", modes=("callback",), dt=variant_dt(scenario, variant, dt, duration),
                duration=duration, stride=stride, tail_from=tail_from, stick_band=None, engine="mujoco")  # fmt: skip
    pk = pack(scenario, variant, b)
    law = int(pk.flags[kn.F_LAW])
    sampled = bool(pk.flags[kn.F_SAMPLED])
    h, n_steps, zoh = b.dt, b.n_steps, max(b.zoh, 1)
    ref = reference_table(b)
    rec = [np.empty(n_steps + 1) for _ in range(4)]
    ss = np.zeros(3)
    buf = np.zeros(variant.delay + 1)
    c_step = _c_controller(scenario, variant, controller, h * zoh if sampled else None, cc)
    with CallbackGuard() as guard:
        model, data, lay = _model_at_start(guard, scenario, variant, b, continuous_stw=law == kn.STW and not sampled)
        hold_u, scratch = vcb.install(guard, model, data, p=pk.p, flags=pk.flags, lay=lay, ref=ref, callbacks=callbacks)
        qpos, qvel = data.qpos, data.qvel
        t0 = time.perf_counter()
        for n in range(n_steps + 1):
            data.time = n * h
            if sampled and n % zoh == 0:
                xd, vd = desired_at(2 * n, 0.5 * h, ref)
                xc, vc = vcb.measured_state(qpos, qvel, pk.flags, lay)
                if c_step is None:
                    hold_u[0] = kn.sample_control(xc, vc, xd, vd, n // zoh, ss, buf, pk.noise, pk.sp, pk.p, law)
                else:  # the noise is the plant's: the C controller sees the noisy angle, as sample_control does
                    hold_u[0] = c_step(n * h, xc + pk.noise[n // zoh], vc, xd, vd)
            mujoco.mj_forward(model, data)  # stage 1 of step n: the callbacks at the state of step n
            guard.raise_pending()
            rec[0][n], rec[1][n] = vcb.load_state(qpos, qvel, lay)
            rec[2][n], rec[3][n] = scratch[0], scratch[1]
            if not (np.isfinite(rec[0][n]) and np.isfinite(rec[1][n]) and abs(rec[1][n]) < 1e6):
                raise b.diverged(0, n, float(rec[0][n - 1]), float(rec[1][n - 1]), last_finite=True)
            if n < n_steps:
                mujoco.mj_RungeKutta(model, data, 4)  # stages 2-4 and the update
                guard.raise_pending()
        wall = time.perf_counter() - t0
    return finish(b, rec, engine="mujoco", wall_s=wall, ref=ref)
