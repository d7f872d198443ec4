"""The C-level callbacks: numba cfuncs that MuJoCo calls directly, no Python frame per call.

They call the same kernels as the Python callbacks (:mod:`smc_mujoco.sim.mujoco.kernels` for the paper's
servo, the plant variants' kernels for a variant), so the bits are the same. A cfunc receives only the raw
mjModel* and mjData*; what it reads comes through a context table whose address is compiled into it. This
module builds the cfuncs and fills their rows (:func:`native_row`, :func:`variant_row`);
:class:`smc_mujoco.sim.mujoco.callbacks.CallbackGuard`, the one place that sets MuJoCo's callbacks,
installs them and clears the rows on exit.
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np
from numba import njit
from numpy.typing import NDArray

from smc_mujoco.sim.mujoco.kernels import control_kernel, passive_kernel

# The same kernels called from numba cfuncs that MuJoCo calls directly: no Python frame per call.
# A cfunc gets only the raw mjModel* and mjData*, so what it needs comes through a context table
# whose address is compiled into it (once per process, on first use): one row per model being
# stepped (up to MAX_NATIVE_MODELS, for models stepped at once in threads), each with the addresses
# of the model, the data, the arrays, and the byte offset of mjData.time (found by scanning the
# struct for a sentinel value, the one field the cfunc reads through the mjData pointer). A call
# finds its row by the (model, data) pair; rows belong to one model each, so the threads that step
# different models read disjoint parameters.

_CTX_MODEL, _CTX_DATA, _CTX_N, _CTX_MODE, _CTX_HOLD, _CTX_TIME = 0, 1, 2, 3, 4, 5
_CTX_QPOS, _CTX_QVEL, _CTX_CTRL, _CTX_QFRC, _CTX_LAWS, _CTX_G, _CTX_P, _CTX_BAND = 6, 7, 8, 9, 10, 11, 12, 13
_CTX_REF, _CTX_NREF, _CTX_SCALE = 14, 15, 16
_CTX_LEN = 17
#: Models one guard can serve with the C-level callbacks at once (one per stepping thread).
MAX_NATIVE_MODELS = 64
_NATIVE: dict[str, object] = {}


def _pointers() -> tuple[object, object]:
    """``(f64_ptr, i64_ptr)``: numba intrinsics that turn an int64 address into a pointer to float64 / int64."""
    if "pointers" in _NATIVE:
        return _NATIVE["pointers"]
    from numba import types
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

    _NATIVE["pointers"] = pointer_to(types.float64), pointer_to(types.int64)
    return _NATIVE["pointers"]


def native_callbacks() -> dict[str, object]:
    """The context array and the two cfuncs (compiled on first use, then kept for the process)."""
    if "passive" in _NATIVE:
        return _NATIVE
    from numba import carray, cfunc, types

    f64_ptr, i64_ptr = _pointers()
    ctx = np.zeros((MAX_NATIVE_MODELS, _CTX_LEN), dtype=np.int64)
    addr = ctx.ctypes.data

    @njit(inline="always")
    def row(m, d):
        """The context row of (m, d), or a zero row (no model of ours) if none."""
        table = carray(i64_ptr(addr), (MAX_NATIVE_MODELS, _CTX_LEN))
        for r in range(MAX_NATIVE_MODELS):
            if table[r, _CTX_MODEL] == m and table[r, _CTX_DATA] == d:
                return table[r]
        return table[0, :0]

    @cfunc(types.void(types.int64, types.int64))
    def passive(m, d):  # pragma: no cover - runs inside MuJoCo
        c = row(m, d)
        if c.shape[0] == 0:
            return
        n = c[_CTX_N]
        hold = i64_ptr(c[_CTX_HOLD])[0] != 0
        t = f64_ptr(d + c[_CTX_TIME])[0]
        band = carray(f64_ptr(c[_CTX_BAND]), n)
        ref = carray(f64_ptr(c[_CTX_REF]), (c[_CTX_NREF], 2))
        passive_kernel(
            c[_CTX_MODE], hold, t, carray(f64_ptr(c[_CTX_QPOS]), n), carray(f64_ptr(c[_CTX_QVEL]), n),
            carray(f64_ptr(c[_CTX_CTRL]), n), carray(f64_ptr(c[_CTX_QFRC]), n), carray(i64_ptr(c[_CTX_LAWS]), n),
            carray(f64_ptr(c[_CTX_G]), (n, 6)), carray(f64_ptr(c[_CTX_P]), (n, 6)), band,
            ref, f64_ptr(c[_CTX_SCALE])[0],
        )  # fmt: skip

    @cfunc(types.void(types.int64, types.int64))
    def control(m, d):  # pragma: no cover - runs inside MuJoCo
        c = row(m, d)
        if c.shape[0] == 0 or i64_ptr(c[_CTX_HOLD])[0] != 0:
            return
        n = c[_CTX_N]
        t = f64_ptr(d + c[_CTX_TIME])[0]
        control_kernel(
            t, carray(f64_ptr(c[_CTX_QPOS]), n), carray(f64_ptr(c[_CTX_QVEL]), n), carray(f64_ptr(c[_CTX_CTRL]), n),
            carray(i64_ptr(c[_CTX_LAWS]), n), carray(f64_ptr(c[_CTX_G]), (n, 6)),
            carray(f64_ptr(c[_CTX_REF]), (c[_CTX_NREF], 2)), f64_ptr(c[_CTX_SCALE])[0],
        )  # fmt: skip

    _NATIVE.update(ctx=ctx, passive=passive, control=control)
    return _NATIVE


# The plant variants' kernels (:mod:`smc_mujoco.sim.mujoco.variant_callbacks`) from cfuncs the same way: a
# variant's guard serves one model, so its table is one row, [model, data, time offset, error, then the address
# and the length of each array of _VARIANT_SLOTS]; the kernels come from the caller (one pair of cfuncs per pair
# of kernels, compiled on first use). An exception cannot leave a cfunc (numba would print it and carry on), so
# the cfuncs call the kernels' checked forms, which catch it and return 1 (a try block in a cfunc itself would
# multiply its compile time on every first use: the checked forms are cached kernels); the cfunc writes which
# kernel raised to the row's error cell (1 passive, 2 control) and does nothing from then on, and the guard
# raises after the step, as it does for the Python callbacks' exceptions.

_V_MODEL, _V_DATA, _V_TIME, _V_ERROR, _V_ARRAYS = 0, 1, 2, 3, 4
#: The variant kernels' arrays in their table's order, with their dtypes.
_VARIANT_SLOTS = tuple(
    (name, np.int64 if name in ("flags", "lay") else np.float64)
    for name in ("qpos", "qvel", "act", "ctrl", "qfrc", "p", "flags", "lay", "hold_u", "scratch", "ref", "scale")
)
_V_LEN = _V_ARRAYS + 2 * len(_VARIANT_SLOTS)


def variant_native(passive_checked: Callable, control_checked: Callable) -> dict[str, object]:
    """The one-row context array and the two cfuncs that call ``passive_checked`` and ``control_checked``
    (:class:`VariantArrays`' layout), compiled on first use for that pair, then kept for the process."""
    key = ("variant", passive_checked, control_checked)
    if key in _NATIVE:
        return _NATIVE[key]
    from numba import carray, cfunc, types

    f64_ptr, i64_ptr = _pointers()
    ctx = np.zeros(_V_LEN, dtype=np.int64)
    addr = ctx.ctypes.data
    QPOS, QVEL, ACT, CTRL, QFRC, P, FLAGS, LAY, HOLD, SCRATCH, REF, SCALE = range(len(_VARIANT_SLOTS))

    @njit(inline="always")
    def f64(c, k):
        return carray(f64_ptr(c[_V_ARRAYS + 2 * k]), c[_V_ARRAYS + 2 * k + 1])

    @njit(inline="always")
    def i64(c, k):
        return carray(i64_ptr(c[_V_ARRAYS + 2 * k]), c[_V_ARRAYS + 2 * k + 1])

    @njit(inline="always")
    def ours(m, d):
        """This model's row, or an empty one (another model's call, or no model installed)."""
        c = carray(i64_ptr(addr), _V_LEN)
        return c if c[_V_MODEL] == m and c[_V_DATA] == d and c[_V_ERROR] == 0 else c[:0]

    @cfunc(types.void(types.int64, types.int64))
    def passive(m, d):  # pragma: no cover - runs inside MuJoCo
        c = ours(m, d)
        if c.shape[0] == 0:
            return
        if passive_checked(f64(c, QPOS), f64(c, QVEL), f64(c, ACT), f64(c, QFRC), f64(c, P), i64(c, FLAGS),
                           i64(c, LAY), f64(c, SCRATCH)):  # fmt: skip
            c[_V_ERROR] = 1

    @cfunc(types.void(types.int64, types.int64))
    def control(m, d):  # pragma: no cover - runs inside MuJoCo
        c = ours(m, d)
        if c.shape[0] == 0:
            return
        ref = carray(f64_ptr(c[_V_ARRAYS + 2 * REF]), (c[_V_ARRAYS + 2 * REF + 1], 2))
        if control_checked(f64_ptr(d + c[_V_TIME])[0], f64(c, QPOS), f64(c, QVEL), f64(c, ACT), f64(c, CTRL),
                           f64(c, P), i64(c, FLAGS), i64(c, LAY), f64(c, HOLD), f64(c, SCRATCH), ref,
                           f64(c, SCALE)[0]):  # fmt: skip
            c[_V_ERROR] = 2

    _NATIVE[key] = {"ctx": ctx, "passive": passive, "control": control}
    return _NATIVE[key]


def time_offset(data: mujoco.MjData) -> int:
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


def native_row(ctx: NDArray[np.int64], model: mujoco.MjModel, data: mujoco.MjData, arrays: tuple,
               hold: NDArray[np.int64], scale_cell: NDArray[np.float64]) -> None:  # fmt: skip
    """Fill the paper kernels' context row ``ctx`` for ``model`` / ``data`` (the (model, data) pair last, so that no
    call finds a half-written row).

    Args:
        ctx: a row of :func:`native_callbacks`' table.
        model, data: the model being stepped and its data.
        arrays: ``(mode, laws, G, P, band, ref, scale)`` as :meth:`CallbackGuard.install_kernels` takes them.
        hold: (1,) int64 the cfuncs read through its address (1: the sampled control is held).
        scale_cell: (1,) float64 holding ``scale``.
    """
    mode, laws, G, P, band, ref, _ = arrays
    ctx[:] = 0
    ctx[_CTX_N] = model.nu
    ctx[_CTX_MODE] = mode
    ctx[_CTX_TIME] = time_offset(data)
    ctx[_CTX_NREF] = ref.shape[0]
    for slot, arr in ((_CTX_HOLD, hold), (_CTX_QPOS, data.qpos), (_CTX_QVEL, data.qvel), (_CTX_CTRL, data.ctrl),
                      (_CTX_QFRC, data.qfrc_passive), (_CTX_LAWS, laws), (_CTX_G, G), (_CTX_P, P),
                      (_CTX_BAND, band), (_CTX_REF, ref), (_CTX_SCALE, scale_cell)):  # fmt: skip
        assert arr.flags.c_contiguous
        ctx[slot] = arr.ctypes.data
    ctx[_CTX_DATA] = data._address
    ctx[_CTX_MODEL] = model._address


def variant_row(ctx: NDArray[np.int64], model: mujoco.MjModel, data: mujoco.MjData,
                arrays: dict[str, NDArray]) -> NDArray[np.int64]:  # fmt: skip
    """Fill a variant's one-row context ``ctx`` (:func:`variant_native`); returns its error cell, (1,) int64
    (0 while the kernels run, 1 or 2 once the passive or the control kernel raised).

    Args:
        ctx: the variant cfuncs' context array.
        model, data: the variant model and its data.
        arrays: name -> array, for every name of the table's slots (qpos, qvel, act, ctrl, qfrc, p, flags, lay,
            hold_u, scratch, ref, scale), each C-contiguous of its dtype.

    Raises:
        TypeError: an array that is not of its slot's layout.
    """
    ctx[:] = 0  # the (model, data) pair last: no call finds a half-written row
    ctx[_V_TIME] = time_offset(data)
    for k, (name, dtype) in enumerate(_VARIANT_SLOTS):
        arr = arrays[name]
        shape_ok = arr.shape[1:] == (2,) if name == "ref" else (arr.ndim == 1 and arr.shape[0] > 0)
        if not (arr.flags.c_contiguous and arr.dtype == dtype and shape_ok):
            raise TypeError(f"the variant's {name}: a C-contiguous {np.dtype(dtype)} array of its layout")
        ctx[_V_ARRAYS + 2 * k], ctx[_V_ARRAYS + 2 * k + 1] = arr.ctypes.data, arr.shape[0]
    ctx[_V_DATA] = data._address
    ctx[_V_MODEL] = model._address
    return ctx[_V_ERROR : _V_ERROR + 1]
