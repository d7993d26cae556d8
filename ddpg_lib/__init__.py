"""ddpg_lib: DDPG with prioritized experience replay, small enough to read and fast enough to run.

See the README for the tour and ``notebooks/`` for the lessons that introduce each piece.
"""

from ddpg_lib.agent import DDPG
from ddpg_lib.config import TrainConfig
from ddpg_lib.envs import make_env
from ddpg_lib.evaluation import evaluate
from ddpg_lib.networks import Actor, Critic
from ddpg_lib.replay import Batch, LossAdjustedReplayBuffer, PrioritizedReplayBuffer, ReplayBuffer
from ddpg_lib.results import RunResult
from ddpg_lib.sum_tree import SumTree
from ddpg_lib.training import train

__version__ = "0.1.0"

__all__ = ["DDPG", "Actor", "Batch", "Critic", "LossAdjustedReplayBuffer", "PrioritizedReplayBuffer", "ReplayBuffer",
           "RunResult", "SumTree", "TrainConfig", "__version__", "evaluate", "make_env", "train"]
