"""ddpg_lib: DDPG with prioritized experience replay, small enough to read and fast enough to run.

See the README for the tour and ``notebooks/`` for the lessons that introduce each piece.

The public names below load on first use (PEP 562), so that ``python -m ddpg_lib --help`` and a
config check answer without importing torch or a simulator; ``from ddpg_lib import DDPG`` works as
usual.
"""

from __future__ import annotations

import importlib
import importlib.util
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

# Each public name and the module that defines it.
_EXPORTS = {
    "AgentConfig": "ddpg_lib.core.agent_config",
    "Algorithm": "ddpg_lib.core.algorithms",
    "DDPG": "ddpg_lib.core.agent",
    "TrainConfig": "ddpg_lib.run.config",
    "make_env": "ddpg_lib.run.envs",
    "evaluate_episodes": "ddpg_lib.run.evaluation",
    "Actor": "ddpg_lib.core.networks",
    "Critic": "ddpg_lib.core.networks",
    "Batch": "ddpg_lib.core.replay",
    "LossAdjustedReplayBuffer": "ddpg_lib.core.replay",
    "PrioritizedReplayBuffer": "ddpg_lib.core.replay",
    "ReplayBuffer": "ddpg_lib.core.replay",
    "RunResult": "ddpg_lib.run.results",
    "SumTree": "ddpg_lib.core.sum_tree",
    "register_algorithm": "ddpg_lib.core.algorithms",
    "train": "ddpg_lib.run.training",
}

__all__ = ["DDPG", "Actor", "AgentConfig", "Algorithm", "Batch", "Critic", "LossAdjustedReplayBuffer",
           "PrioritizedReplayBuffer", "ReplayBuffer", "RunResult", "SumTree", "TrainConfig", "__version__",
           "evaluate_episodes", "make_env", "register_algorithm", "train"]

if TYPE_CHECKING:  # for type checkers and IDEs: the names as plain imports
    from ddpg_lib.core.agent import DDPG
    from ddpg_lib.core.agent_config import AgentConfig
    from ddpg_lib.core.algorithms import Algorithm, register_algorithm
    from ddpg_lib.core.networks import Actor, Critic
    from ddpg_lib.core.replay import Batch, LossAdjustedReplayBuffer, PrioritizedReplayBuffer, ReplayBuffer
    from ddpg_lib.core.sum_tree import SumTree
    from ddpg_lib.run.config import TrainConfig
    from ddpg_lib.run.envs import make_env
    from ddpg_lib.run.evaluation import evaluate_episodes
    from ddpg_lib.run.results import RunResult
    from ddpg_lib.run.training import train


def __getattr__(name: str) -> Any:
    """Import the module defining the public ``name`` on first access and cache the value here; a
    layer's name (``ddpg_lib.core``, ``run``, ``experiments``, ``lessons``) imports that subpackage."""
    if name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name]), name)
        globals()[name] = value
        return value
    if not name.startswith("_") and importlib.util.find_spec(f"{__name__}.{name}") is not None:
        return importlib.import_module(f"{__name__}.{name}")  # the import binds it here too
    raise AttributeError(f"module 'ddpg_lib' has no attribute {name!r}")


def __dir__() -> list[str]:
    """The module's own names plus the public ones not loaded yet."""
    return sorted({*globals(), *_EXPORTS})
