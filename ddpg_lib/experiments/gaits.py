"""What a Hopper return means: is the policy hopping, standing still, or falling?

PyBullet's ``HopperBulletEnv-v0`` pays an alive bonus of about 1 per step, so 1000 steps of standing
still return about 1000 — the same as the report's Hopper numbers. The forward distance and the
episode length, recorded at every evaluation (``RunResult.eval_distances``, ``eval_lengths``), tell
the cases apart. An episode is classified as

* **hopping** when the torso moved at least ``HOP_METRES`` forward and the episode lasted at least
  ``STAND_FRACTION`` of the 1000 steps;
* **hops then falls** when it moved as far but ended sooner (a lunge, or a few hops and a fall);
* **standing** when it moved less but survived at least ``STAND_FRACTION`` of the 1000 steps;
* **falling** otherwise (it ended early, close to where it started).

A policy's class is the majority class of its evaluation's episodes.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

import numpy as np

from ddpg_lib.run.results import RunResult

HOP_METRES = 1.0
STAND_FRACTION = 0.9
EPISODE_STEPS = 1000
CLASSES = ("hopping", "hops then falls", "standing", "falling")


def classify_episode(length: int, distance: float) -> str:
    """One of :data:`CLASSES` for one episode (thresholds in the module docstring)."""
    if not np.isfinite(distance):
        raise ValueError(f"distance must be finite (a locomotion task), got {distance}")
    whole = length >= STAND_FRACTION * EPISODE_STEPS
    if distance >= HOP_METRES:
        return "hopping" if whole else "hops then falls"
    return "standing" if whole else "falling"


@dataclass(frozen=True)
class Behaviour:
    """One evaluation's episodes, summarised: class, mean length, mean forward distance, mean return
    and the mean of each reward part."""

    label: str
    mean_length: float
    mean_distance: float
    mean_return: float
    reward_parts: dict[str, float]


def describe(returns: np.ndarray, lengths: np.ndarray, distances: np.ndarray,
             reward_parts: dict[str, float] | None = None) -> Behaviour:
    labels = [classify_episode(int(n), float(d)) for n, d in zip(lengths, distances)]
    label = Counter(labels).most_common(1)[0][0]
    return Behaviour(label, float(np.mean(lengths)), float(np.mean(distances)), float(np.mean(returns)),
                     dict(reward_parts or {}))


def best_evaluation_behaviour(run: RunResult) -> Behaviour | None:
    """The behaviour at the run's best evaluation, or None for run files without the measurements
    (written before they were recorded) or tasks without a forward distance."""
    if run.eval_distances.size == 0 or not np.isfinite(run.eval_distances).all():
        return None
    k = run.best_index
    parts = {name: values[k] for name, values in run.eval_reward_parts.items()}
    return describe(run.eval_returns[k], run.eval_lengths[k], run.eval_distances[k], parts)
