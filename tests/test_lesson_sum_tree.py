"""The helpers of lesson 01 (``ddpg_lib.lessons.sum_tree``), the claims its text and solutions make
(checked by running the code they describe), and the stored notebooks' sliders kept once, as pictures
(``ddpg_lib.lessons.notebook_store``)."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest

from ddpg_lib import SumTree
from ddpg_lib.lessons.notebook_store import WIDGET_STATE, WIDGET_VIEW, store_widgets_as_images, stored_widget_problems
from ddpg_lib.lessons.sum_tree import draw_tree, naive_find, operation_costs, plot_strata, root_drift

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

    def find(self, s):
        node = 1
        while node < self.capacity:
            left = 2 * node
            if s < self.nodes[left]:
                node = left
            else:
                s -= self.nodes[left]
                node = left + 1
        return node - self.capacity


class DeltaSumTree(TinySumTree):
    """Lesson 01, exercise 2's solution: the change added to every ancestor."""

    def update(self, i, value):
        node = i + self.capacity
        change = value - self.nodes[node]
        self.nodes[node] = value
        while node > 1:
            node //= 2
            self.nodes[node] += change


def _emptied(tree):
    """The lesson's ``emptied``: every leaf set to 0; the root and the smallest internal node."""
    for i in range(tree.capacity):
        tree.update(i, 0.0)
    return tree.nodes[1], min(tree.nodes[1:tree.capacity])


def _lesson_priorities():
    return np.random.default_rng(0).exponential(1.0, size=8)  # the lesson's first draw from its rng


# -- lesson 01 -----------------------------------------------------------------------------------------------

def test_draw_tree_labels_every_node_and_refuses_leaves_on_two_levels():
    tree = TinySumTree(8)
    for i, p in enumerate([1.0, 2.0, 0.5, 0.0, 3.0, 1.0, 1.0, 2.0]):
        tree.update(i, p)
    fig, ax = plt.subplots()
    draw_tree(tree.nodes, 8, ax, path=[(1, 4.0), (3, 0.5)])
    labels = [t.get_text() for t in ax.texts]
    assert labels.count("10.50") == 1 and "s = 0.500" in labels and len(labels) == 15 + 2
    red = [line for line in ax.lines if line.get_color() == "red"]
    assert len(ax.lines) == 14 and len(red) == 1  # one edge per non-root node; only 1 -> 3 on the path
    with pytest.raises(ValueError, match="power of two"):
        draw_tree(TinySumTree(6).nodes, 6, ax)
    plt.close(fig)


def test_plot_strata_draws_one_band_per_leaf_and_one_marker_per_draw():
    cumulative = np.array([0.0, 1.0, 1.5, 4.0])
    fig = plot_strata(cumulative, np.array([0.2, 3.9, 2.0]), (np.arange(4) + 0.5) * 4.0 / 4)
    ax = fig.axes[0]
    assert len(ax.patches) == 3 and ax.get_xlim() == (0.0, 4.0)
    plain, stratified = (line.get_xdata() for line in ax.lines)
    assert list(plain) == [0.2, 3.9, 2.0] and list(stratified) == [0.5, 1.5, 2.5, 3.5]
    assert [t.get_text() for t in ax.texts] == ["leaf 0", "leaf 1", "leaf 2"]
    plt.close(fig)


def test_operation_costs_measure_every_operation_and_naive_find_samples_like_the_tree():
    row = operation_costs(1_000, calls=3, repeats=2)
    keys = {"naive sample", "SumTree.find", "find kernel", "find kernel, same sums", "naive update",
            "SumTree.update", "update kernel"}
    assert set(row) == keys | {"N", "depth", "tree MiB"} and all(row[k] > 0 for k in keys)
    assert (row["N"], row["depth"], row["tree MiB"]) == (1_000, 10, 2 * 1024 * 2 * 8 / 2**20)  # sums and minima
    assert operation_costs(1_025, calls=1, repeats=1)["depth"] == 11
    rng = np.random.default_rng(1)
    p = rng.exponential(1.0, size=500)
    tree = SumTree(500)
    tree.update(np.arange(500), p)
    u = rng.random(10_000)
    assert np.mean(naive_find(p, u) == tree.find(u * tree.total)) > 0.999  # up to rounding at boundaries
    np.testing.assert_array_equal(naive_find(np.array([1.0, 0.0, 3.0]), np.array([0.0, 0.24, 0.25, 0.99])),
                                  [0, 0, 2, 2])  # the empty leaf 1 is never drawn


def test_root_drift_checks_the_root_every_so_often():
    rows = root_drift(TinySumTree(64), n_updates=2_050, every=500)
    assert [r["updates"] for r in rows] == [500, 1_000, 1_500, 2_000, 2_050]
    assert all(r["relative"] <= 8 * 2.0**-53 and 1e-6 <= r["smallest leaf"] <= 1e6 for r in rows)

    class Lossy(TinySumTree):
        def update(self, i, value):
            self.nodes[i + self.capacity] = value  # the ancestors are never told

    assert root_drift(Lossy(64), n_updates=200, every=100)[-1]["relative"] == 1.0  # the root stays 0


def test_exercise_1_claims_the_order_of_an_odd_tree():
    """A capacity of 6 still samples in proportion, but its leaves come in the order the solution prints."""
    odd = TinySumTree(6)
    priorities = _lesson_priorities()[:6]
    for i, p in enumerate(priorities):
        odd.update(i, p)
    order = [odd.find(s) for s in np.linspace(0, odd.nodes[1], 12, endpoint=False)]
    assert order == [2, 4, 5, 5, 5, 5, 5, 0, 0, 1, 1, 1]
    draws = np.bincount([odd.find(s) for s in np.random.default_rng(1).random(50_000) * odd.nodes[1]], minlength=6)
    np.testing.assert_allclose(draws / 50_000, priorities / priorities.sum(), atol=0.01)


def test_exercise_2_claims_the_measured_drift():
    """Lesson 01's solution to exercise 2, at its own settings (seed 0, 1,024 leaves, a million updates):
    a relative drift about 1e-13, far below n 2^-53 (the errors partly cancel), an absolute drift above
    the smallest priorities, and an emptied tree left with mass and negative nodes; none with recomputing."""
    adding, recomputing = DeltaSumTree(1024), TinySumTree(1024)
    added = root_drift(adding, 1_000_000)
    last = added[-1]
    assert last["updates"] == 1_000_000 and len(added) == 10
    assert 1e-14 < last["relative"] < 1e-12 and last["relative"] < last["updates"] * 2.0**-53 / 100
    assert 1e-6 < last["absolute"] < 1e-5 and last["absolute"] > last["smallest leaf"]
    root, lowest = _emptied(adding)
    assert 1e-7 < abs(root) < 1e-4 and lowest < 0
    exact = root_drift(recomputing, 100_000, every=50_000)
    assert all(r["relative"] <= 10 * 2.0**-53 for r in exact)
    assert _emptied(recomputing) == (0.0, 0.0)


def test_the_lesson_s_tiny_leaves_and_sure_leaves():
    """The reading of the stratified table: leaves 2 and 3 are the tiny ones (under 1/B of the mass each);
    every other leaf holds at least 2/B of it, so it covers a whole segment and is in every batch."""
    probs = _lesson_priorities() / _lesson_priorities().sum()
    assert list(np.flatnonzero(probs < 1 / 64)) == [2, 3]
    assert list(np.flatnonzero(probs >= 2 / 64)) == [0, 1, 4, 5, 6, 7]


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
