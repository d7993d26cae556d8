"""What lessons 2 and 3 (DDPG on the pendulum, adding PER) measure, draw and write from their runs.

Introduced in ``notebooks/02_ddpg_pendulum`` and ``notebooks/03_adding_per``. Every figure and every
generated sentence of those two lessons is one call here, so that a lesson cell reads as one line of
intent and every number in a lesson's text is printed from the runs it describes (live or committed,
on whichever simulator the lesson runs). Nothing here trains, except through the callback
:class:`TrapProbe` that a lesson hands to :func:`ddpg_lib.train`.

Two words recur. A pendulum run is *trapped* while its evaluations stay below ``TRAP_EXIT`` (100, a
tenth of the perfect 1000): the pole falls within a few dozen steps; it *leaves the trap* at its first
evaluation at or above that. It is *perfect* at 1000 (every evaluation episode balanced to the limit).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
import torch
from scipy import stats as scipy_stats

from ddpg_lib.experiments.cells import group_runs
from ddpg_lib.experiments.grids import Experiment
from ddpg_lib.experiments.stats import probability_of_improvement, welch_p_value
from ddpg_lib.run.config import PRESETS, TrainConfig
from ddpg_lib.run.results import RunResult

TRAP_EXIT = 100.0  # an evaluation at or above this leaves the trap
PERFECT = 1000.0  # the pendulum's largest return: 1000 steps at a reward of 1
PINNED = 0.95  # |mean mu(s)| above this: the actor pushes the same way, at a bound, in (nearly) every state
RunsByLabel = Mapping[str, Sequence[RunResult]]


# -- small formatting helpers ------------------------------------------------------------------------

def _values(values: Sequence[float], digits: int = 0) -> str:
    """``1000, 583, 32``: numbers rounded to ``digits``, comma-separated."""
    return ", ".join(f"{v:.{digits}f}" for v in values)


def _steps(steps: Sequence[int]) -> str:
    return ", ".join(f"{s:,}" for s in steps)


def _minutes(seconds: Sequence[float]) -> str:
    """``7.5`` or ``7.5–8.5`` minutes, from seconds."""
    lo, hi = min(seconds) / 60, max(seconds) / 60
    return f"{lo:.1f}" if round(lo, 1) == round(hi, 1) else f"{lo:.1f}–{hi:.1f}"


def protocol_line(config: TrainConfig) -> str:
    """The protocol numbers a lesson's text uses, as this run's config has them."""
    return (f"gamma = {config.gamma}, tau = {config.tau}, batch {config.batch_size}, noise std {config.noise_std}, "
            f"critic weight decay {config.critic_weight_decay}; {config.total_steps:,} steps, the first "
            f"{config.warmup_steps:,} uniformly random; evaluation every {config.eval_every:,} steps "
            f"({config.eval_episodes} noiseless episodes); 1 / (1 - gamma) = {1 / (1 - config.gamma):.0f}")


def wall_time_line(runs: Sequence[RunResult], what: str = "each run") -> str:
    """How long ``runs`` took, from their run files' ``wall_time``."""
    if not runs:
        return "No committed runs to time."
    return (f"{what} took {_minutes([r.wall_time for r in runs])} minutes of wall time "
            f"({len(runs)} runs of {runs[0].config['total_steps']:,} steps, as their run files record).")


# -- lesson 2: DDPG's committed runs ------------------------------------------------------------------

def seed_lines(runs: Sequence[RunResult]) -> str:
    """One Markdown line per seed: its best evaluation, when it first reached 1000, its last one."""
    lines = []
    for r in runs:
        first = r.first_step_reaching(PERFECT)
        reached = f"first 1000 at step {first:,}" if first is not None else "never 1000"
        lines.append(f"- seed {r.seed}: best {r.best:.0f} ({reached}), final {r.final:.0f}")
    return "\n".join(lines) if lines else "No committed runs of this cell yet."


