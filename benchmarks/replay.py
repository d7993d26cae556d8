"""Replay-buffer micro-benchmark: median microseconds per call, one thread, one process.

    python benchmarks/replay.py            # capacity 1,000,000 filled to 100,000 and to 1,000,000
    python benchmarks/replay.py --quick    # smaller fills, fewer repeats (a smoke run)

Compares ddpg_lib's buffers with a naive numpy baseline (``rng.choice(p=...)``) and, if installed,
``cpprb.PrioritizedReplayBuffer`` (``pip install cpprb``; a benchmark-only extra). Hopper-sized
transitions: obs 15, act 3. Ratios are taken against cpprb measured in the same process.
"""

from __future__ import annotations

import argparse
import os
import time
from importlib.metadata import version

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from ddpg_lib import PrioritizedReplayBuffer, ReplayBuffer  # noqa: E402

OBS, ACT, BATCH, BETA = 15, 3, 64, 0.4


def median_us(fn, repeats: int) -> float:
    """Median wall time of ``fn()`` in microseconds over ``repeats`` calls, after a warm-up."""
    for _ in range(min(200, repeats)):
        fn()
    times = np.empty(repeats)
    for k in range(repeats):
        t0 = time.perf_counter()
        fn()
        times[k] = time.perf_counter() - t0
    return float(np.median(times) * 1e6)


class NaivePER:
    """Proportional replay the slow, obvious way: a flat priority array and ``rng.choice(p=...)``."""

    def __init__(self, capacity: int, alpha: float = 0.6, eps: float = 1e-6, seed: int = 0):
        self.capacity, self.alpha, self.eps = capacity, alpha, eps
        self.obs = np.zeros((capacity, OBS), np.float32)
        self.act = np.zeros((capacity, ACT), np.float32)
        self.rew = np.zeros(capacity, np.float32)
        self.next_obs = np.zeros((capacity, OBS), np.float32)
        self.done = np.zeros(capacity, np.float32)
        self.prio = np.zeros(capacity, np.float64)
        self.size = self.next = 0
        self.max_p = 1.0
        self.rng = np.random.default_rng(seed)

    def add(self, o, a, r, o2, d):
        i = self.next
        self.obs[i], self.act[i], self.rew[i], self.next_obs[i], self.done[i] = o, a, r, o2, d
        self.prio[i] = self.max_p ** self.alpha
        self.next = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(self, n, beta):
        p = self.prio[:self.size] / self.prio[:self.size].sum()
        idx = self.rng.choice(self.size, size=n, p=p)
        w = (self.size * p[idx]) ** -beta / (self.size * p.min()) ** -beta
        return self.obs[idx], self.act[idx], self.rew[idx], self.next_obs[idx], self.done[idx], w, idx

    def update(self, idx, td):
        pr = np.abs(td) + self.eps
        self.prio[idx] = pr ** self.alpha
        self.max_p = max(self.max_p, pr.max())


def fill_data(n: int, rng: np.random.Generator):
    return (rng.standard_normal((n, OBS)).astype(np.float32), rng.uniform(-1, 1, (n, ACT)).astype(np.float32),
            rng.standard_normal(n).astype(np.float32), rng.standard_normal((n, OBS)).astype(np.float32),
            (rng.random(n) < 0.01).astype(np.float32))


