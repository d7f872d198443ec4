"""Desired trajectories besides Eq. 29: a sine and a recorded profile, with the paper's as one of them.

Each reference gives ``x_d, v_d, a_d`` on a time grid as numpy arrays, its bounds ``max |v_d|`` and
``max |a_d|`` (the terms of h in Eq. 18 / Eq. A-1 that Eq. 29 fixes at 1 and 12 pi), and a table of
``(x_d, v_d)`` on the RK4 half-step grid in the layout of
:func:`smc_mujoco.servo.reference.reference_table`, which the ODE kernel takes.

A recorded profile (CSV of ``t, x_d``) is interpolated by a C2 cubic spline, so ``v_d`` and ``a_d``
exist and are continuous; ``a_d`` is piecewise linear, ``v_d`` piecewise quadratic, and both bounds are
computed exactly from the pieces.
"""

from __future__ import annotations

import csv
import io
import math
import os
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from smc_mujoco.errors import UsageError, require_finite, require_positive
from smc_mujoco.servo.reference import check_grid, half_step_times

#: The reference kinds an experiment file names.
REFERENCE_KINDS: tuple[str, ...] = ("paper", "sine", "file")

#: Fewest samples a profile may have (a cubic spline through fewer says little about a_d).
MIN_PROFILE_SAMPLES = 4
#: Closest spacing of a profile's samples, s: a spline through samples closer than this (a 1 MHz profile)
#: is a matter of rounding, not of a trajectory (the spline's system is singular at 1e-300 s).
MIN_PROFILE_STEP = 1e-6
#: Largest profile file read, bytes (64 MiB, about 1.6 million samples at full precision): a larger one
#: is refused before it is read, with the reason.
MAX_PROFILE_BYTES = 64 * 2**20
#: A profile file larger than this (8 MiB) says on stderr that it is being read, and how long it took.
ANNOUNCE_PROFILE_BYTES = 8 * 2**20

Arrays = tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]


@dataclass(frozen=True)
class PaperReference:
    """Eq. 29: ``x_d = sin(8 pi t)/(16 pi) - sin(12 pi t)/(24 pi)``, period 1 s, starting at rest at 0."""

    kind: str = field(default="paper", init=False)

    def evaluate(self, t: NDArray[np.float64] | float) -> Arrays:
        """``(x_d, v_d, a_d)`` at times ``t`` (s), in rad, rad/s, rad/s^2, each shaped like ``t``."""
        from smc_mujoco.servo.reference import reference

        xd, vd, ad = reference(np.asarray(t, dtype=np.float64))
        return np.asarray(xd), np.asarray(vd), np.asarray(ad)

    def bounds(self) -> tuple[float, float]:
        """``(max |v_d|, max |a_d|)``: Eq. 29's printed bounds 1 rad/s and 12 pi rad/s^2."""
        from smc_mujoco.servo.reference import AD_MAX, VD_MAX

        return VD_MAX, AD_MAX

    def table(self, n0: int, n: int, h: float) -> NDArray[np.float64]:
        """``(x_d, v_d)`` at ``t = (2 n0 + j) h / 2``, ``j < 2 n + 1``: a (2n+1, 2) array (the RK4 stage grid).

        Args:
            n0: step index of the first point (t = n0 h).
            n: number of steps of length ``h`` the table covers.
            h: integration step, s.
        """
        from smc_mujoco.servo.reference import reference_table

        check_grid(n0, n, h)
        out = np.empty((2 * n + 1, 2), dtype=np.float64)
        reference_table(2 * int(n0), 2 * int(n) + 1, 0.5 * h, out)
        return out

    def covers(self, duration: float) -> None:
        """Eq. 29 is defined for every t: any horizon is covered."""


