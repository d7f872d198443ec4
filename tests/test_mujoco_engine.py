"""The MuJoCo engine against the ODE engine, its batch against single runs, its callback guard, its bad input.

The cross-model tests follow MuJoCo's own rollout tests: the same computation two ways, compared with
written-out tolerances. In ``callback`` mode MuJoCo's RK4 with the callbacks at every stage is the ODE
engine's RK4 up to rounding; in the native modes MuJoCo's own dry friction differs from Eq. 27 and the
tests bound the measured difference and require the same set verdicts.
"""

from __future__ import annotations

import inspect
import json
import math
import threading

import mujoco
import numpy as np
import pytest

from smc_mujoco.cli import main
from smc_mujoco.errors import SimulationError, UsageError
from smc_mujoco.servo.params import UncertaintyBox
from smc_mujoco.servo.reference import reference
from smc_mujoco.servo.scenario import SCENARIOS
from smc_mujoco.sim import engines, ode
from smc_mujoco.sim.mujoco import callbacks as cb
from smc_mujoco.sim.mujoco import engine as me
from smc_mujoco.theory.sets import EXIT_TOL, sets_for

CROSS = ["A-origin", "B-1", "C-1"]

# Measured max |e1_mujoco - e1_ode| over 1 s at the default step (native mode): A-origin 4.1e-6 rad,
# B-1 5.2e-7 rad, C-1 1.3e-6 rad. The bounds leave a factor of about 2.5 to 4 for other platforms.
NATIVE_E1_BOUND = {"A-origin": 1e-5, "B-1": 2e-6, "C-1": 5e-6}

OTHER_PASSIVE_CALLS: list[int] = []


def _verdicts(traj, sc) -> dict[str, bool]:
    """Stayed inside each of the scenario's sets at every step (exact, from the per-step stats)."""
    return {st.name: bool(st.stats_margin(traj.stats)[0] >= -EXIT_TOL) for st in sets_for(sc)}


def _mass_matrix(m, d):
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    return full


@pytest.fixture(scope="module")
def ode_runs():
    return {name: ode.simulate(SCENARIOS[name], duration=1.0) for name in CROSS}


# --------------------------------------------------------------------------- the model file


def test_servo_xml_loads_as_is_and_has_the_native_friction():
    m = mujoco.MjModel.from_xml_path(str(me.DEFAULT_MODEL))  # what MuJoCo's viewer does with the file
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    assert (m.njnt, m.nu, m.opt.integrator) == (1, 1, mujoco.mjtIntegrator.mjINT_RK4)
    np.testing.assert_array_equal(_mass_matrix(m, d), [[0.2]])  # J of Table 1 exactly: the arm adds no inertia
    assert m.dof_damping[0] == 0.65 and m.dof_frictionloss[0] == 16.69
    assert m.ngeom >= 2  # something to see in the viewer


@pytest.mark.parametrize("friction", ["callback", "native"])
def test_batch_model_has_each_plants_inertia_and_friction_exactly(friction):
    box = UncertaintyBox()
    batch = [SCENARIOS["A-origin"].replace(plant=p) for p in box.vertices()[:5]]
    m = me.build_model(me.load_servo_spec(), batch, friction=friction, dt=1e-5)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    J = np.array([sc.plant.J for sc in batch])
    np.testing.assert_array_equal(_mass_matrix(m, d), np.diag(J))  # one independent hinge per plant
    if friction == "native":
        np.testing.assert_array_equal(m.dof_damping, [sc.plant.sigma for sc in batch])
        np.testing.assert_array_equal(m.dof_frictionloss, [sc.plant.Fc for sc in batch])
    else:
        assert not m.dof_damping.any() and not m.dof_frictionloss.any()
    assert m.opt.timestep == 1e-5 and m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4


