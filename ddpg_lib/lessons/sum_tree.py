"""What ``notebooks/01_sum_tree`` shows, one call per cell: the tree drawn, stratified batches against
plain ones, what sampling and updating cost as the buffer grows, and the root's drift of exercise 2.

Every sentence is written from the measurements it is given, so that it stays true on the machine that
runs the lesson. The library's tree itself is :mod:`ddpg_lib.core.sum_tree`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any, Protocol

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from ddpg_lib.core.sum_tree import SumTree, _find_kernel, _update_kernel
from ddpg_lib.experiments.cells import markdown_table

# -- the tree drawn -----------------------------------------------------------------------


def draw_tree(nodes: Sequence[float], capacity: int, ax: Axes, path: Iterable[tuple[int, float]] = ()) -> None:
    """Every node's value, level by level, on ``ax``; the nodes of ``path`` (``(node, s)`` pairs, as the
    lesson's ``TinySumTree.descent`` gives them) in red, each with the ``s`` it carries there.

    ``nodes`` is the flat heap (node 1 the root, node ``i``'s children ``2i`` and ``2i + 1``, the leaves
    at ``capacity .. 2 capacity - 1``); ``capacity`` must be a power of two, so that every leaf sits on
    the bottom row.
    """
    if capacity < 1 or capacity & (capacity - 1):
        raise ValueError(f"capacity must be a power of two (every leaf on one level), got {capacity}")
    depth = capacity.bit_length() - 1
    carried = dict(path)
    for node in range(1, 2 * capacity):
        level = node.bit_length() - 1
        x, y = (node - 2**level + 0.5) / 2**level, depth - level
        colour = "salmon" if node in carried else "lightyellow" if node >= capacity else "lightblue"
        ax.text(x, y, f"{nodes[node]:.2f}", ha="center", va="center", bbox=dict(boxstyle="round", fc=colour))
        if node in carried:
            ax.text(x, y - 0.38, f"s = {carried[node]:.3f}", ha="center", va="center", fontsize=8, color="darkred")
        if node > 1:
            parent = node // 2
            px = (parent - 2 ** (level - 1) + 0.5) / 2 ** (level - 1)
            on_path = node in carried and parent in carried
            ax.plot([x, px], [y + 0.15, y + 0.85], color="red" if on_path else "gray", lw=2.5 if on_path else 1)
    ax.set_ylim(-0.6, depth + 0.4)
    ax.set_axis_off()


# -- stratified against plain draws ---------------------------------------------------------


def batch_counts(leaves: np.ndarray, n_leaves: int) -> np.ndarray:
    """How often each leaf appears in each batch: ``leaves`` of shape (batches, B) -> (batches, n_leaves)."""
    leaves = np.asarray(leaves, dtype=np.int64)
    batches = leaves.shape[0]
    offsets = (np.arange(batches) * n_leaves)[:, None]
    return np.bincount((leaves + offsets).ravel(), minlength=batches * n_leaves).reshape(batches, n_leaves)


def plain_count_std(probs: np.ndarray, batch_size: int) -> np.ndarray:
    """Standard deviation of each leaf's count in a batch of ``B`` independent draws: the binomial
    ``sqrt(B P(i) (1 - P(i)))``."""
    probs = np.asarray(probs, dtype=np.float64)
    return np.sqrt(batch_size * probs * (1.0 - probs))


def stratified_count_std(cumulative: np.ndarray, batch_size: int) -> np.ndarray:
    """Standard deviation of each leaf's count in a stratified batch: ``sqrt(sum_k q_ik (1 - q_ik))``.

    ``cumulative`` holds the prefix sums ``[0, p_0, p_0 + p_1, ..., total]``; segment ``k`` is
    ``[k T / B, (k + 1) T / B)`` and ``q_ik`` the share of it that leaf ``i``'s interval covers, the
    chance that the one draw in segment ``k`` lands on leaf ``i``. The draws in different segments are
    independent, so the variances of these Bernoulli counts add.
    """
    cumulative = np.asarray(cumulative, dtype=np.float64)
    total = cumulative[-1]
    edges = np.linspace(0.0, total, batch_size + 1)
    low = np.maximum(cumulative[:-1, None], edges[None, :-1])
    high = np.minimum(cumulative[1:, None], edges[None, 1:])
    q = np.clip(high - low, 0.0, None) / (total / batch_size)
    return np.sqrt((q * (1.0 - q)).sum(axis=1))


def plot_strata(cumulative: np.ndarray, plain: np.ndarray, stratified: np.ndarray) -> Figure:
    """One batch's prefix sums on the line ``[0, total)``: the leaves' intervals as coloured bands, the
    ``B`` equal segments as grey ticks, the plain draws above and the stratified ones (one per segment)
    below."""
    cumulative = np.asarray(cumulative, dtype=np.float64)
    total, batch_size = cumulative[-1], len(stratified)
    fig, ax = plt.subplots(figsize=(10, 2.4))
    for i in range(len(cumulative) - 1):
        ax.axvspan(cumulative[i], cumulative[i + 1], color=f"C{i % 10}", alpha=0.18, lw=0)
        if cumulative[i + 1] - cumulative[i] > 0.04 * total:
            ax.text((cumulative[i] + cumulative[i + 1]) / 2, 1.45, f"leaf {i}", ha="center", fontsize=8)
    ax.vlines(np.linspace(0.0, total, batch_size + 1), -0.35, 1.35, color="grey", lw=0.4)
    ax.plot(plain, np.full(len(plain), 1.0), "v", color="black", ms=4, label="plain: B independent draws")
    ax.plot(stratified, np.zeros(batch_size), "^", color="tab:red", ms=4, label="stratified: one draw per segment")
    ax.set(xlim=(0, total), ylim=(-0.6, 1.7), yticks=[0, 1], yticklabels=["stratified", "plain"],
           xlabel="prefix sum s", title=f"one batch of {batch_size}: the {batch_size} equal segments of the total mass")
    fig.tight_layout()
    return fig


def plot_count_spread(probs: np.ndarray, cumulative: np.ndarray, plain: np.ndarray, stratified: np.ndarray) -> Figure:
    """Two panels over the leaves: each leaf's mean count per batch (both samplers against ``B P(i)``)
    and its standard deviation (measured, with the two formulas as markers). ``plain`` and ``stratified``
    are the leaves drawn, one row per batch; ``cumulative`` the prefix sums ``[0, ..., total]``."""
    batch_size, leaves = plain.shape[1], np.arange(len(probs))
    plain_counts, stratified_counts = batch_counts(plain, len(probs)), batch_counts(stratified, len(probs))
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 3.4))
    left.bar(leaves - 0.2, plain_counts.mean(axis=0), width=0.4, label="plain")
    left.bar(leaves + 0.2, stratified_counts.mean(axis=0), width=0.4, label="stratified")
    left.plot(leaves, batch_size * np.asarray(probs), "k_", ms=18, mew=2, label="B·P(i)")
    left.set(xlabel="leaf", ylabel="mean count in a batch", title="the same expected counts")
    right.bar(leaves - 0.2, plain_counts.std(axis=0), width=0.4, label="plain, measured")
    right.bar(leaves + 0.2, stratified_counts.std(axis=0), width=0.4, label="stratified, measured")
    right.plot(leaves - 0.2, plain_count_std(probs, batch_size), "k_", ms=12, mew=2, label="the formulas")
    right.plot(leaves + 0.2, stratified_count_std(cumulative, batch_size), "k_", ms=12, mew=2)
    right.set(xlabel="leaf", ylabel="std of the count", title="the spread around them")
    for ax in (left, right):
        ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=3, frameon=False)
        ax.set_xticks(leaves)
    fig.tight_layout()
    return fig


def stratified_reading(probs: np.ndarray, cumulative: np.ndarray, plain: np.ndarray, stratified: np.ndarray) -> str:
    """What plain and stratified batches (the leaves drawn, one row per batch) show, as Markdown bullets
    written from them: both unbiased, how much less the stratified counts vary (measured and by the
    formulas), the leaves every stratified batch holds, and the spread of one batch average, the mean
    slot index (in a ring buffer, the transitions' mean age)."""
    batches, batch_size = plain.shape
    counts = [batch_counts(leaves, len(probs)) for leaves in (plain, stratified)]
    expected = batch_size * np.asarray(probs)
    gaps = [np.abs(c.mean(axis=0) - expected).max() for c in counts]
    variance = [c.var(axis=0).sum() for c in counts]
    formula = [np.sum(plain_count_std(probs, batch_size) ** 2),
               np.sum(stratified_count_std(cumulative, batch_size) ** 2)]
    certain = np.flatnonzero(counts[1].min(axis=0) > 0)
    spread = [plain.mean(axis=1).std(), stratified.mean(axis=1).std()]
    return "\n".join([
        f"- **Both unbiased.** Over {batches:,} batches every leaf's mean count matches $B\\,P(i)$: the "
        f"largest gap is {gaps[0]:.3f} for plain draws and {gaps[1]:.3f} for stratified ones.",
        f"- **Less spread, stratified.** The variances of the counts, summed over the leaves, are "
        f"{variance[0]:.2f} for plain batches (the binomial formula: {formula[0]:.2f}) and {variance[1]:.2f} "
        f"for stratified ones (the formula: {formula[1]:.2f}), {variance[0] / variance[1]:.0f} times less.",
        f"- **Guaranteed places.** Leaves {', '.join(map(str, certain))} are in every one of the stratified "
        "batches: each covers at least one whole segment, however the draws fall.",
        f"- **Every batch average gains.** The mean slot index of a batch (in a ring buffer, the mean age of "
        f"its transitions) has a std of {spread[0]:.3f} over plain batches and {spread[1]:.3f} over stratified ones.",
    ])


# -- what sampling and updating cost -------------------------------------------------------


def naive_find(priorities: np.ndarray, fractions: np.ndarray) -> np.ndarray:
    """Proportional sampling the obvious way, for given draws ``u`` in ``[0, 1)``: build the running sum
    of all ``N`` priorities (O(N)) and search it for ``u * total`` (the lesson's ``naive_sample``)."""
    cumsum = np.cumsum(priorities)
    return np.searchsorted(cumsum, fractions * cumsum[-1], side="right")


def per_call_us(call: Callable[..., Any], passes: Sequence[Sequence[tuple[Any, ...]]]) -> float:
    """Microseconds of processor time per ``call(*x)``: each pass calls it on every ``x`` of its inputs, and
    the best pass counts. Processor time (``time.process_time``) leaves out the time other programs hold
    the processor, and the best pass is the one they disturbed least otherwise (their use of the caches).
    Give each pass inputs of its own, or a later pass finds in the cache what an earlier one fetched."""
    best = math.inf
    for inputs in passes:
        start = time.process_time()
        for x in inputs:
            call(*x)
        best = min(best, (time.process_time() - start) / len(inputs))
    return best * 1e6


def operation_costs(n: int, batch_size: int = 64, calls: int = 100, repeats: int = 15,
                    seed: int = 0) -> dict[str, float]:
    """What sampling and updating a batch cost on ``n`` random priorities, in microseconds per call
    (:func:`per_call_us`, best of ``repeats`` passes of ``calls`` calls).

    Every call gets fresh random inputs (drawn beforehand, not timed), as training does; the same
    prefix sums every time keep the nodes they visit in the cache, which ``find kernel, same sums``
    measures. ``SumTree.find`` and ``SumTree.update`` check their arguments first; the kernels are the
    compiled loops alone, so the difference is the per-call overhead. The naive update is a write into
    the priority array, which leaves the running sum to the next naive sample.
    """
    rng = np.random.default_rng(seed)
    priorities = rng.exponential(1.0, size=n)
    tree = SumTree(n)
    tree.update(np.arange(n), priorities)
    row: dict[str, float] = {"N": n, "tree MiB": tree.kernel_arguments()[0].nbytes / 2**20}
    for name, (call, inputs) in timed_operations(tree, priorities, rng, batch_size, calls, repeats).items():
        call(*inputs[0][0])  # compile (numba) before timing
        row[name] = per_call_us(call, inputs)
    return row


def timed_operations(tree: SumTree, priorities: np.ndarray, rng: np.random.Generator, batch_size: int,
                     calls: int, repeats: int) -> dict[str, tuple[Callable[..., Any], list[list[tuple[Any, ...]]]]]:
    """Each operation :func:`operation_costs` times, with its inputs: ``repeats`` passes of ``calls``
    argument tuples (fewer for the naive sample at large N, which reads every priority)."""
    (nodes, size), n = tree.kernel_arguments(), len(priorities)
    naive_calls = max(3, min(calls, 2_000_000 // n))
    fractions = rng.random((repeats, calls, batch_size))
    sums = fractions * tree.total
    leaves = rng.integers(n, size=(repeats, calls, batch_size))
    values = rng.exponential(1.0, size=(repeats, calls, batch_size))

    def write(idx: np.ndarray, val: np.ndarray) -> None:
        priorities[idx] = val

    def passes(make: Callable[[int, int], tuple[Any, ...]], count: int = calls) -> list[list[tuple[Any, ...]]]:
        return [[make(p, c) for c in range(count)] for p in range(repeats)]

    return {
        "naive sample": (naive_find, passes(lambda p, c: (priorities, fractions[p, c]), naive_calls)),
        "SumTree.find": (tree.find, passes(lambda p, c: (sums[p, c],))),
        "find kernel": (_find_kernel, passes(lambda p, c: (nodes, size, sums[p, c]))),
        "find kernel, same sums": (_find_kernel, passes(lambda p, c: (nodes, size, sums[0, 0]))),
        "naive update": (write, passes(lambda p, c: (leaves[p, c], values[p, c]))),
        "SumTree.update": (tree.update, passes(lambda p, c: (leaves[p, c], values[p, c]))),
        "update kernel": (_update_kernel, passes(lambda p, c: (nodes, size, leaves[p, c], values[p, c]))),
    }


def plot_costs(rows: Sequence[Mapping[str, float]]) -> Figure:
    """Two log-log panels over N: sampling a batch (naive, ``SumTree.find``, its kernel alone) and
    updating one (a write into an array, ``SumTree.update``, its kernel alone)."""
    sizes = [row["N"] for row in rows]
    fig, (sample, update) = plt.subplots(1, 2, figsize=(11, 3.8), sharey=True)
    panels = {sample: ("sample a batch of 64", ("naive sample", "SumTree.find", "find kernel")),
              update: ("update 64 priorities", ("naive update", "SumTree.update", "update kernel"))}
    labels = {"naive sample": "naive: cumsum + searchsorted", "naive update": "naive: write into the array",
              "SumTree.find": "SumTree.find (checks + kernel)", "SumTree.update": "SumTree.update (checks + kernel)",
              "find kernel": "its compiled kernel alone", "update kernel": "its compiled kernel alone"}
    for ax, (title, keys) in panels.items():
        for key, style in zip(keys, ("o-", "s-", "^--")):
            ax.loglog(sizes, [row[key] for row in rows], style, label=labels[key])
        ax.set(xlabel="transitions stored N", title=title)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
    sample.set_ylabel("µs of processor time per call")
    fig.tight_layout()
    return fig


def costs_table(rows: Sequence[Mapping[str, float]]) -> str:
    """The measured costs as a Markdown table, one row per N."""
    columns = ("naive sample", "SumTree.find", "find kernel", "find kernel, same sums", "naive update",
               "SumTree.update", "update kernel")
    return markdown_table([{"N": f"{int(r['N']):,}", "tree (MiB)": f"{r['tree MiB']:.2f}",
                            **{f"{c} (µs)": f"{r[c]:.1f}" for c in columns}} for r in rows])


def costs_reading(rows: Sequence[Mapping[str, float]], batch_size: int = 64) -> str:
    """What the measured costs say, in Markdown bullets written from ``rows`` (:func:`operation_costs`,
    smallest N first): how each line grows and why, the comparison at the smallest N, and the cost of
    one training step (a sample and an update)."""
    small, large = rows[0], rows[-1]
    n0, n1 = int(small["N"]), int(large["N"])
    depth0, depth1 = math.ceil(math.log2(n0)), math.ceil(math.log2(n1))
    overhead = max(small["SumTree.find"] - small["find kernel"], 0.0)
    per_level_ns = small["find kernel"] * 1e3 / (batch_size * depth0)
    cached = large["find kernel"] / large["find kernel, same sums"]
    step = [(r["naive sample"] + r["naive update"], r["SumTree.find"] + r["SumTree.update"]) for r in (small, large)]
    share = ("a small part of it: the tree's cost is the descents themselves" if overhead < small["find kernel"] else
             "most of it: at this size the tree's line is flat because the fixed cost of a call dominates")
    at_small = smallest_size_reading(small, batch_size)
    return "\n".join([
        f"- **The naive line rises with N**: {small['naive sample']:.1f} µs at N = {n0:,}, "
        f"{large['naive sample']:,.0f} µs at N = {n1:,}, {large['naive sample'] / small['naive sample']:,.0f} times "
        f"as much for {n1 // n0:,} times the data: every call reads all N priorities.",
        f"- **The tree's line rises {large['SumTree.find'] / small['SumTree.find']:.0f}-fold** over the same range "
        f"({small['SumTree.find']:.1f} to {large['SumTree.find']:.1f} µs). At N = {n0:,} its compiled kernel takes "
        f"{small['find kernel']:.1f} µs, about {per_level_ns:.0f} ns per level of each descent, and the argument "
        f"checks and the call add {overhead:.1f} µs, {share}.",
        f"- **Its rise is memory, not depth.** The depth grows from {depth0} to {depth1} levels, but at "
        f"N = {n1:,} the tree's array takes {large['tree MiB']:.0f} MiB: fresh prefix sums cost the kernel "
        f"{large['find kernel']:.1f} µs, the same {batch_size} sums every call (their nodes stay in the cache) "
        f"{large['find kernel, same sums']:.1f} µs, {cached:.0f} times less. Once the tree outgrows the "
        "processor's caches, each level of a fresh descent waits for main memory.",
        f"- {at_small}",
        f"- **Updating** {batch_size} priorities costs the tree {small['SumTree.update']:.1f} µs at N = {n0:,} and "
        f"{large['SumTree.update']:.1f} µs at N = {n1:,} (its kernel alone {small['update kernel']:.1f} and "
        f"{large['update kernel']:.1f} µs: each write recomputes its leaf's ancestors). The naive write costs "
        f"{small['naive update']:.1f} µs but leaves the running sum stale, which is why every naive sample pays "
        f"to rebuild it. One training step, a sample and an update, costs the tree {step[0][1]:.1f} µs at "
        f"N = {n0:,} and {step[1][1]:.1f} µs at N = {n1:,}; the naive way {step[0][0]:.1f} µs and "
        f"{step[1][0]:,.0f} µs.",
        "- These are processor times, the best of several passes, on the machine that ran this notebook; other "
        "programs sharing its caches make the large sizes vary from run to run.",
    ])


def smallest_size_reading(small: Mapping[str, float], batch_size: int = 64) -> str:
    """Which way samples faster at the smallest N, and why (a sentence of :func:`costs_reading`)."""
    n0 = int(small["N"])
    ratio = small["naive sample"] / small["SumTree.find"]
    both = f"({small['naive sample']:.1f} µs naive, {small['SumTree.find']:.1f} µs for the tree)"
    if ratio < 1:
        return (f"**At N = {n0:,} the naive way is faster** {both}: one pass over {n0:,} numbers already in "
                f"the cache and a binary search for each draw, all inside numpy, cost less than {batch_size} "
                "separate descents and the tree's checks.")
    return (f"**At N = {n0:,} the tree is {'already faster, but not by much' if ratio < 2 else 'faster'}** "
            f"{both}: the naive way pays a few numpy calls and one pass over {n0:,} cached numbers, the "
            f"tree {batch_size} descents of {math.ceil(math.log2(n0))} levels; from there on only the naive cost "
            "grows with N.")


# -- exercise 2: the root's drift -------------------------------------------------------------


class FlatTree(Protocol):
    """The lesson's ``TinySumTree`` as this module uses it: a flat heap and a leaf update."""

    capacity: int
    nodes: list[float]

    def update(self, i: int, value: float) -> None: ...


def root_drift(tree: FlatTree, n_updates: int = 1_000_000, every: int = 100_000, seed: int = 0,
               low: float = 1e-6, high: float = 1e6) -> list[dict[str, float]]:
    """Write ``n_updates`` random values (log-uniform in ``[low, high]``) into random leaves of ``tree``
    and, every ``every`` updates, compare its root with the exact sum of its leaves (``math.fsum``).

    Returns one row per check: ``updates``, the ``relative`` and ``absolute`` error of the root and the
    ``smallest leaf`` at that point.
    """
    rng = np.random.default_rng(seed)
    leaves = rng.integers(tree.capacity, size=n_updates).tolist()
    values = (10.0 ** rng.uniform(math.log10(low), math.log10(high), size=n_updates)).tolist()
    rows = []
    for k, (i, value) in enumerate(zip(leaves, values), start=1):
        tree.update(i, value)
        if k % every == 0 or k == n_updates:
            stored = tree.nodes[tree.capacity:]
            exact = math.fsum(stored)
            error = abs(tree.nodes[1] - exact)
            rows.append({"updates": k, "relative": error / exact, "absolute": error, "smallest leaf": min(stored)})
    return rows


def emptied_root(tree: FlatTree) -> tuple[float, float]:
    """Set every leaf of ``tree`` to 0 and return its root and its smallest internal node (both 0 exactly
    for a tree whose parents are the sums of their children)."""
    for i in range(tree.capacity):
        tree.update(i, 0.0)
    return tree.nodes[1], min(tree.nodes[1:tree.capacity])


def drift_report(adding: FlatTree, recomputing: FlatTree, n_updates: int = 1_000_000, seed: int = 0) -> str:
    """Run :func:`root_drift` on two trees of one capacity, one that adds each change to the ancestors
    and one that recomputes them, then empty both (:func:`emptied_root`); return the comparison as
    Markdown. ``ValueError`` where ``adding`` does not keep its root near the sum (a wrong update) or
    comes back exactly empty (an update that recomputes the ancestors)."""
    every = max(1, n_updates // 10)
    added, recomputed = (root_drift(t, n_updates, every, seed) for t in (adding, recomputing))
    if max(r["relative"] for r in added) > 1e-6:
        raise ValueError("the root is far from the sum of the leaves: the update loses or double-counts changes")
    (root_a, low_a), (root_r, low_r) = emptied_root(adding), emptied_root(recomputing)
    if root_a == 0.0 and low_a == 0.0:
        raise ValueError("the emptied tree is exactly 0: this update recomputes the ancestors; add the change instead")
    epsilon = 2.0**-53
    table = markdown_table([{
        "updates": f"{a['updates']:,}", "adding: relative drift": f"{a['relative']:.1e}",
        "adding: absolute drift": f"{a['absolute']:.1e}", "n · 2⁻⁵³ (no cancelling)": f"{a['updates'] * epsilon:.1e}",
        "smallest leaf": f"{a['smallest leaf']:.1e}", "recomputing: relative drift": f"{r['relative']:.1e}"}
        for a, r in zip(added, recomputed)])
    return (f"{table}\nAfter every leaf is set to 0: the root holds {root_a:.2e} and the smallest internal node "
            f"{low_a:.2e} when changes are added; {root_r:g} and {low_r:g} when parents are recomputed.\n")
