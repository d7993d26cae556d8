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
# # 3. Adding prioritized replay
#
# [![Open in Colab](https://colab.research.google.com/assets/colab-badge.svg)](https://colab.research.google.com/github/ddpg-per/ddpg-per/blob/main/notebooks/03_adding_per.ipynb)
#
# **Goal.** Replace DDPG's uniform replay by proportional prioritized replay (Schaul et al., 2015)
# and see what it does. You will
#
# - turn TD errors into priorities, $p_i = |\delta_i| + \epsilon$, stored as $p_i^\alpha$;
# - see where the importance-sampling weights enter the critic loss;
# - watch how the stored priorities are distributed during training, and which transitions carry
#   the most;
# - compare DDPG and DDPG + PER on the pendulum over the committed full runs.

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

import matplotlib.pyplot as plt
import numpy as np
from IPython.display import Markdown, display

from ddpg_lib import PrioritizedReplayBuffer, TrainConfig, train
from ddpg_lib.bootstrap import task_env
from ddpg_lib.envs import pole_lean
from ddpg_lib.experiments import EXPERIMENTS, group_runs, load_runs, markdown_table, table_rows
from ddpg_lib.paths import find_results_dir
from ddpg_lib.plotting import plot_groups
from ddpg_lib.quick import quick_mode, quick_run

PENDULUM = task_env("pendulum")

# %% [markdown]
# ## Priorities from TD errors
#
# After each update the critic's TD errors $\delta_i = y_i - Q(s_i, a_i)$ become the new priorities of
# the sampled transitions: $p_i = |\delta_i| + \epsilon$ with $\epsilon = 10^{-6}$, so none is ever 0,
# stored as $p_i^\alpha$ with $\alpha = 0.6$. A new transition enters at the largest priority seen so far,
# so it is replayed at least once soon. Sampling is stratified: the total mass is cut into 64 equal
# segments and one prefix sum is drawn in each.

# %%
print(inspect.getsource(PrioritizedReplayBuffer.update_priorities))

# %% [markdown]
# The weights enter the critic loss $L_Q = \frac{1}{B}\sum_i w_i (y_i - Q(s_i, a_i))^2$ — one line of the
# update:

# %%
from ddpg_lib import DDPG

print("\n".join(line for line in inspect.getsource(DDPG.update).splitlines() if "weights" in line))

# %% [markdown]
# The report's runs use $\beta = 0$: all weights are one, so PER changes *which* transitions the critic
# sees but does not correct the resulting bias. Lesson 4 looks at annealing $\beta$.
#
# ## Priorities during training
#
# A DDPG + PER run on the pendulum, with a callback that takes a snapshot of the stored priorities
# at a few steps after the warm-up (during it, every transition sits at the initial priority 1).
# About 2 minutes.

