"""Between the actor's units, [-1, 1]^act_dim, and the environment's action box [low, high].

``a_env = center + half_range * a_unit`` with ``center = (high + low) / 2`` and
``half_range = (high - low) / 2``; the inverse maps stored environment actions back for the critic.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike


class ActionScale:
    """The affine map between [-1, 1]^act_dim and the box ``[low, high]`` (finite, ``low < high``)."""

    def __init__(self, low: ArrayLike, high: ArrayLike, act_dim: int) -> None:
        self.low = np.asarray(low, dtype=np.float32).reshape(act_dim)
        self.high = np.asarray(high, dtype=np.float32).reshape(act_dim)
        if not np.all(np.isfinite(self.low) & np.isfinite(self.high)) or np.any(self.high <= self.low):
            raise ValueError("action_low and action_high must be finite with action_low < action_high")
        self.center = (self.high + self.low) / 2
        self.half_range = (self.high - self.low) / 2
        self.is_identity = bool(np.all(self.center == 0) and np.all(self.half_range == 1))

    def to_env(self, unit: np.ndarray) -> np.ndarray:
        """center + half_range * unit."""
        return self.center + self.half_range * unit

    def to_unit(self, action: np.ndarray) -> np.ndarray:
        """(action - center) / half_range; returns ``action`` itself when the box is [-1, 1]."""
        return action if self.is_identity else (action - self.center) / self.half_range

    def clip(self, action: np.ndarray) -> np.ndarray:
        """Clip to the box, as float32."""
        return np.clip(action, self.low, self.high).astype(np.float32)
