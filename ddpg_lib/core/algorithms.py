"""One record per algorithm: everything the library asks about the algorithm a config's ``algo`` names.

An :class:`Algorithm` holds its label (in tables and legends), its replay buffer and its critic loss,
and whether it weights that loss by importance-sampling weights, which is what a beta schedule sets
(Schaul et al., 2015, Sec. 3.4). ``ALGORITHMS[name]`` is the record of ``name``:

============  ==========================  ==============================  ================================
``algo``      buffer                      critic loss                     beta schedule
============  ==========================  ==============================  ================================
``ddpg``      uniform                     ``mean delta^2``                accepted and ignored (no weights)
``ddpg_per``  PER, ``|delta| + eps``      ``mean w_i delta_i^2``          sets the IS weights' exponent
``ddpg_lap``  LAP, ``max(|delta|, 1)``    Huber                           refused (no weights)
``ddpg_pal``  uniform                     PAL                             refused (no weights)
============  ==========================  ==============================  ================================

LAP and PAL: Fujimoto, Meger & Precup (2020), see :mod:`ddpg_lib.core.losses`. A new algorithm is one
record, here or in user code, given to :func:`register_algorithm`: from then on a run's config
takes ``algo=name``, ``train`` builds its buffer and loss, grids iterate its beta schedules (or not), and run
names, tables and legends carry its label.

The built-in records import their buffers and losses when they build one, so that checking a config
(which looks up ``ALGORITHMS``) loads neither numba nor torch. A record's ``config`` arguments are
settings read by name: the buffer factories read a run's buffer fields (``buffer_size``, ``alpha``,
``eps``, ``per_skip_newest``, ``lap_alpha``, ``lap_min_priority``, ``n_step``), the loss factories an
:class:`~ddpg_lib.core.agent_config.AgentConfig`'s (``lap_alpha``, ``lap_min_priority``).
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

from ddpg_lib.core.schedules import parse_schedule
from ddpg_lib.core.validation import choice, strict_flag

BufferFactory = Callable[[Any, int, int, Any], Any]
"""``(config, obs_dim, act_dim, seed) -> ReplayBuffer``: the buffer of a run (``seed``: what
``np.random.default_rng`` takes), an n-step one (``store_discount``) where ``config.n_step > 1``."""
LossFactory = Callable[[Any], Callable[..., Any]]
"""``config -> loss(td_errors, weights)``: the critic loss of a run (a :data:`~ddpg_lib.core.losses.CriticLoss`)."""

NAME_PATTERN = re.compile(r"[a-z][a-z0-9]*(_[a-z0-9]+)*")
"""Lowercase words joined by single underscores: a name goes into run ids, whose parts ``__`` separates."""


@dataclass(frozen=True)
class Algorithm:
    """What one value of a config's ``algo`` is. Checked at construction; see :func:`register_algorithm`."""

    name: str
    """The value of a config's ``algo`` (and the second part of every run id)."""
    label: str
    """How tables and legends name it, e.g. ``DDPG + PER``."""
    make_buffer: BufferFactory
    """Builds the replay buffer the run samples its minibatches from."""
    critic_loss: LossFactory
    """Builds the critic's loss of the TD errors and the batch's weights."""
    importance_weights: bool = False
    """Its loss uses the batch's importance-sampling weights ``w_i = (N P(i))^-beta / max_j (N P(j))^-beta``,
    so it takes a beta schedule: its grids try every schedule, and its run ids carry a ``beta-`` tag."""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not NAME_PATTERN.fullmatch(self.name):
            raise ValueError(f"name must be lowercase letters and digits in words joined by single underscores "
                             f"(it names run files), got {self.name!r}")
        if not isinstance(self.label, str) or not self.label.strip():
            raise ValueError(f"label must be a non-empty string, got {self.label!r}")
        for field in ("make_buffer", "critic_loss"):
            if not callable(getattr(self, field)):
                raise TypeError(f"{field} must be callable, got {getattr(self, field)!r}")
        strict_flag("importance_weights", self.importance_weights)

    def beta_tag(self, beta_schedule: str) -> str | None:
        """The run id's tag for ``beta_schedule`` (``constant:0`` -> ``beta-constant_0``), or None for an
        algorithm without importance weights (its runs do not differ by schedule)."""
        return "beta-" + beta_schedule.replace(":", "_") if self.importance_weights else None

    def grid_schedules(self, schedules: tuple[str, ...]) -> tuple[str, ...]:
        """The beta schedules a grid runs this algorithm with: ``schedules``, or ``constant:0`` alone
        for an algorithm without importance weights."""
        return schedules if self.importance_weights else ("constant:0",)

    def check_beta_schedule(self, beta_schedule: str) -> None:
        """``ValueError`` for a schedule other than ``constant:0`` (beta 0 throughout) where the algorithm
        has no importance weights for it to set."""
        schedule = parse_schedule(beta_schedule)
        if self.importance_weights or (schedule.start, schedule.end) == (0.0, 0.0):
            return
        weighted = [name for name, a in ALGORITHMS.items() if a.importance_weights]
        raise ValueError(f"beta_schedule={beta_schedule!r} needs an algo with importance-sampling weights "
                         f"({' or '.join(map(repr, weighted))}): {self.name} has none; leave beta_schedule "
                         "at 'constant:0'")


