"""The C99 source of a design's controller: the law, its discretisation, the sensor model, the actuator limit.

:func:`controller_source` writes a dependency-free C99 header and source (only ``<math.h>``) whose
``smc_step`` computes the same doubles as the project's compiled law (:func:`smc_mujoco.servo.control.smc_control`
for a continuous controller, :func:`smc_mujoco.sim.variants.kernels.sample_control` for a sampled one):
the same operations in the same order, every constant printed with ``%.17g`` (round-trip exact), ``atan``
and ``tanh`` as :mod:`smc_mujoco.servo.elementary` computes them (its polynomials and constants, its fused
multiply-adds as C99's ``fma``). Compiled without ``-ffast-math`` and with ``-ffp-contract=off`` (no fused
multiply-add but the written ones), it reproduces the Python law to the last bit;
``tests/test_c_controller.py`` checks it over whole runs in both the paper's engine and the variants' engine.

The interface (one state struct, two functions)::

    void   smc_init(smc_state *st);
    double smc_step(smc_state *st, double t, double x_meas, double v_meas, double x_d, double v_d);

The reference ``(x_d, v_d)`` is passed in (the controller does not compute Eq. 29 or read a reference table),
so the same code serves every reference kind. A continuous controller (no sample rate) is a pure function of
its arguments; a sampled one is called once per period, at ``t_k = k Ts``, and keeps the encoder's last count,
the velocity estimate and the delay ring in ``smc_state``. ``t`` is not used by the law (it is there so that
a caller's logging and a later time-varying law keep the signature).

The discretisations (``explicit``: ``u_k = law(s_k)``; ``implicit``: the backward-Euler form of sgn and sat,
Acary and Brogliato, Systems & Control Letters 59, 2010) with ``s~ = s_k + Ts lam e2_k`` and the design's
nominal inertia J_n:

* implicit sgn: ``u_k = -clip(J_n s~ / Ts, -k, k)``;
* implicit sat: ``u_k = -k sat(gamma s~ / (1 + Ts k gamma / J_n))``;

then ``u_max`` clips ``u_k`` as for every law.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from smc_mujoco.errors import UsageError, require_choice
from smc_mujoco.servo.scenario import Scenario

#: The discretisations of a sampled controller.
DISCRETIZATIONS: tuple[str, ...] = ("explicit", "implicit")
#: The laws that have an implicit form.
IMPLICIT_LAWS: tuple[str, ...] = ("sgn", "sat")
#: Velocity estimate ids, as :mod:`smc_mujoco.sim.variants.kernels` numbers them.
VELOCITY_IDS: dict[str, int] = {"exact": 0, "difference": 1, "filter": 2}


@dataclass(frozen=True)
class SensorModel:
    """What a sampled controller measures and how late its torque arrives (the controller's part of a variant).

    Attributes:
        quantum: encoder quantum, rad (0: ideal position).
        velocity: "exact", "difference" or "filter".
        alpha: the first-order filter's weight Ts / (tau + Ts) ("filter" only; else 0).
        delay: samples between a measurement and its torque reaching the motor.
    """

    quantum: float = 0.0
    velocity: str = "exact"
    alpha: float = 0.0
    delay: int = 0

    @classmethod
    def of_variant(cls, variant: object | None, Ts: float) -> SensorModel:
        """The sensor model of a :class:`~smc_mujoco.sim.variants.variant.Variant` at period ``Ts`` (s).

        The formulas are :func:`smc_mujoco.sim.variants.packing.pack`'s (a test checks that both give the same bits).
        """
        if variant is None:
            return cls()
        counts = variant.encoder_counts
        alpha = Ts / (variant.velocity_tau + Ts) if variant.velocity == "filter" else 0.0
        quantum = 2.0 * math.pi / counts if counts > 0 else 0.0
        return cls(quantum=quantum, velocity=variant.velocity, alpha=alpha, delay=int(variant.delay))


@dataclass(frozen=True)
class ControllerSpec:
    """The numbers the C code is generated from (every one of them printed into it).

    Attributes:
        name: the design's name.
        law: "sgn", "atan", "sat" or "tanh".
        k: gain, N m.
        gamma: slope of the smooth laws, s/rad.
        lam: lambda of s = e2 + lambda e1, 1/s.
        u_max: actuator limit, N m (inf: none).
        Ts: controller period, s (None: a continuous controller).
        discretization: "explicit" or "implicit".
        J_n: the design's nominal inertia, kg m^2 (the implicit forms use it).
        sensor: the sensor model of a sampled controller.
    """

    name: str
    law: str
    k: float
    gamma: float
    lam: float
    u_max: float
    Ts: float | None
    discretization: str
    J_n: float
    sensor: SensorModel


def controller_spec(sc: Scenario, variant: object | None = None, *, Ts: float | None = None,
                    discretization: str | None = None) -> ControllerSpec:  # fmt: skip
    """The controller of ``sc`` (under ``variant``'s sensors) as the C code takes it.

    Args:
        sc: the design (law, gains, u_max, sample rate, box).
        variant: a plant variant whose sensor fields the sampled controller models (None: ideal sensors).
        Ts: controller period, s; None: ``1 / sc.sample_rate`` (the variants' engine passes its ``zoh * dt``,
            the period its sensor model and implicit law divide by, so that the C code divides by the same double).
        discretization: "explicit" or "implicit"; None: the scenario's own.

    Raises:
        UsageError: an implicit form of a law without one, implicit without a sample rate, a super-twisting
            variant, or sensors without a sample rate.
    """
    disc = discretization if discretization is not None else sc.discretization
    require_choice("discretization", disc, DISCRETIZATIONS)
    if variant is not None and getattr(variant, "law", "") == "super-twisting":
        raise UsageError("law='super-twisting' has no C export; allowed: the scenario's sgn, atan, sat or tanh")
    period = Ts if Ts is not None else (1.0 / sc.sample_rate if sc.sample_rate is not None else None)
    if disc == "implicit":
        if sc.law not in IMPLICIT_LAWS:
            raise UsageError(f"discretization='implicit' has no form for law={sc.law!r}; allowed: "
                             f"{', '.join(IMPLICIT_LAWS)} (or discretization='explicit')")  # fmt: skip
        if period is None:
            raise UsageError("discretization='implicit' needs a sampled controller; give sample_rate (Hz) or use "
                             "'explicit'")  # fmt: skip
    if variant is not None and variant.sensed and period is None:
        raise UsageError(f"{sc.name}: encoder, velocity estimate and delay need a sampled controller; give sample_rate")
    sensor = SensorModel.of_variant(variant, period) if period is not None else SensorModel()
    return ControllerSpec(name=sc.name, law=sc.law, k=float(sc.k), gamma=float(sc.gamma), lam=float(sc.lam),
                          u_max=float(sc.u_max), Ts=period, discretization=disc, J_n=float(sc.implicit_J),
                          sensor=sensor)  # fmt: skip


def c_double(x: float) -> str:
    """A finite double as a C literal that reads back to the same bits (``%.17g``)."""
    if not math.isfinite(x):
        raise ValueError(f"{x!r} has no C literal")
    text = f"{x:.17g}"  # %.17g
    return text if any(c in text for c in ".e") else text + ".0"


def controller_source(spec: ControllerSpec) -> tuple[str, str]:
    """The header and the source of ``spec``'s controller (C99, only ``<math.h>``).

    Returns:
        ``(header, source)``: the texts of ``smc_controller.h`` and ``smc_controller.c``.
    """
    from smc_mujoco.servo.names import LAWS

    sn = spec.sensor
    defines = {
        "SMC_LAW": f"{LAWS[spec.law]} /* {spec.law}: 0 sgn, 1 atan, 2 sat, 3 tanh */",
        "SMC_IMPLICIT": "1" if spec.discretization == "implicit" else "0",
        "SMC_SAMPLED": "0" if spec.Ts is None else "1",
        "SMC_HAS_UMAX": "1" if math.isfinite(spec.u_max) else "0",
        "SMC_HAS_ENCODER": "1" if sn.quantum > 0.0 else "0",
        "SMC_VELOCITY": f"{VELOCITY_IDS[sn.velocity]} /* {sn.velocity}: 0 exact, 1 difference, 2 filter */",
        "SMC_DELAY": str(sn.delay),
    }
    consts = {
        "SMC_K": spec.k, "SMC_GAMMA": spec.gamma, "SMC_LAMBDA": spec.lam,
        "SMC_UMAX": spec.u_max if math.isfinite(spec.u_max) else 0.0, "SMC_TS": spec.Ts or 0.0, "SMC_JN": spec.J_n,
        "SMC_Q": sn.quantum, "SMC_ALPHA": sn.alpha, "SMC_TWO_OVER_PI": 2.0 / math.pi,
    }  # fmt: skip
    header = _HEADER.format(
        name=spec.name,
        defines="\n".join(f"#define {k} {v}" for k, v in defines.items()),
    )
    source = _SOURCE.format(
        consts="\n".join(f"#define {k} ({c_double(v)})" for k, v in consts.items()), elementary=elementary_source()
    )
    return header, source


def _horner(var: str, acc: str, coeffs: tuple[float, ...]) -> str:
    """C statements of the fma chain ``acc = c_n; acc = fma(acc, var, c_{n-1}) ... c_0`` (elementary's order)."""
    c = [c_double(x) for x in coeffs]
    lines = [f"    {acc} = fma({c[-1]}, {var}, {c[-2]});"]
    lines += [f"    {acc} = fma({acc}, {var}, {c[j]});" for j in range(len(c) - 3, -1, -1)]
    return "\n".join(lines)


def elementary_source() -> str:
    """C99 of :mod:`smc_mujoco.servo.elementary`'s ``exp``, ``atan`` and ``tanh``: the same operations and constants.

    A union reinterprets a double's bytes as an integer (C99 6.5.2.3); ``>>`` of a negative ``long long`` is
    arithmetic on every compiler this targets, and the split of 2^n in two halves does not change the result.
    """
    from smc_mujoco.servo import elementary as el

    d = c_double
    return f"""/* exp, atan and tanh of smc_mujoco.servo.elementary: its polynomials, its fused multiply-adds (fma). */
#if SMC_LAW == 3
typedef union {{ double d; long long i; }} smc_bits;

static double smc_exp(double x) {{
    smc_bits kd, s1, s2;
    double k, r, p;
    long long n, n1;
    x = x > 710.0 ? 710.0 : x;
    x = x < -746.0 ? -746.0 : x;
    kd.d = fma(x, {d(el.LOG2E)}, {d(el.SHIFT)});
    n = kd.i - {el.SHIFT_BITS}LL;
    k = kd.d - {d(el.SHIFT)};
    r = fma(-k, {d(el.LN2_LO)}, x - k * {d(el.LN2_HI)});
{_horner("r", "p", el.EXP_COEFFS)}
    n1 = n >> 1;
    s1.i = (n1 + 1023) << 52;
    s2.i = (n - n1 + 1023) << 52;
    return p * s1.d * s2.d;
}}
#endif

#if SMC_LAW == 1
static double smc_atan(double x) {{
    double z = fabs(x), t, u, g, lo, hi;
    int big = z > {d(el.TAN_3PI_8)}, mid = z > {d(el.TAN_PI_8)};
    t = (big ? -1.0 : (mid ? z - 1.0 : z)) / (big ? z : (mid ? z + 1.0 : 1.0));
    u = t * t;
{_horner("u", "g", el.ATAN_COEFFS)}
    lo = big ? {d(el.PIO2_LO)} : (mid ? {d(el.PIO4_LO)} : 0.0);
    hi = big ? {d(el.PIO2_HI)} : (mid ? {d(el.PIO4_HI)} : 0.0);
    return copysign(hi + (fma(t * u, g, lo) + t), x);
}}
#endif

#if SMC_LAW == 3
static double smc_tanh(double x) {{
    double z = fabs(x), u = z * z, h, large;
{_horner("u", "h", el.TANH_COEFFS)}
    large = 1.0 - 2.0 / (smc_exp(2.0 * z) + 1.0);
    return copysign(z < {d(el.TANH_SMALL)} ? fma(z * u, h, z) : large, x);
}}
#endif"""


_HEADER = """\
/* smc_controller.h: the sliding-mode controller of design {name}, generated by smc-mujoco export-c.
 * C99, no dependency beyond <math.h>. Compile without -ffast-math and with -ffp-contract=off to get the
 * same doubles as the generator's own law. */
#ifndef SMC_CONTROLLER_H
#define SMC_CONTROLLER_H

{defines}

/* The controller's memory (used by a sampled controller only). */
typedef struct {{
    long k;                        /* samples taken */
    double y_prev;                 /* the last measured (quantised) angle, rad */
    double v_est;                  /* the velocity estimate, rad/s */
    double ring[SMC_DELAY + 1];    /* computed torques on their way to the motor, N m */
}} smc_state;

/* Reset the memory before the first sample. */
void smc_init(smc_state *st);

/* The torque demand, N m, at time t (s) from the measured angle x_meas (rad, noise included), the measured
 * velocity v_meas (rad/s; a sampled controller with a velocity estimate uses it at the first sample only) and
 * the reference x_d (rad), v_d (rad/s). A sampled controller (SMC_SAMPLED) is called once per period
 * SMC_TS and its result held; a continuous one whenever the torque is needed. */
double smc_step(smc_state *st, double t, double x_meas, double v_meas, double x_d, double v_d);

#endif
"""

_SOURCE = """\
/* smc_controller.c: see smc_controller.h. Generated by smc-mujoco export-c; every constant is %.17g. */
#include <math.h>
#include "smc_controller.h"

{consts}

{elementary}

static inline double smc_clip(double x, double lo, double hi) {{
    double y = x < lo ? lo : x;     /* max(x, lo) */
    return y > hi ? hi : y;         /* min(., hi) */
}}

/* The law at switching value s (e2 = the velocity error, used by the implicit forms), before u_max. */
static double smc_law(double s, double e2) {{
    double u;
#if SMC_IMPLICIT
    double st = s + SMC_TS * SMC_LAMBDA * e2;   /* the predicted s of the next sample */
#if SMC_LAW == 0
    u = -smc_clip(SMC_JN * st / SMC_TS, -SMC_K, SMC_K);
#else
    u = -SMC_K * smc_clip(SMC_GAMMA * st / (1.0 + SMC_TS * SMC_K * SMC_GAMMA / SMC_JN), -1.0, 1.0);
#endif
#else
    (void)e2;
#if SMC_LAW == 0
    u = -SMC_K * (double)((s > 0.0) - (s < 0.0));     /* Eq. 3 */
#elif SMC_LAW == 1
    u = -(SMC_TWO_OVER_PI * SMC_K) * smc_atan(SMC_GAMMA * s);   /* Eq. 13-14 */
#elif SMC_LAW == 2
    u = -SMC_K * smc_clip(SMC_GAMMA * s, -1.0, 1.0);
#else
    u = -SMC_K * smc_tanh(SMC_GAMMA * s);
#endif
#endif
#if SMC_HAS_UMAX
    u = smc_clip(u, -SMC_UMAX, SMC_UMAX);
#endif
    return u;
}}

void smc_init(smc_state *st) {{
    int i;
    st->k = 0;
    st->y_prev = 0.0;
    st->v_est = 0.0;
    for (i = 0; i <= SMC_DELAY; i++) st->ring[i] = 0.0;
}}

double smc_step(smc_state *st, double t, double x_meas, double v_meas, double x_d, double v_d) {{
    (void)t;
#if SMC_SAMPLED
    double y = x_meas, v_est, u;
    long k = st->k;
#if SMC_HAS_ENCODER
    y = floor(y / SMC_Q + 0.5) * SMC_Q;         /* the encoder's nearest count */
#endif
    if (SMC_VELOCITY == 0 || k == 0) {{
        v_est = v_meas;                         /* the estimators start from the measured velocity */
    }} else if (SMC_VELOCITY == 1) {{
        v_est = (y - st->y_prev) / SMC_TS;
    }} else {{
        v_est = st->v_est + SMC_ALPHA * ((y - st->y_prev) / SMC_TS - st->v_est);   /* backward-Euler filter */
    }}
    st->y_prev = y;
    st->v_est = v_est;
    u = smc_law((v_est - v_d) + SMC_LAMBDA * (y - x_d), v_est - v_d);
    st->ring[k % (SMC_DELAY + 1)] = u;
    st->k = k + 1;
    if (k < SMC_DELAY) return 0.0;              /* nothing has reached the motor yet */
    return st->ring[(k - SMC_DELAY) % (SMC_DELAY + 1)];
#else
    (void)st;
    return smc_law((v_meas - v_d) + SMC_LAMBDA * (x_meas - x_d), v_meas - v_d);
#endif
}}
"""
