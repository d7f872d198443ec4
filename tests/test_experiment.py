"""Experiment files: the template, reading and writing, designed gains, model physics and references."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from smc_mujoco.cli import main
from smc_mujoco.errors import UsageError
from smc_mujoco.servo.params import NOMINAL, UncertaintyBox
from smc_mujoco.servo.references import PaperReference, ProfileReference, SineReference
from smc_mujoco.servo.scenario import SCENARIOS
from smc_mujoco.sim.experiment import (
    designed_gains,
    experiment_to_toml,
    paper_experiment,
    parse_experiment,
    read_experiment,
    template,
)
from smc_mujoco.sim.experiment_schema import KEYS, OPTIONAL_TABLES
from smc_mujoco.theory.design import DEFAULT_ALPHA, design_case

MY_DESIGN = """
[plant]
J = 0.5
Fc = 10.0
[box]
rel = 0.2
TL = [1.0, 3.0]
[controller]
case = "A"
law = "atan"
k = "design"
gamma = "design"
lambda = 25.0
u_max = 60.0
sample_rate = 2000.0
[reference]
kind = "sine"
amplitude = 0.05
frequency = 2.0
[start]
e0 = [0.0, 0.0]
[run]
duration = 5.0
friction = "callback"
"""

MJCF = """<mujoco><worldbody><body>
  <inertial pos="0 0 0" mass="1" diaginertia="{J} {J} {J}"/>
  <joint name="axis" type="hinge" axis="0 0 1" damping="{sigma}" frictionloss="{Fc}"/>
</body></worldbody><actuator><motor joint="axis" gear="{gear}"/></actuator></mujoco>
"""


def test_the_template_reads_back_as_the_papers_a_origin(tmp_path):
    path = tmp_path / "a.toml"
    assert main(["init", str(path)]) == 0
    exp = read_experiment(path)
    assert exp.scenario == SCENARIOS["A-origin"]
    assert exp.box == UncertaintyBox() and exp.scenario.box == UncertaintyBox()
    assert isinstance(exp.signal, PaperReference) and exp.gains is None and exp.physics is None
    assert (exp.run.engine, exp.run.friction, exp.run.dt, exp.run.tail_from) == ("both", "callback", None, 1.0)
    assert path.read_text() == template()


def _section(text: str, table: str) -> list[str]:
    body = text.split(f"\n[{table}]\n", 1)[1]
    return body.split("\n\n", 1)[0].splitlines()


def _assert_commented(text: str, tables) -> None:
    for table in tables:
        keys = KEYS[table]
        lines = _section(text, table)
        assert [ln.removeprefix("# ").split(" = ")[0] for ln in lines] == list(keys)
        for key, line in zip(keys, lines, strict=True):
            assert line.endswith(f"  # {KEYS[table][key]}"), line


def test_every_key_of_the_template_has_a_comment():
    text = template()
    _assert_commented(text, [t for t in KEYS if t not in OPTIONAL_TABLES])
    assert all(f"\n[{t}]\n" not in text for t in OPTIONAL_TABLES)  # a design of one's own needs no bench


BENCH_FILE = """
[bench]
mass = 0.49
length = 0.1
kp = 400
vin = 7.4
holdout_trajectories = ["b"]
models = ["coulomb", "lugre"]
kt = [0.1, 1.0]

