"""Environments through make_env, the config's defaults and validation, beta schedules."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ddpg_lib import TrainConfig, make_env
from ddpg_lib.core.schedules import parse_schedule
from ddpg_lib.run.envs import SUPPORTED_IDS, env_dims


@pytest.mark.parametrize("env_id, obs_dim, act_dim, high", [
    ("InvertedPendulumBulletEnv-v0", 5, 1, 1.0),
    ("HopperBulletEnv-v0", 15, 3, 1.0),
    ("InvertedPendulum-v5", 4, 1, 3.0),
    ("Hopper-v5", 11, 3, 1.0),
])
def test_make_env_dimensions_and_time_limit(env_id, obs_dim, act_dim, high):
    env = make_env(env_id, seed=0)
    assert env_dims(env) == (obs_dim, act_dim)
    assert env.spec.max_episode_steps == 1000
    np.testing.assert_array_equal(env.action_space.high, np.full(act_dim, high, np.float32))
    env.close()


@pytest.mark.parametrize("env_id", ["HopperBulletEnv-v0", "Hopper-v5"])
def test_seeding_covers_reset_and_action_space(env_id):
    def first(seed):
        env = make_env(env_id, seed=seed)
        obs, _ = env.reset()
        sample = env.action_space.sample()
        env.close()
        return obs, sample

    (o1, a1), (o2, a2), (_, a3) = first(3), first(3), first(4)
    np.testing.assert_array_equal(o1, o2)
    np.testing.assert_array_equal(a1, a2)
    assert not np.array_equal(a1, a3)


def test_an_id_gymnasium_cannot_make_is_refused_naming_it_and_the_known_ones():
    with pytest.raises(ValueError, match="'Nope-v0': gymnasium has no environment") as err:
        make_env("Nope-v0")
    assert "HopperBulletEnv-v0" in str(err.value) and "Hopper-v5" in str(err.value)
    assert len(SUPPORTED_IDS) == len(set(SUPPORTED_IDS))
    with pytest.raises(TypeError, match="env_id must be a gymnasium id"):
        TrainConfig(env_id=7)


def test_a_discrete_action_space_is_refused_naming_the_task():
    with pytest.raises(ValueError, match=r"continuous actions.*'CartPole-v1' has Discrete\(2\)"):
        env_dims(make_env("CartPole-v1"))


def test_a_classic_control_task_is_made_without_a_simulator_package():
    env = make_env("Pendulum-v1", seed=0)
    assert env_dims(env) == (3, 1) and env.spec.max_episode_steps == 200


def test_defaults_are_the_protocol():
    c = TrainConfig()
    assert (c.env_id, c.algo, c.seed, c.total_steps, c.eval_every, c.eval_episodes) == \
        ("InvertedPendulumBulletEnv-v0", "ddpg", 0, 100_000, 2_000, 10)
    assert (c.batch_size, c.buffer_size, c.gamma, c.tau) == (64, 1_000_000, 0.99, 0.001)
    assert (c.actor_lr, c.critic_lr, c.critic_weight_decay) == (1e-4, 1e-3, 1e-2)
    assert (c.noise, c.noise_std, c.ou_theta, c.ou_sigma) == ("gaussian", 0.1, 0.15, 0.2)
    assert (c.alpha, c.eps, c.beta_schedule, c.learning_starts) == (0.6, 1e-6, "constant:0", 64)
    assert (c.warmup_steps, c.batch_norm) == (10_000, False)  # chosen by the ablation (README)


@pytest.mark.parametrize("field, value", [
    ("env_id", "Nope-v0"), ("algo", "td3"), ("noise", "pink"), ("device", "tpu"),
    ("total_steps", 0), ("eval_every", -1), ("batch_size", 0), ("buffer_size", 1.5), ("seed", -1),
    ("gamma", 1.5), ("tau", 0.0), ("actor_lr", 0.0), ("alpha", -0.1), ("eps", 0.0), ("noise_std", -1.0),
    ("beta_schedule", "linear:0"), ("beta_schedule", "constant:2"), ("beta_schedule", "cosine:0:1"),
    ("batch_norm", "yes"), ("warmup_steps", -5),
])
def test_bad_config_values_name_the_field(field, value):
    with pytest.raises((ValueError, TypeError), match=field):
        TrainConfig(**{field: value})


def test_from_dict_round_trip_and_unknown_keys():
    c = TrainConfig(env_id="Hopper-v5", algo="ddpg_per", beta_schedule="linear:0.6:1")
    assert TrainConfig.from_dict(c.to_dict()) == c
    with pytest.raises(ValueError, match="unknown TrainConfig fields"):
        TrainConfig.from_dict({**c.to_dict(), "learning_rate": 1.0})
    assert {f.name for f in dataclasses.fields(TrainConfig)} >= {
        "env_id", "algo", "seed", "total_steps", "eval_every", "eval_episodes", "batch_size", "buffer_size",
        "gamma", "tau", "actor_lr", "critic_lr", "critic_weight_decay", "noise", "noise_std", "alpha", "eps",
        "beta_schedule", "learning_starts", "warmup_steps", "batch_norm", "device", "checkpoint_every"}


def test_beta_schedules():
    assert parse_schedule("constant:0")(500, 1000) == 0.0
    lin = parse_schedule("linear:0.6:1")
    assert lin(0, 1000) == 0.6 and lin(500, 1000) == pytest.approx(0.8) and lin(1000, 1000) == 1.0
    assert lin(5000, 1000) == 1.0
    assert parse_schedule("linear:0:0.1")(250, 1000) == pytest.approx(0.025)
    for bad in ["", "linear", "linear:a:b", "constant:0:1", "linear:0:1.2", 3]:
        with pytest.raises((ValueError, TypeError), match="beta_schedule"):
            parse_schedule(bad)
