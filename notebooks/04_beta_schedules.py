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
# # 4. The β schedule search
#
# [![Open in Colab](https://colab.research.google.com/assets/colab-badge.svg)](https://colab.research.google.com/github/ddpg-per/ddpg-per/blob/main/notebooks/04_beta_schedules.ipynb)
#
# **Goal.** The importance-sampling exponent β decides how much of prioritised replay's bias the
# weights undo. Schaul et al. anneal it towards 1 over training, arguing that unbiased updates matter
# most near convergence. The report's Figure 1 tried three schedules on the pendulum — constant 0,
# linear 0 → 1 and linear 0.6 → 1 over the 100,000 steps — found that only β = 0 worked, and
# proposed, without running it, linear 0 → 0.1 for short runs. You will
#
# - see, on a problem small enough to run in seconds, what β does: the bias of prioritised samples at
#   β = 0, its removal at β = 1, and the variance paid for it, with α and β sliders;
# - draw schedules over a run's length with a widget;
# - read the committed runs of all four schedules seed by seed, three seeds instead of the report's one,
#   and see which maxima are the untrained actor's;
# - judge what the evidence says about annealing β in a 100k-step budget.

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
import numpy as np
from IPython.display import Markdown, display

from ddpg_lib.core.replay import is_weights, sampling_probabilities
from ddpg_lib.experiments import group_runs, load_runs
from ddpg_lib.experiments.plotting import plot_seeds
from ddpg_lib.lessons.beta import estimate_histogram, estimates_table, leaves_trap, run_times, seeds_table
from ddpg_lib.lessons.committed import cell_runs, committed_experiment
from ddpg_lib.lessons.notebook_setup import task_env
from ddpg_lib.lessons.paths import find_results_dir
from ddpg_lib.lessons.widgets import SliderPlot, schedule_widget

# %% [markdown]
# ## Where β matters: a mean from prioritised samples
#
# A critic's gradient is an average over the buffer, estimated from a minibatch. Take the simplest
# average, the mean TD error of 1,000 transitions — most errors near 0, a few near 8 (the transitions
# the critic fits worst). PER samples 64 of them with $P(i) \propto (|\delta_i| + \epsilon)^\alpha$ and
# weights each by $w = (N P(i))^{-\beta}$:
#
# $$\hat m = \frac{1}{B}\sum_{b=1}^{B} w_b\, \delta_{i_b}, \qquad
#   \mathbb{E}[\hat m] = \sum_i P(i)\,(N P(i))^{-\beta}\,\delta_i .$$
#
# At $\beta = 1$ this is $\frac1N\sum_i \delta_i$, the true mean: unbiased. At $\beta = 0$ it is
# $\sum_i P(i)\,\delta_i$, pulled towards the large errors. One more thing decides the *spread*: a
# buffer's priorities are the TD errors from when each transition was last replayed, and the critic has
# moved since. `staleness` below is how far the stored errors have drifted from today's (the standard
# deviation of the difference). PER divides its weights by their maximum as well, which rescales every
# estimate by one constant (with plain gradient descent, the step size) and changes neither the bias's sign
# nor the relative spread.

# %%
rng = np.random.default_rng(0)
td_now = np.concatenate([rng.normal(0.0, 1.0, 980), rng.normal(8.0, 2.0, 20)])  # today's TD errors
drift = rng.standard_normal(td_now.size)  # how each error has changed since its priority was stored


def prioritised_means(alpha, beta, staleness, repeats=4_000, batch=64):
    """`repeats` estimates of the mean of `td_now`, each from one minibatch sampled with the stored
    priorities and weighted with exponent beta."""
    stored = td_now + staleness * drift
    prob = sampling_probabilities(stored, alpha)
    idx = rng.choice(td_now.size, size=(repeats, batch), p=prob)
    return ((td_now.size * prob[idx]) ** -beta * td_now[idx]).mean(axis=1)


settings = [(0.0, 0.0), (0.6, 0.0), (0.6, 0.5), (0.6, 1.0), (1.0, 1.0)]
STALE = 2.0  # the drift's standard deviation in the stale columns
estimates = {(alpha, beta, st): prioritised_means(alpha, beta, st) for alpha, beta in settings for st in (0.0, STALE)}
bias = {key: est.mean() - td_now.mean() for key, est in estimates.items()}
spread = {key: est.std() for key, est in estimates.items()}
print(f"true mean {td_now.mean():.3f}; each row: 4,000 minibatches of 64")
display(Markdown(estimates_table(bias, spread, stale=STALE)))