@dataclass(frozen=True)
class SineReference:
    """``x_d = offset + amplitude sin(2 pi frequency t + phase)``.

    Attributes:
        amplitude: rad (any finite sign).
        frequency: Hz (> 0).
        offset: rad (finite).
        phase: rad (finite): the sine's phase at t = 0.
    """

    amplitude: float
    frequency: float
    offset: float = 0.0
    phase: float = 0.0
    kind: str = field(default="sine", init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "amplitude", require_finite("amplitude", self.amplitude))
        object.__setattr__(self, "frequency", require_positive("frequency", self.frequency))
        object.__setattr__(self, "offset", require_finite("offset", self.offset))
        object.__setattr__(self, "phase", require_finite("phase", self.phase))

    def evaluate(self, t: NDArray[np.float64] | float) -> Arrays:
        """``(x_d, v_d, a_d)`` at times ``t`` (s), in rad, rad/s, rad/s^2, each shaped like ``t``."""
        w = 2.0 * math.pi * self.frequency
        t = np.asarray(t, dtype=np.float64)
        arg = w * t if self.phase == 0.0 else w * t + self.phase
        sn, cs = np.sin(arg), np.cos(arg)
        return self.offset + self.amplitude * sn, w * self.amplitude * cs, -w * w * self.amplitude * sn

    def shifted(self, t0: float) -> SineReference:
        """The sine as seen from reference time ``t0`` (s): ``x_d(t + t0)``, the phase advanced by 2 pi f t0."""
        phase = math.remainder(self.phase + 2.0 * math.pi * self.frequency * require_finite("t0", t0), 2.0 * math.pi)
        return SineReference(self.amplitude, self.frequency, self.offset, phase)

    def bounds(self) -> tuple[float, float]:
        """``(max |v_d|, max |a_d|) = (w |A|, w^2 |A|)`` with ``w = 2 pi frequency``."""
        w = 2.0 * math.pi * self.frequency
        return w * abs(self.amplitude), w * w * abs(self.amplitude)

    def table(self, n0: int, n: int, h: float) -> NDArray[np.float64]:
        """``(x_d, v_d)`` on the half-step grid, as :meth:`PaperReference.table` (a (2n+1, 2) array)."""
        check_grid(n0, n, h)
        xd, vd, _ = self.evaluate(half_step_times(int(n0), int(n), h))
        return np.stack([xd, vd], axis=1)

    def covers(self, duration: float) -> None:
        """A sine is defined for every t: any horizon is covered."""


