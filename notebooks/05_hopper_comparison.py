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
# **Goal.** The report's headline: on `HopperBulletEnv-v0`, DDPG + PER (β = 0) reached a maximum
# average evaluation return of 1062.4 ± 175.6 against DDPG's 826.9 ± 88.3 over 3 seeds. You will
#
# - rebuild Table 1 and Figure 2 from the committed runs and put them beside the report's numbers;
# - use every committed seed, with bootstrap confidence intervals and Welch's test, to ask whether
#   the gap is real;
# - watch the best Hopper policy;
# - weigh what the evidence does and does not support.

# %% [markdown]
# **Setup** (as in every lesson): in Colab this clones and installs the repository.

# %%
import os
import subprocess
import sys

USE_MUJOCO = False
REPO = "https://github.com/ddpg-per/ddpg-per"  # change this if you work from a fork
if "google.colab" in sys.modules and not os.path.exists("ddpg-per"):
    subprocess.run(["git", "clone", "--depth", "1", REPO, "ddpg-per"], check=True)
    reqs = open("ddpg-per/requirements.txt").read().splitlines()
    if USE_MUJOCO:
        reqs = [r for r in reqs if not r.startswith("pybullet")]
    elif sys.version_info >= (3, 12):
        print("Building pybullet from source for this Python: about 5 minutes...")
    reqs = [r for r in reqs if r and not r.startswith(("#", "-e"))]
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", *reqs, "-e", "ddpg-per"], check=True)
    sys.path.insert(0, "ddpg-per")
if "google.colab" in sys.modules:
    from google.colab import output  # ipywidgets 8 needs Colab's custom widget manager
    output.enable_custom_widget_manager()
QUICK = os.environ.get("DDPG_LIB_QUICK", "") not in ("", "0")  # CI's short mode

# %%
from IPython.display import Image, display

from ddpg_lib import TrainConfig
from ddpg_lib.config import reduce_in_quick
from ddpg_lib.experiments import (
    EXPERIMENTS,
    HOPPER,
    REPORT_TABLE1,
    find_results_dir,
    group_runs,
    load_runs,
    markdown_table,
    run_path,
    table_rows,
)
from ddpg_lib.plotting import plot_groups
from ddpg_lib.policy import actor_path_for, load_policy
from ddpg_lib.render import frames_to_gif, is_blank, rollout_frames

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
print("Seeds 0-2, as in the report:")
print(markdown_table(table_rows(experiment, first_three)))
print("The report:", {k: v for k, v in REPORT_TABLE1.items()})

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
print(markdown_table(table_rows(experiment, hopper_only)))
for c, members in hopper_only:
    print(f"{c.algo:9s} best per seed:", {r.seed: round(r.best) for r in members})

# %% [markdown]
# ## The best Hopper policy
#
# Each run kept the actor of its best evaluation; here is the best of all Hopper runs, one
# noiseless episode rendered headless by PyBullet.

# %%
hopper_runs = [r for c, m in hopper_only for r in m]
best_run = max(hopper_runs, key=lambda r: r.best) if hopper_runs else None
actor_file = actor_path_for(run_path(TrainConfig.from_dict(best_run.config), results)) if best_run else None
if actor_file is not None and actor_file.exists():
    policy = load_policy(actor_file)
    frames, episode_return = rollout_frames(policy, HOPPER, seed=0, max_steps=reduce_in_quick(1000, 40), every=6)
    assert frames and not any(is_blank(f) for f in frames), "rendering gave blank frames"
    print(f"{best_run.config['algo']} seed {best_run.seed}: best evaluation {best_run.best:.0f} at step "
          f"{policy.info['step']}; this episode: return {episode_return:.0f}, {len(frames)} frames")
    display(Image(data=frames_to_gif(frames, fps=15, scale=0.6), format="gif"))
else:
    print("no saved actor for the best Hopper run in this checkout")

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
# ## Summary and exercises
#
# 1. Rebuild the table from seeds 3–9 only: does the sign of the difference hold?
# 2. Replace the max by the mean of the last five evaluations (`run.eval_means[-5:]`); recompute
#    the intervals.
# 3. Run both algorithms on `Hopper-v5` (MuJoCo) for two seeds: is PyBullet's Hopper harder?
