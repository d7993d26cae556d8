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
# # 3. Adding prioritized replay
#
# [![Open in Colab](https://colab.research.google.com/assets/colab-badge.svg)](https://colab.research.google.com/github/ddpg-per/ddpg-per/blob/main/notebooks/03_adding_per.ipynb)
#
# **Goal.** Replace DDPG's uniform replay by proportional prioritized replay (Schaul et al., 2015)
# and see what it does on the pendulum (the simulator the next cell names; the committed results come
# from the same one). You will
#
# - read PER's pseudocode beside the functions that implement it, and its three operations written
#   plainly: a new transition's priority, the stratified sample, the importance-sampling weights;
# - turn TD errors into priorities, $p_i = |\delta_i| + \epsilon$, stored as $p_i^\alpha$;
# - watch, in three live runs, what the actor and the stored priorities do, and tell a trapped actor
#   from one that balances;
# - compare DDPG, DDPG + PER and the α = 0 control seed by seed over the committed full runs, and see
#   how far three seeds carry a conclusion.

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

import numpy as np
from IPython.display import Markdown, display

from ddpg_lib import TrainConfig, make_env, train
from ddpg_lib.core.reference import textbook_update
from ddpg_lib.core.replay import is_weights, plain_add, plain_sample, plain_update_priorities
from ddpg_lib.experiments import load_runs
from ddpg_lib.experiments.plotting import plot_seeds
from ddpg_lib.experiments.quick import quick_mode, quick_run
from ddpg_lib.lessons.committed import cell_runs, committed_experiment
from ddpg_lib.lessons.notebook_setup import task_env
from ddpg_lib.lessons.paths import find_results_dir
from ddpg_lib.lessons.pendulum import (
    TrapProbe,
    committed_answer,
    comparison_line,
    continuation_line,
    live_lines,
    one_at_a_time_report,
    plot_live,
    plot_priority_snapshots,
    seed_table,
    snapshot_steps,
    top_priority_table,
    trap_evidence,
)
from ddpg_lib.run.envs import env_dims, pole_lean

PENDULUM = task_env("pendulum")
OBS_DIM, ACT_DIM = env_dims(make_env(PENDULUM))
print(f"task {PENDULUM}: observations of {OBS_DIM} numbers, actions of {ACT_DIM}")

# %% [markdown]
# ## The algorithm
#
# PER (Schaul et al., 2015, Algorithm 1) was written for Double DQN; here it is in our notation with
# DDPG's update (lesson 2), each line with the function that does it. $q_i = p_i^\alpha$ is what the
# buffer stores for transition $i$, $N$ the number of transitions stored.
#
# 1. Start with an empty buffer and the largest priority seen so far $p_{\max} = 1$.
#    — `PrioritizedReplayBuffer.__init__`
# 2. For every environment step (act, step, as in lesson 2):
#    1. **store** the transition with the largest priority so far, $q_{\text{new}} = p_{\max}^\alpha$.
#       — `PrioritizedReplayBuffer.add`; plainly, `plain_add`
#    2. **sample** $B$ transitions with $P(i) = q_i / \sum_k q_k$, stratified: one draw in each of $B$
#       equal slices of the total mass. — `PrioritizedReplayBuffer.sample`; plainly, `plain_sample`
#    3. **weigh** each drawn transition by $w_i = (N P(i))^{-\beta} / \max_j (N P(j))^{-\beta}$.
#       — inside `sample`; plainly, `is_weights`
#    4. **TD errors** from DDPG's target: $\delta_i = r_i + \gamma (1 - d_i) Q'(s'_i, \mu'(s'_i)) - Q(s_i, a_i)$.
#       — `textbook_update`, steps 1–2
#    5. **critic step** on $\frac{1}{B}\sum_i w_i \delta_i^2$ (the paper accumulates $w_i \delta_i \nabla Q$,
#       the same direction). — `textbook_update`, step 2
#    6. **new priorities** $p_i = |\delta_i| + \epsilon$, stored as $q_i = p_i^\alpha$;
#       $p_{\max} \leftarrow \max(p_{\max}, p_i)$. — `PrioritizedReplayBuffer.update_priorities`;
#       plainly, `plain_update_priorities`
#    7. **actor step and soft target updates**, as in DDPG (the paper's DQN copies its target network
#       from time to time instead). — `textbook_update`, steps 3–4
#
# The paper replays every $K$ steps and sets $p_i = |\delta_i|$; the report's code, and ours, replays
# every step ($K = 1$) and adds $\epsilon$ so that no transition is ever left out. The training loop is
# lesson 2's; only `make_buffer` and the weights change.
#
# ## The three operations, written plainly
#
# The buffer does these on a sum tree (lesson 1), with every argument checked; the functions below are
# the same arithmetic on a plain array `stored` of the $q_i$, and a test holds them equal to the buffer.

