"""Quick mode: a short version of every run, for CI and for a first look (``DDPG_LIB_QUICK=1``).

The one definition that the CLI, the experiment grids and the lessons share:

* a single training run (``python -m ddpg_lib train``, a lesson's live run) takes :data:`QUICK_RUN`,
  a budget with a short warm-up, so that it also learns a little;
* an experiment grid (``reproduce``) changes only its budget fields, :data:`QUICK_BUDGET`, with
  seed 0 alone, in ``results_quick/``: its cells stay the cells of the full grid (the ablation's
  warm-up cells stay apart), and every quick run is all warm-up, which checks the machinery, not
  learning;
* any other size in a lesson (draws, animation length) goes through :func:`reduce_in_quick`.

One precedence, everywhere (:func:`quick_values`): a run's planned values (the defaults, a preset, an
experiment's settings, a lesson's full-size budget), then the quick values over them in quick mode, then
the values given explicitly over both: a flag of ``train``, ``reproduce``'s ``--total-steps``,
``--seeds`` and ``--out``. So ``DDPG_LIB_QUICK=1 python -m ddpg_lib train --preset td3-repo
--total-steps 200`` trains 200 steps with the preset's values and the rest of :data:`QUICK_RUN`,
while a lesson's ``quick_run(total_steps=30_000)`` trains :data:`QUICK_RUN`'s 2,000.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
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


def quick_values(planned: Mapping[str, Any] | None = None, explicit: Mapping[str, Any] | None = None,
                 quick: Mapping[str, Any] = QUICK_RUN) -> dict[str, Any]:
    """The precedence of quick mode: ``planned``, then ``quick`` over it in quick mode, then ``explicit``
    (what the person running gave) over both."""
    return {**(planned or {}), **(quick if quick_mode() else {}), **(explicit or {})}


def quick_run(**fields: Any) -> dict[str, Any]:
    """A training run's fields: ``fields`` (a lesson's full-size values, planned, not explicit) as given
    normally, with :data:`QUICK_RUN` over them in quick mode (:func:`quick_values`).

    >>> TrainConfig(env_id="HopperBulletEnv-v0", **quick_run(total_steps=30_000, warmup_steps=10_000))  # doctest: +SKIP
    """
    return quick_values(fields)


def reduce_in_quick(full: int, quick: int) -> int:
    """``full`` normally, ``quick`` in quick mode: for any size in a lesson that is not a run's budget."""
    return quick if quick_mode() else full
