"""What ``notebooks/06_lap_pal`` shows, one call per cell: its figures, and the tables and sentences it
writes from the live runs and the committed ``lap`` experiment (or its MuJoCo twin ``lap_mujoco``).

Every sentence is written from the runs it is given, so that it stays true on either simulator and
when the runs change. The statistics come from :mod:`ddpg_lib.experiments.stats`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import matplotlib.pyplot as plt
import numpy as np

from ddpg_lib.experiments.aggregate import p_text, scores
from ddpg_lib.experiments.cells import find_cell, group_runs, markdown_table
from ddpg_lib.experiments.grids import Experiment
from ddpg_lib.experiments.naming import ALGO_LABELS, short_env
from ddpg_lib.experiments.reporting import behaviour_rows
from ddpg_lib.experiments.stats import probability_of_improvement, welch_p_value
from ddpg_lib.run.results import RunResult

TRAP_RETURN = 100.0
"""A pendulum run whose evaluations never exceed this stayed in lesson 3's saturation trap (the
definition of ``ddpg_lib.experiments.crosssim``)."""
ALGOS = ("ddpg", "ddpg_per", "ddpg_lap", "ddpg_pal")
SEEDS = (0, 1, 2)


def plot_expected_gradients(schemes: Sequence[str], gradient: Callable[[float, str], float], grid: np.ndarray,
                            mean: float) -> plt.Figure:
    """Each scheme's expected gradient ``gradient(q, scheme)`` over the estimates ``grid``, with the mean
    of the targets marked: where a curve crosses zero, that scheme's gradient descent settles."""
    fig, ax = plt.subplots(figsize=(7.5, 3.6))
    for scheme in schemes:
        ax.plot(grid, [gradient(q, scheme) for q in grid], label=scheme,
                ls="--" if scheme == "PAL" else "-", lw=2.5 if scheme == "LAP" else 1.5)
    ax.axhline(0, color="black", lw=0.6)
    ax.axvline(mean, color="grey", ls=":", label="mean of the targets")
    ax.set(xlabel="estimate q", ylabel="expected gradient d/dq", title="Where each scheme's gradient vanishes")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def plot_sampled_gradients(td: np.ndarray, exact: np.ndarray, estimates: Mapping[str, np.ndarray],
                           draws: int) -> plt.Figure:
    """The exact expected gradient per TD error beside each sampling scheme's average over ``draws``
    minibatches."""
    fig, ax = plt.subplots(figsize=(7.5, 3.4))
    order = np.argsort(td)
    ax.plot(td[order], exact[order], color="black", lw=2, label="exact: P(i) dH/dδ_i")
    for name, estimate in estimates.items():
        ax.plot(td[order], estimate[order], ".", ms=4, alpha=0.7, label=f"{name}, mean of {draws} batches")
    ax.set(xlabel="TD error δ_i", ylabel="expected gradient w.r.t. δ_i")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def plot_live_runs(live: Mapping[str, RunResult]) -> plt.Figure:
    """Evaluation returns and training episode lengths of the live runs (``{algo: run}``), labelled
    DDPG + LAP, DDPG + PAL, ..."""
    fig, axes = plt.subplots(1, 2, figsize=(12, 3.4))
    for algo, run in live.items():
        axes[0].plot(run.eval_steps, run.eval_means, marker="o", ms=3, label=ALGO_LABELS[algo])
        axes[1].plot(run.log["step"], run.log["episode_length_mean"], label=ALGO_LABELS[algo])
    axes[0].axhline(TRAP_RETURN, color="grey", ls=":", lw=1, label=f"trap line ({TRAP_RETURN:.0f})")
    axes[0].set(xlabel="environment steps", ylabel="evaluation mean return")
    axes[1].set(xlabel="environment steps", ylabel="training episode length", yscale="log")
    for ax in axes:
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def live_reading(live: Mapping[str, RunResult], experiment: Experiment, runs: Sequence[RunResult]) -> str:
    """Markdown, one bullet per live run: whether it left the trap, its last training episodes' length,
    and what the committed full-length run of the same cell and seed did — with a note where that run
    repeats the live one's evaluations exactly (the live run is its beginning)."""
    lines = []
    for algo, run in live.items():
        label, steps = ALGO_LABELS[algo], int(run.config["total_steps"])
        length = run.log["episode_length_mean"][-1] if run.log["episode_length_mean"] else float("nan")
        state = "left the trap" if run.best > TRAP_RETURN else "is still in the trap"
        text = (f"- **{label}**, live ({steps:,} steps): best {run.best:.0f}, last training episodes "
                f"{length:.0f} steps long: it {state} (no evaluation above {TRAP_RETURN:.0f} means trapped).")
        same = [r for r in find_cell(experiment, runs, run.config["env_id"], algo) if r.seed == run.seed]
        if same:
            full = same[0]
            k = len(run.eval_steps)
            repeats = full.eval_steps[:k] == run.eval_steps and np.array_equal(full.eval_returns[:k], run.eval_returns)
            first = next((s for s, m in zip(full.eval_steps, full.eval_means) if m > TRAP_RETURN), None)
            text += (f" The committed {full.config['total_steps']:,}-step run of seed {run.seed} "
                     + (f"repeats these {k} evaluations exactly and goes on: " if repeats else "(same settings): ")
                     + (f"its first evaluation above {TRAP_RETURN:.0f} comes at step {first:,}" if first is not None
                        else f"it never evaluates above {TRAP_RETURN:.0f}")
                     + f", and its best is {full.best:.0f} (step {full.eval_steps[full.best_index]:,}).")
        lines.append(text)
    return "\n".join(lines)


