"""A run's files: one place names them (``RunFiles``), and every writer and reader uses it."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from ddpg_lib import TrainConfig, train
from ddpg_lib.experiments import run_file_path, run_id
from ddpg_lib.run.run_files import RunFiles


def test_the_files_of_a_run_lie_beside_its_run_file(tmp_path):
    files = RunFiles(tmp_path / "Hopper-v5__ddpg__seed0.json")
    assert files.run_id == "Hopper-v5__ddpg__seed0"
    assert files.checkpoint == tmp_path / "Hopper-v5__ddpg__seed0.ckpt"
    assert files.lock == tmp_path / "Hopper-v5__ddpg__seed0.lock"
    assert files.best_actor == tmp_path / "Hopper-v5__ddpg__seed0.best_actor.pt"
    assert RunFiles(str(files.run_file)) == files  # a str path is the same run
    assert files.in_folder(tmp_path / "shared").checkpoint == tmp_path / "shared" / "Hopper-v5__ddpg__seed0.ckpt"
    with pytest.raises(dataclasses.FrozenInstanceError):
        files.run_file = tmp_path / "other.json"  # type: ignore[misc]


def test_a_results_folder_keeps_its_run_files_in_runs(tmp_path):
    config = TrainConfig(seed=3)
    files = RunFiles.in_results(tmp_path, run_id(config))
    assert files.run_file == tmp_path / "runs" / f"{run_id(config)}.json" == run_file_path(config, tmp_path)


@pytest.mark.parametrize("bad, error", [("run", ValueError), ("run.ckpt", ValueError), (".json", ValueError),
                                        (3, TypeError), (None, TypeError)])
def test_a_run_file_must_be_a_json_path(bad, error):
    with pytest.raises(error, match="run_file"):
        RunFiles(bad)


@pytest.mark.parametrize("bad", ["", "sub/run", "../run", 7])
def test_a_run_id_is_a_plain_file_name(tmp_path, bad):
    with pytest.raises(ValueError, match="run_id"):
        RunFiles.in_results(tmp_path, bad)


def test_train_names_a_run_path_that_is_no_json_file_before_writing_anything(tmp_path):
    with pytest.raises(ValueError, match=r"run_path must name a \.json file.*run\.out"):
        train(TrainConfig(total_steps=10), run_path=tmp_path / "run.out", progress=False)
    assert list(Path(tmp_path).iterdir()) == []
