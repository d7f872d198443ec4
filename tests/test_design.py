from __future__ import annotations

import math

import pytest

from smc_mujoco.errors import UsageError
from smc_mujoco.servo.params import UncertaintyBox
from smc_mujoco.theory.design import atan_gain_bound, design_case, gamma_for, round_gain, servo_h, theta_bounds


def test_appendix_a_numbers_come_from_the_box():
    d = design_case("A")
    assert d.h == pytest.approx(32.55, abs=0.01)
    assert d.F_max == pytest.approx(20.84, abs=0.005)
    assert d.gamma == pytest.approx(141.0, abs=0.1)
    assert d.delta == pytest.approx(math.pi / 144, rel=1e-15)
    assert d.k == 42.0
    assert d.attractive


def test_appendix_b_and_case_c():
    b = design_case("B")
    assert abs(b.h - 44.15) < 0.05  # within 0.05 N m of the printed value
    # and it is the unrounded 44.12, not the printed 44.15 (the paper rounds max|F| to 22.2 first)
    assert b.h == pytest.approx(44.12, abs=0.005)
    assert b.F_max == pytest.approx(1.2 * (16.69 + 2.75 * 0.65), rel=1e-12)
    assert b.e2_max == pytest.approx(1.75, rel=1e-12)
    assert b.v_max == pytest.approx(2.75, rel=1e-12)
    assert b.k == 45.0
    c = design_case("C")
    assert c.k == 57.0  # 1.25 * 45 = 56.25, rounded up as the paper does
    assert c.gamma == pytest.approx(141.0, abs=0.1)
    assert c.attractive


def test_design_follows_the_box():
    narrow = design_case("A", box=UncertaintyBox(rel=0.0))
    wide = design_case("A", box=UncertaintyBox(rel=0.4))
    assert narrow.h < design_case("A").h < wide.h
    # h of Eq. A-1 without uncertainty: Fc + sigma v_max + TL + J (12 pi + lambda 2 delta)
    delta = math.pi / 144
    expected = 16.69 + 0.65 * (2 * delta + 1) + 2.0 + 0.2 * (12 * math.pi + 25 * 2 * delta)
    assert narrow.h == pytest.approx(expected, rel=1e-9)


def test_eq16_bound_equals_beta_h_at_the_eq20_gamma():
    h, beta, delta = 32.55, 1.25, math.pi / 144
    gamma = gamma_for(beta, delta)
    assert atan_gain_bound(h, gamma, delta) == pytest.approx(beta * h, rel=1e-12)


def test_theta_bounds_of_appendix_b():
    th = theta_bounds((0.035, 0.0), 25.0)
    assert th.s0 == pytest.approx(0.875, rel=1e-12)
    assert th.e1_max == pytest.approx(0.035, rel=1e-12)
    assert th.e2_max == pytest.approx(1.75, rel=1e-12)
    assert th.e2_max_eq12 == pytest.approx(0.875, rel=1e-12)  # Eq. 12 as printed is tighter than App. B uses


def test_servo_h_terms():
    hb = servo_h(UncertaintyBox(), lam=25.0, e2_max=1.75)
    assert hb.TL_max == pytest.approx(2.4) and hb.J_max == pytest.approx(0.24)
    assert hb.h == pytest.approx(hb.F_max + hb.TL_max + hb.J_max * (12 * math.pi + 25 * 1.75), rel=1e-12)


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: design_case("D"), r"case='D' is not known; allowed: A, B, C"),
        (lambda: design_case("A", beta=1.0), r"beta=1\.0 must be > 1 \(Eq\. 19-20\)"),
        (lambda: design_case("A", beta=0.5), r"beta=0\.5 must be > 1"),
        (lambda: design_case("A", alpha=0.9), r"alpha=0\.9 must be >= 1 \(Eq\. 18\)"),
        (lambda: design_case("A", lam=0.0), r"lambda=0\.0 must be > 0"),
        (lambda: design_case("A", e_per=-1.0), r"e_per=-1\.0 must be > 0"),
        (lambda: gamma_for(1.0, 0.1), r"beta=1\.0 must be > 1"),
        (lambda: round_gain(10.0, math.nan), r"alpha=nan must be >= 1"),
    ],
)
def test_bad_design_input(call, match):
    with pytest.raises(UsageError, match=match):
        call()


def test_boundary_layer_is_eq24_and_the_designs_delta():
    from smc_mujoco.theory.design import PAPER_E_PER, boundary_layer

    assert PAPER_E_PER == math.pi / 3600
    assert boundary_layer(25.0) == pytest.approx(math.pi / 144, rel=1e-15)  # the paper's delta
    for lam in (10.0, 25.0, 30.0):
        assert design_case("A", lam=lam).delta == boundary_layer(lam)
        assert design_case("C", lam=lam).delta == boundary_layer(lam)
    assert boundary_layer(25.0, 2e-3) == pytest.approx(0.05, rel=1e-15)


def test_case_design_is_computed_once_per_case():
    from smc_mujoco.theory.design import case_design

    box = UncertaintyBox()
    first = case_design("B", box, 25.0)
    assert case_design("B", UncertaintyBox(), 25.0) is first  # an equal box is the same key
    fresh = design_case("B", box=box, lam=25.0)
    assert (first.h, first.k, first.e1_max, first.s0) == (fresh.h, fresh.k, fresh.e1_max, fresh.s0)
    assert case_design("B", box, 30.0) is not first and case_design("B", box, 30.0).h > first.h


def test_gain_check_passes_the_paper_gains_and_flags_small_ones():
    from smc_mujoco.servo.scenario import SCENARIOS
    from smc_mujoco.theory.design import gain_check

    for sc in SCENARIOS.values():
        check = gain_check(sc)
        assert check is not None and check.ok, sc.name
    a = gain_check(SCENARIOS["A-origin"].replace(k=40.0))
    assert not a.ok and a.k_needed == pytest.approx(40.69, abs=0.01)
    b = gain_check(SCENARIOS["B-1"].replace(k=44.0))
    assert not b.ok and b.k_needed == pytest.approx(44.12, abs=0.01)
    # a larger initial error needs a larger sgn gain (Theta grows with |s(0)|)
    assert gain_check(SCENARIOS["B-1"].replace(e0=(0.07, 0.0))).k_needed > b.k_needed


def test_parameters_too_large_for_a_design_are_a_usage_error_not_a_crash():
    from smc_mujoco.servo.params import NOMINAL
    from smc_mujoco.servo.scenario import SCENARIOS
    from smc_mujoco.theory.design import gain_check

    # found by the property test: h overflows to inf (or inf - inf = nan) for parameters near 1e308
    for changes in ({"J": 1e307}, {"J": 1.0, "Fs": 1.5e308}):
        with pytest.raises(UsageError, match="not finite"):
            design_case("A", box=UncertaintyBox(nominal=NOMINAL.replace(**changes)))
        check = gain_check(SCENARIOS["A-origin"].replace(plant=NOMINAL.replace(**changes)))
        assert check is not None and not check.ok and math.isinf(check.k_needed)


def test_paper_gamma_is_the_rounded_appendix_a_gamma():
    from smc_mujoco.theory.design import PAPER_GAMMA

    # the paper prints 141 for Eq. 20's 141.07; a smooth law replacing case B's sgn takes it
    assert PAPER_GAMMA == round(design_case("A").gamma) == 141
    assert abs(design_case("A").gamma - PAPER_GAMMA) < 0.1
