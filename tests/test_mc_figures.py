"""montecarlo --figures: the PNGs exist at their stated size and draw the dataset's own numbers."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from smc_mujoco import cli
from smc_mujoco.outputs import mc_figures
from smc_mujoco.servo.scenario import SCENARIOS

N = 6
DURATION = 0.2


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    root = tmp_path_factory.mktemp("mc")
    argv = ["montecarlo", "--scenario", "A-origin", "--n", str(N), "--duration", str(DURATION), "--quiet",
            "--out", str(root / "data"), "--figures", str(root / "figs")]  # fmt: skip
    assert cli.main(argv) == 0
    return root


def test_the_figures_are_pngs_of_their_stated_size(run, png_size):
    frame = pd.read_parquet(run / "data")
    margins = mc_figures.margin_columns(list(frame.columns))
    assert margins == ["Gamma_margin", "Delta_margin"]  # case A's fixed sets, Theta only in case B
    assert len(SCENARIOS["A-origin"].box.names) == 5
    # panels of 3.6 x 2.8 in at 100 dpi: the ECDFs one row of 3 (two margins and max|e1|), the scatter
    # plots 2 margins x 5 parameters
    expected = {mc_figures.ECDF_FILE: (1080, 280), mc_figures.SCATTER_FILE: (1800, 560)}
    assert sorted(p.name for p in (run / "figs").iterdir()) == sorted(expected)
    for name, size in expected.items():
        assert png_size(run / "figs" / name) == size


def test_the_ecdf_and_the_scatter_draw_the_datasets_numbers(run):
    frame = pd.read_parquet(run / "data")
    assert len(frame) == 32 + N
    params = list(SCENARIOS["A-origin"].box.names)
    rows, margins = mc_figures.read_rows(run / "data", params)
    fig = mc_figures.ecdf_figure(rows, margins)
    axes = fig.axes
    for ax, name in zip(axes, [*margins, "max_abs_e1"], strict=True):
        line = ax.lines[0]
        want = np.sort(frame[name].to_numpy())
        np.testing.assert_array_equal(line.get_xdata(), want)
        np.testing.assert_array_equal(line.get_ydata(), np.arange(1, want.size + 1) / want.size)
    scatter = mc_figures.scatter_figure(rows, margins, params)
    vertex = (frame["kind"] == "vertex").to_numpy()
    assert vertex.sum() == 32
    ax = scatter.axes[len(params) * 1 + params.index("TL")]  # the Delta row, the TL column
    sampled, corners = (c.get_offsets() for c in ax.collections[:2])
    np.testing.assert_array_equal(np.asarray(sampled), frame.loc[~vertex, ["TL", "Delta_margin"]].to_numpy())
    np.testing.assert_array_equal(np.asarray(corners), frame.loc[vertex, ["TL", "Delta_margin"]].to_numpy())


def test_ecdf_leaves_out_non_finite_values():
    x, F = mc_figures.ecdf(np.array([0.3, np.nan, -0.1, np.inf, 0.2]))
    np.testing.assert_array_equal(x, [-0.1, 0.2, 0.3])
    np.testing.assert_array_equal(F, [1 / 3, 2 / 3, 1.0])
