"""The ledger's pieces on their own: a Claim's verdict and margin, the box summary, the measurements."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from smc_mujoco.servo.params import ServoParams
from smc_mujoco.servo.reference import reference
from smc_mujoco.servo.scenario import SCENARIOS
from smc_mujoco.sim.metrics import settling_time
from smc_mujoco.sim.trajectory import Trajectory, stats_from_samples
from smc_mujoco.studies.ledger.measures import entry_and_stay, periodicity, tracking_times
from smc_mujoco.studies.ledger.model import BoxSummary, Claim, Column, verdict_of, worst_verdict
from smc_mujoco.studies.ledger.runs import BoxBatch
from smc_mujoco.theory.sets import sets_for


def _claim(columns: dict[str, Column], box: BoxSummary | None = None) -> Claim:
    return Claim(
        id=3, key="k", title="t", statement="s", source="Eq. 1", paper_value=1.0, tolerance="tol", quantity="q",
        unit="rad", bound=1.0, columns=columns, box=box,
    )  # fmt: skip


def _box(margin: float, verdict: str) -> BoxSummary:
    return BoxSummary(
        engine="ode", n_runs=3, n_vertices=2, n_samples=1, fraction_holds=2 / 3, worst_margin=margin, worst_value=0.5,
        worst_scenario="A-origin", worst_plant={}, worst_kind="vertex", worst_index=1, verdict=verdict,
    )  # fmt: skip


def test_verdict_follows_the_sign_of_the_margin():
    assert verdict_of(0.0) == "holds" and verdict_of(0.3) == "holds"
    assert verdict_of(-1e-15) == "fails"
    assert verdict_of(-1e-15, fail_word="not reproduced") == "not reproduced"
    assert verdict_of(math.nan) == "fails" and verdict_of(math.inf) == "fails"


def test_worst_verdict_orders_fails_before_not_reproduced_before_holds():
    assert worst_verdict(["holds", "not reproduced", "holds"]) == "not reproduced"
    assert worst_verdict(["not reproduced", "fails", "holds"]) == "fails"
    assert worst_verdict(["holds", "not run"]) == "holds"
    assert worst_verdict(["not run", "n/a"]) == "not run"


def test_claim_takes_the_worst_column_and_the_smallest_margin():
    cols = {"ode": Column.measured(0.2, 0.4), "mujoco/native": Column.measured(0.3, -0.1, fail_word="not reproduced")}
    c = _claim(cols)
    assert c.verdict == "not reproduced" and c.margin == -0.1
    # the box counts like a column: a failing box makes the claim fail and sets the margin
    c = _claim(cols, _box(-0.25, "fails"))
    assert c.verdict == "fails" and c.margin == -0.25
    # columns that did not run carry no margin
    c = _claim({"ode": Column.skipped("not requested")})
    assert c.verdict == "not run" and c.margin is None
    d = c.as_dict()
    assert d["verdict"] == "not run" and d["margin"] is None and d["box"] is None
    skipped = {"value": None, "values": {}, "margin": None, "verdict": "not run", "why": "not requested"}
    assert d["columns"]["ode"] == skipped


def test_column_as_dict_writes_why_only_when_given():
    assert "why" not in Column.measured(1.0, 0.5).as_dict()
    assert Column.measured(1.0, -0.5).as_dict() == {"value": 1.0, "values": {}, "margin": -0.5, "verdict": "fails"}


def test_box_summary_names_the_worst_row():
    base = SCENARIOS["A-origin"]
    nominal = ServoParams()
    plants = [nominal, nominal.replace(J=1.2 * nominal.J), nominal.replace(J=0.8 * nominal.J)]
    scs = tuple(base.replace(plant=p, box=base.box) for p in plants)
    batch = BoxBatch("A", scs, traj=None, plant_index=(-1, 0, 1))  # type: ignore[arg-type]
    rows = batch.rows("A-origin")
    assert rows.tolist() == [1, 2] and batch.nominal_row("A-origin") == 0
    b = BoxSummary.over(batch, rows, np.array([0.3, -0.2]), np.array([1.0, 2.0]), n_vertices=1, n_plants=2)
    assert b.verdict == "fails" and b.fraction_holds == 0.5 and b.worst_margin == -0.2 and b.worst_value == 2.0
    assert b.worst_kind == "sample" and b.worst_index == 1 and b.worst_plant == plants[2].as_dict()
    b = BoxSummary.over(batch, rows, np.array([0.3, 0.0]), np.array([1.0, 2.0]), n_vertices=2, n_plants=2)
    assert b.verdict == "holds" and b.worst_kind == "vertex" and b.n_samples == 0


def _traj(t, e1, e2):
    """A batch of the given error rows (x = x_d + e1, v = v_d + e2)."""
    e1, e2 = np.atleast_2d(e1), np.atleast_2d(e2)
    xd, vd, _ = reference(t)
    n = e1.shape[0]
    kw = dict(
        u=0 * e1, friction=0 * e1, lam=np.full(n, 25.0), names=("probe",) * n, engine="ode", friction_mode="callback",
        dt=float(t[1] - t[0]), stride=1, steps=t.size - 1, tail_from=1.0,
    )  # fmt: skip
    probe = Trajectory(t=t, x=xd + e1, v=vd + e2, stats={}, **kw)
    stats = stats_from_samples(t, probe.e1, probe.e2, probe.s, probe.u, tail_from=1.0)
    return Trajectory(t=t, x=xd + e1, v=vd + e2, stats=stats, **kw)


def test_tracking_times_are_the_settling_time_of_each_error():
    t = np.linspace(0.0, 1.0, 1001)
    e1 = np.vstack([0.01 * np.exp(-10 * t), 0.01 * np.exp(-20 * t), 0.01 * np.ones_like(t)])
    e2 = np.vstack([-0.1 * np.exp(-10 * t), np.zeros_like(t), np.zeros_like(t)])
    tr = _traj(t, e1, e2)
    t1, t2 = tracking_times(tr, [0, 1, 2], 1e-3, 1e-2)
    np.testing.assert_array_equal(t1, settling_time(tr, 1e-3))
    # |e1| = 0.01 exp(-10 t) <= 1e-3 from ln(10)/10 on (first sample after the last one outside)
    assert t1[0] == pytest.approx(math.log(10) / 10, abs=1e-3) and t1[1] == pytest.approx(math.log(10) / 20, abs=1e-3)
    assert math.isnan(t1[2])  # outside at the end
    assert t2[0] == pytest.approx(math.log(10) / 10, abs=1e-3) and t2[1] == 0.0  # never outside: t[0]
    assert t2[0] >= math.log(10) / 10 and t2[0] - math.log(10) / 10 <= 1e-3


def test_periodicity_is_zero_on_a_periodic_error_and_sees_a_drift():
    t = np.arange(0, 3001) * 1e-3  # 3 s, samples divide the 1 s period
    orbit = 1e-4 * np.sin(2 * np.pi * t)
    drift = orbit + 1e-6 * t
    tr = _traj(t, np.vstack([orbit, drift]), np.vstack([2 * np.pi * 1e-4 * np.cos(2 * np.pi * t)] * 2))
    p = periodicity(tr, [0, 1])
    assert p[0] < 1e-12
    # e1 moves by 1e-6 per period against an amplitude of about 1e-4 + 3e-6
    assert p[1] == pytest.approx(1e-6 / np.abs(drift[-1000:]).max(), rel=1e-6)


def test_entry_and_stay_sees_an_exit():
    delta = next(s for s in sets_for(SCENARIOS["C-1"]) if s.name == "Delta")
    t = np.linspace(0.0, 1.0, 101)
    inside, outside = 0.2 * delta.e1_max, 2 * delta.e1_max
    e1 = np.vstack([np.where(t < 0.3, outside, inside), np.where((t < 0.3) | (t > 0.6), outside, inside)])
    # e2 = -lam e1 keeps s = 0: only the e1 face decides
    t_in, stays = entry_and_stay(_traj(t, e1, -25.0 * e1), [0, 1], delta)
    assert t_in.tolist() == pytest.approx([0.3, 0.3]) and stays.tolist() == [True, False]


def test_headline_value_and_margin_percent():
    analytic = Column.measured(37.5, 0.1)
    design = Column.measured(40.0, 0.2)
    c = dataclasses.replace(_claim({"design": design, "analytic": analytic}), bound=40.0)
    # the analytic check comes before the design, the nominal ODE before both
    assert c.value == 37.5 and c.margin_pct == pytest.approx(100 * (40.0 - 37.5) / 40.0, rel=1e-15)
    c = dataclasses.replace(c, columns={"design": design, "analytic": analytic, "ode": Column.measured(44.0, -0.1)})
    assert c.value == 44.0 and c.margin_pct == pytest.approx(-10.0, rel=1e-15)
    # no bound, or no value: no percentage
    assert dataclasses.replace(c, bound=None).margin_pct is None
    c = dataclasses.replace(c, columns={"ode": Column.skipped("not requested")})
    assert c.value is None and c.margin_pct is None
    d = c.as_dict()
    assert d["unit"] == "rad" and d["bound"] == 40.0 and d["value"] is None and d["margin_pct"] is None
