"""The faults table in docs/errors.md, run row by row, and the temporaries' identity and clean-up.

Each row names how its fault is made; the faults are real where the machine allows it without
privileges (the file size limit, /dev/full, a closed pipe, signals) and, where the test runs as
root and may mount, a small tmpfs and a read-only remount; a refused rename or sync is made by
replacing ``os.replace`` / ``os.fsync``.
"""

from __future__ import annotations

import contextlib
import errno
import fnmatch
import json
import os
import re
import shlex
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from smc_mujoco import files
from smc_mujoco.cli import main
from smc_mujoco.errors import UsageError

DOC = Path(__file__).resolve().parent.parent / "docs" / "errors.md"
ROW = re.compile(
    r"^\| (F\d+) \| (.+?) \| `([^`]+)` \| `smc-mujoco ([^`]+)` \| `([^`]+)` \| (\d+) \| `(.+)` \|$"
)


def fault_rows() -> list[tuple[str, str, str, str, str, int, str]]:
    rows = []
    for line in DOC.read_text(encoding="utf-8").splitlines():
        m = ROW.match(line)
        if m:
            rows.append((m[1], m[2], m[3], m[4], m[5], int(m[6]), m[7]))
    return rows


ROWS = fault_rows()

# the faults table's rows run the same command first without its output (compiled code loaded,
# numba's cache written), then with the limit: the limit then meets the output, not the cache
_LIMITED = """
import contextlib, io, resource, signal, sys
from smc_mujoco.cli import main
limit, argv = int(sys.argv[1]), sys.argv[2:]
i = argv.index("--rrd")
with contextlib.redirect_stdout(io.StringIO()):
    assert main(argv[:i] + argv[i + 2:]) == 0
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
raise SystemExit(main(argv))
"""


@dataclass(frozen=True)
class Result:
    """What a run gave: exit code, stdout and stderr."""

    code: int
    out: str
    err: str


def _env() -> dict[str, str]:
    env = dict(os.environ, CI="1", PYTHONPATH=str(Path(__file__).resolve().parent.parent))
    env.pop("RUST_LOG", None)
    return env


def _process(argv: list[str], cwd: Path, **kw) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "smc_mujoco", *argv], cwd=cwd, env=_env(), text=True,
        stdout=kw.pop("stdout", subprocess.PIPE), stderr=subprocess.PIPE,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL), **kw,
    )  # fmt: skip


def _finish(proc: subprocess.Popen, timeout: float = 180) -> Result:
    try:
        out, err = proc.communicate(timeout=timeout)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return Result(proc.returncode, out or "", err)


def _wait_for(predicate, proc: subprocess.Popen, what: str, timeout: float = 240, step: float = 0.05) -> None:
    t0 = time.monotonic()
    while not predicate():
        assert proc.poll() is None, f"the command ended before {what}: {proc.stderr.read()!r}"
        assert time.monotonic() - t0 < timeout, f"no {what} after {timeout} s"
        time.sleep(step)


def _mount(point: Path, *options: str) -> None:
    point.mkdir()
    if os.geteuid() != 0:
        pytest.skip("mounting a small filesystem needs root")
    got = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=3m", "tmpfs", str(point)], capture_output=True, text=True
    )
    if got.returncode != 0:
        pytest.skip(f"this machine does not allow mounting a tmpfs: {got.stderr.strip()}")
    for option in options:
        subprocess.run(["mount", "-o", f"remount,{option}", str(point)], check=True)


@contextlib.contextmanager
def _mounted(point: Path, *options: str) -> Iterator[None]:
    try:
        _mount(point, *options)
        yield
    finally:
        if point.is_mount():
            subprocess.run(["umount", str(point)], check=True)


