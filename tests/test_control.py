from __future__ import annotations

import math

import numpy as np
import pytest

from smc_mujoco.servo.control import ATAN, LAWS, SAT, SGN, TANH, loop_gain, smc_control


@pytest.mark.parametrize("law", [SGN, ATAN, SAT, TANH])
def test_laws_are_odd_bounded_and_oppose_s(law):
    s = np.linspace(-1, 1, 2001)
    u = smc_control(s, law, 42.0, 141.0, np.inf)
    np.testing.assert_array_equal(u, -smc_control(-s, law, 42.0, 141.0, np.inf))
    assert np.abs(u).max() <= 42.0
    assert (u[s > 0] < 0).all() and (u[s < 0] > 0).all()
    assert smc_control(0.0, law, 42.0, 141.0, np.inf) == 0.0


def test_atan_is_eq14_and_tends_to_sgn():
    s = 0.003
    assert smc_control(s, ATAN, 42.0, 141.0, np.inf) == pytest.approx(-(84 / math.pi) * math.atan(141 * s), rel=1e-15)
    assert smc_control(s, ATAN, 42.0, 1e9, np.inf) == pytest.approx(-42.0, rel=1e-6)
    assert smc_control(s, SAT, 42.0, 100.0, np.inf) == pytest.approx(-42.0 * 0.3, rel=1e-15)


def test_actuator_limit_clips():
    u = smc_control(np.array([-1.0, -1e-3, 1e-3, 1.0]), SGN, 45.0, 0.0, 30.0)
    np.testing.assert_array_equal(u, [30.0, 30.0, -30.0, -30.0])


@pytest.mark.parametrize("name", ["atan", "sat", "tanh"])
def test_loop_gain_is_the_slope_at_zero(name):
    law = LAWS[name]
    k, gamma, J = 42.0, 141.0, 0.16
    ds = 1e-9
    slope = -(smc_control(ds, law, k, gamma, np.inf) - smc_control(-ds, law, k, gamma, np.inf)) / (2 * ds) / J
    assert loop_gain(law, k, gamma, J) == pytest.approx(slope, rel=1e-6)
    assert math.isinf(loop_gain(SGN, k, gamma, J))
