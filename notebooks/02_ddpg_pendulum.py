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
# # 2. DDPG on the inverted pendulum
#
# [![Open in Colab](https://colab.research.google.com/assets/colab-badge.svg)](https://colab.research.google.com/github/ddpg-per/ddpg-per/blob/main/notebooks/02_ddpg_pendulum.ipynb)
#
# **Goal.** Train Deep Deterministic Policy Gradient (Lillicrap et al., 2016) on the inverted pendulum
# with the report's protocol, and understand every line of it. The live run trains on PyBullet's
# `InvertedPendulumBulletEnv-v0` (the report's task) where PyBullet installs, and on MuJoCo's
# `InvertedPendulum-v5` where it does not (Colab's Python 3.13); the cell after the setup says which.
# Every section of committed results shows the runs of **both** simulators side by side, because they
# differ, and the difference is one of the lesson's findings. You will see
#
# - DDPG's pseudocode, each line beside the function that implements it;
# - the actor $\mu(s)$ and the critic $Q(s, a)$, and why each has a slowly moving target copy;
# - the Bellman target, the critic's weight decay, and why a time-limit truncation still bootstraps;
# - a live run, the trained policy, and the committed full-length runs of both simulators;
# - what the critic's logs say: overestimation on PyBullet, underestimation on MuJoCo;
# - which of the `td3-repo` preset's details costs DDPG its 1000, one detail at a time.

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
import inspect
from pathlib import Path

import numpy as np
from IPython.display import Markdown, display

from ddpg_lib import DDPG, Actor, Critic, TrainConfig, make_env, train
from ddpg_lib.core.reference import textbook_update
from ddpg_lib.experiments import load_runs, markdown_table
from ddpg_lib.experiments.plotting import plot_run, plot_seeds
from ddpg_lib.experiments.quick import quick_run, reduce_in_quick
from ddpg_lib.lessons.committed import both_simulators, cell_runs
from ddpg_lib.lessons.ddpg import one_at_a_time_cells, plot_training_logs, reach_rows, run_rows
from ddpg_lib.lessons.notebook_setup import task_env
from ddpg_lib.lessons.paths import find_results_dir
from ddpg_lib.lessons.render import animate
from ddpg_lib.run.config import PRESETS
from ddpg_lib.run.envs import env_dims
from ddpg_lib.run.policy import load_policy
from ddpg_lib.run.run_files import RunFiles
from ddpg_lib.run.tasks import simulator_of
from ddpg_lib.run.training import TrainingLoop

PENDULUM = task_env("pendulum")
SIMULATOR = simulator_of(PENDULUM)  # "pybullet" or "mujoco": the one this kernel trains on
SIM_NAMES = {"pybullet": "PyBullet", "mujoco": "MuJoCo"}
env = make_env(PENDULUM)
OBS_DIM, ACT_DIM = env_dims(env)
print(f"task {PENDULUM} ({SIM_NAMES[SIMULATOR]}): observations of {OBS_DIM} numbers, actions of {ACT_DIM} in "
      f"[{env.action_space.low[0]:g}, {env.action_space.high[0]:g}]")

# %% [markdown]
# ## Actor and critic
#
# The actor is a deterministic policy $\mu(s)$: obs → 400 ReLU → 300 ReLU → act, with a tanh so that
# actions lie in $[-1, 1]$ (the agent rescales them to the action bounds). The critic $Q(s, a)$ sees the
# observation first; the action joins at the second layer: obs → 400 ReLU, concatenate $a$, → 300 ReLU
# → 1. Last layers start in $U(-3\cdot10^{-3}, 3\cdot10^{-3})$, so initial actions and values are near 0.
# Their input size is the task's observation size, printed above (5 on PyBullet, 4 on MuJoCo).

# %%
print(Actor(OBS_DIM, ACT_DIM))
print(Critic(OBS_DIM, ACT_DIM))

# %% [markdown]
# Reading the printout: each `Linear(in, out)` is one layer, `ReLU()` and `Tanh()` its activation. The
# `Identity()` slots are where batch normalisation goes when `batch_norm=True` (the DDPG paper's
# low-dimensional setup; off in the report's protocol, so they pass the input through). In the critic,
# `obs_layer` is obs → 400; the second layer is split in two, `joint_obs` (400 → 300) and
# `joint_action` (act → 300, no bias), whose sum is one linear layer on the concatenation
# $[h(s), a]$: $W_h h + W_a a + b$. `out` is 300 → 1. `DirectSequential` is `nn.Sequential` with one
# speed trick ([`ddpg_lib/core/speedups.py`](https://github.com/ddpg-per/ddpg-per/blob/main/ddpg_lib/core/speedups.py)):
# it calls each layer's `forward` itself and skips the `Identity` slots. The same actor in the plain
# form of the text:

