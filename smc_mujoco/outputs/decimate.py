"""Min/max-preserving decimation of long signals for plots and recordings.

A 5 s run at h = 1e-5 s has 500 001 samples per signal; a screen shows at most a few
thousand columns. :func:`minmax_indices` splits the interior samples into equal bins and
keeps, per bin and per signal, the sample where the signal is smallest and the one where it
is largest, in time order, plus the first and last samples. Every peak, every chattering
envelope and the start and end points survive exactly; what is lost is the order of the
samples inside one bin, which a plot at that scale cannot show anyway.

The number of kept samples depends only on the signal length, never on the data
(:func:`decimated_length`), so a reader can check it.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

#: Default budget of samples per recorded signal: the min and the max of each of 2000 time bins (what a
#: recording shows; the statistics stay exact over every step).
DEFAULT_MAX_POINTS = 4000


def decimated_length(n: int, max_points: int | None, k: int = 1) -> int:
    """Number of indices :func:`minmax_indices` returns.

    Args:
        n: samples in the signal.
        max_points: the budget (None: keep all).
        k: number of signals decimated together (their extremes all kept).

    Returns:
        ``n`` if ``max_points`` is None or ``n <= max_points``, else ``2 + 2 k B`` with
        ``B = (max_points - 2) // (2 k)`` bins.
    """
    if max_points is None or n <= max_points:
        return int(n)
    return 2 + 2 * k * _n_bins(max_points, k)


def _n_bins(max_points: int, k: int) -> int:
    bins = (max_points - 2) // (2 * k)
    if bins < 1:
        raise ValueError(f"max_points={max_points} is too small for {k} signal(s); need >= {2 + 2 * k}")
    return bins


def minmax_indices(y: NDArray[np.float64], max_points: int | None) -> NDArray[np.intp]:
    """Sample indices that keep each bin's minimum and maximum of every signal.

    Args:
        y: (n,) one signal or (k, n) signals on a common time axis (the phase plane uses
            e1 and e2 together, so both coordinates of a kept point are real samples).
        max_points: the budget, >= 2 + 2 k (None or n <= max_points: every index).

    Returns:
        (decimated_length(n, max_points, k),) indices into the time axis, non-decreasing,
        starting with 0 and ending with n - 1. Where a bin's extremes coincide (a constant
        stretch, or e1 and e2 peaking at the same sample) the index appears more than once, so
        that the count stays fixed; the duplicate is a zero-length segment in a line plot.
    """
    a = np.atleast_2d(np.asarray(y))
    k, n = a.shape
    if max_points is None or n <= max_points:
        return np.arange(n, dtype=np.intp)
    bins = _n_bins(max_points, k)
    m = n - 2  # the interior samples 1 .. n - 2 are binned; 0 and n - 1 are always kept
    starts = 1 + (np.arange(bins + 1) * m) // bins
    width = int(np.max(np.diff(starts)))
    # bins differ in size by at most one: a short bin repeats its last index, which argmin /
    # argmax never pick over the first occurrence of the same value
    idx = np.minimum(starts[:-1, None] + np.arange(width)[None, :], starts[1:, None] - 1)
    picks = []
    for row in a:
        vals = row[idx]
        picks.append(np.take_along_axis(idx, vals.argmin(axis=1)[:, None], axis=1))
        picks.append(np.take_along_axis(idx, vals.argmax(axis=1)[:, None], axis=1))
    inner = np.sort(np.concatenate(picks, axis=1), axis=1).ravel()
    return np.concatenate(([0], inner, [n - 1])).astype(np.intp)
