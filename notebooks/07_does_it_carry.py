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
# # 7. Does it carry? More locomotion tasks and n-step returns
#
# [![Open in Colab](https://colab.research.google.com/assets/colab-badge.svg)](https://colab.research.google.com/github/ddpg-per/ddpg-per/blob/main/notebooks/07_does_it_carry.ipynb)
#
# **Goal.** The report ends with its future work: "more locomotion tasks such as HalfCheetah or
# Walker2D", more seeds, and "other methods that have been proven to increase DQN performance on DDPG,
# such as multi-step learning". Lessons 3–6 found that PER's effect on DDPG depends on the simulator: on
# MuJoCo's Hopper DDPG + PER has the higher best evaluation on seeds 0–2 (1003 against 572, Welch's
# p = 0.215), a lead that shrinks over ten seeds; on PyBullet's Hopper the two are level. This lesson
# takes both pieces of future work one step, on MuJoCo:
#
# - does PER's effect on Hopper **carry** to two more locomotion tasks, `HalfCheetah-v5` and `Walker2d-v5`?
# - do **n-step returns** (here n = 3, Rainbow's choice) help DDPG, DDPG + PER, both or neither,
#   on `InvertedPendulum-v5` and `Hopper-v5`?
#
# You will
#
# - write the n-step target and see what it trades: faster propagation of rewards and less weight on a
#   biased bootstrap, against bias from off-policy data and more variance;
# - read the code that builds it beside the formula, and check it by hand on two short episodes;
# - measure the trade exactly on a toy, in a second;
# - train DDPG with n = 1 and n = 3 live for a few minutes, and see what so short a run can show;
# - read the committed grid seed by seed: the field's statistics where there are enough seeds (Hopper's
#   ten), the plain seeds where there are three, and claims no stronger than three seeds allow.
#
# **n-step returns were run on both simulators; HalfCheetah and Walker2d on MuJoCo only**: their PyBullet
# twins (`HalfCheetahBulletEnv-v0`, `Walker2DBulletEnv-v0`) have not been run. The MuJoCo runs came first,
# because Colab trains on MuJoCo; the section on the committed grid gives the commands that would make the
# PyBullet ones.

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
import dataclasses
import inspect

import matplotlib.pyplot as plt
import numpy as np
from IPython.display import Markdown, display
from scipy.stats import fisher_exact

from ddpg_lib import TrainConfig, train
from ddpg_lib.core.agent import DDPG
from ddpg_lib.core.algorithms import ALGORITHMS
from ddpg_lib.core.nstep import NStepWindow
from ddpg_lib.experiments import get_experiment, load_runs, markdown_table, run_id
from ddpg_lib.experiments.cells import find_cell
from ddpg_lib.experiments.gaits import best_evaluation_behaviour
from ddpg_lib.experiments.plotting import plot_seeds
from ddpg_lib.experiments.quick import quick_mode, quick_run
from ddpg_lib.experiments.reporting import MIN_SEEDS_FOR_INTERVAL
from ddpg_lib.experiments.statistics import (
    bootstrap_diff_ci,
    iqm_rows,
    p_text,
    probability_of_improvement,
    scores,
    seed_rows,
    welch_p_value,
)
from ddpg_lib.lessons.committed import SIMULATOR_NAMES, both_simulators, cell_runs, committed_line, missing_runs
from ddpg_lib.lessons.notebook_setup import task_env
from ddpg_lib.lessons.paths import find_results_dir
from ddpg_lib.run.tasks import on_simulator, simulator_of, task_id
from ddpg_lib.run.training import TrainingLoop

QUICK = quick_mode()  # DDPG_LIB_QUICK=1: the live run shrinks to a couple of thousand steps
PENDULUM = task_env("pendulum")
SIMULATOR = simulator_of(PENDULUM)  # the simulator this kernel trains on: "pybullet" or "mujoco"

# %% [markdown]
# ## n-step returns: the target, and what it trades
#
# DDPG's critic learns from the one-step target $y_t = r_t + \gamma (1 - d_{t+1})\, Q'(s_{t+1}, \mu'(s_{t+1}))$:
# one real reward, then the target networks' guess of everything after it. The **n-step** target sums
# $k$ real rewards before it guesses:
#
# $$G_t = \sum_{j=0}^{k-1} \gamma^j r_{t+j}, \qquad
#   y_t = G_t + \gamma^k (1 - d)\, Q'\big(s_{t+k}, \mu'(s_{t+k})\big),$$
#
# with $k = n$ inside an episode. Where the episode ends inside the window, $k < n$: a **termination**
# ($d = 1$: the pole fell, the hopper fell) cuts the sum and bootstraps from nothing; a **truncation** (the
# 1000-step time limit) cuts the sum and still bootstraps, from the last state, because the task itself
# had not ended. A window never reaches across two episodes, and $n = 1$ is the one-step target.
#
# What it buys:
#
# - **Faster propagation.** A reward reaches $Q(s_t, a_t)$ from $n$ steps away in one update instead of
#   $n$ chained ones. Put as a contraction: an error $e$ in $Q'$ enters the target as $\gamma^k e$, so
#   repeated backups shrink it like $\gamma^{n m}$ after $m$ of them, about $n$ times faster than one-step
#   backups ($1/(n \ln(1/\gamma))$ backups per factor $e$: 99.5 at $n = 1$, 33 at $n = 3$ with $\gamma = 0.99$).
# - **Less weight on the bootstrap.** Early in training $Q'$ is wrong, and the one-step target is nearly
#   all $Q'$ ($\gamma = 0.99$ against a reward of about 1). Real rewards are not biased by the critic.
#
# What it costs:
#
# - **Bias from off-policy data.** DDPG learns $Q^\mu$, the value of its current actor. The one-step target
#   is right for any stored transition: only $a_t$ comes from the buffer, the rest is $\mu'$ through the
#   bootstrap. The n-step sum also uses $r_{t+1}, \dots, r_{t+k-1}$, earned by the actions stored after
#   $a_t$: those of an *older, noisier* policy — the random warm-up, or an earlier actor plus exploration
#   noise. So the target estimates the value of "act as the buffer did for $n - 1$ steps, then follow
#   $\mu$", not $Q^\mu$. Nothing corrects for it here: Retrace and Tree Backup weight the rewards by how
#   likely the current policy was to take the stored actions, which for a deterministic actor in a
#   continuous action space is zero almost surely, so the correction would cut every trace to one step.
#   Rainbow and D4PG use uncorrected n-step returns, as this library does.
# - **More variance.** A sum of $n$ rewards of a stochastic behaviour varies more than one reward plus a
#   smooth $Q'$.
#
# The code that builds it. `NStepWindow.push` takes one environment step and returns the transitions it
# completes; `_oldest` sums the window's rewards into $G_t$ and records $\gamma^k$:

# %%
print(inspect.getsource(NStepWindow.push))
print(inspect.getsource(NStepWindow._oldest))

# %% [markdown]
# The training loop stores what the window returns; an n-step buffer (`store_discount=True`, which every
# algorithm's buffer takes when `n_step > 1`) keeps each transition's $\gamma^k$, and every batch carries
# it as `Batch.discount`. PER's priorities are then the n-step TD errors $|y_t - Q(s_t, a_t)|$ of these
# targets:

# %%
print(inspect.getsource(TrainingLoop.store))

# %% [markdown]
# The critic's target, the one line of `DDPG.update` that builds $y$, and the discount it uses: $\gamma$
# for one-step batches, each transition's own $\gamma^k$ for n-step ones. $k$ differs between the
# transitions of one batch (those from the end of an episode have $k < n$), which is why the buffer stores
# it instead of the target using $\gamma^n$ for all:

# %%
print("\n".join(line for line in inspect.getsource(DDPG.update).splitlines() if "next_q" in line))
print()
print(inspect.getsource(DDPG.bootstrap_discount))

