"""The table of bad inputs and faults in docs/errors.md, run row by row, plus Ctrl-C and reproducibility."""

from __future__ import annotations

import codecs
import json
import os
import re
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from smc_mujoco.cli import main

DOC = Path(__file__).resolve().parent.parent / "docs" / "errors.md"
ROW = re.compile(r"^\| (\d+) \| (.+?) \| `smc-mujoco ([^`]+)` \| (\d) \| `(.+)` \|$")


def table_rows() -> list[tuple[int, str, str, int, str]]:
    rows = []
    for line in DOC.read_text(encoding="utf-8").splitlines():
        m = ROW.match(line)
        if m:
            rows.append((int(m[1]), m[2], m[3], int(m[4]), m[5]))
    return rows


ROWS = table_rows()


def test_the_table_is_complete():
    assert len(ROWS) >= 25
    assert [r[0] for r in ROWS] == list(range(1, len(ROWS) + 1))


def make_fixtures(folder: Path) -> None:
    (folder / "afile").write_text("a regular file\n")
    (folder / "notes.txt").write_text("not a recording\n")
    (folder / "garbage.rrd").write_bytes(bytes(range(256)) * 2)
    (folder / "bad.xml").write_text("<mujoco><worldbody>\n")
    (folder / "nojoint.xml").write_text('<mujoco><worldbody><body><geom size="0.1"/></body></worldbody></mujoco>\n')
    (folder / "empty").mkdir()
    (folder / "empty.toml").write_text("# an experiment of defaults: the paper's A-origin\n")
    (folder / "escape.toml").write_text('[run]\nname = "../escaped"\nduration = 0.1\n')
    (folder / "deep.toml").write_text("x = " + "[" * 20_000 + "]" * 20_000 + "\n")
    (folder / "bigint.toml").write_text("[controller]\nk = " + "4" * 5001 + "\n")
    (folder / "deep.json").write_text("[" * 100_000 + "]" * 100_000 + "\n")
    (folder / "bigint.json").write_text(
        '{"format": "smc-mujoco invariance certificate 1", "design": {"k": ' + "4" * 5001 + "}}\n"
    )
    with open(folder / "huge.csv", "wb") as fh:  # 65 MiB that take no space: a file with a hole
        fh.truncate(65 * 2**20)
    (folder / "huge.toml").write_text('[reference]\nkind = "file"\nfile = "huge.csv"\n')
    (folder / "spike.csv").write_text("0,0\n0.1,1e300\n0.2,0\n0.3,0\n")
    (folder / "design.toml").write_text("[run]\nduration = 2.0\n")
    (folder / "spike.toml").write_text('[reference]\nkind = "file"\nfile = "spike.csv"\n[run]\nduration = 0.2\n')
    # identify's: bench files, and a log of 12 good samples in CSV and JSON, one with a NaN
    bench = "[bench]\nmass = 0.49\nlength = 0.1\n"
    (folder / "bench.toml").write_text(bench + "kp = 400\nvin = 7.4\n")
    (folder / "nokp.toml").write_text(bench + "vin = 7.4\n")
    (folder / "heavy.toml").write_text("[bench]\nmass = 0.6\nlength = 0.1\n")
    rows = [(0.005 * i, 0.001 * i, 0.1) for i in range(12)]
    (folder / "good.csv").write_text("t,position,goal_position\n" + "".join(f"{t},{q},{g}\n" for t, q, g in rows))
    (folder / "nan.csv").write_text((folder / "good.csv").read_text().replace("0.001,0.1", "nan,0.1", 1))
    entries = [{"timestamp": t, "position": q, "goal_position": g} for t, q, g in rows]
    (folder / "good.json").write_text(json.dumps({"kp": 400, "vin": 7.4, "mass": 0.49, "length": 0.1,
                                                  "entries": entries}))  # fmt: skip


def listing(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*")}


@pytest.mark.parametrize(("number", "what", "command", "code", "needle"), ROWS, ids=[f"{r[0]}-{r[1]}" for r in ROWS])
def test_table_row(tmp_path, monkeypatch, capsys, number, what, command, code, needle):
    make_fixtures(tmp_path)
    monkeypatch.chdir(tmp_path)
    before = listing(tmp_path)
    got = main(shlex.split(command))
    out, err = capsys.readouterr()
    assert got == code, f"row {number} ({what}): exit {got}, stderr {err!r}"
    assert out == "", f"row {number}: nothing goes to stdout on failure"
    lines = [ln for ln in err.splitlines() if not ln.startswith("smc-mujoco: warning: ")]
    assert len(lines) == 1, f"row {number}: expected one line, got {err!r}"
    prefix = "smc-mujoco: error: " if code == 2 else "smc-mujoco: simulation failed: "
    assert lines[0].startswith(prefix)
    assert needle in lines[0], f"row {number}: {needle!r} not in {lines[0]!r}"
    assert "Traceback" not in err
    assert listing(tmp_path) == before, f"row {number} left files behind: {listing(tmp_path) - before}"


def _json_numbers(text: str) -> dict:
    data = json.loads(text)

    def strip(obj):
        if isinstance(obj, dict):
            return {k: strip(v) for k, v in obj.items() if "wall" not in k and "per_s" not in k}
        if isinstance(obj, list):
            return [strip(v) for v in obj]
        return obj

    return strip(data)


@pytest.mark.parametrize(
    "argv",
    [
        ["simulate", "--scenario", "C-1", "--duration", "0.5", "--json"],
        ["montecarlo", "--scenario", "A-origin", "--n", "20", "--seed", "3", "--duration", "0.2", "--json"],
    ],
)
def test_same_command_same_numbers(capsys, argv):
    assert main(argv) == 0
    first = capsys.readouterr().out
    assert main(argv) == 0
    second = capsys.readouterr().out
    assert _json_numbers(first) == _json_numbers(second)


def _paper_process(out: Path) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "smc_mujoco", "paper", "--quick", "--no-mujoco", "--out", str(out)]
    env = dict(os.environ, CI="1")
    # a shell that starts jobs in the background may hand down SIGINT ignored; Ctrl-C is what we test
    return subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )  # fmt: skip


