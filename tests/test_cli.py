from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from smc_mujoco.cli import main


def run_cli(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_design_json_reproduces_the_appendices(capsys):
    code, out, _ = run_cli(capsys, "design", "--case", "A", "--json")
    assert code == 0
    a = json.loads(out)
    assert abs(a["h"] - 32.55) <= 0.01 and abs(a["gamma"] - 141) <= 0.1 and a["k"] == 42
    assert a["unrounded"]["k"] < a["k"] and a["paper"]["h"] == 32.55
    b = json.loads(run_cli(capsys, "design", "--case", "B", "--json")[1])
    assert abs(b["h"] - 44.15) < 0.05 and b["k"] == 45
    c = json.loads(run_cli(capsys, "design", "--case", "C", "--json")[1])
    assert c["k"] == 57


def test_design_table_is_readable(capsys):
    code, out, _ = run_cli(capsys, "design", "--case", "A")
    assert code == 0 and "32.55" in out and "paper" in out


REQUIRED = {
    "scenario", "engine", "friction", "dt", "duration", "steps", "max_abs_e1", "max_abs_e2", "max_abs_s", "max_abs_u",
    "tail_from", "tail_max_abs_e1", "tail_max_abs_e2", "tail_max_abs_u", "wall_s",
}  # fmt: skip


def test_simulate_json_has_the_contract_fields(capsys):
    code, out, err = run_cli(capsys, "simulate", "--scenario", "A-origin", "--duration", "1.5", "--json")
    assert code == 0, err
    res = json.loads(out)
    assert REQUIRED <= set(res)
    assert res["scenario"] == "A-origin" and res["engine"] == "ode" and res["steps"] * res["dt"] == pytest.approx(1.5)
    assert 0 < res["max_abs_e1"] < 3.1416 / 3600  # inside Delta_delta's |e1| bound


def test_simulate_overrides_reach_the_run(capsys):
    common = ("simulate", "--scenario", "B-1", "--duration", "0.3", "--tail-from", "0.2", "--json")
    base = json.loads(run_cli(capsys, *common)[1])
    heavy = json.loads(run_cli(capsys, *common, "--param", "J=0.24")[1])
    # --param reaches the plant: the same numbers as the API run with J = 0.24, and not the nominal ones
    from smc_mujoco.servo.scenario import SCENARIOS
    from smc_mujoco.sim.ode import simulate

    sc = SCENARIOS["B-1"]
    api = simulate(sc.replace(plant=sc.plant.replace(J=0.24)), duration=0.3, tail_from=0.2)
    assert heavy["tail_max_abs_e2"] == float(api.stats["tail_max_abs_e2"][0])
    assert heavy["tv_u_per_s"] == float(api.stats["tv_u"][0]) / 0.3
    assert heavy["tail_max_abs_e2"] != base["tail_max_abs_e2"]
    moved = json.loads(
        run_cli(capsys, "simulate", "--scenario", "B-1", "--duration", "0.3", "--e0", "-0.02,0.1", "--json")[1]
    )
    assert moved["max_abs_e1"] == pytest.approx(0.02, rel=1e-9)  # the sgn law only shrinks |e1| from e1(0)
    capped = json.loads(
        run_cli(capsys, "simulate", "--scenario", "B-1", "--duration", "0.3", "--u-max", "30", "--json")[1]
    )
    assert capped["max_abs_u"] == 30.0


BAD = [
    (["simulate", "--scenario", "Z-9"], "scenario='Z-9'"),
    (["simulate", "--scenario", "A-origin", "--param", "mass=1"], "parameter='mass'"),
    (["simulate", "--scenario", "A-origin", "--param", "J=nan"], "J="),
    (["simulate", "--scenario", "A-origin", "--param", "J=0"], "J="),
    (["simulate", "--scenario", "A-origin", "--param", "J=-0.2"], "J="),
    (["simulate", "--scenario", "A-origin", "--param", "vs=0"], "vs="),
    (["simulate", "--scenario", "A-origin", "--param", "vs=inf"], "vs="),
    (["simulate", "--scenario", "A-origin", "--param", "Fs=-1"], "Fs="),
    (["simulate", "--scenario", "A-origin", "--param", "Fc=-1"], "Fc="),
    (["simulate", "--scenario", "A-origin", "--dt", "0"], "dt="),
    (["simulate", "--scenario", "A-origin", "--dt", "nan"], "dt="),
    (["simulate", "--scenario", "A-origin", "--dt", "abc"], "--dt='abc'"),
    (["simulate", "--scenario", "A-origin", "--duration", "-1"], "duration="),
    (["simulate", "--scenario", "A-origin", "--duration", "inf"], "duration="),
    (["simulate", "--scenario", "A-origin", "--e0", "0.1"], "--e0"),
    (["simulate", "--scenario", "A-origin", "--e0", "a,b"], "--e0"),
    (["simulate", "--scenario", "A-origin", "--e0", "nan,0"], "--e0"),
    (["simulate", "--scenario", "C-1", "--dt", "1e-4"], "unstable"),
    (["simulate", "--scenario", "B-1", "--duration", "1e7"], "GiB"),
    (["simulate", "--scenario", "A-origin", "--law", "bang"], "law='bang'"),
    (["simulate", "--scenario", "A-origin", "--k", "0"], "k="),
    (["simulate", "--scenario", "A-origin", "--engine", "spice"], "engine='spice'"),
    (["simulate", "--scenario", "A-origin", "--friction", "glue"], "friction='glue'"),
    (["design", "--case", "A", "--beta", "1"], "beta="),
    (["design", "--case", "A", "--beta", "0.8"], "beta="),
    (["design", "--case", "Q"], "case='Q'"),
    (["design", "--case", "A", "--alpha", "0.5"], "alpha="),
    (["bogus-command"], "invalid choice"),
]


@pytest.mark.parametrize(("argv", "needle"), BAD, ids=[" ".join(a) for a, _ in BAD])
def test_bad_input_is_one_line_exit_2(capsys, argv, needle):
    code, out, err = run_cli(capsys, *argv)
    assert code == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("smc-mujoco: error: ")
    assert needle in lines[0]
    assert "Traceback" not in err


def test_console_entry_points_agree():
    """The installed command and ``python -m`` run the same code and exit 2 on bad input without a traceback."""
    script = Path(sys.executable).with_name("smc-mujoco")
    assert script.exists(), "the console script is installed beside the interpreter"
    for cmd in ([str(script)], [sys.executable, "-m", "smc_mujoco"]):
        proc = subprocess.run([*cmd, "simulate", "--scenario", "nope"], capture_output=True, text=True, timeout=120)
        assert proc.returncode == 2, cmd
        assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    ok = subprocess.run(
        [sys.executable, "-m", "smc_mujoco", "design", "--case", "B", "--json"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert ok.returncode == 0 and json.loads(ok.stdout)["k"] == 45


def test_weak_gain_and_outside_start_are_warned_not_refused(capsys):
    code, out, err = run_cli(capsys, "simulate", "--scenario", "A-origin", "--k", "30", "--duration", "0.5", "--json")
    assert code == 0 and json.loads(out)["sets"]["Delta"]["inside"] is False  # the weak gain really loses the set
    assert err.count("warning:") == 1 and "Eq. 16" in err
    code, out, err = run_cli(capsys, "simulate", "--scenario", "B-1", "--e0", "0.1,0", "--duration", "0.2", "--json")
    assert code == 0 and "outside Omega" in err
    code, out, err = run_cli(capsys, "simulate", "--scenario", "C-1", "--duration", "0.2", "--json", "--quiet")
    assert code == 0 and err == ""  # C-1 starts in Omega; Delta is where it goes, not where it starts
