"""One exit-code policy for verdicts (docs/errors.md, "Exit codes"): 0 every verdict holds, 1 a verdict fails,
2 bad input, 3 a simulation or write fault, 130 / 143 interrupted; each command that gives verdicts tested
both ways, and the table in the docs naming a test for every command."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from smc_mujoco.cli import main
from smc_mujoco.commands import COMMANDS

ROOT = Path(__file__).resolve().parent.parent
MC = ["montecarlo", "--scenario", "A-origin", "--n", "4", "--duration", "0.3", "--json", "--quiet"]
FALSIFY = ["falsify", "--scenario", "A-origin", "--search-plants", "64", "--duration", "0.3", "--json", "--quiet"]
SWEEP = ["robustness", "--scenario", "A-origin", "--duration", "0.3", "--json", "--quiet"]


def _run(capsys, argv: list[str]) -> tuple[int, dict]:
    code = main(argv)
    out, _ = capsys.readouterr()
    return code, json.loads(out)


def test_montecarlo_exits_1_when_a_run_leaves_the_set_it_started_in(capsys):
    code, res = _run(capsys, MC)
    assert code == 0 and res["verdict"] == "holds"
    assert {n: r["verdict"] for n, r in res["sets"].items()} == {"Gamma": "holds", "Delta": "holds"}
    code, res = _run(capsys, [*MC, "--k", "30"])  # below Eq. 16's 40.69 N m: runs leave Delta
    assert code == 1 and res["verdict"] == "fails"
    d = res["sets"]["Delta"]
    assert d["verdict"] == "fails" and d["n_left"] > 0 and d["stayed_inside"] < 1.0


def test_montecarlo_case_b_judges_theta_by_its_bounds_where_the_theory_reaches(capsys):
    code, res = _run(capsys, ["montecarlo", "--scenario", "B-1", "--n", "4", "--duration", "0.3", "--json", "--quiet"])
    theta = res["sets"]["Theta"]
    # the one-sided set's face s = 0 is crossed by the discrete sgn law's chatter: not the claim
    assert theta["stayed_inside"] == 0.0 and theta["bounds_hold_s0_above_chatter"] == 1.0
    assert code == 0 and theta["verdict"] == "holds" and res["sets"]["Omega"]["verdict"] == "holds"


def test_falsify_exits_1_when_a_run_it_found_leaves_the_objectives_set(capsys):
    code, res = _run(capsys, [*FALSIFY, "--objective", "set_margin:Delta"])
    v = res["verdict"]
    assert code == 0 and v["verdict"] == "holds" and v["broken"] == 0 and v["covered"] > 64
    code, res = _run(capsys, [*FALSIFY, "--objective", "set_margin:Delta", "--k", "30"])
    v = res["verdict"]
    assert code == 1 and v["verdict"] == "falsified" and 0 < v["broken"] <= v["covered"]
    assert res["worst"]["value"] < 0  # the worst run replayed is one that left
    code, res = _run(capsys, [*FALSIFY, "--objective", "max_abs_e1", "--k", "30"])
    assert code == 0 and res["verdict"]["verdict"] is None  # no bound to break: no verdict


def test_robustness_exits_1_when_a_claim_fails_at_a_swept_point(capsys):
    code, res = _run(capsys, [*SWEEP, "--vary", "tau_e=0,1e-4"])
    assert code == 0 and res["verdict"] == "holds" and res["first_failing"] is None
    code, res = _run(capsys, [*SWEEP, "--vary", "delay=0,1"])  # case A loses Delta at one sample of delay
    assert code == 1 and res["verdict"] == "fails" and res["first_failing"]["values"] == {"delay": 1}


@pytest.mark.parametrize(("counts", "code"), [({"holds": 9, "not reproduced": 1}, 0), ({"holds": 8, "fails": 1,
                                              "not reproduced": 1}, 1)])  # fmt: skip
def test_paper_exits_1_when_a_claim_fails_but_not_for_a_figure_not_reproduced(tmp_path, monkeypatch, capsys, counts,
                                                                             code):  # fmt: skip
    """The ledger itself takes a minute: its summary is given, the command's reading of it is what is tested."""
    seen = {}

    def ledger(out, **kw):
        seen["out"] = out
        return {"summary": {"holds": 0, "fails": 0, "not reproduced": 0, "not run": 0} | counts}

    monkeypatch.setattr("smc_mujoco.outputs.paper.run_paper", ledger)
    assert main(["paper", "--out", str(tmp_path / "p"), "--json"]) == code
    assert json.loads(capsys.readouterr().out)["summary"]["fails"] == counts.get("fails", 0)
    assert seen["out"] == str(tmp_path / "p")


def test_simulate_measures_and_exits_0_when_its_run_leaves_a_set(capsys):
    code, res = _run(capsys, ["simulate", "--scenario", "A-origin", "--k", "30", "--duration", "0.3", "--json",
                              "--quiet"])  # fmt: skip
    assert code == 0 and res["sets"]["Delta"]["inside"] is False


ROW = re.compile(r"^\| `smc-mujoco ([a-z, `-]+)` \| (.+?) \| `(tests/[^`]+)` \|$")


def test_the_exit_code_table_names_every_command_and_a_test_that_exists():
    text = (ROOT / "docs" / "errors.md").read_text(encoding="utf-8")
    rows = [m.groups() for line in text.splitlines() if (m := ROW.match(line))]
    named: list[str] = []
    for commands, _, test in rows:
        named += [c.strip(" `").removeprefix("smc-mujoco ") for c in commands.split(",")]
        path, _, name = test.partition("::")
        assert re.search(rf"^def {re.escape(name)}\(", (ROOT / path).read_text(), flags=re.M), test
    assert sorted(named) == sorted(COMMANDS)


def test_an_internal_error_keeps_its_traceback_and_exits_70_not_1(monkeypatch, capsys):
    from smc_mujoco import cli

    def bug(argv=None):
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr(cli, "main", bug)
    with pytest.raises(SystemExit) as info:
        cli.console_main()
    assert info.value.code == 70
    err = capsys.readouterr().err
    assert "Traceback (most recent call last)" in err and "ZeroDivisionError: a bug" in err
    assert err.splitlines()[-1] == "smc-mujoco: internal error (a bug; please report it with the traceback above)"
