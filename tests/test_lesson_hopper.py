"""Lesson 05's tables, sentences and policy picks, from synthetic run files."""

from __future__ import annotations

import numpy as np
import pytest

from ddpg_lib.experiments import get_experiment, run_file_path
from ddpg_lib.lessons import hopper as lesson
from ddpg_lib.run.config import TrainConfig
from ddpg_lib.run.results import RunResult

HOPPER = "HopperBulletEnv-v0"


@pytest.fixture(autouse=True)
def full_mode(monkeypatch):
    monkeypatch.delenv("DDPG_LIB_QUICK", raising=False)  # cells take the runs of their own length


def _run(seed: int, means: list[float], algo: str = "ddpg", env_id: str = HOPPER, lengths: int | None = None,
         distance: float | None = None, parts: dict[str, float] | None = None, **fields) -> RunResult:
    """A complete 100k-step run with evaluation means ``means``; where ``lengths`` is given, every
    evaluation also records that episode length, forward ``distance`` and reward ``parts``."""
    run = RunResult(config=TrainConfig(env_id=env_id, algo=algo, seed=seed, **fields).to_dict(), status="complete")
    for k, m in enumerate(means):
        returns = np.array([m - 1.0, m + 1.0])
        if lengths is None:
            run.add_evaluation(2_000 * (k + 1), returns)
        else:
            run.add_evaluation(2_000 * (k + 1), returns, np.array([lengths] * 2), np.array([distance] * 2),
                               {name: np.array([v] * 2) for name, v in (parts or {}).items()})
    run.wall_time = 60.0 * (seed + 5)
    return run


def _cells(a: list[float], b: list[float]) -> dict[str, list[RunResult]]:
    return {"DDPG": [_run(s, [v]) for s, v in enumerate(a)],
            "DDPG + PER": [_run(s, [v], algo="ddpg_per") for s, v in enumerate(b)]}


def test_versus_cells_pick_each_algorithms_cell_and_seeds():
    runs = [_run(s, [100.0 + s]) for s in range(4)] + [_run(s, [200.0], algo="ddpg_per") for s in range(2)]
    runs.append(_run(0, [5.0], warmup_steps=0))  # another cell
    cells = lesson.versus_cells(get_experiment("table1"), runs, HOPPER)
    assert [r.seed for r in cells["DDPG"]] == [0, 1, 2, 3] and len(cells["DDPG + PER"]) == 2
    assert [r.seed for r in lesson.versus_cells(get_experiment("table1"), runs, HOPPER, seeds=(1, 2))["DDPG"]] == [1, 2]
    warm = lesson.versus_cells(get_experiment("ablation"), runs, HOPPER, warmup_steps=0)
    assert [r.best for r in warm["DDPG"]] == [5.0] and warm["DDPG + PER"] == []


def test_run_time_line_prints_the_measured_wall_times():
    line = lesson.run_time_line([_run(s, [1.0]) for s in range(3)])  # 5, 6 and 7 minutes
    assert "took 6.0 minutes of wall time (median of 3; 5.0 to 7.0)" in line and "100,000 steps" in line


def test_report_table_shows_the_reports_numbers_only_for_pybullet():
    cells = _cells([800.0, 900.0, 1000.0], [700.0, 750.0, 800.0])
    table = lesson.report_table(get_experiment("table1"), cells)
    assert "| DDPG | 800 | 900 | 1000 | 900.0 | 826.9 ± 88.3 |" in table
    assert "1062.4 ± 175.6" in table
    assert "the report" not in lesson.report_table(get_experiment("table1_mujoco"), cells)


def test_max_of_mean_against_mean_of_max():
    panels = {"Hopper": {"DDPG": [_run(0, [100.0, 900.0]), _run(1, [700.0, 100.0])]}}
    text = lesson.max_of_mean_vs_mean_of_max(panels)
    assert "peaks at 500.0 (step 4,000)" in text and "900 (step 4,000), 700 (step 2,000)" in text
    assert "whose mean, 800.0" in text


def test_three_seed_reading_names_a_clean_split_and_its_chance():
    text = lesson.three_seed_reading(_cells([400.0, 500.0, 600.0], [700.0, 800.0, 900.0]), "Preset")
    assert "every DDPG + PER seed beats every DDPG seed" in text and "2/20 = 0.10" in text
    assert "+300 in the mean" in text and "Welch's p: 0.0" in text
    mixed = lesson.three_seed_reading(_cells([400.0, 800.0, 600.0], [700.0, 500.0, 900.0]), "Preset")
    assert "in 6 of the 9 pairs" in mixed and "by chance" not in mixed
    assert "not both" in lesson.three_seed_reading({"DDPG": [], "DDPG + PER": []}, "Preset")


def test_ten_seed_reading_says_whether_the_intervals_overlap():
    apart = lesson.ten_seed_reading(_cells([100.0 + s for s in range(10)], [900.0 + s for s in range(10)]))
    assert "the intervals do not overlap" in apart and "every DDPG + PER seed beats every DDPG seed" in apart
    assert "Fewer than 5" in lesson.ten_seed_reading(_cells([1.0, 2.0, 3.0], [4.0, 5.0, 6.0]))
    alike = lesson.ten_seed_reading(_cells([100.0 * s for s in range(10)], [100.0 * s + 5 for s in range(10)]))
    assert "do not overlap" not in alike and "the intervals overlap" in alike


