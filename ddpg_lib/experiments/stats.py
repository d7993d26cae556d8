"""Statistics across seeds: mean and std (the report's), bootstrap confidence intervals, Welch's t-test.

Introduced in ``notebooks/05_hopper_comparison``. With 3 seeds a standard deviation says little;
the percentile bootstrap (``scipy.stats.bootstrap``) gives an interval for the mean over seeds, and
for the difference of two algorithms' means, that a reader can check for zero; the probability of
improvement P(B > A) says how often a run of one beats a run of the other.
"""

from __future__ import annotations

import warnings

import numpy as np
from numpy.typing import ArrayLike
from scipy import stats


def bootstrap_mean_ci(values: ArrayLike, level: float = 0.95, n_resamples: int = 10_000,
                      seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap interval of the mean over seeds (``scipy.stats.bootstrap``): resample
    ``values`` with replacement, take each resample's mean, report the ``(1 -+ level) / 2`` quantiles."""
    x = np.asarray(values, dtype=np.float64)
    if x.ndim != 1 or x.size == 0:
        raise ValueError(f"values must be a non-empty 1-D array, got shape {x.shape}")
    _check_level(level)
    if np.all(x == x[0]):  # every resample has the same mean
        return float(x[0]), float(x[0])
    ci = stats.bootstrap((x,), np.mean, confidence_level=level, n_resamples=n_resamples, method="percentile",
                         random_state=np.random.default_rng(seed)).confidence_interval
    return float(ci.low), float(ci.high)


def bootstrap_diff_ci(a: ArrayLike, b: ArrayLike, level: float = 0.95, n_resamples: int = 10_000,
                      seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap interval of ``mean(b) - mean(a)``, each group resampled on its own
    (``scipy.stats.bootstrap`` with two independent samples)."""
    x, y = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if x.size == 0 or y.size == 0:
        raise ValueError("both groups need at least one value")
    _check_level(level)
    if np.all(x == x[0]) and np.all(y == y[0]):
        return float(y[0] - x[0]), float(y[0] - x[0])
    ci = stats.bootstrap((x, y), lambda u, v, axis=-1: v.mean(axis=axis) - u.mean(axis=axis),
                         confidence_level=level, n_resamples=n_resamples, method="percentile",
                         random_state=np.random.default_rng(seed)).confidence_interval
    return float(ci.low), float(ci.high)


def probability_of_improvement(a: ArrayLike, b: ArrayLike) -> float:
    """P(B > A): the chance that a random run of ``b`` beats a random run of ``a`` (ties count half),
    i.e. the Mann-Whitney U statistic of ``b`` divided by ``len(a) * len(b)`` (Agarwal et al., 2021)."""
    x, y = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if x.size == 0 or y.size == 0:
        raise ValueError("both groups need at least one value")
    return float(stats.mannwhitneyu(y, x).statistic / (x.size * y.size))


def _check_level(level: float) -> None:
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must lie in (0, 1), got {level}")


def welch_p_value(a: ArrayLike, b: ArrayLike) -> float:
    """Two-sided p-value of Welch's t-test (unequal variances); NaN when it is undefined."""
    x, y = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if x.size < 2 or y.size < 2 or (x.std() == 0 and y.std() == 0):
        return float("nan")
    with warnings.catch_warnings():  # one group of identical values (e.g. all 1000) is fine here
        warnings.simplefilter("ignore", RuntimeWarning)
        return float(stats.ttest_ind(x, y, equal_var=False).pvalue)

