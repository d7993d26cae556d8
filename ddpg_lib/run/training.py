"""The training loop: one environment step and one update per step, with the report's evaluations.

Introduced in ``notebooks/02_ddpg_pendulum``. Per step ``t`` (0-based):

1. act: uniformly at random while ``t < warmup_steps``, else ``mu(s) + noise``, clipped;
2. store ``(s, a, r, s', terminated)``; only ``terminated`` will mask the bootstrap (with ``n_step > 1``,
   the n-step transitions this step completes: :class:`~ddpg_lib.core.nstep.NStepWindow`);
3. after the warm-up, once the buffer holds ``learning_starts`` transitions: sample a batch (PER with
   ``beta = schedule(t)``), ``stats = agent.update(batch)``, ``update_priorities(indices, stats.td_errors)``;
4. every ``eval_every`` steps, and at the end: ``eval_episodes`` noiseless episodes on a separate env
   (returns, lengths, forward distances and reward parts are recorded).

``updates_during_warmup`` starts step 3 at ``learning_starts`` even during the warm-up, and
``eval_repeat_starts`` gives every evaluation the same episode starts (the ``td3-repo`` preset).

Checkpoints (every ``checkpoint_every`` steps and on Ctrl-C) hold the networks, optimisers, replay
buffer with priorities, every RNG state, the n-step window and the actions of the unfinished episode. Every episode's
reset is seeded, so a resumed run rebuilds the environment by replaying those actions and continues
exactly as if it had never stopped.
"""

from __future__ import annotations

import os
import tempfile
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ddpg_lib.core.agent import DDPG, UpdateStats
from ddpg_lib.core.algorithms import ALGORITHMS
from ddpg_lib.core.compiled import CompiledUpdate
from ddpg_lib.core.nstep import NStepWindow
from ddpg_lib.core.replay import Batch, ReplayBuffer
from ddpg_lib.core.schedules import parse_schedule
from ddpg_lib.run.checkpoint import check_training_state, load_checkpoint, save_checkpoint
from ddpg_lib.run.config import TrainConfig, computation_differences
from ddpg_lib.run.envs import env_dims, make_env
from ddpg_lib.run.evaluation import evaluate_episodes
from ddpg_lib.run.files import remove_orphaned_temporaries
from ddpg_lib.run.interrupts import DeferredInterrupt, interrupted_by
from ddpg_lib.run.policy import save_actor
from ddpg_lib.run.progress import progress_bar
from ddpg_lib.run.results import RunResult
from ddpg_lib.run.run_files import RunFiles, check_run_file, finished_run
from ddpg_lib.run.seeding import SETUP_STREAM, TRAIN_STREAM, episode_seed, generator_seeds

Callback = Callable[[int, DDPG, ReplayBuffer], None]


@dataclass
class IntervalStats:
    """Running sums over one logging interval (``log_every`` steps); :meth:`row` averages them."""

    updates: int = 0
    critic_loss: float = 0.0
    actor_loss: float = 0.0
    abs_td: float = 0.0
    q: float = 0.0
    returns: list[float] = field(default_factory=list)
    lengths: list[int] = field(default_factory=list)
    seconds: float = 0.0
    steps: int = 0

    def add_update(self, stats: UpdateStats) -> None:
        self.updates += 1
        self.critic_loss += stats.critic_loss
        self.actor_loss += stats.actor_loss
        self.q += stats.mean_q
        self.abs_td += float(np.abs(stats.td_errors).mean())

    def add_episode(self, episode_return: float, length: int) -> None:
        self.returns.append(episode_return)
        self.lengths.append(length)

    def row(self, step: int, beta: float) -> dict[str, float]:
        """One entry per :data:`~ddpg_lib.run.results.LOG_KEYS` (NaN where the interval had nothing)."""
        nan, n, rets = float("nan"), self.updates, np.asarray(self.returns)
        return {"step": step, "critic_loss": self.critic_loss / n if n else nan,
                "actor_loss": self.actor_loss / n if n else nan, "mean_abs_td": self.abs_td / n if n else nan,
                "mean_q": self.q / n if n else nan, "beta": beta,
                "steps_per_second": self.steps / self.seconds if self.seconds > 0 else nan,
                "episodes": len(rets),
                "episode_return_mean": float(rets.mean()) if rets.size else nan,
                "episode_return_min": float(rets.min()) if rets.size else nan,
                "episode_return_max": float(rets.max()) if rets.size else nan,
                "episode_length_mean": float(np.mean(self.lengths)) if rets.size else nan}


