"""Lesson 04 (``notebooks/04_beta_schedules``) and its helpers (``ddpg_lib.lessons.beta``): the seed table and
the figure marks, and the claims the lesson's fixed text and solutions make about the committed runs of both
simulators and about its toy, checked by running the code they describe."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from ddpg_lib.core.replay import is_weights, sampling_probabilities
from ddpg_lib.core.schedules import parse_schedule
from ddpg_lib.experiments import FIGURE1_SCHEDULES, load_runs
from ddpg_lib.lessons.beta import LEAVES_TRAP, SOLVES, mark_warmup_and_trap, seeds_table
from ddpg_lib.lessons.committed import cell_runs, twins
from ddpg_lib.lessons.paths import find_results_dir
from ddpg_lib.run.results import RunResult


def _run(seed: int, means: list[float], warmup: int = 4_000, during: bool = False) -> RunResult:
    """A run evaluated every 2,000 steps with these mean returns."""
    config = {"seed": seed, "beta_schedule": "constant:0", "warmup_steps": warmup, "total_steps": 2_000 * len(means),
              "updates_during_warmup": during, "env_id": "InvertedPendulumBulletEnv-v0"}
    return RunResult(config=config, eval_steps=[2_000 * (k + 1) for k in range(len(means))],
                     eval_returns=np.array(means, dtype=float)[:, None], wall_time=120.0, eval_time=20.0)


# -- ddpg_lib.lessons.beta -----------------------------------------------------------------------------------

def test_seeds_table_marks_the_warmup_maxima_counts_both_outcomes_and_names_missing_cells():
    cells = {("PyBullet", "constant 0"): [_run(0, [30, 9, 9]), _run(1, [30, 9, 583]), _run(2, [9, 99.9, 1000])],
             ("PyBullet", "linear 0 → 0.1"): [_run(1, [30, 9, 9], during=True)],
             ("MuJoCo", "constant 0"): []}
    table = seeds_table(cells, report={("PyBullet", "constant 0"): "succeeded"})
    header, rule, first, second, third = table.strip().splitlines()
    assert header == ("| simulator | β schedule | seed 0 | seed 1 | seed 2 | leave the trap | reach 1000 "
                      "| the report |") and rule.count("---") == 8
    assert first == ("| PyBullet | constant 0 | 30 at 2,000 (warm-up) | 583 at 6,000 | 1000 at 6,000 | 2 of 3 "
                     "| 1 of 3 | succeeded |")
    # updates during the warm-up: the maximum at step 2,000 is a trained actor's; a missing seed reads "–"
    assert second == "| PyBullet | linear 0 → 0.1 | – | 30 at 2,000 | – | 0 of 1 | 0 of 1 | – |"
    assert third == "| MuJoCo | constant 0 | – | – | – | not committed | not committed | – |"


def test_seeds_table_without_a_report_and_the_warmup_boundary():
    """A maximum exactly at the warm-up's last step is the untrained actor's; one step later it is not."""
    table = seeds_table({("MuJoCo", "0"): [_run(0, [9, 50, 9], warmup=4_000)],
                         ("MuJoCo", "10,000"): [_run(0, [9, 50, 9], warmup=3_999)]}, setting="warm-up steps")
    header, _, at_end, after = table.strip().splitlines()
    assert header == "| simulator | warm-up steps | seed 0 | leave the trap | reach 1000 |"
    assert at_end == "| MuJoCo | 0 | 50 at 4,000 (warm-up) | 0 of 1 | 0 of 1 |"
    assert after == "| MuJoCo | 10,000 | 50 at 4,000 | 0 of 1 | 0 of 1 |"


def test_mark_warmup_and_trap_marks_every_panel():
    fig, axes = plt.subplots(1, 2)
    mark_warmup_and_trap(fig, 10_000)
    for ax in axes:
        (band,), (line,) = ax.patches, ax.lines
        assert band.get_x() == 0 and band.get_width() == 10_000 and list(line.get_ydata()) == [LEAVES_TRAP] * 2
        assert [t.get_text() for t in ax.texts] == ["random\nwarm-up ", "leaves the trap"]
    plt.close(fig)


# -- lesson 04's claims about the committed runs ---------------------------------------------------------------

def _figure1() -> dict[str, dict[str, dict[int, RunResult]]]:
    """Simulator -> schedule -> seed -> run, from the committed runs (what lesson 04's evidence cell reads)."""
    runs = load_runs(find_results_dir())
    return {sim: {spec: {r.seed: r for r in cell_runs(e, runs, "pendulum", "ddpg_per", beta_schedule=spec)}
                  for spec in FIGURE1_SCHEDULES} for sim, e in twins("figure1").items()}


def _in_warmup(run: RunResult) -> bool:
    return run.eval_steps[run.best_index] <= run.config["warmup_steps"]


def test_on_pybullet_no_schedule_reaches_1000_two_runs_leave_the_trap_most_maxima_are_the_warmups():
    pybullet = _figure1()["pybullet"]
    assert all(len(by_seed) == 3 for by_seed in pybullet.values())
    runs = [r for by_seed in pybullet.values() for r in by_seed.values()]
    assert not any(r.best >= SOLVES for r in runs)
    left = {(spec, seed) for spec, by_seed in pybullet.items() for seed, r in by_seed.items() if r.best >= LEAVES_TRAP}
    assert left == {("constant:0", 2), ("linear:0:1", 1)}
    assert sum(map(_in_warmup, runs)) == 8  # "most maxima are marked (warm-up)"
    for seed in range(3):  # "on a seed they are the same number for every schedule"
        assert len({round(by_seed[seed].best, 6) for by_seed in pybullet.values() if _in_warmup(by_seed[seed])}) == 1


def test_on_pybullet_seed_2_beta_0_left_the_trap_at_20000_when_0_to_01_stood_at_002():
    pybullet = _figure1()["pybullet"]
    zero, small = pybullet["constant:0"][2], pybullet["linear:0:0.1"][2]
    assert zero.first_step_reaching(LEAVES_TRAP) == 20_000 and small.best < LEAVES_TRAP
    assert np.isclose(parse_schedule("linear:0:0.1")(20_000, int(small.config["total_steps"])), 0.02)


def test_on_mujoco_beta_0_reaches_1000_on_every_seed_by_62000_and_ends_there():
    zero = _figure1()["mujoco"]["constant:0"]
    assert sorted(zero) == [0, 1, 2]
    assert all(r.first_step_reaching(SOLVES) <= 62_000 and r.final >= SOLVES for r in zero.values())
    assert max(r.first_step_reaching(SOLVES) for r in zero.values()) == 62_000  # "with a third of the budget left"


def test_the_untrained_actor_scores_below_the_trap_line_on_both_simulators():
    for by_spec in _figure1().values():
        for run in (r for by_seed in by_spec.values() for r in by_seed.values()):
            warmup = np.asarray(run.eval_steps) <= run.config["warmup_steps"]
            assert warmup.any() and run.eval_means[warmup].max() < LEAVES_TRAP


def test_exercise_1_on_pybullet_more_runs_leave_the_trap_without_the_warmup():
    runs = load_runs(find_results_dir())
    ablation = twins("ablation")["pybullet"]
    without = cell_runs(ablation, runs, "pendulum", "ddpg_per", warmup_steps=0)
    with_warmup = cell_runs(ablation, runs, "pendulum", "ddpg_per", warmup_steps=10_000)
    assert len(without) == len(with_warmup) == 3
    assert sum(r.best >= LEAVES_TRAP for r in without) > sum(r.best >= LEAVES_TRAP for r in with_warmup)
    assert not any(_in_warmup(r) for r in without)
    mujoco = cell_runs(twins("ablation")["mujoco"], runs, "pendulum", "ddpg_per", warmup_steps=10_000)
    assert len(mujoco) == 3 and all(r.best >= SOLVES for r in mujoco)  # "every seed leaves it and reaches 1000"


# -- lesson 04's claims about its toy and its exercises --------------------------------------------------------

def _toy() -> tuple[np.random.Generator, np.ndarray]:
    rng = np.random.default_rng(0)  # lesson 04's toy buffer: 980 errors near 0, the last 20 near 8
    return rng, np.concatenate([rng.normal(0.0, 1.0, 980), rng.normal(8.0, 2.0, 20)])


def test_exercise_2_stratified_draws_keep_the_bias_and_lower_the_spread_least_in_a_shuffled_buffer():
    """The exact variances: one draw per equal segment removes the between-segment part of the i.i.d. one."""
    rng, td_now = _toy()
    prob = sampling_probabilities(td_now, 0.6)
    for beta in (0.0, 1.0):
        term = (td_now.size * prob) ** -beta * td_now
        iid = ((prob * term**2).sum() - (prob * term).sum() ** 2) / 64
        fine = np.linspace(0, 1, 64 * 2_000, endpoint=False) + 0.5 / (64 * 2_000)  # a fine grid of u in [0, 1)
        strata = {}
        for name, order in (("sorted", np.arange(td_now.size)), ("shuffled", rng.permutation(td_now.size))):
            values = term[order[np.searchsorted(np.cumsum(prob[order]), fine)]].reshape(64, -1)
            assert np.isclose(values.mean(), (prob * term).sum(), rtol=1e-3)  # the same expectation: the same bias
            strata[name] = values.var(axis=1).sum() / 64**2  # within-segment variances, one draw in each
        assert strata["sorted"] < strata["shuffled"] < iid


def test_exercises_3_and_4_claims():
    """Exercise 3: at beta = 0.1 the weights cluster near 0.5, not 1. Exercise 4: the 20 large errors carry
    several times their 2% share of the probability, which pulls the expected estimate well above the mean."""
    w = is_weights(sampling_probabilities(np.random.default_rng(0).standard_normal(100_000), 0.6), 0.1)
    low, median, high = np.quantile(w, [0.01, 0.5, 0.99])
    assert 0.45 < low < median < 0.6 and high < 0.75 and w.max() == 1.0
    _, td_now = _toy()
    prob = sampling_probabilities(td_now, 0.6)
    assert prob[-20:].sum() > 3 * 0.02 and (prob * td_now).sum() > 4 * td_now.mean()
