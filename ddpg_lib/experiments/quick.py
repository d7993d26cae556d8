"""Quick mode: a short version of every run, for CI and for a first look (``DDPG_LIB_QUICK=1``).

The one definition that the CLI, the experiment grids and the lessons share:

* a single training run (``python -m ddpg_lib train``, a lesson's live run) takes :data:`QUICK_RUN`,
  a budget with a short warm-up, so that it also learns a little;
* an experiment grid (``reproduce``) changes only its budget fields, :data:`QUICK_BUDGET`, with
  seed 0 alone, in ``results_quick/``: its cells stay the cells of the full grid (the ablation's
  warm-up cells stay apart), and every quick run is all warm-up, which checks the machinery, not
  learning;
* any other size in a lesson (draws, animation length) goes through :func:`reduce_in_quick`.
"""

from __future__ import annotations

import os
from typing import Any

ENV_VAR = "DDPG_LIB_QUICK"
QUICK_BUDGET: dict[str, int] = dict(total_steps=2_000, eval_every=1_000, eval_episodes=2, log_every=500,
                                    checkpoint_every=1_000)
QUICK_RUN: dict[str, int] = dict(QUICK_BUDGET, warmup_steps=500)
QUICK_SEEDS = (0,)
QUICK_RESULTS = "results_quick"


def quick_mode() -> bool:
    """True when ``DDPG_LIB_QUICK`` is set to a non-empty value other than ``0``."""
    return os.environ.get(ENV_VAR, "") not in ("", "0")


def quick_run(**fields: Any) -> dict[str, Any]:
    """A training run's fields: ``fields`` as given normally, with :data:`QUICK_RUN` over them in quick mode.

    >>> TrainConfig(env_id="HopperBulletEnv-v0", **quick_run(total_steps=30_000, warmup_steps=10_000))  # doctest: +SKIP
    """
    return {**fields, **QUICK_RUN} if quick_mode() else dict(fields)


def reduce_in_quick(full: int, quick: int) -> int:
    """``full`` normally, ``quick`` in quick mode: for any size in a lesson that is not a run's budget."""
    return quick if quick_mode() else full
