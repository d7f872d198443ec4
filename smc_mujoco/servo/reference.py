"""The desired trajectory of Eq. 29 and its bounds.

``x_d = sin(8 pi t) / (16 pi) - sin(12 pi t) / (24 pi)``, ``v_d = sin(10 pi t) sin(2 pi t)``,
and ``a_d = 10 pi cos(10 pi t) sin(2 pi t) + 2 pi sin(10 pi t) cos(2 pi t)``.

The paper prints the second term of ``a_d`` with a minus sign; the derivative of ``v_d`` has
a plus (``tests/test_reference.py`` checks it numerically). The bound 12 pi holds either way.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

from smc_mujoco.errors import UsageError, require_positive

#: Bounds used by the gain design: |x_d| <= 5/(48 pi), |v_d| <= 1, |a_d| <= 12 pi.
XD_MAX = 5.0 / (48.0 * math.pi)
VD_MAX = 1.0
AD_MAX = 12.0 * math.pi

#: Period of the reference, s (every term has a frequency that is a multiple of 1 Hz).
PERIOD = 1.0

_PI = math.pi


@njit(cache=True)
def reference(t):
    """Desired position, velocity and acceleration at time ``t`` (s; scalar or array).

    The multiples of ``a = 2 pi t`` come from ``z = exp(i a)`` by complex products
    (``z^4, z^5, z^6``): two trigonometric calls instead of eight, which halves the cost of a
    simulation step; the rounding error stays at a few 1e-16.

    Returns:
        ``(x_d, v_d, a_d)`` in rad, rad/s, rad/s^2, each shaped like ``t``.
    """
    a = 2.0 * _PI * t
    c1 = np.cos(a)
    s1 = np.sin(a)
    c2 = c1 * c1 - s1 * s1
    s2 = 2.0 * s1 * c1
    c4 = c2 * c2 - s2 * s2
    s4 = 2.0 * s2 * c2
    c5 = c4 * c1 - s4 * s1
    s5 = s4 * c1 + c4 * s1
    s6 = s4 * c2 + c4 * s2
    xd = s4 / (16.0 * _PI) - s6 / (24.0 * _PI)  # Eq. 29
    vd = s5 * s1
    ad = 10.0 * _PI * c5 * s1 + 2.0 * _PI * s5 * c1
    return xd, vd, ad


@njit(cache=True)
def reference_table(t0_index, n, half_step, out):
    """Fill ``out[j] = (x_d, v_d)`` at ``t = (t0_index + j) * half_step`` for ``j < n`` (the RK4 stage grid).

    Args:
        t0_index: index of the first point on the half-step grid.
        n: number of points.
        half_step: spacing of the grid, s (h / 2).
        out: (>= n, 2) float64 array, written in place.
    """
    for j in range(n):
        xd, vd, _ = reference((t0_index + j) * half_step)
        out[j, 0] = xd
        out[j, 1] = vd


@njit(cache=True)
def reference_grid(t):
    """``(x_d, v_d)`` at every time of ``t`` ((n,) s), each (n,): :func:`reference` point by point.

    The same arithmetic as :func:`reference` on the array (the same bits), in one pass without
    the array version's temporaries.
    """
    xd = np.empty(t.shape[0])
    vd = np.empty(t.shape[0])
    for j in range(t.shape[0]):
        xd[j], vd[j], _ = reference(t[j])
    return xd, vd


@njit(cache=True, inline="always")
def desired(t, ref, scale):
    """``(x_d, v_d)`` at ``t``: Eq. 29 when ``ref`` is empty, else row ``round(t scale)`` of ``ref`` (M, 2).

    A reference other than Eq. 29 reaches the compiled kernels as its table on the RK4 half-step grid
    (:meth:`smc_mujoco.servo.references.SineReference.table`); ``scale`` is 2 / h: the row of that grid the
    RK4 stage at ``t`` lies on.
    """
    if ref.shape[0] == 0:
        xd, vd, _ = reference(t)
        return xd, vd
    j = min(max(int(t * scale + 0.5), 0), ref.shape[0] - 1)
    return ref[j, 0], ref[j, 1]


@njit(cache=True, inline="always")
def desired_at(j, half_step, ref):
    """``(x_d, v_d)`` at point ``j`` of the half-step grid (t = j half_step): Eq. 29 when ``ref`` is empty, else
    row j of the table ``ref`` (M, 2)."""
    if ref.shape[0] == 0:
        xd, vd, _ = reference(j * half_step)
        return xd, vd
    return ref[j, 0], ref[j, 1]


def half_step_times(n0: int, n: int, h: float) -> NDArray[np.float64]:
    """``(2 n0 + j) * (h / 2)`` for ``j < 2 n + 1``: the grid :func:`reference_table` fills, same rounding.

    Args:
        n0: the step index of the first point.
        n: the number of steps.
        h: the step, s.

    Returns:
        (2 n + 1,) times, s.
    """
    return (2 * n0 + np.arange(2 * n + 1, dtype=np.float64)) * (0.5 * h)


def check_grid(n0: int, n: int, h: float) -> None:
    """Refuse a table grid that is not ``n`` steps of ``h`` from step ``n0`` (UsageError, with the value).

    Args:
        n0: the step index of the first point (integer >= 0).
        n: the number of steps (integer >= 0).
        h: the step, s (> 0).
    """
    if int(n0) != n0 or n0 < 0:
        raise UsageError(f"n0={n0!r} must be an integer >= 0 (the step index of the first point)")
    if int(n) != n or n < 0:
        raise UsageError(f"n={n!r} must be an integer >= 0 (the number of steps)")
    require_positive("h", h)