def plot_training_logs(runs: Sequence[RunResult], gamma: float = 0.99,
                       keys: Sequence[str] = ("mean_q", "critic_loss", "episode_length_mean")) -> plt.Figure:
    """One panel per logged quantity (per 1,000 steps), one curve per seed; the mean-Q panel has the
    largest value a policy can have on the pendulum, 1 / (1 - gamma) at a reward of at most 1 per step."""
    titles = {"mean_q": "mean Q(s, a) of the sampled batches", "critic_loss": "critic loss",
              "episode_length_mean": "training episode length"}
    fig, axes = plt.subplots(1, len(keys), figsize=(4.7 * len(keys), 3.4), squeeze=False)
    for ax, key in zip(axes[0], keys):
        for r in runs:
            ax.plot(r.log["step"], r.log[key], lw=1.2, label=f"seed {r.seed}")
        ax.set(xlabel="environment steps", title=titles.get(key, key))
        ax.grid(alpha=0.3)
    if "mean_q" in keys:
        axes[0][list(keys).index("mean_q")].axhline(1 / (1 - gamma), color="grey", ls=":",
                                                    label=f"1 / (1 - γ) = {1 / (1 - gamma):.0f}")
    for ax in axes[0]:
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def logged_at(run: RunResult, key: str, step: int) -> float:
    """The logged value of ``key`` in the log interval that ends at ``step`` (rounded up to the log grid)."""
    steps = np.asarray(run.log["step"])
    return float(run.log[key][min(int(np.searchsorted(steps, step)), steps.size - 1)])


def fall_lines(runs: Sequence[RunResult], low: float = 500.0) -> str:
    """For each seed that reached 1000 and later evaluated below ``low`` for good: when, with the
    critic's mean Q and loss at those steps and at the end. A first line counts such seeds."""
    lines = []
    for r in runs:
        perfect = [s for s, m in zip(r.eval_steps, r.eval_means) if m >= PERFECT]
        after = [s for s, m in zip(r.eval_steps, r.eval_means) if perfect and s > perfect[-1] and m < low]
        if not after or max(r.eval_means[r.eval_steps.index(after[0]):]) >= low:
            continue
        first, last, fall = perfect[0], perfect[-1], after[0]
        lines.append(f"- seed {r.seed}: 1000 from step {first:,} (mean Q {logged_at(r, 'mean_q', first):.0f}, "
                     f"critic loss {logged_at(r, 'critic_loss', first):.1f}), for the last time at step {last:,}; "
                     f"below {low:.0f} from step {fall:,} on (mean Q {logged_at(r, 'mean_q', fall):.0f}, critic loss "
                     f"{logged_at(r, 'critic_loss', fall):.1f}); at the end mean Q {r.log['mean_q'][-1]:.0f}, "
                     f"critic loss {r.log['critic_loss'][-1]:.1f}, training episodes "
                     f"{r.log['episode_length_mean'][-1]:.0f} steps long.")
    reached = sum(r.best >= PERFECT for r in runs)
    head = (f"{reached} of {len(runs)} seeds reached 1000; {len(lines)} of them later fell below {low:.0f} "
            f"and stayed there to the end{':' if lines else '.'}")
    return "\n".join([head, *lines])


def overestimation_line(runs: Sequence[RunResult], gamma: float = 0.99, max_reward: float = 1.0) -> str:
    """Whether any seed's logged mean Q went above the largest possible value, max_reward / (1 - gamma)."""
    bound = max_reward / (1 - gamma)
    peaks = [(r.seed, float(np.nanmax(r.log["mean_q"])), int(r.log["step"][int(np.nanargmax(r.log["mean_q"]))]))
             for r in runs]
    over = [(seed, q, step) for seed, q, step in peaks if q > bound]
    text = (f"No policy can be worth more than {max_reward:g} / (1 - γ) = {bound:.0f} here (a reward of at most "
            f"{max_reward:g} per step, for ever). The highest mean Q each seed logged: "
            + "; ".join(f"seed {seed} {q:.1f} (step {step:,})" for seed, q, step in peaks) + ". ")
    if over:
        names = " and ".join(f"seed {seed}" for seed, _, _ in over)
        text += (f"{names[0].upper()}{names[1:]} went above the bound: the critic's average estimate exceeded what "
                 "any policy can earn. That is overestimation, DDPG's best-known failure. ")
    else:
        text += "No seed went above the bound. "
    return text + _final_yardstick(runs, gamma, max_reward)


