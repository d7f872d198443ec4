"""The exported C controller compiled at run time and run as MuJoCo's control callback.

:func:`compile_controller` writes the source of :mod:`smc_mujoco.sim.c_law` into a cache folder of the user's
under the system's temporary directory, compiles it with the machine's C compiler (``$CC``, else ``cc`` or ``gcc`` from
PATH) with ``-O2 -std=c99 -fPIC -shared -ffp-contract=off`` (no ``-ffast-math``, no fused multiply-add), and
loads it with ctypes; a library already built from the same source and compiler is reused (the folder's name
is the hash of both). :func:`install_compiled` installs, through the
:class:`~smc_mujoco.sim.mujoco.callbacks.CallbackGuard`, the paper engine's passive kernel and a control
callback that calls the compiled ``smc_step`` (Python callbacks: one ctypes call per RK4 stage, or per sample
for a sampled controller, whose held value the step loop's hold flag keeps).
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from collections.abc import MutableSequence
from pathlib import Path
from typing import TYPE_CHECKING

import mujoco

from smc_mujoco.errors import UsageError
from smc_mujoco.sim.c_law import ControllerSpec, controller_source

if TYPE_CHECKING:
    from smc_mujoco.sim.mujoco.callbacks import KernelArrays

#: The flags the controller is compiled with: the doubles of the generator's law need IEEE arithmetic as
#: written (no -ffast-math) and no contraction of a * b + c into one rounding (-ffp-contract=off).
CFLAGS: tuple[str, ...] = ("-O2", "-std=c99", "-fPIC", "-shared", "-ffp-contract=off")


def find_compiler(cc: str | None = None) -> str:
    """The C compiler to use: ``cc`` if given, else ``$CC``, else ``cc`` or ``gcc`` from PATH.

    Args:
        cc: a compiler's name or path (None: the environment's).

    Returns:
        the compiler's full path.

    Raises:
        UsageError: no such compiler (one line: what was looked for).
    """
    wanted = cc or os.environ.get("CC") or None
    names = [wanted] if wanted else ["cc", "gcc"]
    for name in names:
        path = shutil.which(name)
        if path is not None:
            return path
    if wanted:
        how = "--cc" if cc else "$CC"
        raise UsageError(f"no C compiler: {how} {wanted!r} is not an executable on PATH; --controller c needs one")
    raise UsageError("no C compiler: neither cc nor gcc is on PATH (and $CC is unset); --controller c needs one")


class CompiledController:
    """A compiled controller: ``step(t, x_meas, v_meas, x_d, v_d)`` calls ``smc_step`` on its own state.

    Attributes:
        spec: the numbers it was generated from.
        path: the shared library.
    """

    def __init__(self, spec: ControllerSpec, path: Path) -> None:
        self.spec, self.path = spec, path
        self._lib = ctypes.CDLL(str(path))
        dbl = ctypes.c_double
        self._step = self._lib.smc_step
        self._step.restype = dbl
        self._step.argtypes = [ctypes.c_void_p, dbl, dbl, dbl, dbl, dbl]
        self._lib.smc_init.restype = None
        self._lib.smc_init.argtypes = [ctypes.c_void_p]
        self._state = ctypes.create_string_buffer(64 + 8 * (spec.sensor.delay + 1))  # >= sizeof(smc_state)
        self.reset()

    def reset(self) -> None:
        """``smc_init``: the memory of a fresh controller."""
        self._lib.smc_init(self._state)

    def step(self, t: float, x_meas: float, v_meas: float, x_d: float, v_d: float) -> float:
        """``smc_step``: the torque demand, N m.

        Args:
            t: time, s.
            x_meas: measured angle (noise included), rad.
            v_meas: measured velocity, rad/s.
            x_d: reference angle, rad.
            v_d: reference velocity, rad/s.
        """
        return self._step(self._state, t, x_meas, v_meas, x_d, v_d)


def compile_controller(spec: ControllerSpec, *, cc: str | None = None) -> CompiledController:
    """Generate, compile (or reuse the cached build of the same source) and load ``spec``'s controller.

    Args:
        spec: the controller (:func:`smc_mujoco.sim.c_law.controller_spec`).
        cc: the C compiler (None: :func:`find_compiler`'s choice).

    Raises:
        UsageError: no C compiler, or the compiler refused the source (its first error line).
    """
    compiler = find_compiler(cc)
    header, source = controller_source(spec)
    key = hashlib.sha256("\0".join((compiler, *CFLAGS, header, source)).encode()).hexdigest()[:20]
    user = os.getuid() if hasattr(os, "getuid") else 0
    root = Path(tempfile.gettempdir()) / f"smc-mujoco-c-{user}"  # the user's own: a library is loaded from it
    folder = root / key
    lib = folder / "smc_controller.so"
    if not lib.is_file():
        from smc_mujoco.files import atomic_path, ensure_dir, write_text

        ensure_dir(folder)
        os.chmod(root, 0o700)
        write_text(folder / "smc_controller.h", header)
        write_text(folder / "smc_controller.c", source)
        with atomic_path(lib) as tmp:
            cmd = [compiler, *CFLAGS, "-o", str(tmp), str(folder / "smc_controller.c"), "-lm"]
            done = subprocess.run(cmd, capture_output=True, text=True, check=False)
            if done.returncode != 0:
                first = next((ln for ln in done.stderr.splitlines() if ln.strip()), f"exit {done.returncode}")
                raise UsageError(f"the C compiler {compiler!r} refused the controller: {first}")
    return CompiledController(spec, lib)


def install_compiled(
    guard: object, model: mujoco.MjModel, data: mujoco.MjData, controller: CompiledController, arrays: KernelArrays
) -> tuple[str, MutableSequence]:
    """Install the passive kernel and the compiled controller as ``model``'s callbacks through ``guard``.

    The layout is :meth:`~smc_mujoco.sim.mujoco.callbacks.CallbackGuard.install_kernels`'s (one plant), with the
    compiled ``controller`` in place of the law. The reference is the one the kernels read (Eq. 29 for an
    empty ``ref``), evaluated at the stage's time and passed to ``smc_step``.

    Args:
        guard: an entered :class:`~smc_mujoco.sim.mujoco.callbacks.CallbackGuard`.
        model: the one-plant model.
        data: its data.
        controller: the compiled controller (reset here).
        arrays: the passive kernel's inputs (:class:`~smc_mujoco.sim.mujoco.callbacks.KernelArrays`) for the
            one plant: its friction mode, law id, gains, plant row, Karnopp band (unused: Karnopp is refused)
            and reference table.

    Returns:
        ``("c", hold)``: the hold flag the step loop sets while a sampled controller holds its value.

    Raises:
        UsageError: the Karnopp friction mode (its stick test needs the law inside the passive callback).
    """
    from smc_mujoco.servo.reference import desired
    from smc_mujoco.sim.mujoco.kernels import MODE_KARNOPP, passive_kernel

    mode, laws, G, P, band, ref, scale = arrays.flat()
    if mode == MODE_KARNOPP:
        raise UsageError("friction='karnopp' with --controller c is not covered (Karnopp's stick test evaluates the "
                         "law inside the friction callback); allowed: callback, native, native-soft")  # fmt: skip
    flag: list[bool] = [False]
    qpos, qvel, ctrl, qfrc = data.qpos, data.qvel, data.ctrl, data.qfrc_passive
    step = controller.step
    controller.reset()

    def passive(m: mujoco.MjModel, d: mujoco.MjData) -> None:
        passive_kernel(mode, flag[0], d.time, qpos, qvel, ctrl, qfrc, laws, G, P, band, ref, scale)

    def control(m: mujoco.MjModel, d: mujoco.MjData) -> None:
        if not flag[0]:
            t = d.time
            xd, vd = desired(t, ref, scale)
            ctrl[0] = step(t, qpos[0], qvel[0], xd, vd)

    guard.install(model, passive=passive, control=control)
    return "c", flag