# %% [markdown]
# ### Checked by hand: an episode that terminates, and one that is truncated
#
# Five steps with rewards 1, 2, 3, 4, 5, through a window with $n = 3$ and $\gamma = 0.9$ (a round number
# for hand arithmetic; the runs use 0.99). The states are numbered by their step, so $s_5$ is the state
# after the last step. The last column is the target $y_t$ for a critic that answers $Q' = 10$ everywhere.
# By hand, for the terminated episode:
#
# - $t = 0$: $G_0 = 1 + 0.9 \cdot 2 + 0.81 \cdot 3 = 5.23$, $k = 3$, bootstrap from $s_3$:
#   $y_0 = 5.23 + 0.729 \cdot 10 = 12.52$;
# - $t = 1$: $G_1 = 2 + 0.9 \cdot 3 + 0.81 \cdot 4 = 7.94$, from $s_4$: $y_1 = 15.23$;
# - $t = 2, 3, 4$ end with the episode: $G_2 = 3 + 3.6 + 4.05 = 10.65$ ($k = 3$), $G_3 = 4 + 4.5 = 8.5$
#   ($k = 2$), $G_4 = 5$ ($k = 1$), all from $s_5$, a terminal state: $y = G$.
#
# Truncated instead of terminated, the first two rows stay, and the last three bootstrap from $s_5$ with
# $\gamma^k$ for their own $k$: $y_2 = 10.65 + 7.29 = 17.94$, $y_3 = 8.5 + 8.1 = 16.6$, $y_4 = 5 + 9 = 14$.

# %%
Q_NEXT = 10.0  # the critic's answer Q'(s, mu'(s)) for every state, in this example


def stored(rewards, end, n=3, gamma=0.9):
    """The transitions an NStepWindow completes for an episode with these rewards, whose last step ends it
    by `end` ("terminated" or "truncated"); the states are the step numbers."""
    window, out = NStepWindow(n, gamma), []
    for t, reward in enumerate(rewards):
        last = t == len(rewards) - 1
        out += window.push([t], [0.0], reward, [t + 1], terminated=last and end == "terminated",
                           truncated=last and end == "truncated")
    return out


rows = []
for end in ("terminated", "truncated"):
    for t, tr in enumerate(stored([1.0, 2.0, 3.0, 4.0, 5.0], end)):
        rows.append({"episode": end, "from": f"s{t}", "G_t": f"{tr.reward:.2f}", "discount γ^k": f"{tr.discount:.3f}",
                     "bootstraps from": "nothing" if tr.terminated else f"s{int(tr.next_obs[0])}",
                     "target y_t with Q' = 10": f"{tr.reward + tr.discount * (1 - tr.terminated) * Q_NEXT:.2f}"})
display(Markdown(markdown_table(rows)))

ends = {end: stored([1.0, 2.0, 3.0, 4.0, 5.0], end) for end in ("terminated", "truncated")}
for end, transitions in ends.items():  # the hand computation above
    assert np.allclose([tr.reward for tr in transitions], [5.23, 7.94, 10.65, 8.5, 5.0])
    assert np.allclose([tr.discount for tr in transitions], [0.729, 0.729, 0.729, 0.81, 0.9])
    assert [int(tr.next_obs[0]) for tr in transitions] == [3, 4, 5, 5, 5]
    assert [tr.terminated for tr in transitions] == [False, False] + [end == "terminated"] * 3
assert all(len(NStepWindow(1, 0.9).push([0], [0.0], 7.0, [1], False, False)) == 1 for _ in range(2))  # n = 1: at once

# %% [markdown]
# ### The trade, measured on a toy
#
# The smallest case with every ingredient: a reward of 1 per step while the pole is up (the pendulum's,
# and Hopper's alive bonus), $\gamma = 0.99$, and an actor $\mu$ that never lets the pole fall, so
# $Q^\mu = 1 / (1 - \gamma) = 100$. The buffer's actions after $a_t$ come from a behaviour policy that lets
# the pole fall with probability $p$ at each step: $p = 0$ is on-policy data, $p = 0.01$ a good actor with
# exploration noise, $p = 1/6$ the random warm-up (on the pendulum a random policy's episodes last about 6
# steps; the protocol's 10,000 warm-up transitions stay in the million-transition buffer for the whole run).
#
# The critic starts at $Q = 0$, and each **backup** replaces it by the expected n-step target computed from
# it — what repeated critic updates do on average, with every window drawn from the buffer's behaviour.
# `toy` computes it exactly (no sampling): the expected target is $\mathbb{E}[G] + \gamma^n s\, Q$ with
# $s = (1 - p)^{n-1}$ the chance that the behaviour stays up through the window, so the critic converges
# to $Q_\infty = \mathbb{E}[G] / (1 - \gamma^n s)$, closing the gap by a factor $\gamma^n s$ per backup. The
# table gives $Q_\infty$ (the target's bias is $Q_\infty - 100$), the backups it takes to close all but
# $1/e$ of the gap, the critic after 30 backups, and the standard deviation of one target at $Q' = Q^\mu$.

# %%
GAMMA = 0.99
Q_MU = 1 / (1 - GAMMA)


def toy(n, p, backups=30, gamma=GAMMA):
    """Exact n-step backups of the toy: the fixed point Q_inf, the backups per factor e, the critic after
    `backups` backups from Q = 0, and the std of one target at Q' = Q_mu (over where the behaviour falls)."""
    earned = np.array([1.0] + [(1 - p) ** (j - 1) for j in range(1, n)])  # P(the reward of step j is earned)
    mean_g, s = (gamma ** np.arange(n) * earned).sum(), (1 - p) ** (n - 1)
    contraction = gamma ** n * s
    q_inf = mean_g / (1 - contraction)
    # one target's distribution: the behaviour falls at step j = 1..n-1 (then G = sum_{i<=j} gamma^i), or not
    falls = [(p * (1 - p) ** (j - 1), (gamma ** np.arange(j + 1)).sum()) for j in range(1, n)]
    outcomes = falls + [(s, (gamma ** np.arange(n)).sum() + gamma ** n * Q_MU)]
    prob, value = map(np.array, zip(*outcomes))
    std = np.sqrt(max((prob * value**2).sum() - (prob * value).sum() ** 2, 0.0))
    return {"Q_inf": q_inf, "backups per e": 1 / -np.log(contraction), f"Q after {backups}": q_inf * (1 - contraction ** backups),
            "std of a target": std}


FALLS = {"0 (on-policy)": 0.0, "0.01 (a good actor + noise)": 0.01, "1/6 (the random warm-up)": 1 / 6}
toy_rows = {(label, n): toy(n, p) for label, p in FALLS.items() for n in (1, 3, 10)}
display(Markdown(markdown_table([{"behaviour falls with p =": label, "n": n, **{k: f"{v:.1f}" for k, v in r.items()}}
                                 for (label, n), r in toy_rows.items()])))

on, good, warm = FALLS
assert all(np.isclose(toy_rows[label, 1]["Q_inf"], Q_MU) for label in FALLS)  # one-step: unbiased off-policy
assert all(np.isclose(toy_rows[on, n]["Q_inf"], Q_MU) for n in (3, 10))  # on-policy data: unbiased for every n
assert np.isclose(toy_rows[on, 3]["backups per e"] * 3, toy_rows[on, 1]["backups per e"])  # n times faster
assert toy_rows[good, 10]["Q_inf"] < toy_rows[good, 3]["Q_inf"] < Q_MU and toy_rows[warm, 3]["Q_inf"] < toy_rows[good, 3]["Q_inf"]
assert toy_rows[on, 3]["Q after 30"] > toy_rows[on, 1]["Q after 30"] and toy_rows[good, 3]["Q after 30"] > toy_rows[good, 1]["Q after 30"]
assert toy_rows[warm, 3]["Q after 30"] < toy_rows[warm, 1]["Q after 30"]
assert [round(toy_rows[label, n]["Q_inf"]) for label in (good, warm) for n in (3, 10)] == [60, 53, 9, 7]
assert toy_rows[good, 1]["std of a target"] == 0 < toy_rows[good, 3]["std of a target"] < toy_rows[good, 10]["std of a target"]

