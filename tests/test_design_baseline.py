"""``check --baseline pid``: the PID beside a design, over the design's own runs, in report.json, .md and .html."""

from __future__ import annotations

import json

import numpy as np
import pytest

from smc_mujoco.cli import main
from smc_mujoco.errors import UsageError
from smc_mujoco.files import format_value
from smc_mujoco.servo.pid import tune_pid
from smc_mujoco.sim.baseline import simulate_pid
from smc_mujoco.sim.experiment import read_experiment
from smc_mujoco.studies.ledger.design_baseline import baseline_report, require_baseline
from smc_mujoco.studies.ledger.design_runs import MujocoColumns, collect_design_runs

#: A short design with an actuator limit and a box on two parameters (4 vertices): a quick ledger.
DESIGN = """
[plant]
J = 0.2
[box]
rel = 0.2
vary = ["J", "TL"]
[controller]
case = "A"
law = "atan"
k = 42.0
gamma = 141.0
u_max = 30.0
[run]
name = "short"
duration = 1.5
tail_from = 0.5
"""


@pytest.fixture(scope="module")
def design(tmp_path_factory):
    path = tmp_path_factory.mktemp("design") / "short.toml"
    path.write_text(DESIGN)
    sc = read_experiment(path).scenario
    runs = collect_design_runs(sc, n_samples=2, seed=0, tail_from=0.5, mujoco=MujocoColumns(run=False))
    return path, sc, runs, baseline_report(runs)


def test_the_baseline_runs_the_design_rows_and_its_numbers_are_theirs(design):
    _, sc, runs, b = design
    assert b["status"] == "run" and b["n_runs"] == 1 + 4 + 2
    assert b["gains"]["omega"] == sc.lam and b["u_max"] == 30.0
    rows = list(runs.box.scenarios)
    g = tune_pid(sc.plant.J, sc.plant.sigma, sc.lam)
    st = runs.settings
    for key in ("max_abs_e1", "tail_max_abs_e1", "max_abs_u"):
        m = b["pid"][key]
        assert m["worst"] == max(m["values"]) and m["nominal"] == m["values"][0]
        assert m["worst_plant"] == rows[m["worst_row"]].plant.as_dict()
        # the SMC's column is the design's box batch, row by row
        assert b["smc"][key]["values"] == [float(v) for v in runs.box.traj.stats[key]]
    for j in (0, b["pid"]["max_abs_e1"]["worst_row"]):  # a row's number is that plant's own run
        alone = simulate_pid(rows[j], g, dt=st["dt_s"], duration=sc.duration, stride=st["box_stride"], tail_from=0.5)
        assert b["pid"]["max_abs_e1"]["values"][j] == float(alone.traj.stats["max_abs_e1"][0])
        assert b["pid"]["tv_u_per_s"]["values"][j] == pytest.approx(float(alone.traj.stats["tv_u"][0]) / 1.5, rel=1e-15)
        # the per-step maximum bounds every recorded sample and is reached within RK4 sampling of it
        assert np.abs(alone.traj.e1[0]).max() <= b["pid"]["max_abs_e1"]["values"][j]


def test_the_sets_verdicts_count_the_runs_that_keep_them(design):
    _, sc, runs, b = design
    from smc_mujoco.theory.sets import case_sets

    names = [s.name for s in case_sets(sc).sets]
    assert [s["name"] for s in b["sets"]["pid"]] == names == [s["name"] for s in b["sets"]["smc"]]
    delta_pid = next(s for s in b["sets"]["pid"] if s["name"] == "Delta")
    # e(0) = 0 lies in Delta: the PID keeps it in a run iff max|e1| < e_per and |s| <= lambda e_per at every step
    keeps = sum(1 for v in b["pid"]["max_abs_e1"]["values"] if v < sc.e_per)
    assert delta_pid["claim"] == "stays" and delta_pid["n_ok"] <= keeps
    assert (delta_pid["verdict"] == "stays inside in every run checked") == (delta_pid["n_ok"] == b["n_runs"])
    smc_inv = next(c for c in runs_claims(runs) if c.key == "invariance")
    assert all(s["n_ok"] == s["n_runs"] for s in b["sets"]["smc"]) == (smc_inv.box.fraction_holds == 1.0)


def runs_claims(runs):
    from smc_mujoco.studies.ledger.design_claims import design_claims

    return design_claims(runs)


