"""One-line warnings on stderr for what the theory does not cover; the run goes on."""

from __future__ import annotations

import json

import numpy as np
import pytest

from smc_mujoco.cli import main
from smc_mujoco.servo.scenario import SCENARIOS
from smc_mujoco.theory.design import gain_check


def _warnings(capsys, *argv: str) -> list[str]:
    # --quiet: no progress line, so every line on stderr is a warning (warnings are not progress)
    assert main(["simulate", *argv, "--duration", "0.05", "--json", "--quiet"]) == 0
    out, err = capsys.readouterr()
    assert json.loads(out)["steps"] > 0  # the run went on and reported
    lines = err.splitlines()
    assert all(ln.startswith("smc-mujoco: warning: ") for ln in lines)
    return lines


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_the_papers_scenarios_warn_of_nothing(capsys, name):
    assert _warnings(capsys, "--scenario", name) == []


def test_an_actuator_limit_below_the_gain(capsys):
    (line,) = _warnings(capsys, "--scenario", "A-origin", "--u-max", "20")
    assert "u_max=20 N m is below k=42 N m" in line and "fails under saturation" in line
    assert _warnings(capsys, "--scenario", "A-origin", "--u-max", "42") == []  # u_max = k: the law is not cut


def test_a_gain_that_meets_its_condition_with_no_margin(capsys):
    need = gain_check(SCENARIOS["A-origin"]).k_needed  # 40.69 N m (Eq. 16 at gamma = 141)
    k_tight, k_ok = need * 1.005, need * 1.02
    (line,) = _warnings(capsys, "--scenario", "A-origin", "--k", repr(k_tight))
    assert "with no margin" in line and f"it needs {need:.4g} N m" in line
    assert _warnings(capsys, "--scenario", "A-origin", "--k", repr(k_ok)) == []
    (line,) = _warnings(capsys, "--scenario", "A-origin", "--k", repr(need * 0.99))
    assert "does not meet" in line


def test_a_start_outside_the_designs_starting_set(capsys):
    (line,) = _warnings(capsys, "--scenario", "A-origin", "--e0", "0.01,0")
    assert line.startswith("smc-mujoco: warning: e0=0.01,0 is outside Delta")


def test_compare_warns_too(capsys):
    assert main(["compare", "--scenario", "A-origin", "--u-max", "20", "--duration", "0.02", "--json"]) == 0
    _, err = capsys.readouterr()
    assert "u_max=20 N m is below k=42 N m" in err


def test_numpys_floating_point_warnings_become_one_line_each(capsys):
    """An initial error of 1e306 rad: its margins overflow to -inf (the right answer, far outside); numpy's
    RuntimeWarnings with their source lines become one line that says so, the run goes on."""
    lines = _warnings(capsys, "--scenario", "A-origin", "--e0", "1e306,0")
    overflow = [ln for ln in lines if "beyond the float range" in ln]
    assert overflow == [
        "smc-mujoco: warning: numbers beyond the float range (±1.8e308) became ±inf in smc_mujoco.theory.sets; "
        "the results it reaches say so (inf or nan)"
    ]
    assert any("e0=1e+306,0 is outside Delta" in ln for ln in lines)


def test_other_warnings_and_the_filters_are_left_as_they_were():
    import warnings

    from smc_mujoco.errors import floating_point_notes

    said: list[str] = []
    before = (list(warnings.filters), warnings.showwarning)
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        with floating_point_notes(said.append):
            np.float64(1e308) * np.float64(10)  # overflow: a line
            np.float64(1e308) * np.float64(10)  # the same place again: no second line
            warnings.warn("a deprecation", DeprecationWarning, stacklevel=1)  # not numpy's arithmetic: shown
    assert said == [  # a file outside the package is named by its file name
        "numbers beyond the float range (±1.8e308) became ±inf in test_warnings.py; the results it reaches say so "
        "(inf or nan)"
    ]
    assert [str(w.message) for w in seen] == ["a deprecation"]
    assert (list(warnings.filters), warnings.showwarning) == before
