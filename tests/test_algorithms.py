"""The algorithm registry: one record per algorithm, and what follows from a record alone."""

from __future__ import annotations

import numpy as np
import pytest

from ddpg_lib import LossAdjustedReplayBuffer, PrioritizedReplayBuffer, ReplayBuffer, RunResult, TrainConfig, train
from ddpg_lib.core.algorithms import (
    ALGORITHMS,
    Algorithm,
    per_buffer,
    register_algorithm,
    squared_critic_loss,
    unregister_algorithm,
)
from ddpg_lib.core.losses import squared_td_loss
from ddpg_lib.core.replay import PriorityRule
from ddpg_lib.experiments import Experiment, markdown_table, run_id
from ddpg_lib.experiments.cells import group_runs
from ddpg_lib.experiments.grids import PENDULUM
from ddpg_lib.experiments.naming import cell_label
from ddpg_lib.experiments.reporting import table_rows

OBS, ACT = 3, 1


def test_the_four_built_in_records():
    assert list(ALGORITHMS) == ["ddpg", "ddpg_per", "ddpg_lap", "ddpg_pal"]
    assert [a.label for a in ALGORITHMS.values()] == ["DDPG", "DDPG + PER", "DDPG + LAP", "DDPG + PAL"]
    assert [a for a, record in ALGORITHMS.items() if record.importance_weights] == ["ddpg_per"]
    buffers = {algo: ALGORITHMS[algo].make_buffer(TrainConfig(algo=algo, buffer_size=10), OBS, ACT, 0)
               for algo in ALGORITHMS}
    assert {algo: type(buf) for algo, buf in buffers.items()} == {
        "ddpg": ReplayBuffer, "ddpg_per": PrioritizedReplayBuffer, "ddpg_lap": LossAdjustedReplayBuffer,
        "ddpg_pal": ReplayBuffer}
    assert ALGORITHMS["ddpg_per"].critic_loss(TrainConfig(algo="ddpg_per")) is squared_td_loss
    schedules = ("constant:0", "linear:0:1")
    assert {a: r.grid_schedules(schedules) for a, r in ALGORITHMS.items()} == {
        "ddpg": ("constant:0",), "ddpg_per": schedules, "ddpg_lap": ("constant:0",), "ddpg_pal": ("constant:0",)}
    assert [r.beta_tag("linear:0:1") for r in ALGORITHMS.values()] == [None, "beta-linear_0_1", None, None]


def test_beta_schedules_are_used_or_refused_as_each_record_says():
    assert "__beta-linear_0_1__" in run_id(TrainConfig(algo="ddpg_per", beta_schedule="linear:0:1"))
    for algo in ("ddpg", "ddpg_lap", "ddpg_pal"):  # no importance weights: a schedule would change nothing
        TrainConfig(algo=algo, beta_schedule="constant:0")
        with pytest.raises(ValueError, match=f"beta_schedule='constant:0.5' needs an algo .*'ddpg_per'.*{algo}"):
            TrainConfig(algo=algo, beta_schedule="constant:0.5")
    with pytest.raises(ValueError, match="beta_schedule must be"):
        TrainConfig(algo="ddpg_lap", beta_schedule="cosine")  # parsed for every algorithm


def test_a_record_and_the_registry_refuse_what_would_break_runs():
    good = dict(name="ddpg_x", label="DDPG + x", make_buffer=per_buffer, critic_loss=squared_critic_loss)
    for field, value, error, match in [
            ("name", "DDPG_X", ValueError, "name must be lowercase"), ("name", "ddpg__x", ValueError, "name"),
            ("name", "", ValueError, "name"), ("name", 3, ValueError, "name"), ("label", " ", ValueError, "label"),
            ("make_buffer", "per", TypeError, "make_buffer must be callable"),
            ("critic_loss", None, TypeError, "critic_loss must be callable"),
            ("importance_weights", 1, TypeError, "importance_weights")]:
        with pytest.raises(error, match=match):
            Algorithm(**{**good, field: value})
    with pytest.raises(TypeError, match="algorithm must be an Algorithm"):
        register_algorithm(good)
    with pytest.raises(ValueError, match="'ddpg_per' is registered already"):
        register_algorithm(Algorithm(**{**good, "name": "ddpg_per"}))
    with pytest.raises(ValueError, match="label 'DDPG \\+ PER' is taken by 'ddpg_per'"):
        register_algorithm(Algorithm(**{**good, "label": "DDPG + PER"}))
    with pytest.raises(ValueError, match="'ddpg_lap' is built in"):
        unregister_algorithm("ddpg_lap")
    with pytest.raises(ValueError, match="name must be one of"):
        unregister_algorithm("ddpg_x")
    with pytest.raises(TypeError):
        ALGORITHMS["ddpg_x"] = Algorithm(**good)  # read-only: register_algorithm checks first
    assert "ddpg_x" not in ALGORITHMS


