"""LAP and PAL (Fujimoto, Meger & Precup, 2020): priorities, sampling, losses and their equivalence."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from ddpg_lib import DDPG, LossAdjustedReplayBuffer, PrioritizedReplayBuffer, TrainConfig
from ddpg_lib.core.algorithms import ALGORITHMS
from ddpg_lib.core.losses import huber_loss, pal_loss, squared_td_loss
from ddpg_lib.core.networks import Critic
from ddpg_lib.core.replay import PriorityRule, lap_priorities, sampling_probabilities


def make_buffer(config, obs_dim, act_dim, seed=0):
    """The buffer a run of ``config`` samples from, as the training loop builds it."""
    return ALGORITHMS[config.algo].make_buffer(config, obs_dim, act_dim, seed)


OBS, ACT = 3, 2


def fill(buf, n: int) -> None:
    for k in range(n):
        buf.add(np.full(OBS, k, np.float32), np.zeros(ACT), float(k), np.zeros(OBS), False)


# -- the priority rule --------------------------------------------------------------------------------
def test_lap_priorities_by_hand():
    td = np.array([0.0, 0.5, -1.0, 2.0, -32.0])
    np.testing.assert_allclose(lap_priorities(td, alpha=0.4), [1.0, 1.0, 1.0, 2.0 ** 0.4, 32.0 ** 0.4])
    np.testing.assert_allclose(lap_priorities(td, alpha=0.5, min_priority=4.0), [2.0, 2.0, 2.0, 2.0, 32.0 ** 0.5])
    np.testing.assert_array_equal(lap_priorities(td, alpha=0.0), np.ones(5))  # alpha 0: uniform


@settings(max_examples=60, deadline=None)
@given(n=st.integers(1, 40), alpha=st.floats(0.0, 2.0), kappa=st.floats(0.01, 10.0),
       updates=st.lists(st.tuples(st.integers(0, 39), st.floats(-1e3, 1e3)), max_size=60), data=st.data())
def test_stored_priorities_match_brute_force(n, alpha, kappa, updates, data):
    """After any adds and updates (repeated indices: the last write wins), slot i holds
    max(|delta_i|, kappa)^alpha, or the largest priority seen so far at the time it was added."""
    buf = LossAdjustedReplayBuffer(64, OBS, ACT, alpha=alpha, min_priority=kappa, seed=0)
    largest = kappa  # the largest raw priority max(|delta|, kappa) so far
    fill(buf, n)
    expected = [largest ** alpha] * n
    updates = [(i % n, d) for i, d in updates]
    split = data.draw(st.integers(0, len(updates)))
    for chunk in (updates[:split], updates[split:]):
        if chunk:
            idx, td = zip(*chunk)
            buf.update_priorities(list(idx), list(td))
            for i, d in chunk:
                expected[i] = max(abs(d), kappa) ** alpha
            largest = max(largest, *(max(abs(d), kappa) for d in td))
    fill(buf, 2)  # new transitions enter at the largest priority seen so far
    expected += [largest ** alpha] * 2
    np.testing.assert_allclose(buf.priorities(), expected, rtol=1e-12)
    assert buf.max_priority == pytest.approx(largest)
    assert buf.tree.total == pytest.approx(sum(expected), rel=1e-9)


def test_sampling_frequencies_follow_the_lap_probabilities():
    """Stratified sampling: the expected count of slot i in a batch of B is B P(i) with
    P(i) = p_i / sum_k p_k. Over 4,000 batches of 64 the frequencies lie within 5 standard errors."""
    rng = np.random.default_rng(1)
    n, batch, draws = 50, 64, 4_000
    buf = LossAdjustedReplayBuffer(n, OBS, ACT, seed=3)
    fill(buf, n)
    td = rng.standard_normal(n) * 4.0
    buf.update_priorities(np.arange(n), td)
    p = lap_priorities(td) / lap_priorities(td).sum()
    counts = np.zeros(n)
    for _ in range(draws):
        sample = buf.sample(batch, beta=0.7)
        np.testing.assert_array_equal(sample.weights, np.ones(batch))  # no importance weights, whatever beta
        counts += np.bincount(sample.indices, minlength=n)
    freq = counts / (batch * draws)
    se = np.sqrt(p * (1 - p) / (batch * draws))  # binomial: an upper bound for stratified draws
    assert np.all(np.abs(freq - p) < 5 * se + 1e-12)
    # and it is not uniform: the largest errors are drawn more than twice as often as the smallest
    assert freq[np.argmax(np.abs(td))] > 2 * freq[np.argmin(np.abs(td))]


def test_lap_is_the_per_buffer_with_lap_s_priority_rule():
    """The named LAP buffer adds nothing to the prioritized buffer but LAP's rule: the buffer built with
    ``rule=PriorityRule.lap(...)`` stores the same priorities, draws the same batches and weights them
    all one, whatever beta."""
    td = np.random.default_rng(2).standard_normal(20) * 3.0
    named = LossAdjustedReplayBuffer(32, OBS, ACT, alpha=0.5, min_priority=2.0, seed=4)
    injected = PrioritizedReplayBuffer(32, OBS, ACT, seed=4, rule=PriorityRule.lap(0.5, 2.0))
    for buf in (named, injected):
        fill(buf, 20)
        assert buf.max_priority == 2.0  # p_max starts at kappa
        buf.update_priorities(np.arange(20), td)
    np.testing.assert_array_equal(named.priorities(), lap_priorities(td, alpha=0.5, min_priority=2.0))
    np.testing.assert_array_equal(injected.priorities(), named.priorities())
    a, b = named.sample(16, beta=0.9), injected.sample(16, beta=0.9)
    np.testing.assert_array_equal(a.indices, b.indices)
    np.testing.assert_array_equal(a.weights, np.ones(16, np.float32))
    np.testing.assert_array_equal(b.weights, a.weights)
    assert named.rule == injected.rule == PriorityRule(0.5, eps=0.0, min_priority=2.0, start=2.0, weighted=False)


def test_a_priority_rule_keeps_every_priority_positive_and_names_what_is_wrong():
    with pytest.raises(ValueError, match="eps or min_priority must be > 0"):
        PriorityRule(alpha=0.6, eps=0.0)  # a TD error of 0 would never be drawn again
    with pytest.raises(ValueError, match="eps"):
        PriorityRule.per(alpha=0.6, eps=0.0)  # PER keeps its eps > 0
    with pytest.raises(ValueError, match="min_priority"):
        PriorityRule.lap(alpha=0.4, min_priority=0.0)
    for field, value in (("alpha", -0.1), ("eps", -1.0), ("min_priority", float("nan")), ("start", 0.0)):
        with pytest.raises(ValueError, match=field):
            PriorityRule(**{"alpha": 0.6, "eps": 1e-6, field: value})
    with pytest.raises(TypeError, match="weighted"):
        PriorityRule(0.6, 1e-6, weighted="yes")
    with pytest.raises(ValueError, match="give rule or alpha and eps"):
        PrioritizedReplayBuffer(8, OBS, ACT, alpha=0.5, rule=PriorityRule.lap())
    with pytest.raises(TypeError, match="rule must be a PriorityRule"):
        PrioritizedReplayBuffer(8, OBS, ACT, rule="lap")
    rule = PriorityRule(alpha=1, eps=0, min_priority=2)  # integers are stored as floats
    assert all(type(v) is float for v in (rule.alpha, rule.eps, rule.min_priority, rule.start))
    with pytest.raises(AttributeError):
        PrioritizedReplayBuffer(8, OBS, ACT).eps = 0.0  # the rule is fixed with the buffer


# -- bad input, checkpoints -------------------------------------------------------------------------
def test_bad_arguments_name_themselves_and_leave_the_buffer_as_it_was():
    with pytest.raises(ValueError, match="alpha"):
        LossAdjustedReplayBuffer(8, OBS, ACT, alpha=-0.1)
    for kappa in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="min_priority"):
            LossAdjustedReplayBuffer(8, OBS, ACT, min_priority=kappa)
    buf = LossAdjustedReplayBuffer(8, OBS, ACT, seed=0)
    fill(buf, 4)
    buf.update_priorities([0, 1], [3.0, 0.2])
    before = (buf.priorities().copy(), buf.max_priority)
    for idx, td, name in (([0], [float("nan")], "td_errors"), ([5], [1.0], "indices"), ([0, 1], [1.0], "td_errors")):
        with pytest.raises(ValueError, match=name):
            buf.update_priorities(idx, td)
    with pytest.raises(ValueError, match="beta"):
        buf.sample(4, beta=1.5)
    np.testing.assert_array_equal(buf.priorities(), before[0])
    assert buf.max_priority == before[1]
    with pytest.raises(ValueError, match="cannot sample from an empty buffer"):
        LossAdjustedReplayBuffer(8, OBS, ACT).sample(4)


def test_state_round_trip_and_a_mismatched_kappa_is_refused():
    buf = LossAdjustedReplayBuffer(16, OBS, ACT, alpha=0.4, min_priority=2.0, seed=5)
    fill(buf, 10)
    buf.update_priorities(np.arange(10), np.linspace(-5, 5, 10))
    state = buf.state_dict()
    copy = LossAdjustedReplayBuffer(16, OBS, ACT, alpha=0.4, min_priority=2.0, seed=99)
    copy.load_state_dict(state)
    np.testing.assert_array_equal(copy.priorities(), buf.priorities())
    np.testing.assert_array_equal(copy.sample(8).indices, buf.sample(8).indices)  # the RNG came along
    other = LossAdjustedReplayBuffer(16, OBS, ACT, alpha=0.4, min_priority=1.0)
    with pytest.raises(ValueError, match="min_priority"):
        other.load_state_dict(state)
    assert len(other) == 0


def test_config_builds_the_right_buffer_and_loss_and_refuses_a_beta_schedule():
    lap, pal = TrainConfig(algo="ddpg_lap", lap_alpha=0.5, lap_min_priority=2.0), TrainConfig(algo="ddpg_pal")
    buf = make_buffer(lap, OBS, ACT)
    assert isinstance(buf, LossAdjustedReplayBuffer) and (buf.alpha, buf.min_priority) == (0.5, 2.0)
    assert type(make_buffer(pal, OBS, ACT)).__name__ == "ReplayBuffer"  # PAL samples uniformly
    assert ALGORITHMS["ddpg"].critic_loss(TrainConfig()) is squared_td_loss
    for algo in ("ddpg_lap", "ddpg_pal"):
        with pytest.raises(ValueError, match="beta_schedule.*ddpg_per"):
            TrainConfig(algo=algo, beta_schedule="linear:0:1")
    with pytest.raises(ValueError, match="lap_min_priority"):
        TrainConfig(algo="ddpg_lap", lap_min_priority=0.0)
    with pytest.raises(ValueError, match="algo.*ddpg_lap"):
        TrainConfig(algo="lap")


# -- the losses -------------------------------------------------------------------------------------
def grad_of(loss_fn, td: np.ndarray) -> np.ndarray:
    delta = torch.tensor(td, dtype=torch.float64).unsqueeze(1).requires_grad_(True)
    loss_fn(delta).backward()
    return delta.grad.squeeze(1).numpy()


def test_huber_and_pal_gradients_by_hand():
    td = np.array([-3.0, -1.0, -0.25, 0.0, 0.5, 2.0])
    n, kappa, alpha = td.size, 1.0, 0.4
    huber = np.where(np.abs(td) <= kappa, td, kappa * np.sign(td)) / n
    np.testing.assert_allclose(grad_of(lambda d: huber_loss(d, kappa), td), huber)
    lam = np.mean(np.maximum(np.abs(td), kappa) ** alpha)
    pal = np.where(np.abs(td) < kappa, kappa ** alpha * td, kappa * np.abs(td) ** alpha * np.sign(td)) / (n * lam)
    np.testing.assert_allclose(grad_of(lambda d: pal_loss(d, alpha, kappa), td), pal)
    # kappa != 1: inside kappa^alpha delta, outside kappa |delta|^alpha sign(delta)
    lam2 = np.mean(np.maximum(np.abs(td), 2.0) ** 0.5)
    pal2 = np.where(np.abs(td) < 2.0, 2.0 ** 0.5 * td, 2.0 * np.abs(td) ** 0.5 * np.sign(td)) / (n * lam2)
    np.testing.assert_allclose(grad_of(lambda d: pal_loss(d, 0.5, 2.0), td), pal2)
    assert huber_loss(torch.tensor([[3.0]]), 1.0).item() == pytest.approx(2.5)  # continuous: 1 * (3 - 1/2)


def test_pal_full_buffer_gradient_equals_lap_expected_gradient_on_a_critic():
    """The equivalence, exactly: for a fixed buffer and critic, sum_i P_LAP(i) grad H(delta_i) (LAP's
    expected gradient) equals PAL's gradient over the whole buffer, parameter by parameter."""
    torch.manual_seed(0)
    critic, n = Critic(OBS, ACT).double(), 300
    obs, act = torch.randn(n, OBS, dtype=torch.float64), torch.rand(n, ACT, dtype=torch.float64) * 2 - 1
    target = 3.0 * torch.randn(n, 1, dtype=torch.float64)

    def gradient(loss_of_delta) -> torch.Tensor:
        critic.zero_grad()
        loss_of_delta(target - critic(obs, act)).backward()
        return torch.cat([p.grad.flatten() for p in critic.parameters()])

    with torch.no_grad():
        p = torch.as_tensor(lap_priorities((target - critic(obs, act)).squeeze(1).numpy()))
    prob = p / p.sum()
    lap = gradient(lambda d: (prob * huber_loss_per(d)).sum())  # sum_i P(i) H(delta_i)
    pal = gradient(lambda d: pal_loss(d, 0.4, 1.0))
    assert torch.linalg.vector_norm(lap) > 0
    torch.testing.assert_close(pal, lap, rtol=1e-10, atol=1e-12)


