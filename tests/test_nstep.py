"""n-step returns: the window against a plain reference, the buffer's discounts, the agent's n-step target,
PER's n-step priorities, and training with n_step through an exact resume."""

from __future__ import annotations

import importlib

import gymnasium as gym
import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from ddpg_lib import RunResult, TrainConfig, train
from ddpg_lib.core.agent import DDPG
from ddpg_lib.core.agent_config import AgentConfig
from ddpg_lib.core.compiled import CompiledUpdate
from ddpg_lib.core.nstep import NStepWindow
from ddpg_lib.core.reference import textbook_update
from ddpg_lib.core.replay import PrioritizedReplayBuffer, ReplayBuffer
from ddpg_lib.run.checkpoint import load_checkpoint

train_module = importlib.import_module("ddpg_lib.run.training")


def reference_transitions(rewards, n, gamma, end):
    """The n-step transitions of one episode of ``len(rewards)`` steps, written plainly: from step t,
    k = min(n, L - t) rewards (all n unless the episode ends inside the window, ``end`` being
    ``terminated`` or ``truncated``; an episode still running yields only full windows). State s_t is
    the vector [t, t]. Returns (t, G, t + k, terminated, gamma^k) per transition."""
    length = len(rewards)
    out = []
    for t in range(length):
        k = min(n, length - t)
        if k < n and end == "running":
            break  # the window has not filled yet
        ret = sum(gamma ** j * rewards[t + j] for j in range(k))
        terminated = end == "terminated" and t + k == length
        out.append((t, ret, t + k, terminated, gamma ** k))
    return out


def push_episode(window, rewards, end):
    """Push one episode through ``window`` (states [t, t], actions [-t]); every completed transition as
    (t, G, index of the bootstrap state, terminated, discount)."""
    out = []
    for t, reward in enumerate(rewards):
        last = t == len(rewards) - 1
        done = window.push(np.full(2, t), np.array([-t]), reward, np.full(2, t + 1),
                           terminated=last and end == "terminated", truncated=last and end == "truncated")
        for tr in done:
            assert tr.action[0] == -tr.obs[0]  # the action of the same step as the state
            out.append((int(tr.obs[0]), tr.reward, int(tr.next_obs[0]), tr.terminated, tr.discount))
    return out


def assert_same(got, want):
    assert [g[0] for g in got] == [w[0] for w in want]
    for g, w in zip(got, want):
        assert g[2:4] == w[2:4], (g, w)
        assert g[1] == pytest.approx(w[1], rel=1e-12) and g[4] == pytest.approx(w[4], rel=1e-12)


def test_a_hand_checked_episode_that_terminates():
    """n = 3, gamma = 0.5, rewards 1, 2, 3, 4, terminated after the fourth step:
    G_0 = 1 + 0.5*2 + 0.25*3 = 2.75 -> s_3;  G_1 = 2 + 1.5 + 1 = 4.5 -> s_4, terminal;
    G_2 = 3 + 2 = 5 -> s_4, terminal;  G_3 = 4 -> s_4, terminal."""
    got = push_episode(NStepWindow(3, 0.5), [1.0, 2.0, 3.0, 4.0], "terminated")
    assert got == [(0, 2.75, 3, False, 0.125), (1, 4.5, 4, True, 0.125), (2, 5.0, 4, True, 0.25),
                   (3, 4.0, 4, True, 0.5)]


def test_a_hand_checked_episode_truncated_by_the_time_limit_still_bootstraps():
    """The same episode cut by the time limit: the same sums, none terminal, each with its own gamma^k."""
    got = push_episode(NStepWindow(3, 0.5), [1.0, 2.0, 3.0, 4.0], "truncated")
    assert got == [(0, 2.75, 3, False, 0.125), (1, 4.5, 4, False, 0.125), (2, 5.0, 4, False, 0.25),
                   (3, 4.0, 4, False, 0.5)]


@pytest.mark.parametrize("n", [1, 2, 3, 4])
@pytest.mark.parametrize("length", [1, 2, 3, 4, 5, 6])
@pytest.mark.parametrize("end", ["terminated", "truncated"])
def test_an_episode_ending_at_every_position_of_the_window(n, length, end):
    """Episodes of 1-6 steps end (by termination, by truncation) at each position of windows of 1-4."""
    rewards = [float(t + 1) ** 1.5 for t in range(length)]
    window = NStepWindow(n, 0.9)
    assert_same(push_episode(window, rewards, end), reference_transitions(rewards, n, 0.9, end))
    assert len(window) == 0  # nothing of this episode is left for the next


