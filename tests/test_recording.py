"""Recordings read back with rerun's own reader: entities, row counts, set vertices, properties, blueprint."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import rerun as rr
from hypothesis import given, settings
from hypothesis import strategies as st
from rerun.chunk import RrdReader

import smc_mujoco.outputs.recording as recording
from smc_mujoco.errors import UsageError
from smc_mujoco.outputs.decimate import decimated_length, minmax_indices
from smc_mujoco.outputs.phase_plane import boundary
from smc_mujoco.outputs.recording import DEFAULT_MAX_POINTS, SIGNALS, write_recording
from smc_mujoco.outputs.rerun_scene import PHASE
from smc_mujoco.outputs.style import ENGINE_STYLES, INK_ON_DARK, SET_COLORS, rgb
from smc_mujoco.servo.scenario import SCENARIOS
from smc_mujoco.sim import ode

# 0.4 s at 1e-5 s: 40 001 samples, ten times the default budget, so decimation is exercised
SC = SCENARIOS["C-1"].replace(duration=0.4)
DT = 1e-5


@pytest.fixture(scope="module")
def trajs():
    return [ode.simulate(SC, dt=DT), ode.simulate(SC, dt=DT, friction="karnopp")]


@pytest.fixture(scope="module")
def rrd(trajs, tmp_path_factory) -> Path:
    return write_recording(tmp_path_factory.mktemp("rec") / "C-1.rrd", trajs, scenario=SC)


def _chunks(path: Path, entity: str, *, static: bool | None = None):
    return list(RrdReader(path).stream().filter(content=entity, is_static=static))


def _rows(path: Path, entity: str) -> int:
    return sum(ch.num_rows for ch in _chunks(path, entity, static=False))


def _column(path: Path, entity: str, component: str) -> tuple[np.ndarray, list]:
    """(times in s, values) of a temporal component, in time order, over every chunk."""
    times, values = [], []
    for ch in _chunks(path, entity, static=False):
        rb = ch.to_record_batch()
        if component not in rb.schema.names:
            continue
        times.append(rb.column("time").cast("int64").to_numpy() * 1e-9)
        values.extend(rb.column(component).to_pylist())
    t = np.concatenate(times)
    order = np.argsort(t, kind="stable")
    return t[order], [values[i] for i in order]


def _static(path: Path, entity: str, component: str):
    for ch in _chunks(path, entity, static=True):
        rb = ch.to_record_batch()
        if component in rb.schema.names:
            return rb.column(component).to_pylist()[0]
    raise AssertionError(f"{entity} has no static {component}")


def _property(path: Path, name: str) -> dict:
    for ch in _chunks(path, f"/__properties/{name}", static=True):
        row = ch.to_record_batch().to_pylist()[0]
        return {k: v[0] for k, v in row.items() if k != "rerun.controls.RowId"}
    raise AssertionError(f"no property {name}")


# --------------------------------------------------------------------------- decimation


@settings(max_examples=60, deadline=None)
@given(
    n=st.integers(2, 5000),
    budget=st.integers(6, 900),
    k=st.integers(1, 2),
    seed=st.integers(0, 2**31 - 1),
)
def test_minmax_keeps_every_extreme_and_a_fixed_count(n, budget, k, seed):
    y = np.random.default_rng(seed).standard_normal((k, n)).cumsum(axis=1)
    idx = minmax_indices(y, budget)
    assert idx.size == decimated_length(n, budget, k)
    assert idx[0] == 0 and idx[-1] == n - 1
    assert np.all(np.diff(idx) >= 0)
    # the global extremes of every signal survive exactly
    np.testing.assert_array_equal(y[:, idx].max(axis=1), y.max(axis=1))
    np.testing.assert_array_equal(y[:, idx].min(axis=1), y.min(axis=1))
    if n > budget:
        assert idx.size <= budget


def test_minmax_keeps_each_bins_extremes():
    y = np.sin(np.linspace(0, 40, 100_001)) + 1e-3 * np.random.default_rng(1).standard_normal(100_001)
    idx = minmax_indices(y, 1002)
    assert idx.size == 1002
    # 500 bins over the interior samples 1 .. n-2: each bin's max and min are among the kept samples
    starts = 1 + (np.arange(501) * (y.size - 2)) // 500
    kept = set(idx.tolist())
    for a, b in zip(starts[:-1], starts[1:], strict=True):
        assert a + int(np.argmax(y[a:b])) in kept
        assert a + int(np.argmin(y[a:b])) in kept


# --------------------------------------------------------------------------- contents


def test_time_series_rows_follow_the_stated_decimation(rrd, trajs):
    n = trajs[0].t.size
    assert n == 40_001
    want = decimated_length(n, DEFAULT_MAX_POINTS)
    # the rows are the min/max decimation of each signal itself: here u's own samples, by time
    t, _ = _column(rrd, "/timeseries/u/ode", "Scalars:scalars")
    np.testing.assert_allclose(t, trajs[0].t[minmax_indices(trajs[0].u[0], DEFAULT_MAX_POINTS)], rtol=0, atol=1e-9)
    for slug in ("ode", "ode-karnopp"):
        for name, _, _ in SIGNALS:
            assert _rows(rrd, f"/timeseries/{name}/{slug}") == want, (name, slug)
        assert _rows(rrd, f"/{PHASE}/state/{slug}") == decimated_length(n, DEFAULT_MAX_POINTS, k=2)
        assert _rows(rrd, f"/arm/{slug}/rotor") == want
    assert _rows(rrd, "/timeseries/x/reference") == want
    assert _rows(rrd, "/timeseries/v/reference") == want


def test_decimated_series_keep_peaks_and_endpoints(rrd, trajs):
    tr = trajs[0]
    t, vals = _column(rrd, "/timeseries/u/ode", "Scalars:scalars")
    u = np.array([v[0] for v in vals])
    assert t[0] == pytest.approx(0.0, abs=1e-9) and t[-1] == pytest.approx(tr.t[-1], abs=1e-9)
    # Scalars are float64: the peaks are the trajectory's own samples, bit for bit
    assert u.max() == tr.u[0].max() and u.min() == tr.u[0].min()
    assert u[0] == tr.u[0, 0] and u[-1] == tr.u[0, -1]


def test_full_resolution_rows_equal_the_trajectory(tmp_path, trajs):
    short = ode.simulate(SC.replace(duration=0.02), dt=DT)
    path = write_recording(tmp_path / "full.rrd", [short], scenario=SC, max_points=None)
    n = short.t.size
    for name, attr, _ in SIGNALS:
        t, vals = _column(path, f"/timeseries/{name}/ode", "Scalars:scalars")
        assert len(vals) == n
        np.testing.assert_array_equal(np.array([v[0] for v in vals]), getattr(short, attr)[0])
        np.testing.assert_allclose(t, short.t, rtol=0, atol=1e-9)  # ns resolution of the timeline
    assert _rows(path, f"/{PHASE}/state/ode") == n


def test_phase_plane_is_scaled_and_sets_have_the_right_vertices(rrd, trajs):
    from smc_mujoco.theory import sets

    lam = SC.lam
    found = []
    for s in sets.sets_for(SC):
        strip = np.array(_static(rrd, f"/{PHASE}/sets/{s.name}", "LineStrips2D:strips")[0])
        assert strip.shape == (5, 2)  # the four corners, closed
        poly = boundary(s)
        want = np.stack([lam * poly[:, 0], poly[:, 1]], axis=1)
        # 2D positions are stored as float32
        np.testing.assert_allclose(strip, want, rtol=1e-6, atol=1e-7)
        found.append(s.name)
    assert set(found) == {"Omega", "Gamma", "Delta"}
    # the moving state is (lambda e1, e2) of real samples
    t, vals = _column(rrd, f"/{PHASE}/state/ode", "Points2D:positions")
    p = np.array([v[0] for v in vals])
    tr = trajs[0]
    idx = np.searchsorted(tr.t, t - 1e-12)
    np.testing.assert_allclose(p[:, 0], lam * tr.e1[0, idx], rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(p[:, 1], tr.e2[0, idx], rtol=1e-6, atol=1e-7)
    # the switching line s = 0 is Y = -X in scaled coordinates
    line = np.array(_static(rrd, f"/{PHASE}/switching_line", "LineStrips2D:strips")[0])
    np.testing.assert_allclose(line[:, 1], -line[:, 0], rtol=1e-6)


def test_the_arm_turns_by_x(rrd, trajs):
    t, vals = _column(rrd, "/arm/ode/rotor", "Transform3D:quaternion")
    q = np.array([v[0] for v in vals])  # xyzw, about +z
    angle = 2.0 * np.arctan2(q[:, 2], q[:, 3])
    tr = trajs[0]
    idx = np.searchsorted(tr.t, t - 1e-12)
    np.testing.assert_allclose(angle, tr.x[0, idx], rtol=0, atol=1e-6)
    assert np.all(q[:, :2] == 0.0)


def test_properties_describe_the_run(rrd, trajs):
    sc = _property(rrd, "scenario")
    assert sc["name"] == "C-1" and sc["law"] == "atan" and sc["case"] == "C"
    assert sc["e0_e1"] == pytest.approx(0.035) and sc["duration"] == pytest.approx(0.4)
    assert _property(rrd, "plant") == pytest.approx(SC.plant.as_dict())
    assert _property(rrd, "gains") == pytest.approx({"k": 57.0, "gamma": 141.0, "lam": 25.0})
    run = _property(rrd, "run_ode-karnopp")
    assert run["engine"] == "ode" and run["friction_mode"] == "karnopp" and run["label"] == "ode/karnopp"
    assert run["samples"] == trajs[1].t.size and run["dt"] == pytest.approx(DT)
    assert run["stat_max_abs_e1"] == pytest.approx(float(trajs[1].stats["max_abs_e1"][0]), rel=1e-12)
    versions = _property(rrd, "versions")
    assert versions["rerun_sdk"] == rr.__version__
    assert {"numpy", "numba", "mujoco", "smc_mujoco"} <= set(versions)
    assert _property(rrd, "decimation")["max_points"] == DEFAULT_MAX_POINTS


def test_blueprint_is_embedded_with_the_intended_views(rrd):
    reader = RrdReader(rrd)
    assert len(reader.recordings()) == 1 and reader.recordings()[0].application_id == "smc-mujoco"
    assert len(reader.blueprints()) == 1
    views = []
    for ch in reader.stream(store=reader.blueprints()[0]).filter(content="/view/**"):
        rb = ch.to_record_batch()
        if "ViewBlueprint:class_identifier" in rb.schema.names:
            classes = [c[0] for c in rb.column("ViewBlueprint:class_identifier").to_pylist()]
            origins = [o[0] for o in rb.column("ViewBlueprint:space_origin").to_pylist()]
            views += list(zip(classes, origins, strict=True))
    classes = sorted(c for c, _ in views)
    assert classes == sorted(["TimeSeries"] * len(SIGNALS) + ["2D", "3D", "TextDocument"])
    origins = {o for _, o in views}
    assert {f"/timeseries/{name}" for name, _, _ in SIGNALS} | {"/phase", "/arm", "/summary"} == origins


def test_summary_lists_every_run(rrd, trajs):
    from smc_mujoco.files import format_value
    from smc_mujoco.sim.verdicts import set_fields

    text = _static(rrd, "/summary", "TextDocument:text")[0]
    assert "C-1" in text and "| ode |" in text and "| ode/karnopp |" in text
    # each run's set rows carry the theory's verdicts: C-1 starts outside Delta_delta and enters it
    verdicts = set_fields(trajs[1], SC)["sets"]
    delta = verdicts["Delta"]
    assert not delta["inside"] and delta["first_entry"] > 0
    row = (
        f"| ode/karnopp | {delta['label']} | no | {format_value(delta['min_margin'])} | "
        f"{format_value(delta['first_exit'])} | {format_value(delta['first_entry'])} |"
    )
    assert row in text.splitlines()
    assert sum(line.startswith("| ode/karnopp | ") for line in text.splitlines()) == 1 + len(verdicts)


def test_colours_come_from_the_one_scheme(rrd):
    for name, color in SET_COLORS.items():
        if name == "Theta":
            continue  # not a set of case C
        assert _static(rrd, f"/{PHASE}/sets/{name}", "LineStrips2D:colors") == [_packed(rgb(color))]
    # the ODE's palette black is drawn white on the viewer's dark background, under the same style otherwise
    assert ENGINE_STYLES["ode"].color == "#000000"
    assert _static(rrd, "/timeseries/u/ode", "SeriesLines:colors") == [_packed(rgb(INK_ON_DARK))]
    assert _static(rrd, "/timeseries/u/ode", "SeriesLines:widths") == [ENGINE_STYLES["ode"].width]
    run_colors = {_static(rrd, f"/timeseries/u/{slug}", "SeriesLines:colors")[0] for slug in ("ode", "ode-karnopp")}
    assert len(run_colors) == 2 and not run_colors & {_packed(rgb(c)) for c in SET_COLORS.values()}


def _packed(c: tuple[int, int, int]) -> int:
    """rerun's packed 0xRRGGBBAA colour, opaque."""
    return (c[0] << 24) | (c[1] << 16) | (c[2] << 8) | 0xFF


