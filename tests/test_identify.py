"""Identification: a fit recovers known parameters from logs the simulator made, the folds, the design, the command."""

from __future__ import annotations

import dataclasses
import json
import math
import tomllib
from html import escape as html_escape

import numpy as np
import pytest
from test_bench import BENCH, make_log

from smc_mujoco.errors import UsageError
from smc_mujoco.sim.bench.logs import log_to_csv
from smc_mujoco.sim.bench.ode import LogSet, simulated_log
from smc_mujoco.sim.bench.plant import BenchPlant
from smc_mujoco.sim.bench.spec import BenchSpec
from smc_mujoco.studies.identify.fit import fit
from smc_mujoco.studies.identify.folds import Fold, fixed_split, leave_one_trajectory_out
from smc_mujoco.studies.identify.space import search_space
from smc_mujoco.studies.identify.study import fit_fold

TRUE = BenchPlant(model="coulomb", kt=0.4, R=4.0, armature=0.0015, offset=0.01, Fc=0.05, sigma=0.01)


def synthetic_logs(plant: BenchPlant, *, noise: float = 0.0) -> list:
    """Two 2 s logs the ODE engine made from ``plant``: a sine held by the loop, a lift and a free drop."""
    tmpl = [
        make_log("sine", lambda t: 0.5 + 0.6 * np.sin(2 * np.pi * 0.6 * t), kp=300.0, duration=2.0, seed=1),
        make_log("drop", lambda t: np.minimum(t / 0.8, 1.0) * 1.2, off_from=1.0, duration=2.0, kp=600.0),
    ]
    return [simulated_log(lg, plant, BENCH, vin_top=7.4, noise=noise, seed=k) for k, lg in enumerate(tmpl)]


def test_a_fit_recovers_the_parameters_a_synthetic_log_was_made_with():
    logs = synthetic_logs(TRUE)
    space = search_space("coulomb", BENCH, logs)
    f = fit(space, LogSet(logs, BENCH, vin_top=7.4), budget=1500, seed=0)
    assert f.objective < 1e-5  # 10 urad: the replay of the found plant retraces the log
    for name in ("kt", "R", "armature", "Fc", "sigma"):
        assert getattr(f.plant, name) == pytest.approx(getattr(TRUE, name), rel=1e-3), name
    assert f.plant.offset == pytest.approx(TRUE.offset, abs=1e-5)
    assert f.evaluations <= 1500 and f.cpu_s > 0


def test_a_fit_from_the_cube_centre_starts_far_from_the_truth():
    """The recovery above is the search's doing: the cube's centre is a poor plant on these logs."""
    logs = synthetic_logs(TRUE)
    space = search_space("coulomb", BENCH, logs)
    centre = LogSet(logs, BENCH, vin_top=7.4).errors(LogSet(logs, BENCH).rows([space.plant(np.full(space.dim, 0.5))]),
                                                     "coulomb")[0, :, 0].mean()  # fmt: skip
    assert centre > 0.05  # 50 mrad


def test_the_cube_maps_a_plant_there_and_back():
    for model, extra in (("stribeck", dict(Fs=0.08, vs=0.3)), ("load-stribeck", dict(Fs=0.08, vs=0.3, mu_s=0.2)),
                         ("lugre", dict(Fs=0.08, vs=0.3, sigma0=1.0, sigma1=0.02))):  # fmt: skip
        plant = dataclasses.replace(TRUE, model=model, **extra)
        space = search_space(model, BENCH, synthetic_logs(TRUE))
        back = space.plant(space.point(plant))
        for name in ("kt", "R", "armature", "offset", "Fc", "sigma", *extra):
            assert getattr(back, name) == pytest.approx(getattr(plant, name), rel=1e-9, abs=1e-15), (model, name)


def test_a_warm_start_never_ends_worse_than_where_it_started():
    logs = synthetic_logs(TRUE.replace(model="stribeck", Fs=0.1, vs=0.3))
    bench = dataclasses.replace(BENCH, models=("coulomb", "stribeck"))
    fits = fit_fold(Fold("all", ("drop", "sine"), ()), logs, bench, budget=200, seed=0, vin_top=7.4)
    assert fits["stribeck"].objective <= fits["coulomb"].objective  # Stribeck contains Coulomb: it starts there


