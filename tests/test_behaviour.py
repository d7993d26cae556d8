"""Hopper behaviour classes: thresholds, majority vote, and the measurements a run file carries."""

from __future__ import annotations

import numpy as np
import pytest

from ddpg_lib import TrainConfig, train
from ddpg_lib.experiments.gaits import HOP_METRES, STAND_FRACTION, best_evaluation_behaviour, classify_episode, describe
from ddpg_lib.run.results import RunResult


@pytest.mark.parametrize("length,distance,expected", [
    (1000, 0.44, "standing"),                       # the committed best actor: 1000 steps, 0.44 m
    (1000, HOP_METRES, "hopping"), (int(STAND_FRACTION * 1000), 3.0, "hopping"),
    (int(STAND_FRACTION * 1000) - 1, 3.0, "hops then falls"), (130, 1.3, "hops then falls"),  # a lunge
    (int(STAND_FRACTION * 1000), 0.2, "standing"), (int(STAND_FRACTION * 1000) - 1, 0.2, "falling"),
    (12, 0.01, "falling"), (1000, -0.5, "standing"),
])
def test_classify_episode_thresholds(length, distance, expected):
    assert classify_episode(length, distance) == expected


def test_classify_needs_a_distance():
    with pytest.raises(ValueError, match="distance must be finite"):
        classify_episode(1000, float("nan"))


def test_describe_takes_the_majority_and_the_means():
    b = describe(np.array([1000.0, 990.0, 40.0]), np.array([1000, 1000, 30]), np.array([0.3, 0.5, 0.1]),
                 {"alive": 676.7})
    assert b.label == "standing" and b.mean_length == pytest.approx(2030 / 3)
    assert b.mean_distance == pytest.approx(0.3) and b.reward_parts == {"alive": 676.7}


def test_best_evaluation_behaviour_of_a_run(tmp_path):
    config = TrainConfig(env_id="HopperBulletEnv-v0", total_steps=300, warmup_steps=400, eval_every=100,
                         eval_episodes=2, buffer_size=500, checkpoint_every=0)
    run = train(config, progress=False)
    b = best_evaluation_behaviour(run)
    k = run.best_index
    assert b is not None and b.label in ("hopping", "standing", "falling")
    assert b.mean_return == pytest.approx(run.best)
    assert b.mean_length == pytest.approx(run.eval_lengths[k].mean())
    assert b.reward_parts["alive"] == pytest.approx(run.eval_reward_parts["alive"][k])
    old = RunResult(config=config.to_dict())
    old.add_evaluation(100, np.array([5.0, 6.0]))
    assert best_evaluation_behaviour(old) is None  # written before the measurements existed


def _hopper_run(seed: int, lengths: list[list[int]], distances: list[list[float]], **config) -> RunResult:
    """A synthetic Hopper run file: one evaluation per row, returns equal to the lengths."""
    run = RunResult(config=TrainConfig(env_id="HopperBulletEnv-v0", seed=seed, **config).to_dict())
    for k, (n, d) in enumerate(zip(lengths, distances)):
        run.add_evaluation(2_000 * (k + 1), np.asarray(n, float), np.asarray(n), np.asarray(d),
                           {"alive": np.asarray(n, float)})
    run.status = "complete"
    return run


def test_behaviour_table_classifies_each_runs_best_evaluation(tmp_path):
    from ddpg_lib.experiments.reporting import behaviour_counts, behaviour_rows, write_behaviour_table
    from ddpg_lib.run.config import with_preset

    standing = _hopper_run(0, [[100, 100], [1000, 1000]], [[2.0, 2.0], [0.4, 0.5]])  # best: the 2nd evaluation
    hopping = _hopper_run(1, [[400, 600]], [[1.5, 1.2]], algo="ddpg_per")
    preset = RunResult(config=with_preset("td3-repo", env_id="HopperBulletEnv-v0", seed=2).to_dict())
    preset.add_evaluation(2_000, np.array([30.0]), np.array([30]), np.array([0.1]), {})
    pendulum = RunResult(config=TrainConfig().to_dict())
    pendulum.add_evaluation(2_000, np.array([1000.0]), np.array([1000]), np.array([np.nan]), {})
    rows = behaviour_rows([hopping, pendulum, preset, standing])
    assert [(r["algo"], r["setting"], r["seed"], r["behaviour"]) for r in rows] == [
        ("ddpg", "defaults", 0, "standing"), ("ddpg", "preset td3-repo", 2, "falling"),
        ("ddpg_per", "defaults", 1, "hops then falls")]
    assert rows[0]["step"] == 4_000 and rows[0]["forward (m)"] == 0.45 and rows[0]["reward parts"] == "alive +1000.0"
    assert behaviour_counts(rows)[("ddpg", "defaults")] == {"hopping": 0, "hops then falls": 0, "standing": 1,
                                                            "falling": 0}
    text = write_behaviour_table(tmp_path, [standing, hopping, preset]).read_text()
    assert "| HopperBulletEnv-v0 | DDPG + PER | defaults | 0 | 1 | 0 | 0 | 1 |" in text
    assert "at least 1 m forward" in text
    mujoco = _hopper_run(0, [[950, 950]], [[3.0, 2.5]])
    mujoco.config = {**mujoco.config, "env_id": "Hopper-v5"}
    text = write_behaviour_table(tmp_path, [standing, mujoco]).read_text()  # a count per task, never merged
    assert "| HopperBulletEnv-v0 | DDPG | defaults | 0 | 0 | 1 | 0 | 1 |" in text
    assert "| Hopper-v5 | DDPG | defaults | 1 | 0 | 0 | 0 | 1 |" in text
    assert write_behaviour_table(tmp_path, [pendulum]) is None  # no run with the measurements