def test_one_step_windows_emit_each_step_as_it_is():
    window = NStepWindow(1, 0.99)
    (t,) = window.push([1.0, 2.0], [0.5], 3.25, [4.0, 5.0], terminated=False, truncated=False)
    assert t.reward == 3.25 and t.discount == 0.99 and not t.terminated
    np.testing.assert_array_equal(t.next_obs, [4.0, 5.0])


@settings(max_examples=60, deadline=None)
@given(episodes=st.lists(st.tuples(st.lists(st.floats(-10, 10), min_size=1, max_size=7),
                                   st.sampled_from(["terminated", "truncated"])), min_size=1, max_size=5),
       n=st.integers(1, 5), gamma=st.floats(0.0, 1.0))
def test_back_to_back_episodes_never_mix(episodes, n, gamma):
    """Any sequence of episodes through one window: each episode's transitions are its reference ones."""
    window = NStepWindow(n, gamma)
    for rewards, end in episodes:
        assert_same(push_episode(window, rewards, end), reference_transitions(rewards, n, gamma, end))


def test_the_window_resumes_mid_window_from_its_state():
    rewards = [1.0, -2.0, 0.5, 3.0, 1.5, 2.0]
    whole = push_episode(NStepWindow(4, 0.9), rewards, "terminated")
    first = NStepWindow(4, 0.9)
    got = push_episode(first, rewards[:2], "running")
    assert got == [] and len(first) == 2
    second = NStepWindow(4, 0.9)
    second.load_state_dict(first.state_dict())
    rest = []
    for t in range(2, len(rewards)):
        last = t == len(rewards) - 1
        rest += [(int(tr.obs[0]), tr.reward, int(tr.next_obs[0]), tr.terminated, tr.discount)
                 for tr in second.push(np.full(2, t), np.array([-t]), rewards[t], np.full(2, t + 1), last, False)]
    assert rest == whole  # bit for bit


def test_window_arguments_and_states_are_checked():
    with pytest.raises(ValueError, match="n must be"):
        NStepWindow(0, 0.9)
    with pytest.raises(ValueError, match="gamma"):
        NStepWindow(3, 1.5)
    window = NStepWindow(3, 0.9)
    with pytest.raises(TypeError, match="truncated"):
        window.push([0.0], [0.0], 1.0, [1.0], terminated=False, truncated="no")
    with pytest.raises(TypeError, match="truncated"):  # checked even where terminated ends the episode anyway
        window.push([0.0], [0.0], 1.0, [1.0], terminated=True, truncated="no")
    assert len(window) == 0  # a refused step is not stored
    big = NStepWindow(5, 0.9)
    for t in range(4):
        big.push([t], [0.0], 1.0, [t + 1], False, False)
    with pytest.raises(ValueError, match="holds 4 steps for n = 5"):
        window.load_state_dict(big.state_dict())
    assert len(window) == 0  # a refused state leaves the window as it was


# -- the buffer stores the discount -------------------------------------------------------------------------
@pytest.mark.parametrize("make", [lambda **k: ReplayBuffer(8, 2, 1, seed=0, **k),
                                  lambda **k: PrioritizedReplayBuffer(8, 2, 1, seed=0, **k)])
def test_n_step_buffers_store_and_sample_the_discount(make):
    buffer = make(store_discount=True)
    for i in range(5):
        buffer.add([i, i], [0.1], 1.0, [i + 1, i + 1], i == 4, discount=0.9 ** (i % 3 + 1))
    batch = buffer.sample(16)
    np.testing.assert_array_equal(batch.discount, buffer.discount[batch.indices])
    np.testing.assert_allclose(batch.discount, (0.9 ** (batch.indices % 3 + 1)).astype(np.float32))
    copy = make(store_discount=True)
    copy.load_state_dict(buffer.state_dict())
    np.testing.assert_array_equal(copy.discount[:5], buffer.discount[:5])
    with pytest.raises(ValueError, match="has discounts"):
        make().load_state_dict(buffer.state_dict())
    with pytest.raises(ValueError, match="discount must be given to an n-step buffer"):
        buffer.add([0, 0], [0.1], 1.0, [1, 1], False)
    with pytest.raises(ValueError, match="discount must be given to an n-step buffer"):
        make().add([0, 0], [0.1], 1.0, [1, 1], False, discount=0.9)
    one_step = make()
    one_step.add([0, 0], [0.1], 1.0, [1, 1], False)
    assert one_step.sample(2).discount is None and one_step.discount is None
    assert len(buffer) == 5  # the refused adds stored nothing


