"""Lesson 05's helpers: cells of both simulators, comparison tables, gaits and replays, from synthetic run files."""

from __future__ import annotations

import numpy as np
import pytest

from ddpg_lib.experiments import run_file_path
from ddpg_lib.lessons import hopper as lesson
from ddpg_lib.lessons.committed import twins
from ddpg_lib.run.config import TrainConfig
from ddpg_lib.run.evaluation import Evaluation
from ddpg_lib.run.results import RunResult

HOPPER = "HopperBulletEnv-v0"


def _run(seed: int, means: list[float], algo: str = "ddpg", env_id: str = HOPPER, lengths: list[int] | None = None,
         distances: list[float] | None = None, parts: dict[str, float] | None = None, **fields) -> RunResult:
    """A complete run with evaluation means ``means`` (two episodes each, mean ± 1); where ``lengths`` is
    given, every evaluation also records those two episodes' lengths, forward ``distances`` and reward ``parts``."""
    run = RunResult(config=TrainConfig(env_id=env_id, algo=algo, seed=seed, **fields).to_dict(), status="complete")
    for k, m in enumerate(means):
        returns = np.array([m - 1.0, m + 1.0])
        if lengths is None:
            run.add_evaluation(2_000 * (k + 1), returns)
        else:
            run.add_evaluation(2_000 * (k + 1), returns, np.array(lengths), np.array(distances),
                               {name: np.array([v, v + 2.0]) for name, v in (parts or {}).items()})
    return run


def _by_sim(a: list[float], b: list[float]) -> dict[str, dict[str, list[RunResult]]]:
    return {"PyBullet": {"DDPG": [_run(s, [v]) for s, v in enumerate(a)],
                         "DDPG + PER": [_run(s, [v], algo="ddpg_per") for s, v in enumerate(b)]}}


def test_versus_picks_both_simulators_cells_and_names_what_is_missing(capsys):
    runs = [_run(s, [100.0 + s]) for s in range(4)] + [_run(s, [200.0], algo="ddpg_per") for s in range(3)]
    runs += [_run(0, [5.0], warmup_steps=0), _run(0, [7.0], env_id="Hopper-v5")]
    cells = lesson.versus(twins("table1"), runs, seeds=range(3))
    assert [r.seed for r in cells["PyBullet"]["DDPG"]] == [0, 1, 2] and len(cells["PyBullet"]["DDPG + PER"]) == 3
    assert [r.best for r in cells["MuJoCo"]["DDPG"]] == [7.0] and cells["MuJoCo"]["DDPG + PER"] == []
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "PyBullet: experiment table1, 6 of 6 Hopper runs committed."
    assert out[1].startswith("MuJoCo: experiment table1_mujoco, 1 of 6 Hopper runs committed; missing DDPG seed 1, "
                             "DDPG seed 2, DDPG + PER seed 0, DDPG + PER seed 1, ...: ")
    assert "`python -m ddpg_lib reproduce table1 --simulator mujoco --seeds 0-2 --env-id Hopper-v5`" in out[1]
    warm = lesson.versus(twins("ablation"), runs, seeds=range(3), warmup_steps=0)
    assert [r.best for r in warm["PyBullet"]["DDPG"]] == [5.0] and warm["PyBullet"]["DDPG + PER"] == []
    assert "reproduce ablation --seeds 0-2 --env-id HopperBulletEnv-v0" in capsys.readouterr().out


def test_seed_table_gives_each_seed_the_mean_and_the_range_not_an_interval():
    rows = lesson.seed_table({**_by_sim([800.0, 900.0, 1000.0], [700.0, 750.0, 800.0]), "MuJoCo": {"DDPG": [],
                                                                                                 "DDPG + PER": []}})
    assert rows == [
        {"simulator": "PyBullet", "": "DDPG", "seed 0": "800", "seed 1": "900", "seed 2": "1000", "mean": "900.0",
         "range": "800–1000"},
        {"simulator": "PyBullet", "": "DDPG + PER", "seed 0": "700", "seed 1": "750", "seed 2": "800",
         "mean": "750.0", "range": "700–800"}]


def test_comparison_table_gap_welch_probability_and_the_chance_of_a_clean_split():
    (row,) = lesson.comparison_table(_by_sim([400.0, 500.0, 600.0], [700.0, 800.0, 900.0]))
    assert row == {"simulator": "PyBullet", "seeds": "3 + 3", "PER − DDPG": "+300", "Welch's p": "0.021",
                   "P(PER > DDPG)": "1.00", "chance of so clean a split": "0.10"}
    (mixed,) = lesson.comparison_table(_by_sim([400.0, 800.0, 600.0], [700.0, 500.0, 900.0]))
    assert mixed["P(PER > DDPG)"] == "0.67" and mixed["chance of so clean a split"] == "not clean"
    (far,) = lesson.comparison_table(_by_sim([float(v) for v in range(10)], [1000.0 + v for v in range(10)]))
    assert far["Welch's p"] == "< 0.001" and far["chance of so clean a split"] == f"{2 / 184756:.2f}"
    assert lesson.comparison_table({"MuJoCo": {"DDPG": [_run(0, [1.0])], "DDPG + PER": []}}) == []


