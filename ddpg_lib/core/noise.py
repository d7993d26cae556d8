"""Exploration noise added to the deterministic action, mu'(s) = mu(s) + N (DDPG paper, Sec. 3).

Both processes work in action units and use their own ``np.random.Generator``, so a run's noise is
set by its seed alone.
"""

from __future__ import annotations

import numpy as np


class GaussianNoise:
    """Uncorrelated N(0, std^2) per step, the report's choice (Sec. 2)."""

    def __init__(self, act_dim: int, std: float, rng: np.random.Generator) -> None:
        self.act_dim, self.std, self.rng = act_dim, std, rng

    def __call__(self) -> np.ndarray:
        return self.std * self.rng.standard_normal(self.act_dim)

    def reset(self) -> None:
        """Nothing carries over between episodes."""


class OrnsteinUhlenbeckNoise:
    """Temporally correlated noise, x <- x + theta * (0 - x) + sigma * N(0, 1), dt = 1 (DDPG paper)."""

    def __init__(self, act_dim: int, theta: float, sigma: float, rng: np.random.Generator) -> None:
        self.act_dim, self.theta, self.sigma, self.rng = act_dim, theta, sigma, rng
        self.state = np.zeros(act_dim)

    def __call__(self) -> np.ndarray:
        self.state = self.state - self.theta * self.state + self.sigma * self.rng.standard_normal(self.act_dim)
        return self.state.copy()

    def reset(self) -> None:
        """Start each episode from zero."""
        self.state = np.zeros(self.act_dim)
