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
import torch
from IPython.display import Markdown, display

from ddpg_lib import PrioritizedReplayBuffer, TrainConfig, train
from ddpg_lib.bootstrap import task_env
from ddpg_lib.envs import pole_lean
from ddpg_lib.experiments import EXPERIMENTS, group_runs, load_runs, markdown_table, table_rows
from ddpg_lib.paths import find_results_dir
from ddpg_lib.plotting import plot_seeds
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
# The numbers themselves are computed in one compiled loop, the *priority kernel*, which also checks
# every index and TD error on the way (the floor is LAP's, lesson 6; PER's is 0):

# %%
from ddpg_lib.replay import _priority_kernel

print(inspect.getsource(_priority_kernel.py_func))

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
# ## DDPG, DDPG + PER and the α = 0 control, live
#
# Three runs on the same seed and budget as lesson 2's DDPG run (30,000 steps, the first 10,000 random):
# DDPG, DDPG + PER, and the **α = 0 control** — the same prioritised buffer with $\alpha = 0$, so every
# stored priority is $p^0 = 1$ and sampling is uniform (stratified): everything of PER but the
# prioritisation. A callback measures, every 500 steps after the warm-up, what the logs do not:
# $|\mu(s)|$ on the 1,000 newest states (1 means the actor's tanh is saturated at a bound) and the share
# of the priority mass held by terminal transitions (the pole fell). About 2–3 minutes per run.

