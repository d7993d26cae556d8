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
# - rebuild Table 1 and Figure 2 from the committed runs, PyBullet's (the report's simulator) beside
#   MuJoCo's `Hopper-v5` (what Colab runs), seed by seed;
# - ask whether a gap survives ten seeds, with the interquartile mean and its bootstrap interval, a
#   performance profile, Welch's test and the probability of improvement;
# - look at two settings the report does not state — the `td3-repo` preset and no random warm-up — and
#   see what they do to the ranking;
# - learn what a Hopper return near 1000 means, count how the best policies move, and watch a standing
#   policy beside a hopping one.
#
# Every evidence section shows both simulators, whichever one this kernel has: the run files are JSON.
# How the two simulators differ is itself a finding, so read each table within a simulator first.
# This lesson trains nothing by default. Its three live cells replay and animate committed policies
# (each about a minute or less on a 2-core CPU); the full runs are behind `RERUN` switches.

# %% [markdown]
# **Setup** (the same cell in every lesson). Locally, install the library with the lessons' extras from
# the repository root: `pip install -e ".[pybullet,notebooks]"` on Python ≤ 3.11, or
# `pip install -e ".[mujoco,notebooks]"` on Python 3.12 and newer, where PyBullet has no wheel. In Colab
# this cell clones the repository and installs the library (seconds; Colab's own torch, numpy,
# matplotlib and ipywidgets stay as they are). A lesson that trains asks for its task with `task_env`,
# which installs the simulator it needs: PyBullet, the report's, where it has a wheel, otherwise MuJoCo's
# twin of the task (`InvertedPendulum-v5`, `Hopper-v5`). **Colab runs Python 3.13: there the lessons
# train on MuJoCo.** Whichever simulator trains, the evidence sections show the committed runs of both
# side by side. (`task_env(..., build_pybullet=True)` builds PyBullet from source instead, which takes
# several minutes.)

# %%
import os
import subprocess
import sys

REPO = "ddpg-per/ddpg-per"  # GitHub owner/name; for a fork: python scripts/set_repo.py OWNER/NAME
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
import torch
from IPython.display import Markdown, display

from ddpg_lib.core.algorithms import ALGORITHMS
from ddpg_lib.experiments import load_runs, markdown_table
from ddpg_lib.experiments.naming import setting_label
from ddpg_lib.experiments.plotting import plot_performance_profiles, plot_seeds
from ddpg_lib.experiments.quick import reduce_in_quick
from ddpg_lib.experiments.statistics import iqm_interval, iqm_rows, performance_profile
from ddpg_lib.lessons import hopper as lesson
from ddpg_lib.lessons.committed import SIMULATOR_NAMES, twins
from ddpg_lib.lessons.notebook_setup import task_env
from ddpg_lib.lessons.paths import find_results_dir
from ddpg_lib.run.config import TrainConfig
from ddpg_lib.run.tasks import simulator_of

torch.set_num_threads(1)  # as the committed runs trained: a small network's forward pass is fastest so
HOPPER_ENV = task_env("hopper")  # this kernel's Hopper: HopperBulletEnv-v0 with PyBullet, else Hopper-v5
SIM = SIMULATOR_NAMES[simulator_of(HOPPER_ENV)]
results = find_results_dir()
runs = load_runs(results)  # every committed run file, both simulators
print(f"This kernel's simulator: {SIM} ({HOPPER_ENV}); {len(runs)} committed runs loaded from {results}/runs")

