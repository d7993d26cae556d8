"""SumTree against a naive numpy model (cumsum + searchsorted), as property tests and edge cases."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ddpg_lib import SumTree
from ddpg_lib.core.replay import is_weights
from ddpg_lib.core.sum_tree import OutOfRangeError, find_kernel, stratified_kernel, update_kernel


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
    """The plain-Python kernels (what numba compiles, as `py_func`) give exactly the compiled results."""
    capacity, batches = ops
    compiled, interpreted = SumTree(capacity), SumTree(capacity)
    for idx, vals in batches:
        idx, vals = np.array(idx, dtype=np.int64), np.array(vals, dtype=np.float64)
        update_kernel(compiled._tree, compiled._size, idx, vals)
        update_kernel.py_func(interpreted._tree, interpreted._size, idx, vals)
    np.testing.assert_array_equal(compiled._tree, interpreted._tree)
    if compiled.total > 0:
        s = np.linspace(0, compiled.total, 17)
        np.testing.assert_array_equal(find_kernel(compiled._tree, compiled._size, s),
                                      find_kernel.py_func(compiled._tree, compiled._size, s))
        u = np.linspace(0, 1, 9, endpoint=False)
        for a, b in zip(stratified_kernel(compiled._tree, compiled._size, u, compiled.total, 0.4),
                        stratified_kernel.py_func(compiled._tree, compiled._size, u, compiled.total, 0.4)):
            np.testing.assert_array_equal(a, b)


@settings(max_examples=100, deadline=None)
@given(tree_ops())
def test_update_unchecked_matches_naive_model(ops):
    """The trusted write is ``update`` without the checks: same leaves, total and min."""
    capacity, batches = ops
    checked, trusted = SumTree(capacity), SumTree(capacity)
    model = np.zeros(capacity)
    for idx, vals in batches:
        checked.update(idx, vals)
        trusted.update_unchecked(np.array(idx, dtype=np.int64), np.array(vals, dtype=np.float64))
        for i, v in zip(idx, vals):
            model[i] = v
        np.testing.assert_array_equal(trusted.leaves(), model)
        assert (trusted.total, trusted.min) == (checked.total, checked.min)
        np.testing.assert_allclose(trusted.total, model.sum(), rtol=1e-12, atol=1e-12)


@st.composite
def stratified_cases(draw):
    capacity = draw(st.sampled_from([1, 2, 3, 5, 8, 13, 64, 100]))
    sane = st.one_of(st.just(0.0), st.floats(1e-3, 1e3))  # a range where the float64 reference is exact enough
    leaves = np.array(draw(st.lists(sane, min_size=capacity, max_size=capacity)))
    if not leaves.any():
        leaves[draw(st.integers(0, capacity - 1))] = 1.0
    uniforms = np.array(draw(st.lists(st.floats(0.0, 1.0, exclude_max=True), min_size=1, max_size=40)))
    fraction = draw(st.sampled_from([1.0, 1.0, 0.5, 0.999, 1e-3]))  # total, or less (as skip_newest does)
    return leaves, uniforms, fraction, draw(st.floats(0.0, 1.0))


@settings(max_examples=200, deadline=None)
@given(stratified_cases())
def test_sample_stratified_matches_brute_force(case):
    """Stratum k of B draws s_k = (k + u_k) * total / B, returns the leaf of s_k, weighted by
    w_i = (N P(i))^-beta / max_j (N P(j))^-beta over the N non-empty leaves, P(i) = leaf_i / sum."""
    leaves, uniforms, fraction, beta = case
    tree = SumTree(leaves.size)
    tree.update(np.arange(leaves.size), leaves)
    total = tree.total * fraction
    idx, weights = tree.sample_stratified(uniforms, total, beta)
    b = uniforms.size
    s = np.minimum((np.arange(b) + uniforms) * (total / b), total)
    assert idx.dtype == np.int64 and weights.dtype == np.float32 and idx.shape == weights.shape == (b,)
    assert np.all(leaves[idx] > 0), "sample_stratified returned an empty leaf"
    filled = np.flatnonzero(leaves)
    w = np.zeros(leaves.size)
    w[filled] = is_weights(leaves[filled] / leaves[filled].sum(), beta)
    np.testing.assert_allclose(weights, w[idx], rtol=1e-5)
    cums = np.cumsum(leaves)
    far = np.min(np.abs(s[:, None] - cums[None, :]), axis=1) > 1e-9 * max(1.0, tree.total)
    np.testing.assert_array_equal(idx[far], naive_find(leaves, s)[far])
    np.testing.assert_array_equal(idx, tree.find(s))  # the same descent as find
    if fraction == 1.0:
        np.testing.assert_array_equal(idx, tree.sample_stratified(uniforms)[0])  # total by default


def test_sample_stratified_is_stratified():
    """With equal leaves and one draw per leaf, every leaf comes out exactly once, at any u."""
    tree = SumTree(16)
    tree.update(np.arange(16), np.ones(16))
    for u in (0.0, 0.5, 0.999):
        assert tree.sample_stratified(np.full(16, u))[0].tolist() == list(range(16))


@pytest.mark.parametrize("uniforms", [[-3.0, 0.5], [1.5, 7.0], [np.nan, 0.2], [-np.inf, np.inf]])
def test_sample_stratified_never_returns_an_empty_leaf_even_for_bad_draws(uniforms):
    tree = SumTree(10)
    tree.update([2, 5, 6], [1.0, 0.0, 3.0])  # leaves 0, 1, 3, 4, 5, 7, 8, 9 are empty
    idx, weights = tree.sample_stratified(np.array(uniforms), beta=1.0)
    assert set(idx.tolist()) <= {2, 6} and np.all((weights == 1.0) | (weights == np.float32(1 / 3)))


@pytest.mark.parametrize("write", ["update", "update_unchecked"])
def test_a_write_whose_total_would_overflow_is_refused_and_changes_nothing(write):
    tree = SumTree(4)
    tree.update([0, 1], [1e308, 1.0])
    before = (tree.leaves(), tree.total, tree.min)
    with pytest.raises(ValueError, match="overflows float64"):
        getattr(tree, write)(np.array([2, 3]), np.array([1e308, 1e308]))
    np.testing.assert_array_equal(tree.leaves(), before[0])
    assert (tree.total, tree.min) == before[1:]
    # The bound is conservative: old total + new values, the overwritten leaf not subtracted.
    with pytest.raises(ValueError, match="overflows float64"):
        tree.update_unchecked(np.array([0]), np.array([1.7e308]))
    tree.update_unchecked(np.array([0]), np.array([7e307]))
    assert tree.total == 7e307 + 1.0


def test_getitem_one_leaf_or_an_array_of_them():
    tree = SumTree(5)
    tree.update([0, 3], [2.0, 4.0])
    assert tree[3] == 4.0 and type(tree[3]) is float and type(tree[np.int64(0)]) is float
    np.testing.assert_array_equal(tree[[3, 0, 1]], [4.0, 2.0, 0.0])
    assert tree[np.array([[0, 3]])].shape == (1, 2)
    for bad in (5, -1, [0, 5]):
        with pytest.raises(OutOfRangeError, match=r"indices must lie in \[0, 5\)"):
            tree[bad]
    with pytest.raises(TypeError, match="integers"):
        tree[1.0]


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


def test_kernel_arguments_are_the_heap_and_leaf_offset_the_kernels_walk():
    tree = SumTree(5)
    tree.update(np.arange(5), np.array([1.0, 2.0, 3.0, 4.0, 0.5]))
    heap, offset = tree.kernel_arguments()
    assert offset == 8 and heap.shape == (16, 2)
    assert (heap[1, 0], heap[1, 1]) == (tree.total, tree.min) == (10.5, 0.5)
    np.testing.assert_array_equal(heap[offset:offset + 5, 0], tree.leaves())
    np.testing.assert_array_equal(find_kernel(heap, offset, np.array([0.5, 9.9])), tree.find([0.5, 9.9]))