# %%
import torch.nn as nn

plain_actor = nn.Sequential(nn.Linear(OBS_DIM, 400), nn.ReLU(), nn.Linear(400, 300), nn.ReLU(),
                            nn.Linear(300, ACT_DIM), nn.Tanh())
print(plain_actor)
print("parameters:", sum(p.numel() for p in plain_actor.parameters()), "plain,",
      sum(p.numel() for p in Actor(OBS_DIM, ACT_DIM).parameters()), "ddpg_lib.Actor")

# %% [markdown]
# ## The algorithm
#
# DDPG (Lillicrap et al., 2016, Algorithm 1) in our notation, each line with the function that does it.
# The paper loops over episodes and the steps inside them; our loop counts environment steps (the
# budget is a number of steps) and restarts episodes inside it, which is the same loop flattened.
#
# 1. Create the critic $Q(s, a)$ and the actor $\mu(s)$ with random weights, and target copies
#    $Q' \leftarrow Q$, $\mu' \leftarrow \mu$. — `DDPG.__init__`
# 2. Create an empty replay buffer $R$. — `make_buffer` (`ddpg_lib/run/training.py`)
# 3. For every environment step $t$:
#    1. **act**: $a_t = \mathrm{clip}(\mu(s_t) + \varepsilon_t)$ with exploration noise $\varepsilon_t$;
#       during the first `warmup_steps`, a uniformly random action instead (ours, not the paper's: see
#       the README's ablation). — `TrainingLoop.act`, `DDPG.act`
#    2. **step** the environment: reward $r_t$, next state $s_{t+1}$, and whether the episode
#       *terminated* ($d_t = 1$: the pole fell) or was *truncated* (the time limit). — `env.step`
#    3. **store** $(s_t, a_t, r_t, s_{t+1}, d_t)$ in $R$. — `TrainingLoop.store`
#    4. **learn** (after the warm-up): sample a minibatch of $B$ transitions from $R$ and update the
#       networks — the four steps of the next section. — `TrainingLoop.learn`, `textbook_update`
#    5. **end the episode** if it terminated or was truncated: reset the noise and the environment.
#       — `TrainingLoop.end_episode`
#    6. every `eval_every` steps, **evaluate** the actor without noise (not part of the algorithm: how
#       we measure it). — `TrainingLoop.evaluate`
#
# The training loop does line 3 in one method, shown here once:

# %%
print(inspect.getsource(TrainingLoop.advance))

# %% [markdown]
# ## One update, four steps
#
# For a minibatch $(s_i, a_i, r_i, s'_i, d_i)$ with $d_i = 1$ only for a true terminal state:
#
# 1. **Bellman target** from the target networks: $y_i = r_i + \gamma (1 - d_i)\, Q'(s'_i, \mu'(s'_i))$
# 2. **Critic step** on $L_Q = \frac{1}{B}\sum_i w_i \left(y_i - Q(s_i, a_i)\right)^2$ ($w_i = 1$ for uniform
#    replay; lesson 3's prioritized replay sets them)
# 3. **Actor step** on $L_\mu = -\frac{1}{B}\sum_i Q(s_i, \mu(s_i))$, whose gradient is the deterministic
#    policy gradient $\nabla_\theta J \approx \frac{1}{B}\sum_i \nabla_a Q(s_i, a)\rvert_{a=\mu(s_i)}
#    \nabla_\theta \mu(s_i)$
# 4. **Soft target updates** $\theta' \leftarrow \tau\theta + (1-\tau)\theta'$ for both networks: the
#    targets trail the learned networks by about $1/\tau$ updates, which keeps $y_i$ from chasing itself.
#
# It returns $\delta_i = y_i - Q(s_i, a_i)$ (lesson 3 turns these into priorities) and the losses. Here is
# `textbook_update` from `ddpg_lib/core/reference.py`: the same four steps, in the same order, with PyTorch's
# plain `zero_grad()`, `backward()` and `step()`:

# %%
print(inspect.getsource(textbook_update))

# %% [markdown]
# Training calls `DDPG.update`, which computes the same update (a test holds the two equal) with the CPU
# speed tricks of [`ddpg_lib/core/speedups.py`](https://github.com/ddpg-per/ddpg-per/blob/main/ddpg_lib/core/speedups.py)
# and its checks ([`ddpg_lib/core/agent.py`](https://github.com/ddpg-per/ddpg-per/blob/main/ddpg_lib/core/agent.py)).
# The values the live run uses (its `TrainConfig`; the committed runs differ only in `total_steps`):

# %%
config = TrainConfig(env_id=PENDULUM, algo="ddpg", seed=0,
                     **quick_run(total_steps=30_000, eval_every=2_000, eval_episodes=10, warmup_steps=10_000))
