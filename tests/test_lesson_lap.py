"""Lesson 06's figures, tables and sentences, from synthetic run files."""

from __future__ import annotations

import numpy as np
import pytest

from ddpg_lib.experiments import get_experiment
from ddpg_lib.lessons import lap as lesson
from ddpg_lib.run.config import TrainConfig
from ddpg_lib.run.results import RunResult

PENDULUM, HOPPER = "InvertedPendulumBulletEnv-v0", "HopperBulletEnv-v0"


@pytest.fixture(autouse=True)
def full_mode(monkeypatch):
    monkeypatch.delenv("DDPG_LIB_QUICK", raising=False)


def _run(algo: str, seed: int, means: list[float], env_id: str = PENDULUM, total_steps: int = 100_000,
         lengths: list[float] | None = None) -> RunResult:
    run = RunResult(config=TrainConfig(env_id=env_id, algo=algo, seed=seed, total_steps=total_steps).to_dict(),
                    status="complete")
    for k, m in enumerate(means):
        run.add_evaluation(2_000 * (k + 1), np.array([m, m]))
    run.log["step"] = [1_000.0 * (k + 1) for k in range(len(lengths or []))]
    run.log["episode_length_mean"] = list(lengths or [])
    return run


def test_live_reading_finds_the_committed_continuation():
    live = {"ddpg_lap": _run("ddpg_lap", 0, [20.0, 30.0, 76.0], total_steps=6_000, lengths=[40.0, 9.0])}
    committed = [_run("ddpg_lap", 0, [20.0, 30.0, 76.0, 300.0, 550.0]), _run("ddpg_lap", 1, [900.0])]
    text = lesson.live_reading(live, get_experiment("lap"), committed)
    assert "**DDPG + LAP**, live (6,000 steps): best 76, last training episodes 9 steps long: it is still in the trap" \
        in text
    assert "repeats these 3 evaluations exactly and goes on: its first evaluation above 100 comes at step 8,000" in text
    assert "its best is 550 (step 10,000)" in text
    other = [_run("ddpg_lap", 0, [25.0, 30.0, 76.0, 90.0])]
    text = lesson.live_reading(live, get_experiment("lap"), other)
    assert "(same settings): it never evaluates above 100" in text and "repeats" not in text
    assert "committed" not in lesson.live_reading(live, get_experiment("lap"), [])


def _grid(pendulum: dict[str, list[float]], hopper_best: dict[str, list[float]],
          hopper_final: dict[str, list[float]]) -> list[RunResult]:
    runs = []
    for algo, values in pendulum.items():
        runs += [_run(algo, s, [v]) for s, v in enumerate(values)]
    for algo, values in hopper_best.items():
        runs += [_run(algo, s, [v, f], env_id=HOPPER) for s, (v, f) in enumerate(zip(values, hopper_final[algo]))]
    return runs


