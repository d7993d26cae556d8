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
# - read the committed runs of all four schedules, on three seeds instead of the report's one;
# - judge what the evidence says about annealing β in a 100k-step budget.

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
import numpy as np
from IPython.display import Markdown, display

from ddpg_lib.experiments import EXPERIMENTS, group_runs, load_runs, markdown_table, table_rows
from ddpg_lib.paths import find_results_dir
from ddpg_lib.plotting import plot_seeds
from ddpg_lib.replay import sampling_probabilities
from ddpg_lib.widgets import SliderPlot, schedule_widget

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
# estimate by one constant (the step size) and changes neither the bias's sign nor the relative spread.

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
table = {}
print(f"true mean {td_now.mean():.3f}")
print(f"{'':22s}{'fresh priorities':>22s}{'stale (drift std 2)':>24s}")
print(f"{'':22s}{'bias':>11s}{'std':>11s}{'bias':>12s}{'std':>12s}")
for alpha, beta in settings:
    for staleness in (0.0, 2.0):
        est = prioritised_means(alpha, beta, staleness)
        table[alpha, beta, staleness] = (est.mean() - td_now.mean(), est.std())
    (b0, s0), (b2, s2) = table[alpha, beta, 0.0], table[alpha, beta, 2.0]
    print(f"α = {alpha:.1f}, β = {beta:.1f}{b0:+15.3f}{s0:11.3f}{b2:+12.3f}{s2:12.3f}")

uniform_std = {st: table[0.0, 0.0, st][1] for st in (0.0, 2.0)}
assert table[0.6, 0.0, 0.0][0] > 3 * table[0.6, 0.0, 0.0][1] / np.sqrt(4_000)  # beta = 0: biased upwards
assert all(abs(table[0.6, 1.0, st][0]) < 0.02 for st in (0.0, 2.0))  # beta = 1: no bias left
assert table[0.6, 1.0, 0.0][1] < uniform_std[0.0] and table[1.0, 1.0, 2.0][1] > uniform_std[2.0]
assert table[1.0, 1.0, 2.0][1] > table[0.6, 1.0, 2.0][1] > table[0.6, 1.0, 0.0][1]  # more alpha, more drift: more spread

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
    est = prioritised_means(alpha, beta, staleness, repeats=2_000)
    ax = fig.subplots()
    ax.hist(est, bins=60, color="tab:purple", alpha=0.8)
    ax.axvline(td_now.mean(), color="black", lw=2, label=f"true mean {td_now.mean():.2f}")
    ax.axvline(est.mean(), color="tab:red", ls="--", label=f"mean estimate {est.mean():.2f} (std {est.std():.2f})")
    ax.set(xlabel="estimate of the mean TD error from one minibatch of 64", ylabel="minibatches",
           xlim=(-1.5, 2.5), title=f"α = {alpha:.2f}, β = {beta:.2f}, staleness {staleness:.1f}")
    ax.legend(fontsize=8)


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
# seeds 0–2; the constant-0 runs are shared with Table 1). Set `RERUN = True` to run them again
# (12 runs, about 7 minutes each, spread over your cores).

# %%
RERUN = False
if RERUN:
    from ddpg_lib.experiments import reproduce
    reproduce("figure1")
experiment = EXPERIMENTS["figure1"]
groups = group_runs(experiment, load_runs(find_results_dir()))
curves = {f"β {c.beta_schedule}": members for c, members in groups if members}
for label, members in curves.items():
    print(f"{label:22s}", [(r.seed, round(r.best), r.first_step_reaching(1000)) for r in members])
if curves:
    plot_seeds({"InvertedPendulum, DDPG + PER (each seed, ★ its maximum)": curves});

# %%
display(Markdown(markdown_table(table_rows(experiment, groups))))