def _wait_for(predicate, proc: subprocess.Popen, timeout: float) -> None:
    t0 = time.monotonic()
    while not predicate():
        assert proc.poll() is None, "paper finished before it could be interrupted"
        assert time.monotonic() - t0 < timeout, "paper did not reach the point to interrupt"
        time.sleep(0.05)


def _assert_complete(out: Path) -> list[str]:
    """Every file under ``out`` is complete: recordings read back, PNGs decode, the report parses."""
    import matplotlib.image
    from rerun.chunk import RrdReader

    names = sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file())
    for name in names:
        path = out / name
        assert not name.endswith(".part") and not path.name.startswith("."), f"temporary file left: {name}"
        if name.endswith(".rrd"):
            assert sum(1 for _ in RrdReader(str(path)).stream()) > 0
        elif name.endswith(".png"):
            assert matplotlib.image.imread(path).size > 0
        elif name.endswith(".json"):
            json.loads(path.read_text())
    return names


@pytest.mark.parametrize("when", ["while simulating", "while writing"])
def test_sigint_during_paper_leaves_complete_files_or_none(tmp_path, when):
    out = tmp_path / "results"
    proc = _paper_process(out)
    try:
        if when == "while simulating":
            _wait_for(lambda: out.is_dir(), proc, timeout=120)
            time.sleep(1.0)
        else:
            _wait_for(lambda: out.is_dir() and any(out.glob("*.rrd")), proc, timeout=240)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    last = err.strip().splitlines()[-1]
    assert last.startswith("smc-mujoco: interrupted: ")
    assert "Traceback" not in err
    names = _assert_complete(out)
    assert "report.json" not in names  # the report is written last
    if when == "while writing":
        assert any(n.endswith(".rrd") for n in names) and "complete file(s)" in last
    else:  # the outputs are written only after every simulation
        assert names == [] and "nothing was written" in last


FILE_ROW = re.compile(r"^\| (E\d+) \| (.+?) \| `([^`]+)` \| `(.+)` \| `(.+)` \|$")
FILE_ROWS = [m.groups() for line in DOC.read_text(encoding="utf-8").splitlines() if (m := FILE_ROW.match(line))]


def test_the_file_table_is_complete():
    assert len(FILE_ROWS) >= 30
    assert [r[0] for r in FILE_ROWS] == [f"E{i}" for i in range(1, len(FILE_ROWS) + 1)]


@pytest.mark.parametrize(("number", "what", "name", "content", "needle"), FILE_ROWS, ids=[r[0] for r in FILE_ROWS])
def test_file_row(tmp_path, monkeypatch, number, what, name, content, needle):
    from smc_mujoco.errors import UsageError
    from smc_mujoco.servo.references import read_profile
    from smc_mujoco.sim.experiment import read_experiment
    from smc_mujoco.sim.mujoco.physics import read_servo_physics

    monkeypatch.chdir(tmp_path)
    Path(name).write_bytes(codecs.escape_decode(content.encode("utf-8"))[0] + b"\n")  # \n and \xNN: bytes
    reader = {".toml": read_experiment, ".csv": read_profile, ".xml": read_servo_physics}[Path(name).suffix]
    with pytest.raises(UsageError, match=re.escape(needle)) as info:
        reader(name)
    message = str(info.value)
    assert "\n" not in message, f"row {number} ({what}): more than one line"
    assert needle in message, f"row {number} ({what}): {needle!r} not in {message!r}"
    assert message.startswith(name) or message.startswith(f"model file {name!r}"), f"row {number}: {message!r}"
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]


def test_every_test_the_tables_name_exists():
    """The tables point to the tests that run their rows: each file exists, and each function named in it."""
    root = DOC.parent.parent
    refs = re.findall(r"`(tests/test_\w+\.py)(?:::(\w+))?`", DOC.read_text(encoding="utf-8"))
    assert len(refs) >= 20
    for path, name in refs:
        text = (root / path).read_text(encoding="utf-8")
        assert not name or re.search(rf"^def {name}\(", text, flags=re.M), f"{path}::{name} does not exist"


LOG_ROW = re.compile(r"^\| (L\d+) \| (.+?) \| `([^`]+)` \| `(.*)` \| `(.+)` \|$")
LOG_ROWS = [m.groups() for line in DOC.read_text(encoding="utf-8").splitlines() if (m := LOG_ROW.match(line))]


def test_the_log_table_is_complete():
    assert len(LOG_ROWS) >= 15
    assert [r[0] for r in LOG_ROWS] == [f"L{i}" for i in range(1, len(LOG_ROWS) + 1)]


@pytest.mark.parametrize(("number", "what", "name", "content", "needle"), LOG_ROWS, ids=[r[0] for r in LOG_ROWS])
def test_log_row(tmp_path, monkeypatch, number, what, name, content, needle):
    from smc_mujoco.errors import UsageError
    from smc_mujoco.sim.bench.logs import read_log

    monkeypatch.chdir(tmp_path)
    Path(name).write_text(content.replace("\\n", "\n") + "\n", encoding="utf-8")
    with pytest.raises(UsageError, match=re.escape(needle)) as info:
        read_log(name)
    message = str(info.value)
    assert "\n" not in message, f"row {number} ({what}): more than one line"
    assert message.startswith(name), f"row {number}: {message!r}"
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]
