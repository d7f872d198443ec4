"""The elementary functions against arb (python-flint, 200 bits): accuracy over the ranges the kernels use, the edges,
the same bits from a scalar call, an array and a vectorised loop, and constants that are the generator's."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest
from flint import arb, ctx
from numba import njit

from smc_mujoco.servo import elementary as el

ROOT = Path(__file__).resolve().parents[1]


def _ulps(got: np.ndarray, xs: np.ndarray, f) -> float:
    """Largest |got - f(x)| in units of the last place of the correctly rounded f(x)."""
    old, ctx.prec = ctx.prec, 200
    try:
        worst = 0.0
        for y, x in zip(got, xs, strict=True):
            exact = f(arb(float(x)))
            near = float(exact.mid())
            if near == 0.0:
                assert y == 0.0, f"x = {x!r}: {y!r} instead of 0"
                continue
            worst = max(worst, abs(float((arb(float(y)) - exact).mid())) / math.ulp(near))
        return worst
    finally:
        ctx.prec = old


_RNG = np.random.default_rng(20261221)
#: exp's arguments: the Stribeck weight -(v/vs)^2 over [-746, 0], tanh's 2|x|, and the whole finite range
_EXP_X = np.concatenate([-_RNG.uniform(0, 746, 3000), _RNG.uniform(-40, 40, 3000), _RNG.uniform(-745, 709.7, 2000),
                         _RNG.uniform(-0.35, 0.35, 2000)])  # fmt: skip
#: atan's arguments: gamma s over the laws' range (|gamma s| up to ~1e6), both fold points, tiny and huge
_ATAN_X = np.concatenate([_RNG.uniform(-3, 3, 4000), _RNG.standard_cauchy(3000), 10.0 ** _RNG.uniform(-300, 300, 1500),
                          _RNG.uniform(0.40, 0.43, 500), _RNG.uniform(2.40, 2.43, 500)])  # fmt: skip
_TANH_X = np.concatenate([_RNG.uniform(-4, 4, 4000), _RNG.uniform(0.6, 0.65, 1000),
                          10.0 ** _RNG.uniform(-30, 1.5, 2000)])  # fmt: skip


@pytest.mark.parametrize(
    ("name", "xs", "exact", "bound"),
    [("exp", _EXP_X, lambda a: a.exp(), 1.0), ("atan", _ATAN_X, lambda a: a.atan(), 1.75),
     ("tanh", _TANH_X, lambda a: a.tanh(), 1.3)],
)  # fmt: skip
def test_each_function_is_within_its_stated_ulps_of_the_exact_value(name, xs, exact, bound):
    got = getattr(el, name)(np.concatenate([xs, -xs]))
    worst = _ulps(got, np.concatenate([xs, -xs]), exact)
    # the module promises 2 ulp; these are the worst cases measured on these draws, so a coarser polynomial fails
    assert worst <= bound, f"{name}: {worst:.3f} ulp"
    assert worst > 0.3, f"{name}: {worst:.3f} ulp is not a measured worst case of a rounded polynomial"


def test_exp_edges_follow_ieee_754():
    big, small = el.EXP_OVERFLOW, el.EXP_UNDERFLOW
    assert el.exp(big) == pytest.approx(1.7976931348622732e308, rel=1e-15) and math.isfinite(el.exp(big))
    assert el.exp(math.nextafter(big, math.inf)) == math.inf and el.exp(1e300) == math.inf
    assert el.exp(math.nextafter(small, 0.0)) == 5e-324  # the smallest subnormal
    assert el.exp(small) == 0.0 and el.exp(-746.0) == 0.0 and el.exp(-math.inf) == 0.0
    assert el.exp(-700.0) == float(arb(-700).exp().mid())  # a normal result deep in the tail, correctly rounded here
    assert math.isnan(el.exp(math.nan)) and el.exp(math.inf) == math.inf
    assert el.exp(0.0) == 1.0 and el.exp(-0.0) == 1.0 and el.exp(5e-324) == 1.0


def test_exp_of_a_subnormal_result_is_within_one_of_the_smallest_subnormals():
    xs = np.linspace(-745.13, -708.5, 4001)
    got = el.exp(xs)
    old, ctx.prec = ctx.prec, 200
    try:
        err = max(abs(float((arb(float(y)) - arb(float(x)).exp()).mid())) for x, y in zip(xs, got, strict=True))
    finally:
        ctx.prec = old
    assert err <= 5e-324


def test_the_stribeck_weight_is_exactly_zero_beyond_its_cut_off_and_positive_before_it():
    from smc_mujoco.servo.friction import stribeck, stribeck_residual

    vs = 0.01
    r2_edge = -el.EXP_UNDERFLOW
    v_out = vs * math.sqrt(r2_edge) * (1 + 1e-12)
    v_in = vs * math.sqrt(700.0)  # deep in the tail, still a normal double
    # beyond the cut-off Eq. 27 is Coulomb plus viscous, to the last bit
    assert stribeck(v_out, 2.0, 1.0, vs, 0.5) == 1.0 + 0.5 * v_out
    assert stribeck_residual(v_out, 2.0, 1.0, vs) == 0.0 and stribeck_residual(-v_out, 2.0, 1.0, vs) == 0.0
    assert stribeck_residual(v_in, 2.0, 1.0, vs) == pytest.approx(math.exp(-((v_in / vs) ** 2)), rel=1e-15)


def test_atan_and_tanh_edges():
    for f, limit in ((el.atan, math.pi / 2), (el.tanh, 1.0)):
        assert f(math.inf) == limit and f(-math.inf) == -limit
        assert math.copysign(1.0, f(-0.0)) == -1.0 and f(0.0) == 0.0 and math.copysign(1.0, f(0.0)) == 1.0
        assert math.isnan(f(math.nan))
        assert f(5e-324) == 5e-324 and f(-1e-310) == -1e-310  # odd and exact for a tiny argument
    assert el.atan(1.0) == math.pi / 4 and el.atan(1e300) == math.pi / 2
    assert el.tanh(25.0) == 1.0 and el.tanh(-400.0) == -1.0  # e^{2|x|} overflows: 1 - 2 / inf


@njit
def _loop(f_id, xs, out):
    for i in range(xs.shape[0]):  # a plain loop LLVM vectorises: the bits must be the scalar calls'
        if f_id == 0:
            out[i] = el.exp_scalar(xs[i])
        elif f_id == 1:
            out[i] = el.atan_scalar(xs[i])
        else:
            out[i] = el.tanh_scalar(xs[i])


@pytest.mark.parametrize(("f_id", "name", "xs"), [(0, "exp", _EXP_X), (1, "atan", _ATAN_X), (2, "tanh", _TANH_X)])
def test_a_vectorised_loop_an_array_call_and_scalar_calls_give_the_same_bits(f_id, name, xs):
    f = getattr(el, name)
    scalar = np.array([f(float(x)) for x in xs[:997]])
    for n in (1, 3, 8, 997):  # a loop shorter than a vector, a remainder, whole vectors
        out = np.empty(n)
        _loop(f_id, xs[:n], out)
        np.testing.assert_array_equal(out, scalar[:n])
    np.testing.assert_array_equal(f(xs[:997]), scalar)
    np.testing.assert_array_equal(f(xs[:12].reshape(3, 4)), scalar[:12].reshape(3, 4))


def test_the_module_constants_are_the_generators():
    path = ROOT / "scripts/elementary_coefficients.py"
    spec = importlib.util.spec_from_file_location("elementary_coefficients", path)
    gen = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(gen)
    made = gen.coefficients()
    assert gen.TANH_SMALL == repr(el.TANH_SMALL)
    for name in ("EXP_COEFFS", "ATAN_COEFFS", "TANH_COEFFS"):
        assert tuple(made[name]) == getattr(el, name), name