def _named(names_kps):
    return [dataclasses.replace(make_log(f"{t}-{int(k)}", lambda x: x, kp=k, duration=0.1), trajectory=t)
            for t, k in names_kps]  # fmt: skip


def test_the_fixed_split_holds_out_the_named_trajectories_and_gains():
    logs = _named([(t, k) for t in ("a", "b", "c") for k in (100.0, 200.0, 400.0)])
    bench = dataclasses.replace(BENCH, holdout_trajectories=("c",), holdout_gains=(200.0,))
    split = fixed_split(logs, bench)
    assert set(split.validate) == {"c-100", "c-200", "c-400", "a-200", "b-200"}
    assert set(split.train) == {"a-100", "a-400", "b-100", "b-400"}
    # the rule without the keys: the last trajectory by name and the second-lowest gain
    assert fixed_split(logs, BENCH) == split
    folds = leave_one_trajectory_out(logs)
    assert [f.name for f in folds] == ["without a", "without b", "without c"]
    assert all(set(f.train).isdisjoint(f.validate) and len(f.train) == 6 for f in folds)
    assert sorted(n for f in folds for n in f.validate) == sorted(lg.name for lg in logs)  # each log once


def test_a_split_without_held_out_logs_or_of_an_unknown_name_is_refused():
    logs = _named([("a", 100.0), ("a", 200.0)])
    with pytest.raises(UsageError, match=r"names 'z', which no log has; the logs' trajectories: a"):
        fixed_split(logs, dataclasses.replace(BENCH, holdout_trajectories=("z",)))
    with pytest.raises(UsageError, match=r"leaves 2 training and 0 held-out logs"):
        fixed_split(logs, BENCH)
    assert leave_one_trajectory_out(logs) == []


def _bench_file(tmp_path, logs_dir):
    """Four CSV logs of two trajectories (an index names them and their gains) and a bench file."""
    index = ["file,trajectory,kp"]
    for k, plant in enumerate((TRUE, TRUE.replace(offset=0.012))):
        for lg in synthetic_logs(plant, noise=1e-3):
            (logs_dir / f"{lg.name}{k}.csv").write_text(log_to_csv(lg))
            index.append(f"{lg.name}{k}.csv,{lg.trajectory},{lg.kp:g}")
    (logs_dir / "index.csv").write_text("\n".join(index) + "\n")
    cfg = tmp_path / "bench.toml"
    cfg.write_text('[bench]\nmass = 0.49\nlength = 0.1\nvin = 7.4\nmodels = ["coulomb", "stribeck"]\n'
                   'holdout_trajectories = ["sine"]\nbudget = 160\n\n[reference]\nkind = "sine"\namplitude = 0.2\n'
                   'frequency = 0.5\n\n[run]\nduration = 0.5\n')  # fmt: skip
    return cfg


