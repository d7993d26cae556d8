# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#       jupytext_version: 1.19.8
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 1. The sum tree from scratch
#
# [![Open in Colab](https://colab.research.google.com/assets/colab-badge.svg)](https://colab.research.google.com/github/ddpg-per/ddpg-per/blob/main/notebooks/01_sum_tree.ipynb)
#
# **Goal.** Prioritized experience replay samples transition $i$ with probability
# $P(i) = p_i^\alpha / \sum_k p_k^\alpha$. Doing that fast, a million times per run, is a data-structure
# problem. By the end of this lesson you will
#
# - see why uniform sampling is easy and proportional sampling is not;
# - build a small sum tree in plain Python, step by step, and draw it;
# - follow `find(s)` down the tree, level by level, with a slider over $s$;
# - check its sampling frequencies against the exact probabilities;
# - draw a batch the way the library does, one prefix sum in each of 64 equal segments of the mass, and
#   see why that lowers the variance of what the batch estimates;
# - measure naive $O(N)$ sampling against the tree's $O(\log N)$, and the tree's updates, and read the
#   plot: what a call costs and why;
# - compute importance-sampling weights, and feel $\alpha$ and $\beta$ with two sliders.

# %% [markdown]
# **Setup** (the same cell in every lesson). Locally, `pip install -r requirements.txt` from the
# repository root is all you need. In Colab this cell clones the repository and installs the library
# (seconds; Colab's own torch, numpy, matplotlib and ipywidgets stay as they are). A lesson that
# needs a simulator installs it when it first asks for its task: PyBullet, the report's, where it has
# a wheel (Python ≤ 3.11, e.g. a local Jupyter), otherwise MuJoCo's version of the task. **Colab runs
# Python 3.13, where PyBullet has no wheel: there a lesson trains on MuJoCo (`InvertedPendulum-v5`,
# `Hopper-v5`) and shows the committed MuJoCo runs**; with PyBullet, the PyBullet runs. Each lesson
# prints which it shows, and the README's cross-simulator table puts the two side by side.
# (`task_env(..., build_pybullet=True)` builds PyBullet from source instead, which takes several minutes.)

# %%
import os
import subprocess
import sys

REPO = "ddpg-per/ddpg-per"  # GitHub owner/name; for a fork: python -m ddpg_lib.lessons.notebook_setup set-repo OWNER/NAME
if "google.colab" in sys.modules:
    if not os.path.isdir("ddpg-per"):
        url = os.environ.get("DDPG_LIB_REPO_URL", f"https://github.com/{REPO}")
        subprocess.run(["git", "clone", "--depth", "1", "--quiet", url, "ddpg-per"], check=True)
        subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "-e", "ddpg-per"], check=True)
    sys.path.insert(0, os.path.abspath("ddpg-per"))
from ddpg_lib.lessons.notebook_setup import prepare_notebook

prepare_notebook()

# %%
import inspect

import matplotlib.pyplot as plt
import numpy as np
from IPython.display import Markdown, display

from ddpg_lib import PrioritizedReplayBuffer, SumTree
from ddpg_lib.experiments.quick import quick_mode, reduce_in_quick
from ddpg_lib.lessons.widgets import alpha_widget, beta_widget, is_weights, sampling_probabilities

rng = np.random.default_rng(0)

# %% [markdown]
# ## Uniform is easy, proportional is not
#
# Uniform sampling from $N$ stored transitions is one random integer: $O(1)$. Proportional sampling
# the obvious way builds the running sum of all priorities and searches it — $O(N)$ work per batch,
# and the priorities change after every update, so the running sum is rebuilt every time.

# %%
priorities = rng.exponential(1.0, size=8)


def naive_sample(priorities, n, rng):
    cumsum = np.cumsum(priorities)                    # O(N) every call
    return np.searchsorted(cumsum, rng.random(n) * cumsum[-1], side="right")


print("priorities:", priorities.round(2))
print("sampled:   ", naive_sample(priorities, 10, rng))

