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
# $P(i) = p_i^\alpha / \sum_k p_k^\alpha$, once for every transition of every minibatch, at every training
# step, from a buffer of up to a million transitions (the report's buffer size) whose priorities change
# after every update. Doing that fast is a data-structure problem. By the end of this lesson you will
#
# - see why uniform sampling is easy and proportional sampling is not;
# - build a small sum tree in plain Python, step by step, and draw it;
# - follow `find(s)` down the tree, level by level, with a slider over $s$;
# - check its sampling frequencies against the exact probabilities;
# - draw a batch the way the library does, one prefix sum in each of 64 equal segments of the mass, and
#   see why that lowers the variance of what the batch estimates;
# - time naive $O(N)$ sampling against the tree's $O(\log N)$, and the tree's updates, and read from the
#   table when the tree's cost follows its depth and when it follows memory;
# - compute importance-sampling weights, and feel $\alpha$ and $\beta$ with two sliders.
#
# This lesson trains nothing and needs no simulator: every cell runs in seconds on any CPU.

# %% [markdown]
# **Setup** (the same cell in every lesson). Locally, install the library with the lessons' extras from
# the repository root: `pip install -e ".[pybullet,notebooks]"` on Python ≤ 3.11, or
# `pip install -e ".[mujoco,notebooks]"` on Python 3.12 and newer, where PyBullet has no wheel. In Colab
# this cell clones the repository and installs the library (seconds; Colab's own torch, numpy,
# matplotlib and ipywidgets stay as they are). A lesson that trains asks for its task with `task_env`,
# which installs the simulator it needs: PyBullet, the report's, where it has a wheel, otherwise MuJoCo's
# twin of the task (`InvertedPendulum-v5`, `Hopper-v5`). **Colab runs Python 3.13: there the lessons
# train on MuJoCo.** Whichever simulator trains, the evidence sections show the committed runs of both
# side by side. (`task_env(..., build_pybullet=True)` builds PyBullet from source instead, which takes
# several minutes.)

# %%
import os
import subprocess
import sys

REPO = "ddpg-per/ddpg-per"  # GitHub owner/name; for a fork: python scripts/set_repo.py OWNER/NAME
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
from ddpg_lib.experiments import markdown_table
from ddpg_lib.experiments.quick import quick_mode, reduce_in_quick
from ddpg_lib.lessons.widgets import alpha_widget, beta_widget, is_weights, sampling_probabilities

rng = np.random.default_rng(0)

# %% [markdown]
# ## Uniform is easy, proportional is not
#
# Uniform sampling from $N$ stored transitions is one random integer: $O(1)$. Proportional sampling
# the obvious way builds the running sum of all priorities, draws $s$ uniformly in $[0, \text{total})$ and
# searches the running sum for the first entry above $s$: $O(N)$ work per batch for the running sum.
# Since the priorities change after every update, the running sum must be rebuilt before every batch.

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
# its two children; the root holds the total. In an array, node $i$ has children $2i$ and $2i+1$, the
# root is node 1, and with a capacity of $C$ leaves (a power of two) leaf $i$ is node $C + i$.
#
# - **update** a leaf: write it, then walk up to the root recomputing each parent: $O(\log N)$.
# - **find** the leaf for a prefix sum $s \in [0, \text{total})$: from the root, go left if
#   $s < \text{left sum}$, else subtract the left sum and go right: $O(\log N)$.
#
# Drawing $s$ uniformly in $[0, \text{total})$ and finding its leaf samples leaf $i$ with probability
# $p_i / \sum_k p_k$, exactly. (In this section a leaf holds any nonnegative number $p_i$. The replay
# buffer stores $p_i^\alpha$ in its leaves, so that the same draw samples $P(i)$.)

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
# left child's sum: if $s$ is smaller, the leaf lies in the left subtree; otherwise the descent skips the
# left subtree's mass (it subtracts it from $s$) and goes right. Each red node below carries the $s$ left
# over on arrival. The leaf it reaches satisfies $\sum_{k<i} p_k \le s < \sum_{k \le i} p_k$ for the $s$ it
# started with, as the title checks. Drag the slider, the fraction $s / \text{total}$ (a static viewer
# shows 0.4). (`draw_tree`, which draws these pictures, is in `ddpg_lib/lessons/sum_tree.py` with the
# lesson's other plotting and timing helpers.)

