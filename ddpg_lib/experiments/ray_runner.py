"""Running an experiment grid on a Ray cluster (``reproduce NAME --ray [ADDRESS]``).

Each run is one Ray task with one CPU (or a share of a GPU). Workers need no shared filesystem:
a finished run comes back to the driver as its run file's content, and the driver writes it into
the results folder, as ``--jobs`` does. A task that fails or whose worker dies is retried up to
``retries`` times, then reported by run id while the other runs go on. With ``checkpoint_dir`` on
storage every worker sees, a retried run resumes from its last checkpoint; without it, it starts
again. Ctrl-C cancels what is still running and leaves every finished run file in place.

Ray is optional: ``pip install "ddpg-lib[ray]"``. Start a cluster with Ray's own commands
(``ray start --head`` on one machine, ``ray start --address HEAD:6379`` on the others) and pass its
address; without an address a local Ray instance is started on this machine.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ddpg_lib.run.config import TrainConfig
from ddpg_lib.run.results import RunResult
from ddpg_lib.run.run_files import RunFiles


@dataclass(frozen=True)
class RayOptions:
    """Where and how the runs go: ``address`` of a running cluster (None: start a local Ray),
    ``checkpoint_dir`` on storage all workers share (None: a retried run starts again), how many
    ``retries`` a run gets, and the GPU share of each run."""

    address: str | None = None
    checkpoint_dir: str | None = None
    retries: int = 2
    gpus_per_run: float = 0.0


def _import_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise ImportError('--ray needs Ray: pip install "ddpg-lib[ray]" (or pip install ray)') from None
    return ray


def train_task(config: dict[str, Any], checkpoint: str | None) -> dict[str, Any]:
    """What a worker runs: one training run, resumed from ``checkpoint`` where one exists there."""
    from ddpg_lib.run.training import train

    run = train(TrainConfig.from_dict(config), checkpoint_path=checkpoint, resume=checkpoint is not None,
                progress=False)
    return run.to_dict()


def run_on_ray(configs: Sequence[TrainConfig], paths: Sequence[Path], options: RayOptions = RayOptions(),
               progress: bool = True) -> list[str]:
    """Train ``configs`` as Ray tasks and write each finished run to its entry of ``paths``.

    Returns the ids of the runs that failed after their retries (empty when all finished).
    """
    from ddpg_lib.run.progress import progress_bar

    ray = _import_ray()
    started_here = not ray.is_initialized()
    if started_here:
        ray.init(address=options.address, include_dashboard=False, log_to_driver=False)
    task = ray.remote(num_cpus=1, num_gpus=options.gpus_per_run, max_retries=options.retries,
                      retry_exceptions=True)(train_task)
    pending = {}
    for config, path in zip(configs, paths):
        checkpoint = None
        if options.checkpoint_dir is not None:
            checkpoint = str(RunFiles(path).in_folder(options.checkpoint_dir).checkpoint)
        pending[task.remote(config.to_dict(), checkpoint)] = path
    failed: list[str] = []
    bar = progress_bar(total=len(pending), desc="runs on Ray", unit="run", disable=not progress)
    try:
        while pending:
            (ready,), _ = ray.wait(list(pending), num_returns=1)
            path = pending.pop(ready)
            try:
                RunResult.from_dict(ray.get(ready)).save(path)
            except ray.exceptions.RayError as err:
                failed.append(f"{path.stem}: {type(err).__name__}")
            bar.update(1)
    except KeyboardInterrupt:
        for ref in pending:
            ray.cancel(ref, force=True)
        raise
    finally:
        bar.close()
        if started_here:
            ray.shutdown()
    return failed
