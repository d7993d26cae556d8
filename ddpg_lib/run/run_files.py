"""Where the files of one run live: the one place their names are made.

A run is known by its run file, ``<run>.json``; everything else it writes lies beside it:

* ``<run>.json``: the run file (:mod:`ddpg_lib.run.results`), written when the run ends;
* ``<run>.ckpt``: its checkpoint while it trains (:mod:`ddpg_lib.run.checkpoint`; git-ignored);
* ``<run>.lock``: the lock of the process training it (:mod:`ddpg_lib.experiments.locks`);
* ``<run>.best_actor.pt``: the actor of its best evaluation so far (:mod:`ddpg_lib.run.policy`).

A results folder keeps its run files in ``<out>/runs/`` (:meth:`RunFiles.in_results`): ``reproduce``
and ``train`` write them there, and ``report`` reads them from there.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from ddpg_lib.run.config import TrainConfig, computation_differences
from ddpg_lib.run.results import RunResult

RUNS_FOLDER = "runs"
"""The folder of a results folder that holds its run files."""


@dataclass(frozen=True)
class RunFiles:
    """The files of the run whose run file is ``run_file`` (a path ending in ``.json``)."""

    run_file: Path

    def __post_init__(self) -> None:
        object.__setattr__(self, "run_file", check_run_file(self.run_file))

    @classmethod
    def in_results(cls, out_dir: str | os.PathLike, run_id: str) -> RunFiles:
        """The files of run ``run_id`` in results folder ``out_dir``: ``<out_dir>/runs/<run_id>.json``."""
        if not isinstance(run_id, str) or not run_id or Path(run_id).name != run_id:
            raise ValueError(f"run_id must be a non-empty file name without a folder, got {run_id!r}")
        return cls(Path(out_dir) / RUNS_FOLDER / f"{run_id}.json")

    def in_folder(self, folder: str | os.PathLike) -> RunFiles:
        """The same run's files in ``folder`` (the Ray runner keeps checkpoints in a shared one)."""
        return RunFiles(Path(folder) / self.run_file.name)

    @property
    def run_id(self) -> str:
        """The run file's name without ``.json``."""
        return self.run_file.stem

    @property
    def checkpoint(self) -> Path:
        """``<run>.ckpt``: the checkpoint of the unfinished run."""
        return self.run_file.with_suffix(".ckpt")

    @property
    def lock(self) -> Path:
        """``<run>.lock``: held by the process training the run."""
        return self.run_file.with_suffix(".lock")

    @property
    def best_actor(self) -> Path:
        """``<run>.best_actor.pt``: the actor of the run's best evaluation so far."""
        return self.run_file.with_name(f"{self.run_id}.best_actor.pt")


def check_run_file(path: str | os.PathLike, name: str = "run_file") -> Path:
    """``path`` as a ``Path`` if it names a ``.json`` file; else ``TypeError`` or ``ValueError`` naming
    the argument ``name``."""
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"{name} must be a path, got {type(path).__name__}")
    checked = Path(path)
    if checked.suffix != ".json" or checked.name == ".json":
        raise ValueError(f"{name} must name a .json file (the run's checkpoint, lock and best actor are "
                         f"named after it), got {str(path)!r}")
    return checked


def finished_run(config: TrainConfig, run_path: str | os.PathLike, check_config: bool = True) -> RunResult | None:
    """The finished run in the run file at ``run_path``, None where there is none. With ``check_config``
    it must have computed ``config`` (:func:`~ddpg_lib.run.config.computation_differences`), else
    ``ValueError``: what ``train`` with ``resume`` returns instead of training, and what ``reproduce`` skips."""
    path = Path(run_path)
    if not path.exists() or (existing := RunResult.load(path)).status != "complete":
        return None
    differs = computation_differences(TrainConfig.from_dict(existing.config), config) if check_config else ""
    if differs:
        raise ValueError(f"resume: {path} holds a finished run with another config ({differs}); "
                         "--overwrite replaces it")
    return existing
