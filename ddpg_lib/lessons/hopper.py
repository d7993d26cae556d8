"""What ``notebooks/05_hopper_comparison`` shows, one call per cell: the tables, figures and sentences
it writes from the committed Hopper runs, and the committed policies it measures and animates.

Every sentence is written from the runs it is given, so a lesson on MuJoCo's ``Hopper-v5`` says what
the MuJoCo runs show, and one on PyBullet's ``HopperBulletEnv-v0`` what PyBullet's show. The runs
come from :mod:`ddpg_lib.lessons.committed`; the statistics from :mod:`ddpg_lib.experiments.aggregate` and
:mod:`ddpg_lib.experiments.stats`.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from ddpg_lib.experiments.aggregate import iqm_interval, p_text, scores
from ddpg_lib.experiments.cells import find_cell, group_runs, markdown_table
from ddpg_lib.experiments.gaits import (
    EPISODE_STEPS,
    HOP_METRES,
    STAND_FRACTION,
    Behaviour,
    best_evaluation_behaviour,
    describe,
)
from ddpg_lib.experiments.grids import Experiment
from ddpg_lib.experiments.naming import ALGO_LABELS, run_file_path, setting_label, short_env
from ddpg_lib.experiments.reporting import behaviour_counts, behaviour_rows
from ddpg_lib.experiments.stats import probability_of_improvement, welch_p_value
from ddpg_lib.run.config import TrainConfig
from ddpg_lib.run.evaluation import Evaluation
from ddpg_lib.run.policy import load_policy
from ddpg_lib.run.results import RunResult
from ddpg_lib.run.run_files import RunFiles

Cells = Mapping[str, Sequence[RunResult]]
VERSUS = ("ddpg", "ddpg_per")
ALIVE_PARTS = ("alive", "survive")  # PyBullet's alive bonus, MuJoCo's healthy reward
MIN_SEEDS = 5
"""Fewer seeds per algorithm than this are shown seed by seed, without intervals
(see ddpg_lib.experiments.aggregate)."""


def enough_seeds(cells: Cells) -> bool:
    """Whether every cell has at least :data:`MIN_SEEDS` runs, so that an IQM and its interval mean something."""
    return all(len(members) >= MIN_SEEDS for members in cells.values())


def too_few_seeds_line(cells: Cells) -> str:
    """The line shown instead of intervals where a cell has fewer than :data:`MIN_SEEDS` runs."""
    counts = ", ".join(f"{label} {len(members)}" for label, members in cells.items())
    return (f"Seeds committed so far on this simulator: {counts}. Fewer than {MIN_SEEDS} per algorithm: the "
            "seed table above is the evidence, and an interval over so few seeds would only restate their "
            "range (python -m ddpg_lib reproduce table1 --seeds 3-9 adds seeds).")


def versus_cells(experiment: Experiment, runs: Sequence[RunResult], env_id: str, seeds: Sequence[int] | None = None,
                 **fields: Any) -> dict[str, list[RunResult]]:
    """``{"DDPG": runs, "DDPG + PER": runs}``: the two algorithms' cells of ``experiment`` on ``env_id``
    (with ``fields``), only ``seeds`` where given."""
    cells = {}
    for algo in VERSUS:
        members = find_cell(experiment, runs, env_id, algo, **fields)
        cells[ALGO_LABELS[algo]] = [r for r in members if seeds is None or r.seed in seeds]
    return cells


def run_time_line(runs: Sequence[RunResult]) -> str:
    """The measured wall time of ``runs`` (median, range), as one sentence."""
    if not runs:
        return "No committed runs to time."
    minutes = np.array([r.wall_time for r in runs]) / 60
    steps = sorted({int(r.config["total_steps"]) for r in runs})
    threads = sorted({int(r.config.get("torch_threads", 1)) for r in runs})
    return (f"Measured: a committed {runs[0].config['env_id']} run of {', '.join(f'{s:,}' for s in steps)} steps took "
            f"{np.median(minutes):.1f} minutes of wall time (median of {len(runs)}; {minutes.min():.1f} to "
            f"{minutes.max():.1f}), its evaluations included, with {'/'.join(map(str, threads))} torch thread(s).")


def report_table(experiment: Experiment, cells: Cells) -> str:
    """Markdown: each seed's best evaluation and their mean per algorithm, and the report's mean ± std
    beside it where ``experiment`` shows the report's numbers (PyBullet's Table 1)."""
    from ddpg_lib.experiments.aggregate import seed_rows

    rows = seed_rows(cells)
    labels = {label: algo for algo, label in ALGO_LABELS.items()}
    hopper = next(env for env in experiment.envs if "Hopper" in env)
    reported = (experiment.report_returns or {}).get(hopper, {})
    for row in rows:
        mean, std = reported.get(labels[row[""]], (None, None))
        if experiment.report_returns is not None:
            row["the report (mean ± std)"] = "-" if mean is None else f"{mean:.1f} ± {std:.1f}"
    return markdown_table(rows)


def figure2_panels(experiment: Experiment, runs: Sequence[RunResult],
                   seeds: Sequence[int] = (0, 1, 2)) -> dict[str, dict[str, list[RunResult]]]:
    """Figure 2's panels for :func:`ddpg_lib.experiments.plotting.plot_seeds`: ``{task: {algorithm: runs}}`` of
    ``experiment``'s cells on ``seeds``."""
    panels: dict[str, dict[str, list[RunResult]]] = {}
    for template, members in group_runs(experiment, [r for r in runs if r.seed in seeds]):
        if members:
            panels.setdefault(short_env(template.env_id), {})[ALGO_LABELS[template.algo]] = members
    return panels