def test_check_baseline_pid_writes_the_column_into_every_report(design, tmp_path, capsys):
    path, _, _, _ = design
    out = tmp_path / "out"
    code = main(["check", str(path), "--out", str(out), "--n", "2", "--search-plants", "0", "--no-mujoco",
                 "--baseline", "pid", "--json"])  # fmt: skip
    rep = json.loads(capsys.readouterr().out)
    assert code == 0
    b = rep["baseline"]
    assert json.loads((out / "report.json").read_text())["baseline"] == b
    worst = format_value(b["pid"]["max_abs_e1"]["worst"])
    md = (out / "report.md").read_text()
    assert "## Baseline: PID on the same plant" in md
    row = next(ln for ln in md.splitlines() if ln.startswith("| max\\|e1\\|, whole run |"))
    assert f"| {format_value(b['pid']['max_abs_e1']['nominal'])} |" in row and f"| {worst} (row " in row
    assert f"Kp = {format_value(b['gains']['kp'])} N m/rad" in md
    html = (out / "report.html").read_text()
    assert '<table id="baseline">' in html and f"<td>{worst} (row " in html
    assert "not covered: the baseline runs in the ODE engine only" in html
    from smc_mujoco.commands.check import format_check_table

    last = format_check_table(rep).splitlines()[-1]
    assert last.startswith(f"baseline pid over the same {b['n_runs']} runs (worst): max|e1| {worst} rad (SMC ")


def test_without_a_baseline_the_reports_have_none(design, tmp_path, capsys):
    path, _, _, _ = design
    out = tmp_path / "plain"
    assert main(["check", str(path), "--out", str(out), "--n", "0", "--search-plants", "0", "--no-mujoco",
                 "--json"]) == 0  # fmt: skip
    rep = json.loads(capsys.readouterr().out)
    assert "baseline" not in rep and "Baseline" not in (out / "report.md").read_text()
    assert '<table id="baseline">' not in (out / "report.html").read_text()


@pytest.mark.parametrize(("name", "bandwidth", "needle"), [
    ("spice", None, r"--baseline='spice' is not known; allowed: none, pid"),
    ("pid", 0.0, r"--baseline-bandwidth 0\.0 must be a positive finite number of rad/s"),
    ("pid", float("inf"), r"--baseline-bandwidth inf must be a positive finite number of rad/s"),
])  # fmt: skip
def test_a_bad_baseline_is_refused(name, bandwidth, needle):
    with pytest.raises(UsageError, match=needle):
        require_baseline(name, bandwidth)


def test_a_given_bandwidth_sets_the_poles(design):
    _, sc, runs, _ = design
    b = baseline_report(runs, bandwidth=60.0)
    assert b["omega_from"] == "given (--baseline-bandwidth)"
    assert np.allclose([complex(*p) for p in b["poles_nominal"]], -60.0, atol=1e-4 * 60.0)  # triple root: eps^(1/3)


def test_a_variant_design_gets_no_baseline_and_says_why(design):
    import dataclasses

    from smc_mujoco.sim.variants.variant import Variant

    _, _, runs, _ = design
    b = baseline_report(dataclasses.replace(runs, variant=Variant(tau_e=1e-3)))
    assert b["status"].startswith("not run: not covered: the baseline's kernel integrates Eq. 26's plant")
    assert "smc" not in b and "pid" not in b


def test_a_step_too_long_for_the_pid_is_not_run(design):
    import dataclasses

    _, sc, runs, _ = design
    long = dataclasses.replace(runs, settings=runs.settings | {"dt_s": 0.05})
    # omega = 100 rad/s: the fastest linear pole is about 100 1/s over the runs, 100 x 0.05 = 5 > 2.785
    b = baseline_report(long, bandwidth=100.0)
    assert b["status"].startswith("not run: dt = 0.05 s is too long for the PID's fastest linear pole")
    assert b["step"]["fastest_linear_pole_per_s"] * 0.05 >= 2.785


def test_a_design_without_a_box_compares_the_nominal_run(design):
    import dataclasses

    _, sc, runs, _ = design
    b = baseline_report(dataclasses.replace(runs, box=None, box_plants=[], n_vertices=0))
    assert b["status"] == "run" and b["n_runs"] == 1 and b["row_kinds"] == ["nominal"]
    assert b["smc"]["max_abs_e1"]["nominal"] == float(runs.nominal["ode"].stats["max_abs_e1"][0])


def test_the_budget_counts_the_baseline_runs(design, monkeypatch):
    from smc_mujoco.sim import budget
    from smc_mujoco.studies.ledger.design_runs import require_design_budget

    _, sc, _, _ = design
    seen = []
    monkeypatch.setattr(budget, "require", lambda est, say=None: seen.append(est))
    for with_pid in (False, True):
        require_design_budget(sc, n_samples=2, dt=None, search_budget=0, mujoco=False, baseline=with_pid)
    box = [e.runs for e in seen if e.what.startswith("check run")]
    assert box == [1 + 4 + 2, 2 * (1 + 4 + 2)]  # the PID runs the same 7 rows once more
