"""The task ids this library runs, which simulator runs each, and each report task's MuJoCo twin.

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


def simulator_of(env_id: str) -> str:
    """``pybullet`` or ``mujoco``: the simulator that runs ``env_id`` (a ValueError for an unknown id)."""
    check_env_id(env_id)
    return "pybullet" if env_id in PYBULLET_IDS else "mujoco"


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
    """Raise ``ValueError`` listing the supported ids if ``env_id`` is not one of them."""
    if env_id not in SUPPORTED_IDS:
        raise ValueError(f"unknown env_id {env_id!r}; supported: PyBullet {list(PYBULLET_IDS)}, "
                         f"MuJoCo {list(MUJOCO_IDS)}")


# The report's two tasks by their short names, as the lessons ask for them.
REPORT_TASKS = {"pendulum": "InvertedPendulumBulletEnv-v0", "hopper": "HopperBulletEnv-v0"}


def task_id(task: str, simulator: str) -> str:
    """The id of report task ``task`` (``pendulum`` or ``hopper``) on ``simulator``."""
    choice("task", task, tuple(REPORT_TASKS))
    return on_simulator(REPORT_TASKS[task], simulator)
