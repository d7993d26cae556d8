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
# # 6. When prioritisation hurts actor-critic: LAP and PAL
#
# [![Open in Colab](https://colab.research.google.com/assets/colab-badge.svg)](https://colab.research.google.com/github/ddpg-per/ddpg-per/blob/main/notebooks/06_lap_pal.ipynb)
#
# **Goal.** Lessons 3–5 compared DDPG with proportional PER (β = 0), and the answer depended on the
# simulator. On PyBullet (the report's simulator), PER traps DDPG on the pendulum (1 of 3 seeds leaves
# the trap, none reaches 1000) and is level with DDPG on Hopper (best evaluation 888 against 899, seeds
# 0–2). On MuJoCo (what Colab runs), DDPG + PER reaches 1000 on the pendulum on 3 of 3 seeds, as DDPG
# does, and has the higher best on Hopper (1003 against 572, seeds 0–2; a gap three seeds cannot settle,
# Welch's p = 0.215). Fujimoto, Meger & Precup (NeurIPS 2020, "An Equivalence between Loss Functions
# and Non-Uniform Sampling in Experience Replay") explain one way prioritised sampling can hurt: it
# *changes the loss* that the critic minimises. They propose **LAP** (loss-adjusted prioritised
# replay) and **PAL** (its uniform-sampling twin) as a remedy. Whether the remedy helps DDPG on these
# two tasks, and on which simulator, is the question this lesson answers from runs. You will
#
# - derive the equivalence between non-uniform sampling and a reweighted loss in three lines;
# - see on a fixed set of TD errors what each scheme's expected gradient aims at;
# - check numerically that LAP and PAL have the same expected gradient;
# - run DDPG + LAP and DDPG + PAL live for a few minutes, and see what so short a run can show;
# - read the committed runs of both simulators side by side, beside DDPG and DDPG + PER, with a
#   careful reading of Welch's p on three seeds, and look at what the Hopper policies actually do.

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
import torch
from IPython.display import Markdown, display

from ddpg_lib import LossAdjustedReplayBuffer, TrainConfig, train
from ddpg_lib.core.algorithms import ALGORITHMS
from ddpg_lib.core.losses import huber_loss, pal_loss
from ddpg_lib.core.replay import PriorityRule, is_weights, lap_priorities, sampling_probabilities
from ddpg_lib.experiments import load_runs, markdown_table
from ddpg_lib.experiments.plotting import plot_seeds
from ddpg_lib.experiments.quick import quick_run, reduce_in_quick
from ddpg_lib.experiments.statistics import scores, welch_p_value
from ddpg_lib.lessons import lap as lesson
from ddpg_lib.lessons.committed import SIMULATOR_NAMES, both_simulators, missing_runs
from ddpg_lib.lessons.notebook_setup import task_env
from ddpg_lib.lessons.paths import find_results_dir
from ddpg_lib.run.tasks import simulator_of, task_id

PENDULUM = task_env("pendulum")
SIMULATOR = simulator_of(PENDULUM)  # the simulator this kernel trains on: "pybullet" or "mujoco"

# %% [markdown]
# ## Sampling is a loss in disguise
#
# Let the critic see transition $i$ with probability $P(i)$ and minimise a per-transition loss
# $\ell(\delta_i)$. Its expected gradient is
#
# $$\mathbb{E}_{i \sim P}\left[\nabla_\theta \ell(\delta_i)\right] = \sum_i P(i)\, \nabla_\theta \ell(\delta_i)
#   = \frac{1}{N}\sum_i \nabla_\theta \big(N P(i)\, \ell(\delta_i)\big),$$
#
# the expected gradient of the loss $N P(i)\,\ell(\delta_i)$ under *uniform* sampling, with $N P(i)$ held
# constant (the priorities are numbers stored in the buffer, not differentiated). So PER with
# $P(i) \propto |\delta_i|^\alpha$ and the squared loss follows, in expectation, the gradient
# $2|\delta_i|^\alpha\delta_i$, which is the gradient of $\tfrac{2}{2+\alpha}|\delta_i|^{2+\alpha}$ (divided by
# the normaliser $\frac1N\sum_j |\delta_j|^\alpha$, a constant within one step): a loss that grows faster
# than the square and chases the largest errors. The importance weights $w_i \propto (N P(i))^{-\beta}$ undo this at $\beta = 1$;
# the report ran $\beta = 0$.
#
# **LAP** keeps prioritisation but changes both halves: priorities $p_i = \max(|\delta_i|, 1)^\alpha$
# with $\alpha = 0.4$ (every error below 1 gets the same priority) and the Huber loss with threshold 1
# (L1 beyond it), without importance weights. Beyond 1 the L1 gradient $\operatorname{sign}(\delta)$
# times the priority $|\delta|^\alpha$ gives an effective loss of order $|\delta|^{1+\alpha}$, *between*
# L1 and L2; below 1 it is the squared loss, uniformly sampled.
#
# **PAL** is the uniform-sampling loss with LAP's expected gradient: by the identity above,
# $\ell_\text{PAL}(\delta) = \tfrac12\delta^2$ for $|\delta| < 1$ and $|\delta|^{1+\alpha}/(1+\alpha)$ beyond,
# divided by the mean priority $\lambda = \frac1N\sum_j \max(|\delta_j|, 1)^\alpha$ (the normaliser of
# LAP's probabilities). Same training signal, no sum tree.