def max_of_mean_vs_mean_of_max(panels: Mapping[str, Cells]) -> str:
    """Markdown: for each curve of ``panels``, the peak of the mean curve beside the seeds' maxima and
    their mean (Table 1's number); the two differ when the seeds peak at different times."""
    lines = []
    for task, curves in panels.items():
        for label, members in curves.items():
            mean_curve = np.mean([r.eval_means for r in members], axis=0)
            peak = int(np.argmax(mean_curve))
            maxima = ", ".join(f"{r.best:.0f} (step {r.eval_steps[r.best_index]:,})" for r in members)
            lines.append(f"- **{task}, {label}**: the mean curve peaks at {mean_curve[peak]:.1f} (step "
                         f"{members[0].eval_steps[peak]:,}); the seeds' maxima are {maxima}, whose mean, "
                         f"{np.mean([r.best for r in members]):.1f}, is the table's.")
    return "**The max of the mean is not the mean of the maxima:**\n\n" + "\n".join(lines)


def _pair(cells: Cells) -> tuple[str, np.ndarray, str, np.ndarray]:
    """The two cells' labels and best-evaluation scores, baseline first."""
    (label_a, a), (label_b, b) = list(cells.items())
    return label_a, scores(a), label_b, scores(b)


def ranking_sentence(cells: Cells) -> str:
    """How often a run of the second cell beats a run of the first, P(B > A), in words."""
    label_a, a, label_b, b = _pair(cells)
    p = probability_of_improvement(a, b)
    pairs = a.size * b.size
    if p == 1.0:
        how = f"every {label_b} seed beats every {label_a} seed"
    elif p == 0.0:
        how = f"every {label_a} seed beats every {label_b} seed"
    else:
        how = f"a {label_b} run beats a {label_a} run in {p * pairs:g} of the {pairs} pairs"
    return f"P({label_b} > {label_a}) = {p:.2f}: {how}"


def three_seed_reading(cells: Cells, setting: str) -> str:
    """Markdown: what a few seeds per algorithm show in ``setting``: the mean gap, P(B > A) in words,
    the chance of a perfect ordering if the algorithms were alike, and Welch's p."""
    label_a, a, label_b, b = _pair(cells)
    if a.size == 0 or b.size == 0:
        return f"**{setting}**: not both algorithms have committed runs of this cell on this simulator yet."
    gap = b.mean() - a.mean()
    p = welch_p_value(a, b)
    text = (f"**{setting}** ({a.size} and {b.size} seeds): {label_b} − {label_a} = {gap:+.0f} in the mean of the "
            f"maxima; {ranking_sentence(cells)}.")
    if probability_of_improvement(a, b) in (0.0, 1.0):
        orderings = math.comb(a.size + b.size, a.size)
        text += (f" Were the algorithms alike, such a clean split would still occur by chance with probability "
                 f"2/{orderings} = {2 / orderings:.2f} (either algorithm on top, of the {orderings} equally likely "
                 "ways to rank the seeds).")
    return text + f" Welch's p: {p_text(p)}."


