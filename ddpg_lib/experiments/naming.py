"""Names of runs and of grid cells, and the one table of what each config field is to them.

A run file is named after what sets its run apart (:func:`run_id`), so that runs shared by several
experiments are found and run once; a grid cell gathers the runs that differ only in their seed or
budget (:func:`cell_key`) and is labelled from the fields its experiment varies (:func:`cell_label`).
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
from pathlib import Path
from typing import Any

from ddpg_lib.core.algorithms import ALGORITHMS
from ddpg_lib.experiments.grids import Experiment
from ddpg_lib.run.config import EXECUTION_FIELDS, PRESETS, TrainConfig, presets_of
from ddpg_lib.run.run_files import RunFiles

# What each TrainConfig field is to a run's name and to its grid cell. Every field not listed is a
# "setting": it changes what a run learns, is tagged in the run id where it differs from its default,
# and sets a cell apart.
FIELD_ROLES: dict[str, str] = {
    # named in every run id, by position; part of the cell
    "env_id": "grid", "algo": "grid", "beta_schedule": "grid",
    # named in every run id, by position; a replicate within the cell
    "seed": "seed",
    # how long a run is and how it is measured: tagged where not default; not part of the cell
    "total_steps": "budget", "eval_every": "budget", "eval_episodes": "budget", "log_every": "budget",
    # how a run is executed, not what it computes (ddpg_lib.run.config.EXECUTION_FIELDS): in neither the
    # run id nor the cell, and ignored where a finished run or a checkpoint is compared with a config
    **dict.fromkeys(EXECUTION_FIELDS, "execution"),
}


def fields_with(*roles: str) -> tuple[str, ...]:
    """The TrainConfig fields whose role (``FIELD_ROLES``, else ``setting``) is one of ``roles``."""
    return tuple(f.name for f in dataclasses.fields(TrainConfig) if FIELD_ROLES.get(f.name, "setting") in roles)


POSITIONAL_FIELDS = fields_with("grid", "seed")  # in every run id, never as a tag
BUDGET_FIELDS = fields_with("seed", "budget", "execution")  # runs differing only in these share a cell

MAX_TAGS_LENGTH = 120  # longer tag lists are shortened to a digest: file names stay under 255 bytes


def run_id(config: TrainConfig) -> str:
    """``<env>__<algo>[__beta-<schedule>][__<field>-<value>...]__seed<k>``, tags for non-defaults; the
    beta tag for an algorithm with importance weights only (``Algorithm.beta_tag``).

    A config that has every value of a preset is tagged ``preset-<name>`` instead of those fields;
    a tag list longer than ``MAX_TAGS_LENGTH`` characters becomes ``tags-<digest>`` (the run file
    holds the full config either way).
    """
    defaults = TrainConfig()
    beta_tag = ALGORITHMS[config.algo].beta_tag(config.beta_schedule)
    parts = [config.env_id, config.algo] + ([beta_tag] if beta_tag else [])
    preset_fields: set[str] = set()
    for name in presets_of(config):
        parts.append(f"preset-{name}")
        preset_fields |= set(PRESETS[name])
    untagged = set(POSITIONAL_FIELDS + EXECUTION_FIELDS) | preset_fields
    tags = [f"{f.name}-{getattr(config, f.name)}" for f in dataclasses.fields(TrainConfig)
            if f.name not in untagged and getattr(config, f.name) != getattr(defaults, f.name)]
    if len("__".join(tags)) > MAX_TAGS_LENGTH:
        tags = ["tags-" + hashlib.sha1("__".join(tags).encode()).hexdigest()[:12]]
    return "__".join(parts + tags + [f"seed{config.seed}"])


def run_file_path(config: TrainConfig, out_dir: str | os.PathLike) -> Path:
    """Where the run file of ``config`` lives in results folder ``out_dir``: ``runs/<run_id>.json``."""
    return RunFiles.in_results(out_dir, run_id(config)).run_file


def cell_key(config: dict[str, Any]) -> tuple:
    """What a run's cell is (a config dict without its ``BUDGET_FIELDS``), comparable across runs."""
    return tuple(sorted((k, v) for k, v in config.items() if k not in BUDGET_FIELDS))


def short_env(env_id: str) -> str:
    """``HopperBulletEnv-v0`` -> ``Hopper``; ``Hopper-v5`` -> ``Hopper (MuJoCo)``."""
    return env_id.replace("BulletEnv-v0", "").replace("-v5", " (MuJoCo)")


def cell_label(config: TrainConfig, experiment: Experiment) -> tuple[str, str]:
    """(panel, curve) labels of the cell of ``config`` in ``experiment``, after its ``curves``."""
    env = short_env(config.env_id)
    if experiment.curves == "beta":
        return env, f"beta {config.beta_schedule.replace(':', ' ')}"
    if experiment.curves == "variant":
        return f"{env}, {ALGORITHMS[config.algo].label}", variant_label(config, experiment.varied)
    return env, ALGORITHMS[config.algo].label


def variant_label(config: TrainConfig, fields: tuple[str, ...]) -> str:
    """The ``fields`` that ``config`` changes from the defaults, as ``field=value, ...``.

    Where it changes none: ``defaults``, with the default values of those fields that are numbers
    (a switch or a named choice reads as its default, which ``defaults`` already says), e.g.
    ``defaults (warmup_steps=10000)``.
    """
    defaults = TrainConfig()
    changed = [f"{k}={getattr(config, k)}" for k in fields if getattr(config, k) != getattr(defaults, k)]
    if changed:
        return ", ".join(changed)
    shown = [f"{k}={getattr(defaults, k)}" for k in fields if _is_number(getattr(defaults, k))]
    return f"defaults ({', '.join(shown)})" if shown else "defaults"


def setting_label(config: TrainConfig) -> str:
    """What sets a run apart besides task, algorithm, beta schedule and seed: ``preset td3-repo``,
    ``batch_norm=True``, ... or ``defaults``. Budget and execution fields are left out."""
    defaults = TrainConfig()
    changed = {k: getattr(config, k) for k in fields_with("setting") if getattr(config, k) != getattr(defaults, k)}
    labels = []
    for name in presets_of(config):
        labels.append(f"preset {name}")
        changed = {k: v for k, v in changed.items() if k not in PRESETS[name]}
    return ", ".join(labels + [f"{k}={v}" for k, v in changed.items()]) or "defaults"


def _is_number(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)
