"""Monte Carlo in chunks: the same rows in this process, on a LocalCluster and on an external Dask cluster;
a dataset that pandas and polars read back as ``--json`` reports it; resume after Ctrl-C and a killed
client; a failing chunk reported with its seed."""

from __future__ import annotations

import json
import os
import shlex
import signal
import socket
import subprocess
import sys
import time
from contextlib import ExitStack
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from smc_mujoco import cli
from smc_mujoco.errors import UsageError
from smc_mujoco.servo.scenario import SCENARIOS
from smc_mujoco.studies import dataset
from smc_mujoco.studies.distributed import FAIL_CHUNKS_ENV, LOSE_WORKER_ENV, ChunkRunner
from smc_mujoco.studies.montecarlo import chunk_layout, run_montecarlo

ROOT = Path(__file__).resolve().parent.parent
SC = SCENARIOS["A-origin"]
#: 32 vertices + 60 samples in 3 chunks of 20: four chunks, small enough for a few seconds per run.
SMALL = {"n": 60, "seed": 3, "duration": 0.2, "chunk_size": 20}


def rows(folder: Path):
    """The dataset as a pandas frame in run order (``equals``: same values, NaN equal to NaN, same dtypes)."""
    return pq.read_table(folder).sort_by("run").to_pandas()


def env_with_project() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [env.get("PYTHONPATH")])])
    return env


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_the_layout_puts_the_vertices_first_and_covers_every_sample_once():
    layout = chunk_layout(45, 20)
    assert layout == [("vertex", 0, 32), ("sample", 32, 20), ("sample", 52, 20), ("sample", 72, 5)]
    assert chunk_layout(0, 20) == [("vertex", 0, 32)]


@pytest.fixture(scope="module")
def in_process(tmp_path_factory):
    """The single-process run of SMALL into a dataset, and its result."""
    out = tmp_path_factory.mktemp("mc") / "one"
    res = run_montecarlo(SC, out=out, **SMALL)
    return out, res


def test_rows_are_bit_identical_in_this_process_and_on_a_local_cluster(in_process, tmp_path):
    one, res1 = in_process
    two = tmp_path / "two"
    res2 = run_montecarlo(SC, out=two, workers=2, **SMALL)
    assert "LocalCluster of 2" in res2["where"] and res1["where"] == "this process"
    a, b = rows(one), rows(two)
    assert len(a) == 92 and a["run"].tolist() == list(range(92))
    assert a.equals(b)
    assert res1["sets"] == res2["sets"] and res1["margin_quantiles"] == res2["margin_quantiles"]
    # the single-process path without a dataset sums up while the chunks come in: the same summary
    mem = run_montecarlo(SC, **SMALL)
    assert mem["sets"] == res1["sets"] and mem["margin_quantiles"] == res1["margin_quantiles"]
    # each chunk's plants come from its own generator: the first chunks do not move when n grows
    more = run_montecarlo(SC, out=tmp_path / "more", **{**SMALL, "n": 70})
    assert more["n_chunks"] == 5
    c = rows(tmp_path / "more").iloc[:92]
    assert c.equals(a)


def test_rows_are_bit_identical_on_an_external_dask_scheduler_with_two_workers(in_process, tmp_path):
    one, _ = in_process
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = env_with_project()
    with ExitStack() as stack:
        procs = []

        def start(args: list[str]) -> None:
            p = subprocess.Popen([sys.executable, "-m", "dask", *args], env=env, cwd=tmp_path,
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
            procs.append(p)
            stack.callback(lambda: (p.terminate(), p.wait(timeout=30)))

        start(["scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"])
        for _ in range(2):
            start(["worker", address, "--host", "127.0.0.1", "--nthreads", "1", "--no-dashboard"])
        from distributed import Client

        with Client(address, timeout=30) as client:
            client.wait_for_workers(2, timeout=60)
        res = run_montecarlo(SC, out=tmp_path / "ext", scheduler=address, **SMALL)
        assert res["where"] == f"cluster at {address} (2 workers)"
    assert rows(tmp_path / "ext").equals(rows(one))
    assert all(p.poll() is not None for p in procs)


def test_the_summary_is_what_pandas_and_polars_read_from_the_dataset(tmp_path, capsys):
    import pandas as pd
    import polars as pl

    out = tmp_path / "ds"
    args = ["montecarlo", "--scenario", "A-origin", "--n", "60", "--chunk-size", "25", "--duration", "0.2"]
    assert cli.main([*args, "--seed", "4", "--out", str(out), "--json"]) == 0
    captured = capsys.readouterr()
    res = json.loads(captured.out)
    assert all(line.startswith("[montecarlo] ") for line in captured.err.splitlines())
    pdf = pd.read_parquet(out)
    plf = pl.read_parquet(str(out / "*.parquet"))
    assert len(pdf) == len(plf) == res["n_runs"] == 92
    for name in ("Gamma", "Delta"):
        r = res["sets"][name]
        started = pdf[f"{name}_start_margin"] >= -1e-9
        assert started.mean() == r["started_inside"]
        assert pdf.loc[started, f"{name}_inside"].mean() == r["stayed_inside"]
        assert pdf.loc[started, f"{name}_margin"].min() == r["worst_margin"]
        assert plf[f"{name}_margin"].min() == r["worst_margin"]
        worst = pdf.loc[pdf["run"] == r["worst"]["index"]].iloc[0]
        assert [worst["e0_e1"], worst["e0_e2"]] == r["worst"]["e0"] and worst["J"] == r["worst"]["plant"]["J"]
        assert float(np.quantile(pdf[f"{name}_margin"], 0.5)) == res["margin_quantiles"][name]["0.5"]
        assert plf[f"{name}_margin"].quantile(0.1, interpolation="linear") == res["margin_quantiles"][name]["0.1"]
    manifest = json.loads((out / dataset.MANIFEST).read_text())
    assert manifest["done"] == [0, 1, 2, 3] and manifest["settings"]["seed"] == 4


def test_the_worst_run_replays_alone_with_the_same_margin(in_process, capsys):
    _, res = in_process
    w = res["sets"]["Delta"]["worst"]
    cmd = shlex.split(w["replay"])
    assert cmd[:2] == ["smc-mujoco", "simulate"]
    assert cli.main([*cmd[1:], "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    # one plant alone runs the batch kernel's arithmetic: the same bits
    assert got["sets"]["Delta"]["min_margin"] == w["margin"]


def _start_client(out: Path, *extra: str) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "smc_mujoco", "montecarlo", "--scenario", "A-origin", "--n", "760",
           "--chunk-size", "40", "--duration", "0.5", "--seed", "9", "--quiet", *extra]  # fmt: skip
    # a test run in a background job inherits an ignored SIGINT: give the client Ctrl-C back
    return subprocess.Popen(cmd, env=env_with_project(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))  # fmt: skip


def _wait_for_chunks(out: Path, n: int, proc: subprocess.Popen, timeout: float = 120.0) -> int:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if out.is_dir() and len(dataset.done_chunks(out)) >= n:
            return len(dataset.done_chunks(out))
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.02)
    raise AssertionError(f"fewer than {n} chunks after {timeout} s")


def test_resume_after_ctrl_c_and_a_killed_client_gives_the_same_dataset(tmp_path):
    settings = {"n": 760, "chunk_size": 40, "duration": 0.5, "seed": 9}
    ref = run_montecarlo(SC, out=tmp_path / "ref", **settings)
    out = tmp_path / "cut"
    # Ctrl-C after a few chunks: exit 130, the line says how to go on
    proc = _start_client(out, "--out", str(out))
    _wait_for_chunks(out, 3, proc)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert f"continue with --resume {out}" in err
    first = dataset.done_chunks(out)
    assert 3 <= len(first) < ref["n_chunks"]
    # resumed, then the client killed outright (no chance to clean up)
    proc = _start_client(out, "--resume", str(out))
    _wait_for_chunks(out, len(first) + 2, proc)
    proc.kill()
    proc.communicate(timeout=60)
    second = dataset.done_chunks(out)
    assert first < second and len(second) < ref["n_chunks"]
    stamps = {k: dataset.chunk_path(out, k).stat().st_mtime_ns for k in second}
    res = run_montecarlo(SC, resume=out, **settings)
    assert res["chunks_resumed"] == len(second) and res["chunks_run"] == ref["n_chunks"] - len(second)
    assert {k: dataset.chunk_path(out, k).stat().st_mtime_ns for k in second} == stamps  # not redone
    assert rows(out).equals(rows(tmp_path / "ref"))
    assert res["sets"] == ref["sets"] and res["margin_quantiles"] == ref["margin_quantiles"]
    assert json.loads((out / dataset.MANIFEST).read_text())["done"] == list(range(ref["n_chunks"]))
    assert not [p for p in out.iterdir() if p.name.endswith(".part")]


def test_a_resume_with_other_settings_is_refused(in_process, tmp_path, capsys):
    one, _ = in_process
    before = sorted(p.name for p in one.iterdir())
    with pytest.raises(UsageError, match=r"was started with seed=3, this command has seed=4"):
        run_montecarlo(SC, resume=one, **{**SMALL, "seed": 4})
    with pytest.raises(UsageError, match=r"was started with chunk_size=20, this command has chunk_size=30"):
        run_montecarlo(SC, resume=one, **{**SMALL, "chunk_size": 30})
    with pytest.raises(UsageError, match=r"already holds a montecarlo dataset; continue it with --resume"):
        run_montecarlo(SC, out=one, **SMALL)
    args = ["montecarlo", "--scenario", "A-origin", "--n", "60", "--chunk-size", "20", "--duration", "0.2"]
    assert cli.main([*args, "--seed", "5", "--resume", str(one)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "was started with seed=3, this command has seed=5" in err
    assert sorted(p.name for p in one.iterdir()) == before


@pytest.mark.parametrize("workers", [1, 2])
def test_a_failing_chunk_is_reported_with_its_seed_and_the_rest_kept(tmp_path, monkeypatch, capsys, workers):
    monkeypatch.setenv(FAIL_CHUNKS_ENV, "2")
    out = tmp_path / "f"
    args = ["montecarlo", "--scenario", "A-origin", "--n", "60", "--chunk-size", "20", "--duration", "0.2",
            "--seed", "3", "--quiet"]  # fmt: skip
    assert cli.main([*args, "--out", str(out), "--workers", str(workers)]) == 3
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert err.startswith("smc-mujoco: simulation failed: chunk 2 (runs 52..71, seed 3: SeedSequence(3).spawn(4)[2])")
    assert "failure injected into chunk 2" in err and f"--resume {out}" in err
    assert dataset.done_chunks(out) == {0, 1, 3}
    monkeypatch.delenv(FAIL_CHUNKS_ENV)
    res = run_montecarlo(SC, resume=out, **SMALL)
    assert res["chunks_run"] == 1 and res["n_runs"] == 92
    assert len(rows(out)) == 92


def test_an_in_process_chunk_that_raises_is_tried_twice(monkeypatch):
    calls = []

    def flaky(x):
        calls.append(x)
        if len(calls) == 1:
            raise RuntimeError("first try fails")
        return x * 2

    with ChunkRunner(1) as runner:
        assert list(runner.map(flaky, [(0, 5)])) == [(0, 10)]
    assert calls == [5, 5]


def test_a_worker_lost_mid_chunk_is_replaced_and_its_chunk_run_again(in_process, tmp_path, monkeypatch):
    one, _ = in_process
    marker = tmp_path / "lost"
    monkeypatch.setenv(LOSE_WORKER_ENV, str(marker))
    res = run_montecarlo(SC, out=tmp_path / "lost-ds", workers=2, **SMALL)
    assert marker.read_text().startswith("worker process ")  # one worker did end mid-chunk
    assert res["chunks_run"] == 4
    assert rows(tmp_path / "lost-ds").equals(rows(one))


def test_the_local_cluster_listens_on_free_ports_of_127_0_0_1_only():
    """Nothing on the fixed dashboard port 8787: two runs at once neither collide nor warn."""
    import warnings

    held = socket.socket()
    try:
        held.bind(("127.0.0.1", 8787))  # taken, as by another run (if something holds it already, so much the better)
    except OSError:
        pass
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            with ChunkRunner(2) as runner:
                scheduler = runner.client.cluster.scheduler
                http = [sock.getsockname() for sock in scheduler.http_server._sockets.values()]
                address = scheduler.address
        assert [host for host, _ in http] == ["127.0.0.1"] and all(port != 8787 for _, port in http), http
        assert address.startswith("tcp://127.0.0.1:"), address
        assert not [w for w in caught if "8787" in str(w.message)], [str(w.message) for w in caught]
    finally:
        held.close()


def test_ctrl_c_at_the_terminal_leaves_the_workers_quiet(tmp_path):
    """A terminal's Ctrl-C goes to the whole foreground process group, the Dask worker processes too: they
    ignore it (the run closes the cluster), so stderr holds the run's lines only, no worker traceback."""
    out = tmp_path / "D"
    cmd = [sys.executable, "-m", "smc_mujoco", "montecarlo", "--scenario", "A-origin", "--n", "600", "--chunk-size",
           "40", "--duration", "0.3", "--workers", "2", "--out", str(out)]  # fmt: skip
    proc = subprocess.Popen(cmd, env=env_with_project(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)  # fmt: skip
    try:
        _wait_for_chunks(out, 2, proc)
        os.killpg(proc.pid, signal.SIGINT)  # what the terminal does
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
    assert proc.returncode == 130, err
    foreign = [ln for ln in err.splitlines() if not ln.startswith(("smc-mujoco: ", "["))]
    assert foreign == [], err
    assert err.splitlines()[-1].startswith("smc-mujoco: interrupted: ") and f"--resume {out}" in err
