"""The helpers of lessons 01 and 04 (``ddpg_lib.lessons.sum_tree``, ``ddpg_lib.lessons.beta``): what they
compute, the sentences they write from it, the claims the lessons' text and solutions make (checked by
running the code they describe, on the committed runs where they are about those), and the stored
notebooks' sliders kept once, as pictures (``ddpg_lib.lessons.notebook_store``)."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest

from ddpg_lib import SumTree
from ddpg_lib.core.replay import is_weights, sampling_probabilities
from ddpg_lib.experiments import EXPERIMENTS, group_runs, load_runs
from ddpg_lib.lessons.beta import (
    best_before_learning,
    estimates_table,
    leaves_trap,
    mark_warmup_and_trap,
    run_times,
    schedule_label,
    schedule_verdict,
    seeds_table,
    solves,
)
from ddpg_lib.lessons.committed import cell_runs
from ddpg_lib.lessons.notebook_store import WIDGET_STATE, WIDGET_VIEW, store_widgets_as_images, stored_widget_problems
from ddpg_lib.lessons.paths import find_results_dir
from ddpg_lib.lessons.sum_tree import (
    batch_counts,
    costs_reading,
    draw_tree,
    drift_report,
    emptied_root,
    naive_find,
    operation_costs,
    plain_count_std,
    plot_costs,
    plot_count_spread,
    plot_strata,
    root_drift,
    stratified_count_std,
    stratified_reading,
)
from ddpg_lib.run.results import RunResult

NOTEBOOKS = Path(__file__).resolve().parent.parent / "notebooks"
SLIDER_LESSONS = ["01_sum_tree", "04_beta_schedules"]


class TinySumTree:
    """Lesson 01's tree: parents recomputed from their children."""

    def __init__(self, capacity):
        self.capacity = capacity
        self.nodes = [0.0] * (2 * capacity)

    def update(self, i, value):
        node = i + self.capacity
        self.nodes[node] = value
        while node > 1:
            node //= 2
            self.nodes[node] = self.nodes[2 * node] + self.nodes[2 * node + 1]


class DeltaSumTree(TinySumTree):
    """Lesson 01, exercise 2's solution: the change added to every ancestor."""

    def update(self, i, value):
        node = i + self.capacity
        change = value - self.nodes[node]
        self.nodes[node] = value
        while node > 1:
            node //= 2
            self.nodes[node] += change


# -- lesson 01 -----------------------------------------------------------------------------------------------

def test_draw_tree_labels_every_node_and_refuses_leaves_on_two_levels():
    tree = TinySumTree(8)
    for i, p in enumerate([1.0, 2.0, 0.5, 0.0, 3.0, 1.0, 1.0, 2.0]):
        tree.update(i, p)
    fig, ax = plt.subplots()
    draw_tree(tree.nodes, 8, ax, path=[(1, 4.0), (3, 0.5)])
    labels = [t.get_text() for t in ax.texts]
    assert labels.count("10.50") == 1 and "s = 0.500" in labels and len(labels) == 15 + 2
    with pytest.raises(ValueError, match="power of two"):
        draw_tree(TinySumTree(6).nodes, 6, ax)
    plt.close(fig)


def test_batch_counts_count_each_row():
    leaves = np.array([[0, 0, 2], [1, 2, 2]])
    np.testing.assert_array_equal(batch_counts(leaves, 3), [[2, 0, 1], [0, 1, 2]])