# %%
print(inspect.getsource(plain_add))
print(inspect.getsource(plain_update_priorities))

# %%
print(inspect.getsource(plain_sample))
print(inspect.getsource(is_weights))

# %% [markdown]
# **Replayed early, not certainly.** A new transition enters at $p_{\max}^\alpha$, the largest priority,
# so it is among the likeliest to be drawn — but with thousands of transitions stored, even the
# largest share of the mass is a small probability. A buffer of random priorities, one new transition,
# and many batches drawn with `plain_sample`:

# %%
rng = np.random.default_rng(0)
n, alpha, batch_size = 10_000, 0.6, 64
raw = np.abs(rng.standard_normal(n)) + 1e-6  # p_i = |delta_i| + eps
stored = np.zeros(n + 1)
stored[:n] = raw ** alpha
plain_add(stored, n, max_priority=raw.max(), alpha=alpha)  # the new transition, in the last slot
p_new = stored[n] / stored.sum()
batches = 5_000
hits = sum(n in plain_sample(stored, rng.random(batch_size), beta=0.0)[0] for _ in range(batches))
print(f"P(new) = {p_new:.5f}, {p_new / (1 / (n + 1)):.1f} times the uniform 1/N; expected draws per batch "
      f"B P(new) = {batch_size * p_new:.3f}; it was in {hits} of {batches} batches ({hits / batches:.1%})")
within = 100
print(f"were nothing else to change, the chance that it is drawn within the next {within} steps (a batch each): "
      f"1 - (1 - B P(new))^{within} = {1 - (1 - batch_size * p_new) ** within:.0%}")

# %% [markdown]
# So "new transitions are replayed soon" means *likely within the next stretch of batches* (the last
# line), not *in the next one*; once it has been drawn, its priority becomes its own $|\delta| + \epsilon$.
# (In training, $p_{\max}$ is the largest TD error of the whole run so far, often far above the typical
# one, which raises the new transition's share.)
#
# The weights enter the critic loss $L_Q = \frac{1}{B}\sum_i w_i (y_i - Q(s_i, a_i))^2$ — in
# `textbook_update`, these lines:

# %%
print("\n".join(line for line in inspect.getsource(textbook_update).splitlines() if "weights" in line))

# %% [markdown]
# The report's runs use $\beta = 0$: all weights are one, so PER changes *which* transitions the critic
# sees but does not correct the resulting bias. Lesson 4 looks at annealing $\beta$.
#
# ## DDPG, DDPG + PER and the α = 0 control, live
#
# Three runs on the same seed and budget as lesson 2's DDPG run: DDPG, DDPG + PER, and the **α = 0
# control** — the same prioritised buffer with $\alpha = 0$, so every stored priority is $p^0 = 1$ and
# sampling is uniform (stratified): everything of PER but the prioritisation. A callback (`TrapProbe`)
# measures, every few hundred steps after the warm-up, what the logs do not, on the newest states $s$
# of the buffer:
#
# - $\overline{|\mu|}$, the mean of $|\mu(s)|$: near 1 when the actor's tanh is saturated, at either bound;
# - $|\overline{\mu}|$, the absolute value of the mean of $\mu(s)$: near 1 only when the actor pushes the
#   same way in every state — *pinned* at one bound;
# - the share of the priority mass held by terminal transitions (the pole fell), and their share of
#   the transitions.
#
# Each run prints its wall time in its progress bar.