@dataclass(frozen=True, eq=False)
class ProfileReference:
    """A recorded profile ``x_d(t)`` through samples, interpolated by a C2 cubic spline (not-a-knot ends).

    Attributes:
        t: (n,) sample times, s: finite, strictly increasing, the first at or before 0.
        xd: (n,) desired positions at ``t``, rad (finite).
        source: where the samples came from (a file name, for messages).
    """

    t: NDArray[np.float64]
    xd: NDArray[np.float64]
    source: str = "profile"
    kind: str = field(default="file", init=False)

    def __post_init__(self) -> None:
        from scipy.interpolate import CubicSpline

        t = np.asarray(self.t, dtype=np.float64).reshape(-1)
        xd = np.asarray(self.xd, dtype=np.float64).reshape(-1)
        where = self.source
        if t.shape != xd.shape:
            raise UsageError(f"{where}: t has {t.size} samples and x_d {xd.size}; they must pair up")
        if t.size < MIN_PROFILE_SAMPLES:
            raise UsageError(f"{where}: {t.size} samples; a profile needs at least {MIN_PROFILE_SAMPLES}")
        for name, a in (("t", t), ("x_d", xd)):
            bad = np.flatnonzero(~np.isfinite(a))
            if bad.size:
                raise UsageError(f"{where}: {name}={float(a[bad[0]])!r} at sample {bad[0] + 1} is not finite")
        step = np.diff(t)
        if (step <= 0).any():
            i = int(np.flatnonzero(step <= 0)[0])
            raise UsageError(
                f"{where}: t={float(t[i + 1])!r} at sample {i + 2} does not follow t={float(t[i])!r}; "
                "t must increase strictly"
            )
        if (step < MIN_PROFILE_STEP).any():
            i = int(np.flatnonzero(step < MIN_PROFILE_STEP)[0])
            raise UsageError(
                f"{where}: t={float(t[i + 1])!r} at sample {i + 2} follows t={float(t[i])!r} by {float(step[i])!r} s; "
                f"samples must be at least {MIN_PROFILE_STEP:g} s apart"
            )
        if t[0] > 0.0:
            raise UsageError(f"{where}: the profile starts at t={float(t[0])!r}; it must start at or before t = 0")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "xd", xd)
        try:
            with np.errstate(over="ignore", invalid="ignore"):  # what overflows is refused just below
                object.__setattr__(self, "_spline", CubicSpline(t, xd, bc_type="not-a-knot"))
            vmax, amax = self.bounds()
        except (ValueError, np.linalg.LinAlgError):  # slopes past the float range
            vmax = amax = math.inf
        if not (math.isfinite(vmax) and math.isfinite(amax)):
            raise UsageError(
                f"{where}: x_d up to {float(np.abs(xd).max()):.4g} rad gives max |v_d| = {vmax:.4g} rad/s, "
                f"max |a_d| = {amax:.4g} rad/s^2: the profile's bounds must be finite numbers"
            )

    @property
    def end(self) -> float:
        """Last sample time, s: the longest horizon the profile covers."""
        return float(self.t[-1])

    def covers(self, duration: float) -> None:
        """Raise UsageError unless the profile reaches ``duration`` (s): no value is made up past its end."""
        if require_positive("duration", duration) > self.end:
            raise UsageError(
                f"duration={duration!r} runs past the end of {self.source} (t = {self.end!r} s); "
                "shorten the run or extend the profile"
            )

    def evaluate(self, t: NDArray[np.float64] | float) -> Arrays:
        """``(x_d, v_d, a_d)`` at times ``t`` (s, inside the profile), in rad, rad/s, rad/s^2, shaped like ``t``."""
        t = np.asarray(t, dtype=np.float64)
        if t.size and (t.min() < self.t[0] or t.max() > self.end):
            raise UsageError(
                f"t in [{float(t.min())!r}, {float(t.max())!r}] s lies outside {self.source} "
                f"([{float(self.t[0])!r}, {self.end!r}] s)"
            )
        sp = self._spline
        return sp(t), sp(t, 1), sp(t, 2)

    def bounds(self) -> tuple[float, float]:
        """``(max |v_d|, max |a_d|)`` over the profile, exact for the spline.

        a_d is linear on each piece, so its extremes lie at the knots; v_d is quadratic on each piece, so
        its extremes lie at the knots or where a_d = 0 inside a piece.
        """
        sp = self._spline
        with np.errstate(over="ignore", invalid="ignore"):  # a profile whose bounds overflow is refused by them
            a_knots = sp(self.t, 2)
            a0, a1 = a_knots[:-1], a_knots[1:]
            cross = (np.sign(a0) * np.sign(a1) < 0) & (a0 != a1)
            frac = np.where(cross, a0 / np.where(cross, a0 - a1, 1.0), 0.0)
            t_inner = self.t[:-1][cross] + frac[cross] * np.diff(self.t)[cross]
            v = np.concatenate([sp(self.t, 1), sp(t_inner, 1)])
            return float(np.abs(v).max()), float(np.abs(a_knots).max())

    def jumps(self) -> tuple[float, float]:
        """Largest jump of v_d and of a_d across the interior knots (rad/s, rad/s^2): 0 up to rounding (C2)."""
        c = self._spline.c  # (4, pieces): x_d = c0 dt^3 + c1 dt^2 + c2 dt + c3 on each piece
        dt = np.diff(self.t)[:-1]
        v_left = 3 * c[0, :-1] * dt**2 + 2 * c[1, :-1] * dt + c[2, :-1]
        a_left = 6 * c[0, :-1] * dt + 2 * c[1, :-1]
        v_right, a_right = c[2, 1:], 2 * c[1, 1:]
        if v_left.size == 0:
            return 0.0, 0.0
        return float(np.abs(v_left - v_right).max()), float(np.abs(a_left - a_right).max())

    def table(self, n0: int, n: int, h: float) -> NDArray[np.float64]:
        """``(x_d, v_d)`` on the half-step grid, as :meth:`PaperReference.table` (a (2n+1, 2) array)."""
        check_grid(n0, n, h)
        xd, vd, _ = self.evaluate(half_step_times(int(n0), int(n), h))
        return np.stack([xd, vd], axis=1)


