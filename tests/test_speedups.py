"""The update's speed paths: ``FusedAdamStep`` is ``Adam.step`` bit for bit, and ``compile_update`` is the
eager update to float rounding, with the same checkpoints, checks and errors."""

from __future__ import annotations

import copy
import dataclasses

import numpy as np
import pytest
import torch
from test_agent import make_agent, make_batch

from ddpg_lib import TrainConfig, train
from ddpg_lib.core.agent import check_finite_batch
from ddpg_lib.core.compiled import CompiledUpdate
from ddpg_lib.core.speedups import FusedAdamStep


def two_group_adam(fused: bool = True, amsgrad: bool = False) -> tuple[torch.nn.Module, torch.optim.Adam]:
    """A small net and an Adam like the critic's: L2 decay on the weight matrices only."""
    torch.manual_seed(0)
    net = torch.nn.Sequential(torch.nn.Linear(5, 7), torch.nn.ReLU(), torch.nn.Linear(7, 2))
    weights = [p for p in net.parameters() if p.ndim >= 2]
    biases = [p for p in net.parameters() if p.ndim < 2]
    opt = torch.optim.Adam([{"params": weights, "weight_decay": 1e-2}, {"params": biases, "weight_decay": 0.0}],
                           lr=1e-2, fused=fused, amsgrad=amsgrad)
    return net, opt


def gradients(net: torch.nn.Module, params: list[torch.Tensor], seed: int) -> tuple[torch.Tensor, ...]:
    x = torch.randn(16, 5, generator=torch.Generator().manual_seed(seed))
    return torch.autograd.grad(net(x).pow(2).mean(), params)


def plain_step(opt: torch.optim.Adam, params: list[torch.Tensor], grads) -> None:
    for param, grad in zip(params, grads):
        param.grad = grad
    opt.step()


@pytest.mark.parametrize("options", [dict(), dict(fused=False), dict(amsgrad=True)])
def test_fused_adam_step_is_adam_step_bit_for_bit(options):
    """Same parameters and Adam state after every one of 30 steps, through an lr change and a reload."""
    net_a, opt_a = two_group_adam(**options)
    net_b, opt_b = copy.deepcopy((net_a, opt_a))
    step = FusedAdamStep(opt_b)
    params_a = [p for g in opt_a.param_groups for p in g["params"]]
    for k in range(30):
        if k == 10:  # a learning-rate change is honoured
            for opt in (opt_a, opt_b):
                opt.param_groups[0]["lr"] = 3e-3
        if k == 20:  # a reload replaces Adam's state: the step must follow it, not the old tensors
            saved = copy.deepcopy(opt_b.state_dict())
            opt_b.load_state_dict(saved)
            opt_a.load_state_dict(copy.deepcopy(opt_a.state_dict()))
        plain_step(opt_a, params_a, gradients(net_a, params_a, k))
        step(gradients(net_b, step.params, k))
        for pa, pb in zip(net_a.parameters(), net_b.parameters()):
            assert torch.equal(pa, pb), f"step {k}"
        for pa, pb in zip(params_a, step.params):
            for key in ("exp_avg", "exp_avg_sq", "step"):
                assert torch.equal(opt_a.state[pa][key], opt_b.state[pb][key]), (k, key)


def test_fused_adam_step_takes_the_plain_path_where_it_must():
    _, fused = two_group_adam()
    _, plain = two_group_adam(fused=False)
    _, amsgrad = two_group_adam(amsgrad=True)
    assert not FusedAdamStep(fused)._gather()  # no state before the first step
    for opt, direct in ((fused, True), (plain, False), (amsgrad, False)):
        step = FusedAdamStep(opt)
        step([torch.ones_like(p) for p in step.params])  # the first step creates the state
        assert step._gather() is direct


def test_update_of_a_reloaded_agent_continues_bit_for_bit():
    """The agent's own steps follow a reload: load_state_dict mid-run changes nothing."""
    rng = np.random.default_rng(0)
    batches = [make_batch(rng) for _ in range(6)]
    a, b = make_agent(), make_agent()
    for batch in batches[:3]:
        a.update(batch)
        b.update(batch)
    b.load_state_dict(copy.deepcopy(b.state_dict()))
    for batch in batches[3:]:
        assert np.array_equal(a.update(batch).td_errors, b.update(batch).td_errors)
    for pa, pb in zip(a.critic.parameters(), b.critic.parameters()):
        assert torch.equal(pa, pb)