def lap_cells(experiment: Experiment, runs: Sequence[RunResult], task_env: str,
              seeds: Sequence[int] | None = SEEDS) -> dict[str, list[RunResult]]:
    """``{"DDPG": runs, "DDPG + PER": runs, "DDPG + LAP": ..., "DDPG + PAL": ...}`` on ``task_env``,
    only ``seeds`` where given (None: every committed seed)."""
    return {ALGO_LABELS[algo]: [r for r in find_cell(experiment, runs, task_env, algo)
                                if seeds is None or r.seed in seeds] for algo in ALGOS}


def lap_panels(experiment: Experiment, runs: Sequence[RunResult],
               seeds: Sequence[int] = SEEDS) -> dict[str, dict[str, list[RunResult]]]:
    """Panels for :func:`ddpg_lib.experiments.plotting.plot_seeds`: ``{task: {algorithm: runs}}`` on ``seeds``."""
    panels: dict[str, dict[str, list[RunResult]]] = {}
    for template, members in group_runs(experiment, [r for r in runs if r.seed in seeds]):
        if members:
            panels.setdefault(short_env(template.env_id), {})[ALGO_LABELS[template.algo]] = members
    return panels


def _values(runs: Sequence[RunResult], metric: str) -> str:
    return ", ".join(f"{v:.0f}" for v in scores(runs, metric))


def _versus(base: np.ndarray, mine: np.ndarray) -> tuple[str, str]:
    """Welch's p and P(this > DDPG), as text."""
    return p_text(welch_p_value(base, mine)), f"{probability_of_improvement(base, mine):.2f}"


def seed_table(cells: Mapping[str, Sequence[RunResult]]) -> str:
    """Markdown, one row per algorithm: each seed's best and final evaluation with their means, and against
    the first cell (DDPG) Welch's p and P(this > DDPG), for the best and the final evaluation."""
    (base_label, base), *_ = cells.items()
    rows = []
    for label, members in cells.items():
        if not members:
            continue
        row = {"algorithm": label, "seeds": ", ".join(str(r.seed) for r in members)}
        for metric in ("best", "final"):
            row[f"{metric} (each seed)"] = _values(members, metric)
            row[f"{metric} mean"] = f"{scores(members, metric).mean():.0f}"
        for metric in ("best", "final"):
            p, above = ("-", "-") if label == base_label or not base else _versus(scores(base, metric),
                                                                                  scores(members, metric))
            row[f"{metric}: Welch p, P(> {base_label})"] = f"{p}, {above}"
        rows.append(row)
    return markdown_table(rows)


def seed_tables(experiment: Experiment, runs: Sequence[RunResult], seeds: Sequence[int] = SEEDS) -> str:
    """Markdown: :func:`seed_table` for each task of ``experiment``, under the task's name."""
    return "\n".join(f"**{short_env(env_id)}**, seeds {', '.join(map(str, seeds))}:\n\n"
                     f"{seed_table(lap_cells(experiment, runs, env_id, seeds))}" for env_id in experiment.envs)


def _against(cells: Mapping[str, Sequence[RunResult]], label: str, metric: str) -> str:
    """``DDPG + LAP 885 (seeds 890, 880, 885) against DDPG 162 (...), Welch's p = 0.001``."""
    base_label = next(iter(cells))
    base, mine = scores(cells[base_label], metric), scores(cells[label], metric)
    return (f"{label} {mine.mean():.0f} ({_values(cells[label], metric)}) against {base_label} {base.mean():.0f} "
            f"({_values(cells[base_label], metric)}), Welch's p {_p_phrase(welch_p_value(base, mine))}")