def _final_yardstick(runs: Sequence[RunResult], gamma: float, max_reward: float) -> str:
    """Each seed's last mean Q beside the value of an episode as long as its last training episodes."""
    parts = []
    for r in runs:
        length = r.log["episode_length_mean"][-1]
        if np.isfinite(length):
            worth = max_reward * (1 - gamma ** length) / (1 - gamma)
            parts.append(f"seed {r.seed}: episodes of {length:.0f} steps, worth {worth:.0f} from their first state; "
                         f"mean Q {r.log['mean_q'][-1]:.0f}")
    if not parts:
        return ""
    return ("A rougher yardstick, not a proof (the batches hold states from the whole run, and training episodes "
            "carry exploration noise), at the end of each run: " + "; ".join(parts) + ".")


def one_at_a_time_report(experiment: Experiment, runs: Sequence[RunResult], threshold: float, goal: str) -> str:
    """The one-at-a-time grid's table and verdict (:func:`detail_verdict`); or, where its runs are not all
    committed yet, a line that says how many are and which command makes the rest."""
    expected = len(experiment.configs())
    found = sum(len(members) for _, members in group_runs(experiment, runs))
    command = f"python -m ddpg_lib reproduce {experiment.name.removesuffix('_mujoco')}" + (
        " --simulator mujoco" if experiment.name.endswith("_mujoco") else "")
    if found < expected:
        return (f"**Not there yet:** {found} of the {expected} runs of `{experiment.name}` are committed "
                f"(`{command}` makes them). Until they are, this lesson says nothing about which detail does it.")
    grid = one_at_a_time(experiment, runs)
    return one_at_a_time_table(grid, threshold) + "\n\n" + detail_verdict(grid, threshold, goal)


# -- the one-at-a-time grids (td3repo_onebyone, td3repo_onebyone_ddpg) -----------------------------------

@dataclass(frozen=True)
class DetailEffect:
    """One detail of a preset: the best evaluations (one per seed) with it switched on alone from the
    defaults, and with it switched off alone from the full preset."""

    field: str
    value: Any
    alone: tuple[float, ...]
    without: tuple[float, ...]


@dataclass(frozen=True)
class OneAtATime:
    """The cells of a one-at-a-time grid (``ddpg_lib.experiments.grids._one_at_a_time``)."""

    defaults: tuple[float, ...]
    preset: tuple[float, ...]
    details: tuple[DetailEffect, ...]
    seeds: tuple[int, ...]
    identical_to_defaults: tuple[str, ...]
    """Details whose runs alone equal the defaults' evaluation for evaluation (they change nothing here)."""

    @property
    def complete(self) -> bool:
        n = len(self.defaults)
        return n > 0 and len(self.preset) == n and all(len(d.alone) == len(d.without) == n for d in self.details)


