"""The training configuration. Every default is the report's protocol (see the README's table).

Introduced in ``notebooks/02_ddpg_pendulum``. ``TrainConfig()`` alone is the pendulum run of the
report; the CLI (``python -m ddpg_lib train --help``) exposes every field as a flag of the same name.
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass
from typing import Any

from ddpg_lib.core.agent_config import AgentConfig, agent_fields, check_agent_fields
from ddpg_lib.core.algorithms import ALGORITHMS
from ddpg_lib.core.limits import MAX_BATCH, MAX_BUFFER, MAX_SEED, MAX_STEPS
from ddpg_lib.core.nstep import MAX_N_STEP
from ddpg_lib.core.validation import choice, integer, number, strict_flag

INTEGER_RANGES = {"seed": (0, MAX_SEED), "learning_starts": (0, MAX_STEPS), "warmup_steps": (0, MAX_STEPS),
                  "checkpoint_every": (0, MAX_STEPS), "total_steps": (1, MAX_STEPS), "eval_every": (1, MAX_STEPS),
                  "eval_episodes": (1, MAX_STEPS), "log_every": (1, MAX_STEPS), "batch_size": (1, MAX_BATCH),
                  "buffer_size": (1, MAX_BUFFER), "torch_threads": (1, 1024), "n_step": (1, MAX_N_STEP)}
# The replay buffer's numbers; the agent's are checked by check_agent_fields (ddpg_lib.core.agent_config).
NUMBER_BOUNDS = {"eps": dict(gt=0.0, le=1.0), "alpha": dict(ge=0.0, le=10.0)}


@dataclass(frozen=True)
class TrainConfig:
    """One training run. Field docstrings double as the CLI's ``--help``.

    Every value is checked at construction (finite, in range), and the config is frozen, so it
    cannot be made invalid afterwards: ``dataclasses.replace(config, seed=1)`` makes a changed copy.
    """

    env_id: str = "InvertedPendulumBulletEnv-v0"
    """Environment id: a PyBullet id (``HopperBulletEnv-v0``, ...) or a MuJoCo one (``Hopper-v5``, ...)."""
    algo: str = "ddpg"
    """``ddpg`` (uniform replay), ``ddpg_per`` (proportional prioritized replay), ``ddpg_lap``
    (loss-adjusted prioritized replay: Huber loss, priorities max(|delta|, 1)^0.4) or ``ddpg_pal``
    (uniform replay with the loss of LAP's expected gradient); LAP and PAL: Fujimoto et al., 2020. Or any
    algorithm added with :func:`ddpg_lib.core.algorithms.register_algorithm`."""
    seed: int = 0
    """Seeds network initialisation, exploration noise, environment resets and replay sampling."""
    total_steps: int = 100_000
    """Environment steps of training."""
    eval_every: int = 2_000
    """Evaluate the noiseless policy every this many environment steps (and at the end)."""
    eval_episodes: int = 10
    """Episodes per evaluation, on a separate, separately seeded environment."""
    batch_size: int = 64
    """Minibatch size of every update."""
    buffer_size: int = 1_000_000
    """Replay capacity (FIFO overwrite when full)."""
    gamma: float = 0.99
    """Discount factor."""
    tau: float = 0.001
    """Soft target update rate: theta' <- tau * theta + (1 - tau) * theta'."""
    actor_lr: float = 1e-4
    """Adam learning rate of the actor."""
    critic_lr: float = 1e-3
    """Adam learning rate of the critic."""
    critic_weight_decay: float = 1e-2
    """L2 weight decay of the critic's weight matrices (added to the gradient, as in the DDPG paper;
    biases are not decayed, see the book's Protocol page)."""
    noise: str = "gaussian"
    """Exploration noise: ``gaussian`` (the report's N(0, noise_std)) or ``ou`` (Ornstein-Uhlenbeck)."""
    noise_std: float = 0.1
    """Standard deviation of the Gaussian exploration noise, in action units."""
    ou_theta: float = 0.15
    """Mean-reversion rate of the Ornstein-Uhlenbeck noise."""
    ou_sigma: float = 0.2
    """Scale of the Ornstein-Uhlenbeck noise, in action units."""
    alpha: float = 0.6
    """PER prioritisation exponent (stored priority (|delta| + eps)^alpha)."""
    eps: float = 1e-6
    """PER: added to |delta| so that no transition has zero priority."""
    beta_schedule: str = "constant:0"
    """PER importance-sampling exponent over the run: ``constant:B`` or ``linear:B0:B1`` (``ddpg_per``
    only, the algorithm with importance weights; the others refuse all but ``constant:0``)."""
    lap_alpha: float = 0.4
    """LAP and PAL: the exponent of the priority max(|delta|, lap_min_priority)^lap_alpha."""
    lap_min_priority: float = 1.0
    """LAP and PAL: the priority floor kappa, which is also the Huber loss's threshold."""
    n_step: int = 1
    """Learn from n-step returns: store G = sum_{j<n} gamma^j r_{t+j} and bootstrap from the state n steps on
    with gamma^n (shorter where the episode ends inside the window: a termination bootstraps from nothing, a
    truncation from the last state); 1 is one-step DDPG (see ``ddpg_lib.core.nstep``)."""
    learning_starts: int = 64
    """Updates begin once the buffer holds this many transitions (default: one batch)."""
    warmup_steps: int = 10_000
    """Act uniformly at random, without updates, for the first this many steps (not stated by the
    report; chosen by the committed Hopper ablation, see the book's Ablation page)."""
    batch_norm: bool = False
    """Batch normalisation as in the DDPG paper's low-dimensional setup (not in the report)."""
    final_init: str = "small"
    """Output layers' init: ``small`` (U(-3e-3, 3e-3), the DDPG paper) or ``torch`` (PyTorch's
    nn.Linear default, U(-1/sqrt(fan_in), 1/sqrt(fan_in)), as in sfujim/TD3's DDPG.py)."""
    critic_decay_biases: bool = False
    """Apply the critic's L2 weight decay to its biases too (Adam ``weight_decay`` on every parameter,
    as in sfujim/TD3's DDPG.py)."""
    updates_during_warmup: bool = False
    """Update from ``learning_starts`` on even while the warm-up still acts at random (the 2019
    main.py of sfujim/TD3); by default learning waits for the end of the warm-up."""
    per_skip_newest: bool = False
    """PER: never sample the last filled slot (the newest transition until the buffer is full), as
    the OpenAI baselines buffer's off-by-one sum does."""
    eval_repeat_starts: bool = False
    """Every evaluation replays the same ``eval_episodes`` episode starts (a fresh evaluation env seeded
    alike each time, as sfujim/TD3's main.py); by default each evaluation gets new starts."""
    independent_rngs: bool = False
    """Give the agent (warm-up actions, exploration noise) and the replay buffer (sampling) independent
    random streams, spawned from ``SeedSequence(seed)``. Off by default: every committed run seeded
    both with ``default_rng(seed)``, one stream read at two offsets (see the book's Protocol page)."""
    device: str = "cpu"
    """``cpu`` (default: at batch 64 with 400-300 networks a GPU's launch overhead outweighs its speed,
    see the book's Performance page), ``cuda``, or ``auto`` (CUDA when available, else CPU)."""
    compile_update: bool = False
    """Train with the update's forward and backward passes compiled by TorchInductor (the training loop
    wraps the agent in ``ddpg_lib.core.compiled.CompiledUpdate``): faster updates on a CPU after a first
    update that compiles, which takes a while (a C++ compiler is needed there); ``benchmarks/update_speed.py``
    and ``benchmarks/train_speed.py`` measure both. Equal to the default update to float rounding, not bit
    for bit, so off by default and in every committed run."""
    torch_threads: int = 1
    """Threads PyTorch may use; 1 lets independent runs share the cores one process each."""
    log_every: int = 1_000
    """Aggregate losses, TD errors and the step rate over intervals of this many steps."""
    checkpoint_every: int = 10_000
    """Write a resumable checkpoint every this many steps (0: only on interruption)."""

    def __post_init__(self) -> None:
        from ddpg_lib.run.tasks import check_env_id

        check_env_id(self.env_id)
        check_agent_fields(self)
        for name, (low, high) in INTEGER_RANGES.items():
            integer(name, getattr(self, name), low, high)
        for name, bounds in NUMBER_BOUNDS.items():
            number(name, getattr(self, name), **bounds)
        for name in ("updates_during_warmup", "per_skip_newest", "eval_repeat_starts", "independent_rngs",
                     "compile_update"):
            strict_flag(name, getattr(self, name))
        ALGORITHMS[self.algo].check_beta_schedule(self.beta_schedule)  # parses it, refuses it where unused
        if self.compile_update and self.n_step > 1:
            raise ValueError("compile_update=True needs n_step=1: the compiled update takes one-step batches only")
        if self.compile_update and self.batch_norm:
            raise ValueError("compile_update=True needs batch_norm=False: batch normalisation updates running "
                             "statistics inside the forward pass, which the compiled update does not carry")

    def agent_config(self) -> AgentConfig:
        """The agent's own settings among this run's fields (:class:`~ddpg_lib.core.agent_config.AgentConfig`)."""
        return AgentConfig(**{name: getattr(self, name) for name in agent_fields()})

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainConfig:
        """Build from a dict, rejecting unknown keys (a typo must not silently fall back to a default)."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ValueError(f"unknown TrainConfig fields {unknown}; allowed: {sorted(names)}")
        return cls(**data)


# Named sets of field values. A preset is not a new default: ``with_preset`` applies one on top of
# the defaults, and any field given explicitly wins over it.
PRESETS: dict[str, dict[str, Any]] = {
    # The report's most likely code path: sfujim/TD3's DDPG.py and its 2019 main.py, with the OpenAI
    # baselines PER buffer, and the hyperparameters the report states (README: "The td3-repo preset").
    "td3-repo": dict(final_init="torch", critic_decay_biases=True, updates_during_warmup=True,
                     per_skip_newest=True, eval_repeat_starts=True),
}


def presets_of(config: TrainConfig) -> list[str]:
    """The names of the presets whose every value ``config`` has."""
    return [name for name, values in PRESETS.items() if all(getattr(config, k) == v for k, v in values.items())]


def with_preset(preset: str | None, **fields: Any) -> TrainConfig:
    """``TrainConfig`` with the preset's values, then ``fields`` on top (explicit fields win); no
    preset for ``None``."""
    if preset is None:
        return TrainConfig(**fields)
    choice("preset", preset, tuple(PRESETS))
    return TrainConfig(**{**PRESETS[preset], **fields})


EXECUTION_FIELDS = ("device", "torch_threads", "checkpoint_every")
"""The fields that set how a run is executed, not what it computes: a finished run counts as done and a
checkpoint resumes whatever their values (:func:`computation_differences`)."""


def computation_differences(old: TrainConfig, new: TrainConfig) -> str:
    """``field: old -> new`` for every field outside :data:`EXECUTION_FIELDS` that differs, or an empty
    string where ``old`` and ``new`` compute the same run. The one "same config" rule: both whether a
    finished run is done (``is_done``) and whether a checkpoint may be resumed use it."""
    for name, value in (("old", old), ("new", new)):
        if not isinstance(value, TrainConfig):
            raise TypeError(f"{name} must be a TrainConfig, got {type(value).__name__}")
    return ", ".join(f"{f}: {getattr(old, f)!r} -> {getattr(new, f)!r}" for f in old.to_dict()
                     if f not in EXECUTION_FIELDS and getattr(old, f) != getattr(new, f))


def plain_text(rst: str) -> str:
    """A docstring as a terminal shows it: a double-backquoted literal loses its backquotes, and a
    cross-reference (a role such as ``:func:`` around a target ``a.b``) becomes the bare target ``a.b``
    (``b`` where the target starts with a tilde)."""
    text = re.sub(r":[a-z]+:`~[\w.]*?([\w]+)`", r"\1", rst)
    text = re.sub(r":[a-z]+:`([^`]+)`", r"\1", text)
    return text.replace("``", "")


def field_docs() -> dict[str, str]:
    """The docstring under each field, read from the source, as plain text (the CLI's ``--help``):
    reStructuredText's double-backquoted literals and cross-reference roles become the bare names
    (:func:`plain_text`)."""
    import ast
    import inspect
    import textwrap

    tree = ast.parse(textwrap.dedent(inspect.getsource(TrainConfig)))
    docs: dict[str, str] = {}
    body = tree.body[0].body  # type: ignore[attr-defined]
    for node, nxt in zip(body, body[1:]):
        if isinstance(node, ast.AnnAssign) and isinstance(nxt, ast.Expr) and isinstance(nxt.value, ast.Constant):
            docs[node.target.id] = plain_text(str(nxt.value.value))  # type: ignore[union-attr]
    return docs
