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
# # 4. The β schedule search
#
# [![Open in Colab](https://colab.research.google.com/assets/colab-badge.svg)](https://colab.research.google.com/github/ddpg-per/ddpg-per/blob/main/notebooks/04_beta_schedules.ipynb)
#
# **Goal.** The importance-sampling exponent β decides how much of prioritised replay's bias the
# weights undo. Schaul et al. anneal it towards 1 over training, arguing that unbiased updates matter
# most near convergence. The report's Figure 1 tried three schedules on the pendulum (PyBullet, one seed
# each) — constant 0, linear 0 → 1 and linear 0.6 → 1 over the 100,000 steps — found that only β = 0
# worked, and proposed, without running it, linear 0 → 0.1 for short runs. You will
#
# - see, on a problem small enough to run in seconds, what β does: the bias of prioritised samples at
#   β = 0, its removal at β = 1, and the variance paid for it, with α, β and staleness sliders;
# - draw schedules over a run's length with a widget;
# - read the committed runs of all four schedules on both simulators, PyBullet and MuJoCo, seed by
#   seed (three seeds instead of the report's one), and see which maxima are the untrained actor's;
# - judge what the evidence says about annealing β in a 100,000-step budget — which is not the same on
#   the two simulators.
#
# This lesson trains nothing live: every cell runs in seconds (unless you set `RERUN`), and the evidence
# comes from the committed runs.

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
from IPython.display import Markdown, display

from ddpg_lib.core.replay import is_weights, sampling_probabilities
from ddpg_lib.core.schedules import parse_schedule
from ddpg_lib.experiments import FIGURE1_SCHEDULES, load_runs, markdown_table
from ddpg_lib.experiments.plotting import plot_seeds
from ddpg_lib.lessons.beta import LEAVES_TRAP, SOLVES, mark_warmup_and_trap, seeds_table
from ddpg_lib.lessons.committed import SIMULATOR_NAMES, both_simulators, cell_runs, twins
from ddpg_lib.lessons.notebook_setup import task_env
from ddpg_lib.lessons.paths import find_results_dir
from ddpg_lib.lessons.widgets import SliderPlot

# %% [markdown]
# ## Where β matters: a mean from prioritised samples
#
# A critic's gradient is an average over the buffer, estimated from a minibatch. Take the simplest
# average, the mean TD error of 1,000 transitions — most errors near 0, a few near 8 (the transitions
# the critic fits worst). PER samples 64 of them with $P(i) \propto (|\delta_i| + \epsilon)^\alpha$ and
# weights each by $w = (N P(i))^{-\beta}$:
#
# $$\hat m = \frac{1}{B}\sum_{b=1}^{B} w_b\, \delta_{i_b}, \qquad
#   \mathbb{E}[\hat m] = \sum_i P(i)\,(N P(i))^{-\beta}\,\delta_i .$$
#
# At $\beta = 1$ each transition's probability and weight multiply to $P(i)\,(N P(i))^{-1} = 1/N$, so
# $\mathbb{E}[\hat m] = \frac1N\sum_i \delta_i$, the true mean: unbiased. At $\beta = 0$ it is
# $\sum_i P(i)\,\delta_i$, pulled towards the large errors. One more thing decides the *spread*: a
# buffer's priorities are the TD errors from when each transition was last replayed, and the critic has
# moved since. `staleness` below is how far the stored errors have drifted from today's (the standard
# deviation of the difference). PER divides its weights by their maximum as well, which rescales every
# estimate by one constant (with plain gradient descent, the step size) and changes neither the bias's sign
# nor the relative spread.
#
# The 64 indices of a minibatch are drawn here **independently, with replacement** (`rng.choice`): the
# spreads below are those of i.i.d. sampling. The buffer of lessons 1 and 3 draws instead one index in each
# of 64 equal segments of the priority mass (stratified sampling); exercise 2 measures what that changes.

# %%
rng = np.random.default_rng(0)
td_now = np.concatenate([rng.normal(0.0, 1.0, 980), rng.normal(8.0, 2.0, 20)])  # today's TD errors
drift = rng.standard_normal(td_now.size)  # how each error has changed since its priority was stored