# -- a sixth algorithm is one record -----------------------------------------------------------------------
TOY_RULE = PriorityRule(alpha=1.0, eps=1e-3)  # proportional to |delta|, a rule no built-in algorithm has


@pytest.fixture
def toy():
    """``ddpg_toy``: PER's sum tree with its own priority rule and an importance-weighted L1 critic loss,
    registered for one test. ``seen`` records what the run built and every batch's smallest weight."""
    seen: dict[str, list] = {"buffers": [], "min_weights": []}

    def toy_buffer(config, obs_dim, act_dim, seed):
        buffer = PrioritizedReplayBuffer(config.buffer_size, obs_dim, act_dim, seed=seed, rule=TOY_RULE)
        seen["buffers"].append(buffer)
        return buffer

    def toy_loss(config):
        def loss(td_error, weights):  # mean_i w_i |delta_i|
            seen["min_weights"].append(float(weights.min()))
            return (weights * td_error.abs()).mean()
        return loss

    record = register_algorithm(Algorithm("ddpg_toy", "DDPG + toy", toy_buffer, toy_loss, importance_weights=True))
    yield record, seen
    unregister_algorithm("ddpg_toy")


def test_a_registered_toy_algorithm_trains_and_is_named_labelled_and_gridded(toy, tmp_path):
    record, seen = toy
    tiny = (("total_steps", 300), ("warmup_steps", 100), ("batch_size", 16), ("buffer_size", 500))
    config = TrainConfig(env_id=PENDULUM, algo="ddpg_toy", beta_schedule="linear:0:1", eval_every=150,
                         eval_episodes=1, log_every=100, **dict(tiny))
    run = train(config, progress=False)
    assert run.status == "complete" and run.config["algo"] == "ddpg_toy"
    (buffer,) = seen["buffers"]  # the run sampled from the toy's buffer, with the toy's rule ...
    assert buffer.rule == TOY_RULE and len(buffer) == 300
    assert len(seen["min_weights"]) == 300 - 100  # ... and updated with its loss, every step after the warm-up
    assert seen["min_weights"][0] == 1.0 and min(seen["min_weights"]) < 1.0  # IS weights, beta rising from 0
    assert run.log["beta"][-1] == pytest.approx(299 / 300)

    assert ALGORITHMS["ddpg_toy"].label == "DDPG + toy"
    assert run_id(config).startswith(f"{PENDULUM}__ddpg_toy__beta-linear_0_1__")
    grid = Experiment("toy", "DDPG + toy beside DDPG", envs=(PENDULUM,), algos=("ddpg", "ddpg_toy"),
                      schedules=("constant:0", "linear:0:1"), fixed=tiny, baseline="ddpg")
    assert [(c.algo, c.beta_schedule) for c in grid.configs(seeds=[0])] == [
        ("ddpg", "constant:0"), ("ddpg_toy", "constant:0"), ("ddpg_toy", "linear:0:1")]
    assert cell_label(config, grid) == ("InvertedPendulum", "DDPG + toy")
    baseline = RunResult(config={**run.config, "algo": "ddpg", "beta_schedule": "constant:0"}, status="complete")
    baseline.add_evaluation(300, np.array([5.0]))  # a DDPG run of the same settings, for the toy's table
    table = markdown_table(table_rows(grid, group_runs(grid, [run, baseline])))
    assert "| InvertedPendulum | DDPG + toy |" in table and "this − DDPG" in table


def test_an_unregistered_algorithm_is_refused_again(toy):
    TrainConfig(algo="ddpg_toy")
    unregister_algorithm("ddpg_toy")
    try:
        with pytest.raises(ValueError, match="algo must be one of \\['ddpg', 'ddpg_per', 'ddpg_lap', 'ddpg_pal'\\]"):
            TrainConfig(algo="ddpg_toy")
        assert "ddpg_toy" not in ALGORITHMS
    finally:
        register_algorithm(toy[0])  # for the fixture to remove
