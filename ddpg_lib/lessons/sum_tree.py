"""Plots and measurements for lesson 01, the sum tree: the tree drawn, one batch's prefix sums, what
sampling and updating cost as the buffer grows, and the root's drift of exercise 2.

The lesson is ``notebooks/01_sum_tree``; the library's tree itself is :mod:`ddpg_lib.core.sum_tree`."""

from __future__ import annotations

import math
import time
from collections.abc import Iterable, Sequence
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from ddpg_lib.core.sum_tree import SumTree, find_kernel, update_kernel


def draw_tree(nodes: Sequence[float], capacity: int, ax: Axes, path: Iterable[tuple[int, float]] = ()) -> None:
    """Every node of the flat heap ``nodes`` (node 1 the root, node ``i``'s children ``2i`` and ``2i + 1``,
    the leaves at ``capacity`` to ``2 capacity - 1``) on ``ax``, level by level; the nodes of ``path``
    (``(node, s)`` pairs, as ``TinySumTree.descent`` gives them) in red, each with the ``s`` it carries."""
    if capacity < 1 or capacity & (capacity - 1):
        raise ValueError(f"capacity must be a power of two (every leaf on one level), got {capacity}")
    depth, carried = capacity.bit_length() - 1, dict(path)
    for node in range(1, 2 * capacity):
        level = node.bit_length() - 1
        x, y = (node - 2**level + 0.5) / 2**level, depth - level
        colour = "salmon" if node in carried else "lightyellow" if node >= capacity else "lightblue"
        ax.text(x, y, f"{nodes[node]:.2f}", ha="center", va="center", bbox=dict(boxstyle="round", fc=colour))
        if node in carried:
            ax.text(x, y - 0.38, f"s = {carried[node]:.3f}", ha="center", va="center", fontsize=8, color="darkred")
        if node > 1:
            px = (node // 2 - 2 ** (level - 1) + 0.5) / 2 ** (level - 1)
            red = node in carried and node // 2 in carried
            ax.plot([x, px], [y + 0.15, y + 0.85], color="red" if red else "gray", lw=2.5 if red else 1)
    ax.set_ylim(-0.6, depth + 0.4)
    ax.set_axis_off()


def plot_strata(cumulative: np.ndarray, plain: np.ndarray, stratified: np.ndarray) -> Figure:
    """One batch's prefix sums on the line ``[0, total)``, ``cumulative = [0, p_0, p_0 + p_1, ..., total]``:
    the leaves' intervals as bands, the ``B`` segments ``[kT/B, (k+1)T/B)`` as grey ticks, the plain
    draws above and the stratified ones (one per segment) below."""
    total, batch_size = cumulative[-1], len(stratified)
    fig, ax = plt.subplots(figsize=(10, 2.4))
    for i, (low, high) in enumerate(zip(cumulative[:-1], cumulative[1:])):
        ax.axvspan(low, high, color=f"C{i % 10}", alpha=0.18, lw=0)
        if high - low > 0.04 * total:
            ax.text((low + high) / 2, 1.45, f"leaf {i}", ha="center", fontsize=8)
    ax.vlines(np.linspace(0.0, total, batch_size + 1), -0.35, 1.35, color="grey", lw=0.4)
    ax.plot(plain, np.ones(len(plain)), "v", color="black", ms=4)
    ax.plot(stratified, np.zeros(batch_size), "^", color="tab:red", ms=4)
    ax.set(xlim=(0, total), ylim=(-0.6, 1.7), yticks=[0, 1], xlabel="prefix sum s",
           yticklabels=["stratified:\none per segment", "plain:\nindependent"],
           title=f"one batch of {batch_size} prefix sums; grey ticks: the {batch_size} equal segments of the mass")
    fig.tight_layout()
    return fig


def naive_find(priorities: np.ndarray, fractions: np.ndarray) -> np.ndarray:
    """The lesson's ``naive_sample`` for given ``u`` in [0, 1): an O(N) running sum, searched for ``u T``."""
    cumsum = np.cumsum(priorities)
    return np.searchsorted(cumsum, fractions * cumsum[-1], side="right")


def operation_costs(n: int, batch_size: int = 64, calls: int = 100, repeats: int = 15,
                    seed: int = 0) -> dict[str, float]:
    """Microseconds of processor time (``time.process_time``, which leaves out the time other programs
    run) per call of each way to sample or update ``batch_size`` leaves of a tree of ``n`` random
    priorities: the best of ``repeats`` passes of ``calls`` calls, each call on fresh random inputs drawn
    beforehand, except ``find kernel, same sums``, the same prefix sums every call. Also ``N``, the
    ``depth`` (levels below the root) and the tree's size in MiB."""
    rng = np.random.default_rng(seed)
    priorities = rng.exponential(1.0, size=n)
    tree = SumTree(n)
    tree.update(np.arange(n), priorities)
    nodes, size = tree.kernel_arguments()
    shape = (repeats, calls, batch_size)
    fractions, leaves, values = rng.random(shape), rng.integers(n, size=shape), rng.exponential(1.0, size=shape)
    sums = fractions * tree.total

    def write(idx: np.ndarray, val: np.ndarray) -> None:
        priorities[idx] = val  # the naive update: the running sum is rebuilt by the next naive sample

    operations: dict[str, tuple[Any, Any]] = {
        "naive sample": (naive_find, lambda p, c: (priorities, fractions[p, c])),
        "SumTree.find": (tree.find, lambda p, c: (sums[p, c],)),
        "find kernel": (find_kernel, lambda p, c: (nodes, size, sums[p, c])),
        "find kernel, same sums": (find_kernel, lambda p, c: (nodes, size, sums[0, 0])),
        "naive update": (write, lambda p, c: (leaves[p, c], values[p, c])),
        "SumTree.update": (tree.update, lambda p, c: (leaves[p, c], values[p, c])),
        "update kernel": (update_kernel, lambda p, c: (nodes, size, leaves[p, c], values[p, c])),
    }
    row = {"N": n, "depth": size.bit_length() - 1, "tree MiB": nodes.nbytes / 2**20}
    for name, (call, arguments) in operations.items():
        count = min(calls, max(3, 2_000_000 // n)) if name == "naive sample" else calls  # it reads all N
        best = math.inf
        call(*arguments(0, 0))  # compile (numba) before timing
        for p in range(repeats):
            inputs = [arguments(p, c) for c in range(count)]
            start = time.process_time()
            for x in inputs:
                call(*x)
            best = min(best, (time.process_time() - start) / count)
        row[name] = best * 1e6
    return row


def root_drift(tree: Any, n_updates: int = 1_000_000, every: int = 100_000, seed: int = 0) -> list[dict[str, float]]:
    """Write ``n_updates`` values, log-uniform in ``[1e-6, 1e6]``, into random leaves of ``tree`` (the
    lesson's ``TinySumTree`` or a subclass) and every ``every`` updates compare its root with the exact
    sum of the leaves (``math.fsum``): rows of ``updates``, ``relative`` and ``absolute`` error and the
    ``smallest leaf``."""
    rng = np.random.default_rng(seed)
    leaves = rng.integers(tree.capacity, size=n_updates).tolist()
    values = (10.0 ** rng.uniform(-6.0, 6.0, size=n_updates)).tolist()
    rows = []
    for k, (i, value) in enumerate(zip(leaves, values), start=1):
        tree.update(i, value)
        if k % every == 0 or k == n_updates:
            stored = tree.nodes[tree.capacity:]
            exact = math.fsum(stored)
            error = abs(tree.nodes[1] - exact)
            rows.append({"updates": k, "relative": error / exact, "absolute": error, "smallest leaf": min(stored)})
    return rows