def prioritised_means(alpha, beta, staleness, repeats=4_000, batch=64):
    """`repeats` estimates m-hat of the mean of `td_now`, each from one minibatch of `batch` i.i.d. draws
    with the stored priorities' probabilities P(i), weighted by (N P(i))^-beta."""
    stored = td_now + staleness * drift
    prob = sampling_probabilities(stored, alpha)
    idx = rng.choice(td_now.size, size=(repeats, batch), p=prob)
    return ((td_now.size * prob[idx]) ** -beta * td_now[idx]).mean(axis=1)


settings = [(0.0, 0.0), (0.6, 0.0), (0.6, 0.5), (0.6, 1.0), (1.0, 1.0)]
STALE = 2.0  # the drift's standard deviation in the stale columns
estimates = {(alpha, beta, st): prioritised_means(alpha, beta, st) for alpha, beta in settings for st in (0.0, STALE)}
bias = {key: est.mean() - td_now.mean() for key, est in estimates.items()}
spread = {key: est.std() for key, est in estimates.items()}
print(f"true mean {td_now.mean():.3f}; each row: 4,000 minibatches of 64 i.i.d. draws")
display(Markdown(markdown_table([
    {"α": alpha, "β": beta, "bias, fresh": f"{bias[alpha, beta, 0.0]:+.3f}", "std, fresh": f"{spread[alpha, beta, 0.0]:.3f}",
     f"bias, stale ({STALE:g})": f"{bias[alpha, beta, STALE]:+.3f}", f"std, stale ({STALE:g})": f"{spread[alpha, beta, STALE]:.3f}"}
    for alpha, beta in settings])))

assert bias[0.6, 0.0, 0.0] > 3 * spread[0.6, 0.0, 0.0] / np.sqrt(4_000)  # beta = 0: biased upwards
assert all(abs(bias[0.6, 1.0, st]) < 0.02 for st in (0.0, STALE))  # beta = 1: no bias left
assert spread[0.6, 1.0, 0.0] < spread[0.0, 0.0, 0.0] and spread[1.0, 1.0, STALE] > spread[0.0, 0.0, STALE]
assert spread[1.0, 1.0, STALE] > spread[0.6, 1.0, STALE] > spread[0.6, 1.0, 0.0]  # more alpha, more drift: more spread
prob = sampling_probabilities(td_now + STALE * drift, 1.0)  # alpha = 1, stale: the exact i.i.d. std, sqrt(Var_P[w delta] / 64)
terms = td_now / (td_now.size * prob)
assert np.sqrt(((prob * terms**2).sum() - td_now.mean() ** 2) / 64) > spread[1.0, 1.0, STALE]

# %% [markdown]
# What the table shows (the asserts in the cell check each statement):
#
# - **β = 0 is biased**: prioritised samples overstate the mean several times over, and no amount of
#   data fixes it — every minibatch carries the same bias.
# - **β = 1 removes the bias**, with fresh or stale priorities alike.
# - **The variance depends on the priorities.** With fresh priorities, sampling in proportion to
#   $|\delta|$ is close to the ideal importance distribution for this average, and β = 1 has *less*
#   spread than uniform sampling. With stale priorities the weights correct for a distribution that
#   no longer matches the errors: the spread at β = 1 grows with the drift and with α, and at α = 1
#   it exceeds uniform sampling's — the variance paid for the correction. Intermediate β trades bias
#   for spread.
# - **The stale α = 1 row understates its own spread.** Most of it comes from rare minibatches that draw a
#   transition whose stored priority is near zero and whose weight is therefore huge; 4,000 minibatches
#   see few of them, and the exact standard deviation (last assert) is larger than the table's.
#
# Move the sliders (the histogram is 2,000 minibatches; in a static viewer you see α = 0.6, β = 0,
# staleness 2):