class TrainingLoop:
    """One run in progress: the agent, the buffer, both environments and where the run stands.

    :meth:`advance` is one step of the algorithm (act, store, learn, end the episode, log, evaluate);
    :meth:`to_checkpoint` and :meth:`from_checkpoint` save and restore everything that changes.

    ``update`` is the update :meth:`learn` calls: ``agent.update``, or with ``config.compile_update`` the
    same update with compiled gradient passes (:class:`~ddpg_lib.core.compiled.CompiledUpdate`).

    The networks are initialised from torch's CPU generator seeded with ``config.seed``, on a fork of
    it (``torch.random.fork_rng``), so the caller's RNG is left as it was. The loop runs with
    ``config.torch_threads`` torch threads from its creation until :meth:`close`, which gives back the
    thread count torch had before.
    """

    def __init__(self, config: TrainConfig, best_actor_path: str | os.PathLike | None = None) -> None:
        self.config = config
        # Both environments get one seeded reset at creation. Some tasks keep state from their first
        # reset for good (PyBullet's locomotion robots record their initial height), so a fixed first
        # reset makes every later episode depend on its own seed alone, in this process or a resumed one.
        self.env = make_env(config.env_id, seed=config.seed)
        self.eval_env = make_env(config.env_id, seed=episode_seed(config.seed, SETUP_STREAM, 0))
        obs_dim, act_dim = env_dims(self.env)
        agent_seed, buffer_seed = generator_seeds(config.seed, config.independent_rngs)
        with torch.random.fork_rng(devices=[]):  # the networks are initialised on the CPU, then moved
            torch.default_generator.manual_seed(config.seed)  # torch.manual_seed, for the CPU only
            self.agent = DDPG(obs_dim, act_dim, self.env.action_space.low, self.env.action_space.high,
                              config.agent_config(), seed=agent_seed)
        self.update: Callable[[Batch], UpdateStats] = (
            CompiledUpdate(self.agent) if config.compile_update else self.agent.update)
        # uniform for ddpg and ddpg_pal, PER's for ddpg_per, LAP's for ddpg_lap (ddpg_lib.core.algorithms)
        self.buffer = ALGORITHMS[config.algo].make_buffer(config, obs_dim, act_dim, buffer_seed)
        if config.n_step > 1 and self.buffer.discount is None:
            self.env.close()
            self.eval_env.close()
            raise ValueError(f"n_step={config.n_step} needs an n-step buffer: algo {config.algo!r} built one "
                             "without store_discount=True")
        self.window = NStepWindow(config.n_step, config.gamma)
        self.beta_at = parse_schedule(config.beta_schedule)
        self.best_actor_path = Path(best_actor_path) if best_actor_path is not None else None
        self._caller_threads = torch.get_num_threads()
        torch.set_num_threads(config.torch_threads)
        self.run = RunResult(config=config.to_dict())  # records the thread count of the run
        self.step = self.episode = self.episode_length = 0
        self.episode_return, self.episode_actions = 0.0, []
        self.interval = IntervalStats()
        self.obs, _ = self.env.reset(seed=episode_seed(config.seed, TRAIN_STREAM, 0))
        self.start_clock()

    @property
    def finished(self) -> bool:
        return self.step >= self.config.total_steps

    def start_clock(self) -> None:
        """(Re)start the timers; the run's ``wall_time`` so far is kept."""
        self.beta = self.beta_at(self.step, self.config.total_steps)
        self._started = time.perf_counter() - self.run.wall_time
        self._interval_started = time.perf_counter()

    # -- one step of the algorithm --------------------------------------------------------------------
    def advance(self) -> float | None:
        """Act, store, learn, then end the episode, log and evaluate where due. Returns the mean
        evaluation return when this step evaluated, else None."""
        action = self.act()
        next_obs, reward, terminated, truncated, _ = self.env.step(action)
        self.store(action, reward, next_obs, terminated, truncated)
        if self.learning_due():
            self.learn()
        self.step += 1
        self.interval.steps += 1
        if terminated or truncated:
            self.end_episode()
        else:
            self.obs = next_obs
        if self._due(self.config.log_every):
            self.log()
        return self.evaluate() if self._due(self.config.eval_every) else None

    def act(self) -> np.ndarray:
        """Uniformly random during the warm-up, mu(s) + noise (clipped) after it."""
        if self.step < self.config.warmup_steps:
            return self.agent.random_action()
        return self.agent.act(self.obs, explore=True)

    def store(self, action: np.ndarray, reward: float, next_obs: np.ndarray, terminated: bool,
              truncated: bool) -> None:
        """Store (s, a, r, s', terminated), or the n-step transitions this step completes: a time-limit
        truncation is not terminal, so it still bootstraps."""
        for t in self.window.push(self.obs, action, reward, next_obs, terminated, truncated):
            discount = t.discount if self.window.n > 1 else None  # one-step buffers bootstrap with gamma
            self.buffer.add(t.obs, t.action, t.reward, t.next_obs, t.terminated, discount)
        self.episode_actions.append(action)
        self.episode_return += float(reward)
        self.episode_length += 1

    def learning_due(self) -> bool:
        cfg = self.config
        return (self.step >= cfg.warmup_steps or cfg.updates_during_warmup) and len(self.buffer) >= cfg.learning_starts

    def learn(self) -> None:
        """Sample a batch (PER with beta = schedule(t)), update the agent, store the new priorities."""
        self.beta = self.beta_at(self.step, self.config.total_steps)
        batch = self.buffer.sample(self.config.batch_size, beta=self.beta)
        stats = self.update(batch)
        self.buffer.update_priorities(batch.indices, stats.td_errors)
        self.interval.add_update(stats)

    def end_episode(self) -> None:
        self.interval.add_episode(self.episode_return, self.episode_length)
        self.episode += 1
        self.episode_return, self.episode_length, self.episode_actions = 0.0, 0, []
        self.agent.noise.reset()
        self.obs, _ = self.env.reset(seed=episode_seed(self.config.seed, TRAIN_STREAM, self.episode))

    def log(self) -> None:
        now = time.perf_counter()
        self.interval.seconds += now - self._interval_started
        for key, value in self.interval.row(self.step, self.beta).items():
            self.run.log[key].append(float(value))
        self.interval = IntervalStats()
        self._interval_started = now

    def evaluate(self) -> float:
        """``eval_episodes`` noiseless episodes; keeps the best actor; returns their mean return."""
        started, cfg = time.perf_counter(), self.config
        first = 0 if cfg.eval_repeat_starts else len(self.run.eval_steps) * cfg.eval_episodes
        result = evaluate_episodes(self.agent, self.eval_env, cfg.eval_episodes, seed=cfg.seed, first_episode=first)
        self.run.add_evaluation(self.step, result.returns, result.lengths, result.distances, result.reward_parts)
        mean = float(result.returns.mean())
        if self.best_actor_path is not None and mean >= self.run.best:
            with naming_target(self.best_actor_path):
                save_actor(self.agent, self.best_actor_path, env_id=cfg.env_id, step=self.step, eval_mean=mean)
        elapsed = time.perf_counter() - started
        self.run.eval_time += elapsed
        self._interval_started += elapsed  # evaluation time does not count towards steps/s
        return mean

    def _due(self, every: int) -> bool:
        return self.step % every == 0 or self.step == self.config.total_steps

    def checkpoint_due(self) -> bool:
        every = self.config.checkpoint_every
        return bool(every) and self.step % every == 0 and not self.finished

    # -- checkpoints and the end ----------------------------------------------------------------------
    def to_checkpoint(self) -> dict[str, Any]:
        """Everything that changes during a run, as plain values, arrays and state dicts."""
        self.run.wall_time = time.perf_counter() - self._started
        return {"config": self.config.to_dict(), "step": self.step, "episode": self.episode,
                "ep_return": self.episode_return, "ep_len": self.episode_length,
                "episode_actions": list(self.episode_actions), "obs": np.asarray(self.obs),
                "agent": self.agent.state_dict(), "buffer": self.buffer.state_dict(),
                "window": self.window.state_dict(),
                "run": self.run.to_dict(), "interval": asdict(self.interval)}

    @classmethod
    def from_checkpoint(cls, state: dict[str, Any], config: TrainConfig,
                        best_actor_path: str | os.PathLike | None = None,
                        where: str = "the checkpoint") -> TrainingLoop:
        """A loop that continues exactly where :meth:`to_checkpoint` left off (``config`` must match;
        ``where`` names the checkpoint in the error otherwise)."""
        differs = computation_differences(_checkpoint_config(state, where), config)
        if differs:
            raise ValueError(f"resume: {where} was made with a different config ({differs}); "
                             "use the same settings, or --overwrite to start afresh")
        loop = cls(config, best_actor_path)
        try:
            loop._restore(state)
        except (ValueError, KeyError, TypeError, RuntimeError) as err:  # torch: a shape mismatch is a RuntimeError
            loop.close()
            raise ValueError(f"resume: {where} holds a state no run of this config can reach ({err}); refusing "
                             "to resume from it: delete it, or train with --overwrite to start afresh") from None
        try:
            loop.obs = _replay_episode(loop.env, config.seed, loop.episode, loop.episode_actions, state["obs"])
        except BaseException:
            loop.close()  # the environments, and the caller's thread count
            raise
        loop.start_clock()
        return loop

    def _restore(self, state: dict[str, Any]) -> None:
        """Load a checkpoint's state, checked first (:func:`~ddpg_lib.run.checkpoint.check_training_state`)."""
        check_training_state(state, self.config, self.agent.obs_dim, self.agent.act_dim)
        self.agent.load_state_dict(state["agent"])
        self.buffer.load_state_dict(state["buffer"])
        self.window.load_state_dict(state["window"])
        self.run = RunResult.from_dict(state["run"])
        self.run.config = self.config.to_dict()  # the execution fields (checkpoint_every, ...) may have changed
        self.step, self.episode = state["step"], state["episode"]
        self.episode_return, self.episode_length = state["ep_return"], state["ep_len"]
        self.episode_actions = list(state["episode_actions"])
        self.interval = IntervalStats(**state["interval"])

    def finish(self) -> RunResult:
        self.run.wall_time = time.perf_counter() - self._started
        self.run.status = "complete"
        return self.run

    def close(self) -> None:
        """Close both environments and give back the thread count torch had when the loop was made."""
        self.env.close()
        self.eval_env.close()
        torch.set_num_threads(self._caller_threads)