# %% [markdown]
# ## A sum tree, step by step
#
# Put the $N$ priorities at the leaves of a binary tree and store in every internal node the sum of
# its two children; the root holds the total. In an array, node $i$ has children $2i$ and $2i+1$ and
# the root is node 1.
#
# - **update** a leaf: write it, then walk up to the root recomputing each parent: $O(\log N)$.
# - **find** the leaf for a prefix sum $s \in [0, \text{total})$: from the root, go left if
#   $s < \text{left sum}$, else subtract the left sum and go right: $O(\log N)$.
#
# Drawing $s$ uniformly in $[0, \text{total})$ and finding its leaf samples leaf $i$ with probability
# $p_i / \sum_k p_k$, exactly.

# %%
class TinySumTree:
    """A sum tree in plain Python, for a power-of-two number of leaves."""

    def __init__(self, capacity):
        self.capacity = capacity
        self.nodes = [0.0] * (2 * capacity)          # nodes[1] is the root; leaves at capacity..

    def update(self, i, value):
        node = i + self.capacity
        self.nodes[node] = value
        while node > 1:                               # walk up, recomputing each parent
            node //= 2
            self.nodes[node] = self.nodes[2 * node] + self.nodes[2 * node + 1]

    def find(self, s):
        return self.descent(s)[-1][0] - self.capacity

    def descent(self, s):
        """The nodes that find(s) visits, each with the s it carries there: [(1, s), ..., (leaf, s')]."""
        node, path = 1, [(1, s)]
        while node < self.capacity:                   # descend one level at a time
            left = 2 * node
            if s < self.nodes[left]:
                node = left                           # s falls in the left subtree's mass
            else:
                s -= self.nodes[left]                 # skip the left subtree's mass, go right
                node = left + 1
            path.append((node, s))
        return path


tiny = TinySumTree(8)
for i, p in enumerate(priorities):
    tiny.update(i, p)
print(f"root = {tiny.nodes[1]:.3f}, sum of leaves = {priorities.sum():.3f}")


# %%
from ddpg_lib.lessons.sum_tree import draw_tree

fig, ax = plt.subplots(figsize=(10, 3.5))
draw_tree(tiny.nodes, tiny.capacity, ax)
ax.set_title("a sum tree: leaves (yellow) are priorities, every parent is the sum of its children");

# %% [markdown]
# **Follow one draw.** `find(s)` starts at the root with $s$. At each node it compares $s$ with the
# left child's sum: smaller, and the leaf lies in the left subtree; otherwise the left subtree's mass
# is skipped — subtract it — and the descent goes right. Each red node below carries the $s$ left over
# on arrival; the leaf it reaches satisfies $\sum_{k<i} p_k \le s < \sum_{k \le i} p_k$ for the $s$ it
# started with. Drag the slider, the fraction $s / \text{total}$ (in a static viewer you see 0.4).
# (`draw_tree`, which draws these pictures, is in `ddpg_lib/lessons/sum_tree.py` with the lesson's other
# plotting helpers.)

# %%
from ddpg_lib.lessons.widgets import SliderPlot

cumulative = np.concatenate([[0.0], np.cumsum(priorities)])


def draw_descent(fig, fraction):
    s = fraction * tiny.nodes[1]
    leaf = tiny.find(s)
    ax = fig.subplots()
    draw_tree(tiny.nodes, tiny.capacity, ax, tiny.descent(s))
    ax.set_title(f"find(s = {s:.3f}) reaches leaf {leaf}: {cumulative[leaf]:.3f} ≤ s < {cumulative[leaf + 1]:.3f}")


SliderPlot(draw_descent, {"fraction": (0.0, 0.99, 0.01, 0.4)}, figsize=(10, 3.8))

# %% [markdown]
# Sampling frequencies against the exact probabilities $p_i / \sum_k p_k$:

# %%
n_draws = reduce_in_quick(200_000, 20_000)
draws = [tiny.find(s) for s in rng.random(n_draws) * tiny.nodes[1]]
freq = np.bincount(draws, minlength=8) / n_draws
exact = priorities / priorities.sum()