def test_stratified_counts_keep_their_mean_and_never_vary_more_than_plain_ones():
    """The formulas against many simulated batches; the stratified variance at most the binomial one,
    and zero spread for a leaf that covers whole segments exactly."""
    rng = np.random.default_rng(0)
    p = np.array([0.5, 2.0, 0.01, 1.0, 0.49])
    cumulative = np.concatenate([[0.0], np.cumsum(p)])
    probs, batch, batches = p / p.sum(), 8, 20_000
    tree = SumTree(len(p))
    tree.update(np.arange(len(p)), p)
    plain = tree.find(rng.random(batches * batch) * tree.total).reshape(batches, batch)
    u = rng.random((batches, batch))
    stratified = np.stack([tree.find((np.arange(batch) + row) * tree.total / batch) for row in u])
    for leaves, std in ((plain, plain_count_std(probs, batch)), (stratified, stratified_count_std(cumulative, batch))):
        counts = batch_counts(leaves, len(p))
        np.testing.assert_allclose(counts.mean(axis=0), batch * probs, atol=0.03)
        np.testing.assert_allclose(counts.std(axis=0), std, atol=0.02)
    assert np.all(stratified_count_std(cumulative, batch) <= plain_count_std(probs, batch) + 1e-12)
    halves = np.array([0.0, 1.0, 2.0])  # two leaves, four segments: each leaf covers two segments exactly
    np.testing.assert_allclose(stratified_count_std(halves, 4), 0.0, atol=1e-12)


def test_stratified_reading_and_figures_from_the_lesson_setting():
    rng = np.random.default_rng(0)
    p = rng.exponential(1.0, size=8)
    cumulative = np.concatenate([[0.0], np.cumsum(p)])
    tree = SumTree(8)
    tree.update(np.arange(8), p)
    plain = np.stack([tree.find(rng.random(64) * tree.total) for _ in range(500)])
    stratified = np.stack([tree.find((np.arange(64) + rng.random(64)) * tree.total / 64) for _ in range(500)])
    text = stratified_reading(p / p.sum(), cumulative, plain, stratified)
    assert "Over 500 batches" in text and "times less" in text
    big = [str(i) for i in np.flatnonzero(p / p.sum() >= 2 / 64)]  # covers a whole segment wherever it starts
    assert all(leaf in text.split("Guaranteed places.** Leaves ")[1].split(" are")[0].split(", ") for leaf in big)
    for fig in (plot_strata(cumulative, rng.random(64) * tree.total, (np.arange(64) + 0.5) * tree.total / 64),
                plot_count_spread(p / p.sum(), cumulative, plain, stratified)):
        assert fig.axes
        plt.close(fig)


def test_operation_costs_measure_every_operation_and_naive_find_samples_like_the_tree():
    row = operation_costs(1_000, calls=3, repeats=2)
    keys = {"naive sample", "SumTree.find", "find kernel", "find kernel, same sums", "naive update",
            "SumTree.update", "update kernel"}
    assert keys <= set(row) and all(row[k] > 0 for k in keys) and row["N"] == 1_000
    rng = np.random.default_rng(1)
    p = rng.exponential(1.0, size=500)
    tree = SumTree(500)
    tree.update(np.arange(500), p)
    u = rng.random(10_000)
    assert np.mean(naive_find(p, u) == tree.find(u * tree.total)) > 0.999  # up to rounding at boundaries
    fig = plot_costs([row, {**row, "N": 10_000}])
    assert [len(ax.lines) for ax in fig.axes] == [3, 3]
    plt.close(fig)


def _costs(naive_small: float) -> list[dict[str, float]]:
    base = {"tree MiB": 0.03, "SumTree.find": 6.0, "find kernel": 5.0, "find kernel, same sums": 1.0,
            "naive update": 0.2, "SumTree.update": 3.0, "update kernel": 2.0}
    return [{**base, "N": 1_000, "naive sample": naive_small},
            {**base, "N": 1_000_000, "tree MiB": 32.0, "naive sample": 9_000.0, "SumTree.find": 30.0,
             "find kernel": 28.0, "find kernel, same sums": 2.0}]


def test_costs_reading_says_what_the_numbers_say():
    slower = costs_reading(_costs(naive_small=4.0))
    assert "the naive way is faster** (4.0 µs naive, 6.0 µs for the tree)" in slower
    assert "rises 5-fold" in slower and "14 times less" in slower and "1.0 µs, a small part of it" in slower
    close, far = costs_reading(_costs(naive_small=9.0)), costs_reading(_costs(naive_small=30.0))
    assert "already faster, but not by much" in close and "the tree is faster**" in far


