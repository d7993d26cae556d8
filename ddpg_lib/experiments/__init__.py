"""The report's experiments as grids of configs, run resumably and in parallel.

``python -m ddpg_lib reproduce table1`` (or ``figure1``, ``figure2``, ``ablation``, ``alpha0``, ``td3repo``,
``td3repo_onebyone``, ``all``). Each run writes one file under ``<out>/runs/``, named after what sets
it apart (``run_id``); a run whose complete file already exists is skipped, an interrupted one
resumes from its checkpoint, and runs shared by several experiments (identical configs) are run once.

- :mod:`~ddpg_lib.experiments.grids`: the :class:`Experiment` dataclass, with its layout, and the registry;
- :mod:`~ddpg_lib.experiments.naming`: run ids, cell keys and labels, and the roles of config fields;
- :mod:`~ddpg_lib.experiments.running`: running a grid (processes or Ray) and :func:`reproduce`;
- :mod:`~ddpg_lib.experiments.reporting`: tables and figures from run files, and :func:`report`;
- :mod:`~ddpg_lib.experiments.statistics`: statistics across seeds.

This package exports what a user of the grids calls; everything else is imported from its module.
"""

from ddpg_lib.experiments.cells import load_runs, markdown_table
from ddpg_lib.experiments.grids import (
    EXPERIMENTS,
    FIGURE1_SCHEDULES,
    Experiment,
    experiment_configs,
    experiment_names,
    get_experiment,
)
from ddpg_lib.experiments.naming import run_file_path, run_id
from ddpg_lib.experiments.reporting import report, write_outputs
from ddpg_lib.experiments.running import GridIncomplete, reproduce, run_configs

__all__ = [
    "EXPERIMENTS", "FIGURE1_SCHEDULES", "Experiment", "GridIncomplete", "experiment_configs", "experiment_names",
    "get_experiment", "load_runs", "markdown_table", "report", "reproduce", "run_configs", "run_file_path",
    "run_id", "write_outputs",
]
