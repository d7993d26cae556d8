"""Lesson 06's tables (``ddpg_lib.lessons.lap``), from synthetic run files on both simulators."""

from __future__ import annotations

import numpy as np
import pytest

from ddpg_lib.lessons import lap as lesson
from ddpg_lib.lessons.committed import twins
from ddpg_lib.run.config import TrainConfig
from ddpg_lib.run.results import RunResult

ENVS = {("pybullet", "pendulum"): "InvertedPendulumBulletEnv-v0", ("pybullet", "hopper"): "HopperBulletEnv-v0",
        ("mujoco", "pendulum"): "InvertedPendulum-v5", ("mujoco", "hopper"): "Hopper-v5"}
PAIR = twins("lap")


@pytest.fixture(autouse=True)
def full_mode(monkeypatch):
    monkeypatch.delenv("DDPG_LIB_QUICK", raising=False)


def _run(simulator: str, task: str, algo: str, seed: int, means: list[float],
         episodes: list[tuple[list[int], list[float]]] | None = None) -> RunResult:
    """A complete run of the ``lap`` grid's cell; ``episodes``: per evaluation, (lengths, distances)."""
    config = TrainConfig(env_id=ENVS[simulator, task], algo=algo, seed=seed, total_steps=100_000)
    run = RunResult(config=config.to_dict(), status="complete")
    for k, mean in enumerate(means):
        if episodes:
            lengths, distances = episodes[k]
            run.add_evaluation(2_000 * (k + 1), np.full(len(lengths), mean), np.array(lengths), np.array(distances))
        else:
            run.add_evaluation(2_000 * (k + 1), np.array([mean, mean]))
    return run


def _cells(simulator: str, task: str, values: dict[str, list[list[float]]]) -> list[RunResult]:
    return [_run(simulator, task, algo, seed, means) for algo, per_seed in values.items()
            for seed, means in enumerate(per_seed)]


def test_cells_filters_seeds_and_orders_them():
    runs = [_run("mujoco", "hopper", "ddpg_lap", seed, [float(seed)]) for seed in (4, 2, 0, 1)]
    found = lesson.cells(PAIR["mujoco"], runs, "hopper")
    assert list(found) == list(lesson.ALGOS)
    assert [r.seed for r in found["ddpg_lap"]] == [0, 1, 2] and found["ddpg"] == []
    assert [r.seed for r in lesson.cells(PAIR["mujoco"], runs, "hopper", seeds=range(10))["ddpg_lap"]] == [0, 1, 2, 4]
    assert lesson.cells(PAIR["pybullet"], runs, "hopper")["ddpg_lap"] == []  # the other simulator's grid
    assert lesson.cells(PAIR["mujoco"], runs, "pendulum")["ddpg_lap"] == []  # the other task


def test_seed_rows_compare_with_ddpg_on_the_same_simulator():
    runs = _cells("pybullet", "pendulum", {"ddpg": [[1000.0, 100.0], [1000.0, 101.0], [1000.0, 102.0]],
                                           "ddpg_lap": [[500.0, 400.0], [501.0, 400.0], [502.0, 400.0]]})
    runs += _cells("mujoco", "pendulum", {"ddpg": [[1000.0]] * 3, "ddpg_lap": [[1000.0]] * 3})
    runs.append(_run("pybullet", "pendulum", "ddpg_lap", 3, [0.0, 0.0]))  # seed 3: not in the default seeds
    rows = lesson.seed_rows(PAIR, runs, "pendulum")
    assert [(r["simulator"], r["metric"], r["algorithm"]) for r in rows][:5] == [
        ("PyBullet", "best", "DDPG"), ("PyBullet", "best", "DDPG + PER"), ("PyBullet", "best", "DDPG + LAP"),
        ("PyBullet", "best", "DDPG + PAL"), ("PyBullet", "final", "DDPG")]
    assert len(rows) == 16
    by_key = {(r["simulator"], r["metric"], r["algorithm"]): r for r in rows}
    assert by_key["PyBullet", "best", "DDPG"] == {
        "simulator": "PyBullet", "metric": "best", "algorithm": "DDPG", "each seed": "1000, 1000, 1000",
        "range": "1000 to 1000", "Welch p vs DDPG": "-", "P(> DDPG)": "-"}
    lap_best = by_key["PyBullet", "best", "DDPG + LAP"]
    assert (lap_best["each seed"], lap_best["range"]) == ("500, 501, 502", "500 to 502")
    assert (lap_best["Welch p vs DDPG"], lap_best["P(> DDPG)"]) == ("< 0.001", "0.00")
    lap_final = by_key["PyBullet", "final", "DDPG + LAP"]
    assert (lap_final["each seed"], lap_final["Welch p vs DDPG"], lap_final["P(> DDPG)"]) == \
        ("400, 400, 400", "< 0.001", "1.00")
    missing = by_key["PyBullet", "best", "DDPG + PER"]
    assert (missing["each seed"], missing["range"], missing["Welch p vs DDPG"]) == ("none committed", "-", "-")
    tied = by_key["MuJoCo", "best", "DDPG + LAP"]
    assert (tied["Welch p vs DDPG"], tied["P(> DDPG)"]) == ("undefined", "0.50")  # no spread in either group
    every = {(r["simulator"], r["algorithm"]): r
             for r in lesson.seed_rows(PAIR, runs, "pendulum", ("final",), seeds=range(10))}
    assert every["PyBullet", "DDPG + LAP"]["each seed"] == "400, 400, 400, 0"
    assert {r["metric"] for r in every.values()} == {"final"}


def test_seed_rows_give_a_moderate_p_as_three_decimals():
    runs = _cells("mujoco", "hopper", {"ddpg": [[100.0], [300.0], [500.0]], "ddpg_pal": [[200.0], [400.0], [700.0]]})
    row = next(r for r in lesson.seed_rows(PAIR, runs, "hopper", ("best",)) if r["algorithm"] == "DDPG + PAL"
               and r["simulator"] == "MuJoCo")
    assert row["Welch p vs DDPG"] == "0.514" and row["P(> DDPG)"] == "0.67"


def test_behaviour_rows_describe_the_best_and_the_final_policy():
    standing, fallen = ([1000, 1000, 990], [0.3, 0.4, 0.5]), ([90, 110, 100], [1.2, 1.4, 1.3])
    measured = _run("pybullet", "hopper", "ddpg_lap", 1, [950.0, 150.0], episodes=[standing, fallen])
    unmeasured = _run("pybullet", "hopper", "ddpg", 0, [900.0, 900.0])
    later_seed = _run("mujoco", "hopper", "ddpg", 5, [100.0], episodes=[fallen])
    rows = lesson.behaviour_rows(PAIR, [measured, unmeasured, later_seed])
    assert rows == [{"simulator": "PyBullet", "algorithm": "DDPG + LAP", "seed": 1,
                     "best policy": "950: standing, 997 steps, 0.40 m",
                     "final policy": "150: hops then falls, 100 steps, 1.30 m"}]
    assert lesson.policy(measured, 0) == "950: standing, 997 steps, 0.40 m"
