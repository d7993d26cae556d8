"""DDPG: the agent, its update step and its exploration (Lillicrap et al., 2016, Algorithm 1).

Introduced in ``notebooks/02_ddpg_pendulum``; the importance-sampling weights in
``notebooks/03_adding_per``. One call of :meth:`DDPG.update` does, in this order:

1. Bellman target   y_i = r_i + gamma * (1 - terminated_i) * Q'(s'_i, mu'(s'_i))
2. critic step on   L_Q = mean_i  w_i * (y_i - Q(s_i, a_i))^2        (w_i = 1 for uniform replay;
                                                                      LAP and PAL: :mod:`ddpg_lib.core.losses`)
3. actor step on    L_mu = -mean_i Q(s_i, mu(s_i))                    (the deterministic policy gradient)
4. soft updates     theta' <- tau * theta + (1 - tau) * theta'        (both target networks)

and returns :class:`UpdateStats`: delta_i = y_i - Q(s_i, a_i) from step 2 (the TD errors that set the
new priorities) and the losses.
Only ``terminated`` masks the bootstrap: a time-limit truncation is not a terminal state. From an n-step
buffer ``r_i`` is the n-step return and ``gamma`` each transition's ``gamma^k`` (:mod:`ddpg_lib.core.nstep`).

Inside the agent, actions are in the actor's units, [-1, 1]; ``act`` returns environment units and
``update`` maps stored environment actions back, so the critic always sees [-1, 1].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
import torch
from numpy.typing import ArrayLike

from ddpg_lib.core.action_scale import ActionScale
from ddpg_lib.core.agent_config import AgentConfig
from ddpg_lib.core.algorithms import ALGORITHMS
from ddpg_lib.core.networks import Actor, Critic
from ddpg_lib.core.noise import GaussianNoise, OrnsteinUhlenbeckNoise
from ddpg_lib.core.replay import MAX_DIM, Batch
from ddpg_lib.core.speedups import FusedAdamStep, flush_denormals, soft_update_, step_on
from ddpg_lib.core.validation import finite_vector, integer, seed_value


def resolve_device(device: str) -> torch.device:
    """``auto`` picks CUDA when it is available and the CPU otherwise."""
    if device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if device == "cuda" and not torch.cuda.is_available():
        raise ValueError("device='cuda' was requested but CUDA is not available; use 'auto' or 'cpu'")
    return torch.device(device)


@dataclass(frozen=True)
class UpdateStats:
    """What one update returns: the TD errors delta_i = y_i - Q(s_i, a_i) (they set the new
    priorities), the critic's and the actor's loss, and the batch's mean Q(s_i, a_i)."""

    td_errors: np.ndarray
    critic_loss: float
    actor_loss: float
    mean_q: float


