"""Lesson 3's probe, figures and tables (``notebooks/03_adding_per``): a run leaves the trap at ``TRAP_EXIT``."""

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
import torch

from ddpg_lib.experiments.cells import group_runs
from ddpg_lib.experiments.grids import Experiment
from ddpg_lib.run.config import PRESETS, TrainConfig
from ddpg_lib.run.results import RunResult

TRAP_EXIT, PERFECT = 100.0, 1000.0  # leaving the trap; the pendulum's largest return


@dataclass
class TrapProbe:
    """``train(config, callback=probe)``: every ``every`` steps from ``warmup`` on, over the 1,000 newest states s,
    ``abs_mu`` = mean_s |mu(s)| (near 1: saturated) and ``one_sided`` = |mean_s mu(s)| (near 1: pinned at one bound);
    the terminal share of the mass, sum_terminal q_i / sum_i q_i, and of the count; copies at ``snapshot_steps``."""

    warmup: int
    every: int
    snapshot_steps: tuple[int, ...] = ()
    step: list[int] = field(default_factory=list)
    abs_mu: list[float] = field(default_factory=list)
    one_sided: list[float] = field(default_factory=list)
    terminal_share: list[float] = field(default_factory=list)
    terminal_fraction: list[float] = field(default_factory=list)
    snapshots: dict[int, dict[str, np.ndarray]] = field(default_factory=dict)

    def __call__(self, step: int, agent: Any, buffer: Any) -> None:
        if step < self.warmup or step % self.every:
            return
        n = len(buffer)
        with torch.no_grad():
            mu = agent.actor(torch.as_tensor(buffer.obs[max(0, n - 1_000):n]))
        self.step.append(step)
        self.abs_mu.append(mu.abs().mean().item())
        self.one_sided.append(mu.mean(dim=0).abs().mean().item())
        if hasattr(buffer, "priorities"):
            p, terminated = buffer.priorities(), buffer.terminated[:n].copy()
            self.terminal_share.append(float(p[terminated == 1.0].sum() / p.sum()))
            self.terminal_fraction.append(float((terminated == 1.0).mean()))
            if step in self.snapshot_steps:
                self.snapshots[step] = dict(priority=p.copy(), terminated=terminated, obs=buffer.obs[:n].copy())


def plot_live(live: Mapping[str, RunResult], probes: Mapping[str, TrapProbe]) -> plt.Figure:
    """Evaluation return, the batches' mean Q, the actor (mean |mu| solid, |mean mu| dashed) and the
    terminal transitions' share (of the priority mass solid, of the transitions dotted)."""
    fig, axes = plt.subplots(1, 4, figsize=(18, 3.6))
    for k, (label, run) in enumerate(live.items()):
        c, p = f"C{k}", probes[label]
        axes[0].plot(run.eval_steps, run.eval_means, marker="o", ms=3, color=c, label=label)
        axes[1].plot(run.log["step"], run.log["mean_q"], color=c, label=label)
        axes[2].plot(p.step, p.abs_mu, color=c, label=f"{label}: mean |μ|")
        axes[2].plot(p.step, p.one_sided, color=c, ls="--", label=f"{label}: |mean μ|")
        if p.terminal_share:
            axes[3].plot(p.step, p.terminal_share, color=c, label=f"{label}: mass")
            axes[3].plot(p.step, p.terminal_fraction, color=c, ls=":", label=f"{label}: count")
    for ax, title in zip(axes, ["evaluation return", "mean Q(s, a) of the batches", "actor", "terminal share"]):
        ax.set(title=title, xlabel="environment steps")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def plot_priority_snapshots(snapshots: Mapping[int, Mapping[str, np.ndarray]], top: float = 0.01) -> plt.Figure:
    """Histograms of log10 p^alpha at each snapshot, titled with the mass share of the ``top`` fraction."""
    fig, axes = plt.subplots(1, len(snapshots), figsize=(4.4 * len(snapshots), 3.3), sharey=True, squeeze=False)
    for ax, (step, snap) in zip(axes[0], snapshots.items()):
        p = snap["priority"]
        ax.hist(np.log10(p), bins=60, color="tab:purple")
        share = np.sort(p)[::-1][: max(1, int(p.size * top))].sum() / p.sum()
        ax.set(title=f"step {step:,}: top {top:.0%} hold {share:.0%} of the mass", xlabel="log10 stored priority p^α",
               ylabel="transitions")
    fig.tight_layout()
    return fig


def seed_rows(simulator: str, groups: Mapping[str, Sequence[RunResult]]) -> list[dict[str, str]]:
    """One table row per group, seeds in order: the first step at or above ``TRAP_EXIT`` and at ``PERFECT``
    (– never), each seed's best and final evaluation and last logged ``mean_q``, the seeds at 1000."""
    def first(r: RunResult, level: float) -> str:
        return "–" if r.first_step_reaching(level) is None else f"{r.first_step_reaching(level):,}"

    return [{"simulator": simulator, "runs": label, "seeds": ", ".join(str(r.seed) for r in m),
             "first ≥ 100 at step": ", ".join(first(r, TRAP_EXIT) for r in m),
             "first 1000 at step": ", ".join(first(r, PERFECT) for r in m),
             "best": ", ".join(f"{r.best:.0f}" for r in m), "final": ", ".join(f"{r.final:.0f}" for r in m),
             "mean Q at the end": ", ".join(f"{r.log['mean_q'][-1]:.1f}" for r in m),
             "reached 1000": f"{sum(r.best >= PERFECT for r in m)} of {len(m)}" if m else "not committed yet"}
            for label, m in groups.items()]


def onebyone_groups(experiment: Experiment, runs: Sequence[RunResult]) -> dict[str, list[RunResult]]:
    """The runs of a one-at-a-time grid of the td3-repo preset, by cell, for :func:`seed_rows`."""
    values, groups = PRESETS["td3-repo"], {}
    for template, members in group_runs(experiment, runs):
        on = [k for k in values if getattr(template, k) != getattr(TrainConfig(), k)]
        off = [k for k in values if k not in on]
        label = ("defaults" if not on else "the whole preset" if not off else
                 f"{on[0]}={values[on[0]]} alone" if len(on) == 1 else f"the preset without {', '.join(off)}")
        groups[label] = members
    return groups
