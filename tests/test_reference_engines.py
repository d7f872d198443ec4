"""A scenario's own reference in both engines, the design and the sets."""

from __future__ import annotations

import math

import numpy as np
import pytest

from smc_mujoco.errors import UsageError
from smc_mujoco.servo.references import PaperReference, ProfileReference, SineReference
from smc_mujoco.servo.scenario import SCENARIOS
from smc_mujoco.sim.engines import simulate
from smc_mujoco.theory.design import design_case, gain_check, servo_h
from smc_mujoco.theory.sets import case_sets

SINE = SineReference(amplitude=0.05, frequency=2.0, offset=0.01)


@pytest.fixture(scope="module")
def sine_runs():
    sc = SCENARIOS["A-edge-neg"].replace(reference=SINE, duration=0.6)
    python = simulate(sc, engine="mujoco", callbacks="python")
    return sc, simulate(sc, engine="ode"), simulate(sc, engine="mujoco"), python


def test_both_engines_track_a_sine_to_rounding(sine_runs):
    _, a, b, c = sine_runs
    # the same tolerances as the Eq. 29 cross-model test: classical RK4 of the same ODE, the same reference bits
    np.testing.assert_array_equal(b.xd, a.xd)
    np.testing.assert_array_equal(b.vd, a.vd)
    np.testing.assert_allclose(b.e1, a.e1, atol=1e-14, rtol=0)
    np.testing.assert_allclose(b.e2, a.e2, atol=1e-12, rtol=0)
    np.testing.assert_allclose(b.u, a.u, atol=1e-9, rtol=0)
    for field in ("x", "v", "u", "friction"):  # Python callbacks and cfuncs: the same kernels, the same bits
        np.testing.assert_array_equal(getattr(c, field), getattr(b, field))


def test_the_trajectory_carries_the_sines_own_reference(sine_runs):
    sc, a, _, _ = sine_runs
    xd, vd, _ = SINE.evaluate(a.t)
    np.testing.assert_allclose(a.xd, xd, atol=1e-15, rtol=0)
    np.testing.assert_allclose(a.vd, vd, atol=1e-13, rtol=0)
    w = 2 * math.pi * 2.0
    # a sine does not start at rest: x(0) = e1(0) + offset, v(0) = e2(0) + w A
    assert sc.x0 == (sc.e0[0] + 0.01, sc.e0[1] + w * 0.05)
    assert (a.x[0, 0], a.v[0, 0]) == sc.x0
    assert a.e1[0, 0] == pytest.approx(sc.e0[0], abs=1e-18) and a.e2[0, 0] == pytest.approx(sc.e0[1], abs=1e-15)
    assert np.max(np.abs(a.e1[0, a.t > 0.3])) < math.pi / 3600  # tracked inside e_per, as Eq. 29 is


def test_mujocos_stage_times_lie_on_the_half_step_grid():
    """The table lookup in the callbacks is exact only if every RK4 stage time is j h / 2 to rounding."""
    import mujoco

    from smc_mujoco.sim.mujoco.callbacks import CallbackGuard
    from smc_mujoco.sim.mujoco.model import build_model, load_servo_spec

    h = 1.0 / 3000.0
    times: list[float] = []
    with CallbackGuard() as guard:
        model = build_model(load_servo_spec(None, compiler=guard.compile), [SCENARIOS["A-origin"]],
                            friction="callback", dt=h, compiler=guard.compile)  # fmt: skip
        data = mujoco.MjData(model)
        guard.install(model, passive=None, control=lambda m, d: times.append(d.time))
        for n in range(2000):
            data.time = n * h
            mujoco.mj_forward(model, data)
            mujoco.mj_RungeKutta(model, data, 4)
            guard.raise_pending()
    j = np.asarray(times) * (2.0 / h)
    assert len(times) == 2000 * 4  # mj_forward: stage 1; mj_RungeKutta: stages 2, 3, 4
    assert np.max(np.abs(j - np.rint(j))) < 1e-6  # far from the 0.5 at which the row would be misread
    assert set(np.diff(np.rint(j[:8])).astype(int)) <= {0, 1}


def test_a_batch_tracks_one_reference():
    a = SCENARIOS["A-origin"].replace(reference=SINE, duration=0.01)
    with pytest.raises(UsageError, match="a batch mixes references"):
        simulate([a, SCENARIOS["A-origin"].replace(duration=0.01)])


def test_a_profile_that_ends_before_the_horizon_is_refused():
    t = np.linspace(0.0, 0.5, 11)
    prof = ProfileReference(t, 0.1 * t * t)
    sc = SCENARIOS["A-origin"].replace(reference=prof, duration=1.0)
    with pytest.raises(UsageError, match="0.5"):
        simulate(sc, duration=1.0)
    ok = simulate(sc, duration=0.4)
    np.testing.assert_allclose(ok.xd, 0.1 * ok.t**2, atol=1e-15, rtol=0)


def test_the_papers_reference_keeps_the_papers_numbers():
    for name, sc in SCENARIOS.items():
        assert sc.reference == PaperReference() and sc.x0 == sc.e0, name
    check = gain_check(SCENARIOS["A-origin"])
    assert check.h == design_case("A").h and design_case("A").k == 42.0
    assert case_sets(SCENARIOS["B-1"]).design.k == 45.0 and case_sets(SCENARIOS["C-1"]).design.k == 57.0


def test_the_design_and_the_sets_use_the_references_own_bounds():
    sc = SCENARIOS["A-origin"].replace(reference=SINE)
    w = 2 * math.pi * 2.0
    want = servo_h(sc.box, lam=25.0, e2_max=2 * 25.0 * math.pi / 3600, vd_max=w * 0.05, ad_max=w * w * 0.05).h
    assert gain_check(sc).h == want and case_sets(sc).design.h == want
    assert want < design_case("A").h  # this sine asks less than Eq. 29's 12 pi rad/s^2
    assert gain_check(sc).k_needed < gain_check(SCENARIOS["A-origin"]).k_needed