# %% [markdown]
# ## Table 1 and Figure 2, seeds 0–2 as in the report
#
# The runs come from `python -m ddpg_lib reproduce table1` (PyBullet) and `python -m ddpg_lib reproduce
# table1 --simulator mujoco` (its twin `table1_mujoco`). `lesson.versus` picks each simulator's two
# Hopper cells and first prints, for each simulator, whether all their runs are committed (or which are
# missing and the command that makes them). The table gives each seed's *best evaluation* — the maximum
# over its 50 evaluations of the 10-episode mean return, the report's metric — their mean and their
# range. With three seeds we show the seeds and their range rather than a "95% interval": a percentile
# bootstrap over three values is just their min–max (a resample of three copies of the smallest value
# has probability 1/27, more than the 2.5% the interval leaves out at each end).
#
# The second table compares the two algorithms on each simulator with two numbers used throughout
# this lesson and lesson 6:
#
# - **Welch's p**: Welch's t-test of the difference of the two means, without assuming equal
#   variances. It is the probability, *if the two algorithms had the same mean*, of a difference of
#   sample means at least this large in either direction; a small p (conventionally below 0.05) makes
#   "no difference" hard to believe. It leans on the means being roughly normal, which three seeds
#   cannot check. Below 0.001 it prints as "< 0.001".
# - **P(PER > DDPG)**, the probability of improvement: take a random DDPG + PER run and a random DDPG
#   run; how often does the first score higher (ties count half)? 0.5 is no tendency either way, 1.0
#   that every DDPG + PER seed beats every DDPG seed. It needs no normality; with 3 + 3 seeds and no
#   ties it can take only the ten values 0, 1/9, …, 1.
#
# The last column is how often a perfect split (P = 0 or 1) would occur by chance were the two
# algorithms alike (Exercise 3 derives it).

# %%
table1 = twins("table1")  # {"pybullet": table1, "mujoco": table1_mujoco}
three = lesson.versus(table1, runs, seeds=range(3))  # {"PyBullet": {"DDPG": runs, "DDPG + PER": runs}, "MuJoCo": ...}
display(Markdown(markdown_table(lesson.seed_table(three))))
display(Markdown(markdown_table(lesson.comparison_table(three))))

# %% [markdown]
# **What to look at.** The report's numbers (PyBullet, 3 seeds): DDPG 826.9 ± 88.3, DDPG + PER
# 1062.4 ± 175.6.
#
# - **On PyBullet** the two algorithms are level: the means are within a few points of each other,
#   and one algorithm's three seeds spread over far more than the gap. The report's lead for DDPG + PER
#   is not reproduced.
# - **On MuJoCo** DDPG + PER leads by a few hundred, in the report's direction, but DDPG's seeds span
#   almost the whole range of returns and Welch's p is about 0.2: three seeds make this weak evidence.

# %%
three_ok = all(len(m) == 3 for cells in three.values() for m in cells.values())
if three_ok:  # the claims above, checked on the committed runs
    gap = {sim: np.mean([r.best for r in c["DDPG + PER"]]) - np.mean([r.best for r in c["DDPG"]])
           for sim, c in three.items()}
    assert abs(gap["PyBullet"]) < 50 and gap["MuJoCo"] > 200
    print("The claims above hold on the committed runs.")

# %% [markdown]
# Figure 2 as each seed's curve (thin) with a star at its maximum, and the mean over seeds (bold);
# PyBullet left, MuJoCo right. The report's figure drew the mean curve; its Table 1 is the mean of the
# stars. The two differ whenever the seeds peak at different times: the table under the figure puts
# the maximum of the mean curve beside the mean of the maxima.

# %%
plot_seeds({f"{sim}: {'HopperBulletEnv-v0' if sim == 'PyBullet' else 'Hopper-v5'}, seeds 0-2": cells
            for sim, cells in three.items()}, title="Figure 2: every seed, ★ at its maximum");
rows = []
for sim, cells in three.items():
    for label, members in cells.items():
        if members:
            mean_curve = np.mean([r.eval_means for r in members], axis=0)  # the report's Figure 2 curve
            rows.append({"simulator": sim, "": label, "max of the mean curve": f"{mean_curve.max():.0f}",
                         "mean of the maxima (Table 1)": f"{np.mean([r.best for r in members]):.0f}"})
display(Markdown(markdown_table(rows)))