def test_exercise_2_claims_the_measured_drift():
    """Lesson 01's solution to exercise 2, at its own settings (seed 0, 1,024 leaves, a million updates):
    a relative drift about 1e-13, far below n 2^-53 (the errors partly cancel), an absolute drift above
    the smallest priorities, and an emptied tree left with mass and negative nodes; none with recomputing."""
    adding, recomputing = DeltaSumTree(1024), TinySumTree(1024)
    added = root_drift(adding, 1_000_000)
    last = added[-1]
    assert last["updates"] == 1_000_000 and len(added) == 10
    assert 1e-14 < last["relative"] < 1e-12 and last["relative"] < last["updates"] * 2.0**-53 / 100
    assert last["absolute"] > last["smallest leaf"]
    root, lowest = emptied_root(adding)
    assert 1e-7 < abs(root) < 1e-4 and lowest < 0
    exact = root_drift(recomputing, 100_000, every=50_000)
    assert all(r["relative"] <= 10 * 2.0**-53 for r in exact)
    assert emptied_root(recomputing) == (0.0, 0.0)


def test_drift_report_tells_a_wrong_update_from_a_right_one():
    report = drift_report(DeltaSumTree(64), TinySumTree(64), n_updates=2_000)
    assert report.count("\n| ") == 10 and "After every leaf is set to 0" in report

    class Lossy(TinySumTree):
        def update(self, i, value):
            self.nodes[i + self.capacity] = value  # the ancestors are never told

    with pytest.raises(ValueError, match="far from the sum"):
        drift_report(Lossy(64), TinySumTree(64), n_updates=2_000)
    with pytest.raises(ValueError, match="recomputes"):
        drift_report(TinySumTree(64), TinySumTree(64), n_updates=2_000)


# -- lesson 04 -----------------------------------------------------------------------------------------------

def _run(seed: int, means: list[float], schedule: str = "constant:0", warmup: int = 4_000,
         during: bool = False) -> RunResult:
    config = {"seed": seed, "beta_schedule": schedule, "warmup_steps": warmup, "total_steps": 2_000 * len(means),
              "updates_during_warmup": during, "env_id": "InvertedPendulumBulletEnv-v0"}
    return RunResult(config=config, eval_steps=[2_000 * (k + 1) for k in range(len(means))],
                     eval_returns=np.array(means, dtype=float)[:, None], wall_time=120.0, eval_time=20.0)


def test_outcomes_and_the_warmup_maximum():
    trapped, escaped, solved = _run(0, [30, 9, 9]), _run(1, [30, 9, 150]), _run(2, [30, 500, 1000])
    assert [leaves_trap(r) for r in (trapped, escaped, solved)] == [False, True, True]
    assert [solves(r) for r in (trapped, escaped, solved)] == [False, False, True]
    assert best_before_learning(trapped) and not best_before_learning(escaped)
    assert best_before_learning(_run(0, [9, 30, 9])) and not best_before_learning(_run(0, [9, 9, 30]))
    assert not best_before_learning(_run(0, [30, 9, 9], during=True))  # the actor learns during the warm-up
    assert schedule_label("linear:0:0.1") == "linear 0 → 0.1" and schedule_label("constant:0") == "constant 0"


def test_seeds_table_shows_each_seed_and_only_the_columns_the_text_reads():
    schedules = {"constant:0": [_run(0, [30, 9, 9]), _run(1, [30, 9, 583])],
                 "linear:0:0.1": [_run(0, [30, 9, 9], "linear:0:0.1")]}
    table = seeds_table(schedules, {"constant:0": "succeeded"})
    header, _, first, second = table.strip().splitlines()
    assert header == "| β schedule | seed 0 | seed 1 | leave the trap | reach 1000 | the report |"
    assert first == "| constant 0 | 30 at 2,000 (warm-up) | 583 at 6,000 | 1 of 2 | 0 of 2 | succeeded |"
    assert second == "| linear 0 → 0.1 | 30 at 2,000 (warm-up) | - | 0 of 1 | 0 of 1 | - |"


