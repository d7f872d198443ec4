"""A conventional baseline on the servo of Eq. 26: a PID position loop, its tuning rule and its anti-windup.

The law acts on the same tracking errors as the sliding-mode laws, e1 = x - x_d (rad), e2 = v - v_d
(rad/s), with an integrator state z (z' = e1, rad s):

    u = sat(-(Kp e1 + Ki z + Kd e2), u_max)

Why a PID and not a PI-velocity + P-position cascade: on the nominal linear plant J v' = u - sigma v the
cascade's error dynamics are the same third-order polynomial with another parametrisation (Kp, Ki, Kd are
products of the two loops' gains), so the cascade adds nothing to the comparison while the PID's three
gains are read straight off the chosen poles.

Tuning rule (:func:`tune_pid`), pole placement on the nominal linear plant: with J e2' = u - sigma e2 (the
reference's v_d, a_d, the load and the Stribeck part enter as disturbances), the closed loop's
characteristic polynomial is ``J s^3 + (sigma + Kd) s^2 + Kp s + Ki``; placing its three poles at
``s = -omega`` (``(s + omega)^3``) gives

    Kd = 3 omega J - sigma,   Kp = 3 omega^2 J,   Ki = omega^3 J

with the closed-loop bandwidth omega (rad/s) chosen; ``check --baseline pid`` takes omega = lambda, the
rate at which the sliding-mode design's error decays on s = 0, so both loops aim at the same decay.

Anti-windup (:func:`integrator_rate`): conditional integration (clamping): while the actuator limit
clips u and e1 would drive the integrator further into the limit, z stops.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from smc_mujoco.errors import UsageError

#: Name of the tuning rule, as the report prints it.
RULE = "pole placement: triple closed-loop pole at -omega on the nominal J e2' = u - sigma e2"


@dataclass(frozen=True)
class PidGains:
    """The PID's gains and where they came from.

    Attributes:
        kp: proportional gain, N m/rad.
        ki: integral gain, N m/(rad s).
        kd: derivative gain, N m s/rad.
        omega: the chosen closed-loop bandwidth (the triple pole's magnitude), rad/s.
        J: the nominal inertia the rule took, kg m^2.
        sigma: the nominal viscous coefficient the rule took, N m s/rad.
    """

    kp: float
    ki: float
    kd: float
    omega: float
    J: float
    sigma: float

    def as_dict(self) -> dict[str, float]:
        """The gains and the rule's inputs by name (the report's units: N m/rad, N m/(rad s), N m s/rad)."""
        return {"kp": self.kp, "ki": self.ki, "kd": self.kd, "omega": self.omega, "J": self.J, "sigma": self.sigma}


def tune_pid(J: float, sigma: float, omega: float) -> PidGains:
    """Pole placement of the PID on the nominal linear plant: a triple closed-loop pole at ``-omega``.

    Args:
        J: nominal inertia, kg m^2 (> 0).
        sigma: nominal viscous coefficient, N m s/rad (>= 0).
        omega: closed-loop bandwidth, rad/s (> 0, finite).

    Returns:
        the gains ``Kd = 3 omega J - sigma``, ``Kp = 3 omega^2 J``, ``Ki = omega^3 J``.

    Raises:
        UsageError: a bandwidth that is not a positive finite number.
    """
    if not (isinstance(omega, (int, float)) and math.isfinite(omega) and omega > 0):
        raise UsageError(f"baseline bandwidth {omega!r} must be a positive finite number of rad/s")
    return PidGains(kp=3.0 * omega**2 * J, ki=omega**3 * J, kd=3.0 * omega * J - sigma, omega=float(omega),
                    J=float(J), sigma=float(sigma))  # fmt: skip


def closed_loop_poles(gains: PidGains, J: float, sigma: float) -> np.ndarray:
    """The poles of the PID's closed loop on the linear plant ``J e2' = u - sigma e2``, 1/s (complex, (3,)).

    Args:
        gains: the PID's gains.
        J: the plant's inertia, kg m^2.
        sigma: its viscous coefficient, N m s/rad.
    """
    return np.roots([J, sigma + gains.kd, gains.kp, gains.ki])


@njit(cache=True)
def pid_control(e1, e2, z, kp, ki, kd, u_max):
    """The PID's torque before and after the actuator limit, N m.

    Args:
        e1: position error, rad.
        e2: velocity error, rad/s.
        z: integrator state (the integral of e1), rad s.
        kp, ki, kd: the gains, N m/rad, N m/(rad s), N m s/rad.
        u_max: actuator limit, N m (``inf`` for none).

    Returns:
        (u_unsat, u): the law's torque and the torque the actuator gives.
    """
    w = -(kp * e1 + ki * z + kd * e2)
    u = min(max(w, -u_max), u_max)
    return w, u


@njit(cache=True)
def integrator_rate(e1, w, u_max, anti_windup):
    """z' of the PID's integrator, rad: e1, or 0 while clamped (conditional integration).

    Args:
        e1: position error, rad.
        w: the law's torque before the limit, N m (:func:`pid_control`).
        u_max: actuator limit, N m.
        anti_windup: clamp (True) or integrate always (False, the windup the tests compare against).
    """
    # integrating e1 moves w by -Ki e1: stop when the limit clips w and that would push it further out
    if anti_windup and abs(w) > u_max and w * e1 < 0.0:
        return 0.0
    return e1