def train(config: TrainConfig, run_path: str | os.PathLike | None = None, resume: bool = False,
          progress: bool = True, checkpoint_path: str | os.PathLike | None = None,
          callback: Callback | None = None, overwrite: bool = False) -> RunResult:
    """Train one run and return its :class:`RunResult`.

    Args:
        config: the run's settings; the defaults are the report's protocol.
        run_path: where to write the run file at the end (a ``.json`` path). Checkpoints go beside it,
            and so does the actor of the best evaluation so far (:class:`~ddpg_lib.run.run_files.RunFiles`).
        resume: True to continue from the checkpoint if there is one (without one the run starts
            afresh); it may differ from this config in execution fields alone (``checkpoint_every``, ...:
            :func:`~ddpg_lib.run.config.computation_differences`), else it is refused.
        progress: show a tqdm progress bar (notebook-aware).
        checkpoint_path: where checkpoints go (default: beside ``run_path``; none if both are None).
        callback: called as ``callback(step, agent, buffer)`` after every environment step (``step``
            counts from 1), e.g. to look at the stored priorities during training.
        overwrite: train afresh even where a finished run file or a checkpoint exists. Without it,
            nothing is overwritten silently: a finished run with the same config is returned as it is
            (with ``resume``) or refused, and a checkpoint is resumed (``resume``) or refused.

    Ctrl-C (SIGINT, SIGTERM, or a ``KeyboardInterrupt`` from ``callback``) finishes the current step,
    writes a checkpoint if there is a place for it, and raises ``KeyboardInterrupt`` whose ``signum``
    says which signal (:func:`~ddpg_lib.run.interrupts.interrupted_by`). A second signal stops at once, leaving the last
    checkpoint as it was. The folders of the run file and the checkpoint are checked to be writable
    before the run starts; a write that fails (a full disk, ``ulimit -f``) names the file it was writing.
    """
    files, ckpt = _run_files(config, run_path, resume, checkpoint_path)
    if not overwrite:
        finished = _finished_run_or_refusal(config, files, ckpt, resume)
        if finished is not None:
            return finished
    _prepare_folders(files, ckpt)
    loop = _start_loop(config, files, ckpt, resume)
    _run_loop(loop, ckpt, progress, callback)
    run = loop.finish()
    _save_run(run, files, ckpt)
    return run