# %% [markdown]
# What the table shows (the asserts under it check each statement):
#
# - **One-step backups are unbiased whatever the behaviour** ($Q_\infty = 100$ in every $n = 1$ row), and
#   so are n-step backups of on-policy data; there, $n = 3$ closes the gap three times as fast.
# - **Off-policy data biases the n-step target, and the bias compounds.** Each backup loses only a little
#   (the behaviour rarely falls inside three steps at $p = 0.01$), but the loss is bootstrapped again and
#   again: $Q_\infty$ is the value of a policy that behaves like the buffer on $n - 1$ of every $n$ steps. At
#   $p = 0.01$ it is 60 for $n = 3$ and 53 for $n = 10$; with the warm-up's behaviour, 9 and 7.
# - **Within a budget of backups, the trade can go either way.** After 30 backups, $n = 3$ is ahead of
#   $n = 1$ with on-policy or good data (it propagates faster, and its bias has not yet mattered), and
#   behind with the warm-up's (exercise 2 finds the best $n$).
# - **The variance grows with $n$** as soon as the behaviour can fall inside the window.
#
# A toy with one number for a critic leaves out what matters most in DDPG: a buffer mixes the warm-up, every
# older actor and the current one; the critic generalises between states; the actor follows the critic's
# gradient, not its level. Which effect wins in a real run is an empirical question, and the committed grid
# below asks it.

# %% [markdown]
# ## A live run: n = 3 against n = 1 on the pendulum
#
# The next cell trains DDPG on this kernel's pendulum, seed 0, with `n_step=1` and then `n_step=3`, for
# 20,000 steps each: the protocol's 10,000 steps of random warm-up (no learning), then 10,000 steps of
# learning, evaluated every 2,000 steps over 10 episodes as the committed runs are. (In quick mode,
# `DDPG_LIB_QUICK=1`, each run is 2,000 steps with a 500-step warm-up: it checks the cell, not learning.)
# Each run's summary prints its wall time.

# %%
budget = quick_run(total_steps=20_000, eval_every=2_000, eval_episodes=10, warmup_steps=10_000)
print(f"Training DDPG with n_step=1, then n_step=3, on {PENDULUM}: {budget['total_steps']:,} steps each, "
      + ("quick mode, well under a minute" if QUICK else "about 3 minutes in all on a 2-core CPU"))
live = {}
for n in (1, 3):
    live[n] = train(TrainConfig(env_id=PENDULUM, algo="ddpg", n_step=n, seed=0, **budget))
    print(live[n].summary())

# %% [markdown]
# The live runs (dots) beside the committed 100,000-step runs of seed 0 on the same simulator (lines)
# where they exist: n = 1 is Table 1's run (`table1`, or its twin `table1_mujoco`), n = 3 is the
# `nstep` grid's (its twin `nstep_mujoco` on MuJoCo). The middle panel is the critic's mean $Q$ over the
# training batches, from the runs' logs: the quantity n-step returns change first. The right panel is the
# live runs' training episode length (how long the pole stays up while the agent explores).

# %%
runs = load_runs(find_results_dir())  # every committed run file, both simulators
TABLE1 = {"pybullet": get_experiment("table1"), "mujoco": get_experiment("table1_mujoco")}
NSTEPS = {"pybullet": get_experiment("nstep"), "mujoco": get_experiment("nstep_mujoco")}  # n = 1 (Table 1's) and 3
NSTEP = NSTEPS["mujoco"]
committed = {1: [r for r in cell_runs(TABLE1[SIMULATOR], runs, "pendulum", "ddpg") if r.seed == 0],
             3: [r for r in cell_runs(NSTEPS[SIMULATOR], runs, "pendulum", "ddpg", n_step=3) if r.seed == 0]}
fig, axes = plt.subplots(1, 3, figsize=(16, 3.8))
for k, (n, run) in enumerate(live.items()):
    axes[0].plot(run.eval_steps, run.eval_means, "o", ms=4, color=f"C{k}", label=f"n = {n}, live")
    axes[1].plot(run.log["step"], run.log["mean_q"], "o-", ms=3, color=f"C{k}", label=f"n = {n}, live")
    axes[2].plot(run.log["step"], run.log["episode_length_mean"], color=f"C{k}", label=f"n = {n}, live")
    for full in committed[n]:
        axes[0].plot(full.eval_steps, full.eval_means, color=f"C{k}", lw=1, label=f"n = {n}, committed run")
        axes[1].plot(full.log["step"], full.log["mean_q"], color=f"C{k}", lw=1, label=f"n = {n}, committed run")
axes[0].axvline(budget["total_steps"], color="grey", ls=":", label="end of the live runs")
axes[0].set(title=f"{SIMULATOR_NAMES[SIMULATOR]}: {PENDULUM}, DDPG, seed 0", ylabel="evaluation mean return")
axes[1].set(title="critic's mean Q over the training batches", ylabel="mean Q", xlim=(0, 2.5 * budget["total_steps"]))
axes[2].set(title="live runs: training episode length", ylabel="steps", yscale="log")
for ax in axes:
    ax.set_xlabel("environment steps")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
plt.show()
for n, run in live.items():
    for full in committed[n]:
        same = [np.array_equal(a, b) for a, b in zip(run.eval_returns, full.eval_returns)]
        first_diff = same.index(False) if False in same else len(same)
        print(f"n = {n}: the first {first_diff} of the live run's {len(same)} evaluations equal the committed run's")
    if not committed[n]:
        print(f"n = {n}: no committed run of seed 0 on {SIMULATOR_NAMES[SIMULATOR]} yet (see below)")
same = [np.array_equal(a, b) for a, b in zip(live[1].eval_returns, live[3].eval_returns)]
print(f"n = 1 and n = 3: the first {same.index(False) if False in same else len(same)} of {len(same)} live evaluations "
      "are equal")
print("critic's mean Q in the last log of the live runs: "
      + ", ".join(f"n = {n}: {run.log['mean_q'][-1]:.1f}" for n, run in live.items()))

# %%
reach = {sim: [r.first_step_reaching(1000) for r in cell_runs(ex, runs, "pendulum", "ddpg")] for sim, ex in TABLE1.items()}
print("Committed DDPG runs (n = 1), first evaluation of 1000 on the pendulum, seeds 0-2: "
      + "; ".join(f"{SIMULATOR_NAMES[sim]} at {', '.join(f'{s:,}' if s else 'never' for s in steps)} steps"
                  for sim, steps in reach.items()))
if all(len(steps) == 3 for steps in reach.values()):  # the numbers the next paragraph quotes
    assert reach == {"pybullet": [28_000, 40_000, 38_000], "mujoco": [66_000, 84_000, 78_000]}

# %% [markdown]
# **What a live run shows at this budget.** The committed one-step DDPG runs of the pendulum first score
# 1000 at 28,000–40,000 steps on PyBullet and at 66,000–84,000 on MuJoCo (seeds 0–2, the line above), so a
# 20,000-step run shows only the start, and the two live runs' evaluations after 10,000 steps of learning
# say nothing yet about whether n = 3 learns the pendulum sooner: one seed, a fraction of a run.
#
# - Before learning begins (step 10,000) the two runs are the same run: the same seed gives the same first
#   actor and the same random warm-up, and the window only changes what is stored. Their first five
#   evaluations are equal, and equal to the committed run's (the lines under the figure count them). After
#   that a live run repeats its committed twin only where the CPU computes alike (torch picks its kernels
#   by CPU, lesson 6): when these outputs were stored the n = 3 run repeated all ten of its twin's
#   evaluations and the n = 1 run drifted after the fifth. The lines under the figure say what yours do.
# - What n-step returns change first is the critic. Its mean $Q$ over the training batches is the middle
#   panel: with n = 3 every target carries up to three real rewards and a bootstrap weighted by
#   $\gamma^3$, and the batches come from the same buffer, at first mostly the warm-up's transitions, whose
#   3-step sums are those of a random policy. Both effects of the toy are at work: faster propagation
#   raises $Q$, the warm-up's bias holds it down.
#
# When this lesson was executed (MuJoCo, the outputs stored with it), propagation showed first: after
# 10,000 updates the critic's mean $Q$ over its batches was 13.8 with n = 3 against 7.5 with n = 1 (the live
# n = 1 run close to the committed one). The n = 3 run's training episodes were also the longer ones (about
# 100 steps against 45–85 once learning began), and its final evaluation the higher (118 against 44; the
# best evaluations, 129 and 139, the other way round). One seed, 10,000 updates: a critic
# that rises faster is what the formula predicts, not evidence that n = 3 learns the pendulum sooner.
#
# Whether n = 3 helps, on which task and with which algorithm, takes full-length runs on several seeds:
# the committed grid, next.