# -- the four built-in algorithms --------------------------------------------------------------------------
def uniform_buffer(config: Any, obs_dim: int, act_dim: int, seed: Any) -> Any:
    """Uniform replay (DDPG, PAL): :class:`~ddpg_lib.core.replay.ReplayBuffer` of ``buffer_size``."""
    from ddpg_lib.core.replay import ReplayBuffer

    return ReplayBuffer(config.buffer_size, obs_dim, act_dim, seed=seed, store_discount=config.n_step > 1)


def per_buffer(config: Any, obs_dim: int, act_dim: int, seed: Any) -> Any:
    """PER's buffer: priorities ``(|delta| + eps)^alpha`` (``alpha``, ``eps``, ``per_skip_newest``)."""
    from ddpg_lib.core.replay import PrioritizedReplayBuffer

    return PrioritizedReplayBuffer(config.buffer_size, obs_dim, act_dim, alpha=config.alpha,
                                   eps=config.eps, seed=seed, skip_newest=config.per_skip_newest,
                                   store_discount=config.n_step > 1)


def lap_buffer(config: Any, obs_dim: int, act_dim: int, seed: Any) -> Any:
    """LAP's buffer: priorities ``max(|delta|, kappa)^alpha`` (``lap_alpha``, ``lap_min_priority``)."""
    from ddpg_lib.core.replay import LossAdjustedReplayBuffer

    return LossAdjustedReplayBuffer(config.buffer_size, obs_dim, act_dim, alpha=config.lap_alpha,
                                    min_priority=config.lap_min_priority, seed=seed,
                                    store_discount=config.n_step > 1)


def squared_critic_loss(config: Any) -> Callable[..., Any]:
    """``mean_i w_i delta_i^2`` (:func:`~ddpg_lib.core.losses.squared_td_loss`): DDPG's (``w = 1``), PER's."""
    from ddpg_lib.core.losses import squared_td_loss

    return squared_td_loss


def huber_critic_loss(config: Any) -> Callable[..., Any]:
    """LAP's Huber loss with threshold ``kappa = lap_min_priority``; the weights are not used."""
    from ddpg_lib.core.losses import huber_loss

    return lambda td_error, weights: huber_loss(td_error, config.lap_min_priority)


def pal_critic_loss(config: Any) -> Callable[..., Any]:
    """PAL's loss with ``lap_alpha`` and ``kappa = lap_min_priority``; the weights are not used."""
    from ddpg_lib.core import losses

    return lambda td_error, weights: losses.pal_loss(td_error, config.lap_alpha, config.lap_min_priority)


BUILTIN = (
    Algorithm("ddpg", "DDPG", uniform_buffer, squared_critic_loss),
    Algorithm("ddpg_per", "DDPG + PER", per_buffer, squared_critic_loss, importance_weights=True),
    Algorithm("ddpg_lap", "DDPG + LAP", lap_buffer, huber_critic_loss),
    Algorithm("ddpg_pal", "DDPG + PAL", uniform_buffer, pal_critic_loss),
)
BUILTIN_NAMES = tuple(algorithm.name for algorithm in BUILTIN)
_REGISTRY: dict[str, Algorithm] = {algorithm.name: algorithm for algorithm in BUILTIN}
ALGORITHMS: Mapping[str, Algorithm] = MappingProxyType(_REGISTRY)
"""Every registered algorithm by name, read-only: change it with :func:`register_algorithm`."""


def register_algorithm(algorithm: Algorithm) -> Algorithm:
    """Add ``algorithm`` to :data:`ALGORITHMS` and return it; a run's config with ``algo=algorithm.name``
    then trains it. Refuses a name or a label that another algorithm has (labels key tables and legends).

    The registry is the process's: runs trained in other processes (``--jobs``, Ray) see an algorithm
    registered where they import it, e.g. by the module that defines it."""
    if not isinstance(algorithm, Algorithm):
        raise TypeError(f"algorithm must be an Algorithm, got {type(algorithm).__name__}")
    if algorithm.name in _REGISTRY:
        raise ValueError(f"algorithm {algorithm.name!r} is registered already; registered: {list(_REGISTRY)}")
    taken = {a.label: a.name for a in _REGISTRY.values()}
    if algorithm.label in taken:
        raise ValueError(f"label {algorithm.label!r} is taken by {taken[algorithm.label]!r}; choose another")
    _REGISTRY[algorithm.name] = algorithm
    return algorithm


def unregister_algorithm(name: str) -> Algorithm:
    """Remove the algorithm ``name`` that :func:`register_algorithm` added and return it."""
    if name in BUILTIN_NAMES:
        raise ValueError(f"{name!r} is built in and stays registered: committed runs name it")
    choice("name", name, [n for n in _REGISTRY if n not in BUILTIN_NAMES])
    return _REGISTRY.pop(name)

