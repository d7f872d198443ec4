"""The plant variants' MuJoCo callbacks: the C-level cfuncs give the Python callbacks' bits, and the guard restores.

The same kernels run two ways (numba cfuncs that MuJoCo calls directly, and Python callbacks calling them),
compared bit for bit for every variant of ``tests/test_variants.py``; both are held to the ODE engine with
that module's tolerance. ``callbacks="auto"`` takes the cfuncs wherever MuJoCo's callbacks are unset, and
every run, also one that raises or is interrupted, leaves MuJoCo's callbacks as it found them.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from test_variants import CASES

from smc_mujoco.errors import SimulationError, UsageError
from smc_mujoco.servo.scenario import get_scenario
from smc_mujoco.sim import engines
from smc_mujoco.sim.mujoco.callbacks import CallbackGuard
from smc_mujoco.sim.variants import mujoco as vm
from smc_mujoco.sim.variants import ode as vo
from smc_mujoco.sim.variants.variant import Variant

#: Each variant over a short horizon (LuGre's step is four times shorter): thousands of steps, every stage
#: of which calls both callbacks; the horizons of test_variants.py hold the ODE comparison at full length.
DURATION = {"lugre": 0.2}
FIELDS = ("x", "v", "u", "friction")


def _scenario(name):
    if name.endswith("@5kHz"):
        return get_scenario(name.split("@")[0]).replace(sample_rate=5000.0)
    return get_scenario(name)


def _foreign_passive(m, d):
    """Another library's callback: the variant runs must hand it back."""


def _kinds_seen(monkeypatch) -> list[str]:
    """The kinds of callback installed while a run steps, recorded at each of the step loop's checks."""
    seen: list[str] = []
    original = CallbackGuard.raise_pending

    def recording(self):
        p, c = mujoco.get_mjcb_passive(), mujoco.get_mjcb_control()
        seen.append(type(p).__name__ if type(p) is type(c) else f"{type(p).__name__}+{type(c).__name__}")
        original(self)

    monkeypatch.setattr(CallbackGuard, "raise_pending", recording)
    return seen


@pytest.mark.parametrize("case", sorted(CASES))
def test_cfuncs_give_the_python_callbacks_bits_for_every_variant(case):
    name, var, _ = CASES[case]
    sc, duration = _scenario(name), DURATION.get(case, 0.5)
    native = vm.simulate(sc, var, duration=duration, callbacks="native")
    python = vm.simulate(sc, var, duration=duration, callbacks="python")
    assert native.steps == python.steps > 2000
    for field in FIELDS:
        np.testing.assert_array_equal(getattr(native, field), getattr(python, field))
    for key in python.stats:
        np.testing.assert_array_equal(native.stats[key], python.stats[key])
    ode = vo.simulate(sc, var, duration=duration)
    assert np.abs(ode.x - native.x).max() <= 1e-9  # test_variants.py's bound
    assert mujoco.get_mjcb_passive() is None and mujoco.get_mjcb_control() is None


def test_auto_is_the_cfuncs_where_allowed_else_the_python_callbacks(monkeypatch):
    sc, var = get_scenario("A-origin"), Variant(tau_e=2e-3)
    seen = _kinds_seen(monkeypatch)
    auto = vm.simulate(sc, var, duration=0.05)
    assert set(seen) == {"CFunctionType"}  # MuJoCo's callbacks unset: the cfuncs
    seen.clear()
    front = engines.simulate(sc, engine="mujoco", variant=var, duration=0.05, callbacks="python")
    assert set(seen) == {"function"}  # the front door hands the kind on
    mujoco.set_mjcb_passive(_foreign_passive)
    try:
        seen.clear()
        fallback = vm.simulate(sc, var, duration=0.05)
        assert set(seen) == {"function"}  # a foreign callback is set: auto runs the Python ones, no error
        assert mujoco.get_mjcb_passive() is _foreign_passive and mujoco.get_mjcb_control() is None
        with pytest.raises(UsageError, match="callbacks='native' needs MuJoCo's callbacks unset"):
            vm.simulate(sc, var, duration=0.05, callbacks="native")
        assert mujoco.get_mjcb_passive() is _foreign_passive and mujoco.get_mjcb_control() is None
    finally:
        mujoco.set_mjcb_passive(None)
    for field in FIELDS:
        np.testing.assert_array_equal(getattr(front, field), getattr(auto, field))
        np.testing.assert_array_equal(getattr(fallback, field), getattr(auto, field))


