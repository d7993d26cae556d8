"""Seeds shown as seeds, and the interquartile mean, stratified bootstrap and performance profiles."""

from __future__ import annotations

import numpy as np
import pytest

from ddpg_lib.experiments.plotting import plot_performance_profiles
from ddpg_lib.experiments.statistics import (
    iqm,
    iqm_interval,
    iqm_rows,
    p_text,
    performance_profile,
    scores,
    seed_rows,
    stratified_resamples,
)
from ddpg_lib.run.config import TrainConfig
from ddpg_lib.run.results import RunResult


def _run(seed: int, means: list[float]) -> RunResult:
    run = RunResult(config=TrainConfig(env_id="HopperBulletEnv-v0", seed=seed).to_dict(), status="complete")
    for k, m in enumerate(means):
        run.add_evaluation(2_000 * (k + 1), np.array([m - 1.0, m + 1.0]))
    return run


def test_iqm_is_the_mean_of_the_middle_half():
    values = [100.0, 1.0, 7.0, 3.0, 5.0, 6.0, 4.0, 2.0, -50.0, 8.0]
    assert iqm(values) == pytest.approx(np.mean([2.0, 3.0, 4.0, 5.0, 6.0, 7.0]))  # two cut at each end
    assert iqm([3.0, 3.0, 3.0, 3.0]) == 3.0
    with pytest.raises(ValueError, match="empty"):
        iqm([])


def test_stratified_resamples_draw_each_tasks_runs_from_that_task_only():
    values = np.array([[1.0, 10.0], [2.0, 20.0], [3.0, 30.0]])  # 3 runs x 2 tasks
    resamples = stratified_resamples(values, n_resamples=500, seed=1)
    assert resamples.shape == (500, 3, 2)
    assert set(np.unique(resamples[:, :, 0])) <= {1.0, 2.0, 3.0}
    assert set(np.unique(resamples[:, :, 1])) <= {10.0, 20.0, 30.0}
    np.testing.assert_array_equal(resamples, stratified_resamples(values, n_resamples=500, seed=1))
    assert not np.array_equal(resamples, stratified_resamples(values, n_resamples=500, seed=2))
    with pytest.raises(ValueError, match="n_resamples"):
        stratified_resamples(values, n_resamples=0)


def test_a_95_percent_bootstrap_over_three_seeds_is_their_min_max():
    """Why the lessons show three seeds as they are: each all-equal resample has probability 1/27 > 2.5%."""
    point, low, high = iqm_interval([410.0, 880.0, 1000.0])
    assert (low, high) == (410.0, 1000.0)
    assert low <= point <= high


def test_iqm_interval_contains_the_iqm_and_narrows_with_more_runs():
    rng = np.random.default_rng(0)
    few, many = rng.normal(500, 100, 10), rng.normal(500, 100, 200)
    point, low, high = iqm_interval(few)
    assert low <= point <= high
    _, low_many, high_many = iqm_interval(many)
    assert high_many - low_many < high - low
    assert iqm_interval([5.0] * 6) == (5.0, 5.0, 5.0)
    with pytest.raises(ValueError, match="level"):
        iqm_interval(few, level=1.5)


def test_performance_profile_counts_runs_above_each_threshold():
    values = [100.0, 200.0, 300.0, 400.0]
    profile, low, high = performance_profile(values, [0.0, 150.0, 350.0, 400.0])
    np.testing.assert_allclose(profile, [1.0, 0.75, 0.25, 0.0])  # strictly above
    assert np.all(low <= profile) and np.all(profile <= high)
    assert np.all(np.diff(profile) <= 0)


def test_seed_rows_show_each_seed_and_mark_missing_ones():
    rows = seed_rows({"DDPG": [_run(0, [10.0, 900.0]), _run(2, [700.0])], "DDPG + PER": [_run(1, [50.0])]})
    assert rows[0] == {"": "DDPG", "seed 0": "900", "seed 1": "-", "seed 2": "700", "mean": "800.0"}
    assert rows[1]["seed 1"] == "50" and rows[1]["seed 0"] == "-"
    final = seed_rows({"DDPG": [_run(0, [10.0, 900.0, 300.0])]}, metric="final")
    assert final[0]["seed 0"] == "300"
    with pytest.raises(ValueError, match="metric"):
        scores([_run(0, [1.0])], metric="median")


def test_iqm_rows_and_profile_figure():
    import matplotlib

    matplotlib.use("Agg")
    cells = {"A": [_run(s, [100.0 * s, 50.0]) for s in range(10)], "B": []}
    rows = iqm_rows(cells)
    assert len(rows) == 1 and rows[0]["runs"] == "10"
    assert rows[0]["IQM of best [95% CI]"].startswith(f"{iqm([100.0 * s for s in range(10)]):.0f} [")
    assert rows[0]["IQM of final [95% CI]"] == "50 [50, 50]"
    fig = plot_performance_profiles(cells)
    assert len(fig.axes) == 2 and fig.axes[0].get_legend_handles_labels()[1] == ["A (10 runs)"]


def test_p_text():
    assert p_text(0.0261) == "0.026" and p_text(0.0001) == "< 0.001" and p_text(float("nan")) == "undefined"
