"""General references: Eq. 29, a sine and a recorded CSV profile (C2 spline), their bounds and RK4 tables."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from smc_mujoco.errors import UsageError
from smc_mujoco.servo.reference import reference_table
from smc_mujoco.servo.references import (
    PaperReference,
    ProfileReference,
    SineReference,
    make_reference,
    read_profile,
)


@pytest.mark.parametrize(("n0", "n", "h"), [(0, 40, 1e-4), (37, 25, 4.2435815828559307e-05), (1000, 1, 1e-5)])
def test_the_paper_table_is_reference_table_bit_for_bit(n0, n, h):
    want = np.zeros((2 * n + 1, 2))
    reference_table(2 * n0, 2 * n + 1, 0.5 * h, want)
    np.testing.assert_array_equal(PaperReference().table(n0, n, h), want)


@pytest.mark.parametrize("ref", [PaperReference(), SineReference(0.05, 2.0, 0.01)])
def test_every_table_is_x_d_v_d_on_the_half_step_grid(ref):
    n0, n, h = 12, 30, 1e-3
    tab = ref.table(n0, n, h)
    assert tab.shape == (2 * n + 1, 2)
    t = (2 * n0 + np.arange(2 * n + 1)) * (0.5 * h)
    xd, vd, _ = ref.evaluate(t)
    np.testing.assert_array_equal(tab[:, 0], xd)
    np.testing.assert_array_equal(tab[:, 1], vd)


def test_the_paper_bounds_hold_on_a_dense_grid():
    vd_max, ad_max = PaperReference().bounds()
    assert (vd_max, ad_max) == (1.0, 12 * math.pi)
    _, vd, ad = PaperReference().evaluate(np.linspace(0.0, 1.0, 200001))
    assert np.abs(vd).max() <= vd_max and np.abs(ad).max() <= ad_max


def test_sine_values_derivatives_and_bounds():
    ref = SineReference(amplitude=0.05, frequency=2.0, offset=0.1)
    t = np.linspace(0.0, 1.0, 100001)
    xd, vd, ad = ref.evaluate(t)
    np.testing.assert_allclose(xd, 0.1 + 0.05 * np.sin(4 * math.pi * t), rtol=0, atol=1e-15)
    # the derivatives agree with central differences of x_d and v_d (error ~ w^2 dt^2 / 6 relative)
    dt = t[1] - t[0]
    np.testing.assert_allclose((xd[2:] - xd[:-2]) / (2 * dt), vd[1:-1], rtol=0, atol=1e-6)
    np.testing.assert_allclose((vd[2:] - vd[:-2]) / (2 * dt), ad[1:-1], rtol=0, atol=1e-4)
    vd_max, ad_max = ref.bounds()
    assert vd_max == pytest.approx(4 * math.pi * 0.05, rel=1e-15)
    assert ad_max == pytest.approx((4 * math.pi) ** 2 * 0.05, rel=1e-15)
    assert vd_max * (1 - 1e-9) <= np.abs(vd).max() <= vd_max
    assert ad_max * (1 - 1e-9) <= np.abs(ad).max() <= ad_max


def _sine_profile(n: int, end: float = 2.0) -> tuple[SineReference, ProfileReference]:
    sine = SineReference(0.05, 2.0)
    t = np.linspace(0.0, end, n)
    return sine, ProfileReference(t, sine.evaluate(t)[0], source="sine.csv")


def test_a_profile_through_a_sine_recovers_its_derivatives():
    sine, prof = _sine_profile(401)
    t = np.linspace(0.1, 1.9, 5001)  # away from the not-a-knot ends
    want, got = sine.evaluate(t), prof.evaluate(t)
    # cubic interpolation at 200 samples per second: errors ~ (w h)^4, (w h)^3, (w h)^2 of the signal's scale
    np.testing.assert_allclose(got[0], want[0], rtol=0, atol=1e-8)
    np.testing.assert_allclose(got[1], want[1], rtol=0, atol=1e-5)
    np.testing.assert_allclose(got[2], want[2], rtol=0, atol=5e-3)
    vd_max, ad_max = prof.bounds()
    assert vd_max == pytest.approx(sine.bounds()[0], rel=1e-4)
    assert ad_max == pytest.approx(sine.bounds()[1], rel=1e-2)


def test_a_profile_is_c2_and_its_bounds_are_exact():
    rng = np.random.default_rng(4)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.01, 0.05, 60))])
    prof = ProfileReference(t, np.cumsum(rng.normal(0.0, 1e-3, t.size)), source="walk.csv")
    dv, da = prof.jumps()
    _, vd, ad = prof.evaluate(prof.t)
    assert dv <= 1e-12 * np.abs(vd).max() * 10 and da <= 1e-9 * np.abs(ad).max()
    # the knots' left and right limits agree: v_d and a_d have no step there
    eps = 1e-9
    inner = prof.t[1:-1]
    for order, tol in ((1, 1e-6), (2, 1e-3)):
        left, right = prof._spline(inner - eps, order), prof._spline(inner + eps, order)
        assert np.abs(left - right).max() <= tol * max(1.0, np.abs(left).max())
    dense = np.union1d(np.linspace(prof.t[0], prof.end, 400001), prof.t)  # a_d peaks at knots
    _, vd, ad = prof.evaluate(dense)
    vd_max, ad_max = prof.bounds()
    assert np.abs(vd).max() <= vd_max * (1 + 1e-12) and np.abs(vd).max() >= vd_max * (1 - 1e-6)
    assert np.abs(ad).max() <= ad_max * (1 + 1e-12) and np.abs(ad).max() >= ad_max * (1 - 1e-12)
    # v_d is the derivative of x_d, a_d that of v_d (central differences, step 1e-6 s)
    h = 1e-6
    tm = dense[1000:-1000:997]
    x1, _, _ = prof.evaluate(tm + h)
    x0, _, _ = prof.evaluate(tm - h)
    np.testing.assert_allclose((x1 - x0) / (2 * h), prof.evaluate(tm)[1], rtol=0, atol=1e-6)


def test_a_profile_refuses_to_make_up_values_past_its_end():
    _, prof = _sine_profile(21, end=1.0)
    prof.covers(1.0)
    with pytest.raises(UsageError, match=r"duration=1.5 runs past the end of sine.csv \(t = 1.0 s\)"):
        prof.covers(1.5)
    with pytest.raises(UsageError, match=r"lies outside sine.csv"):
        prof.table(0, 100, 0.011)
    assert prof.table(0, 100, 0.01).shape == (201, 2)


def test_read_profile_takes_a_header_and_comments(tmp_path):
    f = tmp_path / "ref.csv"
    f.write_text("# a recorded move\nt,x_d\n0.0,0.0\n0.5, 0.01\n1.0,0.03\n\n1.5,0.02\n")
    prof = read_profile(f)
    np.testing.assert_array_equal(prof.t, [0.0, 0.5, 1.0, 1.5])
    np.testing.assert_array_equal(prof.xd, [0.0, 0.01, 0.03, 0.02])
    np.testing.assert_allclose(prof.evaluate(prof.t)[0], prof.xd, rtol=0, atol=1e-15)  # through every sample
    assert make_reference("file", file=str(f)).end == 1.5


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("0,0\n0.1,0.01\n", r"2 samples; a profile needs at least 4"),
        ("0,0\n0.2,0\n0.1,0\n0.3,0\n", r"t=0.1 at sample 3 does not follow t=0.2; t must increase strictly"),
        ("0,0\n0.1,0\n0.1,0\n0.3,0\n", r"does not follow t=0.1"),
        ("0,0\n0.1,nan\n0.2,0\n0.3,0\n", r"x_d=nan at sample 2 is not finite"),
        ("0,0\n0.1,inf\n0.2,0\n0.3,0\n", r"x_d=inf at sample 2 is not finite"),
        ("0,0\n0.1\n0.2,0\n0.3,0\n", r"ref.csv:2: '0.1' is not a row of two numbers t, x_d"),
        ("0,0\n0.1,abc\n", r"ref.csv:2: '0.1,abc' is not a row of two numbers"),
        ("0.5,0\n0.6,0\n0.7,0\n0.8,0\n", r"the profile starts at t=0.5; it must start at or before t = 0"),
    ],
)
def test_bad_profiles_are_refused_in_one_line(tmp_path, text, match):
    f = tmp_path / "ref.csv"
    f.write_text(text)
    with pytest.raises(UsageError, match=match) as info:
        read_profile(f)
    assert "\n" not in str(info.value)


def test_bad_references_are_refused(tmp_path):
    with pytest.raises(UsageError, match=r"reference file .*missing.csv' does not exist"):
        read_profile(tmp_path / "missing.csv")
    with pytest.raises(UsageError, match=r"frequency=0.0 must be > 0"):
        SineReference(0.05, 0.0)
    with pytest.raises(UsageError, match=r"reference kind='ramp' is not known; allowed: paper, sine, file"):
        make_reference("ramp")
    with pytest.raises(UsageError, match=r"n0=-1 must be an integer >= 0"):
        SineReference(0.05, 1.0).table(-1, 3, 1e-3)


def test_the_fast_reader_and_the_line_by_line_one_agree(tmp_path):
    """numpy's C reader takes the rows; the line-by-line reader is there to name a bad line: the same numbers."""
    from smc_mujoco.servo import references

    text = '# a recorded move\nt,x_d\n0.0,0.0\n0.5, 0.01\n"1.0","0.03"\n\n1.5,0.02 # the end\n'
    fast = references._fast_rows(text)
    assert fast is not None
    np.testing.assert_array_equal(fast, references._checked_rows(text, tmp_path / "ref.csv"))
    np.testing.assert_array_equal(fast, [[0.0, 0.0], [0.5, 0.01], [1.0, 0.03], [1.5, 0.02]])
    assert references._fast_rows("0,0\n0.1\n") is None  # a bad row: the line-by-line reader names it
    assert references._fast_rows("0,0\n  \n0.1,0\n") is None  # a line of blanks too: read line by line


