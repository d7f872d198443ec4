"""PNG figures of a Monte Carlo dataset: the distribution of every set margin and of max|e1|, and margin vs plant.

:func:`write_mc_figures` reads the per-run rows of a dataset folder (:mod:`smc_mujoco.studies.dataset`)
and writes two figures, atomically:

* :data:`ECDF_FILE`: the empirical distribution function of each set's margin (exact smallest margin
  over every step of a run, > 0 inside) and of max|e1|, one panel each. An ECDF rather than a
  histogram: it needs no choice of bins, and its left end is the worst run, which is the number a
  verdict rests on;
* :data:`SCATTER_FILE`: each set's margin against each parameter of the box, one panel per pair, the
  box's 32 vertices marked apart from the sampled plants (the worst plant is often a corner), and in each
  panel's title Spearman's rank correlation of margin and parameter: the parameter with the largest |ρ|
  in a row (marked) is the one that eats that set's margin.

Colours come from :mod:`smc_mujoco.outputs.style`: a set's panels take the set's colour, max|e1| and
the vertices the palette's black, the margin's zero (the set's boundary) the neutral grey.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from smc_mujoco.files import ensure_dir
from smc_mujoco.outputs.figures import DPI as DPI  # the paper figures' resolution, dots per inch
from smc_mujoco.outputs.figures import new_figure, save_png
from smc_mujoco.outputs.style import OKABE_ITO, REFERENCE_COLOR, SET_COLORS

#: Size of one panel, inches (width, height); a figure is a grid of them.
PANEL = (3.6, 2.8)
#: File of the ECDFs.
ECDF_FILE = "mc_margin_ecdf.png"
#: File of the margin-against-parameter scatter plots.
SCATTER_FILE = "mc_margin_vs_params.png"
#: The column of the largest position error over a run, rad.
E1_COLUMN = "max_abs_e1"


def margin_columns(columns: list[str]) -> list[str]:
    """The set-margin columns of a dataset, in its column order: ``S_margin`` and Theta's ``Theta_bounds_margin``.

    Args:
        columns: the dataset's column names.
    """
    return [c for c in columns if c.endswith("_margin") and not c.endswith("_start_margin")]


def set_of(column: str) -> str:
    """The set a margin column belongs to (``"Delta_margin"`` -> ``"Delta"``)."""
    return column.split("_", 1)[0]


def ecdf(values: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The empirical distribution function of the finite ``values``.

    Args:
        values: one number per run, (N,).

    Returns:
        ``(x, F)``, each (n,) for the n finite values: ``x`` sorted ascending, ``F[i] = (i + 1) / n``.
    """
    x = np.sort(np.asarray(values, dtype=np.float64)[np.isfinite(values)])
    return x, np.arange(1, x.size + 1, dtype=np.float64) / max(x.size, 1)


def read_rows(folder: str | Path, params: list[str]) -> tuple[dict[str, NDArray[Any]], list[str]]:
    """The columns the figures draw, over the whole dataset in chunk order.

    The folder is read as one Parquet table (its chunk files sort in chunk order; the manifest's name
    starts with ``_``, so it is not read as data).

    Args:
        folder: a montecarlo dataset folder (``--out DIR``).
        params: the plant parameters to draw against (the box's names).

    Returns:
        ``(rows, margins)``: ``rows[column]`` (N,) for the margins, max|e1|, ``kind`` and ``params``;
        the margin columns.
    """
    import pyarrow.parquet as pq

    table = pq.read_table(Path(folder))
    margins = margin_columns(table.column_names)
    rows = {c: table.column(c).to_numpy() for c in [*margins, E1_COLUMN, *params]}
    rows["kind"] = np.asarray(table.column("kind").to_pylist(), dtype=str)
    return rows, margins


def _figure(n_rows: int, n_cols: int) -> tuple[Any, NDArray[Any]]:
    fig = new_figure((PANEL[0] * n_cols, PANEL[1] * n_rows))
    axes = fig.subplots(n_rows, n_cols, squeeze=False)
    return fig, axes


def ecdf_figure(rows: dict[str, NDArray[Any]], margins: list[str]) -> Any:
    """One panel per margin column and one for max|e1|: each a step ECDF over the runs.

    Args:
        rows: per-run columns, each (N,) (:func:`read_rows`).
        margins: the margin columns to draw.

    Returns:
        the matplotlib Figure; panel ``i`` holds its ECDF as its first line, ``(x, F)`` of :func:`ecdf`.
    """
    names = [*margins, E1_COLUMN]
    fig, axes = _figure(1, len(names))
    for ax, name in zip(axes[0], names, strict=True):
        x, F = ecdf(rows[name])
        color = SET_COLORS.get(set_of(name), OKABE_ITO["black"]) if name != E1_COLUMN else OKABE_ITO["black"]
        ax.step(x, F, where="post", color=color, lw=1.8)
        if name != E1_COLUMN:
            ax.axvline(0.0, color=REFERENCE_COLOR, lw=1.0, ls="--")  # the set's boundary: left of it, the run left
            ax.set_xlabel(_axis_label(name))
        else:
            ax.set_xlabel("max|e1|, rad")
        dropped = rows[name].size - x.size
        worst = f"min {x[0]:.3g}" if name != E1_COLUMN and x.size else f"max {x[-1]:.3g}" if x.size else "no runs"
        ax.set_title(f"{worst}, {x.size} runs" + (f" ({dropped} not finite)" if dropped else ""), fontsize=9)
        ax.set_ylabel("fraction of runs")
        ax.set_ylim(0.0, 1.02)
        ax.grid(alpha=0.3)
    return fig


