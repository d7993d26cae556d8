"""Tables and figures of the experiments, from run files alone.

Runs are loaded (:func:`load_runs`), gathered into the cells of an experiment (:func:`group_runs`),
summarised one row per cell or per task (:func:`table_rows`) and written as a figure (PNG + SVG) and
a table (Markdown + CSV) under ``<out>/<name>/`` (:func:`write_outputs`); :func:`report` rebuilds
them all. Nothing here trains.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ddpg_lib.core.algorithms import ALGORITHMS
from ddpg_lib.experiments.cells import Groups, group_runs, load_runs, markdown_table
from ddpg_lib.experiments.crosssim import write_cross_simulator_table
from ddpg_lib.experiments.gaits import CLASSES as BEHAVIOURS
from ddpg_lib.experiments.grids import DEFAULT_SEEDS, EXPERIMENTS, Experiment, get_experiment
from ddpg_lib.experiments.naming import cell_label, setting_label, short_env
from ddpg_lib.run.config import TrainConfig
from ddpg_lib.run.results import RunResult
from ddpg_lib.run.run_files import RUNS_FOLDER


def _fmt(mean: float, std: float) -> str:
    """``mean ± std`` to one decimal."""
    return f"{mean:.1f} ± {std:.1f}"


def _fmt_values(values: np.ndarray) -> str:
    """Mean ± sample std (ddof=1; 0 for a single value)."""
    return _fmt(values.mean(), values.std(ddof=1) if values.size > 1 else 0.0)


# Fewer seeds than this and a table lists each seed's value instead of a 95% bootstrap interval: the
# percentile bootstrap of three values is little more than their range.
MIN_SEEDS_FOR_INTERVAL = 5


def _summary(runs: Sequence[RunResult], prefix: str = "") -> dict[str, str]:
    """``max`` (mean ± std over seeds of each run's best evaluation), its seeds or its 95% bootstrap CI
    (:func:`_spread`), and ``final``."""
    best = np.array([r.best for r in runs])
    return {f"{prefix}max": _fmt_values(best), f"{prefix}max: seeds or 95% CI": _spread(best),
            f"{prefix}final": _fmt_values(np.array([r.final for r in runs]))}


def _spread(values: np.ndarray) -> str:
    """Each seed's value in seed order, with fewer than ``MIN_SEEDS_FOR_INTERVAL`` seeds; otherwise the
    95% percentile bootstrap interval of their mean."""
    from ddpg_lib.experiments.statistics import bootstrap_mean_ci

    if values.size < MIN_SEEDS_FOR_INTERVAL:
        return ", ".join(f"{v:.1f}" for v in values)
    lo, hi = bootstrap_mean_ci(values)
    return f"95% CI [{lo:.1f}, {hi:.1f}]"


def table_rows(experiment: Experiment, groups: Groups) -> list[dict[str, Any]]:
    """One row per cell with runs, or for a ``versus`` experiment one row per task with both algorithms."""
    if experiment.versus:
        rows = [_versus_row(experiment, env_id, {c.algo: runs for c, runs in groups if c.env_id == env_id})
                for env_id in experiment.envs]
        return [row for row in rows if row is not None]
    rows = []
    for template, runs in groups:
        if runs:
            baseline = _baseline_runs(experiment, template, groups)
            rows.append(_cell_row(experiment, template, runs, baseline))
    return rows


def _baseline_runs(experiment: Experiment, template: TrainConfig, groups: Groups) -> list[RunResult] | None:
    """The runs of the baseline algorithm's cell on the task of ``template`` (None where the experiment has no
    baseline or ``template`` is that cell)."""
    if experiment.baseline is None or template.algo == experiment.baseline:
        return None
    return next((runs for c, runs in groups if c.env_id == template.env_id and c.algo == experiment.baseline), None)


def _versus_row(experiment: Experiment, env_id: str, cells: dict[str, list[RunResult]]) -> dict[str, Any] | None:
    """DDPG beside DDPG + PER on one task (None unless both have runs): each one's summary and the
    report's number, then the difference of their maxima with its CI, Welch's p and P(PER > DDPG)."""
    algos = ("ddpg", "ddpg_per")
    if not all(cells.get(a) for a in algos):
        return None
    row: dict[str, Any] = {"environment": short_env(env_id)}
    for algo in algos:
        row.update(_summary(cells[algo], prefix=f"{ALGORITHMS[algo].label} "))
        if experiment.report_returns is not None:
            reported = experiment.report_returns.get(env_id, {}).get(algo)
            row[f"report {ALGORITHMS[algo].label}"] = _fmt(*reported) if reported else "-"
    row.update(_comparison(cells["ddpg"], cells["ddpg_per"], "PER", "DDPG"))
    row["seeds"] = f"{len(cells['ddpg'])} / {len(cells['ddpg_per'])}"
    return row


def _comparison(baseline: Sequence[RunResult] | None, runs: Sequence[RunResult], ours: str,
                theirs: str) -> dict[str, str]:
    """How the maxima of ``runs`` (``ours``) compare with those of ``baseline`` (``theirs``): the difference
    of the means (with its 95% bootstrap CI where both groups have ``MIN_SEEDS_FOR_INTERVAL`` seeds),
    Welch's p, and the probability that a run of ``runs`` beats one of ``baseline``; ``-`` throughout
    where there is no baseline."""
    from ddpg_lib.experiments.statistics import bootstrap_diff_ci, p_text, probability_of_improvement, welch_p_value

    keys = (f"{ours} − {theirs} max (95% CI from {MIN_SEEDS_FOR_INTERVAL} seeds)", "Welch p", f"P({ours} > {theirs})")
    if not baseline:
        return dict.fromkeys(keys, "-")
    base, mine = (np.array([r.best for r in group]) for group in (baseline, runs))
    difference = f"{mine.mean() - base.mean():+.1f}"
    if min(base.size, mine.size) >= MIN_SEEDS_FOR_INTERVAL:
        lo, hi = bootstrap_diff_ci(base, mine)
        difference += f" [{lo:+.1f}, {hi:+.1f}]"
    values = (difference, p_text(welch_p_value(base, mine)), f"{probability_of_improvement(base, mine):.2f}")
    return dict(zip(keys, values))


def _cell_row(experiment: Experiment, template: TrainConfig, runs: list[RunResult],
              baseline: list[RunResult] | None = None) -> dict[str, Any]:
    """One cell's labels, summary and seed count, the report's outcome where the experiment has one, and
    where it has a baseline, the comparison with the ``baseline`` runs (``-`` in the baseline's own row)."""
    panel, curve = cell_label(template, experiment)
    row: dict[str, Any] = {"task": panel, "setting": curve, **_summary(runs), "seeds": len(runs)}
    if experiment.report_outcomes is not None:
        row["report"] = experiment.report_outcomes.get(template.beta_schedule, "-")
    if experiment.baseline is not None:
        row.update(_comparison(baseline, runs, "this", ALGORITHMS[experiment.baseline].label))
    return row


def _row_key(row: dict[str, Any]) -> tuple:
    """What a table row is about: its task in a versus table, its task and setting otherwise."""
    return (row["environment"],) if "environment" in row else (row["task"], row["setting"])


def _with_all_seed_rows(rows: Sequence[dict[str, Any]], all_rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """``rows`` (seeds 0-2), each followed by its row over every seed where that one has more runs;
    the extra row's label says so."""
    extra = {_row_key(r): r for r in all_rows}
    out: list[dict[str, Any]] = []
    for row in rows:
        out.append(row)
        more = extra.pop(_row_key(row), None)
        if more is not None and more["seeds"] != row["seeds"]:
            out.append(_label_all_seeds(more))
    out += [_label_all_seeds(r) for r in extra.values()]  # cells with no run on seeds 0-2
    return out


def _label_all_seeds(row: dict[str, Any]) -> dict[str, Any]:
    """A copy of ``row`` whose label ends in ``, all seeds``."""
    row = dict(row)
    label = "environment" if "environment" in row else "setting"
    row[label] = f"{row[label]}, all seeds"
    return row


def table_note(experiment: Experiment) -> str:
    """What a table's columns mean, with the evaluation protocol of the experiment's own runs."""
    config = experiment.configs(seeds=[0])[0]
    evaluations = math.ceil(config.total_steps / config.eval_every)
    return (f"max: the maximum over evaluations of the {config.eval_episodes}-episode mean return, mean ± std "
            f"over seeds (the report's metric; biased upward, since it is the max of ~{evaluations} noisy "
            f"evaluations). final: the last evaluation. With fewer than {MIN_SEEDS_FOR_INTERVAL} seeds a row "
            "lists each seed's max (their range is all a percentile bootstrap could say); from "
            f"{MIN_SEEDS_FOR_INTERVAL} seeds on, 95% percentile bootstrap CIs over seeds (scipy.stats.bootstrap). "
            "Welch p below 0.001 reads < 0.001; undefined where a group has one seed or neither varies. "
            "P(PER > DDPG): the chance that a DDPG + PER run's max beats a DDPG "
            "run's (ties count half).\n")


def write_outputs(name: str, out_dir: str | os.PathLike, runs: Sequence[RunResult] | None = None,
                  verbose: bool = True) -> Path | None:
    """Figure (PNG + SVG) and table (Markdown + CSV) of one experiment under ``<out_dir>/<name>/``,
    from ``runs`` (default: those in ``out_dir``); None, writing nothing, where it has no runs.

    The figure and the main rows use the protocol's seeds 0-2, as the report did; cells with more
    seeds get a second row over all of them.
    """
    experiment = get_experiment(name)
    runs = load_runs(out_dir) if runs is None else runs
    all_groups = group_runs(experiment, runs)
    if not any(members for _, members in all_groups):
        return None
    groups = group_runs(experiment, [r for r in runs if r.seed in DEFAULT_SEEDS])
    if not any(members for _, members in groups):
        groups = all_groups
    folder = Path(out_dir) / name
    folder.mkdir(parents=True, exist_ok=True)
    _write_figure(experiment, groups, folder)
    rows = _with_all_seed_rows(table_rows(experiment, groups), table_rows(experiment, all_groups))
    _write_table(experiment, rows, folder)
    if verbose:
        print(f"\n{experiment.description}\n" + markdown_table(rows) + f"-> {folder}/")
    return folder


def _write_figure(experiment: Experiment, groups: Groups, folder: Path) -> None:
    """``figure.png`` and ``figure.svg``: a panel per panel label, a curve per cell."""
    import matplotlib.pyplot as plt

    from ddpg_lib.experiments.plotting import plot_groups

    panels: dict[str, dict[str, list[RunResult]]] = {}
    for template, members in groups:
        panel, curve = cell_label(template, experiment)
        panels.setdefault(panel, {})[curve] = members
    fig = plot_groups(panels, title=experiment.description)
    for ext in ("png", "svg"):
        fig.savefig(folder / f"figure.{ext}", dpi=110, bbox_inches="tight")
    plt.close(fig)


def _write_table(experiment: Experiment, rows: Sequence[dict[str, Any]], folder: Path) -> None:
    """``table.md`` (heading, table, note) and ``table.csv`` (the rows alone)."""
    import csv

    text = f"# {experiment.description}\n\n" + markdown_table(rows) + "\n" + table_note(experiment)
    (folder / "table.md").write_text(text)
    with open(folder / "table.csv", "w", newline="") as f:
        if rows:
            writer = csv.DictWriter(f, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)


def report(out_dir: str | os.PathLike = "results") -> list[Path]:
    """Rebuild every experiment's tables and figures from the run files in ``out_dir`` alone."""
    runs = load_runs(out_dir)
    if not runs:
        raise ValueError(f"no complete run files in {Path(out_dir) / RUNS_FOLDER}")
    written = [write_outputs(name, out_dir, runs) for name in EXPERIMENTS]
    written.append(write_behaviour_table(out_dir, runs))
    written.append(write_cross_simulator_table(out_dir, runs))
    return [p for p in written if p is not None]


def write_behaviour_table(out_dir: str | os.PathLike, runs: Sequence[RunResult]) -> Path | None:
    """``<out_dir>/behaviour/table.md``: what the best policy of every run with the measurements does
    (one of :data:`ddpg_lib.experiments.gaits.CLASSES`), and how many runs of each kind there are."""
    from ddpg_lib.experiments.gaits import EPISODE_STEPS, HOP_METRES, STAND_FRACTION

    rows = behaviour_rows(runs)
    if not rows:
        return None
    tasks = sorted({str(row["task"]) for row in rows})
    counts = [{"task": task, "algo": ALGORITHMS[algo].label, "setting": setting, **cell, "runs": sum(cell.values())}
              for task in tasks
              for (algo, setting), cell in behaviour_counts([r for r in rows if r["task"] == task]).items()]
    whole = f"{STAND_FRACTION * EPISODE_STEPS:.0f} of {EPISODE_STEPS} steps"
    note = (f"The best evaluation's episodes of each run: *hopping* if the torso moved at least {HOP_METRES:g} m "
            f"forward in an episode of at least {whole}, *hops then falls* if it moved as far in a shorter one, "
            f"*standing* if it moved less in an episode of at least {whole}, else *falling*; a run's class is "
            "its episodes' majority. Columns "
            f"{', '.join(BEHAVIOURS)}: number of runs. Lengths, distances and reward parts are means over the "
            "evaluation's episodes. Runs written before these measurements are left out.\n")
    path = Path(out_dir) / "behaviour" / "table.md"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(markdown_table(counts) + "\n" + note + "\n" + markdown_table(rows))
    return path


def behaviour_rows(runs: Sequence[RunResult]) -> list[dict[str, object]]:
    """One row per Hopper run with the measurements (the classes are a hopper's gaits): what the policy of
    its best evaluation does (:func:`ddpg_lib.experiments.gaits.best_evaluation_behaviour`), with the reward
    parts."""
    from ddpg_lib.experiments.gaits import best_evaluation_behaviour

    rows = []
    for run in (r for r in runs if r.config["env_id"].startswith("Hopper")):
        found = best_evaluation_behaviour(run)
        if found is None:
            continue
        parts = ", ".join(f"{name} {value:+.1f}" for name, value in found.reward_parts.items())
        rows.append({"task": run.config["env_id"], "algo": run.config["algo"],
                     "setting": setting_label(TrainConfig.from_dict(run.config)), "seed": run.seed,
                     "best": round(run.best, 1), "step": run.eval_steps[run.best_index],
                     "behaviour": found.label, "length": round(found.mean_length),
                     "forward (m)": round(found.mean_distance, 2), "reward parts": parts})
    return sorted(rows, key=lambda r: (r["task"], r["algo"], r["setting"], r["seed"]))


def behaviour_counts(rows: Sequence[dict[str, object]]) -> dict[tuple[str, str], dict[str, int]]:
    """``{(algo, setting): {class: number of runs}}`` over :func:`behaviour_rows`."""
    counts: dict[tuple[str, str], dict[str, int]] = {}
    for row in rows:
        cell = counts.setdefault((str(row["algo"]), str(row["setting"])), dict.fromkeys(BEHAVIOURS, 0))
        cell[str(row["behaviour"])] += 1
    return counts
