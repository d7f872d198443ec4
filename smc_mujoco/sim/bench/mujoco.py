"""The bench in MuJoCo: a model generated for it (MjSpec) and a replay of a log with RK4 and the callbacks.

The model: a hinge ``hinge`` about the y axis at the origin, the pendulum body ``pendulum`` with the
mass m at its length l below the hinge (explicit inertial: m at (0, 0, -l) and the bob's own inertia),
the rotor's reflected inertia as the joint's ``armature``, MuJoCo's gravity (0, 0, -g), and the joint's
``ref`` at the encoder offset (so that the arm hangs straight down where the encoder reads q0, and
MuJoCo's gravity torque is ``-m g l sin(q - q0)``). A motor ``motor`` of gear 1 on the hinge takes the
drive's torque from the control callback; the friction comes from the passive callback
(:mod:`smc_mujoco.sim.mujoco.bench_callbacks`); for LuGre an ``integrator`` actuator ``bristle`` of gain
0 carries the bristle deflection as its activation. No damping, frictionloss, contact or constraint:
every force but gravity and inertia is the callbacks', so MuJoCo's RK4 step is RK4 of the ODE twin
(:mod:`smc_mujoco.sim.bench.ode`) and the two agree to rounding.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import mujoco
import numpy as np

from smc_mujoco.errors import UsageError
from smc_mujoco.sim.bench import kernels as kn
from smc_mujoco.sim.bench.logs import MeasuredLog
from smc_mujoco.sim.bench.ode import DRIVE_IDS, BenchReplay, diverged, finish
from smc_mujoco.sim.bench.plant import MODEL_IDS, BenchPlant, pack, replay_inputs, supply_top
from smc_mujoco.sim.bench.spec import BenchSpec
from smc_mujoco.sim.mujoco import bench_callbacks
from smc_mujoco.sim.mujoco.callbacks import CallbackGuard

#: Radii of the arm's and the bob's geoms, m (for the eye only: explicit inertial, no contacts).
_ARM_RADIUS, _BOB_RADIUS = 0.004, 0.015
#: Spacing of the pendulums of a batch model, m (for the eye only).
_SPACING = 0.3


def bench_spec(plants: Sequence[BenchPlant], bench: BenchSpec, dt: float) -> mujoco.MjSpec:
    """The MjSpec of one pendulum per plant with step ``dt`` (see the module docstring).

    One plant gives the bench's own model (names ``pendulum``, ``hinge``, ``motor``, ``bristle``); several
    give independent copies side by side (names suffixed ``_i``), plant i being joint i and actuator i, its
    bristle actuator (LuGre) after every motor.
    """
    spec = mujoco.MjSpec()
    spec.modelname = "bench"
    spec.compiler.degree = False
    spec.option.timestep = dt
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    spec.option.gravity = [0.0, 0.0, -bench.gravity]
    spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT | mujoco.mjtDisableBit.mjDSBL_CONTACT
    tags = [""] if len(plants) == 1 else [f"_{i}" for i in range(len(plants))]
    for i, (plant, tag) in enumerate(zip(plants, tags, strict=True)):
        _add_pendulum(spec, plant, bench, tag, x=_SPACING * i)
    for tag in tags:
        spec.add_actuator(name=f"motor{tag}", target=f"hinge{tag}", trntype=mujoco.mjtTrn.mjTRN_JOINT,
                          gear=[1, 0, 0, 0, 0, 0], ctrllimited=mujoco.mjtLimited.mjLIMITED_FALSE)  # fmt: skip
    for plant, tag in zip(plants, tags, strict=True):
        if plant.model == "lugre":
            spec.add_actuator(
                name=f"bristle{tag}", target=f"hinge{tag}", trntype=mujoco.mjtTrn.mjTRN_JOINT,
                dyntype=mujoco.mjtDyn.mjDYN_INTEGRATOR, gaintype=mujoco.mjtGain.mjGAIN_FIXED, gainprm=[0.0] * 10,
                biastype=mujoco.mjtBias.mjBIAS_NONE, ctrllimited=mujoco.mjtLimited.mjLIMITED_FALSE,
                actlimited=mujoco.mjtLimited.mjLIMITED_FALSE,
            )  # fmt: skip
    return spec


def _add_pendulum(spec: mujoco.MjSpec, plant: BenchPlant, bench: BenchSpec, tag: str, *, x: float) -> None:
    """The servo's case, the pendulum body, its inertial and its hinge at (x, 0, 0)."""
    world = spec.worldbody
    world.add_geom(name=f"servo{tag}", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.012, 0.01, 0.017],
                   pos=[x, 0.02, 0.0], contype=0, conaffinity=0, rgba=[0.2, 0.2, 0.25, 1.0])  # fmt: skip
    body = world.add_body(name=f"pendulum{tag}", pos=[x, 0.0, 0.0])
    body.explicitinertial = True
    body.mass = bench.mass
    body.ipos = [0.0, 0.0, -bench.length]
    body.iquat = [1.0, 0.0, 0.0, 0.0]
    body.inertia = [bench.bob_inertia] * 3
    joint = body.add_joint(name=f"hinge{tag}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0.0, 1.0, 0.0])
    joint.ref = plant.offset
    joint.armature = plant.armature
    joint.damping = [0.0, 0.0, 0.0]
    joint.frictionloss = 0.0
    body.add_geom(name=f"arm{tag}", type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0, 0, 0, 0, 0, -bench.length],
                  size=[_ARM_RADIUS, 0, 0], contype=0, conaffinity=0, rgba=[0.6, 0.6, 0.65, 1.0])  # fmt: skip
    body.add_geom(name=f"bob{tag}", type=mujoco.mjtGeom.mjGEOM_SPHERE, pos=[0.0, 0.0, -bench.length],
                  size=[_BOB_RADIUS, 0, 0], contype=0, conaffinity=0, rgba=[0.85, 0.45, 0.1, 1.0])  # fmt: skip


