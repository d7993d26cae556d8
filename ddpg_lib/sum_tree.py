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
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ddpg_lib._jit import jit


class OutOfRangeError(IndexError, ValueError):
    """An index outside the valid range (an ``IndexError`` that is also a ``ValueError``)."""


@jit
def _update_kernel(tree: np.ndarray, size: int, leaves: np.ndarray, values: np.ndarray) -> None:
    """Write ``values`` into ``leaves`` in order (so the last write to a leaf wins), then recompute
    every ancestor of the touched leaves exactly once, one level at a time up to the root.

    ``tree[node, 0]`` is the node's sum and ``tree[node, 1]`` its min (kept side by side, so one
    cache line brings both).
    """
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


@jit
def _find_kernel(tree: np.ndarray, size: int, prefix_sums: np.ndarray) -> np.ndarray:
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


class SumTree:
    """Sum tree over ``capacity`` non-negative leaves, all starting at 0, with batched operations.

    >>> tree = SumTree(4)
    >>> tree.update([0, 1, 3], [1.0, 2.0, 3.0])
    >>> tree.total, tree.min
    (6.0, 1.0)
    >>> tree.find([0.0, 0.99, 1.0, 2.99, 3.0, 5.99]).tolist()   # leaf 2 is empty: never returned
    [0, 0, 1, 1, 3, 3]
    """

    def __init__(self, capacity: int) -> None:
        if isinstance(capacity, bool) or not isinstance(capacity, (int, np.integer)) or capacity < 1:
            raise ValueError(f"capacity must be an integer >= 1, got {capacity!r}")
        self.capacity = int(capacity)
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
        idx = self._check_indices(indices)
        values = self._tree[idx + self._size, 0]
        return float(values) if np.ndim(indices) == 0 else values

    def leaves(self) -> np.ndarray:
        """A copy of all ``capacity`` leaf values."""
        return self._tree[self._size:self._size + self.capacity, 0].copy()

    def update(self, indices: ArrayLike, values: ArrayLike) -> None:
        """Set ``leaves[indices] = values``; for a repeated index the last value wins.

        Validates everything first, so on error the tree is unchanged.
        """
        idx = np.atleast_1d(self._check_indices(indices))
        vals = np.atleast_1d(np.asarray(values, dtype=np.float64))
        if vals.shape != idx.shape:
            raise ValueError(f"values must have the shape of indices {idx.shape}, got {vals.shape}")
        if not np.all(np.isfinite(vals)) or np.any(vals < 0):
            raise ValueError("values must be finite and >= 0")
        _update_kernel(self._tree, self._size, idx, vals)

    def find(self, prefix_sums: ArrayLike) -> np.ndarray:
        """For each ``s`` in ``[0, total]``, the leaf ``i`` with ``sum(leaves[:i]) <= s < sum(leaves[:i+1])``.

        ``s == total`` (and anything rounding pushes past the last boundary) maps to the last
        non-empty leaf. The returned leaf is never a zero leaf.
        """
        s = np.atleast_1d(np.asarray(prefix_sums, dtype=np.float64))
        if s.ndim != 1:
            raise ValueError(f"prefix_sums must be a scalar or a 1-D array, got shape {s.shape}")
        total = self.total
        if total <= 0.0:
            raise ValueError("find on a tree whose leaves are all zero")
        if not np.all(np.isfinite(s)) or np.any(s < 0.0) or np.any(s > total):
            raise ValueError(f"prefix_sums must lie in [0, total] = [0, {total}]")
        return _find_kernel(self._tree, self._size, s)

    def _check_indices(self, indices: ArrayLike) -> np.ndarray:
        idx = np.asarray(indices)
        if idx.dtype == bool or not np.issubdtype(idx.dtype, np.integer):
            if idx.size == 0:
                return idx.astype(np.int64)
            raise TypeError(f"indices must be integers, got dtype {idx.dtype}")
        idx = idx.astype(np.int64, copy=False)
        if idx.size and (idx.min() < 0 or idx.max() >= self.capacity):
            raise OutOfRangeError(f"indices must lie in [0, {self.capacity}), got range "
                             f"[{idx.min()}, {idx.max()}]")
        return idx