# %% [markdown]
# On both simulators the mean curve peaks lower than the mean of the maxima, often by hundreds: a
# seed's maximum is one lucky evaluation, and the seeds are lucky at different times.
#
# **Run them yourself.** `RERUN = True` trains this kernel's simulator's Hopper cells, seeds 0–9 of
# both algorithms (20 runs of 100,000 steps), into `my_results/` and shows their table. A committed
# Hopper run took about 10 minutes (the median on both simulators, one torch thread), so the 20 runs,
# two at a time, take close to 2 hours on a 2-core CPU.

# %%
RERUN = False
if RERUN:
    from ddpg_lib.experiments import reproduce

    print("Training 20 Hopper runs of 100,000 steps, two at a time: close to 2 hours on a 2-core CPU")
    reproduce("table1", seeds=range(10), simulator=simulator_of(HOPPER_ENV), env_id=HOPPER_ENV, out_dir="my_results")
    mine = lesson.versus(table1, load_runs("my_results"), seeds=range(10))
    display(Markdown(markdown_table(lesson.seed_table({SIM: mine[SIM]}))))

# %% [markdown]
# ## Ten seeds: the interquartile mean, its interval, and a performance profile
#
# Three seeds cannot settle a gap of a few hundred when one algorithm's seeds differ among themselves by
# as much. Both simulators' Hopper cells were run on ten seeds (0–9), and with that many the field's
# tools apply (Agarwal et al., NeurIPS 2021, "Deep RL at the edge of the statistical precipice";
# `ddpg_lib.experiments.statistics` implements them with numpy):
#
# - the **interquartile mean** (IQM), `scipy.stats.trim_mean(x, 0.25)`: sort the runs, cut
#   ⌊0.25·n⌋ from each end, and average the rest. Of our n = 10 runs that cuts the 2 lowest and the 2
#   highest and averages the **middle 6** (with 8 or 12 runs it would be exactly the middle half). Robust
#   to one lucky or unlucky seed, less noisy than the median;
# - its **stratified bootstrap interval**: draw 10 runs with replacement from the 10 (within each task;
#   here there is one), recompute the IQM, and take the 2.5% and 97.5% quantiles of 10,000 such draws;
# - the **performance profile**: for every return τ, the fraction of runs scoring above τ, with a
#   bootstrap band. One curve above the other everywhere is a stronger statement than any average.
#
# The IQM table gives the *best* evaluation (the report's metric, biased upward: it picks the luckiest
# of 50 noisy evaluations) and the *final* one (the policy the run ends with). A simulator with fewer
# than five seeds per algorithm is left out of the table and the profiles (its line says what is
# missing).

# %%
ten = lesson.versus(table1, runs, seeds=range(10))
enough = {sim: cells for sim, cells in ten.items() if min(len(m) for m in cells.values()) >= 5}
display(Markdown(markdown_table([{"simulator": sim, **row} for sim, cells in enough.items() for row in iqm_rows(cells)])))
display(Markdown("**Best evaluation**\n\n" + markdown_table(lesson.comparison_table(enough))))
display(Markdown("**Final evaluation**\n\n" + markdown_table(lesson.comparison_table(enough, "final"))))
for sim, cells in enough.items():
    plot_performance_profiles(cells, title=f"{sim}: performance profiles over seeds 0-9");

# %% [markdown]
# **What to look at.**
#
# - **On PyBullet**, ten seeds confirm three: the algorithms are level. The IQM intervals overlap, Welch's
#   p is far from small, and a DDPG + PER run beats a DDPG run in only about a third of the pairs.
# - **On MuJoCo**, DDPG + PER's lead from seeds 0–2 shrinks with ten seeds: its IQM is still higher,
#   but the intervals overlap widely, Welch's p is about 0.5 and P(PER > DDPG) is near 0.6 — a tendency
#   at most, and Exercise 1 shows that seeds 3–9 alone carry none of it.
# - **On both**, the final evaluation is far below the best one, and there no algorithm stands out: a
#   claim about the maximum is a claim about each run's luckiest evaluation.
# - **In the profiles**, the two algorithms' bands overlap at every τ on both simulators: neither curve
#   lies above the other with room to spare. On PyBullet no best evaluation goes much past 1000, the
#   return of standing still for a whole episode (see below); on MuJoCo a few runs do.
#
# This lesson compares DDPG + PER with DDPG up to ten times: seeds 0–2, ten seeds' best and final
# evaluations, and the two settings below, each on two simulators. With that many looks one p below
# 0.05 by chance alone would not be surprising; none is below 0.15.

