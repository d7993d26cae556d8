"""The report's findings on both simulators, side by side: PyBullet (the report's) and MuJoCo (Colab's).

Each finding is measured the same way on each simulator, from the committed run files alone, on the
protocol's seeds 0-2 (Hopper's behaviour over every seed with the measurements): the experiment
``name`` on PyBullet, its twin ``name_mujoco`` on MuJoCo. A finding whose runs a simulator lacks
reads ``not run``. :func:`write_cross_simulator_table` writes ``<out>/crosssim/table.md``.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from operator import attrgetter
from pathlib import Path

import numpy as np

from ddpg_lib.experiments.cells import find_cell, markdown_table
from ddpg_lib.experiments.grids import DEFAULT_SEEDS, MUJOCO_SUFFIX, get_experiment
from ddpg_lib.run.results import RunResult
from ddpg_lib.run.tasks import REPORT_TASKS, on_simulator

NOT_RUN = "not run"
TRAP_RETURN = 100.0  # a pendulum run that never evaluates above this stayed in the saturation trap
PERFECT = 1000.0


def cell(name: str, simulator: str, runs: Sequence[RunResult], task: str, algo: str,
         **fields: object) -> list[RunResult]:
    """The seeds 0-2 runs of one cell of experiment ``name`` (its twin on MuJoCo) on report task ``task``."""
    experiment = get_experiment(name + (MUJOCO_SUFFIX if simulator == "mujoco" else ""))
    env_id = on_simulator(REPORT_TASKS[task], simulator)
    protocol = [r for r in runs if r.seed in DEFAULT_SEEDS]
    return find_cell(experiment, protocol, env_id, algo, **fields)


def maxima(members: Sequence[RunResult]) -> str:
    """``mean ± std (a, b, c)`` of the runs' best evaluations: the seeds themselves beside their summary."""
    best = np.array([r.best for r in members])
    spread = best.std(ddof=1) if best.size > 1 else 0.0
    return f"{best.mean():.0f} ± {spread:.0f} ({', '.join(f'{b:.0f}' for b in best)})"


def reaching(members: Sequence[RunResult], threshold: float = PERFECT) -> str:
    """How many runs reach ``threshold`` in some evaluation, and their maxima."""
    hits = sum(r.best >= threshold for r in members)
    return f"{hits} of {len(members)} reach {threshold:.0f}; max {maxima(members)}"


def escaping(members: Sequence[RunResult]) -> str:
    """How many runs leave the pendulum's saturation trap: some evaluation above ``TRAP_RETURN``."""
    left = sum(r.best > TRAP_RETURN for r in members)
    return f"{left} of {len(members)} leave the trap (above {TRAP_RETURN:.0f}); max {maxima(members)}"


def gaits(members: Sequence[RunResult]) -> str:
    """The behaviour classes of the runs' best policies (hopping / standing / falling)."""
    from ddpg_lib.experiments.gaits import CLASSES, best_evaluation_behaviour

    found = [b for b in map(best_evaluation_behaviour, members) if b is not None]
    if not found:
        return NOT_RUN
    counts = ", ".join(f"{sum(b.label == c for b in found)} {c}" for c in CLASSES)
    return f"{counts} of {len(found)}; max {maxima(members)}"


def versus(ours: Sequence[RunResult], theirs: Sequence[RunResult], key: Callable[[RunResult], float]) -> str:
    """The means of ``key`` over two groups of runs, their difference, Welch's p and the seed counts."""
    from ddpg_lib.experiments.statistics import p_text, welch_p_value

    a, b = np.array([key(r) for r in ours]), np.array([key(r) for r in theirs])
    welch = p_text(welch_p_value(a, b))
    return f"{a.mean():.0f} vs {b.mean():.0f} ({a.mean() - b.mean():+.0f}, Welch p {welch}; {a.size} vs {b.size} seeds)"


def first_perfect(run: RunResult) -> int | None:
    """The step of the run's first evaluation at ``PERFECT`` (None where it never gets there)."""
    return run.first_step_reaching(PERFECT)