# %% [markdown]
# ## The committed grid
#
# Three experiments on MuJoCo, all the full protocol (100,000 steps, every setting as in Table 1):
#
# - `table1_mujoco` (with its PyBullet twin `table1`): DDPG and DDPG + PER on the pendulum and Hopper,
#   seeds 0–2 and on Hopper seeds 0–9 — where the question starts;
# - `locomotion_mujoco`: DDPG and DDPG + PER on `HalfCheetah-v5` and `Walker2d-v5`, seeds 0–2;
# - `nstep_mujoco`: DDPG and DDPG + PER with `n_step=3` on `InvertedPendulum-v5` and `Hopper-v5`, seeds 0–2,
#   beside their `n_step=1` runs, which are `table1_mujoco`'s; and its PyBullet twin `nstep`, the same on
#   the report's tasks beside `table1`'s runs.
#
# The next cell prints, for each, whether its runs are committed, or which are missing and the command that
# makes them. Where runs are missing, a seed's score reads *-* (a cell with none has no row), their curves are
# absent, and the checks of the last section skip the claims about them.
#
# **Not run: HalfCheetah and Walker2d on PyBullet.** They have PyBullet twins (`HalfCheetahBulletEnv-v0`,
# `Walker2DBulletEnv-v0`), but no experiment of the library holds these runs and none has been made. These
# commands would make them, into the same `results/runs/` layout (`train` names each file as `reproduce`
# does), a run at a time:
#
# ```bash
# for env in HalfCheetahBulletEnv-v0 Walker2DBulletEnv-v0; do for algo in ddpg ddpg_per; do for seed in 0 1 2; do
#     python -m ddpg_lib train --env-id $env --algo $algo --seed $seed --out results --no-progress
# done; done; done
# ```

# %%
table1 = both_simulators("table1", runs)  # {"pybullet": table1, "mujoco": table1_mujoco}, and a line for each
LOCO = get_experiment("locomotion_mujoco")
for experiment in (LOCO, *NSTEPS.values()):
    print(committed_line(experiment, runs))
print("PyBullet: HalfCheetahBulletEnv-v0 and Walker2DBulletEnv-v0 not run (no experiment holds them; the commands "
      "above make them).")

# %% [markdown]
# `RERUN = True` runs both MuJoCo grids again into `my_results/` (the committed `results/` stays as it is;
# finished runs there are skipped) and shows yours in place of the committed ones below. It needs MuJoCo
# (`pip install "gymnasium[mujoco]"`). The cell prints the committed runs' own wall time in all, as a guide.

# %%
RERUN = False
grid = {run_id(c) for ex in (LOCO, NSTEP) for c in ex.configs()}  # 36 runs: 12 + 24 (12 of them Table 1's)
done = [r for r in runs if run_id(TrainConfig.from_dict(r.config)) in grid]
print(f"The {len(done)} committed runs of the two grids took {sum(r.wall_time for r in done) / 3600:.1f} hours "
      f"of runs in all, {min(r.wall_time for r in done) / 60:.0f}-{max(r.wall_time for r in done) / 60:.0f} "
      "minutes each (one core each, two at a time on a 2-core CPU)")
if RERUN:
    from ddpg_lib.experiments import reproduce

    print(f"Running locomotion_mujoco and nstep_mujoco ({len(grid)} runs) into my_results/, two at a time")
    for experiment in (LOCO, NSTEP):
        reproduce(experiment.name, out_dir="my_results")
    mine = load_runs("my_results")
    yours = {run_id(TrainConfig.from_dict(r.config)) for r in mine}
    runs = [r for r in runs if run_id(TrainConfig.from_dict(r.config)) not in yours] + mine

# %% [markdown]
# ### How the tables are read
#
# Each run scores its **best** evaluation (the report's metric: the maximum over 50 evaluations of a
# 10-episode mean, biased upward) and its **final** one (the policy it ends with). The seed tables list
# each seed's score, seeds 0–2, in order; three seeds are shown as themselves, not as a mean ± std.
#
# The comparison tables set one cell against another on the same task (DDPG + PER against DDPG; n = 3
# against n = 1) by the gap of the means, Welch's p and P(B > A), the chance that a random run of the
# second beats a random run of the first (lessons 5 and 6 explain both). On three seeds we read p < 0.05 as
# weak evidence of a difference and a larger p as *the seeds cannot tell them apart*, not as "no
# difference". The library's bootstrap interval of the difference (`bootstrap_diff_ci`) needs at least
# `MIN_SEEDS_FOR_INTERVAL` = 5 seeds a side; below that the column says so. Only Hopper has that many (ten
# seeds of DDPG and DDPG + PER on each simulator); there the field's statistics apply as in lesson 5: the
# interquartile mean with its stratified bootstrap interval, and the interval of the difference.

# %%
SEEDS = (0, 1, 2)


def on_seeds(members, seeds=SEEDS):
    """The runs of `seeds` among `members`."""
    return [r for r in members if r.seed in seeds]


def seed_table(cells):
    """{task: {label: runs}} -> one row per task, metric and label: each seed's score and their mean
    (the library's `seed_rows`)."""
    return [{"task": task, "metric": metric, **row} for task, by_label in cells.items()
            for metric in ("best", "final") for row in seed_rows(by_label, metric)]


def comparison_table(cells, metric="best"):
    """{task: {A: runs, B: runs}} -> one row per task: B - A (means), the difference's 95% bootstrap interval
    where each side has MIN_SEEDS_FOR_INTERVAL seeds, Welch's p and P(B > A)."""
    rows = []
    for task, by_label in cells.items():
        (name_a, a), (name_b, b) = ((label, scores(members, metric)) for label, members in by_label.items())
        enough = min(a.size, b.size) >= MIN_SEEDS_FOR_INTERVAL
        row = {"task": task, "metric": metric, "seeds": f"{a.size} + {b.size}", "compared": f"{name_b} − {name_a}"}
        if min(a.size, b.size) < 2:
            rows.append(row | dict.fromkeys(("difference of the means", "95% CI of the difference", "Welch p",
                                             "P(B > A)"), "too few seeds committed"))
            continue
        low, high = bootstrap_diff_ci(a, b) if enough else (None, None)
        rows.append(row | {"difference of the means": f"{b.mean() - a.mean():+.0f}",
                           "95% CI of the difference": f"[{low:+.0f}, {high:+.0f}]" if enough
                           else f"needs {MIN_SEEDS_FOR_INTERVAL} seeds a side",
                           "Welch p": p_text(welch_p_value(a, b)), "P(B > A)": f"{probability_of_improvement(a, b):.2f}"})
    return rows


def versus(experiment, env_id, seeds=SEEDS):
    """{"DDPG": runs, "DDPG + PER": runs} of `experiment` on `env_id`, seeds `seeds`."""
    return {ALGORITHMS[a].label: on_seeds(find_cell(experiment, runs, env_id, a), seeds) for a in ("ddpg", "ddpg_per")}


# %% [markdown]
# ### Does PER's effect carry from Hopper to HalfCheetah and Walker2d?
#
# Seeds 0–2 on the two new tasks, beside Hopper on both simulators (Table 1's runs). HalfCheetah never
# terminates (every episode lasts 1000 steps, and the return is mostly forward speed, minus a control
# cost); Walker2d, like Hopper, ends when the walker falls and pays an alive bonus of 1 per step, so its
# returns near 1000 can be a stand, as lesson 5 found for Hopper.