def _ev(lengths: list[int], distances: list[float]) -> Evaluation:
    return Evaluation(np.zeros(len(lengths)), np.array(lengths), np.array(distances))


def test_gait_asks_hopping_to_last_as_long_as_standing():
    assert lesson.gait(_ev([1000, 1000, 950], [5.0, 4.0, 0.2])) == "hopping"
    assert lesson.gait(_ev([130, 140, 1000], [1.5, 1.6, 0.4])) == "hops then falls"  # moved a metre, then fell
    assert lesson.gait(_ev([899, 899], [1.0, 1.0])) == "hops then falls"
    assert lesson.gait(_ev([900, 1000, 130], [0.4, 0.3, 1.5])) == "standing"
    assert lesson.gait(_ev([300, 200, 1000], [0.5, 0.9, 0.3])) == "falling"


def test_recorded_is_the_best_evaluation_with_its_measurements():
    run = _run(0, [10.0, 500.0, 20.0], lengths=[1000, 400], distances=[0.5, 1.2], parts={"alive": 3.0})
    ev = lesson.recorded(run)
    assert list(ev.returns) == [499.0, 501.0] and list(ev.lengths) == [1000, 400]
    assert list(ev.distances) == [0.5, 1.2] and ev.reward_parts["alive"].mean() == 4.0  # the mean of 3 and 5
    assert lesson.recorded(_run(0, [10.0])) is None  # a run file from before the measurements


def test_committed_actor_lies_beside_the_run_file(tmp_path):
    run = _run(3, [1.0])
    assert lesson.committed_actor(run, tmp_path) == run_file_path(TrainConfig.from_dict(run.config),
                                                                  tmp_path).with_name(f"{HOPPER}__ddpg__seed3.best_actor.pt")


def _save_actor(run: RunResult, results) -> None:
    import torch

    from ddpg_lib.core.networks import Actor

    torch.manual_seed(0)
    path = lesson.committed_actor(run, results)
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save({"actor": Actor(15, 3).state_dict(), "obs_dim": 15, "act_dim": 3, "batch_norm": False,
                "action_low": [-1.0] * 3, "action_high": [1.0] * 3}, path)


def test_replay_runs_fresh_episodes_of_the_committed_actor_once(tmp_path, monkeypatch):
    pytest.importorskip("pybullet")
    from ddpg_lib.run import evaluation

    run = _run(0, [0.0, 0.0], eval_episodes=2)
    assert lesson.replay(run, tmp_path, episodes=2) is None  # no actor committed
    _save_actor(run, tmp_path)
    first = []
    real = evaluation.evaluate_episodes
    monkeypatch.setattr(lesson, "evaluate_episodes", lambda *a: first.append(a[4]) or real(*a))
    ev = lesson.replay(run, tmp_path, episodes=2)
    assert first == [4]  # after the 2 evaluations x 2 episodes of training
    assert len(ev.returns) == 2 and np.isfinite(ev.distances).all() and "alive" in ev.reward_parts
    assert lesson.replay(run, tmp_path, episodes=2) is ev and first == [4]  # once per lesson


def test_gait_counts_measure_replay_or_count_as_not_measured(tmp_path):
    pytest.importorskip("pybullet")
    runs = [_run(0, [1000.0], lengths=[1000, 1000], distances=[0.3, 0.4], parts={"alive": 1000.0}),
            _run(1, [450.0], lengths=[130, 140], distances=[1.5, 1.6], parts={"alive": 135.0}),
            _run(2, [900.0], eval_episodes=2),  # an older run file with its actor: replayed
            _run(3, [800.0]),  # an older run file without an actor
            _run(0, [1500.0], env_id="Hopper-v5", algo="ddpg_per", lengths=[1000, 1000], distances=[4.0, 4.2]),
            _run(0, [1000.0], env_id="InvertedPendulumBulletEnv-v0")]  # not a Hopper
    _save_actor(runs[2], tmp_path)
    gait = lesson.gait(lesson.replay(runs[2], tmp_path))
    counts = lesson.gait_counts(runs, tmp_path)
    pybullet = {"hopping": 0, "hops then falls": 1, "standing": 1, "falling": 0, "not measured": 1}
    pybullet[gait] += 1
    assert counts == [{"simulator": "PyBullet", "algorithm": "DDPG", "setting": "defaults", **pybullet},
                      {"simulator": "MuJoCo", "algorithm": "DDPG + PER", "setting": "defaults", "hopping": 1,
                       "hops then falls": 0, "standing": 0, "falling": 0, "not measured": 0}]


def test_a_simulator_whose_import_is_refused_counts_as_not_installed(monkeypatch):
    """Colab without PyBullet: a finder that refuses the module (as the Colab simulation's blocker does)
    makes ``_installed`` say no instead of raising, so replays count as not measured."""
    import sys

    class Refuse:
        def find_spec(self, name, path=None, target=None):
            if name == "refused_simulator":
                raise ImportError(f"{name} is not installable here")
            return None

    monkeypatch.setattr(sys, "meta_path", [Refuse(), *sys.meta_path])
    assert lesson._installed("refused_simulator") is False
    assert lesson._installed("numpy") is True and lesson._installed("no_such_module_here") is False