def steps_to_perfect(ours: Sequence[RunResult], theirs: Sequence[RunResult],
                     key: Callable[[RunResult], int | None] = first_perfect) -> str:
    """:func:`versus` of ``key``, the step of each run's first evaluation at ``PERFECT``, where every run gets
    there; else how many of each group do."""
    reached = [sum(key(r) is not None for r in group) for group in (ours, theirs)]
    if reached != [len(ours), len(theirs)]:
        return f"{reached[0]} of {len(ours)} vs {reached[1]} of {len(theirs)} reach {PERFECT:.0f}"
    return versus(ours, theirs, key)


def against_ddpg(name: str, task: str, algo: str,
                 key: Callable[[RunResult], float]) -> Callable[[str, Sequence[RunResult]], str]:
    """How a finding compares ``algo`` with DDPG in experiment ``name`` on ``task``: :func:`versus` of ``key``
    over the two cells' runs on the simulator it is given."""
    return lambda sim, runs: _pair(versus, cell(name, sim, runs, task, algo), cell(name, sim, runs, task, "ddpg"), key)


CellOf = Callable[[str, Sequence[RunResult]], list[RunResult]]
"""``(simulator, runs) -> the runs of one cell on that simulator``."""


def mujoco_only(name: str, env_id: str, algo: str, **fields: object) -> CellOf:
    """The seeds 0-2 runs of one cell of experiment ``name``, run on MuJoCo alone (the report's future work):
    nothing on PyBullet, which reads ``not run``."""
    experiment = get_experiment(name)
    return lambda sim, runs: (find_cell(experiment, [r for r in runs if r.seed in DEFAULT_SEEDS], env_id, algo,
                                        **fields) if sim == "mujoco" else [])


def beyond(ours: CellOf, theirs: CellOf) -> Callable[[str, Sequence[RunResult]], str]:
    """:func:`versus` of the best evaluations of two :func:`mujoco_only` cells."""
    return lambda sim, runs: _pair(versus, ours(sim, runs), theirs(sim, runs), attrgetter("best"))


def _locomotion(env_id: str) -> Callable[[str, Sequence[RunResult]], str]:
    name = "locomotion_mujoco"
    return beyond(mujoco_only(name, env_id, "ddpg_per"), mujoco_only(name, env_id, "ddpg"))


def _three_step(task: str, algo: str) -> Callable[[str, Sequence[RunResult]], str]:
    """n = 3 against n = 1 in ``nstep`` (and its twin): on the pendulum, where every run reaches 1000, how
    soon; on Hopper the best evaluations."""
    measure, key = (steps_to_perfect, first_perfect) if task == "pendulum" else (versus, attrgetter("best"))
    return lambda sim, runs: _pair(measure, cell("nstep", sim, runs, task, algo, n_step=3),
                                   cell("nstep", sim, runs, task, algo, n_step=1), key)


