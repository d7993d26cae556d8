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
# **Goal.** The report's headline: on `HopperBulletEnv-v0`, DDPG + PER (β = 0) reached a maximum
# average evaluation return of 1062.4 ± 175.6 against DDPG's 826.9 ± 88.3 over 3 seeds. You will
#
# - rebuild Table 1 and Figure 2 from the committed runs and put them beside the report's numbers;
# - use every committed seed, with bootstrap confidence intervals and Welch's test, to ask whether
#   the gap is real;
# - watch the best Hopper policy;
# - weigh what the evidence does and does not support.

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
from pathlib import Path

from IPython.display import Markdown, display

from ddpg_lib import TrainConfig, train
from ddpg_lib.bootstrap import task_env
from ddpg_lib.experiments import (
    EXPERIMENTS,
    HOPPER,
    group_runs,
    load_runs,
    markdown_table,
    run_path,
    table_rows,
)
from ddpg_lib.paths import find_results_dir
from ddpg_lib.plotting import plot_groups
from ddpg_lib.policy import actor_path_for, load_policy
from ddpg_lib.quick import quick_run, reduce_in_quick
from ddpg_lib.render import animate

# %% [markdown]
# ## Table 1 and Figure 2, from the committed runs
#
# From `python -m ddpg_lib reproduce table1` (seeds 0–2) and `--seeds 3-9` on Hopper. Set
# `RERUN = True` to run them again (about 8 minutes per Hopper run on one core).

# %%
RERUN = False
if RERUN:
    from ddpg_lib.experiments import reproduce
    reproduce("table1", seeds=range(10))
results = find_results_dir()
runs = load_runs(results)
experiment = EXPERIMENTS["table1"]
groups = group_runs(experiment, runs)
first_three = group_runs(experiment, [r for r in runs if r.seed < 3])
display(Markdown("**Seeds 0–2, as in the report** (the report's own numbers are in the *report* columns):\n\n"
                 + markdown_table(table_rows(experiment, first_three))))

# %%
panels = {}
for c, members in first_three:
    panels.setdefault(c.env_id.replace("BulletEnv-v0", ""), {})[
        "DDPG + PER (β=0)" if c.algo == "ddpg_per" else "DDPG"] = members
plot_groups(panels, title="Figure 2: mean evaluation return ± 1 std over seeds 0-2");

# %% [markdown]
# ## Every seed, with confidence intervals
#
# The max over 50 evaluations is biased upward — it picks the luckiest of many noisy 10-episode
# means — so the table also shows the final evaluation. The intervals are 95% percentile bootstrap
# intervals over seeds; "PER − DDPG" is the interval of the difference of means, and Welch's test
# does not assume equal variances.

# %%
hopper_only = [(c, m) for c, m in groups if c.env_id == HOPPER]
display(Markdown(markdown_table(table_rows(experiment, hopper_only))))
for c, members in hopper_only:
    print(f"{c.algo:9s} best per seed:", {r.seed: round(r.best) for r in members})

# %% [markdown]
# ## The best Hopper policy
#
# Each run kept the actor of its best evaluation; here is the best of all Hopper runs, one
# noiseless episode rendered headless. Those actors are PyBullet's (15 observations). Where this
# notebook runs on MuJoCo's `Hopper-v5` instead (11 observations, see the setup cell), no committed
# actor fits it, so the cell trains a short DDPG run on MuJoCo's Hopper and shows that policy; its
# return is on MuJoCo's scale and is not comparable with the table above.

# %%
HOPPER_ENV = task_env("hopper")
hopper_runs = [r for c, m in hopper_only for r in m]
if HOPPER_ENV == HOPPER and hopper_runs:
    best_run = max(hopper_runs, key=lambda r: r.best)
    actor_file = actor_path_for(run_path(TrainConfig.from_dict(best_run.config), results))
    label = f"{best_run.config['algo']} seed {best_run.seed}: best evaluation {best_run.best:.0f}"
else:
    short = TrainConfig(env_id=HOPPER_ENV,
                        **quick_run(total_steps=30_000, warmup_steps=10_000, eval_every=5_000, eval_episodes=5))
    short_run = train(short, run_path=Path("runs") / "lesson5_hopper_short.json", overwrite=True)
    actor_file = actor_path_for(Path("runs") / "lesson5_hopper_short.json")
    label = f"a short {short.total_steps:,}-step DDPG run on {HOPPER_ENV}: best evaluation {short_run.best:.0f}"
policy = load_policy(actor_file)
animation, episode_return = animate(policy, HOPPER_ENV, seed=0, max_steps=reduce_in_quick(1000, 40), every=6,
                                    scale=0.6)
if animation is not None:
    print(f"{label} at step {policy.info['step']}; this episode: return {episode_return:.0f}")
    display(animation)