# %%
print(inspect.getsource(lap_priorities))
print(inspect.getsource(pal_loss))

# %% [markdown]
# LAP's buffer is PER's with another `PriorityRule`: the same kernel stores `max(|δ| + ε, min_priority) ** α`,
# with LAP's $\epsilon = 0$ and floor $\kappa = 1$ (PER's floor is 0), and no importance weights:

# %%
print(inspect.getsource(PriorityRule.lap))

# %% [markdown]
# ## What each scheme aims at: one Q value, fixed targets
#
# The smallest case that shows it: a single Q estimate $q$ and 1,000 fixed targets $y_i$ — 95% around 0
# and 5% around −8 (a minority of transitions the critic fits badly, as it fitted lesson 3's terminal
# transitions). Each scheme's expected gradient in $q$, with the priorities computed at the current $q$
# (the buffer refreshes the priorities of the transitions it trains on), vanishes at a different point;
# gradient descent settles there. Uniform MSE aims at the mean of the targets; the others move away from it.

# %%
rng = np.random.default_rng(0)
targets = np.concatenate([rng.normal(0.0, 1.0, 950), rng.normal(-8.0, 1.0, 50)])


def expected_gradient(q, scheme, targets=targets):
    """d/dq of the scheme's expected loss at estimate q: the mean over sampling of the loss's gradient."""
    delta = torch.tensor(targets - q).unsqueeze(1).requires_grad_(True)
    td = delta.detach().squeeze(1).numpy()
    if scheme == "uniform MSE":
        loss = delta.pow(2).mean()
    elif scheme.startswith("PER"):
        prob = sampling_probabilities(td, alpha=0.6)
        weights = is_weights(prob, beta=1.0) if "β=1" in scheme else np.ones_like(prob)
        loss = (torch.tensor(prob * weights).unsqueeze(1) * delta.pow(2)).sum()
    elif scheme == "LAP":
        prob = lap_priorities(td) / lap_priorities(td).sum()
        loss = sum(p * huber_loss(d) for p, d in zip(torch.tensor(prob), delta))
    else:  # PAL: uniform sampling, so the batch is the whole set
        loss = pal_loss(delta)
    (grad,) = torch.autograd.grad(loss, delta)
    return -grad.sum().item()  # delta = y - q, so d/dq = -sum d/d delta


def fixed_point(scheme, targets=targets):
    """Where the expected gradient crosses zero (bisection between the smallest and largest target;
    the gradient increases with q)."""
    low, high = targets.min(), targets.max()
    for _ in range(50):
        mid = (low + high) / 2
        low, high = (low, mid) if expected_gradient(mid, scheme, targets) > 0 else (mid, high)
    return (low + high) / 2


SCHEMES = ["uniform MSE", "PER α=0.6 β=0", "PER α=0.6 β=1", "LAP", "PAL"]
aims = {scheme: fixed_point(scheme) for scheme in SCHEMES}
print(f"mean of the targets {targets.mean():+.3f}, median {np.median(targets):+.3f}")
for scheme, q in aims.items():
    print(f"{scheme:15s} settles at q = {q:+.3f}; expected gradient at q = 0: {expected_gradient(0.0, scheme):+.3f}")

# %%
grid = np.linspace(-2.0, 1.0, 61)
fig, ax = plt.subplots(figsize=(7.5, 3.6))
for scheme in SCHEMES:
    ax.plot(grid, [expected_gradient(q, scheme) for q in grid], label=scheme,
            ls="--" if scheme == "PAL" else "-", lw=2.5 if scheme == "LAP" else 1.5)
ax.axhline(0, color="black", lw=0.6)
ax.axvline(targets.mean(), color="grey", ls=":", label="mean of the targets")
ax.axvline(np.median(targets), color="grey", ls="-.", label="median of the targets")
ax.set(xlabel="estimate q", ylabel="expected gradient d/dq", title="Where each scheme's gradient vanishes")
ax.legend(fontsize=8)
ax.grid(alpha=0.3)
plt.show()

