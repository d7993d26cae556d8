"""The report's experiments as grids of configs, run resumably and in parallel.

``python -m ddpg_lib reproduce table1`` (or ``figure1``, ``figure2``, ``ablation``, ``alpha0``, ``td3repo``,
``td3repo_onebyone``, ``all``). Each run writes one file under ``<out>/runs/``, named after what sets
it apart (``run_id``); a run whose complete file already exists is skipped, an interrupted one
resumes from its checkpoint, and runs shared by several experiments (identical configs) are run once.

- :mod:`~ddpg_lib.experiments.grids`: the :class:`Experiment` dataclass, with its layout, and the registry;
- :mod:`~ddpg_lib.experiments.naming`: run ids, cell keys and labels, and the roles of config fields;
- :mod:`~ddpg_lib.experiments.running`: running a grid (processes or Ray) and :func:`reproduce`;
- :mod:`~ddpg_lib.experiments.reporting`: tables and figures from run files, and :func:`report`.
"""

from ddpg_lib.experiments.cells import Groups, group_runs, load_runs, markdown_table
from ddpg_lib.experiments.grids import (
    ALL,
    DEFAULT_SEEDS,
    EXPERIMENTS,
    FIGURE1_SCHEDULES,
    HOPPER,
    PENDULUM,
    REPORT_FIGURE1,
    REPORT_TABLE1,
    TD3_REPO,
    TD3_REPO_TRAINING,
    Experiment,
    experiment_configs,
    experiment_names,
    get_experiment,
)
from ddpg_lib.experiments.naming import (
    ALGO_LABELS,
    BUDGET_FIELDS,
    FIELD_ROLES,
    MAX_TAGS_LENGTH,
    cell_key,
    cell_label,
    fields_with,
    run_file_path,
    run_id,
    setting_label,
    short_env,
    variant_label,
)
from ddpg_lib.experiments.reporting import behaviour_counts, behaviour_rows, report, table_rows, write_outputs
from ddpg_lib.experiments.running import GridIncomplete, is_done, reproduce, run_configs, run_one

__all__ = [
    "ALGO_LABELS", "ALL", "BUDGET_FIELDS", "DEFAULT_SEEDS", "EXPERIMENTS", "FIELD_ROLES", "FIGURE1_SCHEDULES",
    "HOPPER", "MAX_TAGS_LENGTH", "PENDULUM", "REPORT_FIGURE1", "REPORT_TABLE1", "TD3_REPO", "TD3_REPO_TRAINING",
    "Experiment", "GridIncomplete", "Groups", "behaviour_counts", "behaviour_rows", "cell_key", "cell_label",
    "experiment_configs", "experiment_names", "fields_with", "get_experiment", "group_runs", "is_done",
    "load_runs", "markdown_table", "report", "reproduce", "run_configs", "run_file_path", "run_id", "run_one",
    "setting_label", "short_env", "table_rows", "variant_label", "write_outputs",
]
