"""Results over seeds, reported the way Agarwal et al. (NeurIPS 2021, "Deep Reinforcement Learning at
the Edge of the Statistical Precipice") recommend; their estimators, written with numpy.

With three seeds an interval says little: a 95% percentile bootstrap over three values is their
min-max (a resample of three copies of the smallest value has probability 1/27, more than 2.5%, and
likewise for the largest), so :func:`seed_rows` shows the seeds themselves. With ten seeds,
:func:`iqm_interval` gives the interquartile mean — the mean of the middle half of the runs, robust
to one lucky or unlucky seed and less noisy than the median — with a stratified bootstrap interval,
and :func:`performance_profile` the fraction of runs scoring above each threshold, with pointwise
bootstrap bands. *Stratified*: a resample draws each task's runs from that task's runs only; with
one task (Hopper) it is the plain bootstrap over runs.

Introduced in ``notebooks/05_hopper_comparison``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import matplotlib.pyplot as plt
import numpy as np
from numpy.typing import ArrayLike
from scipy import stats

from ddpg_lib.run.results import RunResult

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


def _percentiles(samples: np.ndarray, level: float) -> tuple[np.ndarray, np.ndarray]:
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must lie in (0, 1), got {level}")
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


def plot_performance_profiles(cells: Mapping[str, Sequence[RunResult]], metrics: Sequence[str] = ("best", "final"),
                              thresholds: ArrayLike | None = None, title: str = "") -> plt.Figure:
    """One panel per metric: each cell's performance profile (fraction of runs above a return) with its
    95% bootstrap band. ``thresholds`` default to 0 up to the largest score."""
    fig, axes = plt.subplots(1, len(metrics), figsize=(6.0 * len(metrics), 3.8), squeeze=False, sharey=True)
    everything = np.concatenate([scores(runs, m) for runs in cells.values() if runs for m in metrics])
    taus = np.linspace(0.0, everything.max() * 1.02, 200) if thresholds is None else np.asarray(thresholds)
    for ax, metric in zip(axes[0], metrics):
        for k, (label, runs) in enumerate(cells.items()):
            if not runs:
                continue
            profile, low, high = performance_profile(scores(runs, metric), taus)
            ax.step(taus, profile, where="post", color=f"C{k}", label=f"{label} ({len(runs)} runs)")
            ax.fill_between(taus, low, high, step="post", color=f"C{k}", alpha=0.15)
        ax.set(xlabel=f"return τ ({metric} evaluation of a run)", title=f"{metric} evaluation",
               ylim=(-0.02, 1.02))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="lower left")
    axes[0][0].set_ylabel("fraction of runs with a return above τ")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig
