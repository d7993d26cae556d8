"""Lesson 06's tables from the committed ``lap`` grid on both simulators (``lap``, ``lap_mujoco``)."""

from collections.abc import Mapping, Sequence

from ddpg_lib.core.algorithms import ALGORITHMS
from ddpg_lib.experiments.gaits import describe
from ddpg_lib.experiments.grids import Experiment
from ddpg_lib.experiments.statistics import p_text, probability_of_improvement, scores, welch_p_value
from ddpg_lib.lessons.committed import SIMULATOR_NAMES, cell_runs
from ddpg_lib.run.results import RunResult

ALGOS = ("ddpg", "ddpg_per", "ddpg_lap", "ddpg_pal")


def cells(experiment: Experiment, runs: Sequence[RunResult], task: str, seeds: Sequence[int] = (0, 1, 2)) -> dict:
    """``{algo: runs}`` of ``experiment`` on ``task`` (``pendulum`` or ``hopper``), ``seeds`` only, by seed."""
    return {algo: [r for r in cell_runs(experiment, runs, task, algo) if r.seed in seeds] for algo in ALGOS}


def seed_rows(pair: Mapping[str, Experiment], runs: Sequence[RunResult], task: str,
              metrics: Sequence[str] = ("best", "final"), seeds: Sequence[int] = (0, 1, 2)) -> list[dict[str, str]]:
    """Per simulator, metric and algorithm: each seed's score, their range and, against DDPG on the same
    simulator, Welch's two-sided p (unequal variances) and P(> DDPG) = P(X > Y) + P(X = Y) / 2."""
    rows = []
    for simulator, metric, algo in ((s, m, a) for s in pair for m in metrics for a in ALGOS):
        found = cells(pair[simulator], runs, task, seeds)
        x, base = scores(found[algo], metric), scores(found["ddpg"], metric)
        versus = algo != "ddpg" and x.size > 0 and base.size > 0
        rows.append({"simulator": SIMULATOR_NAMES[simulator], "metric": metric, "algorithm": ALGORITHMS[algo].label,
                     "each seed": ", ".join(f"{v:.0f}" for v in x) or "none committed",
                     "range": f"{x.min():.0f} to {x.max():.0f}" if x.size else "-",
                     "Welch p vs DDPG": p_text(welch_p_value(base, x)) if versus else "-",
                     "P(> DDPG)": f"{probability_of_improvement(base, x):.2f}" if versus else "-"})
    return rows


def policy(run: RunResult, k: int) -> str:
    """Evaluation ``k`` of a Hopper run: return, gait (:func:`ddpg_lib.experiments.gaits.describe`), length, metres."""
    b = describe(run.eval_returns[k], run.eval_lengths[k], run.eval_distances[k])
    return f"{b.mean_return:.0f}: {b.label}, {b.mean_length:.0f} steps, {b.mean_distance:.2f} m"


def behaviour_rows(pair: Mapping[str, Experiment], runs: Sequence[RunResult]) -> list[dict]:
    """A row per Hopper run of seeds 0-2 with the measurements: :func:`policy` at its best and final evaluation."""
    return [{"simulator": SIMULATOR_NAMES[sim], "algorithm": ALGORITHMS[algo].label, "seed": run.seed,
             "best policy": policy(run, run.best_index), "final policy": policy(run, -1)}
            for sim, experiment in pair.items() for algo, members in cells(experiment, runs, "hopper").items()
            for run in members if run.eval_distances.size]