# %%
budget = quick_run(total_steps=30_000, eval_every=2_000, eval_episodes=10, warmup_steps=10_000)
total, warmup = budget["total_steps"], budget["warmup_steps"]
every = 500 if not quick_mode() else 100
snapshot_steps = [warmup + every, (warmup + total) // 2 // every * every, total]


def make_probe(record, snapshots=None):
    """A training callback that fills ``record`` (and ``snapshots`` of the buffer, if given)."""
    def probe(step, agent, buffer):
        if step < warmup or step % every:
            return
        n = len(buffer)
        recent = torch.as_tensor(buffer.obs[max(0, n - 1_000):n])
        with torch.no_grad():
            record["abs_mu"].append(agent.actor(recent).abs().mean().item())
        record["step"].append(step)
        if isinstance(buffer, PrioritizedReplayBuffer):
            p, terminal = buffer.priorities(), buffer.terminated[:n] == 1.0
            record["terminal_share"].append(p[terminal].sum() / p.sum())
            record["terminal_fraction"].append(terminal.mean())
            if snapshots is not None and step in snapshot_steps:
                snapshots[step] = dict(priority=p.copy(), terminated=buffer.terminated[:n].copy(),
                                       obs=buffer.obs[:n].copy())
    return probe


variants = {"DDPG": dict(algo="ddpg"), "DDPG + PER": dict(algo="ddpg_per"),
            "PER, α = 0": dict(algo="ddpg_per", alpha=0.0)}
live, probes, snapshots = {}, {}, {}
for label, fields in variants.items():
    probes[label] = {"step": [], "abs_mu": [], "terminal_share": [], "terminal_fraction": []}
    callback = make_probe(probes[label], snapshots if label == "DDPG + PER" else None)
    live[label] = train(TrainConfig(env_id=PENDULUM, seed=0, **fields, **budget), callback=callback)
    print(f"{label:12s} best {live[label].best:7.1f}   final {live[label].final:7.1f}")

# %%
fig, axes = plt.subplots(1, 5, figsize=(19, 3.3))
for colour, (label, run) in zip(("C0", "C1", "C2"), live.items()):
    axes[0].plot(run.eval_steps, run.eval_means, marker="o", ms=3, color=colour, label=label)
    axes[1].plot(run.log["step"], run.log["episode_length_mean"], color=colour, label=label)
    axes[2].plot(run.log["step"], run.log["mean_q"], color=colour, label=label)
    axes[3].plot(probes[label]["step"], probes[label]["abs_mu"], color=colour, label=label)
    if probes[label]["terminal_share"]:
        axes[4].plot(probes[label]["step"], probes[label]["terminal_share"], color=colour, label=f"{label}: mass")
        axes[4].plot(probes[label]["step"], probes[label]["terminal_fraction"], ls=":", color=colour,
                     label=f"{label}: count")
titles = ["evaluation return", "training episode length", "mean Q(s, a) of the batches", "|μ(s)|, newest states",
          "terminal transitions' share"]
for ax, title in zip(axes, titles):
    ax.set(title=title, xlabel="environment steps")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
axes[1].set_yscale("log")
fig.tight_layout()

# %% [markdown]
# What these runs did (written from their logs and probes):

# %%
def trapped_share(label):
    """Fraction of the probed steps at which the actor was saturated (|mu| > 0.95 on the newest states)."""
    return np.mean(np.array(probes[label]["abs_mu"]) > 0.95) if probes[label]["abs_mu"] else float("nan")


lines = [f"- **{label}**: best evaluation {run.best:.0f}, final {run.final:.0f}; training episodes "
         f"{np.nanmin(run.log['episode_length_mean'][warmup // 1000:]):.0f}–"
         f"{np.nanmax(run.log['episode_length_mean'][warmup // 1000:]):.0f} steps long after the warm-up; "
         f"actor saturated at {trapped_share(label):.0%} of the probes"
         + (f"; terminal transitions {np.mean(probes[label]['terminal_fraction']):.1%} of the buffer, "
            f"{np.mean(probes[label]['terminal_share']):.1%} of the priority mass"
            if probes[label]["terminal_share"] else "") + "."
         for label, run in live.items()]
display(Markdown("\n".join(lines)))

# %% [markdown]
# **The trap.** Right after the warm-up the actor's output saturates at a bound ($|\mu(s)| \to 1$), the
# pole falls within about 9 steps, and the buffer fills with short episodes whose terminal transitions
# have no bootstrap — their targets are the reward alone, which the critic fits worst. Prioritisation
# then hands these transitions a larger share of the replay than their share of the buffer, and the
# critic keeps fitting falls; a run that does not leave the saturated policy early stays there. Uniform
# replay (DDPG) and the α = 0 control see the same buffer without that over-weighting. The README's "Why
# DDPG + PER fails on the pendulum here" has the checks that ruled out the other suspects, and lesson 6
# the reason prioritised squared errors behave this way.
#
# **Where the priority mass sits.** The stored priorities of the DDPG + PER run at three steps:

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
# **Which transitions carry the most?** The top 1% of priority against the whole buffer: how often they
# are terminal, and how far the pole leans ($|\sin\theta|$ of the pole angle, read from the observation
# by `pole_lean`).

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
# ## The committed runs: 100,000 steps, seeds 0–2
#
# Both algorithms from `python -m ddpg_lib reproduce table1` and the α = 0 control from
# `reproduce alpha0`, every seed with a star at its maximum. Set `RERUN = True` to run them again,
# about 7 minutes each.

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
if pendulum:
    plot_seeds({"InvertedPendulum, 100k steps": pendulum});
lines = []
for label, members in pendulum.items():
    left = [r for r in members if r.first_step_reaching(100) is not None]
    lines.append(f"- **{label}**: {len(left)} of {len(members)} seeds leave the trap (an evaluation above 100"
                 + (f", first at steps {', '.join(f'{r.first_step_reaching(100):,}' for r in left)}" if left else "")
                 + f"); {sum(r.best >= 1000 for r in members)} reach 1000; maxima "
                 + ", ".join(f"{r.best:.0f}" for r in members) + ".")
display(Markdown("\n".join(lines)))

# %%
display(Markdown(markdown_table([r for r in table_rows(EXPERIMENTS["table1"], groups) if r["environment"] == "InvertedPendulum"])))

# %% [markdown]
# ## Summary
#
# - PER replays transitions in proportion to $(|\delta| + \epsilon)^\alpha$; new ones enter at the
#   maximum priority; one compiled kernel computes and checks the stored values.
# - The top 1% of transitions hold several times their share of the priority mass, and terminal
#   transitions are over-represented among them.
# - Right after the warm-up the actor saturates in every run. DDPG leaves that trap and reaches 1000,
#   live and in the committed runs; DDPG + PER stays in it on most seeds. The α = 0 control — the
#   same code without the prioritisation — leaves it on every committed seed, at about the steps
#   where DDPG does (the generated lines above), though not within the live run's 30,000 steps.
#   So the prioritisation, not the buffer's machinery, keeps PER trapped. The report found 1000 for
#   both algorithms.
#
# ## Exercises
#
# 1. Between the α = 0 control and PER's α = 0.6 lies a whole range. Train DDPG + PER with
#    `alpha=0.3` on the same seed and budget: does it leave the trap? *Hint:* reuse `make_probe` and
#    compare `probes[...]["abs_mu"]`.
#
# <details><summary>Solution</summary>
#
#    `train(TrainConfig(env_id=PENDULUM, algo="ddpg_per", alpha=0.3, seed=0, **budget), callback=...)`.
#    A smaller α flattens the priorities ($p^{0.3}$ spans the square root of $p^{0.6}$'s range), so
#    terminal transitions get less extra replay; whether that is enough on one seed is exactly what
#    the run tells you — and one seed is an anecdote: try two more before concluding.
#
# </details>
#
# 2. From the last snapshot of the DDPG + PER run, compute the share of the priority mass held by
#    terminal transitions and their share of the transitions. The cell below checks your numbers.
#    *Hint:* `snap["priority"]` and `snap["terminated"] == 1.0`.
#
# <details><summary>Solution</summary>
#
# ```python
# terminal = snap["terminated"] == 1.0
# mass_share, count_share = snap["priority"][terminal].sum() / snap["priority"].sum(), terminal.mean()
# ```
# The first exceeds the second: prioritisation replays the falls more often than they happened.
#
# </details>

# %%
mass_share = count_share = None  # your two numbers
if mass_share is None:
    print("Exercise 2: fill in `mass_share` and `count_share`, then rerun this cell.")
else:
    assert np.isclose(mass_share, probes["DDPG + PER"]["terminal_share"][-1]), "share of the priority mass"
    assert np.isclose(count_share, probes["DDPG + PER"]["terminal_fraction"][-1]), "share of the transitions"
    print(f"Correct: terminal transitions are {count_share:.1%} of the buffer and hold {mass_share:.1%} of the mass.")

# %% [markdown]
# 3. Set `beta_schedule="constant:1"`: which transitions get the smallest weights, and why?
#
# <details><summary>Solution</summary>
#
#    $w_i = (\min_k p_k^\alpha / p_i^\alpha)^\beta$: with $\beta = 1$ the transitions with the largest
#    priorities — the largest TD errors, often terminal ones — get the smallest weights, exactly
#    undoing how much more often they are drawn, so the expected loss is the uniform one again.
#
# </details>
