"""The report's experiments as grids of configs, run resumably and in parallel.

``python -m ddpg_lib reproduce table1`` (or ``figure1``, ``figure2``, ``ablation``, ``all``). Each run
writes one file under ``<out>/runs/``, named after what sets it apart (``run_id``); a run whose
complete file already exists is skipped, an interrupted one resumes from its checkpoint, and runs
shared by several experiments (identical configs) are run once.
"""

from __future__ import annotations

import dataclasses
import multiprocessing as mp
import os
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from ddpg_lib.config import TrainConfig
from ddpg_lib.results import RunResult

PENDULUM, HOPPER = "InvertedPendulumBulletEnv-v0", "HopperBulletEnv-v0"
DEFAULT_SEEDS = (0, 1, 2)
FIGURE1_SCHEDULES = ("constant:0", "linear:0:1", "linear:0.6:1", "linear:0:0.1")
# Fields that name a run in every case; any other field differing from its default becomes a tag.
_NAMED = ("env_id", "algo", "beta_schedule", "seed")


@dataclass(frozen=True)
class Experiment:
    name: str
    description: str
    envs: tuple[str, ...]
    algos: tuple[str, ...] = ("ddpg", "ddpg_per")
    schedules: tuple[str, ...] = ("constant:0",)
    variants: tuple[tuple[tuple[str, object], ...], ...] = ((),)  # extra field settings, one run each

    def configs(self, seeds: Iterable[int] = DEFAULT_SEEDS, **overrides: object) -> list[TrainConfig]:
        """Every config of the grid (env x algo x schedule x variant x seed), with ``overrides``."""
        out = []
        for env_id in self.envs:
            for algo in self.algos:
                schedules = self.schedules if algo == "ddpg_per" else ("constant:0",)
                for schedule in schedules:
                    for variant in self.variants:
                        for seed in seeds:
                            fields = dict(env_id=env_id, algo=algo, beta_schedule=schedule, seed=seed)
                            fields.update(dict(variant))
                            fields.update(overrides)
                            out.append(TrainConfig(**fields))  # type: ignore[arg-type]
        return out


EXPERIMENTS: dict[str, Experiment] = {e.name: e for e in [
    Experiment("table1", "Table 1: max average evaluation return, DDPG vs DDPG+PER (beta 0), 3 seeds",
               envs=(PENDULUM, HOPPER)),
    Experiment("figure2", "Figure 2: learning curves of DDPG vs DDPG+PER (beta 0) on both tasks",
               envs=(PENDULUM, HOPPER)),
    Experiment("figure1", "Figure 1: beta schedules for DDPG+PER on the pendulum, plus 0 -> 0.1",
               envs=(PENDULUM,), algos=("ddpg_per",), schedules=FIGURE1_SCHEDULES),
    Experiment("ablation", "What the report leaves unsaid, on Hopper: random warm-up and batch norm",
               envs=(HOPPER,),
               variants=((("warmup_steps", 0),), (), (("batch_norm", True),))),
]}
ALL = ("table1", "figure1")  # figure2 uses table1's runs; the ablation is run on request


def run_id(config: TrainConfig) -> str:
    """``<env>__<algo>[__beta-<schedule>][__<field>-<value>...]__seed<k>``, tags for non-defaults."""
    defaults = TrainConfig()
    parts = [config.env_id, config.algo]
    if config.algo == "ddpg_per":
        parts.append("beta-" + config.beta_schedule.replace(":", "_"))
    for f in dataclasses.fields(TrainConfig):
        value = getattr(config, f.name)
        if f.name not in _NAMED and value != getattr(defaults, f.name):
            parts.append(f"{f.name}-{value}")
    parts.append(f"seed{config.seed}")
    return "__".join(parts)


def run_path(config: TrainConfig, out_dir: str | os.PathLike) -> Path:
    return Path(out_dir) / "runs" / f"{run_id(config)}.json"


def is_done(config: TrainConfig, out_dir: str | os.PathLike) -> bool:
    """True if a complete run file with exactly this config exists."""
    path = run_path(config, out_dir)
    if not path.exists():
        return False
    try:
        run = RunResult.load(path)
    except (ValueError, KeyError, OSError):
        return False
    return run.status == "complete" and run.config == config.to_dict()


def _run_one(args: tuple[TrainConfig, str]) -> tuple[str, float]:
    config, out_dir = args
    path = run_path(config, out_dir)
    from ddpg_lib.train import train

    run = train(config, run_path=path, resume=True, progress=False)
    return str(path), run.wall_time


def run_configs(configs: Sequence[TrainConfig], out_dir: str | os.PathLike, jobs: int | None = None,
                progress: bool = True) -> list[Path]:
    """Run every config that has no complete file yet, ``jobs`` processes at a time (default: cores).

    Returns the run-file paths of all ``configs`` (existing and new), in order.
    """
    from tqdm.auto import tqdm

    unique = list({run_id(c): c for c in configs}.values())
    todo = [c for c in unique if not is_done(c, out_dir)]
    jobs = max(1, min(jobs or os.cpu_count() or 1, len(todo) or 1))
    bar = tqdm(total=len(unique), initial=len(unique) - len(todo), desc=f"runs ({jobs} in parallel)",
               unit="run", disable=not progress)
    t0 = time.perf_counter()
    if todo:
        work = [(c, str(out_dir)) for c in todo]
        if jobs == 1:
            for item in work:
                _run_one(item)
                bar.update(1)
        else:
            with mp.get_context("spawn").Pool(jobs, maxtasksperchild=1) as pool:
                for _ in pool.imap_unordered(_run_one, work):
                    bar.update(1)
    bar.close()
    if progress and todo:
        print(f"{len(todo)} runs in {(time.perf_counter() - t0) / 60:.1f} min")
    return [run_path(c, out_dir) for c in configs]


def experiment_configs(name: str, seeds: Iterable[int] | None = None, **overrides: object) -> list[TrainConfig]:
    if name not in EXPERIMENTS:
        raise ValueError(f"unknown experiment {name!r}; choose from {sorted(EXPERIMENTS)} or 'all'")
    return EXPERIMENTS[name].configs(DEFAULT_SEEDS if seeds is None else seeds, **overrides)