def test_rerun_verifies_the_file(rrd, tmp_path, trajs):
    env = dict(os.environ, CI="1")
    exe = [sys.executable, "-m", "rerun", "rrd", "verify"]
    full = write_recording(tmp_path / "full.rrd", [trajs[1]], scenario=SC, max_points=None)
    res = subprocess.run([*exe, str(rrd), str(full)], capture_output=True, text=True, env=env, timeout=60)
    assert res.returncode == 0, res.stderr[-2000:]
    assert "2 files verified without error" in res.stderr + res.stdout
    # the check has teeth: a damaged copy fails
    bad = tmp_path / "bad.rrd"
    bad.write_bytes(rrd.read_bytes()[: rrd.stat().st_size // 2])
    res = subprocess.run([*exe, str(bad)], capture_output=True, text=True, env=env, timeout=60)
    assert res.returncode != 0


# --------------------------------------------------------------------------- contract


def test_labels_and_default_labels(tmp_path, trajs):
    assert recording.default_label(trajs[0]) == "ode"
    assert recording.default_label(trajs[1]) == "ode/karnopp"
    path = write_recording(
        tmp_path / "l.rrd", [trajs[0], trajs[0]], scenario=SC, labels=["mujoco/callback", "mujoco/native"]
    )
    assert _rows(path, "/timeseries/x/mujoco-callback") == DEFAULT_MAX_POINTS
    assert _rows(path, "/timeseries/x/mujoco-native") == DEFAULT_MAX_POINTS
    # identical default labels are told apart rather than merged into one entity
    path = write_recording(tmp_path / "d.rrd", [trajs[0], trajs[0]], scenario=SC)
    assert _rows(path, "/timeseries/x/ode-2") == DEFAULT_MAX_POINTS


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"path": "x.txt"}, "must end in .rrd"),
        ({"trajs": []}, "at least one trajectory"),
        ({"labels": ["a"]}, "one per trajectory"),
        ({"labels": ["a/b", "a-b"]}, "must be distinct"),
        ({"max_points": 3}, "max_points"),
    ],
)
def test_bad_input_is_a_usage_error_and_writes_nothing(tmp_path, trajs, kwargs, match):
    args = {"path": "x.rrd", "trajs": trajs, "labels": None, "max_points": DEFAULT_MAX_POINTS} | kwargs
    path = tmp_path / args.pop("path")
    with pytest.raises(UsageError, match=match):
        write_recording(path, args.pop("trajs"), scenario=SC, **args)
    assert list(tmp_path.iterdir()) == []