def ten_seed_reading(cells: Cells) -> str:
    """Markdown: the IQMs of the best and final evaluations with their intervals, whether the intervals
    overlap, the mean gap with Welch's p, and P(B > A)."""
    label_a, a, label_b, b = _pair(cells)
    if not enough_seeds(cells):
        return too_few_seeds_line(cells)
    parts = []
    for metric in ("best", "final"):
        (ia, la, ha), (ib, lb, hb) = (iqm_interval(scores(cells[label], metric)) for label in (label_a, label_b))
        overlap = "overlap" if max(la, lb) <= min(ha, hb) else "do not overlap"
        parts.append(f"{metric} evaluation: IQM {label_a} {ia:.0f} [{la:.0f}, {ha:.0f}], {label_b} {ib:.0f} "
                     f"[{lb:.0f}, {hb:.0f}] — the intervals {overlap}")
    p = welch_p_value(a, b)
    return (f"**{a.size} and {b.size} seeds.** " + "; ".join(parts) + f". Mean of the maxima: {label_b} − "
            f"{label_a} = {b.mean() - a.mean():+.0f}, Welch's p: {p_text(p)}; {ranking_sentence(cells)}.")


def behaviour_summary(runs: Sequence[RunResult], env_id: str) -> str:
    """Markdown: how the best policies of ``env_id``'s runs are classified (thresholds of
    :mod:`ddpg_lib.experiments.gaits`), how many runs record the measurements, a count per cell, and the runs
    classified hopping."""
    rows = [row for row in behaviour_rows(runs) if row["task"] == env_id]
    total = sum(r.config["env_id"] == env_id for r in runs)
    rule = (f"*hopping* if the torso moved at least {HOP_METRES:g} m forward, else *standing* if the episode "
            f"lasted at least {STAND_FRACTION * EPISODE_STEPS:.0f} of {EPISODE_STEPS} steps, else *falling*")
    if not rows:
        return f"No committed {env_id} run records the measurements yet ({total} runs predate them)."
    counts = [{"algorithm": ALGO_LABELS[algo], "setting": setting, **cell}
              for (algo, setting), cell in behaviour_counts(rows).items()]
    hoppers = [r for r in rows if r["behaviour"] == "hopping"]
    listed = "; ".join(f"{ALGO_LABELS[r['algo']]}, {r['setting']}, seed {r['seed']} (best {r['best']:.0f}: "
                       f"{r['length']} steps, {r['forward (m)']:.2f} m"
                       + (", then it fell: a lunge, not a gait" if r["length"] < STAND_FRACTION * EPISODE_STEPS else "")
                       + ")" for r in hoppers) or "none"
    return (f"An episode is {rule}; a run's best policy is classified by its best evaluation's episodes "
            f"(their majority). {len(rows)} of the {total} committed {env_id} runs record the measurements"
            f"{' (older run files predate them)' if len(rows) < total else ''}:\n\n{markdown_table(counts)}\n"
            f"Classified *hopping*: {listed}.")


def committed_actor(run: RunResult, results: str | os.PathLike) -> Path:
    """Where the best actor of a committed run lies (beside its run file), whether or not it exists."""
    return RunFiles(run_file_path(TrainConfig.from_dict(run.config), results)).best_actor


def describe_run(run: RunResult) -> str:
    """``DDPG + PER, warmup_steps=0, seed 0 (best 1974)``: a run in words."""
    setting = setting_label(TrainConfig.from_dict(run.config))
    return f"{ALGO_LABELS[run.config['algo']]}, {setting}, seed {run.seed} (best {run.best:.0f})"