# %%
from ddpg_lib.lessons.widgets import SliderPlot

cumulative = np.concatenate([[0.0], np.cumsum(priorities)])   # [0, p_0, p_0 + p_1, ..., total]


def draw_descent(fig, fraction):
    s = fraction * tiny.nodes[1]
    leaf = tiny.find(s)
    ax = fig.subplots()
    draw_tree(tiny.nodes, tiny.capacity, ax, tiny.descent(s))
    ax.set_title(f"find(s = {s:.3f}) reaches leaf {leaf}: {cumulative[leaf]:.3f} ≤ s < {cumulative[leaf + 1]:.3f}")


SliderPlot(draw_descent, {"fraction": (0.0, 0.99, 0.01, 0.4)}, figsize=(10, 3.8))

# %% [markdown]
# Sampling frequencies against the exact probabilities $p_i / \sum_k p_k$. Each frequency is an average of
# $n$ draws, so its standard deviation is $\sqrt{P(i)(1 - P(i))/n} \le 0.5/\sqrt{n}$; the cell checks that
# no gap exceeds five times that bound.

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
print(f"largest gap: {np.abs(freq - exact).max():.4f} (five standard deviations at most: {2.5 / np.sqrt(n_draws):.4f})")
assert np.abs(freq - exact).max() < 2.5 / np.sqrt(n_draws)

# %% [markdown]
# ## `ddpg_lib.SumTree`: the same loops, batched and compiled
#
# The library's tree runs the same two loops, with three additions and one more guard:
#
# - any capacity: the leaves are padded to a power of two, and the padding leaves stay 0;
# - batched `find` and `update` over arrays of prefix sums and leaves;
# - a min tree beside the sums, whose root is the smallest priority (the IS weights below need it);
# - a guard against floating-point rounding: the descent goes right only where the right subtree has
#   positive mass, so a prefix sum that rounding has pushed to the total or past it never reaches an empty
#   leaf. (The other guard, recomputing each parent from its children instead of adding deltas, is
#   `TinySumTree`'s too; exercise 2 shows why it matters.)
#
# The loops are compiled with numba (`numba.njit`); each kernel's `py_func` is the same code as plain
# Python. Here is the descent; `tree[node, 0]` is a node's sum and `tree[node, 1]` its minimum:

# %%
from ddpg_lib.core.sum_tree import find_kernel

print(inspect.getsource(find_kernel.py_func))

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
# Appendix B.2.1) draws them **stratified**: it cuts the total mass $T$ into $B$ equal segments
# $[kT/B,\,(k+1)T/B)$ and draws one prefix sum uniformly inside each,
#
# $$s_k = (k + u_k)\,\frac{T}{B}, \qquad u_k \sim U[0, 1), \quad k = 0, \dots, B - 1 .$$
#
# Each $s_k$ is uniform within its segment, so leaf $i$ still gets $B\,P(i)$ draws per batch on average;
# what changes is how much that number varies. Below: the two prefix-sum functions, a check that the
# library's `sample_stratified` picks exactly the leaves of the second one, and one batch of each on the
# line of prefix sums (coloured bands: the leaves' intervals; grey ticks: the 64 segments).

