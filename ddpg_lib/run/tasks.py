"""The tasks this library knows, which simulator runs each, and each report task's MuJoCo twin; any other
task gymnasium can make trains too.

Plain data and checks, without importing a simulator, so that a config can be checked (and the CLI
answer ``--help``) before gymnasium, PyBullet or MuJoCo load. :func:`ddpg_lib.run.envs.make_env` builds them.
"""

from __future__ import annotations

from ddpg_lib.core.validation import choice

PYBULLET_IDS = (
    "InvertedPendulumBulletEnv-v0",
    "InvertedPendulumSwingupBulletEnv-v0",
    "InvertedDoublePendulumBulletEnv-v0",
    "HopperBulletEnv-v0",
    "Walker2DBulletEnv-v0",
    "HalfCheetahBulletEnv-v0",
    "AntBulletEnv-v0",
    "HumanoidBulletEnv-v0",
    "ReacherBulletEnv-v0",
)
MUJOCO_IDS = (
    "InvertedPendulum-v5",
    "InvertedDoublePendulum-v5",
    "Hopper-v5",
    "Walker2d-v5",
    "HalfCheetah-v5",
    "Ant-v5",
    "Humanoid-v5",
    "Swimmer-v5",
    "Reacher-v5",
    "Pusher-v5",
)
SUPPORTED_IDS = PYBULLET_IDS + MUJOCO_IDS
# The report's tasks and the MuJoCo task standing in for each where PyBullet is unavailable.
MUJOCO_EQUIVALENT = {"InvertedPendulumBulletEnv-v0": "InvertedPendulum-v5", "HopperBulletEnv-v0": "Hopper-v5"}
SIMULATORS = ("pybullet", "mujoco")


def _base(env_id: str) -> str:
    """``Hopper-v5`` -> ``Hopper``: the task without its version."""
    return env_id.rsplit("-v", 1)[0]


MUJOCO_TASKS = {_base(i) for i in MUJOCO_IDS}


def simulator_of(env_id: str) -> str:
    """``pybullet``, ``mujoco`` (any version of a MuJoCo task, ``Hopper-v4`` too), or ``other`` for every
    other task gymnasium can make (classic control such as ``Pendulum-v1``, Box2D, a third-party id)."""
    check_env_id(env_id)
    if env_id in PYBULLET_IDS or env_id.endswith("BulletEnv-v0"):
        return "pybullet"
    return "mujoco" if _base(env_id) in MUJOCO_TASKS else "other"


def on_simulator(env_id: str, simulator: str) -> str:
    """``env_id`` as run by ``simulator``: a report task's MuJoCo twin for ``mujoco``
    (``HopperBulletEnv-v0`` -> ``Hopper-v5``), the id itself where it already is that simulator's."""
    choice("simulator", simulator, SIMULATORS)
    if simulator_of(env_id) == simulator:
        return env_id
    twins = MUJOCO_EQUIVALENT if simulator == "mujoco" else {v: k for k, v in MUJOCO_EQUIVALENT.items()}
    if env_id not in twins:
        raise ValueError(f"env_id {env_id!r} has no {simulator} twin; twins: {MUJOCO_EQUIVALENT}")
    return twins[env_id]


def check_env_id(env_id: str) -> None:
    """Raise unless gymnasium can make ``env_id``: the tasks above are known without importing anything;
    any other id must be in gymnasium's registry (``Pendulum-v1``), or name the module that registers it
    (``module:Task-v0``, gymnasium's own form). The list above describes tasks; it is no gate."""
    if not isinstance(env_id, str) or not env_id:
        raise TypeError(f"env_id must be a gymnasium id (a string such as 'Hopper-v5'), got {env_id!r}")
    if env_id in SUPPORTED_IDS or ":" in env_id:
        return
    from gymnasium.envs.registration import registry  # gymnasium alone: no simulator loads here

    if env_id not in registry:
        raise ValueError(f"env_id {env_id!r}: gymnasium has no environment of that id (known here: PyBullet "
                         f"{list(PYBULLET_IDS)}, MuJoCo {list(MUJOCO_IDS)}, and gymnasium's registry, e.g. "
                         "Pendulum-v1)")


# The report's two tasks by their short names, as the lessons ask for them.
REPORT_TASKS = {"pendulum": "InvertedPendulumBulletEnv-v0", "hopper": "HopperBulletEnv-v0"}


def task_id(task: str, simulator: str) -> str:
    """The id of report task ``task`` (``pendulum`` or ``hopper``) on ``simulator``."""
    choice("task", task, tuple(REPORT_TASKS))
    return on_simulator(REPORT_TASKS[task], simulator)