def bench_xml(plant: BenchPlant, bench: BenchSpec, dt: float | None = None) -> str:
    """The bench's MJCF as text, with a comment on what the callbacks add (the friction, the drive).

    Raises:
        UsageError: parameters MuJoCo cannot take.
    """
    spec = bench_spec([plant], bench, bench.dt if dt is None else dt)
    try:
        spec.compile()
    except ValueError as exc:
        raise UsageError(f"MuJoCo cannot take the bench: {' '.join(str(exc).split())}") from None
    xml = spec.to_xml()
    note = (
        f"<!-- The bench identified by smc-mujoco identify: friction model {plant.model}. MuJoCo steps the pendulum, "
        "its gravity and the armature; the drive's torque (firmware loop, motor) goes to the actuator 'motor' and the "
        "friction to the hinge from the callbacks of smc_mujoco.sim.mujoco.bench_callbacks, with the parameters of "
        "report.json. -->\n"
    )
    return xml.replace("\n", "\n" + note, 1) if xml.startswith("<mujoco") else note + xml


def replay(log: MeasuredLog, plant: BenchPlant, bench: BenchSpec, *, vin_top: float | None = None) -> BenchReplay:
    """Replay one log in MuJoCo: the bench's model, RK4 at its dt, the callbacks at every stage.

    Same arguments and result as :func:`smc_mujoco.sim.bench.ode.replay` (``engine="mujoco"``).

    Raises:
        UsageError: the log lacks a gain or supply, or MuJoCo cannot take the parameters.
        SimulationError: a state that stopped being finite, or another MuJoCo simulation in this process.
    """
    return replay_batch([log], [plant], bench, vin_top=vin_top)[0]


