"""The claim-3 readings study: the variant right-hand sides against the engine, the output rules, the verdict."""

from __future__ import annotations

import math

import numpy as np
import pytest

from smc_mujoco.printed import FIG_E1_MAX, FIG_E2_MAX
from smc_mujoco.servo.scenario import SCENARIOS
from smc_mujoco.sim import engines
from smc_mujoco.studies import variants as V
from smc_mujoco.studies.readings import READINGS, Reading, Run, _design, _read, run_readings, simulate

A = SCENARIOS["A-origin"]
BY_KEY = {r.key: r for r in READINGS}


def test_readings_are_distinct_hypotheses():
    keys = [r.key for r in READINGS]
    assert len(set(keys)) == len(keys) >= 25
    assert keys[0] == "as-built"


def test_as_built_reading_repeats_the_engine_step_for_step():
    run = simulate(BY_KEY["as-built"], A)
    tr = engines.simulate(A, engine="ode")
    assert run.ok and run.t.size == tr.t.size
    np.testing.assert_array_equal(run.e1, tr.e1[0])
    # the trajectory derives e2 = v - v_d from an array evaluation of the reference: one rounding apart
    np.testing.assert_allclose(run.e2, tr.e2[0], rtol=1e-15, atol=1e-18)
    assert float(np.abs(run.e1).max()) == pytest.approx(2.374e-4, abs=5e-8)


def test_held_controller_repeats_the_engine_sampled_controller():
    run = simulate(BY_KEY["hold-5kHz"], A)
    tr = engines.simulate(A.replace(sample_rate=5e3), engine="ode")
    np.testing.assert_allclose(run.e1, tr.e1[0], rtol=1e-15, atol=1e-18)  # e1 derived as above
    np.testing.assert_array_equal(run.u, tr.u[0])
    assert float(np.abs(run.e1).max()) == float(tr.stats["max_abs_e1"][0])


def test_printed_reference_is_consistent_and_has_the_printed_sign():
    t = np.linspace(0.0, 1.0, 2001)
    xd, vd, ad = (np.array(c) for c in zip(*(V.printed_reference(x) for x in t), strict=True))
    printed = 10 * np.pi * np.cos(10 * np.pi * t) * np.sin(2 * np.pi * t) - 2 * np.pi * np.sin(10 * np.pi * t) * np.cos(
        2 * np.pi * t
    )
    np.testing.assert_allclose(ad, printed, atol=1e-12, rtol=0)
    dt = t[1] - t[0]
    np.testing.assert_allclose(np.gradient(vd, dt)[1:-1], ad[1:-1], atol=2e-3, rtol=0)
    np.testing.assert_allclose(np.gradient(xd, dt)[1:-1], vd[1:-1], atol=1e-4, rtol=0)
    assert xd[0] == 0.0 and vd[0] == 0.0
    # the error-equation reading keeps v_d and flips only a_d's second term
    for x in (0.013, 0.41, 0.77):
        _, vd_e, ad_e = V._ref(V.RF_PRINTED_ERR, x)
        assert vd_e == pytest.approx(math.sin(10 * math.pi * x) * math.sin(2 * math.pi * x), abs=1e-15)
        want = 10 * math.pi * math.cos(10 * math.pi * x) * math.sin(2 * math.pi * x) - 2 * math.pi * math.sin(
            10 * math.pi * x
        ) * math.cos(2 * math.pi * x)
        assert ad_e == pytest.approx(want, abs=1e-12)


def test_friction_variants_at_one_velocity():
    Fs, Fc, vs, sig, v = 2.19, 16.69, 0.01, 0.65, 0.004
    w2, w1 = math.exp(-((v / vs) ** 2)), math.exp(-v / vs)
    eq27 = Fs * w2 + Fc * (1 - w2) + sig * v
    assert V._friction(V.FR_EQ27, v, Fs, Fc, vs, sig) == pytest.approx(eq27, rel=1e-15)
    assert V._friction(V.FR_NEG, -v, Fs, Fc, vs, sig) == pytest.approx(eq27, rel=1e-15)
    assert V._friction(V.FR_ADD, v, Fs, Fc, vs, sig) == pytest.approx(Fc + Fs * w2 + sig * v, rel=1e-15)
    assert V._friction(V.FR_ABS, v, Fs, Fc, vs, sig) == pytest.approx(Fs * w1 + Fc * (1 - w1) + sig * v, rel=1e-15)
    for form in (V.FR_EQ27, V.FR_ADD, V.FR_ABS):
        assert V._friction(form, 0.0, Fs, Fc, vs, sig) == 0.0


