"""The two simulators: task ids, MuJoCo twins of the experiments, and run files that name their simulator."""

from __future__ import annotations

import json

import pytest

from ddpg_lib.__main__ import main
from ddpg_lib.experiments import EXPERIMENTS, experiment_configs, experiment_names, reproduce
from ddpg_lib.experiments.grids import MUJOCO_SUFFIX, mujoco_twin
from ddpg_lib.run.tasks import MUJOCO_EQUIVALENT, on_simulator, simulator_of


@pytest.mark.parametrize(("env_id", "simulator"), [("HopperBulletEnv-v0", "pybullet"), ("Hopper-v5", "mujoco"),
                                                   ("InvertedPendulum-v5", "mujoco"), ("Hopper-v4", "mujoco"),
                                                   ("Pendulum-v1", "other"), ("LunarLanderContinuous-v3", "other")])
def test_simulator_of_names_the_simulator(env_id, simulator):
    assert simulator_of(env_id) == simulator


def test_on_simulator_maps_the_report_tasks_both_ways_and_refuses_the_rest():
    for bullet, mujoco in MUJOCO_EQUIVALENT.items():
        assert on_simulator(bullet, "mujoco") == mujoco and on_simulator(mujoco, "pybullet") == bullet
        assert on_simulator(bullet, "pybullet") == bullet and on_simulator(mujoco, "mujoco") == mujoco
    with pytest.raises(ValueError, match="simulator must be one of"):
        on_simulator("Hopper-v5", "bullet")
    with pytest.raises(ValueError, match="no mujoco twin"):
        on_simulator("AntBulletEnv-v0", "mujoco")


@pytest.mark.parametrize("name", [n for n in EXPERIMENTS if not n.endswith(MUJOCO_SUFFIX)])
def test_every_experiment_has_a_mujoco_twin_with_the_same_grid(name):
    experiment, twin = EXPERIMENTS[name], EXPERIMENTS[name + MUJOCO_SUFFIX]
    assert twin == mujoco_twin(experiment) and twin.simulator == "mujoco" and experiment.simulator == "pybullet"
    ours, theirs = experiment_configs(name), experiment_configs(twin.name)
    assert len(ours) == len(theirs)
    for a, b in zip(ours, theirs):
        assert b.env_id == MUJOCO_EQUIVALENT[a.env_id]
        assert {**a.to_dict(), "env_id": b.env_id} == b.to_dict()
    assert twin.report_returns is None and twin.report_outcomes is None  # the report ran PyBullet
    assert twin.runs_of == (None if experiment.runs_of is None else experiment.runs_of + MUJOCO_SUFFIX)


def test_experiment_names_on_mujoco():
    assert experiment_names("all", "mujoco") == ("table1_mujoco", "figure1_mujoco")
    assert experiment_names("lap", "mujoco") == experiment_names("lap_mujoco", "mujoco") == ("lap_mujoco",)
    with pytest.raises(ValueError, match="simulator must be one of"):
        experiment_names("lap", "isaac")


def test_reproduce_on_one_task_of_the_mujoco_twin(tmp_path, monkeypatch):
    monkeypatch.setenv("DDPG_LIB_QUICK", "1")
    with pytest.raises(ValueError, match=r"env_id must be one of \['Hopper-v5', 'InvertedPendulum-v5'\]"):
        reproduce("table1", simulator="mujoco", env_id="HopperBulletEnv-v0", out_dir=tmp_path, progress=False)
    assert not (tmp_path / "runs").exists()  # refused before anything ran
    assert main(["reproduce", "table1", "--simulator", "mujoco", "--env-id", "InvertedPendulum-v5",
                 "--total-steps", "300", "--jobs", "1", "--out", str(tmp_path), "--no-progress"]) == 0
    files = sorted(p.name for p in (tmp_path / "runs").glob("*.json"))
    assert len(files) == 2 and all(f.startswith("InvertedPendulum-v5__") for f in files)
    for f in files:
        data = json.loads((tmp_path / "runs" / f).read_text())
        assert data["simulator"] == "mujoco" and data["versions"]["mujoco"]
    assert (tmp_path / "table1_mujoco" / "table.md").exists() and not (tmp_path / "table1").exists()


