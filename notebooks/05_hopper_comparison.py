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
# # 5. Hopper: DDPG against DDPG + PER
#
# [![Open in Colab](https://colab.research.google.com/assets/colab-badge.svg)](https://colab.research.google.com/github/ddpg-per/ddpg-per/blob/main/notebooks/05_hopper_comparison.ipynb)
#
# **Goal.** The report's headline: on PyBullet's `HopperBulletEnv-v0`, DDPG + PER (β = 0) reached a
# maximum average evaluation return of 1062.4 ± 175.6 against DDPG's 826.9 ± 88.3 over 3 seeds. You will
#
# - rebuild Table 1 and Figure 2 from the committed runs of the simulator this notebook runs, seed by seed;
# - ask whether the gap is real over ten seeds, with the interquartile mean, stratified bootstrap
#   intervals, a performance profile, Welch's test and the probability of improvement;
# - look at two settings the report does not state — the `td3-repo` preset and no random warm-up — and
#   see what they do to the ranking;
# - learn what a Hopper return near 1000 means, and watch a standing policy beside a hopping one;
# - weigh what the evidence does and does not support.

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

from ddpg_lib.experiments import load_runs, markdown_table
from ddpg_lib.experiments.aggregate import iqm_rows, plot_performance_profiles, seed_rows
from ddpg_lib.experiments.plotting import plot_seeds
from ddpg_lib.experiments.quick import reduce_in_quick
from ddpg_lib.lessons import hopper as lesson
from ddpg_lib.lessons.committed import committed_experiment, committed_experiment_if_run
from ddpg_lib.lessons.notebook_setup import task_env
from ddpg_lib.lessons.paths import find_results_dir
from ddpg_lib.run.tasks import simulator_of

HOPPER_ENV = task_env("hopper")
results = find_results_dir()
runs = load_runs(results)

# %% [markdown]
# ## Table 1 and Figure 2, from the committed runs
#
# The runs come from `python -m ddpg_lib reproduce table1` (seeds 0–2, then `--seeds 3-9 --env-id
# <the Hopper id>`; add `--simulator mujoco` for MuJoCo's twin, `table1_mujoco`). The first line below
# says which simulator's runs this notebook shows — the one it runs — and where the other's are; the
# second, how long one of these runs took. Set `RERUN = True` to run them again on this machine.

# %%
table1 = committed_experiment("table1", HOPPER_ENV, runs)
RERUN = False
if RERUN:
    from ddpg_lib.experiments import reproduce

    reproduce("table1", seeds=range(10), simulator=simulator_of(HOPPER_ENV), env_id=HOPPER_ENV)
    runs = load_runs(results)
hopper = lesson.versus_cells(table1, runs, HOPPER_ENV)  # {"DDPG": runs, "DDPG + PER": runs}, every seed
print(lesson.run_time_line(hopper["DDPG"] + hopper["DDPG + PER"]))

# %% [markdown]
# **Seeds 0–2, as in the report.** Each seed's best evaluation — the maximum over its ~50 evaluations of
# the 10-episode mean return, the report's metric — and their mean. With three seeds we show the seeds
# themselves rather than an interval: a 95% bootstrap interval over three values is just their min–max
# (a resample made of three copies of the smallest value has probability 1/27, more than the 2.5% the
# interval leaves out at each end), so it would add nothing but a misleading name.

# %%
display(Markdown(lesson.report_table(table1, lesson.versus_cells(table1, runs, HOPPER_ENV, seeds=(0, 1, 2)))))

# %% [markdown]
# Figure 2 as each seed's curve (thin) with a star at its maximum, and the mean over seeds (bold). The
# report's figure drew the mean curve; its Table 1 is the mean of the stars. The two differ whenever the
# seeds peak at different times — the next cell computes both.

# %%
panels = lesson.figure2_panels(table1, runs, seeds=(0, 1, 2))
plot_seeds(panels, title="Figure 2, seeds 0-2: every seed, ★ at its maximum");
display(Markdown(lesson.max_of_mean_vs_mean_of_max(panels)))