# %% [markdown]
# Read the curves (each crosses zero where its scheme settles; the printed line above gives the points):
#
# - **PER with β = 0** is pulled towards the outliers, past the mean: that is the $|\delta|^{2+\alpha}$ loss.
#   Its gradient is also several times steeper — prioritisation raises the effective learning rate.
# - **PER with β = 1** aims at the mean again, but its gradient is nearly flat: the weights, normalised
#   by their maximum, scale every step down.
# - **LAP and PAL** lie on one curve (the equivalence) and settle between the median and the mean: an
#   effective loss between L1 and L2 trades some bias towards the bulk of the targets for robustness
#   to the outliers. Neither scheme targets the mean exactly; LAP's claim is that this is the lesser
#   evil, not that it is unbiased.
#
# ## The equivalence, checked by sampling
#
# The curves above are exact expectations. Training sees minibatches: LAP draws 64 transitions from
# its sum tree, PAL 64 uniformly and normalises by *its batch's* mean priority. Averaged over many
# batches, both gradients with respect to each $\delta_i$ should match LAP's expectation
# $P(i)\,\partial H/\partial\delta_i$, with $H$ the Huber loss (the test suite checks this to five
# standard errors). PAL's match is close but not exact: the mean of a ratio is not the ratio of the
# means, and a batch's $\lambda$ varies from batch to batch.

# %%
n, batch, draws = 200, 64, reduce_in_quick(3_000, 300)
td = rng.standard_normal(n) * 3.0
prob = lap_priorities(td) / lap_priorities(td).sum()
exact = prob * np.clip(td, -1.0, 1.0)  # P(i) dH/d delta_i

buffer = LossAdjustedReplayBuffer(n, obs_dim=1, act_dim=1, seed=0)
for _ in range(n):
    buffer.add([0.0], [0.0], 0.0, [0.0], False)
buffer.update_priorities(np.arange(n), td)
delta = torch.tensor(td).unsqueeze(1).requires_grad_(True)
estimates = {"LAP (sum tree + Huber)": np.zeros(n), "PAL (uniform + PAL loss)": np.zeros(n)}
for _ in range(draws):
    for name, idx, loss_fn in (("LAP (sum tree + Huber)", buffer.sample(batch).indices, huber_loss),
                               ("PAL (uniform + PAL loss)", rng.integers(0, n, batch), pal_loss)):
        (grad,) = torch.autograd.grad(loss_fn(delta[torch.as_tensor(idx)]), delta)
        estimates[name] += grad.squeeze(1).numpy() / draws

order = np.argsort(td)
fig, ax = plt.subplots(figsize=(7.5, 3.4))
ax.plot(td[order], exact[order], color="black", lw=2, label="exact: P(i) dH/dδ_i")
for name, estimate in estimates.items():
    ax.plot(td[order], estimate[order], ".", ms=4, alpha=0.7, label=f"{name}, mean of {draws} batches")
ax.set(xlabel="TD error δ_i", ylabel="expected gradient w.r.t. δ_i")
ax.legend(fontsize=8)
ax.grid(alpha=0.3)
plt.show()
for name, estimate in estimates.items():
    print(f"{name}: relative error {np.linalg.norm(estimate - exact) / np.linalg.norm(exact):.3f}")

# %% [markdown]
# ## A live run: LAP and PAL on the pendulum
#
# The committed runs are 100,000 steps long; a live cell here is kept to a few minutes. The next cell
# trains DDPG + LAP and then DDPG + PAL on this kernel's pendulum, seed 0, for 20,000 steps: the
# protocol's 10,000 steps of random warm-up (no learning), then 10,000 steps of learning, evaluating
# every 2,000 steps over 10 episodes as the committed runs do. Each run's summary prints its wall time.
# The first cell loads the committed runs and prints, for each simulator, whether the `lap` grid is
# complete.

# %%
runs = load_runs(find_results_dir())
pair = both_simulators("lap", runs)  # {"pybullet": experiment lap, "mujoco": experiment lap_mujoco}

# %%
print(f"Training DDPG + LAP, then DDPG + PAL, on {PENDULUM}: 20,000 steps each, "
      "about 2-3 minutes in all on a 2-core CPU")
budget = quick_run(total_steps=20_000, eval_every=2_000, eval_episodes=10, warmup_steps=10_000)
live = {}
for algo in ("ddpg_lap", "ddpg_pal"):
    live[algo] = train(TrainConfig(env_id=PENDULUM, algo=algo, seed=0, **budget))
    print(live[algo].summary())

# %% [markdown]
# The live runs (dots) beside the committed 100,000-step run of the same algorithm and seed on the
# same simulator (lines), and the live runs' training episode lengths (how long the pole stays up
# while the agent explores). The line under the figure counts how many of the live evaluations equal
# the committed run's, evaluation by evaluation.

# %%
committed = {algo: lesson.cells(pair[SIMULATOR], runs, "pendulum", seeds=(0,))[algo] for algo in live}
fig, axes = plt.subplots(1, 2, figsize=(12, 3.8))
for k, (algo, run) in enumerate(live.items()):
    label = ALGORITHMS[algo].label
    axes[0].plot(run.eval_steps, run.eval_means, "o", ms=4, color=f"C{k}", label=f"{label}, live")
    for full in committed[algo]:
        axes[0].plot(full.eval_steps, full.eval_means, color=f"C{k}", lw=1, label=f"{label}, committed run")
    axes[1].plot(run.log["step"], run.log["episode_length_mean"], color=f"C{k}", label=f"{label}, live")