def test_stiff_native_friction_sticks_and_the_soft_one_creeps():
    """10 N m against Fc = 16.69 N m for 0.1 s from rest: MuJoCo's default friction solver creeps at 0.053 rad/s."""
    creep = {}
    for friction in ("native", "native-soft"):
        m = me.build_model(me.load_servo_spec(), [SCENARIOS["A-origin"]], friction=friction, dt=1e-5)
        d = mujoco.MjData(m)
        d.ctrl[0] = 10.0
        for _ in range(10_000):
            mujoco.mj_step(m, d)
        creep[friction] = abs(float(d.qvel[0]))
    assert creep["native"] < 1e-6  # measured 5e-8 rad/s
    assert 0.04 < creep["native-soft"] < 0.07  # measured 0.0526 rad/s


# --------------------------------------------------------------------------- cross-model


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_every_paper_scenario_is_the_ode_to_1e_15_rad_in_callback_mode(name):
    """Both engines run the same law, friction and elementary functions: only RK4's own rounding differs."""
    a = ode.simulate(SCENARIOS[name], duration=0.5)
    b = me.simulate(SCENARIOS[name], duration=0.5)
    assert a.steps == b.steps
    assert np.abs(b.e1 - a.e1).max() <= 1e-15


@pytest.mark.parametrize("name", CROSS)
def test_callback_mode_is_the_ode_to_rounding(ode_runs, name):
    a = ode_runs[name]
    b = me.simulate(SCENARIOS[name], duration=1.0)
    assert (b.engine, b.friction_mode, b.dt, b.steps) == ("mujoco", "callback", a.dt, a.steps)
    np.testing.assert_array_equal(b.t, a.t)
    # The required agreement is 1e-9 rad in e1; the loop's high gain shrinks a force error by about
    # 1/(k gamma lambda), so e1 alone would not see e.g. a float32 friction torque: every signal is
    # held to about 100x the rounding level measured (e1 4e-17 rad, e2 3e-15 rad/s, u 1.2e-11 N m,
    # F 2.4e-12 N m, stats 7e-16). e1 is held to 1e-15 rad, the engines' agreement the speed work promises
    # (measured with the polynomial atan and exp: at most 2.7e-16 rad over 5 s, `compare --json`).
    np.testing.assert_allclose(b.e1, a.e1, atol=1e-15, rtol=0)
    np.testing.assert_allclose(b.e2, a.e2, atol=1e-12, rtol=0)
    np.testing.assert_allclose(b.u, a.u, atol=1e-9, rtol=0)
    np.testing.assert_allclose(b.friction, a.friction, atol=1e-9, rtol=0)
    for key in ("max_abs_e1", "max_abs_s", "tail_max_abs_e1", "min_s", "max_s"):
        np.testing.assert_allclose(b.stats[key], a.stats[key], atol=1e-13, rtol=0)
    assert _verdicts(b, SCENARIOS[name]) == _verdicts(a, SCENARIOS[name])


@pytest.mark.parametrize("name", CROSS)
def test_native_mode_differs_by_a_bounded_amount_and_keeps_the_verdicts(ode_runs, name):
    a = ode_runs[name]
    b = me.simulate(SCENARIOS[name], duration=1.0, friction="native")
    de1 = float(np.abs(b.e1 - a.e1).max())
    assert 1e-8 < de1 <= NATIVE_E1_BOUND[name]  # a different friction model, but not far from Eq. 27
    assert _verdicts(b, SCENARIOS[name]) == _verdicts(a, SCENARIOS[name])
    # the logged friction is MuJoCo's: it includes the constraint force of frictionloss, up to Fc at rest
    assert np.abs(b.friction).max() > SCENARIOS[name].plant.Fc


def test_native_soft_creeps_away_from_the_ode(ode_runs):
    """MuJoCo's default friction solver: 20x the native difference, and A-origin leaves Delta (measured)."""
    sc = SCENARIOS["A-origin"]
    a = ode_runs["A-origin"]
    b = me.simulate(sc, duration=1.0, friction="native-soft")
    de1 = float(np.abs(b.e1 - a.e1).max())
    assert 5e-5 < de1 < 2e-4  # measured 9.7e-5 rad (native: 4.1e-6)
    assert _verdicts(a, sc)["Delta"] and not _verdicts(b, sc)["Delta"]