# %%
from ddpg_lib.lessons.sum_tree import plot_strata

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
# **Why the variance drops.** Let $n_i = \sum_k \mathbb{1}[s_k \text{ falls in leaf } i]$ be the number of
# times leaf $i$, whose interval has length $p_i$, appears in a batch.
#
# - Plain draws are $B$ independent trials, each landing in leaf $i$ with chance $P(i) = p_i / T$, so
#   $n_i$ is binomial: $\operatorname{Var} n_i = B\,P(i)\,(1 - P(i))$.
# - Stratified draws are independent too, but each has its own chance: the draw in segment $k$ lands in
#   leaf $i$ with chance $q_{ik}$, the share of segment $k$ that leaf $i$'s interval covers. The $q_{ik}$
#   add up to $B\,P(i)$ (the same mean), and the variances of the $B$ independent 0/1 outcomes add:
#   $\operatorname{Var} n_i = \sum_k q_{ik}(1 - q_{ik}) = B\,P(i) - \sum_k q_{ik}^2$. Since
#   $\sum_k q_{ik}^2 \ge (\sum_k q_{ik})^2 / B$, this is at most the binomial $B\,P(i)(1 - P(i))$, with
#   equality only if the leaf covers every segment equally. A leaf that covers a whole segment has
#   $q_{ik} = 1$ there: it is in the batch for certain. A leaf with $P(i) \ge 2/B$ always covers a whole
#   segment, wherever its interval starts.
#
# The same holds for anything a batch estimates. The batch mean $\frac1B\sum_k g(i_k)$ of a quantity $g$
# of the transitions has variance $\operatorname{Var}_P(g)/B$ from plain draws, and
# $\frac{1}{B^2}\sum_k \operatorname{Var}(g \mid \text{segment } k)$ from stratified ones. By the law of total
# variance, $\operatorname{Var}_P(g)$ is the mean of the variances within the segments plus the variance
# of the segments' means; stratifying removes the second part. So the gain is largest for a quantity that
# changes steadily along the line of prefix sums, where the segments' means differ most. A transition's
# age is such a quantity: the leaves are the buffer's slots in order, and a ring buffer fills its slots in
# the order the transitions arrive, so the slot index tracks the age (up to the one place where the ring
# wraps around).
#
# The check, on the 8-leaf tree: many batches of each kind, each leaf's count per batch against the two
# formulas, computed below from the prefix sums.

# %%
n_batches = reduce_in_quick(20_000, 2_000)
plain = np.stack([tree.find(plain_prefix_sums(tree.total, B, rng)) for _ in range(n_batches)])
stratified = np.stack([tree.find(stratified_prefix_sums(tree.total, B, rng)) for _ in range(n_batches)])
counts = {name: np.stack([np.bincount(row, minlength=8) for row in leaves])  # (batches, leaves)
          for name, leaves in (("plain", plain), ("stratified", stratified))}


def stratified_std(cumulative, batch_size):
    """sqrt(sum_k q_ik (1 - q_ik)), where q_ik is the share of segment k that leaf i's interval covers."""
    total = cumulative[-1]
    edges = np.linspace(0.0, total, batch_size + 1)                    # the segments' ends
    overlap = np.minimum(cumulative[1:, None], edges[None, 1:]) - np.maximum(cumulative[:-1, None], edges[None, :-1])
    q = np.clip(overlap, 0.0, None) / (total / batch_size)             # (leaves, segments)
    return np.sqrt((q * (1 - q)).sum(axis=1))


formula = {"plain": np.sqrt(B * exact * (1 - exact)), "stratified": stratified_std(cumulative, B)}
display(Markdown(markdown_table([{
    "leaf": i, "P(i)": f"{exact[i]:.3g}", "B·P(i)": f"{B * exact[i]:.2f}",
    "mean count, plain": f"{counts['plain'][:, i].mean():.2f}",
    "mean count, stratified": f"{counts['stratified'][:, i].mean():.2f}",
    "std, plain": f"{counts['plain'][:, i].std():.2f}", "binomial formula": f"{formula['plain'][i]:.2f}",
    "std, stratified": f"{counts['stratified'][:, i].std():.2f}", "stratified formula": f"{formula['stratified'][i]:.2f}",
    "in every stratified batch": "yes" if counts["stratified"][:, i].min() > 0 else "no",
} for i in range(8)])))
print(f"{n_batches:,} batches of each kind. Std of a batch's mean slot index: plain "
      f"{plain.mean(axis=1).std():.3f}, stratified {stratified.mean(axis=1).std():.3f}")

for name, c in counts.items():
    assert np.all(np.abs(c.mean(axis=0) - B * exact) <= 5 * formula[name] / np.sqrt(n_batches) + 1e-9)  # unbiased
    assert np.allclose(c.std(axis=0), formula[name], rtol=0.1, atol=0.02)  # the formula's spread
assert np.all(formula["stratified"] <= formula["plain"] + 1e-12)
assert np.all(formula["stratified"][exact >= 2 / B] < formula["plain"][exact >= 2 / B] / 3)  # the large leaves
assert np.all(formula["stratified"][exact < 1 / B] > 0.8 * formula["plain"][exact < 1 / B])  # the tiny ones
assert counts["stratified"][:, exact >= 2 / B].min() > 0  # leaves covering a whole segment: always drawn
assert stratified.mean(axis=1).std() < plain.mean(axis=1).std() / 3

