"""Steps and point-to-point moves: kinematics, bounds, both engines, the proofs' enclosures, bad parameters."""

from __future__ import annotations

import math

import numpy as np
import pytest
from flint import arb

from smc_mujoco.errors import UsageError
from smc_mujoco.servo.moves import make_move, make_step, reference_from_params
from smc_mujoco.servo.scenario import SCENARIOS
from smc_mujoco.sim.engines import simulate
from smc_mujoco.sim.reference_flag import parse_reference_flag
from smc_mujoco.theory.enclosures import enclosure_from_record, enclosure_of

#: Rounding of a few float operations on numbers of order 1 (a piece's Horner sum of a few terms).
ROUND = 1e-14

TRAP = make_move(0.5, 2.0, 20.0, dwell=0.5)
SCURVE = make_move(0.5, 2.0, 20.0, profile="s-curve", jerk=400.0, dwell=0.2, repeat=2, back_and_forth=True)


def _limits(ref, t: float, eps: float = 1e-9):
    """(x, v, a) just left and just right of t."""
    return ref.evaluate(np.array([t - eps, t + eps]))


def test_a_trapezoid_has_its_textbook_values_at_the_phase_boundaries():
    # dwell 0.5 s; accelerate 0.1 s (v_max / a_max) over 0.1 rad (v^2 / 2a); cruise 0.15 s; decelerate 0.1 s
    np.testing.assert_allclose(TRAP.knots, [0.0, 0.5, 0.6, 0.75, 0.85, 1.35], atol=ROUND, rtol=0)
    x, v, a = TRAP.evaluate(np.array([0.5, 0.6, 0.75, 0.85, 5.0]))
    np.testing.assert_allclose(x, [0.0, 0.1, 0.4, 0.5, 0.5], atol=ROUND, rtol=0)
    np.testing.assert_allclose(v, [0.0, 2.0, 2.0, 0.0, 0.0], atol=ROUND, rtol=0)
    np.testing.assert_allclose(a, [20.0, 0.0, -20.0, 0.0, 0.0], atol=ROUND, rtol=0)
    assert TRAP.bounds() == (2.0, 20.0)
    (m,) = TRAP.moves()
    assert (m.start, m.end, m.x_from, m.x_to, m.hold_until) == (0.5, pytest.approx(0.85, abs=ROUND), 0.0, 0.5, math.inf)


def test_a_short_move_is_a_triangle_whose_peak_is_sqrt_of_distance_times_a_max():
    ref = make_move(0.1, 2.0, 20.0)
    vp = math.sqrt(0.1 * 20.0)  # below v_max = 2: it never cruises
    assert ref.bounds() == (pytest.approx(vp, rel=ROUND), 20.0)
    x, v, _ = ref.evaluate(np.array([vp / 20.0, 2 * vp / 20.0]))
    np.testing.assert_allclose([x[0], v[0], x[1], v[1]], [0.05, vp, 0.1, 0.0], atol=ROUND, rtol=0)


@pytest.mark.parametrize("ref", [TRAP, SCURVE, make_step(0.2, 0.1, 0.05)], ids=["trapezoid", "s-curve", "step"])
def test_x_d_and_v_d_are_continuous_and_the_bounds_are_the_maxima(ref):
    for t in ref.knots[1:-1]:
        x, v, _ = _limits(ref, t)
        # across a knot within 1e-9 s: x_d moves by at most v_max 2e-9, v_d by a_max 2e-9 (+ rounding)
        vmax, amax = ref.bounds()
        assert abs(x[1] - x[0]) <= vmax * 2e-9 + ROUND
        assert abs(v[1] - v[0]) <= amax * 2e-9 + ROUND
    t = np.linspace(0.0, ref.end, 400_001)
    _, v, a = ref.evaluate(t)
    vmax, amax = ref.bounds()
    # the sampled maxima reach the bounds to the grid's resolution: |v_d| to a_max dt, |a_d| to jerk dt (0 on a flat)
    dt = t[1] - t[0]
    assert np.abs(v).max() <= vmax * (1 + ROUND) and np.abs(v).max() >= vmax - amax * dt
    assert np.abs(a).max() <= amax * (1 + ROUND) and np.abs(a).max() >= amax * (1 - 1e-3)


def test_an_s_curve_is_c2_and_goes_back_and_forth():
    for t in SCURVE.knots[1:-1]:
        _, _, a = _limits(SCURVE, t)
        assert abs(a[1] - a[0]) <= 400.0 * 2e-9 + ROUND  # a_d ramps at the jerk limit: no jump
    moves = SCURVE.moves()
    assert [m.distance for m in moves] == [0.5, -0.5, 0.5, -0.5]
    x, v, _ = SCURVE.evaluate(np.array([SCURVE.end, SCURVE.end + 10.0]))
    np.testing.assert_allclose(x, [0.0, 0.0], atol=1e-12, rtol=0)  # back at the start after two pairs
    assert [m.hold_until for m in moves[:-1]] == [m.start for m in moves[1:]] and moves[-1].hold_until == math.inf