for name in ("gamma", "tau", "actor_lr", "critic_lr", "critic_weight_decay", "batch_size", "noise_std",
             "buffer_size", "total_steps", "warmup_steps", "eval_every", "eval_episodes", "log_every"):
    print(f"{name:>20} = {getattr(config, name):,}")
print(f"{'1 / (1 - gamma)':>20} = {1 / (1 - config.gamma):.0f}")

# %% [markdown]
# **The critic's L2 weight decay, and what it does to $Q$.** Step 2 is where the critic is regularised:
# the DDPG paper adds an L2 penalty to the critic, and the report keeps it. Adam's `weight_decay`
# $\lambda$ (`critic_weight_decay` above) adds $\lambda\theta$ to the gradient of each decayed
# parameter $\theta$. What that does to $Q$ shows on the output layer, $Q(s, a) = w^\top h + b$, with
# $h \ge 0$ the last ReLU layer's output and $\delta_i = y_i - Q(s_i, a_i)$ as above:
#
# - the bias $b$ adds the same constant to every value. Its gradient is
#   $\partial L_Q / \partial b = -\frac{2}{B}\sum_i \delta_i$; decayed, it is
#   $-\frac{2}{B}\sum_i \delta_i + \lambda b$, zero on average only where the mean TD error is
#   $\bar\delta = \lambda b / 2$. A decayed bias settles where the critic sits, on average, $\lambda b/2$
#   **below** its targets ($\bar\delta > 0$): the decay pulls $Q$ towards 0. (A persistent
#   $\bar\delta = c$ at every state is a critic that fits the values of a reward smaller by $c$.)
# - the weights are pulled the same way: for each unit $j$ of the last layer,
#   $\frac{1}{B}\sum_i \delta_i h_{ij} = \lambda w_j / 2$, and the layers below are decayed too. So
#   decaying the weight matrices *also* shrinks $Q$. Decaying the weights only, as our agent does (the
#   parameter groups printed below), leaves one parameter free, $b$, which shifts all values at once;
#   sfujim/TD3's `DDPG.py` gives Adam's `weight_decay` to every parameter, biases included
#   (`critic_decay_biases=True` here).
#
# How strong is the bias's pull? $\lambda b / 2 = 0.01 \cdot 100 / 2 = 0.5$ only if $b$ alone carried a
# value near $1/(1-\gamma) = 100$; at the values the runs actually log it is far less. Whether decaying
# the bias leaves $Q$ low in the runs is a question for their logs: the last section answers it, on
# PyBullet.

# %%
fresh = DDPG(OBS_DIM, ACT_DIM, env.action_space.low, env.action_space.high)  # the report's AgentConfig()
names = {id(p): name for name, p in fresh.critic.named_parameters()}
for group in fresh.critic_opt.param_groups:
    print(f"Adam weight_decay {group['weight_decay']}:", ", ".join(names[id(p)] for p in group["params"]))

# %% [markdown]
# **Why truncation still bootstraps.** Episodes stop at a time limit. That is a limit of the
# experiment, not of the world: the pole would keep balancing. So `advance` stores `terminated` (the pole
# fell) as $d_i$, never `truncated` — look at its `self.store(...)` line above — and a transition at the
# time limit keeps its $\gamma Q'(s', \mu'(s'))$.
#
# **Exploration.** DDPG's policy is deterministic, so exploration comes from noise added to the
# action: the report uses uncorrelated Gaussian noise per step (`noise_std` above; `noise="ou"` gives the
# original paper's Ornstein–Uhlenbeck process).
#
# ## Train
#
# The protocol above with seed 0 for 30,000 steps: 10,000 of uniformly random actions, then 20,000 of
# learning, a third of a committed run's 100,000 (2,000 in quick mode). The committed runs have the same
# settings, seed 0 among them, but once learning starts a live run need not repeat the committed seed 0
# step for step (floating-point rounding differs between CPUs and library versions, and training
# amplifies small differences): read it as one more seed. What it shows at this budget depends on the
# simulator. On PyBullet the committed seeds first reach 1000 at 28,000–40,000 steps, so a 30,000-step
# run may just get there (seed 0 does, at 28,000). On MuJoCo they first reach it at 66,000–84,000 steps:
# the live MuJoCo run has **not** got there yet, and its curve stays far below 1000. The committed
# section below draws the live run beside the full runs of both simulators.

# %%
print(f"Training {config.total_steps:,} steps on {PENDULUM}: about 2 minutes on a free 2-core CPU, several times "
      "that on a busy one")
run_file = Path("runs") / "lesson2_pendulum_ddpg.json"
run = train(config, run_path=run_file, overwrite=True)  # overwrite: rerunning the cell trains again
print(run.summary())

# %%
plot_run(run);

