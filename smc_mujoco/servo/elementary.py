"""The elementary functions the laws and the friction models take: ``exp``, ``atan`` and ``tanh`` in plain arithmetic.

One implementation of each, used by both engines (the ODE kernels, MuJoCo's cfunc callbacks), the analysis
and the exported C controller (:mod:`smc_mujoco.sim.c_law` prints the same operations and constants), so
every place that evaluates a law or a friction torque gets the same bits. They replace the C library's
scalar ``exp``, ``atan`` and ``tanh``, which a compiler cannot vectorise: these are branch-free (selects, not
jumps), call nothing, and use explicit fused multiply-adds, so a loop over plants compiles to SIMD arithmetic
while every lane does exactly what a scalar call does. A plant's result therefore does not depend on its
position in a batch, the batch's size or the thread count.

Accuracy, measured against python-flint's arb at 200 bits (``tests/test_elementary.py``; the ranges and the
worst cases found): ``exp`` 1.0 ulp, ``atan`` 1.7 ulp, ``tanh`` 1.3 ulp, all under the 2 ulp this module
promises. The edges follow IEEE 754 and C99 Annex F: ``exp`` overflows to ``inf`` above 709.782712893384,
is subnormal down to -745.1332191019411 and 0.0 below (so the Stribeck weight ``exp(-(v/vs)^2)`` is exactly
0.0 for ``(v/vs)^2 > 745.14``), ``exp(nan) = nan``; ``atan`` and ``tanh`` keep the sign of zero, go to
``+-pi/2`` and ``+-1`` at infinity and return nan for nan.

How each is built (the constants below are written out in hexadecimal, exactly as
``scripts/elementary_coefficients.py`` computes them: Chebyshev interpolants in arb, rounded to doubles):

* ``exp(x)``: ``x = n ln2 + r`` with ``|r| <= ln2 / 2`` (Cody and Waite's split ln2, the rounding to n by
  adding 1.5 2^52), a degree-12 polynomial for ``e^r``, then ``2^n`` built from its exponent bits in two
  halves so that a subnormal result is rounded once;
* ``atan(x)``: one division folds ``|x|`` to ``|t| <= tan(pi/8)`` (``t = |x|``, ``(|x| - 1)/(|x| + 1)`` with
  offset pi/4, or ``-1/|x|`` with offset pi/2, as in Cephes), then ``t + t u g(u)`` with ``u = t^2`` and ``g`` of
  degree 10 (an odd polynomial of degree 23 in t), the offset added in two parts;
* ``tanh(x)``: ``t + t u h(u)`` with ``h`` of degree 10 for ``|x| < 0.625``, ``1 - 2 / (exp(2|x|) + 1)`` above.
"""

from __future__ import annotations

import math

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic, overload


