"""What ``notebooks/04_beta_schedules`` shows, one call per cell: the toy estimator's table and histogram,
and the committed runs of the beta schedules seed by seed, with the verdict written from them.

A run *leaves the trap* when one of its evaluations averages at least :data:`LEAVES_TRAP` and *reaches
1000* (:data:`SOLVES`) when one averages the most an episode can earn; the lesson, its exercises and
every sentence here use these two meanings only.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from ddpg_lib.core.schedules import parse_schedule
from ddpg_lib.experiments.cells import markdown_table
from ddpg_lib.run.config import TrainConfig
from ddpg_lib.run.results import RunResult

# -- the toy estimator ----------------------------------------------------------------------


Setting = tuple[float, float, float]  # (alpha, beta, staleness)


def estimates_table(bias: Mapping[Setting, float], spread: Mapping[Setting, float], stale: float) -> str:
    """One row per (alpha, beta): the bias and std of the estimates with fresh priorities (staleness 0)
    and with stale ones (staleness ``stale``), as Markdown. Keys are ``(alpha, beta, staleness)``."""
    settings = list(dict.fromkeys((a, b) for a, b, _ in bias))
    return markdown_table([{"α": f"{a:.1f}", "β": f"{b:.1f}", "bias, fresh": f"{bias[a, b, 0.0]:+.3f}",
                            "std, fresh": f"{spread[a, b, 0.0]:.3f}",
                            f"bias, stale ({stale:g})": f"{bias[a, b, stale]:+.3f}",
                            f"std, stale ({stale:g})": f"{spread[a, b, stale]:.3f}"} for a, b in settings])


def estimate_histogram(ax: Axes, estimates: np.ndarray, true_mean: float, title: str) -> None:
    """The estimates from many minibatches as a histogram, with the true mean and their own mean."""
    ax.hist(estimates, bins=60, color="tab:purple", alpha=0.8)
    ax.axvline(true_mean, color="black", lw=2, label=f"true mean {true_mean:.2f}")
    ax.axvline(estimates.mean(), color="tab:red", ls="--",
               label=f"mean estimate {estimates.mean():.2f} (std {estimates.std():.2f})")
    ax.set(xlabel="estimate of the mean TD error from one minibatch of 64", ylabel="minibatches",
           xlim=(-1.5, 2.5), title=title)
    ax.legend(fontsize=8)


# -- the committed runs, seed by seed ----------------------------------------------------------

LEAVES_TRAP = 100.0
"""A run leaves the trap when one of its evaluations averages at least this (trapped runs score about 9,
the untrained actor 20-40); the same line as lesson 03's."""
SOLVES = 1000.0
"""A run solves the pendulum when one of its evaluations averages this, the most an episode can earn."""


def leaves_trap(run: RunResult) -> bool:
    """Whether some evaluation of ``run`` averages at least :data:`LEAVES_TRAP`."""
    return run.first_step_reaching(LEAVES_TRAP) is not None


def solves(run: RunResult) -> bool:
    """Whether some evaluation of ``run`` averages :data:`SOLVES`."""
    return run.first_step_reaching(SOLVES) is not None


def best_before_learning(run: RunResult) -> bool:
    """Whether the best evaluation of ``run`` came before its first gradient step: at or before the end
    of its random warm-up (no updates run during it unless ``updates_during_warmup``), where what is
    evaluated is the untrained actor."""
    config = run.config
    if config.get("updates_during_warmup"):
        return False
    return run.eval_steps[run.best_index] <= config["warmup_steps"]


def schedule_label(spec: str) -> str:
    """``constant:0`` -> ``constant 0``, ``linear:0:0.1`` -> ``linear 0 → 0.1``."""
    kind, *values = spec.split(":")
    return f"{kind} {' → '.join(values)}"


def seeds_table(schedules: Mapping[str, Sequence[RunResult]], report: Mapping[str, str] | None = None) -> str:
    """One row per beta schedule: each seed's best evaluation with its step (marked where it came before
    learning), how many runs leave the trap and how many solve the task, and the report's outcome."""
    seeds = sorted({run.seed for runs in schedules.values() for run in runs})
    rows = []
    for spec, runs in schedules.items():
        by_seed = {run.seed: run for run in runs}
        row = {"β schedule": schedule_label(spec)}
        for seed in seeds:
            run = by_seed.get(seed)
            row[f"seed {seed}"] = "-" if run is None else _best_cell(run)
        row["leave the trap"] = f"{sum(map(leaves_trap, runs))} of {len(runs)}"
        row["reach 1000"] = f"{sum(map(solves, runs))} of {len(runs)}"
        if report is not None:
            row["the report"] = report.get(spec, "-")
        rows.append(row)
    return markdown_table(rows)


def _best_cell(run: RunResult) -> str:
    """``583 at 52,000``, with `` (warm-up)`` where that evaluation came before learning."""
    warmup = " (warm-up)" if best_before_learning(run) else ""
    return f"{run.best:.0f} at {run.eval_steps[run.best_index]:,}{warmup}"


def _left_trap_note(run: RunResult) -> str:
    return (f"β {schedule_label(run.config['beta_schedule'])} on seed {run.seed} (first at step "
            f"{run.first_step_reaching(LEAVES_TRAP):,}, best {run.best:.0f})")


