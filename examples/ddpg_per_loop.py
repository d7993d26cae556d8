"""DDPG with prioritized experience replay in one loop, over ``ddpg_lib.core`` alone.

The pseudocode of lessons 02 and 03 (Lillicrap et al., 2016, Algorithm 1; Schaul et al., 2015,
Algorithm 1), with the report's hyperparameters: act, store, sample by
priority, update, reprioritise. The library's ``train`` adds checkpoints, exact resume, per-episode
seeds and run files around the same pieces; this file is the place to start reading.

    python examples/ddpg_per_loop.py                       # InvertedPendulum-v5, 100k steps (~8 min)
    python examples/ddpg_per_loop.py --total-steps 20000 --env-id Hopper-v5
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np
import torch

from ddpg_lib.core.agent import DDPG
from ddpg_lib.core.agent_config import AgentConfig
from ddpg_lib.core.replay import PrioritizedReplayBuffer
from ddpg_lib.core.schedules import parse_schedule

# The report's protocol beside the agent's own settings (AgentConfig's defaults: gamma 0.99, tau 0.001,
# Adam 1e-4 / 1e-3 with L2 1e-2 on the critic's weights, Gaussian noise 0.1).
BATCH_SIZE, BUFFER_SIZE = 64, 1_000_000
ALPHA, EPS, BETA_SCHEDULE = 0.6, 1e-6, "constant:0"  # PER: p_i = |delta_i| + eps, P(i) ~ p_i^alpha, beta(t)


def evaluate(agent: DDPG, env: gym.Env, episodes: int, seed: int) -> float:
    """Mean return of the deterministic policy mu(s), no exploration noise."""
    returns = []
    for k in range(episodes):
        obs, _ = env.reset(seed=seed + k)
        done, total = False, 0.0
        while not done:
            obs, reward, terminated, truncated, _ = env.step(agent.act(obs, explore=False))
            total += float(reward)
            done = terminated or truncated
        returns.append(total)
    return float(np.mean(returns))


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env-id", default="InvertedPendulum-v5")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--total-steps", type=int, default=100_000)
    parser.add_argument("--warmup-steps", type=int, default=10_000)  # random actions, no updates
    parser.add_argument("--eval-every", type=int, default=2_000)
    parser.add_argument("--eval-episodes", type=int, default=10)
    args = parser.parse_args(argv)
    torch.set_num_threads(1)  # 400-300 networks at batch 64: one thread is fastest
    torch.manual_seed(args.seed)  # the networks' initial weights
    env, eval_env = gym.make(args.env_id), gym.make(args.env_id)
    obs_dim, act_dim = env.observation_space.shape[0], env.action_space.shape[0]
    agent = DDPG(obs_dim, act_dim, env.action_space.low, env.action_space.high, AgentConfig(), seed=args.seed)
    buffer = PrioritizedReplayBuffer(BUFFER_SIZE, obs_dim, act_dim, alpha=ALPHA, eps=EPS, seed=args.seed)
    beta = parse_schedule(BETA_SCHEDULE)  # beta(t): how much of the sampling bias to undo

    obs, _ = env.reset(seed=args.seed)
    for step in range(args.total_steps):
        # act: uniformly at random during the warm-up, then mu(s) + Gaussian noise
        action = agent.random_action() if step < args.warmup_steps else agent.act(obs)
        next_obs, reward, terminated, truncated, _ = env.step(action)
        # store with the largest priority so far; only a true terminal state stops the bootstrap
        buffer.add(obs, action, float(reward), next_obs, terminated)
        obs = next_obs if not (terminated or truncated) else env.reset()[0]

        if step >= args.warmup_steps:
            # sample i with P(i) = p_i^alpha / sum_k p_k^alpha; w_i = (N P(i))^-beta / max_j w_j
            batch = buffer.sample(BATCH_SIZE, beta=beta(step, args.total_steps))
            # y = r + gamma (1 - terminated) Q'(s', mu'(s')); critic on w * delta^2; actor on -Q(s, mu(s));
            # theta' <- tau theta + (1 - tau) theta'
            stats = agent.update(batch)
            # new priorities p_i = |delta_i| + eps for the sampled transitions
            buffer.update_priorities(batch.indices, stats.td_errors)

        if (step + 1) % args.eval_every == 0:
            mean = evaluate(agent, eval_env, args.eval_episodes, seed=10_000 + step)
            print(f"step {step + 1:>7}  evaluation return {mean:8.1f}  buffer {len(buffer)}", flush=True)


if __name__ == "__main__":
    main()