fig, ax = plt.subplots(figsize=(7, 3))
ax.bar(np.arange(8) - 0.2, exact, width=0.4, label="exact p_i / Σp")
ax.bar(np.arange(8) + 0.2, freq, width=0.4, label=f"sampled ({n_draws:,} draws)")
ax.set(xlabel="leaf", ylabel="probability")
ax.legend()
print("largest gap:", np.abs(freq - exact).max().round(4))

# %% [markdown]
# ## `ddpg_lib.SumTree`: the same loops, batched and compiled
#
# The library's tree does exactly this, with four additions: any capacity (padding leaves stay 0),
# batched `find` / `update` over arrays, a min tree beside the sums (for the IS weights below), and
# two guards against floating-point drift — parents are recomputed from their children (never
# adjusted by deltas), and the descent only goes right into positive mass, so it never returns an
# empty leaf. The kernels are compiled with numba (`numba.njit`); each one's `py_func` is the same
# code run as plain Python. Here is the descent:

# %%
from ddpg_lib.core.sum_tree import _find_kernel

print(inspect.getsource(_find_kernel.py_func))

# %%
tree = SumTree(8)
tree.update(np.arange(8), priorities)
print("total:", round(tree.total, 3), " min:", round(tree.min, 3))
print("batched find:", tree.find(rng.random(10) * tree.total))

# %% [markdown]
# ## A batch: one draw in each of 64 segments
#
# A minibatch needs $B = 64$ leaves at once. Drawing 64 independent prefix sums in $[0, \text{total})$
# works, but the library (like the OpenAI baselines buffer the report used, and Schaul et al.'s
# Appendix B.2.1) draws them **stratified**: it cuts the total mass into $B$ equal segments
# $[kT/B,\,(k+1)T/B)$ and draws one prefix sum uniformly inside each,
#
# $$s_k = (k + u_k)\,\frac{T}{B}, \qquad u_k \sim U[0, 1), \quad k = 0, \dots, B - 1 .$$
#
# Each $s_k$ is uniform within its segment, so leaf $i$ still gets $B\,P(i)$ draws per batch on average;
# what changes is how much that number varies. Below: the two prefix-sum functions, a check that the
# library's `sample_stratified` picks exactly the leaves of the second one, and one batch of each on the
# line of prefix sums (coloured bands: the leaves' intervals; grey ticks: the 64 segments).

# %%
from ddpg_lib.lessons.sum_tree import plot_count_spread, plot_strata, stratified_reading

B = 64


def plain_prefix_sums(total, batch_size, rng):
    return rng.random(batch_size) * total                              # B independent draws in [0, total)


def stratified_prefix_sums(total, batch_size, rng):
    segment = total / batch_size                                       # B equal segments of the mass
    return (np.arange(batch_size) + rng.random(batch_size)) * segment  # one uniform draw in each


u = rng.random(B)
library_leaves, _ = tree.sample_stratified(u)                          # what PrioritizedReplayBuffer.sample calls
assert (library_leaves == tree.find((np.arange(B) + u) * tree.total / B)).all()
plot_strata(cumulative, plain_prefix_sums(tree.total, B, rng), stratified_prefix_sums(tree.total, B, rng));

# %% [markdown]
# **Why the variance drops.** Count how often leaf $i$, whose interval has length $p_i$, appears in a
# batch: $n_i = \sum_k \mathbb{1}[s_k \text{ falls in leaf } i]$.
#
# - Plain draws are $B$ independent trials with chance $P(i) = p_i / T$: $n_i$ is binomial,
#   $\operatorname{Var} n_i = B\,P(i)\,(1 - P(i))$.
# - Stratified, the draw in segment $k$ lands in leaf $i$ with chance $q_{ik}$, the share of segment $k$
#   that leaf $i$ covers, independently of the other segments. The $q_{ik}$ add up to $B\,P(i)$ (the same
#   mean), and $\operatorname{Var} n_i = \sum_k q_{ik}(1 - q_{ik}) = B\,P(i) - \sum_k q_{ik}^2$. Since
#   $\sum_k q_{ik}^2 \ge (\sum_k q_{ik})^2 / B$, this is at most the binomial $B\,P(i)(1 - P(i))$, with
#   equality only if the leaf covers every segment equally. A leaf that covers a whole segment has
#   $q_{ik} = 1$ there: it is in the batch for certain.
#
# The same holds for anything a batch estimates: the batch mean $\frac1B\sum_k g(i_k)$ of a quantity $g$ has
# variance $\operatorname{Var}_P(g)/B$ from plain draws, but only the part *within* segments from
# stratified ones, $\frac{1}{B^2}\sum_k \operatorname{Var}(g \mid \text{segment } k)$: the variation between
# segments is gone (the law of total variance). A quantity that changes along the buffer gains most, and a
# ring buffer stores its transitions in the order they came, so their age is one. The check, on the
# 8-leaf tree: many batches of each kind, each leaf's count per batch against the formulas.

