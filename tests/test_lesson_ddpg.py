"""Lesson 02's helpers (ddpg_lib.lessons.ddpg): the seed table, the logs figure and the one-at-a-time
grid's cells say what made-up runs with known answers hold."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest

from ddpg_lib import RunResult, TrainConfig
from ddpg_lib.experiments import EXPERIMENTS
from ddpg_lib.lessons import ddpg as ld


def _run(seed: int, means: list[float], mean_q: list[float] | None = None, lengths: list[float] | None = None,
         **fields) -> RunResult:
    """A complete DDPG run with these evaluation means (every 2,000 steps) and, per 1,000 steps, this
    mean Q and these training episode lengths."""
    config = TrainConfig(algo="ddpg", seed=seed, total_steps=2_000 * len(means), **fields)
    run = RunResult(config=config.to_dict(), status="complete")
    for k, m in enumerate(means):
        run.add_evaluation(2_000 * (k + 1), np.full(10, m))
    q = mean_q if mean_q is not None else [10.0] * (2 * len(means))
    run.log = {"step": [1_000.0 * (k + 1) for k in range(len(q))], "mean_q": list(q),
               "critic_loss": [1.0] * len(q), "episode_length_mean": list(lengths or [100.0] * len(q))}
    return run


def test_run_rows_give_each_seed_its_first_and_last_1000_and_its_critic():
    fell = _run(0, [10, 1000, 1000, 300], mean_q=[np.nan, 5, 50, 120, 110, 90, 80, 85], lengths=[10] * 7 + [69])
    never = _run(1, [10, 20, 30, 40], lengths=[np.nan] * 7 + [1000])
    rows = ld.run_rows({"PyBullet": [fell], "MuJoCo": [never]}, gamma=0.99)
    assert rows[0] == {"": "PyBullet", "seed": "0", "first 1000 at": "4,000", "last 1000 at": "6,000", "best": "1000",
                       "final": "300", "peak mean Q": "120.0", "last mean Q": "85.0", "last episodes (steps)": "69",
                       "such an episode's value": "50"}  # (1 - 0.99^69) / 0.01 = 50.0: half the bound
    assert rows[1]["first 1000 at"] == rows[1]["last 1000 at"] == "never"
    assert rows[1]["such an episode's value"] == "100" and rows[1][""] == "MuJoCo"
    assert ld.run_rows({"PyBullet": [], "MuJoCo": []}) == []


def test_the_logs_figure_has_a_column_per_simulator_and_the_bound_on_mean_q(tmp_path):
    runs = [_run(s, [10, 1000, 300], lengths=[9, 9, 500, 1000, 100, 80]) for s in range(2)]
    fig = ld.plot_training_logs({"PyBullet": runs, "MuJoCo": runs[:1]}, gamma=0.98)
    axes = np.array(fig.axes).reshape(3, 2)
    assert [ax.get_title() for ax in axes[:, 1]] == [f"MuJoCo: {title}" for title in ld.LOGS.values()]
    assert len(axes[0, 0].lines) == 3 and len(axes[0, 1].lines) == 2  # the seeds and the bound
    assert axes[0, 0].lines[-1].get_ydata()[0] == pytest.approx(50.0)  # 1 / (1 - 0.98)
    assert len(axes[2, 0].lines) == 2  # no bound on the other rows
    fig.savefig(tmp_path / "logs.png")
    assert (tmp_path / "logs.png").stat().st_size > 0


PRESET_FIELDS = ("critic_decay_biases", "eval_repeat_starts", "final_init", "per_skip_newest", "updates_during_warmup")


def _grid_runs(bests: dict[tuple, list[float]]) -> list[RunResult]:
    """Runs of td3repo_onebyone_ddpg whose cell (the preset fields it switches on) has these maxima per
    seed; a cell not listed has the seeds' numbers 100 + 10 * (fields on) + seed."""
    runs = []
    for config in EXPERIMENTS["td3repo_onebyone_ddpg"].configs():
        on = tuple(sorted(k for k in PRESET_FIELDS if getattr(config, k) != getattr(TrainConfig(), k)))
        best = bests.get(on, [100 + 10 * len(on) + s for s in range(3)])[config.seed]
        run = RunResult(config=config.to_dict(), status="complete")
        for step in range(2_000, 40_001, 2_000):
            run.add_evaluation(step, np.full(10, best * step / 40_000))
        runs.append(run)
    return runs


def test_one_at_a_time_cells_name_each_cell_of_the_grid():
    without_bias = tuple(k for k in PRESET_FIELDS if k != "critic_decay_biases")
    runs = _grid_runs({(): [1000, 1000, 1000], ("critic_decay_biases",): [500, 400, 1000],
                       PRESET_FIELDS: [500, 500, 500], without_bias: [1000, 900, 1000]})
    cells = ld.one_at_a_time_cells(EXPERIMENTS["td3repo_onebyone_ddpg"], runs)
    details = ["final_init=torch", "critic_decay_biases=True", "updates_during_warmup=True", "per_skip_newest=True"]
    assert list(cells) == ["defaults", *(f"{d} alone" for d in details), "the whole preset",
                           *(f"the preset without {d.split('=')[0]}" for d in details)]
    assert all(len(members) == 3 for members in cells.values())
    assert [r.best for r in cells["critic_decay_biases=True alone"]] == [500, 400, 1000]
    assert [r.best for r in cells["the preset without critic_decay_biases"]] == [1000, 900, 1000]
    assert [r.best for r in cells["final_init=torch alone"]] == [110, 111, 112]
    assert [r.best for r in cells["the preset without final_init"]] == [140, 141, 142]  # four fields on
    rows = ld.reach_rows(cells)
    assert rows[0] == {"": "defaults", "seed 0": "1000", "seed 1": "1000", "seed 2": "1000", "mean": "1000.0",
                       "seeds at 1000": "3 of 3"}
    assert rows[2]["seeds at 1000"] == "1 of 3" and rows[7]["seeds at 1000"] == "2 of 3"
    assert ld.reach_rows(cells, threshold=450)[5]["seeds at 450"] == "3 of 3"  # the whole preset


def test_a_grid_without_runs_gives_empty_cells_and_no_rows():
    cells = ld.one_at_a_time_cells(EXPERIMENTS["td3repo_onebyone_ddpg_mujoco"], [])
    assert len(cells) == 10 and not any(cells.values())
    assert ld.reach_rows(cells) == []
    partial = {"defaults": [], "the whole preset": [_run(0, [1000]), _run(1, [20])]}
    assert ld.reach_rows(partial) == [{"": "the whole preset", "seed 0": "1000", "seed 1": "20", "mean": "510.0",
                                       "seeds at 1000": "1 of 2"}]
