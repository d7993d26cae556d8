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

import numpy as np
from IPython.display import Markdown, display

from ddpg_lib import TrainConfig, train
from ddpg_lib.bootstrap import task_env
from ddpg_lib.experiments import (
    EXPERIMENTS,
    HOPPER,
    behaviour_counts,
    behaviour_rows,
    group_runs,
    load_runs,
    markdown_table,
    run_path,
    setting_label,
    table_rows,
)
from ddpg_lib.paths import find_results_dir
from ddpg_lib.plotting import plot_seeds
from ddpg_lib.policy import actor_path_for, load_policy
from ddpg_lib.quick import quick_run, reduce_in_quick
from ddpg_lib.render import animate, animate_side_by_side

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

# %% [markdown]
# Figure 2 as each seed's curve (thin) with a star at its maximum, and the mean over seeds (bold). The
# report's figure drew the mean curve; its Table 1 is the mean of the stars. The two differ whenever the
# seeds peak at different times — the next cell computes both.

# %%
panels = {}
for c, members in first_three:
    panels.setdefault(c.env_id.replace("BulletEnv-v0", ""), {})[
        "DDPG + PER (β=0)" if c.algo == "ddpg_per" else "DDPG"] = members
plot_seeds(panels, title="Figure 2, seeds 0-2: every seed, ★ at its maximum");

# %%
lines = []
for task, curves in panels.items():
    for label, members in curves.items():
        if not members:
            continue
        mean_curve = np.mean([r.eval_means for r in members], axis=0)
        peak = int(np.argmax(mean_curve))
        lines.append(f"- **{task}, {label}**: the mean curve peaks at {mean_curve[peak]:.1f} "
                     f"(step {members[0].eval_steps[peak]:,}); the seeds' maxima are "
                     f"{', '.join(f'{r.best:.0f} (step {r.eval_steps[r.best_index]:,})' for r in members)}, "
                     f"whose mean, {np.mean([r.best for r in members]):.1f}, is the table's.")
display(Markdown("**Figure 2 against Table 1.** The max of the mean is not the mean of the maxima:\n\n"
                 + "\n".join(lines)))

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
# ## What a Hopper return near 1000 means
#
# PyBullet's Hopper pays an *alive bonus* of about 1 for every step the robot has not fallen, plus a
# small reward for forward progress, minus costs for effort and for joints at their limits. An
# episode lasts at most 1000 steps, so **standing still for 1000 steps returns about 1000**. Every
# evaluation records each episode's length and the torso's forward distance, and the reward split
# into its parts; `ddpg_lib.behaviour` calls an episode *hopping* if the torso moved at least
# 1 m forward, *standing* if it moved less but lasted at least 900 steps, and *falling* otherwise, and
# a run's best policy by the majority of its best evaluation's episodes. The runs that record these
# measurements (Table 1's seeds 0–2 and the td3-repo preset's, see the README):

# %%
rows = [row for row in behaviour_rows(runs) if row["task"] == HOPPER]
counts = [{"algo": algo, "setting": setting, **cell} for (algo, setting), cell in behaviour_counts(rows).items()]
display(Markdown(markdown_table(counts) + "\n" + markdown_table(
    [{k: row[k] for k in ("algo", "setting", "seed", "best", "behaviour", "length", "forward (m)", "reward parts")}
     for row in rows])))

# %% [markdown]
# ## Standing and hopping, side by side
#
# Two committed actors from the same start: on the left the best of all Table 1 Hopper runs, on the
# right a best policy that moves forward (the first run above classified *hopping*). The camera
# follows each torso. Those actors are PyBullet's (15 observations). Where this notebook runs on
# MuJoCo's `Hopper-v5` instead (11 observations, see the setup cell), no committed actor fits it, so
# the cell trains a short DDPG run on MuJoCo's Hopper and shows that policy alone; its return is on
# MuJoCo's scale and is not comparable with the tables.

# %%
HOPPER_ENV = task_env("hopper")
hopper_runs = [r for c, m in hopper_only for r in m]


def actor_of(run):
    return actor_path_for(run_path(TrainConfig.from_dict(run.config), results))


def described(run):
    return f"{run.config['algo']}, {setting_label(TrainConfig.from_dict(run.config))}, seed {run.seed} (best {run.best:.0f})"


if HOPPER_ENV == HOPPER and hopper_runs:
    best_run = max(hopper_runs, key=lambda r: r.best)
    policy = load_policy(actor_of(best_run))
    hopping = {(row["algo"], row["setting"], row["seed"]) for row in rows if row["behaviour"] == "hopping"}
    movers = [r for r in runs if r.config["env_id"] == HOPPER and actor_of(r).exists()
              and (r.config["algo"], setting_label(TrainConfig.from_dict(r.config)), r.seed) in hopping]
    shown = [(policy, described(best_run))] + [(load_policy(actor_of(r)), described(r)) for r in movers[:1]]
    animation, returns = animate_side_by_side([p for p, _ in shown], [label for _, label in shown], HOPPER_ENV,
                                              seed=0, max_steps=reduce_in_quick(1000, 40), every=8)
    if animation is not None:
        print("this episode: " + "; ".join(f"{label}: return {ret:.0f}" for (_, label), ret in zip(shown, returns)))
        display(animation)
