"""SumTree against a naive numpy model (cumsum + searchsorted), as property tests and edge cases."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ddpg_lib import SumTree
from ddpg_lib.sum_tree import _find_kernel, _update_kernel


def naive_find(leaves: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Leaf i with cumsum[i-1] <= s < cumsum[i], skipping zero leaves; s == total -> last non-empty."""
    cums = np.cumsum(leaves)
    out = np.searchsorted(cums, s, side="right")
    last_nonzero = np.flatnonzero(leaves)[-1]
    return np.minimum(out, last_nonzero)


values = st.floats(min_value=0.0, max_value=1e3, allow_nan=False, allow_infinity=False)


@st.composite
def tree_ops(draw):
    capacity = draw(st.sampled_from([1, 2, 3, 5, 7, 8, 13, 64, 100, 1000]))
    n_batches = draw(st.integers(1, 8))
    batches = []
    for _ in range(n_batches):
        k = draw(st.integers(1, 20))
        idx = draw(st.lists(st.integers(0, capacity - 1), min_size=k, max_size=k))
        vals = draw(st.lists(values, min_size=k, max_size=k))
        batches.append((idx, vals))
    return capacity, batches


@settings(max_examples=200, deadline=None)
@given(tree_ops(), st.lists(st.floats(0.0, 1.0), min_size=1, max_size=30))
def test_matches_naive_model(ops, fractions):
    capacity, batches = ops
    tree = SumTree(capacity)
    model = np.zeros(capacity)
    for idx, vals in batches:
        tree.update(np.array(idx), np.array(vals))
        for i, v in zip(idx, vals):  # sequential assignment: last write wins
            model[i] = v
        np.testing.assert_array_equal(tree.leaves(), model)
        np.testing.assert_allclose(tree.total, model.sum(), rtol=1e-12, atol=1e-12)
        positive = model[model > 0]
        assert tree.min == (positive.min() if positive.size else np.inf)
    if model.sum() > 0:
        s = np.array(fractions) * tree.total
        found = tree.find(s)
        assert np.all(model[found] > 0), "find returned an empty leaf"
        # Away from segment boundaries the answer is unique; compare there exactly.
        cums = np.cumsum(model)
        far = np.min(np.abs(s[:, None] - cums[None, :]), axis=1) > 1e-9 * max(1.0, tree.total)
        np.testing.assert_array_equal(found[far], naive_find(model, s)[far])
        # The defining property, with a rounding slack.
        lo = cums[found] - model[found]
        assert np.all(lo <= s + 1e-9 * tree.total) and np.all(s <= cums[found] + 1e-9 * tree.total)


@settings(max_examples=50, deadline=None)
@given(tree_ops())
def test_interpreted_kernels_equal_compiled(ops):
    """The plain-Python kernels (what runs without numba) give exactly the compiled results."""
    capacity, batches = ops
    compiled, interpreted = SumTree(capacity), SumTree(capacity)
    for idx, vals in batches:
        idx, vals = np.array(idx, dtype=np.int64), np.array(vals, dtype=np.float64)
        _update_kernel(compiled._tree, compiled._size, idx, vals)
        _update_kernel.py_func(interpreted._tree, interpreted._size, idx, vals)
    np.testing.assert_array_equal(compiled._tree, interpreted._tree)
    if compiled.total > 0:
        s = np.linspace(0, compiled.total, 17)
        np.testing.assert_array_equal(_find_kernel(compiled._tree, compiled._size, s),
                                      _find_kernel.py_func(compiled._tree, compiled._size, s))


def test_large_tree_2_pow_20():
    capacity = 2**20
    rng = np.random.default_rng(1)
    tree = SumTree(capacity)
    model = rng.random(capacity)
    model[rng.random(capacity) < 0.1] = 0.0  # some empty slots
    tree.update(np.arange(capacity), model)
    for _ in range(20):
        idx = rng.integers(0, capacity, 64)
        vals = rng.random(64) * 10
        tree.update(idx, vals)
        model[idx] = vals  # numpy fancy assignment is last-wins too
    np.testing.assert_allclose(tree.total, model.sum(), rtol=1e-12)
    s = rng.random(10_000) * tree.total
    found = tree.find(s)
    np.testing.assert_array_equal(found, naive_find(model, s))
    assert tree.min == model[model > 0].min()