# %%
def draw_estimates(fig, alpha, beta, staleness):
    est = prioritised_means(alpha, beta, staleness, repeats=2_000)
    ax = fig.subplots()
    ax.hist(est, bins=60, color="tab:purple", alpha=0.8)
    ax.axvline(td_now.mean(), color="black", lw=2, label=f"true mean {td_now.mean():.2f}")
    ax.axvline(est.mean(), color="tab:red", ls="--", label=f"mean estimate {est.mean():.2f} (std {est.std():.2f})")
    ax.set(xlabel="estimate of the mean TD error from one minibatch of 64 i.i.d. draws", ylabel="minibatches",
           xlim=(-1.5, 2.5), title=f"α = {alpha:.2f}, β = {beta:.2f}, staleness {staleness:.1f}")
    ax.legend(fontsize=8)


SliderPlot(draw_estimates, {"alpha": (0.0, 1.0, 0.05, 0.6), "beta": (0.0, 1.0, 0.05, 0.0),
                            "staleness": (0.0, 4.0, 0.5, 2.0)}, figsize=(7.5, 3.4))

# %% [markdown]
# ## Schedules over one run
#
# A linear schedule is $\beta(t) = \beta_0 + (\beta_1 - \beta_0)\min(1, t / T)$ with $T$ the run's
# length; `parse_schedule` turns the specification strings the runs use (`constant:0`, `linear:0:0.1`)
# into that function. Drag the sliders to draw your own (dashed) beside the four of Figure 1; constant 0
# is the bottom line, at β = 0 throughout:

# %%
LABELS = {spec: spec.replace(":", " ", 1).replace(":", " → ") for spec in FIGURE1_SCHEDULES}  # linear:0:1 -> linear 0 → 1


def draw_schedules(fig, beta_start, beta_end, total=100_000):
    ax = fig.subplots()
    steps = np.linspace(0, total, 201)
    for spec in FIGURE1_SCHEDULES:
        ax.plot(steps, [parse_schedule(spec)(t, total) for t in steps], lw=2.5, label=LABELS[spec])
    mine = parse_schedule(f"linear:{beta_start}:{beta_end}")
    ax.plot(steps, [mine(t, total) for t in steps], color="black", lw=2, ls="--",
            label=f"yours: linear {beta_start:.2f} → {beta_end:.2f}")
    ax.set(xlabel="environment step", ylabel="β", ylim=(-0.06, 1.06), title="β schedules over one 100,000-step run")
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))  # outside the axes: it hides no line


SliderPlot(draw_schedules, {"beta_start": (0.0, 1.0, 0.05, 0.2), "beta_end": (0.0, 1.0, 0.05, 0.8)}, figsize=(8.0, 3.4))

# %% [markdown]
# ## The four schedules on the pendulum, on both simulators
#
# The committed runs of `python -m ddpg_lib reproduce figure1` (PyBullet) and of the same command with
# `--simulator mujoco` (MuJoCo's twin, `InvertedPendulum-v5`): DDPG + PER, 100,000 steps, seeds 0–2, 12 runs
# per simulator; the constant-0 runs are Table 1's. The two lines the cell prints last say, per simulator,
# whether all 12 are committed, or which are missing and the command that makes them. Where a schedule's
# runs are missing, its curves are absent from the figure and its rows in the table read *not committed*.
#
# `RERUN = True` trains this kernel's simulator's 12 runs again (the simulator `task_env` picks; its first
# printed line names it) into `my_results/` (not `results/`, which stays the committed evidence) and shows
# them in place of the committed ones of that simulator; the other simulator's stay. Each run takes 6–10 minutes on one core (the committed runs' wall times), so the grid
# takes about an hour on a 2-core CPU.

# %%
RERUN = False
PENDULUM = task_env("pendulum")  # the task this kernel would train on, which only RERUN does
runs = load_runs(find_results_dir())  # the committed runs of both simulators
figure1_runs = runs
if RERUN:
    from ddpg_lib.experiments import reproduce
    from ddpg_lib.run.tasks import simulator_of

    mine = simulator_of(PENDULUM)
    print(f"Training figure1's 12 runs on {SIMULATOR_NAMES[mine]} into my_results/: about an hour on a 2-core CPU")
    reproduce("figure1", simulator=mine, out_dir="my_results")
    figure1_runs = [r for r in runs if simulator_of(r.config["env_id"]) != mine] + load_runs("my_results")
