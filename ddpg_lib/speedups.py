"""The speed tricks of :meth:`ddpg_lib.agent.DDPG.update`, each behind a name.

The update reads as the textbook's four steps; these helpers do the same arithmetic faster on a
CPU. Each says what the plain code would be, and ``tests/test_agent.py`` checks the update against
that plain code (:func:`ddpg_lib.agent.textbook_update`).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from contextlib import contextmanager

import torch


@contextmanager
def flush_denormals() -> Iterator[None]:
    """Flush denormal floats to zero inside the block only.

    After a few thousand updates, tiny values underflow to denormals, which makes a CPU about 3x
    slower; flushing them changes nothing that matters for learning. The flag is process-wide, so it
    is switched off again on the way out.
    """
    torch.set_flush_denormal(True)
    try:
        yield
    finally:
        torch.set_flush_denormal(False)


def step_on(optimizer: torch.optim.Optimizer, loss: torch.Tensor, params: Sequence[torch.Tensor]) -> None:
    """One optimiser step on ``loss`` with the gradients of ``params`` only.

    Plain code: ``optimizer.zero_grad(); loss.backward(); optimizer.step()``. For the actor's loss
    -Q(s, mu(s)) that would also compute the critic's weight gradients, which the actor step never
    uses; asking autograd for ``params`` alone skips them.
    """
    grads = torch.autograd.grad(loss, params)
    for param, grad in zip(params, grads):
        param.grad = grad
    optimizer.step()


def soft_update_(targets: list[torch.Tensor], online: list[torch.Tensor], tau: float) -> None:
    """theta' <- theta' + tau * (theta - theta') for every pair, in one fused call.

    Plain code: ``for t, p in zip(targets, online): t.lerp_(p, tau)`` (the same arithmetic).
    """
    with torch.no_grad():
        torch._foreach_lerp_(targets, online, tau)
