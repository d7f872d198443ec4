"""Trajectory exports (Parquet, CSV, .npz) read back in pandas, polars and numpy to the same numbers."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import polars as pl
import pytest

from smc_mujoco.cli import main
from smc_mujoco.errors import UsageError
from smc_mujoco.outputs.export import COLUMNS, write_trajectory
from smc_mujoco.servo.scenario import SCENARIOS
from smc_mujoco.sim import engines


@pytest.fixture(scope="module")
def runs():
    sc = SCENARIOS["A-edge-neg"].replace(duration=0.02)
    return {e: engines.simulate(sc, engine=e, dt=1e-5) for e in ("ode", "mujoco")}


def expected(runs) -> dict[str, np.ndarray]:
    cols: dict[str, list] = {c: [] for c in (*COLUMNS, "engine")}
    for label, tr in runs.items():
        for c, a in zip(COLUMNS, (tr.t, tr.x[0], tr.xd, tr.v[0], tr.vd, tr.e1[0], tr.e2[0], tr.s[0], tr.u[0],
                                  tr.friction[0]), strict=True):  # fmt: skip
            cols[c].append(a)
        cols["engine"].append([label] * tr.t.size)
    return {c: np.concatenate(v) for c, v in cols.items()}


def assert_same(got: dict[str, np.ndarray], want: dict[str, np.ndarray]) -> None:
    assert list(got) == [*COLUMNS, "engine"]
    for c in COLUMNS:
        assert got[c].dtype == np.float64
        np.testing.assert_array_equal(got[c], want[c], err_msg=c)
    assert list(got["engine"]) == list(want["engine"])


@pytest.mark.parametrize("suffix", [".parquet", ".csv"])
def test_pandas_and_polars_read_back_the_same_numbers(tmp_path, runs, suffix):
    path = write_trajectory(tmp_path / f"run{suffix}", runs)
    want = expected(runs)
    assert len(want["t"]) == sum(tr.t.size for tr in runs.values()) and set(want["engine"]) == {"ode", "mujoco"}
    frame = pd.read_parquet(path) if suffix == ".parquet" else pd.read_csv(path)
    assert_same({c: frame[c].to_numpy() for c in frame.columns}, want)
    frame = pl.read_parquet(path) if suffix == ".parquet" else pl.read_csv(path)
    assert_same({c: frame[c].to_numpy() for c in frame.columns}, want)
    assert [p.name for p in tmp_path.iterdir()] == [f"run{suffix}"]  # no temporary file left


def test_numpy_reads_back_the_npz_without_pickle(tmp_path, runs):
    path = write_trajectory(tmp_path / "run.npz", runs)
    with np.load(path, allow_pickle=False) as data:
        assert_same({c: data[c] for c in data.files}, expected(runs))


def test_parquet_columns_carry_their_units(tmp_path, runs):
    import pyarrow.parquet as pq

    schema = pq.read_schema(write_trajectory(tmp_path / "run.parquet", runs))
    assert schema.field("u").metadata == {b"unit": b"N m"}
    assert schema.field("e2").metadata == {b"unit": b"rad/s"}


def test_bad_exports_are_refused_and_write_nothing(tmp_path, runs):
    with pytest.raises(UsageError, match=r"--trajectory '.*run.xlsx' has an unknown extension '.xlsx'; allowed: .parq"):
        write_trajectory(tmp_path / "run.xlsx", runs)
    batch = engines.simulate([SCENARIOS["A-origin"].replace(duration=0.001)] * 2, dt=1e-5)
    with pytest.raises(UsageError, match=r"the 'ode' trajectory holds 2 plants; export one plant at a time"):
        write_trajectory(tmp_path / "run.csv", {"ode": batch})
    with pytest.raises(UsageError, match=r"no trajectory to export"):
        write_trajectory(tmp_path / "run.csv", {})
    assert list(tmp_path.iterdir()) == []


def test_an_interrupted_write_leaves_no_file(tmp_path, runs, monkeypatch):
    import pyarrow.parquet as pq

    def fail(*args, **kwargs):
        raise KeyboardInterrupt("stopped while writing")

    monkeypatch.setattr(pq, "write_table", fail)
    with pytest.raises(KeyboardInterrupt, match="stopped while writing"):
        write_trajectory(tmp_path / "run.parquet", runs)
    assert list(tmp_path.iterdir()) == []


def test_simulate_out_matches_its_json(tmp_path, capsys):
    out = tmp_path / "b1.parquet"
    argv = ["simulate", "--scenario", "B-1", "--duration", "0.2", "--dt", "1e-5", "--json", "--trajectory", str(out)]
    assert main(argv) == 0
    result = json.loads(capsys.readouterr().out)
    frame = pl.read_parquet(out)
    assert frame.height == result["steps"] + 1 and set(frame["engine"]) == {"ode"}
    # every step is recorded here, so the file's maxima are the per-step statistics --json prints
    for col, key in (("e1", "max_abs_e1"), ("e2", "max_abs_e2"), ("s", "max_abs_s"), ("u", "max_abs_u")):
        assert float(frame[col].abs().max()) == result[key], col
