"""Output names from the input are plain names: every writer keeps its files inside ``--out`` or the file named.

A name that an experiment file gives (``[run] name``, the recording's name in ``check``) is refused when the
file is read, before any run, by every command that reads the file; the writers that build a file name from a
name (``check``, ``paper``) go through :func:`smc_mujoco.files.output_in`, which refuses it too.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from smc_mujoco.cli import main
from smc_mujoco.errors import PLAIN_NAME, UsageError
from smc_mujoco.files import output_in

#: (TOML string of the name, why it is refused): escapes, absolute paths, the empty name and its relatives.
HOSTILE = [
    ('"../escaped"', "a path, not a name"),
    ('"/ABS"', "a path, not a name"),  # made absolute below, inside the test's own folder
    ('"sub/x"', "a path, not a name"),
    ('"..\\\\escaped"', "a path, not a name"),
    ('""', "empty"),
    ('"."', "a folder, not a name"),
    ('".."', "a folder, not a name"),
    ('".hidden"', "hidden (it starts with '.')"),
    ('"a\\nb"', "a name with a control character"),
    ('"a\\u0000b"', "a name with a control character"),
    ('"' + "x" * 101 + '"', "longer than 100 bytes"),
]

#: Every command that reads an experiment file and writes files, with its outputs inside ``out/``.
WRITERS = [
    ["check", "exp.toml", "--out", "out", "--n", "0", "--search-plants", "0", "--no-mujoco"],
    ["simulate", "--config", "exp.toml", "--rrd", "out/run.rrd"],
    ["simulate", "--config", "exp.toml", "--trajectory", "out/run.parquet"],
    ["montecarlo", "--config", "exp.toml", "--n", "2", "--out", "out/mc", "--figures", "out/figs"],
    ["robustness", "--config", "exp.toml", "--vary", "tau_e=0,1e-3", "--out", "out/rob"],
    ["certify", "--config", "exp.toml", "--certificate", "out/cert.json"],
    ["compare", "--config", "exp.toml"],
    ["falsify", "--config", "exp.toml", "--objective", "max_abs_e1", "--search-plants", "64"],
    ["design", "--config", "exp.toml"],
    ["invariance", "--config", "exp.toml"],
]


def _tree(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*")}


@pytest.mark.parametrize(("name", "why"), HOSTILE, ids=[h[1] + " " + h[0][:12] for h in HOSTILE])
@pytest.mark.parametrize("argv", WRITERS, ids=[" ".join(w[:2]) for w in WRITERS])
def test_a_hostile_name_is_refused_when_the_file_is_read(tmp_path, monkeypatch, capsys, argv, name, why):
    work = tmp_path / "work"
    work.mkdir()
    if name == '"/ABS"':
        name = json.dumps(str(tmp_path / "ABS"))
    (work / "exp.toml").write_text(f"[run]\nname = {name}\nduration = 0.1\n", encoding="utf-8")
    monkeypatch.chdir(work)
    before = _tree(tmp_path)
    assert main(argv) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert err.count("\n") == 1 and err.startswith("smc-mujoco: error: exp.toml: [run] name="), err
    assert f" is {why}; allowed: {PLAIN_NAME}" in err
    assert _tree(tmp_path) == before, "a refused name left files behind"


@pytest.mark.parametrize(("name", "why"), HOSTILE[:1] + HOSTILE[2:], ids=[h[1] for h in HOSTILE[:1] + HOSTILE[2:]])
def test_a_name_that_would_leave_the_folder_is_refused_by_the_writers_path(tmp_path, name, why):
    value = json.loads(name)
    with pytest.raises(UsageError, match=f"output name=.* is {re.escape(why)}"):
        output_in(tmp_path, value, ".rrd")
    with pytest.raises(UsageError, match="is a path, not a name"):
        output_in(tmp_path, str(tmp_path / "ABS"), ".rrd")
    assert output_in(tmp_path, "A-origin", ".rrd") == tmp_path / "A-origin.rrd"
    assert output_in(tmp_path, "my design v2", ".rrd") == tmp_path / "my design v2.rrd"


def test_the_default_name_is_the_files_stem_when_it_is_plain(tmp_path):
    from smc_mujoco.sim.experiment import read_experiment

    (tmp_path / "my design.toml").write_text("[run]\nduration = 0.1\n")
    (tmp_path / ".hidden.toml").write_text("[run]\nduration = 0.1\n")
    assert read_experiment(tmp_path / "my design.toml").scenario.name == "my design"
    assert read_experiment(tmp_path / ".hidden.toml").scenario.name == "experiment"


def test_every_writer_with_a_plain_name_writes_inside_its_output_only(tmp_path, monkeypatch, capsys):
    """The writers that are cheap to run, each from an empty folder: every file they leave is under ``out/``."""
    work = tmp_path / "work"
    work.mkdir()
    (work / "exp.toml").write_text('[run]\nname = "mine"\nduration = 0.1\nengine = "ode"\n', encoding="utf-8")
    monkeypatch.chdir(work)
    for argv in [WRITERS[1], WRITERS[2], WRITERS[3][:-2], WRITERS[5], ["init", "out/new.toml"]]:  # figures aside
        before = _tree(tmp_path)
        assert main([*argv, "--quiet"] if argv[0] in ("simulate", "montecarlo") else argv) in (0, 1), argv
        new = _tree(tmp_path) - before
        assert new and all(p == "work/out" or p.startswith("work/out/") for p in new), (argv, new)
    capsys.readouterr()
