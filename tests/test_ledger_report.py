"""The ledger as a reader sees it: one quantity per claim with its unit and bound, margins in percent of the
bound, no "n/a", the terminal table within 100 columns, one spelling of each set, one rounding of k_critical."""

from __future__ import annotations

import copy
import json
import math
import re

import pytest

from smc_mujoco import cli
from smc_mujoco.files import format_value
from smc_mujoco.studies.ledger import report as ledger_report
from smc_mujoco.theory.design import atan_gain_bound, design_case

#: The quantity's unit of each claim (the paper's units: rad, s, N m; "" for a ratio).
UNITS = {
    "design": "", "delta-invariant": "", "fig2-3-maxima": "rad", "omega-limit-orbit": "", "theta-bounds": "",
    "omega-to-origin": "rad", "tracking-time": "s", "c1-delta-no-chatter": "N m/s", "c1-control-bound": "N m",
    "eq16-gain-bound": "N m",
}  # fmt: skip
#: The set names a user should never read spelled out (the JSON keys may stay ASCII).
ASCII_SETS = re.compile(r"Delta_delta|\b(Delta|Theta|Omega|Gamma)\b")


def _claim(report, key):
    return next(c for c in report["claims"] if c["key"] == key)


def _with_mujoco(report):
    """The report as if both MuJoCo columns had run and given the ODE's numbers (wider cells in the tables)."""
    rep = copy.deepcopy(report)
    for c in rep["claims"]:
        if "ode" in c["columns"]:
            for lab in ("mujoco/callback", "mujoco/native"):
                c["columns"][lab] = copy.deepcopy(c["columns"]["ode"])
    return rep


def test_every_claim_has_its_unit_bound_and_value(quick_report):
    assert {c["key"]: c["unit"] for c in quick_report["claims"]} == UNITS
    for c in quick_report["claims"]:
        assert isinstance(c["bound"], float) and c["bound"] > 0, c["key"]
        headline = c["columns"].get("ode") or c["columns"].get("analytic") or c["columns"]["design"]
        assert c["value"] == headline["value"], c["key"]
        assert c["margin_pct"] == pytest.approx(100 * (c["bound"] - c["value"]) / c["bound"], rel=1e-12), c["key"]
        # the box reports its worst run in the same quantity
        if c["box"] is not None:
            assert isinstance(c["box"]["worst_value"], float), c["key"]


def test_values_are_the_quantities_in_their_units(quick_report, quick_runs):
    tr = quick_runs.nominal["ode"]
    i, j = quick_runs.index("C-1"), quick_runs.index("B-1")
    c8 = _claim(quick_report, "c1-delta-no-chatter")
    # claim 8 is about TV(u)/T in N m/s, against 1 % of B-1's: not a ratio
    assert c8["value"] == pytest.approx(float(tr.stats["tv_u"][i]) / tr.duration, rel=1e-12)
    assert c8["bound"] == pytest.approx(0.01 * float(tr.stats["tv_u"][j]) / tr.duration, rel=1e-12)
    assert c8["value"] > 100  # hundreds of N m/s, as the README quotes
    c9 = _claim(quick_report, "c1-control-bound")
    assert c9["bound"] == 42.0 and 0 < c9["value"] < 42.0
    c3 = _claim(quick_report, "fig2-3-maxima")
    assert c3["value"] == float(tr.stats["max_abs_e1"][quick_runs.index("A-origin")]) and c3["bound"] == 1.5e-4
    assert c3["margin_pct"] < 0  # not reproduced: above the printed maximum
    # claim 2: how far into Δδ's half-width the A runs go; the edge starts sit on its face at t = 0
    c2 = _claim(quick_report, "delta-invariant")
    assert c2["value"] == 1.0 and c2["bound"] == 1.0 and c2["verdict"] == "holds"
    k = quick_runs.index("A-origin")
    e1_part = float(tr.stats["max_abs_e1"][k]) / (math.pi / 3600)
    s_part = max(float(tr.stats["max_s"][k]), -float(tr.stats["min_s"][k])) / (math.pi / 144)
    assert c2["columns"]["ode"]["values"]["A-origin"] == pytest.approx(max(e1_part, s_part), rel=1e-12)
    # claim 10: the gain the analytic check needs, against the Eq. 16 bound, both N m
    c10 = _claim(quick_report, "eq16-gain-bound")
    d = design_case("A")
    assert c10["bound"] == pytest.approx(atan_gain_bound(d.h, d.gamma, d.delta), rel=1e-12)
    assert c10["value"] == quick_report["invariance"]["A-origin"]["k_critical"] and c10["value"] < c10["bound"]
    assert 5 < c10["margin_pct"] < 10


