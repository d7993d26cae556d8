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
# # 6. When prioritisation hurts actor-critic, and what fixes it
#
# [![Open in Colab](https://colab.research.google.com/assets/colab-badge.svg)](https://colab.research.google.com/github/ddpg-per/ddpg-per/blob/main/notebooks/06_lap_pal.ipynb)
#
# **Goal.** Lessons 3–5 found that proportional PER does not help DDPG here: on the pendulum it
# traps the agent, on Hopper it gains nothing. Fujimoto, Meger & Precup (NeurIPS 2020, "An
# Equivalence between Loss Functions and Non-Uniform Sampling in Experience Replay") explain one
# reason: prioritised sampling *changes the loss* that the critic minimises. They propose **LAP**
# (loss-adjusted prioritised replay) and **PAL** (its uniform-sampling twin). You will
#
# - derive the equivalence between non-uniform sampling and a reweighted loss in three lines;
# - see on a fixed set of TD errors what each scheme's expected gradient aims at;
# - check numerically that LAP and PAL have the same expected gradient;
# - run DDPG + LAP and DDPG + PAL live, and read the committed runs on both tasks beside DDPG and
#   DDPG + PER.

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

from ddpg_lib import LossAdjustedReplayBuffer, TrainConfig, train
from ddpg_lib.bootstrap import task_env
from ddpg_lib.experiments import (
    EXPERIMENTS,
    behaviour_rows,
    cell_label,
    group_runs,
    load_runs,
    markdown_table,
    table_rows,
)
from ddpg_lib.losses import huber_loss, pal_loss
from ddpg_lib.paths import find_results_dir
from ddpg_lib.plotting import plot_seeds
from ddpg_lib.quick import quick_run, reduce_in_quick
from ddpg_lib.replay import is_weights, lap_priorities, sampling_probabilities

PENDULUM = task_env("pendulum")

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
# constant. So PER with $P(i) \propto |\delta_i|^\alpha$ and the squared loss minimises, in expectation,
# $|\delta_i|^\alpha \delta_i^2 = |\delta_i|^{2+\alpha}$: a loss that grows faster than the square and
# chases the largest errors. The importance weights $w_i \propto (N P(i))^{-\beta}$ undo this at
# $\beta = 1$; the report ran $\beta = 0$.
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
# The buffer stores these priorities with the same kernel as PER's, `max(|δ| + ε, floor) ** α`,
# with LAP's $\epsilon = 0$ and floor 1 (PER's floor is 0):

# %%
print(inspect.getsource(LossAdjustedReplayBuffer.__init__))

# %% [markdown]
# ## What each scheme aims at: one Q value, fixed targets
#
# The smallest case that shows it: a single Q estimate $q$ and 1,000 fixed targets $y_i$ — 95% around 0
# and 5% around −8 (think of the terminal transitions of lesson 3, whose targets the critic fits worst).
# Each scheme's expected gradient in $q$ (priorities recomputed at the current $q$, as the buffer does
# after every update) vanishes at a different point; gradient descent goes there. Uniform MSE aims at
# the mean of the targets; the others move away from it.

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
ax.set(xlabel="estimate q", ylabel="expected gradient d/dq", title="Where each scheme's gradient vanishes")
ax.legend(fontsize=8)
ax.grid(alpha=0.3)
fig.tight_layout()

# %% [markdown]
# Read the curves:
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
# $P(i)\,\partial H/\partial\delta_i$ (the test suite checks this to five standard errors):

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

fig, ax = plt.subplots(figsize=(7.5, 3.4))
order = np.argsort(td)
ax.plot(td[order], exact[order], color="black", lw=2, label="exact: P(i) dH/dδ_i")
for name, est in estimates.items():
    ax.plot(td[order], est[order], ".", ms=4, alpha=0.7, label=f"{name}, mean of {draws} batches")
ax.set(xlabel="TD error δ_i", ylabel="expected gradient w.r.t. δ_i")
ax.legend(fontsize=8)
ax.grid(alpha=0.3)
fig.tight_layout()
for name, est in estimates.items():
    print(f"{name}: relative error {np.linalg.norm(est - exact) / np.linalg.norm(exact):.3f}")

# %% [markdown]
# ## A live run: LAP and PAL on the pendulum
#
# The same seed and budget as lesson 3's DDPG + PER run (30,000 steps, the last 20,000 learning), with
# LAP and then PAL. About 2 minutes each. The log records the episode length and mean Q that lesson 3
# used to diagnose the trap: an agent stuck in the trap has 9-step episodes.

# %%
budget = quick_run(total_steps=30_000, eval_every=2_000, eval_episodes=10, warmup_steps=10_000)
live = {}
for algo in ("ddpg_lap", "ddpg_pal"):
    live[algo] = train(TrainConfig(env_id=PENDULUM, algo=algo, seed=0, **budget))
    print(live[algo].summary())

# %%
fig, axes = plt.subplots(1, 2, figsize=(12, 3.4))
for algo, run in live.items():
    axes[0].plot(run.eval_steps, run.eval_means, marker="o", ms=3, label=algo)
    axes[1].plot(run.log["step"], run.log["episode_length_mean"], label=algo)
