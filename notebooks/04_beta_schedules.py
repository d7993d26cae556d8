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
from IPython.display import Markdown, display

from ddpg_lib.experiments import EXPERIMENTS, group_runs, load_runs, markdown_table, table_rows
from ddpg_lib.paths import find_results_dir
from ddpg_lib.plotting import plot_groups
from ddpg_lib.widgets import schedule_widget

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
    plot_groups({"InvertedPendulum, DDPG + PER": curves});

# %%
display(Markdown(markdown_table(table_rows(experiment, groups))))

# %% [markdown]
# ## What the evidence says
#
# Read the table with two cautions. First, with DDPG's large swings between neighbouring
# evaluations, a difference of a few hundred in the max is within seed noise — look at the bootstrap
# intervals. Second, the report's conclusion rested on one seed per schedule.
#
# In the committed runs (three seeds per schedule, where the report ran one), *every* schedule
# failed on *every* seed: the annealed runs peaked at 32–131 and ended in a policy that loses the
# pole within ~9 steps, and β = 0 did little better (maxima 32, 36 and 583). So the runs cannot
# tell the schedules apart — DDPG + PER itself fails on this task here, whatever β does (lesson 3
# and the README trace it to the prioritisation, which keeps an early saturated policy stuck).
# The report's "β = 0 succeeded while annealing failed" is therefore not reproduced either way:
# its success case fails here too.
#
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
