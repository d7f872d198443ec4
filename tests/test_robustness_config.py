"""``robustness --config FILE.toml``: the sweep runs the file's design, as every other command does."""

from __future__ import annotations

import json

from smc_mujoco.cli import main

SWEEP = ("--vary", "tau_e=0,2e-3", "--json")


def _sweep(capsys, *argv: str) -> dict:
    code = main(["robustness", *argv, *SWEEP])
    res = json.loads(capsys.readouterr().out)
    assert code == (0 if res["verdict"] == "holds" else 1)  # tau_e = 2 ms breaks a claim of case A
    return res


def test_a_file_equal_to_a_origin_sweeps_as_the_scenario(tmp_path, capsys):
    path = tmp_path / "a.toml"
    assert main(["init", str(path)]) == 0
    capsys.readouterr()
    by_file = _sweep(capsys, "--config", str(path), "--duration", "0.1")
    by_name = _sweep(capsys, "--scenario", "A-origin", "--duration", "0.1")
    assert by_file == by_name
    assert by_file["duration"] == 0.1 and len(by_file["points"]) == 2


def test_the_files_gain_and_horizon_are_the_sweeps(tmp_path, capsys):
    path = tmp_path / "a.toml"
    assert main(["init", str(path)]) == 0
    capsys.readouterr()
    text = path.read_text()
    assert "\nk = 42.0" in text and "\nduration = 5.0" in text
    own = tmp_path / "own.toml"
    own.write_text(text.replace("\nk = 42.0", "\nk = 30.0").replace("\nduration = 5.0", "\nduration = 0.1"))
    res = _sweep(capsys, "--config", str(own))
    assert res["duration"] == 0.1  # no --duration: the file's [run] horizon
    assert res["k_bound"] == 30.0  # min(k, u_max) of the file's controller, not the paper's 42
