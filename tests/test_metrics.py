from __future__ import annotations

import numpy as np
import pytest

from smc_mujoco.errors import UsageError
from smc_mujoco.servo.reference import reference
from smc_mujoco.sim.metrics import reaching_time, settling_time, summary
from smc_mujoco.sim.trajectory import Trajectory, stats_from_samples


def make(t, x, v, u, lam=25.0):
    x, v, u = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (x, v, u))
    probe = Trajectory(t=t, x=x, v=v, u=u, friction=0 * x, lam=np.array([lam]), stats={}, names=("probe",),
                       engine="ode", friction_mode="callback", dt=float(t[1] - t[0]), stride=1, steps=t.size - 1,
                       tail_from=1.0)  # fmt: skip
    stats = stats_from_samples(t, probe.e1, probe.e2, probe.s, u, tail_from=1.0)
    return Trajectory(t=t, x=x, v=v, u=u, friction=0 * x, lam=np.array([lam]), stats=stats, names=("probe",),
                      engine="ode", friction_mode="callback", dt=float(t[1] - t[0]), stride=1, steps=t.size - 1,
                      tail_from=1.0)  # fmt: skip


def test_reaching_and_settling_times_on_a_known_signal():
    t = np.linspace(0.0, 2.0, 2001)
    xd, vd, _ = reference(t)
    e1 = 0.01 * np.exp(-5 * t)  # s = e1' + 25 e1 = 20 e1
    traj = make(t, xd + e1, vd - 5 * e1, np.zeros_like(t))
    np.testing.assert_allclose(traj.s[0], 20 * e1, rtol=1e-9, atol=1e-15)
    # |s| = 0.2 exp(-5 t) <= 0.02 first at t = ln(10) / 5
    assert reaching_time(traj, 0.02)[0] == pytest.approx(np.log(10) / 5, abs=1e-3)
    assert settling_time(traj, 1e-3)[0] == pytest.approx(np.log(10) / 5, abs=1e-3)
    assert np.isnan(reaching_time(traj, 1e-9)[0])


def test_settling_time_measures_the_signal_it_is_given():
    t = np.linspace(0.0, 2.0, 2001)
    xd, vd, _ = reference(t)
    e1 = 0.01 * np.exp(-5 * t)  # e2 = -5 e1 = -0.05 exp(-5 t), s = 20 e1
    traj = make(t, xd + e1, vd - 5 * e1, np.zeros_like(t))
    # |e2| <= 5e-3 from ln(10)/5 on; |s| <= 2e-3 from ln(100)/5 on (first sample after the last one outside)
    t2 = settling_time(traj, 5e-3, "e2")[0]
    assert np.log(10) / 5 <= t2 <= np.log(10) / 5 + 1e-3
    ts = settling_time(traj, 2e-3, "s")[0]
    assert np.log(100) / 5 <= ts <= np.log(100) / 5 + 1e-3
    assert settling_time(traj, 1.0, "e2")[0] == 0.0  # never outside: t[0]
    assert np.isnan(settling_time(traj, 1e-6, "e2")[0])  # still outside at the end
    with pytest.raises(UsageError, match="signal='x' is not known; allowed: e1, e2, s"):
        settling_time(traj, 1e-3, "x")


def test_summary_reads_the_statistics_of_a_known_signal():
    t = np.linspace(0.0, 2.0, 201)  # 0.01 s samples
    xd, vd, _ = reference(t)
    w, a = 2 * np.pi, 0.002
    e1 = a * np.sin(w * t)
    e2 = a * w * np.cos(w * t)
    u = np.where((np.arange(t.size) // 10) % 2 == 0, 1.0, -1.0)  # a square wave switching every 10 samples
    traj = make(t, xd + e1, vd + e2, u)
    out = summary(traj, delta=0.005)
    # 20 switches of 2 N m over 2 s
    assert out["tv_u_per_s"] == 20.0 and out["duration"] == 2.0 and out["steps"] == 200
    # max |e1| = a at t = 0.25 s (and 1.25 s in the tail); max |e2| = a w at t = 0
    assert out["max_abs_e1"] == pytest.approx(a, rel=1e-12)
    assert out["tail_max_abs_e1"] == pytest.approx(a, rel=1e-12)
    assert out["max_abs_e2"] == pytest.approx(a * w, rel=1e-12)
    # s = e2 + 25 e1 = A sin(w t + phi); |s| first falls to delta after its first peak, near
    # w t + phi = pi - asin(delta / A); the samples are 0.01 s apart
    A, phi = a * np.hypot(w, 25.0), np.arctan2(w, 25.0)
    assert out["max_abs_s"] == pytest.approx(A, rel=2e-3)
    t_reach = (np.pi - np.arcsin(0.005 / A) - phi) / w
    assert out["reaching_time"] == pytest.approx(t_reach, abs=0.01)
