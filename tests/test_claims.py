"""The claims ledger: report.json against its schema, the verdicts, and the paper command's outputs."""

from __future__ import annotations

import json
import math
from pathlib import Path

import jsonschema
import numpy as np
import pytest

from smc_mujoco import cli
from smc_mujoco.servo.scenario import SCENARIOS
from smc_mujoco.sim import ode
from smc_mujoco.studies.ledger import claims
from smc_mujoco.studies.ledger import report as ledger_report
from smc_mujoco.studies.ledger import runs as ledger_runs
from smc_mujoco.theory.design import atan_gain_bound, design_case

SCHEMA = json.loads((Path(__file__).resolve().parents[1] / "docs" / "report-schema.json").read_text())


def _claim(report, key):
    return next(c for c in report["claims"] if c["key"] == key)


def test_report_validates_against_its_schema(quick_report):
    jsonschema.Draft202012Validator.check_schema(SCHEMA)
    jsonschema.Draft202012Validator(SCHEMA).validate(quick_report)
    # strict JSON: no NaN / inf anywhere
    json.dumps(quick_report, allow_nan=False)
    assert [c["id"] for c in quick_report["claims"]] == list(range(1, 11))


def test_schema_rejects_a_broken_report(quick_report):
    bad = json.loads(json.dumps(quick_report))
    bad["claims"][2]["verdict"] = "roughly"
    with pytest.raises(jsonschema.ValidationError, match="'roughly' is not one of"):
        jsonschema.validate(bad, SCHEMA)
    bad = json.loads(json.dumps(quick_report))
    del bad["claims"][0]["columns"]["design"]["margin"]
    with pytest.raises(jsonschema.ValidationError, match="'margin' is a required property"):
        jsonschema.validate(bad, SCHEMA)


def test_unrun_engines_say_so(quick_report):
    assert quick_report["engines"]["ode"] == "run"
    for lab in ("mujoco/callback", "mujoco/native"):
        assert quick_report["engines"][lab].startswith("not run")
        col = _claim(quick_report, "delta-invariant")["columns"][lab]
        assert col["verdict"] == "not run" and col["value"] is None


def test_design_numbers_come_from_the_code(quick_report):
    c = _claim(quick_report, "design")
    assert c["verdict"] == "holds"
    d = c["details"]
    assert d["A"]["k"] == 42 and d["B"]["k"] == 45 and d["C"]["k"] == 57
    assert d["A"]["gamma_rounded"] == 141
    # the paper prints 44.15 for h_B; unrounded arithmetic gives about 44.12
    assert abs(d["B"]["h"] - 44.15) / 44.15 < claims.H_RTOL
    assert d["B"]["h"] != pytest.approx(44.15, abs=1e-3)


def test_figure_maxima_are_not_reproduced_and_the_gap_is_reported(quick_report, quick_runs):
    c = _claim(quick_report, "fig2-3-maxima")
    col = c["columns"]["ode"]
    assert col["verdict"] == "not reproduced" and c["verdict"] == "not reproduced"
    # an independent run of A-origin gives the same maxima: the ledger reports the model, not the figure
    s = quick_runs.settings
    tr = ode.simulate(SCENARIOS["A-origin"].replace(duration=s["duration_nominal_s"]), dt=s["dt_nominal_s"])
    # the same kernel, the same step, per-step statistics: the same bits whatever the batch around it
    assert col["values"]["max_abs_e1"] == float(tr.stats["max_abs_e1"][0])
    assert col["values"]["max_abs_e2"] == float(tr.stats["max_abs_e2"][0])
    assert col["values"]["ratio_e1"] > 1.0 and col["values"]["ratio_e2"] > 1.0
    assert col["margin"] == pytest.approx(1 - max(col["values"]["ratio_e1"], col["values"]["ratio_e2"]), rel=1e-12)
    # the note reports the measured gap, not a fixed sentence
    v = col["values"]
    note = " ".join(c["notes"])
    assert f"max|e1| = {v['max_abs_e1']:.3g} rad ({v['ratio_e1']:.2f}x the printed 1.5e-4)" in note
    assert f"max|e2| = {v['max_abs_e2']:.3g} rad/s ({v['ratio_e2']:.2f}x 6.5e-3)" in note


def test_invariance_claims_hold_in_the_ode_and_over_the_box(quick_report):
    for key in ("delta-invariant", "omega-limit-orbit", "theta-bounds", "omega-to-origin", "c1-delta-no-chatter"):
        c = _claim(quick_report, key)
        assert c["columns"]["ode"]["verdict"] == "holds", key
        assert c["box"]["fraction_holds"] == 1.0, key
        assert c["box"]["n_runs"] >= 34  # 32 vertices + 2 samples per scenario
    # claim 4's orbit: the three A starts end on the same orbit, periodic far below the tolerance
    v = _claim(quick_report, "omega-limit-orbit")["columns"]["ode"]["values"]
    assert v["same_orbit_spread"] < 1e-6 and v["A-origin"] < claims.PERIODIC_RTOL


