"""Replay buffers: storage semantics, PER sampling statistics, IS weights, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from ddpg_lib import Batch, PrioritizedReplayBuffer, ReplayBuffer
from ddpg_lib.core.replay import _priority_kernel, is_weights, sampling_probabilities

OBS, ACT = 3, 2
SIGNIFICANCE = 1e-3  # chi-square tests reject at p < 0.001


def fill(buf: ReplayBuffer, n: int, start: int = 0) -> None:
    """Transition k has obs = [k, k, k], action = [-k, -k], reward = k, next_obs = k + 1."""
    for k in range(start, start + n):
        buf.add(np.full(OBS, k), np.full(ACT, -k), float(k), np.full(OBS, k + 1), k % 7 == 0)


def sampled_counts(buf: ReplayBuffer, n_draws: int, batch_size: int = 64, beta: float = 0.0) -> np.ndarray:
    counts = np.zeros(len(buf), dtype=np.int64)
    for _ in range(n_draws // batch_size):
        np.add.at(counts, buf.sample(batch_size, beta=beta).indices, 1)
    return counts


def chi_square_pvalue(counts: np.ndarray, probs: np.ndarray) -> float:
    expected = counts.sum() * probs
    return float(stats.chisquare(counts, expected).pvalue)


# -- storage --------------------------------------------------------------------------------------
@pytest.mark.parametrize("cls", [ReplayBuffer, PrioritizedReplayBuffer])
def test_fields_round_trip_and_dtypes(cls):
    buf = cls(10, OBS, ACT, seed=0)
    fill(buf, 5)
    batch = buf.sample(32)
    assert isinstance(batch, Batch) and len(batch) == 32
    k = batch.reward
    np.testing.assert_array_equal(batch.obs, np.repeat(k[:, None], OBS, 1))
    np.testing.assert_array_equal(batch.action, -np.repeat(k[:, None], ACT, 1))
    np.testing.assert_array_equal(batch.next_obs, np.repeat(k[:, None] + 1, OBS, 1))
    np.testing.assert_array_equal(batch.terminated, (k % 7 == 0).astype(np.float32))
    np.testing.assert_array_equal(batch.indices, k.astype(np.int64))  # slot k holds transition k
    for arr in (batch.obs, batch.action, batch.reward, batch.next_obs, batch.terminated, batch.weights):
        assert arr.dtype == np.float32
    assert batch.indices.dtype == np.int64
    assert batch.obs.shape == (32, OBS) and batch.action.shape == (32, ACT)
    assert batch.reward.shape == batch.terminated.shape == batch.weights.shape == (32,)


@pytest.mark.parametrize("cls", [ReplayBuffer, PrioritizedReplayBuffer])
def test_fifo_wraparound(cls):
    buf = cls(5, OBS, ACT, seed=0)
    fill(buf, 12)  # transitions 0..11 into 5 slots: slots hold 10, 11, 7, 8, 9
    assert len(buf) == 5
    np.testing.assert_array_equal(buf.reward, [10, 11, 7, 8, 9])
    rewards = set(buf.sample(256).reward.tolist())
    assert rewards == {7.0, 8.0, 9.0, 10.0, 11.0}


@pytest.mark.parametrize("cls", [ReplayBuffer, PrioritizedReplayBuffer])
def test_capacity_one(cls):
    buf = cls(1, OBS, ACT, seed=0)
    fill(buf, 3)
    batch = buf.sample(4)
    assert len(buf) == 1 and batch.indices.tolist() == [0, 0, 0, 0]
    assert batch.reward.tolist() == [2.0] * 4
    buf.update_priorities(batch.indices, [0.5, 0.1, 0.2, 3.0])
    assert np.all(buf.sample(2, beta=1.0).weights == 1.0)


# -- prioritized semantics ------------------------------------------------------------------------
def test_new_transitions_get_max_priority_and_stored_priority_is_p_alpha():
    buf = PrioritizedReplayBuffer(8, OBS, ACT, alpha=0.6, eps=1e-6, seed=0)
    fill(buf, 4)
    np.testing.assert_allclose(buf.priorities(), np.ones(4))  # max priority starts at 1
    buf.update_priorities(np.array([0, 1, 2, 3]), np.array([2.0, -0.5, 0.0, 3.0]))
    p = np.abs([2.0, -0.5, 0.0, 3.0]) + 1e-6
    np.testing.assert_allclose(buf.priorities(), p**0.6, rtol=1e-12)
    assert buf.max_priority == pytest.approx(3.0 + 1e-6)
    fill(buf, 1, start=4)
    assert buf.priorities()[4] == pytest.approx((3.0 + 1e-6) ** 0.6)
    buf.update_priorities(np.array([3]), np.array([0.1]))  # the maximum never decreases
    fill(buf, 1, start=5)
    assert buf.priorities()[5] == pytest.approx((3.0 + 1e-6) ** 0.6)


def test_duplicate_indices_last_wins():
    buf = PrioritizedReplayBuffer(4, OBS, ACT, alpha=1.0, seed=0)
    fill(buf, 4)
    buf.update_priorities([1, 2, 1], [5.0, 2.0, 0.5])
    np.testing.assert_allclose(buf.priorities(), [1.0, 0.5 + 1e-6, 2.0 + 1e-6, 1.0])


def test_sampling_frequencies_match_p_alpha_chi_square():
    """Marginal frequencies equal p_i^a / sum p^a. Stratified draws are less variable than i.i.d.
    ones, so the multinomial chi-square test is conservative here."""
    rng = np.random.default_rng(123)
    n = 100
    buf = PrioritizedReplayBuffer(n, OBS, ACT, alpha=0.6, seed=7)
    fill(buf, n)
    td = rng.exponential(1.0, n) * rng.choice([-1, 1], n)
    buf.update_priorities(np.arange(n), td)
    probs = (np.abs(td) + 1e-6) ** 0.6
    probs /= probs.sum()
    counts = sampled_counts(buf, 200_000)
    assert chi_square_pvalue(counts, probs) > SIGNIFICANCE
    # and the test has power: the same counts are rejected against uniform probabilities
    assert chi_square_pvalue(counts, np.full(n, 1 / n)) < SIGNIFICANCE


def test_newest_transition_is_sampled_at_its_share():
    """The OpenAI baselines off-by-one never sampled the newest slot; here it gets its exact share."""
    n = 100
    buf = PrioritizedReplayBuffer(1000, OBS, ACT, alpha=0.6, seed=3)
    fill(buf, n)
    counts = sampled_counts(buf, 200_000)
    assert counts[n - 1] > 0
    assert chi_square_pvalue(counts, np.full(n, 1 / n)) > SIGNIFICANCE


def test_alpha_zero_is_uniform():
    n = 50
    buf = PrioritizedReplayBuffer(n, OBS, ACT, alpha=0.0, seed=5)
    fill(buf, n)
    buf.update_priorities(np.arange(n), np.linspace(0, 100, n))
    np.testing.assert_array_equal(buf.priorities(), np.ones(n))
    counts = sampled_counts(buf, 100_000)
    assert chi_square_pvalue(counts, np.full(n, 1 / n)) > SIGNIFICANCE


def test_stratified_one_sample_per_segment():
    """With equal priorities and batch == len, stratification draws every slot exactly once."""
    buf = PrioritizedReplayBuffer(64, OBS, ACT, seed=0)
    fill(buf, 64)
    assert sorted(buf.sample(64).indices.tolist()) == list(range(64))


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-50, 50, allow_nan=False), min_size=2, max_size=40),
       st.floats(0.0, 1.0), st.floats(0.0, 1.0))
def test_is_weights_match_formula(td, alpha, beta):
    n = len(td)
    buf = PrioritizedReplayBuffer(2 * n, OBS, ACT, alpha=alpha, eps=1e-6, seed=0)
    fill(buf, n)
    buf.update_priorities(np.arange(n), np.array(td))
    batch = buf.sample(32, beta=beta)
    stored = (np.abs(np.array(td)) + 1e-6) ** alpha
    probs = stored / stored.sum()
    w_all = (n * probs) ** -beta
    expected = w_all[batch.indices] / w_all.max()  # normalised by the buffer-wide maximum
    np.testing.assert_allclose(batch.weights, expected, rtol=1e-5)
    assert np.all(batch.weights <= 1.0 + 1e-6)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-50, 50, allow_nan=False), min_size=1, max_size=40),
       st.floats(0.0, 1.0), st.floats(0.0, 1.0), st.sampled_from([1e-6, 1e-2]))
def test_buffer_follows_the_public_per_formulas(td, alpha, beta, eps):
    """Stored priorities are the numerators of P(i), and the batch weights are is_weights(P, beta)."""
    n = len(td)
    buf = PrioritizedReplayBuffer(n, OBS, ACT, alpha=alpha, eps=eps, seed=0)
    fill(buf, n)
    buf.update_priorities(np.arange(n), td)
    probs = sampling_probabilities(td, alpha, eps)
    np.testing.assert_allclose(buf.priorities() / buf.priorities().sum(), probs, rtol=1e-12)
    batch = buf.sample(16, beta=beta)
    np.testing.assert_allclose(batch.weights, is_weights(probs, beta)[batch.indices], rtol=1e-5)


def test_per_formulas_on_a_small_case_and_in_the_widgets():
    from ddpg_lib.lessons import widgets

    assert widgets.sampling_probabilities is sampling_probabilities and widgets.is_weights is is_weights
    probs = sampling_probabilities([1.0, 3.0], alpha=1.0, eps=0.0)
    np.testing.assert_allclose(probs, [0.25, 0.75])
    np.testing.assert_allclose(is_weights(probs, 1.0), [1.0, 1 / 3])  # (N P)^-1 = [2, 2/3], / max
    np.testing.assert_allclose(is_weights(probs, 0.0), [1.0, 1.0])


def test_beta_zero_gives_unit_weights():
    buf = PrioritizedReplayBuffer(20, OBS, ACT, seed=0)
    fill(buf, 20)
    buf.update_priorities(np.arange(20), np.arange(20) * 3.0)
    assert np.all(buf.sample(64, beta=0.0).weights == 1.0)
    assert not np.all(buf.sample(64, beta=1.0).weights == 1.0)


@pytest.mark.parametrize("cls", [ReplayBuffer, PrioritizedReplayBuffer])
def test_seed_reproducibility(cls):
    def run(seed):
        buf = cls(50, OBS, ACT, seed=seed)
        fill(buf, 50)
        out = []
        for _ in range(5):
            b = buf.sample(16, beta=0.5)
            buf.update_priorities(b.indices, b.reward - 20)
            out.append(b.indices)
        return np.concatenate(out)

    np.testing.assert_array_equal(run(1), run(1))
    assert not np.array_equal(run(1), run(2))


def test_global_numpy_rng_is_untouched():
    state = np.random.get_state()[1].copy()  # noqa: NPY002 (the legacy global RNG on purpose)
    buf = PrioritizedReplayBuffer(10, OBS, ACT, seed=0)
    fill(buf, 10)
    buf.sample(8)
    np.testing.assert_array_equal(np.random.get_state()[1], state)  # noqa: NPY002


@pytest.mark.parametrize("cls", [ReplayBuffer, PrioritizedReplayBuffer])
def test_state_dict_round_trip_continues_identically(cls):
    a = cls(30, OBS, ACT, seed=4)
    fill(a, 40)
    a.update_priorities([1, 2, 3], [4.0, 0.1, 2.0])
    b = cls(30, OBS, ACT, seed=99)
    b.load_state_dict(a.state_dict())
    for _ in range(3):
        x, y = a.sample(8, beta=0.7), b.sample(8, beta=0.7)
        np.testing.assert_array_equal(x.indices, y.indices)
        np.testing.assert_array_equal(x.weights, y.weights)
        a.update_priorities(x.indices, x.reward)
        b.update_priorities(y.indices, y.reward)
        fill(a, 1)
        fill(b, 1)


# -- bad input ------------------------------------------------------------------------------------
@pytest.mark.parametrize("kwargs, match", [
    (dict(capacity=0), "capacity"), (dict(capacity=-1), "capacity"), (dict(capacity=2.0), "capacity"),
    (dict(obs_dim=0), "obs_dim"), (dict(act_dim=0), "act_dim"),
    (dict(alpha=-0.1), "alpha"), (dict(alpha=float("nan")), "alpha"),
    (dict(eps=0.0), "eps"), (dict(eps=-1e-6), "eps"),
])
def test_bad_constructor_arguments(kwargs, match):
    args = dict(capacity=10, obs_dim=OBS, act_dim=ACT) | kwargs
    with pytest.raises(ValueError, match=match):
        PrioritizedReplayBuffer(**args)


def snapshot(buf):
    state = buf.state_dict()
    state["rng"] = str(state["rng"])
    return state


def assert_same_state(a, b):
    assert a.keys() == b.keys()
    for k in a:
        if isinstance(a[k], np.ndarray):
            np.testing.assert_array_equal(a[k], b[k])
        else:
            assert a[k] == b[k], k


@pytest.mark.parametrize("cls", [ReplayBuffer, PrioritizedReplayBuffer])
def test_bad_calls_raise_and_leave_state_intact(cls):
    empty = cls(5, OBS, ACT, seed=0)
    with pytest.raises(ValueError, match="empty"):
        empty.sample(4)
    buf = cls(5, OBS, ACT, seed=0)
    fill(buf, 3)
    before = snapshot(buf)
    bad_calls = [
        (lambda: buf.sample(0), ValueError, "batch_size"),
        (lambda: buf.sample(-2), ValueError, "batch_size"),
        (lambda: buf.sample(2.5), ValueError, "batch_size"),
        (lambda: buf.sample(4, beta=-0.1), ValueError, "beta"),
        (lambda: buf.sample(4, beta=1.5), ValueError, "beta"),
        (lambda: buf.sample(4, beta="high"), TypeError, "beta"),
        (lambda: buf.update_priorities([0, 1], [np.nan, 1.0]), ValueError, "finite"),
        (lambda: buf.update_priorities([0, 1], [np.inf, 1.0]), ValueError, "finite"),
        (lambda: buf.update_priorities([0, 3], [1.0, 1.0]), IndexError, "indices"),
        (lambda: buf.update_priorities([-1], [1.0]), IndexError, "indices"),
        (lambda: buf.update_priorities([0.5], [1.0]), TypeError, "indices"),
        (lambda: buf.update_priorities([0, 1], [1.0]), ValueError, "td_errors"),
        (lambda: buf.add(np.zeros(OBS + 1), np.zeros(ACT), 0.0, np.zeros(OBS), False), ValueError, "obs"),
        (lambda: buf.add(np.zeros(OBS), np.zeros(ACT + 1), 0.0, np.zeros(OBS), False), ValueError,
         "action"),
        (lambda: buf.add(np.zeros(OBS), np.zeros(ACT), 0.0, np.zeros(2), False), ValueError, "next_obs"),
        (lambda: buf.add(np.zeros(OBS), np.zeros(ACT), np.nan, np.zeros(OBS), False), ValueError,
         "reward"),
    ]
    for call, error, match in bad_calls:
        with pytest.raises(error, match=match):
            call()
        assert_same_state(before, snapshot(buf))


@settings(max_examples=100, deadline=None)
@given(st.lists(st.integers(-2, 6), max_size=8), st.data())
def test_both_buffers_refuse_the_same_priority_arguments_with_the_same_error(indices, data):
    """The prioritized buffer checks in its compiled pass what validation.indexed_values checks for
    the uniform one: both accept, or both raise the same error, and a refusal changes nothing."""
    td = data.draw(st.lists(st.sampled_from([0.5, -2.0, np.nan, np.inf]), min_size=len(indices),
                            max_size=len(indices)))
    outcomes = []
    for cls in (ReplayBuffer, PrioritizedReplayBuffer):
        buf = cls(8, OBS, ACT, seed=0)
        fill(buf, 5)
        before = snapshot(buf)
        try:
            buf.update_priorities(indices, td)
            outcomes.append(None)
        except (IndexError, ValueError) as err:
            outcomes.append((type(err), str(err)))
            assert_same_state(before, snapshot(buf))
    assert outcomes[0] == outcomes[1]
    ok = all(0 <= i < 5 for i in indices) and bool(np.all(np.isfinite(td)))
    assert (outcomes[0] is None) == ok


def test_priority_kernel_interpreted_equals_compiled():
    rng = np.random.default_rng(0)
    idx, td = rng.integers(0, 10, 50), rng.standard_normal(50) * 10
    out_c, out_p = np.empty(50), np.empty(50)
    for eps, floor in ((1e-6, 0.0), (0.0, 1.0)):  # PER's rule and LAP's
        compiled = _priority_kernel(idx, 10, td, 0.6, eps, floor, out_c)
        assert compiled == _priority_kernel.py_func(idx, 10, td, 0.6, eps, floor, out_p)
        np.testing.assert_array_equal(out_c, out_p)
    idx[-1] = 9
    assert _priority_kernel(idx, 9, td, 0.6, 1e-6, 0.0, out_c) == (False, 0.0)  # slot 9 is not filled


def test_index_errors_are_value_errors_too():
    buf = PrioritizedReplayBuffer(4, OBS, ACT, seed=0)
    fill(buf, 2)
    with pytest.raises(ValueError, match="indices"):
        buf.update_priorities([3], [1.0])


def test_non_numeric_alpha_or_eps_named():
    with pytest.raises(TypeError, match="alpha"):
        PrioritizedReplayBuffer(4, OBS, ACT, alpha="x")
    with pytest.raises(TypeError, match="eps"):
        PrioritizedReplayBuffer(4, OBS, ACT, eps="x")  # None means "not given": the default 1e-6


def test_priority_overflow_is_refused_and_changes_nothing():
    buf = PrioritizedReplayBuffer(4, OBS, ACT, alpha=200.0, seed=0)
    fill(buf, 2)
    before = snapshot(buf)
    with pytest.raises(ValueError, match="overflows"):
        buf.update_priorities([0, 1], [1e3, 1.0])
    assert_same_state(before, snapshot(buf))


@pytest.mark.parametrize("cls", [ReplayBuffer, PrioritizedReplayBuffer])
def test_load_state_dict_checks_before_changing_anything(cls):
    a = cls(6, OBS, ACT, seed=0)
    fill(a, 4)
    b = cls(6, OBS, ACT, seed=1)
    fill(b, 2)
    before = snapshot(b)
    bad = a.state_dict()
    bad["obs"] = bad["obs"][:, :2]
    with pytest.raises(ValueError, match="obs"):
        b.load_state_dict(bad)
    with pytest.raises(ValueError, match="capacity"):
        b.load_state_dict(cls(5, OBS, ACT).state_dict())
    assert_same_state(before, snapshot(b))


def test_add_refuses_a_priority_total_that_would_overflow_and_changes_nothing():
    buf = PrioritizedReplayBuffer(4, OBS, ACT, alpha=1.0, eps=1e-6, seed=0)
    fill(buf, 1)
    buf.update_priorities([0], [1e308])  # accepted: 1 + 1e308 is finite; max_priority is now 1e308
    before = snapshot(buf)
    with pytest.raises(ValueError, match="overflows float64"):
        fill(buf, 1, start=1)  # a second 1e308 would make the total inf
    assert_same_state(before, snapshot(buf))
    assert len(buf) == 1 and np.isfinite(buf.tree.total)


def test_index_error_names_the_buffer_length():
    buf = ReplayBuffer(8, OBS, ACT, seed=0)
    fill(buf, 3)
    message = r"indices must lie in \[0, len\(buffer\)\) = \[0, 3\), got values from 1 to 5"
    with pytest.raises(IndexError, match=message):
        buf.update_priorities([1, 5], [0.0, 0.0])


def test_load_state_dict_refuses_other_alpha():
    a = PrioritizedReplayBuffer(6, OBS, ACT, alpha=0.6)
    fill(a, 3)
    with pytest.raises(ValueError, match="alpha"):
        PrioritizedReplayBuffer(6, OBS, ACT, alpha=0.5).load_state_dict(a.state_dict())


def test_a_per_state_without_its_priority_floor_is_refused_and_the_buffer_kept():
    """Every PER state holds its rule's ``min_priority`` (PER's is 0); one without is refused, naming it."""
    old = PrioritizedReplayBuffer(8, OBS, ACT, seed=0)
    for k in range(5):
        old.add(np.full(OBS, k), np.zeros(ACT), 1.0, np.zeros(OBS), False)
    state = old.state_dict()
    assert state.pop("min_priority") == 0.0
    new = PrioritizedReplayBuffer(8, OBS, ACT, seed=1)
    with pytest.raises(ValueError, match="min_priority"):
        new.load_state_dict(state)
    assert len(new) == 0


@pytest.mark.parametrize("prioritized", [False, True])
def test_a_state_without_its_terminal_flags_is_refused(prioritized):
    """A buffer state with ``done`` instead of ``terminated`` (no such checkpoint is written) is refused,
    naming what is missing, and the buffer is left as it was."""
    kind = PrioritizedReplayBuffer if prioritized else ReplayBuffer
    old = kind(8, 2, 1, seed=0)
    for k in range(5):
        old.add([k, k], [0.5], 1.0, [k + 1, k + 1], terminated=k == 3)
    state = old.state_dict()
    state["done"] = state.pop("terminated")
    new = kind(8, 2, 1, seed=0)
    with pytest.raises((KeyError, ValueError), match="terminated"):
        new.load_state_dict(state)
    assert len(new) == 0