def test_an_unknown_callback_kind_is_refused():
    with pytest.raises(UsageError, match=r"callbacks='ctypes' is not known; allowed: auto, python, native"):
        vm.simulate(get_scenario("A-origin"), Variant(tau_e=1e-3), duration=0.01, callbacks="ctypes")


def _diverging():
    # explicit RK4 of the viscous term with h sigma / J = 50: unstable (as the paper engine's divergence test)
    sc = get_scenario("B-1")
    return sc.replace(plant=sc.plant.replace(sigma=1e6)), Variant(tau_e=1e-3)


@pytest.mark.parametrize("callbacks", ["native", "python"])
def test_callbacks_are_restored_after_a_run_that_raises(callbacks, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo may write its warning log to the working directory
    sc, var = _diverging()
    before = (mujoco.get_mjcb_passive(), mujoco.get_mjcb_control())
    with pytest.raises(SimulationError, match=r"B-1: the state diverged at t = "):
        vm.simulate(sc, var, dt=1e-5, duration=0.5, callbacks=callbacks)
    assert (mujoco.get_mjcb_passive(), mujoco.get_mjcb_control()) == before == (None, None)
    ok = vm.simulate(get_scenario("B-1"), var, duration=0.02, callbacks=callbacks)  # and the engine works again
    assert ok.steps > 0


def test_the_previous_callbacks_are_restored_after_a_python_run_that_raises(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    sc, var = _diverging()
    mujoco.set_mjcb_passive(_foreign_passive)
    try:
        with pytest.raises(SimulationError, match="diverged"):
            vm.simulate(sc, var, dt=1e-5, duration=0.5)  # auto: the Python callbacks, beside the foreign one
        assert mujoco.get_mjcb_passive() is _foreign_passive and mujoco.get_mjcb_control() is None
    finally:
        mujoco.set_mjcb_passive(None)


@pytest.mark.parametrize("callbacks", ["native", "python"])
def test_callbacks_are_restored_after_ctrl_c(callbacks, monkeypatch):
    original = CallbackGuard.raise_pending
    calls = []

    def interrupted(self):
        calls.append(1)
        assert mujoco.get_mjcb_passive() is not None and mujoco.get_mjcb_control() is not None
        if len(calls) == 100:
            raise KeyboardInterrupt
        original(self)

    monkeypatch.setattr(CallbackGuard, "raise_pending", interrupted)
    with pytest.raises(KeyboardInterrupt):
        vm.simulate(get_scenario("A-origin"), Variant(friction="lugre"), duration=0.05, callbacks=callbacks)
    assert len(calls) == 100
    assert mujoco.get_mjcb_passive() is None and mujoco.get_mjcb_control() is None


def test_a_kernel_that_raises_inside_a_cfunc_stops_the_run(tmp_path, monkeypatch):
    # LuGre's g(v) = Fs exp(-(v / vs)^2) with Fc = 0 underflows to 0 once |v| > 27 vs: z / g raises
    # ZeroDivisionError in the kernels (numba's Python error model), in the ODE engine as in MuJoCo's callbacks
    monkeypatch.chdir(tmp_path)
    sc = get_scenario("A-origin")
    sc, var = sc.replace(plant=sc.plant.replace(Fc=0.0, vs=1e-3)), Variant(friction="lugre")
    with pytest.raises(ZeroDivisionError):
        vo.simulate(sc, var, dt=1e-5, duration=0.2)
    with pytest.raises(ZeroDivisionError):
        vm.simulate(sc, var, dt=1e-5, duration=0.2, callbacks="python")
    with pytest.raises(SimulationError, match="the variant's passive kernel raised inside MuJoCo's C-level callback"):
        vm.simulate(sc, var, dt=1e-5, duration=0.2, callbacks="native")
    assert mujoco.get_mjcb_passive() is None and mujoco.get_mjcb_control() is None
    ok = vm.simulate(get_scenario("A-origin"), var, duration=0.02, callbacks="native")  # the next run is clean
    assert np.isfinite(ok.x).all()
