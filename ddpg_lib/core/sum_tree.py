"""A batched sum tree (with a min tree beside it) for proportional prioritized replay.

Introduced in ``notebooks/01_sum_tree``. The tree is an implicit binary heap in one float64 array
holding a sum and a min per node: node 1 is the root, node ``i`` has children ``2i`` and
``2i + 1``, and the ``capacity`` leaves sit at ``size .. size + capacity - 1`` where ``size`` is
the smallest power of two ``>= capacity``; the padding leaves stay at zero, so any capacity works.
Every interval in this module is half-open.

Schaul et al. (2015), Sec. 3.3 / Appendix B.2.1: sampling transition ``i`` with probability
``p_i / sum_k p_k`` is the same as drawing ``s ~ U[0, total)`` and finding the leaf ``i`` with
``sum(p[:i]) <= s < sum(p[:i + 1])``, which a descent from the root answers in O(log N).

Floating-point robustness (why the root never drifts and ``find`` never returns an empty leaf):

* ``update`` does not add deltas to the ancestors; it recomputes each ancestor as the sum of its two
  children. The stored sums are therefore always a fresh function of the current leaves, with a
  rounding error of at most ``depth * 2**-53`` relative, no matter how many updates came before.
* The descent goes right only when the right child holds positive mass. A prefix sum that rounding
  pushes past the mass of a left subtree therefore lands on the last non-empty leaf of that
  subtree, never on a zero leaf (empty slot or padding) to its right.

The min tree holds, for each node, the smallest *positive* leaf beneath it (``inf`` when all are
zero). The replay buffer needs it for the importance-sampling weights, whose normaliser is the
largest weight in the whole buffer, i.e. the one of the smallest stored priority.

The public methods check their arguments (:mod:`ddpg_lib.core.validation`), except the two that the replay
buffer calls once per environment step on values it has checked itself: :meth:`SumTree.update_unchecked`
and :meth:`SumTree.sample_stratified`. Both still keep the tree consistent whatever they are given
in range: a write that would make the total overflow is refused, and a stratified draw only ever
returns non-empty leaves.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ddpg_lib.core._jit import jit
from ddpg_lib.core.validation import OutOfRangeError, finite_array, index_array, indexed_values, positive_int

# OutOfRangeError lives in validation and is importable here too; the kernels are what lesson 01 shows
__all__ = ["OutOfRangeError", "SumTree", "find_kernel", "stratified_kernel", "update_kernel"]


@jit
def update_kernel(tree: np.ndarray, size: int, leaves: np.ndarray, values: np.ndarray) -> bool:
    """Write ``values`` into ``leaves`` in order (so the last write to a leaf wins), then recompute
    every ancestor of the touched leaves exactly once, one level at a time up to the root.

    ``tree[node, 0]`` is the node's sum and ``tree[node, 1]`` its min (kept side by side, so one
    cache line brings both). Writes nothing and returns ``False`` if ``total + sum(values)``, a
    bound on the new total, is not finite; returns ``True`` after the write.
    """
    bound = tree[1, 0]
    for k in range(values.shape[0]):
        bound += values[k]
    if not np.isfinite(bound):
        return False
    n = leaves.shape[0]
    nodes = np.empty(n, dtype=np.int64)
    for k in range(n):
        node = leaves[k] + size
        tree[node, 0] = values[k]
        tree[node, 1] = values[k] if values[k] > 0.0 else np.inf
        nodes[k] = node
    # All leaves sit at the same depth, so ``nodes`` always holds one level. A parent is marked
    # (its sum set to NaN) when first queued, so siblings and duplicates queue it only once.
    while n > 0 and nodes[0] > 1:
        m = 0
        for k in range(n):
            parent = nodes[k] // 2
            if not np.isnan(tree[parent, 0]):
                tree[parent, 0] = np.nan
                nodes[m] = parent
                m += 1
        n = m
        for k in range(n):
            node = nodes[k]
            tree[node, 0] = tree[2 * node, 0] + tree[2 * node + 1, 0]
            tree[node, 1] = min(tree[2 * node, 1], tree[2 * node + 1, 1])
    return True


@jit
def find_kernel(tree: np.ndarray, size: int, prefix_sums: np.ndarray) -> np.ndarray:
    """Descend from the root once per prefix sum; return leaf indices (0-based)."""
    out = np.empty(prefix_sums.shape[0], dtype=np.int64)
    for k in range(prefix_sums.shape[0]):
        s = prefix_sums[k]
        node = 1
        while node < size:
            left = 2 * node
            if s < tree[left, 0] or tree[left + 1, 0] <= 0.0:
                node = left
            else:
                s -= tree[left, 0]
                node = left + 1
        out[k] = node - size
    return out


@jit
def stratified_kernel(tree: np.ndarray, size: int, uniforms: np.ndarray, total: float,
                       beta: float) -> tuple[np.ndarray, np.ndarray]:
    """Prefix sums ``s_k = (k + u_k) * total / B`` clipped to ``[0, total]``, their leaves, and the
    weights ``(min leaf / leaf)**beta`` as float32."""
    batch_size = uniforms.shape[0]
    segment = total / batch_size
    prefix = np.empty(batch_size, dtype=np.float64)
    for k in range(batch_size):
        prefix[k] = max(min((k + uniforms[k]) * segment, total), 0.0)
    idx = find_kernel(tree, size, prefix)
    weights = np.empty(batch_size, dtype=np.float32)
    smallest = tree[1, 1]
    for k in range(batch_size):
        weights[k] = (smallest / tree[idx[k] + size, 0]) ** beta
    return idx, weights


class SumTree:
    """Sum tree over ``capacity`` non-negative leaves, all starting at 0, with batched operations.

    >>> tree = SumTree(4)
    >>> tree.update([0, 1, 3], [1.0, 2.0, 3.0])
    >>> tree.total, tree.min, tree[3]
    (6.0, 1.0, 3.0)
    >>> tree.find([0.0, 0.99, 1.0, 2.99, 3.0, 5.99]).tolist()   # leaf 2 is empty: never returned
    [0, 0, 1, 1, 3, 3]
    >>> idx, weights = tree.sample_stratified(np.array([0.5, 0.5, 0.5]), beta=1.0)  # s = 1, 3, 5
    >>> idx.tolist(), [round(w, 3) for w in weights.tolist()]   # (min / leaf) ** beta
    ([1, 3, 3], [0.5, 0.333, 0.333])
    """

    def __init__(self, capacity: int) -> None:
        self.capacity = positive_int("capacity", capacity)
        self._size = 1 << (self.capacity - 1).bit_length()  # smallest power of two >= capacity
        self._tree = np.zeros((2 * self._size, 2), dtype=np.float64)  # [:, 0] sums, [:, 1] mins
        self._tree[:, 1] = np.inf

    def __len__(self) -> int:
        return self.capacity

    @property
    def total(self) -> float:
        """Sum of all leaves."""
        return float(self._tree[1, 0])

    @property
    def min(self) -> float:
        """Smallest positive leaf, or ``inf`` if every leaf is zero."""
        return float(self._tree[1, 1])

    def __getitem__(self, indices: ArrayLike) -> np.ndarray | float:
        """The leaf value at an index (a ``float``), or at an array of indices (an array of their shape)."""
        if type(indices) is int and 0 <= indices < self.capacity:  # one leaf: the common case, first
            return float(self._tree[indices + self._size, 0])
        idx = index_array("indices", indices, self.capacity)
        values = self._tree[idx + self._size, 0]
        return float(values[0]) if np.ndim(indices) == 0 else values.reshape(np.shape(indices))

    def kernel_arguments(self) -> tuple[np.ndarray, int]:
        """What the compiled kernels take: the heap of ``(sum, min)`` rows (the root at row 1) and the leaf
        offset (the smallest power of two >= capacity). For timing the kernels alone; not to be written to."""
        return self._tree, self._size

    def leaves(self) -> np.ndarray:
        """A copy of all ``capacity`` leaf values."""
        return self._tree[self._size:self._size + self.capacity, 0].copy()

    def update(self, indices: ArrayLike, values: ArrayLike) -> None:
        """Set ``leaves[indices] = values``; for a repeated index the last value wins.

        Validates everything first, so on error the tree is unchanged: ``indices`` integers in
        ``[0, capacity)``, ``values`` finite, ``>= 0``, one per index, and a finite total after.
        """
        self.update_unchecked(*indexed_values(indices, values, self.capacity, ge=0.0))

    def update_unchecked(self, indices: np.ndarray, values: np.ndarray) -> None:
        """:meth:`update` for arguments the caller has checked: a trusted batched write.

        ``indices`` must be a 1-D int64 array in ``[0, capacity)`` and ``values`` a float64 array of
        the same length, finite and ``>= 0`` (as :func:`ddpg_lib.core.validation.indexed_values` returns
        them); anything else may corrupt the tree. The one check left, as cheap as it is important:
        if ``total + sum(values)`` (a bound on the new total: the leaves overwritten are not
        subtracted) overflows float64, nothing is written and ``ValueError`` is raised.
        """
        if not update_kernel(self._tree, self._size, indices, values):
            raise ValueError(f"the sum of the leaves overflows float64: the total {self.total} plus the values "
                             f"written, {sum(values.tolist())}, is not finite; nothing was written")

    def find(self, prefix_sums: ArrayLike) -> np.ndarray:
        """For each ``s`` in ``[0, total]``, the leaf ``i`` with ``sum(leaves[:i]) <= s < sum(leaves[:i+1])``.

        ``s == total`` (and anything rounding pushes past the last boundary) maps to the last
        non-empty leaf. The returned leaf is never a zero leaf.
        """
        if np.ndim(prefix_sums) > 1:
            raise ValueError(f"prefix_sums must be a scalar or a 1-D array, got shape {np.shape(prefix_sums)}")
        total = self.total
        if total <= 0.0:
            raise ValueError("find on a tree whose leaves are all zero")
        return find_kernel(self._tree, self._size, finite_array("prefix_sums", prefix_sums, ge=0.0, le=total))

    def sample_stratified(self, uniforms: np.ndarray, total: float | None = None,
                          beta: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Stratified proportional sampling: one leaf per stratum, and its importance weight.

        With ``B = len(uniforms)``, stratum ``k`` is ``[k * total / B, (k + 1) * total / B)`` and the
        prefix sum drawn in it is ``s_k = (k + u_k) * total / B`` (Schaul et al., 2015, Appendix
        B.2.1); its leaf is ``find(s_k)``, so leaf ``i`` is drawn with probability
        ``P(i) = leaves[i] / total``. ``total`` defaults to :attr:`total`; a smaller one leaves the
        mass past it out (the leaves beyond it are never drawn).

        The weights undo the bias of drawing with ``P`` rather than uniformly over the ``N``
        non-empty leaves, normalised by the largest (Schaul et al., Sec. 3.4; ``is_weights`` in
        :mod:`ddpg_lib.core.replay`): ``w_i = (N P(i))**-beta / max_j (N P(j))**-beta``, which is
        ``(min / leaves[i])**beta`` with :attr:`min` (and the full total, whatever ``total`` is),
        as float32. ``beta = 0`` gives ones.

        Trusted arguments, for the replay buffer's per-step path: ``uniforms`` a 1-D float64 array
        of draws in ``[0, 1)``, ``total`` in ``(0, self.total]``, ``beta`` a float. Whatever the
        draws, every ``s_k`` is clipped to ``[0, total]``, so each leaf returned is a non-empty one
        (unless the tree is all zero).
        """
        total = self.total if total is None else float(total)
        return stratified_kernel(self._tree, self._size, uniforms, total, float(beta))