axes[0].axvline(budget["total_steps"], color="grey", ls=":", label="end of the live runs")
axes[0].set(title=f"{SIMULATOR_NAMES[SIMULATOR]}: {PENDULUM}, seed 0", xlabel="environment steps",
            ylabel="evaluation mean return")
axes[1].set(title="live runs: training episode length", xlabel="environment steps", ylabel="steps", yscale="log")
for ax in axes:
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
plt.show()
for algo, run in live.items():
    for full in committed[algo]:
        same = [np.array_equal(a, b) for a, b in zip(run.eval_returns, full.eval_returns)]
        first_diff = same.index(False) if False in same else len(same)
        print(f"{ALGORITHMS[algo].label}: the first {first_diff} of the live run's {len(same)} evaluations equal "
              "the committed run's")
    if not committed[algo]:
        print(f"{ALGORITHMS[algo].label}: the committed run of seed 0 is missing (see the line above the live run)")

# %% [markdown]
# **What a live run shows at this budget.** On both simulators the committed runs learn the pendulum
# later than 20,000 steps: on PyBullet DDPG + LAP's first evaluation above 100 comes at 26,000–34,000
# steps (seeds 0–2), on MuJoCo at 50,000–74,000 steps, where it jumps straight to 1000. So a 20,000-step
# run shows only the start:
#
# - the first five evaluations (steps 2,000–10,000) are of the untrained actor during the warm-up; they
#   equal the committed run's on either simulator, since the actor's first weights and the warm-up's
#   random actions come from the seed;
# - after 10,000 steps of learning the returns are still below 100 on both simulators. On PyBullet they
#   drop to about 10, the pole falling within a few steps: lesson 3's saturation trap, which at this
#   stage the committed DDPG runs are in too (they leave it at 26,000–30,000 steps). On MuJoCo the
#   returns stay at about 20–90, the pole held a few dozen steps: not trapped, not yet balancing.
#
# After the warm-up the simulators differ again. On PyBullet the live runs repeated the committed runs'
# evaluations exactly when this lesson was written (same code, seed and library versions): there a live
# run *is* the committed run's beginning. On MuJoCo they matched through the warm-up and drifted apart
# from the first evaluation after learning began: tiny floating-point differences between machines (the
# committed runs were made on other CPUs) grow under training, so a live MuJoCo run is one more sample
# of the same cell, not a replay. Either way, a live run that is still low at 20,000 steps says nothing
# about whether LAP or PAL works: that takes the full length and several seeds, below.

# %% [markdown]
# ## The committed comparison on both simulators
#
# From `python -m ddpg_lib reproduce lap` (PyBullet) and `python -m ddpg_lib reproduce lap --simulator
# mujoco` (MuJoCo, experiment `lap_mujoco`): DDPG + LAP and DDPG + PAL, seeds 0–2, the full protocol
# (100,000 steps, every setting as in Table 1), beside Table 1's DDPG and DDPG + PER runs, which the grid
# shares. Each grid is 24 runs of 6–19 minutes each on a 2-core CPU: 3.7 hours of runs on MuJoCo, 4.7
# on PyBullet. Set
# `RERUN = True` to run it again on this kernel's simulator: the runs go to `my_results/` (the committed
# `results/` stays as it is), and this simulator's runs in the tables and figures below are then yours,
# the other simulator's still the committed ones.

# %%
RERUN = False
if RERUN:
    from ddpg_lib.experiments import reproduce

    print(f"Running the lap grid on {SIMULATOR_NAMES[SIMULATOR]}: 24 runs of 100,000 steps, about 4-5 hours "
          "of runs on a 2-core CPU (finished runs in my_results/ are skipped)")
    reproduce("lap", simulator=SIMULATOR, out_dir="my_results")
    mine = [r for r in load_runs("my_results") if simulator_of(r.config["env_id"]) == SIMULATOR]
    runs = [r for r in runs if simulator_of(r.config["env_id"]) != SIMULATOR] + mine
    pair = both_simulators("lap", runs)

# %% [markdown]
# Each thin curve is one seed, its star that seed's best evaluation; the bold curve is the mean over
# seeds. PyBullet's task is on the left, MuJoCo's on the right. Their returns are on similar scales (about
# 1 per step the pole or the hopper stays up, 1000 steps at most), but the two simulators' tasks differ:
# compare the algorithms within a panel first, then ask whether the ranking is the same in both.

# %%
for task in ("pendulum", "hopper"):
    plot_seeds({f"{SIMULATOR_NAMES[sim]}: {task_id(task, sim)}":
                {ALGORITHMS[algo].label: members for algo, members in lesson.cells(experiment, runs, task).items()}
                for sim, experiment in pair.items()})
    plt.show()