def test_batch_trajectory_is_refused(tmp_path):
    batch = ode.simulate([SC.replace(duration=0.01), SC.replace(duration=0.01, k=60.0)], dt=DT)
    with pytest.raises(UsageError, match="2 plants"):
        write_recording(tmp_path / "b.rrd", [batch], scenario=SC)


def test_failure_mid_write_leaves_no_file(tmp_path, trajs, monkeypatch):
    def boom(*args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(recording, "log_arm", boom)
    target = tmp_path / "x.rrd"
    with pytest.raises(RuntimeError, match="disk full"):
        write_recording(target, trajs, scenario=SC)
    assert list(tmp_path.iterdir()) == []


def test_simulate_cli_writes_a_recording(tmp_path, capsys):
    from smc_mujoco.cli import main

    path = tmp_path / "sim.rrd"
    rc = main(["simulate", "--scenario", "B-1", "--duration", "0.05", "--dt", "1e-5", "--rrd", str(path), "--json"])
    assert rc == 0
    assert str(path) in capsys.readouterr().out
    assert _rows(path, "/timeseries/e1/ode") == decimated_length(5001, DEFAULT_MAX_POINTS)


@pytest.mark.parametrize("points, rows", [("0", 5001), ("100", 100)])
def test_simulate_max_points_sets_the_budget(tmp_path, capsys, points, rows):
    from smc_mujoco.cli import main

    path = tmp_path / "sim.rrd"
    argv = ["simulate", "--scenario", "B-1", "--duration", "0.05", "--dt", "1e-5", "--rrd", str(path)]
    assert main([*argv, "--max-points", points]) == 0
    assert _rows(path, "/timeseries/e1/ode") == rows
    assert _property(path, "decimation")["max_points"] == (-1 if points == "0" else 100)


_DROPPED = """
import sys
from smc_mujoco.cli import _rerun_write_errors_unlogged
with _rerun_write_errors_unlogged(sys.argv[1]):
    import rerun as rr
    rec = rr.RecordingStream("smc-mujoco-test")
    mem = rec.memory_recording()  # a memory sink, as rerun's save() builds the default blueprint in one
    rec.log("a", rr.Scalars(1.0))
    del mem  # a signal while it is filled: the sink is dropped with its data
    rec.log("a", rr.Scalars(2.0))
    rec.flush()
"""


@pytest.mark.parametrize("command", ["paper", "view"])
def test_a_recording_dropped_before_it_is_saved_is_not_reported_by_rerun(command):
    """SIGTERM during ``paper`` can drop the memory sink a recording's blueprint is built in; rerun's "Dropping
    data in MemorySink" warning would be a second line beside the run's own. ``view`` keeps rerun's logging
    (the viewer it starts inherits the environment)."""
    env = {k: v for k, v in os.environ.items() if k != "RUST_LOG"}
    got = subprocess.run(
        [sys.executable, "-c", _DROPPED, command], capture_output=True, text=True, env=env, timeout=120
    )
    assert got.returncode == 0, got.stderr
    if command == "paper":
        assert got.stderr == ""
    else:
        assert "Dropping data in MemorySink" in got.stderr