def test_duplicates_last_wins_and_ancestors_consistent():
    tree = SumTree(6)
    tree.update([2, 2, 5, 2], [1.0, 7.0, 3.0, 4.0])
    assert tree[2] == 4.0 and tree[5] == 3.0
    assert tree.total == 7.0
    # every internal node equals the sum of its children
    size = tree._size
    for node in range(1, size):
        assert tree._tree[node, 0] == tree._tree[2 * node, 0] + tree._tree[2 * node + 1, 0]


def test_drift_after_millions_of_updates():
    """Root stays equal to the leaf sum (~1e-9 relative) after 2 million single-leaf updates."""
    capacity = 1000
    rng = np.random.default_rng(0)
    tree = SumTree(capacity)
    n_rounds, per_round = 31_250, 64  # 2,000,000 leaf writes
    for _ in range(n_rounds):
        idx = rng.integers(0, capacity, per_round)
        # values spanning 12 orders of magnitude make naive delta-accumulation drift badly
        vals = 10.0 ** rng.uniform(-6, 6, per_round)
        tree.update(idx, vals)
    leaves = tree.leaves()
    assert abs(tree.total - np.sum(leaves)) <= 1e-9 * np.sum(leaves)
    # and after setting all but one to zero, the root is exactly that one value
    tree.update(np.arange(1, capacity), np.zeros(capacity - 1))
    assert tree.total == tree[0]


def test_find_edges_never_empty_or_outside():
    tree = SumTree(10)
    tree.update([0, 1, 2, 3], [0.25, 0.25, 0.0, 0.5])  # slot 2 empty; 4..9 never filled
    total = tree.total
    assert total == 1.0
    cases = {0.0: 0, np.nextafter(0.25, 0): 0, 0.25: 1, np.nextafter(0.5, 0): 1,
             0.5: 3,  # boundary of the empty slot 2: skipped
             np.nextafter(total, 0): 3, total: 3}
    found = tree.find(list(cases))
    assert found.tolist() == list(cases.values())
    # Leading zeros: s = 0 must skip them too.
    tree2 = SumTree(5)
    tree2.update([3], [2.0])
    assert tree2.find([0.0, 1.0, 2.0]).tolist() == [3, 3, 3]


def test_find_with_values_that_do_not_add_up_exactly():
    """Sums like 0.1 + 0.2 round; s just below total must still land on a non-empty leaf."""
    tree = SumTree(3)
    tree.update([0, 1], [0.1, 0.2])
    for s in [np.nextafter(tree.total, 0), tree.total, 0.30000000000000004, 0.3]:
        assert tree.find(s)[0] in (0, 1)


def test_capacity_one():
    tree = SumTree(1)
    tree.update(0, 2.5)
    assert tree.total == 2.5 and tree.min == 2.5
    assert tree.find([0.0, 1.0, 2.5]).tolist() == [0, 0, 0]
    assert tree[0] == 2.5


@pytest.mark.parametrize("capacity", [0, -3, 2.5, "8", True, None])
def test_bad_capacity(capacity):
    with pytest.raises(ValueError, match="capacity"):
        SumTree(capacity)


def test_bad_input_leaves_tree_unchanged():
    tree = SumTree(4)
    tree.update([0, 1], [1.0, 2.0])
    before = tree._tree.copy()
    with pytest.raises(IndexError):
        tree.update([0, 4], [5.0, 5.0])
    with pytest.raises(IndexError):
        tree.update([-1], [5.0])
    with pytest.raises(ValueError, match="finite"):
        tree.update([0, 1], [5.0, np.nan])
    with pytest.raises(ValueError, match=">= 0"):
        tree.update([0], [-1.0])
    with pytest.raises(ValueError, match="shape"):
        tree.update([0, 1], [1.0])
    with pytest.raises(TypeError, match="integers"):
        tree.update([0.5], [1.0])
    with pytest.raises(ValueError, match="prefix_sums"):
        tree.find([-0.1])
    with pytest.raises(ValueError, match="prefix_sums"):
        tree.find([3.5])
    with pytest.raises(ValueError, match="prefix_sums"):
        tree.find([np.nan])
    np.testing.assert_array_equal(tree._tree, before)
    with pytest.raises(ValueError, match="all zero"):
        SumTree(3).find([0.0])
