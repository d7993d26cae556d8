"""The report's evaluation protocol: noiseless episodes on a separate, separately seeded environment.

Besides the returns, every evaluation records what the return is made of: each episode's length,
the robot's forward distance (locomotion tasks) and the reward split into its parts where the
environment exposes them. On PyBullet's Hopper the alive bonus pays about 1 per step, so a return
near 1000 can mean standing still for 1000 steps (see the README).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import gymnasium as gym
import numpy as np

from ddpg_lib.run.envs import forward_position, reward_terms
from ddpg_lib.run.seeding import EVAL_STREAM, episode_seed


class SupportsAct(Protocol):
    """Anything with ``act(obs, explore)``: a :class:`~ddpg_lib.core.agent.DDPG` agent or a loaded
    :class:`~ddpg_lib.run.policy.Policy`."""

    def act(self, obs: np.ndarray, explore: bool = True) -> np.ndarray: ...


@dataclass
class Evaluation:
    """One evaluation, one entry per episode: return, length in steps, forward distance in metres
    (NaN where the task has none) and the summed reward parts (``{part: array}``, maybe empty)."""

    returns: np.ndarray
    lengths: np.ndarray
    distances: np.ndarray
    reward_parts: dict[str, np.ndarray] = field(default_factory=dict)


def evaluate_episodes(agent: SupportsAct, env: gym.Env, episodes: int = 10, seed: int = 0,
                      first_episode: int = 0) -> Evaluation:
    """Run ``episodes`` episodes of ``agent.act(obs, explore=False)`` on ``env`` and record them.

    Episode ``k`` is reset with ``episode_seed(seed, EVAL_STREAM, first_episode + k)``; an episode ends at
    termination or at the environment's time limit (1000 steps for every supported task).
    """
    returns, lengths, distances = np.empty(episodes), np.empty(episodes, dtype=np.int64), np.empty(episodes)
    parts: dict[str, np.ndarray] = {}
    for k in range(episodes):
        obs, _ = env.reset(seed=episode_seed(seed, EVAL_STREAM, first_episode + k))
        start = forward_position(env)
        total, steps, done = 0.0, 0, False
        while not done:
            obs, reward, terminated, truncated, info = env.step(agent.act(obs, explore=False))
            total += float(reward)
            steps += 1
            for name, value in reward_terms(env, info).items():
                parts.setdefault(name, np.zeros(episodes))[k] += value
            done = terminated or truncated
        returns[k], lengths[k], distances[k] = total, steps, forward_position(env) - start
    return Evaluation(returns, lengths, distances, parts)

