"""The training loop: one environment step and one update per step, with the report's evaluations.

Introduced in ``notebooks/02_ddpg_pendulum``. Per step ``t`` (0-based):

1. act: uniformly at random while ``t < warmup_steps``, else ``mu(s) + noise``, clipped;
2. store ``(s, a, r, s', terminated)``; only ``terminated`` will mask the bootstrap;
3. after the warm-up, once the buffer holds ``learning_starts`` transitions: sample a batch (PER with
   ``beta = schedule(t)``), ``delta = agent.update(batch)``, ``update_priorities(indices, delta)``;
4. every ``eval_every`` steps, and at the end: ``eval_episodes`` noiseless episodes on a separate env
   (returns, lengths, forward distances and reward parts are recorded).

``updates_during_warmup`` starts step 3 at ``learning_starts`` even during the warm-up, and
``eval_repeat_starts`` gives every evaluation the same episode starts (the ``td3-repo`` preset).

Checkpoints (every ``checkpoint_every`` steps and on Ctrl-C) hold the networks, optimisers, replay
buffer with priorities, every RNG state and the actions of the unfinished episode. Every episode's
reset is seeded, so a resumed run rebuilds the environment by replaying those actions and continues
exactly as if it had never stopped.
"""

from __future__ import annotations

import os
import signal
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ddpg_lib.agent import DDPG
from ddpg_lib.checkpoint import load_checkpoint, save_checkpoint
from ddpg_lib.config import TrainConfig
from ddpg_lib.envs import env_dims, make_env
from ddpg_lib.evaluate import SETUP_STREAM, TRAIN_STREAM, episode_seed, evaluate_episodes
from ddpg_lib.policy import actor_path_for, save_actor
from ddpg_lib.progress import progress_bar
from ddpg_lib.replay import PrioritizedReplayBuffer, ReplayBuffer
from ddpg_lib.results import LOG_KEYS, RunResult
from ddpg_lib.schedules import parse_schedule


def checkpoint_path_for(run_path: str | os.PathLike) -> Path:
    """Checkpoints live beside their run file: ``run.json`` -> ``run.ckpt`` (git-ignored)."""
    return Path(run_path).with_suffix(".ckpt")


class _Interval:
    """Running sums over one logging interval."""

    def __init__(self) -> None:
        self.updates = 0
        self.critic_loss = self.actor_loss = self.abs_td = self.q = 0.0
        self.returns: list[float] = []
        self.lengths: list[int] = []
        self.seconds = 0.0
        self.steps = 0

    def flush(self, step: int, beta: float, log: dict[str, list[float]]) -> None:
        n = max(self.updates, 1)
        nan = float("nan")
        rets = np.asarray(self.returns)
        row = {"step": step, "critic_loss": self.critic_loss / n if self.updates else nan,
               "actor_loss": self.actor_loss / n if self.updates else nan,
               "mean_abs_td": self.abs_td / n if self.updates else nan,
               "mean_q": self.q / n if self.updates else nan, "beta": beta,
               "steps_per_second": self.steps / self.seconds if self.seconds > 0 else nan,
               "episodes": len(rets),
               "episode_return_mean": float(rets.mean()) if rets.size else nan,
               "episode_return_min": float(rets.min()) if rets.size else nan,
               "episode_return_max": float(rets.max()) if rets.size else nan,
               "episode_length_mean": float(np.mean(self.lengths)) if rets.size else nan}
        for key in LOG_KEYS:
            log[key].append(float(row[key]))
        self.__init__()


def make_buffer(config: TrainConfig, obs_dim: int, act_dim: int) -> ReplayBuffer:
    if config.algo == "ddpg_per":
        return PrioritizedReplayBuffer(config.buffer_size, obs_dim, act_dim, alpha=config.alpha,
                                       eps=config.eps, seed=config.seed, skip_newest=config.per_skip_newest)
    return ReplayBuffer(config.buffer_size, obs_dim, act_dim, seed=config.seed)