figure1 = both_simulators("figure1", figure1_runs)  # {"pybullet": figure1, "mujoco": figure1_mujoco}
schedules = {sim: {spec: cell_runs(experiment, figure1_runs, "pendulum", "ddpg_per", beta_schedule=spec)
                   for spec in FIGURE1_SCHEDULES} for sim, experiment in figure1.items()}
warmup_steps = figure1["pybullet"].configs(seeds=[0])[0].warmup_steps  # the same on both simulators

# %% [markdown]
# Each seed's evaluation curve (thin), the mean of the seeds (bold), each seed's best evaluation starred;
# PyBullet left, MuJoCo right, the same colour for a schedule on both. The grey band is the random warm-up,
# during which the actor has not been trained yet, and the dotted line the one a run crosses when it leaves
# the trap (defined below). On PyBullet the trapped curves lie on top of each other near 9, and so do the
# stars inside the warm-up: there the last schedule drawn (red) covers the others.

# %%
panels = {f"{SIMULATOR_NAMES[sim]}: {experiment.envs[0]}, DDPG + PER": {f"β {LABELS[spec]}": schedules[sim][spec]
                                                                       for spec in FIGURE1_SCHEDULES}
          for sim, experiment in figure1.items()}
fig = plot_seeds(panels)
mark_warmup_and_trap(fig, warmup_steps)

# %% [markdown]
# **Two outcomes, one meaning each**, here and in the exercises. A run **leaves the trap** when one of its
# evaluations averages at least 100: a trapped run's pole falls within a few steps (about 9 on PyBullet, a
# few dozen on MuJoCo), and the untrained actor of the warm-up scores below that line on both simulators
# (lesson 3 uses the same line). A run **reaches 1000**, the report's success, when one of its evaluations
# averages 1000, the most an episode can earn. The table gives each seed's best evaluation and the step where it came, marked *(warm-up)*
# where no gradient step had been taken yet; the report's column is its one PyBullet run per schedule.

# %%
cells = {(SIMULATOR_NAMES[sim], LABELS[spec]): members for sim, by_spec in schedules.items()
         for spec, members in by_spec.items()}
report = {("PyBullet", LABELS[spec]): outcome for spec, outcome in figure1["pybullet"].report_outcomes.items()}
display(Markdown(seeds_table(cells, report=report)))

# %% [markdown]
# ## What the evidence says
#
# Two cautions first. A run's best evaluation is the maximum of 50 noisy ones, so it flatters every run,
# and with DDPG's swings between neighbouring evaluations two runs' maxima can differ a lot by chance.
# And the report's conclusion rested on one seed per schedule. Read each simulator's rows on their own:
# the two simulators run the same code, and they disagree on whether DDPG + PER learns the pendulum at all.
#
# - **On PyBullet no schedule reaches 1000** on any seed, β = 0 included, and only two of the twelve runs
#   leave the trap (β constant 0 on seed 2, linear 0 → 1 on seed 1). Most maxima are marked *(warm-up)*:
#   they are the untrained actor's, and on a seed they are the same number for every schedule, because
#   before the first gradient step the schedules do not differ. For a run that never leaves the trap, the
#   maximum over evaluations says nothing about β.
# - **On MuJoCo β = 0 reaches 1000 on all three seeds** and ends the run there, and so does the proposed
#   linear 0 → 0.1. The two schedules that anneal towards 1 fail: linear 0.6 → 1 never leaves the trap, and
#   linear 0 → 1 reaches 1000 on two seeds once, early, while β is still below 0.3 (at step 18,000 on one,
#   30,000 on the other), and loses it for good: every seed ends the run near 2, a pole that falls at once.
#   The table's best evaluations hide that fall; the curves show it. (If the table's annealed MuJoCo rows
#   read *not committed*, the line printed above gives the command, and the check below is skipped.)
# - **The report's claim**, that β = 0 succeeded where annealing failed: on PyBullet the annealed schedules
#   fail, as in the report, but so does β = 0, so the contrast the report drew from one seed per schedule is
#   not in these runs. **On MuJoCo the claim holds**, on three seeds per schedule: β = 0 and 0 → 0.1
#   succeed, both schedules that anneal to 1 fail, one by never learning and one by forgetting.

