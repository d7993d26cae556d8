"""Saving a trained actor on its own, and loading it back as a policy to evaluate or render.

A run keeps the actor of its best evaluation beside its run file (``<run>.best_actor.pt``, about
0.5 MB: :attr:`RunFiles.best_actor <ddpg_lib.run.run_files.RunFiles.best_actor>`), so the notebooks can
show the best Hopper policy without retraining it.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
import torch
from numpy.typing import ArrayLike

from ddpg_lib.core.action_scale import ActionScale
from ddpg_lib.core.networks import Actor
from ddpg_lib.run.files import atomic_torch_save


def save_actor(agent: Any, path: str | os.PathLike, **info: Any) -> None:
    """Write the agent's actor weights, dimensions and action bounds (atomically)."""
    state = {"actor": {k: v.detach().cpu() for k, v in agent.actor.state_dict().items()},
             "obs_dim": agent.obs_dim, "act_dim": agent.act_dim, "batch_norm": agent.config.batch_norm,
             "action_low": agent.action_low.tolist(), "action_high": agent.action_high.tolist(), **info}
    atomic_torch_save(state, Path(path))


class Policy:
    """A deterministic policy a = center + half_range * mu(s) (see :mod:`ddpg_lib.core.action_scale`), from a
    saved actor: the action the agent takes at evaluation."""

    def __init__(self, state: dict[str, Any]) -> None:
        self.info = {k: v for k, v in state.items() if k != "actor"}
        self.actor = Actor(state["obs_dim"], state["act_dim"], state["batch_norm"])
        self.actor.load_state_dict(state["actor"])
        self.actor.eval()
        self.scale = ActionScale(state["action_low"], state["action_high"], state["act_dim"])

    def act(self, obs: ArrayLike, explore: bool = False) -> np.ndarray:
        if explore:
            raise ValueError("a loaded Policy has no exploration noise; call act(obs) or explore=False")
        with torch.no_grad():
            unit = self.actor(torch.as_tensor(np.asarray(obs, dtype=np.float32)[None]))[0].numpy()
        return self.scale.clip(self.scale.to_env(unit))


def load_policy(path: str | os.PathLike) -> Policy:
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no saved actor at {path}")
    state = torch.load(path, weights_only=True)
    if not all(torch.isfinite(t).all() for t in state["actor"].values()):
        raise ValueError(f"{path}: the saved actor holds NaN or infinite weights; it is no policy to run")
    return Policy(state)