# %%
loco = {env_id: versus(LOCO, env_id) for env_id in LOCO.envs}
hopper = {f"{task_id('hopper', sim)} ({SIMULATOR_NAMES[sim]})": versus(ex, task_id("hopper", sim))
          for sim, ex in table1.items()}
three = loco | hopper
display(Markdown("**Each seed, seeds 0–2**\n\n" + markdown_table(seed_table(three))))
display(Markdown("**DDPG + PER against DDPG, seeds 0–2**\n\n"
                 + markdown_table(comparison_table(three) + comparison_table(three, "final"))))

# %% [markdown]
# Each seed's curve (thin) with a star at its best, the mean over seeds in bold; seeds 0–2.

# %%
plot_seeds({task: cells for task, cells in three.items() if "MuJoCo" in task or task in LOCO.envs},
           title="MuJoCo, DDPG and DDPG + PER, seeds 0-2")
plt.show()

# %% [markdown]
# What to look for (the last section checks each statement against the runs):
#
# - **HalfCheetah:** every DDPG + PER seed's best (3569–4711) is above every DDPG seed's (226–2699), and
#   so is every final; Welch's p is 0.039 on the best and 0.024 on the final evaluations, P(PER > DDPG) is
#   1.00. Were the two algorithms alike, three seeds against three would split this cleanly with
#   probability 2 / C(6, 3) = 0.10 (lesson 5, exercise 3).
# - **HalfCheetah's runs are not finished.** Every best comes at 80,000 steps or later, most at the last
#   evaluations: the table says how far each algorithm got in 100,000 steps, not where it would end.
#   DDPG + PER reached half its best by 52,000–56,000 steps, DDPG by 80,000–86,000.
# - **Walker2d:** DDPG + PER's bests (345–751) are not above DDPG's (678–996): the gap of the means is
#   −209, p = 0.267, P(PER > DDPG) = 0.33. The seeds cannot tell the two apart, and what tendency there is
#   points the other way from HalfCheetah's.
# - **Hopper** (Table 1's runs): on MuJoCo DDPG + PER has the higher best on seeds 0–2 (p = 0.215); on
#   PyBullet the two are level.

# %% [markdown]
# What the policies do: each locomotion run's best and final evaluation, with the mean episode length (1000
# at most) and the mean forward distance of the torso over the evaluation's 10 episodes. On Walker2d a run
# that lasts about 1000 steps and moves less than a metre is standing: the alive bonus pays for it, as on
# Hopper (lesson 5).

# %%
display(Markdown(markdown_table([
    {"task": task, "": label, "seed": r.seed,
     **{f"{name} evaluation": f"{r.eval_means[k]:.0f}: {np.mean(r.eval_lengths[k]):.0f} steps, "
                              f"{np.mean(r.eval_distances[k]):+.1f} m, at step {r.eval_steps[k]:,}"
        for name, k in (("best", r.best_index), ("final", len(r.eval_steps) - 1))}}
    for task, cells in loco.items() for label, members in cells.items() for r in members if r.eval_distances.size])))

# %% [markdown]
# **No Walker2d run walks.** Every best evaluation moved less than 1.5 m forward (some backwards), in
# episodes of 175 to 1000 steps: stands that last a while and then fall, paid by the alive bonus (DDPG + PER's
# seed 2, 175 steps and 1.4 m, is a lunge and a fall); DDPG seed 2's 996 is a stand of 1000 steps that moves nowhere. Every run ends below 600, in episodes shorter
# than 500 steps: the stands are lost. The HalfCheetah runs, whose episodes always last 1000 steps, all
# run forward (35–261 m), DDPG + PER's faster. So on Walker2d the comparison is about who stands longer,
# not who walks, as it was on PyBullet's Hopper (lesson 5).

# %% [markdown]
# **Hopper with ten seeds**, the field's statistics (Agarwal et al., 2021; lesson 5): the interquartile
# mean (IQM) of each cell's best and final evaluations with its 95% stratified bootstrap interval, and the
# bootstrap interval of the difference. HalfCheetah and Walker2d have three seeds: no such row for them.

# %%
ten = {f"{task_id('hopper', sim)} ({SIMULATOR_NAMES[sim]})": versus(ex, task_id("hopper", sim), seeds=range(10))
       for sim, ex in table1.items()}
enough = {task: cells for task, cells in ten.items() if min(map(len, cells.values())) >= MIN_SEEDS_FOR_INTERVAL}
display(Markdown(markdown_table([{"task": task, **row} for task, cells in enough.items() for row in iqm_rows(cells)])))
display(Markdown(markdown_table(comparison_table(enough) + comparison_table(enough, "final"))))

# %% [markdown]
# ### Does n = 3 help DDPG, DDPG + PER, both or neither?
#
# Seeds 0–2 of each algorithm with `n_step=1` (Table 1's MuJoCo runs) and `n_step=3`, on the pendulum and
# Hopper. A seed's n = 1 and n = 3 runs share their first actor and their random warm-up, and part ways at
# the first update: the seeds are paired only that far, so the comparison treats them as two groups.

# %%
nstep = {f"{env_id}, {ALGORITHMS[algo].label}": {f"n = {n}": on_seeds(find_cell(NSTEP, runs, env_id, algo, n_step=n))
                                                   for n in (1, 3)}
         for env_id in NSTEP.envs for algo in NSTEP.algos}
display(Markdown("**Each seed, seeds 0–2**\n\n" + markdown_table(seed_table(nstep))))
display(Markdown("**n = 3 against n = 1, seeds 0–2**\n\n"
                 + markdown_table(comparison_table(nstep) + comparison_table(nstep, "final"))))
if any(cells["n = 3"] for cells in nstep.values()):
    for env_id in NSTEP.envs:
        plot_seeds({task: cells for task, cells in nstep.items() if task.startswith(env_id)},
                   title=f"MuJoCo, {env_id}: n = 3 against n = 1, seeds 0-2")
        plt.show()
else:
    print("No n_step=3 run is committed yet: the figures are drawn once they are (the line above names the "
          "missing runs and the command that makes them).")

# %% [markdown]
# The same on PyBullet: the `nstep` grid on the report's tasks, beside Table 1's PyBullet runs.

# %%
PYBULLET_NSTEP = NSTEPS["pybullet"]
nstep_pybullet = {f"{env_id}, {ALGORITHMS[algo].label}": {
    f"n = {n}": on_seeds(find_cell(PYBULLET_NSTEP, runs, env_id, algo, n_step=n)) for n in (1, 3)}
    for env_id in PYBULLET_NSTEP.envs for algo in PYBULLET_NSTEP.algos}
display(Markdown("**Each seed, seeds 0–2 (PyBullet)**\n\n" + markdown_table(seed_table(nstep_pybullet))))
display(Markdown("**n = 3 against n = 1, seeds 0–2 (PyBullet)**\n\n"
                 + markdown_table(comparison_table(nstep_pybullet) + comparison_table(nstep_pybullet, "final"))))
for env_id in PYBULLET_NSTEP.envs:
    if any(cells["n = 3"] for task, cells in nstep_pybullet.items() if task.startswith(env_id)):
        plot_seeds({task: cells for task, cells in nstep_pybullet.items() if task.startswith(env_id)},
                   title=f"PyBullet, {env_id}: n = 3 against n = 1, seeds 0-2")
        plt.show()

# %% [markdown]
# On the MuJoCo pendulum every run of the grid reaches 1000 and ends there, so its best and final
# evaluations cannot tell n = 3 from n = 1: how soon a run gets there can. Each seed's first evaluation of
# 1000 on both simulators' pendulums, and in brackets how many of its 50 evaluations score 1000.

# %%
MUJOCO_PENDULUM = task_id("pendulum", "mujoco")