@dataclass(frozen=True)
class ShiftedReference:
    """A reference seen from reference time ``t0``: ``x_d(t + t0)``, so a run can start at any phase.

    A counterexample of a proof lies at a phase t0 of the reference; its replay starts there. Both engines
    read a shifted reference off its table (:meth:`table`), as any reference other than Eq. 29 itself.

    Attributes:
        base: the reference shifted (Eq. 29 or a profile; a sine shifts its own phase, :meth:`SineReference.shifted`).
        t0: the shift, s (finite, >= 0 for a profile, which must cover ``t + t0``).
    """

    base: PaperReference | ProfileReference
    t0: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "t0", require_finite("t0", self.t0))

    @property
    def kind(self) -> str:
        """The base's kind."""
        return self.base.kind

    def evaluate(self, t: NDArray[np.float64] | float) -> Arrays:
        """``(x_d, v_d, a_d)`` of the base at ``t + t0``, shaped like ``t``."""
        return self.base.evaluate(np.asarray(t, dtype=np.float64) + self.t0)

    def bounds(self) -> tuple[float, float]:
        """The base's bounds (a shift changes no maximum)."""
        return self.base.bounds()

    def table(self, n0: int, n: int, h: float) -> NDArray[np.float64]:
        """``(x_d, v_d)`` on the half-step grid shifted by t0, as :meth:`PaperReference.table` (a (2n+1, 2) array)."""
        check_grid(n0, n, h)
        xd, vd, _ = self.evaluate(half_step_times(int(n0), int(n), h))
        return np.stack([xd, vd], axis=1)

    def covers(self, duration: float) -> None:
        """The base must cover ``t0 + duration``."""
        self.base.covers(duration + self.t0)


Reference = PaperReference | SineReference | ProfileReference | ShiftedReference


def shifted(reference: Reference, t0: float) -> Reference:
    """``reference`` seen from reference time ``t0`` (s): a run with it starts where the original is at t0.

    Args:
        reference: any reference; a sine keeps its kind (its phase moves), others become a :class:`ShiftedReference`.
        t0: the shift, s.
    """
    if t0 == 0.0:
        return reference
    if isinstance(reference, SineReference):
        return reference.shifted(t0)
    if isinstance(reference, ShiftedReference):
        return shifted(reference.base, reference.t0 + t0)
    return ShiftedReference(reference, t0)