# %% [markdown]
# ### How to read the tables: Welch's p and P(> DDPG) on three seeds
#
# The tables give each seed's **best** evaluation (the report's metric, the max over 50 evaluations of
# a 10-episode mean) and its **final** one (the policy the run ends with), with their range, and compare
# each algorithm with DDPG *on the same simulator* by two numbers from lesson 5.
#
# **Welch's p** answers one question: if the algorithm's scores and DDPG's were draws from two normal
# distributions with the same mean (their variances may differ: that is Welch's version of the t-test),
# how often would groups of these sizes show a difference of means at least this large? A small p says
# the data would be unusual under that hypothesis. It is not the probability that the two algorithms
# are equal, and it does not say how large or how repeatable the difference is. Three things make it
# fragile here:
#
# - **Three seeds.** Each group's spread is estimated from three values (two degrees of freedom), so the
#   test's own yardstick is itself uncertain and one more seed can move p a long way. The last table of
#   this section shows it: on PyBullet, DDPG + LAP's final Hopper evaluations give p < 0.001 against
#   DDPG on seeds 0–2 and about 0.4 over every committed seed.
# - **Normality.** Scores pinned at a ceiling (1000 on the pendulum) or split in two (a Hopper run ends
#   standing near 900 or fallen near 150) are not normal, and three values cannot show whether they are.
# - **A group with no spread.** DDPG's best on the pendulum is 1000, 1000, 1000 on both simulators. The
#   test then rests on the other group's three values alone, with two degrees of freedom: on PyBullet,
#   DDPG + LAP's 550, 550, 741 gives p = 0.026, and had its third seed peaked at 1000 instead of 741 the
#   same test would give p = 0.18. When neither group has any spread (MuJoCo's pendulum, where several
#   algorithms score 1000 on every seed) p is undefined.
#
# So on three seeds we read p < 0.05 as **weak evidence** of a difference, and a larger p as **the seeds
# cannot tell the two apart** — not as "no difference". **P(> DDPG)** is the chance that a random run of
# the algorithm beats a random DDPG run (ties count half; 0.5: no tendency; 1.0: every run beats every
# DDPG run); with 3 runs against 3 it counts 9 pairs, so it moves in steps of 1/18.

# %%
display(Markdown("**Pendulum** (seeds 0–2, in order 0, 1, 2):\n\n" + markdown_table(lesson.seed_rows(pair, runs, "pendulum"))))

# %% [markdown]
# What to look for on the pendulum:
#
# - **On PyBullet**, DDPG reaches 1000 on every seed. DDPG + PER leaves the saturation trap (some
#   evaluation above 100) on 1 of 3 seeds; DDPG + LAP leaves it on all three but peaks at 550–741, never
#   1000; DDPG + PAL reaches 1000 on 1 of 3. LAP and PAL get further than PER in 100,000 steps, and not
#   as far as DDPG.
# - **On MuJoCo** there is no trap to escape: DDPG, DDPG + PER and DDPG + LAP reach 1000 on every seed
#   and end there (with dips on the way, as the figure shows). DDPG + PAL reaches 1000 on 2 of 3 seeds and ends far below it on all three: it loses
#   the policy it found, which the final rows show and the best rows hide.
# - So on the pendulum, LAP's and PAL's effect is simulator-specific: on PyBullet they partly undo PER's
#   trap, on MuJoCo, where PER does no harm, LAP changes nothing and PAL makes the end worse.

# %%
display(Markdown("**Hopper** (seeds 0–2, in order 0, 1, 2):\n\n" + markdown_table(lesson.seed_rows(pair, runs, "hopper"))))
display(Markdown("**Hopper, final evaluation over every committed seed** (in order from seed 0; the grid "
                 "has seeds 0–2 of every algorithm and more Hopper seeds of some):\n\n"
                 + markdown_table(lesson.seed_rows(pair, runs, "hopper", metrics=("final",), seeds=range(10)))))

# %% [markdown]
# What to look for on Hopper:
#
# - **On PyBullet** the four best evaluations are level (every seed between 741 and 1020, every p above
#   0.9). The final evaluations differ: DDPG's seeds 0–2 end at 133–177, DDPG + LAP's at 874–900 and
#   DDPG + PAL's on 2 of 3 near 900. Over every committed seed the gap shrinks (DDPG + LAP's seeds 3 and 4
#   end at 133 and 165, DDPG's seeds 3–6 above 850) and p rises to about 0.4: the seeds 0–2 contrast is
#   partly the luck of which seeds were drawn. What the high finals are, the behaviour table below shows.
# - **On MuJoCo** DDPG + LAP's and DDPG + PAL's best evaluations have the lowest means of the four (LAP's three
#   seeds 219–263; PAL's 193–196 and one 985) and their finals too, while DDPG + PER has the highest
#   best. Here LAP and PAL do not help Hopper; with three seeds and p between about 0.2 and 0.8, the evidence
#   that they hurt is weak.
#
# **Many comparisons.** The two tables of seeds 0–2 compare three algorithms with DDPG on two metrics, on
# two tasks and two simulators. The next cell counts the tests and how many fall under 0.05, and under
# the Bonferroni threshold 0.05 / (number of tests). With some 20 tests and no real difference anywhere,
# about one would fall under 0.05 by chance, and the chance that at least one does is about
# 1 − 0.95²⁰ ≈ 64% (for independent tests; these share DDPG's runs, so take it as a rough guide). A single
# p < 0.05 among them is therefore no finding on its own; Bonferroni's threshold keeps that chance under
# 5%, at the price of missing real but small differences.

