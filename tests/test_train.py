"""The training loop end to end: smoke runs, run files, determinism, exact resume, time limits."""

from __future__ import annotations

import importlib
import shutil

import gymnasium as gym
import numpy as np
import pytest
import torch

from ddpg_lib import RunResult, TrainConfig, train

train_module = importlib.import_module("ddpg_lib.run.training")


def tiny(**kw) -> TrainConfig:
    base = dict(total_steps=240, eval_every=120, eval_episodes=1, warmup_steps=80, log_every=60,
                buffer_size=500, checkpoint_every=0)
    return TrainConfig(**{**base, **kw})


def assert_same_run(a: RunResult, b: RunResult) -> None:
    assert a.eval_steps == b.eval_steps
    np.testing.assert_array_equal(a.eval_returns, b.eval_returns)
    for key in ("critic_loss", "actor_loss", "mean_abs_td", "mean_q", "episode_return_mean", "beta"):
        np.testing.assert_array_equal(np.asarray(a.log[key]), np.asarray(b.log[key]), err_msg=key)


@pytest.mark.parametrize("env_id", ["InvertedPendulumBulletEnv-v0", "HopperBulletEnv-v0", "InvertedPendulum-v5"])
@pytest.mark.parametrize("algo", ["ddpg", "ddpg_per", "ddpg_lap", "ddpg_pal"])
def test_smoke_training_writes_a_complete_run_file(tmp_path, env_id, algo):
    weighted = algo == "ddpg_per"  # the others have no importance weights and refuse a beta schedule
    config = tiny(env_id=env_id, algo=algo, beta_schedule="linear:0:1" if weighted else "constant:0")
    path = tmp_path / "run.json"
    run = train(config, run_path=path, progress=False)
    assert run.status == "complete" and run.eval_steps == [120, 240]
    assert run.eval_returns.shape == (2, 1) and np.all(np.isfinite(run.eval_returns))
    assert run.log["step"] == [60, 120, 180, 240]
    assert np.isnan(run.log["critic_loss"][0])  # warm-up: no updates yet
    assert np.all(np.isfinite(run.log["critic_loss"][2:]))
    assert run.log["beta"][-1] == pytest.approx(239 / 240 if weighted else 0.0)
    assert sum(run.log["episodes"]) >= 1
    loaded = RunResult.load(path)
    assert loaded.config == config.to_dict() and loaded.best == run.best
    assert_same_run(loaded, run)
    assert path.stat().st_size < 200_000
    assert loaded.versions["torch"] and loaded.machine["cpu_count"]
    assert not path.with_suffix(".ckpt").exists()  # removed once the run is complete


def test_full_protocol_run_file_stays_small(tmp_path):
    """A 100k-step run has 50 x 10 evaluation returns and 100 log rows: well under 200 KB."""
    run = RunResult(config=TrainConfig().to_dict())
    for k in range(50):
        run.add_evaluation(2000 * (k + 1), np.random.default_rng(k).random(10) * 1000)
    for key in run.log:
        run.log[key] = list(np.random.default_rng(0).random(100))
    assert run.save(tmp_path / "r.json").stat().st_size < 200_000


def test_same_seed_same_run_and_other_seed_differs():
    a = train(tiny(env_id="HopperBulletEnv-v0", algo="ddpg_per"), progress=False)
    b = train(tiny(env_id="HopperBulletEnv-v0", algo="ddpg_per"), progress=False)
    c = train(tiny(env_id="HopperBulletEnv-v0", algo="ddpg_per", seed=1), progress=False)
    assert_same_run(a, b)
    assert not np.array_equal(a.log["critic_loss"][2:], c.log["critic_loss"][2:])


def test_the_loop_leaves_the_callers_torch_rng_and_threads_as_they_were():
    """The loop seeds its networks' initialisation on a fork of torch's RNG and sets its thread count
    until it is closed: the caller's RNG state and thread count are theirs again afterwards, and the
    networks depend on config.seed alone."""
    import torch

    threads = torch.get_num_threads()
    torch.manual_seed(123)
    state = torch.get_rng_state()
    loops = [train_module.TrainingLoop(tiny(torch_threads=2)) for _ in range(2)]
    assert torch.get_num_threads() == 2 and loops[0].run.machine["torch_threads"] == 2
    assert torch.equal(torch.get_rng_state(), state)
    for a, b in zip(loops[0].agent.critic.parameters(), loops[1].agent.critic.parameters()):
        assert torch.equal(a, b)
    for loop in reversed(loops):  # each gives back the count it found
        loop.close()
    assert torch.get_num_threads() == threads