def _prepare_folders(files: RunFiles | None, ckpt: Path | None) -> None:
    """Before the run, not after it: the folders of the run file and the checkpoint are writable, and what
    a writer killed mid-write left beside the run's files is removed."""
    written = ([files.run_file, files.best_actor] if files is not None else []) + [ckpt]
    for path in (p for p in written if p is not None):
        remove_orphaned_temporaries(path)
    for folder in {path.parent for path in (files.run_file if files is not None else None, ckpt) if path is not None}:
        check_writable(folder)


def _start_loop(config: TrainConfig, files: RunFiles | None, ckpt: Path | None, resume: bool) -> TrainingLoop:
    """The loop of a new run, or (``resume``, with a checkpoint at ``ckpt``) of the run it continues."""
    best_actor = files.best_actor if files is not None else None
    if resume and ckpt is not None and ckpt.exists():
        return TrainingLoop.from_checkpoint(load_checkpoint(ckpt), config, best_actor,
                                            where=f"the checkpoint at {ckpt}")
    return TrainingLoop(config, best_actor)


def _save_run(run: RunResult, files: RunFiles | None, ckpt: Path | None) -> None:
    """Write the finished run's file (where it has one), then remove its checkpoint."""
    if files is not None:
        with naming_target(files.run_file):
            run.save(files.run_file)
    if ckpt is not None and ckpt.exists():
        ckpt.unlink()


