"""Uniform, proportional prioritized and loss-adjusted prioritized experience replay.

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

How a TD error becomes a priority is the buffer's :class:`PriorityRule`, PER's by default. LAP's buffer
(``notebooks/06_lap_pal``) is the same buffer with LAP's rule, :class:`LossAdjustedReplayBuffer`: the same
tree and sampling, priorities ``max(|delta|, kappa)^alpha`` (:func:`lap_priorities`), no importance weights.

The two formulas, for a whole set of TD errors at once, are :func:`sampling_probabilities` and
:func:`is_weights` (the lessons' widgets plot them); the buffer computes the same quantities
incrementally, from its sum tree. Arguments are checked with :mod:`ddpg_lib.core.validation`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike

from ddpg_lib.core._jit import jit
from ddpg_lib.core.limits import MAX_BATCH, MAX_BUFFER
from ddpg_lib.core.sum_tree import SumTree
from ddpg_lib.core.validation import (
    batch_fields,
    finite_vector,
    flag,
    indexed_arrays,
    indexed_values,
    integer,
    number,
    seed_value,
)

# The largest sizes a buffer accepts (a run config's bounds for the capacity and the batch, and a bound on
# a vector's length): beyond them an argument is a mistake, which numpy would answer with a MemoryError.
MAX_CAPACITY, MAX_SAMPLE, MAX_DIM = MAX_BUFFER, MAX_BATCH, 100_000


def sampling_probabilities(td_errors: ArrayLike, alpha: float, eps: float = 1e-6) -> np.ndarray:
    """Proportional prioritisation (Schaul et al., 2015, Eq. 1 and Sec. 3.3):

        P(i) = p_i^alpha / sum_k p_k^alpha,   p_i = |delta_i| + eps.

    ``alpha = 0`` is uniform, ``alpha = 1`` proportional to ``|delta|``. The buffer keeps the
    numerators ``p_i^alpha`` in its sum tree and the denominator is the tree's total.
    """
    alpha = number("alpha", alpha, ge=0.0, le=10.0)  # a run config's range: 0 uniform, 1 proportional
    eps = number("eps", eps, ge=0.0)
    p = (np.abs(np.asarray(td_errors, dtype=np.float64)) + eps) ** alpha
    return p / p.sum()


def lap_priorities(td_errors: ArrayLike, alpha: float = 0.4, min_priority: float = 1.0) -> np.ndarray:
    """Loss-adjusted prioritisation (LAP; Fujimoto et al., 2020):

        p_i = max(|delta_i|, kappa)^alpha,   P(i) = p_i / sum_k p_k,   kappa = ``min_priority``.

    Every error within ``kappa`` (the Huber loss's quadratic region) gets the same priority
    ``kappa^alpha``, so LAP samples those uniformly and prioritises only the errors its loss treats
    as L1. Returns the ``p_i``, what :class:`LossAdjustedReplayBuffer` stores.
    """
    return np.maximum(np.abs(np.asarray(td_errors, dtype=np.float64)), min_priority) ** alpha


def is_weights(probs: ArrayLike, beta: float) -> np.ndarray:
    """Importance-sampling weights (Schaul et al., 2015, Sec. 3.4), for ``N = len(probs)``:

        w_i = (N P(i))^-beta / max_j (N P(j))^-beta.

    ``beta = 0`` gives all ones, ``beta = 1`` undoes the bias of sampling with ``P`` in full.
    With ``P`` from :func:`sampling_probabilities`, ``N`` and ``sum_k p_k^alpha`` cancel and
    ``w_i = (min_k p_k^alpha / p_i^alpha)^beta``, which is what :meth:`PrioritizedReplayBuffer.sample`
    gets from :meth:`SumTree.sample_stratified <ddpg_lib.core.sum_tree.SumTree.sample_stratified>`, from the
    tree's minimum.
    """
    beta = number("beta", beta, ge=0.0, le=1.0)
    probs = np.asarray(probs, dtype=np.float64)
    w = (probs.size * probs) ** -beta
    return w / w.max()


# -- PER's three operations written plainly, on an array of stored priorities ------------------------
# For reading (``notebooks/03_adding_per`` prints them) and for testing: tests/test_lesson_pendulum.py
# holds them equal to PrioritizedReplayBuffer, which does the same arithmetic on its sum tree, checked.

def plain_add(stored: np.ndarray, slot: int, max_priority: float, alpha: float) -> None:
    """A new transition in ``slot`` gets the largest priority seen so far:

        q_slot = p_max^alpha,   p_max = max over all updates so far of |delta| + eps  (1 before any).

    No stored priority is larger, so it is among the likeliest to be drawn, P(slot) = q_slot / sum_k q_k,
    but not certain to be: a batch of B stratified draws holds it B * P(slot) times on average, and
    while that is below 1 a batch can miss it.
    """
    stored[slot] = max_priority ** alpha


def plain_update_priorities(stored: np.ndarray, indices: ArrayLike, td_errors: ArrayLike, alpha: float,
                            eps: float, max_priority: float) -> float:
    """After an update, each sampled transition's priority follows its new TD error:

        p_i = |delta_i| + eps,   q_i = p_i^alpha   (the last write wins for a repeated index).

    Returns the new p_max = max(p_max, max_i p_i), which the next :func:`plain_add` uses.
    """
    for i, delta in zip(np.asarray(indices), np.asarray(td_errors, dtype=np.float64)):
        p = abs(delta) + eps
        stored[i] = p ** alpha
        max_priority = max(max_priority, p)
    return max_priority


def plain_sample(stored: ArrayLike, uniforms: ArrayLike, beta: float) -> tuple[np.ndarray, np.ndarray]:
    """Stratified proportional sampling with importance-sampling weights, for the N stored
    priorities q_k = p_k^alpha (all positive: eps > 0) and B uniforms u_b in [0, 1):

        T = sum_k q_k;   s_b = (b + u_b) T / B   (one point in each of B equal segments of [0, T))
        i_b = the i with sum(q[:i]) <= s_b < sum(q[:i+1])
        w_b = (N P(i_b))^-beta / max_j (N P(j))^-beta,   P(i) = q_i / T   (:func:`is_weights`)

    Returns (indices, weights as float32).
    """
    q = np.asarray(stored, dtype=np.float64)
    u = np.asarray(uniforms, dtype=np.float64)
    cumulative = np.cumsum(q)  # cumulative[i] = sum(q[:i+1])
    total = cumulative[-1]
    prefix_sums = (np.arange(u.size) + u) * total / u.size
    indices = np.searchsorted(cumulative, prefix_sums, side="right")
    weights = is_weights(q / total, beta)[indices]
    return indices, weights.astype(np.float32)


@dataclass(frozen=True)
class Batch:
    """A minibatch of transitions; row ``k`` of every array belongs to the same transition.

    ``terminated`` is 1.0 for a true terminal state and 0.0 otherwise (a time limit included: it
    still bootstraps), ``weights`` the importance-sampling weights (all ones for uniform replay) and
    ``indices`` the buffer slots, to hand back to ``update_priorities``. ``discount`` is each transition's
    bootstrap discount ``gamma^k`` where the buffer stores n-step transitions (:mod:`ddpg_lib.core.nstep`),
    None where every transition is one step long and bootstraps with the agent's ``gamma``.

    The shapes are checked against each other once, here, where the batch is built
    (:func:`ddpg_lib.core.validation.batch_fields`: numpy arrays, one row per transition, float32), and the
    batch is frozen; ``DDPG.update`` checks the columns against the agent's sizes.
    """

    obs: np.ndarray  # (B, obs_dim) float32
    action: np.ndarray  # (B, act_dim) float32
    reward: np.ndarray  # (B,) float32
    next_obs: np.ndarray  # (B, obs_dim) float32
    terminated: np.ndarray  # (B,) float32
    weights: np.ndarray  # (B,) float32
    indices: np.ndarray  # (B,) int64
    discount: np.ndarray | None = None  # (B,) float32, n-step buffers only
    MATRICES: ClassVar[tuple[str, ...]] = ("obs", "action", "next_obs")  # (B, n); every other field is (B,)

    def __post_init__(self) -> None:
        batch_fields(self)

    def __len__(self) -> int:
        return int(self.indices.shape[0])


def row_columns(obs_dim: int, act_dim: int, discount: bool = False) -> tuple[slice | int, ...]:
    """Where the fields of a transition sit in its storage row ``[obs | action | reward | next_obs |
    terminated]`` (``2 obs_dim + act_dim + 2`` floats), and ``discount`` after them where the buffer stores
    one: the column of each, in that order, for ``storage[:, column]``. The buffer's named views and every
    minibatch's fields both come from here."""
    o, a = obs_dim, act_dim
    columns = (slice(0, o), slice(o, o + a), o + a, slice(o + a + 1, 2 * o + a + 1), 2 * o + a + 1)
    return (*columns, 2 * o + a + 2) if discount else columns


_PRIORITY_ARGS = ("indices", "td_errors")  # the argument names in update_priorities' errors


class ReplayBuffer:
    """Uniform experience replay with FIFO overwrite.

    ``sample`` draws ``batch_size`` slots uniformly with replacement; ``weights`` are all ones and
    ``update_priorities`` only validates its input, so both buffers plug into the same loop.

    ``store_discount`` makes it an n-step buffer: every ``add`` then gives the transition's bootstrap
    discount ``gamma^k`` (:class:`~ddpg_lib.core.nstep.NStepWindow`), and every batch carries it.
    """

    _extra_state_keys: tuple[str, ...] = ()  # what a subclass's state_dict adds

    def __init__(self, capacity: int, obs_dim: int, act_dim: int, seed: int | None = None,
                 store_discount: bool = False) -> None:
        self.capacity = integer("capacity", capacity, 1, MAX_CAPACITY)
        self.obs_dim, self.act_dim = integer("obs_dim", obs_dim, 1, MAX_DIM), integer("act_dim", act_dim, 1, MAX_DIM)
        self.rng = np.random.default_rng(seed_value("seed", seed))
        # One row per transition, so that a minibatch is a single gather; the named fields are views into it.
        self._columns = row_columns(self.obs_dim, self.act_dim, flag("store_discount", store_discount))
        self._storage = _zeros_for(self.capacity, self._columns[-1] + 1)  # an int: the last column
        views = [self._storage[:, column] for column in self._columns]
        self.obs, self.action, self.reward, self.next_obs, self.terminated = views[:5]
        self.discount: np.ndarray | None = views[5] if store_discount else None
        self._next = 0  # slot the next transition goes to
        self._size = 0

    def __len__(self) -> int:
        return self._size

    def add(self, obs: ArrayLike, action: ArrayLike, reward: float, next_obs: ArrayLike,
            terminated: bool, discount: float | None = None) -> int:
        """Store one transition, overwriting the oldest when full; return its slot. ``discount``: its
        ``gamma^k``, given to an n-step buffer (``store_discount``) and to no other."""
        return self._store(*self._check_transition(obs, action, reward, next_obs, terminated, discount))

    def sample(self, batch_size: int, beta: float = 0.0) -> Batch:
        """``batch_size`` transitions drawn uniformly with replacement (``beta`` is validated, unused)."""
        batch_size, _ = self._check_sample_args(batch_size, beta)
        idx = self.rng.integers(0, self._size, size=batch_size)
        return self._gather(idx, np.ones(batch_size, dtype=np.float32))

    def update_priorities(self, indices: ArrayLike, td_errors: ArrayLike) -> None:
        """No-op for uniform replay, after the same validation as the prioritized buffer."""
        self._check_priority_args(indices, td_errors)

    # -- persistence (used by checkpoints) ---------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """The stored part of the buffer and its RNG state, as numpy arrays and plain values (``discount``
        too in an n-step buffer)."""
        n = self._size
        state = {
            "capacity": self.capacity, "next": self._next, "size": n,
            "obs": self.obs[:n].copy(), "action": self.action[:n].copy(),
            "reward": self.reward[:n].copy(), "next_obs": self.next_obs[:n].copy(),
            "terminated": self.terminated[:n].copy(), "rng": self.rng.bit_generator.state,
        }
        if self.discount is not None:
            state["discount"] = self.discount[:n].copy()
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`state_dict` returned (same capacity and dimensions); checked first."""
        self._check_state(state)
        n = int(state["size"])
        for name in self._fields():
            getattr(self, name)[:n] = state[name]
        self._size, self._next = n, int(state["next"])
        self.rng.bit_generator.state = state["rng"]

    def _check_state(self, state: dict[str, Any]) -> None:
        missing = [k for k in (*_STATE_KEYS, *self._extra_state_keys) if not isinstance(state, dict) or k not in state]
        if missing:
            raise ValueError(f"state must be a dict with the keys {list(_STATE_KEYS + self._extra_state_keys)}; "
                             f"missing {missing}")
        if int(state["capacity"]) != self.capacity:
            raise ValueError(f"state has capacity {state['capacity']}, buffer has {self.capacity}")
        n = int(state["size"])
        if not 0 <= n <= self.capacity or not 0 <= int(state["next"]) < self.capacity:
            raise ValueError(f"state has size {n} and next slot {state['next']} for capacity {self.capacity}")
        if ("discount" in state) != (self.discount is not None):
            raise ValueError(f"state {'has' if 'discount' in state else 'has no'} discounts (an n-step buffer's); "
                             f"this buffer has store_discount={self.discount is not None}")
        shapes = {"obs": (n, self.obs_dim), "action": (n, self.act_dim), "reward": (n,),
                  "next_obs": (n, self.obs_dim), "terminated": (n,), "discount": (n,)}
        for name, shape in ((name, shapes[name]) for name in self._fields()):
            if np.shape(state[name]) != shape:
                raise ValueError(f"state[{name!r}] has shape {np.shape(state[name])}, expected {shape}")

    # -- helpers -------------------------------------------------------------------------------
    def _fields(self) -> tuple[str, ...]:
        """The names of the stored fields: the transition's five, and ``discount`` in an n-step buffer."""
        return ("obs", "action", "reward", "next_obs", "terminated") + (() if self.discount is None else ("discount",))

    def _check_transition(self, obs: ArrayLike, action: ArrayLike, reward: float, next_obs: ArrayLike,
                          terminated: bool, discount: float | None) -> tuple[Any, ...]:
        """The arguments of :meth:`add`, checked and converted, or an error that names the bad one."""
        if (discount is None) != (self.discount is None):
            raise ValueError("discount must be given to an n-step buffer (store_discount=True) and to no other; "
                             f"this buffer has store_discount={self.discount is not None}, got discount={discount!r}")
        checked_discount = None if discount is None else number("discount", discount, ge=0.0, le=1.0)
        return (finite_vector("obs", obs, self.obs_dim), finite_vector("action", action, self.act_dim),
                number("reward", reward), finite_vector("next_obs", next_obs, self.obs_dim),
                flag("terminated", terminated), checked_discount)

    def _store(self, obs: np.ndarray, action: np.ndarray, reward: float, next_obs: np.ndarray,
               terminated: bool, discount: float | None = None) -> int:
        """Write a checked transition into the next slot and advance the FIFO; return the slot."""
        slot = self._next
        self.obs[slot] = obs
        self.action[slot] = action
        self.reward[slot] = reward
        self.next_obs[slot] = next_obs
        self.terminated[slot] = 1.0 if terminated else 0.0
        if self.discount is not None:
            self.discount[slot] = discount
        self._next = (slot + 1) % self.capacity
        self._size = min(self._size + 1, self.capacity)
        return slot

    def _gather(self, idx: np.ndarray, weights: np.ndarray) -> Batch:
        rows = self._storage.take(idx, axis=0)
        obs, action, reward, next_obs, terminated, *discount = (rows[:, column] for column in self._columns)
        return Batch(obs=obs, action=action, reward=reward, next_obs=next_obs, terminated=terminated,
                     weights=weights, indices=idx, discount=discount[0] if discount else None)

    def _check_sample_args(self, batch_size: Any, beta: Any) -> tuple[int, float]:
        """``batch_size`` an integer >= 1, ``beta`` in ``[0, 1]``, and something to sample from."""
        if not (type(batch_size) is int and 1 <= batch_size <= MAX_SAMPLE):
            batch_size = integer("batch_size", batch_size, 1, MAX_SAMPLE)
        if not (type(beta) is float and 0.0 <= beta <= 1.0):  # fast path for the usual float; the
            beta = number("beta", beta, ge=0.0, le=1.0)  # checker converts or refuses everything else
        if self._size == 0:
            raise ValueError("cannot sample from an empty buffer: add transitions first")
        return batch_size, beta

    def _check_priority_args(self, indices: ArrayLike, td_errors: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """``indices`` as int64 slots in ``[0, len(self))`` and ``td_errors`` as finite float64, one per index."""
        return indexed_values(indices, td_errors, self._size, names=_PRIORITY_ARGS, upper_name="len(buffer)")


_STATE_KEYS = ("capacity", "next", "size", "obs", "action", "reward", "next_obs", "terminated", "rng")


def _zeros_for(capacity: int, width: int) -> np.ndarray:
    """The buffer's ``(capacity, width)`` float32 storage; ``ValueError`` naming the capacity where it
    does not fit in memory."""
    try:
        return np.zeros((capacity, width), dtype=np.float32)
    except MemoryError:
        raise ValueError(f"capacity={capacity} transitions of {width} floats need "
                         f"{capacity * width * 4 / 2**30:.1f} GiB, more than this machine can allocate") from None


@jit
def _priority_kernel(idx: np.ndarray, n_filled: int, td: np.ndarray, alpha: float, eps: float, floor: float,
                     out: np.ndarray) -> tuple[bool, float]:
    """Check and compute in one pass. If every index lies in ``[0, n_filled)`` and every TD error is
    finite, write ``out[k] = p_k**alpha`` with ``p_k = max(|delta_k| + eps, floor)`` (a :class:`PriorityRule`)
    and return ``(True, max_k p_k)``; else return ``(False, 0.0)``, and
    :func:`ddpg_lib.core.validation.indexed_values` names the bad argument. PER has ``floor = 0`` (the
    numerators of :func:`sampling_probabilities`), LAP ``eps = 0`` and ``floor = kappa`` (:func:`lap_priorities`).
    """
    largest = 0.0
    for k in range(td.shape[0]):
        if idx[k] < 0 or idx[k] >= n_filled or not np.isfinite(td[k]):
            return False, 0.0
        p = max(abs(td[k]) + eps, floor)
        largest = max(largest, p)
        out[k] = p ** alpha
    return True, largest


@dataclass(frozen=True)
class PriorityRule:
    """How :class:`PrioritizedReplayBuffer` turns a TD error into a transition's priority:

        p_i = max(|delta_i| + eps, min_priority),   stored as p_i^alpha,   P(i) = p_i^alpha / sum_k p_k^alpha.

    * PER (Schaul et al., 2015, Sec. 3.3), :meth:`per`: ``eps > 0``, no floor, importance-sampling
      weights (:func:`is_weights`); before any update ``p_max = 1``.
    * LAP (Fujimoto et al., 2020), :meth:`lap`: ``eps = 0``, the floor ``kappa`` (:func:`lap_priorities`),
      no importance weights; before any update ``p_max = kappa``.

    Every priority is positive (``eps > 0`` or ``min_priority > 0``, checked here), so every stored
    transition can be drawn and every IS weight is finite. Values are checked and stored as floats.
    """

    alpha: float
    """The prioritisation exponent, ``>= 0``; 0 gives uniform (stratified) sampling."""
    eps: float
    """Added to ``|delta|``, ``>= 0``."""
    min_priority: float = 0.0
    """The floor of ``p``, ``>= 0``."""
    start: float = 1.0
    """``p_max`` before any update, ``> 0``: new transitions enter at ``p_max^alpha``."""
    weighted: bool = True
    """``sample`` returns the importance-sampling weights for its ``beta``; else ones, whatever ``beta``."""

    def __post_init__(self) -> None:
        for name, bounds in (("alpha", dict(ge=0.0)), ("eps", dict(ge=0.0)), ("min_priority", dict(ge=0.0)),
                             ("start", dict(gt=0.0))):
            object.__setattr__(self, name, number(name, getattr(self, name), **bounds))
        object.__setattr__(self, "weighted", flag("weighted", self.weighted))
        if self.eps == 0.0 and self.min_priority == 0.0:
            raise ValueError("eps or min_priority must be > 0, got both 0: a transition of TD error 0 would "
                             "get priority 0 and never be drawn again")

    @classmethod
    def per(cls, alpha: float = 0.6, eps: float = 1e-6) -> PriorityRule:
        """PER's rule, ``p = |delta| + eps`` with ``eps > 0``, and importance-sampling weights."""
        return cls(number("alpha", alpha, ge=0.0), number("eps", eps, gt=0.0))

    @classmethod
    def lap(cls, alpha: float = 0.4, min_priority: float = 1.0) -> PriorityRule:
        """LAP's rule, ``p = max(|delta|, kappa)`` with ``kappa = min_priority > 0`` (:func:`lap_priorities`),
        no importance weights; the first transitions enter at ``kappa^alpha``."""
        kappa = number("min_priority", min_priority, gt=0.0)
        return cls(number("alpha", alpha, ge=0.0), eps=0.0, min_priority=kappa, start=kappa, weighted=False)


class PrioritizedReplayBuffer(ReplayBuffer):
    """Prioritized replay over a :class:`SumTree`: proportional PER (Schaul et al., 2015) by default, or
    any other :class:`PriorityRule` (LAP's: :class:`LossAdjustedReplayBuffer`).

    Args:
        capacity: number of transitions kept (FIFO overwrite).
        obs_dim, act_dim: sizes of the observation and action vectors.
        alpha: prioritisation exponent, ``>= 0`` (0.6 where not given); 0 gives uniform (stratified) sampling.
        eps: ``> 0``, added to ``|delta|`` so that no transition gets zero probability (1e-6 where not given).
        seed: seeds the buffer's own ``np.random.Generator``.
        skip_newest: never sample the last filled slot ``len(buffer) - 1`` (the newest transition
            until the buffer is full), as the OpenAI baselines buffer does: its sum over
            ``[0, len - 1)`` leaves that slot's mass out. Off by default; the ``td3-repo`` preset
            turns it on. The IS weights still use the full total, as baselines' do.
        rule: the priority rule; by default PER's, ``PriorityRule.per(alpha, eps)``. Given, it replaces
            ``alpha`` and ``eps``, which must then not be given.
        store_discount: an n-step buffer (:class:`ReplayBuffer`); its priorities are the n-step TD errors'.
    """

    _extra_state_keys = ("priorities", "max_priority", "alpha", "eps", "min_priority")

    def __init__(self, capacity: int, obs_dim: int, act_dim: int, alpha: float | None = None,
                 eps: float | None = None, seed: int | None = None, skip_newest: bool = False,
                 rule: PriorityRule | None = None, store_discount: bool = False) -> None:
        self.rule = _priority_rule(alpha, eps, rule)
        super().__init__(capacity, obs_dim, act_dim, seed, store_discount)
        self.skip_newest = flag("skip_newest", skip_newest)
        self.tree = SumTree(self.capacity)
        self.max_priority = self.rule.start  # largest raw p = max(|delta| + eps, min_priority) so far
        self._slot = np.zeros(1, dtype=np.int64)
        self._value = np.zeros(1, dtype=np.float64)

    @property
    def alpha(self) -> float:
        return self.rule.alpha

    @property
    def eps(self) -> float:
        return self.rule.eps

    @property
    def min_priority(self) -> float:
        return self.rule.min_priority

    def add(self, obs: ArrayLike, action: ArrayLike, reward: float, next_obs: ArrayLike,
            terminated: bool, discount: float | None = None) -> int:
        """Store one transition at the largest priority seen so far, ``max_priority**alpha``; return its slot."""
        transition = self._check_transition(obs, action, reward, next_obs, terminated, discount)
        self._slot[0] = self._next
        self._value[0] = self.max_priority ** self.alpha
        self.tree.update_unchecked(self._slot, self._value)  # first: it refuses a total that overflows
        return self._store(*transition)

    def sample(self, batch_size: int, beta: float = 0.0) -> Batch:
        """Stratified proportional sample of ``batch_size`` transitions with IS weights for ``beta``.

        Transition ``i`` is drawn with probability ``P(i) = p_i^alpha / sum_k p_k^alpha``
        (:func:`sampling_probabilities` for PER) and weighted by ``w_i`` (:func:`is_weights`),
        normalised by the largest weight in the buffer; all ones for a rule without weights (LAP's).
        """
        batch_size, beta = self._check_sample_args(batch_size, beta)
        if not self.rule.weighted:
            beta = 0.0  # w_i = (min_k p_k / p_i)**0 = 1
        uniforms = self.rng.random(batch_size)
        total = self.tree.total
        if self.skip_newest and self._size > 1:
            total -= self.tree[self._size - 1]
        idx, weights = self.tree.sample_stratified(uniforms, total, beta)  # w_i = (min_k p_k / p_i)**beta
        return self._gather(idx, weights)

    def update_priorities(self, indices: ArrayLike, td_errors: ArrayLike) -> None:
        """Set ``p_i = max(|delta_i| + eps, min_priority)`` and store ``p_i**alpha``; for a repeated index
        the last wins.

        Checks everything first (``indices`` in ``[0, len(buffer))``, finite ``td_errors``, a
        finite total), so on error nothing has changed.
        """
        idx, td = indexed_arrays(indices, td_errors, _PRIORITY_ARGS)  # dtypes and lengths; entries below
        if idx.size == 0:
            return
        values = np.empty(idx.size, dtype=np.float64)
        rule = self.rule
        checked, largest = _priority_kernel(idx, self._size, td, rule.alpha, rule.eps, rule.min_priority, values)
        if not checked:  # an index or a TD error is bad: the full check raises the error that names it
            self._check_priority_args(idx, td)
            raise AssertionError("_priority_kernel refused arguments that validation accepts")  # pragma: no cover
        try:
            self.tree.update_unchecked(idx, values)
        except ValueError as err:  # the tree refused the write: nothing has changed
            raise ValueError(f"(|td_errors| + eps) ** alpha, or the sum of all priorities, overflows float64 "
                             f"(alpha = {self.alpha}); use a smaller alpha or smaller TD errors") from err
        self.max_priority = max(self.max_priority, largest)

    def priorities(self) -> np.ndarray:
        """Stored priorities ``p_i**alpha`` of the ``len(self)`` filled slots."""
        return self.tree.leaves()[:self._size]

    def state_dict(self) -> dict[str, Any]:
        state = super().state_dict()
        state.update(priorities=self.priorities(), max_priority=self.max_priority,
                     alpha=self.alpha, eps=self.eps, min_priority=self.min_priority)
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self._check_state(state)
        saved = (float(state["alpha"]), float(state["eps"]), float(state["min_priority"]))
        if saved != (self.alpha, self.eps, self.min_priority):
            raise ValueError(f"state has alpha={saved[0]}, eps={saved[1]}, min_priority={saved[2]}; buffer has "
                             f"alpha={self.alpha}, eps={self.eps}, min_priority={self.min_priority}")
        tree = SumTree(self.capacity)
        tree.update(np.arange(int(state["size"])), np.asarray(state["priorities"], dtype=np.float64))
        super().load_state_dict(state)
        self.tree = tree
        self.max_priority = float(state["max_priority"])


def _priority_rule(alpha: float | None, eps: float | None, rule: PriorityRule | None) -> PriorityRule:
    """PER's rule from ``alpha`` and ``eps`` (0.6 and 1e-6 where not given), or ``rule`` where one is given
    (and neither of them)."""
    if rule is None:
        return PriorityRule.per(0.6 if alpha is None else alpha, 1e-6 if eps is None else eps)
    if not isinstance(rule, PriorityRule):
        raise TypeError(f"rule must be a PriorityRule or None, got {type(rule).__name__}")
    if alpha is not None or eps is not None:
        raise ValueError(f"give rule or alpha and eps, not both: rule={rule} replaces alpha={alpha}, eps={eps}")
    return rule


class LossAdjustedReplayBuffer(PrioritizedReplayBuffer):
    """LAP's buffer (Fujimoto et al., 2020): the prioritized buffer with LAP's rule, nothing else,
    ``PrioritizedReplayBuffer(..., rule=PriorityRule.lap(alpha, min_priority))`` under its own name.

    Args:
        capacity, obs_dim, act_dim, seed: as for :class:`PrioritizedReplayBuffer`.
        alpha: exponent of the priority, ``>= 0`` (LAP's 0.4 by default).
        min_priority: ``kappa > 0``, the floor of ``|delta|``; also the Huber threshold of LAP's loss.

    Priorities ``max(|delta|, kappa)^alpha`` (:func:`lap_priorities`); a new transition gets the largest
    priority seen so far (``kappa^alpha`` before any update); ``sample`` returns weights of one whatever
    ``beta`` is (validated, unused).
    """

    def __init__(self, capacity: int, obs_dim: int, act_dim: int, alpha: float = 0.4,
                 min_priority: float = 1.0, seed: int | None = None, store_discount: bool = False) -> None:
        super().__init__(capacity, obs_dim, act_dim, seed=seed, rule=PriorityRule.lap(alpha, min_priority),
                         store_discount=store_discount)
