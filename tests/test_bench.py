"""The bench in both engines: logs, the generated MuJoCo model, the ODE twin, their agreement, and the physics."""

from __future__ import annotations

import math
import re

import mujoco
import numpy as np
import pytest

from smc_mujoco.errors import UsageError
from smc_mujoco.servo.drive import duty_per_rad
from smc_mujoco.sim.bench import kernels as kn
from smc_mujoco.sim.bench import mujoco as bench_mujoco
from smc_mujoco.sim.bench import ode as bench_ode
from smc_mujoco.sim.bench.logs import MeasuredLog, log_to_csv, read_log, read_logs
from smc_mujoco.sim.bench.plant import BenchPlant, check_logs, replay_inputs
from smc_mujoco.sim.bench.spec import BenchSpec

BENCH = BenchSpec(mass=0.49, length=0.1, inertia=0.0049)
PLANTS = {
    "coulomb": BenchPlant(model="coulomb", kt=0.4, R=4.0, armature=0.0015, offset=0.01, Fc=0.05, sigma=0.01),
    "stribeck": BenchPlant(model="stribeck", kt=0.4, R=4.0, armature=0.0015, offset=0.01, Fs=0.08, Fc=0.05, vs=0.1,
                           sigma=0.01),
    "load-stribeck": BenchPlant(model="load-stribeck", kt=0.4, R=4.0, armature=0.0015, offset=0.01, Fs=0.02,
                                Fc=0.01, vs=0.2, sigma=0.01, mu_s=0.4, mu_c=0.3),
    "lugre": BenchPlant(model="lugre", kt=0.4, R=4.0, armature=0.0015, offset=0.01, Fs=0.08, Fc=0.05, vs=0.1,
                        sigma=0.01, sigma0=2.0, sigma1=0.02),
}  # fmt: skip


def make_log(name: str, goal, *, kp: float = 400.0, duration: float = 1.5, off_from: float | None = None,
             seed: int = 0, q0: float = 0.0) -> MeasuredLog:  # fmt: skip
    """A log of irregular samples (5 to 6 ms apart, as the XL330's) with the goal ``goal(t)``; positions q0."""
    rng = np.random.default_rng(seed)
    t = np.cumsum(np.r_[0.0, 0.005 + 0.001 * rng.random(int(duration / 0.005) + 2)])
    t = t[t <= duration]
    enable = np.ones(t.size, dtype=bool) if off_from is None else t < off_from
    return MeasuredLog(name=name, trajectory=name, kp=kp, vin=7.4, mass=0.49, length=0.1, t=t,
                       position=np.full(t.size, q0), goal=goal(t), enable=enable, speed=None, volts=None,
                       source=f"{name}.json")  # fmt: skip


def drop_log() -> MeasuredLog:
    """Lift the pendulum, then free it: stick, slip, a free swing that friction ends."""
    return make_log("drop", lambda t: np.minimum(t / 0.8, 1.0) * 1.2, off_from=1.0, duration=2.0)


@pytest.mark.parametrize("model", sorted(PLANTS))
def test_the_engines_agree_to_rounding_on_a_replay(model):
    log = drop_log()
    a = bench_ode.replay(log, PLANTS[model], BENCH)
    b = bench_mujoco.replay(log, PLANTS[model], BENCH)
    assert a.t.size == b.t.size == math.ceil(log.duration / BENCH.dt - 1e-9) + 1
    assert np.abs(a.q - b.q).max() <= 1e-12, "MuJoCo's RK4 with the callbacks is RK4 of the ODE twin"
    assert np.abs(a.v - b.v).max() <= 1e-10
    assert np.abs(a.q).max() > 0.3  # it moved: an agreement of two resting pendulums proves nothing
    assert a.mae == pytest.approx(b.mae, abs=1e-12)


def test_a_batch_in_one_mujoco_model_gives_each_log_its_single_replay():
    logs = [drop_log(), make_log("sine", lambda t: 0.7 * np.sin(2 * np.pi * t), kp=200.0, seed=3)]
    plants = [PLANTS["stribeck"], PLANTS["stribeck"].replace(Fs=0.1, offset=-0.02)]
    batch = bench_mujoco.replay_batch(logs, plants, BENCH, vin_top=7.4)
    for lg, pl, r in zip(logs, plants, batch, strict=True):
        alone = bench_mujoco.replay(lg, pl, BENCH, vin_top=7.4)
        assert r.q.size == alone.q.size
        assert np.abs(r.q - alone.q).max() <= 1e-13  # the pendulum's world position enters MuJoCo's rounding