else:
    short = TrainConfig(env_id=HOPPER_ENV,
                        **quick_run(total_steps=30_000, warmup_steps=10_000, eval_every=5_000, eval_episodes=5))
    short_run = train(short, run_path=Path("runs") / "lesson5_hopper_short.json", overwrite=True)
    actor_file = actor_path_for(Path("runs") / "lesson5_hopper_short.json")
    policy = load_policy(actor_file)
    print(f"a short {short.total_steps:,}-step DDPG run on {HOPPER_ENV}: best evaluation {short_run.best:.0f}")
    animation, episode_return = animate(policy, HOPPER_ENV, seed=0, max_steps=reduce_in_quick(1000, 40), every=6,
                                        scale=0.6)
    if animation is not None:
        display(animation)

# %% [markdown]
# The policy on the left (on MuJoCo: the short run's) over ten more episodes, with its reward split
# into parts:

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
# - **Ten seeds** (the cell below writes what they show from the run files).
# - **The max is optimistic.** Final returns are much lower than maxima for both algorithms; a
#   claim about the maximum is a claim about the luckiest evaluation.
# - **Unstated details decide Hopper.** The README's ablation (no random warm-up) and the td3-repo
#   preset change Hopper's numbers by more than the report's gap: results hinge on choices the
#   report does not state, and on seeds.
# - **A return near 1000 is standing.** Read every Hopper number above with the behaviour table:
#   the alive bonus pays for staying up, not for moving.

# %%
from ddpg_lib.stats import bootstrap_diff_ci

best = {c.algo: np.array([r.best for r in members]) for c, members in hopper_only}
if all(best.get(a) is not None and best[a].size for a in ("ddpg", "ddpg_per")):
    row = table_rows(experiment, hopper_only)[0]
    low, high = bootstrap_diff_ci(best["ddpg"], best["ddpg_per"])
    verdict = ("spans zero: the report's gap does not appear" if low < 0 < high
               else "excludes zero: compare its sign with the report's")
    display(Markdown(
        f"**{best['ddpg'].size} and {best['ddpg_per'].size} seeds of Hopper**: DDPG {row['DDPG max']}, DDPG + PER "
        f"{row['DDPG + PER max']} (max, mean ± std; the report: {row['report DDPG']} and {row['report DDPG + PER']}). "
        f"PER − DDPG {row['PER − DDPG max, 95% CI']}: the interval {verdict}. Final evaluations: DDPG "
        f"{row['DDPG final']}, DDPG + PER {row['DDPG + PER final']}."))

# %% [markdown]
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
#    Filter the runs, regroup, and call `table_rows` as above. Compare the sign of "PER − DDPG" and
#    whether its interval spans zero with the ten-seed row: seven seeds are as unable to tell the
#    algorithms apart as ten.
#
# </details>
#
# 2. Replace the max by the mean of the last five evaluations (`run.eval_means[-5:]`); recompute
#    the intervals with `ddpg_lib.stats.bootstrap_diff_ci`.
#
# <details><summary>Solution</summary>
#
#    `late = {a: np.array([r.eval_means[-5:].mean() for r in runs]) for a, runs in cells.items()}`,
#    then `bootstrap_diff_ci(late["ddpg"], late["ddpg_per"])`. The late means lie far below the
#    maxima for both algorithms (DDPG falls further), and the interval of their difference spans
#    zero, like the maxima's.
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
#
# 4. How much of a standing policy's return is the alive bonus? For every measured best policy that
#    stands (`rows` above), take its `alive` part over its return; report the smallest such share.
#    The cell checks your number. *Hint:* the reward parts are in `row["reward parts"]` as text;
#    `best_evaluation_behaviour(run).reward_parts` has them as numbers.
#
# <details><summary>Solution</summary>
#
# ```python
# from ddpg_lib.behaviour import best_evaluation_behaviour
#
# standing = [b for b in map(best_evaluation_behaviour, runs) if b is not None and b.label == "standing"]
# smallest_alive_share = min(b.reward_parts["alive"] / b.mean_return for b in standing)
# ```
# Even the smallest share is close to one, and some exceed one (the joint-limit cost eats into the
# return): the progress term adds a few percent at most, so a standing policy's return is the alive
# bonus.
#
# </details>

# %%
smallest_alive_share = None  # your answer
if smallest_alive_share is None:
    print("Exercise 4: fill in `smallest_alive_share`, then rerun this cell.")
else:
    from ddpg_lib.behaviour import best_evaluation_behaviour as _behaviour

    shares = [b.reward_parts["alive"] / b.mean_return for b in map(_behaviour, runs)
              if b is not None and b.label == "standing"]
    assert np.isclose(smallest_alive_share, min(shares)), "the minimum over the standing policies"
    print(f"Correct: at least {smallest_alive_share:.0%} of a standing policy's return is the alive bonus "
          f"({len(shares)} policies).")