def train(config: TrainConfig, run_path: str | os.PathLike | None = None,
          resume: bool | str | os.PathLike = False, progress: bool = True,
          checkpoint_path: str | os.PathLike | None = None,
          callback: Callable[[int, DDPG, ReplayBuffer], None] | None = None,
          overwrite: bool = False) -> RunResult:
    """Train one run and return its :class:`RunResult`.

    Args:
        config: the run's settings; the defaults are the report's protocol.
        run_path: where to write the run file at the end (JSON). Checkpoints go beside it, and so
            does the actor of the best evaluation so far (``<run>.best_actor.pt``).
        resume: ``True`` to continue from the checkpoint beside ``run_path`` (or ``checkpoint_path``)
            if there is one, or a checkpoint's path. Without a checkpoint the run starts afresh.
        progress: show a tqdm progress bar (notebook-aware).
        checkpoint_path: where checkpoints go (default: beside ``run_path``; none if both are None).
        callback: called as ``callback(step, agent, buffer)`` after every environment step (``step``
            counts from 1), e.g. to look at the stored priorities during training.
        overwrite: train afresh even where a finished run file or a checkpoint exists. Without it,
            nothing is overwritten silently: a finished run with the same config is returned as it is
            (with ``resume``) or refused, and a checkpoint is resumed (``resume``) or refused.

    Ctrl-C (SIGINT, SIGTERM, or a ``KeyboardInterrupt`` from ``callback``) finishes the current step,
    writes a checkpoint if there is a place for it, and raises ``KeyboardInterrupt``. A second signal
    stops at once, leaving the last checkpoint as it was.
    """
    if not isinstance(config, TrainConfig):
        raise TypeError(f"config must be a TrainConfig, got {type(config).__name__}")
    if checkpoint_path is None and run_path is not None:
        checkpoint_path = checkpoint_path_for(run_path)
    if resume not in (False, True):
        checkpoint_path = Path(resume)  # type: ignore[arg-type]
        if not checkpoint_path.exists():
            raise FileNotFoundError(f"resume: no checkpoint at {checkpoint_path}")
    if not overwrite:
        finished = _existing_finished_run(config, run_path, resume)
        if finished is not None:
            return finished
        if not resume and checkpoint_path is not None and Path(checkpoint_path).exists():
            raise FileExistsError(f"a checkpoint of an unfinished run exists at {checkpoint_path}: resume=True "
                                  "(--resume) continues it, overwrite=True (--overwrite) starts afresh")
    torch.set_num_threads(config.torch_threads)
    torch.manual_seed(config.seed)

    # Both environments get one seeded reset at creation. Some tasks keep state from their first
    # reset for good (PyBullet's locomotion robots record their initial height), so a fixed first
    # reset makes every later episode depend on its own seed alone, in this process or a resumed one.
    env = make_env(config.env_id, seed=config.seed)
    eval_env = make_env(config.env_id, seed=episode_seed(config.seed, SETUP_STREAM, 0))
    obs_dim, act_dim = env_dims(env)
    agent = DDPG(obs_dim, act_dim, env.action_space.low, env.action_space.high, config)
    buffer = make_buffer(config, obs_dim, act_dim)
    beta_at = parse_schedule(config.beta_schedule)
    run = RunResult(config=config.to_dict())

    step, episode, episode_actions = 0, 0, []
    ep_return, ep_len = 0.0, 0
    interval = _Interval()
    obs, _ = env.reset(seed=episode_seed(config.seed, TRAIN_STREAM, episode))
    ckpt = Path(checkpoint_path) if checkpoint_path is not None else None
    if resume and ckpt is not None and ckpt.exists():
        state = load_checkpoint(ckpt, map_location=agent.device)
        differs = config_differences(TrainConfig.from_dict(state["config"]), config)
        if differs:
            raise ValueError(f"resume: the checkpoint at {ckpt} was made with a different config ({differs}); "
                             "use the same settings, or --overwrite to start afresh")
        agent.load_state_dict(state["agent"])
        buffer.load_state_dict(state["buffer"])
        run = RunResult.from_dict(state["run"])
        step, episode = state["step"], state["episode"]
        ep_return, ep_len, episode_actions = state["ep_return"], state["ep_len"], state["episode_actions"]
        interval.__dict__.update(state["interval"])
        obs = _replay_episode(env, config.seed, episode, episode_actions, state["obs"])

    def write_checkpoint() -> None:
        if ckpt is None:
            return
        state = {"config": config.to_dict(), "step": step, "episode": episode,
                 "ep_return": ep_return, "ep_len": ep_len, "episode_actions": list(episode_actions),
                 "obs": np.asarray(obs), "agent": agent.state_dict(), "buffer": buffer.state_dict(),
                 "run": run.to_dict(), "interval": dict(interval.__dict__)}
        save_checkpoint(state, ckpt)

    best_actor = actor_path_for(run_path) if run_path is not None else None
    bar = _progress_bar(config, step, progress)
    t_start = time.perf_counter() - run.wall_time
    t_interval = time.perf_counter()
    beta = beta_at(step, config.total_steps)
    stop = _DeferredInterrupt()
    try:
        with stop:
            while step < config.total_steps:
                # 1. act
                action = agent.random_action() if step < config.warmup_steps else agent.act(obs, explore=True)
                next_obs, reward, terminated, truncated, _ = env.step(action)
                # 2. store: a time-limit truncation is not terminal, so it still bootstraps
                buffer.add(obs, action, reward, next_obs, terminated)
                episode_actions.append(action)
                ep_return += float(reward)
                ep_len += 1
                # 3. learn
                if (step >= config.warmup_steps or config.updates_during_warmup) and \
                        len(buffer) >= config.learning_starts:
                    beta = beta_at(step, config.total_steps)
                    batch = buffer.sample(config.batch_size, beta=beta)
                    td_error = agent.update(batch)
                    buffer.update_priorities(batch.indices, td_error)
                    interval.updates += 1
                    critic_loss, actor_loss, q = agent.last_losses
                    interval.critic_loss += critic_loss.item()
                    interval.actor_loss += actor_loss.item()
                    interval.q += q.mean().item()
                    interval.abs_td += float(np.abs(td_error).mean())
                step += 1
                interval.steps += 1
                if terminated or truncated:
                    interval.returns.append(ep_return)
                    interval.lengths.append(ep_len)
                    episode += 1
                    ep_return, ep_len, episode_actions = 0.0, 0, []
                    agent.noise.reset()
                    obs, _ = env.reset(seed=episode_seed(config.seed, TRAIN_STREAM, episode))
                else:
                    obs = next_obs
                if step % config.log_every == 0 or step == config.total_steps:
                    now = time.perf_counter()
                    interval.seconds += now - t_interval
                    interval.flush(step, beta, run.log)
                    t_interval = now
                # 4. evaluate
                if step % config.eval_every == 0 or step == config.total_steps:
                    t_eval = time.perf_counter()
                    first = 0 if config.eval_repeat_starts else len(run.eval_steps) * config.eval_episodes
                    result = evaluate_episodes(agent, eval_env, config.eval_episodes, seed=config.seed,
                                               first_episode=first)
                    returns = result.returns
                    run.add_evaluation(step, returns, result.lengths, result.distances, result.reward_parts)
                    if best_actor is not None and returns.mean() >= run.best:
                        save_actor(agent, best_actor, env_id=config.env_id, step=step, eval_mean=float(returns.mean()))
                    elapsed = time.perf_counter() - t_eval
                    run.eval_time += elapsed
                    t_interval += elapsed  # evaluation time does not count towards steps/s
                    bar.set_postfix(eval=f"{returns.mean():.1f}", best=f"{run.best:.1f}", refresh=False)
                bar.update(1)
                if callback is not None:
                    try:
                        callback(step, agent, buffer)
                    except KeyboardInterrupt:
                        stop.requested = True
                due = config.checkpoint_every and step % config.checkpoint_every == 0
                if (due and step < config.total_steps) or stop.requested:
                    run.wall_time = time.perf_counter() - t_start
                    write_checkpoint()
                if stop.requested:
                    raise KeyboardInterrupt
    finally:
        env.close()
        eval_env.close()
        bar.close()
    run.wall_time = time.perf_counter() - t_start
    run.status = "complete"
    if run_path is not None:
        run.save(run_path)
    if ckpt is not None and ckpt.exists():
        ckpt.unlink()
    return run


