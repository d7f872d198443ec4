"""The exported C controller (sim/c_law.py, sim/mujoco/c_controller.py, export-c, --controller c).

The C code must compute the project's own doubles: the compiled law in MuJoCo's loop is compared with the
Python law's run in the same engine (the same bits are expected: same operations in the same order, the same
libm in one process) and with the ODE engine (rounding of two integrators of the same ODE), against the issue's
bound of 1e-12 rad. Runs are shortened to keep the module well under a minute on 2 cores.
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import subprocess

import numpy as np
import pytest

from smc_mujoco.cli import main
from smc_mujoco.errors import UsageError
from smc_mujoco.servo.control import smc_control
from smc_mujoco.servo.scenario import SCENARIOS
from smc_mujoco.sim import engines
from smc_mujoco.sim.c_law import SensorModel, controller_source, controller_spec
from smc_mujoco.sim.mujoco.c_controller import compile_controller, find_compiler
from smc_mujoco.sim.variants.variant import Variant

#: The issue's bound on the compiled controller's trajectory against the Python law's, rad.
BOUND = 1e-12

#: Outside CI a machine without a C compiler skips the module; CI (CI=1) installs gcc and never skips it.
pytestmark = pytest.mark.skipif(shutil.which("cc") is None and shutil.which("gcc") is None and not os.environ.get("CI"),
                                reason="no C compiler (.ci/run installs gcc)")  # fmt: skip


def _pair(sc, *, duration, variant=None):
    """The Python law's MuJoCo run, the compiled controller's, and the ODE's (the Python law)."""
    common = dict(duration=duration, warn=False, variant=variant)
    py = engines.simulate(sc, engine="mujoco", **common)
    c = engines.simulate(sc, engine="mujoco", controller="c", **common)
    ode = engines.simulate(sc, engine="ode", **common)
    return py, c, ode


@pytest.mark.parametrize(("name", "duration"), [("A-origin", 2.0), ("B-1", 0.5)])
def test_the_compiled_law_in_the_loop_reproduces_the_python_law(name, duration):
    py, c, ode = _pair(SCENARIOS[name], duration=duration)
    assert c.x.shape == py.x.shape and c.x.shape[1] > 10_000
    # the same engine, the same arithmetic: the same bits (measured: max |dx| = 0.0 rad)
    np.testing.assert_array_equal(c.x, py.x)
    np.testing.assert_array_equal(c.u, py.u)
    # the ODE engine integrates the same ODE with its own RK4: rounding (measured about 1e-16 rad)
    assert np.abs(c.x - ode.x).max() <= BOUND


def test_a_sampled_controller_holds_the_same_samples():
    sc = SCENARIOS["B-1"].replace(sample_rate=2000.0)
    py, c, ode = _pair(sc, duration=0.5)
    np.testing.assert_array_equal(c.x, py.x)
    assert np.abs(c.x - ode.x).max() <= BOUND
    # the hold is real: the recorded torque changes only at a sample, n % zoh == 0 (0.5 ms / dt steps)
    zoh = round(5e-4 / (c.t[1] - c.t[0]))
    changes = np.flatnonzero(np.diff(c.u[0])) + 1
    assert zoh > 1 and changes.size > 10 and np.all(changes % zoh == 0)


@pytest.mark.parametrize("name", ["B-1", "A-origin"])
def test_the_sensor_model_matches_the_variants_sampled_controller(name):
    var = Variant(encoder_counts=4096, velocity="filter", velocity_tau=1e-3, delay=1, noise_std=2e-5, seed=3)
    sc = SCENARIOS[name].replace(sample_rate=2000.0)
    py, c, ode = _pair(sc, duration=0.5, variant=var)
    np.testing.assert_array_equal(c.x, py.x)
    np.testing.assert_array_equal(c.u, py.u)
    assert np.abs(c.x - ode.x).max() <= BOUND
    assert np.all(c.u[0, :10] == 0.0)  # one sample of delay: nothing reaches the motor in the first period