# %% [markdown]
# ## Every seed: the interquartile mean, its interval, and a performance profile
#
# Three seeds cannot settle a gap of a few hundred when one algorithm's seeds differ among themselves by
# as much. Hopper's Table 1 cells were run on more seeds (ten where the grid is complete), and with
# that many the field's tools apply (Agarwal et al., NeurIPS 2021, "Deep RL at the edge of the
# statistical precipice"; `ddpg_lib.experiments.aggregate` implements them with numpy):
#
# - the **interquartile mean** (IQM): drop the lowest and the highest quarter of the runs, average the
#   middle half. Robust to one lucky or unlucky seed, less noisy than the median;
# - its **stratified bootstrap interval**: resample the runs with replacement (within each task — here
#   there is one), recompute the IQM, and take the 2.5% and 97.5% quantiles of 10,000 resamples;
# - the **performance profile**: for every return τ, the fraction of runs scoring above τ, with a
#   bootstrap band. One curve above the other everywhere is a stronger statement than any average.
#
# The table gives both the *best* evaluation (the report's, biased upward: it picks the luckiest of ~50
# noisy evaluations) and the *final* one (the policy the run ends with).

# %%
if lesson.enough_seeds(hopper):
    display(Markdown(markdown_table(iqm_rows(hopper))))
    plot_performance_profiles(hopper, title=f"{HOPPER_ENV}: performance profiles over every committed seed");
else:
    print(lesson.too_few_seeds_line(hopper))

# %% [markdown]
# Two more numbers compare the algorithms, here and in lesson 6:
#
# - **Welch's p**: Welch's t-test of the difference of the two means, without assuming equal variances.
#   It is the probability, *if the two algorithms had the same mean*, of a difference of sample means at
#   least this large in either direction; a small p (conventionally below 0.05) makes "no difference"
#   hard to believe. It leans on the means being roughly normal, which a handful of seeds cannot check.
# - **P(X > Y)**, the probability of improvement: take a random run of X and a random run of Y; how often
#   does X's score beat Y's (ties count half)? 0.5 means no tendency either way, 1.0 that every X run beats
#   every Y run. It needs no normality, and with few seeds it has only a few possible values.

# %%
display(Markdown(lesson.ten_seed_reading(hopper)))

# %% [markdown]
# ## Two settings where the ranking can turn
#
# The report does not state every detail of its code. Two that the repository has run on Hopper:
#
# - the **`td3-repo` preset** — the details of the TD3 authors' DDPG code, which the report likely
#   started from (lesson 2 and the README list them);
# - **no random warm-up**: the protocol's defaults begin with random actions before learning; the
#   report does not say whether it did.
#
# Three seeds each, so the seeds themselves, P(X > Y) and Welch's p. Each cell first says whose runs it
# shows; a grid not yet run on this simulator is left out rather than shown from the other one.

# %%
td3 = committed_experiment_if_run("td3repo", HOPPER_ENV, runs)
preset = None if td3 is None else lesson.versus_cells(td3, runs, HOPPER_ENV)
if preset is not None:
    display(Markdown(markdown_table(seed_rows(preset))))
    display(Markdown(lesson.three_seed_reading(preset, "Under the td3-repo preset")))

# %%
ablation = committed_experiment_if_run("ablation", HOPPER_ENV, runs)
no_warmup = None if ablation is None else lesson.versus_cells(ablation, runs, HOPPER_ENV, warmup_steps=0)
if no_warmup is not None:
    display(Markdown(markdown_table(seed_rows(no_warmup))))
    display(Markdown(lesson.three_seed_reading(no_warmup, "Without the random warm-up")))

# %% [markdown]
# A perfect split of three seeds against three is the strongest result three seeds can give, and
# chance alone produces it more often than you might think (the lines above give how often; exercise 3
# derives it).
#
# ## What a Hopper return near 1000 means
#
# Both simulators' Hoppers pay about 1 per step for not having fallen — PyBullet's *alive* bonus,
# MuJoCo's *survive* (healthy) reward — plus a reward for forward progress, minus costs for effort (and,
# in PyBullet, for joints at their limits). An episode lasts at most 1000 steps, so **standing still for
# a whole episode returns about 1000**. Every evaluation records each episode's length, the torso's
# forward distance and the reward split into its parts, and `ddpg_lib.experiments.gaits` classifies a policy
# from them:

# %%
display(Markdown(lesson.behaviour_summary(runs, HOPPER_ENV)))

