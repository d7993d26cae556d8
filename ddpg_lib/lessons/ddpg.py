"""Lesson 02's helpers (``notebooks/02_ddpg_pendulum``): seed tables, the critic's logs, the one-at-a-time grid."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import matplotlib.pyplot as plt
import numpy as np

from ddpg_lib.experiments.cells import group_runs
from ddpg_lib.experiments.grids import Experiment
from ddpg_lib.experiments.statistics import seed_rows
from ddpg_lib.run.config import PRESETS, TrainConfig
from ddpg_lib.run.results import RunResult

PERFECT = 1000.0  # the pendulum's largest return: 1000 steps at a reward of 1
LOGS = {"mean_q": "mean Q(s, a) of the batches", "critic_loss": "critic loss",
        "episode_length_mean": "training episode length"}


def run_rows(runs: Mapping[str, Sequence[RunResult]], gamma: float = 0.99) -> list[dict[str, str]]:
    """One row per seed of each group (``{simulator: runs}``): its first and last evaluation at 1000, best
    and final evaluation, the peak and last logged mean Q, and the last training episodes' length L with
    the value sum_{t<L} gamma^t = (1 - gamma^L) / (1 - gamma) of such an episode from its first state."""
    rows = []
    for group, r in ((group, r) for group, members in runs.items() for r in members):
        at = [f"{s:,}" for s, m in zip(r.eval_steps, r.eval_means) if m >= PERFECT] or ["never"]
        q, length = r.log["mean_q"], r.log["episode_length_mean"][-1]
        rows.append({"": group, "seed": str(r.seed), "first 1000 at": at[0], "last 1000 at": at[-1],
                     "best": f"{r.best:.0f}", "final": f"{r.final:.0f}", "peak mean Q": f"{np.nanmax(q):.1f}",
                     "last mean Q": f"{q[-1]:.1f}", "last episodes (steps)": f"{length:.0f}",
                     "such an episode's value": f"{(1 - gamma ** length) / (1 - gamma):.0f}"})
    return rows


def plot_training_logs(panels: Mapping[str, Sequence[RunResult]], gamma: float = 0.99) -> plt.Figure:
    """A column per key of ``panels`` (a simulator's runs), a row per logged quantity (:data:`LOGS`), a curve
    per seed; the mean-Q row marks 1 / (1 - gamma), the most a policy earning <= 1 per step is worth."""
    fig, axes = plt.subplots(len(LOGS), len(panels), figsize=(6 * len(panels), 2.8 * len(LOGS)), squeeze=False,
                             sharey="row", layout="constrained")
    for col, (title, runs) in enumerate(panels.items()):
        for ax, key in zip(axes[:, col], LOGS):
            for r in runs:
                ax.plot(r.log["step"], r.log[key], lw=1.2, label=f"seed {r.seed}")
            ax.set(title=f"{title}: {LOGS[key]}", xlabel="environment steps")
            ax.grid(alpha=0.3)
        axes[0, col].axhline(1 / (1 - gamma), color="grey", ls=":", label=f"1 / (1 - γ) = {1 / (1 - gamma):.0f}")
        axes[0, col].legend(fontsize=8)
    return fig


def one_at_a_time_cells(experiment: Experiment, runs: Sequence[RunResult]) -> dict[str, list[RunResult]]:
    """The runs of a one-at-a-time grid by cell: the defaults, each detail of the td3-repo preset on alone, the
    whole preset, and the preset with each detail off (``eval_repeat_starts`` changes only the evaluation)."""
    values = PRESETS["td3-repo"]
    by_fields = {frozenset(k for k in values if getattr(template, k) != getattr(TrainConfig(), k)): members
                 for template, members in group_runs(experiment, runs)}
    details = [k for k in values if k != "eval_repeat_starts"]
    cells = {"defaults": by_fields.get(frozenset(), [])}
    cells |= {f"{k}={values[k]} alone": by_fields.get(frozenset({k}), []) for k in details}
    cells["the whole preset"] = by_fields.get(frozenset(values), [])
    cells |= {f"the preset without {k}": by_fields.get(frozenset(values) - {k}, []) for k in details}
    return cells


def reach_rows(cells: Mapping[str, Sequence[RunResult]], threshold: float = PERFECT) -> list[dict[str, str]]:
    """:func:`~ddpg_lib.experiments.statistics.seed_rows` (each seed's best evaluation) with a last column:
    how many seeds reached ``threshold``."""
    return [{**row, f"seeds at {threshold:.0f}": f"{sum(r.best >= threshold for r in m)} of {len(m)}"}
            for row, m in zip(seed_rows(cells), (m for m in cells.values() if m))]