def _p_phrase(p: float) -> str:
    """``= 0.026`` or ``< 0.001``."""
    text = p_text(p)
    return text if text.startswith(("<", "undefined")) else f"= {text}"


def _direction(cells: Mapping[str, Sequence[RunResult]], label: str, metric: str) -> str:
    """How ``label``'s mean compares with the first cell's (DDPG's), in words: ``does worse than`` or
    ``does better than`` at Welch's p < 0.05, ``ties with`` for equal means, else ``is lower than, but not clearly
    different from,`` (or higher)."""
    base_label = next(iter(cells))
    base, mine = scores(cells[base_label], metric), scores(cells[label], metric)
    p = welch_p_value(base, mine)
    lower = mine.mean() < base.mean()
    if np.isclose(mine.mean(), base.mean()):
        return "ties with"
    if p == p and p < 0.05:
        return "does worse than" if lower else "does better than"
    return f"is {'lower' if lower else 'higher'} than, but not clearly different from,"


def what_the_runs_say(experiment: Experiment, runs: Sequence[RunResult]) -> str:
    """Markdown bullets from the committed runs: on the pendulum how each algorithm's maxima compare
    with DDPG's and how many seeds leave the trap or reach 1000; on Hopper the maxima, the final
    evaluations on seeds 0-2 and over every committed seed, and what the best policies do."""
    pendulum, hopper = experiment.envs
    lines = []
    cells = lap_cells(experiment, runs, pendulum)
    if all(cells.values()):
        verdicts = "; ".join(f"{label} {_direction(cells, label, 'best')} DDPG: {_against(cells, label, 'best')}"
                             for label in list(cells)[1:])
        counts = ", ".join(f"{label} {sum(r.best > TRAP_RETURN for r in members)} and "
                           f"{sum(r.best >= 1000 for r in members)}" for label, members in cells.items())
        lines.append(f"- **{short_env(pendulum)}, best evaluation (seeds 0–2).** {verdicts}. Seeds leaving the "
                     f"trap (an evaluation above {TRAP_RETURN:.0f}) and reaching 1000, of {len(cells['DDPG'])}: "
                     f"{counts}.")
    cells = lap_cells(experiment, runs, hopper)
    if all(cells.values()):
        maxima = "; ".join(f"{label} {_direction(cells, label, 'best')} DDPG" for label in list(cells)[1:])
        finals = "; ".join(f"{label} {_direction(cells, label, 'final')} DDPG: {_against(cells, label, 'final')}"
                           for label in list(cells)[1:])
        lines.append(f"- **{short_env(hopper)}, best evaluation (seeds 0–2)**: {maxima}. **Final evaluation** "
                     f"(the policy a run ends with): {finals}.")
        every = lap_cells(experiment, runs, hopper, seeds=None)
        if any(len(every[label]) > len(cells[label]) for label in cells):
            clear = [_direction(c, "DDPG + LAP", "final").startswith("does") for c in (cells, every)]
            change = {(True, False): " With every seed the gap shrinks and is no longer clear.",
                      (False, True): " With every seed the gap becomes clear."}.get(tuple(clear), "")
            lines.append("- **" + short_env(hopper) + ", final evaluation over every committed seed**: "
                         + "; ".join(f"{label} {scores(members, 'final').mean():.0f} ({len(members)} seeds)"
                                     for label, members in every.items())
                         + f". {_against(every, 'DDPG + LAP', 'final')}.{change}")
    return "\n".join(lines) or "Not every algorithm has committed runs yet."


def behaviour_table(experiment: Experiment, runs: Sequence[RunResult]) -> str:
    """Markdown: what the best policy of each committed Hopper run of ``experiment`` does (runs with the
    measurements), with its length and forward distance."""
    hopper = experiment.envs[-1]
    cell_runs = {id(r) for algo in ALGOS for r in find_cell(experiment, runs, hopper, algo)}
    rows = [{"algorithm": ALGO_LABELS[str(row["algo"])], **{k: row[k] for k in ("seed", "best", "behaviour", "length",
                                                                                 "forward (m)")}}
            for run, row in _rows_by_run(runs) if id(run) in cell_runs]
    return markdown_table(rows)


def _rows_by_run(runs: Sequence[RunResult]) -> list[tuple[RunResult, dict]]:
    """Each run with the measurements, beside its row of :func:`behaviour_rows`."""
    out = []
    for run in runs:
        rows = behaviour_rows([run])
        if rows:
            out.append((run, rows[0]))
    return sorted(out, key=lambda pair: (pair[1]["algo"], pair[1]["seed"]))