# %%
mujoco = {spec: schedules["mujoco"][spec] for spec in FIGURE1_SCHEDULES}
if all(len(members) == 3 for members in mujoco.values()):  # the MuJoCo bullets above, checked on the committed runs
    for spec in ("constant:0", "linear:0:0.1"):
        assert all(r.best >= SOLVES and r.final >= SOLVES for r in mujoco[spec]), spec
    assert all(r.best < LEAVES_TRAP for r in mujoco["linear:0.6:1"])
    reached = [r for r in mujoco["linear:0:1"] if r.best >= SOLVES]
    assert len(reached) == 2 and all(r.final < 10 for r in mujoco["linear:0:1"])
    assert sorted(r.eval_steps[int(np.argmax(r.eval_means >= SOLVES))] for r in reached) == [18_000, 30_000]

# %% [markdown]
# **One seed, two schedules, on PyBullet.** On seed 2, β = 0 leaves the trap and linear 0 → 0.1 does not.
# When the β = 0 run first crossed 100 (step 20,000), the other schedule stood at
# β = 0.1 × 20,000 / 100,000 = 0.02, which changes the weights' ratios to each other by a few percent. What
# any β above 0 certainly changes is every number after the first gradient step, and a run on the edge of
# the trap can go either way after any such change. So this pair shows how sensitive a run is near the trap, not that β = 0.02 traps the
# pendulum; with three seeds it cannot rank the schedules.
#
# **On the argument itself.** Annealing matters "near convergence". On PyBullet DDPG + PER is never near
# convergence in 100,000 steps (no run reaches 1000), so the moment annealing is for never comes, and the
# report's proposal to keep β small (0 → 0.1) is reasonable on its face there. On MuJoCo the moment comes:
# at β = 0 every seed reaches 1000 by step 62,000, with a third of the budget left, so the question
# annealing asks — does the bias hurt the last stretch? — is a real one there, and the MuJoCo rows of
# linear 0 → 1 and 0.6 → 1 are the test. With β ≤ 0.1 the weights differ little from one transition to the
# next — their ratios are $(p_j / p_i)^\beta$ — but they are not close to one: their common level
# $(p_{\min} / p_i)^\beta$ is set by the single smallest priority in the buffer (exercise 3). So such a
# schedule is almost β = 0, on either simulator.
#
# ## Summary
#
# - β only rescales each sample's term in the critic's loss: β = 0 leaves prioritised sampling's bias
#   uncorrected, β = 1 removes it. The price in variance comes with stale priorities and grows with α and
#   with the drift (on the toy's i.i.d. draws; one draw per stratum lowers every spread and leaves the bias).
# - A schedule is a claim about when unbiasedness matters. On PyBullet that moment never comes in 100,000
#   steps: DDPG + PER does not converge under any schedule. On MuJoCo β = 0 reaches 1000 on every seed,
#   and there annealing towards 1 is what fails (0.6 → 1 never learns, 0 → 1 learns and forgets), while the
#   report's proposed 0 → 0.1 keeps the 1000: the report's conclusion, from one seed each, holds there.
# - A run's maximum can come from the untrained actor (on PyBullet, most of the twelve): check when it came
#   before reading it as learning.
#
# ## Exercises
#
# Each has a hint; click *Solution* to check yourself. The cell under each exercise checks your answer.
#
# 1. Does the random warm-up have a part in PyBullet's trap? The committed `ablation` runs include DDPG +
#    PER at β = 0 with `warmup_steps=0` (learning from the first batch on), seeds 0–2; `python -m ddpg_lib
#    reproduce ablation` reruns them. On PyBullet, how many of them leave the trap, by this lesson's
#    definition? *Hint:* `cell_runs(ablation["pybullet"], runs, "pendulum", "ddpg_per", warmup_steps=0)`
#    gives the runs, and a run leaves the trap when `run.best >= LEAVES_TRAP`.
#
# <details><summary>Solution</summary>
#
# ```python
# left_trap_without_warmup = sum(run.best >= LEAVES_TRAP for run in cell_runs(ablation["pybullet"], runs, "pendulum", "ddpg_per", warmup_steps=0))
# ```
#
#    The check shows both simulators' seeds with and without the warm-up. On PyBullet more of them leave
#    the trap without the warm-up, and none of their maxima can be the untrained actor's. On three seeds
#    that is a hint, not a proof, that the switch from random actions to a freshly trained actor is part of
#    what traps PER there: a cause that no β schedule touches. On MuJoCo there is no lasting trap to explain
#    (with the warm-up every seed leaves it and reaches 1000), and its `warmup_steps=0` runs are not committed:
#    the check prints the command that makes them.
#
# </details>

