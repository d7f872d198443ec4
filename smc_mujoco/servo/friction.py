"""Friction laws: Stribeck (Eq. 27) with its stiction, Coulomb and viscous parts, Karnopp's stick, LuGre,
and the load-dependent levels of a gearbox.

One implementation of each, compiled with numba so that the ODE kernels, the MuJoCo callbacks and
the analysis all evaluate the same arithmetic (the Stribeck weight through
:func:`smc_mujoco.servo.elementary.exp`, exactly 0.0 for ``(v/vs)^2 > 745.14``). :func:`stribeck` and
:func:`stribeck_residual` accept scalars or numpy arrays (broadcast elementwise) and return the same kind;
the others take scalars.
"""

from __future__ import annotations

from numba import njit

from smc_mujoco.servo.elementary import (
    EXP_UNDERFLOW,
    clip_scalar,
    elementwise4,
    exp,
    exp_scalar,
    select,
    sign,
    sign_scalar,
)  # fmt: skip

#: exp(-x) is 0.0 for every x beyond this (:data:`~smc_mujoco.servo.elementary.EXP_UNDERFLOW`).
_WEIGHT_ZERO_BEYOND = -EXP_UNDERFLOW


@njit(cache=True, inline="always")
def stribeck_scalar(v, Fs, Fc, vs, sigma):
    """:func:`stribeck` of a float ``v``: the form the engines' kernels inline.

    Beyond the weight's underflow (``(v/vs)^2 > 745.13``, most steps of a sliding servo) the weight is 0.0, as
    :func:`~smc_mujoco.servo.elementary.exp` gives it: a scalar kernel skips the polynomial there, and a
    vectorised loop computes both sides and selects, with the same bits.
    """
    r = v / vs
    r2 = r * r
    if r2 > _WEIGHT_ZERO_BEYOND:
        w = 0.0
    else:
        w = exp_scalar(-r2)
    return (Fs * w + Fc * (1.0 - w) + sigma * abs(v)) * sign_scalar(v)


_eq27 = elementwise4("stribeck", stribeck_scalar)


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
        F with the shape of ``v`` (elementwise :func:`stribeck_scalar`); F(0) = 0 (numpy's sgn(0) = 0).
    """
    return _eq27(v, Fs, Fc, vs, sigma)


@njit(cache=True)
def stribeck_residual(v, Fs, Fc, vs):
    """The part of Eq. 27 that MuJoCo's frictionloss (= Fc) and damping (= sigma) leave out.

    ``(Fs - Fc) exp(-(v / vs)^2) sgn(v)``, N m: Eq. 27 = Fc sgn(v) + this + sigma v.
    """
    r = v / vs
    return (Fs - Fc) * exp(-(r * r)) * sign(v)


@njit(cache=True, inline="always")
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
    return select(abs(v) < band, clip_scalar(applied, -Fs, Fs), stribeck_scalar(v, Fs, Fc, vs, sigma))


@njit(cache=True)
def lugre_rate(v, z, Fs, Fc, vs, sigma0):
    """LuGre's bristle rate ``z' = v - sigma0 |v| z / g(v)``, rad/s, ``g(v) = Fc + (Fs - Fc) exp(-(v / vs)^2)``.

    At constant v the bristle deflection settles at ``z = g(v) sgn(v) / sigma0``, where the friction of
    :func:`lugre` is Eq. 27's (Canudas de Wit, Olsson, Astrom, Lischinsky, IEEE TAC 40(3), 1995).

    Args:
        v: joint velocity, rad/s (scalar).
        z: bristle deflection, rad.
        Fs, Fc, vs: as in :func:`stribeck` (g(v) > 0 needs Fs > 0 or Fc > 0).
        sigma0: bristle stiffness, N m/rad (> 0).
    """
    r = v / vs
    g = Fc + (Fs - Fc) * exp(-(r * r))
    return v - sigma0 * abs(v) * z / g


@njit(cache=True)
def lugre(v, z, zdot, sigma0, sigma1, sigma):
    """LuGre friction torque ``sigma0 z + sigma1 z' + sigma v``, N m (``z'`` from :func:`lugre_rate`).

    Args:
        v: joint velocity, rad/s.
        z: bristle deflection, rad.
        zdot: its rate, rad/s.
        sigma0: bristle stiffness, N m/rad.
        sigma1: bristle damping, N m s/rad.
        sigma: viscous coefficient, N m s/rad.
    """
    return sigma0 * z + sigma1 * zdot + sigma * v


@njit(cache=True)
def gear_torque(tau_motor, tau_load, J_load, J_rotor):
    """The torque the gear train carries between a rotor and its load, N m (>= 0).

    Rotor (``J_rotor``, driven by ``tau_motor``) and load (``J_load``, under the external ``tau_load``)
    turn as one body, so ``T = (J_load tau_motor - J_rotor tau_load) / (J_load + J_rotor)`` in magnitude: the
    motor's torque when it holds the load still, a share of the load's when the load back-drives a free motor.
    """
    return abs(J_load * tau_motor - J_rotor * tau_load) / (J_load + J_rotor)


@njit(cache=True)
def load_dependent(Fs, Fc, mu_s, mu_c, transmitted):
    """The stiction and Coulomb levels of a gearbox whose friction grows with the torque it carries, N m.

    ``(Fs + mu_s T, Fc + mu_c T)`` for the transmitted torque ``T`` (:func:`gear_torque`): the levels that
    :func:`stribeck` and :func:`karnopp` then take.

    Args:
        Fs, Fc: the levels without load, N m.
        mu_s, mu_c: their growth per N m carried (>= 0).
        transmitted: T, N m (>= 0).
    """
    return Fs + mu_s * transmitted, Fc + mu_c * transmitted