def rank_correlation(x: NDArray[np.float64], y: NDArray[np.float64]) -> float:
    """Spearman's rank correlation of the finite pairs of ``x`` and ``y`` (ties get their mean rank); NaN for
    fewer than 3 pairs or a constant column.

    Args:
        x, y: one number per run, each (N,).
    """
    x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 3:
        return float("nan")
    rx, ry = _ranks(x[ok]), _ranks(y[ok])
    if rx.std() == 0 or ry.std() == 0:
        return float("nan")
    return float(np.corrcoef(rx, ry)[0, 1])


def _ranks(v: NDArray[np.float64]) -> NDArray[np.float64]:
    """Ranks 1..n of ``v``, ties at their mean rank."""
    order = np.argsort(v, kind="stable")
    ranks = np.empty(v.size)
    ranks[order] = np.arange(1, v.size + 1, dtype=np.float64)
    _, inverse, counts = np.unique(v, return_inverse=True, return_counts=True)
    sums = np.bincount(inverse, weights=ranks)
    return sums[inverse] / counts[inverse]


def _axis_label(name: str) -> str:
    """A column with its unit: a plant parameter's SI unit, a margin's normalisation."""
    from smc_mujoco.servo.params import PARAM_UNITS

    if name in PARAM_UNITS:
        return f"{name} ({PARAM_UNITS[name]})"
    return f"{name} (of the half-width, > 0 inside)"


def scatter_figure(rows: dict[str, NDArray[Any]], margins: list[str], params: list[str]) -> Any:
    """One panel per (margin, parameter): the margin of each run against the run's plant parameter.

    Args:
        rows: per-run columns, each (N,) (:func:`read_rows`), ``kind`` among them.
        margins: the margin columns (the rows of the grid).
        params: the plant parameters (the columns of the grid).

    Returns:
        the matplotlib Figure; panel ``(i, j)`` holds the sampled plants as its first collection and the
        vertices as its second, each with offsets ``(param, margin)``.
    """
    fig, axes = _figure(len(margins), len(params))
    vertex = np.asarray(rows["kind"]) == "vertex"
    for i, m in enumerate(margins):
        rho = [rank_correlation(rows[p], rows[m]) for p in params]
        finite = [abs(r) if np.isfinite(r) else -1.0 for r in rho]
        eats = int(np.argmax(finite)) if max(finite, default=-1.0) >= 0 else -1
        for j, p in enumerate(params):
            ax = axes[i, j]
            mark = "  ← most" if j == eats else ""
            ax.set_title(f"Spearman ρ = {rho[j]:+.2f}{mark}", fontsize=9)
            ax.scatter(rows[p][~vertex], rows[m][~vertex], s=6, color=SET_COLORS.get(set_of(m), OKABE_ITO["blue"]),
                       alpha=0.6, lw=0, label="sampled")  # fmt: skip
            ax.scatter(rows[p][vertex], rows[m][vertex], s=18, marker="x", color=OKABE_ITO["black"], lw=1.0,
                       label="vertex")  # fmt: skip
            ax.axhline(0.0, color=REFERENCE_COLOR, lw=1.0, ls="--")
            ax.grid(alpha=0.3)
            if i == len(margins) - 1:
                ax.set_xlabel(_axis_label(p))
            if j == 0:
                ax.set_ylabel(_axis_label(m))
    axes[0, 0].legend(fontsize=8, loc="best")
    return fig


def write_mc_figures(folder: str | Path, out_dir: str | Path, params: list[str] | tuple[str, ...]) -> list[Path]:
    """Draw the dataset in ``folder`` into ``out_dir``: :data:`ECDF_FILE` and :data:`SCATTER_FILE`.

    Args:
        folder: a montecarlo dataset folder (``--out DIR``).
        out_dir: folder of the PNGs (created).
        params: the plant parameters of the scatter plots (the box's names).

    Returns:
        the paths written.

    Raises:
        UsageError: ``out_dir`` cannot be created or written.
    """
    rows, margins = read_rows(folder, list(params))
    out = ensure_dir(out_dir)
    return [
        save_png(ecdf_figure(rows, margins), out / ECDF_FILE),
        save_png(scatter_figure(rows, margins, list(params)), out / SCATTER_FILE),
    ]
