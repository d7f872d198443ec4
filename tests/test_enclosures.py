"""The references as the proofs see them: every enclosure contains the engines' own values, over its whole domain."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
from flint import arb

from smc_mujoco.errors import UsageError
from smc_mujoco.servo.references import PaperReference, ProfileReference, ShiftedReference, SineReference, shifted
from smc_mujoco.theory.enclosures import enclosure_from_record, enclosure_of, reference_record
from smc_mujoco.theory.intervals import ball, lower, upper


def _profile() -> ProfileReference:
    t = np.linspace(-0.2, 2.0, 45)
    return ProfileReference(t, 0.1 * np.sin(3.0 * t) + 0.02 * t**2, source="p.csv")


REFERENCES = {
    "paper": PaperReference(),
    "sine": SineReference(0.07, 3.3, offset=0.01, phase=0.7),
    "file": _profile(),
}


@pytest.mark.parametrize("kind", sorted(REFERENCES))
def test_the_balls_contain_the_engines_values_everywhere_in_the_domain(kind):
    enc = enclosure_of(REFERENCES[kind])
    t0, t1 = enc.domain
    rng = np.random.default_rng(3)
    for a, b in enc.cuts(16):
        for lo, hi in ((a, b), tuple(sorted(rng.uniform(a, b, 2)))):
            vd, ad, jd = enc.balls(ball(lo, hi))
            ts = np.linspace(lo, hi, 21)
            v, acc = enc.floats(ts)
            slack = 1e-12 * (1 + np.abs(v).max() + np.abs(acc).max())
            assert lower(vd) - slack <= v.min() and v.max() <= upper(vd) + slack, (kind, lo, hi)
            assert lower(ad) - slack <= acc.min() and acc.max() <= upper(ad) + slack, (kind, lo, hi)
            # the jerk bounds the change of a_d over the box (mean value theorem)
            assert np.abs(np.diff(acc)).max() <= max(abs(lower(jd)), abs(upper(jd))) * (ts[1] - ts[0]) * (1 + 1e-9)
    vmax, amax = enc.bounds_upper()
    vd_max, ad_max = REFERENCES[kind].bounds()
    assert vd_max <= vmax and ad_max <= amax * (1 + 1e-12)  # the proven bounds cover the design's
    assert (t0, enc.periodic) == (0.0, kind != "file")


def test_the_domains_are_a_period_or_the_whole_profile():
    assert enclosure_of(PaperReference()).domain == (0.0, 1.0)
    sine = enclosure_of(SineReference(0.1, 3.0))
    assert sine.domain[1] >= Fraction(1, 3) and sine.domain[1] == math.nextafter(1 / 3, math.inf)  # rounded up
    prof = enclosure_of(_profile())
    assert prof.domain == (0.0, 2.0) and prof.knots[0] == 0.0 and prof.knots[-1] == 2.0
    for a, b in prof.cuts(64):  # no phase box straddles a knot of the spline
        inner = [k for k in prof.knots if a < k < b]
        assert not inner


def test_the_profiles_last_instant_and_its_rounding_are_its_own():
    enc = enclosure_of(_profile())
    v_end, a_end, _ = enc.balls(arb(2.0))
    _, vd, ad = _profile().evaluate(np.array([2.0]))
    assert lower(v_end) <= vd[0] <= upper(v_end) and lower(a_end) <= ad[0] <= upper(a_end)
    enc.balls(ball(1.9, 2.0))  # an arb ball of a box ending on the last sample reaches past it by rounding only
    with pytest.raises(UsageError, match=r"t in \[1.89999999\d+, 2.10000000\d+\] s lies outside the profile p.csv"):
        enc.balls(ball(1.9, 2.1))


def test_a_sine_seen_from_later_is_a_sine_and_eq29_shifts_by_its_table():
    sine = SineReference(0.07, 3.3, phase=0.7)
    later = shifted(sine, 0.2)
    assert isinstance(later, SineReference)
    t = np.linspace(0, 1, 7)
    np.testing.assert_allclose(later.evaluate(t)[1], sine.evaluate(t + 0.2)[1], rtol=0, atol=1e-13)
    paper = shifted(PaperReference(), 0.3)
    assert isinstance(paper, ShiftedReference) and enclosure_of(paper).kind == "paper"  # periodic: one period
    with pytest.raises(UsageError, match=r"a profile seen from a later time .* is not a reference proofs cover"):
        enclosure_of(shifted(_profile(), 0.5))


def test_a_record_names_the_reference_and_rebuilds_it(tmp_path):
    csv = tmp_path / "p.csv"
    t = np.linspace(0.0, 1.0, 11)
    csv.write_text("t,x_d\n" + "".join(f"{float(a)!r},{float(0.1 * a * a)!r}\n" for a in t))
    from smc_mujoco.servo.references import read_profile

    rec = reference_record(read_profile(csv))
    assert rec["kind"] == "file" and len(rec["sha256"]) == 64 and rec["samples"] == 11
    back = enclosure_from_record({**rec, "file": "p.csv"}, base=tmp_path)
    assert back.domain == (0.0, 1.0)
    csv.write_text(csv.read_text().replace("0.1", "0.2", 1))
    with pytest.raises(UsageError, match=r"differs from the one proved \(SHA-256"):
        enclosure_from_record({**rec, "file": "p.csv"}, base=tmp_path)
    with pytest.raises(UsageError, match=r"reference kind 'ramp' is not known; allowed: paper, sine, file"):
        enclosure_from_record({"kind": "ramp"}, base=tmp_path)
    sine = reference_record(SineReference(0.1, 2.0, phase=0.5))
    assert enclosure_from_record(sine, base=tmp_path).source == SineReference(0.1, 2.0, phase=0.5)