def test_a_resume_whose_episode_replay_fails_closes_the_loop(monkeypatch):
    """A checkpoint whose unfinished episode cannot be replayed leaves nothing open: the loop is closed
    (its environments, and the caller's thread count is theirs again) before the error propagates."""
    import torch

    config = tiny(torch_threads=1)
    loop = train_module.TrainingLoop(config)
    for _ in range(100):
        loop.advance()
    state = loop.to_checkpoint()
    loop.close()
    threads = torch.get_num_threads()
    torch.set_num_threads(2)
    closed, close = [], train_module.TrainingLoop.close

    def recording_close(self):
        closed.append(self)
        close(self)

    monkeypatch.setattr(train_module.TrainingLoop, "close", recording_close)

    def refuse(*args):
        raise ValueError("the episode's observations differ")

    monkeypatch.setattr(train_module, "_replay_episode", refuse)
    try:
        with pytest.raises(ValueError, match="observations differ"):
            train_module.TrainingLoop.from_checkpoint(state, config)
        assert len(closed) == 1 and torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(threads)


@pytest.mark.parametrize("algo, stop_at", [("ddpg", 131), ("ddpg_per", 197), ("ddpg_lap", 163), ("ddpg_pal", 150)])
def test_interrupted_and_resumed_equals_uninterrupted(tmp_path, algo, stop_at):
    schedule = "linear:0:1" if algo == "ddpg_per" else "constant:0"
    config = tiny(env_id="HopperBulletEnv-v0", algo=algo, beta_schedule=schedule, noise="ou")
    reference = train(config, progress=False)
    path = tmp_path / "run.json"

    def interrupt(step, *_):
        if step == stop_at:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        train(config, run_path=path, progress=False, callback=interrupt)
    assert path.with_suffix(".ckpt").exists() and not path.exists()
    resumed = train(config, run_path=path, resume=True, progress=False)
    assert_same_run(reference, resumed)
    assert RunResult.load(path).status == "complete"


def test_resume_from_a_periodic_checkpoint(tmp_path):
    config = tiny(env_id="InvertedPendulumBulletEnv-v0", algo="ddpg_per", checkpoint_every=100)
    path = tmp_path / "run.json"
    saved = tmp_path / "at100.ckpt"

    def keep_checkpoint(step, *_):
        if step == 101:
            shutil.copy(path.with_suffix(".ckpt"), saved)

    reference = train(config, run_path=path, progress=False, callback=keep_checkpoint)
    resumed = train(config, resume=True, checkpoint_path=saved, progress=False)
    assert_same_run(reference, resumed)


def test_resume_checks(tmp_path):
    with pytest.raises(TypeError, match="resume must be True or False.*checkpoint_path"):
        train(tiny(), resume=tmp_path / "missing.ckpt", progress=False)
    path = tmp_path / "run.json"

    def interrupt(step, *_):
        if step == 50:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        train(tiny(), run_path=path, progress=False, callback=interrupt)
    with pytest.raises(ValueError, match="different config"):
        train(tiny(seed=5), run_path=path, resume=True, progress=False)
    with pytest.raises(TypeError, match="TrainConfig"):
        train({"env_id": "Hopper-v5"})


class AlternatingEnd(gym.Env):
    """Even episodes terminate after 2 steps; odd ones run into a 3-step time limit (truncated)."""

    observation_space = gym.spaces.Box(-10, 10, (2,), np.float32)
    action_space = gym.spaces.Box(-1, 1, (1,), np.float32)

    def __init__(self, log):
        self.log, self.episode, self.t = log, -1, 0

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        self.episode += 1
        self.t = 0
        return np.zeros(2, np.float32), {}

    def step(self, action):
        self.t += 1
        terminated = self.episode % 2 == 0 and self.t == 2
        self.log.append(terminated)
        return np.full(2, self.t, np.float32), 1.0, terminated, False, {}


def test_only_terminated_is_stored_as_done_truncation_bootstraps(monkeypatch):
    flags, buffers = [], []
    monkeypatch.setattr(train_module, "make_env",
                        lambda env_id, seed=None: gym.wrappers.TimeLimit(AlternatingEnd(flags), 3))
    config = tiny(total_steps=40, eval_every=40, warmup_steps=10, learning_starts=5)
    train(config, progress=False, callback=lambda step, agent, buffer: buffers.append(buffer))
    buf = buffers[0]
    train_flags = flags[:40]  # evaluation steps on the second env come after
    np.testing.assert_array_equal(buf.terminated[:40], np.asarray(train_flags, np.float32))
    assert 0 < buf.terminated[:40].sum() < 40  # both kinds of episode end occurred


