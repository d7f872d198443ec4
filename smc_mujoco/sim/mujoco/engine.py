"""The MuJoCo engine: the servo of ``models/servo.xml`` driven by the paper's controllers.

The physics model is a hinge with the rotor's inertia J; MuJoCo integrates it with RK4 and
calls two process-global callbacks at each of the four stages of every step:

* ``mjcb_passive`` adds the friction and the load torque to ``qfrc_passive`` (Eq. 27 via
  :func:`smc_mujoco.servo.friction.stribeck`, or its parts, depending on the friction mode);
* ``mjcb_control`` writes the sliding-mode torque (:func:`smc_mujoco.servo.control.smc_control` on
  s = e2 + lambda e1 with the reference of :func:`smc_mujoco.servo.reference.reference`) to ``ctrl``.

So in ``callback`` mode MuJoCo's step is classical RK4 of the same ODE that
:mod:`smc_mujoco.sim.ode` integrates, and the two engines agree to rounding. Friction modes:

==============  ==========================================================================
callback        the whole of Eq. 27 and T_L in the passive callback; no damping, no frictionloss
karnopp         Eq. 27 outside a stick band, exact stick inside (friction.karnopp), in the callback
native          MuJoCo's dry friction: frictionloss = Fc (stiff solreffriction/solimpfriction as
                in servo.xml), damping = sigma; the callback adds only the Stribeck residual
                (Fs - Fc) exp(-(v/vs)^2) sgn(v) and T_L
native-soft     as native with MuJoCo's default friction solver settings (the rotor creeps)
==============  ==========================================================================

A batch of N scenarios is one MjModel with N independent hinges (copies of the servo built with
MjSpec); the callbacks are compiled (numba) loops over all plants, each with its own parameters,
law, gains and initial state. They run as Python callbacks (default) or, with
``callbacks="native"``, as numba cfuncs that MuJoCo calls directly (the same kernels, the same bits).

The callbacks are installed by one guard, :class:`CallbackGuard`, which refuses a second
simulation in the same process while one runs, compiles with no Python callback installed,
hands every other model's calls on to the callbacks that were there before, captures an
exception raised inside a callback and always restores the previous callbacks.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import mujoco
import numpy as np
from numba import njit
from numpy.typing import NDArray

from smc_mujoco.errors import SimulationError, UsageError, require_choice
from smc_mujoco.servo.control import smc_control
from smc_mujoco.servo.friction import karnopp, stribeck, stribeck_residual
from smc_mujoco.servo.names import FRICTION_MODES
from smc_mujoco.servo.params import params_array
from smc_mujoco.servo.reference import reference
from smc_mujoco.sim.scenario import Scenario
from smc_mujoco.sim.timestep import check_memory, choose_dt
from smc_mujoco.sim.timestep import stick_band as stick_band_rule
from smc_mujoco.sim.trajectory import STAT_KEYS, Trajectory, stats_from_samples

#: How the callbacks run: Python functions, or numba cfuncs that MuJoCo calls directly.
CALLBACK_KINDS: tuple[str, ...] = ("python", "native")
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
#: A velocity beyond this (rad/s) is taken as divergence (as in the ODE engine).
V_LIMIT = 1e6
#: Recorded elements (steps x plants) per chunk before statistics and decimation, and the most steps
#: per chunk (divergence is found at the end of a chunk).
_CHUNK_ELEMENTS = 1 << 18
_CHUNK_STEPS = 4096
#: Spacing of the plants of a batch on the floor, m (for the viewer only).
_SPACING = 0.6
#: Batches up to this size keep the model's geoms; larger ones (Monte Carlo) drop them: they are for
#: the eye only (explicit inertial, no contacts) and cost a quarter of MuJoCo's step at N = 1000.
VISUAL_MAX_PLANTS = 32

_MODE_CALLBACK, _MODE_KARNOPP, _MODE_NATIVE = 0, 1, 2
_MODE_IDS = {"callback": _MODE_CALLBACK, "karnopp": _MODE_KARNOPP, "native": _MODE_NATIVE, "native-soft": _MODE_NATIVE}


# --------------------------------------------------------------------------- callback kernels


@njit(cache=True)
def _control_kernel(t, qpos, qvel, ctrl, laws, G):
    """u_i = smc_control(s_i) for every plant at time ``t``; G: (N, 4) [k, gamma, lam, u_max]."""
    xd, vd, _ = reference(t)
    for i in range(qpos.shape[0]):
        ctrl[i] = smc_control((qvel[i] - vd) + G[i, 2] * (qpos[i] - xd), laws[i], G[i, 0], G[i, 1], G[i, 3])


@njit(cache=True)
def _passive_kernel(mode, hold, t, qpos, qvel, ctrl, qfrc, laws, G, P, band):
    """Add ``-F - T_L`` to ``qfrc`` for every plant; P: (N, 6) [J, Fs, Fc, vs, sigma, TL].

    F is Eq. 27 (callback), its Stribeck residual (native: frictionloss and damping do the
    rest) or Karnopp's friction, which needs the stage's control: the held one when ``hold``
    (sampled controller between samples), else the law at this stage's state.
    """
    xd = vd = 0.0
    if mode == _MODE_KARNOPP and not hold:
        xd, vd, _ = reference(t)
    for i in range(qvel.shape[0]):
        v = qvel[i]
        Fs, Fc, vsb, sig, TL = P[i, 1], P[i, 2], P[i, 3], P[i, 4], P[i, 5]
        if mode == _MODE_CALLBACK:
            F = stribeck(v, Fs, Fc, vsb, sig)
        elif mode == _MODE_NATIVE:
            F = stribeck_residual(v, Fs, Fc, vsb)
        else:
            if hold:
                u = ctrl[i]
            else:
                u = smc_control((v - vd) + G[i, 2] * (qpos[i] - xd), laws[i], G[i, 0], G[i, 1], G[i, 3])
            F = karnopp(v, u - TL, Fs, Fc, vsb, sig, band[i])
        qfrc[i] += -F - TL


# --------------------------------------------------------------------------- C-level callbacks
#
# The same kernels called from numba cfuncs that MuJoCo calls directly: no Python frame per call.
# A cfunc gets only the raw mjModel* and mjData*, so what it needs comes through a context array
# whose address is compiled into it (once per process, on first use): the addresses of the
# model, the data, the arrays, and the byte offset of mjData.time (found by scanning the struct
# for a sentinel value, the one field the cfunc reads through the mjData pointer).

_CTX_MODEL, _CTX_DATA, _CTX_N, _CTX_MODE, _CTX_HOLD, _CTX_TIME = 0, 1, 2, 3, 4, 5
_CTX_QPOS, _CTX_QVEL, _CTX_CTRL, _CTX_QFRC, _CTX_LAWS, _CTX_G, _CTX_P, _CTX_BAND = 6, 7, 8, 9, 10, 11, 12, 13
_CTX_LEN = 14
_NATIVE: dict[str, object] = {}


def _native_callbacks() -> dict[str, object]:
    """The context array and the two cfuncs (compiled on first use, then kept for the process)."""
    if "passive" in _NATIVE:
        return _NATIVE
    from numba import carray, cfunc, types
    from numba.extending import intrinsic

    def pointer_to(element):
        """An intrinsic that turns an int64 address into a pointer to ``element``."""

        @intrinsic
        def ptr(typingctx, addr):
            sig = types.CPointer(element)(types.int64)

            def codegen(context, builder, signature, args):
                return builder.inttoptr(args[0], context.get_value_type(signature.return_type))

            return sig, codegen

        return ptr

    f64_ptr, i64_ptr = pointer_to(types.float64), pointer_to(types.int64)

    ctx = np.zeros(_CTX_LEN, dtype=np.int64)
    addr = ctx.ctypes.data

    @cfunc(types.void(types.int64, types.int64))
    def passive(m, d):  # pragma: no cover - runs inside MuJoCo
        c = carray(i64_ptr(addr), _CTX_LEN)
        if m != c[_CTX_MODEL] or d != c[_CTX_DATA]:
            return
        n = c[_CTX_N]
        hold = i64_ptr(c[_CTX_HOLD])[0] != 0
        t = f64_ptr(d + c[_CTX_TIME])[0]
        band = carray(f64_ptr(c[_CTX_BAND]), n)
        _passive_kernel(
            c[_CTX_MODE], hold, t, carray(f64_ptr(c[_CTX_QPOS]), n), carray(f64_ptr(c[_CTX_QVEL]), n),
            carray(f64_ptr(c[_CTX_CTRL]), n), carray(f64_ptr(c[_CTX_QFRC]), n), carray(i64_ptr(c[_CTX_LAWS]), n),
            carray(f64_ptr(c[_CTX_G]), (n, 4)), carray(f64_ptr(c[_CTX_P]), (n, 6)), band,
        )  # fmt: skip

    @cfunc(types.void(types.int64, types.int64))
    def control(m, d):  # pragma: no cover - runs inside MuJoCo
        c = carray(i64_ptr(addr), _CTX_LEN)
        if m != c[_CTX_MODEL] or d != c[_CTX_DATA] or i64_ptr(c[_CTX_HOLD])[0] != 0:
            return
        n = c[_CTX_N]
        t = f64_ptr(d + c[_CTX_TIME])[0]
        _control_kernel(
            t, carray(f64_ptr(c[_CTX_QPOS]), n), carray(f64_ptr(c[_CTX_QVEL]), n), carray(f64_ptr(c[_CTX_CTRL]), n),
            carray(i64_ptr(c[_CTX_LAWS]), n), carray(f64_ptr(c[_CTX_G]), (n, 4)),
        )  # fmt: skip

    _NATIVE.update(ctx=ctx, passive=passive, control=control)
    return _NATIVE


def _time_offset(data: mujoco.MjData) -> int:
    """Byte offset of ``time`` in the mjData struct (fixed for a MuJoCo build; found once)."""
    if "time_offset" in _NATIVE:
        return int(_NATIVE["time_offset"])
    import ctypes

    saved = data.time
    try:
        data.time = 1234567.890625
        base = data._address
        for k in range(1 << 20):  # word by word: never reads past the field it finds
            if ctypes.c_double.from_address(base + 8 * k).value == 1234567.890625:
                data.time = -7654321.125
                if ctypes.c_double.from_address(base + 8 * k).value == -7654321.125:
                    _NATIVE["time_offset"] = 8 * k
                    return 8 * k
                data.time = 1234567.890625
        raise RuntimeError("mjData.time not found in the struct")  # pragma: no cover
    finally:
        data.time = saved


# --------------------------------------------------------------------------- the guard

_RUNNING = threading.Lock()

Callback = Callable[[mujoco.MjModel, mujoco.MjData], None]


class CallbackGuard:
    """The one place that touches MuJoCo's process-global callbacks (a context manager).

    MuJoCo's ``mjcb_passive`` / ``mjcb_control`` fire for every model stepped in the process, and
    a Python callback installed while a model compiles makes that compilation fail. So::

        with CallbackGuard() as guard:            # one simulation per process at a time
            model = guard.compile(spec)           # compiled with no Python callback installed
            guard.install(model, passive=p, control=c)
            for ...:
                mujoco.mj_step(model, data)
                guard.raise_pending()             # an exception inside a callback, re-raised here

    Entering refuses a second guard while one is active (another thread, or a re-entrant call
    from a progress callback) with a :class:`SimulationError`. Installed callbacks serve only
    their model: calls for any other model go to the callbacks that were installed before. An
    exception inside a callback cannot cross MuJoCo's C code, so it is stored (later calls do
    nothing) and :meth:`raise_pending` re-raises it after the step. Leaving the block, normally
    or by an exception, restores the previous callbacks.

    Attributes:
        model: the model the installed callbacks serve (None before :meth:`install`).
        error: the first exception raised inside a callback, or None.
    """

    def __init__(self) -> None:
        self.model: mujoco.MjModel | None = None
        self.error: BaseException | None = None
        self._previous: tuple[object, object] | None = None
        self._native_ctx: NDArray[np.int64] | None = None

    def __enter__(self) -> CallbackGuard:
        if not _RUNNING.acquire(blocking=False):
            raise SimulationError(
                "another MuJoCo simulation is running in this process; MuJoCo's callbacks are process-global, "
                "so run simulations one after another (or in separate processes)"
            )
        self._previous = (mujoco.get_mjcb_passive(), mujoco.get_mjcb_control())
        return self

    def __exit__(self, *exc_info: object) -> None:
        try:
            self._restore()
            if self._native_ctx is not None:
                self._native_ctx[:] = 0  # a stale cfunc finds no model of its own
                self._native_ctx = None
        finally:
            self._previous = None
            _RUNNING.release()

    def _restore(self) -> None:
        assert self._previous is not None, "CallbackGuard used outside its with block"
        mujoco.set_mjcb_passive(self._previous[0])
        mujoco.set_mjcb_control(self._previous[1])

    def compile(self, spec: mujoco.MjSpec) -> mujoco.MjModel:
        """``spec.compile()`` with no Python callback installed (the previous ones are put back after)."""
        assert self._previous is not None, "CallbackGuard used outside its with block"
        if self.model is not None:
            raise RuntimeError("compile before install: the installed callbacks would break the compilation")
        mujoco.set_mjcb_passive(None)
        mujoco.set_mjcb_control(None)
        try:
            return spec.compile()
        finally:
            self._restore()

    def install(self, model: mujoco.MjModel, *, passive: Callback | None, control: Callback | None) -> None:
        """Install ``passive`` and ``control`` for ``model`` (None: leave that callback as it was)."""
        assert self._previous is not None, "CallbackGuard used outside its with block"
        self.model = model
        if passive is not None:
            mujoco.set_mjcb_passive(self._wrap(passive, self._previous[0]))
        if control is not None:
            mujoco.set_mjcb_control(self._wrap(control, self._previous[1]))

    def install_native(self, model: mujoco.MjModel, data: mujoco.MjData, arrays: dict[str, NDArray]) -> None:
        """Install the C-level callbacks for ``model`` / ``data`` (:func:`_native_callbacks`).

        ``arrays``: ``mode`` and ``hold`` (int64, (1,)), ``laws`` (int64, (N,)), ``G`` (N, 4), ``P`` (N, 6),
        ``band`` ((N,)): C-contiguous, alive until the guard exits. A cfunc cannot hand other models' calls
        on to Python callbacks, so this refuses when callbacks were installed before the guard.

        Raises:
            UsageError: MuJoCo already had callbacks installed.
        """
        assert self._previous is not None, "CallbackGuard used outside its with block"
        if self._previous != (None, None):
            raise UsageError(
                "callbacks='native' needs MuJoCo's callbacks unset (they are set in this process); use "
                "callbacks='python', which hands other models' calls on to them"
            )
        native = _native_callbacks()
        ctx = native["ctx"]
        ctx[_CTX_MODEL], ctx[_CTX_DATA], ctx[_CTX_N] = model._address, data._address, model.nu
        ctx[_CTX_MODE] = int(arrays["mode"][0])
        ctx[_CTX_HOLD] = arrays["hold"].ctypes.data
        ctx[_CTX_TIME] = _time_offset(data)
        for slot, arr in ((_CTX_QPOS, data.qpos), (_CTX_QVEL, data.qvel), (_CTX_CTRL, data.ctrl),
                          (_CTX_QFRC, data.qfrc_passive), (_CTX_LAWS, arrays["laws"]), (_CTX_G, arrays["G"]),
                          (_CTX_P, arrays["P"]), (_CTX_BAND, arrays["band"])):  # fmt: skip
            assert arr.flags.c_contiguous
            ctx[slot] = arr.ctypes.data
        self.model = model
        self._native_ctx = ctx
        mujoco.set_mjcb_passive(native["passive"].ctypes)
        mujoco.set_mjcb_control(native["control"].ctypes)

    def _wrap(self, fn: Callback, previous: object) -> Callback:
        model = self.model
        prev = previous if callable(previous) else None

        def callback(m: mujoco.MjModel, d: mujoco.MjData) -> None:
            if m is not model:
                if prev is not None:
                    prev(m, d)
                return
            if self.error is not None:
                return
            try:
                fn(m, d)
            except BaseException as exc:  # noqa: BLE001 - re-raised by raise_pending after the step
                self.error = exc

        return callback

    def raise_pending(self) -> None:
        """Re-raise an exception captured inside a callback (call after each MuJoCo step)."""
        if self.error is not None:
            raise self.error


def _compile(spec: mujoco.MjSpec) -> mujoco.MjModel:
    return spec.compile()


# --------------------------------------------------------------------------- the model


def load_servo_spec(
    model_path: str | Path | None = None, *, compiler: Callable[[mujoco.MjSpec], mujoco.MjModel] = _compile
) -> mujoco.MjSpec:
    """Parse and check a servo model file.

    The file must compile and hold exactly one joint, a hinge called ``hinge``, and exactly one
    actuator, a motor called ``motor`` on that joint with gear 1 (u is the joint torque).

    Args:
        model_path: MJCF file; None for :data:`DEFAULT_MODEL`.
        compiler: how to compile a spec (:meth:`CallbackGuard.compile` inside a guard).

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
) -> mujoco.MjModel:
    """One MjModel with an independent copy of the servo for each scenario.

    The physics of each copy comes from its scenario, not from the file: inertia J about every
    axis through the hinge (explicit inertial, so the arm geoms add nothing), no armature,
    spring or joint limit; damping and frictionloss by the friction mode; a control range
    when the scenario has an actuator limit. The model gets RK4, ``dt``, no gravity, and (in
    callback and karnopp modes) no constraint solver. Plant i is joint i, dof i, actuator i.
    A batch of more than :data:`VISUAL_MAX_PLANTS` plants has no geoms on its rotors.

    Args:
        spec: a checked servo spec (:func:`load_servo_spec`); it is not modified.
        scenarios: (N,) the plants.
        friction: one of :data:`FRICTION_MODES`.
        dt: timestep, s.
        compiler: how to compile a spec (:meth:`CallbackGuard.compile` inside a guard).

    Raises:
        UsageError: parameters MuJoCo cannot take (its compiler's message).
    """
    soft = mujoco.MjSpec().worldbody.add_body().add_joint()  # MuJoCo's default friction solver settings
    # the options go on the copies too: attaching a spec whose options differ from the parent's warns
    base = spec.copy()
    base.option.timestep = dt
    base.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    base.option.gravity = [0.0, 0.0, 0.0]
    if _MODE_IDS[friction] != _MODE_NATIVE:
        base.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    parent = base.copy()
    parent.delete(parent.actuator(ACTUATOR_NAME))
    parent.delete(parent.joint(JOINT_NAME).parent)
    cols = max(1, math.ceil(math.sqrt(len(scenarios))))
    for i, sc in enumerate(scenarios):
        child = base.copy()
        joint = child.joint(JOINT_NAME)
        body = joint.parent
        body.explicitinertial = True
        body.ipos = joint.pos
        body.iquat = [1.0, 0.0, 0.0, 0.0]
        body.inertia = [sc.plant.J] * 3
        body.fullinertia = [math.nan] * 6
        joint.armature = 0.0
        joint.stiffness = [0.0, 0.0, 0.0]
        joint.limited = mujoco.mjtLimited.mjLIMITED_FALSE
        if _MODE_IDS[friction] == _MODE_NATIVE:
            joint.damping = [sc.plant.sigma, 0.0, 0.0]
            joint.frictionloss = sc.plant.Fc
            if friction == "native-soft":
                joint.solref_friction = soft.solref_friction
                joint.solimp_friction = soft.solimp_friction
        else:
            joint.damping = [0.0, 0.0, 0.0]
            joint.frictionloss = 0.0
        if len(scenarios) > VISUAL_MAX_PLANTS:
            for geom in list(body.geoms):
                child.delete(geom)
        act = child.actuator(ACTUATOR_NAME)
        if math.isfinite(sc.u_max):
            act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
            act.ctrlrange = [-sc.u_max, sc.u_max]
        else:
            act.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
        frame = parent.worldbody.add_frame(pos=[_SPACING * (i % cols), _SPACING * (i // cols), 0.0])
        parent.attach(child, prefix=f"p{i}/", frame=frame)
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


# --------------------------------------------------------------------------- simulate


def simulate(
    scenarios: Scenario | Sequence[Scenario],
    *,
    friction: str = "callback",
    dt: float | None = None,
    duration: float | None = None,
    stride: int = 1,
    tail_from: float = 1.0,
    stick_band: float | None = None,
    progress: Callable[[float], None] | None = None,
    model_path: str | Path | None = None,
    callbacks: str = "python",
) -> Trajectory:
    """Simulate a batch of closed loops in MuJoCo (RK4, callbacks at every stage).

    Same meaning as :func:`smc_mujoco.sim.ode.simulate`: one step for the batch from
    :func:`smc_mujoco.sim.timestep.choose_dt`, every step enters the statistics, every
    ``stride``-th step is recorded. The recorded u is the control at the recorded state (the
    one the control callback computed in the step's first stage), and the recorded friction is
    what MuJoCo applied: ``-(qfrc_passive + qfrc_constraint) - T_L``.

    Args:
        scenarios: one scenario or a batch (one MjModel with a hinge per scenario).
        friction: one of :data:`FRICTION_MODES`.
        dt: step, s; None for the default rule.
        duration: horizon, s; None for the scenarios' own.
        stride: record every ``stride``-th step.
        tail_from: start of the tail window of the ``tail_*`` statistics, s.
        stick_band: Karnopp band half-width, rad/s (karnopp mode; None: the ODE engine's rule).
        progress: called with the fraction done after each chunk of steps.
        model_path: servo MJCF file; None for :data:`DEFAULT_MODEL`.
        callbacks: ``"python"`` (Python callbacks calling the compiled kernels) or ``"native"`` (the same
            kernels in numba cfuncs that MuJoCo calls directly: no Python frame per call, bit-identical
            results; needs MuJoCo's callbacks unset when it starts).

    Returns:
        a :class:`Trajectory` with ``engine="mujoco"`` and ``n_steps // stride + 1`` samples per plant.

    Raises:
        UsageError: bad options, a bad model file, parameters MuJoCo cannot take, or a step that
            breaks the RK4 bound.
        SimulationError: a state that stopped being finite or passed V_LIMIT (plant, time, state),
            or another simulation already running in this process.
    """
    batch = [scenarios] if isinstance(scenarios, Scenario) else list(scenarios)
    require_choice("friction", friction, FRICTION_MODES)
    require_choice("callbacks", callbacks, CALLBACK_KINDS)
    if not isinstance(stride, (int, np.integer)) or stride < 1:
        raise UsageError(f"stride={stride!r} must be an integer >= 1")
    h, n_steps = choose_dt(batch, dt, duration)
    n_rec = n_steps // stride + 1
    N = len(batch)
    check_memory(n_rec, N)
    zoh = 0
    if any(sc.sample_rate is not None for sc in batch):
        if any(sc.sample_rate is None for sc in batch):
            raise UsageError("a batch mixes sampled and continuous controllers; simulate them separately")
        zoh = round((1.0 / batch[0].sample_rate) / h)
    band = stick_band_rule(batch, h, stick_band) if friction == "karnopp" else np.ones(len(batch))
    P = params_array([sc.plant for sc in batch])
    laws = np.array([sc.law_id for sc in batch], dtype=np.int64)
    G = np.array([[sc.k, sc.gamma, sc.lam, sc.u_max] for sc in batch], dtype=np.float64)
    mode = _MODE_IDS[friction]
    native = mode == _MODE_NATIVE
    rows = min(n_steps + 1, _CHUNK_STEPS, max(1, _CHUNK_ELEMENTS // N))
    rec = _Recorder(N, rows, n_rec, h, stride, tail_from, P, G[:, 2], batch)
    bx, bv, bu, bf = rec.buffers
    # compile (or load from cache) the kernels now, on scratch arrays, so wall_s times the simulation only
    scratch = np.zeros(N)
    _control_kernel(0.0, scratch, scratch, scratch.copy(), laws, G)
    _passive_kernel(mode, False, 0.0, scratch, scratch, scratch, scratch.copy(), laws, G, P, band)

    with CallbackGuard() as guard:
        spec = load_servo_spec(model_path, compiler=guard.compile)
        model = build_model(spec, batch, friction=friction, dt=h, compiler=guard.compile)
        data = mujoco.MjData(model)
        data.qpos[:] = [sc.x0[0] for sc in batch]
        data.qvel[:] = [sc.x0[1] for sc in batch]
        qpos, qvel, ctrl, qfrc_passive, qfrc_constraint = (
            data.qpos, data.qvel, data.ctrl, data.qfrc_passive, data.qfrc_constraint,
        )  # fmt: skip
        # True while a sampled controller holds its value (between samples); the cfuncs read it through
        # its address, the Python callbacks from a list (cheaper to read than a numpy element)
        hold: list[bool] | NDArray[np.int64] = np.zeros(1, dtype=np.int64) if callbacks == "native" else [False]
        if callbacks == "native":
            arrays = {"mode": np.array([mode]), "hold": hold, "laws": laws, "G": G, "P": P, "band": band}
            guard.install_native(model, data, arrays)
        else:

            def passive(m: mujoco.MjModel, d: mujoco.MjData) -> None:
                _passive_kernel(mode, hold[0], d.time, qpos, qvel, ctrl, qfrc_passive, laws, G, P, band)

            def control(m: mujoco.MjModel, d: mujoco.MjData) -> None:
                if not hold[0]:
                    _control_kernel(d.time, qpos, qvel, ctrl, laws, G)

            guard.install(model, passive=passive, control=control)
        t_start = time.perf_counter()
        n0 = 0
        for n in range(n_steps + 1):
            data.time = n * h
            hold[0] = zoh > 0 and n % zoh != 0  # stage 1: a sampled controller samples at each period's start
            mujoco.mj_forward(model, data)  # stage 1 of step n: the callbacks at the state of step n
            guard.raise_pending()
            r = n - n0
            bx[r] = qpos
            bv[r] = qvel
            bu[r] = ctrl
            bf[r] = qfrc_passive
            if native:
                bf[r] += qfrc_constraint
            if r == rec.rows - 1 or n == n_steps:
                rec.flush(n0, r + 1)
                n0 = n + 1
                if progress is not None:
                    progress(n / n_steps)
            if n < n_steps:
                hold[0] = zoh > 0  # stages 2-4: a sampled controller holds, a continuous one follows
                mujoco.mj_RungeKutta(model, data, 4)  # stages 2-4 and the update: mj_step without its checks
                guard.raise_pending()
        wall = time.perf_counter() - t_start

    return Trajectory(
        t=(np.arange(n_rec) * stride) * h,
        x=rec.out[0],
        v=rec.out[1],
        u=rec.out[2],
        friction=rec.out[3],
        lam=G[:, 2].copy(),
        stats=rec.acc.result(),
        names=tuple(sc.name for sc in batch),
        engine="mujoco",
        friction_mode=friction,
        dt=h,
        stride=int(stride),
        steps=n_steps,
        tail_from=tail_from,
        wall_s=wall,
    )


class _StatsAccumulator:
    """Exact per-step :data:`STAT_KEYS` over consecutive chunks of every step's samples.

    Maxima and minima do not depend on how the steps are chunked; TV(u) is summed step by step
    in order (as the ODE kernel does), so a batch, whose chunks are shorter, gives its plants
    the same bits as single runs.
    """

    def __init__(self, n_plants: int, tail_from: float) -> None:
        self.tail_from = tail_from
        self.stats: dict[str, NDArray[np.float64]] | None = None
        self.tv = np.zeros(n_plants)
        self.u_last: NDArray[np.float64] | None = None

    def add(self, t: NDArray[np.float64], e1, e2, s, u) -> None:
        """Add samples ``(N, c)`` at times ``t`` (c,), which follow the previous chunk's."""
        st = stats_from_samples(t, e1, e2, s, u, tail_from=self.tail_from)
        steps = np.abs(np.diff(u, axis=1, prepend=u[:, :1] if self.u_last is None else self.u_last[:, None]))
        steps[:, 0] += self.tv
        self.tv = np.cumsum(steps, axis=1)[:, -1]  # cumsum adds in order: ((tv + d0) + d1) + ...
        self.u_last = u[:, -1].copy()
        if self.stats is not None:
            old = self.stats
            for key in STAT_KEYS:
                if key == "min_s":
                    st[key] = np.minimum(old[key], st[key])
                elif key.startswith("tail_"):
                    st[key] = np.fmax(old[key], st[key])  # a chunk before the tail has NaN here
                else:
                    st[key] = np.maximum(old[key], st[key])
        st["tv_u"] = self.tv
        self.stats = st

    def result(self) -> dict[str, NDArray[np.float64]]:
        assert self.stats is not None
        return self.stats


class _Recorder:
    """Chunk buffers of every step's samples, turned into statistics and the decimated record.

    ``buffers`` are (rows, N) arrays of x, v, u and the MuJoCo passive + constraint force that the
    step loop fills row by row; :meth:`flush` checks them for divergence, adds them to the
    statistics and copies every ``stride``-th step into ``out`` (x, v, u, F), each (N, n_rec).
    """

    def __init__(self, N, rows, n_rec, h, stride, tail_from, P, lam, batch) -> None:
        self.rows, self.h, self.stride = rows, h, stride
        self.TL = P[:, 5:6]
        self.lam = lam[:, None]
        self.names = [sc.name for sc in batch]
        self.buffers = tuple(np.empty((rows, N)) for _ in range(4))
        self.out = [np.empty((N, n_rec)) for _ in range(4)]
        self.acc = _StatsAccumulator(N, tail_from)

    def flush(self, n0: int, c: int) -> None:
        """Process the samples of steps ``n0 .. n0 + c - 1`` (the first ``c`` rows)."""
        bx, bv, bu, bf = self.buffers
        x, v, u = bx[:c].T, bv[:c].T, bu[:c].T
        bad = ~(np.isfinite(x) & np.isfinite(v) & (np.abs(v) < V_LIMIT))
        if bad.any():
            self._diverged(n0, x, v, bad)
        steps = n0 + np.arange(c)
        t = steps * self.h
        xd, vd, _ = reference(t)
        e1 = x - xd[None, :]
        e2 = v - vd[None, :]
        self.acc.add(t, e1, e2, e2 + self.lam * e1, u)
        F = -bf[:c].T - self.TL
        keep = steps % self.stride == 0
        r = steps[keep] // self.stride
        for dst, src in zip(self.out, (x, v, u, F), strict=True):
            dst[:, r] = src[:, keep]

    def _diverged(self, n0, x, v, bad) -> None:
        j = int(np.flatnonzero(bad.any(axis=0))[0])
        i = int(np.flatnonzero(bad[:, j])[0])
        n, h = n0 + j, self.h
        if j > 0:
            last = (
                f"last finite state at t = {(n - 1) * h:.6g} s: x = {x[i, j - 1]:.6g} rad, v = {v[i, j - 1]:.6g} rad/s"
            )
        else:
            last = f"x = {x[i, j]:.6g} rad, v = {v[i, j]:.6g} rad/s"
        raise SimulationError(
            f"{self.names[i]}: the state diverged at t = {n * h:.6g} s (step {n}, dt = {h:.3g} s), {last}; a step "
            f"that is too long for this plant and gain, or a gain too small to hold the load"
        )