assert bias[0.6, 0.0, 0.0] > 3 * spread[0.6, 0.0, 0.0] / np.sqrt(4_000)  # beta = 0: biased upwards
assert all(abs(bias[0.6, 1.0, st]) < 0.02 for st in (0.0, STALE))  # beta = 1: no bias left
assert spread[0.6, 1.0, 0.0] < spread[0.0, 0.0, 0.0] and spread[1.0, 1.0, STALE] > spread[0.0, 0.0, STALE]
assert spread[1.0, 1.0, STALE] > spread[0.6, 1.0, STALE] > spread[0.6, 1.0, 0.0]  # more alpha, more drift: more spread

# %% [markdown]
# What the table shows (the asserts in the cell check each statement):
#
# - **β = 0 is biased**: prioritised samples overstate the mean several times over, and no amount of
#   data fixes it — every minibatch carries the same bias.
# - **β = 1 removes the bias**, with fresh or stale priorities alike.
# - **The variance depends on the priorities.** With fresh priorities, sampling in proportion to
#   $|\delta|$ is close to the ideal importance distribution for this average, and β = 1 has *less*
#   spread than uniform sampling. With stale priorities the weights correct for a distribution that
#   no longer matches the errors: the spread at β = 1 grows with the drift and with α, and at α = 1
#   it exceeds uniform sampling's — the variance paid for the correction. Intermediate β trades bias
#   for spread.
#
# Move the sliders (the histogram is 2,000 minibatches; in a static viewer you see α = 0.6, β = 0,
# staleness 2):

# %%
def draw_estimates(fig, alpha, beta, staleness):
    estimate_histogram(fig.subplots(), prioritised_means(alpha, beta, staleness, repeats=2_000), td_now.mean(),
                       title=f"α = {alpha:.2f}, β = {beta:.2f}, staleness {staleness:.1f}")


SliderPlot(draw_estimates, {"alpha": (0.0, 1.0, 0.05, 0.6), "beta": (0.0, 1.0, 0.05, 0.0),
                            "staleness": (0.0, 4.0, 0.5, 2.0)}, figsize=(7.5, 3.4))

# %% [markdown]
# ## Schedules over one run
#
# A linear schedule is $\beta(t) = \beta_0 + (\beta_1 - \beta_0)\min(1, t / T)$ with $T$ the run's
# length. Drag the sliders to draw your own beside the report's:

# %%
schedule_widget(total_steps=100_000)

# %% [markdown]
# ## The four schedules on the pendulum
#
# From the committed runs of `python -m ddpg_lib reproduce figure1` (DDPG + PER, 100,000 steps,
# seeds 0–2; the constant-0 runs are shared with Table 1). Set `RERUN = True` to run them again, spread
# over your cores; the cell prints how long the committed runs took. This cell is the only one that
# decides which runs the lesson reads.

# %%
RERUN = False
if RERUN:
    from ddpg_lib.experiments import reproduce
    reproduce("figure1")
runs = load_runs(find_results_dir())
PENDULUM = task_env("pendulum")  # the simulator this notebook runs decides whose committed runs it shows
figure1 = committed_experiment("figure1", PENDULUM, runs)  # the schedules
ablation = committed_experiment("ablation", PENDULUM, runs)  # the warm-up ablation (exercise 1)
schedules = {c.beta_schedule: members for c, members in group_runs(figure1, runs) if members}
warmup_steps = figure1.configs(seeds=[0])[0].warmup_steps
print(run_times([run for members in schedules.values() for run in members]))

# %% [markdown]
# Each seed's evaluation curve, its best evaluation starred; the grey band is the random warm-up, during
# which the actor has not been trained yet, and the dotted line the one a run crosses when it leaves the
# trap (defined below).

# %%
from ddpg_lib.lessons.beta import mark_warmup_and_trap, schedule_label

if schedules:
    curves = {f"β {schedule_label(spec)}": members for spec, members in schedules.items()}
    fig = plot_seeds({"InvertedPendulum, DDPG + PER (each seed, ★ its maximum)": curves})
    mark_warmup_and_trap(fig, warmup_steps)