# %% [markdown]
# ## Watch the policy
#
# The run kept the actor of its best evaluation beside its run file. One noiseless episode of it,
# rendered headless (every 8th frame). On MuJoCo, at this budget, that actor does not balance for long:
# the first line says when its best evaluation was and what this episode returned.

# %%
print("Rendering one noiseless episode of up to 1,000 steps: about 10 seconds")
policy = load_policy(RunFiles(run_file).best_actor)
animation, episode_return = animate(policy, PENDULUM, seed=1, max_steps=reduce_in_quick(1000, 40), every=8, fps=12,
                                    scale=1.0)
if animation is not None:
    print(f"best evaluation at step {policy.info['step']:,}; this episode: return {episode_return:.0f}")
    display(animation)

# %% [markdown]
# ## The full protocol: the committed runs
#
# `python -m ddpg_lib reproduce table1` ran DDPG (and DDPG + PER, lesson 3) for the full 100,000 steps on
# three seeds, and `reproduce table1 --simulator mujoco` did the same on MuJoCo (`table1_mujoco`); the run
# files are in `results/runs/`. The first two lines say whether each simulator's runs are all committed.
# The figure has PyBullet left and MuJoCo right, with the live run in its own simulator's panel; the
# table has one row per seed. Set `RERUN = True` to train this kernel's simulator's pendulum runs again
# into `my_results/` (six 100,000-step runs, DDPG and DDPG + PER) and show its DDPG runs in place of the
# committed ones.

# %%
RERUN = False
runs = load_runs(find_results_dir())
table1 = both_simulators("table1", runs)
ddpg = {SIM_NAMES[sim]: cell_runs(experiment, runs, "pendulum", "ddpg") for sim, experiment in table1.items()}
if RERUN:
    from ddpg_lib.experiments import reproduce

    print("Training six 100,000-step pendulum runs, two at a time: about an hour on a 2-core CPU")
    reproduce("table1", simulator=SIMULATOR, env_id=PENDULUM, out_dir="my_results")
    ddpg[SIM_NAMES[SIMULATOR]] = cell_runs(table1[SIMULATOR], load_runs("my_results"), "pendulum", "ddpg")
live = {f"live run (seed 0, {config.total_steps:,} steps)": [run]}
plot_seeds({f"{name}: DDPG, {'my_results' if RERUN and name == SIM_NAMES[SIMULATOR] else 'committed'} runs":
            {"100,000-step runs": members, **(live if name == SIM_NAMES[SIMULATOR] else {})}
            for name, members in ddpg.items()});
display(Markdown(markdown_table(run_rows(ddpg, gamma=config.gamma))))
for name, members in ddpg.items():
    if members:
        print(f"{name}: each run took {min(r.wall_time for r in members) / 60:.0f}–"
              f"{max(r.wall_time for r in members) / 60:.0f} minutes (its run file's wall_time)")
pybullet, mujoco = ddpg["PyBullet"], ddpg["MuJoCo"]
if len(pybullet) == len(mujoco) == 3 and not RERUN:  # the claims below, checked on the committed runs
    assert all(r.best == 1000 for r in pybullet + mujoco)
    assert all(28_000 <= r.first_step_reaching(1000) <= 40_000 and r.final < 200 for r in pybullet)
    assert all(66_000 <= r.first_step_reaching(1000) <= 84_000 and r.final == 1000 for r in mujoco)

# %% [markdown]
# **What to look at.** Every seed reaches 1000 on both simulators; what differs is when, and what
# comes after.
#
# - **On PyBullet** every seed first reaches 1000 at 28,000–40,000 steps and has left it for good by
#   60,000 (the last evaluation at 1000, column "last 1000 at"); the final evaluations are below 200.
#   Table 1's metric, the best evaluation, reads 1000 all the same: it cannot see a fall.
# - **On MuJoCo** every seed first reaches 1000 later, at 66,000–84,000 steps, and evaluates at 1000 at
#   the end, though not at every evaluation in between.
# - **The live run** is one more seed, drawn in its simulator's panel. On MuJoCo it stops long before
#   the first 1000, which comes after 66,000 steps, beyond this lesson's budget; the committed runs (or
#   `RERUN`) show the rest.
#
# ## After the first 1000: the critic's logs
#
# The training log records, every `log_every` = 1,000 steps, the mean $Q(s, a)$ of the sampled
# batches, the critic loss and the mean length of the training episodes (which carry exploration
# noise). One column per simulator, PyBullet left:

