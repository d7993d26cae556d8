"""The report's evaluation protocol: noiseless episodes on a separate, separately seeded environment."""

from __future__ import annotations

from typing import Protocol

import gymnasium as gym
import numpy as np


class Policy(Protocol):
    def act(self, obs: np.ndarray, explore: bool = True) -> np.ndarray: ...


TRAIN_STREAM, EVAL_STREAM, SETUP_STREAM = 0, 1, 2


def episode_seed(run_seed: int, stream: int, index: int) -> int:
    """A reset seed for episode ``index`` of ``stream`` (training, evaluation, or the one reset at
    environment creation) of run ``run_seed``.

    Derived with ``np.random.SeedSequence`` so that streams and runs never share seeds; seeding every
    reset makes each episode reproducible on its own, which is what lets a run resume exactly.
    """
    return int(np.random.SeedSequence([run_seed, stream, index]).generate_state(1)[0])


def evaluate(agent: Policy, env: gym.Env, episodes: int = 10, seed: int = 0,
             first_episode: int = 0) -> np.ndarray:
    """Returns of ``episodes`` episodes of ``agent.act(obs, explore=False)`` on ``env``.

    Episode ``k`` is reset with ``episode_seed(seed, EVAL_STREAM, first_episode + k)``; an episode ends at
    termination or at the environment's time limit (1000 steps for every supported task).
    """
    returns = np.empty(episodes)
    for k in range(episodes):
        obs, _ = env.reset(seed=episode_seed(seed, EVAL_STREAM, first_episode + k))
        total, done = 0.0, False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(agent.act(obs, explore=False))
            total += float(reward)
            done = terminated or truncated
        returns[k] = total
    return returns