def config_differences(old: TrainConfig, new: TrainConfig) -> str:
    """``field: old -> new`` for every field that differs, or an empty string."""
    return ", ".join(f"{f}: {getattr(old, f)!r} -> {getattr(new, f)!r}" for f in old.to_dict()
                     if getattr(old, f) != getattr(new, f))


def _existing_finished_run(config: TrainConfig, run_path: str | os.PathLike | None,
                           resume: bool | str | os.PathLike) -> RunResult | None:
    """With ``resume``, the finished run at ``run_path`` if it has this config; without, refuse to
    overwrite a finished run. None where there is no finished run file."""
    if run_path is None or not Path(run_path).exists():
        return None
    existing = RunResult.load(run_path)
    if existing.status != "complete":
        return None
    if not resume:
        raise FileExistsError(f"{run_path} holds a finished run; overwrite=True (--overwrite) trains it again")
    differs = config_differences(TrainConfig.from_dict(existing.config), config)
    if differs:
        raise ValueError(f"resume: {run_path} holds a finished run with another config ({differs}); "
                         "--overwrite replaces it")
    return existing


class _DeferredInterrupt:
    """Turns the first Ctrl-C into a request that the loop honours at the end of the current step,
    so that a checkpoint never captures half a step (a transition stored but not yet learned from,
    an evaluation half done)."""

    def __init__(self) -> None:
        self.requested = False
        self._previous: dict[int, Any] = {}

    def __enter__(self) -> _DeferredInterrupt:
        # Only in the main thread, and never for a signal the process chose to ignore (nohup).
        # SIGTERM (what Colab, Ray and cluster schedulers send) is handled like the first Ctrl-C.
        self._previous = {}
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                if signal.getsignal(sig) is not signal.SIG_IGN:
                    self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def _handle(self, signum: int, frame: Any) -> None:
        self.requested = True
        signal.signal(signum, self._previous[signum])  # a second one interrupts at once

    def __exit__(self, *exc: Any) -> None:
        for sig, previous in self._previous.items():
            signal.signal(sig, previous)


def _replay_episode(env: Any, seed: int, episode: int, actions: list[np.ndarray],
                    expected_obs: np.ndarray) -> np.ndarray:
    """Reset to the unfinished episode's seed and replay its actions; check we got back to ``obs``."""
    obs, _ = env.reset(seed=episode_seed(seed, TRAIN_STREAM, episode))
    for action in actions:
        obs, *_ = env.step(action)
    if not np.allclose(obs, expected_obs, rtol=1e-5, atol=1e-6):
        raise RuntimeError("resume: replaying the unfinished episode did not reproduce its state; "
                           "the environment is not deterministic")
    return obs


def _progress_bar(config: TrainConfig, initial: int, enabled: bool) -> Any:
    desc = f"{config.env_id} {config.algo} seed {config.seed}"
    return progress_bar(total=config.total_steps, initial=initial, desc=desc, unit="step", disable=not enabled,
                        mininterval=0.5, smoothing=0.05)