# %%
p_values = []
for experiment in pair.values():
    for task in ("pendulum", "hopper"):
        found = lesson.cells(experiment, runs, task)
        for algo in lesson.ALGOS[1:]:
            for metric in ("best", "final"):
                if found[algo] and found["ddpg"]:
                    p_values.append(welch_p_value(scores(found["ddpg"], metric), scores(found[algo], metric)))
defined = [p for p in p_values if p == p]  # NaN (undefined) where neither group has any spread
threshold = 0.05 / max(len(defined), 1)
print(f"{len(p_values)} comparisons with DDPG (seeds 0-2), {len(defined)} with a defined p: "
      f"{sum(p < 0.05 for p in defined)} below 0.05, {sum(p < threshold for p in defined)} below the "
      f"Bonferroni threshold {threshold:.4f}")

# %% [markdown]
# The two that pass Bonferroni's threshold are large gaps between groups with little spread: on
# PyBullet, DDPG + LAP's final Hopper evaluations against DDPG's (seeds 0–2), and on MuJoCo, DDPG + PAL's
# final pendulum evaluations against DDPG's 1000s. The first is the one whose p rises to about 0.4 over
# every committed seed: passing the threshold on three seeds did not make it hold on more.
#
# ### What the Hopper policies do
#
# On Hopper a return near 1000 can mean standing still (lesson 5): both simulators pay about 1 per step
# for staying up, for at most 1000 steps. Each committed Hopper run of seeds 0–2, at its best and at its
# final evaluation, classified as in lesson 5 from the evaluation's episodes: *hopping* if the torso moved
# at least 1 m forward in an episode of at least 900 of its 1000 steps, *hops then falls* if it moved as
# far in a shorter one, *standing* if it moved less but lasted 900 steps, else *falling*, with the mean
# episode length and forward distance. An episode of about 100 steps that moved 1.2–1.4 m is a lunge
# forward and a fall (a return near 150): *hops then falls*, not a gait.

# %%
display(Markdown(markdown_table(lesson.behaviour_rows(pair, runs))))

# %% [markdown]
# - **On PyBullet** every best policy of every algorithm is a stand: 900–1000 steps, less than half a
#   metre forward. DDPG's seeds 0–2 end in episodes of about 100 steps, fallen after a lunge; DDPG + LAP's
#   all end standing and DDPG + PAL's mostly so. **LAP's and PAL's Hopper "win" on PyBullet is keeping a
#   standing policy, not learning to hop**: the alive bonus pays for standing, and LAP and PAL lose that
#   policy less often on these seeds.
# - **On MuJoCo** DDPG + LAP and DDPG + PAL end fallen on every seed (fewer than 100 steps), and their
#   best policies are falls or a 1 m lunge (*hops then falls*), except PAL seed 1's stand at step
#   12,000, lost by the end. DDPG's and DDPG + PER's best policies include stands and hops of up to
#   2.8 m, which on seeds 0–2 all end in a fall before the episode's 1000 steps.
#
# ## What the runs say
#
# Whether LAP and PAL fix DDPG's trouble with PER depends on the simulator, and on what is measured:
#
# - **PyBullet, pendulum:** LAP and PAL leave the saturation trap on more seeds than PER does, but reach
#   DDPG's 1000 on at most 1 of 3 seeds (LAP's best against DDPG's: p = 0.026, weak evidence).
# - **MuJoCo, pendulum:** PER sets no trap; LAP does as well as DDPG and PER, PAL loses its policy by
#   the end on every seed.
# - **PyBullet, Hopper:** the same best scores for all four; LAP and PAL keep a *standing* policy to the
#   end more often on seeds 0–2, a contrast that shrinks over every committed seed.
# - **MuJoCo, Hopper:** LAP and PAL learn less than DDPG and PER in 100,000 steps (weak evidence, 3 seeds).
#
# None of these is established by three seeds; the two grids together say that the remedy's effect
# changes sign between two simulators of the same tasks, which is itself the finding: a result about
# DDPG + LAP on "Hopper" is a result about one simulator's Hopper until it is checked on the other.