def one_at_a_time(experiment: Experiment, runs: Sequence[RunResult], preset: str = "td3-repo") -> OneAtATime:
    """Read ``experiment``'s grid (one task, one algorithm) from ``runs``: defaults, each detail of
    ``preset`` on alone, the full preset, and the preset with each detail off."""
    values = PRESETS[preset]
    cells: dict[tuple, list[RunResult]] = {}
    for template, members in group_runs(experiment, runs):
        changed = tuple(sorted(k for k in values if getattr(template, k) != getattr(TrainConfig(), k)))
        cells[changed] = members
    everything = tuple(sorted(values))
    defaults = cells.get((), [])
    details, identical = [], []
    for name in (k for k in values if k != "eval_repeat_starts"):
        alone = cells.get((name,), [])
        without = cells.get(tuple(k for k in everything if k != name), [])
        details.append(DetailEffect(name, values[name], tuple(r.best for r in alone), tuple(r.best for r in without)))
        if alone and len(alone) == len(defaults) and all(
                np.array_equal(a.eval_returns, d.eval_returns) for a, d in zip(alone, defaults)):
            identical.append(name)
    return OneAtATime(tuple(r.best for r in defaults), tuple(r.best for r in cells.get(everything, [])),
                      tuple(details), tuple(r.seed for r in defaults), tuple(identical))


def _count(values: Sequence[float], threshold: float) -> int:
    return sum(v >= threshold for v in values)


def one_at_a_time_table(grid: OneAtATime, threshold: float) -> str:
    """A Markdown table: each cell's best evaluation per seed and how many seeds reached ``threshold``."""
    seeds = ", ".join(str(s) for s in grid.seeds)
    rows = [f"| setting | best evaluation, seeds {seeds} | seeds at ≥ {threshold:.0f} |", "|---|---|---|",
            f"| defaults | {_values(grid.defaults)} | {_count(grid.defaults, threshold)} of {len(grid.defaults)} |"]
    rows += [f"| {d.field}={d.value} alone | {_values(d.alone)} | {_count(d.alone, threshold)} of {len(d.alone)} |"
             for d in grid.details if d.alone]
    if grid.preset:
        rows.append(f"| the whole preset | {_values(grid.preset)} | {_count(grid.preset, threshold)} of "
                    f"{len(grid.preset)} |")
    rows += [f"| the preset without {d.field} | {_values(d.without)} | {_count(d.without, threshold)} of "
             f"{len(d.without)} |" for d in grid.details if d.without]
    return "\n".join(rows)


def detail_verdict(grid: OneAtATime, threshold: float, goal: str) -> str:
    """Which details move the count of seeds that reach ``threshold`` (``goal`` names that, e.g.
    ``reach 1000``), judged both ways: switched on alone from the defaults, and off alone from the preset."""
    if not grid.complete:
        return "The grid is incomplete: no verdict until every cell has all its seeds."
    n, base, full = len(grid.defaults), _count(grid.defaults, threshold), _count(grid.preset, threshold)
    head = f"With the defaults {base} of {n} seeds {goal}, with the whole preset {full} of {n}. "
    parts = [p for p in (_effect(d, threshold, n, base, full) for d in grid.details) if p]
    if not parts:
        parts = [f"no single detail moves the count either way: the preset's effect comes from its details "
                 f"together, or from none of them reliably on {n} seeds"]
    plural = len(grid.identical_to_defaults) > 1
    same = (f" {', '.join(grid.identical_to_defaults)} {'change' if plural else 'changes'} nothing for this "
            f"algorithm: {'their' if plural else 'its'} runs alone equal the defaults' evaluation for evaluation."
            if grid.identical_to_defaults else "")
    return head + "; ".join(parts) + "." + same


def _effect(d: DetailEffect, threshold: float, n: int, base: int, full: int) -> str | None:
    """What one detail does to the count: both ways (on alone from the defaults, off alone from the
    preset), one way only, or nothing (None)."""
    alone, without = _count(d.alone, threshold), _count(d.without, threshold)
    counts = f"alone {alone} of {n} (defaults {base}), the preset without it {without} of {n} (whole preset {full})"
    if alone < base and without > full:
        return f"**{d.field}={d.value}** costs it both ways: {counts}"
    if alone > base and without < full:
        return f"**{d.field}={d.value}** helps both ways: {counts}"
    if alone != base or without != full:
        return f"{d.field}={d.value} moves it one way only: {counts}"
    return None


# -- lesson 3: the live runs and their probe ------------------------------------------------------------