def _run_loop(loop: TrainingLoop, ckpt: Path | None, progress: bool, callback: Callback | None) -> None:
    """Advance ``loop`` to the end with a progress bar, the callback, checkpoints and deferred Ctrl-C."""
    cfg = loop.config
    bar = progress_bar(total=cfg.total_steps, initial=loop.step, desc=f"{cfg.env_id} {cfg.algo} seed {cfg.seed}",
                       unit="step", disable=not progress, mininterval=0.5, smoothing=0.05)
    try:
        with DeferredInterrupt() as stop:
            while not loop.finished:
                evaluation = loop.advance()
                if evaluation is not None:
                    bar.set_postfix(eval=f"{evaluation:.1f}", best=f"{loop.run.best:.1f}", refresh=False)
                bar.update(1)
                if callback is not None:
                    try:
                        callback(loop.step, loop.agent, loop.buffer)
                    except KeyboardInterrupt:
                        stop.requested = True
                if ckpt is not None and (loop.checkpoint_due() or stop.requested):
                    with naming_target(ckpt):
                        save_checkpoint(loop.to_checkpoint(), ckpt)
                if stop.requested:
                    raise interrupted_by(stop.signum)
    finally:
        loop.close()
        bar.close()


def check_writable(folder: str | os.PathLike) -> None:
    """Create ``folder`` if needed and write (then remove) an empty file in it; ``OSError`` naming the
    folder if that fails, so that a run learns it cannot be saved before it starts, not after it ends."""
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as err:
        raise OSError(err.errno, f"cannot write in the output folder ({err.strerror or err})", str(folder)) from None


