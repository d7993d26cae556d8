"""The td3-repo preset: each of its fields alone, and the whole preset against an independent plain
transcription of the code path it claims (sfujim/TD3's DDPG.py with its 2019 main.py, the OpenAI
baselines PER buffer)."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch import nn
from torch.nn import functional as F

from ddpg_lib import DDPG, Batch, PrioritizedReplayBuffer, TrainConfig, train
from ddpg_lib.__main__ import _config_from_args as config_from_args
from ddpg_lib.__main__ import build_parser
from ddpg_lib.core.agent_config import AgentConfig
from ddpg_lib.experiments import EXPERIMENTS, run_id
from ddpg_lib.experiments.grids import TD3_REPO_TRAINING
from ddpg_lib.run.config import PRESETS, with_preset

OBS, ACT, B = 5, 1, 64


class PlainActor(nn.Module):
    """sfujim/TD3 DDPG.py's actor, written out: three Linear layers with PyTorch's default init."""

    def __init__(self) -> None:
        super().__init__()
        self.l1, self.l2, self.l3 = nn.Linear(OBS, 400), nn.Linear(400, 300), nn.Linear(300, ACT)

    def forward(self, s):
        return torch.tanh(self.l3(F.relu(self.l2(F.relu(self.l1(s))))))


class PlainCritic(nn.Module):
    """Its critic: the action is concatenated into the second layer's input."""

    def __init__(self) -> None:
        super().__init__()
        self.l1, self.l2, self.l3 = nn.Linear(OBS, 400), nn.Linear(400 + ACT, 300), nn.Linear(300, 1)

    def forward(self, s, a):
        return self.l3(F.relu(self.l2(torch.cat([F.relu(self.l1(s)), a], 1))))


def copy_into_plain(agent: DDPG) -> tuple[PlainActor, PlainCritic]:
    actor, critic = PlainActor(), PlainCritic()
    with torch.no_grad():
        for plain, ours in zip((actor.l1, actor.l2, actor.l3),
                               [m for m in agent.actor.net if isinstance(m, nn.Linear)]):
            plain.weight.copy_(ours.weight)
            plain.bias.copy_(ours.bias)
        critic.l1.weight.copy_(agent.critic.obs_layer[1].weight)
        critic.l1.bias.copy_(agent.critic.obs_layer[1].bias)
        critic.l2.weight.copy_(torch.cat([agent.critic.joint_obs.weight, agent.critic.joint_action.weight], 1))
        critic.l2.bias.copy_(agent.critic.joint_obs.bias)
        critic.l3.weight.copy_(agent.critic.out.weight)
        critic.l3.bias.copy_(agent.critic.out.bias)
    return actor, critic


def plain_td3_repo_losses(agent: DDPG, batches: list[dict]) -> list[tuple[float, float]]:
    """The transcription's update loop, on float64 numpy batches as its replay buffer stores them."""
    actor, critic = copy_into_plain(agent)
    actor_target, critic_target = copy_into_plain(agent)
    actor_opt = torch.optim.Adam(actor.parameters(), lr=1e-4)
    critic_opt = torch.optim.Adam(critic.parameters(), weight_decay=1e-2)  # lr 1e-3, every parameter
    losses = []
    for b in batches:
        state, action = torch.FloatTensor(b["obs"]), torch.FloatTensor(b["action"])
        next_state, reward = torch.FloatTensor(b["next_obs"]), torch.FloatTensor(b["reward"])
        not_done = torch.FloatTensor(1.0 - b["done"])
        target_q = reward + (not_done * 0.99 * critic_target(next_state, actor_target(next_state))).detach()
        critic_loss = F.mse_loss(critic(state, action), target_q)
        critic_opt.zero_grad()
        critic_loss.backward()
        critic_opt.step()
        actor_loss = -critic(state, actor(state)).mean()
        actor_opt.zero_grad()
        actor_loss.backward()
        actor_opt.step()
        for net, target in ((critic, critic_target), (actor, actor_target)):
            for p, tp in zip(net.parameters(), target.parameters()):
                tp.data.copy_(0.001 * p.data + 0.999 * tp.data)
        losses.append((critic_loss.item(), actor_loss.item()))
    return losses


