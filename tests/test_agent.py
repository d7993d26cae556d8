"""Networks and the DDPG update: architecture, initialisation, target, masking, IS weights, soft update."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
import torch

from ddpg_lib import DDPG, Actor, Batch, Critic
from ddpg_lib.core.agent_config import AgentConfig
from ddpg_lib.core.reference import textbook_update

OBS, ACT, B = 15, 3, 64


def make_batch(rng: np.random.Generator, n: int = B, terminated: float | None = None, weights=None,
               low: float = -1.0, high: float = 1.0) -> Batch:
    return Batch(
        obs=rng.standard_normal((n, OBS)).astype(np.float32),
        action=rng.uniform(low, high, (n, ACT)).astype(np.float32),
        reward=rng.standard_normal(n).astype(np.float32),
        next_obs=rng.standard_normal((n, OBS)).astype(np.float32),
        terminated=((rng.random(n) < 0.3).astype(np.float32) if terminated is None
                    else np.full(n, terminated, np.float32)),
        weights=np.ones(n, np.float32) if weights is None else np.asarray(weights, np.float32),
        indices=np.arange(n),
    )


def make_agent(low=-1.0, high=1.0, **cfg) -> DDPG:
    torch.manual_seed(0)
    return DDPG(OBS, ACT, np.full(ACT, low), np.full(ACT, high), AgentConfig(device="cpu", **cfg))


def linear_layers(module: torch.nn.Module) -> list[torch.nn.Linear]:
    return [m for m in module.modules() if isinstance(m, torch.nn.Linear)]


def test_actor_architecture_and_range():
    actor = Actor(OBS, ACT)
    shapes = [(layer.in_features, layer.out_features) for layer in linear_layers(actor)]
    assert shapes == [(OBS, 400), (400, 300), (300, ACT)]
    out = actor(torch.randn(32, OBS) * 100)
    assert out.shape == (32, ACT) and out.abs().max() <= 1.0
    assert isinstance(actor.net[-1], torch.nn.Tanh)


def test_critic_architecture_action_enters_second_layer():
    critic = Critic(OBS, ACT)
    assert (critic.obs_layer[1].in_features, critic.obs_layer[1].out_features) == (OBS, 400)
    assert critic.joint_obs.weight.shape == (300, 400) and critic.joint_action.weight.shape == (300, ACT)
    assert critic.joint_action.bias is None
    assert critic.out.weight.shape == (1, 300)
    obs, act = torch.randn(8, OBS), torch.randn(8, ACT)
    q = critic(obs, act)
    assert q.shape == (8, 1)
    # Same function as one Linear(400 + act, 300) on the concatenation [h, a].
    joint = torch.nn.Linear(400 + ACT, 300)
    with torch.no_grad():
        joint.weight.copy_(torch.cat([critic.joint_obs.weight, critic.joint_action.weight], dim=1))
        joint.bias.copy_(critic.joint_obs.bias)
        h = critic.obs_layer(obs)
        expected = critic.out(torch.relu(joint(torch.cat([h, act], dim=1))))
    torch.testing.assert_close(q, expected)


def test_initialisation_ranges():
    torch.manual_seed(1)
    actor, critic = Actor(OBS, ACT), Critic(OBS, ACT)
    for final in (linear_layers(actor)[-1], critic.out):
        for p in (final.weight, final.bias):
            assert p.abs().max() <= 3e-3
        assert final.weight.abs().max() > 2.5e-3  # spread over the whole range (300+ values)
    hidden = linear_layers(actor)[:-1] + [critic.obs_layer[1]]
    for layer in hidden:
        bound = 1 / math.sqrt(layer.in_features)
        for p in (layer.weight, layer.bias):
            assert p.abs().max() <= bound
        assert layer.weight.abs().max() > 0.9 * bound
    bound = 1 / math.sqrt(400 + ACT)  # the joint layer's fan-in includes the action
    for p in (critic.joint_obs.weight, critic.joint_obs.bias, critic.joint_action.weight):
        assert p.abs().max() <= bound and p.abs().max() > 0.9 * bound


def test_optimisers_follow_protocol():
    agent = make_agent()
    a = agent.actor_opt.param_groups[0]
    assert a["lr"] == 1e-4 and a["weight_decay"] == 0
    decayed, plain = agent.critic_opt.param_groups
    assert decayed["lr"] == plain["lr"] == 1e-3
    assert decayed["weight_decay"] == 1e-2 and plain["weight_decay"] == 0.0
    # L2 on every weight matrix of the critic, none on its biases
    critic_weights = {id(p) for p in agent.critic.parameters() if p.ndim == 2}
    assert {id(p) for p in decayed["params"]} == critic_weights and len(critic_weights) == 4
    assert all(p.ndim == 1 for p in plain["params"])
    # targets start as exact copies
    for online, target in ((agent.actor, agent.actor_target), (agent.critic, agent.critic_target)):
        for p, q in zip(online.parameters(), target.parameters()):
            assert torch.equal(p, q) and not q.requires_grad


def expected_td(agent: DDPG, batch: Batch, scale: float = 1.0) -> np.ndarray:
    """y - Q(s, a) computed by hand with copies of the networks taken before the update."""
    critic, actor_t, critic_t = (copy.deepcopy(m) for m in (agent.critic, agent.actor_target, agent.critic_target))
    with torch.no_grad():
        s, a = torch.from_numpy(batch.obs), torch.from_numpy(batch.action) / scale
        s2 = torch.from_numpy(batch.next_obs)
        r, d = torch.from_numpy(batch.reward)[:, None], torch.from_numpy(batch.terminated)[:, None]
        y = r + 0.99 * (1 - d) * critic_t(s2, actor_t(s2))
        return (y - critic(s, a)).squeeze(1).numpy()


def test_update_returns_td_error_of_bellman_target():
    agent = make_agent()
    batch = make_batch(np.random.default_rng(0))
    expected = expected_td(agent, batch)
    td = agent.update(batch).td_errors
    np.testing.assert_allclose(td, expected, rtol=1e-5, atol=1e-6)


def test_terminal_transitions_do_not_bootstrap():
    agent = make_agent()
    batch = make_batch(np.random.default_rng(1), terminated=1.0)
    with torch.no_grad():
        q = agent.critic(torch.from_numpy(batch.obs), torch.from_numpy(batch.action)).squeeze(1).numpy()
    td = agent.update(batch).td_errors
    np.testing.assert_allclose(td, batch.reward - q, rtol=1e-5, atol=1e-6)  # y = r exactly


def test_critic_sees_actions_in_unit_range():
    agent = make_agent(low=-3.0, high=3.0)
    batch = make_batch(np.random.default_rng(2), low=-3.0, high=3.0)
    expected = expected_td(agent, batch, scale=3.0)
    np.testing.assert_allclose(agent.update(batch).td_errors, expected, rtol=1e-5, atol=1e-6)


def test_is_weights_reach_the_critic_loss():
    rng = np.random.default_rng(3)
    weights = rng.uniform(0, 1, B)
    agent = make_agent()
    batch = make_batch(rng, weights=weights)
    stats = agent.update(batch)
    td, critic_loss = stats.td_errors, stats.critic_loss
    assert critic_loss == pytest.approx(np.mean(weights * td.astype(np.float64) ** 2), rel=1e-5)
    # All-zero weights (and no weight decay): the critic's gradient is zero and Adam leaves it as it was.
    agent = make_agent(critic_weight_decay=0.0)
    before = copy.deepcopy(agent.critic.state_dict())
    agent.update(make_batch(rng, weights=np.zeros(B)))
    for k, v in agent.critic.state_dict().items():
        assert torch.equal(v, before[k]), k
    agent.update(make_batch(rng))
    assert any(not torch.equal(v, before[k]) for k, v in agent.critic.state_dict().items())


def test_soft_target_update():
    agent = make_agent(tau=0.25)
    old_targets = [p.clone() for p in agent.critic_target.parameters()] + \
        [p.clone() for p in agent.actor_target.parameters()]
    agent.update(make_batch(np.random.default_rng(4)))
    new_online = list(agent.critic.parameters()) + list(agent.actor.parameters())
    new_targets = list(agent.critic_target.parameters()) + list(agent.actor_target.parameters())
    for old, online, target in zip(old_targets, new_online, new_targets):
        torch.testing.assert_close(target, 0.75 * old + 0.25 * online)


def test_actor_step_increases_q():
    """The actor follows dQ/da: on a fixed batch and a frozen critic, Q(s, mu(s)) goes up."""
    agent = make_agent(actor_lr=1e-3, critic_lr=1e-12, critic_weight_decay=0.0, tau=1e-12)
    batch = make_batch(np.random.default_rng(5))
    s = torch.from_numpy(batch.obs)
    with torch.no_grad():
        before = agent.critic(s, agent.actor(s)).mean().item()
    for _ in range(20):
        agent.update(batch)
    with torch.no_grad():
        after = agent.critic(s, agent.actor(s)).mean().item()
    assert after > before


def test_act_bounds_noise_and_determinism():
    agent = make_agent(low=-3.0, high=3.0, noise_std=5.0)
    obs = np.random.default_rng(6).standard_normal(OBS)
    with torch.no_grad():
        unit = agent.actor(torch.from_numpy(obs.astype(np.float32))[None])[0].numpy()
    np.testing.assert_allclose(agent.act(obs, explore=False), 3.0 * unit, rtol=1e-6)
    noisy = np.stack([agent.act(obs) for _ in range(200)])
    assert noisy.min() >= -3.0 and noisy.max() <= 3.0 and noisy.std() > 0.5
    assert noisy.dtype == np.float32


def test_ou_noise_is_correlated_and_resets():
    agent = make_agent(noise="ou")
    xs = np.array([agent.noise()[0] for _ in range(2000)])
    assert np.corrcoef(xs[:-1], xs[1:])[0, 1] > 0.7  # 1 - theta = 0.85 in theory
    agent.noise.reset()
    assert np.all(agent.noise.state == 0)


def test_batch_norm_option_builds_and_updates():
    agent = make_agent(batch_norm=True)
    assert any(isinstance(m, torch.nn.BatchNorm1d) for m in agent.actor.modules())
    assert sum(isinstance(m, torch.nn.BatchNorm1d) for m in agent.critic.modules()) == 2
    td = agent.update(make_batch(np.random.default_rng(7))).td_errors
    assert td.shape == (B,) and np.all(np.isfinite(td))
    assert agent.act(np.zeros(OBS), explore=False).shape == (ACT,)
    # target running statistics follow the online ones
    torch.testing.assert_close(agent.critic_target.obs_layer[0].running_mean, agent.critic.obs_layer[0].running_mean)


def test_device_auto_and_cpu():
    auto = DDPG(OBS, ACT, -np.ones(ACT), np.ones(ACT), AgentConfig(device="auto"))
    assert auto.device.type == ("cuda" if torch.cuda.is_available() else "cpu")
    assert next(auto.actor.parameters()).device.type == auto.device.type
    assert make_agent().device.type == "cpu"
    if not torch.cuda.is_available():
        with pytest.raises(ValueError, match="CUDA"):
            DDPG(OBS, ACT, -np.ones(ACT), np.ones(ACT), AgentConfig(device="cuda"))


def test_bad_action_bounds():
    with pytest.raises(ValueError, match="action_low"):
        DDPG(OBS, ACT, np.ones(ACT), np.ones(ACT))


def _fast_and_textbook(updates: int, low: float = -1.0, high: float = 1.0, **settings):
    """Two copies of one agent, one updated by ``DDPG.update``, one by ``textbook_update``, on the
    same batches; yields both updates' stats."""
    fast, plain = make_agent(low=low, high=high, **settings), make_agent(low=low, high=high, **settings)
    plain.load_state_dict(fast.state_dict())
    rng = np.random.default_rng(11)
    for _ in range(updates):
        batch = make_batch(rng, low=low, high=high, weights=rng.uniform(0.1, 1.0, B))
        yield fast, plain, fast.update(batch), textbook_update(plain, batch)