# %% [markdown]
# ## What the evidence says
#
# Read the table with two cautions. First, with DDPG's large swings between neighbouring
# evaluations, a difference of a few hundred in the max is within seed noise — look at the bootstrap
# intervals. Second, the report's conclusion rested on one seed per schedule.
#
# The next cell writes what the committed runs show, from the run files:
#
# %%
best = {label: [r.best for r in members] for label, members in curves.items()}
final_lengths = {label: [r.log["episode_length_mean"][-1] for r in members] for label, members in curves.items()}
if best:
    escaped = {label: sum(b >= 1000 for b in values) for label, values in best.items()}
    lines = [f"- **{label}**: maxima {', '.join(f'{b:.0f}' for b in values)} over seeds 0–{len(values) - 1}; "
             f"{escaped[label]} of {len(values)} reach 1000; last training episodes {np.mean(final_lengths[label]):.0f} "
             "steps long on average." for label, values in best.items()]
    all_fail = all(k == 0 for k in escaped.values())
    lines.append("\nEvery schedule fails on every seed, so these runs cannot rank the schedules: DDPG + PER itself "
                 "fails on this task here, whatever β does (lesson 3 and the README trace it to the prioritisation, "
                 "which keeps an early saturated policy stuck). The report's \"β = 0 succeeded while annealing "
                 "failed\" is not reproduced either way: its success case fails here too." if all_fail else
                 "\nSome schedule reaches 1000 on some seed: compare the counts above before ranking them.")
    display(Markdown("\n".join(lines)))

# %% [markdown]
# On the argument itself: annealing matters "near convergence", and in 100,000 steps DDPG is never
# near convergence on these tasks, so the report's proposal to keep β small (0 → 0.1) is reasonable
# on its face. With β ≤ 0.1 the weights stay close to one (drag the β slider of lesson 1 to 0.1), so
# such a schedule behaves almost like β = 0 — and its runs do (on seed 0 nearly identically).
#
# ## Summary
#
# - β only rescales the critic's loss per sample; β = 0 leaves prioritised sampling uncorrected.
# - A schedule is a claim about when unbiasedness matters; in a short budget that moment never comes.
#
# ## Exercises
#
# 1. Run `python -m ddpg_lib reproduce figure1 --seeds 3-5`. Do any schedule's runs leave the
#    early trap (an evaluation mean above 100) on the new seeds?
#
# <details><summary>Solution</summary>
#
#    The question is whether the committed seeds were unlucky. Count, per schedule, the seeds
#    whose best evaluation exceeds 100; with every schedule failing on seeds 0–2, a schedule that
#    escapes on several new seeds would be the first evidence that β matters here. The run files
#    tell: `run.first_step_reaching(100)` per run.
#
# </details>
#
# 2. With `beta_schedule="constant:1"`, how small do the weights of the most-replayed transitions
#    get after 50,000 steps? *Hint:* a callback sees the buffer, as in lesson 3.
#
# <details><summary>Solution</summary>
#
#    In a callback at step 50,000, take `p = buffer.priorities()` and compute
#    `w = (p.min() / p) ** 1.0`; look at `np.quantile(w, [0.001, 0.01, 0.5])`. The highest-priority
#    transitions get the smallest weights, their ratio to the smallest priority: their gradient is
#    scaled down exactly as much as their sampling is scaled up.
#
# </details>
#
# 3. Why does a schedule of β between 0 and 0.1 behave almost like β = 0? Compute the weights'
#    range for β = 0.1 from lesson 1's formula.
#
# <details><summary>Solution</summary>
#
#    $w_i = (\min_k p_k / p_i)^\beta$ lies in $[(\min p / \max p)^\beta, 1]$. Even if priorities
#    span six orders of magnitude, $(10^{-6})^{0.1} \approx 0.25$: the weights stay within a factor of
#    four of each other, most of them near 1, so the critic's loss is barely reweighted.
#
# </details>
#
# 4. Compute the expected estimate at α = 0.6, β = 0 with fresh priorities exactly, without sampling,
#    and compare it with the table's bias. *Hint:* $\mathbb{E}[\hat m] = \sum_i P(i)\,\delta_i$.
#
# <details><summary>Solution</summary>
#
# ```python
# expected_at_beta0 = (sampling_probabilities(td_now, 0.6) * td_now).sum()
# ```
# About 0.54 against a true mean of 0.11: the 2% of transitions with errors near 8 carry about
# 8% of the sampling probability.
#
# </details>

# %%
expected_at_beta0 = None  # your answer: E[m-hat] at alpha = 0.6, beta = 0, fresh priorities
if expected_at_beta0 is None:
    print("Exercise 4: fill in `expected_at_beta0`, then rerun this cell.")
else:
    sampled = td_now.mean() + table[0.6, 0.0, 0.0][0]
    assert np.isclose(expected_at_beta0, (sampling_probabilities(td_now, 0.6) * td_now).sum()), "sum P(i) delta_i"
    assert abs(expected_at_beta0 - sampled) < 0.03, "the sampled mean should agree to sampling noise"
    print(f"Correct: {expected_at_beta0:.3f} exactly; the 4,000 sampled batches gave {sampled:.3f}.")