def read_profile(path: str | os.PathLike[str]) -> ProfileReference:
    """A profile from a CSV file of two columns ``t, x_d`` (s, rad), an optional header line, ``#`` comments.

    The file is UTF-8 (or ASCII; a byte-order mark is allowed) and at most :data:`MAX_PROFILE_BYTES`; one of
    more than :data:`ANNOUNCE_PROFILE_BYTES` says on stderr that it is read and how long that took.

    Raises:
        UsageError: a missing file, one over the size limit or not UTF-8, a line that is not two numbers,
            non-finite values, t not strictly increasing or samples closer than :data:`MIN_PROFILE_STEP`,
            fewer than :data:`MIN_PROFILE_SAMPLES` samples, a first t after 0, or bounds that are not finite.
    """
    p = Path(path)
    if not p.is_file():
        raise UsageError(f"reference file {str(p)!r} does not exist; give a CSV file of t, x_d")
    size = p.stat().st_size
    if size > MAX_PROFILE_BYTES:
        raise UsageError(
            f"{p}: {size / 2**20:.1f} MiB; a reference profile is read up to {MAX_PROFILE_BYTES / 2**20:.0f} MiB "
            f"(about {MAX_PROFILE_BYTES // 40 / 1e6:.1f} million samples): the run sees it only through a spline "
            "at its step, so resample it (10 kHz is finer than any servo loop) and keep the horizon the run needs"
        )
    say = None
    if size > ANNOUNCE_PROFILE_BYTES:
        from smc_mujoco.progress import stage_printer

        say = stage_printer("reference")
        say(f"reading {p} ({size / 2**20:.1f} MiB)")
    t0 = time.perf_counter()
    raw = p.read_bytes()
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        raise UsageError(
            f"{p}:{line}: byte 0x{raw[exc.start]:02x} is not UTF-8 text; save the file as UTF-8 (or ASCII)"
        ) from None
    arr = _fast_rows(text)
    if arr is None:
        arr = _checked_rows(text, p)
    if say is not None:
        say(f"{p}: {len(arr)} samples read in {time.perf_counter() - t0:.1f} s")
    return ProfileReference(arr[:, 0], arr[:, 1], source=str(p))


def _header_end(text: str) -> int:
    """Where the data of ``text`` start: after leading comments and blank lines and the header ``t,x_d``, if any."""
    pos = 0
    for line in io.StringIO(text):
        cells = [c.strip().lower() for c in line.partition("#")[0].split(",")]
        if not any(cells):
            pos += len(line)
            continue
        return pos + len(line) if cells == ["t", "x_d"] else pos
    return pos


def _fast_rows(text: str) -> NDArray[np.float64] | None:
    """The rows as an (n, 2) array through numpy's C reader, or None where it does not read them as two numbers."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "input contained no data" for a file of comments only
        try:
            arr = np.loadtxt(io.StringIO(text[_header_end(text):]), delimiter=",", comments="#", quotechar='"',
                             dtype=np.float64, ndmin=2)  # fmt: skip
        except ValueError:
            return None
    if arr.size == 0:
        return np.empty((0, 2))
    return arr if arr.shape[1] == 2 else None


def _checked_rows(text: str, p: Path) -> NDArray[np.float64]:
    """The rows read line by line, so that the first bad one is named with its line number."""
    rows: list[tuple[float, float]] = []
    for line_no, line in enumerate(text.splitlines(), start=1):
        cells = [c.strip() for c in next(csv.reader([line.partition("#")[0]]), [])]  # "#" to the end: a comment
        if not any(cells):
            continue
        if not rows and [c.lower() for c in cells] == ["t", "x_d"]:
            continue  # the header
        try:
            if len(cells) != 2:
                raise ValueError
            rows.append((float(cells[0]), float(cells[1])))
        except ValueError:
            raise UsageError(f"{p}:{line_no}: {','.join(cells)!r} is not a row of two numbers t, x_d") from None
    return np.array(rows, dtype=np.float64).reshape(-1, 2)


def make_reference(
    kind: str, *, amplitude: float = 0.0, frequency: float = 1.0, offset: float = 0.0, file: str | None = None,
    phase: float = 0.0,
) -> Reference:  # fmt: skip
    """The reference of ``kind`` ("paper", "sine" or "file"; see :data:`REFERENCE_KINDS`).

    Args:
        kind: which reference.
        amplitude: sine amplitude, rad.
        frequency: sine frequency, Hz.
        offset: sine offset, rad.
        file: CSV profile for ``kind = "file"``.
        phase: sine phase at t = 0, rad.
    """
    if kind == "paper":
        return PaperReference()
    if kind == "sine":
        return SineReference(amplitude, frequency, offset, phase)
    if kind == "file":
        if not file:
            raise UsageError("reference kind='file' needs a file (a CSV of t, x_d)")
        return read_profile(file)
    raise UsageError(f"reference kind={kind!r} is not known; allowed: {', '.join(REFERENCE_KINDS)}")
