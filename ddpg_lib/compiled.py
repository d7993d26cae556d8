"""The update with its forward and backward passes compiled: ``TrainConfig(compile_update=True)``.

The four steps of :meth:`ddpg_lib.agent.DDPG.update`, with the two gradient computations written as
functions of the parameters (``torch.func.functional_call`` and ``grad_and_value``) and compiled by
``torch.compile(fullgraph=True)``: TorchInductor fuses the element-wise work around each matmul into
generated kernels and runs each pass as one call, where eager PyTorch dispatches some hundred small
operations. The optimiser steps (:class:`ddpg_lib.speedups.FusedAdamStep`) and the soft update run
as in the eager update, on the same optimisers, so checkpoints are the same either way.

The result equals the eager update to float rounding, not bit for bit (fused kernels round in a
different order), which is why it is an option, off by default, and no committed run uses it. The
first update compiles for about a minute on a CPU (TorchInductor needs a C++ compiler there; the
kernels are cached on disk for the next process). Measured in ``benchmarks/update_speed.py``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch
from torch.func import functional_call, grad_and_value

from ddpg_lib.replay import Batch
from ddpg_lib.speedups import flush_denormals, soft_update_

if TYPE_CHECKING:
    from ddpg_lib.agent import DDPG, UpdateStats

Params = list[torch.Tensor]


class CompiledUpdate:
    """``DDPG.update`` for one agent, with compiled gradient passes; call it with a :class:`Batch`.

    ``TrainConfig`` refuses ``compile_update`` with ``batch_norm``: batch normalisation updates running
    statistics inside the forward pass, which these functional passes do not carry."""

    def __init__(self, agent: DDPG) -> None:
        self.agent = agent
        # Parameters in the optimisers' order (the critic's weights before its biases), detached views
        # of the same storage: the optimiser steps update them in place, the compiled passes read them.
        self.critic_names = _names_in_order(agent.critic, agent._critic_step.params)
        self.actor_names = _names_in_order(agent.actor, agent._actor_step.params)
        self.critic_params = [p.detach() for p in agent._critic_step.params]
        self.actor_params = [p.detach() for p in agent._actor_step.params]
        self.critic_target = [dict(agent.critic_target.named_parameters())[n] for n in self.critic_names]
        self.actor_target = [dict(agent.actor_target.named_parameters())[n] for n in self.actor_names]
        self._critic_pass = torch.compile(self.critic_gradients, fullgraph=True)
        self._actor_pass = torch.compile(self.actor_gradients, fullgraph=True)

    # -- the networks as functions of their parameters ---------------------------------------------
    def q(self, critic_params: Params, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return functional_call(self.agent.critic, dict(zip(self.critic_names, critic_params)), (obs, action))

    def mu(self, actor_params: Params, obs: torch.Tensor) -> torch.Tensor:
        return functional_call(self.agent.actor, dict(zip(self.actor_names, actor_params)), (obs,))

    # -- the two passes that are compiled ----------------------------------------------------------
    def critic_gradients(self, critic_params: Params, actor_target: Params, critic_target: Params,
                         obs: torch.Tensor, action: torch.Tensor, reward: torch.Tensor, next_obs: torch.Tensor,
                         terminated: torch.Tensor, weights: torch.Tensor):
        """Steps 1-2: y = r + gamma (1 - d) Q'(s', mu'(s')) and the gradient of the critic's loss;
        returns ``(grads, (loss, (td_errors, mean Q(s, a))))``."""
        with torch.no_grad():
            next_q = self.q(critic_target, next_obs, self.mu(actor_target, next_obs))
            y = reward + self.agent.config.gamma * (1.0 - terminated) * next_q

        def critic_loss(params: Params):
            q = self.q(params, obs, action)
            td_error = y - q
            return self.agent.critic_loss(td_error, weights), (td_error, q.mean())

        return grad_and_value(critic_loss, has_aux=True)(critic_params)

    def actor_gradients(self, actor_params: Params, critic_params: Params, obs: torch.Tensor):
        """Step 3: the gradient of -mean Q(s, mu(s)) with respect to the actor; returns ``(grads, loss)``."""
        return grad_and_value(lambda params: -self.q(critic_params, obs, self.mu(params, obs)).mean())(actor_params)

    # -- one update --------------------------------------------------------------------------------
    def __call__(self, batch: Batch) -> UpdateStats:
        from ddpg_lib.agent import UpdateStats, _check_finite_batch, _check_finite_loss  # agent imports this module

        agent = self.agent
        _check_finite_batch(batch)
        with flush_denormals():
            tensors = agent._to_tensors(batch)
            grads, (critic_loss, (td_error, mean_q)) = self._call(
                self._critic_pass, self.critic_params, self.actor_target, self.critic_target, *tensors)
            critic_loss_value = _check_finite_loss(critic_loss)
            agent._critic_step(grads)
            grads, actor_loss = self._call(self._actor_pass, self.actor_params, self.critic_params, tensors[0])
            agent._actor_step(grads)
            soft_update_(agent._targets, agent._online, agent.config.tau)
            return UpdateStats(td_errors=td_error.squeeze(1).cpu().numpy(), critic_loss=critic_loss_value,
                               actor_loss=actor_loss.item(), mean_q=mean_q.item())

    @staticmethod
    def _call(compiled_pass, *args):
        try:
            return compiled_pass(*args)
        except torch._dynamo.exc.BackendCompilerFailed as err:
            raise RuntimeError(f"compile_update=True: torch.compile could not build the update ({err}); on a CPU "
                               "TorchInductor needs a working C++ compiler. compile_update=False needs none"
                               ) from err


def _names_in_order(module: torch.nn.Module, params: Params) -> list[str]:
    """The names of ``params`` (parameters of ``module``), in the order given."""
    names = {id(p): name for name, p in module.named_parameters()}
    return [names[id(p)] for p in params]