def test_a_large_profile_says_that_it_is_read_and_how_long_it_took(tmp_path, monkeypatch, capsys):
    from smc_mujoco.servo import references

    monkeypatch.setattr(references, "ANNOUNCE_PROFILE_BYTES", 1000)
    f = tmp_path / "big.csv"
    t = np.arange(2000) * 1e-3
    f.write_text("t,x_d\n" + "".join(f"{a!r},{0.01 * math.sin(a)!r}\n" for a in t.tolist()))
    prof = read_profile(f)
    assert prof.t.size == 2000 and prof.end == t[-1]
    err = capsys.readouterr().err.splitlines()
    assert err[0] == f"[reference] reading {f} ({f.stat().st_size / 2**20:.1f} MiB)"
    assert re.fullmatch(rf"\[reference\] {re.escape(str(f))}: 2000 samples read in \d+\.\d s", err[1]), err
    assert len(err) == 2


def test_a_profile_over_the_size_limit_is_refused_before_it_is_read(tmp_path, monkeypatch):
    from smc_mujoco.servo import references

    f = tmp_path / "huge.csv"
    with open(f, "wb") as fh:
        fh.truncate(references.MAX_PROFILE_BYTES + 1)  # a hole: no space taken
    monkeypatch.setattr(Path, "read_bytes", lambda self: pytest.fail("the file was read"))
    with pytest.raises(UsageError, match=r"huge.csv: 64.0 MiB; a reference profile is read up to 64 MiB \(about "):
        read_profile(f)
