"""Statistics across seeds, the report's and the field's, written with numpy and SciPy.

- The report's: mean and std; with them, as tables show them, percentile bootstrap intervals of a mean
  and of a difference of means (``scipy.stats.bootstrap``), Welch's t-test, and the probability of
  improvement P(B > A), how often a run of one beats a run of the other (``notebooks/05``).
- Agarwal et al. (NeurIPS 2021, "Deep Reinforcement Learning at the Edge of the Statistical Precipice"):
  the interquartile mean (IQM) — the mean of the middle half of the runs, robust to one lucky or unlucky
  seed and less noisy than the median — with a stratified bootstrap interval, and performance profiles,
  the fraction of runs scoring above each threshold, with pointwise bootstrap bands. *Stratified*: a
  resample draws each task's runs from that task's runs only; with one task (Hopper) it is the plain
  bootstrap over runs.

With three seeds an interval says little: a 95% percentile bootstrap over three values is their
min-max (a resample of three copies of the smallest value has probability 1/27, more than 2.5%, and
likewise for the largest), so :func:`seed_rows` shows the seeds themselves.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike
from scipy import stats

from ddpg_lib.run.results import RunResult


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


def welch_p_value(a: ArrayLike, b: ArrayLike) -> float:
    """Two-sided p-value of Welch's t-test (unequal variances); NaN when it is undefined."""
    x, y = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if x.size < 2 or y.size < 2 or (x.std() == 0 and y.std() == 0):
        return float("nan")
    with warnings.catch_warnings():  # one group of identical values (e.g. all 1000) is fine here
        warnings.simplefilter("ignore", RuntimeWarning)
        return float(stats.ttest_ind(x, y, equal_var=False).pvalue)


METRICS: dict[str, Callable[[RunResult], float]] = {"best": lambda r: r.best, "final": lambda r: r.final}
"""What a run scores: ``best``, the max over evaluations (Table 1's), or ``final``, the last evaluation."""


def scores(runs: Sequence[RunResult], metric: str = "best") -> np.ndarray:
    """Each run's ``metric`` (a key of :data:`METRICS`), in the order given."""
    if metric not in METRICS:
        raise ValueError(f"metric must be one of {sorted(METRICS)}, got {metric!r}")
    return np.array([METRICS[metric](r) for r in runs], dtype=np.float64)


def p_text(p: float) -> str:
    """A p-value as text: three decimals, ``< 0.001`` below that, ``undefined`` for NaN."""
    return "undefined" if p != p else "< 0.001" if p < 0.001 else f"{p:.3f}"


def iqm(values: ArrayLike) -> float:
    """Interquartile mean: the mean of the values left after cutting the lowest and the highest
    quarter (``scipy.stats.trim_mean(values, 0.25)``; of ten values, the middle six)."""
    x = np.asarray(values, dtype=np.float64).ravel()
    if x.size == 0:
        raise ValueError("values is empty")
    return float(stats.trim_mean(x, 0.25))


def stratified_resamples(values: ArrayLike, n_resamples: int = 10_000, seed: int = 0) -> np.ndarray:
    """Bootstrap resamples of ``values`` (runs, or runs x tasks): each resample draws, for every task,
    as many runs as it has, with replacement, from that task's runs. Shape ``(n_resamples, runs, tasks)``."""
    x = np.asarray(values, dtype=np.float64)
    x = x[:, None] if x.ndim == 1 else x
    if x.ndim != 2 or x.shape[0] == 0:
        raise ValueError(f"values must be runs or runs x tasks with at least one run, got shape {x.shape}")
    if n_resamples < 1:
        raise ValueError(f"n_resamples must be at least 1, got {n_resamples}")
    picks = np.random.default_rng(seed).integers(0, x.shape[0], size=(n_resamples, *x.shape))
    return np.take_along_axis(np.broadcast_to(x, picks.shape), picks, axis=1)


def _check_level(level: float) -> None:
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must lie in (0, 1), got {level}")


def _percentiles(samples: np.ndarray, level: float) -> tuple[np.ndarray, np.ndarray]:
    _check_level(level)
    low, high = np.percentile(samples, [50 * (1 - level), 50 * (1 + level)], axis=0)
    return low, high


def iqm_interval(values: ArrayLike, level: float = 0.95, n_resamples: int = 10_000,
                 seed: int = 0) -> tuple[float, float, float]:
    """``(IQM, low, high)``: the interquartile mean of ``values`` and its ``level`` stratified
    percentile bootstrap interval (:func:`stratified_resamples`)."""
    resamples = stratified_resamples(values, n_resamples, seed)
    flat = resamples.reshape(n_resamples, -1)
    low, high = _percentiles(stats.trim_mean(flat, 0.25, axis=1), level)
    return iqm(values), float(low), float(high)


def performance_profile(values: ArrayLike, thresholds: ArrayLike, level: float = 0.95, n_resamples: int = 2_000,
                        seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(profile, low, high)`` at each of ``thresholds``: the fraction of runs scoring above it and
    its pointwise ``level`` bootstrap band (runs resampled as in :func:`stratified_resamples`)."""
    taus = np.asarray(thresholds, dtype=np.float64)
    x = np.asarray(values, dtype=np.float64).ravel()
    profile = (x[:, None] > taus).mean(axis=0)
    resamples = stratified_resamples(x, n_resamples, seed).reshape(n_resamples, -1)
    low, high = _percentiles((resamples[:, :, None] > taus).mean(axis=1), level)
    return profile, low, high


def seed_rows(cells: Mapping[str, Sequence[RunResult]], metric: str = "best") -> list[dict[str, str]]:
    """One row per cell (``{label: runs}``): each seed's ``metric`` and their mean — the seeds
    themselves, as three seeds should be shown. A seed a cell lacks reads ``-``."""
    seeds = sorted({r.seed for runs in cells.values() for r in runs})
    rows = []
    for label, runs in cells.items():
        if not runs:
            continue
        by_seed = dict(zip((r.seed for r in runs), scores(runs, metric)))
        rows.append({"": label, **{f"seed {s}": f"{by_seed[s]:.0f}" if s in by_seed else "-" for s in seeds},
                     "mean": f"{np.mean(list(by_seed.values())):.1f}"})
    return rows


def iqm_rows(cells: Mapping[str, Sequence[RunResult]], metrics: Sequence[str] = ("best", "final"),
             level: float = 0.95) -> list[dict[str, str]]:
    """One row per cell (``{label: runs}``): how many runs, and the IQM of each of ``metrics`` with its
    stratified bootstrap interval."""
    rows = []
    for label, runs in cells.items():
        if not runs:
            continue
        row = {"": label, "runs": str(len(runs))}
        for metric in metrics:
            point, low, high = iqm_interval(scores(runs, metric), level)
            row[f"IQM of {metric} [{level:.0%} CI]"] = f"{point:.0f} [{low:.0f}, {high:.0f}]"
        rows.append(row)
    return rows