def huber_loss_per(delta: torch.Tensor, kappa: float = 1.0) -> torch.Tensor:
    """Per-transition Huber values, shape ``(n,)`` (the mean of these is :func:`huber_loss`)."""
    return torch.stack([huber_loss(d, kappa) for d in delta])


def sampled_gradients(td: np.ndarray, sample, loss_fn, batches: int) -> np.ndarray:
    """Gradients with respect to every delta_i of ``loss_fn`` on ``batches`` minibatches (rows)."""
    delta = torch.tensor(td, dtype=torch.float64).unsqueeze(1).requires_grad_(True)
    rows = np.empty((batches, td.size))
    for m in range(batches):
        idx = torch.as_tensor(sample())
        (grad,) = torch.autograd.grad(loss_fn(delta[idx]), delta)
        rows[m] = grad.squeeze(1).numpy()
    return rows


def max_z(rows: np.ndarray, expected: np.ndarray) -> float:
    """The largest |mean - expected| / standard error over the coordinates (the batches are i.i.d.)."""
    se = rows.std(axis=0, ddof=1) / np.sqrt(rows.shape[0])
    return float(np.max(np.abs(rows.mean(axis=0) - expected) / np.maximum(se, 1e-15)))


def test_pal_and_lap_minibatch_gradients_have_the_same_expectation():
    """The equivalence as training sees it, on a fixed set of 200 TD errors: the gradient (with respect
    to each delta_i) of LAP's Huber loss on minibatches drawn by our LAP buffer, and of PAL's loss on
    uniform minibatches, average over 4,000 batches of 64 to LAP's expected gradient
    sum_i P(i) grad H(delta_i). Tolerance: every coordinate within 5 standard errors (Bonferroni over 200
    coordinates: a false alarm below 1e-4). PAL normalises by its batch's mean priority, which biases its
    estimate by O(CV^2 / B), about 0.1% here, far below one standard error (~2.5%).
    The same test rejects prioritised sampling with the squared loss: PER changes the expected gradient."""
    rng = np.random.default_rng(7)
    n, batch, batches = 200, 64, 4_000
    td = rng.standard_normal(n) * 3.0
    p = lap_priorities(td)
    expected = (p / p.sum()) * np.where(np.abs(td) <= 1.0, td, np.sign(td))  # sum_i P(i) dH/d delta_i

    buf = LossAdjustedReplayBuffer(n, OBS, ACT, seed=11)
    fill(buf, n)
    buf.update_priorities(np.arange(n), td)
    lap = sampled_gradients(td, lambda: buf.sample(batch).indices, huber_loss, batches)
    uniform = np.random.default_rng(12)
    pal = sampled_gradients(td, lambda: uniform.integers(0, n, batch), lambda d: pal_loss(d), batches)
    assert max_z(lap, expected) < 5.0
    assert max_z(pal, expected) < 5.0

    # power: prioritised squared loss (PER, alpha 0.6, no IS weights) has another expectation than the
    # uniform squared loss, and the same test sees it
    per_p = sampling_probabilities(td, alpha=0.6)
    uniform_mse = 2.0 * td / n
    per_rows = sampled_gradients(td, lambda: uniform.choice(n, batch, p=per_p),
                                 lambda d: squared_td_loss(d, torch.ones_like(d)), 1_000)
    assert max_z(per_rows, uniform_mse) > 10.0


def test_agent_update_uses_the_loss_of_its_algorithm():
    """One DDPG update's critic loss is the Huber loss for LAP and the PAL loss for PAL, of the same
    TD errors that it returns."""
    rng = np.random.default_rng(0)
    for algo, expected in (("ddpg_lap", lambda d: huber_loss(d, 1.0)), ("ddpg_pal", lambda d: pal_loss(d, 0.4, 1.0)),
                           ("ddpg", lambda d: d.pow(2).mean())):
        torch.manual_seed(0)
        config = TrainConfig(algo=algo)
        agent = DDPG(OBS, ACT, -np.ones(ACT), np.ones(ACT), config.agent_config())
        buf = make_buffer(config, OBS, ACT, seed=0)
        for _ in range(64):
            buf.add(rng.standard_normal(OBS), rng.uniform(-1, 1, ACT), 50.0 * rng.standard_normal(),
                    rng.standard_normal(OBS), False)
        stats = agent.update(buf.sample(64))
        td = torch.as_tensor(stats.td_errors, dtype=torch.float64).unsqueeze(1)
        assert np.abs(stats.td_errors).max() > 1.0  # both regions of the losses are exercised
        assert stats.critic_loss == pytest.approx(expected(td).item(), rel=1e-5)