# %%
if len(enough) == 2:  # the claims above, checked on the committed runs
    for sim, cells in enough.items():
        (_, low_a, high_a), (_, low_b, high_b) = (iqm_interval([r.best for r in m]) for m in cells.values())
        assert max(low_a, low_b) <= min(high_a, high_b), f"{sim}: the IQM intervals overlap"
        for metric in ("best", "final"):  # the profiles' bands overlap at every threshold
            a, b = ([getattr(r, metric) for r in m] for m in cells.values())
            taus = np.linspace(0, 1.02 * max(a + b), 200)
            (_, low_a, high_a), (_, low_b, high_b) = (performance_profile(x, taus) for x in (a, b))
            assert np.all(np.maximum(low_a, low_b) <= np.minimum(high_a, high_b)), f"{sim}, {metric}"
    pybullet, mujoco = lesson.comparison_table(enough)
    assert float(pybullet["P(PER > DDPG)"]) < 0.5 and float(pybullet["Welch's p"]) > 0.5
    assert int(mujoco["PER − DDPG"]) > 0 and 0.3 < float(mujoco["Welch's p"]) < 0.7
    print("The claims above hold on the committed runs.")

# %% [markdown]
# ## Two settings the report does not state
#
# Two details that the report's code may have had, run on Hopper:
#
# - the **`td3-repo` preset** — the details of the TD3 authors' DDPG code, which the report likely
#   started from (lesson 2 and the README list them);
# - **no random warm-up**: the protocol's defaults begin with 10,000 steps of random actions before
#   learning; the report does not say whether it did.
#
# Three seeds each, so the seeds themselves, their range, P(PER > DDPG) and Welch's p. Each cell first
# says, per simulator, whether its runs are committed; a simulator whose runs are missing is left out of
# the tables, and its line gives the command that makes them. `RERUN = True` in either cell trains this
# kernel's simulator's Hopper runs of that experiment into `my_results/` and shows them: the preset's 6
# runs take about half an hour on a 2-core CPU; the ablation's 18 (warm-up 0, the defaults and batch
# norm) about an hour and a half.

# %%
RERUN = False
preset = lesson.versus(twins("td3repo"), runs, seeds=range(3))
display(Markdown(markdown_table(lesson.seed_table(preset))))
display(Markdown(markdown_table(lesson.comparison_table(preset))))
if RERUN:
    from ddpg_lib.experiments import reproduce

    print("Training 6 Hopper runs of 100,000 steps under the td3-repo preset: about 30 minutes on a 2-core CPU")
    reproduce("td3repo", simulator=simulator_of(HOPPER_ENV), env_id=HOPPER_ENV, out_dir="my_results")
    mine = lesson.versus(twins("td3repo"), load_runs("my_results"), seeds=range(3))
    display(Markdown(markdown_table(lesson.seed_table({SIM: mine[SIM]}))))

# %%
RERUN = False
no_warmup = lesson.versus(twins("ablation"), runs, seeds=range(3), warmup_steps=0)
display(Markdown(markdown_table(lesson.seed_table(no_warmup))))
display(Markdown(markdown_table(lesson.comparison_table(no_warmup))))
if RERUN:
    from ddpg_lib.experiments import reproduce

    print("Training the ablation's 18 Hopper runs (warm-up 0, defaults, batch norm): about 90 minutes on 2 cores")
    reproduce("ablation", simulator=simulator_of(HOPPER_ENV), env_id=HOPPER_ENV, out_dir="my_results")
    mine = lesson.versus(twins("ablation"), load_runs("my_results"), seeds=range(3), warmup_steps=0)
    display(Markdown(markdown_table(lesson.seed_table({SIM: mine[SIM]}))))

