"""The invariant sets: membership and margins at hand-computed points, boundaries, the sets of each design."""

from __future__ import annotations

import math

import numpy as np
import pytest

from smc_mujoco.errors import UsageError
from smc_mujoco.outputs.phase_plane import boundary
from smc_mujoco.servo.scenario import SCENARIOS
from smc_mujoco.theory.sets import (
    case_sets,
    delta_set,
    gamma_strip,
    omega,
    sets_for,
    start_set,
    theta,
)

LAM = 25.0
E_PER = math.pi / 3600
DELTA = math.pi / 144


def test_delta_membership_on_and_near_its_faces():
    d = delta_set(E_PER, DELTA, LAM)
    assert d.label == "Δδ = {|e1| < π/3600, |s| ≤ π/144}"
    # centre, the open e1 face, the closed s face, just outside each
    e1 = np.array([0.0, E_PER, 0.0, 0.0, E_PER * (1 + 1e-6), 0.0])
    e2 = np.array([0.0, -LAM * E_PER, DELTA, -DELTA, -LAM * E_PER, DELTA * (1 + 1e-6)])
    assert d.contains(e1, e2).tolist() == [True, False, True, True, False, False]
    np.testing.assert_allclose(d.margin(e1, e2), [1.0, 0.0, 0.0, 0.0, -1e-6, -1e-6], atol=1e-12, rtol=0)
    # (e1, e2) = (E_PER / 2, 0): s = DELTA / 2, so both coordinates sit halfway to their faces
    assert d.margin(E_PER / 2, 0.0) == pytest.approx(0.5, abs=1e-12)
    # the parallelogram's corner: |e2| = delta + lam e_per = 2 delta (Appendix A's max |e2|)
    assert d.e2_max == pytest.approx(2 * DELTA, rel=1e-15)


def test_gamma_is_an_open_strip_without_e1_bound():
    g = gamma_strip(DELTA, LAM, e1_extent=0.01)
    assert g.label == "Γ = {|s| < π/144}"
    assert not g.bounded
    assert g.contains([1e3, 0.0, 0.0], [-LAM * 1e3, DELTA, -DELTA * 0.999]).tolist() == [True, False, True]
    assert g.margin(0.0, -DELTA / 4) == pytest.approx(0.75, abs=1e-12)
    poly = boundary(g, 1)
    assert poly.shape == (5, 2)
    np.testing.assert_allclose(np.abs(poly[:, 0]), 0.01, rtol=0, atol=0)
    with pytest.raises(UsageError, match="Gamma is unbounded in e1; give e1_extent"):
        boundary(gamma_strip(DELTA, LAM), 4)


def test_omega_and_its_closed_e1_face():
    om = omega(0.875, 0.035, LAM)
    assert om.label == "Ω = {|s| < 0.875, |e1| ≤ 0.035}"
    # (0.035, -0.875): s = 0, on the closed e1 face -> inside; (0.035, 0): s = 0.875 on the open face -> not
    assert om.contains([0.035, 0.035, -0.035], [-0.875, 0.0, 0.875]).tolist() == [True, False, True]
    # (0.0175, -0.4375): s = 0, |e1| half of 0.035 -> margin 0.5
    assert om.margin(0.0175, -0.4375) == pytest.approx(0.5, abs=1e-12)


def test_theta_is_one_sided_and_reports_both_e2_bounds():
    th = theta((0.035, 0.0), LAM)
    assert th.label == "Θ = {0 ≤ s < 0.875, |e1| ≤ 0.035}"
    assert (th.s_lo, th.s_hi) == (0.0, pytest.approx(0.875, abs=1e-15))
    # s slightly negative is outside; s = 0 (closed) inside; s = s0 (open) outside
    assert th.contains([0.0, 0.0, 0.0, 0.0], [-1e-9, 0.0, 0.875 + 1e-15, 0.4]).tolist() == [False, True, False, True]
    # Eq. 12 as printed vs. the parallelogram's corner (-0.035, 1.75) that Appendix B uses
    assert th.e2_max_eq12 == pytest.approx(0.875, abs=1e-15)
    assert th.e2_max == pytest.approx(1.75, abs=1e-14)
    assert th.contains(-0.035, 1.75 - 1e-9)
    neg = theta((0.0, -0.875), LAM)
    assert neg.label == "Θ = {-0.875 < s ≤ 0, |e1| ≤ 0.035}"
    assert neg.contains(0.0, -0.1) and not neg.contains(0.0, 0.1)