# %% [markdown]
# **What to look at.** The two *mean count* columns both match $B\,P(i)$: stratifying biases nothing. The
# *std* columns match their formulas, and the stratified ones are several times smaller for every leaf
# with a large share of the mass; only the tiny leaves 2 and 3, which never cover much of any segment,
# keep nearly their binomial spread. The leaves marked *yes* cover at least one whole segment and are in
# every stratified batch. The printed line is the average the last paragraph predicted would gain most:
# the mean slot index of a batch (in a ring buffer, the mean age of its transitions) varies far less from
# one stratified batch to the next. The cell's `assert`s check each of these claims.

# %% [markdown]
# ## Naive $O(N)$ against the tree's $O(\log N)$
#
# What it costs to draw a batch of 64, and to write 64 new priorities, as the buffer grows from a thousand
# to a million transitions, in processor time per call:
#
# - *naive sample*: the running sum rebuilt at every draw, as it must be when priorities change after
#   every update (`naive_sample` above); *naive update*: a write into the array of priorities;
# - `SumTree.find` and `SumTree.update`, the library's calls, which check their arguments first;
# - *find kernel* and *update kernel*: the compiled loops alone, without the checks;
# - *same sums*: the find kernel given the same 64 prefix sums at every call, instead of fresh random ones
#   as in training, which shows what the processor gains when a descent's path repeats.
#
# `ddpg_lib.lessons.sum_tree.operation_costs` takes each figure as the best of 15 passes, processor time
# only (the time other programs hold the processor is left out).

# %%
from ddpg_lib.lessons.sum_tree import operation_costs

sizes = [10**3, 10**4, 10**5, 10**6] if not quick_mode() else [10**3, 10**4, 10**5]
print(f"Timing 7 operations on trees of {sizes[0]:,} to {sizes[-1]:,} leaves: about 5 seconds on a 2-core CPU")
costs = [operation_costs(n, batch_size=B, calls=reduce_in_quick(100, 20)) for n in sizes]

fig, axes = plt.subplots(1, 2, figsize=(11, 3.8), sharey=True)
panels = (("sample a batch of 64", ("naive sample", "SumTree.find", "find kernel")),
          ("update 64 priorities", ("naive update", "SumTree.update", "update kernel")))
for ax, (title, keys) in zip(axes, panels):
    for key, style in zip(keys, ("o-", "s-", "^--")):
        ax.loglog(sizes, [row[key] for row in costs], style, label=key)
    ax.set(xlabel="transitions stored N", title=title)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
axes[0].set_ylabel("µs of processor time per call");

# %%
def ns_per_level(row, key):
    """A kernel's time per level of one descent: its µs per call over (B descents × depth levels)."""
    return row[key] * 1e3 / (B * row["depth"])


display(Markdown("**Sampling a batch of 64** (µs per call, and ns per level of one descent)"))
display(Markdown(markdown_table([{
    "N": f"{r['N']:,}", "depth": r["depth"], "tree (MiB)": f"{r['tree MiB']:.2f}",
    "naive sample": f"{r['naive sample']:,.1f}", "SumTree.find": f"{r['SumTree.find']:.1f}",
    "find kernel": f"{r['find kernel']:.1f}", "ns per level": f"{ns_per_level(r, 'find kernel'):.1f}",
    "same sums: kernel": f"{r['find kernel, same sums']:.1f}",
    "same sums: ns per level": f"{ns_per_level(r, 'find kernel, same sums'):.1f}",
} for r in costs])))
display(Markdown("**Updating 64 priorities, and one training step** (one sample and one update; µs per call)"))
display(Markdown(markdown_table([{
    "N": f"{r['N']:,}", "naive update": f"{r['naive update']:.1f}", "SumTree.update": f"{r['SumTree.update']:.1f}",
    "update kernel": f"{r['update kernel']:.1f}",
    "step, naive": f"{r['naive sample'] + r['naive update']:,.1f}",
    "step, SumTree": f"{r['SumTree.find'] + r['SumTree.update']:.1f}",
} for r in costs])))

small, large = costs[0], costs[-1]
assert large["naive sample"] > 10 * large["SumTree.find"]  # at the largest N the tree wins by far
assert large["naive sample"] / small["naive sample"] > 5 * large["SumTree.find"] / small["SumTree.find"]