# %% [markdown]
# **What to look at.**
#
# - **On PyBullet** both settings turn the ranking round: under the preset and without the warm-up,
#   every DDPG + PER seed beats every DDPG seed (P = 1.00), where with the defaults the two were level.
#   Weak evidence still: chance alone gives a perfect 3–3 split with probability 0.10, and Welch's p is
#   near 0.2 for both.
# - **On MuJoCo** the preset gives no clean split: DDPG has both the best seed of the six and the
#   worst, and the means are close (Welch's p near 1). Where the line above says MuJoCo's runs without
#   the warm-up are not committed yet, that table shows PyBullet alone.
#
# A result is a result *of a protocol*: on PyBullet a detail the report leaves unsaid moves DDPG + PER
# from level to ahead.

# %% [markdown]
# ## What a Hopper return near 1000 means
#
# Both simulators' Hoppers pay about 1 per step for not having fallen — PyBullet's *alive* bonus,
# MuJoCo's *survive* (healthy) reward — plus a reward for forward progress, minus costs for effort (and,
# in PyBullet, for joints at their limits). An episode lasts at most 1000 steps, so **standing still for
# a whole episode returns about 1000**, the size of the report's Hopper numbers. Every evaluation
# records each episode's length and the torso's forward distance, and `ddpg_lib.experiments.gaits`
# classifies an episode by both: **hopping** (the torso moved at least 1 m and the episode lasted at
# least 900 of its 1000 steps), **hops then falls** (as far, but it ended sooner: a lunge, or a few hops
# and a fall), **standing** (less than 1 m, at least 900 steps), else **falling**. A run's best policy
# gets the class of most of its best evaluation's episodes (`lesson.gait`). Older run files predate the measurements: for those, where the run's best actor
# is committed, the next cell replays it for 10 fresh episodes and classifies those; the others count as
# *not measured*. A replay needs the run's simulator, so on a kernel without PyBullet, PyBullet's
# replayed runs count as *not measured*. (`results/behaviour/table.md` and the README's cross-simulator
# table use the same four classes, from the run files alone.)

# %%
print("Measuring the best policies, replaying the committed actors of older run files: about 1 minute on a "
      "2-core CPU")
counts = lesson.gait_counts(runs, results)
display(Markdown(markdown_table(counts)))
pybullet, mujoco = ({g: sum(row[g] for row in counts if row["simulator"] == sim) for g in lesson.GAITS}
                    for sim in ("PyBullet", "MuJoCo"))
if sum(mujoco.values()) == 32:  # the claims below, checked on the committed runs
    assert pybullet["standing"] >= 0.9 * (sum(pybullet.values()) - pybullet["not measured"]) and not pybullet["falling"]
    assert all(mujoco[g] for g in lesson.GAITS[:4]) and mujoco["hopping"] < mujoco["hops then falls"]

# %% [markdown]
# **What to look at.**
#
# - **On PyBullet** almost every measured best policy stands: the Hopper returns near 1000, the report's
#   included, are the alive bonus of a hopper that stays up and barely moves. The one that hops for a
#   whole episode is DDPG + PER without the warm-up, seed 0 (replayed from its committed actor); the one
#   *hops then falls* is DDPG's under the preset, seed 2, a lunge that falls after about 130 steps in
#   most of its episodes.
# - **On MuJoCo** the best policies are a mix of all four, and policies that fall are common. A few
#   hop the whole episode; more hop and fall.
#
# Read every Hopper return beside the episode length and the forward distance.

