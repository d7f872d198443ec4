"""Paper figures: which files, their pixel size, that they are real pictures, atomic writing."""

from __future__ import annotations

import numpy as np
import pytest

from smc_mujoco.errors import UsageError
from smc_mujoco.outputs.figures import (
    PAPER_FIGURE_SPECS,
    expected_size,
    png_size,
    write_paper_figures,
    write_scenario_figure,
)
from smc_mujoco.sim import ode
from smc_mujoco.sim.scenario import SCENARIOS

# 1 s covers every window the figures draw (Fig. 6: 0.5 s, Fig. 9: 1 s and 0.05 s)
DURATION = 1.0


@pytest.fixture(scope="module")
def runs():
    out = {}
    for name, sc in SCENARIOS.items():
        sc = sc.replace(duration=DURATION)
        out[name] = {"ode": ode.simulate(sc), "ode/karnopp": ode.simulate(sc, friction="karnopp")}
    return out


@pytest.fixture(scope="module")
def paper_dir(runs, tmp_path_factory):
    d = tmp_path_factory.mktemp("figs")
    return d, write_paper_figures(d, runs)


def _pixels(path) -> np.ndarray:
    import matplotlib.image as mpimg

    return np.asarray(mpimg.imread(path))[..., :3]


def _assert_picture(path, size) -> None:
    assert png_size(path) == size
    rgb = _pixels(path)
    assert rgb.shape[:2] == (size[1], size[0])
    # not blank: many colours (lines, text, fills) and ink on a good share of the rows
    q = (rgb * 255).astype(np.uint32).reshape(-1, 3)
    colors = np.unique((q[:, 0] << 16) | (q[:, 1] << 8) | q[:, 2]).size
    assert colors > 50, colors
    ink = (rgb < 0.9).any(axis=2)
    assert ink.mean() > 0.02 and ink.any(axis=1).mean() > 0.5


def test_every_paper_figure_is_written_at_its_size(paper_dir):
    d, paths = paper_dir
    assert [p.name for p in paths] == [s.filename for s in PAPER_FIGURE_SPECS]
    assert [s.number for s in PAPER_FIGURE_SPECS] == [2, 3, 4, 5, 6, 7, 8, 9]
    for spec, path in zip(PAPER_FIGURE_SPECS, paths, strict=True):
        assert path.parent == d
        _assert_picture(path, expected_size(spec.size))
    # atomic writing leaves no temporary files behind
    assert sorted(p.name for p in d.iterdir()) == sorted(s.filename for s in PAPER_FIGURE_SPECS)


def test_figures_differ_from_each_other(paper_dir):
    _, paths = paper_dir
    a, b = _pixels(paths[0]), _pixels(paths[1])  # Figs 2 and 3 share a size, not a picture
    assert a.shape == b.shape and np.abs(a - b).mean() > 0.005


def test_only_figures_whose_scenarios_are_present(runs, tmp_path):
    paths = write_paper_figures(tmp_path, {"C-1": runs["C-1"]})
    assert [p.name for p in paths] == ["fig8_phase.png", "fig9_control.png"]
    paths = write_paper_figures(tmp_path / "b", {k: runs[k] for k in ("B-1", "B-2")})
    assert [p.name for p in paths] == ["fig6_response.png"]  # Fig 7 needs B-3 too


def test_scenario_figure(runs, tmp_path):
    path = write_scenario_figure(tmp_path / "sub" / "B-3.png", runs["B-3"], scenario=SCENARIOS["B-3"])
    _assert_picture(path, expected_size((15.0, 8.4)))


def test_bad_runs_are_usage_errors(runs, tmp_path):
    with pytest.raises(UsageError, match="empty"):
        write_paper_figures(tmp_path, {"A-origin": {}})
    batch = ode.simulate([SCENARIOS["B-1"].replace(duration=0.01), SCENARIOS["B-2"].replace(duration=0.01)])
    with pytest.raises(UsageError, match="2 plants"):
        write_paper_figures(tmp_path, {"B-1": {"ode": batch}})
    assert list(tmp_path.iterdir()) == []
    not_png = tmp_path / "x.png"
    not_png.write_text("hello")
    with pytest.raises(UsageError, match="not a PNG"):
        png_size(not_png)