# %%
n_batches = reduce_in_quick(20_000, 2_000)
plain = np.stack([tree.find(plain_prefix_sums(tree.total, B, rng)) for _ in range(n_batches)])
stratified = np.stack([tree.find(stratified_prefix_sums(tree.total, B, rng)) for _ in range(n_batches)])
plot_count_spread(exact, cumulative, plain, stratified);

# %%
display(Markdown(stratified_reading(exact, cumulative, plain, stratified)))

# %% [markdown]
# ## Naive $O(N)$ against the tree's $O(\log N)$
#
# What it costs to draw a batch of 64, and to write 64 new priorities, as the buffer grows: the naive way
# (the running sum rebuilt at every draw, as it must be when priorities change after every update), the
# library's `SumTree.find` and `SumTree.update`, and their compiled kernels alone (the part of a call that
# is not argument checking). Every call gets fresh random inputs, as in training; one more column draws the
# same 64 prefix sums every time, to show what the cache does. The reading below the table is written from
# the measurements.

# %%
from ddpg_lib.lessons.sum_tree import costs_reading, costs_table, operation_costs, plot_costs

sizes = [10**3, 10**4, 10**5, 10**6] if not quick_mode() else [10**3, 10**4, 10**5]
costs = [operation_costs(n, calls=reduce_in_quick(100, 20)) for n in sizes]
plot_costs(costs);

# %%
display(Markdown(costs_table(costs)))
display(Markdown(costs_reading(costs)))

# %% [markdown]
# ## Importance-sampling weights
#
# Prioritised sampling changes the distribution the critic learns from. Schaul et al. correct it with
#
# $$w_i = \frac{(N \cdot P(i))^{-\beta}}{\max_j (N \cdot P(j))^{-\beta}},$$
#
# where the maximum runs over the whole buffer — it belongs to the transition with the smallest
# priority, which is what the min tree is for. $\beta = 0$ gives all ones (no correction), $\beta = 1$
# the full correction. The critic loss becomes $\frac{1}{B}\sum_i w_i (y_i - Q(s_i, a_i))^2$.

# %%
buf = PrioritizedReplayBuffer(100, obs_dim=2, act_dim=1, alpha=0.6, seed=0)
for k in range(100):
    buf.add([k, 0], [0.0], 0.0, [k + 1, 0], False)
td = rng.standard_normal(100) * 2
buf.update_priorities(np.arange(100), td)
batch = buf.sample(8, beta=0.4)
formula = is_weights(sampling_probabilities(td, 0.6), 0.4)[batch.indices]
print("buffer weights :", batch.weights.round(4))
print("formula        :", formula.round(4))

# %% [markdown]
# ## Move α and β
#
# α shapes the sampling distribution over a set of TD errors: 0 is uniform, 1 is proportional to
# $|\delta|$. β sets how much of the resulting bias the weights undo. (In a static viewer you see the
# default values; in Jupyter or Colab the picture redraws as you drag.)

# %%
td_errors = rng.exponential(1.0, size=40)
alpha_widget(td_errors)

# %%
beta_widget(td_errors, alpha=0.6)