def test_identify_writes_the_report_the_design_and_the_model(tmp_path, capsys):
    from smc_mujoco.cli import main
    from smc_mujoco.sim.experiment import read_experiment

    logs_dir = tmp_path / "logs"
    logs_dir.mkdir()
    cfg = _bench_file(tmp_path, logs_dir)
    out = tmp_path / "out"
    assert main(["identify", "--config", str(cfg), "--logs", str(logs_dir), "--out", str(out), "--quick",
                 "--quiet"]) == 0  # fmt: skip
    printed = capsys.readouterr().out
    assert "Ranking by held-out MAE of the fixed split (ODE):" in printed
    names = sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file())
    assert {"report.md", "report.json", "report.html", "identify.rrd", "identified.toml", "bench.xml",
            "figures/friction.png", "figures/errors.png"} <= set(names)  # fmt: skip
    assert sum(n.startswith("figures/heldout_") for n in names) == 2  # the two "sine" logs are held out
    report = json.loads((out / "report.json").read_text())
    assert [m["model"] for m in report["models"]] == ["coulomb", "stribeck"]
    assert report["engines"]["max_abs_dq_rad"] <= 1e-12 and report["engines"]["holds"]
    for m in report["models"]:
        assert m["heldout"]["ode"]["mae"] == pytest.approx(m["heldout"]["mujoco"]["mae"], abs=1e-12)
        assert m["heldout"]["ode"]["rms"] >= m["heldout"]["ode"]["mae"]
    exp = read_experiment(out / "identified.toml")
    ident = report["identified"]
    assert exp.identified.model == ident["model"] and exp.run.friction == "karnopp"
    fitted = next(m for m in report["models"] if m["model"] == ident["model"])["params"]
    assert exp.scenario.plant.J == pytest.approx(BENCH.load_inertia + fitted["armature"], rel=1e-12)
    emf = fitted["kt"] ** 2 / fitted["R"]  # the back-EMF damping is the plant's viscous term too
    assert exp.scenario.plant.sigma == pytest.approx(fitted["sigma"] + emf, rel=1e-12)
    assert exp.scenario.u_max == pytest.approx(ident["u_max"])
    from smc_mujoco.sim.bench.logs import read_logs

    q = np.concatenate([lg.position for lg in read_logs([logs_dir])])
    gravity = BENCH.mgl * np.sin(q - fitted["offset"])  # T_L over the logged motion (Eq. 26's sign: opposes u)
    assert (exp.box.lower("TL"), exp.box.upper("TL")) == pytest.approx((gravity.min(), gravity.max()), rel=1e-12)
    assert exp.scenario.plant.TL == pytest.approx(0.5 * (gravity.min() + gravity.max()), rel=1e-9, abs=1e-15)
    assert "<mujoco" in (out / "bench.xml").read_text()
    _assert_recording(out / "identify.rrd", read_logs([logs_dir]), report)
    html = (out / "report.html").read_text()
    assert "data:image/png;base64," in html and html_escape(report["ranking_text"]) in html
    assert tomllib.loads((out / "identified.toml").read_text())["identified"]["folds"] == 1 + len(report["folds"])


def _series(path, entity):
    """(times in s, values) of a scalar series of a recording, in time order."""
    from rerun.chunk import RrdReader

    times, values = [], []
    for ch in RrdReader(str(path)).stream().filter(content=entity, is_static=False):
        rb = ch.to_record_batch()
        if "Scalars:scalars" in rb.schema.names:
            times.append(rb.column("time").cast("int64").to_numpy() * 1e-9)
            values += [v[0] for v in rb.column("Scalars:scalars").to_pylist()]
    t = np.concatenate(times)
    order = np.argsort(t, kind="stable")
    return t[order], np.array(values)[order]


def _assert_recording(path, logs, report):
    """The measured positions as logged, every model's simulated ones beside them, both engines."""
    lg = next(lg for lg in logs if lg.name == report["split"]["validate"][0])
    t, q = _series(path, f"/logs/{lg.name}/position/measured")
    np.testing.assert_allclose(t, lg.t, atol=1e-9)  # whole (under the budget), on the log's own times
    np.testing.assert_array_equal(q, lg.position)
    for m in report["models"]:
        _, ode = _series(path, f"/logs/{lg.name}/position/{m['model']}")
        _, mj = _series(path, f"/logs/{lg.name}/position/{m['model']}-mujoco")
        assert ode.size == mj.size > lg.t.size and np.abs(ode - mj).max() <= 1e-12


def test_check_runs_on_the_identified_plant_and_names_it(tmp_path):
    from smc_mujoco.cli import main

    logs_dir = tmp_path / "logs"
    logs_dir.mkdir()
    cfg = _bench_file(tmp_path, logs_dir)
    out = tmp_path / "out"
    assert main(["identify", "--config", str(cfg), "--logs", str(logs_dir), "--out", str(out), "--quick",
                 "--quiet", "--no-mujoco"]) == 0  # fmt: skip
    code = main(["check", str(out / "identified.toml"), "--out", str(out / "check"), "--n", "0",
                 "--search-plants", "0", "--no-mujoco", "--json"])  # fmt: skip
    assert code in (0, 1)  # 1: a claim fails; the ledger ran either way
    report = json.loads((out / "check" / "report.json").read_text())
    assert report["design"]["identified"]["model"] in ("coulomb", "stribeck")
    assert "Identified plant: from the measured logs" in (out / "check" / "report.md").read_text()


