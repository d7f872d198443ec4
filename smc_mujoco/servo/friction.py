"""Stribeck friction (Eq. 27): stiction, Coulomb and viscous parts.

One implementation, compiled with numba so that the ODE kernel, the MuJoCo callbacks and
the analysis all evaluate the same arithmetic. Every function accepts scalars or numpy
arrays (broadcast elementwise) and returns the same kind.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types
from numba.extending import overload

#: exp(-x) is 0.0 in double precision for every x beyond this (it is below half the smallest subnormal).
_EXP_ZERO_BEYOND = 746.0


def _gauss(r2):
    """``exp(-r2)`` for ``r2 >= 0`` (scalar or array): the Stribeck weight of Eq. 27."""
    return np.exp(-r2)


@overload(_gauss, jit_options={"cache": True})
def _gauss_compiled(r2):
    # For a scalar far in the tail the result is exactly 0.0 without calling exp: libm's exp
    # underflows there through its errno path, which costs as much as the rest of a friction
    # evaluation and is taken at most steps of a sliding servo (|v| > 0.28 rad/s at vs = 0.01).
    if isinstance(r2, types.Float):
        return lambda r2: 0.0 if r2 > _EXP_ZERO_BEYOND else math.exp(-r2)
    return lambda r2: np.exp(-r2)


@njit(cache=True)
def stribeck(v, Fs, Fc, vs, sigma):
    """Friction torque of Eq. 27, N m.

    ``F = (Fs w + Fc (1 - w) + sigma |v|) sgn(v)`` with ``w = exp(-(v / vs)^2)``.

    Args:
        v: joint velocity, rad/s (scalar or array).
        Fs: stiction level, N m.
        Fc: Coulomb level, N m.
        vs: Stribeck velocity, rad/s (> 0).
        sigma: viscous coefficient, N m s/rad.

    Returns:
        F with the shape of the broadcast inputs; F(0) = 0 (numpy's sgn(0) = 0).
    """
    r = v / vs
    w = _gauss(r * r)
    return (Fs * w + Fc * (1.0 - w) + sigma * np.abs(v)) * np.sign(v)


@njit(cache=True)
def stribeck_residual(v, Fs, Fc, vs):
    """The part of Eq. 27 that MuJoCo's frictionloss (= Fc) and damping (= sigma) leave out.

    ``(Fs - Fc) exp(-(v / vs)^2) sgn(v)``, N m: Eq. 27 = Fc sgn(v) + this + sigma v.
    """
    r = v / vs
    return (Fs - Fc) * _gauss(r * r) * np.sign(v)


@njit(cache=True)
def karnopp(v, applied, Fs, Fc, vs, sigma, band):
    """Scalar Karnopp friction: Eq. 27 outside ``|v| < band``, stick inside it.

    Inside the band the friction cancels the applied (non-friction) torque up to Fs, so a
    body at rest stays at rest until |applied| exceeds the stiction level.

    Args:
        v: joint velocity, rad/s.
        applied: every other torque on the joint (u - T_L), N m.
        Fs, Fc, vs, sigma: as in :func:`stribeck`.
        band: half-width of the stick band, rad/s (> 0).

    Returns:
        the friction torque F (the plant sees ``applied - F``), N m.
    """
    if abs(v) < band:
        return min(max(applied, -Fs), Fs)
    return stribeck(v, Fs, Fc, vs, sigma)
