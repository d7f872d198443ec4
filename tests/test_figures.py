"""Paper figures: which files, their pixel size, that they are real pictures, the colour scheme, atomic writing."""

from __future__ import annotations

import numpy as np
import pytest

from smc_mujoco.errors import UsageError
from smc_mujoco.outputs.figures import write_paper_figures
from smc_mujoco.outputs.style import ENGINE_STYLES, OKABE_ITO, SET_COLORS, rgb, run_styles
from smc_mujoco.servo.scenario import SCENARIOS
from smc_mujoco.sim import ode

# 1 s covers every window the figures draw (Fig. 6: 0.5 s, Fig. 9: 1 s and 0.05 s)
DURATION = 1.0

#: Pixel size of each figure: its size in inches at 100 dpi, written out.
PIXELS = {
    "fig2_position.png": (1100, 420),
    "fig3_velocity.png": (1100, 420),
    "fig4_phase.png": (600, 520),
    "fig5_phase.png": (1100, 480),
    "fig6_response.png": (1100, 420),
    "fig7_phase.png": (1500, 480),
    "fig8_phase.png": (1100, 480),
    "fig9_control.png": (1100, 420),
}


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


def _assert_picture(path, size, png_size) -> None:
    assert png_size(path) == size
    rgb = _pixels(path)
    assert rgb.shape[:2] == (size[1], size[0])
    # not blank: many colours (lines, text, fills) and ink on a good share of the rows
    q = (rgb * 255).astype(np.uint32).reshape(-1, 3)
    colors = np.unique((q[:, 0] << 16) | (q[:, 1] << 8) | q[:, 2]).size
    assert colors > 50, colors
    ink = (rgb < 0.9).any(axis=2)
    assert ink.mean() > 0.02 and ink.any(axis=1).mean() > 0.5


def test_every_paper_figure_is_written_at_its_size(paper_dir, png_size):
    d, paths = paper_dir
    assert [p.name for p in paths] == list(PIXELS)
    for path in paths:
        assert path.parent == d
        _assert_picture(path, PIXELS[path.name], png_size)
    # atomic writing leaves no temporary files behind
    assert sorted(p.name for p in d.iterdir()) == sorted(PIXELS)


def test_figures_differ_from_each_other(paper_dir):
    _, paths = paper_dir
    a, b = _pixels(paths[0]), _pixels(paths[1])  # Figs 2 and 3 share a size, not a picture
    assert a.shape == b.shape and np.abs(a - b).mean() > 0.005


def test_only_figures_whose_scenarios_are_present(runs, tmp_path):
    paths = write_paper_figures(tmp_path, {"C-1": runs["C-1"]})
    assert [p.name for p in paths] == ["fig8_phase.png", "fig9_control.png"]
    paths = write_paper_figures(tmp_path / "b", {k: runs[k] for k in ("B-1", "B-2")})
    assert [p.name for p in paths] == ["fig6_response.png"]  # Fig 7 needs B-3 too


def _share(rgb_img: np.ndarray, color: str, tol: int = 6) -> float:
    """Share of the pixels within ``tol`` (0-255 per channel) of ``color``: pure ink, not blended."""
    q = (rgb_img * 255).round().astype(int)
    return float((np.abs(q - np.array(rgb(color))).max(axis=2) <= tol).mean())


def test_each_set_and_each_engine_has_its_own_colour_in_the_phase_figures(runs, tmp_path):
    # the paper's three runs by label, so that every engine style is drawn
    labelled = {
        name: {"ode": by["ode"], "mujoco/callback": by["ode/karnopp"], "mujoco/native": by["ode"]}
        for name, by in runs.items()
    }
    paths = {p.name: p for p in write_paper_figures(tmp_path, labelled)}
    fig7 = _pixels(paths["fig7_phase.png"])
    fig8 = _pixels(paths["fig8_phase.png"])
    fig4 = _pixels(paths["fig4_phase.png"])
    for name in ("Theta", "Omega"):
        assert _share(fig7, SET_COLORS[name]) > 1e-4, name
    for name in ("Omega", "Gamma", "Delta"):
        assert _share(fig8, SET_COLORS[name]) > 1e-4, name
    for name in ("Gamma", "Delta"):
        assert _share(fig4, SET_COLORS[name]) > 1e-4, name
    for lab, st in ENGINE_STYLES.items():
        assert _share(fig8, st.color) > 1e-5, lab
    # colours absent from a figure stay absent (the check has teeth): no Theta in case C
    assert _share(fig8, SET_COLORS["Theta"]) == 0.0


def test_the_scheme_keeps_sets_and_engines_apart():
    sets = set(SET_COLORS.values())
    engines = {st.color for st in ENGINE_STYLES.values()}
    assert len(sets) == 4 and len(engines) == 3 and not sets & engines
    assert sets | engines <= set(OKABE_ITO.values())
    # engines differ in dash pattern too, and the ODE is the thinnest line, drawn on top
    assert len({st.dash for st in ENGINE_STYLES.values()}) == 3
    ode_style, others = ENGINE_STYLES["ode"], [st for k, st in ENGINE_STYLES.items() if k != "ode"]
    assert all(ode_style.width < st.width and ode_style.order > st.order for st in others)
    # runs beyond the paper's three get styles that none of the three uses
    extra = run_styles(["ode", "mujoco/callback", "mujoco/native", "ode/karnopp", "mujoco/native-soft"])
    known = {(st.color, st.dash) for st in ENGINE_STYLES.values()}
    assert len({(st.color, st.dash) for st in extra.values()}) == 5
    assert (extra["ode/karnopp"].color, extra["ode/karnopp"].dash) not in known


def test_bad_runs_are_usage_errors(runs, tmp_path):
    with pytest.raises(UsageError, match="empty"):
        write_paper_figures(tmp_path, {"A-origin": {}})
    batch = ode.simulate([SCENARIOS["B-1"].replace(duration=0.01), SCENARIOS["B-2"].replace(duration=0.01)])
    with pytest.raises(UsageError, match="2 plants"):
        write_paper_figures(tmp_path, {"B-1": {"ode": batch}})
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("zoom", [None, "Delta"])
def test_a_phase_panels_legend_lies_below_its_axes_not_on_the_sets(runs, zoom):
    """Inside the axes a legend covered a set's corner (Figs. 7 and 8): it goes below the panel, clear of it."""
    from matplotlib.figure import Figure

    from smc_mujoco.outputs.figures import phase_panel

    fig = Figure(figsize=(5.5, 4.8), dpi=100, layout="constrained")
    ax = fig.subplots(1, 1)
    phase_panel(ax, SCENARIOS["C-1"], runs["C-1"], zoom=zoom)
    fig.draw_without_rendering()  # the constrained layout places the axes and the legend here
    legend = ax.get_legend().get_window_extent()
    frame = ax.get_window_extent()
    assert legend.y1 <= frame.y0 and legend.x0 >= 0 and legend.y0 >= 0, (legend, frame)
