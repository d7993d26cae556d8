"""The reference update: :meth:`ddpg_lib.core.agent.DDPG.update` as the textbook writes it.

For reading (``notebooks/02_ddpg_pendulum`` and ``03_adding_per`` print it) and for testing
(``tests/test_agent.py`` holds the agent's update equal to it): the same four steps with plain
PyTorch, none of the tricks of :mod:`ddpg_lib.core.speedups`.
"""

from __future__ import annotations

import torch

from ddpg_lib.core.agent import DDPG, UpdateStats
from ddpg_lib.core.replay import Batch


def textbook_update(agent: DDPG, batch: Batch) -> UpdateStats:
    """:meth:`DDPG.update` written as the textbook does, without the tricks of :mod:`ddpg_lib.core.speedups`.

    For reading and for testing: it computes the same update (equal to float rounding), only slower.
    """
    cfg = agent.config
    obs, action, reward, next_obs, terminated, weights = agent.batch_tensors(batch)
    with torch.no_grad():  # 1. y = r + gamma * (1 - d) * Q'(s', mu'(s'))  (n-step: gamma^k)
        next_q = agent.critic_target(next_obs, agent.actor_target(next_obs))
        y = reward + agent.bootstrap_discount(batch) * (1.0 - terminated) * next_q
    q = agent.critic(obs, action)  # 2. critic step on mean w * (y - Q(s, a))^2 (LAP, PAL: their loss)
    td_error = y - q
    critic_loss = agent.critic_loss(td_error, weights)
    agent.critic_opt.zero_grad()
    critic_loss.backward()
    agent.critic_opt.step()
    actor_loss = -agent.critic(obs, agent.actor(obs)).mean()  # 3. actor step on -mean Q(s, mu(s))
    agent.actor_opt.zero_grad()
    actor_loss.backward()
    agent.actor_opt.step()
    with torch.no_grad():  # 4. theta' <- tau * theta + (1 - tau) * theta'
        for target, online in ((agent.actor_target, agent.actor), (agent.critic_target, agent.critic)):
            for target_param, param in zip(target.parameters(), online.parameters()):
                target_param.mul_(1.0 - cfg.tau).add_(cfg.tau * param)
            for target_buf, buf in zip(target.buffers(), online.buffers()):
                target_buf.copy_(buf)
    return UpdateStats(td_error.detach().squeeze(1).numpy(), critic_loss.item(), actor_loss.item(),
                       q.detach().mean().item())
