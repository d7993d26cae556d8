"""n-step returns: the transitions an n-step replay stores (Sutton & Barto, 2018, Sec. 7.1; Rainbow's
multi-step learning, Hessel et al., 2018). Introduced in ``notebooks/07_does_it_carry``.

From the step ``t`` of an episode the n-step transition sums the next ``k`` rewards and bootstraps from the
state ``k`` steps on:

    G_t = sum_{j<k} gamma^j r_{t+j},   y_t = G_t + gamma^k (1 - terminated) Q'(s_{t+k}, mu'(s_{t+k})),

with ``k = n`` inside the episode and ``k < n`` where the episode ends inside the window: a termination cuts
the sum and bootstraps from nothing, a truncation (the time limit) cuts the sum and still bootstraps, from
the last state. A window never reaches across two episodes. ``n = 1`` is the one-step transition
``(s, a, r, s', terminated)`` itself.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ddpg_lib.core.validation import flag, integer, number

MAX_N_STEP = 1_000  # beyond every episode cap of the tasks here


@dataclass(frozen=True)
class NStepTransition:
    """One transition for the replay buffer: ``reward`` is ``G_t`` and ``discount`` is ``gamma^k``."""

    obs: np.ndarray
    action: np.ndarray
    reward: float
    next_obs: np.ndarray
    terminated: bool
    discount: float


class NStepWindow:
    """The last steps of the running episode, turned into n-step transitions as they complete.

    :meth:`push` takes one environment step and returns the transitions it completes, oldest first: none
    while the window fills, one per step once it holds ``n`` steps, and every step still in the window when
    the episode ends (terminated or truncated), after which the window is empty for the next episode.
    """

    def __init__(self, n: int, gamma: float) -> None:
        self.n = integer("n", n, 1, MAX_N_STEP)
        self.gamma = number("gamma", gamma, ge=0.0, le=1.0)
        self.steps: deque[tuple[np.ndarray, np.ndarray, float]] = deque()  # (s_t, a_t, r_t), oldest first

    def __len__(self) -> int:
        return len(self.steps)

    def push(self, obs: ArrayLike, action: ArrayLike, reward: float, next_obs: ArrayLike,
             terminated: bool, truncated: bool) -> list[NStepTransition]:
        """Add the step ``(s_t, a_t, r_t, s_{t+1})``; return the transitions that are now complete."""
        terminated, truncated = flag("terminated", terminated), flag("truncated", truncated)  # both checked
        ended = terminated or truncated
        self.steps.append((np.array(obs, dtype=np.float32), np.array(action, dtype=np.float32),
                           number("reward", reward)))
        next_obs = np.array(next_obs, dtype=np.float32)
        done = []
        while self.steps and (ended or len(self.steps) == self.n):
            done.append(self._oldest(next_obs, terminated))
            self.steps.popleft()
        return done

    def _oldest(self, next_obs: np.ndarray, terminated: bool) -> NStepTransition:
        """The transition from the oldest step in the window, summing every reward in the window."""
        obs, action, _ = self.steps[0]
        ret = 0.0
        for j, (_, _, reward) in enumerate(self.steps):
            ret += self.gamma ** j * reward  # G = sum_j gamma^j r_{t+j}
        return NStepTransition(obs, action, ret, next_obs, terminated, self.gamma ** len(self.steps))

    # -- persistence (used by checkpoints) ---------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """The steps still in the window (fewer than ``n``), as arrays."""
        obs, action, reward = zip(*self.steps) if self.steps else ((), (), ())
        return {"n": self.n, "obs": np.array(obs, dtype=np.float32), "action": np.array(action, dtype=np.float32),
                "reward": np.array(reward, dtype=np.float64)}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`state_dict` returned, checked first: the same ``n``, fewer than ``n`` steps."""
        if not isinstance(state, dict) or any(k not in state for k in ("n", "obs", "action", "reward")):
            raise ValueError("the n-step window's state must be a dict with the keys n, obs, action, reward")
        k = len(state["reward"])
        if int(state["n"]) != self.n or not k < self.n or len(state["obs"]) != k or len(state["action"]) != k:
            raise ValueError(f"the n-step window's state holds {k} steps for n = {state['n']}; this window has "
                             f"n = {self.n} and holds at most {self.n - 1} steps between two pushes")
        self.steps = deque((np.array(o, dtype=np.float32), np.array(a, dtype=np.float32), float(r))
                           for o, a, r in zip(state["obs"], state["action"], state["reward"]))
