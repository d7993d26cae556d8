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
# **Goal.** Lessons 3–5 found that proportional PER does not help DDPG here: on the pendulum it
# traps the agent, on Hopper it gains nothing. Fujimoto, Meger & Precup (NeurIPS 2020, "An
# Equivalence between Loss Functions and Non-Uniform Sampling in Experience Replay") explain one
# reason: prioritised sampling *changes the loss* that the critic minimises. They propose **LAP**
# (loss-adjusted prioritised replay) and **PAL** (its uniform-sampling twin) as a remedy; whether the
# remedy works for DDPG on these two tasks is the question this lesson answers from runs. You will
#
# - derive the equivalence between non-uniform sampling and a reweighted loss in three lines;
# - see on a fixed set of TD errors what each scheme's expected gradient aims at;
# - check numerically that LAP and PAL have the same expected gradient;
# - run DDPG + LAP and DDPG + PAL live, and read the committed runs on both tasks beside DDPG and
#   DDPG + PER: where they do worse than DDPG, and where better.

# %% [markdown]
# **Setup** (the same cell in every lesson). Locally, `pip install -r requirements.txt` from the
# repository root is all you need. In Colab this cell clones the repository and installs the library
# (seconds; Colab's own torch, numpy, matplotlib and ipywidgets stay as they are). A lesson that
# needs a simulator installs it when it first asks for its task: PyBullet, the report's, where it has
# a wheel (Python ≤ 3.11, e.g. a local Jupyter), otherwise MuJoCo's version of the task. **Colab runs
# Python 3.13, where PyBullet has no wheel: there a lesson trains on MuJoCo (`InvertedPendulum-v5`,
# `Hopper-v5`) and shows the committed MuJoCo runs**; with PyBullet, the PyBullet runs. Each lesson
# prints which it shows, and the README's cross-simulator table puts the two side by side.
# (`task_env(..., build_pybullet=True)` builds PyBullet from source instead, which takes several minutes.)

# %%
import os
import subprocess
import sys

REPO = "ddpg-per/ddpg-per"  # GitHub owner/name; for a fork: python -m ddpg_lib.lessons.notebook_setup set-repo OWNER/NAME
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

import numpy as np
import torch
from IPython.display import Markdown, display

from ddpg_lib import LossAdjustedReplayBuffer, TrainConfig, train
from ddpg_lib.core.losses import huber_loss, pal_loss
from ddpg_lib.core.replay import PriorityRule, is_weights, lap_priorities, sampling_probabilities
from ddpg_lib.experiments import load_runs
from ddpg_lib.experiments.plotting import plot_seeds
from ddpg_lib.experiments.quick import quick_run, reduce_in_quick
from ddpg_lib.lessons import lap as lesson
from ddpg_lib.lessons.committed import committed_experiment
from ddpg_lib.lessons.notebook_setup import task_env
from ddpg_lib.lessons.paths import find_results_dir
from ddpg_lib.run.tasks import simulator_of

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
# LAP's buffer is PER's with another `PriorityRule`: the same kernel stores `max(|δ| + ε, min_priority) ** α`,
# with LAP's $\epsilon = 0$ and floor $\kappa = 1$ (PER's floor is 0), and no importance weights:

# %%
print(inspect.getsource(PriorityRule.lap))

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
lesson.plot_expected_gradients(SCHEMES, expected_gradient, np.linspace(-2.0, 1.0, 61), targets.mean());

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

lesson.plot_sampled_gradients(td, exact, estimates, draws)
for name, est in estimates.items():
    print(f"{name}: relative error {np.linalg.norm(est - exact) / np.linalg.norm(exact):.3f}")

# %% [markdown]
# ## A live run: LAP and PAL on the pendulum
#
# The same seed and budget as lesson 3's DDPG + PER run (`budget` below: a random warm-up, then
# learning), with LAP and then PAL; each run's summary prints its wall time. The log records the
# episode length that lesson 3 used to diagnose the trap: an agent stuck in it has episodes of a few
# steps, the pole falling at once.

# %%
budget = quick_run(total_steps=30_000, eval_every=2_000, eval_episodes=10, warmup_steps=10_000)
live = {}
for algo in ("ddpg_lap", "ddpg_pal"):
    live[algo] = train(TrainConfig(env_id=PENDULUM, algo=algo, seed=0, **budget))
    print(live[algo].summary())

# %%
lesson.plot_live_runs(live);

# %% [markdown]
# **What the live runs show.** A short run says little by itself; the committed full-length runs of the
# same settings and seed say what comes after it. The next cell names the committed runs it reads (this
# simulator's, the one the live runs used), then says for each live run whether it left the trap, and
# what the committed run of its seed did next:

# %%
runs = load_runs(find_results_dir())
experiment = committed_experiment("lap", PENDULUM, runs)
display(Markdown(lesson.live_reading(live, experiment, runs)))

