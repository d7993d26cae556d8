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
# **Goal.** Train Deep Deterministic Policy Gradient (Lillicrap et al., 2016) on
# `InvertedPendulumBulletEnv-v0` with the report's protocol, and understand every line of its
# update. You will see
#
# - the actor $\mu(s)$ and the critic $Q(s, a)$, and why each has a slowly moving target copy;
# - the Bellman target, and why a time-limit truncation still bootstraps;
# - exploration noise, the soft target update, the learning curve;
# - the trained policy balancing the pole.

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
import inspect
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from IPython.display import Markdown, display

from ddpg_lib import DDPG, Actor, Critic, TrainConfig, train
from ddpg_lib.bootstrap import task_env
from ddpg_lib.experiments import EXPERIMENTS, group_runs, load_runs
from ddpg_lib.paths import find_results_dir
from ddpg_lib.plotting import plot_run, plot_seeds
from ddpg_lib.policy import actor_path_for, load_policy
from ddpg_lib.quick import quick_run, reduce_in_quick
from ddpg_lib.render import animate

PENDULUM = task_env("pendulum")

# %% [markdown]
# ## Actor and critic
#
# The actor is a deterministic policy $\mu(s)$: obs → 400 ReLU → 300 ReLU → act, with a tanh so that
# actions lie in $[-1, 1]$ (the agent rescales them to the action bounds). The critic $Q(s, a)$ sees the
# observation first; the action joins at the second layer: obs → 400 ReLU, concatenate $a$, → 300 ReLU
# → 1. Last layers start in $U(-3\cdot10^{-3}, 3\cdot10^{-3})$, so initial actions and values are near 0.

# %%
print(Actor(5, 1))
print(Critic(5, 1))

# %% [markdown]
# Reading the printout: each `Linear(in, out)` is one layer, `ReLU()` and `Tanh()` its activation. The
# `Identity()` slots are where batch normalisation goes when `batch_norm=True` (the DDPG paper's
# low-dimensional setup; off in the report's protocol, so they pass the input through). In the critic,
# `obs_layer` is obs → 400; the second layer is split in two, `joint_obs` (400 → 300) and
# `joint_action` (1 → 300, no bias), whose sum is one linear layer on the concatenation
# $[h(s), a]$: $W_h h + W_a a + b$. `out` is 300 → 1. `DirectSequential` is `nn.Sequential` with one
# speed trick (`ddpg_lib/speedups.py`): it calls each layer's `forward` itself and skips the `Identity`
# slots, the same arithmetic without PyTorch's per-layer call overhead. The same networks in the plain
# form of the text:

# %%
import torch.nn as nn

plain_actor = nn.Sequential(nn.Linear(5, 400), nn.ReLU(), nn.Linear(400, 300), nn.ReLU(), nn.Linear(300, 1), nn.Tanh())
print(plain_actor)
print("parameters:", sum(p.numel() for p in plain_actor.parameters()), "plain,",
      sum(p.numel() for p in Actor(5, 1).parameters()), "ddpg_lib.Actor")

# %% [markdown]
# **The critic's L2 weight decay, and why only on weights.** The DDPG paper regularises the critic with
# L2 decay $10^{-2}$; the report keeps it. Applied to *every* parameter (Adam's `weight_decay`, as
# sfujim/TD3's DDPG.py does), it also pulls the output layer's bias towards 0. On the pendulum a good
# policy earns 1 per step, so its values approach $1/(1-\gamma) = 100$, and the decay adds a steady pull
# of about $10^{-2} \times b$ on the bias that the TD errors must keep undoing: $Q$ is biased low
# throughout. Our agent decays the weight matrices only:

# %%
source = inspect.getsource(DDPG.__init__).splitlines()
start = next(k for k, line in enumerate(source) if "L2 weight decay" in line)
end = next(k for k, line in enumerate(source) if "self.critic_opt =" in line)
print("\n".join(source[start:end + 1]))

# %% [markdown]
# ## One update, four steps
#
# For a minibatch $(s_i, a_i, r_i, s'_i, d_i)$ with $d_i = 1$ only for a true terminal state:
#
# 1. **Bellman target** from the target networks: $y_i = r_i + \gamma (1 - d_i)\, Q'(s'_i, \mu'(s'_i))$
# 2. **Critic step** on $L_Q = \frac{1}{B}\sum_i w_i \left(y_i - Q(s_i, a_i)\right)^2$ ($w_i = 1$ for uniform replay)
# 3. **Actor step** on $L_\mu = -\frac{1}{B}\sum_i Q(s_i, \mu(s_i))$: the deterministic policy gradient
#    $\nabla_\theta J \approx \frac{1}{B}\sum_i \nabla_a Q(s_i, a)|_{a=\mu(s_i)} \nabla_\theta \mu(s_i)$
# 4. **Soft target updates** $\theta' \leftarrow \tau\theta + (1-\tau)\theta'$ with $\tau = 0.001$: the
#    targets trail the learned networks by about $1/\tau = 1000$ updates, which keeps $y_i$ from
#    chasing itself.
#
# The update returns $\delta_i = y_i - Q(s_i, a_i)$ (lesson 3 turns these into priorities) and the
# losses. Here is the code — the same four steps, in the same order:

