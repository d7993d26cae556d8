"""Lesson 3's helpers: the plain PER reference equals the buffer, the probe measures what it says, and
the tables say what the runs hold (on made-up runs whose answers are known)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest
import torch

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


def _run(seed: int, means: list[float], algo: str = "ddpg", final_q: float = 10.0, **fields) -> RunResult:
    """A complete run with these evaluation means (every 2,000 steps) and a log whose last mean Q is ``final_q``."""
    config = TrainConfig(algo=algo, seed=seed, total_steps=2_000 * len(means), **fields)
    run = RunResult(config=config.to_dict(), status="complete")
    for k, m in enumerate(means):
        run.add_evaluation(2_000 * (k + 1), np.full(10, m))
    run.log = {"step": [1_000.0 * (k + 1) for k in range(2 * len(means))],
               "mean_q": [1.0] * (2 * len(means) - 1) + [final_q]}
    return run


class _Actor:
    def __init__(self, values):
        self.values = values

    def __call__(self, obs):
        return torch.as_tensor(np.resize(self.values, (obs.shape[0], 1)), dtype=torch.float32)


class _Agent:
    def __init__(self, values):
        self.actor = _Actor(values)


def test_the_probe_tells_bang_bang_from_pinned_and_weighs_the_falls():
    buffer = PrioritizedReplayBuffer(100, 2, 1, alpha=1.0, seed=0)
    for k in range(20):
        buffer.add(np.zeros(2), np.zeros(1), 1.0, np.zeros(2), k in (9, 19))
    buffer.update_priorities(np.arange(20), np.where(np.arange(20) == 19, 7.0, 1.0))  # the last fall: 7 times
    probe = lp.TrapProbe(warmup=10, every=10, snapshot_steps=(20,))
    probe(5, _Agent([1.0]), buffer)  # in the warm-up: not probed
    probe(10, _Agent([1.0, -1.0]), buffer)  # bang-bang: saturated, not one-sided
    probe(15, _Agent([1.0]), buffer)  # not a probe step
    probe(20, _Agent([-1.0]), buffer)  # pinned at the lower bound
    assert probe.step == [10, 20]
    assert probe.abs_mu == pytest.approx([1.0, 1.0]) and probe.one_sided == pytest.approx([0.0, 1.0])
    p = np.ones(20) + 1e-6
    p[19] = 7.0 + 1e-6  # p = |delta| + eps, alpha = 1
    assert probe.terminal_fraction[-1] == pytest.approx(2 / 20)
    assert probe.terminal_share[-1] == pytest.approx((p[9] + p[19]) / p.sum())  # 8 of 26: more than its 2 of 20
    assert set(probe.snapshots) == {20} and probe.snapshots[20]["priority"] == pytest.approx(p)
    assert probe.snapshots[20]["terminated"].tolist() == [float(k in (9, 19)) for k in range(20)]
    uniform = lp.TrapProbe(warmup=0, every=1)
    plain = ReplayBuffer(10, 2, 1)
    plain.add(np.zeros(2), np.zeros(1), 1.0, np.zeros(2), False)
    uniform(1, _Agent([0.5]), plain)
    assert uniform.abs_mu == [0.5] and uniform.terminal_share == []  # no priorities to measure


def test_the_probe_reads_only_the_newest_thousand_states():
    buffer = ReplayBuffer(3_000, 1, 1)
    for k in range(2_000):
        buffer.add(np.full(1, k), np.zeros(1), 1.0, np.zeros(1), False)

    class Echo:  # the actor's output is its input's sign: -1 for the oldest 1,000 states, +1 for the newest
        actor = staticmethod(lambda obs: torch.sign(obs - 999.5))

    probe = lp.TrapProbe(warmup=0, every=1)
    probe(1, Echo(), buffer)
    assert probe.one_sided == [1.0]


def test_seed_rows_give_each_seed_in_order():
    ddpg = [_run(s, [10, 1000], final_q=90.0 + s) for s in range(3)]
    per = [_run(0, [30, 9], algo="ddpg_per", final_q=7.3), _run(1, [20, 9], algo="ddpg_per"),
           _run(2, [20, 583], algo="ddpg_per")]
    rows = lp.seed_rows("PyBullet", {"DDPG": ddpg, "DDPG + PER": per, "missing": []})
    assert rows[0] == {"simulator": "PyBullet", "runs": "DDPG", "seeds": "0, 1, 2",
                       "first ≥ 100 at step": "4,000, 4,000, 4,000", "first 1000 at step": "4,000, 4,000, 4,000",
                       "best": "1000, 1000, 1000", "final": "1000, 1000, 1000",
                       "mean Q at the end": "90.0, 91.0, 92.0", "reached 1000": "3 of 3"}
    assert rows[1]["first ≥ 100 at step"] == "–, –, 4,000" and rows[1]["first 1000 at step"] == "–, –, –"
    assert rows[1]["best"] == "30, 20, 583" and rows[1]["final"] == "9, 9, 583"
    assert rows[1]["mean Q at the end"] == "7.3, 10.0, 10.0" and rows[1]["reached 1000"] == "0 of 3"
    assert rows[2]["seeds"] == "" and rows[2]["reached 1000"] == "not committed yet"


PRESET_FIELDS = ("critic_decay_biases", "eval_repeat_starts", "final_init", "per_skip_newest", "updates_during_warmup")


def test_onebyone_groups_name_each_cell_of_the_grid():
    experiment = EXPERIMENTS["td3repo_onebyone"]
    runs = []
    for config in experiment.configs():
        on = sum(getattr(config, k) != getattr(TrainConfig(), k) for k in PRESET_FIELDS)
        run = RunResult(config=config.to_dict(), status="complete")
        for step in range(2_000, config.total_steps + 1, 2_000):
            run.add_evaluation(step, np.full(10, 10.0 * on))  # best: 10 per detail switched on
        runs.append(run)
    groups = lp.onebyone_groups(experiment, runs)
    assert list(groups) == ["defaults", "final_init=torch alone", "critic_decay_biases=True alone",
                            "updates_during_warmup=True alone", "per_skip_newest=True alone", "the whole preset",
                            "the preset without final_init", "the preset without critic_decay_biases",
                            "the preset without updates_during_warmup", "the preset without per_skip_newest"]
    assert [r.best for r in groups["defaults"]] == [0.0] * 3
    assert [r.best for r in groups["the whole preset"]] == [50.0] * 3
    assert [r.best for r in groups["the preset without per_skip_newest"]] == [40.0] * 3
    assert [r.seed for r in groups["the preset without final_init"]] == [0, 1, 2]
    assert [r.best for r in groups["critic_decay_biases=True alone"]] == [10.0] * 3
    assert lp.onebyone_groups(experiment, []) == {label: [] for label in groups}


def test_figures_draw(tmp_path):
    runs = [_run(s, [10, 1000, 300]) for s in range(2)]
    probe = lp.TrapProbe(warmup=0, every=1)
    probe.step, probe.abs_mu, probe.one_sided = [1, 2], [1.0, 0.9], [1.0, 0.1]
    probe.terminal_share, probe.terminal_fraction = [0.2, 0.1], [0.1, 0.05]
    fig = lp.plot_live({"DDPG + PER": runs[0], "DDPG": runs[1]}, {"DDPG + PER": probe, "DDPG": lp.TrapProbe(0, 1)})
    assert len(fig.axes) == 4 and len(fig.axes[3].lines) == 2  # the uniform run has no terminal shares
    fig.savefig(tmp_path / "live.png")
    p = np.concatenate([np.full(198, 0.1), [10.0, 10.0]])  # the top 1% (2 of 200) hold 20 of 39.8
    fig = lp.plot_priority_snapshots({100: {"priority": p, "terminated": np.zeros(200)}})
    assert fig.axes[0].get_title() == "step 100: top 1% hold 50% of the mass"
    fig.savefig(tmp_path / "snap.png")
    assert all((tmp_path / f).stat().st_size > 0 for f in ("live.png", "snap.png"))