def test_an_s_curve_too_short_for_a_max_peaks_below_it():
    ref = make_move(0.01, 2.0, 20.0, profile="s-curve", jerk=400.0)
    # a_max is not reached: distance = v (v / a + a / j) with a = sqrt(v j) gives v = (D^2 j / 4)^(1/3)
    vp = (0.01**2 * 400.0 / 4) ** (1 / 3)
    vmax, amax = ref.bounds()
    assert vmax == pytest.approx(vp, rel=1e-12) and amax == pytest.approx(math.sqrt(vp * 400.0), rel=1e-12)
    x, _, _ = ref.evaluate(np.array([ref.moves()[0].end]))
    assert x[0] == pytest.approx(0.01, abs=1e-12)


def test_a_smooth_step_has_the_quintics_bounds_and_an_ideal_step_jumps():
    A, T = 0.2, 0.05
    ref = make_step(A, 0.1, T)
    assert ref.bounds() == (pytest.approx(15 * A / (8 * T), rel=ROUND), pytest.approx(10 * A / (math.sqrt(3) * T * T),
                                                                                    rel=ROUND))  # fmt: skip
    x, v, a = ref.evaluate(np.array([0.1, 0.1 + T / 2, 0.1 + T]))
    np.testing.assert_allclose(x, [0.0, A / 2, A], atol=ROUND, rtol=0)
    np.testing.assert_allclose(v[[0, 2]], [0.0, 0.0], atol=1e-12, rtol=0)
    jump = make_step(A, 0.1)
    x, v, _ = jump.evaluate(np.array([0.1 - 1e-12, 0.1]))
    assert list(x) == [0.0, A] and list(v) == [0.0, 0.0] and jump.bounds() == (0.0, 0.0)


def test_the_enclosures_contain_sampled_values_and_round_trip():
    rng = np.random.default_rng(0)
    for ref in (TRAP, SCURVE, make_step(0.2, 0.1, 0.05)):
        enc = enclosure_of(ref)
        assert enc.domain == (0.0, ref.end) and enc.knots == tuple(ref.knots)
        for lo, hi in enc.cuts(64)[::3]:
            ball = arb(lo).union(arb(hi))
            vb, ab, _ = enc.balls(ball)
            t = rng.uniform(lo, hi, 16)
            _, v, a = ref.evaluate(t)
            assert all(vb.contains(float(x)) for x in v) and all(ab.contains(float(x)) for x in a)
        vu, au = enc.bounds_upper()
        assert vu >= ref.bounds()[0] and au >= ref.bounds()[1]
        assert enclosure_from_record(enc.record(), base=None).source == ref  # type: ignore[arg-type]


def test_an_ideal_step_is_not_covered_by_the_proofs():
    from smc_mujoco.theory.certify import certify

    with pytest.raises(UsageError, match=r"ideal step \(rise = 0\).*not cover"):
        enclosure_of(make_step(0.01, 0.2))
    sc = SCENARIOS["A-origin"].replace(reference=make_step(0.01, 0.2), duration=1.0)
    cert = certify(sc, budget=8)
    assert {p.verdict for p in cert.sets} == {"not covered"}
    assert all("ideal step" in p.reason for p in cert.sets)


def test_both_engines_run_a_move_to_rounding():
    sc = SCENARIOS["A-origin"].replace(reference=make_move(0.2, 1.0, 10.0, dwell=0.1), duration=0.6)
    a, b = simulate(sc, engine="ode"), simulate(sc, engine="mujoco")
    np.testing.assert_array_equal(b.xd, a.xd)  # both read the same table
    # the tolerances of the sine's cross-engine test: classical RK4 of the same ODE, the same reference bits
    np.testing.assert_allclose(b.e1, a.e1, atol=1e-14, rtol=0)
    np.testing.assert_allclose(b.e2, a.e2, atol=1e-12, rtol=0)
    xd, _, _ = sc.reference.evaluate(a.t)
    np.testing.assert_array_equal(a.xd, xd)
    assert float(np.abs(a.e1).max()) < 1e-3  # the paper's gain tracks a 1 rad/s, 10 rad/s^2 move within 1 mrad