# %%
plot_training_logs(ddpg, gamma=config.gamma);
if len(pybullet) == len(mujoco) == 3 and not RERUN:  # the claims below, checked on the committed runs
    def at(r, key, step):
        return r.log[key][r.log["step"].index(step)]

    def worth(r):  # (1 - gamma^L) / (1 - gamma), L the length of the last training episodes
        return (1 - config.gamma ** r.log["episode_length_mean"][-1]) / (1 - config.gamma)

    for r in pybullet:
        last = max(s for s, m in zip(r.eval_steps, r.eval_means) if m >= 1000)
        fall = min(s for s, m in zip(r.eval_steps, r.eval_means) if s > last and m < 500)
        assert 50_000 <= last < fall <= 68_000 and max(r.eval_means[r.eval_steps.index(fall):]) < 500
        assert r.log["critic_loss"][-1] > at(r, "critic_loss", fall) and r.log["episode_length_mean"][-1] < 300
        assert r.log["mean_q"][-1] > worth(r)  # above what its own episodes are worth
    assert max(np.nanmax(r.log["mean_q"]) for r in pybullet) > 100  # NaN: no update yet in the warm-up
    assert max(at(r, "mean_q", 60_000) for r in mujoco) < min(at(r, "mean_q", 60_000) for r in pybullet)
    assert max(r.log["critic_loss"][-1] for r in mujoco) < min(r.log["critic_loss"][-1] for r in pybullet)
    assert all(r.log["mean_q"][-1] < 60 and r.final == 1000 for r in mujoco)

# %% [markdown]
# **What the logs show, and what they do not.** On both simulators the mean $Q$ climbs slowly and
# almost steadily through the whole run, as soft targets predict. Roughly: with $\tau = 0.001$ the
# targets trail the learned networks by about $1/\tau = 1{,}000$ updates, so the 90,000 updates of a run
# are about 90 Bellman backups, and 90 backups of a reward of 1 build a value of at most
# $(1-\gamma^{90})/(1-\gamma) \approx 60$, not 100.
#
# - **On PyBullet** each seed falls from 1000 (between 50,000 and 68,000 steps) while its mean $Q$ is
#   still climbing, the critic loss keeps growing after the fall, and the training episodes shrink to
#   a few hundred steps or fewer.
# - **On MuJoCo** the mean $Q$ climbs more slowly, no seed falls, and the critic loss ends lower.
#
# The usual suspects for the fall — targets that lag a rising value, a buffer filling with the
# near-identical states of balancing episodes — are present on both simulators, and only PyBullet's runs
# fall: these logs do not isolate its cause. (The report's own pendulum curve, its Figure 2, does not
# show what came after its first 1000.)
#
# **Overestimation, and underestimation.** Every reward is at most 1, so no policy is worth more than
# $\sum_t \gamma^t = 1/(1-\gamma) = 100$, the dotted line. The table above has, per seed, the peak and
# last mean $Q$, and the length $L$ of the last training episodes with the value
# $(1-\gamma^L)/(1-\gamma)$ of such an episode from its first state: a rough yardstick (the batches hold
# states from the whole run, and training episodes carry noise).
#
# - **On PyBullet the critic overestimates.** At the end every seed's mean $Q$ is above what its own
#   episodes are worth, and one seed goes above 100, more than any policy can earn.
# - **On MuJoCo it underestimates.** The noiseless policies balance every evaluation episode to the
#   limit; a pole that keeps balancing is worth close to 100 at every step (truncation bootstraps), yet
#   the mean $Q$ ends near half of that, still climbing (the 60 of the soft-target estimate above).

# %% [markdown]
# Overestimation feeds itself: the actor climbs $\nabla_a Q$ towards actions whose values are too high,
# the target $y = r + \gamma Q'(s', \mu'(s'))$ then bootstraps from those same values, and the error
# grows. It is DDPG's best-known failure, and what TD3 (Fujimoto et al., 2018) was built against: its
# clipped double Q-learning takes the smaller of two critics' estimates in the target, and it delays
# and smooths the actor's updates. The actor uses only $\nabla_a Q$, how $Q$ ranks nearby actions, not
# its level: a critic that is too low everywhere can still rank actions well, which is consistent with
# MuJoCo's runs reaching 1000, and ending there, with a critic at about half the true value.
#
# ## The td3-repo preset: five details at once
#
# The report most likely ran sfujim/TD3's `DDPG.py`, which differs from our defaults in a handful of
# details; the `td3-repo` preset sets them all (README: "The td3-repo preset"). One of them,
# `critic_decay_biases`, is the weight decay on the critic's biases too. The preset's fields, and the
# committed DDPG runs under the whole preset, 100,000 steps, on both simulators:

