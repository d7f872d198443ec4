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
    ("changes", "needle"),
    [
        ({"J": 0.0}, r"^J=0.0 must be > 0$"),
        ({"J": -1.0}, r"^J=-1.0 must be > 0$"),
        ({"J": math.nan}, r"^J=nan is not finite"),
        ({"vs": 0.0}, r"^vs=0.0 must be > 0$"),
        ({"Fs": -0.1}, r"^Fs=-0.1 must be >= 0$"),
        ({"Fc": -1.0}, r"^Fc=-1.0 must be >= 0$"),
        ({"sigma": -0.5}, r"^sigma=-0.5 must be >= 0$"),
        ({"TL": math.inf}, r"^TL=inf is not finite"),
    ],
)
def test_invalid_parameters_are_refused(changes, needle):
    with pytest.raises(UsageError, match=needle):
        ServoParams(**changes)


@pytest.mark.parametrize(
    ("bad", "needle"),
    [
        (["J"], r"--param 'J' is malformed; expected NAME=VALUE with NAME in J, Fs, Fc, vs, sigma, TL"),
        (["mass=1"], r"parameter='mass' is not known; allowed: J, Fs, Fc, vs, sigma, TL"),
        (["J=abc"], r"--param J='abc' is not a number"),
    ],
)
def test_param_overrides_refuse_bad_text(bad, needle):
    with pytest.raises(UsageError, match=needle):
        parse_param_overrides(bad)


def test_param_overrides():
    p = parse_param_overrides(["J=0.3", "TL=-1"])
    assert p.J == 0.3 and p.TL == -1.0 and p.Fc == NOMINAL.Fc


def test_box_rel_must_keep_parameters_positive():
    with pytest.raises(UsageError, match=r"rel=1.0 must be < 1 \(J and vs must stay positive\)"):
        UncertaintyBox(rel=1.0)
    assert UncertaintyBox(rel=0.0).vertices()[0] == NOMINAL