def random_batches(n: int) -> list[dict]:
    rng = np.random.default_rng(0)
    return [dict(obs=rng.standard_normal((B, OBS)), action=rng.uniform(-1, 1, (B, ACT)),
                 reward=rng.standard_normal((B, 1)), next_obs=rng.standard_normal((B, OBS)),
                 done=(rng.random((B, 1)) < 0.1).astype(np.float64)) for _ in range(n)]


def our_losses(config: TrainConfig, batches: list[dict]) -> tuple[DDPG, list[tuple[float, float]]]:
    torch.manual_seed(0)
    agent = DDPG(OBS, ACT, -np.ones(ACT), np.ones(ACT), config.agent_config())
    start = DDPG(OBS, ACT, -np.ones(ACT), np.ones(ACT), config.agent_config())
    start.actor.load_state_dict(agent.actor.state_dict())
    start.critic.load_state_dict(agent.critic.state_dict())
    losses = []
    for b in batches:
        batch = Batch(obs=b["obs"].astype(np.float32), action=b["action"].astype(np.float32),
                      reward=b["reward"][:, 0].astype(np.float32), next_obs=b["next_obs"].astype(np.float32),
                      terminated=b["done"][:, 0].astype(np.float32), weights=np.ones(B, np.float32),
                      indices=np.arange(B))
        stats = agent.update(batch)
        losses.append((stats.critic_loss, stats.actor_loss))
    return start, losses


def test_preset_update_equals_the_plain_transcription():
    """100 updates from the same weights on the same batches: equal losses up to float rounding
    (fused vs plain Adam, denormal flushing), which stays below 1e-4 relative over this length and
    then grows, as any chaotic float computation does."""
    batches = random_batches(100)
    start, ours = our_losses(with_preset("td3-repo", device="cpu"), batches)
    plain = plain_td3_repo_losses(start, batches)
    np.testing.assert_allclose(ours, plain, rtol=1e-3, atol=1e-5)


def test_defaults_differ_from_the_transcription():
    """The check above can fail: with our defaults (no bias decay) the losses drift apart (by 60%)."""
    batches = random_batches(100)
    start, ours = our_losses(TrainConfig(device="cpu", final_init="torch"), batches)
    plain = plain_td3_repo_losses(start, batches)
    assert not np.allclose(ours, plain, rtol=1e-2, atol=1e-3)


def test_final_init_torch_keeps_pytorch_default_output_layers():
    torch.manual_seed(0)
    small = DDPG(15, 3, -np.ones(3), np.ones(3), AgentConfig(device="cpu"))
    torch.manual_seed(0)
    wide = DDPG(15, 3, -np.ones(3), np.ones(3), AgentConfig(device="cpu", final_init="torch"))
    bound = 1 / np.sqrt(300)
    for agent, limit in ((small, 3e-3), (wide, bound)):
        for layer in (agent.actor.net[-2], agent.critic.out):
            w = layer.weight.detach().numpy().ravel()
            assert np.abs(w).max() <= limit
    # U(-b, b) has std b / sqrt(3): 900 actor weights give it within 10% (about 4 standard errors).
    std = wide.actor.net[-2].weight.detach().numpy().std()
    assert abs(std - bound / np.sqrt(3)) < 0.1 * bound / np.sqrt(3)
    # Only the output layers differ; the hidden layers are drawn alike.
    assert torch.equal(small.actor.net[1].weight, wide.actor.net[1].weight)


def test_critic_decay_biases_puts_every_critic_parameter_under_decay():
    decayed = lambda agent: {id(p) for g in agent.critic_opt.param_groups if g["weight_decay"] > 0  # noqa: E731
                             for p in g["params"]}
    ours = DDPG(OBS, ACT, -np.ones(ACT), np.ones(ACT), AgentConfig(device="cpu"))
    repo = DDPG(OBS, ACT, -np.ones(ACT), np.ones(ACT), AgentConfig(device="cpu", critic_decay_biases=True))
    assert decayed(ours) == {id(p) for p in ours.critic.parameters() if p.ndim >= 2}
    assert decayed(repo) == {id(p) for p in repo.critic.parameters()}


