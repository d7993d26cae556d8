"""Experiment grids on a local Ray cluster: same run files as ``--jobs``, retries after a killed
worker (resuming from shared checkpoints), skip-existing, and the error without Ray."""

from __future__ import annotations

import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from ddpg_lib import RunResult, TrainConfig
from ddpg_lib.experiments import EXPERIMENTS, run_configs, run_file_path
from ddpg_lib.experiments.ray_runner import RayOptions

ray = pytest.importorskip("ray")


@pytest.fixture(scope="module")
def local_cluster():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def quick_grid() -> list[TrainConfig]:
    return EXPERIMENTS["figure1"].configs(seeds=[0], total_steps=300, eval_every=150, eval_episodes=1)


@pytest.mark.slow
def test_ray_grid_equals_the_jobs_grid_and_a_second_invocation_skips(local_cluster, tmp_path):
    configs = quick_grid()
    run_configs(configs, tmp_path / "jobs", jobs=2, progress=False)
    started = time.perf_counter()
    paths = run_configs(configs, tmp_path / "ray", progress=False, ray=RayOptions())
    ray_seconds = time.perf_counter() - started
    for config, path in zip(configs, paths):
        on_ray, local = RunResult.load(path), RunResult.load(run_file_path(config, tmp_path / "jobs"))
        assert on_ray.eval_steps == local.eval_steps
        np.testing.assert_array_equal(on_ray.eval_returns, local.eval_returns)  # bit for bit
        np.testing.assert_array_equal(on_ray.log["critic_loss"], local.log["critic_loss"])
    stamps = [p.stat().st_mtime_ns for p in paths]
    started = time.perf_counter()
    run_configs(configs, tmp_path / "ray", progress=False, ray=RayOptions())  # everything is done: no task
    assert [p.stat().st_mtime_ns for p in paths] == stamps
    assert time.perf_counter() - started < ray_seconds


@pytest.mark.slow
def test_a_killed_worker_is_retried_and_resumes_from_the_shared_checkpoint(local_cluster, tmp_path):
    config = TrainConfig(env_id="HopperBulletEnv-v0", algo="ddpg_per", total_steps=900, eval_every=300,
                         eval_episodes=1, warmup_steps=100, log_every=100, buffer_size=1000, checkpoint_every=100)
    reference = run_configs([config], tmp_path / "local", jobs=1, progress=False)[0]
    shared = tmp_path / "shared"
    shared.mkdir()
    killed = []

    def kill_worker_after_first_checkpoint():
        deadline = time.monotonic() + 120
        while not list(shared.glob("*.ckpt")) and time.monotonic() < deadline:
            time.sleep(0.05)
        done = subprocess.run(["pkill", "-9", "-f", "ray::train_task"], capture_output=True)
        killed.append(done.returncode == 0)

    killer = threading.Thread(target=kill_worker_after_first_checkpoint)
    killer.start()
    path = run_configs([config], tmp_path / "ray", progress=False,
                       ray=RayOptions(checkpoint_dir=str(shared), retries=2))[0]
    killer.join()
    assert killed == [True], "no worker was running to kill"
    np.testing.assert_array_equal(RunResult.load(path).eval_returns, RunResult.load(reference).eval_returns)


def test_without_ray_the_error_says_how_to_install_it(monkeypatch, tmp_path):
    from ddpg_lib.experiments.ray_runner import run_on_ray

    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(ImportError, match=r'pip install "ddpg-lib\[ray\]"'):
        run_on_ray(quick_grid()[:1], [tmp_path / "x.json"])