# %%
budget = quick_run(total_steps=30_000, eval_every=2_000, eval_episodes=10, warmup_steps=10_000)
total, warmup = budget["total_steps"], budget["warmup_steps"]
every = 500 if not quick_mode() else 100
variants = {"DDPG": dict(algo="ddpg"), "DDPG + PER": dict(algo="ddpg_per"),
            "PER, α = 0": dict(algo="ddpg_per", alpha=0.0)}
live, probes = {}, {}
for label, fields in variants.items():
    probes[label] = TrapProbe(warmup, every, snapshot_steps(warmup, total, every) if label == "DDPG + PER" else ())
    live[label] = train(TrainConfig(env_id=PENDULUM, seed=0, **fields, **budget), callback=probes[label])

# %%
plot_live(live, probes);

# %% [markdown]
# What these runs did (written from their logs and probes; the terminal shares are means over all
# the probes of a run):

# %%
display(Markdown(live_lines(live, probes)))

# %% [markdown]
# **Trapped, and balancing.** A run is *trapped* while its evaluations stay below 100 (a tenth of the
# perfect 1000). In a trapped run the actor is pinned: $|\overline{\mu}|$ near 1 means it pushes the cart
# the same way whatever the pole does, so the pole falls within a few steps, and the buffer fills with
# short episodes whose terminal transitions have no bootstrap — their targets are the reward alone.
# Saturation alone ($\overline{|\mu|}$ near 1) does not tell a trapped actor from a good one: a policy that
# balances can be *bang-bang*, switching between the two bounds with the pole's lean. Its tanh is
# saturated too, but its mean action is near 0: where a run balances that way, its solid line in the
# fourth panel stays high while its dashed one drops. That is why the lines above give both measures,
# and why "pinned" is the one that marks the trap. Where prioritisation gives terminal transitions a larger share of the priority mass
# than of the buffer (fifth panel, solid against dotted), the critic spends more of its updates fitting
# falls.
#
# **Where the priority mass sits.** The stored priorities of the DDPG + PER run at three steps:

# %%
snapshots = probes["DDPG + PER"].snapshots
plot_priority_snapshots(snapshots);

# %% [markdown]
# **Which transitions carry the most?** At the last snapshot only (the end of the run), the top 1% of
# priority against the whole buffer: how often they are terminal, how far the pole leans ($|\sin\theta|$
# of the pole angle, read from the observation by `pole_lean`), and how many are among the newest.

# %%
last = max(snapshots)
snap = snapshots[last]
display(Markdown(top_priority_table(snap, pole_lean(PENDULUM, snap["obs"]), last)))

# %% [markdown]
# ## The committed runs: the full budget, three seeds
#
# Both algorithms from `python -m ddpg_lib reproduce table1` and the α = 0 control from
# `reproduce alpha0`, on the simulator this notebook runs (the first lines say which). Set `RERUN = True`
# to run them again into `my_results/` (each committed run's wall time is in its run file, `wall_time`).

# %%
RERUN = False
if RERUN:
    from ddpg_lib.experiments import reproduce
    from ddpg_lib.run.tasks import simulator_of

    for name in ("table1", "alpha0"):
        reproduce(name, simulator=simulator_of(PENDULUM), env_id=PENDULUM, out_dir="my_results")
runs = load_runs("my_results" if RERUN else find_results_dir())
table1 = committed_experiment("table1", PENDULUM, runs)
alpha0 = committed_experiment("alpha0", PENDULUM, runs)
pendulum = {"DDPG": cell_runs(table1, runs, "pendulum", "ddpg"),
            "DDPG + PER (β = 0)": cell_runs(table1, runs, "pendulum", "ddpg_per"),
            "PER's buffer, α = 0": cell_runs(alpha0, runs, "pendulum", "ddpg_per", alpha=0.0)}