class DDPG:
    """Actor, critic, their target copies, two Adam optimisers and the exploration noise.

    Args:
        obs_dim, act_dim: sizes of the observation and action vectors.
        action_low, action_high: the environment's action bounds (arrays of ``act_dim``).
        config: the agent's own settings (:class:`~ddpg_lib.core.agent_config.AgentConfig`: ``gamma``,
            ``tau``, learning rates, noise, ...); the report's if omitted. A run passes
            its config's ``agent_config()``.
        seed: seeds the exploration noise and random warm-up actions (a run passes its own, see
            :func:`ddpg_lib.run.seeding.generator_seeds`).
            Network initialisation uses torch's global RNG: seed it with ``torch.manual_seed`` first.
    """

    def __init__(self, obs_dim: int, act_dim: int, action_low: ArrayLike, action_high: ArrayLike,
                 config: AgentConfig | None = None, seed: int | np.random.SeedSequence = 0) -> None:
        self.config = config = config if config is not None else AgentConfig()
        if not isinstance(config, AgentConfig):
            hint = "; a run's config gives it with .agent_config()" if hasattr(config, "agent_config") else ""
            raise TypeError(f"config must be an AgentConfig, got {type(config).__name__}{hint}")
        self.device = resolve_device(config.device)
        self.obs_dim, self.act_dim = integer("obs_dim", obs_dim, 1, MAX_DIM), integer("act_dim", act_dim, 1, MAX_DIM)
        self.scale = ActionScale(action_low, action_high, act_dim)
        self.action_low, self.action_high = self.scale.low, self.scale.high

        nets = dict(batch_norm=config.batch_norm, final_init=config.final_init)
        self.actor = Actor(obs_dim, act_dim, **nets).to(self.device)
        self.critic = Critic(obs_dim, act_dim, **nets).to(self.device)
        self.actor_target = Actor(obs_dim, act_dim, **nets).to(self.device)
        self.critic_target = Critic(obs_dim, act_dim, **nets).to(self.device)
        for target, online in self.target_pairs():
            target.load_state_dict(online.state_dict())
            target.requires_grad_(False)
            target.eval()
        fused = self.device.type in ("cpu", "cuda")
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=config.actor_lr, fused=fused)
        self.critic_opt = torch.optim.Adam(critic_parameter_groups(self.critic, config), lr=config.critic_lr,
                                           fused=fused)
        self.critic_loss = ALGORITHMS[config.algo].critic_loss(config)  # (td_errors, weights) -> the loss
        # The optimiser steps of update(); ``.params`` are each optimiser's parameters in its groups' order.
        self.actor_step, self.critic_step = FusedAdamStep(self.actor_opt), FusedAdamStep(self.critic_opt)
        self._online = [p for _, online in self.target_pairs() for p in online.parameters()]
        self._targets = [p for target, _ in self.target_pairs() for p in target.parameters()]
        # Batch-norm running statistics follow the online networks too (copied, not averaged).
        self._online_buffers = [b for _, online in self.target_pairs() for b in online.buffers()]
        self._target_buffers = [b for target, _ in self.target_pairs() for b in target.buffers()]

        self.rng = np.random.default_rng(seed_value("seed", seed))
        self.noise = make_noise(config, act_dim, self.rng)

    # -- acting ------------------------------------------------------------------------------------
    def act(self, obs: ArrayLike, explore: bool = True) -> np.ndarray:
        """mu(s) in environment units, plus exploration noise when ``explore``, clipped to the bounds."""
        obs_t = torch.as_tensor(finite_vector("obs", obs, self.obs_dim).reshape(1, self.obs_dim), device=self.device)
        if self.config.batch_norm:
            self.actor.eval()
        with torch.no_grad():
            unit = self.actor(obs_t)[0].cpu().numpy()
        if self.config.batch_norm:
            self.actor.train()
        action = self.scale.to_env(unit)
        if explore:
            action = action + self.scale.half_range * self.noise()
        return self.scale.clip(action)

    def random_action(self) -> np.ndarray:
        """Uniform in the action box (for warm-up steps), from the agent's own RNG."""
        return self.rng.uniform(self.action_low, self.action_high).astype(np.float32)

    # -- learning ----------------------------------------------------------------------------------
    def update(self, batch: Batch) -> UpdateStats:
        """One critic step, one actor step, one soft target update (the four steps above).

        The speed tricks live in :mod:`ddpg_lib.core.speedups`;
        :func:`ddpg_lib.core.reference.textbook_update` is the same update written with none of them, and
        the tests hold the two equal. :class:`ddpg_lib.core.compiled.CompiledUpdate` is the same update
        again with compiled gradient passes (what a run uses with ``compile_update``).
        """
        self.check_batch(batch)
        with flush_denormals():
            obs, action, reward, next_obs, terminated, weights = self.batch_tensors(batch)

            # 1. Bellman target from the target networks; terminal transitions do not bootstrap.
            with torch.no_grad():
                next_q = self.critic_target(next_obs, self.actor_target(next_obs))
                y = reward + self.bootstrap_discount(batch) * (1.0 - terminated) * next_q

            # 2. Critic: importance-weighted squared TD error (LAP: Huber, PAL: its own loss).
            q = self.critic(obs, action)
            td_error = y - q
            critic_loss = self.critic_loss(td_error, weights)
            critic_loss_value = check_finite_loss(critic_loss)
            step_on(self.critic_step, critic_loss)

            # 3. Actor: follow dQ/da through the (just updated) critic.
            actor_loss = -self.critic(obs, self.actor(obs)).mean()
            step_on(self.actor_step, actor_loss)

            # 4. Soft target updates; batch-norm running statistics are copied.
            self.update_targets()
            return UpdateStats(td_errors=td_error.detach().squeeze(1).cpu().numpy(),
                               critic_loss=critic_loss_value, actor_loss=actor_loss.item(),
                               mean_q=q.detach().mean().item())

    # -- the pieces of an update, for other versions of it (reference.py, compiled.py) ---------------
    def target_pairs(self) -> tuple[tuple[torch.nn.Module, torch.nn.Module], ...]:
        """``(target, online)`` for the actor and then the critic: mu' follows mu, Q' follows Q."""
        return (self.actor_target, self.actor), (self.critic_target, self.critic)

    def check_batch(self, batch: Batch) -> None:
        """Refuse, before any change to the agent, a ``batch`` that is not a :class:`Batch` with this
        agent's observation and action sizes (``TypeError`` / ``ValueError``), or that holds NaN or
        infinity (:func:`check_finite_batch`). The fields were checked against each other when the batch
        was built."""
        if not isinstance(batch, Batch):
            raise TypeError(f"batch must be a Batch (as ReplayBuffer.sample returns), got {type(batch).__name__}")
        if batch.obs.shape[1] != self.obs_dim or batch.action.shape[1] != self.act_dim:
            raise ValueError(f"batch.obs has {batch.obs.shape[1]} columns and batch.action {batch.action.shape[1]}; "
                             f"this agent has obs_dim={self.obs_dim} and act_dim={self.act_dim}")
        check_finite_batch(batch)

    def batch_tensors(self, batch: Batch) -> tuple[torch.Tensor, ...]:
        """``(s, a, r, s', d, w)``: the batch as tensors on the agent's device, the actions in the actor's
        units [-1, 1], rewards, terminal flags and weights as columns of shape ``(B, 1)``."""
        def t(x: np.ndarray) -> torch.Tensor:
            return torch.from_numpy(np.asarray(x)).to(self.device)  # shares memory on the CPU

        return (t(batch.obs), t(self.scale.to_unit(batch.action)), t(batch.reward[:, None]),
                t(batch.next_obs), t(batch.terminated[:, None]), t(batch.weights[:, None]))

    def bootstrap_discount(self, batch: Batch) -> float | torch.Tensor:
        """The discount of the target's bootstrap: ``gamma`` for one-step transitions, each transition's
        ``gamma^k`` as a ``(B, 1)`` column for n-step ones (:mod:`ddpg_lib.core.nstep`)."""
        if batch.discount is None:
            return self.config.gamma
        return torch.from_numpy(batch.discount[:, None]).to(self.device)

    def update_targets(self) -> None:
        """Step 4: theta' <- tau * theta + (1 - tau) * theta' for both target networks, in one fused call;
        batch-norm running statistics are copied, not averaged."""
        soft_update_(self._targets, self._online, self.config.tau)
        with torch.no_grad():
            for target_buf, buf in zip(self._target_buffers, self._online_buffers):
                target_buf.copy_(buf)

    @property
    def updates(self) -> int:
        """How many updates the agent has made: its critic optimiser's step count (every update steps it)."""
        state = self.critic_opt.state.get(self.critic_step.params[0], {})
        return int(state["step"].item()) if "step" in state else 0

    # -- persistence -------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        return {
            "actor": self.actor.state_dict(), "critic": self.critic.state_dict(),
            "actor_target": self.actor_target.state_dict(), "critic_target": self.critic_target.state_dict(),
            "actor_opt": self.actor_opt.state_dict(), "critic_opt": self.critic_opt.state_dict(),
            "rng": self.rng.bit_generator.state,
            "noise_state": getattr(self.noise, "state", None),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.actor.load_state_dict(state["actor"])
        self.critic.load_state_dict(state["critic"])
        self.actor_target.load_state_dict(state["actor_target"])
        self.critic_target.load_state_dict(state["critic_target"])
        self.actor_opt.load_state_dict(state["actor_opt"])
        self.critic_opt.load_state_dict(state["critic_opt"])
        self.rng.bit_generator.state = state["rng"]
        if state.get("noise_state") is not None:
            self.noise.state = np.asarray(state["noise_state"])


