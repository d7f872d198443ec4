"""Servo drives: what turns a goal position into motor torque on a bench.

Two drives, each a firmware position loop around a motor, compiled with numba so that both bench
engines (:mod:`smc_mujoco.sim.bench`) evaluate the same arithmetic:

* :func:`voltage_drive`: a PWM P loop driving a DC motor from its supply (a Dynamixel's firmware):
  ``duty = clip(kp e_g (goal - q), -duty_max, duty_max)``, ``V = duty vin``, and the motor's torque
  ``kt (V - kt q') / R`` (back-EMF ``kt q'``, no inductance: its time constant is far below the loop's);
* :func:`torque_drive`: a current-controlled motor: ``i = clip(kp (goal - q) - kd q', -i_max, i_max)``,
  torque ``kt i``.

With torque disabled the bridge is open: no current, no torque, no back-EMF braking.
"""

from __future__ import annotations

import math

from numba import njit

from smc_mujoco.errors import require_positive


def duty_per_rad(counts: float, kp_divisor: float, pwm_limit: float) -> float:
    """``e_g``: the duty per rad of position error per unit of firmware gain, 1/rad.

    ``(counts / 2 pi) / (kp_divisor pwm_limit)``: the error in encoder counts, times kp over the firmware's
    divisor, is the PWM value whose full scale is ``pwm_limit``.

    Args:
        counts: encoder counts per turn (> 0).
        kp_divisor: the firmware's divisor of kp (> 0).
        pwm_limit: the PWM value of a duty of 1 (> 0).
    """
    counts = require_positive("counts", counts)
    divisor = require_positive("kp_divisor", kp_divisor) * require_positive("pwm_limit", pwm_limit)
    return (counts / (2.0 * math.pi)) / divisor


@njit(cache=True)
def voltage_drive(q, v, goal, enable, vin, kp, e_g, duty_max, kt, R):  # noqa: PLR0913 - numba kernel: flat scalars and arrays are its calling convention
    """Motor torque of the PWM P loop, N m (see the module docstring).

    Args:
        q: measured position (the encoder's), rad.
        v: velocity, rad/s.
        goal: goal position, rad.
        enable: 1.0 with torque enabled, 0.0 without.
        vin: supply voltage, V.
        kp: firmware gain (its own units).
        e_g: duty per rad per unit of kp (:func:`duty_per_rad`), 1/rad.
        duty_max: the duty's limit (1: the full supply).
        kt: torque constant, N m/A (= V s/rad).
        R: winding resistance, ohm.
    """
    duty = min(max(kp * e_g * (goal - q), -duty_max), duty_max)
    return enable * (kt * (duty * vin - kt * v) / R)


@njit(cache=True)
def torque_drive(q, v, goal, enable, kp, kd, i_max, kt):
    """Motor torque of a current-controlled PD loop, N m.

    Args:
        q: measured position, rad.
        v: velocity, rad/s.
        goal: goal position, rad.
        enable: 1.0 with torque enabled, 0.0 without.
        kp: current per rad of error, A/rad.
        kd: current per rad/s, A s/rad.
        i_max: current limit, A.
        kt: torque constant, N m/A.
    """
    i = min(max(kp * (goal - q) - kd * v, -i_max), i_max)
    return enable * (kt * i)