@contextmanager
def naming_target(path: str | os.PathLike) -> Iterator[None]:
    """Re-raise an ``OSError`` of the block (a full disk, a file size limit) naming ``path``, the file being
    written, rather than its temporary file or nothing."""
    try:
        yield
    except OSError as err:
        if err.filename == str(path):
            raise
        raise OSError(err.errno, f"cannot write {Path(path).name} ({err.strerror or err})", str(path)) from None


def _checkpoint_config(state: Any, where: str) -> TrainConfig:
    """The config a checkpoint was made with, or ``ValueError`` naming ``where`` if it holds none."""
    try:
        return TrainConfig.from_dict(state["config"])
    except (KeyError, TypeError, ValueError) as err:
        raise ValueError(f"resume: {where} holds no valid config ({type(err).__name__}: {err}); delete it, "
                         "or train with --overwrite to start afresh") from None


def _run_files(config: TrainConfig, run_path: str | os.PathLike | None, resume: bool,
               checkpoint_path: str | os.PathLike | None) -> tuple[RunFiles | None, Path | None]:
    """Check the arguments of :func:`train`; the run's files (None without ``run_path``) and where its
    checkpoints go (``checkpoint_path``, else beside the run file; None: no checkpoints)."""
    if not isinstance(config, TrainConfig):
        raise TypeError(f"config must be a TrainConfig, got {type(config).__name__}")
    if not isinstance(resume, bool):
        raise TypeError(f"resume must be True or False, got {resume!r}; name a checkpoint file with "
                        "checkpoint_path=")
    files = RunFiles(check_run_file(run_path, "run_path")) if run_path is not None else None
    if checkpoint_path is not None:
        return files, Path(checkpoint_path)
    return files, files.checkpoint if files is not None else None


def _finished_run_or_refusal(config: TrainConfig, files: RunFiles | None, ckpt: Path | None,
                             resume: bool) -> RunResult | None:
    """What :func:`train` without ``overwrite`` finds: with ``resume``, the finished run file if it computed
    this config (returned as it is); without, ``FileExistsError`` for a finished run file or a checkpoint.
    None where there is nothing in the way of training."""
    finished = _existing_finished_run(config, files, resume)
    if finished is None and not resume and ckpt is not None and ckpt.exists():
        raise FileExistsError(f"a checkpoint of an unfinished run exists at {ckpt}: resume=True "
                              "(--resume) continues it, overwrite=True (--overwrite) starts afresh")
    return finished


def _existing_finished_run(config: TrainConfig, files: RunFiles | None, resume: bool) -> RunResult | None:
    """With ``resume``, :func:`finished_run`; without, refuse to overwrite a finished run. None where there is
    no finished run file."""
    if files is None:
        return None
    existing = finished_run(config, files.run_file, check_config=resume)
    if existing is not None and not resume:
        raise FileExistsError(f"{files.run_file} holds a finished run; overwrite=True (--overwrite) trains it again")
    return existing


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
