"""Run files into an experiment's cells: a results folder's trusted runs (:func:`load_runs`), the runs
of each cell of an experiment (:func:`group_runs`, :func:`find_cell`), and the Markdown table that every
report writes (:func:`markdown_table`). The reports (:mod:`~ddpg_lib.experiments.reporting`,
:mod:`~ddpg_lib.experiments.crosssim`) and the lessons read runs through here.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ddpg_lib.experiments.grids import Experiment
from ddpg_lib.experiments.naming import cell_key
from ddpg_lib.experiments.quick import quick_mode
from ddpg_lib.run.config import TrainConfig
from ddpg_lib.run.results import RunResult
from ddpg_lib.run.run_files import RUNS_FOLDER

Groups = list[tuple[TrainConfig, list[RunResult]]]


def load_runs(out_dir: str | os.PathLike) -> list[RunResult]:
    """Every complete run file of results folder ``out_dir``, in ``<out_dir>/runs/`` (the layout ``train``
    and ``reproduce`` write); none where it has no ``runs/``. Whatever cannot be trusted is skipped and
    named on stderr, one line each, while the others are loaded: a damaged or invalid file, one without
    its checksum, a folder or a dangling link named ``*.json``, a file that cannot be read. ``ValueError``
    for a folder that holds run files itself instead of in ``runs/``, saying what to pass or move."""
    runs = []
    folder = Path(out_dir, RUNS_FOLDER)
    if not folder.is_dir():
        _refuse_loose_run_files(Path(out_dir))
        return runs
    for path in sorted(folder.glob("*.json")):
        run = _load_or_name(path)
        if run is not None and run.status == "complete":
            runs.append(run)
    return runs


def _refuse_loose_run_files(out_dir: Path) -> None:
    """``ValueError`` if ``out_dir`` (a results folder without ``runs/``) holds ``*.json`` files itself:
    a folder of run files passed in place of the results folder above it, or files outside the layout."""
    if not any(out_dir.glob("*.json")):
        return
    fix = (f"pass the results folder above it ({out_dir.resolve().parent})" if out_dir.resolve().name == RUNS_FOLDER
           else f"move them into {out_dir / RUNS_FOLDER}")
    raise ValueError(f"{out_dir} holds run files itself, not in {RUNS_FOLDER}/: a results folder keeps them in "
                     f"<out>/{RUNS_FOLDER}/<run id>.json (as train and reproduce write them); {fix}")


def _load_or_name(path: Path) -> RunResult | None:
    """The run in ``path`` with its config completed (fields added since take their defaults), or None
    after naming on stderr why it was skipped; one odd entry must not stop a report of the others."""
    odd = _not_a_file(path)
    if odd is not None:
        print(f"skipping {path}: {odd}", file=sys.stderr)
        return None
    try:
        run = RunResult.load(path)
        run.config = TrainConfig.from_dict(run.config).to_dict()
    except ValueError as err:
        print(f"skipping {err}", file=sys.stderr)
        return None
    except OSError as err:
        print(f"skipping {path}: {err.strerror or err}", file=sys.stderr)
        return None
    return run


def _not_a_file(path: Path) -> str | None:
    """Why ``path`` is no file to read (a folder, a dangling link, a pipe, ...), or None for a regular file."""
    if path.is_file():
        return None
    if path.is_symlink() and not path.exists():
        return "a link to nothing (dangling symlink)"
    return "a folder, not a run file" if path.is_dir() else "not a regular file"


def group_runs(experiment: Experiment, runs: Sequence[RunResult]) -> Groups:
    """Runs of each cell (template config with seed 0) of ``experiment``, sorted by seed.

    A cell takes the runs of the experiment's own length where it has any (the same settings also
    run at other lengths in other experiments); in quick mode, whose runs are all shortened, those of
    any length otherwise. Where a cell's runs differ in length, the most common evaluation schedule
    is kept.
    """
    groups: Groups = []
    for template in experiment.configs(seeds=[0]):
        key = cell_key(template.to_dict())
        members = [r for r in runs if cell_key(r.config) == key]
        own_length = [r for r in members if r.config["total_steps"] == experiment.total_steps]
        if own_length or not quick_mode():
            members = own_length
        if members:
            schedules = [tuple(r.eval_steps) for r in members]
            common = max(set(schedules), key=schedules.count)
            members = sorted((r for r in members if tuple(r.eval_steps) == common), key=lambda r: r.seed)
        groups.append((template, members))
    return groups


def find_cell(experiment: Experiment, runs: Sequence[RunResult], env_id: str, algo: str,
              **fields: Any) -> list[RunResult]:
    """The runs of ``experiment``'s cell on ``env_id`` with ``algo`` and, where given, these config
    ``fields`` (the first such cell; empty where it has no runs)."""
    for template, members in group_runs(experiment, runs):
        if template.env_id == env_id and template.algo == algo and all(
                getattr(template, k) == v for k, v in fields.items()):
            return members
    return []


def markdown_table(rows: Sequence[dict[str, Any]]) -> str:
    """``rows`` as a Markdown table, its columns those of the first row; a ``|`` inside a header or a
    cell is escaped, so that it cannot split the column."""
    if not rows:
        return "(no complete runs)\n"
    cols = list(rows[0])

    def cell(value: Any) -> str:
        return str(value).replace("|", "\\|")

    lines = ["| " + " | ".join(map(cell, cols)) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    lines += ["| " + " | ".join(cell(r.get(c, "")) for c in cols) + " |" for r in rows]
    return "\n".join(lines) + "\n"
