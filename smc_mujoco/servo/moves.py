"""Servo references: a step and point-to-point moves with dwells, as piecewise polynomials of t.

Both kinds are piecewise polynomials ``x_d(t) = sum_k c_k (t - t_i)^k`` on knots ``t_0 = 0 < t_1 < ...``;
before 0 and after the last knot x_d rests (``v_d = a_d = 0``). Each gives ``x_d, v_d, a_d`` on a time
grid, its bounds ``max |v_d|``, ``max |a_d|`` (the terms of h in Eq. 18 / Eq. A-1) computed from its
construction, and the ``(x_d, v_d)`` table on the RK4 half-step grid that both engines read
(:func:`smc_mujoco.servo.reference.desired`), so the ODE and MuJoCo run the same reference.

**A move** (``kind = "move"``) goes ``distance`` rad from rest to rest with a velocity profile:

* ``trapezoid``: acceleration +a_max, cruise at v_max, deceleration -a_max (a triangle, peak
  ``sqrt(distance a_max)``, when the distance is too short to reach v_max). x_d is C1: v_d is continuous
  and piecewise linear, a_d is piecewise constant and jumps at the phase boundaries.
* ``s-curve``: the same with a jerk limit ``jerk``: a_d ramps at ±jerk, so x_d is C2 (a_d continuous,
  piecewise linear). Where a_max or v_max cannot be reached in the distance, the peak velocity is found by
  bisection of the distance equation (60 halvings: to rounding).

It starts with a dwell (``dwell`` s at rest at 0), then makes the move and dwells again, ``repeat`` times;
with ``back_and_forth`` each forward move is followed by the move back and a dwell. The error dynamics
(Eq. 7) take only v_d and a_d: a jump of a_d at a knot happens on a set of times of measure zero, which
changes no Carathéodory solution, and the enclosures (:mod:`smc_mujoco.theory.enclosures`) take each piece
on its own closed interval (its one-sided limits), so the proofs cover a trapezoid as they cover an S-curve.

**A step** (``kind = "step"``) of ``amplitude`` rad at ``t_step`` s has two forms:

* ``rise = 0`` (the default): the ideal step. x_d jumps; v_d and a_d of the jump are impulses (a Dirac in
  v_d), which no bound on |v_d| or |a_d| holds. The engines track x_d as it is tabled: e1 jumps by
  ``-amplitude`` between two half-step points at t_step, with v_d = a_d = 0 on both sides. That is a new
  initial error of a piecewise-constant reference: each side is the servo at rest, and the sets of the design
  (made for bounds 0, 0) hold on each side, but the jump itself moves e(t) by the amplitude, off the
  invariance argument. So the proofs say ``not covered`` for an ideal step (with that reason), and the
  metrics judge the response after the jump.
* ``rise > 0``: a fast smooth rise of that duration, the quintic ``x_d = A (10 s^3 - 15 s^4 + 6 s^5)``,
  ``s = (t - t_step) / rise``: x_d is C2 with ``max |v_d| = 15 A / (8 rise)`` and
  ``max |a_d| = 10 A / (sqrt(3) rise^2)``, a piecewise polynomial the proofs enclose exactly.

:meth:`moves` lists each move's start and end, its positions and the dwell after it, for the servo metrics
(:mod:`smc_mujoco.sim.servo_metrics`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from smc_mujoco.errors import UsageError
from smc_mujoco.servo.reference import check_grid, half_step_times
from smc_mujoco.servo.references import Arrays

#: The kinds this module makes.
MOVE_KINDS: tuple[str, ...] = ("step", "move")
#: Velocity profiles of a move.
PROFILES: tuple[str, ...] = ("trapezoid", "s-curve")
#: Most moves one reference may hold (repeat, times 2 with back_and_forth).
MAX_MOVES = 10_000
#: Degree + 1 of the pieces (the quintic rise of a smooth step).
_NCOEF = 6

#: The keys of each kind in an experiment's [reference] table (and in ``--reference KIND:KEY=VALUE,...``).
KIND_KEYS: dict[str, tuple[str, ...]] = {
    "step": ("amplitude", "t_step", "rise"),
    "move": ("distance", "v_max", "a_max", "profile", "jerk", "dwell", "repeat", "back_and_forth"),
}
#: The comment the experiment template prints beside each key (those the sine shares are in the schema).
MOVE_KEY_DOCS: dict[str, str] = {
    "t_step": "time of the step, s (>= 0)",
    "rise": "step rise time, s (>= 0; 0: an ideal jump, which the proofs do not cover; > 0: a C2 quintic rise)",
    "distance": "move distance, rad (finite, != 0; the sign is the direction)",
    "v_max": "move velocity limit, rad/s (> 0)",
    "a_max": "move acceleration limit, rad/s^2 (> 0)",
    "profile": f"move velocity profile: {' | '.join(PROFILES)}",
    "jerk": "s-curve jerk limit, rad/s^3 (> 0; s-curve only)",
    "dwell": "rest before the first move and after each move, s (>= 0)",
    "repeat": "number of moves (integer >= 1; with back_and_forth: of forward-and-back pairs)",
    "back_and_forth": "true: each move is followed by the move back (and a dwell)",
}
#: Example values the template writes (commented out) for a kind that is not given.
MOVE_EXAMPLES: dict[str, object] = {
    "t_step": 0.5, "rise": 0.0, "distance": 0.5, "v_max": 2.0, "a_max": 20.0, "profile": "trapezoid",
    "jerk": 400.0, "dwell": 0.5, "repeat": 1, "back_and_forth": False,
}  # fmt: skip


@dataclass(frozen=True)
class Move:
    """One move of a reference, for the servo metrics.

    Attributes:
        start: time the move starts, s.
        end: time it ends (x_d at rest at :attr:`x_to` from here), s.
        x_from: x_d before it, rad.
        x_to: x_d after it, rad.
        hold_until: end of the dwell after it (the next move's start, or inf for the last), s.
    """

    start: float
    end: float
    x_from: float
    x_to: float
    hold_until: float

    @property
    def distance(self) -> float:
        """``x_to - x_from``, rad."""
        return self.x_to - self.x_from


@dataclass(frozen=True, eq=False)
class PiecewiseReference:
    """A reference made of polynomial pieces (the common part of :class:`StepReference` and :class:`MoveReference`).

    Attributes:
        knots: (n + 1,) piece boundaries, s, increasing from 0.
        coef: (n, 6) coefficients of ``x_d`` on each piece in powers of ``t - knots[i]`` (ascending).
        vd_max: max |v_d|, rad/s.
        ad_max: max |a_d|, rad/s^2.
        move_list: the moves (:class:`Move`).
    """

    knots: NDArray[np.float64]
    coef: NDArray[np.float64]
    vd_max: float
    ad_max: float
    move_list: tuple[Move, ...]

    def params(self) -> dict[str, object]:
        """The parameters that make the reference (each kind's own keys)."""
        return {"knots": self.knots.tolist(), "coef": self.coef.tolist()}

    def __eq__(self, other: object) -> bool:
        return type(other) is type(self) and other.params() == self.params()  # type: ignore[attr-defined]

    def __hash__(self) -> int:
        return hash((type(self).__name__, tuple(self.params().items())))

    @property
    def end(self) -> float:
        """The last knot, s: x_d rests from here on."""
        return float(self.knots[-1])

    def evaluate(self, t: NDArray[np.float64] | float) -> Arrays:
        """``(x_d, v_d, a_d)`` at times ``t`` (s), in rad, rad/s, rad/s^2, each shaped like ``t``."""
        t = np.asarray(t, dtype=np.float64)
        n = self.coef.shape[0]
        i = np.clip(np.searchsorted(self.knots, t, side="right") - 1, 0, n - 1)
        tau = np.clip(t - self.knots[i], 0.0, None)
        c = self.coef[i]  # (..., 6)
        after = t >= self.knots[-1]
        tau = np.where(after, self.knots[i + 1] - self.knots[i], tau)
        x = np.zeros_like(tau)
        v = np.zeros_like(tau)
        a = np.zeros_like(tau)
        for k in range(_NCOEF - 1, -1, -1):  # Horner for x_d and its two derivatives
            x = x * tau + c[..., k]
            if k >= 1:
                v = v * tau + k * c[..., k]
            if k >= 2:
                a = a * tau + k * (k - 1) * c[..., k]
        rest = after | (t < self.knots[0])
        return x, np.where(rest, 0.0, v), np.where(rest, 0.0, a)

    def bounds(self) -> tuple[float, float]:
        """``(max |v_d|, max |a_d|)`` over every t, rad/s and rad/s^2 (from the profile's construction)."""
        return self.vd_max, self.ad_max

    def table(self, n0: int, n: int, h: float) -> NDArray[np.float64]:
        """``(x_d, v_d)`` on the half-step grid, as :meth:`smc_mujoco.servo.references.PaperReference.table`.

        Args:
            n0: step index of the first point (t = n0 h).
            n: number of steps of length ``h``.
            h: integration step, s.
        """
        check_grid(n0, n, h)
        xd, vd, _ = self.evaluate(half_step_times(int(n0), int(n), h))
        return np.stack([xd, vd], axis=1)

    def covers(self, duration: float) -> None:
        """x_d rests after the last move: any horizon is covered."""

    def moves(self) -> tuple[Move, ...]:
        """The moves, in time order (:class:`Move`)."""
        return self.move_list

    @property
    def dwells(self) -> bool:
        """Whether the reference rests somewhere after a move (a dwell, or the rest after a step)."""
        return any(m.hold_until > m.end for m in self.move_list)


def _builder() -> tuple[list[float], list[list[float]]]:
    return [0.0], []


def _add(knots: list[float], coef: list[list[float]], duration: float, c: list[float]) -> None:
    if knots[-1] + duration > knots[-1]:  # a phase of zero length (or one lost to rounding) is no piece
        coef.append(c + [0.0] * (_NCOEF - len(c)))
        knots.append(knots[-1] + duration)


def _end_state(c: list[float], d: float) -> tuple[float, float]:
    x = sum(ck * d**k for k, ck in enumerate(c))
    v = sum(k * ck * d ** (k - 1) for k, ck in enumerate(c) if k)
    return x, v


def _need(params: dict[str, object], key: str, kind: str, test, allowed: str) -> object:
    value = params[key]
    if not test(value):
        raise UsageError(f"{key}={_show(value)} is not allowed for kind={kind!r}; allowed: {allowed}")
    return value


def _show(v: object) -> str:
    return "true" if v is True else "false" if v is False else repr(v)


def _num(v: object) -> bool:
    return not isinstance(v, bool) and isinstance(v, (int, float)) and math.isfinite(v)


def _pos(v: object) -> bool:
    return _num(v) and v > 0


def _nonneg(v: object) -> bool:
    return _num(v) and v >= 0


@dataclass(frozen=True, eq=False)
class StepReference(PiecewiseReference):
    """A step of ``amplitude`` rad at ``t_step`` s: ideal (``rise = 0``) or a quintic rise (see the module docstring).

    Build it with :func:`make_step`.
    """

    amplitude: float = 0.0
    t_step: float = 0.0
    rise: float = 0.0
    kind: str = field(default="step", init=False)

    def params(self) -> dict[str, object]:
        """The parameters as given (the keys of :data:`KIND_KEYS` ``["step"]``)."""
        return {"amplitude": self.amplitude, "t_step": self.t_step, "rise": self.rise}


def make_step(amplitude: float, t_step: float = 0.0, rise: float = 0.0) -> StepReference:
    """The step reference (see the module docstring).

    Args:
        amplitude: step height, rad (finite, != 0).
        t_step: time of the step, s (>= 0).
        rise: duration of the smooth rise, s (>= 0; 0: an ideal jump).

    Raises:
        UsageError: a value out of range (the key, the value and what is allowed).
    """
    p = {"amplitude": amplitude, "t_step": t_step, "rise": rise}
    A = float(_need(p, "amplitude", "step", lambda v: _num(v) and v != 0, "a finite number != 0 (rad)"))  # type: ignore[arg-type]
    ts = float(_need(p, "t_step", "step", _nonneg, "a finite number >= 0 (s)"))  # type: ignore[arg-type]
    T = float(_need(p, "rise", "step", _nonneg, "a finite number >= 0 (s; 0: an ideal jump)"))  # type: ignore[arg-type]
    knots, coef = _builder()
    _add(knots, coef, ts, [0.0])
    if T > 0:
        _add(knots, coef, T, [0.0, 0.0, 0.0, 10 * A / T**3, -15 * A / T**4, 6 * A / T**5])
        vmax, amax = 15 * abs(A) / (8 * T), 10 * abs(A) / (math.sqrt(3) * T * T)
    else:
        vmax = amax = 0.0
    _add(knots, coef, max(1.0, T), [A])  # the rest after it (one piece; x_d stays there past the end)
    moves = (Move(ts, ts + T, 0.0, A, math.inf),)
    return StepReference(np.array(knots), np.array(coef), vmax, amax, moves, A, ts, T)


@dataclass(frozen=True, eq=False)
class MoveReference(PiecewiseReference):
    """Point-to-point moves with dwells (see the module docstring). Build it with :func:`make_move`."""

    distance: float = 0.0
    v_max: float = 0.0
    a_max: float = 0.0
    profile: str = "trapezoid"
    jerk: float = 0.0
    dwell: float = 0.0
    repeat: int = 1
    back_and_forth: bool = False
    v_peak: float = 0.0
    a_peak: float = 0.0
    kind: str = field(default="move", init=False)

    def params(self) -> dict[str, object]:
        """The parameters as given (the keys of :data:`KIND_KEYS` ``["move"]``; jerk only for an s-curve)."""
        out: dict[str, object] = {k: getattr(self, k) for k in KIND_KEYS["move"]}
        if self.profile != "s-curve":
            del out["jerk"]
        return out


def _scurve_peak(D: float, v_max: float, a_max: float, jerk: float) -> tuple[float, float]:
    """Peak velocity and acceleration of a symmetric S-curve over distance D (> 0)."""

    def accel(v: float) -> float:
        return min(a_max, math.sqrt(v * jerk))

    def dist(v: float) -> float:  # accelerating to v and back to rest: v (v / a + a / j)
        a = accel(v)
        return v * (v / a + a / jerk)

    if dist(v_max) <= D:
        return v_max, accel(v_max)
    lo, hi = 0.0, v_max
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if dist(mid) <= D else (lo, mid)
    return lo, accel(lo)


def _one_move(knots: list[float], coef: list[list[float]], x0: float, D: float, v_max: float, a_max: float,
              profile: str, jerk: float) -> tuple[float, float]:  # fmt: skip
    """Append one rest-to-rest move of D from x0; returns (peak v, peak a) and leaves x_d at x0 + D."""
    sgn, L = math.copysign(1.0, D), abs(D)
    if profile == "trapezoid":
        vp = v_max if L >= v_max * v_max / a_max else math.sqrt(L * a_max)
        ap, ta = a_max, vp / a_max
        tc = (L - vp * ta) / vp
        segs = [(ta, 0.0, ap, 0.0), (tc, vp, 0.0, 0.0), (ta, vp, -ap, 0.0)]  # (duration, v0, a0, jerk)
    else:
        vp, ap = _scurve_peak(L, v_max, a_max, jerk)
        tj, tconst = ap / jerk, max(0.0, vp / ap - ap / jerk)
        tc = max(0.0, (L - vp * (vp / ap + ap / jerk)) / vp)
        v1 = ap * tj / 2  # velocity after the first jerk phase
        segs = [(tj, 0.0, 0.0, jerk), (tconst, v1, ap, 0.0), (tj, vp - v1, ap, -jerk), (tc, vp, 0.0, 0.0),
                (tj, vp, 0.0, -jerk), (tconst, vp - v1, -ap, 0.0), (tj, v1, -ap, jerk)]  # fmt: skip
    x = x0
    for d, v0, a0, j in segs:
        if d <= 0.0:
            continue
        c = [x, sgn * v0, sgn * a0 / 2, sgn * j / 6]
        _add(knots, coef, d, c)
        x, _ = _end_state(c, d)
    return vp, ap


def make_move(distance: float, v_max: float, a_max: float, *, profile: str = "trapezoid", jerk: float | None = None,
              dwell: float = 0.0, repeat: int = 1, back_and_forth: bool = False) -> MoveReference:  # fmt: skip
    """Point-to-point moves with dwells (see the module docstring).

    Args:
        distance: distance of each move, rad (finite, != 0; its sign is the direction).
        v_max: velocity limit, rad/s (> 0).
        a_max: acceleration limit, rad/s^2 (> 0).
        profile: "trapezoid" or "s-curve" (:data:`PROFILES`).
        jerk: jerk limit of an s-curve, rad/s^3 (> 0; required for it, refused for a trapezoid).
        dwell: rest before the first move and after each move, s (>= 0).
        repeat: number of moves (or forward-and-back pairs), an integer >= 1.
        back_and_forth: each move is followed by the move back and a dwell.

    Raises:
        UsageError: a value out of range, a jerk without an s-curve or an s-curve without one, too many moves.
    """
    p = {"distance": distance, "v_max": v_max, "a_max": a_max, "profile": profile, "jerk": jerk, "dwell": dwell,
         "repeat": repeat, "back_and_forth": back_and_forth}  # fmt: skip
    D = float(_need(p, "distance", "move", lambda v: _num(v) and v != 0, "a finite number != 0 (rad)"))  # type: ignore[arg-type]
    vm = float(_need(p, "v_max", "move", _pos, "a finite number > 0 (rad/s)"))  # type: ignore[arg-type]
    am = float(_need(p, "a_max", "move", _pos, "a finite number > 0 (rad/s^2)"))  # type: ignore[arg-type]
    _need(p, "profile", "move", lambda v: v in PROFILES, " | ".join(f'"{x}"' for x in PROFILES))
    if profile == "s-curve":
        j = float(_need(p, "jerk", "move", _pos, "a finite number > 0 (rad/s^3) for profile='s-curve'"))  # type: ignore[arg-type]
    elif jerk is not None:
        raise UsageError(f"jerk={_show(jerk)} applies to profile='s-curve' only; remove it or set the profile")
    else:
        j = 0.0
    dw = float(_need(p, "dwell", "move", _nonneg, "a finite number >= 0 (s)"))  # type: ignore[arg-type]
    n = int(_need(p, "repeat", "move", lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= 1,  # type: ignore[arg-type]
                  "an integer >= 1"))  # fmt: skip
    _need(p, "back_and_forth", "move", lambda v: isinstance(v, bool), "true or false")
    legs = n * (2 if back_and_forth else 1)
    if legs > MAX_MOVES:
        raise UsageError(f"repeat={n!r} makes {legs} moves; allowed: at most {MAX_MOVES}")
    knots, coef = _builder()
    _add(knots, coef, dw, [0.0])
    moves: list[Move] = []
    x, vp, ap = 0.0, 0.0, 0.0
    for leg in range(legs):
        d = -D if back_and_forth and leg % 2 else D
        start = knots[-1]
        vp, ap = _one_move(knots, coef, x, d, vm, am, profile, j)
        x += d
        end = knots[-1]
        _add(knots, coef, dw, [x])
        moves.append(Move(start, end, x - d, x, knots[-1] if leg < legs - 1 else math.inf))
    if dw == 0.0:
        _add(knots, coef, 1.0, [x])  # one resting piece after the last move
    return MoveReference(np.array(knots), np.array(coef), vp, ap, tuple(moves), D, vm, am, str(profile), j, dw, n,
                         bool(back_and_forth), vp, ap)  # fmt: skip


def move_rows(kind: str, params: dict[str, object]) -> list[tuple[str, object, bool]]:
    """The experiment writer's rows of the step's and the move's keys: ``(key, value, written as a comment)``.

    Args:
        kind: the reference's kind (the keys of a step or a move are written when it is one).
        params: the keys given.
    """
    rows = []
    for key in MOVE_KEY_DOCS:
        mine = key in params and key in KIND_KEYS.get(kind, ())
        rows.append((key, params[key] if mine else MOVE_EXAMPLES[key], not mine))
    return rows


def reference_from_params(kind: str, params: dict[str, object]) -> PiecewiseReference:
    """The step or move of ``params`` (the keys of :data:`KIND_KEYS` ``[kind]``; others refused).

    Args:
        kind: "step" or "move".
        params: key -> value as read from a file or the ``--reference`` flag.

    Raises:
        UsageError: an unknown kind or key, a missing required key, a bad value.
    """
    if kind not in MOVE_KINDS:
        raise UsageError(f"kind={kind!r} is not a servo reference; allowed: {', '.join(MOVE_KINDS)}")
    for key in params:
        if key not in KIND_KEYS[kind]:
            raise UsageError(f"{key} does not apply to kind={kind!r}; allowed: {', '.join(KIND_KEYS[kind])}")
    need = ("amplitude",) if kind == "step" else ("distance", "v_max", "a_max")
    missing = [k for k in need if k not in params]
    if missing:
        raise UsageError(f"kind={kind!r} needs {', '.join(need)}; {', '.join(missing)} is not given")
    if kind == "step":
        return make_step(params["amplitude"], params.get("t_step", 0.0), params.get("rise", 0.0))  # type: ignore[arg-type]
    rest = {k: params[k] for k in ("profile", "jerk", "dwell", "repeat", "back_and_forth") if k in params}
    return make_move(params["distance"], params["v_max"], params["a_max"], **rest)  # type: ignore[arg-type]