[identified]
logs = "logs/"
model = "lugre"
heldout_mae = 0.012
folds = 3
"""


def test_a_bench_and_its_identification_round_trip_with_every_key_commented():
    exp = parse_experiment(BENCH_FILE, source="bench.toml")
    b = exp.bench
    assert (b.mass, b.length, b.kp, b.vin, b.models, b.holdout_trajectories, b.holdout_gains) == (
        0.49, 0.1, 400.0, 7.4, ("coulomb", "lugre"), ("b",), None)
    assert b.inertia == pytest.approx(0.49 * 0.1**2) and b.bounds("kt") == (0.1, 1.0)
    assert exp.identified.model == "lugre" and exp.identified.folds == 3
    text = experiment_to_toml(exp)
    _assert_commented(text, OPTIONAL_TABLES)
    back = parse_experiment(text, source="bench.toml")
    assert back == exp and back.bench == b and back.identified == exp.identified
    assert experiment_to_toml(back) == text


def test_init_refuses_to_overwrite_unless_forced(tmp_path, capsys):
    path = tmp_path / "mine.toml"
    path.write_text("edited\n")
    assert main(["init", str(path)]) == 2
    assert "exists; pass --force to overwrite it" in capsys.readouterr().err
    assert path.read_text() == "edited\n"
    assert main(["init", str(path), "--force"]) == 0
    assert read_experiment(path).scenario == SCENARIOS["A-origin"]
    assert main(["init", str(tmp_path / "mine.txt")]) == 2
    assert "must end in .toml" in capsys.readouterr().err


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_every_paper_scenario_round_trips(name):
    exp = paper_experiment(name)
    text = experiment_to_toml(exp)
    back = parse_experiment(text, source=f"{name}.toml")
    assert back == exp and back.scenario == SCENARIOS[name]
    assert experiment_to_toml(back) == text


def test_a_design_of_ones_own_round_trips_and_keeps_design():
    exp = parse_experiment(MY_DESIGN, source="mine.toml")
    text = experiment_to_toml(exp)
    assert 'k = "design"' in text and "TL = [1.0, 3.0]" in text and 'kind = "sine"' in text
    back = parse_experiment(text, source="mine.toml")
    assert back == exp and back.scenario == exp.scenario and back.gains == exp.gains


def test_a_design_of_ones_own_gets_its_gains_from_appendix_a_with_its_reference():
    exp = parse_experiment(MY_DESIGN, source="mine.toml")
    sc = exp.scenario
    assert sc.plant == NOMINAL.replace(J=0.5, Fc=10.0)
    assert (sc.u_max, sc.sample_rate, sc.law, sc.case, sc.name) == (60.0, 2000.0, "atan", "A", "mine")
    assert (sc.box.lower("TL"), sc.box.upper("TL"), sc.box.upper("J")) == (1.0, 3.0, 0.6)
    assert exp.signal == SineReference(0.05, 2.0)
    # Eq. A-1 by hand: h = F_max + TL_max + J_max (a_d max + lambda 2 delta), F at v_max = 2 delta + v_d max
    w = 4 * math.pi
    vd_max, ad_max = w * 0.05, w * w * 0.05
    delta = 25.0 * math.pi / 3600
    v = 2 * delta + vd_max
    Fs, Fc, sigma = 2.19 * 1.2, 10.0 * 1.2, 0.65 * 1.2  # Fs < Fc: F grows with v, so its max is at v_max
    stribeck = math.exp(-((v / 0.01) ** 2))
    F_max = Fs * stribeck + Fc * (1 - stribeck) + sigma * v
    h = F_max + 3.0 + 0.6 * (ad_max + 25.0 * 2 * delta)
    g = exp.gains
    assert (g.vd_max, g.ad_max) == pytest.approx((vd_max, ad_max), rel=1e-15)
    assert g.h == pytest.approx(h, rel=1e-12)
    assert sc.k == g.k == math.ceil(DEFAULT_ALPHA * 1.25 * h)
    assert sc.gamma == g.gamma == pytest.approx(math.tan(math.pi / 2.5) / delta, rel=1e-14)


@pytest.mark.parametrize("case", ["A", "B", "C"])
def test_designed_gains_with_eq_29s_bounds_are_design_case(case):
    box = UncertaintyBox(ranges={"TL": (1.0, 3.0)})
    e0 = (0.02, -0.1)
    d = design_case(case, box=box, e0=e0)
    g = designed_gains(case, box=box, lam=25.0, e_per=math.pi / 3600, beta=1.25, alpha=DEFAULT_ALPHA, e0=e0,
                       reference_bounds=(1.0, 12 * math.pi))  # fmt: skip
    assert (g.h, g.k_bound, g.k) == (d.h, d.k_bound, d.k)
    assert g.gamma == d.gamma or (math.isnan(g.gamma) and math.isnan(d.gamma))


def test_the_paper_designs_come_out_of_design_keys():
    text = experiment_to_toml(paper_experiment("B-1")).replace("k = 45.0", 'k = "design"')
    assert parse_experiment(text).scenario.k == 45.0  # Appendix B
    text = experiment_to_toml(paper_experiment("C-1")).replace("k = 57.0", 'k = "design"')
    assert parse_experiment(text).scenario.k == 57.0  # Eq. 35
    text = experiment_to_toml(paper_experiment("A-origin")).replace("k = 42.0", 'k = "design"')
    assert parse_experiment(text).scenario.k == 42.0  # Appendix A


@pytest.mark.parametrize(
    ("gear", "plant"),
    [(1.0, dict(J=0.5, sigma=1.0, Fc=8.0)), (2.0, dict(J=0.25, sigma=0.5, Fc=4.0, Fs=2.19 / 2, TL=1.0))],
)
def test_from_model_takes_j_sigma_fc_from_the_mjcf_beside_the_file(tmp_path, monkeypatch, gear, plant):
    folder = tmp_path / "design"
    folder.mkdir()
    (folder / "my_servo.xml").write_text(MJCF.format(J=0.5, sigma=1.0, Fc=8.0, gear=gear))
    path = folder / "exp.toml"
    path.write_text('[model]\nfile = "my_servo.xml"\nfrom_model = true\n')
    monkeypatch.chdir(tmp_path)  # the model file is found beside the experiment, not in the working folder
    exp = read_experiment(Path("design") / "exp.toml")
    assert exp.scenario.plant == NOMINAL.replace(**plant)
    assert exp.box.nominal == exp.scenario.plant and exp.box.upper("J") == pytest.approx(plant["J"] * 1.2, rel=1e-15)
    assert exp.physics.gear == gear and exp.model_path == Path("design") / "my_servo.xml"
    plant_lines = _section(experiment_to_toml(exp), "plant")  # J, sigma, Fc come from the model: left out
    assert [ln.split(" = ")[0] for ln in plant_lines] == ["# J", "Fs", "# Fc", "vs", "# sigma", "TL"]
    assert parse_experiment(experiment_to_toml(exp), base_dir=Path("design")) == exp


def test_a_profile_reference_beside_the_file(tmp_path):
    t = np.linspace(0.0, 2.0, 41)
    (tmp_path / "move.csv").write_text("t,x_d\n" + "".join(f"{float(a)!r},{float(0.1 * a * a)!r}\n" for a in t))
    path = tmp_path / "exp.toml"
    path.write_text('[reference]\nkind = "file"\nfile = "move.csv"\n[run]\nduration = 2.0\n')
    exp = read_experiment(path)
    assert isinstance(exp.signal, ProfileReference)
    np.testing.assert_allclose(exp.signal.evaluate(np.array([0.5, 1.5]))[2], [0.2, 0.2], rtol=1e-12)  # a parabola
    path.write_text('[reference]\nkind = "file"\nfile = "move.csv"\n[run]\nduration = 3.0\n')
    with pytest.raises(UsageError, match=r"exp.toml: \[reference\] duration=3.0 runs past the end of .*move.csv"):
        read_experiment(path)


def test_a_missing_experiment_file(tmp_path):
    with pytest.raises(UsageError, match=r"experiment file '.*none.toml' does not exist; write one with smc-mujoco"):
        read_experiment(tmp_path / "none.toml")


def test_a_syntax_error_at_the_end_of_the_document():
    with pytest.raises(UsageError, match=r"^x.toml:2:\d+: .* \(TOML syntax\)$"):
        parse_experiment('[plant]\nJ = "0.5', source="x.toml")


@pytest.mark.parametrize(("law", "case"), [("atan", "A"), ("sgn", "B"), ("tanh", "")])
def test_the_case_follows_the_law_unless_given(law, case):
    start = "[start]\ne0 = [0.035, 0.0]\n"  # cases B and C are designed for an e(0) off s = 0 (their Omega)
    assert parse_experiment(f'[controller]\nlaw = "{law}"\nk = 45.0\n{start}').scenario.case == case
    assert parse_experiment(f'[controller]\nlaw = "{law}"\ncase = "C"\nk = 45.0\n{start}').scenario.case == "C"


def test_a_case_b_design_on_the_sliding_surface_is_refused():
    with pytest.raises(UsageError, match=r"case B is designed for an initial error off the sliding surface: "
                                         r"design_e0=\(0.0, 0.0\) gives s\(0\) = e2 \+ lambda e1 = 0"):  # fmt: skip
        parse_experiment('[controller]\nlaw = "sgn"\nk = 45.0\n', source="b.toml")


def test_the_example_in_docs_experiments_reads_as_the_design_above():
    import re

    doc = (Path(__file__).resolve().parent.parent / "docs" / "experiments.md").read_text(encoding="utf-8")
    block = re.findall(r"```toml\n(.*?)```", doc, re.S)[0]
    assert (
        parse_experiment(block, source="mine.toml").scenario == parse_experiment(MY_DESIGN, source="mine.toml").scenario
    )


@pytest.mark.parametrize("table", OPTIONAL_TABLES)
def test_docs_experiments_lists_every_key_of_the_optional_tables(table):
    import re

    doc = (Path(__file__).resolve().parent.parent / "docs" / "experiments.md").read_text(encoding="utf-8")
    section = doc.split(f"### [{table}]\n", 1)[1].split("\n\n###", 1)[0].split("\n\nNotes", 1)[0]
    rows = re.findall(r"^\| `(\w+)` \| (.+?) \| .+ \|$", section, flags=re.M)
    assert [k for k, _ in rows] == list(KEYS[table])
    assert [d.replace("\\|", "|") for _, d in rows] == list(KEYS[table].values())