@pytest.mark.parametrize("name", ["A-origin", "B-1"])
def test_karnopp_mode_is_the_odes_karnopp(name):
    sc = SCENARIOS[name]
    a = ode.simulate(sc, duration=0.3, friction="karnopp")
    b = me.simulate(sc, duration=0.3, friction="karnopp")
    # the same arithmetic as the ODE's Karnopp: measured e1 2.1e-17 rad, F 1.1e-12 N m; bounds ~100x
    np.testing.assert_allclose(b.e1, a.e1, atol=2e-15, rtol=0)
    np.testing.assert_allclose(b.friction, a.friction, atol=1e-10, rtol=0)


def test_sampled_controller_is_the_odes_zero_order_hold():
    sc = SCENARIOS["B-1"].replace(sample_rate=5000.0)
    a = ode.simulate(sc, duration=0.3)
    b = me.simulate(sc, duration=0.3)
    assert b.dt == a.dt
    np.testing.assert_allclose(b.e1, a.e1, atol=1e-14, rtol=0)  # measured 7.3e-17 rad
    np.testing.assert_array_equal(b.u, a.u)  # +-k held over whole controller periods
    n_per = round(1 / (5000.0 * a.dt))
    held = b.u[0, : 10 * n_per].reshape(10, n_per)
    assert (held == held[:, :1]).all()