def test_schedule_verdict_compares_seed_by_seed_and_says_when_they_part():
    zero = [_run(0, [30, 9, 9]), _run(2, [30, 9, 583])]
    small = [_run(0, [30, 9, 9], "linear:0:0.1"), _run(2, [38, 9, 9], "linear:0:0.1")]
    verdict = schedule_verdict({"constant:0": zero, "linear:0:0.1": small})
    assert "**Leave the trap**: 1 of 4 runs, β constant 0 on seed 2 (first at step 6,000, best 583)" in verdict
    assert "**3 of 4 maxima are the untrained actor's.**" in verdict and "(30–38)" in verdict
    assert "seed 0: both stay trapped (best 30 and 30)" in verdict
    assert "seed 2: β constant 0 leaves the trap (best 583) while β linear 0 → 0.1 stays in it (best 38)" in verdict
    assert "stood at β = 0.100" in verdict and "can still end in different places" in verdict
    assert "is not reproduced" in verdict
    agree = schedule_verdict({"constant:0": zero[:1], "linear:0:0.1": small[:1]})
    assert "They agree on every seed." in agree and "different places" not in agree


def test_the_committed_figure1_runs_say_what_lesson_04_says():
    """The corrected sentence of lesson 04: on seed 2, beta = 0 leaves the trap (583) where 0 -> 0.1 does
    not (38); several maxima are the untrained actor's; no schedule reaches 1000."""
    runs = load_runs(find_results_dir())
    schedules = {c.beta_schedule: m for c, m in group_runs(EXPERIMENTS["figure1"], runs) if m}
    assert len(schedules) == 4 and all(len(m) == 3 for m in schedules.values())
    zero, small = ({r.seed: r for r in schedules[s]} for s in ("constant:0", "linear:0:0.1"))
    assert round(zero[2].best) == 583 and leaves_trap(zero[2])
    assert round(small[2].best) == 38 and not leaves_trap(small[2]) and best_before_learning(small[2])
    assert sum(best_before_learning(r) for m in schedules.values() for r in m) >= 6
    assert not any(solves(r) for m in schedules.values() for r in m)
    assert "583" in schedule_verdict(schedules)
    assert "12 committed runs" in run_times([r for m in schedules.values() for r in m])


def test_lesson_04_exercise_claims():
    """Exercise 1: more of the warmup_steps=0 runs leave the trap than with the warm-up. Exercise 2:
    P(i) w_i is one constant at beta = 1. Exercise 3: at beta = 0.1 the weights cluster near 0.5, not 1.
    Exercise 4: the 20 large errors carry several times their 2% share of the probability."""
    runs = load_runs(find_results_dir())
    ablation = EXPERIMENTS["ablation"]
    without = cell_runs(ablation, runs, "pendulum", "ddpg_per", warmup_steps=0)
    with_warmup = cell_runs(ablation, runs, "pendulum", "ddpg_per", warmup_steps=10_000)
    assert len(without) == len(with_warmup) == 3
    assert sum(map(leaves_trap, without)) > sum(map(leaves_trap, with_warmup))
    assert not any(best_before_learning(r) for r in without)

    td = np.random.default_rng(0).standard_normal(1_000)
    probs = sampling_probabilities(td, 0.6)
    assert np.ptp(probs * is_weights(probs, 1.0)) < 1e-15
    w = is_weights(sampling_probabilities(np.random.default_rng(0).standard_normal(100_000), 0.6), 0.1)
    low, median, high = np.quantile(w, [0.01, 0.5, 0.99])
    assert 0.45 < low < median < 0.6 and high < 0.75 and w.max() == 1.0

    rng = np.random.default_rng(0)  # lesson 04's toy buffer
    td_now = np.concatenate([rng.normal(0.0, 1.0, 980), rng.normal(8.0, 2.0, 20)])
    assert sampling_probabilities(td_now, 0.6)[-20:].sum() > 3 * 0.02