def test_what_the_runs_say_states_worse_and_better_plainly():
    runs = _grid({"ddpg": [1000.0] * 3, "ddpg_per": [30.0, 40.0, 600.0], "ddpg_lap": [550.0, 550.0, 740.0],
                  "ddpg_pal": [1000.0, 290.0, 400.0]},
                 {a: [1000.0, 950.0, 900.0] for a in lesson.ALGOS},
                 {"ddpg": [170.0, 130.0, 180.0], "ddpg_per": [140.0, 920.0, 770.0], "ddpg_lap": [900.0, 880.0, 875.0],
                  "ddpg_pal": [540.0, 880.0, 900.0]})
    text = lesson.what_the_runs_say(get_experiment("lap"), runs)
    assert "DDPG + LAP does worse than DDPG: DDPG + LAP 613 (550, 550, 740) against DDPG 1000" in text
    assert "DDPG + PER is lower than, but not clearly different from, DDPG" in text
    assert "DDPG + LAP does better than DDPG: DDPG + LAP 885 (900, 880, 875) against DDPG 160" in text
    assert "Welch's p < 0.001" in text
    assert "DDPG + PER 1 and 0" in text  # seeds leaving the trap and reaching 1000
    assert "every committed seed" not in text
    more = runs + [_run("ddpg", s, [900.0, 900.0], env_id=HOPPER) for s in (3, 4, 5)]
    more += [_run("ddpg_lap", s, [900.0, 150.0], env_id=HOPPER) for s in (3, 4, 5)]
    text = lesson.what_the_runs_say(get_experiment("lap"), more)
    assert "final evaluation over every committed seed**: DDPG 530 (6 seeds)" in text
    assert "With every seed the gap shrinks and is no longer clear." in text
    assert lesson.what_the_runs_say(get_experiment("lap"), []) == "Not every algorithm has committed runs yet."
    solved = _grid({a: [1000.0] * 3 for a in lesson.ALGOS}, {a: [900.0, 950.0, 1000.0] for a in lesson.ALGOS},
                   {a: [100.0, 200.0, 300.0] for a in lesson.ALGOS})
    assert "DDPG + LAP ties with DDPG: DDPG + LAP 1000" in lesson.what_the_runs_say(get_experiment("lap"), solved)


def test_seed_table_compares_with_ddpg_per_metric():
    cells = {"DDPG": [_run("ddpg", s, [1000.0, 100.0 + s]) for s in range(3)],
             "DDPG + LAP": [_run("ddpg_lap", s, [500.0 + s, 400.0]) for s in range(3)], "DDPG + PAL": []}
    table = lesson.seed_table(cells)
    assert "| DDPG | 0, 1, 2 | 1000, 1000, 1000 | 1000 | 100, 101, 102 | 101 | -, - | -, - |" in table
    assert "| DDPG + LAP | 0, 1, 2 | 500, 501, 502 | 501 | 400, 400, 400 | 400 | < 0.001, 0.00 | < 0.001, 1.00 |" \
        in table
    assert "DDPG + PAL" not in table


def test_figures_use_human_labels():
    import matplotlib

    matplotlib.use("Agg")
    live = {"ddpg_lap": _run("ddpg_lap", 0, [10.0, 20.0], lengths=[9.0, 9.0]),
            "ddpg_pal": _run("ddpg_pal", 0, [10.0, 30.0], lengths=[9.0, 12.0])}
    fig = lesson.plot_live_runs(live)
    assert fig.axes[0].get_legend_handles_labels()[1] == ["DDPG + LAP", "DDPG + PAL", "trap line (100)"]
    grid = np.linspace(-1.0, 1.0, 5)
    fig = lesson.plot_expected_gradients(["uniform MSE", "LAP"], lambda q, scheme: q, grid, mean=0.0)
    assert fig.axes[0].get_legend_handles_labels()[1] == ["uniform MSE", "LAP", "mean of the targets"]
    td = np.array([-2.0, 0.5, 3.0])
    fig = lesson.plot_sampled_gradients(td, td / 3, {"LAP": td / 3}, draws=10)
    assert fig.axes[0].get_legend_handles_labels()[1] == ["exact: P(i) dH/dδ_i", "LAP, mean of 10 batches"]


def test_lap_panels_and_behaviour_table():
    runs = [_run("ddpg_lap", s, [10.0 * s]) for s in range(4)]
    panels = lesson.lap_panels(get_experiment("lap"), runs)
    assert list(panels) == ["InvertedPendulum"]
    assert [r.seed for r in panels["InvertedPendulum"]["DDPG + LAP"]] == [0, 1, 2]
    measured = RunResult(config=TrainConfig(env_id=HOPPER, algo="ddpg_pal", seed=4).to_dict(), status="complete")
    measured.add_evaluation(2_000, np.array([900.0]), np.array([1000]), np.array([0.3]), {"alive": np.array([1000.0])})
    table = lesson.behaviour_table(get_experiment("lap"), runs + [measured])
    assert "| DDPG + PAL | 4 | 900.0 | standing | 1000 | 0.3 |" in table