# %%
ablation = twins("ablation")  # {"pybullet": ablation, "mujoco": ablation_mujoco}
left_trap_without_warmup = None  # your answer: on PyBullet, how many of the warmup_steps=0 runs leave the trap
if left_trap_without_warmup is None:
    print("Exercise 1: fill in `left_trap_without_warmup`, then rerun this cell.")
else:
    both_simulators("ablation", runs)
    warmups = {(SIMULATOR_NAMES[sim], label): cell_runs(experiment, runs, "pendulum", "ddpg_per", warmup_steps=steps)
               for sim, experiment in ablation.items() for steps, label in ((10_000, "10,000 (default)"), (0, "0"))}
    no_warmup = warmups["PyBullet", "0"]
    assert left_trap_without_warmup == sum(r.best >= LEAVES_TRAP for r in no_warmup), "count the runs with an evaluation of 100 or more"
    print(f"Correct: on PyBullet {left_trap_without_warmup} of {len(no_warmup)} leave the trap without the warm-up.")
    display(Markdown(seeds_table(warmups, setting="warm-up steps")))

# %% [markdown]
# 2. The table's spreads are for i.i.d. draws. The buffer draws one point $u$ in each of $B = 64$ equal
#    segments of $[0, 1)$ and takes the transition whose share of the cumulative probability holds it: the
#    first $i$ with $\sum_{k \le i} P(k) \ge u$. Compute those indices for the points `u` of the cell (4,000
#    minibatches) at α = 0.6 with fresh priorities. *Hint:* `np.searchsorted` finds, for each `u`, the first
#    position in a sorted array at or above it; the array is `np.cumsum(prob)`.
#
# <details><summary>Solution</summary>
#
# ```python
# stratified_idx = np.searchsorted(np.cumsum(prob), u)
# ```
#
#    The check compares the estimates at β = 0 and β = 1 from your draws with i.i.d. draws of the same
#    probabilities. The bias does not move: the 64 points of a minibatch together cover $[0, 1)$ evenly, so
#    its mean has the same expectation as with i.i.d. draws. The spread drops, and it can only drop: the
#    variance of an i.i.d. minibatch's mean splits into a part within segments and a part between them, and
#    one draw per segment removes the second. How much it drops depends on where the large errors lie. Here
#    the 20 errors near 8 are the last 20 transitions, so the last few segments hold them and their count in
#    a minibatch is almost fixed; in a buffer they are scattered among the others (the last column shuffles
#    the buffer's order first), and the drop is smaller — the effect lesson 1 measured per leaf.
#
# </details>

# %%
prob = sampling_probabilities(td_now, 0.6)  # fresh priorities
u = (np.arange(64) + rng.random((4_000, 64))) / 64  # per minibatch, one point in each of 64 equal segments of [0, 1)
stratified_idx = None  # your answer: for each u, the index i whose segment of the cumulative probability holds it
if stratified_idx is None:
    print("Exercise 2: fill in `stratified_idx`, then rerun this cell.")
else:
    assert np.mean(stratified_idx == np.searchsorted(np.cumsum(prob), u)) > 0.999, "the first i with cumsum(P)[i] >= u"
    order = rng.permutation(td_now.size)  # the same buffer, its transitions stored in a random order
    shuffled_idx = order[np.searchsorted(np.cumsum(prob[order]), u)]
    rows = []
    for beta in (0.0, 1.0):
        term = (td_now.size * prob) ** -beta * td_now  # each transition's weighted error
        draws = {"i.i.d.": rng.choice(td_now.size, size=u.shape, p=prob), "stratified": stratified_idx,
                 "stratified, shuffled buffer": shuffled_idx}
        rows.append({"β": beta} | {f"bias, {k}": f"{term[i].mean(axis=1).mean() - td_now.mean():+.3f}" for k, i in draws.items()}
                    | {f"std, {k}": f"{term[i].mean(axis=1).std():.3f}" for k, i in draws.items()})
    print("Correct: 4,000 minibatches of 64 at α = 0.6, fresh priorities, drawn three ways.")
    display(Markdown(markdown_table(rows)))

