"""Renamed flags (commands/common.py's add_renamed): the old spelling gives the new flag's value, warns once."""

from __future__ import annotations

import json

import pytest

from smc_mujoco.cli import build_parser, main
from smc_mujoco.commands.renamed import RENAMED


def notice(old: str, new: str) -> str:
    return f"smc-mujoco: warning: {old} is now {new} (the old spelling goes in the next release)\n"


#: (command line before the flag, old spelling, new spelling, the value): every renamed flag.
RENAMES = [
    (["paper", "--out", "results"], "--samples", "--n", "3"),
    (["paper", "--out", "results"], "--search-budget", "--search-plants", "12"),
    (["check", "exp.toml", "--out", "results"], "--search-budget", "--search-plants", "0"),
    (["certify", "--scenario", "A-origin"], "--budget", "--proof-boxes", "500"),
    (["certify", "--scenario", "A-origin"], "--out", "--certificate", "cert.json"),
    (["falsify", "--scenario", "A-origin", "--objective", "max_abs_e1"], "--budget", "--search-plants", "64"),
    (["simulate", "--scenario", "A-origin"], "--out", "--trajectory", "run.csv"),
]
IDS = [f"{r[0][0]} {r[1]}" for r in RENAMES]


def parsed(argv: list[str]) -> dict:
    """The values the command's run() reads (the parser's bookkeeping of spellings left out)."""
    args = vars(build_parser().parse_args(argv))
    return {k: v for k, v in args.items() if k not in ("_spelled", "_renamed_noticed")}


def test_the_notice_is_one_sentence():
    text = RENAMED.format(old="--samples", new="--n")
    assert text == "--samples is now --n (the old spelling goes in the next release)"


@pytest.mark.parametrize(("head", "old", "new", "value"), RENAMES, ids=IDS)
def test_the_old_spelling_reaches_the_code_as_the_new_one(capsys, head, old, new, value):
    new_args = parsed([*head, new, value])
    assert capsys.readouterr().err == ""
    old_args = parsed([*head, old, value])
    assert capsys.readouterr().err == notice(old, new)
    assert old_args == new_args


@pytest.mark.parametrize(("head", "old", "new", "value"), RENAMES, ids=IDS)
def test_the_notice_is_printed_once_however_often_the_old_spelling_is_given(capsys, head, old, new, value):
    twice = parsed([*head, old, value, old, value])
    assert capsys.readouterr().err == notice(old, new)
    assert twice == parsed([*head, new, value])


def test_the_last_spelling_given_wins_and_names_a_bad_value(capsys):
    assert main(["paper", "--samples", "3", "--n", "-1", "--out", "results"]) == 2
    assert capsys.readouterr().err == notice("--samples", "--n") + "smc-mujoco: error: --n -1 must be >= 0\n"
    assert main(["paper", "--n", "3", "--samples", "-1", "--out", "results"]) == 2
    assert capsys.readouterr().err == notice("--samples", "--n") + "smc-mujoco: error: --samples -1 must be >= 0\n"


def test_the_old_spellings_are_not_in_the_help(capsys):
    for command in ("paper", "check", "certify", "falsify", "simulate"):
        with pytest.raises(SystemExit):
            build_parser().parse_args([command, "--help"])
        text = capsys.readouterr().out
        assert "--samples" not in text and "--search-budget" not in text and "--budget" not in text
    with pytest.raises(SystemExit):
        build_parser().parse_args(["certify", "--help"])
    assert "--certificate FILE" in capsys.readouterr().out


def test_a_required_flag_is_satisfied_by_its_old_spelling(capsys):
    args = parsed(["falsify", "--scenario", "A-origin", "--objective", "max_abs_e1", "--budget", "64"])
    assert args["budget"] == 64
    capsys.readouterr()
    assert main(["falsify", "--scenario", "A-origin", "--objective", "max_abs_e1"]) == 2
    assert capsys.readouterr().err == "smc-mujoco: error: the following arguments are required: --search-plants\n"


def test_simulate_out_file_writes_the_trajectory_as_trajectory_does(tmp_path, capsys):
    base = ["simulate", "--scenario", "A-origin", "--duration", "0.01", "--json"]
    assert main([*base, "--trajectory", str(tmp_path / "new.csv")]) == 0
    new = json.loads(capsys.readouterr().out)
    assert main([*base, "--out", str(tmp_path / "old.csv")]) == 0
    out, err = capsys.readouterr()
    assert err.count("--out is now --trajectory") == 1
    assert (tmp_path / "old.csv").read_text() == (tmp_path / "new.csv").read_text()
    old = json.loads(out)
    assert {k: v for k, v in old.items() if k != "wall_s"} == {k: v for k, v in new.items() if k != "wall_s"}


def _timeless(obj):
    if isinstance(obj, dict):
        return {k: _timeless(v) for k, v in obj.items() if k not in ("seconds", "certificate")}
    if isinstance(obj, list):
        return [_timeless(v) for v in obj]
    return obj


def test_certify_budget_and_out_give_the_certificate_the_new_flags_give(tmp_path, capsys):
    base = ["certify", "--scenario", "A-origin", "--json"]
    assert main([*base, "--proof-boxes", "2000", "--certificate", str(tmp_path / "new.json")]) == 0
    new = json.loads(capsys.readouterr().out)
    assert main([*base, "--budget", "2000", "--out", str(tmp_path / "old.json")]) == 0
    out, err = capsys.readouterr()
    assert err == notice("--budget", "--proof-boxes") + notice("--out", "--certificate")
    assert _timeless(json.loads(out)) == _timeless(new)
    assert json.loads((tmp_path / "old.json").read_text()) == json.loads((tmp_path / "new.json").read_text())


def test_paper_samples_and_search_budget_reach_run_paper_as_n_and_search_plants(monkeypatch, capsys):
    import smc_mujoco.outputs.paper as paper

    calls = []

    def fake_run_paper(out, **options):
        options.pop("progress")  # a new printer per run
        calls.append((out, options))
        return {"summary": {}}

    monkeypatch.setattr(paper, "run_paper", fake_run_paper)
    base = ["paper", "--out", "results", "--json", "--quiet"]
    assert main([*base, "--n", "5", "--search-plants", "12"]) == 0
    capsys.readouterr()
    assert main([*base, "--samples", "5", "--search-budget", "12"]) == 0
    assert capsys.readouterr().err == notice("--samples", "--n") + notice("--search-budget", "--search-plants")
    assert calls[0] == calls[1] and calls[0][1]["n_samples"] == 5 and calls[0][1]["search_budget"] == 12


def test_falsify_budget_reaches_the_search_as_search_plants(monkeypatch, capsys):
    import smc_mujoco.studies.falsify as study

    calls = []

    def fake_falsify(sc, objective, budget, **options):
        calls.append((sc, objective, budget, options))
        return {"verdict": {"verdict": "no verdict"}}

    monkeypatch.setattr(study, "falsify", fake_falsify)
    base = ["falsify", "--scenario", "A-origin", "--objective", "max_abs_e1", "--json"]
    assert main([*base, "--search-plants", "80"]) == 0
    capsys.readouterr()
    assert main([*base, "--budget", "80"]) == 0
    assert capsys.readouterr().err == notice("--budget", "--search-plants")
    assert calls[0] == calls[1] and calls[0][2] == 80