# %%
print(inspect.getsource(DDPG.update))

# %% [markdown]
# The first two lines hand the update to `CompiledUpdate` when `TrainConfig(compile_update=True)` asks
# for it (the same steps, compiled; see the README's Performance section). The rest call helpers from
# `ddpg_lib/speedups.py` that do the textbook's arithmetic faster on a CPU: `flush_denormals()` (tiny
# floats flushed to zero, which keeps the CPU fast), `step_on` (each step asks autograd for its own
# network's gradients only, which for the actor skips the critic's, and hands them to Adam's fused
# kernel without `Adam.step`'s bookkeeping) and `soft_update_` (all target parameters in one fused
# call). `textbook_update` in `ddpg_lib/agent.py` is the same update written without them —
# `zero_grad()`, `backward()`, `step()` and a loop for the soft update — and a test holds the two equal.

# %% [markdown]
# **Why truncation still bootstraps.** Episodes stop after 1000 steps. That is a limit of the
# experiment, not of the world: the pole would keep balancing. So the loop stores
# `terminated` (the pole fell) as $d_i$, never `truncated`:

# %%
from ddpg_lib.training import TrainingLoop

print(inspect.getsource(TrainingLoop.store))

# %% [markdown]
# **Exploration.** DDPG's policy is deterministic, so exploration comes from noise added to the
# action: the report uses uncorrelated $\mathcal{N}(0, 0.1)$ per step (`--noise ou` gives the
# original paper's Ornstein–Uhlenbeck process). The first 10,000 steps act uniformly at random
# (see the README's ablation for why).
#
# ## Train
#
# The report's protocol, for 30,000 steps here (the committed full runs below go to 100,000):
# about 2–3 minutes on one CPU core.

# %%
config = TrainConfig(env_id=PENDULUM, algo="ddpg", seed=0,
                     **quick_run(total_steps=30_000, eval_every=2_000, eval_episodes=10, warmup_steps=10_000))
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
policy = load_policy(actor_path_for(run_file))
animation, episode_return = animate(policy, PENDULUM, seed=1, max_steps=reduce_in_quick(1000, 40), every=8, fps=12,
                                    scale=1.0)
if animation is not None:
    print(f"best evaluation at step {policy.info['step']}; this episode: return {episode_return:.0f}")
    display(animation)

# %% [markdown]
# ## The full protocol: the committed runs
#
# `python -m ddpg_lib reproduce table1` ran DDPG for 100,000 steps on seeds 0, 1, 2; the run files
# are in `results/runs/`. Set `RERUN = True` to train them again here (about 7 minutes each).

# %%
RERUN = False
if RERUN:
    from ddpg_lib.experiments import reproduce
    reproduce("table1")
    reproduce("td3repo")
runs = load_runs(find_results_dir())
groups = group_runs(EXPERIMENTS["table1"], runs)
committed = next((members for c, members in groups if c.env_id == "InvertedPendulumBulletEnv-v0" and c.algo == "ddpg"), [])
for r in committed:
    print(f"seed {r.seed}: best {r.best:.0f}, first reached 1000 at step {r.first_step_reaching(1000)}, "
          f"final {r.final:.0f}")
if committed:
    plot_seeds({"InvertedPendulum, DDPG, committed 100k-step runs": {"DDPG": committed}});

# %% [markdown]
# **Why DDPG falls from 1000.** Every committed seed reaches 1000 and then, tens of thousands of steps
# later, falls back to episodes of ~150 steps. The training log records, per 1,000 steps, the mean
# $Q(s, a)$ of the sampled batches, the critic loss, and the length of the training episodes:

# %%
fig, axes = plt.subplots(1, 3, figsize=(14, 3.3))
for r in committed:
    steps = np.array(r.log["step"])
    for ax, key in zip(axes, ("mean_q", "critic_loss", "episode_length_mean")):
        ax.plot(steps, r.log[key], label=f"seed {r.seed}")
        ax.set(xlabel="environment steps", title=key)
axes[0].axhline(100, color="grey", ls=":", label="1 / (1 - γ) = 100")
for ax in axes:
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
fig.tight_layout()


def at(run, key, step):
    """The logged value of ``key`` in the interval that ends at ``step`` (rounded up to the log grid)."""
    steps = np.array(run.log["step"])
    return run.log[key][int(np.searchsorted(steps, step))]


lines = []
for r in committed:
    perfect = [s for s, m in zip(r.eval_steps, r.eval_means) if m >= 1000]
    after = [s for s, m in zip(r.eval_steps, r.eval_means) if perfect and s > perfect[-1] and m < 500]
    if not after:
        continue
    first, last, fall = perfect[0], perfect[-1], after[0]
    lines.append(f"- seed {r.seed}: 1000 from step {first:,} (mean Q {at(r, 'mean_q', first):.0f}, critic loss "
                 f"{at(r, 'critic_loss', first):.1f}), for the last time at step {last:,}; below 500 from step "
                 f"{fall:,} on (mean Q {at(r, 'mean_q', fall):.0f}, critic loss {at(r, 'critic_loss', fall):.1f}); "
                 f"at the end mean Q {r.log['mean_q'][-1]:.0f}, critic loss {r.log['critic_loss'][-1]:.1f}.")