def _measured(seed: int, best: float, length: int, distance: float, algo: str = "ddpg", **fields) -> RunResult:
    return _run(seed, [10.0, best], algo=algo, lengths=length, distance=distance,
                parts={"alive": float(length), "progress": 5.0}, **fields)


def test_behaviour_summary_counts_and_lists_the_hoppers():
    runs = [_measured(0, 1000.0, 1000, 0.4), _measured(1, 450.0, 395, 1.3), _measured(2, 1900.0, 1000, 5.0,
                                                                                          algo="ddpg_per"),
            _run(3, [800.0])]  # no measurements
    text = lesson.behaviour_summary(runs, HOPPER)
    assert "at least 1 m forward" in text and "900 of 1000 steps" in text
    assert "3 of the 4 committed HopperBulletEnv-v0 runs" in text
    assert "| DDPG | defaults | 1 | 1 | 0 |" in text
    assert "seed 1 (best 450: 395 steps, 1.30 m, then it fell: a lunge, not a gait)" in text
    assert "seed 2 (best 1900: 1000 steps, 5.00 m)" in text
    assert "No committed" in lesson.behaviour_summary(runs, "Hopper-v5")


def test_shown_policies_pick_the_best_standing_and_hopping_actors(tmp_path, capsys):
    runs = [_measured(0, 1000.0, 1000, 0.4), _measured(1, 900.0, 1000, 0.3), _measured(2, 1900.0, 1000, 5.0),
            _measured(3, 1100.0, 1000, 0.2),  # the best stander, but no actor committed
            _measured(4, 2500.0, 395, 1.3)]  # moves a metre and falls: a lunge, not shown as hopping
    for run in runs[:3] + runs[4:]:
        path = lesson.committed_actor(run, tmp_path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(b"")
    shown = lesson.shown_policies(runs, tmp_path, HOPPER)
    assert [(kind, run.seed) for kind, run in shown] == [("standing", 0), ("hopping", 2)]
    assert lesson.committed_actor(runs[0], tmp_path) == run_file_path(TrainConfig.from_dict(runs[0].config),
                                                                 tmp_path).with_name(
        "HopperBulletEnv-v0__ddpg__seed0.best_actor.pt")
    assert lesson.shown_policies(runs, tmp_path, "Hopper-v5") == []
    assert "No committed best actor of a Hopper-v5 run classified hopping that lasts the episode yet." \
        in capsys.readouterr().out


def test_alive_share_reads_either_simulators_alive_bonus():
    pybullet = _measured(0, 1000.0, 1000, 0.4)
    assert lesson.alive_share(pybullet) == pytest.approx(1000.0 / 1000.0)
    mujoco = _run(0, [500.0], env_id="Hopper-v5", lengths=400, distance=0.5, parts={"survive": 400.0})
    assert lesson.alive_share(mujoco) == pytest.approx(400.0 / 500.0)
    assert lesson.alive_share(_run(0, [5.0])) is None


def test_evidence_says_when_a_setting_turns_the_ranking_round():
    table1 = _cells([900.0, 1000.0, 950.0, 980.0, 990.0], [800.0, 850.0, 870.0, 820.0, 810.0])
    preset = _cells([400.0, 500.0, 600.0], [700.0, 800.0, 900.0])
    same = _cells([900.0, 950.0, 1000.0], [700.0, 710.0, 720.0])
    text = lesson.evidence(table1, preset, same, [_measured(0, 1000.0, 1000, 0.4)], HOPPER)
    assert "**Under the td3-repo preset** (3 and 3 seeds)" in text and "turns round from the defaults'" in text
    assert "**Without the random warm-up** (3 and 3 seeds)" in text and "the same ranking as with the defaults" in text
    assert "Of the 1 measured HopperBulletEnv-v0 runs, 0 hopping, 1 standing, 0 falling" in text
    assert "**The max is optimistic.**" in text


def test_best_behaviour_replays_an_unmeasured_best_evaluation_exactly(tmp_path):
    """A run file from before the measurements: its best evaluation is replayed with the committed actor,
    and accepted only where the replayed returns equal the recorded ones."""
    import torch

    from ddpg_lib.core.networks import Actor

    torch.manual_seed(0)
    run = _run(0, [0.0, 0.0], eval_episodes=2)
    path = lesson.committed_actor(run, tmp_path)
    path.parent.mkdir(parents=True)
    torch.save({"actor": Actor(15, 3).state_dict(), "obs_dim": 15, "act_dim": 3, "batch_norm": False,
                "action_low": [-1.0] * 3, "action_high": [1.0] * 3}, path)
    replayed = lesson.replay(run, tmp_path, first_episode=2, episodes=2)  # the second evaluation's episodes
    run.eval_returns = np.stack([replayed.returns - 5.0, replayed.returns])  # so the second is the best
    found = lesson.best_behaviour(run, tmp_path)
    assert found is not None and found.mean_return == pytest.approx(replayed.returns.mean())
    assert found.mean_length == pytest.approx(replayed.lengths.mean()) and "alive" in found.reward_parts
    run.eval_returns = np.stack([replayed.returns - 5.0, replayed.returns + 0.5])  # another policy's returns
    assert lesson.best_behaviour(run, tmp_path) is None
    assert lesson.best_behaviour(_run(1, [3.0]), tmp_path) is None  # no actor, no measurements