def _fake_run(env_id: str, algo: str, seed: int, best: float):
    import numpy as np

    from ddpg_lib import RunResult, TrainConfig

    run = RunResult(config=TrainConfig(env_id=env_id, algo=algo, seed=seed).to_dict(), status="complete")
    for step in range(2_000, 100_001, 2_000):
        run.add_evaluation(step, np.full(10, best * step / 100_000))
    return run


def test_both_simulators_name_what_is_committed_and_what_is_missing(capsys):
    from ddpg_lib.lessons.committed import both_simulators, cell_runs, missing_runs

    runs = [_fake_run(env, algo, seed, 100.0 * (seed + 1)) for env in ("InvertedPendulumBulletEnv-v0",
                                                                      "InvertedPendulum-v5")
            for algo in ("ddpg", "ddpg_per") for seed in (0, 1, 2)]
    runs += [_fake_run("HopperBulletEnv-v0", algo, seed, 900.0) for algo in ("ddpg", "ddpg_per") for seed in (0, 1, 2)]
    shown = both_simulators("table1_mujoco", runs)
    lines = capsys.readouterr().out.splitlines()
    assert shown["pybullet"].name == "table1" and shown["mujoco"].name == "table1_mujoco"
    assert lines[0] == "PyBullet: experiment table1, all 12 runs committed (results/table1/)."
    assert lines[1] == ("MuJoCo: experiment table1_mujoco, 6 of its 12 runs not committed yet (Hopper-v5__ddpg__seed0, "
                        "Hopper-v5__ddpg__seed1, Hopper-v5__ddpg__seed2 and 3 more); `python -m ddpg_lib reproduce "
                        "table1 --simulator mujoco` makes them.")
    mujoco = shown["mujoco"]
    assert [r.config["env_id"] for r in cell_runs(mujoco, runs, "pendulum", "ddpg")] == ["InvertedPendulum-v5"] * 3
    assert cell_runs(mujoco, runs, "hopper", "ddpg") == []
    assert missing_runs(mujoco, runs, seeds=(0,)) == ["Hopper-v5__ddpg__seed0",
                                                      "Hopper-v5__ddpg_per__beta-constant_0__seed0"]
    assert missing_runs(shown["pybullet"], runs, seeds=(0, 1, 2, 3)) == [
        f"{env}__{algo}__seed3" for env in ("InvertedPendulumBulletEnv-v0", "HopperBulletEnv-v0")
        for algo in ("ddpg", "ddpg_per__beta-constant_0")]


def test_a_grid_of_mujoco_alone_is_made_by_its_own_name():
    from ddpg_lib.experiments import get_experiment
    from ddpg_lib.lessons.committed import committed_line

    runs = [_fake_run("HalfCheetah-v5", "ddpg", seed, 500.0) for seed in (0, 1, 2)]
    line = committed_line(get_experiment("locomotion_mujoco"), runs)
    assert line == ("MuJoCo: experiment locomotion_mujoco, 9 of its 12 runs not committed yet "
                    "(HalfCheetah-v5__ddpg_per__beta-constant_0__seed0, "
                    "HalfCheetah-v5__ddpg_per__beta-constant_0__seed1, "
                    "HalfCheetah-v5__ddpg_per__beta-constant_0__seed2 and 6 more); `python -m ddpg_lib reproduce "
                    "locomotion_mujoco` makes them.")


