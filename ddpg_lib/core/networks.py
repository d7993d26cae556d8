"""Actor and critic networks of the DDPG paper (Lillicrap et al., 2016, Sec. 7 "Experiment details").

Introduced in ``notebooks/02_ddpg_pendulum``.

* Actor  mu(s):   obs -> 400 ReLU -> 300 ReLU -> act, tanh (so actions lie in [-1, 1]).
* Critic Q(s, a): obs -> 400 ReLU; concatenate a; -> 300 ReLU -> 1.
* Initialisation: the last layer's weights and biases from U(-3e-3, 3e-3), so initial outputs are
  near zero; every other layer from U(-1/sqrt(f), 1/sqrt(f)) with f the layer's fan-in.
* ``final_init="torch"`` keeps PyTorch's default init of the output layers instead,
  U(-1/sqrt(300), 1/sqrt(300)) = U(-0.058, 0.058) (sfujim/TD3's ``DDPG.py``; the ``td3-repo`` preset).
* ``batch_norm=True``: the paper's low-dimensional setup, batch normalisation on the state input
  and after every hidden layer of the actor, and in the critic on the state input and the layer
  before the action enters.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from ddpg_lib.core.speedups import DirectSequential
from ddpg_lib.core.validation import choice

HIDDEN = (400, 300)
FINAL_INIT = 3e-3


def fan_in_uniform_(layer: nn.Linear) -> nn.Linear:
    """U(-1/sqrt(fan_in), 1/sqrt(fan_in)) for weights and biases."""
    bound = 1.0 / math.sqrt(layer.in_features)
    nn.init.uniform_(layer.weight, -bound, bound)
    nn.init.uniform_(layer.bias, -bound, bound)
    return layer


def final_uniform_(layer: nn.Linear) -> nn.Linear:
    """U(-3e-3, 3e-3) for weights and biases of an output layer."""
    nn.init.uniform_(layer.weight, -FINAL_INIT, FINAL_INIT)
    nn.init.uniform_(layer.bias, -FINAL_INIT, FINAL_INIT)
    return layer


def output_layer(in_features: int, out_features: int, final_init: str) -> nn.Linear:
    """The last layer: ``small`` init (the paper's U(-3e-3, 3e-3)) or PyTorch's ``torch`` default."""
    choice("final_init", final_init, ("small", "torch"))
    layer = nn.Linear(in_features, out_features)
    return final_uniform_(layer) if final_init == "small" else layer


def _norm(width: int, enabled: bool) -> nn.Module:
    return nn.BatchNorm1d(width) if enabled else nn.Identity()


class Actor(nn.Module):
    """Deterministic policy mu(s) in [-1, 1]^act_dim; the agent rescales to the action bounds."""

    def __init__(self, obs_dim: int, act_dim: int, batch_norm: bool = False, final_init: str = "small") -> None:
        super().__init__()
        h1, h2 = HIDDEN
        # DirectSequential: nn.Sequential without the per-layer call overhead (ddpg_lib/core/speedups.py).
        self.net = DirectSequential(
            _norm(obs_dim, batch_norm),
            fan_in_uniform_(nn.Linear(obs_dim, h1)), _norm(h1, batch_norm), nn.ReLU(),
            fan_in_uniform_(nn.Linear(h1, h2)), _norm(h2, batch_norm), nn.ReLU(),
            output_layer(h2, act_dim, final_init), nn.Tanh(),
        )

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.net(obs)


class Critic(nn.Module):
    """Action value Q(s, a), shape (batch, 1); the action joins at the second hidden layer.

    The second layer is the paper's Linear(400 + act_dim, 300) on the concatenation [h, a], stored
    as its two blocks: ``W [h; a] + b = W_h h + W_a a + b``. Same function, same initialisation
    (fan-in 400 + act_dim), but the actor's gradient dQ/da then flows only through the small
    ``W_a`` block instead of through a full (batch x 403) input gradient.
    """

    def __init__(self, obs_dim: int, act_dim: int, batch_norm: bool = False, final_init: str = "small") -> None:
        super().__init__()
        h1, h2 = HIDDEN
        self.obs_layer = DirectSequential(
            _norm(obs_dim, batch_norm),
            fan_in_uniform_(nn.Linear(obs_dim, h1)), _norm(h1, batch_norm), nn.ReLU(),
        )
        self.joint_obs = nn.Linear(h1, h2)  # W_h and the bias b
        self.joint_action = nn.Linear(act_dim, h2, bias=False)  # W_a
        bound = 1.0 / math.sqrt(h1 + act_dim)
        for param in (self.joint_obs.weight, self.joint_obs.bias, self.joint_action.weight):
            nn.init.uniform_(param, -bound, bound)
        self.out = output_layer(h2, 1, final_init)

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        h = self.obs_layer(obs)
        h = torch.relu(self.joint_obs(h) + self.joint_action(action))
        return self.out(h)