# %% [markdown]
# **Two outcomes, one meaning each**, here and in the exercises. A run **leaves the trap** when one of its
# evaluations averages at least 100: a trapped run's pole falls within a few steps, and the untrained
# actor of the warm-up scores below that line (lesson 3 uses the same one). A run **reaches 1000**, the
# report's success, when one of its evaluations averages 1000, the most an episode can earn. The table
# gives each seed's best evaluation and the step where it came, marked *(warm-up)* where no gradient step
# had been taken yet.

# %%
display(Markdown(seeds_table(schedules, figure1.report_outcomes)))

# %% [markdown]
# ## What the evidence says
#
# Two cautions first. A run's best evaluation is the maximum of many noisy ones, so it flatters every run,
# and with DDPG's swings between neighbouring evaluations two runs' maxima can differ a lot by chance.
# And the report's conclusion rested on one seed per schedule. The next cell writes what the committed
# runs show, from the run files:

# %%
from ddpg_lib.lessons.beta import schedule_verdict

display(Markdown(schedule_verdict(schedules)))

# %% [markdown]
# On the argument itself: annealing matters "near convergence", and in 100,000 steps DDPG + PER is never
# near convergence here, so the report's proposal to keep β small (0 → 0.1) is reasonable on its face.
# With β ≤ 0.1 the weights differ little from one transition to the next — their ratios are
# $(p_j / p_i)^\beta$ — but they are not close to one: their common level $(p_{\min} / p_i)^\beta$ is set
# by the single smallest priority in the buffer (exercise 3). So such a schedule is almost β = 0, and the
# seed-by-seed comparison above shows what "almost" can do in a run that sits on the edge of the trap.
#
# ## Summary
#
# - β only rescales the critic's loss per sample; β = 0 leaves prioritised sampling uncorrected.
# - A schedule is a claim about when unbiasedness matters; in a short budget that moment never comes.
# - A run's maximum can come from the untrained actor: check when it came before reading it as learning.
#
# ## Exercises
#
# Each has a hint; click *Solution* to check yourself. The cells under exercises 1, 3 and 4 check your
# answer.
#
# 1. Does the random warm-up have a part in the trap? The committed `ablation` runs include DDPG + PER at
#    β = 0 with `warmup_steps=0` (learning from the first batch on), seeds 0–2; `python -m ddpg_lib
#    reproduce ablation` reruns them. How many of them leave the trap, by this lesson's definition?
#    *Hint:* `cell_runs(ablation, runs, "pendulum", "ddpg_per", warmup_steps=0)` gives the runs, and
#    `leaves_trap(run)` applies the definition.
#
# <details><summary>Solution</summary>
#
# ```python
# left_trap_without_warmup = sum(leaves_trap(run) for run in cell_runs(ablation, runs, "pendulum", "ddpg_per", warmup_steps=0))
# ```
#
#    The check prints their maxima beside the count of the β = 0 runs with the warm-up. More of them leave
#    the trap without the warm-up, and none of their maxima can be the untrained actor's. On three seeds
#    that is a hint, not a proof, that the switch from random actions to a freshly trained actor is part of
#    what traps PER here: a cause that no β schedule touches.
#
# </details>

# %%
left_trap_without_warmup = None  # your answer: how many of the warmup_steps=0 runs leave the trap
if left_trap_without_warmup is None:
    print("Exercise 1: fill in `left_trap_without_warmup`, then rerun this cell.")
else:
    no_warmup = cell_runs(ablation, runs, "pendulum", "ddpg_per", warmup_steps=0)
    with_warmup = schedules.get("constant:0", [])
    assert left_trap_without_warmup == sum(map(leaves_trap, no_warmup)), "count the runs with an evaluation of 100 or more"
    print(f"Correct: {left_trap_without_warmup} of {len(no_warmup)} leave the trap without the warm-up (maxima "
          f"{', '.join(f'{r.best:.0f}' for r in no_warmup)}), against {sum(map(leaves_trap, with_warmup))} of "
          f"{len(with_warmup)} with it.")

