"""The committed results a lesson shows: every experiment on both simulators, side by side.

A lesson trains on the simulator its kernel has (PyBullet's report tasks, or their MuJoCo twins
``InvertedPendulum-v5`` and ``Hopper-v5`` on Colab and any Python >= 3.12), but its evidence sections
show the committed runs of both: ``table1`` on PyBullet beside its twin ``table1_mujoco``, whichever
simulator is installed (the run files are plain JSON). :func:`both_simulators` gives the two twins of
an experiment and prints one line per simulator: how many of its runs are committed, or which are
missing and the command that makes them. :func:`cell_runs` picks one cell's runs of one twin.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from ddpg_lib.experiments.cells import find_cell, group_runs
from ddpg_lib.experiments.grids import EXPERIMENTS, MUJOCO_SUFFIX, Experiment, get_experiment
from ddpg_lib.experiments.naming import cell_key, run_id
from ddpg_lib.run.results import RunResult
from ddpg_lib.run.tasks import task_id

SIMULATOR_NAMES = {"pybullet": "PyBullet", "mujoco": "MuJoCo"}


def twins(name: str) -> dict[str, Experiment]:
    """Experiment ``name`` (either twin's name) on each simulator: ``{"pybullet": ..., "mujoco": ...}``."""
    base = get_experiment(name.removesuffix(MUJOCO_SUFFIX))
    return {"pybullet": base, "mujoco": get_experiment(base.name + MUJOCO_SUFFIX)}


def both_simulators(name: str, runs: Sequence[RunResult], seeds: Sequence[int] = (0, 1, 2)) -> dict[str, Experiment]:
    """The twins of experiment ``name``, after printing for each simulator what of its grid (``seeds``)
    is committed in ``runs``: all of it, or which runs are missing and how to make them."""
    pair = twins(name)
    for experiment in pair.values():
        print(committed_line(experiment, runs, seeds))
    return pair


def missing_runs(experiment: Experiment, runs: Sequence[RunResult], seeds: Sequence[int] = (0, 1, 2)) -> list[str]:
    """The run ids of ``experiment``'s grid over ``seeds`` that have no run in ``runs``."""
    present = {(cell_key(template.to_dict()), run.seed) for template, members in group_runs(experiment, runs)
               for run in members}
    return [run_id(c) for c in experiment.configs(seeds=seeds) if (cell_key(c.to_dict()), c.seed) not in present]


def committed_line(experiment: Experiment, runs: Sequence[RunResult], seeds: Sequence[int] = (0, 1, 2)) -> str:
    """One line: ``experiment``'s simulator, and its runs over ``seeds``: all committed, or the missing
    ones (up to three named) with the command that makes them (it skips finished runs)."""
    simulator = SIMULATOR_NAMES[experiment.simulator]
    total = len(experiment.configs(seeds=seeds))
    missing = missing_runs(experiment, runs, seeds)
    if not missing:
        return f"{simulator}: experiment {experiment.name}, all {total} runs committed (results/{experiment.name}/)."
    named = ", ".join(missing[:3]) + (f" and {len(missing) - 3} more" if len(missing) > 3 else "")
    base = experiment.name.removesuffix(MUJOCO_SUFFIX)
    twinned = base != experiment.name and base in EXPERIMENTS  # else a grid of MuJoCo's alone, named as it is
    command = f"{base} --simulator mujoco" if twinned else experiment.name
    return (f"{simulator}: experiment {experiment.name}, {len(missing)} of its {total} runs not committed yet "
            f"({named}); `python -m ddpg_lib reproduce {command}` makes them.")


def cell_runs(experiment: Experiment, runs: Sequence[RunResult], task: str, algo: str,
              **fields: Any) -> list[RunResult]:
    """The runs of ``experiment``'s cell on report task ``task`` (``pendulum`` / ``hopper``, on the
    experiment's simulator) with algorithm ``algo`` and, where given, these config ``fields``."""
    return find_cell(experiment, runs, task_id(task, experiment.simulator), algo, **fields)
