"""The uncertainty box with per-parameter ranges, and the box that follows a scenario's plant."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest

from smc_mujoco.errors import UsageError
from smc_mujoco.servo.params import NOMINAL, PARAM_NAMES, UNCERTAIN_NAMES, UncertaintyBox, params_array
from smc_mujoco.servo.scenario import SCENARIOS, Scenario
from smc_mujoco.sim.timestep import max_loop_gain
from smc_mujoco.theory.design import design_case


def _paper_vertices_by_hand() -> np.ndarray:
    """Appendix A's 32 corners: nominal * (1 -/+ 0.2) on J, Fs, Fc, sigma, TL, in product order."""
    rows = []
    for corner in itertools.product((0, 1), repeat=5):
        p = NOMINAL.as_dict()
        for name, c in zip(UNCERTAIN_NAMES, corner, strict=True):
            p[name] = p[name] * (1 + 0.2) if c else p[name] * (1 - 0.2)
        rows.append([p[n] for n in PARAM_NAMES])
    return np.array(rows)


def test_the_paper_box_is_unchanged_bit_for_bit():
    box = UncertaintyBox()
    np.testing.assert_array_equal(params_array(box.vertices()), _paper_vertices_by_hand())
    lo = np.array([NOMINAL.as_dict()[n] * 0.8 for n in UNCERTAIN_NAMES])
    hi = np.array([NOMINAL.as_dict()[n] * 1.2 for n in UNCERTAIN_NAMES])
    draws = lo + (hi - lo) * np.random.default_rng(5).random((7, 5))
    got = params_array(box.sample(7, seed=5))
    np.testing.assert_array_equal(got[:, [PARAM_NAMES.index(n) for n in UNCERTAIN_NAMES]], draws)
    assert box.ranges == () and box.varying == UNCERTAIN_NAMES


def test_a_range_replaces_rel_for_its_parameter():
    box = UncertaintyBox(ranges={"TL": (1.0, 3.0)})
    assert (box.lower("TL"), box.upper("TL")) == (1.0, 3.0)
    assert box.lower("J") == NOMINAL.J * 0.8  # the others keep rel
    tl = params_array(box.vertices())[:, PARAM_NAMES.index("TL")]
    assert len(tl) == 32 and set(tl) == {1.0, 3.0}
    assert box == UncertaintyBox(ranges=[("TL", 1.0, 3.0)])


def test_a_range_on_a_parameter_outside_names_adds_a_dimension():
    box = UncertaintyBox(ranges={"vs": (0.005, 0.02)})
    assert box.varying == (*UNCERTAIN_NAMES, "vs")
    arr = params_array(box.vertices())
    assert arr.shape == (64, 6)
    assert set(arr[:, PARAM_NAMES.index("vs")]) == {0.005, 0.02}
    s = params_array(box.sample(300, seed=1))[:, PARAM_NAMES.index("vs")]
    assert s.min() >= 0.005 and s.max() <= 0.02 and s.max() - s.min() > 0.01


def test_the_design_sees_the_range():
    paper = design_case("A")
    wide = design_case("A", box=UncertaintyBox(ranges={"TL": (1.0, 3.0)}))
    assert wide.TL_max == 3.0
    assert wide.h - paper.h == pytest.approx(3.0 - 2.4, abs=1e-12)  # Eq. A-1: h grows by the TL bound alone


@pytest.mark.parametrize(
    ("ranges", "match"),
    [
        ({"TL": (3.0, 1.0)}, r"range of TL=\[3.0, 1.0\] must have lower <= upper"),
        ({"J": (0.0, 1.0)}, r"J=0.0 must be > 0"),
        ({"mass": (1.0, 2.0)}, r"uncertain parameter='mass' is not known"),
        ({"TL": (1.0,)}, r"range of TL=\(1.0,\) must be two numbers"),
        ({"Fc": (1.0, float("nan"))}, r"Fc upper=nan is not finite"),
    ],
)
def test_bad_ranges_are_refused(ranges, match):
    with pytest.raises(UsageError, match=match):
        UncertaintyBox(ranges=ranges)


def test_the_default_box_follows_the_plant_under_dataclasses_replace():
    sc = SCENARIOS["A-origin"]
    heavy = dataclasses.replace(sc, plant=sc.plant.replace(J=0.5))
    assert heavy.box.nominal.J == 0.5
    assert (heavy.box.lower("J"), heavy.box.upper("J")) == (0.5 * 0.8, 0.5 * 1.2)
    assert heavy.box == UncertaintyBox(nominal=heavy.plant)
    # the step rule reads the box: its loop gain is taken at the new J's lower edge
    assert max_loop_gain(heavy) == pytest.approx(max_loop_gain(sc) * 0.2 / 0.5, rel=1e-12)
    assert sc.replace(plant=sc.plant.replace(J=0.5)).box == heavy.box


def test_a_box_given_explicitly_stays():
    paper_box = UncertaintyBox()
    sc = Scenario("mine", "A", "atan", 42.0, 141.0, (0.0, 0.0), box=paper_box)
    moved = dataclasses.replace(sc, plant=NOMINAL.replace(J=0.5))
    assert moved.box.nominal.J == 0.2 and moved.box.upper("J") == pytest.approx(0.24, abs=1e-15)
    # Scenario.replace with the old box passed on keeps it too (the ledger runs box plants this way)
    base = SCENARIOS["B-1"]
    kept = base.replace(plant=NOMINAL.replace(J=0.17), box=base.box)
    assert kept.box.nominal == NOMINAL and not kept.box.follows_plant
    assert dataclasses.replace(kept, plant=NOMINAL.replace(J=0.3)).box.nominal == NOMINAL
