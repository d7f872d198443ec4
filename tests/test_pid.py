"""The PID baseline: its tuning rule, its RK4 kernel against the exact linear solution, and its anti-windup."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm

from smc_mujoco.errors import UsageError
from smc_mujoco.servo.params import ServoParams
from smc_mujoco.servo.pid import closed_loop_poles, tune_pid
from smc_mujoco.servo.references import SineReference
from smc_mujoco.servo.scenario import Scenario
from smc_mujoco.sim.baseline import simulate_pid

#: A frictionless plant without load: J v' = u - sigma v, the linear plant the rule is made for.
LINEAR = ServoParams(J=0.2, Fs=0.0, Fc=0.0, sigma=0.65, TL=0.0)
#: x_d = 0: the error is the state.
STILL = SineReference(amplitude=0.0, frequency=1.0)


def _scenario(plant: ServoParams = LINEAR, e0=(0.01, 0.0), u_max: float = math.inf, duration: float = 1.0):
    # the sliding-mode law's k and gamma only enter choose_dt's step check; the PID ignores them
    return Scenario(name="pid", case="", law="atan", k=5.0, gamma=10.0, e0=e0, plant=plant, duration=duration,
                    u_max=u_max, reference=STILL)  # fmt: skip


@pytest.mark.parametrize(("J", "sigma", "omega"), [(0.2, 0.65, 25.0), (0.5, 2.0, 7.0), (1e-3, 0.0, 300.0)])
def test_the_rule_places_a_triple_pole_at_minus_omega(J, sigma, omega):
    g = tune_pid(J, sigma, omega)
    # J s^3 + (sigma + Kd) s^2 + Kp s + Ki must be J (s + omega)^3: coefficients to rounding
    assert np.allclose([J, sigma + g.kd, g.kp, g.ki], J * np.poly([-omega] * 3), rtol=1e-12, atol=0)
    poles = closed_loop_poles(g, J, sigma)
    # a triple root is found to about eps^(1/3) ~ 6e-6 of its size; 1e-4 leaves room for that conditioning
    assert np.all(np.abs(poles + omega) <= 1e-4 * omega)
    assert (g.omega, g.J, g.sigma) == (omega, J, sigma)


@pytest.mark.parametrize("omega", [0.0, -3.0, math.inf, math.nan])
def test_the_rule_refuses_a_bandwidth_that_is_not_positive(omega):
    with pytest.raises(UsageError, match=r"baseline bandwidth .* must be a positive finite number of rad/s"):
        tune_pid(0.2, 0.65, omega)


def _exact(g, t: np.ndarray, e0: tuple[float, float]) -> np.ndarray:
    """(len(t), 3) the linear closed loop's (e1, e2, z) from expm, z(0) = 0."""
    J, s = LINEAR.J, LINEAR.sigma
    A = np.array([[0.0, 1.0, 0.0], [-g.kp / J, -(s + g.kd) / J, -g.ki / J], [1.0, 0.0, 0.0]])
    return np.array([expm(A * ti) @ np.array([e0[0], e0[1], 0.0]) for ti in t])


def test_the_kernel_is_the_linear_closed_loop_to_rk4_error():
    g = tune_pid(LINEAR.J, LINEAR.sigma, 25.0)
    errs = []
    for h in (1e-3, 5e-4):
        r = simulate_pid(_scenario(e0=(0.01, 0.2)), g, dt=h)
        X = _exact(g, r.traj.t, (0.01, 0.2))
        err = float(np.abs(r.traj.e1[0] - X[:, 0]).max())
        # RK4's local error is about (omega h)^5 / 5! of the state per step; over n = 1 / h steps, with |e(0)|
        # <= 0.01 + 0.2 / omega: the bound below (measured 3.0e-10 at h = 1e-3, 4.9x under it; 1.8e-11 at h / 2)
        assert err <= (1.0 / h) * (25.0 * h) ** 5 / 120 * (0.01 + 0.2 / 25.0)
        assert np.abs(r.z[0] - X[:, 2]).max() <= err  # z = int e1 is smoother than e1
        u = -(g.kp * X[:, 0] + g.ki * X[:, 2] + g.kd * X[:, 1])
        assert np.abs(r.traj.u[0] - u).max() <= g.kp * err + g.kd * 1e3 * err  # u's error: e1's and e2's
        errs.append(err)
    assert 12.0 < errs[0] / errs[1] < 20.0  # fourth order: halving h divides the error by about 16


def test_a_batch_row_is_the_plant_alone():
    g = tune_pid(0.2, 0.65, 25.0)
    rows = [_scenario(ServoParams(), e0=(0.01, 0.0)), _scenario(ServoParams(J=0.24, TL=-1.0), e0=(0.0, 0.3))]
    both = simulate_pid(rows, g, dt=1e-4, duration=0.3)
    alone = simulate_pid(rows[1], g, dt=1e-4, duration=0.3)
    assert np.array_equal(both.traj.x[1], alone.traj.x[0])
    assert both.traj.stats["max_abs_e1"][1] == alone.traj.stats["max_abs_e1"][0]


def test_anti_windup_holds_the_integrator_while_the_limit_clips_and_cuts_the_overshoot():
    g = tune_pid(LINEAR.J, LINEAR.sigma, 25.0)
    sc = _scenario(e0=(0.05, 0.0), u_max=2.0, duration=2.0)  # Kp e1(0) = 18.75 N m, far beyond u_max = 2 N m
    aw = simulate_pid(sc, g, dt=1e-3, anti_windup=True)
    wind = simulate_pid(sc, g, dt=1e-3, anti_windup=False)
    u, z = aw.traj.u[0], aw.z[0]
    clipped = np.flatnonzero(np.abs(u) < 2.0)[0]  # the first sample the limit no longer clips
    assert clipped > 10  # the run starts saturated for a while
    assert np.all(z[:clipped] == 0.0)  # e1 > 0 pushes u further below -u_max: z stays at its start
    assert np.all(wind.z[1:clipped] > 0.0)  # without the clamp it winds up
    over_aw, over_wind = -aw.traj.e1[0].min(), -wind.traj.e1[0].min()  # overshoot below x_d = 0
    assert over_aw < 0.5 * over_wind  # measured 0.0054 against 0.0297 rad
    assert np.abs(aw.traj.u).max() <= 2.0 and np.abs(wind.traj.u).max() <= 2.0


def test_anti_windup_changes_nothing_while_the_limit_does_not_clip():
    g = tune_pid(LINEAR.J, LINEAR.sigma, 25.0)
    sc = _scenario(e0=(0.01, 0.0), u_max=100.0)  # |u| <= Kp 0.01 + ... ~ 4 N m: never clipped
    a, b = simulate_pid(sc, g, dt=1e-3), simulate_pid(sc, g, dt=1e-3, anti_windup=False)
    assert np.abs(a.traj.u).max() < 100.0
    assert np.array_equal(a.traj.x, b.traj.x) and np.array_equal(a.z, b.z)


def test_a_sampled_pid_holds_u_between_samples():
    g = tune_pid(0.2, 0.65, 25.0)
    sc = _scenario(ServoParams(), e0=(0.01, 0.0)).replace(sample_rate=1000.0)
    r = simulate_pid(sc, g, dt=1e-4, duration=0.2)
    u = r.traj.u[0]
    steps = round(1e-3 / r.traj.dt)
    held = u[:-1].reshape(-1, steps)  # steps 0..9 hold the sample taken at step 0, 10..19 the next one, ...
    assert np.all(held == held[:, :1])
    assert np.unique(held[:, 0]).size > 10  # and the samples do change
