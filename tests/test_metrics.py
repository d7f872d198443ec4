from __future__ import annotations

import numpy as np
import pytest

from smc_mujoco.sim.metrics import reaching_time, settling_time, summary, tv_per_time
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
    from smc_mujoco.servo.reference import reference

    t = np.linspace(0.0, 2.0, 2001)
    xd, vd, _ = reference(t)
    e1 = 0.01 * np.exp(-5 * t)  # s = e1' + 25 e1 = 20 e1
    traj = make(t, xd + e1, vd - 5 * e1, np.zeros_like(t))
    np.testing.assert_allclose(traj.s[0], 20 * e1, rtol=1e-9, atol=1e-15)
    # |s| = 0.2 exp(-5 t) <= 0.02 first at t = ln(10) / 5
    assert reaching_time(traj, 0.02)[0] == pytest.approx(np.log(10) / 5, abs=1e-3)
    assert settling_time(traj, 1e-3)[0] == pytest.approx(np.log(10) / 5, abs=1e-3)
    assert np.isnan(reaching_time(traj, 1e-9)[0])


def test_total_variation_and_summary():
    t = np.linspace(0.0, 2.0, 201)
    u = np.where((np.arange(t.size) // 10) % 2 == 0, 1.0, -1.0)  # a square wave switching every 10 samples
    traj = make(t, np.zeros_like(t), np.zeros_like(t), u)
    switches = np.count_nonzero(np.diff(u))
    assert tv_per_time(traj)[0] == pytest.approx(2.0 * switches / 2.0)
    out = summary(traj, delta=0.1)
    assert out["max_abs_u"] == 1.0 and out["tail_from"] == 1.0 and out["reaching_time"] == 0.0
