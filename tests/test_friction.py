from __future__ import annotations

import math

import numpy as np

from smc_mujoco.servo.friction import karnopp, stribeck, stribeck_residual

P = dict(Fs=2.19, Fc=16.69, vs=0.01, sigma=0.65)


def test_eq27_at_hand_computed_points():
    # at v = vs the weight is exp(-1); written out from Eq. 27
    w = math.exp(-1.0)
    expected = 2.19 * w + 16.69 * (1 - w) + 0.65 * 0.01
    assert stribeck(0.01, **P) == expected
    # far from zero only Coulomb + viscous remain
    np.testing.assert_allclose(stribeck(2.0, **P), 16.69 + 1.3, rtol=1e-15, atol=0)
    # at rest the paper's law (sgn(0) = 0) gives no friction
    assert stribeck(0.0, **P) == 0.0


def test_eq27_is_odd_and_broadcasts():
    v = np.linspace(-3, 3, 1001)
    F = stribeck(v, **P)
    assert F.shape == v.shape
    np.testing.assert_array_equal(F, -stribeck(-v, **P))
    # with Fs < Fc the magnitude rises from Fs at v -> 0+ towards Fc
    assert 2.19 <= stribeck(1e-9, **P) < 2.2


def test_residual_completes_coulomb_plus_viscous():
    v = np.linspace(-0.1, 0.1, 2001)
    whole = stribeck(v, **P)
    split = P["Fc"] * np.sign(v) + stribeck_residual(v, P["Fs"], P["Fc"], P["vs"]) + P["sigma"] * v
    np.testing.assert_allclose(split, whole, rtol=0, atol=1e-13)


def test_karnopp_sticks_below_stiction_and_slips_above():
    band = 1e-3
    assert karnopp(0.0, 1.5, P["Fs"], P["Fc"], P["vs"], P["sigma"], band) == 1.5  # holds the torque
    assert karnopp(5e-4, -2.0, P["Fs"], P["Fc"], P["vs"], P["sigma"], band) == -2.0
    assert karnopp(0.0, 10.0, P["Fs"], P["Fc"], P["vs"], P["sigma"], band) == P["Fs"]  # breakaway at Fs
    v = 0.5
    assert karnopp(v, 10.0, P["Fs"], P["Fc"], P["vs"], P["sigma"], band) == stribeck(v, **P)


def test_the_far_tail_of_the_stribeck_weight_is_exactly_what_exp_gives():
    """Scalars skip exp where it is 0.0 (|v| > 0.273 rad/s at vs = 0.01): the same bits as the array form."""
    vs = P["vs"]
    edge = vs * math.sqrt(746.0)
    v = np.concatenate([np.linspace(-3.0, 3.0, 60001), edge * (1 + np.linspace(-1e-6, 1e-6, 201)), [0.0]])
    for fn, args in ((stribeck, (P["Fs"], P["Fc"], vs, P["sigma"])), (stribeck_residual, (P["Fs"], P["Fc"], vs))):
        together = fn(v, *args)
        alone = np.array([fn(float(x), *args) for x in v])
        np.testing.assert_array_equal(alone, together)
    assert math.exp(-746.0) == 0.0 and math.exp(-745.0) > 0.0  # the threshold is past exp's last subnormal


def test_eq27_of_arrays_takes_parameter_arrays_of_the_same_size_elementwise():
    """The PID baseline evaluates a batch's friction with each plant's own levels (a column of P per parameter)."""
    rng = np.random.default_rng(4)
    v, Fs, Fc = rng.normal(0, 0.05, 7), rng.uniform(1.5, 2.5, 7), rng.uniform(0.5, 1.0, 7)
    P = np.stack([Fs, Fc, np.full(7, 0.01), np.full(7, 0.3)], axis=1)  # columns: non-contiguous views
    got = stribeck(v, P[:, 0], P[:, 1], P[:, 2], P[:, 3])
    want = np.array([stribeck(float(v[i]), float(Fs[i]), float(Fc[i]), 0.01, 0.3) for i in range(7)])
    np.testing.assert_array_equal(got, want)


def test_eq27_broadcasts_a_point_against_every_vertex_plant():
    """The proofs' float pre-screen evaluates one point (a 0-d array) at each vertex plant's levels: numpy's rule."""
    Fs, Fc = np.array([1.5, 2.0, 2.5]), np.array([0.5, 0.75, 1.0])
    got = stribeck(np.array(0.004), Fs, Fc, 0.01, 0.3)
    want = np.array([stribeck(0.004, float(a), float(b), 0.01, 0.3) for a, b in zip(Fs, Fc, strict=True)])
    assert got.shape == (3,)
    np.testing.assert_array_equal(got, want)
