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
# - measure naive $O(N)$ sampling against the tree's $O(\log N)$;
# - compute importance-sampling weights, and feel $\alpha$ and $\beta$ with two sliders.

# %% [markdown]
# **Setup** (the same cell in every lesson). Locally, `pip install -r requirements.txt` from the
# repository root is all you need. In Colab this cell clones the repository and installs the library
# (seconds; Colab's own torch, numpy, matplotlib and ipywidgets stay as they are). A lesson that
# needs a simulator installs it when it first asks for its task: PyBullet, the report's, where it has
# a wheel (Python ≤ 3.11), otherwise MuJoCo's version of the task (`task_env(..., build_pybullet=True)`
# builds PyBullet from source instead, which takes several minutes).

# %%
import os
import subprocess
import sys

REPO = "ddpg-per/ddpg-per"  # GitHub owner/name; for a fork: python -m ddpg_lib.bootstrap set-repo OWNER/NAME
if "google.colab" in sys.modules:
    if not os.path.isdir("ddpg-per"):
        url = os.environ.get("DDPG_LIB_REPO_URL", f"https://github.com/{REPO}")
        subprocess.run(["git", "clone", "--depth", "1", "--quiet", url, "ddpg-per"], check=True)
        subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "-e", "ddpg-per"], check=True)
    sys.path.insert(0, os.path.abspath("ddpg-per"))
from ddpg_lib.bootstrap import prepare_notebook

prepare_notebook()

# %%
import inspect
import time

import matplotlib.pyplot as plt
import numpy as np

from ddpg_lib import PrioritizedReplayBuffer, SumTree
from ddpg_lib.quick import quick_mode, reduce_in_quick
from ddpg_lib.widgets import alpha_widget, beta_widget, is_weights, sampling_probabilities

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
def draw_tree(nodes, capacity, ax, path=()):
    """Every node's value; the nodes on ``path`` (from ``descent``) in red, with the s they carry."""
    depth = int(np.log2(capacity))
    carried = dict(path)
    for node in range(1, 2 * capacity):
        level = int(np.log2(node))
        x = (node - 2**level + 0.5) / 2**level
        y = depth - level
        colour = "salmon" if node in carried else "lightyellow" if node >= capacity else "lightblue"
        ax.text(x, y, f"{nodes[node]:.2f}", ha="center", va="center", bbox=dict(boxstyle="round", fc=colour))
        if node in carried:
            ax.text(x, y - 0.38, f"s = {carried[node]:.2f}", ha="center", va="center", fontsize=8, color="darkred")
        if node > 1:
            parent = node // 2
            px = (parent - 2 ** (level - 1) + 0.5) / 2 ** (level - 1)
            on_path = node in carried and parent in carried
            ax.plot([x, px], [y + 0.15, y + 0.85], color="red" if on_path else "gray", lw=2.5 if on_path else 1)
    ax.set_ylim(-0.6, depth + 0.4)
    ax.set_axis_off()


fig, ax = plt.subplots(figsize=(10, 3.5))
draw_tree(tiny.nodes, tiny.capacity, ax)
ax.set_title("a sum tree: leaves (yellow) are priorities, every parent is the sum of its children");

# %% [markdown]
# **Follow one draw.** `find(s)` starts at the root with $s$. At each node it compares $s$ with the
# left child's sum: smaller, and the leaf lies in the left subtree; otherwise the left subtree's mass
# is skipped — subtract it — and the descent goes right. Each red node below carries the $s$ left over
# on arrival; the leaf it reaches satisfies $\sum_{k<i} p_k \le s < \sum_{k \le i} p_k$ for the $s$ it
# started with. Drag the slider, the fraction $s / \text{total}$ (in a static viewer you see 0.4).

# %%
from ddpg_lib.widgets import SliderPlot

cumulative = np.concatenate([[0.0], np.cumsum(priorities)])


def draw_descent(fig, fraction):
    s = fraction * tiny.nodes[1]
    leaf = tiny.find(s)
    ax = fig.subplots()
    draw_tree(tiny.nodes, tiny.capacity, ax, tiny.descent(s))
    ax.set_title(f"find(s = {s:.2f}) reaches leaf {leaf}: {cumulative[leaf]:.2f} ≤ s < {cumulative[leaf + 1]:.2f}")


