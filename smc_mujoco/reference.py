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

    Returns:
        ``(x_d, v_d, a_d)`` in rad, rad/s, rad/s^2, each shaped like ``t``.
    """
    xd = np.sin(8.0 * _PI * t) / (16.0 * _PI) - np.sin(12.0 * _PI * t) / (24.0 * _PI)
    s10 = np.sin(10.0 * _PI * t)
    s2 = np.sin(2.0 * _PI * t)
    vd = s10 * s2
    ad = 10.0 * _PI * np.cos(10.0 * _PI * t) * s2 + 2.0 * _PI * s10 * np.cos(2.0 * _PI * t)
    return xd, vd, ad
