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
# with the report's protocol, and understand every line of it. The task is PyBullet's
# `InvertedPendulumBulletEnv-v0` (the report's) where PyBullet installs, and MuJoCo's
# `InvertedPendulum-v5` where it does not (Colab's Python 3.13): the cell after the setup says which
# this notebook runs, and every committed result below comes from the same simulator. You will see
#
# - DDPG's pseudocode, each line beside the function that implements it;
# - the actor $\mu(s)$ and the critic $Q(s, a)$, and why each has a slowly moving target copy;
# - the Bellman target, and why a time-limit truncation still bootstraps;
# - the learning curve, the trained policy, and what the critic's logs say about the runs;
# - overestimation, DDPG's best-known failure, and what one code path's details do to the pendulum.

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
from pathlib import Path

from IPython.display import Markdown, display

from ddpg_lib import DDPG, Actor, Critic, TrainConfig, make_env, train
from ddpg_lib.core.agent import critic_parameter_groups
from ddpg_lib.core.reference import textbook_update
from ddpg_lib.experiments import load_runs
from ddpg_lib.experiments.plotting import plot_run, plot_seeds
from ddpg_lib.experiments.quick import quick_run, reduce_in_quick
from ddpg_lib.lessons.committed import cell_runs, committed_experiment
from ddpg_lib.lessons.notebook_setup import task_env
from ddpg_lib.lessons.paths import find_results_dir
from ddpg_lib.lessons.pendulum import (
    committed_answer,
    fall_lines,
    one_at_a_time_report,
    overestimation_line,
    plot_training_logs,
    protocol_line,
    seed_lines,
    wall_time_line,
)
from ddpg_lib.lessons.render import animate
from ddpg_lib.run.config import PRESETS
from ddpg_lib.run.envs import env_dims
from ddpg_lib.run.policy import load_policy
from ddpg_lib.run.run_files import RunFiles
from ddpg_lib.run.training import TrainingLoop

PENDULUM = task_env("pendulum")
env = make_env(PENDULUM)
OBS_DIM, ACT_DIM = env_dims(env)
print(f"task {PENDULUM}: observations of {OBS_DIM} numbers, actions of {ACT_DIM} in "
      f"[{env.action_space.low[0]:g}, {env.action_space.high[0]:g}]")

# %% [markdown]
# ## Actor and critic
#
# The actor is a deterministic policy $\mu(s)$: obs → 400 ReLU → 300 ReLU → act, with a tanh so that
# actions lie in $[-1, 1]$ (the agent rescales them to the action bounds). The critic $Q(s, a)$ sees the
# observation first; the action joins at the second layer: obs → 400 ReLU, concatenate $a$, → 300 ReLU
# → 1. Last layers start in $U(-3\cdot10^{-3}, 3\cdot10^{-3})$, so initial actions and values are near 0.
# Their input size is the task's observation size, printed above.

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
# The values the run uses (its `TrainConfig`):

# %%
config = TrainConfig(env_id=PENDULUM, algo="ddpg", seed=0,
                     **quick_run(total_steps=30_000, eval_every=2_000, eval_episodes=10, warmup_steps=10_000))
print(protocol_line(config))

# %% [markdown]
# **The critic's L2 weight decay, and why only on weights.** Step 2 above is where the critic is
# regularised: the DDPG paper adds L2 decay to the critic's loss, and the report keeps it
# (`critic_weight_decay`). Applied to *every* parameter (Adam's `weight_decay`, as sfujim/TD3's DDPG.py
# does), it also pulls the output layer's bias towards 0. On the pendulum a good policy earns 1 per step,
# so its values approach $1/(1-\gamma)$ (printed above), and the decay adds a steady pull on the bias that
# the TD errors must keep undoing: $Q$ is biased low throughout. Our agent decays the weight matrices only
# (the parameter groups that `DDPG.__init__` hands to the critic's Adam):

# %%
print(inspect.getsource(critic_parameter_groups))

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
# The protocol above, for the step budget above (the committed runs below go to the full budget). The
# summary prints how long it took.

# %%
run_file = Path("runs") / "lesson2_pendulum_ddpg.json"
run = train(config, run_path=run_file, overwrite=True)  # overwrite: rerunning the cell trains again
print(run.summary())

# %%
plot_run(run);

# %% [markdown]
# ## Watch the policy
#
# The run kept the actor of its best evaluation beside its run file. One noiseless episode of it,
# rendered headless (every 8th frame):

# %%
policy = load_policy(RunFiles(run_file).best_actor)
animation, episode_return = animate(policy, PENDULUM, seed=1, max_steps=reduce_in_quick(1000, 40), every=8, fps=12,
                                    scale=1.0)
if animation is not None:
    print(f"best evaluation at step {policy.info['step']}; this episode: return {episode_return:.0f}")
    display(animation)

# %% [markdown]
# ## The full protocol: the committed runs
#
# `python -m ddpg_lib reproduce table1` ran DDPG for the full budget on three seeds, on each simulator;
# the run files are in `results/runs/`. The first line below says which simulator's runs this notebook
# shows (the one it trains on). Set `RERUN = True` to train this simulator's pendulum runs again into
# `my_results/` and show those instead (the last line gives how long each committed run took).

# %%
RERUN = False
if RERUN:
    from ddpg_lib.experiments import reproduce
    from ddpg_lib.run.tasks import simulator_of

    reproduce("table1", simulator=simulator_of(PENDULUM), env_id=PENDULUM, out_dir="my_results")
