"""The proofs' view of a step or a move (:mod:`smc_mujoco.servo.moves`): exact balls of the polynomial pieces.

On each piece ``x_d = sum_k c_k x^k`` (``x = t - t_i``, the float coefficients the engines evaluate), so
v_d, a_d and a_d' are polynomials in x enclosed by arb arithmetic on the ball of x. A ball of t that
meets several pieces gets the hull of each piece on its part of t; a piece is taken on its closed interval,
so at a knot where a_d jumps (a trapezoid) both one-sided limits are in the hull. After the last knot the
reference rests (v_d = a_d = 0), which the last piece (a rest) also gives.

An ideal step (``rise = 0``) has no enclosure: its v_d is an impulse at t_step. :func:`check_covered` says so,
and the proofs turn that into ``not covered`` with the reason (:func:`smc_mujoco.theory.certify.certify`).
"""

from __future__ import annotations

import numpy as np
from flint import arb

from smc_mujoco.errors import UsageError
from smc_mujoco.servo.moves import PiecewiseReference, StepReference
from smc_mujoco.theory.enclosures import float_down, float_up


def check_covered(ref: PiecewiseReference) -> None:
    """Raise UsageError (the reason the proofs give for ``not covered``) for a reference they cannot enclose.

    Args:
        ref: a step or a move.
    """
    if isinstance(ref, StepReference) and ref.rise == 0.0:
        raise UsageError(
            f"an ideal step (rise = 0) at t = {ref.t_step:g} s jumps x_d by {ref.amplitude:g} rad: v_d is an impulse "
            "that no bound on |v_d| holds, so the jump is a new initial error the invariance proofs do not cover; "
            "give the step a rise > 0 (a C2 quintic) to prove it"
        )


def _piece(coef: np.ndarray, x: arb) -> tuple[arb, arb, arb]:
    """(v_d, a_d, a_d') of one piece over the ball x (Horner on the derivative polynomials)."""
    c = [arb(float(ck)) for ck in coef]
    n = len(c)
    v, a, j = arb(0), arb(0), arb(0)
    for k in range(n - 1, 0, -1):
        v = v * x + k * c[k]
    for k in range(n - 1, 1, -1):
        a = a * x + k * (k - 1) * c[k]
    for k in range(n - 1, 2, -1):
        j = j * x + k * (k - 1) * (k - 2) * c[k]
    return v, a, j


def piecewise_balls(ref: PiecewiseReference, t: arb) -> tuple[arb, arb, arb]:
    """Balls containing ``(v_d, a_d, a_d')`` for every t in the ball ``t`` (rad/s, rad/s^2, rad/s^3).

    Args:
        ref: a step with a rise, or a move.
        t: the ball of times, s (any part of it before 0 or after the last knot rests: v_d = a_d = a_d' = 0).
    """
    knots, coef = ref.knots, ref.coef
    lo, hi = float_down(t.lower()), float_up(t.upper())
    out = None
    if lo < knots[0] or hi > knots[-1]:
        out = (arb(0), arb(0), arb(0))
    a_lo, a_hi = max(lo, float(knots[0])), min(hi, float(knots[-1]))
    if a_lo <= a_hi:
        last = len(knots) - 2
        i0 = min(last, max(0, int(np.searchsorted(knots, a_lo, side="right")) - 1))
        i1 = min(last, max(i0, int(np.searchsorted(knots, a_hi, side="left")) - 1))
        for i in range(i0, i1 + 1):
            a, b = max(a_lo, knots[i]), min(a_hi, knots[i + 1])
            part = arb(a).union(arb(b)) if a < b else arb(a)
            balls = _piece(coef[i], part - arb(float(knots[i])))
            out = balls if out is None else tuple(x.union(y) for x, y in zip(out, balls, strict=True))
    return out  # type: ignore[return-value]