@pytest.mark.parametrize(
    "bad", ["[bench]\nlength = 0.1", '[bench]\nmass = 0.49\nlength = 0.1\ndrive = "torque"\nvin = 5']
)
def test_a_bench_table_names_what_it_lacks_or_does_not_take(tmp_path, bad):
    from smc_mujoco.sim.experiment import parse_experiment

    with pytest.raises(UsageError, match=r"\[bench\] (needs mass|vin does not apply to drive=\"torque\")"):
        parse_experiment(bad, source="b.toml")


def test_a_torque_drive_bench_fits_without_a_resistance():
    bench = BenchSpec(mass=0.49, length=0.1, inertia=0.0049, drive="torque", kp=2.0, current_limit=1.5)
    plant = BenchPlant(model="coulomb", kt=0.3, R=1.0, armature=0.0015, offset=0.0, Fc=0.03, sigma=0.01)
    logs = [simulated_log(make_log("sine", lambda t: 0.5 * np.sin(2 * np.pi * t), kp=2.0, duration=1.5), plant, bench)]
    space = search_space("coulomb", bench, logs)
    assert space.names == ("kt", "armature", "offset", "Fc", "sigma")
    assert space.plant(space.point(plant)).kt == pytest.approx(0.3)
    f = fit(space, LogSet(logs, bench), budget=200, seed=0)
    assert f.plant.R == 1.0 and math.isfinite(f.objective)


@pytest.mark.slow
def test_a_stribeck_plant_is_recovered_through_its_coulomb_fit():
    """The study's nesting on logs the simulator made from a Stribeck plant (Fs > Fc): Coulomb first, Stribeck
    from there, 4000 evaluations each. Measured: every parameter within 1e-4, the offset within 1 urad."""
    true = TRUE.replace(model="stribeck", Fs=0.1, Fc=0.04, vs=0.3)
    logs = synthetic_logs(true)
    bench = dataclasses.replace(BENCH, models=("coulomb", "stribeck"))
    fits = fit_fold(Fold("all", ("drop", "sine"), ()), logs, bench, budget=4000, seed=0, vin_top=7.4)
    assert fits["stribeck"].objective < 1e-5
    p = fits["stribeck"].plant
    for name in ("kt", "R", "armature", "Fs", "Fc", "vs", "sigma"):
        assert getattr(p, name) == pytest.approx(getattr(true, name), rel=1e-3), name
    assert p.offset == pytest.approx(true.offset, abs=1e-5)


@pytest.mark.slow
def test_identify_on_the_xl330_logs_and_check_of_its_plant(tmp_path):
    """The vendored logs of a real servo, --quick (what CI's budget allows): both engines to 1e-9 rad on every
    replay, every model ranked, and check runs the ledger on the identified plant."""
    from pathlib import Path

    from smc_mujoco.cli import main

    example = Path(__file__).resolve().parents[1] / "examples" / "xl330-pendulum"
    out = tmp_path / "xl330"
    assert main(["identify", "--config", str(example / "bench.toml"), "--logs", str(example / "logs"), "--out",
                 str(out), "--quick", "--quiet"]) == 0  # fmt: skip
    report = json.loads((out / "report.json").read_text())
    assert report["n_logs"] == 16 and len(report["split"]["validate"]) == 7 and len(report["folds"]) == 4
    assert report["engines"]["max_abs_dq_rad"] <= 1e-9 and report["engines"]["replays"] == 128
    assert sorted(report["ranking"]) == sorted(["coulomb", "stribeck", "load-stribeck", "lugre"])
    code = main(["check", str(out / "identified.toml"), "--out", str(out / "check"), "--json"])
    assert code in (0, 1)
    checked = json.loads((out / "check" / "report.json").read_text())
    assert checked["design"]["identified"]["model"] == report["identified"]["model"]
    assert checked["design"]["name"] == f"identified-{report['identified']['model']}"


def test_the_same_seed_gives_the_same_fit_and_another_seed_another_search():
    logs = synthetic_logs(TRUE, noise=1e-3)
    space = search_space("coulomb", BENCH, logs)
    ls = LogSet(logs, BENCH, vin_top=7.4)
    a, b, c = (fit(space, ls, budget=90, seed=s) for s in (3, 3, 4))
    assert a.plant == b.plant and a.objective == b.objective  # parallel evaluation, the same bits
    assert c.plant != a.plant