# %% [markdown]
# ## Standing and hopping, side by side
#
# For each simulator, of the runs whose best actor is committed, the standing one and the hopping one
# with the highest best evaluation, classified as in the table above (so the policy shown as hopping is
# one of those counted as hopping). The table gives, for each, its best evaluation in training (where the
# run file measured it) and 10 fresh episodes, never seen in training, replayed here.

# %%
print("Replaying the shown policies for 10 fresh episodes each: under a minute on a 2-core CPU")
shown = {"PyBullet": {}, "MuJoCo": {}}  # {simulator: {"standing": run, "hopping": run}}
for run in runs:
    if "Hopper" in run.config["env_id"] and lesson.committed_actor(run, results).exists():
        ev = lesson.recorded(run) or lesson.replay(run, results)
        kind = lesson.gait(ev) if ev is not None else None
        sim = SIMULATOR_NAMES[simulator_of(run.config["env_id"])]
        if kind in ("standing", "hopping") and (kind not in shown[sim] or run.best > shown[sim][kind].best):
            shown[sim][kind] = run
rows = []
for sim, policies in shown.items():
    for kind, run in sorted(policies.items(), reverse=True):  # standing first
        for episodes, ev in (("best evaluation in training", lesson.recorded(run)),
                             ("10 fresh episodes", lesson.replay(run, results))):
            if ev is not None:
                rows.append({"simulator": sim, "policy": f"{kind}: {ALGORITHMS[run.config['algo']].label}, seed "
                             f"{run.seed}, {setting_label(TrainConfig.from_dict(run.config))}",
                             "episodes": episodes, "gait": lesson.gait(ev), "return": f"{ev.returns.mean():.0f}",
                             "length": f"{ev.lengths.mean():.0f}", "forward (m)": f"{ev.distances.mean():.2f}",
                             "reward parts": ", ".join(f"{k} {round(v.mean()):+d}" for k, v in ev.reward_parts.items())})
    if len(policies) < 2:
        print(f"{sim}: no committed best actor measured here as {' or '.join({'standing', 'hopping'} - set(policies))}.")
display(Markdown(markdown_table(rows)))

# %% [markdown]
# **What to look at.** On both simulators the standing policy's return is almost all alive bonus, with
# the torso well under a metre forward; the hopping one lasts the same 1000 steps and adds a large
# forward-progress reward to the same alive bonus. Where the run file measured the best evaluation
# (MuJoCo's two here; PyBullet's two run files predate the measurements), the fresh episodes agree with
# it: this is what the policies do, not one lucky evaluation.
#
# The animation: one noiseless episode of each of this kernel's simulator's two policies, from the same
# start, side by side (it renders the kernel's simulator only). The camera follows each torso, so the
# chequered floor sliding past is the hopping policy's progress; the table's forward distance says how
# far it went.

# %%
print("Rendering two 1000-step episodes: under a minute on a 2-core CPU")
from ddpg_lib.lessons.render import animate_side_by_side
from ddpg_lib.run.policy import load_policy

kinds = sorted(shown[SIM], reverse=True)  # standing, then hopping
animation, returns = animate_side_by_side(
    [load_policy(lesson.committed_actor(shown[SIM][kind], results)) for kind in kinds],
    [f"{kind}: {ALGORITHMS[shown[SIM][kind].config['algo']].label}, seed {shown[SIM][kind].seed}" for kind in kinds],
    HOPPER_ENV, seed=0, max_steps=reduce_in_quick(1000, 40), every=25, fps=8, size=(240, 180)) if kinds else (None, [])
if animation is not None:
    print("this episode's returns: " + ", ".join(f"{kind} {ret:.0f}" for kind, ret in zip(kinds, returns)))
    display(animation)