# %% [markdown]
# ## Summary
#
# - Proportional sampling needs the running sum of priorities; a sum tree keeps it in $O(\log N)$
#   per update and answers each draw in $O(\log N)$.
# - Recomputing parents from children (never adding deltas) keeps the root exact; descending right
#   only into positive mass never returns an empty slot.
# - A batch is drawn stratified: one prefix sum in each of $B$ equal segments of the mass. Every leaf
#   keeps its expected count $B\,P(i)$, the counts vary less than with independent draws, and so does
#   every average the batch estimates.
# - The tree's cost grows slowly with $N$ and the naive cost linearly; at a million leaves what the tree
#   pays for is memory, not depth.
# - IS weights use the buffer-wide maximum, i.e. the smallest stored priority.
#
# ## Exercises
#
# Each has a hint; click *Solution* to check yourself. The cells under exercises 2, 4 and 5 check your
# code.
#
# 1. Give `TinySumTree` a capacity that is not a power of two, say 6, fill it, and compare its
#    sampling frequencies with the exact probabilities as above. Does sampling still work? Which
#    property of `find` does break? *Hint:* `odd = TinySumTree(6)`, fill it with `priorities[:6]`, then
#    print `[odd.find(s) for s in np.linspace(0, odd.nodes[1], 12, endpoint=False)]`: in which order do
#    the leaves come?
#
# <details><summary>Solution</summary>
#
#    Sampling still works: every internal node still holds the sum of its subtree, and every leaf
#    is reached by exactly one interval of prefix sums of length $p_i$, so the frequencies match.
#    What breaks is the *order*: with 6 leaves at nodes 6–11, node 3's children are leaves 0 and 1 and
#    node 2's subtree holds leaves 2–5, so the printed list runs 2, 4, 5, …, 0, 0, 1, 1 and `find` no
#    longer satisfies $\sum_{k<i} p_k \le s < \sum_{k\le i} p_k$. The leaves sit at two depths, which is
#    why `draw_tree` refuses the tree. The library pads to a power of two so that the defining prefix
#    property holds.
#
# </details>
#
# 2. Subclass `TinySumTree` so that `update` adds the change `value - old` to every ancestor instead of
#    recomputing it from the children. The cell below writes a million random values spanning $10^{-6}$ to
#    $10^{6}$ into 1,024 leaves through your tree and through `TinySumTree`, compares each root with the
#    exact sum of the leaves every 100,000 updates, then sets every leaf back to 0. How far does the root
#    drift, and what is left once the tree is empty? *Hint:* read the old leaf before you overwrite it:
#    `change = value - self.nodes[node]`.
#
# <details><summary>Solution</summary>
#
# ```python
# class DeltaSumTree(TinySumTree):
#     def update(self, i, value):
#         node = i + self.capacity
#         change = value - self.nodes[node]
#         self.nodes[node] = value
#         while node > 1:
#             node //= 2
#             self.nodes[node] += change
# ```
#
#    Measured (seed 0): after a million updates the root is off by about $10^{-13}$ of the total, a few
#    $10^{-6}$ in absolute terms. Had every addition's rounding error ($2^{-53}$ of the sum) pushed the same
#    way, $10^6$ of them would give $10^{-10}$; they have both signs and partly cancel, so the drift wanders
#    like a random walk, about $\sqrt{n}\,2^{-53}$. Small as that is against the total, it is larger than the
#    smallest priorities ($10^{-6}$), whose share of the mass is then noise. And the drift never goes away:
#    after every leaf is set back to 0, the root still holds a few $10^{-6}$ and some internal nodes are
#    negative, so `find` on an empty tree would not fail but descend into mass that is not there.
#    Recomputing each parent from its two children keeps the error at $\text{depth} \cdot 2^{-53}$ of the
#    total, however many updates came before, and an emptied tree is exactly 0.
#
# </details>

# %%
from ddpg_lib.lessons.sum_tree import drift_report


class DeltaSumTree(TinySumTree):
    """TinySumTree whose update adds the change to every ancestor instead of recomputing them."""

    def update(self, i, value):
        raise NotImplementedError  # replace this line: add value - old to the leaf and every ancestor