def schedule_verdict(schedules: Mapping[str, Sequence[RunResult]], zero: str = "constant:0",
                     small: str = "linear:0:0.1") -> str:
    """What the runs of the beta schedules show, as Markdown bullets written from them: which runs leave
    the trap and which solve the task; how many maxima come before learning; the two schedules ``zero``
    and ``small`` compared seed by seed; and the report's claim."""
    runs = [run for members in schedules.values() for run in members]
    left = [r for members in schedules.values() for r in members if leaves_trap(r)]
    n_solved = sum(map(solves, runs))
    who = " and ".join(map(_left_trap_note, left))
    lines = [f"- **Leave the trap**: {len(left)} of {len(runs)} runs" + (f", {who}" if who else "")
             + f". **Reach 1000**: {n_solved} of {len(runs)}."]
    early = [r for r in runs if best_before_learning(r)]
    if early:
        warmups = sorted({int(r.config["warmup_steps"]) for r in early})
        lines.append(
            f"- **{len(early)} of {len(runs)} maxima are the untrained actor's.** Those runs have their best "
            f"evaluation at or before step {warmups[-1]:,}, inside the random warm-up "
            f"({TrainConfig().warmup_steps:,} steps by default), before the first gradient step: their maxima "
            f"({min(r.best for r in early):.0f}–{max(r.best for r in early):.0f}) measure the initial "
            "network, not the schedule. For a run that never leaves the trap, the maximum over evaluations "
            "says nothing about β.")
    if zero in schedules and small in schedules:
        lines.append(_seed_by_seed(schedules[zero], schedules[small], zero, small))
    lines.append("- **The report's claim**, β = 0 succeeded while annealing failed, "
                 + ("is not reproduced: no schedule reaches 1000 here, β = 0 included." if n_solved == 0 else
                    "is tested by the counts above: compare the runs that reach 1000."))
    return "\n".join(lines) + "\n"


def _seed_by_seed(zero_runs: Sequence[RunResult], small_runs: Sequence[RunResult], zero: str, small: str) -> str:
    """One bullet: the runs of schedules ``zero`` and ``small`` on each shared seed, and whether they agree."""
    small_by_seed = {r.seed: r for r in small_runs}
    parts, differ = [], False
    for a in zero_runs:
        b = small_by_seed.get(a.seed)
        if b is None:
            continue
        if leaves_trap(a) == leaves_trap(b):
            state = "both leave the trap" if leaves_trap(a) else "both stay trapped"
            parts.append(f"seed {a.seed}: {state} (best {a.best:.0f} and {b.best:.0f})")
            continue
        differ = True
        out, stuck = (a, b) if leaves_trap(a) else (b, a)
        step = out.first_step_reaching(LEAVES_TRAP)
        beta_then = parse_schedule(small)(step, int(b.config["total_steps"]))
        parts.append(f"seed {a.seed}: β {schedule_label(out.config['beta_schedule'])} leaves the trap (best "
                     f"{out.best:.0f}) while β {schedule_label(stuck.config['beta_schedule'])} stays in it (best "
                     f"{stuck.best:.0f}); when the first left it (step {step:,}), the {schedule_label(small)} "
                     f"schedule stood at β = {beta_then:.3f}")
    verdict = (" Schedules this close can still end in different places: whether a run leaves the trap turns on "
               "small differences early in training, so a few runs leaving it cannot rank the schedules."
               if differ else " They agree on every seed.")
    return (f"- **β {schedule_label(zero)} against {schedule_label(small)}, seed by seed**: "
            + "; ".join(parts) + "." + verdict)


def mark_warmup_and_trap(fig: Figure, warmup_steps: int) -> None:
    """On every panel of ``fig``: shade the random warm-up ``[0, warmup_steps]`` and draw the line a run
    crosses when it leaves the trap (:data:`LEAVES_TRAP`), each labelled."""
    for ax in fig.axes:
        ax.axvspan(0, warmup_steps, color="grey", alpha=0.15, lw=0)
        ax.text(warmup_steps / 2, 0.97, "random\nwarm-up", transform=ax.get_xaxis_transform(), ha="center",
                va="top", fontsize=8, color="dimgrey")
        ax.axhline(LEAVES_TRAP, color="dimgrey", ls=":", lw=1)
        ax.text(0.99, LEAVES_TRAP, "leaves the trap", transform=ax.get_yaxis_transform(), ha="right",
                va="bottom", fontsize=8, color="dimgrey")


def run_times(runs: Sequence[RunResult]) -> str:
    """How long the committed ``runs`` took, from their files: minutes per run and training steps per
    second (evaluation time left out)."""
    minutes = [r.wall_time / 60 for r in runs]
    speed = [r.config["total_steps"] / max(r.wall_time - r.eval_time, 1e-9) for r in runs]
    return (f"The {len(runs)} committed runs took {min(minutes):.1f}–{max(minutes):.1f} minutes each, "
            f"{min(speed):.0f}–{max(speed):.0f} training steps per second (evaluations left out), as their files "
            "record it; a rerun's time depends on how busy your cores are.")