def first_1000(run):
    """The step of the run's first evaluation of 1000, and how many of its evaluations score 1000."""
    step = run.first_step_reaching(1000)
    return f"{step:,} ({sum(run.eval_means >= 1000)})" if step else "never"


display(Markdown(markdown_table([
    {"task": task, "": label, **{f"seed {s}": first_1000(by_seed[s]) if s in by_seed else "not committed" for s in SEEDS}}
    for task, cells in (nstep_pybullet | nstep).items() if "Pendulum" in task
    for label, by_seed in ((label, {r.seed: r for r in members}) for label, members in cells.items())])))

# %% [markdown]
# ## What the runs say
#
# ### Does PER's effect carry?
#
# - **To HalfCheetah, yes, and more clearly than on Hopper:** DDPG + PER's best and final evaluations are
#   above DDPG's on every seed, by about 3,000 on average, with p = 0.039 (best) and 0.024 (final). On
#   three seeds that is weak evidence, not a finding: the lesson's tables compare DDPG + PER with DDPG 12
#   times (8 on seeds 0–2, 4 on Hopper's ten seeds), and neither p is below the Bonferroni threshold
#   0.05 / 12 ≈ 0.004. Every HalfCheetah run was
#   still improving at 100,000 steps, so the gap is one of speed within this budget; whether it is also
#   one of where the runs end, longer runs would say.
# - **To Walker2d, no:** the seeds cannot tell DDPG + PER from DDPG (p = 0.267), and lean towards DDPG.
#   Neither algorithm learns to walk in 100,000 steps; both find stands and lose them.
# - **On Hopper itself** (MuJoCo) the lead of seeds 0–2 was already a tendency at most: over ten seeds the
#   95% interval of the difference of the bests, about −250 to +510, contains 0.
#
# So on one simulator PER's effect on DDPG depends on the task, as on one task it depended on the
# simulator (lessons 3–6): on MuJoCo it helps on HalfCheetah, perhaps on Hopper, not on Walker2d. Why, these
# runs do not say. The report's other piece of future work, more seeds, is what would settle the
# HalfCheetah gap; the PyBullet twins (commands above) would say whether it is MuJoCo's alone.

# %%
# The claims of this section and the text above the tables, checked against the committed runs (skipped
# while runs are missing, or after RERUN, when the runs are yours)
if not RERUN and not missing_runs(LOCO, runs):
    cheetah, walker = (loco[env_id] for env_id in LOCO.envs)
    for metric in ("best", "final"):  # HalfCheetah: a clean split, on both metrics
        assert scores(cheetah["DDPG + PER"], metric).min() > scores(cheetah["DDPG"], metric).max(), metric
    assert [p_text(welch_p_value(*(scores(m, metric) for m in cheetah.values()))) for metric in ("best", "final")] \
        == ["0.039", "0.024"]
    assert all(r.eval_steps[r.best_index] >= 80_000 for members in cheetah.values() for r in members)
    half = {label: [r.first_step_reaching(r.best / 2) for r in members] for label, members in cheetah.items()}
    assert sorted(half["DDPG + PER"]) == [52_000, 54_000, 56_000] and sorted(half["DDPG"]) == [80_000, 84_000, 86_000]
    ddpg_w, per_w = scores(walker["DDPG"]), scores(walker["DDPG + PER"])
    assert round(per_w.mean() - ddpg_w.mean()) == -209 and p_text(welch_p_value(ddpg_w, per_w)) == "0.267"
    assert np.isclose(probability_of_improvement(ddpg_w, per_w), 1 / 3)
    walker_runs = [r for members in walker.values() for r in members]
    assert all(np.mean(r.eval_distances[r.best_index]) < 1.5 for r in walker_runs)  # no best policy walks
    assert all(r.final < 600 and np.mean(r.eval_lengths[-1]) < 500 for r in walker_runs)  # every stand is lost
    assert [round(f(np.mean(r.eval_lengths[r.best_index]) for r in walker_runs)) for f in (min, max)] == [175, 1000]
    assert all(34.5 <= np.mean(r.eval_distances[k]) < 261.5 for members in cheetah.values() for r in members
               for k in (r.best_index, -1))
    tests = [row["Welch p"] for tables in (three, enough) for metric in ("best", "final")
             for row in comparison_table(tables, metric)]
    assert len(tests) == 12 and min(float(p) for p in tests) > 0.05 / 12  # none passes Bonferroni
    print("The claims about HalfCheetah and Walker2d hold for the committed runs.")
hopper_mujoco = {label: scores(members) for label, members in ten["Hopper-v5 (MuJoCo)"].items()}
if not RERUN and all(values.size == 10 for values in hopper_mujoco.values()):
    low, high = bootstrap_diff_ci(*hopper_mujoco.values())
    assert round(low, -1) == -250 and round(high, -1) == 510 and low < 0 < high
    on_three = {label: values[:3] for label, values in hopper_mujoco.items()}  # seeds 0-2 (the runs are by seed)
    assert [round(v.mean()) for v in on_three.values()] == [572, 1003] and p_text(welch_p_value(*on_three.values())) == "0.215"
    level = [scores(members).mean() for members in three["HopperBulletEnv-v0 (PyBullet)"].values()]
    assert abs(level[1] - level[0]) < 50  # PyBullet, seeds 0-2: level
    print("The claims about Hopper hold for the committed runs.")

# %% [markdown]
# ### n-step returns
#
# - **On the pendulum, n = 3 gets there sooner, for both algorithms.** Every run of the grid reaches 1000
#   and ends there, so best and final cannot separate them, but every n = 3 seed first scores 1000 before
#   every n = 1 seed does: DDPG at 26,000–32,000 steps against 66,000–84,000, DDPG + PER at 22,000–28,000
#   against 56,000–62,000, in less than half the steps. Welch's p on the step of the first 1000 is 0.007 for
#   DDPG and below 0.001 for DDPG + PER; the n = 3 runs then hold 1000 on 33–40 of their 50 evaluations,
#   the n = 1 runs on 5–22. Three seeds against three split this cleanly with probability 0.10 were the two
#   settings alike, for each algorithm; both algorithms splitting the same way makes it the clearest effect
#   in this lesson, and still one task, one simulator, three seeds.
# - **That is the toy's propagation winning** on a task whose reward is 1 per step alive: a target that
#   carries three real rewards moves the critic three steps at a time. The bias the toy predicts did not
#   stop it within 100,000 steps.
# - **On Hopper, the seeds cannot tell n = 3 from n = 1.** DDPG's best evaluations are +198 higher with
#   n = 3 on average (p = 0.620), its final ones −114 (p = 0.441); DDPG + PER's +85 (p = 0.357) and +10
#   (p = 0.977). DDPG's n = 3 seed 1 never learned: its best, 219, came at step 6,000, in the warm-up. Every
#   DDPG + PER n = 3 seed scored 1000 at 50,000–54,000 steps, but on Hopper 1000 is a stand (lesson 5):
#   their best evaluations last 864–1000 steps and move 0.2–1.7 m.
#
# So on MuJoCo n = 3 helps DDPG and DDPG + PER alike on the pendulum, in speed, and neither detectably on
# Hopper.