def _runs_on_both_simulators():
    """Table 1's pendulum cells on both simulators: DDPG 1000 on PyBullet, 500 on MuJoCo; PER 50 / 150 / 250."""
    runs = []
    for env, ddpg_best in (("InvertedPendulumBulletEnv-v0", 1000.0), ("InvertedPendulum-v5", 500.0)):
        runs += [_fake_run(env, "ddpg", seed, ddpg_best) for seed in (0, 1, 2)]
        runs += [_fake_run(env, "ddpg_per", seed, 50.0 + 100 * seed) for seed in (0, 1, 2)]
    runs.append(_fake_run("InvertedPendulum-v5", "ddpg", 3, 1000.0))  # seed 3: outside the protocol's seeds
    return runs


def test_cross_simulator_rows_measure_each_simulator_alike():
    from ddpg_lib.experiments.crosssim import NOT_RUN, cross_simulator_rows

    rows = {r["finding"]: r for r in cross_simulator_rows(_runs_on_both_simulators())}
    ddpg = rows["DDPG reaches 1000 on the pendulum"]
    assert ddpg["PyBullet"] == "3 of 3 reach 1000; max 1000 ± 0 (1000, 1000, 1000)"
    assert ddpg["MuJoCo"] == "0 of 3 reach 1000; max 500 ± 0 (500, 500, 500)"  # seed 3 left out
    per = rows["DDPG + PER (β = 0) is trapped on the pendulum"]
    assert per["PyBullet"] == per["MuJoCo"] == "2 of 3 leave the trap (above 100); max 150 ± 100 (50, 150, 250)"
    assert rows["LAP does worse than DDPG on the pendulum"]["MuJoCo"] == NOT_RUN


def test_report_writes_the_cross_simulator_table_only_with_mujoco_runs(tmp_path):
    from ddpg_lib.experiments import report

    runs = _runs_on_both_simulators()
    for run in runs[:6]:  # PyBullet's alone first
        run.save(tmp_path / "runs" / f"{run.config['env_id']}_{run.config['algo']}_{run.seed}.json")
    report(tmp_path)
    assert not (tmp_path / "crosssim").exists()
    for run in runs[6:]:
        run.save(tmp_path / "runs" / f"{run.config['env_id']}_{run.config['algo']}_{run.seed}.json")
    report(tmp_path)
    text = (tmp_path / "crosssim" / "table.md").read_text()
    assert "| DDPG reaches 1000 on the pendulum | seeds reaching 1000 | 3 of 3 reach 1000" in text
    assert "0 of 3 reach 1000; max 500 ± 0 (500, 500, 500) |" in text


def test_three_step_rows_measure_how_soon_on_the_pendulum_and_the_best_on_hopper():
    """Every pendulum run reaches 1000, so the pendulum's rows compare the step of the first 1000; a group in
    which a run never gets there is counted instead. The fake runs rise linearly to their best at step 100,000."""
    from ddpg_lib.experiments.crosssim import cross_simulator_rows

    def three_step(run):
        run.config = {**run.config, "n_step": 3}
        return run

    def rows(n3_bests):
        tasks = ("InvertedPendulum-v5", "Hopper-v5")
        runs = [_fake_run(env, "ddpg", seed, 1000.0) for env in tasks for seed in (0, 1, 2)]
        runs += [three_step(_fake_run(env, "ddpg", seed, best)) for env in tasks
                 for seed, best in zip((0, 1, 2), n3_bests)]
        return {r["finding"]: r["MuJoCo"] for r in cross_simulator_rows(runs)}

    found = rows((2000.0, 2000.0, 4000.0))  # the first 1000 at 50,000, 50,000, 26,000 against 100,000
    # Welch's t = -58000 / 8000 with 2 degrees of freedom (the n = 1 group does not vary): p = 0.018
    assert found["3-step returns help DDPG on the pendulum"] == "42000 vs 100000 (-58000, Welch p 0.018; 3 vs 3 seeds)"
    assert found["3-step returns help DDPG on Hopper"].startswith("2667 vs 1000 (+1667, Welch p ")  # the best
    assert found["3-step returns help DDPG + PER on the pendulum"] == "not run"
    assert rows((2000.0, 2000.0, 500.0))["3-step returns help DDPG on the pendulum"] == "2 of 3 vs 3 of 3 reach 1000"