# %%
print("td3-repo:", PRESETS["td3-repo"])
td3repo = both_simulators("td3repo", runs)
preset = {SIM_NAMES[sim]: cell_runs(experiment, runs, "pendulum", "ddpg") for sim, experiment in td3repo.items()}
display(Markdown(markdown_table(run_rows(preset, gamma=config.gamma))))
if len(preset["PyBullet"]) == len(preset["MuJoCo"]) == 3:  # the claims below
    assert all(r.best < 1000 for r in preset["PyBullet"])
    assert all(46_000 <= r.first_step_reaching(1000) <= 58_000 and r.final == 1000 for r in preset["MuJoCo"])
    if len(mujoco) == len(pybullet) == 3 and not RERUN:  # the last paragraph before the summary
        assert all(p.log["mean_q"][-1] > d.log["mean_q"][-1] for p, d in zip(preset["MuJoCo"], mujoco))
        assert all(p.log["mean_q"][-1] < min(d.log["mean_q"][-1], worth(p)) for p, d in zip(preset["PyBullet"],
                                                                                             pybullet))

# %% [markdown]
# **On PyBullet** the whole preset costs DDPG its 1000: no seed reaches it. **On MuJoCo** it does not:
# every seed reaches 1000, earlier than with the defaults (46,000–58,000 steps against 66,000–84,000),
# and is at 1000 at the end. The preset changes five details at once, so neither result can be pinned
# on the bias decay. The one-at-a-time grid switches each detail on alone (from our defaults) and off
# alone (from the whole preset), on the same three seeds, at 40,000 steps. That budget answers the
# question on PyBullet, where the defaults reach 1000 by 40,000 steps on every seed; on MuJoCo, where
# even the defaults first reach it at 66,000, it would not, and the grid's MuJoCo twin is not run (the
# second line below says so). The same grid exists for DDPG + PER (`td3repo_onebyone`, PyBullet), where
# the question is lesson 3's.

# %%
onebyone = both_simulators("td3repo_onebyone_ddpg", runs)
grids = {SIM_NAMES[sim]: one_at_a_time_cells(experiment, runs) for sim, experiment in onebyone.items()}
for name, cells in grids.items():
    if any(cells.values()):
        display(Markdown(f"**{name}**, DDPG, 40,000 steps: the best evaluation of each seed\n\n"
                         + markdown_table(reach_rows(cells))))
grid = grids["PyBullet"]
if all(len(members) == 3 for members in grid.values()):  # the verdict below, checked
    def reached(label):
        return sum(r.best >= 1000 for r in grid[label])

    assert reached("defaults") == 3 and reached("critic_decay_biases=True alone") == 0
    assert reached("the preset without critic_decay_biases") == 0 and reached("the whole preset") == 0
    assert reached("updates_during_warmup=True alone") == 1 and reached("the preset without updates_during_warmup") == 2
    assert reached("final_init=torch alone") == 1 and max(r.best for r in grid["critic_decay_biases=True alone"]) < 500
    assert all(np.array_equal(a.eval_means, d.eval_means) for a, d in zip(grid["per_skip_newest=True alone"],
                                                                         grid["defaults"]))

# %% [markdown]
# **The verdict, on PyBullet** (40,000 steps, three seeds per cell, nine cells against the defaults):
#
# - **The bias decay alone costs DDPG its 1000 on 3 of 3 seeds**: with our defaults every seed reaches
#   1000; with `critic_decay_biases=True` alone, none does, and none comes close.
# - From the preset's side the picture differs. Switching the bias decay off from the preset does not
#   give the 1000 back (0 of 3); switching `updates_during_warmup` off does, on 2 of 3, with the bias
#   decay still on. Inside the preset, then, the detail that costs DDPG its 1000 is
#   `updates_during_warmup` (alone, 1 of 3 reach 1000), the only detail that costs it both ways; the
#   bias decay costs it when added to our defaults, not when removed from the preset: the details
#   interact. `final_init=torch` alone reaches 1000 on 1 of 3.
# - `per_skip_newest` is a detail of the prioritized buffer, which DDPG does not have: its runs equal
#   the defaults' evaluation for evaluation.
#
# With three seeds each count is weak evidence: even 3 of 3 against 0 of 3 is a Fisher exact
# $p = 0.10$ on its own, and with nine cells compared with the defaults, one of them moving by a seed or
# two is what chance alone can do. The bias decay's 0 of 3 stands out because no seed comes near 1000.
#
# **What the logs say about the bias decay.** The argument at the top of the lesson predicts a critic
# pulled low. The same two cells, on PyBullet, seed by seed:

# %%
rows = []
for label in ("defaults", "critic_decay_biases=True alone"):
    for r in grid[label]:
        log = r.log
        rows.append({"": label, "seed": r.seed,
                     **{f"mean Q at {s // 1000}k": f"{log['mean_q'][log['step'].index(s)]:.1f}"
                        for s in (20_000, 30_000, 40_000)},
                     "mean abs(δ) at 40k": f"{log['mean_abs_td'][log['step'].index(40_000)]:.2f}",
                     "last episodes (steps)": f"{log['episode_length_mean'][-1]:.0f}", "best": f"{r.best:.0f}"})