SliderPlot(draw_descent, {"fraction": (0.0, 0.999, 0.01, 0.4)}, figsize=(10, 3.8))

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
# empty leaf. The kernels are compiled with numba when it is installed; without it, the very same
# Python runs. Here is the descent:

# %%
from ddpg_lib.sum_tree import _find_kernel

print(inspect.getsource(_find_kernel.py_func))

# %%
tree = SumTree(8)
tree.update(np.arange(8), priorities)
print("total:", round(tree.total, 3), " min:", round(tree.min, 3))
print("batched find:", tree.find(rng.random(10) * tree.total))

# %% [markdown]
# ## Naive $O(N)$ against the tree's $O(\log N)$
#
# Time to draw a batch of 64 as the buffer grows (the naive way rebuilds the running sum each time,
# as it must when priorities change after every update).

# %%
sizes = [10**3, 10**4, 10**5, 10**6] if not quick_mode() else [10**3, 10**4, 10**5]
naive_us, tree_us = [], []
for n in sizes:
    p = rng.exponential(1.0, size=n)
    t = SumTree(n)
    t.update(np.arange(n), p)
    reps = 50
    start = time.perf_counter()
    for _ in range(reps):
        naive_sample(p, 64, rng)
    naive_us.append((time.perf_counter() - start) / reps * 1e6)
    start = time.perf_counter()
    for _ in range(reps * 10):
        t.find(rng.random(64) * t.total)
    tree_us.append((time.perf_counter() - start) / (reps * 10) * 1e6)

fig, ax = plt.subplots(figsize=(6, 3.5))
ax.loglog(sizes, naive_us, "o-", label="naive: cumsum + searchsorted")
ax.loglog(sizes, tree_us, "o-", label="SumTree.find")
ax.set(xlabel="transitions stored N", ylabel="µs per batch of 64", title="sampling cost")
ax.legend()
for n, a, b in zip(sizes, naive_us, tree_us):
    print(f"N = {n:>9,}: naive {a:9.1f} µs   tree {b:6.1f} µs   ratio {a / b:7.1f}x")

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
# - IS weights use the buffer-wide maximum, i.e. the smallest stored priority.
#
# ## Exercises
#
# Each has a hint; click *Solution* to check yourself.
#
# 1. Give `TinySumTree` a capacity that is not a power of two, say 6, fill it, and compare its
#    sampling frequencies with the exact probabilities as above. Does sampling still work? Which
#    property of `find` does break? *Hint:* print `[tiny.find(s) for s in np.linspace(0, total, 12, endpoint=False)]`.
#
# <details><summary>Solution</summary>
#
#    Sampling still works: every internal node still holds the sum of its subtree, and every leaf
#    is reached by exactly one interval of prefix sums of length $p_i$, so the frequencies match.
#    What breaks is the *order*: with 6 leaves at nodes 6–11, node 3's subtree holds leaves 0–1 and
#    node 2's holds leaves 2–5, so `find` no longer satisfies
#    $\sum_{k<i} p_k \le s < \sum_{k\le i} p_k$, leaves sit at two depths, and `draw_tree` draws
#    nonsense. The library pads to a power of two so that the defining prefix property holds.
#
# </details>
#
# 2. Replace the recompute-from-children in `update` by adding the change `new - old` to every
#    ancestor. Run a million random updates with values spanning $10^{-6}$ to $10^{6}$: how far
#    does the root drift from `sum(leaves)`? *Hint:* compare `abs(root - sum) / sum` every 100,000 updates.
#
# <details><summary>Solution</summary>
#
#    The drift grows with the number of updates: every addition rounds at the scale of the
#    largest value the sum has held (about $10^{6} \cdot 2^{-53}$ per step), and the errors never
#    cancel, so after many updates small priorities are lost in the noise and the root disagrees
#    with the leaves. Recomputing each parent from its two children keeps the error at
#    $\text{depth} \cdot 2^{-53}$ relative, however many updates came before.
#
# </details>
#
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
