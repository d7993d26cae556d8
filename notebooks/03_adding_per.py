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
# **Goal.** Replace DDPG's uniform replay by proportional prioritized replay (Schaul et al., 2015) and
# see what it does on the pendulum, on both simulators. You will
#
# - read PER's pseudocode beside the functions that implement it, and its three operations written
#   plainly: a new transition's priority, the stratified sample, the importance-sampling weights;
# - turn TD errors into priorities, $p_i = |\delta_i| + \epsilon$, stored as $p_i^\alpha$;
# - watch, in three short live runs, what the actor and the stored priorities do, and tell an actor
#   pinned at one bound from one that is not;
# - compare DDPG, DDPG + PER and the α = 0 control seed by seed over the committed full runs of both
#   simulators, and find that they disagree: **on PyBullet DDPG + PER is trapped on the pendulum (1 of 3
#   seeds leaves the trap, none reaches 1000), on MuJoCo it reaches 1000 on 3 of 3 seeds**;
# - see how far three seeds carry a conclusion, and what the critic's details do to PyBullet's trap.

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

import numpy as np
from IPython.display import Markdown, display
from scipy.stats import fisher_exact

from ddpg_lib import TrainConfig, make_env, train
from ddpg_lib.core.reference import textbook_update
from ddpg_lib.core.replay import is_weights, plain_add, plain_sample, plain_update_priorities
from ddpg_lib.experiments import load_runs, markdown_table
from ddpg_lib.experiments.plotting import plot_seeds
from ddpg_lib.experiments.quick import quick_mode, quick_run
from ddpg_lib.experiments.statistics import probability_of_improvement, welch_p_value
from ddpg_lib.lessons.committed import SIMULATOR_NAMES, both_simulators, cell_runs
from ddpg_lib.lessons.notebook_setup import task_env
from ddpg_lib.lessons.paths import find_results_dir
from ddpg_lib.lessons.pendulum import (
    PERFECT,
    TRAP_EXIT,
    TrapProbe,
    onebyone_groups,
    plot_live,
    plot_priority_snapshots,
    seed_rows,
)
from ddpg_lib.run.envs import env_dims, pole_lean
from ddpg_lib.run.tasks import simulator_of

PENDULUM = task_env("pendulum")
SIMULATOR = simulator_of(PENDULUM)
OBS_DIM, ACT_DIM = env_dims(make_env(PENDULUM))
print(f"This kernel trains on {SIMULATOR_NAMES[SIMULATOR]}: task {PENDULUM}, observations of {OBS_DIM} numbers, "
      f"actions of {ACT_DIM}")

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
# Two details differ from the paper's Algorithm 1. It replays a batch every $K$ environment steps; we
# replay one every step ($K = 1$), as DDPG does. And its priority update reads $p_i \leftarrow |\delta_i|$:
# the $\epsilon$ is Schaul et al.'s too, but from their text (Sec. 3.3, $p_i = |\delta_i| + \epsilon$, "a
# small positive constant that prevents the edge-case of transitions not being revisited once their
# error is zero"), which Algorithm 1 omits. Ours is $\epsilon = 10^{-6}$ (`TrainConfig.eps`). The
# training loop is lesson 2's; only `make_buffer` and the weights change.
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
# Three runs of seed 0 on this kernel's simulator, with the committed runs' settings but a fifth of their
# budget: 20,000 steps, the first 10,000 uniformly random (the warm-up, no learning), then 10,000 of
# learning. DDPG, DDPG + PER, and the **α = 0 control** — the same prioritised buffer with $\alpha = 0$, so
# every stored priority is $p^0 = 1$ and sampling is uniform (stratified): everything of PER but the
# prioritisation. A callback (`TrapProbe`) measures, every 500 steps after the warm-up, what the logs do
# not, on the 1,000 newest states $s$ of the buffer:
#
# - $\overline{|\mu|}$, the mean of $|\mu(s)|$: near 1 when the actor's tanh is saturated, at either bound;
# - $|\overline{\mu}|$, the absolute value of the mean of $\mu(s)$: near 1 only when the actor pushes the
#   same way in every state — *pinned* at one bound;
# - the terminal transitions' (the pole fell) share of the priority mass, and their share of the
#   transitions.
#
# **What 20,000 steps can show.** Not the end of the story on either simulator. On PyBullet the
# committed seed-0 runs of all three are still below 100 at step 20,000 (DDPG first passes 100 at step
# 26,000, the control at 32,000, DDPG + PER never). On MuJoCo every committed run of DDPG and DDPG + PER
# first reaches 1000 between steps 56,000 and 84,000, so their 20,000-step live runs have not got there
# yet: their evaluations are far below 1000. (The control's seed 0 on MuJoCo is the exception: its
# committed run first evaluates at 1000 at step 20,000, the live budget's last evaluation, and falls
# back below 100 soon after.) What the live runs do show is the state the learning starts from: the
# actor, and where the priority mass sits. The committed full runs (next section) show the rest.