def _assert_same_stats(a, b):
    np.testing.assert_allclose(a.td_errors, b.td_errors, rtol=1e-3, atol=1e-4)
    assert (a.critic_loss, a.actor_loss, a.mean_q) == pytest.approx((b.critic_loss, b.actor_loss, b.mean_q),
                                                                     rel=1e-3, abs=1e-4)


@pytest.mark.parametrize("settings", [dict(), dict(low=-3.0, high=3.0, critic_decay_biases=True,
                                                   final_init="torch")])
def test_update_equals_the_textbook_update(settings):
    """The fast update (fused soft update, actor-only gradients, denormal flushing) computes the
    textbook's update: 20 updates on the same batches from the same start agree in TD errors, losses
    and every parameter. Rounding differences grow a little through Adam, hence rtol 1e-3; a wrong
    step (a missing weight, a swapped tau) differs by far more."""
    for fast, plain, a, b in _fast_and_textbook(20, **settings):  # noqa: B007 (the last agents are compared below)
        _assert_same_stats(a, b)
    for net in ("actor", "critic", "actor_target", "critic_target"):
        for (name, x), y in zip(getattr(fast, net).state_dict().items(), getattr(plain, net).state_dict().values()):
            torch.testing.assert_close(x, y, rtol=1e-3, atol=1e-5, msg=f"{net}.{name}")


