from __future__ import annotations

import numpy as np
import pytest
from numpy.typing import NDArray

from smc_mujoco.errors import SimulationError, UsageError
from smc_mujoco.servo.control import smc_control
from smc_mujoco.servo.friction import stribeck
from smc_mujoco.servo.params import UncertaintyBox
from smc_mujoco.servo.reference import reference
from smc_mujoco.servo.scenario import SCENARIOS, Scenario
from smc_mujoco.sim.ode import simulate
from smc_mujoco.sim.ode_kernel import BLOCK, blocks_of
from smc_mujoco.sim.timestep import RK4_STABILITY, max_loop_gain, stable_dt_limit
from smc_mujoco.sim.trajectory import stats_from_samples


def rk4_reference(sc: Scenario, *, dt: float, n_steps: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """A plain-Python RK4 of one scenario (callback friction, continuous control): the check on the kernel.

    Returns ``(x, v)`` at every step, each (n_steps + 1,).
    """
    p = sc.plant

    def f(t: float, x: float, v: float) -> tuple[float, float]:
        xd, vd, _ = reference(t)
        u = float(smc_control((v - vd) + sc.lam * (x - xd), sc.law_id, sc.k, sc.gamma, sc.u_max))
        return v, (u - float(stribeck(v, p.Fs, p.Fc, p.vs, p.sigma)) - p.TL) / p.J  # Eq. 26-27

    x, v = sc.x0
    xo, vo = [x], [v]
    for n in range(n_steps):
        t = n * dt
        k1 = f(t, x, v)
        k2 = f((2 * n + 1) * (0.5 * dt), x + 0.5 * dt * k1[0], v + 0.5 * dt * k1[1])
        k3 = f((2 * n + 1) * (0.5 * dt), x + 0.5 * dt * k2[0], v + 0.5 * dt * k2[1])
        k4 = f((n + 1) * dt, x + dt * k3[0], v + dt * k3[1])
        x = x + dt / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
        v = v + dt / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
        xo.append(x)
        vo.append(v)
    return np.array(xo), np.array(vo)


@pytest.mark.parametrize("name", ["A-origin", "B-1", "C-1"])
def test_kernel_is_bit_identical_to_a_python_rk4(name):
    sc = SCENARIOS[name]
    traj = simulate(sc, dt=1e-5, duration=0.02)
    x, v = rk4_reference(sc, dt=1e-5, n_steps=traj.steps)
    np.testing.assert_array_equal(traj.x[0], x)
    np.testing.assert_array_equal(traj.v[0], v)


@pytest.mark.parametrize("friction", ["callback", "karnopp"])
def test_batch_reproduces_single_runs_exactly(friction):
    box = UncertaintyBox()
    names = ["A-origin", "B-2", "C-1"]
    batch = [SCENARIOS[n].replace(plant=p) for n, p in zip(names, box.sample(3, seed=3), strict=True)]
    together = simulate(batch, dt=1e-5, duration=0.3, friction=friction)
    for i, sc in enumerate(batch):
        alone = simulate(sc, dt=1e-5, duration=0.3, friction=friction)
        for field in ("x", "v", "u", "friction", "s"):
            np.testing.assert_array_equal(getattr(together, field)[i], getattr(alone, field)[0])
        for key, value in alone.stats.items():
            np.testing.assert_array_equal(together.stats[key][i], value[0])


def test_per_step_stats_match_the_samples_and_survive_decimation():
    sc = SCENARIOS["C-1"]
    full = simulate(sc, duration=1.5, tail_from=1.0)
    from_samples = stats_from_samples(full.t, full.e1, full.e2, full.s, full.u, tail_from=1.0)
    for key, value in from_samples.items():
        np.testing.assert_allclose(full.stats[key], value, rtol=1e-13, atol=1e-15, err_msg=key)
    thin = simulate(sc, duration=1.5, tail_from=1.0, stride=50)
    assert thin.t.size == full.steps // 50 + 1
    np.testing.assert_array_equal(thin.x[0], full.x[0, ::50])
    for key in full.stats:
        np.testing.assert_array_equal(thin.stats[key], full.stats[key])


def test_a_origin_converges_in_the_step():
    sc = SCENARIOS["A-origin"]
    coarse = simulate(sc, dt=1e-5).stats["max_abs_e1"][0]
    fine = simulate(sc, dt=5e-6).stats["max_abs_e1"][0]
    default = simulate(sc).stats["max_abs_e1"][0]
    assert abs(coarse - fine) / fine < 0.5e-4  # four significant digits
    assert abs(default - fine) / fine < 1e-3  # the default step is within 0.1 %


@pytest.mark.parametrize("name", ["B-1", "B-3"])
def test_sgn_tail_error_shrinks_with_the_step(name):
    sc = SCENARIOS[name]
    tails = [simulate(sc, dt=h, duration=1.5).stats["tail_max_abs_e1"][0] for h in (4e-5, 2e-5, 1e-5)]
    assert tails[0] > tails[1] > tails[2] > 0
    # discrete sgn chattering is first order in h: halving h about halves the tail error
    assert 1.6 < tails[0] / tails[1] < 2.4 and 1.6 < tails[1] / tails[2] < 2.4


def test_default_step_follows_the_stability_bound():
    for name in ("A-origin", "C-1"):
        sc = SCENARIOS[name]
        traj = simulate(sc, duration=0.01)
        assert 0.9 < traj.dt * max_loop_gain(sc) <= 1.0
    assert simulate(SCENARIOS["B-1"], duration=0.01).dt == pytest.approx(1e-5, rel=1e-12)


def test_unstable_step_is_refused_and_the_bound_is_real():
    sc = SCENARIOS["C-1"]
    limit = stable_dt_limit(sc)
    with pytest.raises(UsageError, match="unstable"):
        simulate(sc, dt=1e-4, duration=0.01)
    # the bound is set at the box's smallest J; the plant at J_min really is unstable beyond it
    j_min = sc.replace(plant=sc.plant.replace(J=0.16), box=sc.box)
    assert limit == pytest.approx(RK4_STABILITY / max_loop_gain(j_min), rel=1e-12)

    def tail_abs_s(factor: float) -> float:
        h = factor * limit
        n = int(0.3 / h)
        x, v = rk4_reference(j_min, dt=h, n_steps=n)
        traj_t = np.arange(n + 1) * h
        xd, vd, _ = reference(traj_t)
        return float(np.abs((v - vd) + j_min.lam * (x - xd))[n // 2 :].max())

    converged, inside, outside = tail_abs_s(0.2), tail_abs_s(0.95), tail_abs_s(2.0)
    # inside the bound the result is the converged one; past it the fast mode is no longer
    # damped and settles, because the atan saturates, on a numerical oscillation (3x here)
    assert abs(inside - converged) / converged < 0.1
    assert outside > 2.0 * converged


def test_divergence_stops_with_time_and_state():
    runaway = Scenario("runaway", "", "sgn", 1.0, 0.0, (0.0, 0.0), plant=SCENARIOS["B-1"].plant.replace(TL=1e8, J=0.01))
    with pytest.raises(SimulationError, match=r"runaway: the state diverged at t = "):
        simulate(runaway, duration=1.0)


def test_memory_check_refuses_huge_recordings():
    with pytest.raises(UsageError, match="GiB"):
        simulate(SCENARIOS["B-1"], duration=1e7)


def test_karnopp_holds_a_body_at_rest_that_eq27_lets_slide():
    # |u - T_L| <= 0.1 + 2 < Fs = 2.19: Karnopp sticks; Eq. 27 with sgn(0) = 0 lets T_L push it
    weak = Scenario("weak", "", "sgn", 0.1, 0.0, (0.0, 0.0))
    stuck = simulate(weak, friction="karnopp", duration=0.2)
    slid = simulate(weak, friction="callback", duration=0.2)
    assert np.abs(stuck.x).max() == 0.0
    assert np.abs(slid.x).max() > 1e-6


def test_sampled_controller_holds_u_between_samples():
    sc = SCENARIOS["A-origin"].replace(sample_rate=1000.0)
    traj = simulate(sc, duration=0.05, dt=1e-5)
    per = round(1e-3 / traj.dt)
    u = traj.u[0]
    for j in range(0, u.size - per, per):
        assert np.all(u[j : j + per] == u[j])
    assert np.unique(u).size > 10
    with pytest.raises(UsageError, match="controller period"):
        simulate(sc, dt=2e-3, duration=0.05)


@pytest.mark.parametrize(
    ("options", "needle"),
    [
        ({"friction": "native"}, r"friction='native' is not known; allowed: callback, karnopp$"),
        ({"stride": 0}, r"stride=0 must be an integer >= 1"),
        ({"stride": 2.0}, r"stride=2.0 must be an integer >= 1"),
        ({"dt": -1e-5}, r"dt=-1e-05 must be > 0"),
        ({"duration": float("nan")}, r"duration=nan is not finite"),
        ({"stick_band": 0.0}, r"stick_band=0.0 must be a finite number > 0"),
    ],
    ids=["friction", "stride-0", "stride-float", "dt", "duration", "stick-band"],
)
def test_bad_options_name_the_value_and_what_is_allowed(options, needle):
    with pytest.raises(UsageError, match=needle):
        simulate(SCENARIOS["A-origin"], **options)


def test_a_batch_that_mixes_sampled_and_continuous_controllers_is_refused():
    sc = SCENARIOS["A-origin"]
    with pytest.raises(UsageError, match="a batch mixes sampled and continuous controllers"):
        simulate([sc, sc.replace(sample_rate=1000.0)], duration=0.01)


@pytest.mark.parametrize(("friction", "rate"), [("callback", None), ("karnopp", None), ("callback", 2000.0)])
def test_blocks_of_a_large_batch_reproduce_single_runs_exactly(friction, rate):
    """More plants than one block (threads, a partial last block, laws that cut blocks short): each plant's bits
    as alone, where it runs through the one-plant build of the kernel."""
    plants = UncertaintyBox().sample(BLOCK + 19, seed=21)
    names = ["A-origin", "B-1", "C-1", "A-edge-neg", "B-3"]
    tanh = {"law": "tanh", "k": 50.0, "gamma": 200.0}
    batch = [
        SCENARIOS[names[i % 5]].replace(plant=p, sample_rate=rate, **(tanh if i % 7 == 3 else {}))
        for i, p in enumerate(plants)
    ]
    cut = blocks_of(np.array([sc.law_id for sc in batch]))
    assert len(cut) > 2 and (cut[:, 1] - cut[:, 0]).max() <= BLOCK and (cut[:, 1] - cut[:, 0]).min() == 1
    together = simulate(batch, dt=1e-5, duration=0.1, friction=friction, stride=4, tail_from=0.05)
    for i in (0, 3, 7, 8, 11, 16, BLOCK, BLOCK + 18):
        alone = simulate(batch[i], dt=1e-5, duration=0.1, friction=friction, stride=4, tail_from=0.05)
        for field in ("x", "v", "u", "friction"):
            np.testing.assert_array_equal(getattr(together, field)[i], getattr(alone, field)[0])
        for key, value in alone.stats.items():
            np.testing.assert_array_equal(together.stats[key][i], value[0])


def test_a_batch_gives_the_same_bits_on_one_thread_and_on_two():
    import numba

    plants = UncertaintyBox().sample(3 * BLOCK + 5, seed=9)  # four blocks: two threads share them
    batch = [SCENARIOS["A-origin"].replace(plant=p) for p in plants]
    before = numba.get_num_threads()
    runs = {}
    try:
        for n in (1, min(2, numba.config.NUMBA_NUM_THREADS)):
            numba.set_num_threads(n)
            runs[n] = simulate(batch, dt=1e-5, duration=0.05, stride=10)
    finally:
        numba.set_num_threads(before)
    one, two = runs.values() if len(runs) == 2 else (runs[1], runs[1])
    for field in ("x", "v", "u", "friction"):
        np.testing.assert_array_equal(getattr(one, field), getattr(two, field))
    for key in one.stats:
        np.testing.assert_array_equal(one.stats[key], two.stats[key])


def test_an_implicit_sampled_batch_reproduces_its_single_runs_exactly():
    plants = UncertaintyBox().sample(12, seed=5)
    batch = [SCENARIOS["B-1"].replace(plant=p, sample_rate=2000.0, discretization="implicit") for p in plants]
    together = simulate(batch, dt=1e-5, duration=0.05, stride=5)
    for i in (0, 11):
        alone = simulate(batch[i], dt=1e-5, duration=0.05, stride=5)
        np.testing.assert_array_equal(together.x[i], alone.x[0])
        np.testing.assert_array_equal(together.u[i], alone.u[0])
        np.testing.assert_array_equal(together.stats["tv_u"][i], alone.stats["tv_u"][0])


def test_a_block_holds_consecutive_plants_of_one_law_and_at_most_block_plants():
    laws = np.array([1] * 70 + [0, 0, 1, 3])
    np.testing.assert_array_equal(blocks_of(laws, size=64), [[0, 64, 1], [64, 70, 1], [70, 72, 0], [72, 73, 1],
                                                             [73, 74, 3]])  # fmt: skip
    assert blocks_of(np.array([], dtype=np.int64)).shape == (0, 3)


def test_a_plant_that_diverges_in_a_block_is_named_and_the_others_are_unharmed():
    good = SCENARIOS["B-1"]
    runaway = Scenario("runaway", "", "sgn", 1.0, 0.0, (0.0, 0.0), plant=good.plant.replace(TL=1e8, J=0.01))
    needle = r"^runaway: the state diverged at t = 0.00011 s \(step 11, dt = 1e-05 s\)"
    with pytest.raises(SimulationError, match=needle):
        simulate([good] * 10 + [runaway] + [good] * 5, dt=1e-5, duration=0.01)


@pytest.mark.parametrize("stride", [1, 7, 1000])
def test_the_recorded_reference_is_eq29_at_the_recorded_times(stride):
    traj = simulate([SCENARIOS["A-origin"]] * 9, duration=2.0, stride=stride)
    xd, vd, _ = reference(traj.t)
    np.testing.assert_array_equal(traj.xd, xd)
    np.testing.assert_array_equal(traj.vd, vd)
    np.testing.assert_array_equal(traj.e1, traj.x - xd[None, :])


def test_the_serial_and_the_threaded_kernel_are_cached_apart():
    """numba's cache keys code by function name and signature, not by options: one name would let one build
    load the other's code (a batch without threads, or a single plant that starts them)."""
    from smc_mujoco.sim import ode, ode_kernel

    assert ode_kernel.rk4_chunk.targetoptions.get("parallel") and not ode._chunk_serial.targetoptions.get("parallel")
    assert ode_kernel.rk4_chunk.py_func.__qualname__ != ode._chunk_serial.py_func.__qualname__
