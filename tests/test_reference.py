from __future__ import annotations

import math

import numpy as np

from smc_mujoco.servo.reference import AD_MAX, PERIOD, VD_MAX, XD_MAX, reference, reference_grid, reference_table


def test_velocity_and_acceleration_are_derivatives():
    t = np.linspace(0.0, 2.0, 4001)
    h = 1e-6
    xp, vp, _ = reference(t + h)
    xm, vm, _ = reference(t - h)
    _, vd, ad = reference(t)
    # central differences: truncation ~ h^2 |x'''| / 6 ~ 1e-9, rounding ~ 1e-16 / h ~ 1e-10
    np.testing.assert_allclose((xp - xm) / (2 * h), vd, rtol=0, atol=1e-8)
    np.testing.assert_allclose((vp - vm) / (2 * h), ad, rtol=0, atol=1e-6)


def test_closed_forms_of_eq29():
    t = np.linspace(0.0, 5.0, 10001)
    xd, vd, ad = reference(t)
    pi = math.pi
    np.testing.assert_allclose(xd, np.sin(8 * pi * t) / (16 * pi) - np.sin(12 * pi * t) / (24 * pi), rtol=0, atol=1e-14)
    np.testing.assert_allclose(vd, np.sin(10 * pi * t) * np.sin(2 * pi * t), rtol=0, atol=1e-13)
    exact_ad = 10 * pi * np.cos(10 * pi * t) * np.sin(2 * pi * t) + 2 * pi * np.sin(10 * pi * t) * np.cos(2 * pi * t)
    np.testing.assert_allclose(ad, exact_ad, rtol=0, atol=1e-11)


def test_bounds_and_period():
    t = np.linspace(0.0, 1.0, 200001)
    xd, vd, ad = reference(t)
    assert np.abs(xd).max() <= XD_MAX and np.abs(vd).max() <= VD_MAX and np.abs(ad).max() <= AD_MAX
    # the bounds are not loose by much (the design uses them)
    assert np.abs(vd).max() > 0.95 * VD_MAX and np.abs(ad).max() > 0.75 * AD_MAX
    x1, v1, _ = reference(t + PERIOD)
    np.testing.assert_allclose(x1, xd, rtol=0, atol=1e-14)
    np.testing.assert_allclose(v1, vd, rtol=0, atol=1e-13)
    assert reference(0.0)[:2] == (0.0, 0.0)


def test_table_matches_pointwise_reference():
    out = np.empty((11, 2))
    reference_table(6, 11, 0.5e-3, out)
    xd, vd, _ = reference((np.arange(11) + 6) * 0.5e-3)
    np.testing.assert_array_equal(out[:, 0], xd)
    np.testing.assert_array_equal(out[:, 1], vd)


def test_the_grid_form_is_the_array_form_bit_for_bit():
    t = np.concatenate([np.arange(20001) * 4.243941773118873e-05, np.linspace(0.0, 1e3, 10001)])
    xd, vd, _ = reference(t)
    gx, gv = reference_grid(t)
    np.testing.assert_array_equal(gx, xd)
    np.testing.assert_array_equal(gv, vd)