# %% [markdown]
# **What to look at.**
#
# - **The naive column grows about tenfold for each tenfold N** once N is past ten thousand or so: every
#   call reads all N priorities. At N = 10³ a good part of its cost is the fixed cost of its numpy calls,
#   which is why it grows less from 10³ to 10⁴.
# - **The tree's columns grow far less.** A thousand times more leaves add only 10 levels to each descent
#   (the depth column, $\lceil \log_2 N \rceil$, goes from 10 to 20). The cell's `assert`s check that the naive
#   cost grows more than five times as much as the tree's over the table, and that at the largest N the
#   tree is more than ten times cheaper. At N = 10³ the two ways are within a small factor of each other,
#   and which one is cheaper there can depend on the machine.
# - **Depth or memory: read the *ns per level* columns.** Dividing a kernel's time by the levels it walks
#   (64 descents × depth) tells what makes it grow. Where the time per level stays about the same from one
#   row to the next, the cost grows with the depth alone; where it rises, each level costs more. With the
#   *same sums* every call, the nodes a descent visits stay in the processor's caches, and the processor
#   learns which way each comparison goes (branch prediction): the time per level stays about flat at every
#   N, the pure cost of depth. With fresh sums, as in training, the time per level is higher from the start
#   (each comparison goes either way at random, and the processor guesses many of them wrong). It stays
#   about flat while the tree fits in the faster caches (a core's L2 cache usually holds between a quarter
#   of a MiB and a few MiB: compare the *tree (MiB)* column) and rises once the tree outgrows them, when
#   the lower levels of a fresh descent wait for slower caches or main memory. So from 10³ to 10⁴ leaves
#   the tree's cost typically follows its depth, and from there on memory adds to it: at 10⁶ leaves
#   (32 MiB) each level of a fresh descent costs clearly more than at 10³.
# - **The argument checks** (`SumTree.find` minus *find kernel*) do the same work at every N (they check
#   the 64 prefix sums), a microsecond or a few per call: they matter at small N only, and at large N the
#   difference of the two columns is within the noise of the measurement.
# - **Updating.** The naive write is the cheapest update of all, but it leaves the running sum stale,
#   which is why every naive sample pays to rebuild it. The tree's update walks each of the 64 leaves up
#   to the root, so its cost grows with depth and memory as `find`'s does. The last two columns add one
#   sample and one update, one training step's worth.
# - These are processor times on the machine that ran this notebook; other programs sharing its caches
#   make the large sizes vary from run to run, and another processor gives other numbers, but as a
#   rule the same shapes.

# %% [markdown]
# ## Importance-sampling weights
#
# Prioritised sampling changes the distribution the critic learns from. Schaul et al. correct it with
#
# $$w_i = \frac{(N \cdot P(i))^{-\beta}}{\max_j (N \cdot P(j))^{-\beta}},$$
#
# where the maximum runs over the whole buffer. It belongs to the transition with the smallest
# probability, hence the smallest priority, which is what the min tree is for. $\beta = 0$ gives all ones
# (no correction), $\beta = 1$ the full correction. The critic loss becomes
# $\frac{1}{B}\sum_i w_i (y_i - Q(s_i, a_i))^2$. The cell fills a buffer of 100 transitions, gives them
# random TD errors, samples 8 with $\beta = 0.4$ and compares the buffer's weights with the formula.

# %%
buf = PrioritizedReplayBuffer(100, obs_dim=2, act_dim=1, alpha=0.6, seed=0)
for k in range(100):
    buf.add([k, 0], [0.0], 0.0, [k + 1, 0], False)
td = rng.standard_normal(100) * 2
buf.update_priorities(np.arange(100), td)
batch = buf.sample(8, beta=0.4)
formula_weights = is_weights(sampling_probabilities(td, 0.6), 0.4)[batch.indices]
print("buffer weights :", batch.weights.round(4))
print("formula        :", formula_weights.round(4))
assert np.allclose(batch.weights, formula_weights)