if alpha0.simulator != table1.simulator:  # never one table of two simulators' runs
    print("The α = 0 control is left out below: its committed runs are another simulator's.")
    pendulum["PER's buffer, α = 0"] = []
if any(pendulum.values()):
    plot_seeds({f"{PENDULUM}, committed runs": {k: v for k, v in pendulum.items() if v}});
display(Markdown(seed_table(pendulum)))

# %% [markdown]
# Each seed is shown, not a mean with an interval: with three seeds, a 95% bootstrap interval of the
# mean is little more than the lowest and highest seed (a resample that repeats one seed three times
# has probability 1/27 > 2.5%), so it would claim a precision that three runs do not have.
#
# The live runs above are the first steps of the committed seed-0 runs, if the machine and library
# reproduce them exactly — these lines check that, and say what the committed runs did after the
# live budget:

# %%
for label, cell in zip(live, pendulum):  # DDPG, DDPG + PER, the α = 0 control
    print(continuation_line(label, live[label], pendulum[cell]))

# %% [markdown]
# **Two statistics, and one count.** *Welch's p* is the p-value of Welch's t-test on the seeds' best
# evaluations: if the two algorithms had the same mean, how often would a difference of means at
# least this large (relative to its standard error, without assuming equal variances) arise by chance?
# With three seeds, bounded returns and one group often all at 1000, its assumptions hardly hold: read it
# as rough. *P(X > Y)*, the probability of improvement (Agarwal et al., 2021), is the share of pairs —
# one seed of X, one of Y — in which X's run beats Y's (ties count half): 1 means every run of X beat
# every run of Y. *Fisher's exact p* tests the counts of seeds that left the trap: how often counts at
# least this lopsided arise if both have the same chance of leaving it; with three seeds per group it
# can never be small, as its last figure shows.

# %%
ddpg, per, control = pendulum.values()
print(comparison_line("DDPG", ddpg, "DDPG + PER", per))
print(comparison_line("PER's buffer, α = 0", control, "DDPG + PER", per))
display(Markdown(trap_evidence(ddpg, per, control)))

# %% [markdown]
# **What the evidence shows, and what it does not.** The α = 0 control is the experiment that separates
# the prioritisation from the buffer's machinery (the sum tree, the stratified sample, the priority
# updates): everything is PER's except $\alpha$. The verdict above compares it with PER on these seeds;
# three seeds per cell make it a lead, not a result — no split of three against three could make Fisher's
# test significant. The live α = 0 run is one seed for a third of the budget: a trapped live control
# says little on its own, and its committed continuation (the lines above) says whether it left later.
#
# Details of the critic can move PER's trap too. The one-at-a-time grid of lesson 2 (each detail of the
# `td3-repo` preset on alone and off alone, DDPG + PER, a shorter budget, three seeds; the line above
# its table says which simulator ran it) counts the seeds that leave the trap:

# %%
onebyone = committed_experiment("td3repo_onebyone", PENDULUM, runs)
display(Markdown(one_at_a_time_report(onebyone, runs, threshold=100, goal="leave the trap")))