def test_divergence_is_a_simulation_error_with_time_and_state(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo may write its warning log (MUJOCO_LOG.TXT) to the working directory
    # explicit RK4 of the viscous term with h sigma / J = 50: unstable, in both engines, at the same step
    sc = SCENARIOS["B-1"].replace(plant=SCENARIOS["B-1"].plant.replace(sigma=1e6))
    with pytest.raises(SimulationError, match=r"B-1: the state diverged at t = ([0-9.e-]+) s .*x = .* v = ") as mj:
        me.simulate(sc, dt=1e-5, duration=0.5)
    with pytest.raises(SimulationError, match=r"B-1: the state diverged at t = ([0-9.e-]+) s") as od:
        ode.simulate(sc, dt=1e-5, duration=0.5)
    t_of = lambda e: str(e.value).split("t = ")[1].split(" s")[0]  # noqa: E731
    assert t_of(mj) == t_of(od)
    assert mujoco.get_mjcb_passive() is None and mujoco.get_mjcb_control() is None


# --------------------------------------------------------------------------- batch


@pytest.mark.parametrize("friction", ["callback", "karnopp", "native", "native-soft"])
def test_batch_reproduces_single_runs_exactly(friction):
    """Mixed laws, gains, limits, plants and starts in one MjModel: each plant as if alone."""
    box = UncertaintyBox()
    plants = box.sample(5, seed=7)
    batch = [
        SCENARIOS["A-origin"].replace(plant=plants[0]),
        SCENARIOS["B-1"].replace(plant=plants[1]),
        SCENARIOS["C-1"].replace(plant=plants[2], u_max=40.0),
        SCENARIOS["B-2"].replace(plant=plants[3], law="sat", gamma=141.0, k=50.0),
        SCENARIOS["A-edge-neg"].replace(plant=plants[4], law="tanh", lam=20.0),
    ]
    together = me.simulate(batch, dt=1e-5, duration=0.15, stride=3, friction=friction)
    assert together.names == tuple(sc.name for sc in batch)
    for i, sc in enumerate(batch):
        alone = me.simulate(sc, dt=1e-5, duration=0.15, stride=3, friction=friction)
        # bit for bit in every mode, native included: there each plant's friction row is its own constraint
        # island and its solve starts cold (model.independent_constraint_solves). With MuJoCo's default warm
        # start the native batch differed by 8.3e-13 rad on 4.1.0 and 1.7e-18 rad on 4.0.1 (measured).
        for field in ("x", "v", "u", "friction"):
            np.testing.assert_array_equal(getattr(together, field)[i], getattr(alone, field)[0])
        for key in alone.stats:
            np.testing.assert_array_equal(together.stats[key][i], alone.stats[key][0])
    assert together.stats["max_abs_u"][2] == 40.0  # the control range of plant 2 and only plant 2


def test_stride_keeps_exact_statistics():
    sc = SCENARIOS["C-1"]
    full = me.simulate(sc, duration=0.2, tail_from=0.1)
    thin = me.simulate(sc, duration=0.2, tail_from=0.1, stride=7)
    np.testing.assert_array_equal(thin.x[0], full.x[0, ::7])
    xd, vd, _ = reference(thin.t)  # the recorder hands on the reference it evaluated: Eq. 29 at t, bit for bit
    np.testing.assert_array_equal(thin.xd, xd)
    np.testing.assert_array_equal(thin.vd, vd)
    for key in full.stats:
        np.testing.assert_array_equal(thin.stats[key], full.stats[key])


@pytest.mark.parametrize("friction", ["callback", "karnopp", "native"])
def test_native_callbacks_give_the_python_callbacks_bits(friction):
    """The same kernels called from numba cfuncs: one batch of mixed plants, bit for bit."""
    plants = UncertaintyBox().sample(3, seed=11)
    batch = [
        SCENARIOS["A-origin"].replace(plant=plants[0]),
        SCENARIOS["B-2"].replace(plant=plants[1]),
        SCENARIOS["C-1"].replace(plant=plants[2], u_max=40.0),
    ]
    a = me.simulate(batch, dt=1e-5, duration=0.05, friction=friction, callbacks="python")
    b = me.simulate(batch, dt=1e-5, duration=0.05, friction=friction, callbacks="native")
    for field in ("x", "v", "u", "friction"):
        np.testing.assert_array_equal(getattr(b, field), getattr(a, field))
    assert mujoco.get_mjcb_passive() is None and mujoco.get_mjcb_control() is None


def _installed_kind(**options) -> tuple[str, ...]:
    """The kinds of callback installed while a simulation runs (read from its progress callback)."""
    seen = []

    def progress(frac):
        p, c = mujoco.get_mjcb_passive(), mujoco.get_mjcb_control()
        seen.append("python" if inspect.isfunction(p) and inspect.isfunction(c) else type(p).__name__)

    me.simulate(SCENARIOS["B-1"], duration=0.01, progress=progress, **options)
    return tuple(sorted(set(seen)))


def test_auto_callbacks_are_native_where_allowed_else_python_with_the_same_bits():
    plants = UncertaintyBox().sample(2, seed=13)
    batch = [SCENARIOS["A-origin"].replace(plant=plants[0]), SCENARIOS["B-1"].replace(plant=plants[1])]
    assert _installed_kind() == ("CFunctionType",)  # MuJoCo's callbacks unset: the cfuncs
    assert _installed_kind(callbacks="python") == ("python",)
    native = me.simulate(batch, dt=1e-5, duration=0.05, callbacks="native")
    auto = engines.simulate(batch, engine="mujoco", dt=1e-5, duration=0.05)
    mujoco.set_mjcb_passive(_counting_passive)
    try:
        assert _installed_kind() == ("python",)  # a foreign callback is set: auto falls back, no error
        fallback = me.simulate(batch, dt=1e-5, duration=0.05)
        assert mujoco.get_mjcb_passive() is _counting_passive
    finally:
        mujoco.set_mjcb_passive(None)
    for field in ("x", "v", "u", "friction"):
        np.testing.assert_array_equal(getattr(auto, field), getattr(native, field))
        np.testing.assert_array_equal(getattr(fallback, field), getattr(native, field))
    for key in native.stats:
        np.testing.assert_array_equal(auto.stats[key], native.stats[key])
        np.testing.assert_array_equal(fallback.stats[key], native.stats[key])


def test_the_front_door_takes_the_engines_callback_kinds():
    with pytest.raises(UsageError, match=r"callbacks='ctypes' is not known; allowed: auto, python, native"):
        engines.simulate(SCENARIOS["B-1"], engine="mujoco", duration=0.01, callbacks="ctypes")
    with pytest.raises(UsageError, match=r"model_path='m.xml' applies to the mujoco engine only"):
        engines.simulate(SCENARIOS["B-1"], engine="ode", duration=0.01, model_path="m.xml")


def test_native_callbacks_hold_a_sampled_control_and_refuse_foreign_callbacks():
    sc = SCENARIOS["B-1"].replace(sample_rate=5000.0)
    np.testing.assert_array_equal(
        me.simulate(sc, duration=0.05, callbacks="native").u, me.simulate(sc, duration=0.05, callbacks="python").u
    )
    mujoco.set_mjcb_passive(_counting_passive)
    try:
        with pytest.raises(UsageError, match="callbacks='native' needs MuJoCo's callbacks unset"):
            me.simulate(sc, duration=0.01, callbacks="native")
        assert mujoco.get_mjcb_passive() is _counting_passive and mujoco.get_mjcb_control() is None
    finally:
        mujoco.set_mjcb_passive(None)


# --------------------------------------------------------------------------- the callback guard


def _counting_passive(m, d):
    OTHER_PASSIVE_CALLS.append(1)


def _other_model():
    m = mujoco.MjModel.from_xml_string(
        '<mujoco><option timestep="0.001"/><worldbody><body pos="0 0 1"><freejoint/>'
        '<geom size="0.1" mass="1"/></body></worldbody></mujoco>'
    )
    return m, mujoco.MjData(m)


def test_callbacks_are_restored_and_other_models_keep_theirs():
    m_other, d_other = _other_model()  # compiled before any callback is installed
    OTHER_PASSIVE_CALLS.clear()
    mujoco.set_mjcb_passive(_counting_passive)
    try:
        seen = []

        def progress(frac):
            # an unrelated model stepped while ours are installed: its calls go to the previous callback
            before = len(OTHER_PASSIVE_CALLS)
            mujoco.mj_step(m_other, d_other)
            seen.append(len(OTHER_PASSIVE_CALLS) - before)

        me.simulate(SCENARIOS["A-origin"], duration=0.05, progress=progress)
        assert seen and all(n == 1 for n in seen)  # one passive call per Euler step of the other model
        assert mujoco.get_mjcb_passive() is _counting_passive
        assert mujoco.get_mjcb_control() is None
    finally:
        mujoco.set_mjcb_passive(None)


def test_an_exception_inside_a_callback_is_raised_and_the_callbacks_restored(monkeypatch):
    kernel = cb.control_kernel
    n_calls = []

    def broken(*args):
        n_calls.append(1)
        if len(n_calls) > 1:  # the first call is simulate's warm-up, outside the callbacks
            raise ZeroDivisionError("broken control law")
        return kernel(*args)

    monkeypatch.setattr(cb, "control_kernel", broken)
    calls = []
    with pytest.raises(ZeroDivisionError, match="broken control law") as info:
        me.simulate(SCENARIOS["B-1"], duration=0.01, progress=calls.append, callbacks="python")
    assert any(entry.name == "callback" for entry in info.traceback)  # raised inside MuJoCo's callback
    assert calls == [] and len(n_calls) == 2  # re-raised after the first stage: no further call, no chunk
    assert mujoco.get_mjcb_passive() is None and mujoco.get_mjcb_control() is None
    m, d = _other_model()  # compiles (no Python callback left installed) and falls freely
    for _ in range(100):
        mujoco.mj_step(m, d)
    assert d.qpos[2] == pytest.approx(1.0 - 0.5 * 9.81 * 0.1**2, abs=0.01)
    monkeypatch.undo()
    ok = me.simulate(SCENARIOS["B-1"], duration=0.01, callbacks="python")  # and the engine works again
    np.testing.assert_allclose(ok.e1, ode.simulate(SCENARIOS["B-1"], duration=0.01).e1, atol=1e-14, rtol=0)


def test_an_exception_restores_callbacks_that_were_installed_before(monkeypatch):
    """Not just "back to None": whatever another library had installed is put back after a failure."""
    kernel = cb.control_kernel
    n_calls = []

    def broken(*args):
        n_calls.append(1)
        if len(n_calls) > 1:
            raise ZeroDivisionError("broken control law")
        return kernel(*args)

    monkeypatch.setattr(cb, "control_kernel", broken)
    mujoco.set_mjcb_passive(_counting_passive)
    try:
        with pytest.raises(ZeroDivisionError, match="broken control law"):
            me.simulate(SCENARIOS["B-1"], duration=0.01, callbacks="python")
        assert mujoco.get_mjcb_passive() is _counting_passive
        assert mujoco.get_mjcb_control() is None
    finally:
        mujoco.set_mjcb_passive(None)


def test_guard_restores_on_an_exception_in_the_with_block():
    with pytest.raises(RuntimeError, match="boom"):
        with me.CallbackGuard() as guard:
            m = guard.compile(mujoco.MjSpec.from_string("<mujoco><worldbody/></mujoco>"))
            guard.install(m, passive=lambda m, d: None, control=lambda m, d: None)
            assert mujoco.get_mjcb_passive() is not None and mujoco.get_mjcb_control() is not None
            raise RuntimeError("boom")
    assert mujoco.get_mjcb_passive() is None and mujoco.get_mjcb_control() is None


def test_guard_compiles_even_when_a_python_callback_was_installed():
    mujoco.set_mjcb_control(_counting_passive)
    try:
        with pytest.raises(ValueError, match="Python exception"):  # MuJoCo's own behaviour, which the guard avoids
            mujoco.MjSpec.from_file(str(me.DEFAULT_MODEL)).compile()
        traj = me.simulate(SCENARIOS["B-1"], duration=0.01)
        assert traj.steps == 1000 and mujoco.get_mjcb_control() is _counting_passive
    finally:
        mujoco.set_mjcb_control(None)


def test_a_second_simulation_while_one_runs_is_refused():
    started, release = threading.Event(), threading.Event()
    result: dict[str, object] = {}

    def progress(frac):
        started.set()
        release.wait(timeout=30)

    def first():
        try:
            result["traj"] = me.simulate(SCENARIOS["A-origin"], duration=0.02, progress=progress)
        except BaseException as exc:  # noqa: BLE001 - reported by the assertion below
            result["error"] = exc

    th = threading.Thread(target=first)
    th.start()
    try:
        while not started.wait(timeout=0.05):
            assert th.is_alive(), result.get("error")
        with pytest.raises(SimulationError, match="another MuJoCo simulation is running"):
            me.simulate(SCENARIOS["B-1"], duration=0.01)
    finally:
        release.set()
        th.join(timeout=60)
    assert "error" not in result and result["traj"].steps > 0  # the first one was not disturbed
    assert mujoco.get_mjcb_passive() is None and mujoco.get_mjcb_control() is None


def test_a_reentrant_simulation_is_refused():
    def progress(frac):
        me.simulate(SCENARIOS["B-1"], duration=0.01)

    with pytest.raises(SimulationError, match="another MuJoCo simulation is running"):
        me.simulate(SCENARIOS["A-origin"], duration=0.02, progress=progress)
    assert mujoco.get_mjcb_passive() is None and mujoco.get_mjcb_control() is None


# --------------------------------------------------------------------------- bad input


def _write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


SLIDE = """<mujoco><worldbody><body name="rotor"><inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
<joint name="hinge" type="slide"/></body></worldbody>
<actuator><motor name="motor" joint="hinge"/></actuator></mujoco>"""
GEAR2 = """<mujoco><worldbody><body name="rotor"><inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
<joint name="hinge"/></body></worldbody><actuator><motor name="motor" joint="hinge" gear="2"/></actuator></mujoco>"""
NO_ACT = """<mujoco><worldbody><body name="rotor"><inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
<joint name="hinge"/></body></worldbody></mujoco>"""


@pytest.mark.parametrize(
    ("content", "needle"),
    [
        (None, "does not exist"),
        ("<mujoco><worldbody><body></mujoco>", "not a valid MJCF model"),
        ("not xml at all", "not a valid MJCF model"),
        (SLIDE, "a hinge named 'hinge'"),
        (GEAR2, "with gear 1"),
        (NO_ACT, "exactly one actuator"),
    ],
    ids=["missing", "malformed", "not-xml", "slide-joint", "gear-2", "no-actuator"],
)
def test_bad_model_files_are_one_line_usage_errors(tmp_path, content, needle):
    path = tmp_path / "missing.xml" if content is None else _write(tmp_path, "m.xml", content)
    with pytest.raises(UsageError, match=needle) as info:
        me.simulate(SCENARIOS["B-1"], duration=0.01, model_path=path)
    assert "\n" not in str(info.value)
    assert mujoco.get_mjcb_passive() is None


def test_parameters_mujoco_cannot_take_are_usage_errors():
    sc = SCENARIOS["B-1"].replace(plant=SCENARIOS["B-1"].plant.replace(J=1e-20))
    with pytest.raises(UsageError, match="MuJoCo cannot take the parameters of B-1: .*mjMINVAL") as info:
        me.simulate(sc, duration=0.01)
    assert "\n" not in str(info.value)


def test_unknown_friction_mode_names_the_supported_ones():
    with pytest.raises(UsageError, match="callback, karnopp, native, native-soft"):
        me.simulate(SCENARIOS["B-1"], duration=0.01, friction="glue")


# --------------------------------------------------------------------------- CLI


def test_cli_simulate_mujoco_gives_the_same_json_as_the_ode(capsys):
    common = ["simulate", "--scenario", "C-1", "--duration", "0.2", "--json"]
    assert main([*common, "--engine", "ode"]) == 0
    a = json.loads(capsys.readouterr().out)
    assert main([*common, "--engine", "mujoco"]) == 0
    b = json.loads(capsys.readouterr().out)
    assert set(a) == set(b) and b["engine"] == "mujoco" and b["friction"] == "callback"
    # Measured: every maximum, the reaching time and the step bit for bit; TV(u), a sum over 6400 steps
    # of u that differs by rounding, 1.7e-14 relative. Bounds: 1e-14 relative, and 1e-12 for TV(u).
    floats = [k for k, v in a.items() if isinstance(v, float) and k != "wall_s"]
    assert {"max_abs_e1", "max_abs_e2", "max_abs_s", "max_abs_u", "tv_u_per_s", "reaching_time"} <= set(floats)
    for key in floats:
        assert math.isclose(a[key], b[key], rel_tol=1e-12 if key == "tv_u_per_s" else 1e-14, abs_tol=0), key
    assert a["sets"].keys() == b["sets"].keys()
    assert all(a["sets"][k]["inside"] == b["sets"][k]["inside"] for k in a["sets"])


def test_cli_simulate_mujoco_native_and_bad_parameters(capsys):
    assert main(["simulate", "--scenario", "B-1", "--engine", "mujoco", "--friction", "native", "--duration", "0.02",
                 "--json"]) == 0  # fmt: skip
    assert json.loads(capsys.readouterr().out)["friction"] == "native"
    code = main(["simulate", "--scenario", "B-1", "--engine", "mujoco", "--param", "J=1e-20", "--duration", "0.01"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "mjMINVAL" in err


def _mixed_batch(n: int) -> list:
    """``n`` plants of the box with the four laws, gains, a limit and a sampled controller mixed."""
    box = UncertaintyBox()
    kinds = [
        lambda p: SCENARIOS["A-origin"].replace(plant=p, box=box),
        lambda p: SCENARIOS["B-1"].replace(plant=p),
        lambda p: SCENARIOS["C-1"].replace(plant=p, u_max=40.0),
        lambda p: SCENARIOS["B-2"].replace(plant=p, law="sat", gamma=141.0, k=50.0),
        lambda p: SCENARIOS["A-edge-neg"].replace(plant=p, law="tanh", lam=20.0),
    ]
    return [kinds[i % len(kinds)](p) for i, p in enumerate(box.sample(n, seed=11))]


@pytest.mark.parametrize("friction", ["callback", "karnopp", "native"])
def test_threads_give_the_same_bits_whatever_their_number(friction):
    """Each thread steps its own model with its own context row: no plant sees another thread's parameters."""
    batch = _mixed_batch(130)
    runs = {n: me.simulate(batch, dt=1e-5, duration=0.03, stride=7, friction=friction, threads=n) for n in (1, 2, 3)}
    one = runs[1]
    for n in (2, 3):
        for field in ("x", "v", "u", "friction"):
            np.testing.assert_array_equal(getattr(runs[n], field), getattr(one, field))
        for key in one.stats:
            np.testing.assert_array_equal(runs[n].stats[key], one.stats[key])
    assert one.stats["max_abs_u"][2] == 40.0 and one.stats["max_abs_u"][7] == 40.0  # C-1's limit, its rows only
    assert one.stats["max_abs_u"][0] < 40.0


def test_threads_need_the_native_callbacks_and_a_count():
    sc = SCENARIOS["A-origin"]
    with pytest.raises(UsageError, match=r"threads=2 needs the C-level callbacks"):
        me.simulate([sc] * 4, duration=0.001, callbacks="python", threads=2)
    with pytest.raises(UsageError, match=r"threads=0 must be an integer >= 1"):
        me.simulate(sc, duration=0.001, threads=0)


def test_default_thread_count_follows_numba_and_the_batch():
    import numba

    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        assert me._thread_count(None, 1000, "native") == 1  # a Monte Carlo worker
        if numba.config.NUMBA_NUM_THREADS >= 2:
            numba.set_num_threads(2)
            assert me._thread_count(None, 1000, "native") == 2
            assert me._thread_count(None, 100, "native") == 1  # fewer than 2 x 64 plants
        assert me._thread_count(None, me.MIN_PLANTS_PER_THREAD, "native") == 1
        assert me._thread_count(None, 1000, "python") == 1
        assert me._thread_count(3, 2, "native") == 2
    finally:
        numba.set_num_threads(before)


def test_mujocos_warnings_are_one_line_each_and_write_no_log_file(tmp_path, monkeypatch, capsys):
    """MuJoCo's own handler prints "WARNING: XML contains a 'NaN'" and appends it to MUJOCO_LOG.TXT in the
    working folder; through the tool it is one warning line, no file, and MuJoCo's handler is put back."""
    from smc_mujoco.sim.mujoco.model import DEFAULT_MODEL

    text = DEFAULT_MODEL.read_text(encoding="utf-8")
    assert 'damping="0.65"' in text
    (tmp_path / "nan.xml").write_text(text.replace('damping="0.65"', 'damping="nan"'), encoding="utf-8")
    monkeypatch.chdir(tmp_path)
    argv = ["simulate", "--scenario", "A-origin", "--engine", "mujoco", "--model", "nan.xml", "--duration", "0.01",
            "--quiet"]  # fmt: skip
    assert main(argv) == 0  # the model's damping is sigma's to set: the run goes on
    err = capsys.readouterr().err
    assert err == "smc-mujoco: warning: MuJoCo: XML contains a 'NaN'. Please check it carefully.\n"
    assert main([*argv, "--from-model"]) == 2  # here the NaN is the plant's sigma: refused, and the file named
    assert capsys.readouterr().err.splitlines() == [
        "smc-mujoco: warning: model file 'nan.xml': XML contains a 'NaN'. Please check it carefully.",
        "smc-mujoco: error: sigma=nan is not finite; a finite number is required",
    ]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["nan.xml"]
    assert mujoco.get_mju_user_warning() is None