# %%
# The claims above, checked against the committed runs (skipped while runs are missing, or after RERUN)
if not RERUN and not missing_runs(NSTEP, runs):
    first = {task: {label: [r.first_step_reaching(1000) for r in members] for label, members in cells.items()}
             for task, cells in nstep.items() if task.startswith(MUJOCO_PENDULUM)}
    assert all(r.best == r.final == 1000 for task, cells in nstep.items() if task.startswith(MUJOCO_PENDULUM)
               for members in cells.values() for r in members)
    assert [(sorted(f["n = 3"]), sorted(f["n = 1"])) for f in first.values()] == [
        ([26_000, 28_000, 32_000], [66_000, 78_000, 84_000]), ([22_000, 24_000, 28_000], [56_000, 60_000, 62_000])]
    assert all(max(f["n = 3"]) < min(f["n = 1"]) and 2 * np.mean(f["n = 3"]) < np.mean(f["n = 1"]) for f in first.values())
    assert [p_text(welch_p_value(f["n = 1"], f["n = 3"])) for f in first.values()] == ["0.007", "< 0.001"]
    at_1000 = {n: [sum(r.eval_means >= 1000) for task, cells in nstep.items() if task.startswith(MUJOCO_PENDULUM)
                   for r in cells[n]] for n in ("n = 1", "n = 3")}
    assert (min(at_1000["n = 3"]), max(at_1000["n = 3"]), min(at_1000["n = 1"]), max(at_1000["n = 1"])) == (33, 40, 5, 22)
    hopper_nstep = {task: cells for task, cells in nstep.items() if not task.startswith(MUJOCO_PENDULUM)}
    gaps = [(round(scores(c["n = 3"], m).mean() - scores(c["n = 1"], m).mean()),
             p_text(welch_p_value(scores(c["n = 1"], m), scores(c["n = 3"], m))))
            for c in hopper_nstep.values() for m in ("best", "final")]
    assert gaps == [(198, "0.620"), (-114, "0.441"), (85, "0.357"), (10, "0.977")]
    ddpg3, per3 = (cells["n = 3"] for cells in hopper_nstep.values())
    assert [(round(r.best), r.eval_steps[r.best_index]) for r in ddpg3 if r.seed == 1] == [(219, 6_000)]
    assert sorted(r.first_step_reaching(1000) for r in per3) == [50_000, 50_000, 54_000]
    assert all(863.5 <= np.mean(r.eval_lengths[r.best_index]) <= 1000 and 0.2 <= np.mean(r.eval_distances[r.best_index]) < 1.75
               for r in per3)
    print("The claims about n-step returns hold for the committed runs.")

# %% [markdown]
# **On PyBullet** (the `nstep` grid, beside Table 1's PyBullet runs) n = 3 helps the pendulum in another way:
#
# - **DDPG + PER leaves the trap.** With one-step targets DDPG + PER never scores 1000 on PyBullet's
#   pendulum (best evaluations 32, 36 and 583, final 9, 9 and 146: the saturation trap of lessons 3 and 4).
#   With n = 3 every seed reaches 1000, at 30,000–50,000 steps, and ends there. A clean split again, on
#   three seeds against three: probability 0.10 were n = 3 and n = 1 alike.
# - **DDPG keeps what it finds.** One-step DDPG reaches 1000 at 28,000–40,000 steps and loses it (final
#   evaluations 118–174); with n = 3 it reaches 1000 no sooner (22,000–86,000) but ends at 848, 1000 and 1000
#   (Welch's p on the final evaluations 0.002).
# - **Hopper hops.** With one-step targets every best policy of seeds 0–2 on PyBullet's Hopper stands (6 of
#   6, lesson 5: about 1000 for 1000 steps of alive bonus, moving half a metre). With n = 3, four of the six
#   hop: DDPG's seeds 1 and 2 (12.5 and 5.9 m in their best evaluation) and DDPG + PER's seeds 0 and 1 (19.2
#   and 10.3 m; seed 0's best evaluation scores 1701, where standing earns about 1000). Four of six
#   against none of six: Fisher's exact test gives p = 0.06, so this is a lead to follow, not a finding. The
#   scores alone would not show it: the best evaluations cannot tell n = 3 from n = 1 (p = 0.565 for DDPG,
#   0.347 for DDPG + PER), though DDPG's final ones can (590–875 against 133–177, p = 0.020).
#
# So n = 3 helped on both simulators' pendulums, but not in the same way: on MuJoCo it made DDPG learn sooner,
# on PyBullet it kept DDPG's policy and freed DDPG + PER from the trap; and on PyBullet's Hopper it turned
# stands into hops on four seeds of six. The trap of lesson 3 is a pinned actor (it
# pushes the cart one way whatever the pole does) and a buffer of 9-step episodes; why three real rewards per
# target get out of it, these runs do not show. Lesson 3's `TrapProbe` on a run with n = 3 would be the
# next thing to look at.

# %%
# The PyBullet claims above, checked against the committed runs (skipped while runs are missing, or after RERUN)
pendulum_pybullet = {label: cells for label, cells in nstep_pybullet.items() if "Pendulum" in label}
if not RERUN and all(len(members) == 3 for cells in pendulum_pybullet.values() for members in cells.values()):
    ddpg_pb, per_pb = pendulum_pybullet.values()
    assert scores(per_pb["n = 1"]).max() < 600 and [round(v) for v in scores(per_pb["n = 1"])] == [32, 36, 583]
    assert [round(v) for v in scores(per_pb["n = 1"], "final")] == [9, 9, 146]
    assert all(r.best == r.final == 1000 for r in per_pb["n = 3"])  # every seed leaves the trap and ends at 1000
    assert sorted(r.first_step_reaching(1000) for r in per_pb["n = 3"]) == [30_000, 32_000, 50_000]
    assert sorted(r.first_step_reaching(1000) for r in ddpg_pb["n = 1"]) == [28_000, 38_000, 40_000]
    assert [round(f(scores(ddpg_pb["n = 1"], "final"))) for f in (min, max)] == [118, 174]
    assert sorted(r.first_step_reaching(1000) for r in ddpg_pb["n = 3"]) == [22_000, 50_000, 86_000]
    assert [round(v) for v in scores(ddpg_pb["n = 3"], "final")] == [848, 1000, 1000]
    assert p_text(welch_p_value(scores(ddpg_pb["n = 1"], "final"), scores(ddpg_pb["n = 3"], "final"))) == "0.002"
    print("The claims about n-step returns on PyBullet's pendulum hold for the committed runs.")
hopper_pybullet = {label: cells for label, cells in nstep_pybullet.items() if "Hopper" in label}
if not RERUN and all(len(members) == 3 for cells in hopper_pybullet.values() for members in cells.values()):
    gait = {(label, n): [best_evaluation_behaviour(r).label for r in members]
            for label, cells in hopper_pybullet.items() for n, members in cells.items()}
    assert [g for (_, n), g in gait.items() if n == "n = 1"] == [["standing"] * 3] * 2
    assert [g for (_, n), g in gait.items() if n == "n = 3"] == [["standing", "hopping", "hopping"],
                                                                 ["hopping", "hopping", "standing"]]
    hops = [r for cells in hopper_pybullet.values() for r in cells["n = 3"] if best_evaluation_behaviour(r).label == "hopping"]
    assert [round(np.mean(r.eval_distances[r.best_index]), 1) for r in hops] == [12.5, 5.9, 19.2, 10.3]
    assert round(hops[2].best) == 1701 and hops[2].seed == 0  # DDPG + PER, seed 0
    assert np.isclose(fisher_exact([[4, 2], [0, 6]]).pvalue, 0.0606, atol=1e-4)  # 4 of 6 hop against 0 of 6
    ddpg_h, per_h = hopper_pybullet.values()
    assert [p_text(welch_p_value(*(scores(cells[n], m) for n in ("n = 1", "n = 3")))) for cells in (ddpg_h, per_h)
            for m in ("best",)] == ["0.565", "0.347"]
    assert p_text(welch_p_value(scores(ddpg_h["n = 1"], "final"), scores(ddpg_h["n = 3"], "final"))) == "0.020"
    assert [round(f(scores(ddpg_h[n], "final"))) for n in ("n = 3", "n = 1") for f in (min, max)] == [590, 875, 133, 177]
    print("The claims about n-step returns on PyBullet's Hopper hold for the committed runs.")