# %%
# The claims of this section, checked against the committed runs (skipped while runs are missing, or
# after RERUN, when this simulator's runs are yours)
if not RERUN and not any(missing_runs(experiment, runs) for experiment in pair.values()):
    pb, mj = ({task: lesson.cells(pair[sim], runs, task) for task in ("pendulum", "hopper")} for sim in pair)
    assert sum(scores(pb["pendulum"]["ddpg_per"], "best") > 100) == 1  # PyBullet: PER leaves the trap on 1 of 3
    assert all(100 < scores(pb["pendulum"]["ddpg_lap"], "best")) and all(scores(pb["pendulum"]["ddpg_lap"], "best") < 1000)
    assert all(scores(mj["pendulum"]["ddpg_lap"], "final") == 1000) and all(scores(mj["pendulum"]["ddpg_pal"], "final") < 100)
    assert all(scores(pb["hopper"]["ddpg_lap"], "final") > 850) and all(scores(pb["hopper"]["ddpg"], "final") < 200)
    assert scores(mj["hopper"]["ddpg_lap"], "best").max() < scores(mj["hopper"]["ddpg_per"], "best").min()
    assert sum(p < threshold for p in defined) == 2  # the two gaps named under the count of comparisons
    print("The claims of this section hold for the committed runs.")

# %% [markdown]
# ## Summary
#
# - Sampling transition $i$ with probability $P(i)$ is, in expectation, uniform sampling of the loss
#   $N P(i)\,\ell(\delta_i)$. PER with the squared loss and $\beta = 0$ therefore follows the gradient of
#   a $|\delta|^{2+\alpha}$ loss, pulled towards the worst-fit transitions.
# - LAP (priorities $\max(|\delta|, 1)^{0.4}$, Huber loss, no weights) and PAL (uniform sampling, the
#   loss with LAP's expected gradient) aim at a point between the median and the mean of the targets,
#   not at the mean: robust, not unbiased.
# - LAP and PAL have the same expected gradient — checked exactly and by sampling here and in the tests.
# - A 20,000-step live run shows only the start of a run: on neither simulator have the committed LAP
#   and PAL runs learned the pendulum by then. The evidence is the committed 100,000-step runs.
# - Whether LAP and PAL fix DDPG + PER is an empirical question whose answer depends on the simulator:
#   on PyBullet they partly undo PER's trap on the pendulum and keep Hopper's standing policy to the end
#   more often; on MuJoCo PER sets no trap, LAP matches DDPG on the pendulum, PAL loses it, and both
#   learn less on Hopper. Three seeds give weak evidence at best, and with some 20 comparisons a single
#   p < 0.05 is expected by chance.
#
# ## Exercises
#
# Where code is the answer, the cell below the question checks it: replace the `None`, rerun the cell.
#
# 1. In the one-Q-value example, make the outliers rarer but larger: 990 targets around 0 and 10
#    around −40. Which scheme's fixed point moves furthest from the mean, and does LAP's stay closer to
#    the median than the mean is? *Hint:* `fixed_point(scheme, targets=...)` for every scheme.
#
# <details><summary>Solution</summary>
#
# ```python
# rare = np.concatenate([rng.normal(0.0, 1.0, 990), rng.normal(-40.0, 1.0, 10)])
# aims_rare = {scheme: fixed_point(scheme, targets=rare) for scheme in SCHEMES}
# ```
# PER with β = 0 moves furthest: its effective loss $|\delta|^{2.6}$ weighs a 40-unit error
# $40^{0.6} \approx 9$ times more than the squared loss does. LAP and PAL stay near the median:
# beyond 1 their effective loss grows only like $|\delta|^{1.4}$.
#
# </details>

# %%
rare = None  # the 1,000 new targets
aims_rare = None  # {scheme: fixed point} for them
if aims_rare is None:
    print("Exercise 1: fill in `rare` and `aims_rare`, then rerun this cell.")
else:
    from_mean = {scheme: abs(q - rare.mean()) for scheme, q in aims_rare.items()}
    assert max(from_mean, key=from_mean.get) == "PER α=0.6 β=0", "which scheme chases the outliers?"
    assert abs(aims_rare["LAP"] - np.median(rare)) < abs(rare.mean() - np.median(rare))
    print("Correct:", {scheme: round(q, 2) for scheme, q in aims_rare.items()})

# %% [markdown]
# 2. PAL divides its loss by the batch's mean priority $\lambda$. Without that division, by what factor
#    would PAL's expected gradient exceed LAP's? Compute it for the 200 TD errors `td` above.
#    *Hint:* the factor is $\lambda$ itself.
#
# <details><summary>Solution</summary>
#
# Without the division PAL's expected gradient is $\frac1N\sum_i p_i\,\partial H/\partial\delta_i =
# \lambda \sum_i P(i)\,\partial H/\partial\delta_i$, LAP's times $\lambda = \frac1N\sum_j p_j$:
# about 1.4 for errors of standard deviation 3 (most exceed 1): an undivided PAL would take ~40%
# larger steps than LAP, which makes it another algorithm.
# ```python
# factor = lap_priorities(td).mean()
# ```
#
# </details>

