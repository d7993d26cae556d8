"""Lessons 2 and 3's helpers: the plain PER reference equals the buffer, and the generated sentences
and tables say what the runs hold (on made-up runs whose answers are known)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest

from ddpg_lib import PrioritizedReplayBuffer, ReplayBuffer, RunResult, TrainConfig
from ddpg_lib.core.replay import plain_add, plain_sample, plain_update_priorities
from ddpg_lib.experiments import EXPERIMENTS
from ddpg_lib.lessons import pendulum as lp

# -- the plain reference of PER's add, update and sample ------------------------------------------------


def _filled_buffer(n: int, alpha: float, seed: int = 0) -> tuple[PrioritizedReplayBuffer, np.ndarray, float]:
    """A buffer of ``n`` transitions with random priorities, and the same priorities kept plainly."""
    rng = np.random.default_rng(seed)
    buffer = PrioritizedReplayBuffer(4 * n, 3, 1, alpha=alpha, seed=seed)
    stored, max_priority = np.zeros(4 * n), 1.0
    for k in range(n):
        slot = buffer.add(rng.standard_normal(3), rng.uniform(-1, 1, 1), 1.0, rng.standard_normal(3), k % 7 == 0)
        plain_add(stored, slot, max_priority, alpha)
        if k % 5 == 4:  # an update every few transitions, as training does
            idx = rng.integers(0, k + 1, size=6)
            td = rng.standard_normal(6) * rng.choice([0.1, 3.0, 30.0])
            buffer.update_priorities(idx, td)
            max_priority = plain_update_priorities(stored, idx, td, alpha, buffer.eps, max_priority)
    return buffer, stored[:n], max_priority


@pytest.mark.parametrize("alpha", [0.0, 0.6, 1.0])
def test_plain_add_and_update_store_what_the_buffer_stores(alpha):
    buffer, stored, max_priority = _filled_buffer(300, alpha)
    np.testing.assert_allclose(buffer.priorities(), stored, rtol=1e-12)
    assert max_priority == pytest.approx(buffer.max_priority)


def test_plain_update_lets_the_last_write_win():
    stored = np.zeros(3)
    plain_update_priorities(stored, [1, 1], [5.0, 2.0], alpha=1.0, eps=0.0, max_priority=1.0)
    assert stored.tolist() == [0.0, 2.0, 0.0]


@pytest.mark.parametrize("beta", [0.0, 0.4, 1.0])
def test_plain_sample_draws_and_weighs_as_the_buffer_does(beta):
    buffer, stored, _ = _filled_buffer(500, alpha=0.6, seed=1)
    uniforms = np.random.default_rng(0)
    uniforms.bit_generator.state = buffer.rng.bit_generator.state  # the draws the buffer is about to make
    expected_idx, expected_w = plain_sample(stored, uniforms.random(64), beta)
    batch = buffer.sample(64, beta=beta)
    np.testing.assert_array_equal(batch.indices, expected_idx)
    np.testing.assert_allclose(batch.weights, expected_w, rtol=1e-5)
    assert (batch.weights <= 1.0).all() and (beta > 0 or (batch.weights == 1.0).all())


def test_plain_sample_is_stratified_and_weighs_by_the_smallest_priority():
    stored = np.array([1.0, 0.5, 0.5, 2.0])  # total 4: with B = 4 each segment is one unit of mass
    idx, weights = plain_sample(stored, np.full(4, 0.5), beta=1.0)  # s = 0.5, 1.5, 2.5, 3.5
    assert idx.tolist() == [0, 2, 3, 3]
    # w_i = (N P(i))^-1 / max_j (N P(j))^-1 = min_j q_j / q_i
    np.testing.assert_allclose(weights, [0.5, 1.0, 0.25, 0.25])


# -- made-up runs --------------------------------------------------------------------------------------


def _run(seed: int, means: list[float], algo: str = "ddpg", mean_q: list[float] | None = None,
         lengths: list[float] | None = None, **fields) -> RunResult:
    """A complete run with these evaluation means (every 2,000 steps) and, per 1,000 steps, this mean Q."""
    config = TrainConfig(algo=algo, seed=seed, total_steps=2_000 * len(means), **fields)
    run = RunResult(config=config.to_dict(), status="complete")
    for k, m in enumerate(means):
        run.add_evaluation(2_000 * (k + 1), np.full(10, m))
    q = mean_q if mean_q is not None else [10.0] * (2 * len(means))
    run.log = {"step": [1_000.0 * (k + 1) for k in range(len(q))], "mean_q": list(q),
               "critic_loss": [1.0] * len(q), "episode_length_mean": list(lengths or [100.0] * len(q))}
    run.wall_time = 60.0 * (seed + 1)
    return run


def test_seed_lines_fall_lines_and_wall_time_say_what_the_runs_did():
    runs = [_run(0, [10, 1000, 1000, 300, 200]), _run(1, [10, 50, 1000, 1000, 1000]), _run(2, [10, 20, 30, 40, 50])]
    assert lp.seed_lines(runs).splitlines() == [
        "- seed 0: best 1000 (first 1000 at step 4,000), final 200",
        "- seed 1: best 1000 (first 1000 at step 6,000), final 1000",
        "- seed 2: best 50 (never 1000), final 50"]
    falls = lp.fall_lines(runs)
    assert falls.startswith("2 of 3 seeds reached 1000; 1 of them later fell below 500")
    assert "- seed 0: 1000 from step 4,000" in falls and "below 500 from step 8,000 on" in falls
    assert "seed 1:" not in falls
    assert lp.wall_time_line(runs) == ("each run took 1.0–3.0 minutes of wall time (3 runs of 10,000 steps, "
                                       "as their run files record).")


def test_overestimation_is_named_only_above_the_bound():
    below = [_run(0, [1000], mean_q=[50.0, 99.0])]
    above = below + [_run(2, [1000], mean_q=[50.0, 109.3])]
    assert "No seed went above the bound" in lp.overestimation_line(below)
    text = lp.overestimation_line(above)
    assert "seed 2 109.3 (step 2,000)" in text and "Seed 2 went above the bound" in text
    assert "overestimation" in text and "Seed 0 went" not in text


PRESET_FIELDS = ("critic_decay_biases", "eval_repeat_starts", "final_init", "per_skip_newest", "updates_during_warmup")


def _grid_runs(algo: str, bests: dict[tuple, list[float]]) -> list[RunResult]:
    """Runs of the one-at-a-time grid whose cell (the preset fields it switches on) has these maxima."""
    runs = []
    experiment = EXPERIMENTS["td3repo_onebyone_ddpg" if algo == "ddpg" else "td3repo_onebyone"]
    for config in experiment.configs():
        on = tuple(sorted(k for k in PRESET_FIELDS if getattr(config, k) != getattr(TrainConfig(), k)))
        like = bests.get(PRESET_FIELDS, bests[()]) if len(on) >= 4 else bests[()]  # unlisted cells: like the preset
        best = bests.get(on, like)[config.seed]                                   # (off cells) or the defaults
        run = RunResult(config=config.to_dict(), status="complete")
        for step in range(2_000, 40_001, 2_000):
            run.add_evaluation(step, np.full(10, best * step / 40_000))
        runs.append(run)
    return runs


def test_the_one_at_a_time_verdict_names_the_detail_that_costs_both_ways():
    preset = PRESET_FIELDS
    without_bias = tuple(k for k in preset if k != "critic_decay_biases")
    bests = {(): [1000, 1000, 1000], ("critic_decay_biases",): [500, 400, 1000], preset: [500, 500, 500],
             without_bias: [1000, 1000, 1000]}
    runs = _grid_runs("ddpg", bests)
    experiment = EXPERIMENTS["td3repo_onebyone_ddpg"]
    grid = lp.one_at_a_time(experiment, runs)
    assert grid.complete and grid.defaults == (1000, 1000, 1000) and grid.preset == (500, 500, 500)
    verdict = lp.detail_verdict(grid, 1000, "reach 1000")
    assert verdict.startswith("With the defaults 3 of 3 seeds reach 1000, with the whole preset 0 of 3.")
    assert ("**critic_decay_biases=True** costs it both ways: alone 1 of 3 (defaults 3), the preset without it "
            "3 of 3 (whole preset 0)") in verdict
    assert "final_init=torch moves" not in verdict and "final_init, updates_during_warmup, per_skip_newest change " \
        "nothing for this algorithm" in verdict  # equal to the defaults' runs: they move nothing
    report = lp.one_at_a_time_report(experiment, runs, 1000, "reach 1000")
    assert "| critic_decay_biases=True alone | 500, 400, 1000 | 1 of 3 |" in report
    assert "Not there yet" in lp.one_at_a_time_report(experiment, runs[:-1], 1000, "reach 1000")


def test_a_detail_that_changes_nothing_is_said_to():
    runs = _grid_runs("ddpg", {(): [1000, 1000, 1000]})
    grid = lp.one_at_a_time(EXPERIMENTS["td3repo_onebyone_ddpg"], runs)
    assert set(grid.identical_to_defaults) == {"final_init", "critic_decay_biases", "updates_during_warmup",
                                               "per_skip_newest"}
    assert "no single detail moves the count" in lp.detail_verdict(grid, 1000, "reach 1000")


# -- lesson 3: the probe and the committed comparison ---------------------------------------------------


class _Actor:
    def __init__(self, values):
        self.values = values

    def __call__(self, obs):
        import torch

        return torch.as_tensor(np.resize(self.values, (obs.shape[0], 1)), dtype=torch.float32)


class _Agent:
    def __init__(self, values):
        self.actor = _Actor(values)


def test_the_probe_tells_bang_bang_from_pinned():
    buffer = PrioritizedReplayBuffer(100, 2, 1, seed=0)
    for k in range(20):
        buffer.add(np.zeros(2), np.zeros(1), 1.0, np.zeros(2), k == 19)
    probe = lp.TrapProbe(warmup=10, every=10, snapshot_steps=(20,))
    probe(10, _Agent([1.0, -1.0]), buffer)  # bang-bang: saturated, not one-sided
    probe(15, _Agent([1.0]), buffer)  # not a probe step
    probe(20, _Agent([-1.0]), buffer)  # pinned at the lower bound
    assert probe.step == [10, 20]
    assert probe.abs_mu == pytest.approx([1.0, 1.0]) and probe.one_sided == pytest.approx([0.0, 1.0])
    assert probe.saturated_share() == 1.0 and probe.pinned_share() == 0.5 and probe.last_pinned_step() == 20
    assert probe.terminal_fraction[-1] == pytest.approx(1 / 20) and probe.terminal_share[-1] == pytest.approx(1 / 20)
    assert set(probe.snapshots) == {20} and probe.snapshots[20]["priority"].shape == (20,)
    uniform = lp.TrapProbe(warmup=0, every=1)
    plain = ReplayBuffer(10, 2, 1)
    plain.add(np.zeros(2), np.zeros(1), 1.0, np.zeros(2), False)
    uniform(1, _Agent([0.5]), plain)
    assert uniform.abs_mu == [0.5] and uniform.terminal_share == []  # no priorities to measure


def test_trap_lines_seed_table_and_comparison():
    ddpg = [_run(s, [10, 1000]) for s in range(3)]
    per = [_run(0, [30, 9], algo="ddpg_per"), _run(1, [20, 9], algo="ddpg_per"), _run(2, [20, 583], algo="ddpg_per")]
    lines = lp.trap_lines({"DDPG": ddpg, "DDPG + PER": per}).splitlines()
    assert lines[1].startswith("- **DDPG + PER**: 1 of 3 seeds leave the trap (an evaluation at or above 100, "
                               "first at steps 4,000); 0 reach 1000")
    assert "best evaluations 30, 20, 583, final ones 9, 9, 583" in lines[1]
    assert lp.trap_lines({"DDPG": ddpg, "missing": []}).splitlines()[1] == (
        "- **missing**: no committed runs of this cell on the simulator shown yet.")
    assert "No committed runs of this cell" in lp.committed_answer("What the runs did", {"missing": []})
    table = lp.seed_table({"DDPG": ddpg, "DDPG + PER": per})
    assert "| DDPG + PER | –, –, 4,000 | 30, 20, 583 | 9, 9, 583 | 0 of 3 |" in table and "95%" not in table
    line = lp.comparison_line("DDPG", ddpg, "DDPG + PER", per)
    assert "P(DDPG + PER > DDPG) = 0.00 over 9 pairs of seeds" in line and "Fisher's exact p = 0.40" in line
    assert "Welch p = " in line and "allow gives p = 0.10" in line
    control = [_run(s, [10, 300], algo="ddpg_per", alpha=0.0) for s in range(3)]
    assert lp.trap_evidence(ddpg, per, control).startswith(
        "Seeds that left the trap: uniform replay (DDPG) 3 of 3, the α = 0 control 3 of 3, PER 1 of 3. The control")
    assert "does not come from the prioritisation" in lp.trap_evidence(ddpg, per, per)
    assert "no verdict" in lp.trap_evidence(ddpg, per, [])


def test_continuation_line_checks_the_shared_evaluations():
    live = _run(0, [10, 20])
    full = _run(0, [10, 20, 30, 150])
    assert lp.continuation_line("DDPG", live, [full]).endswith(
        "after step 4,000 it first evaluates at or above 100 at step 8,000 (150).")
    other = _run(0, [10, 25, 30, 150])
    assert "same settings but differs" in lp.continuation_line("DDPG", live, [other])
    shorter_warmup = _run(0, [10, 20, 30, 150], warmup_steps=500)
    assert "settings differ from the committed run's (warmup_steps)" in lp.continuation_line(
        "DDPG", live, [shorter_warmup])
    assert "No committed run of seed 0" in lp.continuation_line("DDPG", live, [])


def test_figures_draw(tmp_path):
    runs = [_run(s, [10, 1000, 300], lengths=[9, 9, 500, 1000, 100, 80]) for s in range(2)]
    lp.plot_training_logs(runs).savefig(tmp_path / "logs.png")
    probe = lp.TrapProbe(warmup=0, every=1)
    probe.step, probe.abs_mu, probe.one_sided = [1, 2], [1.0, 0.9], [1.0, 0.1]
    probe.terminal_share, probe.terminal_fraction = [0.2, 0.1], [0.1, 0.05]
    lp.plot_live({"DDPG + PER": runs[0]}, {"DDPG + PER": probe}).savefig(tmp_path / "live.png")
    snap = {"priority": np.linspace(0.1, 1, 200), "terminated": np.zeros(200)}
    lp.plot_priority_snapshots({100: snap}).savefig(tmp_path / "snap.png")
    assert all((tmp_path / f).stat().st_size > 0 for f in ("logs.png", "live.png", "snap.png"))


def test_committed_experiment_with_no_runs_on_either_simulator_says_so(capsys):
    from ddpg_lib.lessons.committed import committed_experiment

    assert committed_experiment("td3repo_onebyone_ddpg", "InvertedPendulum-v5", []).name == \
        "td3repo_onebyone_ddpg_mujoco"
    assert capsys.readouterr().out.startswith(
        "No committed runs of td3repo_onebyone_ddpg on either simulator yet: python -m ddpg_lib reproduce "
        "td3repo_onebyone_ddpg --simulator mujoco makes")