# %% [markdown]
# ## Move α and β
#
# Forty TD errors, sorted from the largest $|\delta|$ (left) to the smallest. α shapes the sampling
# distribution: at α = 0 every bar sits on the dashed line $1/N$ (uniform); as α grows towards 1
# (proportional to $|\delta|$), the large errors on the left take more and more of the probability. β sets
# how much of the resulting bias the weights undo: at β = 0 every weight is 1; as β grows, the weights of
# the often-sampled transitions on the left shrink, while the least likely one (right) keeps weight 1.
# (A static viewer shows α = 0.6 and β = 0.4; in Jupyter or Colab the picture redraws as you drag.)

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
# - Recomputing parents from their children (never adding deltas) keeps the root within a few rounding
#   errors of the sum of the leaves however many updates came before, and an emptied tree exactly 0;
#   descending right only into positive mass never returns an empty slot.
# - A batch is drawn stratified: one prefix sum in each of $B$ equal segments of the mass. Every leaf
#   keeps its expected count $B\,P(i)$, the counts vary less than with independent draws, and so does
#   every average the batch estimates.
# - The naive cost grows linearly with $N$. The tree's grows with its depth, $\log_2 N$, while the tree fits
#   in the processor's caches, and faster once it outgrows them: at a million leaves (32 MiB) each level of
#   a fresh descent waits longer for memory. Dividing the time by the levels walked tells the two apart.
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
#    node 2's subtree holds leaves 2–5, so the printed list is 2, 4, 5, 5, 5, 5, 5, 0, 0, 1, 1, 1 (leaf 3,
#    almost empty, is skipped) and `find` no longer satisfies $\sum_{k<i} p_k \le s < \sum_{k\le i} p_k$. The
#    leaves sit at two depths, which is why `draw_tree` refuses the tree. The library pads to a power of
#    two so that this prefix property holds.
#
# </details>
#
# 2. Subclass `TinySumTree` so that `update` adds the change `value - old` to every ancestor instead of
#    recomputing it from the children. The cell below writes a million random values spanning $10^{-6}$ to
#    $10^{6}$ into 1,024 leaves through your tree and through `TinySumTree`, compares each root with the
#    exact sum of the leaves ten times along the way, then sets every leaf back to 0. How far does the root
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
from ddpg_lib.lessons.sum_tree import root_drift


class DeltaSumTree(TinySumTree):
    """TinySumTree whose update adds the change to every ancestor instead of recomputing them."""

    def update(self, i, value):
        raise NotImplementedError  # replace this line: add value - old to the leaf and every ancestor


def emptied(tree):
    """Set every leaf of tree to 0; return its root and its smallest internal node."""
    for i in range(tree.capacity):
        tree.update(i, 0.0)
    return tree.nodes[1], min(tree.nodes[1:tree.capacity])


def check_drift(tree_class, n_updates=reduce_in_quick(1_000_000, 100_000)):
    try:
        tree_class(2).update(0, 1.0)
    except NotImplementedError:
        return print("Exercise 2: write DeltaSumTree.update, then rerun this cell.")
    print(f"{n_updates:,} updates through each of two trees, in plain Python: about {max(1, n_updates // 200_000)} "
          "seconds on a 2-core CPU")
    adding, recomputing = tree_class(1024), TinySumTree(1024)
    added, recomputed = (root_drift(t, n_updates, every=n_updates // 10) for t in (adding, recomputing))
    assert max(r["relative"] for r in added) < 1e-6, "the root is far from the sum of the leaves: check the update"
    display(Markdown(markdown_table([{
        "updates": f"{a['updates']:,}", "adding: relative drift": f"{a['relative']:.1e}",
        "adding: absolute drift": f"{a['absolute']:.1e}", "n · 2⁻⁵³ (no cancelling)": f"{a['updates'] * 2**-53:.1e}",
        "smallest leaf": f"{a['smallest leaf']:.1e}", "recomputing: relative drift": f"{r['relative']:.1e}",
    } for a, r in zip(added, recomputed)])))
    (root_a, low_a), (root_r, low_r) = emptied(adding), emptied(recomputing)
    assert (root_a, low_a) != (0.0, 0.0), "the emptied tree is exactly 0: this update recomputes; add the change"
    print(f"Emptied: adding leaves root {root_a:.2e} and smallest internal node {low_a:.2e}; "
          f"recomputing leaves {root_r:g} and {low_r:g}")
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
#    counts; stratified draws vary less than independent ones, so the test is on the safe side).
#    Baselines' newest slot is never drawn, so its count is 0 and the test fails at once;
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
