from __future__ import annotations

import math

import numpy as np
import pytest

from smc_mujoco.errors import UsageError
from smc_mujoco.servo.params import (
    NOMINAL,
    PARAM_NAMES,
    ServoParams,
    UncertaintyBox,
    params_array,
    parse_param_overrides,
)


def test_nominal_is_table_1():
    assert NOMINAL.as_dict() == {"J": 0.2, "Fs": 2.19, "Fc": 16.69, "vs": 0.01, "sigma": 0.65, "TL": 2.0}


def test_box_vertices_are_the_32_distinct_corners():
    box = UncertaintyBox()
    verts = box.vertices()
    assert len(verts) == 32
    arr = params_array(verts)
    assert len({tuple(r) for r in arr}) == 32
    for name in ("J", "Fs", "Fc", "sigma", "TL"):
        col = arr[:, PARAM_NAMES.index(name)]
        nominal = getattr(NOMINAL, name)
        np.testing.assert_allclose(sorted(set(col)), [0.8 * nominal, 1.2 * nominal], rtol=1e-15, atol=0)
    # vs is not uncertain in Appendix A
    assert set(arr[:, PARAM_NAMES.index("vs")]) == {0.01}


def test_box_with_vs_has_64_vertices():
    box = UncertaintyBox(names=("J", "Fs", "Fc", "vs", "sigma", "TL"))
    assert len(box.vertices()) == 64
    assert box.lower("vs") == pytest.approx(0.008, rel=1e-12)


def test_sampling_is_seeded_and_inside_the_box():
    box = UncertaintyBox()
    a = params_array(box.sample(200, seed=7))
    b = params_array(box.sample(200, seed=7))
    c = params_array(box.sample(200, seed=8))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    for j, name in enumerate(PARAM_NAMES):
        assert (a[:, j] >= box.lower(name)).all() and (a[:, j] <= box.upper(name)).all()
    # uniform draws fill the box, not just its centre
    j = PARAM_NAMES.index("J")
    assert a[:, j].min() < 0.17 and a[:, j].max() > 0.23


@pytest.mark.parametrize(
    "changes",
    [
        {"J": 0.0},
        {"J": -1.0},
        {"J": math.nan},
        {"vs": 0.0},
        {"Fs": -0.1},
        {"Fc": -1.0},
        {"sigma": -0.5},
        {"TL": math.inf},
    ],
)
def test_invalid_parameters_are_refused(changes):
    with pytest.raises(UsageError) as exc:
        ServoParams(**changes)
    name = next(iter(changes))
    assert name in str(exc.value)


def test_param_overrides():
    p = parse_param_overrides(["J=0.3", "TL=-1"])
    assert p.J == 0.3 and p.TL == -1.0 and p.Fc == NOMINAL.Fc
    for bad in (["J"], ["mass=1"], ["J=abc"]):
        with pytest.raises(UsageError):
            parse_param_overrides(bad)


def test_box_rel_must_keep_parameters_positive():
    with pytest.raises(UsageError):
        UncertaintyBox(rel=1.0)
    assert UncertaintyBox(rel=0.0).vertices()[0] == NOMINAL
