"""Statistics across seeds: mean and std (the report's), bootstrap confidence intervals, Welch's t-test.

Introduced in ``notebooks/05_hopper_comparison``. With 3 seeds a standard deviation says little;
the percentile bootstrap gives an interval for the mean over seeds, and for the difference of two
algorithms' means, that a reader can check for zero.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike


@dataclass(frozen=True)
class Summary:
    n: int
    mean: float
    std: float  # sample standard deviation (ddof=1), 0 for a single value
    ci_low: float
    ci_high: float


def bootstrap_mean_ci(values: ArrayLike, level: float = 0.95, n_resamples: int = 10_000,
                      seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap interval of the mean: resample ``values`` with replacement, take the
    mean of each resample, and report the ``(1 - level) / 2`` and ``(1 + level) / 2`` quantiles."""
    x = np.asarray(values, dtype=np.float64)
    if x.ndim != 1 or x.size == 0:
        raise ValueError(f"values must be a non-empty 1-D array, got shape {x.shape}")
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must lie in (0, 1), got {level}")
    rng = np.random.default_rng(seed)
    means = x[rng.integers(0, x.size, size=(n_resamples, x.size))].mean(axis=1)
    lo, hi = np.quantile(means, [(1 - level) / 2, (1 + level) / 2])
    return float(lo), float(hi)


def bootstrap_diff_ci(a: ArrayLike, b: ArrayLike, level: float = 0.95, n_resamples: int = 10_000,
                      seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap interval of ``mean(b) - mean(a)``, resampling each group on its own."""
    x, y = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if x.size == 0 or y.size == 0:
        raise ValueError("both groups need at least one value")
    rng = np.random.default_rng(seed)
    mx = x[rng.integers(0, x.size, size=(n_resamples, x.size))].mean(axis=1)
    my = y[rng.integers(0, y.size, size=(n_resamples, y.size))].mean(axis=1)
    lo, hi = np.quantile(my - mx, [(1 - level) / 2, (1 + level) / 2])
    return float(lo), float(hi)


def welch_p_value(a: ArrayLike, b: ArrayLike) -> float:
    """Two-sided p-value of Welch's t-test (unequal variances); NaN when it is undefined."""
    import warnings

    from scipy import stats

    x, y = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if x.size < 2 or y.size < 2 or (x.std() == 0 and y.std() == 0):
        return float("nan")
    with warnings.catch_warnings():  # one group of identical values (e.g. all 1000) is fine here
        warnings.simplefilter("ignore", RuntimeWarning)
        return float(stats.ttest_ind(x, y, equal_var=False).pvalue)


def summarize(values: ArrayLike, level: float = 0.95, seed: int = 0) -> Summary:
    x = np.asarray(values, dtype=np.float64)
    lo, hi = bootstrap_mean_ci(x, level=level, seed=seed)
    return Summary(n=int(x.size), mean=float(x.mean()), std=float(x.std(ddof=1)) if x.size > 1 else 0.0,
                   ci_low=lo, ci_high=hi)
