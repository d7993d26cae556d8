"""The speed tricks of :meth:`ddpg_lib.core.agent.DDPG.update`, each behind a name.

The update reads as the textbook's four steps; these helpers do the same arithmetic faster on a
CPU. Each says what the plain code would be, and ``tests/test_agent.py`` checks the update against
that plain code (:func:`ddpg_lib.core.reference.textbook_update`). How much faster is measured by
``benchmarks/update_speed.py`` (the update against the plain one and a JAX peer; ``--tried`` adds
the update before ``FusedAdamStep``), not stated here: the numbers depend on the machine.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import Any

import torch


@contextmanager
def flush_denormals() -> Iterator[None]:
    """Flush denormal floats to zero inside the block only.

    After a few thousand updates, tiny values underflow to denormals, whose arithmetic is much slower
    on a CPU; flushing them changes nothing that matters for learning. The flag is process-wide, so it
    is switched off again on the way out.
    """
    torch.set_flush_denormal(True)
    try:
        yield
    finally:
        torch.set_flush_denormal(False)


class FusedAdamStep:
    """``optimizer.step()`` for a fused ``torch.optim.Adam``, without the bookkeeping around its kernel.

    Plain code: ``for p, g in zip(params, grads): p.grad = g`` then ``optimizer.step()``. On every call
    ``Adam.step`` gathers each parameter's state, regroups the tensors by device and dtype and checks
    its options (a cost that ``benchmarks/update_speed.py --tried`` shows); the arithmetic is one call of
    ``torch._fused_adam_`` per parameter group. This makes that same call, with the same arguments,
    on lists gathered once, so the result is the same bit for bit (``tests/test_speedups.py``), and
    counts the steps of all parameters with one ``add_``.

    ``params`` are the optimizer's parameters in the order of its groups. The first step, which
    creates Adam's state, and any optimizer this does not cover (not fused, AMSGrad, ...) go through
    ``optimizer.step()``. The lists are gathered again after ``optimizer.load_state_dict``, which
    replaces the state.
    """

    def __init__(self, optimizer: torch.optim.Adam) -> None:
        self.optimizer = optimizer
        self.params = [p for group in optimizer.param_groups for p in group["params"]]
        self._built_for: tuple[Any, Any] | None = None
        self._groups: list[tuple[int, list[torch.Tensor], list[torch.Tensor], list[torch.Tensor]]] = []
        self._steps = torch.zeros(0)

    def __call__(self, grads: Sequence[torch.Tensor]) -> None:
        """One Adam step with ``grads[i]`` the gradient of ``self.params[i]``."""
        opt = self.optimizer
        if not self._gathered_from_current_state() and not self._gather():
            for param, grad in zip(self.params, grads):
                param.grad = grad
            opt.step()
            return
        self._steps.add_(1)  # every parameter's step count, one tensor (see _gather)
        start = 0
        for group, (count, exp_avgs, exp_avg_sqs, steps) in zip(opt.param_groups, self._groups):
            torch._fused_adam_(group["params"], list(grads[start:start + count]), exp_avgs, exp_avg_sqs, [], steps,
                               amsgrad=False, lr=group["lr"], beta1=group["betas"][0], beta2=group["betas"][1],
                               weight_decay=group["weight_decay"], eps=group["eps"], maximize=False,
                               grad_scale=None, found_inf=None)
            start += count

    def _gathered_from_current_state(self) -> bool:
        """Whether the lists were gathered from the optimizer's present state (``load_state_dict``
        replaces both ``state`` and ``param_groups``)."""
        built, opt = self._built_for, self.optimizer
        return built is not None and built[0] is opt.state and built[1] is opt.param_groups

    def _gather(self) -> bool:
        """Gather each group's state lists; ``False`` if this optimizer must step the plain way."""
        opt = self.optimizer
        plain = any(not group.get("fused") or group.get("amsgrad") or group.get("maximize")
                    or group.get("capturable") or group.get("differentiable") or group.get("decoupled_weight_decay")
                    or isinstance(group["lr"], torch.Tensor) for group in opt.param_groups)
        if plain or any(p not in opt.state for p in self.params):
            self._built_for = None
            return False
        # Adam keeps one step count per parameter, each a 0-d tensor that ``_foreach_add_`` would
        # increment one by one; as views of one tensor they take a single ``add_`` (same values).
        self._steps = torch.stack([opt.state[p]["step"] for p in self.params])
        for k, p in enumerate(self.params):
            opt.state[p]["step"] = self._steps[k]
        self._groups = [(len(group["params"]), [opt.state[p]["exp_avg"] for p in group["params"]],
                         [opt.state[p]["exp_avg_sq"] for p in group["params"]],
                         [opt.state[p]["step"] for p in group["params"]]) for group in opt.param_groups]
        self._built_for = (opt.state, opt.param_groups)
        return True


def step_on(adam_step: FusedAdamStep, loss: torch.Tensor) -> None:
    """One optimiser step on ``loss`` with the gradients of the optimizer's parameters only.

    Plain code: ``optimizer.zero_grad(); loss.backward(); optimizer.step()``. For the actor's loss
    -Q(s, mu(s)) that would also compute the critic's weight gradients, which the actor step never
    uses; asking autograd for the optimizer's parameters alone skips them.
    """
    adam_step(torch.autograd.grad(loss, adam_step.params))


class DirectSequential(torch.nn.Sequential):
    """``nn.Sequential`` that calls each layer's ``forward`` directly, skipping ``nn.Identity`` layers.

    Plain code: ``nn.Sequential(*layers)``. Calling a layer, ``layer(x)``, goes through
    ``nn.Module.__call__``, whose bookkeeping (hooks, tracing) costs time on every layer: with nine
    layers in the actor (three of them ``nn.Identity`` without batch norm) and four in the critic's
    first block, that is a visible part of an update at batch 64 and more of the single-observation
    forward that picks each action (``benchmarks/update_speed.py`` and ``benchmarks/train_speed.py``
    time the update and the training step). The same layers run in the same order, so the result is
    the same bit for bit, and the parameters keep their names (``net.1.weight``, ...). Hooks
    registered on the layers inside do not run (the library registers none).
    """

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        for layer in self:
            if not isinstance(layer, torch.nn.Identity):
                x = layer.forward(x)
        return x


def soft_update_(targets: list[torch.Tensor], online: list[torch.Tensor], tau: float) -> None:
    """theta' <- theta' + tau * (theta - theta') for every pair, in one fused call.

    Plain code: ``for t, p in zip(targets, online): t.lerp_(p, tau)`` (the same arithmetic).
    """
    with torch.no_grad():
        torch._foreach_lerp_(targets, online, tau)