# %% [markdown]
# Where a detail lets every seed of DDPG + PER leave the trap (the verdict names it, if any does), the
# trap is not PER's fate but the outcome of PER *together with* our critic's defaults: the bias decay
# pulls the critic's values towards 0, the PyTorch-default final layer starts the networks elsewhere.
# Read the two verdicts together: if the control leaves the trap more often than PER *and* a critic
# detail frees PER, then the prioritisation makes the trap likelier on these seeds without acting alone.
#
# ## Summary
#
# - PER samples transitions in proportion to $q_i = (|\delta_i| + \epsilon)^\alpha$, stratified; new ones
#   enter at the largest priority so far, which makes an early replay likely, not certain; the weights
#   $w_i = (N P(i))^{-\beta} / \max_j (N P(j))^{-\beta}$ are all one at the report's $\beta = 0$.
# - A trapped actor is *pinned* at one bound; saturation alone also marks bang-bang control, which
#   can balance.
# - The top 1% of the stored priorities can hold many times their share of the mass; the histograms'
#   titles and the table say how much in this run, and how often those transitions are terminal.
# - Seed by seed, the committed runs say how often each of DDPG, DDPG + PER and the α = 0 control
#   left the trap; three seeds make any such comparison a lead, and the one-at-a-time grid shows that
#   critic details can free PER from it. The report found 1000 for both algorithms.
#
# ## Exercises
#
# 1. In the live runs, a trap (where there is one) begins right after the warm-up. Train DDPG + PER with
#    `warmup_steps=0` on the same seed and budget: does it leave the trap? *Hint:* pass a `TrapProbe`
#    as the callback and look at `probe.one_sided` beside `run.eval_means`.
#
# <details><summary>Solution</summary>
#
#    `train(TrainConfig(env_id=PENDULUM, algo="ddpg_per", seed=0, **{**budget, "warmup_steps": 0}),
#    callback=TrapProbe(0, every))`. Without the warm-up the buffer starts with the
#    untrained actor's own transitions and learning starts at once, so the first falls are
#    prioritised from the first step. One seed is an anecdote: the committed ablation
#    (`reproduce ablation`) has three, printed collapsed below.
#
# </details>

# %%
ablation = committed_experiment("ablation", PENDULUM, runs)
display(Markdown(committed_answer("What the committed runs did (DDPG + PER, warmup_steps=0)", {
    "warmup_steps=0": cell_runs(ablation, runs, "pendulum", "ddpg_per", warmup_steps=0),
    "defaults": cell_runs(ablation, runs, "pendulum", "ddpg_per", warmup_steps=10_000)})))

# %% [markdown]
# 2. From the last snapshot of the DDPG + PER run (the end of the live run), compute the share of the
#    priority mass held by terminal transitions and their share of the transitions. The cell below
#    checks your numbers. *Hint:* `snap["priority"]` and `snap["terminated"] == 1.0`.
#
# <details><summary>Solution</summary>
#
# ```python
# terminal = snap["terminated"] == 1.0
# mass_share, count_share = snap["priority"][terminal].sum() / snap["priority"].sum(), terminal.mean()
# ```
# Where the first exceeds the second, prioritisation replays the falls more often than they happened.
#
# </details>

# %%
mass_share = count_share = None  # your two numbers
if mass_share is None:
    print("Exercise 2: fill in `mass_share` and `count_share`, then rerun this cell.")
else:
    assert np.isclose(mass_share, probes["DDPG + PER"].terminal_share[-1]), "share of the priority mass"
    assert np.isclose(count_share, probes["DDPG + PER"].terminal_fraction[-1]), "share of the transitions"
    print(f"Correct: at the last snapshot terminal transitions are {count_share:.1%} of the buffer and hold "
          f"{mass_share:.1%} of the mass.")

# %% [markdown]
# 3. With $\beta = 1$ (`beta_schedule="constant:1"`), which transitions get the smallest weights, and
#    why? *Hint:* write $P(i) = q_i / \sum_k q_k$ in $w_i = (N P(i))^{-\beta} / \max_j (N P(j))^{-\beta}$
#    and cancel what you can; then try `is_weights(snap["priority"] / snap["priority"].sum(), 1.0)`.
#
# <details><summary>Solution</summary>
#
#    $N$ and $\sum_k q_k$ cancel between the numerator and the normalising constant
#    $1/\max_j (N P(j))^{-\beta}$, whose maximum is at the smallest stored priority:
#    $w_i = (N P(i))^{-\beta} / \max_j (N P(j))^{-\beta} = (\min_j q_j / q_i)^\beta$. With $\beta = 1$ the
#    transitions with the largest priorities — the largest TD errors, often terminal ones — get the
#    smallest weights, exactly undoing how much more often they are drawn, so the expected loss is the
#    uniform one again (up to the constant $1/\max_j w_j$, which only scales the step size).
#
# </details>