def test_estimates_table_and_run_times():
    bias = {(0.6, 0.0, 0.0): 0.4, (0.6, 0.0, 2.0): 0.2, (0.0, 0.0, 0.0): 0.0, (0.0, 0.0, 2.0): 0.001}
    table = estimates_table(bias, {k: 0.1 for k in bias}, stale=2.0).splitlines()
    assert table[0] == "| α | β | bias, fresh | std, fresh | bias, stale (2) | std, stale (2) |"
    assert table[2] == "| 0.6 | 0.0 | +0.400 | 0.100 | +0.200 | 0.100 |"  # in the order given
    assert run_times([_run(0, [1.0])]).startswith("The 1 committed runs took 2.0–2.0 minutes each, 20–20 training")


def test_mark_warmup_and_trap_shades_every_panel():
    fig, axes = plt.subplots(1, 2)
    mark_warmup_and_trap(fig, 10_000)
    for ax in axes:
        assert len(ax.patches) == 1 and [t.get_text() for t in ax.texts] == ["random\nwarm-up", "leaves the trap"]
    plt.close(fig)


# -- the stored lessons ---------------------------------------------------------------------------------------

def _notebook(outputs: list[dict], state: dict) -> dict:
    return {"cells": [{"cell_type": "code", "source": "", "metadata": {}, "outputs": outputs, "execution_count": 1}],
            "metadata": {"widgets": {WIDGET_STATE: {"state": state, "version_major": 2, "version_minor": 0}}},
            "nbformat": 4, "nbformat_minor": 5}


def test_store_widgets_as_images_keeps_the_png_once(tmp_path):
    png = {"image/png": "iVBORw0KGgo=", "text/plain": "(interactive plot)"}
    view = {WIDGET_VIEW: {"model_id": "a", "version_major": 2, "version_minor": 0}}
    state = {"a": {"model_name": "VBoxModel", "state": {}},
             "b": {"model_name": "ImageModel", "state": {"value": "x" * 500}}}
    output = {"output_type": "display_data", "data": {**view, **png}, "metadata": {}}
    path = tmp_path / "slider.ipynb"
    path.write_text(json.dumps(_notebook([output], state)))
    assert stored_widget_problems(json.loads(path.read_text())) == ["widget state holds an image (b)"]
    assert store_widgets_as_images(path) > 500
    stored = json.loads(path.read_text())
    assert stored["cells"][0]["outputs"][0]["data"] == png and "widgets" not in stored["metadata"]
    assert stored_widget_problems(stored) == [] and store_widgets_as_images(path) == 0

    live = tmp_path / "progress.ipynb"  # a widget view with no picture of its own keeps its state
    live.write_text(json.dumps(_notebook([{"output_type": "display_data", "data": view, "metadata": {}}],
                                         {"a": state["a"]})))
    store_widgets_as_images(live)
    assert "widgets" in json.loads(live.read_text())["metadata"]
    orphan = _notebook([{"output_type": "display_data", "data": view, "metadata": {}}], {})
    assert stored_widget_problems(orphan) == ["cell 0: a widget view without its stored model"]


@pytest.mark.parametrize("lesson", sorted(p.stem for p in NOTEBOOKS.glob("[0-9]*.ipynb")))
def test_stored_lessons_keep_no_widget_pictures_twice(lesson):
    """No picture in a lesson's widget state, and no widget view that a viewer without a kernel cannot
    draw; the slider lessons' sliders are stored as their PNGs (run ``python -m ddpg_lib.lessons.notebook_store``
    on a notebook after executing it)."""
    notebook = json.loads((NOTEBOOKS / f"{lesson}.ipynb").read_text())
    assert stored_widget_problems(notebook) == [], f"{lesson}: run python -m ddpg_lib.lessons.notebook_store on it"
    if lesson in SLIDER_LESSONS:
        sliders = [o for c in notebook["cells"] for o in c.get("outputs", [])
                   if "interactive plot" in "".join(o.get("data", {}).get("text/plain", ""))]
        assert len(sliders) >= 2 and all("image/png" in o["data"] for o in sliders)
        assert not any(WIDGET_VIEW in o["data"] for o in sliders)