@pytest.mark.parametrize(
    ("kind", "params", "needle"),
    [
        ("move", {"distance": 0.5, "v_max": 0.0, "a_max": 20.0},
         "v_max=0.0 is not allowed for kind='move'; allowed: a finite number > 0"),
        ("move", {"distance": 0.0, "v_max": 2.0, "a_max": 20.0},
         "distance=0.0 is not allowed for kind='move'; allowed: a finite number != 0"),
        ("move", {"distance": 0.5, "v_max": 2.0, "a_max": math.inf}, "a_max=inf is not allowed"),
        ("move", {"distance": 0.5, "v_max": 2.0, "a_max": 20.0, "jerk": 5.0},
         "jerk=5.0 applies to profile='s-curve' only"),
        ("move", {"distance": 0.5, "v_max": 2.0, "a_max": 20.0, "profile": "s-curve"}, "jerk=None is not allowed"),
        ("move", {"distance": 0.5, "v_max": 2.0, "a_max": 20.0, "profile": "sine"}, "profile='sine' is not allowed"),
        ("move", {"distance": 0.5, "v_max": 2.0, "a_max": 20.0, "repeat": 0}, "repeat=0 is not allowed"),
        ("move", {"distance": 0.5, "v_max": 2.0, "a_max": 20.0, "repeat": 6000, "back_and_forth": True},
         "makes 12000 moves; allowed: at most 10000"),
        ("move", {"distance": 0.5, "v_max": 2.0, "a_max": 20.0, "dwell": -1.0}, "dwell=-1.0 is not allowed"),
        ("move", {"distance": 0.5, "v_max": 2.0}, "kind='move' needs distance, v_max, a_max; a_max is not given"),
        ("move", {"distance": 0.5, "v_max": 2.0, "a_max": 1.0, "t_step": 1.0}, "t_step does not apply to kind='move'"),
        ("step", {"amplitude": 0.1, "t_step": -0.5}, "t_step=-0.5 is not allowed for kind='step'; allowed: a finite"),
        ("step", {"amplitude": 0.1, "rise": "fast"}, "rise='fast' is not allowed"),
        ("ramp", {}, "kind='ramp' is not a servo reference; allowed: step, move"),
    ],
)  # fmt: skip
def test_bad_parameters_are_refused_with_the_key_and_what_is_allowed(kind, params, needle):
    with pytest.raises(UsageError, match=re_escape(needle)):
        reference_from_params(kind, params)


def re_escape(text: str) -> str:
    import re

    return re.escape(text)


def test_the_flag_reads_numbers_words_and_booleans():
    flag = "move:distance=0.5, v_max=2,a_max=20,profile=s-curve,jerk=400,back_and_forth=true"
    kind, params = parse_reference_flag(flag)
    assert kind == "move" and params == {"distance": 0.5, "v_max": 2, "a_max": 20, "profile": "s-curve", "jerk": 400,
                                         "back_and_forth": True}  # fmt: skip
    assert parse_reference_flag("paper") == ("paper", {})
    with pytest.raises(UsageError, match=r"'v_max' is not KEY=VALUE"):
        parse_reference_flag("move:distance=0.5,v_max")
    with pytest.raises(UsageError, match=r"distance is given twice"):
        parse_reference_flag("move:distance=0.5,distance=1")


MOVE_TOML = """
[reference]
kind = "move"
distance = -0.25
v_max = 1.0
a_max = 8.0
profile = "s-curve"
jerk = 200.0
dwell = 0.1
repeat = 2
[metrics]
overshoot_max = 0.0
settling_time_max = 0.1
"""


def test_a_move_file_round_trips_and_the_template_shows_every_new_key():
    from smc_mujoco.sim.experiment import parse_experiment, template
    from smc_mujoco.sim.experiment_writer import experiment_to_toml

    exp = parse_experiment(MOVE_TOML, source="move.toml")
    assert exp.signal == make_move(-0.25, 1.0, 8.0, profile="s-curve", jerk=200.0, dwell=0.1, repeat=2)
    assert exp.metrics.as_dict() == {"settling_time_max": 0.1, "overshoot_max": 0.0}
    assert exp.scenario.reference_bounds == exp.signal.bounds()  # the design takes the move's own bounds
    text = experiment_to_toml(exp)
    back = parse_experiment(text, source="move.toml")
    assert back == exp and experiment_to_toml(back) == text
    init = template()
    assert '"step" | "move"' in init
    for key in ("t_step", "rise", "distance", "v_max", "a_max", "profile", "jerk", "dwell", "repeat",
                "back_and_forth", "rise_time_max", "settling_time_max", "overshoot_max", "dwell_error_max"):
        assert f"\n# {key} = " in init, key  # an example, commented out, in the paper's template


def test_the_proofs_cover_a_trapezoid_phase_by_phase():
    from smc_mujoco.theory.certify import certify

    sc = SCENARIOS["A-origin"].replace(reference=TRAP, duration=2.0)
    cert = certify(sc, budget=64)
    assert cert.ref.kind == "move" and cert.ref.domain == (0.0, TRAP.end)
    # k = 42 against h of this move's bounds (2 rad/s, 20 rad/s^2): check's ledger of the same design proves both
    assert {s.exact.name: s.verdict for s in cert.sets} == {"Gamma": "proved", "Delta": "proved"}