@pytest.mark.parametrize("during", [False, True])
def test_updates_during_warmup(during):
    seen = {}

    def watch(step, agent, buffer):
        seen[step] = agent.critic.out.bias.item()

    config = TrainConfig(total_steps=300, warmup_steps=250, learning_starts=64, eval_every=300, eval_episodes=1,
                         buffer_size=1000, checkpoint_every=0, updates_during_warmup=during)
    train(config, progress=False, callback=watch)
    changed_in_warmup = seen[200] != seen[1]
    assert changed_in_warmup == during
    assert seen[300] != seen[250]  # after the warm-up both learn


def test_per_skip_newest_never_samples_the_last_slot_and_keeps_proportions():
    buf = PrioritizedReplayBuffer(16, 1, 1, alpha=1.0, seed=0, skip_newest=True)
    for k in range(6):
        buf.add([k], [0], 0.0, [k], False)
    td = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    buf.update_priorities(np.arange(6), td - 1e-6)  # stored p = td exactly (alpha 1)
    counts = np.zeros(6)
    for _ in range(2_000):
        batch = buf.sample(8)
        np.add.at(counts, batch.indices, 1)
    assert counts[5] == 0
    # The other five in proportion 1:2:3:4:5; stratified draws are tighter than multinomial, so a
    # chi-square below its 99.9% point for 4 dof (18.5) is a loose bound.
    expected = 16_000 * td[:5] / td[:5].sum()
    assert ((counts[:5] - expected) ** 2 / expected).sum() < 18.5
    # The weights' normaliser still uses every slot, as baselines' min over the whole tree does.
    weighted = buf.sample(8, beta=1.0)
    np.testing.assert_allclose(weighted.weights, 1.0 / td[weighted.indices], rtol=1e-6)
    plain = PrioritizedReplayBuffer(16, 1, 1, alpha=1.0, seed=0)
    for k in range(6):
        plain.add([k], [0], 0.0, [k], False)
    assert any(5 in plain.sample(8).indices for _ in range(200))


def test_eval_repeat_starts_replays_the_same_episode_starts():
    # The whole run is warm-up: the actor never changes, so repeated starts give identical evaluations.
    base = dict(total_steps=600, warmup_steps=1_000, eval_every=200, eval_episodes=2, buffer_size=1000,
                checkpoint_every=0)
    repeat = train(TrainConfig(**base, eval_repeat_starts=True), progress=False)
    fresh = train(TrainConfig(**base), progress=False)
    assert (repeat.eval_returns == repeat.eval_returns[0]).all()
    assert not (fresh.eval_lengths == fresh.eval_lengths[0]).all()


def test_preset_values_and_explicit_fields_win():
    config = with_preset("td3-repo", seed=3, final_init="small")
    assert config.seed == 3 and config.final_init == "small"
    assert all(getattr(config, k) == v for k, v in PRESETS["td3-repo"].items() if k != "final_init")
    with pytest.raises(ValueError, match="preset must be one of"):
        with_preset("td3")
    args = build_parser().parse_args(["train", "--preset", "td3-repo", "--critic-decay-biases", "false"])
    cli = config_from_args(args)
    assert cli.critic_decay_biases is False and cli.updates_during_warmup is True


@pytest.mark.parametrize("field,value", [("final_init", "xavier"), ("critic_decay_biases", "yes"),
                                         ("updates_during_warmup", 1), ("per_skip_newest", None)])
def test_preset_fields_reject_bad_values(field, value):
    with pytest.raises((ValueError, TypeError), match=field):
        TrainConfig(**{field: value})


def test_preset_experiments_and_run_ids():
    td3 = EXPERIMENTS["td3repo"].configs()
    assert len(td3) == 12 and all("preset-td3-repo" in run_id(c) for c in td3)
    onebyone = EXPERIMENTS["td3repo_onebyone"]
    configs = onebyone.configs(seeds=[0])
    assert len(configs) == 2 + 2 * len(TD3_REPO_TRAINING)
    assert all(c.total_steps == 40_000 and c.algo == "ddpg_per" for c in configs)
    ids = [run_id(c) for c in configs]
    assert len(set(ids)) == len(ids) and max(len(i) for i in ids) < 200
    for name, value in TD3_REPO_TRAINING:  # each field on alone once, off from the preset once
        changed = [c for c in configs if getattr(c, name) == value]
        assert sum(1 for c in changed if sum(getattr(c, k) == v for k, v in TD3_REPO_TRAINING) == 1) == 1
        assert sum(1 for c in configs if getattr(c, name) != value and c.eval_repeat_starts) == 1