# %%
print("Training three runs of 20,000 steps on the pendulum: about 1–1.5 minutes each on a free 2-core CPU, "
      "3–5 minutes in all, longer on a busy machine (each progress bar shows its wall time)")
budget = quick_run(total_steps=20_000, eval_every=2_000, eval_episodes=10, warmup_steps=10_000)
total, warmup = budget["total_steps"], budget["warmup_steps"]
every = 500 if not quick_mode() else 100
snapshot_steps = (warmup + every, (warmup + total) // 2 // every * every, total)  # after the warm-up, halfway, the end
variants = {"DDPG": dict(algo="ddpg"), "DDPG + PER": dict(algo="ddpg_per"),
            "PER, α = 0": dict(algo="ddpg_per", alpha=0.0)}
live, probes = {}, {}
for label, fields in variants.items():
    probes[label] = TrapProbe(warmup, every, snapshot_steps if label == "DDPG + PER" else ())
    live[label] = train(TrainConfig(env_id=PENDULUM, seed=0, **fields, **budget), callback=probes[label])

# %%
plot_live(live, probes);

# %%
rows = []
for label, run in live.items():
    probe = probes[label]
    after = [m for s, m in zip(run.eval_steps, run.eval_means) if s > warmup]
    terminal = probe.terminal_share  # empty for DDPG's uniform buffer, which stores no priorities
    rows.append({"live run": label, "best after the warm-up": f"{max(after):.0f}", "final": f"{run.final:.0f}",
                 "saturated: mean abs μ > 0.95": f"{np.mean(np.array(probe.abs_mu) > 0.95):.0%} of probes",
                 "pinned: abs mean μ > 0.95": f"{np.mean(np.array(probe.one_sided) > 0.95):.0%} of probes",
                 "terminal: share of the buffer": f"{np.mean(probe.terminal_fraction):.1%}" if terminal else "–",
                 "terminal: share of the priority mass": f"{np.mean(terminal):.1%}" if terminal else "–"})
display(Markdown(markdown_table(rows)))

# %% [markdown]
# The table's terminal shares are means over the run's probes.
#
# **Pinned, saturated, neither.** A pendulum run is *trapped* while its evaluations stay below 100 (a
# tenth of the perfect 1000). On PyBullet a trapped actor is pinned: $|\overline{\mu}|$ near 1 (the third
# panel's dashed line) means it pushes the cart the same way whatever the pole does, so the pole falls
# within about 9 steps (evaluations near 9, first panel), and the buffer fills with short episodes whose
# terminal transitions have no bootstrap — their targets are the reward alone, and the batches' mean Q
# (second panel) creeps up towards what such an episode is worth, $1 + \gamma + \dots + \gamma^8 \approx 8.6$
# from its first state. On PyBullet, at this budget, all three runs are pinned, DDPG's too (the
# committed seed-0 runs all evaluate near 9 from step 12,000 to 20,000): the warm-up's end is where the
# trap starts, and which runs *leave* it shows only later. On MuJoCo, in the runs we made, the actor was pinned at few probes or
# none (the dashed lines stay mostly below 0.95): the low evaluations there are a slow start, not the
# pinned trap. Saturation alone ($\overline{|\mu|}$ near 1, the solid line) does not mark a trap either: a
# policy that balances can be *bang-bang*, switching between the two bounds with the pole's lean — its
# tanh is saturated, but its mean action is near 0. That is why the probe measures both, and why "pinned"
# is the one that marks PyBullet's trap.
#
# **Where the falls weigh.** The fourth panel: wherever the solid line (the terminal transitions' share
# of the priority mass) lies above the dotted one (their share of the transitions), prioritisation
# replays the falls more often than they happened, and the critic spends more of its updates fitting
# them. For the α = 0 control the two coincide (every priority is 1, so its dotted line hides under its
# solid one): the prioritisation, the one thing the control lacks, is what moves the falls' share. Look
# for the gap on whichever simulator this kernel runs; the committed runs then show whether it matters.
#
# **Where the priority mass sits.** The stored priorities of the DDPG + PER run at three steps:

# %%
snapshots = probes["DDPG + PER"].snapshots
plot_priority_snapshots(snapshots);

# %% [markdown]
# **Which transitions carry the most?** At the last snapshot (the end of the live run), the top 1% of
# priority against the whole buffer: how often they are terminal, how far the pole leans ($|\sin\theta|$
# of the pole angle, read from the observation by `pole_lean`), and how many are among the newest tenth.

# %%
last = max(snapshots)
snap = snapshots[last]
q, lean = snap["priority"], pole_lean(PENDULUM, snap["obs"])
top = q >= np.quantile(q, 0.99)
newest = np.arange(q.size) >= 0.9 * q.size
display(Markdown(markdown_table([
    {f"buffer at step {last:,}": name, "top 1% of priority": f"{v[top].mean():.3f}", "all transitions": f"{v.mean():.3f}"}
    for name, v in (("terminal (the pole fell)", snap["terminated"]), ("mean pole lean, abs sin θ", lean),
                    ("among the newest 10%", newest))])))

# %% [markdown]
# ## The committed runs: both simulators, the full budget, three seeds
#
# DDPG and DDPG + PER from `python -m ddpg_lib reproduce table1` (`--simulator mujoco` for MuJoCo's
# `table1_mujoco`) and the α = 0 control from `reproduce alpha0` (`alpha0_mujoco`): 100,000 steps each,
# seeds 0–2. The first lines say, for each simulator, whether its runs are all committed or which are
# missing and how to make them; a cell not committed yet reads "not committed yet" in the table and is
# left out of the figure. PyBullet is on the left, MuJoCo on the right. Set `RERUN = True` to train this
# kernel's simulator's nine pendulum runs again into `my_results/` and show them in its place.

# %%
RERUN = False
runs = load_runs(find_results_dir())
table1, alpha0 = both_simulators("table1", runs), both_simulators("alpha0", runs)


def pendulum_cells(source: list, simulator: str) -> dict:
    """DDPG, DDPG + PER and the α = 0 control on one simulator's pendulum, from the run files ``source``."""
    return {"DDPG": cell_runs(table1[simulator], source, "pendulum", "ddpg"),
            "DDPG + PER": cell_runs(table1[simulator], source, "pendulum", "ddpg_per"),
            "PER's buffer, α = 0": cell_runs(alpha0[simulator], source, "pendulum", "ddpg_per", alpha=0.0)}


committed = {simulator: pendulum_cells(runs, simulator) for simulator in ("pybullet", "mujoco")}
if RERUN:
    from ddpg_lib.experiments import reproduce

    print("Training nine 100,000-step pendulum runs, two at a time: about 75 minutes on a 2-core CPU")
    for name in ("table1", "alpha0"):
        reproduce(name, simulator=SIMULATOR, env_id=PENDULUM, out_dir="my_results")
    committed[SIMULATOR] = pendulum_cells(load_runs("my_results"), SIMULATOR)
plot_seeds({f"{SIMULATOR_NAMES[sim]}: {table1[sim].envs[0]}": cells for sim, cells in committed.items()});
display(Markdown(markdown_table([row for sim, cells in committed.items() for row in seed_rows(SIMULATOR_NAMES[sim], cells)])))

# %% [markdown]
# Each seed is shown, not a mean with an interval: with three seeds, a 95% bootstrap interval of the
# mean is little more than the lowest and highest seed (a resample that repeats one seed three times has
# probability 1/27 > 2.5%), so it would claim a precision that three runs do not have.
#
# **What to look for: the simulators disagree.**
#
# - **On PyBullet**, DDPG reaches 1000 on 3 of 3 seeds; DDPG + PER on none: two seeds never evaluate at
#   or above 100 in 100,000 steps, and the third passes it at step 20,000 but peaks at 583. The two
#   trapped seeds' batches end with a mean Q of 7–8, under the 8.6 that a 9-step episode is worth from
#   its first state, while DDPG's end between 85 and 109. The α = 0 control, PER's buffer without the
#   prioritisation, passes 100 on 3 of 3 seeds and reaches 1000 on one.
# - **On MuJoCo**, DDPG and DDPG + PER both reach 1000 on 3 of 3 seeds and end there; the pinned trap does
#   not appear. DDPG + PER reaches 1000 first on each seed (steps 56,000–62,000 against DDPG's
#   66,000–84,000): a lead of three seeds, not a result. Where the α = 0 control's MuJoCo runs are
#   committed (the fourth line above says), it reaches 1000 on every seed too, first at steps anywhere
#   from 20,000 to 98,000, on both sides of PER's; one seed falls back to 44 by the end.
#
# So PyBullet's trap is not PER's fate on the pendulum: it is PER together with PyBullet's pendulum (and
# this library's critic; see the last section). This lesson does not establish why the two simulators
# differ: they are two different simulations of a cart and pole (PyBullet's observation has five
# numbers, MuJoCo's four), and the table says only that the trap is PyBullet's.

# %%
if not RERUN and all(len(committed[sim][k]) == 3 for sim in committed for k in ("DDPG", "DDPG + PER")):
    pb, mj = committed["pybullet"], committed["mujoco"]  # the claims above, checked on the committed runs
    assert [sum(r.best >= PERFECT for r in pb[k]) for k in ("DDPG", "DDPG + PER")] == [3, 0]
    assert sum(r.first_step_reaching(TRAP_EXIT) is not None for r in pb["DDPG + PER"]) == 1
    assert all(r.best >= PERFECT and r.final >= PERFECT for k in ("DDPG", "DDPG + PER") for r in mj[k])
    firsts = {k: [r.first_step_reaching(PERFECT) for r in mj[k]] for k in ("DDPG", "DDPG + PER")}
    assert max(firsts["DDPG + PER"]) < min(firsts["DDPG"]) and 56_000 <= min(firsts["DDPG + PER"])
    assert max(firsts["DDPG"]) <= 84_000
    if len(pb["PER's buffer, α = 0"]) == 3:
        assert sum(r.first_step_reaching(TRAP_EXIT) is not None for r in pb["PER's buffer, α = 0"]) == 3
    if len(mj["PER's buffer, α = 0"]) == 3:
        control = [r.first_step_reaching(PERFECT) for r in mj["PER's buffer, α = 0"]]
        assert None not in control and (min(control), max(control)) == (20_000, 98_000)
        assert sorted(round(r.final) for r in mj["PER's buffer, α = 0"]) == [44, 1000, 1000]

# %% [markdown]
# **The live runs and the committed ones.** With the same machine and library versions, the live runs
# above are the first 20,000 steps of the committed seed-0 runs of this kernel's simulator; the lines below
# check that on their evaluations. Where they match, the committed rows of seed 0 say what the live run
# would have done next. Where they differ (another machine, another library version), the live run is a
# fresh seed-0 run, and the committed runs are the evidence.

# %%
for label, members in zip(live, committed[SIMULATOR].values()):
    seed0 = [r for r in members if r.seed == 0]
    k = len(live[label].eval_means)
    same = bool(seed0) and seed0[0].eval_steps[:k] == live[label].eval_steps and np.allclose(
        seed0[0].eval_means[:k], live[label].eval_means)
    print(f"{label}: the committed seed-0 run's first {k} evaluations {'equal' if same else 'differ from'} the "
          "live run's")

# %% [markdown]
# **Two statistics, and one count.** *Welch's p* is the p-value of Welch's t-test on the seeds' best
# evaluations: if the two algorithms had the same mean, how often would a difference of means at least
# this large (relative to its standard error, without assuming equal variances) arise by chance? With
# three seeds, bounded returns and one group often all at 1000, its assumptions hardly hold: read it as
# rough, and it is undefined where both groups have no spread (all at 1000). *P(first > second)*, the
# probability of improvement (Agarwal et al., 2021), is the share of pairs — one seed of DDPG + PER, one
# of the other — in which DDPG + PER's best beats the other's (ties count half): 0 means every run of
# the other beat every run of DDPG + PER. *Fisher's exact p* tests the counts of seeds that passed 100:
# how often counts at least this lopsided arise if both have the same chance of passing it. With three
# seeds against three it can never be small: the most lopsided split, 3 of 3 against 0 of 3, gives
# p = 0.10.

# %%
def p_text(p: float) -> str:
    return "undefined (no spread)" if not np.isfinite(p) else "< 0.001" if p < 0.001 else f"{p:.3f}"


rows = []
for sim, cells in committed.items():
    for other in ("DDPG", "PER's buffer, α = 0"):
        a, b = cells[other], cells["DDPG + PER"]
        row = dict.fromkeys(["Welch p", "P(first > second)", "seeds ≥ 100", "Fisher's exact p"], "not both committed")
        if a and b:
            x, y = [r.best for r in a], [r.best for r in b]
            na, nb = (sum(r.first_step_reaching(TRAP_EXIT) is not None for r in g) for g in (a, b))
            row = {"Welch p": p_text(welch_p_value(x, y)), "P(first > second)": f"{probability_of_improvement(x, y):.2f}",
                   "seeds ≥ 100": f"{nb} of {len(b)} against {na} of {len(a)}",
                   "Fisher's exact p": p_text(fisher_exact([[nb, len(b) - nb], [na, len(a) - na]]).pvalue)}
        rows.append({"simulator": SIMULATOR_NAMES[sim], "comparison": f"DDPG + PER against {other}", **row})
display(Markdown(markdown_table(rows)))
pb = committed["pybullet"]
if not RERUN and len(pb["DDPG"]) == len(pb["DDPG + PER"]) == 3:  # the claim below, checked
    assert 0.04 < welch_p_value([r.best for r in pb["DDPG"]], [r.best for r in pb["DDPG + PER"]]) < 0.06

# %% [markdown]
# **What the evidence shows, and what it does not.** Up to four comparisons, none of them corrected for
# the others. On PyBullet, DDPG + PER's best evaluations fall below DDPG's on every pair of seeds
# (P = 0.00), with a Welch p near 0.05: weak evidence, on three seeds, that PER does worse there. The α =
# 0 control is the experiment that separates the prioritisation from the buffer's machinery (the sum
# tree, the stratified sample, the priority updates): everything is PER's except $\alpha$. On PyBullet it
# passed 100 on all three seeds where PER passed it on one; that points at the prioritisation, but Fisher's
# p of 0.40 says that three seeds cannot tell this split from chance. On MuJoCo, where PER is not
# trapped, the control can only say whether the prioritisation changes how fast a seed reaches 1000;
# where its runs are committed, its first 1000s spread from 20,000 to 98,000 steps around PER's
# 56,000–62,000, and three seeds say nothing either way.
#
# ## PyBullet's trap and the critic's details
#
# Details of the critic move PyBullet's trap too. The one-at-a-time grid (`reproduce td3repo_onebyone`:
# DDPG + PER, each detail of the `td3-repo` preset on alone from the defaults and off alone from the full
# preset, 40,000 steps, three seeds) has been run on PyBullet only; on MuJoCo, where DDPG + PER is not
# trapped at the defaults, there is no trap to free (the line below says what its run would take).

# %%
onebyone = both_simulators("td3repo_onebyone", runs)
grid = {sim: onebyone_groups(onebyone[sim], runs) for sim in onebyone}
shown = [row for sim, cells in grid.items() if any(cells.values()) for row in seed_rows(SIMULATOR_NAMES[sim], cells)]
if shown:
    display(Markdown(markdown_table(shown)))

# %% [markdown]
# **What the grid shows, on PyBullet, at 40,000 steps.** With the defaults one seed of three passes 100.
# Each detail switched on alone lets two or three seeds pass it; with bias decay alone
# (`critic_decay_biases=True`: the L2 weight decay on the critic's biases too) all three pass it, and
# switching bias decay off from the whole preset traps all three again (best evaluations 10). But
# passing 100 is not success: with bias decay alone the best evaluations are 280–354, out of the trap
# and far from 1000, and no cell of the grid reaches 1000 on more than one seed within 40,000 steps.
# Nor does the grid say *how* bias decay acts. Not by pulling the critic's values towards 0, as one
# might guess: the batches' mean Q at the end is 22–23 with bias decay alone, against 8.2 for the two
# trapped default seeds (under the 8.6 that a 9-step episode is worth from its first state), as runs that
# balance longer earn. Read the two sections together: on PyBullet the control leaves the trap more often
# than PER, *and* a critic detail lets PER leave it; so there the prioritisation makes the trap likelier
# on these seeds without acting alone. On MuJoCo no seed of DDPG + PER is trapped at all.

# %%
pb_grid = grid["pybullet"]
if len(pb_grid.get("defaults", [])) == 3 and len(pb_grid.get("critic_decay_biases=True alone", [])) == 3:
    bias, defaults = pb_grid["critic_decay_biases=True alone"], pb_grid["defaults"]  # the claims above, checked
    assert all(TRAP_EXIT <= r.best < 400 for r in bias) and sum(r.best >= TRAP_EXIT for r in defaults) == 1
    assert all(21.5 <= r.log["mean_q"][-1] <= 23.5 for r in bias)
    assert all(abs(r.log["mean_q"][-1] - 8.2) < 0.1 for r in defaults if r.best < TRAP_EXIT)
    assert all(r.best < TRAP_EXIT for r in pb_grid["the preset without critic_decay_biases"])
    assert all(sum(r.best >= PERFECT for r in cells) <= 1 for cells in pb_grid.values())

# %% [markdown]
# ## Summary
#
# - PER samples transitions in proportion to $q_i = (|\delta_i| + \epsilon)^\alpha$, stratified; new ones
#   enter at the largest priority so far, which makes an early replay likely, not certain; the weights
#   $w_i = (N P(i))^{-\beta} / \max_j (N P(j))^{-\beta}$ are all one at the report's $\beta = 0$. The
#   $\epsilon$ is from Schaul et al.'s Sec. 3.3; their Algorithm 1 leaves it out.
# - On PyBullet a trapped actor is *pinned* at one bound; saturation alone also marks bang-bang control,
#   which can balance. On MuJoCo, in our live runs, the actor was pinned at few probes or none.
# - Prioritisation can give the terminal transitions a larger share of the priority mass than of the
#   buffer; the live table and the top-1% table say how much in this kernel's run.
# - The committed runs disagree between the simulators: on PyBullet DDPG + PER is trapped (1 of 3 seeds
#   passes 100, none reaches 1000) while DDPG and the α = 0 control leave the trap on 3 of 3; on MuJoCo
#   DDPG + PER reaches 1000 on 3 of 3, as DDPG does. The report, on PyBullet, found 1000 for both.
# - Three seeds make every comparison here a lead: Fisher's test on 3 against 3 can never go below 0.10.
#   On PyBullet, critic details (bias decay above all) let PER's seeds leave the trap within 40,000
#   steps, without bringing them near 1000.
#
# ## Exercises
#
# 1. On PyBullet the trap begins right after the warm-up. Train DDPG + PER with `warmup_steps=0` on the
#    same seed and budget (20,000 steps, all of them learning: about 3 minutes on a 2-core CPU): does
#    the actor get pinned? *Hint:* pass a `TrapProbe` as the callback and look at `probe.one_sided`
#    beside `run.eval_means`.
#
# <details><summary>Solution</summary>
#
# ```python
# probe = TrapProbe(0, every)
# run = train(TrainConfig(env_id=PENDULUM, algo="ddpg_per", seed=0, **{**budget, "warmup_steps": 0}), callback=probe)
# ```
#    Without the warm-up the buffer starts with the untrained actor's own transitions and learning starts
#    at once, so the first falls are prioritised from the first step. One seed is an anecdote: the
#    committed ablation (`reproduce ablation`) has three, in the table below (collapsed).
#
# </details>

# %%
ablation = both_simulators("ablation", runs)
rows = [row for sim, experiment in ablation.items() for row in seed_rows(SIMULATOR_NAMES[sim], {
    "DDPG + PER, warmup_steps=0": cell_runs(experiment, runs, "pendulum", "ddpg_per", warmup_steps=0),
    "DDPG + PER, warmup_steps=10,000 (the default)": cell_runs(experiment, runs, "pendulum", "ddpg_per",
                                                                warmup_steps=10_000)})]
display(Markdown("<details><summary>What the committed runs did (100,000 steps)</summary>\n\n"
                 + markdown_table(rows) + "\n</details>"))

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
mass_share = None  # your answer: the terminal transitions' share of the priority mass
count_share = None  # your answer: their share of the transitions
if mass_share is None or count_share is None:
    print("Exercise 2: fill in `mass_share` and `count_share`, then rerun this cell.")
else:
    assert np.isclose(mass_share, probes["DDPG + PER"].terminal_share[-1]), "share of the priority mass"
    assert np.isclose(count_share, probes["DDPG + PER"].terminal_fraction[-1]), "share of the transitions"
    print(f"Correct: at the last snapshot terminal transitions are {count_share:.1%} of the buffer and hold "
          f"{mass_share:.1%} of the mass.")

# %% [markdown]
# 3. With $\beta = 1$ (`beta_schedule="constant:1"`), which transitions get the smallest weights, and
#    by how much does the expected weighted loss differ from the uniform one? Compute the weights of the
#    last snapshot's stored priorities at $\beta = 1$; the cell below checks them. *Hint:* write
#    $P(i) = q_i / \sum_k q_k$ in $w_i = (N P(i))^{-\beta} / \max_j (N P(j))^{-\beta}$, find where the
#    maximum is, and cancel what you can; then `is_weights(probs, 1.0)`.
#
# <details><summary>Solution</summary>
#
# ```python
# weights_at_1 = is_weights(snap["priority"] / snap["priority"].sum(), 1.0)
# ```
#    $(N P(j))^{-\beta}$ is largest where $P(j)$ is smallest, so the normalising constant is
#    $\max_j (N P(j))^{-\beta} = (N P_{\min})^{-\beta}$, and $w_i = (P_{\min} / P(i))^\beta = (q_{\min} / q_i)^\beta$:
#    $N$ and $\sum_k q_k$ cancel, the largest weight is 1 (at the smallest priority) by construction, and
#    the largest priorities — the largest TD errors, often terminal ones — get the smallest weights. At
#    $\beta = 1$, $P(i)\, w_i = P_{\min}$ for every $i$, so the expected weighted loss is
#    $\sum_i P(i)\, w_i L_i = P_{\min} \sum_i L_i = N P_{\min} \cdot \frac{1}{N}\sum_i L_i$: the uniform one
#    times the constant $N P_{\min} = q_{\min} / \bar q \le 1$. Adam divides each step by the running
#    size of its gradients, so that constant barely changes the step by itself; what it changes is the
#    balance with the critic's L2 weight decay (`critic_weight_decay`, added to the gradient inside Adam):
#    the TD loss's gradient shrinks by $N P_{\min}$ while the decay's does not, so the decay weighs
#    $1 / (N P_{\min})$ times as much against the TD loss (as lesson 4's Exercise 3 says).
#
# </details>

# %%
weights_at_1 = None  # your answer: the IS weights at beta = 1 of the last snapshot's stored priorities
if weights_at_1 is None:
    print("Exercise 3: fill in `weights_at_1`, then rerun this cell.")
else:
    probs = snap["priority"] / snap["priority"].sum()
    assert np.allclose(weights_at_1, probs.min() / probs), "w_i = (P_min / P(i))^beta at beta = 1"
    assert np.allclose(probs * weights_at_1, probs.min()), "P(i) w_i = P_min for every i"
    print(f"Correct: the largest priority gets the smallest weight, {weights_at_1.min():.2g}; the expected loss is "
          f"the uniform one times N P_min = {probs.size * probs.min():.2g} here.")