def test_update_equals_the_textbook_update_with_batch_norm():
    """With batch norm the losses and TD errors agree as above. The parameters are not compared one by
    one: batch norm's shift parameters get gradients that are zero up to rounding, and Adam turns
    rounding noise of either sign into steps of the full learning rate."""
    for _, _, a, b in _fast_and_textbook(20, low=-3.0, high=3.0, batch_norm=True):
        _assert_same_stats(a, b)


def test_update_stats_are_the_batch_losses():
    agent = make_agent()
    batch = make_batch(np.random.default_rng(12))
    with torch.no_grad():
        q = agent.critic(torch.from_numpy(batch.obs), torch.from_numpy(batch.action))
    stats = agent.update(batch)
    assert stats.mean_q == pytest.approx(q.mean().item(), rel=1e-6)
    assert stats.critic_loss == pytest.approx(float(np.mean(stats.td_errors.astype(np.float64) ** 2)), rel=1e-5)
    assert isinstance(stats.actor_loss, float) and np.isfinite(stats.actor_loss)


def test_the_agent_counts_its_own_updates_and_a_loaded_agent_keeps_the_count():
    agent, rng = make_agent(), np.random.default_rng(0)
    assert agent.updates == 0
    for _ in range(7):
        agent.update(make_batch(rng))
    assert agent.updates == 7
    other = make_agent()
    other.load_state_dict(copy.deepcopy(agent.state_dict()))
    assert other.updates == 7