def test_the_sensor_constants_are_packs():
    from smc_mujoco.sim.batch import prepare
    from smc_mujoco.sim.variants import kernels as kn
    from smc_mujoco.sim.variants.packing import pack

    var = Variant(encoder_counts=2000, velocity="filter", velocity_tau=7e-4, delay=2)
    sc = SCENARIOS["C-1"].replace(sample_rate=3000.0)
    b = prepare(sc, friction="callback", modes=("callback",), dt=None, duration=0.1, stride=1, tail_from=1.0,
                stick_band=None, engine="ode")  # fmt: skip
    sp = pack(sc, var, b).sp
    sn = SensorModel.of_variant(var, b.zoh * b.dt)
    assert (sn.quantum, sn.alpha, sn.delay) == (sp[kn.S_Q], sp[kn.S_ALPHA], int(sp[kn.S_DELAY]))


@pytest.mark.parametrize("law", ["sgn", "atan", "sat", "tanh"])
def test_each_law_is_the_python_law_bit_for_bit(law):
    """atan and tanh are servo.elementary's polynomials in both, fma for fma: no bit differs (tanh crosses 0.625)."""
    sc = SCENARIOS["C-1"].replace(law=law, u_max=40.0)
    ctl = compile_controller(controller_spec(sc))
    rng = np.random.default_rng(7)
    s = np.concatenate([rng.normal(0.0, 1.0, 4000), rng.normal(0.0, 1e-3, 4000), [0.0, -0.0, 1e-300, -5.0]])
    x, v = rng.normal(0.0, 0.05, s.size), np.zeros(s.size)
    v = s - sc.lam * x  # so that s = (v - 0) + lam (x - 0) up to rounding; the law gets the C's own s
    got = np.array([ctl.step(0.0, xi, vi, 0.0, 0.0) for xi, vi in zip(x, v, strict=True)])
    want = np.array([smc_control((vi - 0.0) + sc.lam * (xi - 0.0), sc.law_id, sc.k, sc.gamma, sc.u_max)
                     for xi, vi in zip(x, v, strict=True)])  # fmt: skip
    np.testing.assert_array_equal(got, want)
    assert np.abs(got).max() == 40.0 if law in ("sgn", "sat") else np.abs(got).max() <= 40.0


@pytest.mark.parametrize("law", ["sgn", "sat"])
def test_the_implicit_branch_is_the_formula(law):
    """The implicit forms against numpy: s~ = s + Ts lam e2; sgn -clip(J_n s~ / Ts, -k, k);
    sat -k sat(gamma s~ / (1 + Ts k gamma / J_n)); then u_max."""
    sc = SCENARIOS["B-1"].replace(law=law, gamma=300.0, sample_rate=2000.0, u_max=40.0)
    spec = controller_spec(sc, discretization="implicit")
    assert spec.J_n == sc.box.nominal.J and spec.Ts == 1.0 / 2000.0
    ctl = compile_controller(spec)
    rng = np.random.default_rng(11)
    n = 3000
    x, v = rng.normal(0.0, 1e-3, n), rng.normal(0.0, 0.05, n)
    xd, vd = rng.normal(0.0, 1e-3, n), rng.normal(0.0, 0.05, n)
    x[:5] = v[:5] = xd[:5] = vd[:5] = 0.0
    got = np.array([ctl.step(0.0, *a) for a in zip(x, v, xd, vd, strict=True)])
    e1, e2 = x - xd, v - vd
    s = e2 + sc.lam * e1
    st = s + spec.Ts * sc.lam * e2
    if law == "sgn":
        want = -np.clip(spec.J_n * st / spec.Ts, -sc.k, sc.k)
    else:
        want = -sc.k * np.clip(sc.gamma * st / (1.0 + spec.Ts * sc.k * sc.gamma / spec.J_n), -1.0, 1.0)
    want = np.clip(want, -40.0, 40.0)
    np.testing.assert_array_equal(got, want)
    inside = np.abs(got) < 40.0
    assert inside.sum() > 100 and (~inside).sum() > 100  # both the projection's inside and its limit are drawn