def test_dopri45_agrees_with_scipy_rk45_at_the_same_tolerances():
    from scipy.integrate import solve_ivp

    flags = np.array([V.FR_EQ27, V.LD_CONST, V.LW_ATAN, V.RF_OWN, 0], dtype=np.int64)
    p = np.array([0.2, 2.19, 16.69, 0.1, 0.65, 2.0, 42.0, 141.0, 25.0])  # vs = 0.1: a smoother friction
    t, e1, _, _, ok = V.dopri45(flags, p, np.zeros(2), 0.3, 1e-3, 1e-6, 100000)
    ref = solve_ivp(lambda tt, y: V._f(flags, p, y, tt), (0.0, 0.3), [0.0, 0.0], method="RK45", rtol=1e-3, atol=1e-6)
    xd = np.array([V.reference(x)[0] for x in ref.t])
    assert ok and t[-1] == pytest.approx(0.3, abs=1e-12)
    assert abs(t.size - ref.t.size) <= 0.05 * ref.t.size
    assert float(np.abs(e1).max()) == pytest.approx(float(np.abs(ref.y[0] - xd).max()), rel=0.05)


def test_step_past_the_rk4_bound_chatters_far_above_the_figure():
    """1e-3 s is ~8x RK4's stability bound for this loop; atan's saturation keeps it bounded but chattering."""
    run = simulate(BY_KEY["rk4-1e-3"], A.replace(duration=1.0))
    assert run.ok and float(np.abs(run.e2).max()) > 10 * FIG_E2_MAX


def test_output_rules_on_a_known_signal():
    t = np.linspace(0.0, 2.0, 200001)
    e1 = 1e-4 * np.sin(2 * np.pi * 50 * t) * (t < 1.5)
    e2 = 1e-4 * 2 * np.pi * 50 * np.cos(2 * np.pi * 50 * t) * (t < 1.5)
    run = Run(t, e1, e2, np.zeros_like(t), True)
    base = Reading("x", "x")
    assert _read(run, base) == pytest.approx((1e-4, 1e-4 * 2 * np.pi * 50), rel=1e-6)
    s1, _ = _read(run, Reading("x", "x", output="sampled", sample=1e-2))
    assert s1 < 1e-9  # every 10 ms lands on a zero of a 50 Hz sine
    d1, d2 = _read(run, Reading("x", "x", output="diff", sample=1e-3))
    # the difference's gain 2 sin(w T / 2) / T, at the sample midpoints, where |cos| peaks at cos(pi / 20)
    assert d2 == pytest.approx(1e-4 * 2 * np.sin(np.pi * 50 * 1e-3) / 1e-3 * np.cos(np.pi / 20), rel=1e-6)
    _, f2 = _read(run, Reading("x", "x", output="filtered", sample=1e-3))
    assert f2 == pytest.approx(1e-4 * 2 * np.pi * 50 / math.hypot(1, 2 * np.pi * 50 * 1e-3), rel=2e-3)
    _, tail2 = _read(Run(t, e1, e2 * (1 + (t < 1)), t * 0, True), Reading("x", "x", output="tail"))
    assert tail2 == pytest.approx(1e-4 * 2 * np.pi * 50, rel=1e-6)


def test_design_numbers_under_readings():
    own = _design(BY_KEY["as-built"])
    assert own["A"]["h"] == pytest.approx(32.55, abs=0.005) and own["A"]["survives"]
    assert own["B"]["F_max"] == pytest.approx(22.17, abs=0.005) and own["B"]["survives"]
    swapped = _design(BY_KEY["fs-fc-swapped"])
    assert not swapped["A"]["survives"] and not swapped["B"]["survives"]


def test_study_table_and_verdict():
    st = run_readings()
    assert len(st.rows) == len(READINGS)
    first = st.rows[0]
    assert (first.max_abs_e1, first.max_abs_e2) == (st.engine_max_abs_e1, st.engine_max_abs_e2)
    assert first.max_abs_e1 > FIG_E1_MAX and first.max_abs_e2 > FIG_E2_MAX
    hits = [w for w in st.rows if w.ok and w.e1_under and w.e2_under]
    for w in st.rows:
        assert (w.others is not None) == (w in hits)
    assert next(w for w in st.rows if w.key == "rk4-1e-3").max_abs_e2 > 10 * FIG_E2_MAX
    if hits:
        assert st.verdict.startswith("Claim 3: not reproduced as printed; reproduced by reading")
        for w in hits:
            assert f"'{w.key}'" in st.verdict
    else:
        assert st.verdict == "Claim 3: not reproduced as printed; no reading tried reproduces it."
    md = st.markdown()
    assert md.count("\n| ") == len(READINGS) and st.verdict in md  # one row per reading under the header
    assert st.as_dict()["rows"][0]["key"] == "as-built"
    assert all(line.count("|") == 6 for line in md.splitlines() if line.startswith("|"))  # no stray pipes