@dataclass
class TrapProbe:
    """A training callback, ``train(config, callback=probe)``, that measures every ``every`` steps from
    ``warmup`` on, over the ``recent`` newest states s of the buffer (actions in the actor's units):

    * ``abs_mu``: mean_s |mu(s)|, near 1 when the tanh is saturated, at either bound;
    * ``one_sided``: |mean_s mu(s)|, near 1 only when the actor pushes the same way in every state
      (pinned at one bound). Bang-bang control, which can balance, has ``abs_mu`` near 1 and
      ``one_sided`` well below it: it switches between the bounds with the pole's lean;
    * with a prioritized buffer, the terminal transitions' share of the priority mass,
      sum_terminal q_i / sum_i q_i (``terminal_share``), and of the transitions (``terminal_fraction``);

    and keeps copies of the buffer's priorities, terminal flags and observations at ``snapshot_steps``.
    """

    warmup: int
    every: int
    snapshot_steps: tuple[int, ...] = ()
    recent: int = 1_000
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
        recent = torch.as_tensor(buffer.obs[max(0, n - self.recent):n])
        with torch.no_grad():
            mu = agent.actor(recent)
        self.step.append(step)
        self.abs_mu.append(mu.abs().mean().item())
        self.one_sided.append(mu.mean(dim=0).abs().mean().item())
        if hasattr(buffer, "priorities"):
            p, terminal = buffer.priorities(), buffer.terminated[:n] == 1.0
            self.terminal_share.append(float(p[terminal].sum() / p.sum()))
            self.terminal_fraction.append(float(terminal.mean()))
            if step in self.snapshot_steps:
                self.snapshots[step] = dict(priority=p.copy(), terminated=buffer.terminated[:n].copy(),
                                            obs=buffer.obs[:n].copy())

    def pinned_share(self) -> float:
        """Fraction of the probes at which the actor was pinned at one bound (``one_sided`` > PINNED)."""
        return float(np.mean(np.asarray(self.one_sided) > PINNED)) if self.one_sided else float("nan")

    def saturated_share(self) -> float:
        """Fraction of the probes at which the tanh was saturated at either bound (``abs_mu`` > PINNED)."""
        return float(np.mean(np.asarray(self.abs_mu) > PINNED)) if self.abs_mu else float("nan")

    def last_pinned_step(self) -> int | None:
        """The last probed step at which the actor was pinned, or None."""
        pinned = [s for s, v in zip(self.step, self.one_sided) if v > PINNED]
        return pinned[-1] if pinned else None