# -- compile_update ------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def compiled_and_eager():
    """Two copies of one agent after the same 25 updates, one by its ``CompiledUpdate`` (compiled once),
    one by ``agent.update``; returns ``(compiled agent, its CompiledUpdate, eager agent, stats pairs)``."""
    rng = np.random.default_rng(1)
    batches = [make_batch(rng) for _ in range(25)]
    compiled, eager = make_agent(), make_agent()
    update = CompiledUpdate(compiled)
    stats = [(update(batch), eager.update(batch)) for batch in batches]
    return compiled, update, eager, stats


@pytest.mark.slow  # compiles with TorchInductor: about a minute
def test_compiled_update_equals_eager_update_to_rounding(compiled_and_eager):
    compiled, _, eager, stats = compiled_and_eager
    for got, want in stats:
        np.testing.assert_allclose(got.td_errors, want.td_errors, rtol=1e-4, atol=1e-5)
        for name in ("critic_loss", "actor_loss", "mean_q"):
            assert getattr(got, name) == pytest.approx(getattr(want, name), rel=1e-4, abs=1e-6)
    for net in ("actor", "critic", "actor_target", "critic_target"):
        for pc, pe in zip(getattr(compiled, net).parameters(), getattr(eager, net).parameters()):
            torch.testing.assert_close(pc, pe, rtol=1e-4, atol=1e-5)
    # ... the compiled passes did run (they round differently somewhere) ...
    assert any(not torch.equal(pc, pe) for pc, pe in zip(compiled.critic.parameters(), eager.critic.parameters()))
    # ... and it is a real update: 25 steps moved the critic by far more than that tolerance.
    start = make_agent()
    moved = max((p - q).abs().max().item() for p, q in zip(compiled.critic.parameters(), start.critic.parameters()))
    assert moved > 1e-2


@pytest.mark.slow  # compiles with TorchInductor: about a minute
def test_compiled_update_checkpoints_are_the_eager_ones(compiled_and_eager):
    """Same modules and optimisers: a compiled agent's state loads into an eager one and back."""
    compiled, _, eager, _ = compiled_and_eager
    state = compiled.state_dict()
    assert state.keys() == eager.state_dict().keys()
    other = make_agent()
    other.load_state_dict(copy.deepcopy(state))
    for pc, po in zip(compiled.critic.parameters(), other.critic.parameters()):
        assert torch.equal(pc, po)
    assert other.critic_opt.state_dict()["state"].keys() == compiled.critic_opt.state_dict()["state"].keys()


@pytest.mark.slow  # compiles with TorchInductor: about a minute
def test_compiled_update_refuses_bad_input_and_leaves_the_agent_intact(compiled_and_eager):
    compiled, update, _, _ = compiled_and_eager
    before = copy.deepcopy(compiled.state_dict())
    bad = make_batch(np.random.default_rng(2))
    bad.reward[3] = np.nan
    with pytest.raises(ValueError, match="batch.reward holds NaN"):
        update(bad)
    huge = make_batch(np.random.default_rng(3))
    huge.reward[:] = 3e38
    with pytest.raises(FloatingPointError, match="not finite"):
        update(huge)
    wide = make_batch(np.random.default_rng(4))
    wide = dataclasses.replace(wide, obs=np.zeros((len(wide), 16), np.float32),
                               next_obs=np.zeros((len(wide), 16), np.float32))
    with pytest.raises(ValueError, match="this agent has obs_dim=15 and act_dim=3"):
        update(wide)
    after = compiled.state_dict()
    for net in ("actor", "critic", "critic_target"):
        for key, value in before[net].items():
            assert torch.equal(value, after[net][key]), (net, key)


def test_the_training_loop_chooses_the_update_and_the_agent_has_one():
    """``compile_update`` is the loop's choice: it wraps the agent in a CompiledUpdate (compiled on first
    use, so not here); the agent's own update is the eager one whatever the config says."""
    from ddpg_lib.run.training import TrainingLoop

    settings = dict(total_steps=10, eval_every=10, eval_episodes=1, checkpoint_every=0)
    compiled, eager = TrainingLoop(TrainConfig(**settings, compile_update=True)), TrainingLoop(TrainConfig(**settings))
    try:
        assert isinstance(compiled.update, CompiledUpdate) and compiled.update.agent is compiled.agent
        assert eager.update == eager.agent.update
    finally:
        compiled.close()
        eager.close()
    with pytest.raises(TypeError, match="compile_update"):  # not among the agent's own settings at all
        make_agent(compile_update=True)
    assert compiled.agent.config == eager.agent.config  # both agents got the same AgentConfig


def test_compiled_update_refuses_what_it_cannot_compile():
    with pytest.raises(TypeError, match="agent must be a DDPG"):
        CompiledUpdate(object())
    with pytest.raises(ValueError, match="batch_norm=False"):
        CompiledUpdate(make_agent(batch_norm=True))