def test_tracking_time_is_near_three_time_constants(quick_report):
    c = _claim(quick_report, "tracking-time")
    t = c["columns"]["ode"]["value"]
    # on s = 0, e1' = -25 e1: 5 % takes ln(20)/25 = 0.1198 s after a reaching phase of a few ms
    assert math.log(20) / 25 < t < math.log(20) / 25 + 0.02
    assert c["columns"]["ode"]["verdict"] == "holds"


def test_sgn_tail_error_scales_with_the_step(quick_report):
    d = _claim(quick_report, "omega-to-origin")["details"]
    assert 0.8 < d["loglog_slope"] < 1.2  # chatter of a discrete sgn law ~ h


def test_claim10_flags_the_low_gain_and_the_analytic_check_catches_it(quick_report, quick_runs):
    c = _claim(quick_report, "eq16-gain-bound")
    d = design_case("A")
    bound = atan_gain_bound(d.h, d.gamma, d.delta)
    assert c["columns"]["design"]["value"] == pytest.approx(bound, rel=1e-12)
    assert c["columns"]["design"]["values"]["flagged_k_attractive"] is False
    a = c["columns"]["analytic"]["values"]
    assert a["paper_k_holds"] and not a["flagged_k_holds"] and a["flagged_k_worst_margin"] < 0
    study = c["details"]["study"]
    assert [r["k"] for r in study] == [round(f * bound, 1) for f in (0.6, 0.8, 0.88, 0.95)]
    assert all(r["flagged"] for r in study)  # every gain of the study is below the bound
    # the analytic check needs k > 37.65 N m: three gains of the study lie below it, one above
    k_crit = c["columns"]["analytic"]["value"]
    assert k_crit == pytest.approx(37.6453, abs=1e-4)
    below = [r for r in study if r["k"] < k_crit]
    above = [r for r in study if r["k"] > k_crit]
    assert [r["k"] for r in below] == [24.4, 32.6, 35.8] and [r["k"] for r in above] == [38.7]
    # below it some plant of the box leaves Delta (every one at 0.6 x the bound); above it none does
    assert [r["analytic_holds"] for r in study] == [False, False, False, True]
    assert all(r["fraction_in_delta"] < 1 for r in below) and below[0]["fraction_in_delta"] == 0.0
    assert above[0]["fraction_in_delta"] == 1.0


def test_tables_list_every_claim(quick_report):
    table = ledger_report.format_table(quick_report)
    md = ledger_report.format_markdown(quick_report)
    for c in quick_report["claims"]:
        assert c["key"] in table
        assert f"## {c['id']}. " in md
    assert "not reproduced" in table and "NOT REPRODUCED" in table


def test_ledger_with_every_engine(tmp_path):
    """The MuJoCo columns as the default paper run fills them: schema, agreement, the same verdicts."""
    full = ledger_runs.collect_runs(quick=True, n_samples=2, parallel=True)
    rep = ledger_report.ledger(full)
    jsonschema.Draft202012Validator(SCHEMA).validate(rep)
    assert all(state == "run" for state in rep["engines"].values()), rep["engines"]
    for per in rep["engine_agreement"]["mujoco/callback"].values():
        assert per["max_abs_e1_rel_diff"] < 1e-12  # the same arithmetic, other summation order (measured 2.3e-13)
    for c in rep["claims"]:
        cols = c["columns"]
        if "ode" in cols:
            assert cols["mujoco/callback"]["verdict"] == cols["ode"]["verdict"], c["key"]
            assert cols["mujoco/native"]["verdict"] == cols["ode"]["verdict"], c["key"]


def test_paper_command_writes_complete_outputs(quick_runs, tmp_path, monkeypatch, capsys):
    seen = {}

    def fake_collect(**kw):
        seen.update(kw)
        return quick_runs

    monkeypatch.setattr("smc_mujoco.outputs.paper.collect_runs", fake_collect)
    out = tmp_path / "paper"
    assert cli.main(["paper", "--out", str(out), "--quick", "--no-mujoco", "--n", "3", "--seed", "5"]) == 0
    assert seen["quick"] is True and seen["n_samples"] == 3 and seen["seed"] == 5 and tuple(seen["engines"]) == ("ode",)
    rep = json.loads((out / "report.json").read_text())
    jsonschema.validate(rep, SCHEMA)
    assert (out / "report.md").read_text().startswith("# Claims ledger")
    assert len(rep["outputs"]["recordings"]) == len(quick_runs.scenarios) and rep["outputs"]["skipped"] == {}
    assert len(rep["outputs"]["figures"]) == 8 and len(list((out / "figures").glob("*.png"))) == 8
    for name in rep["outputs"]["recordings"]:
        assert (out / name).stat().st_size > 0
    for name in rep["outputs"]["figures"]:
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(out.rglob("*.part"))
    printed = capsys.readouterr().out
    assert "delta-invariant" in printed and "written to" in printed