display(Markdown(markdown_table(rows)))
if len(grid["defaults"]) == len(grid["critic_decay_biases=True alone"]) == 3:  # the paragraph below, checked
    def q_at(r, step):
        return r.log["mean_q"][r.log["step"].index(step)]

    for plain, decayed in zip(grid["defaults"], grid["critic_decay_biases=True alone"]):
        assert q_at(decayed, 20_000) > q_at(plain, 20_000) and q_at(decayed, 30_000) > q_at(plain, 30_000)
        assert abs(q_at(decayed, 40_000) - q_at(plain, 40_000)) < 3 and q_at(decayed, 40_000) < 26
        assert decayed.log["mean_abs_td"][-1] < plain.log["mean_abs_td"][-1]
        assert decayed.log["episode_length_mean"][-1] < plain.log["episode_length_mean"][-1] / 2

# %% [markdown]
# On PyBullet the logs say otherwise. The bias-decay runs log a *higher* mean $Q$ than the defaults at
# 20,000 and 30,000 steps on every seed, and about the same at 40,000, while their policies balance for
# far shorter episodes. Their TD errors are smaller, not larger, and at a mean $Q$ of about 25 the bias's
# pull $\lambda b / 2$ would be at most 0.13 even if $b$ carried all of $Q$. So in these runs the bias
# decay does not show up as a critic biased low: it costs the policy its 1000 by a route these logs do
# not isolate. There are no bias-decay-alone runs on MuJoCo. The whole preset, bias decay included,
# points both ways (the two 100,000-step tables above): on MuJoCo it ends with a *higher* mean $Q$ than
# the defaults on every seed, and reaches 1000; on PyBullet a *lower* one, below what its own episodes
# are worth. With five details changed at once, neither comparison isolates the bias decay.

# %% [markdown]
# ## Summary
#
# - DDPG (the pseudocode above) learns $Q$ by regression on a Bellman target built from slowly moving
#   target networks, and improves $\mu$ by following $\nabla_a Q$; only true terminal states stop
#   bootstrapping.
# - On both simulators DDPG reaches 1000 on every seed. On PyBullet it gets there by 40,000 steps and
#   then falls for good; on MuJoCo it gets there later (66,000–84,000) and is there at the end. The
#   report's metric, the best evaluation, reads 1000 for both and hides the difference.
# - The critic's mean $Q$ climbs through the whole run on both simulators. On PyBullet it ends above
#   what the policy earns, one seed above $1/(1-\gamma)$: overestimation, the failure TD3 was designed
#   against. On MuJoCo it ends near half of what the policy earns: underestimation, without a fall.
# - L2 weight decay pulls $Q$ towards 0 through every decayed parameter, the weight matrices included.
#   On PyBullet decaying the biases too, on top of our defaults, costs DDPG its 1000 on 3 of 3 seeds at
#   40,000 steps, without a lower logged mean $Q$; inside the td3-repo preset, `updates_during_warmup`
#   is what costs it.
# - A preset that changes several details at once cannot say which of them matters; the one-at-a-time
#   grid says what each detail does from each side, on the simulator it was run on (PyBullet), and the
#   two sides can disagree: the details interact. On MuJoCo the whole preset does not cost DDPG its
#   1000.
#
# ## Exercises
#
# 1. The first `warmup_steps` act uniformly at random. Train DDPG without the warm-up
#    (`warmup_steps=0`) as above. Does it still reach 1000, and does it stay there longer? *Hint:*
#    `TrainConfig(..., warmup_steps=0)`; compare `run.eval_means` with the run above, and remember one
#    seed is an anecdote.
#
# <details><summary>Solution</summary>
#
#    Without the warm-up the first transitions come from the untrained actor plus noise, a narrower
#    spread of states than uniform actions give, and learning starts at once. The committed ablation
#    (`python -m ddpg_lib reproduce ablation`) has this cell on three seeds on PyBullet; on MuJoCo only
#    the ablation's default cells are run (the line above the block says which runs are missing). The
#    collapsed block under this exercise has each seed's first and last 1000 and its final evaluation.
#
# </details>

# %%
ablation = both_simulators("ablation", runs)
rows = []
for sim, experiment in ablation.items():
    rows += run_rows({f"{SIM_NAMES[sim]}, warmup_steps=0": cell_runs(experiment, runs, "pendulum", "ddpg",
                                                                      warmup_steps=0),
                      f"{SIM_NAMES[sim]}, defaults": cell_runs(experiment, runs, "pendulum", "ddpg",
                                                                warmup_steps=10_000, batch_norm=False)})