# %% [markdown]
# 3. Why does a schedule of β between 0 and 0.1 behave almost like β = 0, and in what way does it not?
#    Compute the IS weights at β = 0.1 of a buffer of 100,000 TD errors drawn from a standard normal,
#    with α = 0.6, and look at their spread and their level. *Hint:*
#    `is_weights(sampling_probabilities(td, 0.6), 0.1)`; the cell prints quantiles of your answer.
#
# <details><summary>Solution</summary>
#
# ```python
# weights_at_01 = is_weights(sampling_probabilities(td, 0.6), 0.1)
# ```
#
#    With $p = (|\delta| + \epsilon)^\alpha$, $w_i = (p_{\min} / p_i)^{0.1}$. The weights cluster near 0.5,
#    not near 1. Their *spread* is small: the bulk of the priorities lie within a factor of a few of each
#    other, and a factor of a few to the power 0.1 is close to 1, so transitions are barely reweighted
#    against each other; that is what makes the schedule almost β = 0. Their *level* is set by the single
#    smallest priority, far below the bulk (among 100,000 normal errors the smallest $|\delta|$ is about
#    $10^{-5}$), and it multiplies the whole TD loss by one constant. Adam divides each step by the running
#    size of its gradients, so that constant barely changes the step; what it changes is the balance with
#    the critic's L2 penalty on its weights (Adam's `weight_decay`, added to the gradient), which then
#    weighs about twice as much against the TD loss.
#
# </details>

# %%
td = np.random.default_rng(0).standard_normal(100_000)
weights_at_01 = None  # your answer: the IS weights at beta = 0.1 of the TD errors td, alpha = 0.6
if weights_at_01 is None:
    print("Exercise 3: fill in `weights_at_01`, then rerun this cell.")
else:
    assert np.allclose(weights_at_01, is_weights(sampling_probabilities(td, 0.6), 0.1)), "(N P(i))^-beta / max_j (N P(j))^-beta"
    low, median, high = np.quantile(weights_at_01, [0.01, 0.5, 0.99])
    print(f"Correct: 98% of the weights lie between {low:.2f} and {high:.2f}, half of them below {median:.2f}; "
          f"the largest is {weights_at_01.max():.0f}, the smallest priority's.")

# %% [markdown]
# 4. Compute the expected estimate at α = 0.6, β = 0 with fresh priorities exactly, without sampling,
#    and compare it with the table's bias. *Hint:* $\mathbb{E}[\hat m] = \sum_i P(i)\,\delta_i$.
#
# <details><summary>Solution</summary>
#
# ```python
# expected_at_beta0 = (sampling_probabilities(td_now, 0.6) * td_now).sum()
# ```
#    The check prints it beside the true mean and the sampled estimate, with the share of the sampling
#    probability that the 2% of transitions with errors near 8 carry: several times their share of the
#    buffer, which pulls the estimate well above the true mean.
#
# </details>

# %%
expected_at_beta0 = None  # your answer: E[m-hat] at alpha = 0.6, beta = 0, fresh priorities
if expected_at_beta0 is None:
    print("Exercise 4: fill in `expected_at_beta0`, then rerun this cell.")
else:
    sampled = td_now.mean() + bias[0.6, 0.0, 0.0]
    assert np.isclose(expected_at_beta0, (sampling_probabilities(td_now, 0.6) * td_now).sum()), "sum P(i) delta_i"
    assert abs(expected_at_beta0 - sampled) < 0.03, "the sampled mean should agree to sampling noise"
    share = sampling_probabilities(td_now, 0.6)[-20:].sum()  # the 20 errors near 8 come last in td_now
    print(f"Correct: {expected_at_beta0:.3f} exactly, against a true mean of {td_now.mean():.3f}; the 4,000 "
          f"sampled batches gave {sampled:.3f}. The 20 errors near 8 carry {share:.0%} of the probability.")