def critic_parameter_groups(critic: Critic, config: AgentConfig) -> list[dict[str, Any]]:
    """The critic's Adam groups: L2 weight decay (``critic_weight_decay``) on its weight matrices only.

    Decaying the biases as well adds a pull of every Q value towards 0: at rest the output bias b has
    mean TD error ``delta = y - Q`` of about ``lambda * b / 2`` (positive: the critic sits below its
    targets). How much that changes what a run learns is an empirical question (lesson 02 reads it in the
    logs of both simulators); ``critic_decay_biases`` decays them too. Empty groups are left out."""
    decayed = (lambda p: True) if config.critic_decay_biases else (lambda p: p.ndim >= 2)
    groups = [{"params": [p for p in critic.parameters() if decayed(p)], "weight_decay": config.critic_weight_decay},
              {"params": [p for p in critic.parameters() if not decayed(p)], "weight_decay": 0.0}]
    return [g for g in groups if g["params"]]


def make_noise(config: AgentConfig, act_dim: int, rng: np.random.Generator) -> GaussianNoise | OrnsteinUhlenbeckNoise:
    """The exploration noise ``config.noise`` names (``gaussian`` or ``ou``), drawing from ``rng``."""
    if config.noise == "gaussian":
        return GaussianNoise(act_dim, config.noise_std, rng)
    return OrnsteinUhlenbeckNoise(act_dim, config.ou_theta, config.ou_sigma, rng)


def check_finite_loss(critic_loss: torch.Tensor) -> float:
    """The loss as a float; refuses a non-finite one before any optimiser step, so the agent stays as it was."""
    value = critic_loss.item()
    if not math.isfinite(value):
        raise FloatingPointError("the critic loss is not finite; the networks have diverged (try smaller "
                                 "learning rates); the agent is left as it was before this update")
    return value


def check_finite_batch(batch: Batch) -> None:
    """Raise ``ValueError`` naming the first field of ``batch`` that holds NaN or infinity.

    A finite sum of the sums proves every value finite (NaN and infinity propagate through sums), so
    the field-by-field search runs only when the sum is not finite: a bad value, or an overflow.
    Every field of :class:`Batch` is looked at (``indices``, integers, are finite by construction)."""
    names = [f.name for f in fields(Batch) if getattr(batch, f.name) is not None]  # discount may be None
    with np.errstate(over="ignore", invalid="ignore"):  # an overflowing or NaN sum is expected here
        if math.isfinite(sum(float(getattr(batch, name).sum()) for name in names)):
            return
    for name in names:
        if not np.isfinite(getattr(batch, name)).all():
            raise ValueError(f"batch.{name} holds NaN or infinite values; the agent was not updated")
