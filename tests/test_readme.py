"""The README's Python blocks run as written, in order, in an empty folder: the quickstart cannot rot."""

from __future__ import annotations

import re
from pathlib import Path

README = Path(__file__).resolve().parent.parent / "README.md"
BLOCKS = re.findall(r"^```python\n(.*?)^```$", README.read_text(encoding="utf-8"), flags=re.M | re.S)


def test_the_readme_has_the_python_quickstart():
    assert len(BLOCKS) >= 2
    assert any("read_experiment" in b for b in BLOCKS) and any('engine="mujoco"' in b for b in BLOCKS)


def test_the_readmes_python_blocks_run(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    namespace: dict[str, object] = {"__name__": "readme"}
    for block in BLOCKS:
        exec(compile(block, str(README), "exec"), namespace)  # noqa: S102 - the README's own code
    out = capsys.readouterr().out
    assert "A-origin 42.0 0.24" in out  # the template reads back as the paper's case A, its box ±20 %
    diff = float(re.search(r"MuJoCo - ODE: (\S+)", out)[1])
    assert diff < 1e-14  # the engines agree to rounding
    assert re.search(r"^Gamma True$", out, flags=re.M) and re.search(r"^Delta True$", out, flags=re.M)
    assert (tmp_path / "my_design.toml").is_file()