def test_no_na_under_a_verdict_anywhere(quick_report, quick_runs):
    text = json.dumps(quick_report)
    assert '"n/a"' not in text
    rep = _with_mujoco(quick_report)
    for out in (ledger_report.format_table(rep), ledger_report.format_markdown(rep)):
        assert "n/a" not in out
    # claim 10 is checked on the design, the analytic check and the proved bracket of the critical gain;
    # its flagged design's runs are details
    c10 = _claim(quick_report, "eq16-gain-bound")
    assert set(c10["columns"]) == {"design", "analytic", "proof"}
    assert c10["details"]["flagged_runs"]["ode"]["k"] == 35.8
    assert 0 < c10["details"]["flagged_runs"]["ode"]["delta_value"] < 1  # stays in Δδ though flagged


def test_terminal_table_fits_100_columns_and_drops_columns_to_fit(quick_report):
    rep = _with_mujoco(quick_report)
    table = ledger_report.format_table(rep)
    assert max(len(line) for line in table.splitlines()) <= 100
    head = table.splitlines()[0]
    assert head.split() == ["#", "claim", "value", "unit", "bound", "margin", "box", "(ODE)", "MuJoCo", "verdict"]
    for c in rep["claims"]:
        row = next(line for line in table.splitlines() if line.startswith(f"{c['id']} "))
        assert c["key"] in row and format_value(c["value"]) in row
    # narrower: MuJoCo goes first, then the box
    full_width = len(table.splitlines()[0])
    narrow = ledger_report.format_table(rep, width=full_width - 1)
    assert "MuJoCo" not in narrow.splitlines()[0] and "box (ODE)" in narrow.splitlines()[0]
    assert max(len(line) for line in narrow.splitlines()) <= full_width - 1
    narrower = ledger_report.format_table(rep, width=len(narrow.splitlines()[0]) - 1)
    assert "box" not in narrower.splitlines()[0] and "verdict" in narrower.splitlines()[0]


def test_sets_are_spelled_as_the_paper_writes_them(quick_report):
    rep = _with_mujoco(quick_report)
    for out in (ledger_report.format_table(rep), ledger_report.format_markdown(rep)):
        assert not ASCII_SETS.search(out), ASCII_SETS.search(out)
    for c in quick_report["claims"]:
        for text in (c["title"], c["paper"], c["tolerance"], c["quantity"], *c["notes"]):
            assert not ASCII_SETS.search(text), (c["key"], text)
    md = ledger_report.format_markdown(rep)
    assert "Δδ" in md and "Ω" in md and "Θ" in md and "Γ" in md


def test_markdown_rows_carry_unit_bound_and_margin_percent(quick_report):
    md = ledger_report.format_markdown(quick_report).splitlines()
    row = next(line for line in md if line.startswith("| 9 |"))
    c9 = _claim(quick_report, "c1-control-bound")
    assert f"| N m | ≤ 42 N m | {format_value(c9['value'])} N m (holds) |" in row
    assert f"| {c9['margin_pct']:.1f} % | **holds** |" in row
    row = next(line for line in md if line.startswith("| 1 |"))
    assert "| 1 | ≤ 0.002 |" in row


def test_k_critical_reads_the_same_in_the_invariance_command_and_the_report(quick_report, capsys):
    assert cli.main(["invariance", "--scenario", "A-origin", "--k", "38"]) == 0
    printed = re.search(r"k_critical = (\S+) N m", capsys.readouterr().out).group(1)
    c10 = _claim(quick_report, "eq16-gain-bound")
    assert printed == format_value(c10["value"]) == "37.65"
    row = next(line for line in ledger_report.format_table(quick_report).splitlines() if line.startswith("10 "))
    assert f" {printed} " in row
    md = ledger_report.format_markdown(quick_report)
    assert f"| A-origin | 42 | yes | {printed} |" in md
    assert f"needs only k > {printed} N m" in " ".join(c10["notes"])


def test_a_value_that_is_its_bound_says_so_in_the_margin_cell(quick_report):
    """Claim 2's edge starts lie on Δδ's face and claim 5's ratio is 1 at t = 0: the margin is the bound itself,
    which the cell says instead of a bare 0.0 %; a margin that is not the bound keeps its plain percent."""
    c2 = _claim(quick_report, "delta-invariant")
    assert c2["value"] == c2["bound"] == 1.0
    md = ledger_report.format_markdown(quick_report).splitlines()
    assert "| 0.0 % (value = bound) | **holds** |" in next(line for line in md if line.startswith("| 2 |"))
    table = ledger_report.format_table(quick_report).splitlines()
    assert "= bound" in next(line for line in table if line.startswith("2 "))
    assert "= bound" not in next(line for line in table if line.startswith("9 "))
    assert "(value = bound)" not in next(line for line in md if line.startswith("| 9 |"))