def replay_batch(logs: Sequence[MeasuredLog], plants: Sequence[BenchPlant], bench: BenchSpec, *,
                 vin_top: float | None = None) -> list[BenchReplay]:  # fmt: skip
    """Replay several logs in one MuJoCo model, log i on a pendulum of its own with plant i's parameters.

    The pendulums do not touch (no contact, no constraint), so each steps as it would alone; the model
    runs to the longest log, each log's inputs holding their last row past its end, and each record is cut
    at its own log's end. Every plant must have the same friction model.

    Args:
        logs: (N,) the logs.
        plants: (N,) the parameters of each log's replay.
        bench: the bench.
        vin_top: the largest supply of the logs the plants were fitted on, V (None: these logs').

    Raises:
        UsageError: plants of several models, a log without a gain or supply, parameters MuJoCo cannot take.
        SimulationError: a state that stopped being finite, or another MuJoCo simulation in this process.
    """
    if len({pl.model for pl in plants}) != 1 or len(plants) != len(logs):
        raise UsageError("replay_batch takes one plant per log, all of one friction model")
    h = bench.dt
    inputs = [replay_inputs(lg, bench, h) for lg in logs]
    top = supply_top(list(logs), bench) if vin_top is None else vin_top
    P = np.array([pack(pl, bench, h, top) for pl in plants])
    n_max = max(inp.n_steps for inp in inputs)
    tabs = np.empty((len(logs), 2 * n_max + 1, 3))
    for i, inp in enumerate(inputs):
        tabs[i, : inp.tab.shape[0]] = inp.tab
        tabs[i, inp.tab.shape[0] :] = inp.tab[-1]
    recs = [np.empty((n_max + 1, 5)) for _ in logs]
    with CallbackGuard() as guard:
        try:
            model = guard.compile(bench_spec(plants, bench, h))
        except ValueError as exc:
            raise UsageError(f"MuJoCo cannot take the bench: {' '.join(str(exc).split())}") from None
        data = mujoco.MjData(model)
        N = len(logs)
        bristles = np.full(N, -1, dtype=np.int64)
        if plants[0].model == "lugre":
            bristles[:] = np.arange(N, 2 * N)
        for i, inp in enumerate(inputs):
            data.qpos[i], data.qvel[i] = inp.y0[0], inp.y0[1]
            if bristles[i] >= 0:
                data.act[model.actuator_actadr[bristles[i]]] = inp.y0[2]
        scratch = bench_callbacks.install(guard, model, data, bench_callbacks.BenchArrays(
            tabs=tabs, h=h, kps=np.array([inp.kp for inp in inputs]), P=P, model_id=MODEL_IDS[plants[0].model],
            drive_id=DRIVE_IDS[bench.drive], bristles=bristles,
        ))  # fmt: skip
        zadr = [int(model.actuator_actadr[b]) for b in bristles if b >= 0]
        t0 = time.perf_counter()
        for n in range(n_max + 1):
            data.time = n * h
            mujoco.mj_forward(model, data)  # stage 1 of step n: the callbacks at the state of step n
            guard.raise_pending()
            z = data.act[zadr] if zadr else np.zeros(N)
            for i in range(N):
                recs[i][n] = data.qpos[i], data.qvel[i], z[i], scratch[i, 0], scratch[i, 1]
            bad = ~(np.isfinite(data.qpos[:N]) & np.isfinite(data.qvel[:N]) & (np.abs(data.qvel[:N]) < kn.V_LIMIT))
            if bad.any():
                i = int(np.flatnonzero(bad)[0])
                raise diverged(logs[i], plants[i].model, n, h)
            if n < n_max:
                mujoco.mj_RungeKutta(model, data, 4)  # stages 2-4 and the update
                guard.raise_pending()
        wall = time.perf_counter() - t0
    return [finish("mujoco", lg, pl.model, h, rec[: inp.n_steps + 1], wall / N)
            for lg, pl, rec, inp in zip(logs, plants, recs, inputs, strict=True)]  # fmt: skip
