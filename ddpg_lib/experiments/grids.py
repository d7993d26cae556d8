"""The report's experiments as grids of configs: the :class:`Experiment` dataclass and the registry.

An experiment is a product of tasks, algorithms, PER beta schedules, variants (extra field settings)
and seeds. It also carries its own layout, so that nothing downstream asks for an experiment by name:
what tells its figure's curves apart, whether its table sets DDPG beside DDPG + PER, which of the
report's numbers it shows beside ours, and whose runs it shares.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Literal

from ddpg_lib.core.algorithms import ALGORITHMS
from ddpg_lib.run.config import PRESETS, TrainConfig
from ddpg_lib.run.tasks import SIMULATORS, on_simulator, simulator_of

PENDULUM, HOPPER = "InvertedPendulumBulletEnv-v0", "HopperBulletEnv-v0"
DEFAULT_SEEDS = (0, 1, 2)
FIGURE1_SCHEDULES = ("constant:0", "linear:0:1", "linear:0.6:1", "linear:0:0.1")
ONE_BY_ONE_STEPS = 40_000

Settings = tuple[tuple[str, object], ...]  # (field, value) pairs
Curves = Literal["algo", "beta", "variant"]
CURVES: tuple[Curves, ...] = ("algo", "beta", "variant")

# Table 1 of the report: max average evaluation return, mean +- std over 3 seeds.
REPORT_TABLE1 = {PENDULUM: {"ddpg": (1000.0, 0.0), "ddpg_per": (1000.0, 0.0)},
                 HOPPER: {"ddpg": (826.9, 88.3), "ddpg_per": (1062.4, 175.6)}}
# Figure 1 of the report gives curves only; its text says which schedules reached 1000.
REPORT_FIGURE1 = {"constant:0": "succeeded", "linear:0:1": "failed", "linear:0.6:1": "failed",
                  "linear:0:0.1": "proposed, not run"}


@dataclass(frozen=True)
class Experiment:
    """A grid of runs (tasks x algorithms x beta schedules x variants x seeds) and how it is shown."""

    name: str
    description: str
    """The heading of its table and the title of its figure."""
    envs: tuple[str, ...]
    algos: tuple[str, ...] = ("ddpg", "ddpg_per")
    schedules: tuple[str, ...] = ("constant:0",)
    """Beta schedules of the runs of algorithms with importance weights (DDPG + PER); the others run
    ``constant:0`` alone (``Algorithm.grid_schedules``)."""
    variants: tuple[Settings, ...] = ((),)
    """Extra field settings, one cell each; ``()`` is the defaults."""
    fixed: Settings = ()
    """Field settings of every run (before the variant's)."""
    curves: Curves = "algo"
    """What tells a panel's curves apart: ``algo`` (a panel per task), ``beta`` (the beta schedule, a
    panel per task) or ``variant`` (the fields a cell changes from the defaults, a panel per task and
    algorithm; the layout of every grid with variants)."""
    versus: bool = False
    """The table sets DDPG and DDPG + PER side by side, one row per task, with their difference;
    otherwise it has one row per cell."""
    report_returns: Mapping[str, Mapping[str, tuple[float, float]]] | None = field(default=None, hash=False)
    """The report's (mean, std) per task and algorithm, shown beside ours in a ``versus`` table."""
    report_outcomes: Mapping[str, str] | None = field(default=None, hash=False)
    """The report's outcome per beta schedule, shown beside each cell of a per-cell table."""
    runs_of: str | None = None
    """Another experiment with the same grid: reproducing that one writes this one's outputs too."""
    baseline: str | None = None
    """An algorithm of the grid that a per-cell table compares every other cell with, on the same task
    (the difference of their maxima with its CI, Welch's p and the probability of improvement)."""

    def __post_init__(self) -> None:
        """Refuse a layout that cannot be drawn: an unknown ``curves``, cells whose curves would
        collide, report numbers where the table has no place for them."""
        if self.curves not in CURVES:
            raise ValueError(f"{self.name}: curves must be one of {list(CURVES)}, got {self.curves!r}")
        if (self.curves == "variant") != bool(self.varied):
            raise ValueError(f"{self.name}: a grid with variants, and only such a grid, has curves='variant'")
        if self.report_returns is not None and not self.versus:
            raise ValueError(f"{self.name}: report_returns go in a versus table")
        if self.report_outcomes is not None and self.versus:
            raise ValueError(f"{self.name}: report_outcomes go in a per-cell table")
        if self.baseline is not None and (self.versus or self.baseline not in self.algos):
            raise ValueError(f"{self.name}: a baseline is one of the algorithms {list(self.algos)} of a per-cell table")

    @property
    def varied(self) -> tuple[str, ...]:
        """The fields that some variant sets, sorted by name."""
        return tuple(sorted({name for variant in self.variants for name, _ in variant}))

    @property
    def total_steps(self) -> int:
        """The length of this experiment's own runs (the same cells may run at other lengths elsewhere)."""
        return int(dict(self.fixed).get("total_steps", TrainConfig().total_steps))  # type: ignore[call-overload]

    @property
    def simulator(self) -> str:
        """``pybullet`` or ``mujoco``: the simulator of this experiment's tasks."""
        return simulator_of(self.envs[0])

    def configs(self, seeds: Iterable[int] = DEFAULT_SEEDS, **overrides: object) -> list[TrainConfig]:
        """Every config of the grid (env x algo x schedule x variant x seed), with ``overrides``."""
        seeds = list(seeds)
        out = []
        for env_id in self.envs:
            for algo in self.algos:
                for schedule in ALGORITHMS[algo].grid_schedules(self.schedules):
                    for variant in self.variants:
                        for seed in seeds:
                            fields = dict(env_id=env_id, algo=algo, beta_schedule=schedule, seed=seed)
                            fields.update({**dict(self.fixed), **dict(variant), **overrides})
                            out.append(TrainConfig(**fields))  # type: ignore[arg-type]
        return out


TD3_REPO = tuple(PRESETS["td3-repo"].items())
# The preset's fields that change training (eval_repeat_starts only changes what is measured).
TD3_REPO_TRAINING = tuple((k, v) for k, v in TD3_REPO if k != "eval_repeat_starts")


def _one_at_a_time(start: Settings, fields: Settings, preset: Settings) -> tuple[Settings, ...]:
    """Defaults, each field switched on alone, the full preset, and the preset with each field off."""
    on = tuple((item,) for item in fields)
    off = tuple(tuple(p for p in preset if p[0] != name) for name, _ in fields)
    return (start, *on, preset, *off)


EXPERIMENTS: dict[str, Experiment] = {e.name: e for e in [
    Experiment("table1", "Table 1: max average evaluation return, DDPG vs DDPG+PER (beta 0)",
               envs=(PENDULUM, HOPPER), versus=True, report_returns=REPORT_TABLE1),
    Experiment("figure2", "Figure 2: learning curves of DDPG vs DDPG+PER (beta 0) on both tasks",
               envs=(PENDULUM, HOPPER), versus=True, report_returns=REPORT_TABLE1, runs_of="table1"),
    Experiment("figure1", "Figure 1: beta schedules for DDPG+PER on the pendulum, plus 0 -> 0.1",
               envs=(PENDULUM,), algos=("ddpg_per",), schedules=FIGURE1_SCHEDULES, curves="beta",
               report_outcomes=REPORT_FIGURE1),
    Experiment("ablation", "What the report leaves unsaid: random warm-up and batch norm",
               envs=(PENDULUM, HOPPER), curves="variant",
               variants=((("warmup_steps", 0),), (), (("batch_norm", True),))),
    Experiment("alpha0", "Control: DDPG+PER with alpha 0 (the same buffer, no prioritisation) on the pendulum",
               envs=(PENDULUM,), algos=("ddpg_per",), variants=((("alpha", 0.0),),), curves="variant"),
    Experiment("lap", "Beyond the report: LAP and PAL (Fujimoto et al., 2020) beside DDPG and DDPG+PER (beta 0)",
               envs=(PENDULUM, HOPPER), algos=("ddpg", "ddpg_per", "ddpg_lap", "ddpg_pal"), baseline="ddpg"),
    Experiment("td3repo", "Table 1 under the td3-repo preset (the report's likely code path)",
               envs=(PENDULUM, HOPPER), variants=(TD3_REPO,), curves="variant", versus=True,
               report_returns=REPORT_TABLE1),
    Experiment("td3repo_onebyone", "Which detail of the td3-repo preset decides the pendulum: DDPG+PER, "
               f"{ONE_BY_ONE_STEPS // 1000}k steps, each field on from the defaults and off from the preset",
               envs=(PENDULUM,), algos=("ddpg_per",), fixed=(("total_steps", ONE_BY_ONE_STEPS),),
               variants=_one_at_a_time((), TD3_REPO_TRAINING, TD3_REPO), curves="variant"),
    Experiment("td3repo_onebyone_ddpg", "Which detail of the td3-repo preset costs DDPG its pendulum 1000: "
               f"DDPG, {ONE_BY_ONE_STEPS // 1000}k steps, each field on from the defaults and off from the preset",
               envs=(PENDULUM,), algos=("ddpg",), fixed=(("total_steps", ONE_BY_ONE_STEPS),),
               variants=_one_at_a_time((), TD3_REPO_TRAINING, TD3_REPO), curves="variant"),
]}
MUJOCO_SUFFIX = "_mujoco"


def mujoco_twin(experiment: Experiment) -> Experiment:
    """``experiment`` on the MuJoCo twins of its tasks (``InvertedPendulum-v5``, ``Hopper-v5``), named
    ``<name>_mujoco``. The report ran PyBullet, so the twin shows none of the report's numbers."""
    return dataclasses.replace(
        experiment, name=experiment.name + MUJOCO_SUFFIX, description=f"{experiment.description} [MuJoCo]",
        envs=tuple(on_simulator(env_id, "mujoco") for env_id in experiment.envs),
        report_returns=None, report_outcomes=None,
        runs_of=None if experiment.runs_of is None else experiment.runs_of + MUJOCO_SUFFIX)


# The report's future work on the report's tasks: n = 3 beside n = 1 (Table 1's runs), with its MuJoCo twin.
EXPERIMENTS["nstep"] = Experiment(
    "nstep", "Beyond the report: 3-step returns against one-step, DDPG and DDPG + PER", envs=(PENDULUM, HOPPER),
    variants=((), (("n_step", 3),)), curves="variant")  # n = 1 is table1's runs
EXPERIMENTS.update({twin.name: twin for twin in map(mujoco_twin, list(EXPERIMENTS.values()))})
# More locomotion tasks, on MuJoCo alone (the simulator students run; no twin, no report numbers).
LOCOMOTION = ("HalfCheetah-v5", "Walker2d-v5")
EXPERIMENTS["locomotion_mujoco"] = Experiment(
    "locomotion_mujoco", "Beyond the report: does PER's effect carry to HalfCheetah and Walker2d? [MuJoCo]",
    envs=LOCOMOTION, versus=True)
ALL = ("table1", "figure1")  # figure2 uses table1's runs; the ablation and the alpha0 control on request


def get_experiment(name: str) -> Experiment:
    """The experiment called ``name``; a ValueError naming the allowed names where there is none."""
    try:
        return EXPERIMENTS[name]
    except KeyError:
        raise ValueError(f"unknown experiment {name!r}; choose from {sorted(EXPERIMENTS)} or 'all'") from None


def experiment_names(name: str, simulator: str = "pybullet") -> tuple[str, ...]:
    """The experiments ``name`` stands for on ``simulator``: those of ``ALL`` for ``all``, else ``name``
    itself (checked); on ``mujoco``, their ``_mujoco`` twins."""
    from ddpg_lib.core.validation import choice

    choice("simulator", simulator, SIMULATORS)
    names = ALL if name == "all" else (get_experiment(name).name,)
    if simulator == "mujoco":
        names = tuple(n if n.endswith(MUJOCO_SUFFIX) else n + MUJOCO_SUFFIX for n in names)
    return tuple(get_experiment(n).name for n in names)


def experiment_configs(name: str, seeds: Iterable[int] | None = None, **overrides: object) -> list[TrainConfig]:
    """Every config of experiment ``name`` on ``seeds`` (default: ``DEFAULT_SEEDS``), with ``overrides``."""
    return get_experiment(name).configs(DEFAULT_SEEDS if seeds is None else seeds, **overrides)