# %% [markdown]
# ## Summary
#
# - Three seeds per algorithm decide little on Hopper: one algorithm's seeds differ by as much as any
#   gap. Show them and their range; a 95% bootstrap interval over three values is their min–max.
# - The report's lead for DDPG + PER is not reproduced on PyBullet, where the two are level on three
#   seeds and on ten. On MuJoCo, DDPG + PER leads on three seeds (Welch p ≈ 0.2), and the lead shrinks
#   to a tendency on ten.
# - The interquartile mean (of 10 runs, the middle 6) with a bootstrap interval, a performance profile,
#   Welch's p and P(X > Y) say how far a gap is from chance; the final evaluation says what a run ends
#   with, and the maximum over evaluations is optimistic.
# - Settings the report does not state can turn the ranking round: on PyBullet the `td3-repo` preset and
#   no warm-up each put every DDPG + PER seed above every DDPG seed. A result is a result *of a protocol*.
# - A Hopper return near 1000 is, on PyBullet, almost always a stand: look at the episode length and the
#   forward distance before reading a return as hopping, and ask a hop to last as long as a stand.
#
# ## Exercises
#
# Where code is the answer, the cell below the question checks it: replace the `None`, rerun the cell.
#
# 1. Do seeds 3–9 alone tell the algorithms apart? For each simulator, compute P(DDPG + PER > DDPG) of
#    the best evaluations over seeds 3–9 only. *Hint:* `ten[sim]` holds a simulator's cells;
#    `[r for r in ten[sim]["DDPG"] if r.seed >= 3]`, the scores with `ddpg_lib.experiments.statistics.scores`,
#    and `ddpg_lib.experiments.statistics.probability_of_improvement(a, b)` for P(b > a).
#
# <details><summary>Solution</summary>
#
# ```python
# from ddpg_lib.experiments.statistics import probability_of_improvement, scores
#
# p_late = {}
# for sim, cells in ten.items():
#     late = {label: scores([r for r in members if r.seed >= 3]) for label, members in cells.items()}
#     if late["DDPG"].size and late["DDPG + PER"].size:
#         p_late[sim] = probability_of_improvement(late["DDPG"], late["DDPG + PER"])
# ```
# The check prints the numbers. On PyBullet's committed runs P stays below one half, as on seeds 0–2 and
# on all ten; on MuJoCo it is about one half: seeds 3–9 show no lead for DDPG + PER on either simulator,
# so MuJoCo's lead on ten seeds comes from seeds 0–2.
#
# </details>

# %%
p_late = None  # {simulator: P(DDPG + PER > DDPG) over seeds 3-9}
if p_late is None:
    print("Exercise 1: fill in `p_late`, then rerun this cell.")
else:
    from ddpg_lib.experiments.statistics import probability_of_improvement as _pi

    for _sim, _cells in ten.items():
        _late = {label: [r.best for r in members if r.seed >= 3] for label, members in _cells.items()}
        if _late["DDPG"] and _late["DDPG + PER"]:
            assert np.isclose(p_late[_sim], _pi(_late["DDPG"], _late["DDPG + PER"])), f"{_sim}: P(b > a), b = PER"
    print("Correct: P(DDPG + PER > DDPG) over seeds 3-9: " + ", ".join(f"{s} {p:.2f}" for s, p in p_late.items()))

# %% [markdown]
# 2. Replace the max by the mean of each run's last five evaluations (`run.eval_means[-5:]`), and give
#    each algorithm's IQM of it with its interval, on this kernel's simulator (`ten[SIM]`). *Hint:* build
#    `{label: array}` from `ten[SIM].items()`, then `ddpg_lib.experiments.statistics.iqm_interval(values)`
#    returns `(IQM, low, high)`.
#
# <details><summary>Solution</summary>
#
# ```python
# late_means = {label: np.array([r.eval_means[-5:].mean() for r in members]) for label, members in ten[SIM].items()}
# late_iqm = {label: iqm_interval(values) for label, values in late_means.items()}
# ```
# The check prints them. On both simulators' committed runs both lie far below the maxima's IQMs, and
# their intervals overlap: the late returns do not separate the algorithms either.
#
# </details>

# %%
late_iqm = None  # {label: (IQM, low, high)} of the mean of the last five evaluations
if late_iqm is None:
    print("Exercise 2: fill in `late_iqm`, then rerun this cell.")