# %%
factor = None  # your answer, a number
if factor is None:
    print("Exercise 2: fill in `factor`, then rerun this cell.")
else:
    (undivided,) = torch.autograd.grad(pal_loss(delta) * lap_priorities(td).mean(), delta)  # PAL times lambda
    assert np.allclose(undivided.squeeze(1).numpy(), factor * exact), "compare with LAP's expected gradient"
    print(f"Correct: {factor:.3f}")

# %% [markdown]
# 3. How much of its best does each algorithm keep on Hopper, on each simulator? For every committed
#    Hopper run of the grid (every seed), take its final evaluation over its best; give the median per
#    simulator and algorithm, as `{(simulator, algo): median}`.
#    *Hint:* `lesson.cells(pair[simulator], runs, "hopper", seeds=range(10))` gives `{algo: runs}`, and
#    `scores(runs, "final")` an array of finals.
#
# <details><summary>Solution</summary>
#
# ```python
# kept = {(simulator, algo): float(np.median(scores(members, "final") / scores(members, "best")))
#         for simulator, experiment in pair.items()
#         for algo, members in lesson.cells(experiment, runs, "hopper", seeds=range(10)).items()}
# ```
# On PyBullet the median DDPG + LAP and DDPG + PAL run ends at its best (a standing policy kept), the
# median DDPG + PER run close to it, the median DDPG run at about a third of it — though some LAP and PAL
# seeds fall too, which is why the median and not the mean is asked for. On MuJoCo the ratio misleads:
# DDPG + LAP keeps about 0.8 of its best, but its best is near 230, a fall; DDPG keeps about half of much
# higher bests. A ratio to the best says nothing about what the best was.
#
# </details>

# %%
kept = None  # {(simulator, algo): median over runs of final / best}
if kept is None:
    print("Exercise 3: fill in `kept`, then rerun this cell.")
else:
    for simulator, experiment in pair.items():
        for algo, members in lesson.cells(experiment, runs, "hopper", seeds=range(10)).items():
            if members:
                ratio = np.median(scores(members, "final") / scores(members, "best"))
                assert np.isclose(kept[(simulator, algo)], ratio), (simulator, algo)
    print("Correct: " + "; ".join(f"{SIMULATOR_NAMES[s]} {ALGORITHMS[a].label} {v:.2f}" for (s, a), v in kept.items()))

# %% [markdown]
# 4. Lesson 3's trap began with terminal transitions taking a large share of the priority mass. Give one
#    transition the error 50 and 999 others the error 0.1: what share of the mass does the first get under
#    PER's $(|\delta| + \epsilon)^{0.6}$, and under LAP's $\max(|\delta|, 1)^{0.4}$?
#    *Hint:* `sampling_probabilities` and `lap_priorities`.
#
# <details><summary>Solution</summary>
#
# PER: $50^{0.6} / (50^{0.6} + 999 \cdot 0.1^{0.6}) \approx 4\%$; LAP: $50^{0.4} / (50^{0.4} + 999) \approx
# 0.5\%$. The floor does most of it: the 999 small errors weigh 1 each instead of $0.1^{0.6} \approx 0.25$.
# ```python
# errors = np.array([50.0] + [0.1] * 999)
# shares = (sampling_probabilities(errors, alpha=0.6)[0], (lap_priorities(errors) / lap_priorities(errors).sum())[0])
# ```
#
# </details>

# %%
shares = None  # (PER's share, LAP's share)
if shares is None:
    print("Exercise 4: fill in `shares`, then rerun this cell.")
else:
    errors = np.array([50.0] + [0.1] * 999)
    assert np.isclose(shares[0], 50**0.6 / (50**0.6 + 999 * (0.1 + 1e-6) ** 0.6)), "PER's share"
    assert np.isclose(shares[1], 50**0.4 / (50**0.4 + 999)), "LAP's share"
    print(f"Correct: PER {shares[0]:.2%}, LAP {shares[1]:.2%}")

# %% [markdown]
# 5. What is left of DDPG + LAP with `lap_alpha=0.0`, and what would comparing it with DDPG + LAP
#    test? (You can run it: the solution has the line; at the live budget it takes about a minute on a
#    2-core CPU, and like the live runs above it only shows the start of a run.) *Hint:* with
#    $\alpha = 0$ every priority is 1.
#
# <details><summary>Solution</summary>
#
# With $\alpha = 0$ sampling is uniform (stratified) and only the Huber loss remains: DDPG with a Huber
# critic loss. Set against DDPG + LAP it separates LAP's two halves, the loss and the prioritisation,
# as lesson 3's $\alpha = 0$ control separated PER's prioritisation from its machinery:
# `train(TrainConfig(env_id=PENDULUM, algo="ddpg_lap", lap_alpha=0.0, seed=0, **budget))`. Answering
# the question takes full-length runs on several seeds, on each simulator.
#
# </details>
