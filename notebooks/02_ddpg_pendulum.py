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

from IPython.display import display

from ddpg_lib import DDPG, Actor, Critic, TrainConfig, train
from ddpg_lib.bootstrap import task_env
from ddpg_lib.experiments import EXPERIMENTS, group_runs, load_runs
from ddpg_lib.paths import find_results_dir
from ddpg_lib.plotting import plot_groups, plot_run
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
# Three lines call helpers from `ddpg_lib/speedups.py` that do the textbook's arithmetic faster on a
# CPU: `flush_denormals()` (tiny floats flushed to zero, which keeps the CPU fast), `step_on` (the
# actor step asks autograd for the actor's gradients only, skipping the critic's) and `soft_update_`
# (all target parameters in one fused call). `textbook_update` in `ddpg_lib/agent.py` is the same
# update written without them — `zero_grad()`, `backward()`, `step()` and a loop for the soft update —
# and a test holds the two equal.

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
runs = load_runs(find_results_dir())
groups = group_runs(EXPERIMENTS["table1"], runs)
pendulum = {f"{c.algo}": members for c, members in groups if c.env_id == "InvertedPendulumBulletEnv-v0"}
for r in pendulum.get("ddpg", []):
    print(f"seed {r.seed}: best {r.best:.0f}, first reached 1000 at step {r.first_step_reaching(1000)}, "
          f"final {r.final:.0f}")
if pendulum.get("ddpg"):
    plot_groups({"InvertedPendulum, committed 100k-step runs": {"DDPG": pendulum["ddpg"]}});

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