def test_interrupted_paper_run_leaves_no_report(quick_runs, tmp_path, monkeypatch):
    monkeypatch.setattr("smc_mujoco.outputs.paper.collect_runs", lambda **kw: quick_runs)

    def boom(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr("smc_mujoco.outputs.figures.write_paper_figures", boom)
    out = tmp_path / "paper"
    assert cli.main(["paper", "--out", str(out), "--no-mujoco"]) == 130
    assert not (out / "report.json").exists() and not (out / "report.md").exists()
    assert not list(out.rglob("*.part"))


def test_paper_command_rejects_bad_input(tmp_path, capsys):
    assert cli.main(["paper", "--n", "-1", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--n -1" in err


def test_box_worst_case_names_a_real_plant(quick_report, quick_runs):
    b = _claim(quick_report, "fig2-3-maxima")["box"]
    plants = [p.as_dict() for p in quick_runs.box_plants]
    assert b["worst_plant"] in plants
    # the worst A-origin plant of the box is the largest max|e1| among its rows
    batch = quick_runs.box["A"]
    rows = batch.rows("A-origin")
    assert b["worst_value"] == pytest.approx(float(np.max(batch.traj.stats["max_abs_e1"][rows])), rel=1e-12)


def test_a_weak_gain_makes_the_ledger_say_fails(quick_runs):
    """The verdict follows the trajectories: A-* at k = 25 (0.6 x the Eq. 16 bound) leave Delta."""
    import dataclasses

    st = quick_runs.settings
    stride = round(st["sample_dt_nominal_s"] / st["dt_nominal_s"])
    weak = [sc.replace(k=25.0) if sc.name.startswith("A-") else sc for sc in quick_runs.scenarios]
    traj = ode.simulate(weak, dt=st["dt_nominal_s"], duration=st["duration_nominal_s"], stride=stride)
    rep = ledger_report.ledger(dataclasses.replace(quick_runs, nominal={"ode": traj}))
    col = _claim(rep, "delta-invariant")["columns"]["ode"]
    assert col["verdict"] == "fails" and col["margin"] < 0
    assert _claim(rep, "delta-invariant")["verdict"] == "fails"


def test_c1_control_bound_is_read_off_the_trajectory(quick_runs, quick_report):
    """Claim 9's value is max |u| of C-1 after 0.05 s, straight from the recorded control."""
    tr = quick_runs.nominal["ode"]
    i = quick_runs.index("C-1")
    expected = float(np.abs(tr.u[i, tr.t >= 0.05]).max())
    col = _claim(quick_report, "c1-control-bound")["columns"]["ode"]
    assert col["value"] == pytest.approx(expected, rel=1e-12)
    assert col["verdict"] == "holds" and expected <= 42.0


def test_paper_progress_is_one_line_per_stage_and_quiet_silences_it(quick_runs, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr("smc_mujoco.outputs.paper.collect_runs", lambda **kw: quick_runs)
    args = ["paper", "--no-mujoco", "--json"]
    assert cli.main([*args, "--out", str(tmp_path / "a")]) == 0
    captured = capsys.readouterr()
    # with --json, stdout is the report alone and stderr carries the stage lines
    assert json.loads(captured.out)["claims"][0]["key"] == "design"
    lines = captured.err.strip().splitlines()
    assert lines and all(line.startswith("[paper] ") for line in lines)
    assert lines[-1].startswith("[paper] report.json, report.md written")
    assert cli.main([*args, "--quiet", "--out", str(tmp_path / "b")]) == 0
    captured = capsys.readouterr()
    assert captured.err == "" and json.loads(captured.out)["claims"][0]["key"] == "design"


def test_claim6_judges_the_tail_error_against_a_thousandth_of_omegas_e1_bound(quick_report):
    """The README prints claim 6's tail |e1| 1.79e-5 rad (h = 1e-5) against 1e-3 x 0.035 rad (docs/claims.md): the
    tail uses about half of the bound. A tolerance loosened 100x would leave 0.5 % of it used, and this fails."""
    c = _claim(quick_report, "omega-to-origin")
    col = c["columns"]["ode"]
    assert col["value"] == pytest.approx(1.79e-5, rel=0.02)  # the README's number
    assert c["bound"] == pytest.approx(0.035 / 1000, rel=1e-12)  # Omega's e1 bound of B-1 (0.035 rad) / 1000
    assert 0.45 < col["value"] / c["bound"] < 0.56
    assert col["margin"] <= 1 - col["value"] / c["bound"]  # the claim's margin is the smaller of Omega's and the tail's
