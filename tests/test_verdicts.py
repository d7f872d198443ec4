"""Verdicts of simulated trajectories against the sets: staying, leaving, entering, starts on a face."""

from __future__ import annotations

import math

import pytest

from smc_mujoco.servo.scenario import SCENARIOS
from smc_mujoco.sim import ode
from smc_mujoco.sim.verdicts import first_exit, set_fields
from smc_mujoco.theory.sets import EXIT_TOL, delta_set

LAM = 25.0
E_PER = math.pi / 3600
DELTA = math.pi / 144


@pytest.fixture(scope="module")
def paper_runs():
    """All seven paper scenarios, 1.5 s, one ODE batch (the stats are exact over every step)."""
    scs = list(SCENARIOS.values())
    return scs, ode.simulate(scs, duration=1.5, stride=20)


def test_every_scenario_stays_in_its_invariant_sets(paper_runs):
    scs, traj = paper_runs
    for i, sc in enumerate(scs):
        sets = set_fields(traj, sc, i)["sets"]
        bounded = ["Delta"] if sc.case == "A" else ["Omega"]
        for name in bounded:
            v = sets[name]
            assert v["inside"], (sc.name, name, v)
            assert v["first_exit"] is None
            assert v["strict_after_start"], (sc.name, name)
        if sc.case == "C":
            # C-1 starts outside Delta, enters it and stays (Eq. 35)
            assert not sets["Delta"]["inside"] and sets["Delta"]["stays_after_entry"]
            assert 0.0 < sets["Delta"]["first_entry"] < 0.5


def test_edge_starts_are_reported_on_the_boundary(paper_runs):
    scs, traj = paper_runs
    names = [s.name for s in scs]
    i = names.index("A-edge-pos")
    v = set_fields(traj, scs[i], i)["sets"]["Delta"]
    assert v["starts_on_boundary"] and abs(v["start_margin"]) <= EXIT_TOL
    assert v["inside"] and v["strict_after_start"]
    j = names.index("B-2")
    w = set_fields(traj, scs[j], j)["sets"]["Omega"]
    assert w["starts_on_boundary"] and w["inside"]


def test_sgn_chatter_crosses_thetas_closed_face(paper_runs):
    # the discrete sgn law crosses s = 0 by a chatter of order k dt / J; Theta's s = 0 face says so
    scs, traj = paper_runs
    i = [s.name for s in scs].index("B-1")
    v = set_fields(traj, scs[i], i)["sets"]["Theta"]
    assert not v["inside"] and v["worst_face"] == "s_lo"
    depth = -v["min_margin"] * 0.875 / 2  # back to rad/s
    assert 0 < depth < 45.0 / 0.16 * traj.dt * 2


def test_first_exit_and_stats_margin_agree_on_an_exit():
    # gain far too small for the load: the error leaves Delta
    sc = SCENARIOS["A-origin"].replace(k=5.0)
    traj = ode.simulate(sc, duration=0.3, stride=1)
    d = delta_set(E_PER, DELTA, LAM)
    t_exit = first_exit(d, traj)[0]
    assert 0 < t_exit < 0.3
    m = d.margin(traj.e1[0], traj.e2[0])
    assert m[traj.t < t_exit].min() >= -EXIT_TOL and m[traj.t == t_exit][0] < -EXIT_TOL
    # stride 1: the recorded samples are every step, so the exact margin equals the sampled one
    assert d.stats_margin(traj.stats)[0] == pytest.approx(m.min(), rel=1e-12)
