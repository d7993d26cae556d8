"""Running a grid: every config without a complete run file, resumably, in processes or on Ray.

A run whose complete file already exists is skipped, an interrupted one resumes from its checkpoint,
and a run locked by another live process (a concurrent ``reproduce`` on the same folder) is left to
it. :func:`reproduce` runs an experiment this way and then writes its tables and figures.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ddpg_lib.config import TrainConfig
from ddpg_lib.experiments.grids import EXPERIMENTS, experiment_configs, experiment_names
from ddpg_lib.experiments.naming import EXECUTION_FIELDS, run_id, run_path
from ddpg_lib.experiments.reporting import load_runs, write_outputs
from ddpg_lib.quick import QUICK_BUDGET, QUICK_RESULTS, QUICK_SEEDS, quick_mode
from ddpg_lib.ray_runner import RayOptions
from ddpg_lib.results import RunResult
from ddpg_lib.validation import choice


def is_done(config: TrainConfig, out_dir: str | os.PathLike) -> bool:
    """True if a complete run file with exactly this config exists."""
    path = run_path(config, out_dir)
    if not path.exists():
        return False
    try:
        run = RunResult.load(path)
    except (ValueError, KeyError, OSError):
        return False
    return run.status == "complete" and _computed(run.config) == _computed(config.to_dict())


def _computed(config: dict[str, Any]) -> dict[str, Any]:
    """A config with every field (those added since the file was written take their defaults, which
    reproduce what older code did) and without the fields that only set how a run is executed."""
    full = TrainConfig.from_dict(config).to_dict()
    return {k: v for k, v in full.items() if k not in EXECUTION_FIELDS}


def run_one(args: tuple[TrainConfig, str]) -> bool:
    """Train one run unless another process holds its lock or has finished it; True if this one trained it."""
    from ddpg_lib import train
    from ddpg_lib.locks import run_lock

    config, out_dir = args
    path = run_path(config, out_dir)
    with run_lock(path) as mine:
        if not mine or is_done(config, out_dir):  # another process has it, or finished it meanwhile
            return False
        train(config, run_path=path, resume=True, progress=False)
    return True


class GridIncomplete(RuntimeError):
    """Some runs of a grid failed after their retries; ``failed`` names them."""

    def __init__(self, failed: list[str]) -> None:
        super().__init__(f"{len(failed)} runs failed after their retries: {'; '.join(failed)}")
        self.failed = failed


def run_configs(configs: Sequence[TrainConfig], out_dir: str | os.PathLike, jobs: int | None = None,
                progress: bool = True, ray: RayOptions | None = None) -> list[Path]:
    """Run every config that has no complete file yet, ``jobs`` processes at a time (default: cores).

    Configs with the same run id are run once. With ``ray``, the runs become tasks on a Ray cluster
    instead (``ddpg_lib.ray_runner``); runs that fail after their retries raise
    :class:`GridIncomplete` once the others are done.
    Returns the run-file paths of all ``configs`` (existing and new), in order.
    """
    unique = list({run_id(c): c for c in configs}.values())
    todo = [c for c in unique if not is_done(c, out_dir)]
    if ray is not None:
        _run_on_ray(todo, out_dir, ray, progress)
    else:
        _run_in_processes(todo, out_dir, jobs, len(unique), progress)
    return [run_path(c, out_dir) for c in configs]


def _run_on_ray(todo: Sequence[TrainConfig], out_dir: str | os.PathLike, ray: RayOptions, progress: bool) -> None:
    """Run ``todo`` as Ray tasks; :class:`GridIncomplete` names those that failed after their retries."""
    from ddpg_lib.ray_runner import run_on_ray

    failed = run_on_ray(todo, [run_path(c, out_dir) for c in todo], ray, progress=progress) if todo else []
    if failed:
        raise GridIncomplete(failed)


def _run_in_processes(todo: Sequence[TrainConfig], out_dir: str | os.PathLike, jobs: int | None, total: int,
                      progress: bool) -> None:
    """Run ``todo`` in ``jobs`` spawned processes (in this one for a single job), with a progress bar
    over the ``total`` runs of the grid; say how many ran here and how many another process took."""
    from ddpg_lib.progress import progress_bar

    jobs = max(1, min(jobs or os.cpu_count() or 1, len(todo) or 1))
    bar = progress_bar(total=total, initial=total - len(todo), desc=f"runs ({jobs} in parallel)", unit="run",
                       disable=not progress)
    t0 = time.perf_counter()
    ran = []
    work = [(c, str(out_dir)) for c in todo]
    if jobs == 1:
        for item in work:
            ran.append(run_one(item))
            bar.update(1)
    elif work:
        with mp.get_context("spawn").Pool(jobs, maxtasksperchild=1) as pool:
            for mine in pool.imap_unordered(run_one, work):
                ran.append(mine)
                bar.update(1)
    bar.close()
    others = ran.count(False)
    if progress and todo:
        print(f"{ran.count(True)} runs in {(time.perf_counter() - t0) / 60:.1f} min"
              + (f"; {others} run or finished by another process" if others else ""))


def reproduce(name: str, seeds: Sequence[int] | None = None, total_steps: int | None = None,
              jobs: int | None = None, out_dir: str | os.PathLike | None = None,
              progress: bool = True, ray: RayOptions | None = None, simulator: str = "pybullet",
              env_id: str | None = None) -> list[Path]:
    """Run experiment ``name`` (or ``all``), skipping finished runs, then write its tables and figures
    and those of the experiments that share its runs (``runs_of``); returns the run-file paths.

    ``simulator="mujoco"`` runs the experiment's MuJoCo twin (``<name>_mujoco``: the same grid on
    ``InvertedPendulum-v5`` and ``Hopper-v5``); ``env_id`` keeps only the runs on that one of its tasks
    (e.g. more Hopper seeds). In quick mode (``DDPG_LIB_QUICK=1``) only the budget fields change
    (:data:`ddpg_lib.quick.QUICK_BUDGET`), with seed 0 alone, in ``results_quick/`` (see :mod:`ddpg_lib.quick`).
    """
    names = experiment_names(name, simulator)
    overrides: dict[str, Any] = {}
    if quick_mode():
        overrides = dict(QUICK_BUDGET)
        seeds = seeds if seeds is not None else list(QUICK_SEEDS)
        out_dir = out_dir if out_dir is not None else QUICK_RESULTS
    if total_steps is not None:
        overrides["total_steps"] = total_steps
    out_dir = out_dir if out_dir is not None else "results"
    configs = [c for n in names for c in experiment_configs(n, seeds, **overrides)]
    if env_id is not None:
        tasks = sorted({c.env_id for c in configs})
        choice("env_id", env_id, tasks)
        configs = [c for c in configs if c.env_id == env_id]
    sharing = [e.name for e in EXPERIMENTS.values() if e.runs_of in names and e.name not in names]
    try:
        paths = run_configs(configs, out_dir, jobs=jobs, progress=progress, ray=ray)
    finally:  # the tables show every finished run, also when some failed
        runs = load_runs(out_dir)
        for n in (*names, *sharing):
            write_outputs(n, out_dir, runs)
    return paths