# %%
budget = quick_run(total_steps=30_000, eval_every=2_000, eval_episodes=10, warmup_steps=10_000)
total, warmup = budget["total_steps"], budget["warmup_steps"]
snapshot_steps = [warmup + 2_000 if not quick_mode() else warmup + 100, (warmup + total) // 2, total]  # after the warm-up
snapshots = {}


def snapshot(step, agent, buffer):
    if step in snapshot_steps:
        n = len(buffer)
        snapshots[step] = dict(priority=buffer.priorities().copy(), terminated=buffer.terminated[:n].copy(),
                               obs=buffer.obs[:n].copy(), reward=buffer.reward[:n].copy())


config = TrainConfig(env_id=PENDULUM, algo="ddpg_per", seed=0, **budget)
run = train(config, callback=snapshot)
print(run.summary())

# %%
fig, axes = plt.subplots(1, len(snapshots), figsize=(13, 3.2), sharey=True)
for ax, (step, snap) in zip(np.atleast_1d(axes), snapshots.items()):
    p = snap["priority"]
    ax.hist(np.log10(p), bins=60, color="tab:purple")
    top = np.sort(p)[::-1]
    share = top[: max(1, p.size // 100)].sum() / p.sum()
    ax.set(title=f"step {step:,}: top 1% hold {share:.0%} of the mass", xlabel="log10 stored priority p^α")
np.atleast_1d(axes)[0].set_ylabel("transitions")
fig.tight_layout()

# %% [markdown]
# **Which transitions carry the most?** Compare the transitions in the top 1% of priority with the
# whole buffer: how often they are terminal (the pole fell), and how far the pole leans
# ($|\sin\theta|$ of the pole angle $\theta$, read from the observation by `pole_lean`).

# %%
snap = snapshots[max(snapshots)]
p = snap["priority"]
top = p >= np.quantile(p, 0.99)
lean = pole_lean(PENDULUM, snap["obs"])
print(f"{'':24s}{'top 1%':>10s}{'all':>10s}")
print(f"{'terminal fraction':24s}{snap['terminated'][top].mean():10.3f}{snap['terminated'].mean():10.3f}")
print(f"{'mean |lean|':24s}{lean[top].mean():10.3f}{lean.mean():10.3f}")
print(f"{'newest 10% of buffer':24s}{(np.flatnonzero(top) >= 0.9 * p.size).mean():10.3f}{0.1:10.3f}")

# %% [markdown]
# Terminal transitions have no bootstrap: their target is the reward alone, which the critic's
# smooth estimate of $\gamma Q'$ elsewhere gets badly wrong, so their errors — and priorities — stay
# high. Prioritised replay shows the critic its worst-fit transitions over and over.
#
# ## DDPG against DDPG + PER: the committed runs
#
# Both algorithms, seeds 0–2, 100,000 steps (from `python -m ddpg_lib reproduce table1`), and a
# control: the same prioritised buffer with $\alpha = 0$, so every transition keeps priority 1 and
# sampling is uniform (stratified) — everything of PER but the prioritisation
# (`reproduce alpha0`). Set `RERUN = True` to run them again, about 7 minutes each.

# %%
RERUN = False
if RERUN:
    from ddpg_lib.experiments import reproduce
    reproduce("table1")
    reproduce("alpha0")
runs = load_runs(find_results_dir())
groups = group_runs(EXPERIMENTS["table1"], runs)
pendulum = {("DDPG + PER (β=0)" if c.algo == "ddpg_per" else "DDPG"): members
            for c, members in groups if c.env_id == "InvertedPendulumBulletEnv-v0" and members}
for _, members in group_runs(EXPERIMENTS["alpha0"], runs):
    if members:
        pendulum["DDPG + PER machinery, α=0"] = members
for label, members in pendulum.items():
    print(label, [(r.seed, round(r.best), r.first_step_reaching(1000)) for r in members])
if pendulum:
    plot_groups({"InvertedPendulum, 100k steps": pendulum});

# %%
display(Markdown(markdown_table([r for r in table_rows(EXPERIMENTS["table1"], groups) if r["environment"] == "InvertedPendulum"])))

# %% [markdown]
# ## Summary
#
# - PER replays transitions in proportion to $(|\delta| + \epsilon)^\alpha$; new ones enter at the
#   maximum priority.
# - The top 1% of transitions hold several times their share of the priority mass, and terminal
#   transitions are heavily over-represented among them.
# - In the committed 100k-step runs, DDPG reached 1000 on all three seeds but DDPG + PER (β = 0) on
#   none: two seeds fell, right after the warm-up, into a policy that loses the pole within
#   about 9 steps and never left it; the third peaked near 580. The report found 1000
#   for both.
# - Both algorithms saturate the actor at ±1 within a thousand updates after the warm-up; DDPG
#   climbs out, PER mostly does not. The same buffer with $\alpha = 0$ climbs out on every seed, so
#   the prioritisation itself — not the sum tree or the sampling code — is what keeps the policy
#   stuck. The README's "Why DDPG + PER fails on the pendulum here" has the checks that ruled out
#   the other suspects.
#
# ## Exercises
#
# 1. Rerun the snapshot run with `alpha=0.0`: the buffer still stores priorities, but what does
#    sampling do? *Hint:* $p_i^0 = 1$.
#
# <details><summary>Solution</summary>
#
#    With $\alpha = 0$ every stored priority $p_i^\alpha$ is 1, so the tree's mass is uniform and
#    stratified sampling draws one transition from each of 64 equal slices of the buffer: uniform
#    replay, with the PER machinery still running. This is the control of the committed
#    `alpha0` runs, which leave the early trap on every seed.
#
# </details>
#
# 2. Plot the fraction of the priority mass held by terminal transitions as training goes on.
#    *Hint:* a callback can compute `buffer.priorities()[buffer.terminated[:len(buffer)] == 1].sum() / buffer.priorities().sum()`.
#
# <details><summary>Solution</summary>
#
#    Record that ratio every 1,000 steps in a callback and plot it against the step, beside the
#    terminal fraction `buffer.terminated[:len(buffer)].mean()`. In the trapped runs the terminal share of
#    the mass is two to three times their share of the transitions (10–18% against 4–7% on seed 0):
#    the critic is shown falls far more often than they happen.
#
# </details>
#
# 3. Set `beta_schedule="constant:1"`: which transitions get the smallest weights, and why?
#
# <details><summary>Solution</summary>
#
#    $w_i = (\min_k p_k^\alpha / p_i^\alpha)^\beta$: with $\beta = 1$ the transitions with the largest
#    priorities — the largest TD errors, often terminal ones — get the smallest weights, exactly
#    undoing how much more often they are drawn, so the expected loss is the uniform one again.
#
# </details>