def test_the_population_kernel_scores_what_the_recorded_replay_scores():
    logs = [drop_log(), make_log("sine", lambda t: 0.7 * np.sin(2 * np.pi * t), kp=200.0, seed=3)]
    logs = [bench_ode.simulated_log(lg, PLANTS["stribeck"], BENCH, noise=2e-3) for lg in logs]
    ls = bench_ode.LogSet(logs, BENCH)
    plants = [PLANTS["stribeck"], PLANTS["stribeck"].replace(kt=0.5, Fc=0.03)]
    err = ls.errors(ls.rows(plants), "stribeck")
    for k, pl in enumerate(plants):
        for i, lg in enumerate(logs):
            r = bench_ode.replay(lg, pl, BENCH, vin_top=ls.vin_top)
            assert (err[k, i, 0], err[k, i, 1]) == (r.mae, r.rms)  # the same arithmetic, bit for bit
    assert err[0, :, 0].max() < err[1, :, 0].min()  # the true plant scores better than a wrong one


def test_the_generated_model_is_the_bench():
    plant = PLANTS["stribeck"]
    spec = bench_mujoco.bench_spec([plant], BENCH, 1e-3)
    model = spec.compile()
    data = mujoco.MjData(model)
    for q in (-1.0, 0.01, 0.7):
        data.qpos[0] = q
        mujoco.mj_forward(model, data)
        # MuJoCo's own gravity torque and mass matrix are the twin's -m g l sin(q - q0) and J_L + J_a
        assert -data.qfrc_bias[0] == pytest.approx(-BENCH.mgl * math.sin(q - plant.offset), rel=1e-12, abs=1e-15)
        mass = (data.qM if hasattr(data, "qM") else data.M)[0]  # MuJoCo 4 renamed qM to M
        assert mass == pytest.approx(BENCH.load_inertia + plant.armature, rel=1e-12)
    assert (model.nu, model.njnt, model.opt.integrator) == (1, 1, mujoco.mjtIntegrator.mjINT_RK4)
    xml = bench_mujoco.bench_xml(PLANTS["lugre"], BENCH)
    assert "<!-- The bench identified by smc-mujoco identify: friction model lugre." in xml
    assert re.search(r'name="bristle"', xml) and re.search(r'armature="0.0015"', xml)
    again = mujoco.MjModel.from_xml_string(xml)
    assert again.nu == 2 and again.qpos0[0] == pytest.approx(PLANTS["lugre"].offset)


def test_a_free_pendulum_without_friction_swings_at_its_period():
    bench = BenchSpec(mass=0.49, length=0.1, inertia=0.0049, dt=5e-4)
    plant = BenchPlant(model="coulomb", kt=0.4, R=4.0, armature=0.001, offset=0.0, Fc=0.0, sigma=0.0)
    log = make_log("free", lambda t: np.zeros_like(t), off_from=0.0, duration=3.0, q0=0.05)
    r = bench_ode.replay(log, plant, bench)
    up = np.flatnonzero((r.q[:-1] < 0) & (r.q[1:] >= 0))  # upward zero crossings
    period = np.diff(r.t[up]).mean()
    J = bench.load_inertia + plant.armature
    # at 0.05 rad the large-amplitude correction is (1 + q0^2 / 16) = 1.00016
    assert period == pytest.approx(2 * math.pi * math.sqrt(J / bench.mgl) * (1 + 0.05**2 / 16), rel=2e-4)
    assert r.q.max() == pytest.approx(0.05, abs=1e-6)  # no friction: no decay


@pytest.mark.parametrize(("Fs", "moves"), [(0.03, True), (0.06, False)])
def test_stiction_holds_the_arm_against_gravity_below_its_level(Fs, moves):
    plant = PLANTS["stribeck"].replace(Fs=Fs, Fc=0.02, offset=0.0)
    log = make_log("hold", lambda t: np.zeros_like(t), off_from=0.0, duration=1.0, q0=0.1)
    r = bench_ode.replay(log, plant, BENCH)
    # gravity pulls with m g l sin(0.1) = 0.0479 N m: under Fs = 0.06 the arm stays, over Fs = 0.03 it falls
    assert bool(np.abs(r.q - 0.1).max() > 0.01) is moves
    if not moves:
        assert np.array_equal(r.q, np.full(r.q.size, 0.1)) and not r.v.any()