def test_compile_update_is_validated():
    with pytest.raises(ValueError, match="compile_update=True needs batch_norm=False"):
        TrainConfig(compile_update=True, batch_norm=True)
    with pytest.raises((TypeError, ValueError), match="compile_update"):
        TrainConfig(compile_update="yes")


@pytest.mark.slow  # compiles with TorchInductor: about a minute
def test_training_with_compile_update_learns_the_same_way():
    """A short pendulum run: the compiled run's losses follow the eager run's (same batches, same steps)."""
    base = dict(total_steps=600, warmup_steps=0, learning_starts=64, eval_every=600, eval_episodes=1,
                log_every=200, checkpoint_every=0)
    eager = train(TrainConfig(**base), progress=False)
    compiled = train(TrainConfig(**base, compile_update=True), progress=False)
    assert compiled.config["compile_update"] is True
    np.testing.assert_allclose(compiled.log["critic_loss"], eager.log["critic_loss"], rtol=1e-2)
    np.testing.assert_allclose(compiled.log["mean_q"], eager.log["mean_q"], rtol=1e-2, atol=1e-4)


def test_a_failed_compilation_says_what_to_do(monkeypatch):
    import torch._inductor

    from ddpg_lib.core.compiled import compile_pass

    def no_compiler(*args, **kwargs):
        raise OSError("no C++ compiler found")

    monkeypatch.setattr(torch._inductor, "compile", no_compiler)
    with pytest.raises(RuntimeError, match="OSError: no C\\+\\+ compiler found.*compile_update=False needs none"):
        compile_pass(lambda x: (x + 1,), [torch.zeros(3)])


@pytest.mark.slow  # compiles with TorchInductor: about a minute
def test_a_batch_of_another_size_gets_its_own_compiled_passes(compiled_and_eager):
    compiled, update, _, _ = compiled_and_eager
    twin = copy.deepcopy(compiled.state_dict())
    eager = make_agent()
    eager.load_state_dict(twin)
    small = make_batch(np.random.default_rng(7), n=10)
    got, want = update(small), eager.update(small)
    assert got.td_errors.shape == (10,)
    np.testing.assert_allclose(got.td_errors, want.td_errors, rtol=1e-4, atol=1e-5)
    assert len(update.passes) == 2


@pytest.mark.parametrize("batch_norm", [False, True])
@pytest.mark.parametrize("training", [False, True])
def test_direct_sequential_is_nn_sequential(batch_norm, training):
    """The networks' DirectSequential blocks compute what nn.Sequential of the same layers does."""
    agent = make_agent(batch_norm=batch_norm)
    obs = torch.randn(5, 15, generator=torch.Generator().manual_seed(0))
    for block in (agent.actor.net, agent.critic.obs_layer):
        plain = copy.deepcopy(torch.nn.Sequential(*block))
        block.train(training)
        plain.train(training)
        with torch.no_grad():
            assert torch.equal(block(obs), plain(obs))
        assert block.state_dict().keys() == plain.state_dict().keys()
        if batch_norm and training:  # running statistics are updated alike
            for a, b in zip(block.buffers(), plain.buffers()):
                assert torch.equal(a, b)
    if not batch_norm:  # the names committed actors and checkpoints were saved under
        assert list(agent.actor.state_dict()) == ["net.1.weight", "net.1.bias", "net.4.weight", "net.4.bias",
                                                 "net.7.weight", "net.7.bias"]


def test_act_is_the_actor_output_in_environment_units():
    agent = make_agent(low=-2.0, high=2.0)
    obs = np.random.default_rng(0).standard_normal(15).astype(np.float32)
    with torch.no_grad():
        expected = 2.0 * agent.actor(torch.as_tensor(obs).unsqueeze(0))[0].numpy()
    np.testing.assert_array_equal(agent.act(obs, explore=False), expected)


def test_batch_check_passes_an_overflowing_sum_and_names_a_bad_field():
    """The sum shortcut must neither refuse large finite values nor hide an infinity."""
    agent = make_agent()
    big = make_batch(np.random.default_rng(4))
    big.obs[:, 0] = 3e38  # finite values whose sum overflows to inf
    big.next_obs[:, 0] = 3e38
    check_finite_batch(big)  # no error
    bad = make_batch(np.random.default_rng(5))
    bad.weights[7] = np.inf
    with pytest.raises(ValueError, match="batch.weights holds NaN or infinite"):
        agent.update(bad)
    cancel = make_batch(np.random.default_rng(6))
    cancel.obs[0, 0], cancel.obs[0, 1] = np.inf, -np.inf  # sums to NaN, still refused
    with pytest.raises(ValueError, match="batch.obs holds"):
        agent.update(cancel)