def _processes(field: int, value: int) -> list[int]:
    """The live processes whose /proc stat ``field`` (counted after the name: 1 parent, 3 session) is ``value``."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        with contextlib.suppress(OSError):
            fields = stat.read_text().rpartition(")")[2].split()
            if int(fields[field]) == value and fields[0] != "Z":
                found.append(int(stat.parent.name))
    return found


def _children(pid: int) -> list[int]:
    return _processes(1, pid)


def _in_session(sid: int) -> list[int]:
    return _processes(3, sid)


def _terminated(proc: subprocess.Popen, seen: str) -> Result:
    """SIGTERM to ``proc`` (started in a session of its own) now; its result once it has ended, and no
    process it started, at any time, outlives it."""
    assert _children(proc.pid), "no worker process found"
    proc.send_signal(signal.SIGTERM)
    got = _finish(proc)
    t0 = time.monotonic()  # the resource tracker ends when its pipe closes, a moment after
    while _in_session(proc.pid) and time.monotonic() - t0 < 30:
        time.sleep(0.05)
    assert not _in_session(proc.pid), "processes the run started outlived it"
    return Result(got.code, got.out, seen + got.err)


@contextlib.contextmanager
def _run_row(made_by: str, argv: list[str], folder: Path, monkeypatch, capsys) -> Iterator[Result]:
    """Make the fault ``made_by`` names, run ``argv`` in ``folder`` and yield the result while the fault lasts."""
    yield from _faulted(made_by, argv, folder, monkeypatch, capsys)


def _fill(path: Path, *, leave: int) -> None:
    """Write zeros to ``path`` until its filesystem is full, then give back the last ``leave`` bytes."""
    block = bytes(1 << 16)
    with open(path, "wb") as fh:
        try:
            while True:
                fh.write(block)
                fh.flush()
        except OSError as exc:
            assert exc.errno == errno.ENOSPC, exc
        size = os.fstat(fh.fileno()).st_size
        fh.truncate(max(0, size - leave))


#: Files a row's command reads, written into its folder before it runs (not outputs: the check ignores them).
FIXTURES = {"exp.toml": "[run]\nduration = 2.0\n"}


def _in_process(made_by: str, argv: list[str], folder: Path, monkeypatch, capsys) -> Iterator[Result]:
    """The command run in this process with ``os.replace`` refused or ``os.fsync`` failing in ``folder``."""
    if made_by.startswith("os.replace"):
        real = os.replace

        def refused(src, dst, *a, **kw):
            if Path(dst).resolve().is_relative_to(folder.resolve()):
                raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(dst))
            return real(src, dst, *a, **kw)

        monkeypatch.setattr(os, "replace", refused)
    else:

        def failing(fd):
            raise OSError(errno.EIO, os.strerror(errno.EIO))

        monkeypatch.setattr(os, "fsync", failing)
    monkeypatch.chdir(folder)
    code = main(argv)
    out, err = capsys.readouterr()
    yield Result(code, out, err)


def _sigterm_once_workers_run(argv: list[str], folder: Path) -> Result:
    """The command, sent SIGTERM once it says its workers run."""
    proc = _process(argv, folder, start_new_session=True)
    seen = []
    while not any("in worker processes" in line for line in seen):
        line = proc.stderr.readline()
        assert line, f"the command ended before its workers started: {''.join(seen)!r}"
        seen.append(line)
    return _terminated(proc, "".join(seen))


def _leave_a_temporary(killed: list[str], folder: Path) -> None:
    """Run ``killed`` and SIGKILL it while its temporary file exists (a few tries: it lives a fraction of a second)."""
    out = folder / (killed[killed.index("--out") + 1] if "--out" in killed else Path(killed[-1]).parent)
    for _ in range(5):  # the temporary lives a fraction of a second: a run may rename it first
        proc = _process(killed, folder)
        t0 = time.monotonic()
        while proc.poll() is None and not (out.is_dir() and any(out.glob(".*.part"))):
            assert time.monotonic() - t0 < 120, "no temporary file after 120 s"
            time.sleep(0.002)
        proc.kill()
        proc.wait()
        if any(out.glob(".*.part")):
            break
        for done in out.iterdir() if out.is_dir() else ():
            done.unlink()
    assert any(out.glob(".*.part")), "the killed runs left no temporary; nothing to clean up"


def _faulted(made_by: str, argv: list[str], folder: Path, monkeypatch, capsys) -> Iterator[Result]:
    if made_by.startswith("RLIMIT_FSIZE "):
        limit = made_by.split()[1]
        yield _finish(subprocess.Popen(
            [sys.executable, "-c", _LIMITED, limit, *argv], cwd=folder, env=_env(), text=True,
            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        ))  # fmt: skip
        return
    if made_by == "tmpfs 3m at disk":
        with _mounted(folder / "disk"):
            yield _finish(_process(argv, folder))
        return
    m = re.fullmatch(r"tmpfs 3m at disk, filled, then (\d+) KiB freed", made_by)
    if m:
        with _mounted(folder / "disk"):
            _fill(folder / "disk" / "fill", leave=int(m[1]) * 1024)
            yield _finish(_process(argv, folder))
        return
    if made_by == "tmpfs 3m at disk, read-only":
        with _mounted(folder / "disk", "ro"):
            yield _finish(_process(argv, folder))
        return
    if made_by in ("os.replace raises EACCES", "os.fsync raises EIO"):
        yield from _in_process(made_by, argv, folder, monkeypatch, capsys)
        return
    if made_by == "stdout is /dev/full":
        with open("/dev/full", "w") as full:
            yield _finish(_process(argv, folder, stdout=full))
            return
    if made_by == "stdout is a closed pipe":
        proc = _process(argv, folder)
        proc.stdout.close()  # the reader has gone before the first line
        proc.stdout = None
        yield _finish(proc)
        return
    if made_by == "SIGTERM once a recording is complete":
        proc = _process(argv, folder)
        _wait_for(lambda: any((folder / "results").glob("*.rrd")), proc, "complete recording")
        proc.send_signal(signal.SIGTERM)
        yield _finish(proc)
        return
    if made_by == "SIGTERM once the workers run":
        yield _sigterm_once_workers_run(argv, folder)
        return
    if made_by == "SIGTERM once the cluster starts":
        proc = _process(argv, folder, start_new_session=True)
        # the first process the command starts is the cluster's (a worker, or the semaphores' tracker);
        # the cluster takes a second or more to come up after it
        _wait_for(lambda: _children(proc.pid), proc, "process of the cluster", step=0.005)
        yield _terminated(proc, "")
        return
    m = re.fullmatch(r"SIGKILL of (.+) while a temporary exists", made_by)
    if m:
        _leave_a_temporary(shlex.split(m[1]), folder)
        yield _finish(_process(argv, folder))
        return
    raise AssertionError(f"no way to make the fault {made_by!r}: add it to the test")


def _check_kept(folder: Path, kept: list[str], got: Result) -> None:
    """Every file left is complete and is one of ``kept`` (globs); none is a temporary."""
    import matplotlib.image
    from rerun.chunk import RrdReader

    names = sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file() and p.name not in FIXTURES)
    for name in names:
        path = folder / name
        assert not path.name.startswith(".") and not name.endswith(".part"), f"temporary left: {name}"
        if name.endswith(".rrd"):
            assert sum(1 for _ in RrdReader(str(path)).stream()) > 0, f"{name} does not read back"
        elif name.endswith(".png"):
            assert matplotlib.image.imread(path).size > 0
        elif name.endswith(".json"):
            json.loads(path.read_text())
    assert all(any(fnmatch.fnmatch(n, k) for k in kept) for n in names), f"unexpected files: {names}"
    assert bool(names) == bool(kept), f"expected files like {kept}, found {names}"
    count = re.search(r"(\d+) complete file\(s\)", got.err)
    written = [n for n in names if Path(n).name != "fill"]  # the file that filled the disk is the fault's
    if count:
        assert int(count[1]) == len(written), f"the line counts {count[1]} files, {len(written)} are there"


@pytest.mark.parametrize(
    ("number", "fault", "made_by", "command", "kept", "code", "needle"), ROWS, ids=[f"{r[0]}-{r[1]}" for r in ROWS]
)
def test_fault_row(tmp_path, monkeypatch, capsys, number, fault, made_by, command, kept, code, needle):
    argv = shlex.split(command)
    for name, text in FIXTURES.items():
        if name in argv:
            (tmp_path / name).write_text(text)
    with _run_row(made_by, argv, tmp_path, monkeypatch, capsys) as got:
        _check_row(number, made_by, kept, code, needle, got, tmp_path)


def _check_row(number: str, made_by: str, kept: str, code: int, needle: str, got: Result, folder: Path) -> None:
    assert got.code == code, f"{number}: exit {got.code}, stderr {got.err!r}"
    assert "Traceback" not in got.err
    if needle == "-":
        assert got.err == "", f"{number}: expected a quiet end, got {got.err!r}"
    else:
        lines = got.err.strip().splitlines()
        foreign = [ln for ln in lines if not ln.startswith(("smc-mujoco: ", "["))]
        assert not foreign, f"{number}: lines that are not the tool's: {foreign}"
        said = [ln for ln in lines if ln.startswith("smc-mujoco: ") and not ln.startswith("smc-mujoco: warning: ")]
        assert len(said) <= 1, f"{number}: more than one line: {said}"
        assert needle in lines[-1], f"{number}: {needle!r} not in {lines[-1]!r}"
    if code != 0:
        assert got.out == "" or made_by.startswith("stdout"), f"{number}: stdout after a failure: {got.out!r}"
    _check_kept(folder, [] if kept == "-" else kept.split(", "), got)


def test_the_faults_table_is_complete():
    assert [r[0] for r in ROWS] == [f"F{i}" for i in range(1, len(ROWS) + 1)]
    causes = " ".join(r[1] + r[2] for r in ROWS)
    made = ("RLIMIT_FSIZE", "tmpfs", "EACCES", "EIO", "/dev/full", "closed pipe", "read-only", "SIGTERM", "SIGKILL")
    for what in made:
        assert what in causes, f"no row makes the fault {what!r}"


# --- the temporaries' identity ---------------------------------------------------------------


def _gone_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_only_temporaries_of_writers_that_are_gone_are_removed(tmp_path, capsys):
    live = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        stamp = files._start_stamp(live.pid)
        assert stamp is not None
        dead = _gone_pid()
        other = "0" * 8 if files._host() != "0" * 8 else "1" * 8
        keep = [
            f".a.rrd.{files.writer_identity()}.part",  # this process: it may be writing it now
            f".b.rrd.{live.pid}-{stamp}@{files._host()}.part",  # a live writer
            f".i.rrd.{dead}-{stamp}@{other}.part",  # another machine's writer: its pid means nothing here
            f".c.rrd.{live.pid}.part",  # the older name of a live pid: it may be that writer
            ".d.rrd.tmp",  # not a temporary of this tool
            "e.rrd",
        ]
        stale = [
            f".f.rrd.{live.pid}-{int(stamp) + 1}@{files._host()}.part",  # the pid reused by a later process
            f".g.rrd.{dead}-{stamp}@{files._host()}.part",  # nobody runs under that pid
            f".h.png.{dead}.part",  # the older name, its writer gone
        ]
        for name in keep + stale:
            (tmp_path / name).write_bytes(b"x")
        removed = files.remove_stale_temporaries(tmp_path)
        assert sorted(removed) == sorted(stale)
        assert sorted(p.name for p in tmp_path.iterdir()) == sorted(keep)
        err = capsys.readouterr().err.splitlines()
        assert len(err) == 1 and err[0].startswith("smc-mujoco: warning: removed 3 stale temporary file(s) in ")
        # once per folder and process: a second call leaves a new stale file for the next run
        (tmp_path / stale[1]).write_bytes(b"x")
        assert files.remove_stale_temporaries(tmp_path) == []
    finally:
        live.kill()
        live.wait()


def test_a_zombie_writes_nothing_more(tmp_path):
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    t0 = time.monotonic()
    while files._start_stamp(proc.pid) is not None and time.monotonic() - t0 < 10:
        time.sleep(0.01)  # exited but not reaped: a zombie, whose pid still answers kill(pid, 0)
    try:
        os.kill(proc.pid, 0)
        (tmp_path / f".z.rrd.{proc.pid}.part").write_bytes(b"x")
        assert files.remove_stale_temporaries(tmp_path) == [f".z.rrd.{proc.pid}.part"]
    finally:
        proc.wait()


def test_temporary_names_carry_pid_and_start(tmp_path):
    with files.atomic_path(tmp_path / "x.json") as tmp:
        assert re.fullmatch(rf"\.x\.json\.{os.getpid()}-[1-9]\d*@[0-9a-f]{{8}}\.part", tmp.name)
        tmp.write_text("{}")
    assert (tmp_path / "x.json").read_text() == "{}"
    assert files.completed_outputs()[-1] == tmp_path / "x.json"


# --- one error type for every writer -----------------------------------------------------------


_PARQUET = """
import resource, signal, sys
import pyarrow as pa, pyarrow.parquet as pq
from smc_mujoco.errors import OutputError
from smc_mujoco.files import atomic_path
table = pa.table({"a": list(range(200_000))})
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
resource.setrlimit(resource.RLIMIT_FSIZE, (100_000, 100_000))
try:
    with atomic_path("runs.parquet") as tmp:
        pq.write_table(table, tmp)