def test_the_firmware_loop_holds_where_the_motor_balances_gravity():
    plant = BenchPlant(model="coulomb", kt=0.4, R=4.0, armature=0.0015, offset=0.0, Fc=0.0, sigma=0.02)
    log = make_log("hold", lambda t: np.full_like(t, 0.8), kp=100.0, duration=4.0)
    r = bench_ode.replay(log, plant, BENCH)
    g = 100.0 * duty_per_rad(4096, 256, 885) * 7.4 * plant.kt / plant.R  # N m per rad of error, unsaturated
    q = r.q[-1]
    assert g * (0.8 - q) == pytest.approx(BENCH.mgl * math.sin(q), rel=1e-6)  # the static balance
    assert 0.2 < q < 0.8


def test_load_dependent_friction_holds_what_plain_friction_lets_fall():
    base = dict(kt=0.4, R=4.0, armature=0.0015, offset=0.0, Fs=0.01, Fc=0.01, vs=0.2, sigma=0.01)
    goal = lambda t: np.where(t < 1.0, 0.9, 0.5)  # noqa: E731 - lift, then ask for less than gravity needs
    log = make_log("lower", goal, kp=100.0, duration=2.5)
    plain = bench_ode.replay(log, BenchPlant(model="stribeck", **base), BENCH)
    loaded = bench_ode.replay(log, BenchPlant(model="load-stribeck", mu_s=0.8, mu_c=0.8, **base), BENCH)
    i = np.searchsorted(plain.t, 1.0)
    assert plain.q[-1] < plain.q[i] - 0.02  # the arm sinks toward the new goal
    assert abs(loaded.q[-1] - loaded.q[i]) < 0.5 * abs(plain.q[-1] - plain.q[i])  # the loaded gearbox resists it


def test_inputs_hold_each_sample_until_the_next():
    log = make_log("steps", lambda t: np.floor(t / 0.1), duration=0.5)
    inp = replay_inputs(log, BENCH, 1e-3)
    grid = np.arange(inp.tab.shape[0]) * 5e-4
    for j in (0, 1, 57, 400, inp.tab.shape[0] - 1):
        i = np.searchsorted(log.t, grid[j], side="right") - 1
        assert inp.tab[j, kn.GOAL] == log.goal[i] and inp.tab[j, kn.VIN] == 7.4
    assert inp.n_steps == math.ceil(log.duration / 1e-3 - 1e-9) and inp.tab.shape[0] == 2 * inp.n_steps + 1


def test_a_csv_log_reads_back_the_samples(tmp_path):
    log = bench_ode.simulated_log(drop_log(), PLANTS["coulomb"], BENCH)
    path = tmp_path / "drop.csv"
    path.write_text(log_to_csv(log))
    back = read_log(path)
    for attr in ("t", "position", "goal", "enable"):
        np.testing.assert_array_equal(getattr(back, attr), getattr(log, attr))
    assert (back.kp, back.vin, back.trajectory) == (None, None, "drop")


def test_a_csv_log_may_carry_columns_of_its_own(tmp_path):
    path = tmp_path / "own.csv"
    path.write_text("t,position,goal_position,note\n" + "".join(f"{0.01 * i},0.0,0.1,run-a\n" for i in range(12)))
    log = read_log(path)
    assert log.t.size == 12 and log.goal[0] == 0.1 and log.enable.all()


def test_a_folder_index_names_its_logs_and_their_gains(tmp_path):
    log = bench_ode.simulated_log(drop_log(), PLANTS["coulomb"], BENCH)
    (tmp_path / "a.csv").write_text(log_to_csv(log))
    (tmp_path / "b.csv").write_text(log_to_csv(log))
    (tmp_path / "index.csv").write_text("file,trajectory,kp\na.csv,lift,200\n")
    logs = read_logs([tmp_path])
    assert [(lg.name, lg.trajectory, lg.kp) for lg in logs] == [("a", "lift", 200.0)]


def test_logs_of_another_bench_or_without_a_gain_are_refused(tmp_path):
    log = make_log("other", lambda t: t)
    with pytest.raises(UsageError, match=r"states mass=0.49, the bench's \[bench\] mass is 0.5"):
        check_logs([log], BenchSpec(mass=0.5, length=0.1, inertia=0.005))
    import dataclasses

    with pytest.raises(UsageError, match=r"other.json states no kp \(a CSV log has none\); give \[bench\] kp"):
        check_logs([dataclasses.replace(log, kp=None)], BENCH)
    with pytest.raises(UsageError, match=r'vin = "measured" needs them'):
        check_logs([log], BenchSpec(mass=0.49, length=0.1, inertia=0.0049, vin="measured"))