def test_what_has_no_c_form_is_refused():
    b1 = SCENARIOS["B-1"]
    with pytest.raises(UsageError, match=r"discretization='implicit' has no form for law='atan'; allowed: sgn, sat"):
        controller_spec(SCENARIOS["C-1"].replace(sample_rate=2000.0), discretization="implicit")
    with pytest.raises(UsageError, match=r"discretization='implicit' needs a sampled controller"):
        controller_spec(b1, discretization="implicit")
    with pytest.raises(UsageError, match=r"discretization='euler' is not known; allowed: explicit, implicit"):
        controller_spec(b1, discretization="euler")
    stw = Variant(law="super-twisting", k1=1.0, k2=1.0)
    with pytest.raises(UsageError, match=r"law='super-twisting' has no C export"):
        controller_spec(b1.replace(sample_rate=1000.0), stw)
    with pytest.raises(UsageError, match=r"friction='karnopp' with --controller c is not covered"):
        engines.simulate(b1, engine="mujoco", friction="karnopp", duration=0.01, warn=False, controller="c")
    with pytest.raises(UsageError, match=r"--controller c under a \[variant\] needs a sampled controller"):
        engines.simulate(b1, engine="mujoco", duration=0.01, warn=False, controller="c", variant=Variant(tau_e=1e-3))


def test_no_compiler_is_one_usage_error(monkeypatch, tmp_path):
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setenv("PATH", str(tmp_path))  # a folder with no compiler in it
    with pytest.raises(UsageError, match=r"^no C compiler: neither cc nor gcc is on PATH \(and \$CC is unset\)"):
        find_compiler()
    monkeypatch.setenv("CC", "my-cross-gcc")
    with pytest.raises(UsageError, match=r"^no C compiler: \$CC 'my-cross-gcc' is not an executable on PATH"):
        engines.simulate(SCENARIOS["A-origin"], engine="mujoco", duration=0.01, warn=False, controller="c")


def test_a_compiler_that_fails_is_one_usage_error(tmp_path):
    spec = controller_spec(SCENARIOS["A-origin"].replace(k=1.25))  # a source no earlier test has cached
    with pytest.raises(UsageError, match=r"the C compiler '.*false' refused the controller: exit 1"):
        compile_controller(spec, cc=shutil.which("false"))


def _defines(text: str) -> dict[str, str]:
    return dict(re.findall(r"^#define (SMC_\w+) \(?([^ )\n]+)", text, flags=re.M))