runs = load_runs("my_results" if RERUN else find_results_dir())
table1 = committed_experiment("table1", PENDULUM, runs)
committed = cell_runs(table1, runs, "pendulum", "ddpg")
display(Markdown(seed_lines(committed) + "\n\n" + wall_time_line(committed, "Each committed run")))
if committed:
    plot_seeds({f"{committed[0].config['env_id']}, DDPG, committed runs": {"DDPG": committed}});

# %% [markdown]
# ## After the first 1000: the critic's logs
#
# The training log records, every `log_every` steps, the mean $Q(s, a)$ of the sampled batches, the critic loss
# and the length of the training episodes. The first line counts the seeds that reached 1000 and then
# fell for good; a line per such seed follows.

# %%
plot_training_logs(committed, gamma=config.gamma);
display(Markdown(fall_lines(committed)))

# %% [markdown]
# What the logs show, and what they do not. Where a seed falls, the fall comes while $Q$ is still
# climbing: with a small $\tau$ the targets trail by many updates, and a policy that balances to the
# limit keeps raising the values the critic must fit, so the critic loss grows over the run and keeps
# growing after the fall. Meanwhile the buffer fills with the near-identical states of balancing
# episodes, and the critic is asked to rank actions in states where every action has looked good. The
# logs show these together; they do not isolate a single cause, and the report's own curve (its
# Figure 2) does not show the pendulum after its first 1000.
#
# **Overestimation.** Every reward here is at most 1, so no policy's value can exceed
# $\sum_t \gamma^t = 1/(1-\gamma)$, the dotted line in the mean-Q panel:

# %%
display(Markdown(overestimation_line(committed, gamma=config.gamma)))

# %% [markdown]
# A critic whose values exceed what any policy can earn is *overestimating*: the actor climbs
# $\nabla_a Q$ towards actions whose values are too high, the target $y = r + \gamma Q'(s', \mu'(s'))$
# then bootstraps from those same too-high values, and the error feeds itself. This is DDPG's
# best-known failure, and it is what TD3 (Fujimoto et al., 2018) was built against: its clipped double
# Q-learning takes the smaller of two critics' estimates in the target, and it delays and smooths the
# actor's updates.
#
# ## The td3-repo preset: five details at once
#
# The report most likely ran sfujim/TD3's `DDPG.py`, which differs from our defaults in a handful of
# details; the `td3-repo` preset sets them all (README: "The td3-repo preset"). One of them,
# `critic_decay_biases`, is the weight decay on the critic's biases too. The preset's fields, and the
# committed DDPG runs under the whole preset, seed by seed:

# %%
print("td3-repo:", PRESETS["td3-repo"])
preset = committed_experiment("td3repo", PENDULUM, runs)
preset_runs = cell_runs(preset, runs, "pendulum", "ddpg")
display(Markdown(seed_lines(preset_runs)))

# %% [markdown]
# The preset changes all of these at once, so a difference here cannot be pinned on the bias decay.
# The one-at-a-time grid switches each detail on alone (from our defaults) and off alone (from the whole
# preset), at a shorter budget, on the same three seeds. It was run first on DDPG + PER, where the
# question is whether a run leaves the trap that lesson 3 is about (an evaluation at or above the
# threshold of the table's last column):

# %%
onebyone_per = committed_experiment("td3repo_onebyone", PENDULUM, runs)
display(Markdown(one_at_a_time_report(onebyone_per, runs, threshold=100, goal="leave the trap")))

# %% [markdown]
# Whatever the verdict above says the bias decay does to DDPG + PER, it says nothing yet about DDPG: a
# detail can free a trapped algorithm and still cost one that balances. The same grid run on DDPG answers
# that — which detail, if any single one, costs DDPG its 1000:

# %%
onebyone_ddpg = committed_experiment("td3repo_onebyone_ddpg", PENDULUM, runs)
display(Markdown(one_at_a_time_report(onebyone_ddpg, runs, threshold=1000, goal="reach 1000")))

# %% [markdown]
# ## Summary
#
# - DDPG (the pseudocode above) learns $Q$ by regression on a Bellman target built from slowly moving
#   target networks, and improves $\mu$ by following $\nabla_a Q$; only true terminal states stop
#   bootstrapping.
# - The committed runs (lines above) say how often the pendulum reaches 1000 and whether it stays there;
#   single evaluations swing by hundreds, which is why the report's metric (the max over evaluations)
#   flatters every method.
# - A critic's mean $Q$ above $1/(1-\gamma)$ is overestimation, the failure TD3 was designed against.
# - A preset that changes several details at once cannot say which of them matters; the one-at-a-time
#   grids can, one algorithm at a time. They need not agree: a detail that frees DDPG + PER from its
#   trap (lesson 3) can cost DDPG its 1000, and the verdicts above say which details do what to each.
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
#    (`python -m ddpg_lib reproduce ablation`) has this cell on three seeds: the collapsed block under
#    this exercise prints what they did.
#
# </details>

# %%
ablation = committed_experiment("ablation", PENDULUM, runs)
display(Markdown(committed_answer("What the committed runs did (DDPG, warmup_steps=0)",
                                  {"warmup_steps=0": cell_runs(ablation, runs, "pendulum", "ddpg", warmup_steps=0),
                                   "defaults": cell_runs(ablation, runs, "pendulum", "ddpg", warmup_steps=10_000)})))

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
#    ablation has this cell on three seeds too; the block under this exercise prints what they did.
#
# </details>

# %%
display(Markdown(committed_answer("What the committed runs did (DDPG, batch_norm=True)",
                                  {"batch_norm=True": cell_runs(ablation, runs, "pendulum", "ddpg", batch_norm=True)})))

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