def test_best_actor_is_saved_and_reproduces_its_evaluation(tmp_path):
    from ddpg_lib import evaluate_episodes, make_env
    from ddpg_lib.run.policy import load_policy
    from ddpg_lib.run.run_files import RunFiles
    from ddpg_lib.run.seeding import SETUP_STREAM, episode_seed

    config = tiny(env_id="InvertedPendulum-v5", eval_every=60, eval_episodes=2)
    path = tmp_path / "run.json"
    run = train(config, run_path=path, progress=False)
    policy = load_policy(RunFiles(path).best_actor)
    k = int(np.flatnonzero(run.eval_means == run.best)[-1])  # the latest of the best evaluations
    assert policy.info["step"] == run.eval_steps[k] and policy.info["eval_mean"] == run.best
    env = make_env(config.env_id, seed=episode_seed(config.seed, SETUP_STREAM, 0))
    again = evaluate_episodes(policy, env, config.eval_episodes, seed=config.seed,
                              first_episode=k * config.eval_episodes).returns
    np.testing.assert_allclose(again, run.eval_returns[k])
    with pytest.raises(ValueError, match="exploration"):
        policy.act(np.zeros(4), explore=True)
    state = torch.load(RunFiles(path).best_actor, weights_only=True)
    next(iter(state["actor"].values())).view(-1)[0] = float("nan")
    torch.save(state, tmp_path / "nan_actor.pt")
    with pytest.raises(ValueError, match="nan_actor.pt: the saved actor holds NaN"):
        load_policy(tmp_path / "nan_actor.pt")


@pytest.mark.parametrize("where", ["update", "evaluate"])
def test_ctrl_c_in_the_middle_of_a_step_still_resumes_exactly(tmp_path, monkeypatch, where):
    """A real SIGINT arriving inside an update or an evaluation: the step is finished first."""
    import os
    import signal

    config = tiny(env_id="HopperBulletEnv-v0", algo="ddpg_per", beta_schedule="linear:0:1")
    reference = train(config, progress=False)
    # A shell may start this process with Ctrl-C ignored (nohup, background jobs): make it act.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    calls = {"n": 0}
    agent_module = importlib.import_module("ddpg_lib.core.agent")
    if where == "update":
        real = agent_module.DDPG.update

        def interrupted(self, batch):
            calls["n"] += 1
            if calls["n"] == 30:
                os.kill(os.getpid(), signal.SIGINT)
            return real(self, batch)

        monkeypatch.setattr(agent_module.DDPG, "update", interrupted)
    else:
        real = train_module.evaluate_episodes

        def interrupted(*args, **kwargs):
            os.kill(os.getpid(), signal.SIGINT)
            return real(*args, **kwargs)

        monkeypatch.setattr(train_module, "evaluate_episodes", interrupted)
    path = tmp_path / "run.json"
    with pytest.raises(KeyboardInterrupt):
        train(config, run_path=path, progress=False)
    monkeypatch.undo()
    assert path.with_suffix(".ckpt").exists()
    resumed = train(config, run_path=path, resume=True, progress=False)
    assert_same_run(reference, resumed)
    try:
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # train restored it
    finally:
        signal.signal(signal.SIGINT, previous)


def test_independent_rngs_give_the_agent_and_the_buffer_streams_of_their_own():
    """By default (every committed run) the agent's and the buffer's generators are the same stream:
    the buffer's first draws are the agent's first draws. With ``independent_rngs`` the buffer's
    first 1,000 draws appear nowhere among the agent's first 200,000, so neither reads the other's."""
    from ddpg_lib.run.seeding import generator_seeds

    agent, buffer = (np.random.default_rng(s) for s in generator_seeds(7, independent=False))
    assert agent.random(1_000).tolist() == buffer.random(1_000).tolist()
    agent, buffer = (np.random.default_rng(s) for s in generator_seeds(7, independent=True))
    assert np.intersect1d(agent.random(200_000), buffer.random(1_000)).size == 0
    again = [np.random.default_rng(s).random(3).tolist() for s in generator_seeds(7, independent=True)]
    assert again[1] == np.random.default_rng(generator_seeds(7, True)[1]).random(3).tolist()  # reproducible
    with pytest.raises(TypeError, match="independent_rngs must be True or False"):
        TrainConfig(independent_rngs="yes")
