"""A physical variant of the servo: the non-idealities the paper's analysis drops.

A :class:`Variant` is applied to a :class:`~smc_mujoco.servo.scenario.Scenario` (its plant, law, gains,
horizon and sample rate). With every field at its default the variant is the paper's plant
``J x'' = u - F(x') - T_L`` (Eq. 26) with Eq. 27 friction, and both variant engines reproduce the
paper's kernels (``tests/test_variants.py``).

The equations, load side (the controlled angle x is the load's; u is the load-side torque demand):

* motor lag (the electrical state of Eq. 1, tau_e = L / R): the motor torque T at the motor shaft
  follows the command u / N, ``tau_e T' = u / N - T``; the gear gives N T at the load. tau_e = 0: T = u / N.
* rigid drive: ``(J + N^2 J_r) x'' = N T - F(x') - T_L(x)`` with the rotor inertia J_r (armature).
* two-mass drive (finite shaft_k): motor inertia ``J_m = (1 - load_share) J + N^2 J_r`` at angle x_m,
  load inertia ``J_l = load_share J`` at x, shaft torque ``tau_s = K (x_m - x) + D (x_m' - x')``:
  ``J_m x_m'' = N T - tau_s``, ``J_l x'' = tau_s - F(x') - T_L(x)``; the controller measures x
  (non-collocated) or x_m (collocated).
* gravity: ``T_L(x) = T_L0 + m g l sin x`` (a load arm hanging at x = 0).
* LuGre friction (bristle state z): ``z' = v - sigma0 |v| z / g(v)``,
  ``g(v) = Fc + (Fs - Fc) exp(-(v / vs)^2)``, ``F = sigma0 z + sigma1 z' + sigma v`` (sigma2 = sigma):
  at constant v its steady state is Eq. 27.
* super-twisting (Levant 1993): ``u = -k1 |s|^(1/2) sgn s + w``, ``w' = -k2 sgn s``.
* sensors (sampled controller only): the encoder rounds the measured angle (plus seeded Gaussian noise)
  to 2 pi / counts; the velocity is exact, the difference quotient of the measured angles, or that
  quotient through a first-order filter; the control is applied ``delay`` samples late (0 N m before
  the first one arrives).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from smc_mujoco.errors import UsageError, require_choice, require_nonnegative, require_positive

#: Velocity estimates of a sampled controller.
VELOCITY_ESTIMATES: tuple[str, ...] = ("exact", "difference", "filter")
#: Friction laws of a variant: Eq. 27 or LuGre.
VARIANT_FRICTIONS: tuple[str, ...] = ("stribeck", "lugre")
#: Control laws beyond the scenario's own: "" keeps the scenario's law.
VARIANT_LAWS: tuple[str, ...] = ("", "super-twisting")
#: Standard gravity, m/s^2 (what MuJoCo's model uses to realise m g l).
GRAVITY = 9.81


@dataclass(frozen=True)
class Variant:
    """The non-idealities of a plant variant (defaults: the paper's plant).

    Attributes:
        tau_e: motor electrical time constant L / R, s (0: the torque follows the command at once).
        gear: gear ratio N, motor angle / load angle (>= 1 not required; > 0).
        armature: motor rotor inertia J_r on the motor shaft, kg m^2 (reflected to the load as N^2 J_r).
        shaft_k: torsional stiffness of the shaft between motor and load, N m/rad (inf: rigid).
        shaft_d: torsional damping of the shaft, N m s/rad.
        load_share: fraction of the scenario's inertia J on the load side of the shaft (0 < . < 1; two-mass only).
        collocated: the controller measures the motor angle instead of the load angle (two-mass only).
        mgl: gravity torque amplitude m g l of the load arm, N m (0: no weight).
        arm_length: distance l of the load's centre of mass from the hinge, m (how MuJoCo realises m g l;
            m l^2 must stay below the load inertia).
        encoder_counts: encoder counts per revolution (0: ideal position).
        velocity: the sampled controller's velocity: "exact", "difference" or "filter".
        velocity_tau: time constant of the velocity filter, s ("filter" only).
        noise_std: standard deviation of the measurement noise on the angle, rad.
        seed: seed of the noise sequence.
        delay: controller samples between a measurement and its control reaching the motor.
        friction: "stribeck" (Eq. 27) or "lugre".
        sigma0: LuGre bristle stiffness, N m/rad.
        sigma1: LuGre bristle damping, N m s/rad.
        law: "" (the scenario's law) or "super-twisting".
        k1: super-twisting proportional gain, N m (rad/s)^(-1/2).
        k2: super-twisting integral gain, N m/s.
    """

    tau_e: float = 0.0
    gear: float = 1.0
    armature: float = 0.0
    shaft_k: float = math.inf
    shaft_d: float = 0.0
    load_share: float = 0.5
    collocated: bool = False
    mgl: float = 0.0
    arm_length: float = 0.1
    encoder_counts: int = 0
    velocity: str = "exact"
    velocity_tau: float = 0.0
    noise_std: float = 0.0
    seed: int = 0
    delay: int = 0
    friction: str = "stribeck"
    sigma0: float = 1e5
    sigma1: float = 300.0
    law: str = ""
    k1: float = 0.0
    k2: float = 0.0

    def __post_init__(self) -> None:
        for name in ("tau_e", "armature", "shaft_d", "mgl", "noise_std", "velocity_tau"):
            object.__setattr__(self, name, require_nonnegative(name, getattr(self, name)))
        for name in ("gear", "arm_length", "sigma0"):
            object.__setattr__(self, name, require_positive(name, getattr(self, name)))
        object.__setattr__(self, "sigma1", require_nonnegative("sigma1", self.sigma1))
        if not (self.shaft_k > 0):
            raise UsageError(f"shaft_k={self.shaft_k!r} must be > 0 N m/rad (inf for a rigid shaft)")
        if not (0.0 < self.load_share < 1.0):
            raise UsageError(f"load_share={self.load_share!r} must lie strictly between 0 and 1")
        for name in ("encoder_counts", "delay", "seed"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise UsageError(f"{name}={value!r} must be an integer >= 0")
        require_choice("velocity", self.velocity, VELOCITY_ESTIMATES)
        require_choice("friction", self.friction, VARIANT_FRICTIONS)
        require_choice("law", self.law, VARIANT_LAWS)
        if self.velocity == "filter" and self.velocity_tau <= 0.0:
            raise UsageError(f"velocity_tau={self.velocity_tau!r} must be > 0 s for velocity='filter'")
        if self.law == "super-twisting":
            object.__setattr__(self, "k1", require_positive("k1", self.k1))
            object.__setattr__(self, "k2", require_positive("k2", self.k2))

    @property
    def rigid(self) -> bool:
        """Whether motor and load turn as one body (an infinitely stiff shaft)."""
        return math.isinf(self.shaft_k)

    @property
    def sensed(self) -> bool:
        """Whether the controller sees the state through sensors (needs a sampled controller)."""
        return self.encoder_counts > 0 or self.velocity != "exact" or self.noise_std > 0.0 or self.delay > 0

    def inertias(self, J: float) -> tuple[float, float]:
        """``(J_m, J_l)``: motor-side and load-side inertia, kg m^2, for a scenario inertia ``J``.

        Rigid: ``(0, J + N^2 J_r)`` (one body); two-mass: ``((1 - load_share) J + N^2 J_r, load_share J)``.
        """
        reflected = self.gear * self.gear * self.armature
        if self.rigid:
            return 0.0, J + reflected
        return (1.0 - self.load_share) * J + reflected, self.load_share * J


#: max |d a_d / dt| = 104 pi^2 rad/s^3 for the reference of Eq. 29: with A = 10 pi t, B = 2 pi t the
#: derivative is pi^2 (40 cos A cos B - 104 sin A sin B) = pi^2 (72 cos(A + B) - 32 cos(A - B)), whose
#: largest magnitude 104 pi^2 is reached at t = 1/4 (A + B = 3 pi, A - B = 2 pi).
REFERENCE_JERK = 104.0 * math.pi**2


def super_twisting_gains(J_max: float, lipschitz: float = REFERENCE_JERK) -> tuple[float, float]:
    """Super-twisting gains ``(k1, k2)`` by Levant's rule, N m (rad/s)^(-1/2) and N m/s.

    For ``s' = u / J + phi`` with ``|phi'| <= L`` (Levant, "Robust exact differentiation via sliding mode
    technique", Automatica 34(3), 1998, and "Higher-order sliding modes, differentiation and
    output-feedback control", Int. J. Control 76(9-10), 2003), the choice ``lambda = 1.5 L^(1/2)``,
    ``alpha = 1.1 L`` of the unit-gain loop makes ``s = s' = 0`` in finite time; scaled by the largest
    inertia (the input gain 1/J is smallest there): ``k1 = 1.5 J_max L^(1/2)``, ``k2 = 1.1 J_max L``.

    On the servo, phi = -(F + T_L) / J - a_d + lambda e2. The default L bounds the reference's part
    (:data:`REFERENCE_JERK`) only: Eq. 27's friction jumps by 2 Fs at every velocity reversal, which no
    Lipschitz bound covers, so the rule's finite-time guarantee does not reach the servo and the
    comparison with sgn and atan is by measured metrics (``tests/test_variants.py``).

    Args:
        J_max: the largest inertia of the box, kg m^2 (> 0).
        lipschitz: L, the bound of |phi'|, rad/s^3 (> 0).
    """
    J_max = require_positive("J_max", J_max)
    L = require_positive("lipschitz", lipschitz)
    return 1.5 * J_max * math.sqrt(L), 1.1 * J_max * L
