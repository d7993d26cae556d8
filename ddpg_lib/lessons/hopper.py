"""Lesson 05: DDPG's and DDPG + PER's Hopper cells on both simulators, and what their best actors do."""

import importlib.util
import math
from collections import Counter
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from ddpg_lib.core.algorithms import ALGORITHMS
from ddpg_lib.experiments.gaits import CLASSES, classify_episode
from ddpg_lib.experiments.grids import MUJOCO_SUFFIX, Experiment
from ddpg_lib.experiments.naming import run_file_path, setting_label
from ddpg_lib.experiments.statistics import p_text, probability_of_improvement, scores, seed_rows, welch_p_value
from ddpg_lib.lessons.committed import SIMULATOR_NAMES, cell_runs
from ddpg_lib.run.config import TrainConfig
from ddpg_lib.run.envs import make_env
from ddpg_lib.run.evaluation import Evaluation, evaluate_episodes
from ddpg_lib.run.policy import load_policy
from ddpg_lib.run.results import RunResult
from ddpg_lib.run.run_files import RunFiles
from ddpg_lib.run.seeding import SETUP_STREAM, episode_seed
from ddpg_lib.run.tasks import simulator_of, task_id

Cells = Mapping[str, Sequence[RunResult]]
GAITS = (*CLASSES, "not measured")  # gait_counts' columns
_REPLAYS: dict[tuple[Path, int], Evaluation] = {}


def versus(pair: Mapping[str, Experiment], runs: Sequence[RunResult], seeds: Sequence[int],
           **fields: object) -> dict[str, dict[str, list[RunResult]]]:
    """``{"PyBullet": {"DDPG": runs, "DDPG + PER": runs}, "MuJoCo": ...}``: each twin's Hopper cells (with
    config ``fields``) on ``seeds``, after printing per simulator how many are committed, how to make the rest."""
    out = {}
    for sim, ex in pair.items():
        out[SIMULATOR_NAMES[sim]] = cells = {ALGORITHMS[a].label: [r for r in cell_runs(ex, runs, "hopper", a, **fields)
                                                              if r.seed in seeds] for a in ("ddpg", "ddpg_per")}
        gone = [f"{label} seed {s}" for label, m in cells.items() for s in seeds if s not in {r.seed for r in m}]
        make = (f"; missing {', '.join(gone[:4])}{', ...' * (len(gone) > 4)}: `python -m ddpg_lib reproduce "
                f"{ex.name.removesuffix(MUJOCO_SUFFIX)}{' --simulator mujoco' * (sim == 'mujoco')} --seeds "
                f"{min(seeds)}-{max(seeds)} --env-id {task_id('hopper', sim)}` makes them" if gone else "")
        print(f"{SIMULATOR_NAMES[sim]}: experiment {ex.name}, {2 * len(seeds) - len(gone)} of {2 * len(seeds)} "
              f"Hopper runs committed{make}.")
    return out


def seed_table(by_sim: Mapping[str, Cells]) -> list[dict[str, str]]:
    """One row per simulator and algorithm: each seed's best evaluation, their mean and range (min–max)."""
    return [{"simulator": sim, **row, "range": f"{x.min():.0f}–{x.max():.0f}"} for sim, cells in by_sim.items()
            for row, x in zip(seed_rows(cells), (scores(m) for m in cells.values() if m))]


def comparison_table(by_sim: Mapping[str, Cells], metric: str = "best") -> list[dict[str, str]]:
    """Per simulator with both cells: the gap of the means (PER − DDPG), Welch's two-sided p, P(PER > DDPG)
    (ties half) and, for a perfect split, its chance 2 / C(n + m, n) were the algorithms alike."""
    rows = []
    for sim, cells in by_sim.items():
        a, b = (scores(members, metric) for members in cells.values())
        if a.size and b.size:
            p, split = probability_of_improvement(a, b), 2 / math.comb(a.size + b.size, a.size)
            rows.append({"simulator": sim, "seeds": f"{a.size} + {b.size}", "PER − DDPG": f"{b.mean() - a.mean():+.0f}",
                         "Welch's p": p_text(welch_p_value(a, b)), "P(PER > DDPG)": f"{p:.2f}",
                         "chance of so clean a split": f"{split:.2f}" if p in (0.0, 1.0) else "not clean"})
    return rows


def gait(ev: Evaluation) -> str:
    """The majority class of ``ev``'s episodes (:func:`~ddpg_lib.experiments.gaits.classify_episode`)."""
    return Counter(classify_episode(int(n), float(d)) for n, d in zip(ev.lengths, ev.distances)).most_common(1)[0][0]


def committed_actor(run: RunResult, results: str | Path) -> Path:
    """Where the best actor of a committed run lies (beside its run file), whether or not it exists."""
    return RunFiles(run_file_path(TrainConfig.from_dict(run.config), results)).best_actor


def recorded(run: RunResult) -> Evaluation | None:
    """The run file's best evaluation with its measurements (reward parts as their means), or None."""
    k = run.best_index
    return Evaluation(run.eval_returns[k], run.eval_lengths[k], run.eval_distances[k], {
        n: np.array([v[k]]) for n, v in run.eval_reward_parts.items()}) if run.eval_lengths.size else None


def _installed(module: str) -> bool:
    """Whether ``module`` can be imported here (a finder that refuses it, as a blocked install does, says no)."""
    try:
        return importlib.util.find_spec(module) is not None
    except ImportError:
        return False


def replay(run: RunResult, results: str | Path, episodes: int = 10) -> Evaluation | None:
    """``episodes`` fresh evaluation episodes (never seen in training) of ``run``'s committed best actor, or None."""
    actor, env_id = committed_actor(run, results).resolve(), run.config["env_id"]
    if (actor, episodes) not in _REPLAYS and actor.exists() and _installed(simulator_of(env_id)):
        env = make_env(env_id, seed=episode_seed(run.seed, SETUP_STREAM, 0))  # training's evaluation env
        first = len(run.eval_steps) * int(run.config["eval_episodes"])
        _REPLAYS[actor, episodes] = evaluate_episodes(load_policy(actor), env, episodes, run.seed, first)
        env.close()
    return _REPLAYS.get((actor, episodes))


def gait_counts(runs: Sequence[RunResult], results: str | Path) -> list[dict[str, object]]:
    """Per simulator, algorithm and setting of the Hopper runs: how many best actors have each :func:`gait`
    (the run file's best evaluation, else a :func:`replay`), and how many cannot be measured here."""
    counts: Counter[tuple] = Counter()
    for run in (r for r in runs if "Hopper" in r.config["env_id"]):
        cell = (SIMULATOR_NAMES[simulator_of(run.config["env_id"])], ALGORITHMS[run.config["algo"]].label,
                setting_label(TrainConfig.from_dict(run.config)))
        counts[cell, gait(ev) if (ev := recorded(run) or replay(run, results)) else "not measured"] += 1
    cells = sorted({cell for cell, _ in counts}, key=lambda cell: (cell[0] == "MuJoCo", *cell[1:]))
    return [dict(zip(("simulator", "algorithm", "setting"), c)) | {g: counts[c, g] for g in GAITS} for c in cells]