# %% [markdown]
# 2. At β = 1, show that $P(i)\,w_i$ is the same for every transition. What does that say about each
#    transition's expected share of the critic's loss, and which transitions get the smallest weights?
#    *Hint:* write $w_i$ with lesson 1's formula and multiply by $P(i)$.
#
# <details><summary>Solution</summary>
#
#    At β = 1, $w_i = (N P(i))^{-1} / \max_j (N P(j))^{-1} = P_{\min} / P(i)$, so $P(i)\,w_i = P_{\min}$
#    for every $i$. A transition sampled $N P(i)$ times as often as under uniform sampling has its loss
#    scaled down by exactly that factor: in expectation every transition weighs in as under uniform
#    sampling, times one constant, $N P_{\min}$. The most replayed transitions, the highest priorities, get
#    the smallest weights: their priority's ratio to the smallest one, inverted.
#
# </details>
#
# 3. Why does a schedule of β between 0 and 0.1 behave almost like β = 0, and in what way does it not?
#    Compute the IS weights at β = 0.1 of a buffer of 100,000 TD errors drawn from a standard normal,
#    with α = 0.6, and look at their spread and their level. *Hint:*
#    `is_weights(sampling_probabilities(td, 0.6), 0.1)`; the cell prints quantiles of your answer.
#
# <details><summary>Solution</summary>
#
# ```python
# weights_at_01 = is_weights(sampling_probabilities(td, 0.6), 0.1)
# ```
#
#    With $p = (|\delta| + \epsilon)^\alpha$, $w_i = (p_{\min} / p_i)^{0.1}$. The weights cluster near 0.5,
#    not near 1. Their *spread* is small: the bulk of the priorities lie within a factor of a few of each
#    other, and a factor of a few to the power 0.1 is close to 1, so transitions are barely reweighted
#    against each other; that is what makes the schedule almost β = 0. Their *level* is set by the single
#    smallest priority, far below the bulk (among 100,000 normal errors the smallest $|\delta|$ is about
#    $10^{-5}$), and it multiplies the whole TD loss by one constant. Adam divides each step by the running
#    size of its gradients, so that constant barely changes the step; what it changes is the balance with
#    the critic's L2 penalty on its weights, which then weighs about twice as much against the TD loss.
#
# </details>

# %%
td = np.random.default_rng(0).standard_normal(100_000)
weights_at_01 = None  # your answer: the IS weights at beta = 0.1 of the TD errors td, alpha = 0.6
if weights_at_01 is None:
    print("Exercise 3: fill in `weights_at_01`, then rerun this cell.")
else:
    assert np.allclose(weights_at_01, is_weights(sampling_probabilities(td, 0.6), 0.1)), "(N P(i))^-beta / max_j (N P(j))^-beta"
    low, median, high = np.quantile(weights_at_01, [0.01, 0.5, 0.99])
    print(f"Correct: 98% of the weights lie between {low:.2f} and {high:.2f}, half of them below {median:.2f}; "
          f"the largest is {weights_at_01.max():.0f}, the smallest priority's.")

# %% [markdown]
# 4. Compute the expected estimate at α = 0.6, β = 0 with fresh priorities exactly, without sampling,
#    and compare it with the table's bias. *Hint:* $\mathbb{E}[\hat m] = \sum_i P(i)\,\delta_i$.
#
# <details><summary>Solution</summary>
#
# ```python
# expected_at_beta0 = (sampling_probabilities(td_now, 0.6) * td_now).sum()
# ```
#    The check prints it beside the true mean and the sampled estimate, with the share of the sampling
#    probability that the 2% of transitions with errors near 8 carry: several times their share of the
#    buffer, which pulls the estimate well above the true mean.
#
# </details>

# %%
expected_at_beta0 = None  # your answer: E[m-hat] at alpha = 0.6, beta = 0, fresh priorities
if expected_at_beta0 is None:
    print("Exercise 4: fill in `expected_at_beta0`, then rerun this cell.")
else:
    sampled = td_now.mean() + bias[0.6, 0.0, 0.0]
    assert np.isclose(expected_at_beta0, (sampling_probabilities(td_now, 0.6) * td_now).sum()), "sum P(i) delta_i"
    assert abs(expected_at_beta0 - sampled) < 0.03, "the sampled mean should agree to sampling noise"
    share = sampling_probabilities(td_now, 0.6)[-20:].sum()  # the 20 errors near 8 come last in td_now
    print(f"Correct: {expected_at_beta0:.3f} exactly, against a true mean of {td_now.mean():.3f}; the 4,000 "
          f"sampled batches gave {sampled:.3f}. The 20 errors near 8 carry {share:.0%} of the probability.")
