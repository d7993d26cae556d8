"""The critic's losses: squared TD error (DDPG, PER), Huber (LAP) and PAL.

Introduced in ``notebooks/06_lap_pal``. Every loss takes the TD errors ``delta_i = y_i - Q(s_i, a_i)``
of a minibatch (shape ``(B, 1)``) and returns a scalar to minimise.

Fujimoto, Meger & Precup (2020), "An Equivalence between Loss Functions and Non-Uniform Sampling in
Experience Replay": sampling transition ``i`` with probability ``P(i)`` and minimising loss ``L`` has
the same expected gradient as sampling uniformly and minimising ``N P(i) L`` (with ``N P(i)`` held
constant). Prioritising squared errors by ``|delta|^alpha`` therefore minimises, in expectation, a loss
of order ``|delta|^(2 + alpha)``: it chases outliers. LAP and PAL are their fix:

* **LAP** samples with ``p_i = max(|delta_i|, kappa)^alpha`` (:func:`ddpg_lib.core.replay.lap_priorities`)
  and minimises the Huber loss with threshold ``kappa``, without importance weights: errors beyond
  ``kappa`` get the L1 gradient, which the priority multiplies back up to ``|delta|^alpha``.
* **PAL** samples uniformly and minimises the loss whose gradient equals LAP's expected one
  (:func:`pal_loss`): the same training signal with no sum tree at all.

Which algorithm uses which loss is its record's (:mod:`ddpg_lib.core.algorithms`, ``Algorithm.critic_loss``).
"""

from __future__ import annotations

from collections.abc import Callable

import torch

CriticLoss = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]  # (td_errors, weights) -> loss


def squared_td_loss(td_error: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
    """``mean_i w_i delta_i^2``: DDPG's critic loss (``w = 1``) and PER's importance-weighted one."""
    return (weights * td_error.pow(2)).mean()


def huber_loss(td_error: torch.Tensor, kappa: float = 1.0) -> torch.Tensor:
    """LAP's critic loss, ``mean_i H(delta_i)`` with

        H(delta) = delta^2 / 2                     for |delta| <= kappa
                   kappa * (|delta| - kappa / 2)   beyond,

    so that ``dH/d delta`` is ``delta`` inside and ``kappa * sign(delta)`` outside.
    """
    abs_td = td_error.abs()
    return torch.where(abs_td <= kappa, 0.5 * td_error.pow(2), kappa * (abs_td - 0.5 * kappa)).mean()


def pal_loss(td_error: torch.Tensor, alpha: float = 0.4, kappa: float = 1.0) -> torch.Tensor:
    """PAL's critic loss (Fujimoto et al., 2020), for uniformly sampled transitions:

        L_PAL(delta) = kappa^alpha * delta^2 / 2                    for |delta| < kappa
                       kappa * |delta|^(1 + alpha) / (1 + alpha)    beyond,

    divided by ``lambda = mean_i max(|delta_i|, kappa)^alpha`` of the batch (held constant). Its
    gradient ``kappa^alpha delta`` inside and ``kappa |delta|^alpha sign(delta)`` outside is LAP's
    priority times LAP's Huber gradient, so uniform sampling with this loss has LAP's expected
    gradient (``lambda`` is LAP's mean priority, the normaliser of its sampling probabilities).
    """
    abs_td = td_error.abs()
    inside = kappa ** alpha * 0.5 * td_error.pow(2)
    outside = kappa * abs_td.pow(1.0 + alpha) / (1.0 + alpha)
    mean_priority = abs_td.detach().clamp(min=kappa).pow(alpha).mean()
    return torch.where(abs_td < kappa, inside, outside).mean() / mean_priority
