"""Uniform and proportional prioritized experience replay.

Introduced in ``notebooks/03_adding_per``. Both buffers store transitions in preallocated float32
arrays and overwrite the oldest one when full (FIFO). :class:`PrioritizedReplayBuffer` follows the
semantics of the OpenAI baselines buffer that the report used (Schaul et al., 2015, Algorithm 1),
without its bug of never sampling the newest slot:

* a new transition gets the largest priority seen so far (1 before any update);
* ``update_priorities`` stores ``p_i**alpha`` with ``p_i = |delta_i| + eps``;
* ``sample`` is stratified: the total mass is cut into ``batch_size`` equal segments and one
  prefix sum is drawn uniformly inside each;
* the importance-sampling weight of sample ``i`` is
  ``w_i = (N * P(i))**(-beta) / max_j (N * P(j))**(-beta)`` with ``P(i) = p_i**alpha / sum_k p_k**alpha``
  and the max over the whole buffer, which simplifies to ``(min_k p_k**alpha / p_i**alpha)**beta``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ddpg_lib._jit import jit
from ddpg_lib.sum_tree import OutOfRangeError, SumTree, _find_kernel, _update_kernel


@dataclass
class Batch:
    """A minibatch of transitions; row ``k`` of every array belongs to the same transition.

    ``done`` is the ``terminated`` flag (1.0 for a true terminal state, 0.0 otherwise, including time
    limits), ``weights`` the importance-sampling weights (all ones for uniform replay) and
    ``indices`` the buffer slots, to hand back to ``update_priorities``.
    """

    obs: np.ndarray  # (B, obs_dim) float32
    action: np.ndarray  # (B, act_dim) float32
    reward: np.ndarray  # (B,) float32
    next_obs: np.ndarray  # (B, obs_dim) float32
    done: np.ndarray  # (B,) float32
    weights: np.ndarray  # (B,) float32
    indices: np.ndarray  # (B,) int64

    def __len__(self) -> int:
        return int(self.indices.shape[0])


def _check_positive_int(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    return int(value)


def _as_float(name: str, value: Any) -> float:
    if isinstance(value, bool):
        raise TypeError(f"{name} must be a number, got {value!r}")
    try:
        return float(value)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a number, got {value!r}") from None


def _check_beta(beta: Any) -> float:
    try:
        beta = float(beta)
    except (TypeError, ValueError):
        raise TypeError(f"beta must be a number in [0, 1], got {beta!r}") from None
    if not 0.0 <= beta <= 1.0:
        raise ValueError(f"beta must lie in [0, 1], got {beta}")
    return beta


class ReplayBuffer:
    """Uniform experience replay with FIFO overwrite.

    ``sample`` draws ``batch_size`` slots uniformly with replacement; ``weights`` are all ones and
    ``update_priorities`` only validates its input, so both buffers plug into the same loop.
    """

    def __init__(self, capacity: int, obs_dim: int, act_dim: int, seed: int | None = None) -> None:
        self.capacity = _check_positive_int("capacity", capacity)
        self.obs_dim = _check_positive_int("obs_dim", obs_dim)
        self.act_dim = _check_positive_int("act_dim", act_dim)
        self.rng = np.random.default_rng(seed)
        # One row per transition, [obs | action | reward | next_obs | done], so that a minibatch is a
        # single gather; the named fields below are views into it.
        o, a = self.obs_dim, self.act_dim
        self._storage = np.zeros((self.capacity, 2 * o + a + 2), dtype=np.float32)
        self.obs = self._storage[:, :o]
        self.action = self._storage[:, o:o + a]
        self.reward = self._storage[:, o + a]
        self.next_obs = self._storage[:, o + a + 1:2 * o + a + 1]
        self.done = self._storage[:, 2 * o + a + 1]
        self._next = 0  # slot the next transition goes to
        self._size = 0

    def __len__(self) -> int:
        return self._size

    def add(self, obs: ArrayLike, action: ArrayLike, reward: float, next_obs: ArrayLike,
            terminated: bool) -> int:
        """Store one transition, overwriting the oldest when full; return its slot."""
        obs = self._check_vector("obs", obs, self.obs_dim)
        action = self._check_vector("action", action, self.act_dim)
        next_obs = self._check_vector("next_obs", next_obs, self.obs_dim)
        reward = float(reward)
        if not np.isfinite(reward):
            raise ValueError(f"reward must be finite, got {reward}")
        if not isinstance(terminated, (bool, np.bool_)) and terminated not in (0, 1):
            raise TypeError(f"terminated must be True or False, got {terminated!r}")
        slot = self._next
        self.obs[slot] = obs
        self.action[slot] = action
        self.reward[slot] = reward
        self.next_obs[slot] = next_obs
        self.done[slot] = 1.0 if terminated else 0.0
        self._next = (slot + 1) % self.capacity
        self._size = min(self._size + 1, self.capacity)
        return slot

    def sample(self, batch_size: int, beta: float = 0.0) -> Batch:
        """``batch_size`` transitions drawn uniformly with replacement (``beta`` is validated, unused)."""
        batch_size = self._check_sample_args(batch_size, beta)
        idx = self.rng.integers(0, self._size, size=batch_size)
        return self._gather(idx, np.ones(batch_size, dtype=np.float32))

    def update_priorities(self, indices: ArrayLike, td_errors: ArrayLike) -> None:
        """No-op for uniform replay, after the same validation as the prioritized buffer."""
        self._check_priority_args(indices, td_errors)

    # -- persistence (used by checkpoints) ---------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """The stored part of the buffer and its RNG state, as numpy arrays and plain values."""
        n = self._size
        return {
            "capacity": self.capacity, "next": self._next, "size": n,
            "obs": self.obs[:n].copy(), "action": self.action[:n].copy(),
            "reward": self.reward[:n].copy(), "next_obs": self.next_obs[:n].copy(),
            "done": self.done[:n].copy(), "rng": self.rng.bit_generator.state,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`state_dict` returned (same capacity and dimensions); checked first."""
        self._check_state(state)
        n = int(state["size"])
        for name in ("obs", "action", "reward", "next_obs", "done"):
            getattr(self, name)[:n] = state[name]
        self._size, self._next = n, int(state["next"])
        self.rng.bit_generator.state = state["rng"]

    def _check_state(self, state: dict[str, Any]) -> None:
        if int(state["capacity"]) != self.capacity:
            raise ValueError(f"state has capacity {state['capacity']}, buffer has {self.capacity}")
        n = int(state["size"])
        if not 0 <= n <= self.capacity or not 0 <= int(state["next"]) < self.capacity:
            raise ValueError(f"state has size {n} and next slot {state['next']} for capacity {self.capacity}")
        shapes = {"obs": (n, self.obs_dim), "action": (n, self.act_dim), "reward": (n,),
                  "next_obs": (n, self.obs_dim), "done": (n,)}
        for name, shape in shapes.items():
            if np.shape(state[name]) != shape:
                raise ValueError(f"state[{name!r}] has shape {np.shape(state[name])}, expected {shape}")

    # -- helpers -------------------------------------------------------------------------------
    def _gather(self, idx: np.ndarray, weights: np.ndarray) -> Batch:
        rows = self._storage.take(idx, axis=0)
        o, a = self.obs_dim, self.act_dim
        return Batch(obs=rows[:, :o], action=rows[:, o:o + a], reward=rows[:, o + a],
                     next_obs=rows[:, o + a + 1:2 * o + a + 1], done=rows[:, 2 * o + a + 1],
                     weights=weights, indices=idx)

    @staticmethod
    def _check_vector(name: str, value: ArrayLike, dim: int) -> np.ndarray:
        arr = np.asarray(value, dtype=np.float32)
        if arr.size != dim:
            raise ValueError(f"{name} must have {dim} elements, got shape {arr.shape}")
        if not np.isfinite(arr).all():
            raise ValueError(f"{name} must be finite, got {arr}")
        return arr.reshape(dim)

    def _check_sample_args(self, batch_size: Any, beta: Any) -> int:
        if type(batch_size) is not int:  # fast path for the common case, full check otherwise
            batch_size = _check_positive_int("batch_size", batch_size)
        elif batch_size < 1:
            raise ValueError(f"batch_size must be an integer >= 1, got {batch_size}")
        if not (type(beta) is float and 0.0 <= beta <= 1.0):
            _check_beta(beta)
        if self._size == 0:
            raise ValueError("cannot sample from an empty buffer: add transitions first")
        return batch_size

    def _check_priority_args(self, indices: ArrayLike, td_errors: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Return ``indices`` as int64 and ``td_errors`` as float64 1-D arrays, or raise."""
        idx = np.asarray(indices)
        if idx.dtype.kind not in "iu":
            if idx.size:
                raise TypeError(f"indices must be integers, got dtype {idx.dtype}")
        idx = idx.reshape(-1).astype(np.int64, copy=False)
        td = np.asarray(td_errors, dtype=np.float64).reshape(-1)
        if td.shape != idx.shape:
            raise ValueError(f"td_errors must have one entry per index ({idx.size}), got {td.size}")
        status = _first_bad_priority_arg(idx, td, self._size)
        if status == 1:
            raise OutOfRangeError(f"indices must lie in [0, len(buffer)) = [0, {self._size})")
        if status == 2:
            raise ValueError("td_errors must be finite (got NaN or inf)")
        return idx, td


@jit
def _first_bad_priority_arg(idx: np.ndarray, td: np.ndarray, n_filled: int) -> int:
    """0 if all is well; 1 at the first index outside ``[0, n_filled)``; 2 at the first non-finite error."""
    for k in range(idx.shape[0]):
        if idx[k] < 0 or idx[k] >= n_filled:
            return 1
        if not np.isfinite(td[k]):
            return 2
    return 0


@jit
def _store_priorities_kernel(tree: np.ndarray, size: int, idx: np.ndarray,
                             td: np.ndarray, alpha: float, eps: float) -> float:
    """Store ``p**alpha`` with ``p = |delta| + eps`` at ``idx`` (last duplicate wins); return max ``p``."""
    n = idx.shape[0]
    values = np.empty(n, dtype=np.float64)
    largest, added = 0.0, tree[1, 0]
    for k in range(n):
        p = abs(td[k]) + eps
        largest = max(largest, p)
        values[k] = p ** alpha
        added += values[k]
        if not np.isfinite(added):
            return -1.0  # p**alpha, or the tree's total with it, would overflow: write nothing
    _update_kernel(tree, size, idx, values)
    return largest


@jit
def _stratified_sample_kernel(tree: np.ndarray, size: int, uniforms: np.ndarray,
                              beta: float, total: float) -> tuple[np.ndarray, np.ndarray]:
    """Stratified proportional sampling and the IS weights, in one pass.

    Segment ``k`` of ``B`` is ``[k * total / B, (k + 1) * total / B)``; the prefix sum drawn in it is
    ``(k + u_k) * total / B`` with ``u_k ~ U[0, 1)``. ``total`` is the tree's total mass, or less to
    leave the last slots out. The weight is ``(min_priority / p_i)**beta``.
    """
    batch_size = uniforms.shape[0]
    segment = total / batch_size
    prefix = np.empty(batch_size, dtype=np.float64)
    for k in range(batch_size):
        prefix[k] = min((k + uniforms[k]) * segment, total)
    idx = _find_kernel(tree, size, prefix)
    weights = np.empty(batch_size, dtype=np.float32)
    smallest = tree[1, 1]
    for k in range(batch_size):
        weights[k] = (smallest / tree[idx[k] + size, 0]) ** beta
    return idx, weights


class PrioritizedReplayBuffer(ReplayBuffer):
    """Proportional prioritized replay (Schaul et al., 2015) over a :class:`SumTree`.

    Args:
        capacity: number of transitions kept (FIFO overwrite).
        obs_dim, act_dim: sizes of the observation and action vectors.
        alpha: prioritisation exponent, ``>= 0``; 0 gives uniform (stratified) sampling.
        eps: ``> 0``, added to ``|delta|`` so that no transition gets zero probability.
        seed: seeds the buffer's own ``np.random.Generator``.
        skip_newest: never sample the last filled slot ``len(buffer) - 1`` (the newest transition
            until the buffer is full), as the OpenAI baselines buffer does: its sum over
            ``[0, len - 1)`` leaves that slot's mass out. Off by default; the ``td3-repo`` preset
            turns it on. The IS weights still use the full total, as baselines' do.
    """

    def __init__(self, capacity: int, obs_dim: int, act_dim: int, alpha: float = 0.6,
                 eps: float = 1e-6, seed: int | None = None, skip_newest: bool = False) -> None:
        alpha, eps = _as_float("alpha", alpha), _as_float("eps", eps)
        if not (np.isfinite(alpha) and alpha >= 0.0):
            raise ValueError(f"alpha must be a finite number >= 0, got {alpha}")
        if not (np.isfinite(eps) and eps > 0.0):
            raise ValueError(f"eps must be a finite number > 0, got {eps}")
        super().__init__(capacity, obs_dim, act_dim, seed)
        if not isinstance(skip_newest, (bool, np.bool_)):
            raise TypeError(f"skip_newest must be True or False, got {skip_newest!r}")
        self.alpha, self.eps, self.skip_newest = alpha, eps, bool(skip_newest)
        self.tree = SumTree(self.capacity)
        self.max_priority = 1.0  # largest p = |delta| + eps seen so far (raw, before ** alpha)
        self._slot = np.zeros(1, dtype=np.int64)
        self._value = np.zeros(1, dtype=np.float64)

    def add(self, obs: ArrayLike, action: ArrayLike, reward: float, next_obs: ArrayLike,
            terminated: bool) -> int:
        """Store one transition at the largest priority seen so far; return its slot."""
        slot = super().add(obs, action, reward, next_obs, terminated)
        self._slot[0] = slot
        self._value[0] = self.max_priority ** self.alpha
        _update_kernel(self.tree._tree, self.tree._size, self._slot, self._value)
        return slot

    def sample(self, batch_size: int, beta: float = 0.0) -> Batch:
        """Stratified proportional sample of ``batch_size`` transitions with IS weights for ``beta``."""
        batch_size = self._check_sample_args(batch_size, beta)
        uniforms = self.rng.random(batch_size)
        total = self.tree._tree[1, 0]
        if self.skip_newest and self._size > 1:
            total -= self.tree._tree[self.tree._size + self._size - 1, 0]
        idx, weights = _stratified_sample_kernel(self.tree._tree, self.tree._size, uniforms, float(beta), total)
        return self._gather(idx, weights)

    def update_priorities(self, indices: ArrayLike, td_errors: ArrayLike) -> None:
        """Set ``p_i = |delta_i| + eps`` and store ``p_i**alpha``; for a repeated index the last wins."""
        idx, td = self._check_priority_args(indices, td_errors)
        if idx.size == 0:
            return
        largest = _store_priorities_kernel(self.tree._tree, self.tree._size, idx, td, self.alpha, self.eps)
        if largest < 0.0:
            raise ValueError(f"(|td_errors| + eps) ** alpha, or the sum of all priorities, overflows float64 "
                             f"(alpha = {self.alpha}); use a smaller alpha or smaller TD errors")
        self.max_priority = max(self.max_priority, largest)

    def priorities(self) -> np.ndarray:
        """Stored priorities ``p_i**alpha`` of the ``len(self)`` filled slots."""
        return self.tree.leaves()[:self._size]

    def state_dict(self) -> dict[str, Any]:
        state = super().state_dict()
        state.update(priorities=self.priorities(), max_priority=self.max_priority,
                     alpha=self.alpha, eps=self.eps)
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self._check_state(state)
        if (float(state["alpha"]), float(state["eps"])) != (self.alpha, self.eps):
            raise ValueError(f"state has alpha={state['alpha']}, eps={state['eps']}; "
                             f"buffer has alpha={self.alpha}, eps={self.eps}")
        tree = SumTree(self.capacity)
        tree.update(np.arange(int(state["size"])), np.asarray(state["priorities"], dtype=np.float64))
        super().load_state_dict(state)
        self.tree = tree
        self.max_priority = float(state["max_priority"])
