"""The committed results a lesson shows: those of the simulator the lesson runs.

In Colab (Python 3.13, no PyBullet wheel) the lessons train on MuJoCo's ``InvertedPendulum-v5`` and
``Hopper-v5``; where PyBullet installs, on the report's PyBullet tasks. A lesson asks for an experiment
by its name and the task it trains on (:func:`committed_experiment`) and gets that experiment on the
same simulator (``table1`` or its twin ``table1_mujoco``), with one printed line that says which
simulator's runs it shows and where the other simulator's are. :func:`cell_runs` picks one cell's runs.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from ddpg_lib.experiments.cells import find_cell, group_runs
from ddpg_lib.experiments.grids import MUJOCO_SUFFIX, Experiment, get_experiment
from ddpg_lib.run.results import RunResult
from ddpg_lib.run.tasks import simulator_of, task_id

SIMULATOR_NAMES = {"pybullet": "PyBullet", "mujoco": "MuJoCo"}


def committed_experiment(name: str, env_id: str, runs: Sequence[RunResult], verbose: bool = True) -> Experiment:
    """Experiment ``name`` on the simulator that runs ``env_id`` (a lesson's live task), and a line
    saying so. Where that simulator has no committed run of it yet, the experiment on the other
    simulator, with a line that says its numbers are not what a run on ``env_id`` should do. Where
    neither has any, the experiment on ``env_id``'s simulator, with a line that says so."""
    base = get_experiment(name.removesuffix(MUJOCO_SUFFIX))
    twins = {"pybullet": base, "mujoco": get_experiment(base.name + MUJOCO_SUFFIX)}
    wanted = simulator_of(env_id)
    other = "mujoco" if wanted == "pybullet" else "pybullet"
    if not _has_runs(twins[wanted], runs) and not _has_runs(twins[other], runs):
        if verbose:
            print(no_runs_line(twins[wanted]))
        return twins[wanted]
    shown = twins[wanted] if _has_runs(twins[wanted], runs) else twins[other]
    if verbose:
        print(source_line(shown, twins[other if shown is twins[wanted] else wanted], wanted, runs))
    return shown


def no_runs_line(experiment: Experiment) -> str:
    """The line for an experiment that has no committed run on either simulator yet."""
    flag = " --simulator mujoco" if experiment.simulator == "mujoco" else ""
    return (f"No committed runs of {experiment.name.removesuffix(MUJOCO_SUFFIX)} on either simulator yet: "
            f"python -m ddpg_lib reproduce {experiment.name.removesuffix(MUJOCO_SUFFIX)}{flag} makes this "
            f"simulator's ({SIMULATOR_NAMES[experiment.simulator]}, {', '.join(experiment.envs)}).")


def source_line(shown: Experiment, elsewhere: Experiment, wanted: str, runs: Sequence[RunResult]) -> str:
    """One line naming the simulator and experiment whose committed runs are shown, and the other's."""
    count = sum(len(members) for _, members in group_runs(shown, runs))
    where = f"experiment {shown.name}, {count} committed runs (results/{shown.name}/)"
    if shown.simulator == wanted:
        return (f"Committed results shown: {SIMULATOR_NAMES[wanted]} ({', '.join(shown.envs)}), {where}; "
                f"{SIMULATOR_NAMES[elsewhere.simulator]}'s are experiment {elsewhere.name}.")
    return (f"No committed {SIMULATOR_NAMES[wanted]} runs of {elsewhere.name} yet (python -m ddpg_lib reproduce "
            f"{elsewhere.name.removesuffix(MUJOCO_SUFFIX)} --simulator {wanted}): showing "
            f"{SIMULATOR_NAMES[shown.simulator]}'s, {where}, a different simulator whose numbers are not what a "
            f"{SIMULATOR_NAMES[wanted]} run should do.")


def cell_runs(experiment: Experiment, runs: Sequence[RunResult], task: str, algo: str,
              **fields: Any) -> list[RunResult]:
    """The runs of ``experiment``'s cell on report task ``task`` (``pendulum`` / ``hopper``, on the
    experiment's simulator) with algorithm ``algo`` and, where given, these config ``fields``."""
    return find_cell(experiment, runs, task_id(task, experiment.simulator), algo, **fields)


def committed_experiment_if_run(name: str, env_id: str, runs: Sequence[RunResult]) -> Experiment | None:
    """Experiment ``name`` on the simulator that runs ``env_id``, with :func:`source_line`'s line, where
    that simulator has committed runs of it; otherwise None, with one line saying it has not been run
    there and where the other simulator's runs are. For a grid that only one simulator has run: the
    lesson then shows nothing of it rather than another simulator's numbers."""
    base = get_experiment(name.removesuffix(MUJOCO_SUFFIX))
    twins = {"pybullet": base, "mujoco": get_experiment(base.name + MUJOCO_SUFFIX)}
    wanted = simulator_of(env_id)
    other = "mujoco" if wanted == "pybullet" else "pybullet"
    if _has_runs(twins[wanted], runs):
        print(source_line(twins[wanted], twins[other], wanted, runs))
        return twins[wanted]
    flag = " --simulator mujoco" if wanted == "mujoco" else ""
    print(f"Experiment {twins[wanted].name} has not been run on {SIMULATOR_NAMES[wanted]} yet (python -m ddpg_lib "
          f"reproduce {base.name}{flag}); {SIMULATOR_NAMES[other]}'s runs of it, experiment {twins[other].name}, "
          "are not shown here.")
    return None


def _has_runs(experiment: Experiment, runs: Sequence[RunResult]) -> bool:
    return any(members for _, members in group_runs(experiment, runs))