# (finding, measure, how to compute it on one simulator from its runs)
FINDINGS: list[tuple[str, str, Callable[[str, Sequence[RunResult]], str]]] = [
    ("DDPG reaches 1000 on the pendulum", "seeds reaching 1000",
     lambda sim, runs: _measure(reaching, cell("table1", sim, runs, "pendulum", "ddpg"))),
    ("DDPG + PER (β = 0) is trapped on the pendulum", "seeds leaving the trap",
     lambda sim, runs: _measure(escaping, cell("table1", sim, runs, "pendulum", "ddpg_per"))),
    ("Decaying the critic's biases lets DDPG + PER leave the trap",
     "seeds leaving the trap (40k steps, bias decay alone)",
     lambda sim, runs: _measure(escaping, cell("td3repo_onebyone", sim, runs, "pendulum", "ddpg_per",
                                               critic_decay_biases=True, final_init="small"))),
    ("Hopper's score of ~1000 is a stand, not a hop", "best policies by gait (DDPG and DDPG + PER, seeds 0-2)",
     lambda sim, runs: _measure(gaits, cell("table1", sim, runs, "hopper", "ddpg")
                                + cell("table1", sim, runs, "hopper", "ddpg_per"))),
    ("LAP does worse than DDPG on the pendulum", "max, DDPG + LAP vs DDPG",
     against_ddpg("lap", "pendulum", "ddpg_lap", attrgetter("best"))),
    ("LAP keeps Hopper's best to the end", "final evaluation, DDPG + LAP vs DDPG",
     against_ddpg("lap", "hopper", "ddpg_lap", attrgetter("final"))),
    ("PAL keeps Hopper's best to the end", "final evaluation, DDPG + PAL vs DDPG",
     against_ddpg("lap", "hopper", "ddpg_pal", attrgetter("final"))),
    ("PER's rank on Hopper under the defaults", "max, DDPG + PER vs DDPG",
     against_ddpg("table1", "hopper", "ddpg_per", attrgetter("best"))),
    ("PER's rank on Hopper under the td3-repo preset", "max, DDPG + PER vs DDPG",
     against_ddpg("td3repo", "hopper", "ddpg_per", attrgetter("best"))),
    # Beyond the report, its future work: two more locomotion tasks on MuJoCo alone (locomotion_mujoco), and
    # n-step returns on both simulators (nstep and its twin nstep_mujoco)
    ("PER's rank on HalfCheetah", "max, DDPG + PER vs DDPG", _locomotion("HalfCheetah-v5")),
    ("PER's rank on Walker2d", "max, DDPG + PER vs DDPG", _locomotion("Walker2d-v5")),
    ("3-step returns help DDPG on the pendulum", "step of the first 1000, n = 3 vs n = 1",
     _three_step("pendulum", "ddpg")),
    ("3-step returns help DDPG + PER on the pendulum", "step of the first 1000, n = 3 vs n = 1",
     _three_step("pendulum", "ddpg_per")),
    ("3-step returns help DDPG on Hopper", "max, n = 3 vs n = 1", _three_step("hopper", "ddpg")),
    ("3-step returns help DDPG + PER on Hopper", "max, n = 3 vs n = 1", _three_step("hopper", "ddpg_per")),
]


def _measure(measure: Callable[[Sequence[RunResult]], str], members: Sequence[RunResult]) -> str:
    return measure(members) if members else NOT_RUN


def _pair(measure: Callable[..., str], ours: Sequence[RunResult], theirs: Sequence[RunResult],
          key: Callable[[RunResult], float]) -> str:
    return measure(ours, theirs, key) if ours and theirs else NOT_RUN


def cross_simulator_rows(runs: Sequence[RunResult]) -> list[dict[str, str]]:
    """One row per finding: what is measured, and the measure on PyBullet and on MuJoCo."""
    return [{"finding": finding, "measure": measure, "PyBullet": compute("pybullet", runs),
             "MuJoCo": compute("mujoco", runs)} for finding, measure, compute in FINDINGS]


NOTE = ("Seeds 0-2 of each experiment, as the report ran them; max: each run's best 10-episode evaluation mean, "
        "mean ± std over seeds with the seeds in brackets; final: the last evaluation. PyBullet: "
        "InvertedPendulumBulletEnv-v0 and HopperBulletEnv-v0 (the report's tasks); MuJoCo: InvertedPendulum-v5 "
        "and Hopper-v5 (what Colab runs); the last six rows are the report's future work: HalfCheetah-v5 and "
        "Walker2d-v5 are run on MuJoCo alone, 3-step returns on both. The two simulators' returns are on similar "
        "scales (1 per step alive, 1000 steps at most) but the tasks differ: read the rows within a column first. "
        "`python -m ddpg_lib report` rebuilds this table from the run files.\n")


def write_cross_simulator_table(out_dir: str | os.PathLike, runs: Sequence[RunResult]) -> Path | None:
    """``<out_dir>/crosssim/table.md`` from ``runs``; None, writing nothing, where no MuJoCo run exists."""
    from ddpg_lib.run.tasks import simulator_of

    if not any(simulator_of(r.config["env_id"]) == "mujoco" for r in runs):
        return None
    path = Path(out_dir) / "crosssim" / "table.md"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("# The report's findings on PyBullet and on MuJoCo\n\n"
                    + markdown_table(cross_simulator_rows(runs)) + "\n" + NOTE)
    return path