@contextmanager
def one_torch_thread() -> Iterator[None]:
    """Run the block with one torch thread, as training does (``torch_threads=1``): a policy's small
    forward passes are fastest so, and do not fight a busy machine's other processes."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def replay(run: RunResult, results: str | os.PathLike, first_episode: int, episodes: int) -> Evaluation:
    """``episodes`` evaluation episodes of ``run``'s committed best actor, exactly as its training evaluated:
    the same evaluation environment and episode seeds, counted from ``first_episode``."""
    from ddpg_lib.run.envs import make_env
    from ddpg_lib.run.evaluation import evaluate_episodes
    from ddpg_lib.run.seeding import SETUP_STREAM, episode_seed

    env = make_env(run.config["env_id"], seed=episode_seed(run.seed, SETUP_STREAM, 0))
    try:
        with one_torch_thread():
            return evaluate_episodes(load_policy(committed_actor(run, results)), env, episodes, seed=run.seed,
                                     first_episode=first_episode)
    finally:
        env.close()


def best_behaviour(run: RunResult, results: str | os.PathLike) -> Behaviour | None:
    """What the policy of ``run``'s best evaluation does: from its run file's measurements, or for a run
    file written before them, by replaying that evaluation with the committed best actor (the same
    episodes), accepted only where the replayed returns equal the recorded ones. None otherwise."""
    found = best_evaluation_behaviour(run)
    actor = committed_actor(run, results)
    if found is not None or not actor.exists():
        return found
    k, n = run.best_index, int(run.config["eval_episodes"])
    key = (actor.resolve(), k, tuple(run.eval_returns[k]))
    if key not in _REPLAYED:  # a replay takes seconds: once per lesson
        first = 0 if run.config.get("eval_repeat_starts") else k * n
        ev = replay(run, results, first, n)
        same = np.allclose(ev.returns, run.eval_returns[k], rtol=0.0, atol=1e-6)
        _REPLAYED[key] = _behaviour_of(ev) if same else None
    return _REPLAYED[key]


_REPLAYED: dict[tuple, Behaviour | None] = {}


def _behaviour_of(ev: Evaluation) -> Behaviour:
    return describe(ev.returns, ev.lengths, ev.distances,
                    {name: float(values.mean()) for name, values in ev.reward_parts.items()})


def shown_policies(runs: Sequence[RunResult], results: str | os.PathLike, env_id: str) -> list[tuple[str, RunResult]]:
    """The committed best actors to show on ``env_id``: the standing one and the hopping one with the
    highest best evaluation, classified by :func:`best_behaviour`; ``[("standing", run), ("hopping",
    run)]``, either left out (with a printed line) where no committed actor behaves so. A hopper must
    also last as long as a stander: one that moves a metre and falls is a lunge, not a gait."""
    with_actor = [r for r in runs if r.config["env_id"] == env_id and committed_actor(r, results).exists()]
    found_by_run = {id(r): best_behaviour(r, results) for r in with_actor}

    def kind_of(run: RunResult) -> str | None:
        found = found_by_run[id(run)]
        if found is None or (found.label == "hopping" and found.mean_length < STAND_FRACTION * EPISODE_STEPS):
            return None
        return found.label

    shown = []
    for kind in ("standing", "hopping"):
        found = [r for r in with_actor if kind_of(r) == kind]
        if found:
            shown.append((kind, max(found, key=lambda r: r.best)))
        else:
            print(f"No committed best actor of a {env_id} run classified {kind}" + (
                " that lasts the episode" if kind == "hopping" else "") + " yet.")
    return shown


def measure_policies(shown: Sequence[tuple[str, RunResult]], results: str | os.PathLike,
                     episodes: int = 10) -> list[dict[str, str]]:
    """Two rows per shown policy: its best evaluation in training (:func:`best_behaviour`) and
    ``episodes`` fresh evaluation episodes (the ones after its training's last evaluation, never seen
    before) — class, mean return, episode length, torso forward distance and each reward part."""
    rows = []
    for kind, run in shown:
        after = len(run.eval_steps) * int(run.config["eval_episodes"])
        fresh = _behaviour_of(replay(run, results, after, episodes))
        measured = (("its best evaluation in training", best_behaviour(run, results)),
                    (f"{episodes} fresh episode{'s' if episodes != 1 else ''}", fresh))
        for which, found in measured:
            if found is None:
                continue
            rows.append({"policy": f"{kind}: {describe_run(run)}", "episodes": which, "class": found.label,
                         "return": f"{found.mean_return:.0f}", "length (steps)": f"{found.mean_length:.0f}",
                         "torso forward (m)": f"{found.mean_distance:.2f}",
                         **{name: f"{value:+.1f}" for name, value in found.reward_parts.items()}})
    return rows


def animate_policies(shown: Sequence[tuple[str, RunResult]], results: str | os.PathLike, env_id: str,
                     max_steps: int = 1000, every: int = 12, size: tuple[int, int] = (360, 270)) -> Any:
    """One episode of each shown policy from the same start, side by side (an IPython image, or None
    where the machine cannot render); prints each episode's return."""
    from ddpg_lib.lessons.render import animate_side_by_side

    if not shown:
        return None
    labels = [f"{kind}: {describe_run(run)}" for kind, run in shown]
    policies = [load_policy(committed_actor(run, results)) for _, run in shown]
    with one_torch_thread():
        animation, returns = animate_side_by_side(policies, labels, env_id, seed=0, max_steps=max_steps,
                                                  every=every, size=size)
    if animation is not None:
        print("this episode: " + "; ".join(f"{label}: return {ret:.0f}" for label, ret in zip(labels, returns)))
    return animation