# %% [markdown]
# A live run that stays trapped does not show that LAP or PAL fails, and one that gets out would not
# show that it works: it is one seed, and the beginning of a longer run. The committed runs below have
# three seeds at the full length.

# %% [markdown]
# ## The committed comparison on both tasks
#
# From `python -m ddpg_lib reproduce lap` (`--simulator mujoco` for MuJoCo's twin): DDPG + LAP and
# DDPG + PAL, seeds 0–2, the full protocol (every setting as in Table 1), beside Table 1's DDPG and
# DDPG + PER runs, which the grid shares. Each thin curve is one seed, its star that seed's maximum.
# Set `RERUN = True` to run them again (the line printed above says how many runs the experiment has;
# lesson 5 prints how long one takes).
#
# The tables give each seed's *best* evaluation (the report's metric) and its *final* one (the policy
# the run ends with), and compare each algorithm with DDPG by two numbers, both introduced in lesson 5:
# **Welch's p** — the probability, if the algorithm and DDPG had the same mean, of a difference of
# means at least this large (Welch's t-test, unequal variances; small p: a real difference) — and
# **P(> DDPG)**, the chance that a random run of the algorithm beats a random DDPG run (0.5: no
# tendency; 1.0: every run beats every DDPG run).

# %%
RERUN = False
if RERUN:
    from ddpg_lib.experiments import reproduce

    reproduce("lap", simulator=simulator_of(PENDULUM))
    runs = load_runs(find_results_dir())
plot_seeds(lesson.lap_panels(experiment, runs));
display(Markdown(lesson.seed_tables(experiment, runs)))

# %% [markdown]
# On Hopper a return near 1000 can mean standing still (lesson 5): the alive bonus pays about 1 per
# step. The best evaluation of each committed Hopper run of the grid (every seed with the
# measurements), classified from its recorded episode lengths and forward distances:

# %%
display(Markdown(lesson.behaviour_table(experiment, runs)))

# %% [markdown]
# ## What the runs say
#
# Said plainly, from the tables above (the next cell writes it from the runs, so it stays true when
# they change and on either simulator): on the pendulum, whether each algorithm does worse than DDPG
# at its best; on Hopper, its best and also the policy each run *ends* with.

# %%
display(Markdown(lesson.what_the_runs_say(experiment, runs)))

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
# - Whether that fixes DDPG on these tasks is an empirical question, and the answer can differ by
#   task and by metric: the cell above gives it from this simulator's committed runs — which
#   algorithms do worse than DDPG at their best, and which keep their policy to the end. A short live
#   run cannot answer it: it shows only the beginning of a committed run.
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
# 3. How much of its best does each algorithm keep on Hopper? For every committed Hopper run of the
#    grid (every seed), take its final evaluation over its best; give the median per algorithm.
#    *Hint:* `lesson.lap_cells(experiment, runs, experiment.envs[-1], seeds=None)` gives
#    `{label: runs}`, and `ddpg_lib.experiments.aggregate.scores(runs, "final")` an array of finals.
#
# <details><summary>Solution</summary>
#
# ```python
# from ddpg_lib.experiments.aggregate import scores
#
# every_seed = lesson.lap_cells(experiment, runs, experiment.envs[-1], seeds=None)
# kept = {label: float(np.median(scores(members, "final") / scores(members, "best")))
#         for label, members in every_seed.items()}
# ```
# The check prints the medians. On PyBullet's committed runs the median DDPG + LAP and DDPG + PAL run
# ends at its best, the median DDPG + PER run close to it, while the median DDPG run keeps well under
# half of it: LAP's effect on Hopper is on what a run ends with, not on its best score — though some
# LAP seeds collapse too, which is why the median and not the mean is asked for.
#
# </details>

# %%
kept = None  # {label: median over runs of final / best}
if kept is None:
    print("Exercise 3: fill in `kept`, then rerun this cell.")
else:
    from ddpg_lib.experiments.aggregate import scores as _scores

    for label, members in lesson.lap_cells(experiment, runs, experiment.envs[-1], seeds=None).items():
        assert np.isclose(kept[label], np.median(_scores(members, "final") / _scores(members, "best"))), label
    print("Correct: " + "; ".join(f"{label} {value:.2f}" for label, value in kept.items()))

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
#    test? (You can run it: the solution has the line.) *Hint:* with $\alpha = 0$ every priority is 1.
#
# <details><summary>Solution</summary>
#
# With $\alpha = 0$ sampling is uniform (stratified) and only the Huber loss remains: DDPG with a Huber
# critic loss. Set against DDPG + LAP it separates LAP's two halves, the loss and the prioritisation,
# as lesson 3's $\alpha = 0$ control separated PER's prioritisation from its machinery:
# `train(TrainConfig(env_id=PENDULUM, algo="ddpg_lap", lap_alpha=0.0, seed=0, **budget))`.
#
# </details>