def test_export_c_writes_strict_c99_whose_numbers_round_trip(tmp_path, capsys):
    cfg = tmp_path / "servo.toml"
    assert main(["init", str(cfg)]) == 0
    text = cfg.read_text()
    text = re.sub(r"(?m)^sample_rate = .*$", "sample_rate = 2500.0", text)
    for key, value in (("encoder_counts", "4096"), ("velocity", '"filter"'), ("velocity_tau", "0.001"),
                       ("delay", "1")):  # the template's [variant] keys, commented out: set them
        text = re.sub(rf"(?m)^# {key} = \S+", f"{key} = {value}", text)
    cfg.write_text(text)
    out = tmp_path / "ctl"
    capsys.readouterr()
    assert main(["export-c", str(cfg), "--out", str(out), "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert sorted(p.name for p in out.iterdir()) == ["README.txt", "smc_controller.c", "smc_controller.h"]
    spec = res["controller"]
    d = {**_defines((out / "smc_controller.h").read_text()), **_defines((out / "smc_controller.c").read_text())}
    assert float(d["SMC_K"]) == spec["k"] and float(d["SMC_LAMBDA"]) == spec["lam"]
    assert float(d["SMC_TS"]) == 1.0 / 2500.0 and float(d["SMC_Q"]) == 2.0 * math.pi / 4096
    assert float(d["SMC_ALPHA"]) == spec["Ts"] / (1e-3 + spec["Ts"]) and d["SMC_DELAY"] == "1"
    readme = (out / "README.txt").read_text()
    assert f"the experiment file {cfg}" in readme and "smc_step(&st, t, x_meas, v_meas, x_d, v_d)" in readme
    assert "filter (filter weight alpha" in readme and "What this controller does not model" in readme
    cc = find_compiler()
    done = subprocess.run([cc, "-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-ffp-contract=off", "-c",
                           "smc_controller.c", "-o", str(tmp_path / "o.o")], cwd=out, capture_output=True,
                          text=True, check=False)  # fmt: skip
    assert done.returncode == 0, done.stderr


def test_export_c_of_a_paper_scenario_and_its_refusals(tmp_path, capsys):
    assert main(["export-c", "--scenario", "B-1", "--sample-rate", "2000", "--out", str(tmp_path / "b1")]) == 0
    assert "sgn, k = 45 N m, Ts = 0.0005 s, explicit" in capsys.readouterr().out
    assert "from the paper's scenario B-1" in (tmp_path / "b1" / "README.txt").read_text()
    assert main(["export-c", "--out", str(tmp_path / "none")]) == 2
    assert "give FILE.toml (your experiment) or --scenario NAME" in capsys.readouterr().err
    assert not (tmp_path / "none").exists()


def test_the_generated_source_names_every_number_once():
    header, source = controller_source(controller_spec(SCENARIOS["C-1"]))
    assert "#define SMC_SAMPLED 0" in header and "#define SMC_LAW 1" in header
    assert "#define SMC_GAMMA (141.0)" in source and "#define SMC_K (57.0)" in source
    assert "#include <math.h>" in source and source.count("#include") == 2  # math.h and its own header


def test_check_runs_its_mujoco_column_with_the_compiled_controller(tmp_path, capsys):
    cfg = tmp_path / "d.toml"
    assert main(["init", str(cfg)]) == 0
    cfg.write_text(re.sub(r"(?m)^duration = .*$", "duration = 0.3", cfg.read_text()))
    out = tmp_path / "rep"
    capsys.readouterr()
    code = main(["check", str(cfg), "--out", str(out), "--controller", "c", "--n", "0", "--search-plants", "0",
                 "--json"])  # fmt: skip
    report = json.loads(capsys.readouterr().out)
    assert code in (0, 1)
    assert report["settings"]["controller"].startswith("c (the export-c code")
    agree = next(c for c in report["claims"] if c["key"] == "engines-agree")
    assert agree["verdict"] == "holds" and agree["columns"]["mujoco/callback"]["value"] < 1e-9
    assert "MuJoCo's controller: c" in (out / "report.md").read_text()


def test_the_build_is_cached_by_source_in_the_users_own_folder():
    spec = controller_spec(SCENARIOS["B-2"])
    first = compile_controller(spec)
    stamp = first.path.stat().st_mtime_ns
    again = compile_controller(spec)
    assert again.path == first.path and again.path.stat().st_mtime_ns == stamp  # not compiled a second time
    assert first.path.parent.parent.stat().st_mode & 0o777 == 0o700
    other = compile_controller(controller_spec(SCENARIOS["B-2"].replace(k=46.0)))
    assert other.path != first.path


@pytest.mark.parametrize("law", ["sgn", "sat"])
def test_the_implicit_branch_is_the_python_implicit_law(law):
    """The C implicit branch against the project's Python implicit law, directly and in both MuJoCo engines.

    Bit-equal is expected: the same operations in the same order.
    """
    from smc_mujoco.servo import control

    sc = SCENARIOS["B-1"].replace(law=law, gamma=300.0, sample_rate=2000.0, discretization="implicit")
    ctl = compile_controller(controller_spec(sc))
    rng = np.random.default_rng(5)
    x, v, xd, vd = (rng.normal(0.0, w, 2000) for w in (1e-3, 5e-2, 1e-3, 5e-2))
    got = np.array([ctl.step(0.0, *a) for a in zip(x, v, xd, vd, strict=True)])
    want = np.array([control.implicit_control((vi - vdi) + sc.lam * (xi - xdi), vi - vdi, sc.law_id, sc.k, sc.gamma,
                                              sc.lam, 1.0 / 2000.0, sc.box.nominal.J, sc.u_max)
                     for xi, vi, xdi, vdi in zip(x, v, xd, vd, strict=True)])  # fmt: skip
    np.testing.assert_array_equal(got, want)
    var = Variant(encoder_counts=4096, velocity="filter", velocity_tau=1e-3, delay=1, noise_std=2e-5, seed=3)
    for variant in (None, var):
        py, c, ode = _pair(sc, duration=0.3, variant=variant)
        np.testing.assert_array_equal(c.x, py.x)
        assert np.abs(c.x - ode.x).max() <= BOUND