@intrinsic
def fma(typingctx, a, b, c):
    """``a b + c`` rounded once (LLVM's ``llvm.fma.f64``; a SIMD ``vfmadd`` where the processor has one)."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        d = ir.DoubleType()
        return builder.call(builder.module.declare_intrinsic("llvm.fma", [d], ir.FunctionType(d, [d, d, d])), args)

    return sig, codegen


@intrinsic
def select(typingctx, cond, a, b):
    """``a`` where ``cond`` else ``b``, both evaluated: an LLVM ``select``, so a loop over it stays vectorisable."""
    sig = types.float64(types.boolean, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        return builder.select(args[0], args[1], args[2])

    return sig, codegen


@intrinsic
def fdiv(typingctx, a, b):
    """``a / b`` as IEEE 754 divides (``b = 0`` gives +-inf or nan): no zero check, so a loop over it vectorises."""
    sig = types.float64(types.float64, types.float64)

    def codegen(context, builder, signature, args):
        return builder.fdiv(args[0], args[1])

    return sig, codegen


@intrinsic
def _bits(typingctx, a):
    sig = types.int64(types.float64)

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))

    return sig, codegen


@intrinsic
def _from_bits(typingctx, a):
    sig = types.float64(types.int64)

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())

    return sig, codegen


def _hex(*values: str) -> tuple[float, ...]:
    return tuple(float.fromhex(v) for v in values)


#: e^r on |r| <= ln2 / 2, degree 12, the coefficient of r^j at j (scripts/elementary_coefficients.py).
EXP_COEFFS = _hex(
    "0x1.0000000000000p+0", "0x1.0000000000000p+0", "0x1.0000000000000p-1", "0x1.5555555555562p-3",
    "0x1.5555555555559p-5", "0x1.111111110db76p-7", "0x1.6c16c16c14d77p-10", "0x1.a01a01b80226cp-13",
    "0x1.a01a01adc27e2p-16", "0x1.71dde76ab2f81p-19", "0x1.27e4cc1847a65p-22", "0x1.af785d433f066p-26",
    "0x1.1f8b43f2637adp-29",
)  # fmt: skip
#: g(u) = (atan(t) - t) / (t u), u = t^2 on [0, tan(pi/8)^2], degree 10.
ATAN_COEFFS = _hex(
    "-0x1.5555555555555p-2", "0x1.999999999934cp-3", "-0x1.2492492436201p-3", "0x1.c71c71853d7fap-4",
    "-0x1.745d0b28a7e37p-4", "0x1.3b1263064f6b9p-4", "-0x1.10fa77b1a6d57p-4", "0x1.dfe6497e96323p-5",
    "-0x1.a0999c632b6edp-5", "0x1.4162c02b1dda3p-5", "-0x1.3a31b1c0fd3b7p-6",
)  # fmt: skip
#: h(u) = (tanh(t) - t) / (t u), u = t^2 on [0, TANH_SMALL^2], degree 10.
TANH_COEFFS = _hex(
    "-0x1.5555555555553p-2", "0x1.11111111107acp-3", "-0x1.ba1ba1b92a52cp-5", "0x1.664f4836ffb5ep-6",
    "-0x1.226e29216080bp-7", "0x1.d6d17faac7499p-9", "-0x1.7d80275a99754p-10", "0x1.33fc7f7473d21p-11",
    "-0x1.e3f90249802dbp-13", "0x1.4ddd5fb800f82p-14", "-0x1.21522c06d082ap-16",
)  # fmt: skip
#: tanh switches from its polynomial to 1 - 2 / (e^{2|x|} + 1) at this |x|.
TANH_SMALL = 0.625

#: exp(x) is inf above this (the largest double's log, rounded down; x = 709.78271289338400 still is finite).
EXP_OVERFLOW = 709.782712893384
#: exp(x) is 0.0 below this (half the smallest subnormal's log; exp(-745.1332191019411) = 5e-324).
EXP_UNDERFLOW = -745.1332191019412
LOG2E = 1.4426950408889634
#: Cody and Waite's split of ln 2: the high part has 32 trailing zero bits, so n LN2_HI is exact for |n| < 2^21.
LN2_HI = 6.93147180369123816490e-01
LN2_LO = 1.90821492927058770002e-10
#: 1.5 2^52: adding it rounds to an integer held in the low mantissa bits (whose pattern is SHIFT_BITS + n).
SHIFT = 6755399441055744.0
SHIFT_BITS = 0x4338000000000000
PIO2_HI, PIO2_LO = _hex("0x1.921fb54442d18p+0", "0x1.1a62633145c07p-54")
PIO4_HI, PIO4_LO = _hex("0x1.921fb54442d18p-1", "0x1.1a62633145c07p-55")
TAN_3PI_8 = 2.414213562373095
TAN_PI_8 = 0.41421356237309503

(_E0, _E1, _E2, _E3, _E4, _E5, _E6, _E7, _E8, _E9, _E10, _E11, _E12) = EXP_COEFFS
(_A0, _A1, _A2, _A3, _A4, _A5, _A6, _A7, _A8, _A9, _A10) = ATAN_COEFFS
(_T0, _T1, _T2, _T3, _T4, _T5, _T6, _T7, _T8, _T9, _T10) = TANH_COEFFS


@njit(cache=True, inline="always")
def exp_scalar(x):
    """``e^x`` for a float (see the module's docstring for the method, the accuracy and the edges)."""
    # Below EXP_UNDERFLOW the result is 0.0: the arithmetic runs on x = 0 instead and is replaced at the end, so that
    # no product underflows (a multiplication with a subnormal or zero result from normal operands takes a slow
    # microcode path on x86; most steps of a sliding servo have a Stribeck weight deep in this tail).
    zero = x < EXP_UNDERFLOW
    x = select(zero, 0.0, select(x > 710.0, 710.0, x))  # above 710 the result is inf anyway; n stays <= 1025
    kd = fma(x, LOG2E, SHIFT)
    n = _bits(kd) - SHIFT_BITS
    k = kd - SHIFT
    r = fma(-k, LN2_LO, x - k * LN2_HI)
    p = fma(_E12, r, _E11)
    p = fma(p, r, _E10)
    p = fma(p, r, _E9)
    p = fma(p, r, _E8)
    p = fma(p, r, _E7)
    p = fma(p, r, _E6)
    p = fma(p, r, _E5)
    p = fma(p, r, _E4)
    p = fma(p, r, _E3)
    p = fma(p, r, _E2)
    p = fma(p, r, _E1)
    p = fma(p, r, _E0)
    n1 = n >> 1  # 2^n in two normal halves: p 2^n1 is exact, the second product rounds once
    return select(zero, 0.0, p * _from_bits((n1 + 1023) << 52) * _from_bits((n - n1 + 1023) << 52))


@njit(cache=True, inline="always")
def atan_scalar(x):
    """``atan(x)`` for a float, rad (see the module's docstring)."""
    z = abs(x)
    big = z > TAN_3PI_8
    mid = z > TAN_PI_8
    t = fdiv(select(big, -1.0, select(mid, z - 1.0, z)), select(big, z, select(mid, z + 1.0, 1.0)))
    u = t * t
    g = fma(_A10, u, _A9)
    g = fma(g, u, _A8)
    g = fma(g, u, _A7)
    g = fma(g, u, _A6)
    g = fma(g, u, _A5)
    g = fma(g, u, _A4)
    g = fma(g, u, _A3)
    g = fma(g, u, _A2)
    g = fma(g, u, _A1)
    g = fma(g, u, _A0)
    lo = select(big, PIO2_LO, select(mid, PIO4_LO, 0.0))
    hi = select(big, PIO2_HI, select(mid, PIO4_HI, 0.0))
    return math.copysign(hi + (fma(t * u, g, lo) + t), x)


@njit(cache=True, inline="always")
def tanh_scalar(x):
    """``tanh(x)`` for a float (see the module's docstring)."""
    z = abs(x)
    u = z * z
    h = fma(_T10, u, _T9)
    h = fma(h, u, _T8)
    h = fma(h, u, _T7)
    h = fma(h, u, _T6)
    h = fma(h, u, _T5)
    h = fma(h, u, _T4)
    h = fma(h, u, _T3)
    h = fma(h, u, _T2)
    h = fma(h, u, _T1)
    h = fma(h, u, _T0)
    large = 1.0 - fdiv(2.0, exp_scalar(2.0 * z) + 1.0)
    return math.copysign(select(z < TANH_SMALL, fma(z * u, h, z), large), x)


@njit(cache=True, inline="always")
def sign_scalar(x):
    """numpy's ``sign`` of a float, branch-free: 1.0, -1.0, 0.0 for either zero, nan for nan."""
    return select(x > 0.0, 1.0, select(x < 0.0, -1.0, select(x == 0.0, 0.0, x)))


@njit(cache=True, inline="always")
def clip_scalar(x, lo, hi):
    """numpy's ``minimum(maximum(x, lo), hi)`` of a float, branch-free (nan stays nan; ``lo, hi = -inf, inf``: x)."""
    y = select(x < lo, lo, x)
    return select(y > hi, hi, y)


@njit(cache=True, inline="always")
def larger(a, b):
    """Python's ``max(a, b)`` of two floats (``b`` if ``b > a`` else ``a``), branch-free."""
    return select(b > a, b, a)


@njit(cache=True, inline="always")
def smaller(a, b):
    """Python's ``min(a, b)`` of two floats (``b`` if ``b < a`` else ``a``), branch-free."""
    return select(b < a, b, a)


def _elementwise(name, scalar):
    """A function of a float or an array (elementwise, a new array) that compiled code and Python both call."""

    def stub(x):
        raise NotImplementedError(name)  # only its numba overload below is ever called

    @overload(stub, jit_options={"cache": True}, inline="always")
    def _typed(x):
        if isinstance(x, types.Float):
            return lambda x: scalar(x)
        if isinstance(x, types.Integer):
            return lambda x: scalar(float(x))
        if isinstance(x, types.Array):

            def on_array(x):
                out = np.empty(x.shape)
                flat, src = out.reshape(-1), x.reshape(-1)
                for i in range(src.size):
                    flat[i] = scalar(src[i])
                return out

            return on_array
        return None

    return stub


def elementwise4(name: str, scalar):
    """A function ``f(x, a, b, c, d)`` of floats or arrays (numpy's broadcasting; a new array where any is one) from
    the compiled scalar function ``scalar(x, a, b, c, d)``, for compiled code to call (the law's and Eq. 27's).

    Args:
        name: what it is (in the error a direct Python call raises).
        scalar: a numba function of five floats.
    """

    def stub(x, a, b, c, d):
        raise NotImplementedError(name)  # only its numba overload below is ever called

    @overload(stub, jit_options={"cache": True})
    def _typed(x, a, b, c, d):
        if not any(isinstance(t, types.Array) for t in (x, a, b, c, d)):
            return lambda x, a, b, c, d: scalar(x, a, b, c, d)
        if not any(isinstance(t, types.Array) for t in (a, b, c, d)):

            def on_array(x, a, b, c, d):  # the four as they are (a law id stays an integer)
                out = np.empty(x.shape)
                flat, src = out.reshape(-1), np.ravel(x)
                for i in range(src.size):
                    flat[i] = scalar(src[i], a, b, c, d)
                return out

            return on_array

        def on_arrays(x, a, b, c, d):  # numpy's broadcasting of the five (as floats), then the scalar form
            f64 = np.float64
            xb, ab, bb, cb, db = np.broadcast_arrays(np.asarray(x, dtype=f64), np.asarray(a, dtype=f64),
                                                     np.asarray(b, dtype=f64), np.asarray(c, dtype=f64),
                                                     np.asarray(d, dtype=f64))  # fmt: skip
            out = np.empty(xb.shape)
            flat = out.reshape(-1)
            fx, fa, fb, fc, fd = np.ravel(xb), np.ravel(ab), np.ravel(bb), np.ravel(cb), np.ravel(db)
            for i in range(flat.size):
                flat[i] = scalar(fx[i], fa[i], fb[i], fc[i], fd[i])
            return out

        return on_arrays

    return stub


_exp = _elementwise("exp", exp_scalar)
_atan = _elementwise("atan", atan_scalar)
_tanh = _elementwise("tanh", tanh_scalar)
_sign = _elementwise("sign", sign_scalar)


@njit(cache=True, inline="always")
def sign(x):
    """numpy's ``sign`` (1.0, -1.0, 0.0 for either zero, nan for nan), branch-free for a float.

    Args:
        x: a float or an array of floats.

    Returns:
        a float, or a new float64 array of x's shape.
    """
    return _sign(x)


@njit(cache=True, inline="always")
def exp(x):
    """``e^x`` within 1 ulp (see the module's docstring for the edges).

    Args:
        x: a float or an array of floats.

    Returns:
        a float, or a new float64 array of x's shape.
    """
    return _exp(x)


@njit(cache=True, inline="always")
def atan(x):
    """``atan(x)``, rad, within 2 ulp (see the module's docstring for the edges).

    Args:
        x: a float or an array of floats.

    Returns:
        a float in [-pi/2, pi/2], or a new float64 array of x's shape.
    """
    return _atan(x)


@njit(cache=True, inline="always")
def tanh(x):
    """``tanh(x)`` within 2 ulp (see the module's docstring for the edges).

    Args:
        x: a float or an array of floats.

    Returns:
        a float in [-1, 1], or a new float64 array of x's shape.
    """
    return _tanh(x)