def alive_share(run: RunResult) -> float | None:
    """The share of the best evaluation's mean return paid by the alive bonus (PyBullet's ``alive``,
    MuJoCo's ``survive``), or None for a run without the measurements."""
    found = best_evaluation_behaviour(run)
    if found is None:
        return None
    alive = next((found.reward_parts[name] for name in ALIVE_PARTS if name in found.reward_parts), None)
    return None if alive is None else alive / found.mean_return


def evidence(table1: Cells, preset: Cells, no_warmup: Cells | None, runs: Sequence[RunResult], env_id: str) -> str:
    """Markdown bullets: what the shown runs support, each from its numbers — three seeds, ten seeds,
    the max against the final evaluation, the settings the report leaves unsaid, and what the best
    policies do."""
    first = {label: [r for r in members if r.seed < 3] for label, members in table1.items()}
    label_a, a3, label_b, b3 = _pair(first)
    _, a, _, b = _pair(table1)
    lines = ["- **Three seeds**: no runs yet."]
    if a3.size and b3.size:
        spread = max(np.ptp(a3), np.ptp(b3))
        than = "smaller" if abs(b3.mean() - a3.mean()) < spread else "larger"
        lines = [f"- **Three seeds.** On seeds 0–2 the maxima span {a3.min():.0f}–{a3.max():.0f} ({label_a}) and "
                 f"{b3.min():.0f}–{b3.max():.0f} ({label_b}); the gap of the means, {b3.mean() - a3.mean():+.0f}, "
                 f"is {than} than the spread of one algorithm's seeds ({spread:.0f})."]
    if enough_seeds(table1):
        lines.append(f"- **{a.size} and {b.size} seeds.** {ranking_sentence(table1)}; Welch's p: "
                     f"{p_text(welch_p_value(a, b))} for the gap of the means, {b.mean() - a.mean():+.0f}.")
        finals = {label: scores(members, "final") for label, members in table1.items()}
        lines.append(f"- **The max is optimistic.** The final evaluation's mean is {finals[label_a].mean():.0f} "
                     f"({label_a}) and {finals[label_b].mean():.0f} ({label_b}), against maxima of {a.mean():.0f} "
                     f"and {b.mean():.0f}: a claim about the maximum is a claim about the luckiest evaluation.")
    defaults = probability_of_improvement(a, b) if a.size and b.size else 0.5
    for cells, setting in ((preset, "Under the td3-repo preset"), (no_warmup, "Without the random warm-up")):
        if cells is not None and all(cells.values()):
            _, x, _, y = _pair(cells)
            here = probability_of_improvement(x, y)
            turn = ("the ranking turns round from the defaults'" if (here - 0.5) * (defaults - 0.5) < 0
                    else "the same ranking as with the defaults")
            lines.append(f"- **{setting}** ({x.size} and {y.size} seeds): {ranking_sentence(cells)}; the gap of "
                         f"the means is {y.mean() - x.mean():+.0f}: {turn}.")
    rows = [row for row in behaviour_rows(runs) if row["task"] == env_id]
    if rows:
        kinds = {kind: sum(row["behaviour"] == kind for row in rows) for kind in ("hopping", "standing", "falling")}
        lines.append(f"- **What the best policies do.** Of the {len(rows)} measured {env_id} runs, "
                     + ", ".join(f"{n} {kind}" for kind, n in kinds.items())
                     + ": read every Hopper return beside the episode length and the forward distance.")
    return "\n".join(lines)