# -- the agent's n-step target and PER's n-step priorities --------------------------------------------------
def _agent(seed=0):
    torch.manual_seed(seed)
    return DDPG(3, 1, np.array([-2.0]), np.array([2.0]), AgentConfig(), seed=seed)


def _filled_per_buffer(n_transitions=40):
    rng = np.random.default_rng(1)
    buffer = PrioritizedReplayBuffer(64, 3, 1, seed=2, store_discount=True)
    for i in range(n_transitions):
        buffer.add(rng.normal(size=3), rng.uniform(-2, 2, 1), rng.normal(), rng.normal(size=3), i % 7 == 6,
                   discount=0.99 ** rng.integers(1, 4))
    return buffer


def test_per_priorities_are_the_n_step_td_errors():
    """delta_i = G_i + gamma^k_i (1 - d_i) Q'(s_{i+k}, mu'(s_{i+k})) - Q(s_i, a_i) with the networks before
    the update; the stored priority becomes (|delta_i| + eps)^alpha."""
    agent, buffer = _agent(), _filled_per_buffer()
    batch = buffer.sample(16)
    obs, action, reward, next_obs, terminated, _ = agent.batch_tensors(batch)
    with torch.no_grad():
        bootstrap = agent.critic_target(next_obs, agent.actor_target(next_obs)).squeeze(1).numpy()
        q = agent.critic(obs, action).squeeze(1).numpy()
    expected = batch.reward + batch.discount * (1 - batch.terminated) * bootstrap - q
    stats = agent.update(batch)
    np.testing.assert_allclose(stats.td_errors, expected, rtol=1e-5, atol=1e-6)
    buffer.update_priorities(batch.indices, stats.td_errors)
    last = {i: d for i, d in zip(batch.indices, stats.td_errors)}  # the last write wins
    for i, delta in last.items():
        assert buffer.priorities()[i] == pytest.approx((abs(float(delta)) + 1e-6) ** 0.6, rel=1e-12)


def test_a_discount_of_gamma_everywhere_is_the_one_step_update_bit_for_bit():
    buffer = _filled_per_buffer()
    batch = buffer.sample(16)
    one_step = dict(vars(batch), discount=None)
    as_gamma = dict(vars(batch), discount=np.full(16, 0.99, np.float32))
    a, b = _agent(), _agent()
    sa, sb = a.update(type(batch)(**one_step)), b.update(type(batch)(**as_gamma))
    np.testing.assert_array_equal(sa.td_errors, sb.td_errors)
    for pa, pb in zip(a.critic.parameters(), b.critic.parameters()):
        assert torch.equal(pa, pb)


def test_the_textbook_update_equals_the_agents_on_n_step_batches():
    batch = _filled_per_buffer().sample(16)
    a, b = _agent(), _agent()
    sa, sb = a.update(batch), textbook_update(b, batch)
    np.testing.assert_allclose(sa.td_errors, sb.td_errors, rtol=1e-5, atol=1e-6)
    for pa, pb in zip(a.actor.parameters(), b.actor.parameters()):
        torch.testing.assert_close(pa, pb)


def test_the_compiled_update_and_its_config_refuse_n_step():
    agent = _agent()
    with pytest.raises(ValueError, match="one-step batches only"):
        CompiledUpdate(agent)(_filled_per_buffer().sample(4))
    with pytest.raises(ValueError, match="compile_update=True needs n_step=1"):
        TrainConfig(compile_update=True, n_step=3)
    with pytest.raises(ValueError, match="n_step must be"):
        TrainConfig(n_step=0)


# -- training with n_step --------------------------------------------------------------------------------
def tiny(**kw) -> TrainConfig:
    base = dict(env_id="Pendulum-v1", total_steps=260, eval_every=130, eval_episodes=1, warmup_steps=60,
                log_every=65, buffer_size=500, checkpoint_every=0, n_step=3)
    return TrainConfig(**{**base, **kw})