# %% [markdown]
# ## Standing and hopping, side by side
#
# Two committed best actors of this simulator's Hopper runs: the standing one and the hopping one with
# the highest best evaluation (classified from their run files; a run file written before the
# measurements existed is classified by replaying its best evaluation with its actor, the same episodes,
# checked against the recorded returns). The table gives, for each, that best evaluation and ten fresh
# episodes; the animation, one episode from the same start, the camera following each torso.

# %%
shown = lesson.shown_policies(runs, results, HOPPER_ENV)
display(Markdown(markdown_table(lesson.measure_policies(shown, results, episodes=reduce_in_quick(10, 1)))))

# %%
animation = lesson.animate_policies(shown, results, HOPPER_ENV, max_steps=reduce_in_quick(1000, 40))
if animation is not None:
    display(animation)

# %% [markdown]
# ## What the evidence does and does not support
#
# Each point below is written by the next cell from the runs shown above, so it says what this
# simulator's runs found:

# %%
display(Markdown(lesson.evidence(hopper, preset, no_warmup, runs, HOPPER_ENV)))

# %% [markdown]
# ## Summary
#
# - Three seeds per algorithm decide little on Hopper: seeds of one algorithm differ by as much as the
#   report's gap. Show them as they are; a 95% bootstrap interval over three values is their min–max.
# - With ten seeds, the interquartile mean with a stratified bootstrap interval, a performance profile,
#   Welch's p and P(X > Y) say how far a gap is from chance — in the lines above, for this simulator.
# - The max over evaluations is optimistic; the final evaluation says what a run ends with.
# - Settings the report does not state (the `td3-repo` preset, the random warm-up) can turn the
#   ranking round: a result is a result *of a protocol*.
# - A Hopper return near 1000 can mean standing still: look at episode length and forward distance
#   before reading a return as hopping.
#
# ## Exercises
#
# Where code is the answer, the cell below the question checks it: replace the `None`, rerun the cell.
#
# 1. Do seeds 3–9 alone tell the algorithms apart? Compute P(DDPG + PER > DDPG) of the best
#    evaluations over seeds 3–9 only (where this simulator has them: the first line above counts the
#    runs). *Hint:* `[r for r in hopper["DDPG"] if r.seed >= 3]`, the scores
#    with `ddpg_lib.experiments.aggregate.scores`, and `ddpg_lib.experiments.stats.probability_of_improvement(a, b)` for P(b > a).
#
# <details><summary>Solution</summary>
#
# ```python
# from ddpg_lib.experiments.aggregate import scores
# from ddpg_lib.experiments.stats import probability_of_improvement
#
# late = {label: scores([r for r in members if r.seed >= 3]) for label, members in hopper.items()}
# p_late = probability_of_improvement(late["DDPG"], late["DDPG + PER"])
# ```
# The check prints the number. On PyBullet's committed runs it stays below one half, the direction of
# seeds 0–2 and of all ten: seven more seeds do not turn the comparison into the report's.
#
# </details>

# %%
p_late = None  # P(DDPG + PER > DDPG) over seeds 3-9
if p_late is None:
    print("Exercise 1: fill in `p_late`, then rerun this cell.")
else:
    from ddpg_lib.experiments.aggregate import scores as _scores
    from ddpg_lib.experiments.stats import probability_of_improvement as _pi

    _late = {label: _scores([r for r in members if r.seed >= 3]) for label, members in hopper.items()}
    assert np.isclose(p_late, _pi(_late["DDPG"], _late["DDPG + PER"])), "P(b > a) with a = DDPG, b = DDPG + PER"
    print(f"Correct: P(DDPG + PER > DDPG) over seeds 3-9 = {p_late:.2f} ({len(_late['DDPG'])} and "
          f"{len(_late['DDPG + PER'])} seeds)")

# %% [markdown]
# 2. Replace the max by the mean of each run's last five evaluations (`run.eval_means[-5:]`), and give
#    each algorithm's IQM of it with its interval. *Hint:* build `{label: array}` from `hopper.items()`,
#    then `ddpg_lib.experiments.aggregate.iqm_interval(values)` returns `(IQM, low, high)`.
#
# <details><summary>Solution</summary>
#
# ```python
# from ddpg_lib.experiments.aggregate import iqm_interval
#
# late_means = {label: np.array([r.eval_means[-5:].mean() for r in members]) for label, members in hopper.items()}
# late_iqm = {label: iqm_interval(values) for label, values in late_means.items()}
# ```
# The check prints them. On PyBullet's committed runs both lie far below the maxima' IQMs, and their
# intervals overlap: the late returns do not separate the algorithms either.
#
# </details>