def bench_one(name: str, make, add_one, sample, update, fill: int, capacity: int, repeats: int,
              data, rng: np.random.Generator) -> dict:
    buf = make(capacity)
    o, a, r, o2, d = data
    for k in range(fill):
        add_one(buf, o[k], a[k], r[k], o2[k], d[k])
    # Give the tree a realistic spread of priorities before timing.
    for _ in range(max(1, fill // (BATCH * 50))):
        idx = rng.integers(0, fill, BATCH)
        update(buf, idx, rng.standard_normal(BATCH))
    k = [0]

    def do_add():
        j = k[0] % fill
        k[0] += 1
        add_one(buf, o[j], a[j], r[j], o2[j], d[j])

    last = {}

    def do_sample():
        last["idx"] = sample(buf)

    td = rng.standard_normal(BATCH)

    def do_update():
        update(buf, last["idx"], td)

    do_sample()
    row = {"name": name, "sample": median_us(do_sample, repeats), "update": median_us(do_update, repeats)}
    row["add"] = median_us(do_add, repeats)
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="small fills and few repeats")
    parser.add_argument("--capacity", type=int, default=1_000_000)
    args = parser.parse_args()
    capacity = 20_000 if args.quick else args.capacity
    fills = [2_000, 20_000] if args.quick else [100_000, capacity]
    repeats = 300 if args.quick else 3_000
    rng = np.random.default_rng(0)
    data = fill_data(max(fills), rng)

    try:
        import cpprb
    except ImportError:
        cpprb = None

    candidates = [
        ("ddpg_lib PrioritizedReplayBuffer",
         lambda c: PrioritizedReplayBuffer(c, OBS, ACT, alpha=0.6, eps=1e-6, seed=0),
         lambda b, *t: b.add(*t),
         lambda b: b.sample(BATCH, beta=BETA).indices,
         lambda b, i, td: b.update_priorities(i, td)),
        ("ddpg_lib ReplayBuffer (uniform)",
         lambda c: ReplayBuffer(c, OBS, ACT, seed=0),
         lambda b, *t: b.add(*t),
         lambda b: b.sample(BATCH).indices,
         lambda b, i, td: b.update_priorities(i, td)),
        ("naive numpy rng.choice(p=)",
         lambda c: NaivePER(c),
         lambda b, *t: b.add(*t),
         lambda b: b.sample(BATCH, BETA)[-1],
         lambda b, i, td: b.update(i, td)),
    ]
    if cpprb is not None:
        env_dict = {"obs": {"shape": OBS}, "act": {"shape": ACT}, "rew": {}, "next_obs": {"shape": OBS},
                    "done": {}}
        candidates.append((
            f"cpprb {version('cpprb')} PrioritizedReplayBuffer",
            lambda c: cpprb.PrioritizedReplayBuffer(c, env_dict, alpha=0.6, eps=1e-6),
            lambda b, o, a, r, o2, d: b.add(obs=o, act=a, rew=r, next_obs=o2, done=d),
            lambda b: b.sample(BATCH, beta=BETA)["indexes"],
            lambda b, i, td: b.update_priorities(i, np.abs(td) + 1e-6)))

    print(f"capacity {capacity:,}, batch {BATCH}, obs {OBS}, act {ACT}, beta {BETA}; median µs per call, "
          f"{repeats} calls each")
    for fill in fills:
        rows = []
        for name, make, add_one, sample, update in candidates:
            if name.startswith("naive") and fill > 100_000:
                reps = max(20, repeats // 50)
            else:
                reps = repeats
            rows.append(bench_one(name, make, add_one, sample, update, fill, capacity, reps, data, rng))
        ref = next((r for r in rows if r["name"].startswith("cpprb")), None)
        print(f"\nfilled to {fill:,}")
        header = f"| {'buffer':<42} | {'add':>8} | {'sample':>9} | {'update':>8} |"
        if ref:
            header += " sample / cpprb | update / cpprb | add / cpprb |"
        print(header)
        print("|" + "|".join("-" * (len(c)) for c in header.split("|")[1:-1]) + "|")
        for r in rows:
            line = f"| {r['name']:<42} | {r['add']:8.1f} | {r['sample']:9.1f} | {r['update']:8.1f} |"
            if ref:
                line += (f" {r['sample'] / ref['sample']:14.2f} | {r['update'] / ref['update']:14.2f} |"
                         f" {r['add'] / ref['add']:11.2f} |")
            print(line)


if __name__ == "__main__":
    main()
