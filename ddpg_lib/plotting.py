"""Learning-curve plots of one run or of a group of seeds (mean and a +-1 std band, as in Figure 2)."""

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
