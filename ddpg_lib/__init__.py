"""ddpg_lib: DDPG with prioritized experience replay, small enough to read and fast enough to run.

See the README for the tour and ``notebooks/`` for the lessons that introduce each piece.
"""

from ddpg_lib.replay import Batch, PrioritizedReplayBuffer, ReplayBuffer
from ddpg_lib.sum_tree import SumTree

__version__ = "0.1.0"

__all__ = ["Batch", "PrioritizedReplayBuffer", "ReplayBuffer", "SumTree", "__version__"]
