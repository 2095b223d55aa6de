"""Mean with a 95% t-interval over seeds (the paper's tables), and IQM with a bootstrap interval.

Example:
    >>> mean, half = mean_ci95([1.0, 2.0, 3.0])
    >>> round(mean, 3), round(half, 3)
    (2.0, 2.484)
    >>> iqm([1.0, 2.0, 3.0, 100.0])
    2.5
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


def mean_ci95(values: Sequence[float]) -> tuple[float, float]:
    """Mean and the half-width of its 95% Student-t interval (NaN half-width for one value)."""
    data = np.asarray(values, dtype=np.float64)
    if data.size == 0:
        raise ValueError("no values")
    if data.size == 1:
        return float(data[0]), math.nan
    from scipy import stats  # imported on use: it adds about a second to every command's start

    half = stats.t.ppf(0.975, data.size - 1) * data.std(ddof=1) / math.sqrt(data.size)
    return float(data.mean()), float(half)


def iqm(values: Sequence[float] | np.ndarray) -> float:
    """Interquartile mean: the mean of the middle 50% of the values (scipy's 25% trimmed mean)."""
    from scipy import stats

    return float(stats.trim_mean(np.asarray(values, dtype=np.float64).ravel(), 0.25))


def bootstrap_iqm_ci(scores: np.ndarray, *, reps: int = 2000, seed: int = 0) -> tuple[float, float, float]:
    """IQM of ``scores`` ``[runs, tasks]`` with a 95% percentile bootstrap over runs."""
    from scipy import stats

    scores = np.asarray(scores, dtype=np.float64)
    runs = len(scores)
    picks = np.random.default_rng(seed).integers(0, runs, (reps, runs))  # resample r takes the runs picks[r]
    samples = stats.trim_mean(scores[picks].reshape(reps, -1), 0.25, axis=1)  # every resample's IQM at once
    low, high = np.percentile(samples, [2.5, 97.5])
    return iqm(scores), float(low), float(high)