def check_drift(tree_class, n_updates=reduce_in_quick(1_000_000, 100_000)):
    try:
        report = drift_report(tree_class(1024), TinySumTree(1024), n_updates)
    except NotImplementedError:
        return print("Exercise 2: write DeltaSumTree.update, then rerun this cell.")
    display(Markdown(report))
    print("Correct: your tree adds the changes; the table shows how far its root drifts.")


check_drift(DeltaSumTree)

# %% [markdown]
# 3. The OpenAI baselines buffer never sampled its newest transition. Write a test that would have
#    caught it. *Hint:* fill a buffer with equal priorities and count how often the last slot is drawn.
#
# <details><summary>Solution</summary>
#
#    Add $N$ transitions with equal priority, draw many batches and count each slot: every slot,
#    the newest included, should come up about equally often (a chi-square test over the $N$
#    counts). Baselines' newest slot is never drawn, so its count is 0 and the test fails at once;
#    `tests/test_replay.py` has such a test, and `per_skip_newest=True` reproduces the bug on purpose.
#
# </details>
#
# 4. Write `find` yourself, for the flat list `nodes` of a tree with `capacity` leaves (a power of
#    two; node 1 is the root, node $i$ has children $2i$ and $2i + 1$). The cell below checks it
#    against `TinySumTree.find` on 2,000 random prefix sums. *Hint:* one loop, while `node < capacity`.
#
# <details><summary>Solution</summary>
#
# ```python
# def my_find(nodes, capacity, s):
#     node = 1
#     while node < capacity:
#         left = 2 * node
#         if s < nodes[left]:
#             node = left
#         else:
#             s -= nodes[left]
#             node = left + 1
#     return node - capacity
# ```
#
# </details>

# %%
def my_find(nodes, capacity, s):
    """Return the leaf index (0 .. capacity - 1) whose prefix-sum interval holds s."""
    raise NotImplementedError  # replace this line with your descent


def check_find(find):
    draws = np.random.default_rng(1).random(2_000) * tiny.nodes[1]
    try:
        got = [find(tiny.nodes, tiny.capacity, s) for s in draws]
    except NotImplementedError:
        return print("Exercise 4: write my_find, then rerun this cell.")
    wrong = [s for s, leaf in zip(draws, got) if leaf != tiny.find(s)]
    assert not wrong, f"my_find disagrees with TinySumTree.find, e.g. at s = {wrong[0]:.3f}"
    print("Correct: my_find agrees with TinySumTree.find on 2,000 prefix sums.")


check_find(my_find)

# %% [markdown]
# 5. Write `update` yourself: set leaf `i` to `value` in `nodes` and repair every ancestor, recomputing
#    each from its two children. The cell checks that after 500 random updates every internal node is the
#    sum of its children and the root the sum of the leaves. *Hint:* the leaf of `i` is node `i + capacity`;
#    its parent is `node // 2`.
#
# <details><summary>Solution</summary>
#
# ```python
# def my_update(nodes, capacity, i, value):
#     node = i + capacity
#     nodes[node] = value
#     while node > 1:
#         node //= 2
#         nodes[node] = nodes[2 * node] + nodes[2 * node + 1]
# ```
#
# </details>

# %%
def my_update(nodes, capacity, i, value):
    """Write value into leaf i of the flat tree `nodes` and recompute its ancestors."""
    raise NotImplementedError  # replace this line with your walk up the tree


def check_update(update, capacity=16, n_updates=500):
    nodes, leaves, draws = [0.0] * (2 * capacity), np.zeros(capacity), np.random.default_rng(2)
    try:
        for _ in range(n_updates):
            i, value = int(draws.integers(capacity)), float(draws.exponential())
            update(nodes, capacity, i, value)
            leaves[i] = value
    except NotImplementedError:
        return print("Exercise 5: write my_update, then rerun this cell.")
    assert np.allclose(nodes[capacity:], leaves), "a leaf holds the wrong value"
    for node in range(1, capacity):
        assert np.isclose(nodes[node], nodes[2 * node] + nodes[2 * node + 1]), f"node {node} is not the sum of its children"
    assert np.isclose(nodes[1], leaves.sum())
    print(f"Correct: after {n_updates} updates every parent is the sum of its children.")


check_update(my_update)
