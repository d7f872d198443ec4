"""Monte Carlo over the box: seeded draws inside the set, exact verdicts, reproducibility, CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest

from smc_mujoco import cli
from smc_mujoco.errors import UsageError
from smc_mujoco.files import jsonable
from smc_mujoco.servo.scenario import SCENARIOS
from smc_mujoco.studies.montecarlo import (
    McSettings,
    chunk_inputs,
    chunk_tasks,
    draw_initial_errors,
    run_chunk,
    run_montecarlo,
    start_set,
)


def test_initial_errors_lie_inside_the_start_set():
    st = start_set(SCENARIOS["B-2"])
    assert st.name == "Omega"
    e0 = draw_initial_errors(st, 2000, np.random.default_rng(3))
    assert st.contains(e0[:, 0], e0[:, 1]).all()
    # uniform in (e1, s): both coordinates fill their intervals
    s = e0[:, 1] + st.lam * e0[:, 0]
    assert s.min() < -0.8 and s.max() > 0.8 and np.abs(e0[:, 0]).max() > 0.034
    assert start_set(SCENARIOS["A-edge-pos"]).name == "Delta"


def test_same_seed_gives_bit_identical_numbers_and_another_seed_does_not():
    sc = SCENARIOS["A-origin"]
    a = run_montecarlo(sc, n=16, seed=7, duration=0.5)
    b = run_montecarlo(sc, n=16, seed=7, duration=0.5)
    c = run_montecarlo(sc, n=16, seed=8, duration=0.5)
    assert a["sets"] == b["sets"]
    assert a["sets"]["Delta"]["worst_margin"] != c["sets"]["Delta"]["worst_margin"]
    w = a["sets"]["Delta"]["worst"]
    assert w["kind"] == ("vertex" if w["index"] < 32 else "sample") and 0 <= w["index"] < 48


def test_chunks_hold_the_32_vertices_once_then_plants_drawn_inside_the_box():
    sc = SCENARIOS["A-origin"]
    tasks = chunk_tasks(sc, McSettings("ode", "callback", n=25, seed=1, chunk_size=10, duration=0.1, dt=None))
    assert [(t.kind, t.first_run, t.n_runs) for t in tasks] == [("vertex", 0, 32), ("sample", 32, 10),
                                                                ("sample", 42, 10), ("sample", 52, 5)]  # fmt: skip
    box = sc.box
    vertices, e0v = chunk_inputs(tasks[0])
    corners = {tuple(getattr(p, k) for k in box.names) for p in vertices}
    edges = [(box.lower(k), box.upper(k)) for k in box.names]
    assert len(corners) == 32 and all(all(v in e for v, e in zip(c, edges, strict=True)) for c in corners)
    plants, e0 = chunk_inputs(tasks[3])
    for k, (lo, hi) in zip(box.names, edges, strict=True):
        vals = np.array([getattr(p, k) for p in plants])
        assert (vals > lo).all() and (vals < hi).all()
    st = start_set(sc)
    assert st.contains(e0[:, 0], e0[:, 1]).all() and st.contains(e0v[:, 0], e0v[:, 1]).all()
    # each chunk its own generator: a full chunk draws the same whatever the number of chunks after it
    again = chunk_tasks(sc, McSettings("ode", "callback", n=95, seed=1, chunk_size=10, duration=0.1, dt=None))
    assert np.array_equal(chunk_inputs(again[2])[1], chunk_inputs(tasks[2])[1])
    assert not np.array_equal(chunk_inputs(again[2])[1], chunk_inputs(again[1])[1])


def test_paper_gains_keep_every_run_inside_delta():
    res = run_montecarlo(SCENARIOS["A-edge-neg"], n=40, seed=1, duration=1.0)
    d = res["sets"]["Delta"]
    assert d["started_inside"] == 1.0 and d["stayed_inside"] == 1.0 and d["n_left"] == 0
    assert d["earliest_exit"] is None and d["worst_margin"] >= 0
    assert res["plant_steps_per_s"] > 0 and res["steps"] * res["n_runs"] > 0


def test_a_gain_below_the_bound_loses_runs_and_names_the_worst_plant():
    sc = SCENARIOS["A-origin"].replace(k=25.0)
    res = run_montecarlo(sc, n=8, seed=0, duration=1.0)
    d = res["sets"]["Delta"]
    assert d["stayed_inside"] < 1.0 and d["n_left"] >= 1 and d["worst_margin"] < 0
    assert d["earliest_exit"] is not None and 0 < d["earliest_exit"] <= 1.0
    assert set(d["worst"]["plant"]) == {"J", "Fs", "Fc", "vs", "sigma", "TL"}
    assert d["worst"]["kind"] in ("vertex", "sample")


def test_c1_runs_enter_delta_from_omega():
    res = run_montecarlo(SCENARIOS["C-1"], n=8, seed=0, duration=1.0)
    assert res["sets"]["Omega"]["stayed_inside"] == 1.0
    assert res["sets"]["Delta"]["entered_and_stayed"] == 1.0


def test_b_reports_each_runs_own_theta():
    res = run_montecarlo(SCENARIOS["B-1"], n=8, seed=0, duration=1.2)
    th = res["sets"]["Theta"]
    assert th["bounds_hold_s0_above_chatter"] == 1.0
    assert res["sets"]["Omega"]["stayed_inside"] == 1.0


def test_bad_arguments_are_usage_errors():
    with pytest.raises(UsageError, match=r"n=-1 must be an integer >= 0"):
        run_montecarlo(SCENARIOS["A-origin"], n=-1)
    with pytest.raises(UsageError, match=r"engine='nope' is not known; allowed: ode, mujoco"):
        run_montecarlo(SCENARIOS["A-origin"], engine="nope")
    with pytest.raises(UsageError, match=r"scenario 'A-origin' has no design case, so no set to draw initial states"):
        run_montecarlo(SCENARIOS["A-origin"].replace(case=""), n=1)
    with pytest.raises(UsageError, match=r"chunk_size=0 must be an integer >= 1"):
        run_montecarlo(SCENARIOS["A-origin"], n=1, chunk_size=0)
    with pytest.raises(UsageError, match=r"--workers 0 must be an integer >= 1"):
        run_montecarlo(SCENARIOS["A-origin"], n=1, workers=0)


def test_cli_json(capsys):
    assert cli.main(["montecarlo", "--scenario", "A-origin", "--n", "4", "--duration", "0.3", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    api = run_montecarlo(SCENARIOS["A-origin"], n=4, duration=0.3)
    # the command prints what the library computes (JSON-sanitised), wall times aside
    assert res["sets"] == jsonable(api["sets"]) and res["margin_quantiles"] == api["margin_quantiles"]
    assert res["sets"]["Delta"]["stayed_inside"] == 1.0
    assert cli.main(["montecarlo", "--scenario", "A-origin", "--n", "x"]) == 2


def test_mujoco_batch_agrees_with_the_ode():
    sc = SCENARIOS["A-origin"]
    cols = {}
    for engine in ("ode", "mujoco"):
        tasks = chunk_tasks(sc, McSettings(engine, "callback", n=8, seed=5, chunk_size=8, duration=0.1, dt=None))
        cols[engine] = [run_chunk(t)[0] for t in tasks]
    # callback friction in MuJoCo under RK4 is the same arithmetic as the ODE kernel, summed in another order:
    # measured over these 40 runs x 2357 steps, at most 1.4e-13 relative (max_s), 2e-14 for the other columns
    for key in ("max_abs_e1", "max_abs_e2", "max_abs_u", "min_s", "max_s", "tv_u", "Delta_margin", "Gamma_margin"):
        a = np.concatenate([c[key] for c in cols["ode"]])
        b = np.concatenate([c[key] for c in cols["mujoco"]])
        np.testing.assert_allclose(b, a, rtol=1e-12, atol=0, err_msg=key)
    assert all(np.array_equal(x["e0_e1"], y["e0_e1"]) for x, y in zip(cols["ode"], cols["mujoco"], strict=True))
    a = run_montecarlo(sc, engine="ode", n=2, seed=5, duration=0.1)
    b = run_montecarlo(sc, engine="mujoco", n=2, seed=5, duration=0.1)
    assert b["sets"]["Delta"]["worst"]["index"] == a["sets"]["Delta"]["worst"]["index"]


def _own_box_scenario():
    """A-origin with a box of its own: J and Fc by ±20 %, and T_L over a range of its own (2^3 = 8 vertices)."""
    from smc_mujoco.servo.params import UncertaintyBox

    box = UncertaintyBox(names=("J", "Fc"), ranges={"TL": (0.0, 0.4)})
    assert box.varying == ("J", "Fc", "TL") and box.n_vertices == 8
    return SCENARIOS["A-origin"].replace(box=box)


def test_a_box_of_its_own_has_its_own_vertices_and_samples_every_parameter_that_varies(tmp_path):
    import pyarrow.parquet as pq

    sc = _own_box_scenario()
    box = sc.box
    res = run_montecarlo(sc, n=7, chunk_size=3, duration=0.05, out=tmp_path / "d")
    assert (res["n_vertices"], res["n_runs"]) == (8, 15)
    rows = pq.read_table(tmp_path / "d").to_pandas().sort_values("run")
    assert rows["run"].tolist() == list(range(15))  # each run once, the samples after the 8 vertices
    vertex = rows[rows["kind"] == "vertex"]
    assert vertex["run"].tolist() == list(range(8))
    got = {tuple(r) for r in vertex[["J", "Fc", "TL"]].itertuples(index=False)}
    assert got == {(p.J, p.Fc, p.TL) for p in box.vertices()}
    samples = rows[rows["kind"] == "sample"]
    for k in ("J", "Fc", "TL"):  # drawn strictly inside each varying parameter's edges, the ranged one too
        assert ((samples[k] > box.lower(k)) & (samples[k] < box.upper(k))).all(), k
    for k in ("Fs", "vs", "sigma"):  # the others stay nominal
        assert (rows[k] == getattr(box.nominal, k)).all(), k


def test_a_resume_with_another_range_is_refused(tmp_path):
    from smc_mujoco.servo.params import UncertaintyBox

    sc = _own_box_scenario()
    run_montecarlo(sc, n=3, chunk_size=3, duration=0.05, out=tmp_path / "d")
    other = sc.replace(box=UncertaintyBox(names=("J", "Fc"), ranges={"TL": (0.0, 0.5)}))
    with pytest.raises(UsageError, match=r"was started with box=.*'ranges': \[\['TL', 0\.0, 0\.4\]\]"):
        run_montecarlo(other, n=3, chunk_size=3, duration=0.05, resume=tmp_path / "d")


def test_falsify_searches_every_parameter_that_varies():
    from smc_mujoco.studies.falsify import falsify

    sc = _own_box_scenario()
    out = falsify(sc, "max_abs_e1", 64, duration=0.05, seed=0)
    assert len(out["worst"]["point"]) == 3 + 2  # J, Fc, T_L, then e1 and s of the start set
    mc = out["montecarlo"]
    assert mc is not None
    assert 0.0 <= out["worst"]["plant"]["TL"] <= 0.4


def test_a_variant_chunk_runs_as_one_batch_and_each_run_as_alone(monkeypatch):
    # a chunk of drawn plants under a motor lag goes through one batched variant call; each row is its plant's run
    from smc_mujoco.sim.variants import ode as vo
    from smc_mujoco.sim.variants.variant import Variant
    from smc_mujoco.studies.mc_chunks import McSettings, chunk_inputs, chunk_tasks, run_chunk

    sc, var = SCENARIOS["A-origin"], Variant(tau_e=1e-3)
    settings = McSettings(engine="ode", friction="callback", n=5, seed=3, chunk_size=5, duration=0.2, dt=None,
                          variant=var)  # fmt: skip
    task = next(t for t in chunk_tasks(sc, settings) if t.kind == "sample")
    sizes = []
    batched = vo._run_batch
    monkeypatch.setattr(vo, "_run_batch", lambda Y, *rest: (sizes.append(Y.shape[0]), batched(Y, *rest)))
    cols, facts = run_chunk(task)
    monkeypatch.undo()
    assert sizes == [5]
    plants, e0 = chunk_inputs(task)
    for i, (p, (a, b)) in enumerate(zip(plants, e0, strict=True)):
        one = vo.simulate(sc.replace(plant=p, box=sc.box, e0=(float(a), float(b)), duration=0.2), var,
                          stride=facts["stride"])  # fmt: skip
        for key, col in one.stats.items():
            assert cols[key][i] == col[0] or (np.isnan(cols[key][i]) and np.isnan(col[0])), key