axes[0].set(xlabel="environment steps", ylabel="evaluation mean return")
axes[1].set(xlabel="environment steps", ylabel="training episode length", yscale="log")
for ax in axes:
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
fig.tight_layout()

# %% [markdown]
# ## The committed comparison on both tasks
#
# From `python -m ddpg_lib reproduce lap`: DDPG + LAP and DDPG + PAL, seeds 0–2, the full protocol
# (100,000 steps, every other setting as in Table 1), beside Table 1's DDPG and DDPG + PER runs,
# which the grid shares. Every cell is compared with DDPG: the difference of the maxima with its
# bootstrap interval, Welch's p and the probability that a run beats a DDPG run. Each thin curve is
# one seed, its star that seed's maximum (the table's "max" is the mean of the stars). Set
# `RERUN = True` to run them again (12 new runs, 5–10 minutes each, spread over your cores).

# %%
RERUN = False
if RERUN:
    from ddpg_lib.experiments import reproduce
    reproduce("lap")
experiment = EXPERIMENTS["lap"]
runs = load_runs(find_results_dir())
groups = group_runs(experiment, [r for r in runs if r.seed in (0, 1, 2)])
panels = {}
for config, members in groups:
    task, algo = cell_label(config, experiment)  # e.g. ("Hopper", "DDPG + LAP")
    panels.setdefault(task, {})[algo] = members
rows = table_rows(experiment, groups)
if rows:
    plot_seeds(panels);
display(Markdown(markdown_table(rows)))

# %% [markdown]
# On Hopper a return near 1000 can mean standing still (lesson 5): the alive bonus pays about 1 per
# step. The best evaluation of each Hopper run, classified from its recorded episode lengths and
# forward distances:

# %%
hopper = [row for row in behaviour_rows(runs) if row["task"] == "HopperBulletEnv-v0"
          and row["setting"] == "defaults" and row["seed"] in (0, 1, 2)]
display(Markdown(markdown_table([{k: row[k] for k in ("algo", "seed", "best", "behaviour", "length", "forward (m)")}
                                 for row in hopper])))

# %% [markdown]
# ## What the runs say
#
# The next cell writes its text from the table above, so it stays true when the runs change.

# %%
ALGOS = ("DDPG", "DDPG + PER", "DDPG + LAP", "DDPG + PAL")
lines = []
for task in ("InvertedPendulum", "Hopper"):
    found = {algo: next((r for r in rows if (r["task"], r["setting"]) == (task, algo)), None) for algo in ALGOS}
    if not all(found.values()):
        lines.append(f"- **{task}**: not every algorithm has runs yet.")
        continue
    maxima = "; ".join(f"{algo} {found[algo]['max']}" for algo in ALGOS)
    versus = "; ".join(f"{algo} {found[algo]['this − DDPG max, 95% CI']} (P = {found[algo]['P(this > DDPG)']})"
                       for algo in ALGOS[1:])
    solved = ", ".join(f"{algo} {sum(r.best >= 1000 for r in panels[task][algo])}/{len(panels[task][algo])}"
                       for algo in ALGOS)
    lines.append(f"- **{task}**, max (mean ± std over seeds): {maxima}. Against DDPG: {versus}. "
                 f"Seeds with a best evaluation of at least 1000: {solved}.")
kinds = {}
for row in hopper:
    kinds.setdefault(row["algo"], []).append(f"{row['behaviour']} (seed {row['seed']})")
if kinds:
    lines.append("- **Hopper**, what the best policies do: "
                 + "; ".join(f"{algo}: {', '.join(labels)}" for algo, labels in kinds.items()) + ".")
display(Markdown("\n".join(lines)))

# %% [markdown]
# ## Summary
#
# - Sampling transition $i$ with probability $P(i)$ is, in expectation, uniform sampling of the loss
#   $N P(i)\,\ell(\delta_i)$. PER with the squared loss and $\beta = 0$ therefore minimises a
#   $|\delta|^{2+\alpha}$ loss that is pulled towards the worst-fit transitions.
# - LAP (priorities $\max(|\delta|, 1)^{0.4}$, Huber loss, no weights) and PAL (uniform sampling, the
#   loss with LAP's expected gradient) aim at a point between the median and the mean of the targets,
#   not at the mean: robust, not unbiased.
# - LAP and PAL have the same expected gradient — checked exactly and by sampling here and in the tests.
# - Whether that fixes DDPG on these tasks is an empirical question; the cell above answers it from
#   the committed runs, and the README's "LAP and PAL" section discusses it.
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
# 3. Run DDPG + LAP on the pendulum with `lap_alpha=0.0`. What is left of LAP, and what does comparing
#    it with DDPG + LAP then test? *Hint:* with $\alpha = 0$ every priority is 1.
#
# <details><summary>Solution</summary>
#
# With $\alpha = 0$ sampling is uniform (stratified) and only the Huber loss remains: DDPG with a Huber
# critic loss. Set against DDPG + LAP it separates LAP's two halves, the loss and the prioritisation,
# as lesson 3's $\alpha = 0$ control separated PER's prioritisation from its machinery:
# `train(TrainConfig(env_id=PENDULUM, algo="ddpg_lap", lap_alpha=0.0, seed=0, **budget))`.
#
# </details>
#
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