def snapshot_steps(warmup: int, total: int, every: int) -> tuple[int, ...]:
    """Three probe steps at which to copy the buffer: just after the warm-up, halfway, the end."""
    return (warmup + every, (warmup + total) // 2 // every * every, total)


def plot_live(live: Mapping[str, RunResult], probes: Mapping[str, TrapProbe]) -> plt.Figure:
    """Five panels over the live runs: evaluation return, training episode length, the batches' mean Q,
    the actor (mean |mu| solid, |mean mu| dashed) and the terminal transitions' share (mass solid,
    count dotted)."""
    fig, axes = plt.subplots(1, 5, figsize=(20, 3.6))
    for k, (label, run) in enumerate(live.items()):
        colour, probe = f"C{k}", probes[label]
        axes[0].plot(run.eval_steps, run.eval_means, marker="o", ms=3, color=colour, label=label)
        axes[1].plot(run.log["step"], run.log["episode_length_mean"], color=colour, label=label)
        axes[2].plot(run.log["step"], run.log["mean_q"], color=colour, label=label)
        axes[3].plot(probe.step, probe.abs_mu, color=colour, label=f"{label}: mean |μ|")
        axes[3].plot(probe.step, probe.one_sided, color=colour, ls="--", label=f"{label}: |mean μ|")
        if probe.terminal_share:
            axes[4].plot(probe.step, probe.terminal_share, color=colour, label=f"{label}: mass")
            axes[4].plot(probe.step, probe.terminal_fraction, color=colour, ls=":", label=f"{label}: count")
    titles = ["evaluation return", "training episode length", "mean Q(s, a) of the batches",
              "actor on the newest states", "terminal transitions' share"]
    for ax, title in zip(axes, titles):
        ax.set(title=title, xlabel="environment steps")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    axes[1].set_yscale("log")
    fig.tight_layout()
    return fig


def trap_exit(run: RunResult) -> str:
    """``left the trap at step 28,000`` or ``stayed trapped``; with where its best evaluation came from."""
    first = run.first_step_reaching(TRAP_EXIT)
    warmup = int(run.config.get("warmup_steps", 0))
    best_step = run.eval_steps[run.best_index]
    where = " (during the random warm-up: the untrained actor)" if best_step <= warmup else ""
    left = f"left the trap at step {first:,}" if first is not None else "stayed trapped"
    return f"{left}; best evaluation {run.best:.0f} at step {best_step:,}{where}"


def live_lines(live: Mapping[str, RunResult], probes: Mapping[str, TrapProbe]) -> str:
    """One Markdown line per live run: trap, episode lengths, the actor at its bounds, terminal shares."""
    lines = []
    for label, run in live.items():
        probe = probes[label]
        warmup = int(run.config["warmup_steps"])
        lengths = [v for s, v in zip(run.log["step"], run.log["episode_length_mean"]) if s > warmup and np.isfinite(v)]
        span = f"{min(lengths):.0f}–{max(lengths):.0f}" if lengths else "no finished"
        last = probe.last_pinned_step()
        pinned = (f"pinned at one bound at {probe.pinned_share():.0%} of the probes"
                  + (f", the last time at step {last:,}" if last is not None else ""))
        line = (f"- **{label}**: {trap_exit(run)}, final {run.final:.0f}; training episodes {span} steps long "
                f"after the warm-up (1,000-step means); actor saturated (mean |μ| > {PINNED}) at "
                f"{probe.saturated_share():.0%} of the probes, {pinned}")
        if probe.terminal_share:
            line += (f"; terminal transitions, mean over the probes: {np.mean(probe.terminal_fraction):.1%} of the "
                     f"buffer, {np.mean(probe.terminal_share):.1%} of the priority mass")
        lines.append(line + ".")
    return "\n".join(lines)


def continuation_line(label: str, live_run: RunResult, committed: Sequence[RunResult]) -> str:
    """Whether the committed run of the live run's seed is the live run continued (the same
    evaluations up to the live budget), and what it did after that budget."""
    same_seed = [r for r in committed if r.seed == live_run.seed]
    if not same_seed:
        return f"No committed run of seed {live_run.seed} to continue the live {label} run."
    full = same_seed[0]
    k = len(live_run.eval_steps)
    ignored = {"total_steps", "checkpoint_every", "torch_threads", "device"}
    differ = sorted(name for name, value in live_run.config.items()
                    if name not in ignored and full.config.get(name) != value)
    if differ:
        return (f"The live {label} run's settings differ from the committed run's ({', '.join(differ)}), so the "
                "committed run is not its continuation.")
    if not (full.eval_steps[:k] == live_run.eval_steps and np.allclose(full.eval_means[:k], live_run.eval_means)):
        return (f"The committed {label} run of seed {live_run.seed} has the same settings but differs from the "
                "live one within the live budget (another machine or library version), so it is not its "
                "continuation.")
    end = live_run.eval_steps[-1]
    later = [(s, m) for s, m in zip(full.eval_steps[k:], full.eval_means[k:]) if m >= TRAP_EXIT]
    after = (f"it first evaluates at or above {TRAP_EXIT:.0f} at step {later[0][0]:,} ({later[0][1]:.0f})"
             if later else f"it never evaluates at or above {TRAP_EXIT:.0f} in {full.config['total_steps']:,} steps")
    return (f"The committed {full.config['total_steps']:,}-step {label} run of seed {live_run.seed} is this live run "
            f"continued (the same {k} evaluations up to step {end:,}); after step {end:,} {after}.")


def plot_priority_snapshots(snapshots: Mapping[int, Mapping[str, np.ndarray]], top: float = 0.01) -> plt.Figure:
    """A histogram of log10 of the stored priorities p^alpha at each snapshot, titled with the share of
    the mass that the ``top`` fraction of transitions hold."""
    fig, axes = plt.subplots(1, len(snapshots), figsize=(4.4 * len(snapshots), 3.3), sharey=True, squeeze=False)
    for ax, (step, snap) in zip(axes[0], snapshots.items()):
        p = snap["priority"]
        largest = np.sort(p)[::-1][: max(1, int(p.size * top))]
        ax.hist(np.log10(p), bins=60, color="tab:purple")
        ax.set(title=f"step {step:,}: top {top:.0%} hold {largest.sum() / p.sum():.0%} of the mass",
               xlabel="log10 stored priority p^α")
    axes[0][0].set_ylabel("transitions")
    fig.tight_layout()
    return fig


def top_priority_table(snap: Mapping[str, np.ndarray], lean: np.ndarray, step: int, top: float = 0.01) -> str:
    """A Markdown table: the ``top`` fraction of stored priorities against the whole buffer, at one snapshot
    (``step``): terminal fraction, mean pole lean |sin theta|, share among the newest tenth of the buffer."""
    p = snap["priority"]
    chosen = p >= np.quantile(p, 1 - top)
    newest = np.arange(p.size) >= 0.9 * p.size
    rows = [f"| buffer at step {step:,} (one snapshot) | top {top:.0%} of priority | all transitions |",
            "|---|---|---|",
            f"| terminal (the pole fell) | {snap['terminated'][chosen].mean():.3f} | {snap['terminated'].mean():.3f} |",
            f"| mean pole lean, \\|sin θ\\| | {lean[chosen].mean():.3f} | {lean.mean():.3f} |",
            f"| among the newest 10% | {newest[chosen].mean():.3f} | {newest.mean():.3f} |"]
    return "\n".join(rows)


# -- lesson 3: the committed runs, seed by seed -----------------------------------------------------------

def trap_lines(groups: RunsByLabel) -> str:
    """Per group: how many seeds leave the trap and when, how many reach 1000, each seed's maximum."""
    lines = []
    for label, members in groups.items():
        if not members:
            lines.append(f"- **{label}**: no committed runs of this cell on the simulator shown yet.")
            continue
        left = [r for r in members if r.first_step_reaching(TRAP_EXIT) is not None]
        when = f", first at steps {_steps([r.first_step_reaching(TRAP_EXIT) for r in left])}" if left else ""
        lines.append(f"- **{label}**: {len(left)} of {len(members)} seeds leave the trap (an evaluation at or above "
                     f"{TRAP_EXIT:.0f}{when}); {sum(r.best >= PERFECT for r in members)} reach 1000; by seed "
                     f"({_values([r.seed for r in members])}), best evaluations {_values([r.best for r in members])}, "
                     f"final ones {_values([r.final for r in members])}.")
    return "\n".join(lines) if lines else "No committed runs of these cells yet."


def seed_table(groups: RunsByLabel) -> str:
    """A Markdown table, one row per group and seeds in order: the step at which each seed left the trap
    (– where it did not), each seed's best and final evaluation, and how many seeds reached 1000."""
    groups = {label: members for label, members in groups.items() if members}
    if not groups:
        return "No committed runs of these cells yet."
    seeds = sorted({r.seed for members in groups.values() for r in members})
    rows = [f"| seeds {', '.join(str(s) for s in seeds)} | left the trap at step | best evaluation | "
            "final evaluation | reached 1000 |", "|---|---|---|---|---|"]
    for label, members in groups.items():
        by_seed = {r.seed: r for r in members}
        ordered = [by_seed.get(s) for s in seeds]
        left = ", ".join("–" if r is None or r.first_step_reaching(TRAP_EXIT) is None
                         else f"{r.first_step_reaching(TRAP_EXIT):,}" for r in ordered)
        best = ", ".join("–" if r is None else f"{r.best:.0f}" for r in ordered)
        final = ", ".join("–" if r is None else f"{r.final:.0f}" for r in ordered)
        rows.append(f"| {label} | {left} | {best} | {final} | {sum(r.best >= PERFECT for r in members)} of "
                    f"{len(members)} |")
    return "\n".join(rows)


def _left(runs: Sequence[RunResult]) -> int:
    return sum(r.first_step_reaching(TRAP_EXIT) is not None for r in runs)


def comparison_line(a_label: str, a: Sequence[RunResult], b_label: str, b: Sequence[RunResult]) -> str:
    """``b`` against ``a`` on the seeds' best evaluations (Welch's p, P(b > a)), and on how many seeds
    leave the trap (Fisher's exact p, with the smallest p that so few seeds allow)."""
    if not a or not b:
        return f"{b_label} against {a_label}: not both have committed runs."
    x, y = [r.best for r in a], [r.best for r in b]
    p = welch_p_value(x, y)
    welch = f"Welch p = {p:.3f}" if np.isfinite(p) else "Welch p undefined (no spread in either group)"
    left_a, left_b = _left(a), _left(b)
    fisher = scipy_stats.fisher_exact([[left_b, len(b) - left_b], [left_a, len(a) - left_a]]).pvalue
    floor = scipy_stats.fisher_exact([[len(b), 0], [0, len(a)]]).pvalue
    return (f"{b_label} against {a_label}: best evaluations {welch}, P({b_label} > {a_label}) = "
            f"{probability_of_improvement(x, y):.2f} over {len(x) * len(y)} pairs of seeds; leaving the trap "
            f"{left_b} of {len(b)} against {left_a} of {len(a)}, Fisher's exact p = {fisher:.2f} (the most "
            f"lopsided split these seed counts allow gives p = {floor:.2f}).")


def trap_evidence(uniform: Sequence[RunResult], prioritized: Sequence[RunResult], control: Sequence[RunResult]) -> str:
    """What the committed counts say about the prioritisation and the trap: uniform replay, prioritized
    replay and the alpha = 0 control (PER's buffer without the prioritisation), side by side."""
    if not (uniform and prioritized and control):
        return "Not every one of the three cells has committed runs yet: no verdict."
    counts = {name: (_left(runs), len(runs)) for name, runs in
              (("uniform replay (DDPG)", uniform), ("the α = 0 control", control), ("PER", prioritized))}
    text = "Seeds that left the trap: " + ", ".join(f"{k} {v[0]} of {v[1]}" for k, v in counts.items()) + ". "
    share = {k: v[0] / v[1] for k, v in counts.items()}
    if share["the α = 0 control"] > share["PER"]:
        return text + ("The control, which differs from PER only by the prioritisation, left it more often: on these "
                       "seeds the prioritisation goes with the trap, on too few seeds to establish it.")
    if share["the α = 0 control"] == share["PER"]:
        return text + ("The control left it no more often than PER: on these seeds the trap does not come from the "
                       "prioritisation.")
    return text + ("PER left it more often than the control: on these seeds the prioritisation does not keep runs "
                   "trapped.")


def committed_answer(title: str, groups: RunsByLabel) -> str:
    """A collapsed Markdown block (``<details>``) with what the committed runs of ``groups`` did, for an
    exercise whose answer they hold."""
    body = trap_lines(groups) if any(groups.values()) else "No committed runs of this cell on the simulator shown yet."
    return f"<details><summary>{title}</summary>\n\n{body}\n\n</details>"
