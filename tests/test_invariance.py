"""The analytic (simulation-free) check of the Lyapunov conditions on the sets' boundaries."""

from __future__ import annotations

import math

import numpy as np
import pytest

from smc_mujoco.servo.friction import stribeck
from smc_mujoco.servo.reference import reference
from smc_mujoco.servo.scenario import SCENARIOS
from smc_mujoco.theory.invariance import check_invariance

FAST = {"n_points": 41, "n_phase": 250}


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_paper_gains_satisfy_every_condition(name):
    rep = check_invariance(SCENARIOS[name], **FAST)
    assert rep.holds, [(c.set_name, c.face, c.worst_margin) for c in rep.checks if not c.holds]
    assert rep.n_plants == 33  # 32 vertices + nominal
    # the paper's sufficient bound is conservative: the gain that is really needed is below it
    assert rep.k_critical < rep.k_bound <= SCENARIOS[name].k


def test_gain_below_the_eq16_bound_is_caught():
    sc = SCENARIOS["A-origin"]
    ok = check_invariance(sc, **FAST)
    bad = check_invariance(sc.replace(k=0.8 * ok.k_bound), **FAST)  # 32.6 N m, well below 40.7
    assert not bad.holds
    assert bad.worst.set_name in ("Gamma", "Delta") and bad.worst.worst_margin < 0
    assert bad.worst.face.startswith("s = ")
    # the torque surplus is linear in k on a face: k_critical separates pass from fail on the same sampling
    assert check_invariance(sc.replace(k=ok.k_critical * (1 + 1e-6)), **FAST).holds
    assert not check_invariance(sc.replace(k=ok.k_critical * (1 - 1e-3)), **FAST).holds


def test_sgn_gain_below_the_needed_gain_fails_on_theta():
    sc = SCENARIOS["B-1"]
    rep = check_invariance(sc, **FAST)
    bad = check_invariance(sc.replace(k=rep.k_critical - 1.0), **FAST)
    assert not bad.holds
    assert {c.set_name for c in bad.checks if not c.holds} == {"Theta", "Omega"}


def test_worst_point_matches_the_papers_form_of_the_condition():
    # Eq. 16 in the paper's terms: surplus = k (2/pi) atan(gamma |s|) - sgn(s) (f + lam e2) / g with
    # (f + lam e2) / g = -F - T_L - J a_d + lam J e2 for the servo (Eq. A-1); recomputed by hand here
    sc = SCENARIOS["A-origin"]
    rep = check_invariance(sc, **FAST)
    c = rep.worst
    p = c.plant
    s = c.e2 + sc.lam * c.e1
    _, vd, ad = reference(c.t)
    F = float(stribeck(c.e2 + vd, p["Fs"], p["Fc"], p["vs"], p["sigma"]))
    disturbance = -F - p["TL"] - p["J"] * ad + sc.lam * p["J"] * c.e2
    surplus = sc.k * (2 / math.pi) * math.atan(sc.gamma * abs(s)) - np.sign(s) * disturbance
    assert c.worst_margin == pytest.approx(surplus, abs=1e-9, rel=0)
    assert abs(abs(s) - math.pi / 144) < 1e-12  # on the face |s| = delta


def test_e1_faces_hold_with_zero_margin_at_the_corner():
    rep = check_invariance(SCENARIOS["A-origin"], **FAST)
    e1_faces = [c for c in rep.checks if c.face.startswith("e1")]
    assert len(e1_faces) == 2
    for c in e1_faces:
        assert c.holds and not c.strict
        assert c.worst_margin == pytest.approx(0.0, abs=1e-18)
        assert abs(c.e2) < 1e-15  # the corner s = lam e1_max, where e1' = e2 = 0


def test_cli_exit_code_says_whether_the_conditions_hold(capsys):
    import json

    from smc_mujoco import cli

    fast = ["--points", "21", "--phases", "100"]
    assert cli.main(["invariance", "--scenario", "C-1", *fast]) == 0
    assert "all hold: True" in capsys.readouterr().out
    assert cli.main(["invariance", "--scenario", "A-origin", "--k", "30", "--json", *fast]) == 1
    rep = json.loads(capsys.readouterr().out)
    assert rep["holds"] is False and rep["worst"]["worst_margin"] < 0
    assert cli.main(["invariance", "--scenario", "A-origin", "--points", "1"]) == 2


def test_an_undefined_critical_gain_is_printed_with_its_reason(capsys):
    from smc_mujoco import cli

    limited = check_invariance(SCENARIOS["C-1"].replace(u_max=40.0), n_points=21, n_phase=100)
    assert math.isnan(limited.k_critical)
    assert limited.k_critical_why == "the actuator limit caps the torque, so the face conditions do not scale with k"
    free = check_invariance(SCENARIOS["C-1"], n_points=21, n_phase=100)
    assert math.isfinite(free.k_critical) and free.k_critical_why == ""
    assert free.k_critical_text() == f"{free.k_critical:.4g} N m"
    assert cli.main(["invariance", "--scenario", "C-1", "--u-max", "40", "--points", "21", "--phases", "100"]) == 0
    out = capsys.readouterr().out
    assert "k_critical = none (the actuator limit caps the torque" in out and "nan" not in out.splitlines()[-1]
