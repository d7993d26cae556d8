"""The update with its forward and backward passes compiled: a run's ``compile_update=True``.

The four steps of :meth:`ddpg_lib.core.agent.DDPG.update`, with the two gradient computations written as
functions of the parameters (``torch.func.functional_call`` and ``grad_and_value``), traced once into
a graph of ATen operations (``make_fx``) and compiled by TorchInductor (``torch._inductor.compile``,
which compiles a graph captured without TorchDynamo). Inductor fuses the element-wise work around
each matmul into generated kernels and runs each pass as one call, where eager PyTorch dispatches
some sixty small kernels one by one; capturing the graph ourselves, once, also skips the guard checks
that ``torch.compile`` (TorchDynamo) makes on every call (``benchmarks/update_speed.py --tried`` times
both). The optimiser steps (:class:`ddpg_lib.core.speedups.FusedAdamStep`) and the soft update run as in
the eager update, on the same optimisers, so checkpoints are the same either way.

The agent's update stays the one update the agent has: :class:`CompiledUpdate` wraps an agent from
outside, through its public pieces (``check_batch``, ``batch_tensors``, ``critic_step``, ``actor_step``,
``update_targets``), and the training loop (:class:`ddpg_lib.run.training.TrainingLoop`) calls it in
place of ``agent.update`` when ``config.compile_update`` is set.

A compiled pass is valid for the inputs it was traced with: the same parameter tensors (updated in
place by the optimisers) and batch tensors of the same shapes, strides and dtypes. The passes are
kept per batch signature, so a batch of another size is traced and compiled anew.

The result equals the eager update to float rounding, not bit for bit (fused kernels round in a
different order), which is why it is an option, off by default, and no committed run uses it. The
first update compiles, which takes a while on a CPU (TorchInductor needs a C++ compiler there; the
kernels are cached on disk for the next process). ``benchmarks/update_speed.py`` measures the
compiled update against the eager one (and prints how long the compilation took).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import torch
from torch.func import functional_call, grad_and_value

from ddpg_lib.core.agent import DDPG, UpdateStats, check_finite_loss
from ddpg_lib.core.replay import Batch
from ddpg_lib.core.speedups import flush_denormals

Params = list[torch.Tensor]
CompiledPass = Callable[..., Sequence[torch.Tensor]]


class CompiledUpdate:
    """``DDPG.update`` for one agent, with compiled gradient passes: ``CompiledUpdate(agent)(batch)`` does
    what ``agent.update(batch)`` does, to float rounding, and returns the same :class:`UpdateStats`.

    A run's config refuses ``compile_update`` with ``batch_norm``: batch normalisation updates running
    statistics inside the forward pass, which these functional passes do not carry."""

    def __init__(self, agent: DDPG) -> None:
        if not isinstance(agent, DDPG):
            raise TypeError(f"agent must be a DDPG, got {type(agent).__name__}")
        if agent.config.batch_norm:
            raise ValueError("CompiledUpdate needs an agent with batch_norm=False: batch normalisation updates "
                             "running statistics inside the forward pass, which the compiled passes do not carry")
        self.agent = agent
        # Parameters in the optimisers' order (the critic's weights before its biases), detached views
        # of the same storage: the optimiser steps update them in place, the compiled passes read them.
        self.critic_names = _names_in_order(agent.critic, agent.critic_step.params)
        self.actor_names = _names_in_order(agent.actor, agent.actor_step.params)
        self.critic_params = [p.detach() for p in agent.critic_step.params]
        self.actor_params = [p.detach() for p in agent.actor_step.params]
        critic_target = dict(agent.critic_target.named_parameters())
        actor_target = dict(agent.actor_target.named_parameters())
        self.critic_target = [critic_target[n] for n in self.critic_names]
        self.actor_target = [actor_target[n] for n in self.actor_names]
        # The compiled (critic, actor) passes per batch signature (shapes, strides, dtypes, devices).
        self.passes: dict[tuple, tuple[CompiledPass, CompiledPass]] = {}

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
        """The four steps of ``DDPG.update`` on ``batch``, its gradients from the compiled passes."""
        agent = self.agent
        agent.check_batch(batch)
        if batch.discount is not None:
            raise ValueError("CompiledUpdate takes one-step batches only (batch.discount is None); n-step "
                             "batches go to DDPG.update")
        with flush_denormals():
            tensors = agent.batch_tensors(batch)
            critic_pass, actor_pass = self._passes_for(tensors)
            *grads, critic_loss, td_error, mean_q = critic_pass(
                *self.critic_params, *self.actor_target, *self.critic_target, *tensors)
            critic_loss_value = check_finite_loss(critic_loss)
            agent.critic_step(grads)
            *grads, actor_loss = actor_pass(*self.actor_params, *self.critic_params, tensors[0])
            agent.actor_step(grads)
            agent.update_targets()
            return UpdateStats(td_errors=td_error.squeeze(1).cpu().numpy(), critic_loss=critic_loss_value,
                               actor_loss=actor_loss.item(), mean_q=mean_q.item())

    def _passes_for(self, tensors: Sequence[torch.Tensor]) -> tuple[CompiledPass, CompiledPass]:
        """The compiled passes for batches shaped like ``tensors``, traced and compiled on first use."""
        signature = tuple((t.shape, t.stride(), t.dtype, t.device) for t in tensors)
        if signature not in self.passes:
            n_critic, n_actor, n_targets = len(self.critic_params), len(self.actor_params), len(self.actor_target)

            def critic_pass(*args: torch.Tensor) -> tuple[torch.Tensor, ...]:
                critic, actor_target = list(args[:n_critic]), list(args[n_critic:n_critic + n_targets])
                critic_target = list(args[n_critic + n_targets:2 * n_critic + n_targets])
                grads, (loss, (td_error, mean_q)) = self.critic_gradients(
                    critic, actor_target, critic_target, *args[2 * n_critic + n_targets:])
                return (*grads, loss, td_error, mean_q)

            def actor_pass(*args: torch.Tensor) -> tuple[torch.Tensor, ...]:
                grads, loss = self.actor_gradients(list(args[:n_actor]), list(args[n_actor:-1]), args[-1])
                return (*grads, loss)

            self.passes[signature] = (
                compile_pass(critic_pass, [*self.critic_params, *self.actor_target, *self.critic_target, *tensors]),
                compile_pass(actor_pass, [*self.actor_params, *self.critic_params, tensors[0]]))
        return self.passes[signature]


def compile_pass(fn: Callable[..., tuple[torch.Tensor, ...]], example: list[torch.Tensor]) -> CompiledPass:
    """``fn`` traced on ``example`` into a graph of ATen operations and compiled by TorchInductor."""
    from torch._inductor import compile as inductor_compile
    from torch.fx.experimental.proxy_tensor import make_fx

    try:
        graph = make_fx(fn)(*example)
        return inductor_compile(graph, example)
    except Exception as err:  # the compiler's own errors are many and version-specific
        raise RuntimeError(f"compile_update=True: TorchInductor could not compile the update ({type(err).__name__}: "
                           f"{err}); on a CPU it needs a working C++ compiler. compile_update=False needs none"
                           ) from err


def _names_in_order(module: torch.nn.Module, params: Params) -> list[str]:
    """The names of ``params`` (parameters of ``module``), in the order given."""
    names = {id(p): name for name, p in module.named_parameters()}
    return [names[id(p)] for p in params]