# %%
late_iqm = None  # {label: (IQM, low, high)} of the mean of the last five evaluations
if late_iqm is None:
    print("Exercise 2: fill in `late_iqm`, then rerun this cell.")
else:
    from ddpg_lib.experiments.aggregate import iqm as _iqm

    for label, members in hopper.items():
        assert np.isclose(late_iqm[label][0], _iqm([r.eval_means[-5:].mean() for r in members])), label
        assert late_iqm[label][1] <= late_iqm[label][0] <= late_iqm[label][2], "(IQM, low, high)"
    print("Correct: " + "; ".join(f"{label} {v[0]:.0f} [{v[1]:.0f}, {v[2]:.0f}]" for label, v in late_iqm.items()))

# %% [markdown]
# 3. The `td3-repo` preset's seeds may split perfectly (P = 1.00 or 0.00). If the two algorithms were
#    alike, every ranking of the 3 + 3 seeds would be equally likely. What is the probability that the
#    three seeds of one given algorithm all rank above the other three? *Hint:* count the ways to choose
#    which three of the six ranks belong to that algorithm: `math.comb`.
#
# <details><summary>Solution</summary>
#
# Of the $\binom{6}{3} = 20$ equally likely choices of ranks, one puts that algorithm's three seeds on
# top: $1/20 = 0.05$; either algorithm on top, $0.10$. A perfect split of three against three is the
# strongest result three seeds can give, and it is still weak evidence.
# ```python
# import math
#
# chance = 1 / math.comb(6, 3)
# ```
#
# </details>

# %%
chance = None  # the probability that one given algorithm's 3 seeds rank above the other's 3
if chance is None:
    print("Exercise 3: fill in `chance`, then rerun this cell.")
else:
    import itertools

    rankings = list(itertools.combinations(range(6), 3))  # which ranks the algorithm's seeds take
    assert np.isclose(chance, sum(set(r) == {3, 4, 5} for r in rankings) / len(rankings)), "count the top ranks"
    print(f"Correct: {chance:.2f}")

# %% [markdown]
# 4. How much of a standing policy's return is the alive bonus? For every measured best policy of this
#    simulator's Hopper runs that stands, take the alive part of its best evaluation over its return;
#    report the smallest share. *Hint:* `ddpg_lib.lessons.hopper.alive_share(run)` gives one run's share
#    (PyBullet's `alive`, MuJoCo's `survive` part), `ddpg_lib.experiments.gaits.best_evaluation_behaviour(run).label`
#    its class; `runs` holds both simulators' runs, so keep `run.config["env_id"] == HOPPER_ENV`.
#
# <details><summary>Solution</summary>
#
# ```python
# from ddpg_lib.experiments.gaits import best_evaluation_behaviour
#
# standing = [r for r in runs if r.config["env_id"] == HOPPER_ENV
#             and getattr(best_evaluation_behaviour(r), "label", None) == "standing"]
# smallest_alive_share = min(lesson.alive_share(r) for r in standing)
# ```
# On PyBullet's committed runs even the smallest share is close to one, and some exceed one (the
# joint-limit cost eats into the return): progress adds a few percent at most, so a standing policy's
# return is the alive bonus.
#
# </details>

# %%
smallest_alive_share = None  # your answer
if smallest_alive_share is None:
    print("Exercise 4: fill in `smallest_alive_share`, then rerun this cell.")
else:
    from ddpg_lib.experiments.gaits import best_evaluation_behaviour as _behaviour

    shares = [lesson.alive_share(r) for r in runs if r.config["env_id"] == HOPPER_ENV
              and getattr(_behaviour(r), "label", None) == "standing"]
    assert np.isclose(smallest_alive_share, min(shares)), "the minimum over the standing policies"
    print(f"Correct: at least {smallest_alive_share:.0%} of a standing policy's return is the alive bonus "
          f"({len(shares)} policies).")
