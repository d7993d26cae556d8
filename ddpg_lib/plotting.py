"""Learning-curve plots: one run, a group of seeds as a mean with a +-1 std band (as in Figure 2), or
every seed of a group as its own curve with a marker at its maximum (what Table 1 takes)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import matplotlib.pyplot as plt
import numpy as np

from ddpg_lib.results import RunResult


def plot_run(run: RunResult) -> plt.Figure:
    """Evaluation mean (with min-max over its episodes) and training episode returns of one run."""
    fig, ax = plt.subplots(figsize=(7, 4))
    steps = np.asarray(run.eval_steps)
    if steps.size:
        ax.plot(steps, run.eval_means, marker="o", ms=3, label="evaluation mean")
        ax.fill_between(steps, run.eval_returns.min(axis=1), run.eval_returns.max(axis=1), alpha=0.2,
                        label="evaluation min-max")
    log = run.log
    if log["step"]:
        ax.plot(log["step"], log["episode_return_mean"], lw=1, alpha=0.7, label="training episodes (mean)")
    c = run.config
    ax.set(xlabel="environment steps", ylabel="return",
           title=f"{c['env_id']} {c['algo']} (beta {c['beta_schedule']}) seed {c['seed']}")
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def curve_band(runs: Sequence[RunResult]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(steps, mean, std) over seeds of the evaluation means; runs must share their evaluation steps."""
    steps = np.asarray(runs[0].eval_steps)
    for run in runs[1:]:
        if not np.array_equal(run.eval_steps, steps):
            raise ValueError("runs have different evaluation steps and cannot be averaged")
    curves = np.stack([run.eval_means for run in runs])
    return steps, curves.mean(axis=0), curves.std(axis=0)


def plot_groups(panels: Mapping[str, Mapping[str, Sequence[RunResult]]], title: str = "") -> plt.Figure:
    """One panel per key of ``panels``; in each, one mean curve with a +-1 std band per group."""
    fig, axes = plt.subplots(1, len(panels), figsize=(6.2 * len(panels), 4.2), squeeze=False)
    for ax, (panel, groups) in zip(axes[0], panels.items()):
        for label, runs in groups.items():
            if not runs:
                continue
            steps, mean, std = curve_band(runs)
            line, = ax.plot(steps, mean, label=f"{label} (n={len(runs)})")
            ax.fill_between(steps, mean - std, mean + std, color=line.get_color(), alpha=0.2)
        ax.set(title=panel, xlabel="environment steps", ylabel="average evaluation return")
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="best", fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def plot_seeds(panels: Mapping[str, Mapping[str, Sequence[RunResult]]], title: str = "") -> plt.Figure:
    """One panel per key of ``panels``; in each, every run of a group as a thin curve in the group's colour
    with a marker at its best evaluation (Table 1's number is the mean of these maxima), and the group's
    mean curve in bold (whose own maximum is lower whenever the seeds peak at different times)."""
    fig, axes = plt.subplots(1, len(panels), figsize=(6.2 * len(panels), 4.8), squeeze=False)
    for ax, (panel, groups) in zip(axes[0], panels.items()):
        for k, (label, runs) in enumerate(groups.items()):
            if not runs:
                continue
            colour = f"C{k}"
            for run in runs:
                ax.plot(run.eval_steps, run.eval_means, color=colour, lw=0.8, alpha=0.45)
                ax.plot(run.eval_steps[run.best_index], run.best, marker="*", ms=9, color=colour, mec="black", mew=0.5)
            steps, mean, _ = curve_band(runs)
            mean_of_maxima = np.mean([r.best for r in runs])
            ax.plot(steps, mean, color=colour, lw=2.2,
                    label=f"{label}: mean of {len(runs)} (★ each seed's max, mean {mean_of_maxima:.0f})")
        ax.set(title=panel, xlabel="environment steps", ylabel="average evaluation return")
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:  # below the axes: no curve or star hides behind it
            ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), fontsize=7, ncol=1, frameon=False)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig
