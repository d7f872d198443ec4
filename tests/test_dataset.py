"""The Monte Carlo dataset on disk: rows and SHA-256 per chunk in the manifest, a resume that verifies every
chunk it keeps and runs a bad one again, a lost manifest taken up from the chunks, one run per folder."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from smc_mujoco import cli
from smc_mujoco.errors import UsageError
from smc_mujoco.files import folder_lock
from smc_mujoco.servo.scenario import SCENARIOS
from smc_mujoco.studies import dataset
from smc_mujoco.studies.montecarlo import run_montecarlo

SC = SCENARIOS["A-origin"]
#: 32 vertices + 60 samples in 3 chunks of 20: four chunks, about a second.
SMALL = {"n": 60, "seed": 3, "duration": 0.2, "chunk_size": 20}
ARGS = ["montecarlo", "--scenario", "A-origin", "--n", "60", "--seed", "3", "--duration", "0.2", "--chunk-size", "20",
        "--quiet"]  # fmt: skip


def rows(folder: Path):
    return pq.read_table(folder).sort_by("run").to_pandas()


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """A complete dataset of SMALL, made once: the tests copy it and damage the copy."""
    folder = tmp_path_factory.mktemp("ref") / "ds"
    res = run_montecarlo(SC, out=folder, **SMALL)
    return folder, res


def _copy(reference, tmp_path) -> Path:
    out = tmp_path / "ds"
    shutil.copytree(reference[0], out)
    return out


def _manifest(folder: Path) -> dict:
    return json.loads((folder / dataset.MANIFEST).read_text())


def _resume(folder: Path, capsys) -> tuple[int, list[str]]:
    code = cli.main([*ARGS, "--resume", str(folder)])
    capsys.readouterr()  # the summary on stdout
    return code


def test_the_manifest_holds_each_chunks_rows_and_sha256_and_each_file_its_settings(reference):
    folder, res = reference
    m = _manifest(folder)
    assert m["format"] == 2 and m["done"] == [0, 1, 2, 3]
    assert {k: v["rows"] for k, v in m["chunks"].items()} == {"0": 32, "1": 20, "2": 20, "3": 20}
    for k, record in m["chunks"].items():
        path = dataset.chunk_path(folder, int(k))
        assert record["sha256"] == dataset.file_sha256(path) and len(record["sha256"]) == 64
        meta = pq.read_schema(path).metadata
        assert json.loads(meta[dataset.META_SETTINGS]) == m["settings"] and meta[dataset.META_CHUNK] == k.encode()
    chunks = [f"chunk-00000{k}.parquet" for k in range(4)]
    assert sorted(p.name for p in folder.iterdir()) == [dataset.MANIFEST, *chunks]
    assert res["n_runs"] == 92  # no lock file left behind


@pytest.mark.parametrize("damage", ["truncated", "a flipped byte", "missing"])
def test_a_damaged_chunk_is_named_in_one_line_and_run_again(reference, tmp_path, capsys, damage):
    folder = _copy(reference, tmp_path)
    path = dataset.chunk_path(folder, 2)
    data = path.read_bytes()
    if damage == "truncated":
        path.write_bytes(data[: len(data) // 2])
    elif damage == "a flipped byte":
        path.write_bytes(data[:100] + bytes([data[100] ^ 1]) + data[101:])
    else:
        path.unlink()
    others = {k: dataset.chunk_path(folder, k).stat().st_mtime_ns for k in (0, 1, 3)}
    code = cli.main([*ARGS, "--resume", str(folder), "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    why = "its file is missing" if damage == "missing" else "its SHA-256 differs from the manifest's"
    assert err.splitlines() == [
        f"smc-mujoco: warning: --resume {str(folder)!r}: 1 chunk(s) not as written (2; chunk 2: {why}): removed, "
        "and run again"
    ]
    res = json.loads(out)
    assert res["chunks_run"] == 1 and res["chunks_resumed"] == 3
    assert {k: dataset.chunk_path(folder, k).stat().st_mtime_ns for k in (0, 1, 3)} == others  # kept, not redone
    assert rows(folder).equals(rows(reference[0]))
    assert _manifest(folder)["chunks"] == _manifest(reference[0])["chunks"]  # the same bytes written again


def test_a_chunk_written_after_the_last_manifest_is_verified_and_kept(reference, tmp_path):
    """A run killed between a chunk's rename and the manifest's: the chunk reads back whole, so it is kept."""
    folder = _copy(reference, tmp_path)
    m = _manifest(folder)
    del m["chunks"]["3"]
    m["done"].remove(3)
    (folder / dataset.MANIFEST).write_text(json.dumps(m))
    stamp = dataset.chunk_path(folder, 3).stat().st_mtime_ns
    res = run_montecarlo(SC, resume=folder, **SMALL)
    assert res["chunks_run"] == 0 and dataset.chunk_path(folder, 3).stat().st_mtime_ns == stamp
    assert _manifest(folder)["chunks"]["3"] == _manifest(reference[0])["chunks"]["3"]


def test_an_unlisted_chunk_that_does_not_read_back_is_run_again(reference, tmp_path, capsys):
    folder = _copy(reference, tmp_path)
    m = _manifest(folder)
    del m["chunks"]["1"]
    (folder / dataset.MANIFEST).write_text(json.dumps(m))
    path = dataset.chunk_path(folder, 1)
    path.write_bytes(path.read_bytes()[:-200])  # the footer gone
    res = run_montecarlo(SC, resume=folder, **SMALL)
    err = capsys.readouterr().err
    assert "1 chunk(s) not as written (1; chunk 1: it cannot be read (" in err and err.count("\n") == 1
    assert res["chunks_run"] == 1 and rows(folder).equals(rows(reference[0]))


def test_a_dataset_of_format_1_is_taken_up_by_reading_its_chunks(reference, tmp_path):
    folder = _copy(reference, tmp_path)
    m = _manifest(folder)
    (folder / dataset.MANIFEST).write_text(json.dumps({"format": 1, "settings": m["settings"], "n_chunks": 4,
                                                       "done": [0, 1, 2, 3]}))  # fmt: skip
    res = run_montecarlo(SC, resume=folder, **SMALL)
    assert res["chunks_run"] == 0 and _manifest(folder)["chunks"] == m["chunks"]


def test_a_lost_manifest_is_rebuilt_from_the_chunks_that_say_they_are_this_runs(reference, tmp_path, capsys):
    folder = _copy(reference, tmp_path)
    (folder / dataset.MANIFEST).unlink()
    dataset.chunk_path(folder, 3).unlink()
    assert cli.main([*ARGS, "--out", str(folder)]) == 2  # --out points the way: no dead end
    err = capsys.readouterr().err
    assert err == (
        f"smc-mujoco: error: --out {str(folder)!r} holds 3 chunk file(s) of a montecarlo dataset but no "
        f"_manifest.json; continue it with --resume {folder} (the manifest is rebuilt from chunks made with the "
        "same settings) or choose another folder\n"
    )
    assert cli.main([*ARGS, "--seed", "4", "--resume", str(folder)]) == 2  # other settings: the chunks say so
    err = capsys.readouterr().err
    assert "has no _manifest.json, and 3 of its 3 chunk file(s) cannot be checked against this command's settings " \
           "(chunk 0 was made with other settings); repeat the settings that made them" in err  # fmt: skip
    assert _resume(folder, capsys) == 0
    assert rows(folder).equals(rows(reference[0]))
    assert _manifest(folder)["chunks"] == _manifest(reference[0])["chunks"]


def test_a_second_run_on_the_folder_is_refused_while_the_first_holds_it(reference, tmp_path, capsys):
    folder = _copy(reference, tmp_path)
    before = {p.name: p.stat().st_mtime_ns for p in folder.iterdir()}
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time\nfrom smc_mujoco.files import folder_lock\n"
         "with folder_lock(sys.argv[1], what='x'):\n    print('held', flush=True)\n    time.sleep(60)\n", str(folder)],
        stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert holder.stdout.readline() == "held\n"
        assert cli.main([*ARGS, "--resume", str(folder)]) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"smc-mujoco: error: --resume {str(folder)!r} is being written by another run "
                              f"(pid {holder.pid} on ")  # fmt: skip
        assert err.endswith("; wait for it to end, or choose another folder\n") and err.count("\n") == 1
    finally:
        holder.kill()
        holder.wait()
    # the holder is gone (killed: its lock went with it, its file stays): the folder is free again
    assert (folder / dataset.LOCK).exists()
    assert _resume(folder, capsys) == 0
    assert {p.name: p.stat().st_mtime_ns for p in folder.iterdir() if p.name != dataset.MANIFEST} == {
        k: v for k, v in before.items() if k != dataset.MANIFEST
    }  # nothing run again, and the lock file removed


def test_the_lock_is_one_holder_at_a_time_and_leaves_no_file(tmp_path):
    with folder_lock(tmp_path, what="--out 'D'") as path:
        assert path.read_text().startswith(f"pid {os.getpid()} on ")
        with pytest.raises(UsageError, match=r"^--out 'D' is being written by another run \(pid \d+ on .*, since "):
            with folder_lock(tmp_path, what="--out 'D'"):
                pass
    assert list(tmp_path.iterdir()) == []