else:
    from ddpg_lib.experiments.statistics import iqm as _iqm

    for label, members in ten[SIM].items():
        assert np.isclose(late_iqm[label][0], _iqm([r.eval_means[-5:].mean() for r in members])), label
        assert late_iqm[label][1] <= late_iqm[label][0] <= late_iqm[label][2], "(IQM, low, high)"
    print(f"Correct ({SIM}): " + "; ".join(f"{label} {v[0]:.0f} [{v[1]:.0f}, {v[2]:.0f}]" for label, v in late_iqm.items()))

# %% [markdown]
# 3. On PyBullet the `td3-repo` preset's seeds split perfectly: P(PER > DDPG) = 1.00. If the two
#    algorithms were alike, every ranking of the 3 + 3 seeds would be equally likely. What is the
#    probability that the three seeds of one given algorithm all rank above the other three? *Hint:*
#    count the ways to choose which three of the six ranks belong to that algorithm: `math.comb`.
#
# <details><summary>Solution</summary>
#
# Of the $\binom{6}{3} = 20$ equally likely choices of ranks, one puts that algorithm's three seeds on
# top: $1/20 = 0.05$; either algorithm on top, $0.10$ (the tables' last column). A perfect split of three
# against three is the strongest result three seeds can give, and it is still weak evidence.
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
# 4. How much of a standing policy's return is the alive bonus? For each simulator, over the Hopper runs
#    whose run file measured a standing best policy, take the alive part of that best evaluation over its
#    return, and report the smallest share. *Hint:* `lesson.recorded(run)` gives a run's best evaluation
#    (None for older files), `lesson.gait(ev)` its class, `ev.reward_parts[name].mean()` a part: PyBullet's
#    `alive`, MuJoCo's `survive`; `ev.returns.mean()` the return. `runs` holds both simulators' runs.
#
# <details><summary>Solution</summary>
#
# ```python
# ALIVE = {"HopperBulletEnv-v0": ("PyBullet", "alive"), "Hopper-v5": ("MuJoCo", "survive")}
# smallest_alive_share = {}
# for run in runs:
#     ev = lesson.recorded(run)
#     if run.config["env_id"] in ALIVE and ev is not None and lesson.gait(ev) == "standing":
#         sim, part = ALIVE[run.config["env_id"]]
#         share = ev.reward_parts[part].mean() / ev.returns.mean()
#         smallest_alive_share[sim] = min(share, smallest_alive_share.get(sim, np.inf))
# ```
# On both simulators' committed runs even the smallest share is above 0.9, and on PyBullet some exceed
# one (the joint-limit cost eats into the return): progress adds a few percent at most, so a standing
# policy's return is the alive bonus.
#
# </details>

# %%
smallest_alive_share = None  # {simulator: the smallest share}
if smallest_alive_share is None:
    print("Exercise 4: fill in `smallest_alive_share`, then rerun this cell.")
else:
    _parts = {"HopperBulletEnv-v0": ("PyBullet", "alive"), "Hopper-v5": ("MuJoCo", "survive")}
    _shares = {}
    for _run in runs:
        _ev = lesson.recorded(_run)
        if _run.config["env_id"] in _parts and _ev is not None and lesson.gait(_ev) == "standing":
            _sim, _part = _parts[_run.config["env_id"]]
            _shares.setdefault(_sim, []).append(_ev.reward_parts[_part].mean() / _ev.returns.mean())
    assert set(smallest_alive_share) == set(_shares), "one entry per simulator with standing policies"
    for _sim, _values in _shares.items():
        assert np.isclose(smallest_alive_share[_sim], min(_values)), f"{_sim}: the minimum over its standing policies"
    print("Correct: " + ", ".join(f"{s}: at least {v:.0%} of a standing policy's return is the alive bonus "
                                  f"({len(_shares[s])} policies)" for s, v in smallest_alive_share.items()))
