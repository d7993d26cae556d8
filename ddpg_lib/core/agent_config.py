"""The agent's own settings: what :class:`~ddpg_lib.core.agent.DDPG` reads, and nothing about runs.

Networks (batch norm, the output layers' init), the two Adam optimisers (learning rates, the critic's
L2 decay and its scope), the Bellman target and the soft update (gamma, tau), the critic's loss (by
algorithm; LAP and PAL use their priority floor kappa as the Huber threshold), the exploration noise and
the device. Defaults are the report's protocol. A run's config
(:mod:`ddpg_lib.run.config`) holds these fields among its own and gives them to the agent with its
``agent_config()``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from ddpg_lib.core.algorithms import ALGORITHMS
from ddpg_lib.core.validation import choice, number, strict_flag

NOISES = ("gaussian", "ou")
DEVICES = ("auto", "cpu", "cuda")
FINAL_INITS = ("small", "torch")
# The bounds of the agent's numbers (a run's config checks the same fields against the same table).
AGENT_NUMBER_BOUNDS = {
    "gamma": dict(ge=0.0, le=1.0), "tau": dict(gt=0.0, le=1.0), "actor_lr": dict(gt=0.0, le=1.0),
    "critic_lr": dict(gt=0.0, le=1.0), "critic_weight_decay": dict(ge=0.0, le=1.0),
    "noise_std": dict(ge=0.0, le=100.0), "ou_theta": dict(ge=0.0, le=100.0), "ou_sigma": dict(ge=0.0, le=100.0),
    "lap_alpha": dict(ge=0.0, le=10.0), "lap_min_priority": dict(gt=0.0, le=1e6)}
AGENT_FLAGS = ("batch_norm", "critic_decay_biases")
AGENT_CHOICES = {"noise": NOISES, "device": DEVICES, "final_init": FINAL_INITS}


@dataclass(frozen=True)
class AgentConfig:
    """DDPG's hyperparameters (Lillicrap et al., 2016, as the report sets them), checked at construction."""

    algo: str = "ddpg"
    """Which critic loss the agent trains with: ``ALGORITHMS[algo]`` (squared TD error, LAP's Huber, PAL's)."""
    gamma: float = 0.99
    """Discount factor of the Bellman target y = r + gamma * (1 - terminated) * Q'(s', mu'(s'))."""
    tau: float = 0.001
    """Soft target update rate: theta' <- tau * theta + (1 - tau) * theta'."""
    actor_lr: float = 1e-4
    critic_lr: float = 1e-3
    critic_weight_decay: float = 1e-2
    """L2 weight decay of the critic's weight matrices (its biases too with ``critic_decay_biases``)."""
    critic_decay_biases: bool = False
    batch_norm: bool = False
    final_init: str = "small"
    """Output layers' init: ``small`` (U(-3e-3, 3e-3)) or ``torch`` (nn.Linear's default)."""
    noise: str = "gaussian"
    noise_std: float = 0.1
    ou_theta: float = 0.15
    ou_sigma: float = 0.2
    lap_alpha: float = 0.4
    """LAP and PAL: the priority exponent (PAL's loss scales with it)."""
    lap_min_priority: float = 1.0
    """LAP and PAL: the priority floor kappa, which is also the Huber loss's threshold."""
    device: str = "cpu"

    def __post_init__(self) -> None:
        check_agent_fields(self)


def check_agent_fields(config: Any) -> None:
    """``ValueError``/``TypeError`` naming the first of the agent's fields of ``config`` that is out of range
    (an :class:`AgentConfig`, or a run's config, which holds the same fields)."""
    choice("algo", config.algo, tuple(ALGORITHMS))
    for name, allowed in AGENT_CHOICES.items():
        choice(name, getattr(config, name), allowed)
    for name, bounds in AGENT_NUMBER_BOUNDS.items():
        number(name, getattr(config, name), **bounds)
    for name in AGENT_FLAGS:
        strict_flag(name, getattr(config, name))


def agent_fields() -> tuple[str, ...]:
    """The names of :class:`AgentConfig`'s fields."""
    return tuple(f.name for f in dataclasses.fields(AgentConfig))