class CountingEnd(gym.Env):
    """Rewards 1, 2, 3, ... ; episodes alternately terminate after 4 steps and run into a 5-step time limit."""

    observation_space = gym.spaces.Box(-100, 100, (1,), np.float32)
    action_space = gym.spaces.Box(-1, 1, (1,), np.float32)

    def __init__(self):
        self.episode, self.t = -1, 0

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        self.episode, self.t = self.episode + 1, 0
        return np.zeros(1, np.float32), {}

    def step(self, action):
        self.t += 1
        return np.full(1, self.t, np.float32), float(self.t), self.episode % 2 == 0 and self.t == 4, False, {}


def test_the_loop_stores_n_step_transitions_of_each_episode(monkeypatch):
    """Through the training loop, 3-step windows over episodes that terminate (4 steps) and are truncated
    (5 steps): the stored transitions are the reference ones, episode by episode."""
    buffers = []
    monkeypatch.setattr(train_module, "make_env", lambda env_id, seed=None: gym.wrappers.TimeLimit(CountingEnd(), 5))
    train(tiny(total_steps=17, eval_every=17, warmup_steps=17, learning_starts=17, gamma=0.5), progress=False,
          callback=lambda step, agent, buffer: buffers.append(buffer))
    want = []  # episodes: 4 steps terminated, 5 truncated, 4 terminated, then 4 steps still running
    for length, end in ((4, "terminated"), (5, "truncated"), (4, "terminated"), (4, "running")):
        want += reference_transitions([float(t + 1) for t in range(length)], 3, 0.5, end)
    buf = buffers[0]
    assert len(buf) == len(want) == 4 + 5 + 4 + 2
    got = [(int(buf.obs[i, 0]), float(buf.reward[i]), int(buf.next_obs[i, 0]), bool(buf.terminated[i]),
            float(buf.discount[i])) for i in range(len(buf))]
    assert_same(got, [(t, np.float32(g), s, d, np.float32(k)) for t, g, s, d, k in want])


@pytest.mark.parametrize("algo", ["ddpg", "ddpg_per", "ddpg_lap", "ddpg_pal"])
def test_every_algorithm_trains_with_n_step_and_resumes_mid_window_bit_for_bit(tmp_path, algo):
    """Stopped at step 143 (Pendulum-v1's 200-step episodes: mid-episode, the window holding 2 steps), the
    resumed run equals the uninterrupted one in every evaluation and log value."""
    config = tiny(algo=algo)
    reference = train(config, progress=False)
    path = tmp_path / "run.json"

    def interrupt(step, agent, buffer):
        if step == 143:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        train(config, run_path=path, progress=False, callback=interrupt)
    state = load_checkpoint(path.with_suffix(".ckpt"))
    assert len(state["window"]["reward"]) == 2  # the checkpoint was taken mid-window
    resumed = train(config, run_path=path, resume=True, progress=False)
    np.testing.assert_array_equal(reference.eval_returns, resumed.eval_returns)
    for key in ("critic_loss", "actor_loss", "mean_abs_td", "mean_q", "episode_return_mean"):
        np.testing.assert_array_equal(np.asarray(reference.log[key]), np.asarray(resumed.log[key]), err_msg=key)
    assert RunResult.load(path).config["n_step"] == 3


def test_an_algorithm_whose_buffer_stores_no_discount_is_refused_n_step():
    from ddpg_lib.core.algorithms import Algorithm, register_algorithm, squared_critic_loss, unregister_algorithm

    def one_step_buffer(config, obs_dim, act_dim, seed):
        return ReplayBuffer(config.buffer_size, obs_dim, act_dim, seed=seed)  # ignores config.n_step

    register_algorithm(Algorithm("ddpg_one_step", "DDPG one step", one_step_buffer, squared_critic_loss))
    try:
        with pytest.raises(ValueError, match="n_step=3 needs an n-step buffer: algo 'ddpg_one_step'"):
            train(tiny(algo="ddpg_one_step"), progress=False)
        assert train(tiny(algo="ddpg_one_step", n_step=1, total_steps=130), progress=False).status == "complete"
    finally:
        unregister_algorithm("ddpg_one_step")