# %% [markdown]
# ## Summary
#
# - The n-step target sums $k$ real rewards and bootstraps with $\gamma^k$: $k = n$ inside an episode, fewer
#   where the episode ends inside the window; a termination bootstraps from nothing, a truncation from the
#   last state. Since $k$ varies, the buffer stores each transition's $\gamma^k$.
# - It trades faster propagation (about $n$ times fewer backups) and less weight on a biased critic against
#   bias from off-policy data — the rewards after $a_t$ were earned by the buffer's older, noisier policies,
#   and the bias compounds through the bootstrap — and more variance. One-step targets are unbiased
#   whatever the behaviour; with a deterministic actor a trace correction such as Retrace would cut every
#   trace to one step.
# - A 20,000-step live run shows the critic's targets change, not whether n = 3 learns the task sooner.
# - On MuJoCo, PER's effect on DDPG depends on the task: a clean split on HalfCheetah's three seeds (weak
#   evidence, p = 0.039, with every run still improving), none on Walker2d (p = 0.267, no run walks), and
#   on Hopper a lead on seeds 0–2 that ten seeds reduce to a tendency.
# - n = 3 reaches 1000 on the MuJoCo pendulum in less than half the steps, on every seed of DDPG and of
#   DDPG + PER; on MuJoCo's Hopper three seeds cannot tell it from n = 1. On PyBullet's pendulum it frees
#   DDPG + PER from the trap on every seed and lets DDPG keep the 1000 it finds; on PyBullet's Hopper four
#   of six best policies hop where with n = 1 all six stand (p = 0.06: a lead, not a finding). HalfCheetah and Walker2d
#   are MuJoCo's only.
#
# ## Exercises
#
# Where code is the answer, the cell below the question checks it: replace the `None`, rerun the cell.
#
# 1. An episode of four steps with rewards 1, 0, 0, 5 ends by **truncation** (the time limit) after its
#    fourth step. With $n = 3$ and $\gamma = 0.9$, what return $G_t$ and discount $\gamma^k$ does each of its
#    four stored transitions carry? Give `[(G_0, discount_0), ..., (G_3, discount_3)]`. Which of them
#    bootstrap? *Hint:* the window holds at most three steps; at the end of the episode every step still in
#    it is emitted, with the rewards left in the window.
#
# <details><summary>Solution</summary>
#
# $G_0 = 1 + 0.9 \cdot 0 + 0.81 \cdot 0 = 1$ and $G_1 = 0 + 0 + 0.81 \cdot 5 = 4.05$, both with $k = 3$; at
# the truncation the window emits $G_2 = 0 + 0.9 \cdot 5 = 4.5$ ($k = 2$) and $G_3 = 5$ ($k = 1$). All four
# bootstrap (a truncation is no termination), the last three from the state after the fourth step. The
# reward of 5 reaches $s_1$ in one update, where a one-step target would need three.
# ```python
# truncated_episode = [(1.0, 0.729), (4.05, 0.729), (4.5, 0.81), (5.0, 0.9)]
# ```
#
# </details>

# %%
truncated_episode = None  # [(G_t, discount), ...] for the four stored transitions
if truncated_episode is None:
    print("Exercise 1: fill in `truncated_episode`, then rerun this cell.")
else:
    window = stored([1.0, 0.0, 0.0, 5.0], "truncated")
    assert len(truncated_episode) == len(window) == 4, "one transition per step"
    assert np.allclose([g for g, _ in truncated_episode], [tr.reward for tr in window]), "the returns G_t"
    assert np.allclose([d for _, d in truncated_episode], [tr.discount for tr in window]), "the discounts gamma^k"
    print("Correct:", [(round(tr.reward, 3), round(tr.discount, 3)) for tr in window])

# %% [markdown]
# 2. In the toy, a critic gets 30 backups from $Q = 0$ on data whose behaviour falls with $p = 0.01$. Which
#    $n$ from 1 to 20 leaves it closest to $Q^\mu = 100$? And with $p = 0.05$? *Hint:*
#    `toy(n, p)["Q after 30"]` for each $n$.
#
# <details><summary>Solution</summary>
#
# ```python
# best_n = {p: min(range(1, 21), key=lambda n: abs(toy(n, p)["Q after 30"] - Q_MU)) for p in (0.01, 0.05)}
# ```
# At $p = 0.01$ an intermediate $n$ wins: larger $n$ propagates faster, until its bias (the fixed point
# falls as $n$ grows) costs more than the speed gains. At $p = 0.05$ the bias wins at once and $n = 1$ is
# best. Give the critic more backups and the best $n$ shrinks: the bias stays, the head start fades.
#
# </details>

# %%
best_n = None  # {0.01: n, 0.05: n}
if best_n is None:
    print("Exercise 2: fill in `best_n`, then rerun this cell.")
else:
    for p, n in best_n.items():
        gaps = {m: abs(toy(m, p)["Q after 30"] - Q_MU) for m in range(1, 21)}
        assert gaps[n] == min(gaps.values()), f"p = {p}: the n with the smallest gap to Q_mu"
    assert 1 < best_n[0.01] < 20 and best_n[0.05] == 1
    print(f"Correct: {best_n}")

# %% [markdown]
# 3. How much of its best does each locomotion run keep? For every committed run of seeds 0–2 on
#    HalfCheetah and Walker2d, take its final evaluation over its best; give the median per task and
#    algorithm as `{(task, label): median}`. *Hint:* `loco[task][label]` are the runs, and
#    `scores(members, "final") / scores(members, "best")` the ratios.
#
# <details><summary>Solution</summary>
#
# ```python
# kept = {(task, label): float(np.median(scores(members, "final") / scores(members, "best")))
#         for task, cells in loco.items() for label, members in cells.items() if members}
# ```
# HalfCheetah's runs keep most or all of their best (medians 0.82 for DDPG and 1.00 for DDPG + PER): their
# best is often their last evaluation, since they are still improving. Walker2d's keep about half or less
# (0.48 and 0.22): the stands they find are lost, and one DDPG run ends below zero.
#
# </details>

# %%
kept = None  # {(task, label): median over runs of final / best}
if kept is None:
    print("Exercise 3: fill in `kept`, then rerun this cell.")
else:
    for task, cells in loco.items():
        for label, members in cells.items():
            if members:
                ratio = np.median(scores(members, "final") / scores(members, "best"))
                assert np.isclose(kept[(task, label)], ratio), (task, label)
    print("Correct: " + "; ".join(f"{task} {label} {v:.2f}" for (task, label), v in kept.items()))

# %% [markdown]
# 4. Write the configs of the n-step grid's PyBullet twin: the `n_step=3` runs of `nstep_mujoco`, each on the
#    PyBullet task that its MuJoCo task stands in for (12 `TrainConfig`s). *Hint:* `NSTEP.configs()` gives
#    the MuJoCo grid; `dataclasses.replace(config, env_id=...)` and `on_simulator(env_id, "pybullet")` do
#    the rest. The library's own twin is the `nstep` grid: check yours against it.
#
# <details><summary>Solution</summary>
#
# ```python
# pybullet_nstep = [dataclasses.replace(c, env_id=on_simulator(c.env_id, "pybullet")) for c in NSTEP.configs() if c.n_step == 3]
# ```
# Only the task changes: the protocol, the algorithm, $n$ and the seed stay. These are the n = 3 half of
# the `nstep` grid; its n = 1 half is Table 1's PyBullet runs (`table1`).
#
# </details>

# %%
pybullet_nstep = None  # the 12 TrainConfigs
if pybullet_nstep is None:
    print("Exercise 4: fill in `pybullet_nstep`, then rerun this cell.")
else:
    want = {(task_id(t, "pybullet"), a, s) for t in ("pendulum", "hopper") for a in ("ddpg", "ddpg_per") for s in SEEDS}
    assert len(pybullet_nstep) == 12 and {(c.env_id, c.algo, c.seed) for c in pybullet_nstep} == want
    assert all(c.n_step == 3 and simulator_of(c.env_id) == "pybullet" for c in pybullet_nstep)
    mujoco_grid = NSTEP.configs()
    assert all(dataclasses.replace(c, env_id=on_simulator(c.env_id, "mujoco")) in mujoco_grid for c in pybullet_nstep), \
        "only the task changes"
    assert sorted(map(run_id, pybullet_nstep)) == sorted(run_id(c) for c in NSTEPS["pybullet"].configs() if c.n_step == 3)

    print(f"Correct: {len(pybullet_nstep)} configs, e.g. {run_id(pybullet_nstep[0])}")
