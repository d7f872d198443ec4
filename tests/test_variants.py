"""Plant variants: their reductions to the paper's plant, MuJoCo against the ODE, and LuGre's steady state."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from smc_mujoco.errors import UsageError
from smc_mujoco.servo.friction import stribeck
from smc_mujoco.servo.params import NOMINAL
from smc_mujoco.servo.scenario import get_scenario
from smc_mujoco.sim import ode
from smc_mujoco.sim.mujoco.callbacks import CallbackGuard
from smc_mujoco.sim.variants import kernels as kn
from smc_mujoco.sim.variants import mujoco as vm
from smc_mujoco.sim.variants import ode as vo
from smc_mujoco.sim.variants import packing
from smc_mujoco.sim.variants.variant import GRAVITY, REFERENCE_JERK, Variant, super_twisting_gains

#: The paper's A-origin max|e1| as this project reproduces it (rad), to its printed 4 digits.
A_ORIGIN_E1 = 2.374e-4


@pytest.mark.parametrize("name", ["A-origin", "B-1", "C-1"])
def test_default_variant_is_the_paper_kernel_bit_for_bit(name):
    sc = get_scenario(name)
    a, b = ode.simulate(sc), vo.simulate(sc, Variant())
    np.testing.assert_array_equal(b.x, a.x)
    np.testing.assert_array_equal(b.u, a.u)
    for key in a.stats:
        np.testing.assert_array_equal(b.stats[key], a.stats[key])


def test_sampled_controller_without_sensor_effects_is_the_paper_kernel_bit_for_bit():
    # encoder_counts = 0, exact velocity, no noise, no delay: the paper's zero-order hold
    sc = get_scenario("A-origin").replace(sample_rate=5000.0)
    a, b = ode.simulate(sc), vo.simulate(sc, Variant(velocity="exact", noise_std=0.0, delay=0, encoder_counts=0))
    np.testing.assert_array_equal(b.x, a.x)
    np.testing.assert_array_equal(b.stats["tv_u"], a.stats["tv_u"])


def test_reduced_variant_gives_the_paper_number_in_both_engines():
    sc = get_scenario("A-origin")
    paper = ode.simulate(sc).stats["max_abs_e1"][0]
    assert abs(paper - A_ORIGIN_E1) < 5e-8  # the printed 4 digits
    for engine in (vo, vm):
        got = engine.simulate(sc, Variant()).stats["max_abs_e1"][0]
        # the ODE variant runs the paper's arithmetic; MuJoCo's RK4 sums the stages in another order
        assert abs(got - paper) <= 1e-15


def test_lugre_with_stiff_bristles_tends_to_the_stribeck_plant():
    # sigma0 -> inf: the presliding displacement g / sigma0 vanishes; 1 s holds A-origin's first peaks
    sc = get_scenario("A-origin")
    paper = ode.simulate(sc, duration=1.0).stats["max_abs_e1"][0]
    errs = []
    for s0 in (1e4, 1e6):
        var = Variant(friction="lugre", sigma0=s0, sigma1=2.0 * math.sqrt(s0 * NOMINAL.J))
        errs.append(abs(vo.simulate(sc, var, duration=1.0).stats["max_abs_e1"][0] - paper))
    assert errs[1] < errs[0] / 100.0
    assert errs[1] < 5e-8  # the paper number's printed 4 digits (measured 2.2e-8 rad)


#: One variant of each kind (and two sensor setups); the horizon is 5 s except LuGre's (1 s: its
#: bristle rate shortens the step fourfold, and 1 s already crosses every stick-slip transition kind).
CASES = {
    "lag": ("A-origin", Variant(tau_e=1e-3), None),
    "geared": ("A-origin", Variant(gear=10.0, armature=2e-4), None),
    "two-mass": ("A-origin", Variant(shaft_k=2000.0, shaft_d=0.5), None),
    "two-mass-collocated": ("A-origin", Variant(shaft_k=2000.0, shaft_d=0.5, collocated=True), None),
    "gravity": ("A-origin", Variant(mgl=1.962), None),
    "lugre": ("A-origin", Variant(friction="lugre"), 1.0),
    "super-twisting": ("C-1", Variant(law="super-twisting", k1=5.0, k2=60.0), None),
    "sensors": ("A-origin@5kHz", Variant(encoder_counts=4096, velocity="filter", velocity_tau=5e-4, noise_std=1e-5,
                                         delay=1), None),  # fmt: skip
    "super-twisting-sampled": ("A-origin@5kHz", Variant(law="super-twisting", k1=5.0, k2=60.0,
                                                        velocity="difference"), None),  # fmt: skip
}


def _scenario(name):
    if name.endswith("@5kHz"):
        return get_scenario(name.split("@")[0]).replace(sample_rate=5000.0)
    return get_scenario(name)


#: MuJoCo against the ODE, max|x_MuJoCo - x_ODE| over the whole run, rad: rounding (measured on 2026-12-21 with the
#: polynomial atan and exp: 1.3e-18 to 2.6e-16 rad for every case but the two-mass shaft, 5.1e-14 rad, where
#: MuJoCo integrates the shaft joint's stiffness and damping in its own arithmetic)
AGREE_RAD = {"two-mass": 1e-13}


@pytest.mark.parametrize("case", sorted(CASES))
def test_mujoco_matches_the_ode_for_every_variant(case):
    name, var, duration = CASES[case]
    sc = _scenario(name)
    a = vo.simulate(sc, var, duration=duration)
    b = vm.simulate(sc, var, duration=duration, callbacks="native")  # the default's; the Python ones: same bits
    assert a.dt == b.dt and a.steps == b.steps
    tol = AGREE_RAD.get(case, 1e-15)
    assert np.abs(a.x - b.x).max() <= tol
    assert abs(a.stats["max_abs_e1"][0] - b.stats["max_abs_e1"][0]) <= tol


def test_each_variant_changes_the_result():
    # the variants are not the paper's plant in disguise: each one moves the trajectory off the paper's
    paper = ode.simulate(get_scenario("A-origin"), duration=1.0)
    for case in ("lag", "geared", "two-mass", "gravity", "lugre"):
        name, var, _ = CASES[case]
        got = vo.simulate(_scenario(name), var, duration=1.0)
        assert np.abs(got.x[0, :: got.t.size // 1000] - np.interp(got.t[:: got.t.size // 1000], paper.t,
                                                                    paper.x[0])).max() > 1e-7, case  # fmt: skip


def _compiled(var, dt=1e-4):
    sc = get_scenario("A-origin")
    with CallbackGuard() as guard:
        return guard.compile(vm.build_spec(sc, var, dt, continuous_stw=False))


def _mass_matrix(m, d):
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    return M


def test_mujoco_elements_are_the_ode_equations():
    # actuator filter: act' = (ctrl - act) / tau_e (the electrical state of Eq. 1)
    m = _compiled(Variant(tau_e=2e-3))
    d = mujoco.MjData(m)
    d.ctrl[0], d.act[0] = 3.0, 1.0
    mujoco.mj_forward(m, d)
    assert d.act_dot[0] == pytest.approx((3.0 - 1.0) / 2e-3, rel=1e-15)
    assert d.qfrc_actuator[0] == pytest.approx(1.0, rel=1e-15)
    # armature and gear: mass matrix J + N^2 J_r, joint torque N ctrl
    m = _compiled(Variant(gear=10.0, armature=2e-4))
    d = mujoco.MjData(m)
    d.ctrl[0] = 0.5
    mujoco.mj_forward(m, d)
    assert _mass_matrix(m, d)[0, 0] == pytest.approx(NOMINAL.J + 100.0 * 2e-4, rel=1e-14)
    assert d.qfrc_actuator[0] == pytest.approx(5.0, rel=1e-15)
    # shaft: the torque on the shaft joint is -K (x - x_m) - D (x' - x_m')
    m = _compiled(Variant(shaft_k=2000.0, shaft_d=0.5))
    d = mujoco.MjData(m)
    d.qpos[:] = 0.1, -0.01
    d.qvel[:] = 0.0, 0.3
    mujoco.mj_forward(m, d)
    assert d.qfrc_passive[1] == pytest.approx(-2000.0 * -0.01 - 0.5 * 0.3, rel=1e-14)
    assert d.qfrc_passive[0] == 0.0
    # two coaxial hinges, the second relative to the first: M = [[J_m + J_l, J_l], [J_l, J_l]]
    np.testing.assert_allclose(_mass_matrix(m, d), [[NOMINAL.J, 0.5 * NOMINAL.J], [0.5 * NOMINAL.J, 0.5 * NOMINAL.J]],
                               rtol=1e-14)  # fmt: skip
    # gravity: the load torque's configuration-dependent part m g l sin x
    m = _compiled(Variant(mgl=1.962))
    d = mujoco.MjData(m)
    for x in (0.3, -1.1, 2.0):
        d.qpos[0] = x
        mujoco.mj_forward(m, d)
        assert d.qfrc_bias[0] == pytest.approx(1.962 * math.sin(x), rel=1e-12, abs=1e-15)
        assert _mass_matrix(m, d)[0, 0] == pytest.approx(NOMINAL.J, rel=1e-14)


@pytest.mark.parametrize("v", [-1.5, -0.02, -0.004, 0.001, 0.01, 0.3, 2.0])
def test_lugre_steady_state_is_eq27(v):
    # at a constant velocity the bristle settles and LuGre's friction is Eq. 27 with sigma2 = sigma
    var = Variant(friction="lugre", sigma0=1e5, sigma1=300.0)
    sc = get_scenario("A-origin")
    b = vo.prepare(sc, friction="callback", modes=("callback",), dt=None, duration=None, stride=1, tail_from=1.0,
                   stick_band=None)  # fmt: skip
    p = packing.pack(sc, var, b).p
    tc = max(NOMINAL.Fs, NOMINAL.Fc) / (1e5 * abs(v))  # the slowest bristle time constant g / (sigma0 |v|), s
    z, h = 0.0, tc / 50.0
    for _ in range(60 * 50):  # 60 time constants of RK4 at 50 steps each
        a1 = kn.bristle_rate(v, z, p)
        a2 = kn.bristle_rate(v, z + 0.5 * h * a1, p)
        a3 = kn.bristle_rate(v, z + 0.5 * h * a2, p)
        a4 = kn.bristle_rate(v, z + h * a3, p)
        z += h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    zdot = kn.bristle_rate(v, z, p)
    F = kn.friction(v, z, zdot, p, True)
    assert F == pytest.approx(stribeck(v, NOMINAL.Fs, NOMINAL.Fc, NOMINAL.vs, NOMINAL.sigma), rel=1e-9)


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"shaft_k": 0.0}, "shaft_k=0.0 must be > 0"),
        ({"load_share": 1.0}, "load_share=1.0 must lie strictly between 0 and 1"),
        ({"encoder_counts": 1.5}, "encoder_counts=1.5 must be an integer >= 0"),
        ({"velocity": "kalman"}, "velocity='kalman' is not known"),
        ({"velocity": "filter"}, "velocity_tau=0.0 must be > 0 s"),
        ({"law": "super-twisting"}, "k1=0.0 must be > 0"),
        ({"tau_e": -1e-3}, "tau_e=-0.001 must be >= 0"),
    ],
)
def test_bad_variants_are_refused(changes, match):
    with pytest.raises(UsageError, match=match):
        Variant(**changes)


def test_sensor_effects_need_a_sampled_controller():
    with pytest.raises(UsageError, match="need a sampled controller"):
        vo.simulate(get_scenario("A-origin"), Variant(encoder_counts=4096), duration=0.01)


def test_a_load_arm_heavier_than_its_inertia_is_refused():
    # m l^2 = mgl l / g must stay below J = 0.2 kg m^2
    with pytest.raises(UsageError, match="beyond the load inertia"):
        vm.simulate(get_scenario("A-origin"), Variant(mgl=0.2 * GRAVITY / 0.1 * 1.01, arm_length=0.1), duration=0.01)


def test_reference_jerk_bound_holds():
    # |d a_d / dt| on a fine grid over one period stays below the bound and reaches it (the bound is tight)
    from smc_mujoco.servo.reference import reference

    t = np.linspace(0.0, 1.0, 200_001)
    _, _, ad = reference(t)
    jerk = np.abs(np.gradient(ad, t))
    assert jerk.max() <= REFERENCE_JERK * (1.0 + 1e-9)
    assert jerk.max() > REFERENCE_JERK * (1.0 - 1e-6)  # central differences at 5e-6 s: 1e-7 relative


@pytest.mark.parametrize("name", ["B-1", "C-1"])
def test_super_twisting_against_sgn_and_atan(name):
    # Levant's gains from the reference's jerk: far less switching than sgn (TV(u)/T 340 against 2.9e5 and
    # 8.0e5 N m/s), but the friction's jump at each velocity reversal (outside the rule's Lipschitz
    # hypothesis) is more than its integral can follow: the error overshoots e1(0) and stays near 0.04 rad
    sc = get_scenario(name)
    k1, k2 = super_twisting_gains(sc.box.upper("J"))
    J_max = 0.24  # the +20 % box edge of J = 0.2 kg m^2
    assert (k1, k2) == pytest.approx((1.5 * J_max * math.sqrt(104.0) * math.pi, 1.1 * J_max * 104.0 * math.pi**2),
                                     rel=1e-15)  # fmt: skip
    runs = {law: ode.simulate(sc.replace(law=law, gamma=141.0)) for law in ("sgn", "atan")}
    runs["stw"] = vo.simulate(sc, Variant(law="super-twisting", k1=k1, k2=k2), dt=1e-5)
    tv = {k: t.stats["tv_u"][0] / t.duration for k, t in runs.items()}
    tail = {k: t.stats["tail_max_abs_e1"][0] for k, t in runs.items()}
    assert tv["stw"] < tv["sgn"] / 100.0
    assert tail["stw"] > 10.0 * tail["atan"]
    # sgn and atan never leave the initial error's bound; super-twisting does
    for law in ("sgn", "atan"):
        assert runs[law].stats["max_abs_e1"][0] == pytest.approx(abs(sc.e0[0]), rel=1e-12)
    assert runs["stw"].stats["max_abs_e1"][0] > 1.2 * abs(sc.e0[0])


def _mixed_box(sc, n=6):
    # the nominal plant and vertices spread over the box (each differs from its neighbours in several parameters)
    vertices = sc.box.vertices()
    picks = np.linspace(0, len(vertices) - 1, n - 1).round().astype(int)
    return [sc] + [sc.replace(plant=vertices[j], box=sc.box, name=f"{sc.name}/v{j}") for j in picks]


@pytest.mark.parametrize("case", ["lag", "geared", "two-mass", "gravity", "sensors", "lugre", "super-twisting"])
def test_a_batch_of_plants_is_each_plant_alone_bit_for_bit(case):
    import numba

    name, var, _ = CASES[case]
    group = _mixed_box(_scenario(name))
    # LuGre's step follows each plant's bristle rate: the nominal's for all puts the plants on one grid
    dt = packing.variant_dt(group[0], var, None, 0.2)
    alone = [vo.simulate(sc, var, dt=dt, duration=0.2) for sc in group]
    threads = numba.get_num_threads()
    try:
        for n_threads in (1, 2):
            numba.set_num_threads(min(n_threads, numba.config.NUMBA_NUM_THREADS))
            batch = vo.simulate(group, var, dt=dt, duration=0.2)  # stack() refuses plants on different grids
            assert batch.names == tuple(sc.name for sc in group)
            for i, one in enumerate(alone):
                for field in ("x", "v", "u", "friction", "e1", "e2"):
                    np.testing.assert_array_equal(getattr(batch, field)[i], getattr(one, field)[0], err_msg=field)
                for key in one.stats:
                    np.testing.assert_array_equal(batch.stats[key][i], one.stats[key][0], err_msg=key)
    finally:
        numba.set_num_threads(threads)


def test_a_diverging_plant_of_a_batch_is_named_with_its_time_and_state():
    # explicit RK4 of the viscous term with h sigma / J = 50 diverges; its neighbours in the batch do not
    from smc_mujoco.errors import SimulationError

    sc = get_scenario("B-1")
    stiff = sc.plant.replace(sigma=1e6)
    group = [sc, sc.replace(plant=stiff, name="runaway"), sc.replace(plant=stiff, name="second"), sc]
    with pytest.raises(SimulationError) as alone:
        vo.simulate(group[1], Variant(), dt=1e-5, duration=0.05)
    assert "runaway: the state diverged at t = " in str(alone.value)
    assert "last finite state at t = " in str(alone.value)
    with pytest.raises(SimulationError) as batch:
        vo.simulate(group, Variant(), dt=1e-5, duration=0.05)
    assert str(batch.value) == str(alone.value)  # the first diverging plant in order, as it diverges alone


def test_a_batch_over_its_memory_bound_runs_in_calls_of_that_size(monkeypatch):
    var = Variant(tau_e=1e-3)
    group = _mixed_box(get_scenario("A-origin"))
    alone = vo.simulate(group, var, duration=0.05)
    b = vo.prepare(group[0], friction="callback", modes=("callback",), dt=None, duration=0.05, stride=1,
                   tail_from=1.0, stick_band=None)  # fmt: skip
    monkeypatch.setattr(vo, "BATCH_BYTES", 2 * 4 * 8 * (b.n_steps + 1))  # two plants' records
    sizes = []
    batched = vo._run_batch
    monkeypatch.setattr(vo, "_run_batch", lambda Y, *rest: (sizes.append(Y.shape[0]), batched(Y, *rest)))
    split = vo.simulate(group, var, duration=0.05)
    assert sizes == [2, 2, 2]
    np.testing.assert_array_equal(split.x, alone.x)
    for key in alone.stats:
        np.testing.assert_array_equal(split.stats[key], alone.stats[key])