# %% [markdown]
# ## What a Hopper return near 1000 means
#
# PyBullet's Hopper pays an *alive bonus* of about 1 for every step the robot has not fallen, plus a
# small reward for forward progress, minus costs for effort and for joints at their limits. An
# episode lasts at most 1000 steps, so **standing still for 1000 steps returns about 1000**. Every
# evaluation records each episode's length and the torso's forward distance, and the reward split
# into its parts; `ddpg_lib.behaviour` calls an episode *hopping* if the torso moved at least
# 1 m forward, *standing* if it moved less but lasted at least 900 steps, and *falling* otherwise.
# The policy above, over ten more episodes:

# %%
from ddpg_lib import make_env
from ddpg_lib.behaviour import describe
from ddpg_lib.evaluation import evaluate_episodes

evaluation = evaluate_episodes(policy, make_env(HOPPER_ENV, seed=0), episodes=reduce_in_quick(10, 1), seed=0)
parts = {name: float(values.mean()) for name, values in evaluation.reward_parts.items()}
behaviour = describe(evaluation.returns, evaluation.lengths, evaluation.distances, parts)
display(Markdown(
    f"**{behaviour.label}**: mean return {behaviour.mean_return:.0f} over {behaviour.mean_length:.0f} steps, "
    f"torso {behaviour.mean_distance:.2f} m forward per episode.\n\n"
    "| reward part | mean per episode |\n|---|---|\n"
    + "".join(f"| {name} | {value:+.1f} |\n" for name, value in parts.items())))

# %% [markdown]
# ## What the evidence does and does not support
#
# The numbers above are what this code measured; the README's Reproduction section discusses them
# beside the report's. Three points hold whatever the exact values:
#
# - **Three seeds decide little.** DDPG on Hopper swings by hundreds between neighbouring
#   evaluations, and runs differ by more than the report's gap. A difference "more than one standard
#   deviation" apart over 3 seeds is not a significance test; the bootstrap interval of the
#   difference and Welch's p-value are closer to one.
# - **Ten seeds show no gap.** Over seeds 0–9 the two maxima are about equal (DDPG 884.9 ± 201.5,
#   DDPG + PER 856.8 ± 123.5; difference −28.1, 95% interval [−156.3, +120.6]):
#   the report's 1062 against 827 does not appear. By the final evaluation PER ends higher on
#   more seeds, but its interval still spans zero.
# - **The max is optimistic.** Final returns are much lower than maxima for both algorithms; a
#   claim about the maximum is a claim about the luckiest evaluation.
# - **Unstated details decide Hopper.** Without a random warm-up, one of three DDPG seeds never
#   learned (it stayed near 18 for all 100,000 steps), while the three DDPG + PER seeds run that
#   way reached 1975, 886 and 921 (the README's ablation). Results hinge on
#   choices the report does not state, and on seeds.
#
# ## Summary
#
# - Over ten seeds DDPG and DDPG + PER reach the same Hopper maxima; the report's gap does not
#   appear, and three seeds could not have shown it either way.
# - The max over evaluations is optimistic; the final evaluation and the intervals say more.
# - A Hopper return near 1000 can mean standing still: look at episode length and forward distance
#   before reading a return as hopping.
#
# ## Exercises
#
# 1. Rebuild the table from seeds 3–9 only: does the sign of the difference hold?
#    *Hint:* `group_runs(experiment, [r for r in runs if r.seed >= 3])`.
#
# <details><summary>Solution</summary>
#
#    Filter the runs, regroup, and call `table_rows` as above. On the committed runs, seeds 3–9
#    give PER − DDPG = −35 with a 95% interval of about [−206, +171]: the same sign as over all
#    ten seeds, and an interval that spans zero just as widely.
#
# </details>
#
# 2. Replace the max by the mean of the last five evaluations (`run.eval_means[-5:]`); recompute
#    the intervals with `ddpg_lib.stats.bootstrap_diff_ci`.
#
# <details><summary>Solution</summary>
#
#    `late = {a: np.array([r.eval_means[-5:].mean() for r in runs]) for a, runs in cells.items()}`,
#    then `bootstrap_diff_ci(late["ddpg"], late["ddpg_per"])`. On the committed ten seeds the late
#    means are far below the maxima (DDPG 391 against 885, DDPG + PER 598 against 857); PER ends
#    higher by 207, with an interval of about [−58, +455]: spanning zero, like the maxima's.
#
# </details>
#
# 3. Run both algorithms on `Hopper-v5` (MuJoCo) for two seeds: is PyBullet's Hopper harder? Classify
#    the best policies with `ddpg_lib.behaviour.best_evaluation_behaviour(run)`.
#
# <details><summary>Solution</summary>
#
#    MuJoCo's Hopper gives a healthy reward of 1 per step too, plus forward velocity, and its
#    returns are on another scale, so compare *behaviours*, not returns: the run files record
#    length and forward distance, and `best_evaluation_behaviour` labels the best evaluation as
#    hopping, standing or falling. Two seeds make this an anecdote, not a measurement.
#
# </details>
