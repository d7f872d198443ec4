"""The MuJoCo engine: the servo of ``models/servo.xml`` driven by the paper's controllers.

MuJoCo integrates the batch model of :mod:`smc_mujoco.sim.mujoco.model` with RK4 and calls the
kernels of :mod:`smc_mujoco.sim.mujoco.callbacks` at each of the four stages of every step: the
passive callback adds friction and load, the control callback writes the sliding-mode torque.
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

This module holds the step loop and the recorder; the batch preparation, the statistics and the
divergence error are :mod:`smc_mujoco.sim.batch`, shared with the ODE engine.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from smc_mujoco.errors import UsageError, require_choice
from smc_mujoco.servo.names import CALLBACK_KINDS, FRICTION_MODES
from smc_mujoco.servo.reference import reference
from smc_mujoco.servo.references import PaperReference
from smc_mujoco.servo.scenario import Scenario, shared_reference
from smc_mujoco.sim.batch import V_LIMIT, Batch, accumulate_rows, prepare
from smc_mujoco.sim.mujoco.callbacks import CallbackGuard, KernelArrays, warm_up
from smc_mujoco.sim.mujoco.cfuncs import MAX_NATIVE_MODELS
from smc_mujoco.sim.mujoco.kernels import MODE_IDS, MODE_NATIVE
from smc_mujoco.sim.mujoco.model import DEFAULT_MODEL, build_model, load_servo_spec
from smc_mujoco.sim.trajectory import Trajectory

__all__ = ["CALLBACK_KINDS", "DEFAULT_MODEL", "CallbackGuard", "build_model", "load_servo_spec", "simulate"]

#: Recorded elements (steps x plants) per chunk before statistics and decimation, and the most steps
#: per chunk (divergence is found at the end of a chunk).
_CHUNK_ELEMENTS = 1 << 18
_CHUNK_STEPS = 4096


def simulate(  # noqa: PLR0913 - public entry point, one keyword-only option per flag of its command (see CONTRIBUTING.md)
    scenarios: Scenario | Sequence[Scenario], *, friction: str = "callback", dt: float | None = None,
    duration: float | None = None, stride: int = 1, tail_from: float = 1.0, stick_band: float | None = None,
    progress: Callable[[float], None] | None = None, model_path: str | Path | None = None, callbacks: str = "auto",
    from_model: bool = False, threads: int | None = None, controller: str = "python", cc: str | None = None,
) -> Trajectory:  # fmt: skip
    """Simulate a batch of closed loops in MuJoCo (RK4, callbacks at every stage).

    Same meaning as :func:`smc_mujoco.sim.ode.simulate`: one step for the batch from
    :func:`smc_mujoco.sim.timestep.choose_dt`, every step enters the statistics, every
    ``stride``-th step is recorded. The recorded u is the control at the recorded state (the
    one the control callback computed in the step's first stage), and the recorded friction is
    what MuJoCo applied: ``-(qfrc_passive + qfrc_constraint) - T_L``.

    Args:
        scenarios: one scenario or a batch (one MjModel with a hinge per scenario).
        friction: one of :data:`smc_mujoco.servo.names.FRICTION_MODES`.
        dt: step, s; None for the default rule.
        duration: horizon, s; None for the scenarios' own.
        stride: record every ``stride``-th step.
        tail_from: start of the tail window of the ``tail_*`` statistics, s.
        stick_band: Karnopp band half-width, rad/s (karnopp mode; None: the ODE engine's rule).
        progress: called with the fraction done after each chunk of steps.
        model_path: servo MJCF file; None for :data:`DEFAULT_MODEL`.
        callbacks: ``"auto"`` (the C-level callbacks where MuJoCo's callbacks are unset in this process,
            else the Python ones), ``"python"`` (Python callbacks calling the compiled kernels) or
            ``"native"`` (the same kernels in numba cfuncs that MuJoCo calls directly, no Python frame per
            call; needs MuJoCo's callbacks unset). All three give the same bits.
        from_model: keep the model file's bodies, inertias, armature and gear
            (:func:`smc_mujoco.sim.mujoco.model.build_model`'s ``physics``); each scenario's plant must be the
            file's (:meth:`smc_mujoco.sim.mujoco.physics.ModelPhysics.servo_params`). With a gear g the
            callbacks apply the friction and load as joint torques (g times the plant's) and the recorded
            friction is referred back to the motor command.
        threads: threads stepping the batch, each its own model of a contiguous share of the plants (the
            results are the same bits whatever the count: a plant's arithmetic in MuJoCo does not depend on
            the other bodies of its model; except in the native friction modes, where MuJoCo's constraint solver
            solves every plant's friction in one problem and the rounding depends on the model, about 1e-11
            N m). None: numba's thread count for this process, at least :data:`MIN_PLANTS_PER_THREAD` plants
            each, with the C-level callbacks; 1 with the Python ones (they hold the GIL) and in the native
            friction modes (so that their bits do not depend on the machine).
        controller: ``"python"`` (the compiled law of :mod:`smc_mujoco.servo.control`) or ``"c"`` (the design's
            exported C code, :mod:`smc_mujoco.sim.c_law`, compiled at run time and called from the control
            callback: one plant, Python callbacks, one thread).
        cc: the C compiler for ``controller="c"`` (None: ``$CC``, else ``cc`` or ``gcc`` from PATH).

    Returns:
        a :class:`Trajectory` with ``engine="mujoco"`` and ``n_steps // stride + 1`` samples per plant.

    Raises:
        UsageError: bad options, a bad model file, parameters MuJoCo cannot take, a step that
            breaks the RK4 bound, or ``callbacks="native"`` while callbacks are set.
        SimulationError: a state that stopped being finite or passed V_LIMIT (plant, time, state),
            or another simulation already running in this process.
    """
    require_choice("callbacks", callbacks, CALLBACK_KINDS)
    require_choice("controller", controller, CONTROLLERS)
    b = prepare(
        scenarios, friction=friction, modes=FRICTION_MODES, dt=dt, duration=duration, stride=stride,
        tail_from=tail_from, stick_band=stick_band, engine="mujoco",
    )  # fmt: skip
    mode = MODE_IDS[friction]
    physics, P, gear = _model_physics(b, from_model=from_model, model_path=model_path, friction=friction)
    ref = _reference_table(b)
    warm_up(KernelArrays(mode, b.laws, b.G, P, b.band, ref))
    compiled = _compiled(b, controller, callbacks, threads, cc)

    with CallbackGuard() as guard:
        kind = "python" if compiled is not None else _kind(callbacks, guard)
        n_threads = _thread_count(threads, b.n_plants, kind)
        spec = load_servo_spec(model_path, compiler=guard.compile, from_model=from_model)
        wiring = _Wiring(friction, mode, P, ref, gear, physics, compiled, kind)
        parts = _parts(guard, b, spec, wiring, n_threads)
        t_start = time.perf_counter()
        steps = dict(n_steps=b.n_steps, h=b.dt, zoh=b.zoh, constraint=mode == MODE_NATIVE, progress=progress)
        if len(parts) == 1:
            _step_loop(parts[0], guard, **steps)
        else:
            _step_threads(parts, guard, **steps)
        wall = time.perf_counter() - t_start
    return _joined(b, parts, wall)


def _joined(b: Batch, parts: list[_Part], wall: float) -> Trajectory:
    """The batch's trajectory from its parts' recorders, in plant order (``wall``: the stepping's time, s)."""
    recs = [p.rec for p in parts]
    out = [np.concatenate([r.out[k] for r in recs]) for k in range(4)]
    stats = np.concatenate([r.stats for r in recs])
    return b.trajectory(out, stats, engine="mujoco", wall_s=wall, reference=(recs[0].xd, recs[0].vd))


def _kind(callbacks: str, guard: CallbackGuard) -> str:
    """The callback kind ``callbacks`` asks for: ``auto`` is the C-level one where MuJoCo's callbacks are unset."""
    return callbacks if callbacks != "auto" else ("native" if guard.native_allowed else "python")


def _reference_table(b: Batch) -> NDArray[np.float64] | None:
    """The batch's reference sampled at every step for the callbacks; None for Eq. 29, which the callbacks
    evaluate themselves (as they always did)."""
    signal = shared_reference(b.scenarios)
    if isinstance(signal, PaperReference):
        return None
    signal.covers(b.n_steps * b.dt)
    return np.ascontiguousarray(signal.table(0, b.n_steps, b.dt))


@dataclass(frozen=True)
class _Wiring:
    """What every part's model and callbacks are built from.

    Attributes:
        friction: the friction mode's name; ``mode`` its callback id.
        P: (N, 6) the plants' parameters as the hinge feels them (:attr:`Batch.P`, gear applied).
        ref: the reference table (:func:`_reference_table`), or None.
        gear: the model file's gear (1 without ``from_model``).
        physics: the model file's physics, or None.
        compiled: the compiled C controller, or None.
        kind: the callback kind, ``"python"`` or ``"native"``.
    """

    friction: str
    mode: int
    P: NDArray[np.float64]
    ref: NDArray[np.float64] | None
    gear: float
    physics: Any
    compiled: Any
    kind: str


def _parts(guard: CallbackGuard, b: Batch, spec: Any, w: _Wiring, n_threads: int) -> list[_Part]:
    """The batch split into ``n_threads`` parts, each its own model with its callbacks installed."""
    subs = [(i0, i1, b.part(i0, i1)) for i0, i1 in _split(b.n_plants, n_threads)]
    # every model compiled before the first install (the guard compiles with no callbacks installed)
    models = [build_model(spec, sub.scenarios, friction=w.friction, dt=b.dt, compiler=guard.compile,
                          physics=w.physics) for _, _, sub in subs]  # fmt: skip
    return [_part(guard, b, sub, model, w, np.ascontiguousarray(w.P[i0:i1]))
            for (i0, i1, sub), model in zip(subs, models, strict=True)]  # fmt: skip


def _part(guard: CallbackGuard, b: Batch, sub: Batch, model: Any, w: _Wiring, P_sub: NDArray[np.float64]) -> _Part:
    """One part: its data at the start state, its callbacks installed, its recorder."""
    data = mujoco.MjData(model)
    data.qpos[:] = sub.x0
    data.qvel[:] = sub.v0
    arrays = KernelArrays(mode=w.mode, laws=sub.laws, G=sub.G, P=P_sub, band=sub.band, ref=w.ref, scale=2.0 / b.dt)
    if w.compiled is not None:
        from smc_mujoco.sim.mujoco.c_controller import install_compiled

        _, hold = install_compiled(guard, model, data, w.compiled, arrays)
    else:
        _, hold = guard.install_kernels(model, data, kind=w.kind, arrays=arrays)
    n_sub = sub.n_plants
    rec = _Recorder(sub, rows=min(b.n_steps + 1, _CHUNK_STEPS, max(1, _CHUNK_ELEMENTS // n_sub)), ref=w.ref,
                    gear=w.gear)  # fmt: skip
    return _Part(model, data, hold, rec)


def _model_physics(b: Batch, *, from_model: bool, model_path: str | Path | None, friction: str):
    """``(physics, P, gear)``: the model file's physics where the run keeps it (None otherwise), the plants'
    parameters as the hinge feels them (gear times the command's Fs, Fc, sigma, TL) and the gear."""
    if not from_model:
        return None, b.P, 1.0
    from smc_mujoco.sim.mujoco.physics import read_servo_physics

    physics = read_servo_physics(DEFAULT_MODEL if model_path is None else model_path)
    gear = physics.gear
    if gear == 1.0:
        return physics, b.P, gear
    if friction == "karnopp":
        raise UsageError(
            f"friction='karnopp' needs gear 1 (the model's motor has gear {gear:g}); use callback or native"
        )
    P = b.P.copy()
    P[:, [1, 2, 4, 5]] *= gear  # Fs, Fc, sigma, TL as the hinge feels them: gear times the command's
    return physics, P, gear


#: The controllers the MuJoCo engine runs: the project's compiled law, or the design's exported C code.
CONTROLLERS: tuple[str, ...] = ("python", "c")


def _compiled(b: Batch, controller: str, callbacks: str, threads: int | None, cc: str | None):
    """The compiled C controller of the batch's one plant (None for ``controller="python"``).

    The code's period is ``1 / sample_rate`` (the period the paper engine's implicit law predicts over; this
    engine's sampled controller has no sensor model, so nothing else reads it).
    """
    if controller != "c":
        return None
    if b.n_plants != 1 or callbacks == "native" or (threads or 1) > 1:
        raise UsageError(
            f"--controller c runs one plant with Python callbacks in one thread (got {b.n_plants} plants, "
            f"callbacks={callbacks!r}, threads={threads!r})"
        )
    if b.friction == "karnopp":  # refused before the compiler is looked for
        raise UsageError("friction='karnopp' with --controller c is not covered (Karnopp's stick test evaluates the "
                         "law inside the friction callback); allowed: callback, native, native-soft")  # fmt: skip
    from smc_mujoco.sim.c_law import controller_spec
    from smc_mujoco.sim.mujoco.c_controller import compile_controller

    return compile_controller(controller_spec(b.scenarios[0]), cc=cc)


#: The fewest plants a stepping thread gets: below it the threads' start and the GIL-held parts of the
#: step loop cost more than the second core gives.
MIN_PLANTS_PER_THREAD = 64


def _thread_count(threads: int | None, n_plants: int, kind: str) -> int:
    """Stepping threads: ``threads`` if given (checked), else numba's thread count for this process
    (1 in a Monte Carlo worker) as far as :data:`MIN_PLANTS_PER_THREAD` allows, with the C-level callbacks.
    Every friction mode qualifies: in the native ones each plant's constraint solve is its own
    (:func:`smc_mujoco.sim.mujoco.model.independent_constraint_solves`), so a part's model gives its plants the
    bits they get alone."""
    if threads is not None:
        if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
            raise UsageError(f"threads={threads!r} must be an integer >= 1")
        if threads > 1 and kind != "native":
            raise UsageError(
                f"threads={threads} needs the C-level callbacks (callbacks='native' or 'auto' with MuJoCo's callbacks "
                "unset); the Python callbacks hold the GIL"
            )
        return min(threads, n_plants, MAX_NATIVE_MODELS)
    if kind != "native":
        return 1
    import numba

    return max(1, min(numba.get_num_threads(), n_plants // MIN_PLANTS_PER_THREAD, MAX_NATIVE_MODELS))


def _split(n: int, parts: int) -> list[tuple[int, int]]:
    """``parts`` contiguous ranges covering ``0 .. n - 1``, their sizes differing by one at most."""
    edges = [round(k * n / parts) for k in range(parts + 1)]
    return list(zip(edges[:-1], edges[1:], strict=True))


@dataclass
class _Part:
    """One thread's share of a batch: its own model, data, hold flag and recorder."""

    model: mujoco.MjModel
    data: mujoco.MjData
    hold: Any
    rec: _Recorder


def _step_loop(part: _Part, guard: CallbackGuard, *, n_steps: int, h: float, zoh: int, constraint: bool,
               progress: Callable[[float], None] | None, stop: threading.Event | None = None) -> None:  # fmt: skip
    """Step one model over the horizon, recording every step (MuJoCo's calls release the GIL)."""
    model, data, hold, rec = part.model, part.data, part.hold, part.rec
    bx, bv, bu, bf = rec.buffers
    qpos, qvel, ctrl, qfrc_passive, qfrc_constraint = (
        data.qpos, data.qvel, data.ctrl, data.qfrc_passive, data.qfrc_constraint,
    )  # fmt: skip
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
        if constraint:
            bf[r] += qfrc_constraint
        if r == rec.rows - 1 or n == n_steps:
            rec.flush(n0, r + 1)
            n0 = n + 1
            if progress is not None:
                progress(n / n_steps)
        if stop is not None and stop.is_set():
            return  # another part failed or the wait was interrupted
        if n < n_steps:
            hold[0] = zoh > 0  # stages 2-4: a sampled controller holds, a continuous one follows
            mujoco.mj_RungeKutta(model, data, 4)  # stages 2-4 and the update: mj_step without its checks
            guard.raise_pending()


def _step_threads(parts: list[_Part], guard: CallbackGuard, *, progress: Callable[[float], None] | None,
                  **loop: Any) -> None:  # fmt: skip
    """:func:`_step_loop` for every part at once, one thread each (the first part reports progress).

    Whatever ends the wait (a part's error, Ctrl-C), every thread is stopped and joined before this
    returns, so no model is stepped once the guard restores the callbacks.
    """
    from concurrent.futures import ThreadPoolExecutor

    stop = threading.Event()
    with ThreadPoolExecutor(len(parts), thread_name_prefix="mujoco-step") as pool:
        futures = [
            pool.submit(_step_loop, part, guard, progress=progress if k == 0 else None, stop=stop, **loop)
            for k, part in enumerate(parts)
        ]
        try:
            for f in futures:
                f.result()
        finally:
            stop.set()


class _Recorder:
    """Chunk buffers of every step's samples, turned into statistics and the decimated record.

    ``buffers`` are (rows, N) arrays of x, v, u and the MuJoCo passive + constraint force that the
    step loop fills row by row; :meth:`flush` checks them for divergence, adds them to the
    statistics ``stats`` (N, N_STATS) and copies every ``stride``-th step into ``out`` (x, v, u, F),
    each (N, n_rec), and its reference into ``xd``, ``vd`` (n_rec,): Eq. 29 evaluated, or the rows of
    step n (row 2 n) of ``ref``, the reference table the callbacks read. The friction is referred to the
    motor command: ``-F_joint / gear - T_L``.
    """

    def __init__(
        self, batch: Batch, *, rows: int, ref: NDArray[np.float64] | None = None, gear: float = 1.0
    ) -> None:
        N = batch.n_plants
        self.batch, self.rows, self.ref, self.gear = batch, rows, ref, gear
        self.TL = batch.P[:, 5]
        self.lam = batch.G[:, 2]
        self.buffers = tuple(np.empty((rows, N)) for _ in range(4))
        self.out = [np.empty((N, batch.n_rec)) for _ in range(4)]
        self.xd, self.vd = np.empty(batch.n_rec), np.empty(batch.n_rec)
        self.stats = batch.new_stats()
        self.u_prev = np.empty(N)

    def flush(self, n0: int, c: int) -> None:
        """Process the samples of steps ``n0 .. n0 + c - 1`` (the first ``c`` rows)."""
        b = self.batch
        bx, bv, bu, bf = (a[:c] for a in self.buffers)
        bad = ~(np.isfinite(bx) & np.isfinite(bv) & (np.abs(bv) < V_LIMIT))
        if bad.any():
            self._diverged(n0, bx, bv, bad)
        steps = n0 + np.arange(c)
        if self.ref is None:
            xd, vd, _ = reference(steps * b.dt)
        else:
            xd, vd = self.ref[2 * steps, 0], self.ref[2 * steps, 1]
        e1 = bx - xd[:, None]
        e2 = bv - vd[:, None]
        if n0 == 0:
            self.u_prev[:] = bu[0]
        accumulate_rows(self.stats, self.u_prev, e1, e2, e2 + self.lam * e1, bu, n0, b.tail_step)
        keep = steps % b.stride == 0
        r = steps[keep] // b.stride
        friction = -bf - self.TL if self.gear == 1.0 else -bf / self.gear - self.TL
        for dst, src in zip(self.out, (bx, bv, bu, friction), strict=True):
            dst[:, r] = src[keep].T
        self.xd[r], self.vd[r] = xd[keep], vd[keep]

    def _diverged(self, n0: int, x: NDArray[np.float64], v: NDArray[np.float64], bad: NDArray[np.bool_]) -> None:
        j = int(np.flatnonzero(bad.any(axis=1))[0])
        i = int(np.flatnonzero(bad[j])[0])
        if j > 0:
            raise self.batch.diverged(i, n0 + j, float(x[j - 1, i]), float(v[j - 1, i]), last_finite=True)
        raise self.batch.diverged(i, n0 + j, float(x[j, i]), float(v[j, i]), last_finite=False)
