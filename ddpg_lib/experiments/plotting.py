"""Learning-curve plots: one run, a group of seeds as a mean with a +-1 std band (as in Figure 2), or
every seed of a group as its own curve with a marker at its maximum (what Table 1 takes); and the
performance profiles of :mod:`~ddpg_lib.experiments.statistics`.

Every figure made here is a :class:`ReproducibleFigure`: saved twice, it writes the same bytes, so
that rebuilding the committed figures from unchanged run files leaves the git tree clean.
"""

from __future__ import annotations

import os
import textwrap
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from numpy.typing import ArrayLike

from ddpg_lib.experiments.statistics import performance_profile, scores
from ddpg_lib.run.results import RunResult

# The SVG backend names its clip paths and glyphs after hashes salted with a random uuid unless
# ``svg.hashsalt`` is set; a fixed salt makes the ids a function of the drawing alone.
SVG_HASH_SALT = "ddpg-lib"
# Metadata that records when a file was written: dropped (``None``). A PNG from Agg carries only
# ``Software`` (the matplotlib version), which does not change from one save to the next.
UNDATED_METADATA: dict[str, dict[str, None]] = {"svg": {"Date": None}, "pdf": {"CreationDate": None}}
LEGEND_WIDTH = 60  # characters per legend line under a 6.2-inch panel
PANEL_SIZE = (6.2, 4.2)  # inches per panel, without the legend under it


class ReproducibleFigure(Figure):
    """A matplotlib ``Figure`` whose ``savefig`` writes the same bytes for the same drawing: no date in
    the file's metadata and SVG ids from a fixed salt (``plt.subplots(FigureClass=ReproducibleFigure)``)."""

    def savefig(self, fname: Any, *args: Any, **kwargs: Any) -> None:
        """``Figure.savefig`` with the date left out of the metadata and :data:`SVG_HASH_SALT` in force;
        metadata given explicitly wins."""
        undated = UNDATED_METADATA.get(_format_of(fname, kwargs.get("format")))
        if undated:
            kwargs["metadata"] = {**undated, **(kwargs.get("metadata") or {})}
        with plt.rc_context({"svg.hashsalt": SVG_HASH_SALT}):
            super().savefig(fname, *args, **kwargs)


def _format_of(fname: Any, fmt: str | None) -> str:
    """The file format ``savefig`` will write: ``fmt``, else the file name's suffix, else the rc default."""
    if fmt:
        return fmt.lower()
    if isinstance(fname, (str, os.PathLike)) and Path(fname).suffix:
        return Path(fname).suffix[1:].lower()
    return str(plt.rcParams["savefig.format"]).lower()


def _legend_below(ax: Axes, fontsize: float) -> None:
    """The panel's legend under its axes, each label wrapped to :data:`LEGEND_WIDTH` characters, so
    that no curve hides behind it and a long label cannot run into the next panel."""
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        wrapped = [textwrap.fill(label, LEGEND_WIDTH, break_long_words=False) for label in labels]
        ax.legend(handles, wrapped, loc="upper center", bbox_to_anchor=(0.5, -0.16), fontsize=fontsize,
                  ncol=1, frameon=False)


def _finish_panels(fig: Figure, title: str) -> None:
    """The title, room under the panels for the tallest of their legends (the figure grows by its
    height, so many entries do not squeeze the axes), and a tight layout."""
    legends = [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    if legends:
        tallest = max(legend.get_window_extent().height for legend in legends) / fig.dpi
        fig.set_figheight(PANEL_SIZE[1] + tallest)
    if title:
        fig.suptitle(title)
    fig.tight_layout()


def plot_run(run: RunResult) -> plt.Figure:
    """Evaluation mean (with min-max over its episodes) and training episode returns of one run."""
    fig, ax = plt.subplots(figsize=(7, 4), FigureClass=ReproducibleFigure)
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
    """One panel per key of ``panels``; in each, one mean curve with a +-1 std band per group, its label
    saying over how many seeds."""
    fig, axes = plt.subplots(1, len(panels), figsize=(PANEL_SIZE[0] * len(panels), PANEL_SIZE[1]), squeeze=False,
                             FigureClass=ReproducibleFigure)
    for ax, (panel, groups) in zip(axes[0], panels.items()):
        for label, runs in groups.items():
            if not runs:
                continue
            steps, mean, std = curve_band(runs)
            seeds = f"{len(runs)} seed{'s' if len(runs) != 1 else ''}"  # not "n=": n also names n-step returns
            line, = ax.plot(steps, mean, label=f"{label} ({seeds})")
            ax.fill_between(steps, mean - std, mean + std, color=line.get_color(), alpha=0.2)
        ax.set(title=panel, xlabel="environment steps", ylabel="average evaluation return")
        ax.grid(alpha=0.3)
        _legend_below(ax, fontsize=8)
    _finish_panels(fig, title)
    return fig


def plot_seeds(panels: Mapping[str, Mapping[str, Sequence[RunResult]]], title: str = "") -> plt.Figure:
    """One panel per key of ``panels``; in each, every run of a group as a thin curve in the group's colour
    with a marker at its best evaluation (Table 1's number is the mean of these maxima), and the group's
    mean curve in bold (whose own maximum is lower whenever the seeds peak at different times)."""
    fig, axes = plt.subplots(1, len(panels), figsize=(PANEL_SIZE[0] * len(panels), PANEL_SIZE[1]), squeeze=False,
                             FigureClass=ReproducibleFigure)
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
        _legend_below(ax, fontsize=7)
    _finish_panels(fig, title)
    return fig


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