except OutputError as exc:
    print(exc)
"""


def test_a_library_writing_the_temporary_itself_gets_the_same_error(tmp_path):
    """pyarrow writes the temporary path itself and wraps the errno in its own message."""
    got = subprocess.run([sys.executable, "-c", _PARQUET], cwd=tmp_path, env=_env(), capture_output=True, text=True)
    assert got.stdout.strip() == "cannot write 'runs.parquet': File too large", got.stderr
    assert list(tmp_path.iterdir()) == []


_FIGURE = """
import resource, signal
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from smc_mujoco.errors import OutputError
from smc_mujoco.outputs.figures import save_png
fig = Figure(figsize=(8, 6))
FigureCanvasAgg(fig)
fig.subplots().plot(range(1000), [i % 7 for i in range(1000)])
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
resource.setrlimit(resource.RLIMIT_FSIZE, (20_000, 20_000))
try:
    save_png(fig, __import__("pathlib").Path("fig.png"))
except OutputError as exc:
    print(exc)
"""


def test_a_figure_cut_short_by_the_size_limit_is_one_error(tmp_path):
    """matplotlib writes the temporary itself; its refused write is the same OutputError, and nothing stays."""
    got = subprocess.run([sys.executable, "-c", _FIGURE], cwd=tmp_path, env=_env(), capture_output=True, text=True)
    assert got.stdout.strip() == "cannot write 'fig.png': File too large", got.stderr
    assert list(tmp_path.iterdir()) == []


def test_a_device_is_not_replaced(tmp_path):
    with pytest.raises(UsageError, match=r"output '/dev/null' exists and is not a regular file"):
        with files.atomic_path("/dev/null") as tmp:
            tmp.write_text("x")
    assert Path("/dev/null").is_char_device()


def test_errors_that_are_not_faults_keep_their_type(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"No such file"):
        with files.atomic_path(tmp_path / "a.txt") as tmp:
            open(tmp.parent / "missing" / "b.txt").close()
    assert files.fault_code(OSError("no errno here")) is None
    assert files.fault_code(OSError(None, "Detail: [errno 122] Disk quota exceeded")) == errno.EDQUOT


def test_a_signal_while_the_threads_are_set_up_ends_the_workers(monkeypatch):
    """F9's window: the workers have started and the ODE's numba threads are being set up (a second on a
    busy machine) when Ctrl-C or SIGTERM arrives; the workers end with the run, none is left running."""
    from smc_mujoco.studies.ledger import runs as ledger_runs

    pools, workers = [], []
    real_pool = ledger_runs._new_pool

    def recorded(workers):
        pools.append(real_pool(workers))
        return pools[-1]

    def interrupted(*, reserve):
        workers.extend(pools[0]._processes.values())
        assert reserve == 2 and len(workers) == 2 and all(p.is_alive() for p in workers)  # both columns run
        raise KeyboardInterrupt("while the numba threads were set up")

    monkeypatch.setattr(ledger_runs, "_new_pool", recorded)
    monkeypatch.setattr(ledger_runs, "_ode_threads", interrupted)
    with pytest.raises(KeyboardInterrupt, match="numba threads were set up"):
        ledger_runs.collect_runs(quick=True, n_samples=0, parallel=True, proofs=False)
    assert len(pools) == 1 and len(workers) == 2
    assert not [p for p in workers if p.is_alive()], "worker processes outlived the run"
    # ended by the run, not left to finish their columns
    assert [p.exitcode for p in workers] == [-signal.SIGTERM] * 2


def test_a_signal_while_a_worker_is_started_is_held_until_the_pool_holds_it(monkeypatch):
    """The narrowest window: the worker process has started but the pool has not yet recorded it. The signal
    waits for the start to end, then the run ends every worker, the one being started included."""
    import multiprocessing.context

    from smc_mujoco.studies.ledger import runs as ledger_runs

    started = []
    real_start = multiprocessing.context.SpawnProcess.start

    def start(self):
        real_start(self)
        started.append(self)
        if len(started) == 1:
            os.kill(os.getpid(), signal.SIGINT)  # before ProcessPoolExecutor adds it to its processes

    def ctrl_c(signum, frame):
        raise KeyboardInterrupt("Ctrl-C while a worker started")

    monkeypatch.setattr(multiprocessing.context.SpawnProcess, "start", start)
    before = signal.signal(signal.SIGINT, ctrl_c)
    try:
        with pytest.raises(KeyboardInterrupt, match="while a worker started"):
            ledger_runs.collect_runs(quick=True, n_samples=0, parallel=True, proofs=False)
        for p in started:
            p.join(10)
        assert len(started) == 2  # the start went on to the second column's worker before the signal acted
        assert [p.exitcode for p in started] == [-signal.SIGTERM] * 2, "a worker outlived the run"
    finally:
        signal.signal(signal.SIGINT, before)
        for p in started:
            if p.is_alive():
                p.kill()