display(Markdown("<details><summary>What the committed runs did (DDPG, warmup_steps=0 and the defaults)</summary>"
                 "\n\n" + markdown_table(rows) + "\n</details>"))

# %% [markdown]
# 2. Mask the bootstrap with `terminated or truncated` instead (edit a copy of the loop). On the
#    pendulum, which transitions change, and why does it matter for long balancing episodes? *Hint:*
#    which transition of an episode that balances to the time limit has `truncated` true, and what is
#    its target then?
#
# <details><summary>Solution</summary>
#
#    Only the last transition of each episode that reaches the time limit changes: it is marked
#    terminal, so its target becomes $r$ instead of $r + \gamma Q'$. A balancing pole at the limit is
#    in the same state as one step earlier, so the critic is taught two different values for the same
#    state; the better the policy (the more episodes end at the limit), the more such transitions there
#    are, and the more the critic underestimates exactly the states a good policy visits.
#
# </details>
#
# 3. The DDPG paper used batch normalisation for low-dimensional inputs. Train with `batch_norm=True`:
#    does it change whether DDPG reaches 1000, and what it does afterwards? *Hint:* the `Identity()`
#    slots of the printout become `BatchNorm1d`; look at `run.final` as well as `run.best`.
#
# <details><summary>Solution</summary>
#
#    Batch norm normalises each layer's inputs over the minibatch (and uses running statistics when
#    acting), which matters most when observation components have very different scales. The committed
#    ablation has this cell on three seeds on PyBullet (not run on MuJoCo); the block under this
#    exercise has what they did, beside the defaults of both simulators.
#
# </details>

# %%
rows = []
for sim, experiment in ablation.items():
    rows += run_rows({f"{SIM_NAMES[sim]}, batch_norm=True": cell_runs(experiment, runs, "pendulum", "ddpg",
                                                                       batch_norm=True),
                      f"{SIM_NAMES[sim]}, defaults": cell_runs(experiment, runs, "pendulum", "ddpg",
                                                                warmup_steps=10_000, batch_norm=False)})
display(Markdown("<details><summary>What the committed runs did (DDPG, batch_norm=True and the defaults)</summary>"
                 "\n\n" + markdown_table(rows) + "\n</details>"))

# %% [markdown]
# 4. Write the Bellman target $y_i = r_i + \gamma (1 - d_i)\, Q'(s'_i, \mu'(s'_i))$ of a batch yourself.
#    The cell below checks it against what `DDPG.update` uses: the TD errors it returns are $y - Q(s, a)$.
#    *Hint:* `agent.actor_target`, `agent.critic_target` and `agent.config.gamma`; no gradients needed.
#
# <details><summary>Solution</summary>
#
# ```python
# def my_target(agent, batch):
#     with torch.no_grad():
#         next_obs = torch.as_tensor(batch.next_obs)
#         next_q = agent.critic_target(next_obs, agent.actor_target(next_obs)).squeeze(1).numpy()
#     return batch.reward + agent.config.gamma * (1.0 - batch.terminated) * next_q
# ```
#
# </details>

# %%
import copy

import numpy as np
import torch

from ddpg_lib import ReplayBuffer


def my_target(agent, batch):
    """y_i for every transition of ``batch``, as a numpy array of shape (batch size,)."""
    raise NotImplementedError  # replace this line


def check_target(target_fn):
    rng = np.random.default_rng(0)
    torch.manual_seed(0)
    low, high = env.action_space.low, env.action_space.high
    agent = DDPG(OBS_DIM, ACT_DIM, low, high)  # the report's AgentConfig()
    buffer = ReplayBuffer(256, OBS_DIM, ACT_DIM, seed=0)
    for k in range(256):  # random transitions, every tenth terminal
        buffer.add(rng.standard_normal(OBS_DIM), rng.uniform(low, high), rng.standard_normal(),
                   rng.standard_normal(OBS_DIM), k % 10 == 0)
    batch = buffer.sample(64)
    try:
        mine = np.asarray(target_fn(copy.deepcopy(agent), batch), dtype=np.float64).reshape(-1)
    except NotImplementedError:
        return print("Exercise 4: write my_target, then rerun this cell.")
    with torch.no_grad():
        q_before = agent.critic(torch.as_tensor(batch.obs), torch.as_tensor(agent.scale.to_unit(batch.action)))
    expected = agent.update(batch).td_errors + q_before.squeeze(1).numpy()  # delta = y - Q(s, a)
    assert mine.shape == expected.shape, f"expected {expected.shape[0]} targets, got {mine.shape[0]}"
    assert np.allclose(mine, expected, atol=1e-4), "compare with r + gamma * (1 - terminated) * Q'(s', mu'(s'))"
    print("Correct: your targets are the ones DDPG.update regresses on.")


check_target(my_target)