display(Markdown("\n".join(lines)))

# %% [markdown]
# What the logs show, and what they do not. The fall comes while $Q$ is still climbing towards the
# value of a perfect policy, $1/(1-\gamma) = 100$: with $\tau = 0.001$ the targets trail by ~1000 updates,
# and a policy that balances for 1000 steps keeps raising the values the critic must fit, so the critic
# loss grows several-fold over the run and keeps growing after the fall. Meanwhile the buffer fills with
# the near-identical states of balancing episodes, and the critic is asked to rank actions in states
# where every action has looked good. The logs show these together; they do not isolate a single cause,
# and the report's own curve (its Figure 2) does not show the pendulum after its first 1000.
#
# **The decay on biases, measured.** The td3-repo preset (the report's likely code path) decays the
# critic's biases too, among four other details; its one-at-a-time grid (README) singles that one out:

# %%
preset = EXPERIMENTS["td3repo"]
preset_runs = next((m for c, m in group_runs(preset, runs) if c.env_id == "InvertedPendulumBulletEnv-v0"
                    and c.algo == "ddpg"), [])
if committed and preset_runs:
    display(Markdown(
        f"DDPG on the pendulum, seeds 0–2, best evaluation: our defaults (weights decayed) "
        f"{', '.join(f'{r.best:.0f}' for r in committed)}; the td3-repo preset (biases decayed too) "
        f"{', '.join(f'{r.best:.0f}' for r in preset_runs)}. With the bias decayed, the highest values the "
        f"critic logged were {max(max(r.log['mean_q'][10:]) for r in preset_runs):.0f} against "
        f"{max(max(r.log['mean_q'][10:]) for r in committed):.0f} with weights only."))

# %% [markdown]
# ## Summary
#
# - DDPG learns $Q$ by regression on a Bellman target built from slowly moving target networks, and
#   improves $\mu$ by following $\nabla_a Q$.
# - Only true terminal states stop bootstrapping; time limits do not.
# - The pendulum reaches the perfect 1000 within a few tens of thousands of steps, but the curve is
#   unstable: single evaluations swing by hundreds, which is why the report's metric (the max over
#   evaluations) flatters every method.
#
# ## Exercises
#
# 1. Set `tau=0.05` (or `1.0`: no target network at all) and train as above. What happens to the
#    learning curve? *Hint:* look at `run.log["mean_q"]` beside the returns.
#
# <details><summary>Solution</summary>
#
#    With a fast target the Bellman target $y$ moves with every critic step, so the critic chases
#    its own estimate: expect $Q$ to grow or oscillate, the actor to follow a moving $\nabla_a Q$,
#    and a less stable curve (with `tau=1.0`, possibly no learning at all). A slow target
#    ($\tau = 0.001$, about 1000 updates of memory) keeps $y$ nearly fixed while the critic fits it.
#
# </details>
#
# 2. Mask the bootstrap with `terminated or truncated` instead (edit a copy of the loop). On the
#    pendulum, which transitions change, and why does it matter for long balancing episodes?
#
# <details><summary>Solution</summary>
#
#    Only the last transition of each 1000-step episode changes: it is marked terminal, so its
#    target becomes $r$ instead of $r + \gamma Q'$. A balancing pole at step 1000 is in the same
#    state as at step 999, so the critic is taught two different values for the same state; the
#    better the policy (the more episodes end at the limit), the more such transitions there are,
#    and the more the critic underestimates exactly the states a good policy visits.
#
# </details>
#
# 3. Train with `noise="ou"` and compare the curves over two seeds each.
#
# <details><summary>Solution</summary>
#
#    Ornstein–Uhlenbeck noise is correlated in time, so the cart is pushed in one direction for
#    many steps. On the pendulum that explores larger swings early but also knocks the pole over
#    more often. With two seeds per setting, read any difference against the seed-to-seed spread
#    of the Gaussian runs first: the committed DDPG seeds already differ by 12k steps in when they
#    first reach 1000.
#
# </details>
#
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

import torch

from ddpg_lib import ReplayBuffer


def my_target(agent, batch):
    """y_i for every transition of ``batch``, as a numpy array of shape (batch size,)."""
    raise NotImplementedError  # replace this line


def check_target(target_fn):
    rng = np.random.default_rng(0)
    torch.manual_seed(0)
    agent = DDPG(5, 1, [-3.0], [3.0], TrainConfig())
    buffer = ReplayBuffer(256, 5, 1, seed=0)
    for k in range(256):  # random transitions, every tenth terminal
        buffer.add(rng.standard_normal(5), rng.uniform(-3, 3, 1), rng.standard_normal(), rng.standard_normal(5), k % 10 == 0)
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
