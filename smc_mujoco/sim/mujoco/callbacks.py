"""The guard that installs the MuJoCo engine's callbacks: the kernels of :mod:`smc_mujoco.sim.mujoco.kernels` as
Python callbacks or as the C-level ones of :mod:`smc_mujoco.sim.mujoco.cfuncs`.

MuJoCo calls two process-global callbacks at each of the four RK4 stages of every step:

* ``mjcb_passive`` adds the friction and the load torque to ``qfrc_passive`` (Eq. 27 via
  :func:`smc_mujoco.servo.friction.stribeck`, or its parts, depending on the friction mode);
* ``mjcb_control`` writes the sliding-mode torque (:func:`smc_mujoco.servo.control.sampled_control` on
  s = e2 + lambda e1 with the reference of :func:`smc_mujoco.servo.reference.reference`, or a
  reference table of another reference on the RK4 half-step grid) to ``ctrl``.

A reference other than Eq. 29 comes as the table the ODE kernel reads, ``(x_d, v_d)`` at
``t = j h / 2``: MuJoCo's RK4 calls the callbacks at ``t = n h + c h`` with ``c`` in (0, 1/2, 1/2, 1),
which is ``j h / 2`` up to rounding, so the row ``j = round(2 t / h)`` is the one the ODE reads at that
stage, and both engines track the same bits of the reference.

Both are numba loops over all plants of a batch model. They run as Python callbacks or as numba
cfuncs that MuJoCo calls directly (the same kernels, the same bits, no Python frame per call); so do
the plant variants' kernels (:mod:`smc_mujoco.sim.mujoco.variant_callbacks`, through
:meth:`CallbackGuard.install_variant_kernels`).
This is the only module that sets MuJoCo's callbacks (:mod:`~smc_mujoco.sim.mujoco.cfuncs` builds the cfuncs
and their context rows; only the guard installs them and clears the rows), always through
:class:`CallbackGuard`, which refuses a second simulation in the same process while one runs,
compiles with no Python callback installed, hands every other model's calls on to the callbacks
that were there before, captures an exception raised inside a callback and always restores the
previous callbacks; while it is held, MuJoCo's warnings are the tool's own lines
(:func:`smc_mujoco.sim.mujoco.log.mujoco_warnings`), not MuJoCo's print and ``MUJOCO_LOG.TXT``.
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Callable, MutableSequence
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from smc_mujoco.errors import SimulationError, UsageError
from smc_mujoco.sim.mujoco.cfuncs import MAX_NATIVE_MODELS, native_callbacks, native_row, variant_native, variant_row
from smc_mujoco.sim.mujoco.kernels import (
    control_kernel,
    passive_kernel,
)
from smc_mujoco.sim.mujoco.log import mujoco_warnings

# --------------------------------------------------------------------------- the guard

_RUNNING = threading.Lock()

Callback = Callable[[mujoco.MjModel, mujoco.MjData], None]


@dataclass(frozen=True)
class KernelArrays:
    """The servo kernels' inputs for one model, as its callbacks read them.

    Attributes:
        mode: friction mode id (:data:`MODE_IDS`).
        laws: (N,) int64 law ids; C-contiguous and alive until the guard exits, as the arrays below.
        G: (N, 6) gains [k, gamma, lambda, u_max, Ts_implicit, J_n] (:class:`smc_mujoco.sim.batch.Batch`).
        P: (N, 6) plant parameters [J, Fs, Fc, vs, sigma, TL].
        band: (N,) Karnopp band half-widths, rad/s.
        ref: (M, 2) reference table (x_d, v_d) at t = j h / 2 (the layout of
            :meth:`smc_mujoco.servo.references.SineReference.table`), or None / (0, 2) for Eq. 29.
        scale: 2 / h, the table's rows per second (ignored for Eq. 29).
    """

    mode: int
    laws: NDArray[np.int64]
    G: NDArray[np.float64]
    P: NDArray[np.float64]
    band: NDArray[np.float64]
    ref: NDArray[np.float64] | None = None
    scale: float = 0.0

    def flat(self) -> tuple:
        """``(mode, laws, G, P, band, ref, scale)`` as the kernels take them: an empty table for Eq. 29."""
        ref = np.empty((0, 2)) if self.ref is None else np.ascontiguousarray(self.ref, dtype=np.float64)
        return int(self.mode), self.laws, self.G, self.P, self.band, ref, float(self.scale)


@dataclass(frozen=True)
class VariantArrays:
    """A plant variant's two kernels and their inputs for one model (:mod:`smc_mujoco.sim.mujoco.variant_callbacks`).

    Both kinds of callback call the same kernels on the same arrays (the model's ``qpos``, ``qvel``, ``ctrl`` and
    ``qfrc_passive`` come from its data), so they give the same bits. Every array is C-contiguous and stays alive
    until the guard exits.

    Attributes:
        passive: the numba kernel ``passive(qpos, qvel, act, qfrc, p, flags, lay, scratch)`` that adds the
            friction and the load torque to ``qfrc``.
        control: the numba kernel ``control(t, qpos, qvel, act, ctrl, p, flags, lay, hold_u, scratch, ref, scale)``
            that writes ``ctrl`` (t: the stage's time, s).
        passive_checked: ``passive`` for the cfuncs, which cannot pass an exception on: the same arguments,
            returns 0, or 1 where ``passive`` raised (a cached numba kernel).
        control_checked: ``control`` likewise.
        act: (max(na, 1),) float64 the model's activations (a scratch cell where it has none: the kernels then
            never read it).
        p: (N_PARAMS,) float64 plant parameters and gains (:class:`smc_mujoco.sim.variants.ode.Packed`).
        flags: (N_FLAGS,) int64 switches.
        lay: (N_LAYOUT,) int64 the model's layout.
        hold_u: (1,) float64 the sampled controller's held demand, N m (the step loop writes it).
        scratch: (2,) float64 the latest demand u and friction F, N m (the kernels write them).
        ref: (M, 2) float64 the reference (x_d, v_d) on the half-step grid, or (0, 2) for Eq. 29.
        scale: 2 / h, the rows of ``ref`` per second.
    """

    passive: Callable
    control: Callable
    passive_checked: Callable
    control_checked: Callable
    act: NDArray[np.float64]
    p: NDArray[np.float64]
    flags: NDArray[np.int64]
    lay: NDArray[np.int64]
    hold_u: NDArray[np.float64]
    scratch: NDArray[np.float64]
    ref: NDArray[np.float64]
    scale: float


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
        self._native_tables: list[NDArray[np.int64]] = []  # the context tables this guard has filled
        self._native_error: NDArray[np.int64] | None = None  # the variant cfuncs' error cell
        self._native_rows = 0  # rows of the context table this guard has filled
        self._keep: list[tuple[NDArray[np.generic], ...]] = []  # arrays the cfuncs read by address
        self._warnings: contextlib.AbstractContextManager[None] | None = None

    def __enter__(self) -> CallbackGuard:
        if not _RUNNING.acquire(blocking=False):
            raise SimulationError(
                "another MuJoCo simulation is running in this process; MuJoCo's callbacks are process-global, "
                "so run simulations one after another (or in separate processes)"
            )
        self._previous = (mujoco.get_mjcb_passive(), mujoco.get_mjcb_control())
        self._warnings = mujoco_warnings()
        self._warnings.__enter__()
        return self

    def __exit__(self, *exc_info: object) -> None:
        try:
            self._restore()
            for table in self._native_tables:
                table[:] = 0  # a stale cfunc finds no model of its own
            self._native_tables = []
            self._native_error = None
            self._native_rows = 0
            self._keep = []
        finally:
            self._previous = None
            try:
                if self._warnings is not None:
                    self._warnings.__exit__(None, None, None)
                    self._warnings = None
            finally:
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

    @property
    def native_allowed(self) -> bool:
        """Whether the C-level callbacks may be installed: MuJoCo had no callbacks when the guard was entered.

        A cfunc cannot hand other models' calls on to Python callbacks, so it may replace only unset ones.
        """
        assert self._previous is not None, "CallbackGuard used outside its with block"
        return self._previous == (None, None)

    def install_kernels(
        self, model: mujoco.MjModel, data: mujoco.MjData, *, kind: str, arrays: KernelArrays
    ) -> tuple[str, MutableSequence]:
        """Install the servo kernels as the callbacks of ``model`` / ``data``.

        Args:
            model: the batch model (plant i is dof i and actuator i).
            data: its data.
            kind: one of :data:`smc_mujoco.servo.names.CALLBACK_KINDS`; ``auto`` is ``native`` where
                :attr:`native_allowed`, else ``python``.
            arrays: the kernels' friction mode, laws, gains, plants, bands and reference (:class:`KernelArrays`).

        Returns:
            ``(kind, hold)``: the kind installed (``python`` or ``native``) and the flag the step loop sets in
            ``hold[0]``: true while a sampled controller holds its value (the control callback then leaves
            ``ctrl`` alone and Karnopp's friction reads the held control).

        The native kind may be installed for several models in one guard (up to :data:`MAX_NATIVE_MODELS`),
        each with its own data and arrays, and those models stepped at once in threads: the cfuncs find each
        call's arrays by its (model, data) pair. The Python kind serves one model.

        Raises:
            UsageError: ``kind="native"`` while MuJoCo already had callbacks installed.
            RuntimeError: a second model for the Python kind, or more than :data:`MAX_NATIVE_MODELS`.
        """
        kind = ("native" if self.native_allowed else "python") if kind == "auto" else kind
        install = self._install_python if kind == "python" else self._install_native
        return kind, install(model, data, arrays.flat())

    def _install_python(self, model: mujoco.MjModel, data: mujoco.MjData, arrays: tuple) -> list[bool]:
        """The Python callbacks calling the kernels, for one model; returns the hold flag."""
        mode, laws, G, P, band, ref, scale = arrays
        if self.model is not None:
            raise RuntimeError("the Python callbacks serve one model per guard")
        # a list: cheaper for the Python callbacks to read than a numpy element
        flag: list[bool] = [False]
        qpos, qvel, ctrl, qfrc = data.qpos, data.qvel, data.ctrl, data.qfrc_passive

        def passive(m: mujoco.MjModel, d: mujoco.MjData) -> None:
            passive_kernel(mode, flag[0], d.time, qpos, qvel, ctrl, qfrc, laws, G, P, band, ref, scale)

        def control(m: mujoco.MjModel, d: mujoco.MjData) -> None:
            if not flag[0]:
                control_kernel(d.time, qpos, qvel, ctrl, laws, G, ref, scale)

        self.install(model, passive=passive, control=control)
        return flag

    def _install_native(self, model: mujoco.MjModel, data: mujoco.MjData, arrays: tuple) -> NDArray[np.int64]:
        """The kernels' cfuncs as MuJoCo's callbacks, this model's arrays in a row of their table; returns the hold."""
        mode, laws, G, P, band, ref, scale = arrays
        self._require_native()
        if self._native_rows >= MAX_NATIVE_MODELS:
            raise RuntimeError(f"the C-level callbacks serve at most {MAX_NATIVE_MODELS} models at once")
        hold = np.zeros(1, dtype=np.int64)  # the cfuncs read it through its address
        scale_cell = np.array([scale])
        native = native_callbacks()
        table = native["ctx"]
        native_row(table[self._native_rows], model, data, arrays, hold, scale_cell)
        self.model = model if self.model is None else self.model
        if not any(t is table for t in self._native_tables):
            self._native_tables.append(table)
        self._native_rows += 1
        self._keep.append((hold, ref, scale_cell, laws, G, P, band))
        mujoco.set_mjcb_passive(native["passive"].ctypes)
        mujoco.set_mjcb_control(native["control"].ctypes)
        return hold

    def _require_native(self) -> None:
        """Refuse the C-level callbacks where MuJoCo's callbacks were set when the guard was entered."""
        if not self.native_allowed:
            raise UsageError(
                "callbacks='native' needs MuJoCo's callbacks unset (they are set in this process); use "
                "callbacks='python' or 'auto', which hand other models' calls on to them"
            )

    def install_variant_kernels(
        self, model: mujoco.MjModel, data: mujoco.MjData, *, kind: str, arrays: VariantArrays
    ) -> str:
        """Install a plant variant's kernels as the callbacks of ``model`` / ``data`` (one model per guard).

        Args:
            model: the variant model (the motor is actuator 0).
            data: its data.
            kind: one of :data:`smc_mujoco.servo.names.CALLBACK_KINDS`; ``auto`` is ``native`` where
                :attr:`native_allowed`, else ``python``.
            arrays: the kernels and their inputs (:class:`VariantArrays`).

        Returns:
            the kind installed, ``python`` or ``native``.

        Raises:
            UsageError: ``kind="native"`` while MuJoCo already had callbacks installed.
            RuntimeError: the guard already serves a model.
        """
        if self.model is not None:
            raise RuntimeError("a variant's callbacks serve one model per guard")
        kind = ("native" if self.native_allowed else "python") if kind == "auto" else kind
        (self._install_variant_python if kind == "python" else self._install_variant_native)(model, data, arrays)
        return kind

    def _install_variant_python(self, model: mujoco.MjModel, data: mujoco.MjData, a: VariantArrays) -> None:
        """Python callbacks calling the variant's kernels (a Python frame per MuJoCo call)."""
        passive_k, control_k = a.passive, a.control
        qpos, qvel, act, ctrl, qfrc = data.qpos, data.qvel, a.act, data.ctrl, data.qfrc_passive
        p, flags, lay, hold_u, scratch, ref, scale = a.p, a.flags, a.lay, a.hold_u, a.scratch, a.ref, a.scale

        def passive(m: mujoco.MjModel, d: mujoco.MjData) -> None:
            passive_k(qpos, qvel, act, qfrc, p, flags, lay, scratch)

        def control(m: mujoco.MjModel, d: mujoco.MjData) -> None:
            control_k(d.time, qpos, qvel, act, ctrl, p, flags, lay, hold_u, scratch, ref, scale)

        self.install(model, passive=passive, control=control)

    def _install_variant_native(self, model: mujoco.MjModel, data: mujoco.MjData, a: VariantArrays) -> None:
        """The variant's kernels in cfuncs as MuJoCo's callbacks, this model's arrays in their table's row."""
        self._require_native()
        native = variant_native(a.passive_checked, a.control_checked)
        ctx = native["ctx"]
        arrays = {"qpos": data.qpos, "qvel": data.qvel, "act": a.act, "ctrl": data.ctrl, "qfrc": data.qfrc_passive,
                  "p": a.p, "flags": a.flags, "lay": a.lay, "hold_u": a.hold_u, "scratch": a.scratch, "ref": a.ref,
                  "scale": np.array([float(a.scale)])}  # fmt: skip
        self._native_error = variant_row(ctx, model, data, arrays)
        self.model = model
        self._native_tables.append(ctx)
        self._keep.append((data, *arrays.values()))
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
        """Re-raise an exception captured inside a callback (call after each MuJoCo step).

        Raises:
            SimulationError: a variant's kernel raised inside its cfunc (which cannot pass the exception on;
                the Python callbacks raise the kernel's own exception).
        """
        if self.error is None and self._native_error is not None and self._native_error[0]:
            which = "passive" if self._native_error[0] == 1 else "control"
            self.error = SimulationError(
                f"the variant's {which} kernel raised inside MuJoCo's C-level callback, which cannot pass the "
                "exception on; callbacks='python' raises it as it is"
            )
        if self.error is not None:
            raise self.error


def warm_up(arrays: KernelArrays) -> None:
    """Compile (or load from numba's cache) both kernels for the argument types of ``arrays``, on scratch arrays,
    before the stepping, so that the engine's wall time is the simulation's only."""
    mode, laws, G, P, band, ref, _ = arrays.flat()
    scratch = np.zeros(laws.shape[0])
    control_kernel(0.0, scratch, scratch, scratch.copy(), laws, G, ref, 1.0)
    passive_kernel(mode, False, 0.0, scratch, scratch, scratch, scratch.copy(), laws, G, P, band, ref, 1.0)