def test_degenerate_theta_has_finite_margins():
    th = theta((0.01, -0.25), LAM)  # s(0) = 0: Theta collapses onto the segment s = 0
    assert math.isfinite(float(th.margin(0.0, 0.0)))
    assert th.contains(0.0, 0.0) and not th.contains(0.0, 1e-12)


def test_boundary_polygon_is_closed_and_on_the_faces():
    d = delta_set(E_PER, DELTA, LAM)
    poly = boundary(d, 8)
    assert poly.shape == (33, 2)
    np.testing.assert_array_equal(poly[0], poly[-1])
    np.testing.assert_allclose(d.margin(poly[:, 0], poly[:, 1]), 0.0, atol=1e-12, rtol=0)
    # the corners: (-e_per, -delta + lam e_per) first, counter-clockwise in (e1, s)
    np.testing.assert_allclose(poly[0], [-E_PER, -DELTA + LAM * E_PER], rtol=1e-15, atol=0)
    np.testing.assert_allclose(poly[16], [E_PER, DELTA - LAM * E_PER], rtol=1e-15, atol=1e-18)
    with pytest.raises(UsageError, match="n=0 must be an integer >= 1"):
        boundary(d, 0)


def test_sets_for_come_from_the_design():
    a = {s.name: s for s in sets_for(SCENARIOS["A-origin"])}
    assert set(a) == {"Gamma", "Delta"}
    assert a["Delta"].e1_max == pytest.approx(E_PER, rel=1e-15)
    assert a["Delta"].s_hi == pytest.approx(DELTA, rel=1e-15)
    b3 = {s.name: s for s in sets_for(SCENARIOS["B-3"])}
    assert set(b3) == {"Theta", "Omega"}
    assert b3["Theta"].s_lo == pytest.approx(-0.875, abs=1e-15)  # from B-3's own e(0)
    assert b3["Omega"].s_hi == pytest.approx(0.875, abs=1e-15) and b3["Omega"].e1_max == pytest.approx(0.035)
    assert [s.name for s in sets_for(SCENARIOS["C-1"])] == ["Omega", "Gamma", "Delta"]
    assert sets_for(SCENARIOS["A-origin"].replace(case="")) == []


def test_case_sets_are_built_once_and_name_the_start_set():
    a = case_sets(SCENARIOS["A-origin"])
    # the other A scenarios share the computation: same design, same sets objects
    assert case_sets(SCENARIOS["A-edge-neg"]) is a
    assert sets_for(SCENARIOS["A-edge-pos"]) == list(a.sets) and a.sets[1] is sets_for(SCENARIOS["A-origin"])[1]
    assert a.start.name == "Delta" and a.design.k == 42.0
    b1, b3 = case_sets(SCENARIOS["B-1"]), case_sets(SCENARIOS["B-3"])
    # Theta follows each scenario's e(0); the design and Omega do not
    assert b1 is not b3 and b1.design is b3.design and b1.start is not None
    assert b1.sets[0].s_hi == pytest.approx(0.875, abs=1e-15) and b3.sets[0].s_lo == pytest.approx(-0.875, abs=1e-15)
    assert b1.start == b3.start and b1.start.name == "Omega"
    assert start_set(SCENARIOS["C-1"]).name == "Omega" and start_set(SCENARIOS["A-origin"]) is a.start
    assert case_sets(SCENARIOS["A-origin"].replace(case="")) is None
    with pytest.raises(UsageError, match="scenario 'A-origin' has no design case"):
        start_set(SCENARIOS["A-origin"].replace(case=""))
    # a wider box is another design: larger h, the same sets (they come from e_per and e(0), not the box)
    wide = case_sets(SCENARIOS["A-origin"].replace(box=type(SCENARIOS["A-origin"].box)(rel=0.3)))
    assert wide is not a and wide.design.h > a.design.h and wide.sets == a.sets


def test_every_paper_scenario_starts_in_its_start_set():
    for sc in SCENARIOS.values():
        assert start_set(sc).in_closure(*sc.e0), sc.name
    # and a start outside is seen: the margin is negative
    far = SCENARIOS["B-1"].replace(e0=(0.05, 0.0))
    assert start_set(far).margin(*far.e0) < 0
