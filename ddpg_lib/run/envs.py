"""Environments: the report's PyBullet tasks and their MuJoCo counterparts, behind one ``make_env``.

PyBullet ids come from ``pybullet_envs_gymnasium`` (registered on first use). ``pybullet`` 3.2.7
ships wheels only up to Python 3.11; on newer Pythons ``pip`` builds it from source, which takes
several minutes. The MuJoCo ids (``InvertedPendulum-v5``, ``Hopper-v5``, ...) install from wheels on
every Python and are a first-class alternative; note that PyBullet's locomotion tasks are harder
variants (from Roboschool) and their returns are not comparable with MuJoCo's.

Every episode cap is 1000 steps. ``terminated`` marks a true terminal state (the hopper fell);
``truncated`` marks the time limit, which must still bootstrap.
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager

import gymnasium as gym
import numpy as np

from ddpg_lib.run.tasks import (  # noqa: F401  (the task ids and their checks live in ddpg_lib.run.tasks)
    MUJOCO_EQUIVALENT,
    MUJOCO_IDS,
    PYBULLET_IDS,
    SIMULATORS,
    SUPPORTED_IDS,
    check_env_id,
    on_simulator,
    simulator_of,
)


@contextmanager
def quiet_c_output() -> Iterator[None]:
    """Silence what C code prints straight to the process's stdout and stderr: pybullet's
    ``pybullet build time`` banner at import and ``argv[0]=`` at connect, which would otherwise fill
    every notebook and log. Python exceptions still propagate."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        yield
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, devnull):
            os.close(fd)


def _register_pybullet(env_id: str) -> None:
    try:
        with quiet_c_output():
            import pybullet_envs_gymnasium  # noqa: F401  (registers the *BulletEnv-v0 ids)
    except ImportError as err:
        alternative = MUJOCO_EQUIVALENT.get(env_id, "the MuJoCo ids")
        raise ImportError(
            f"{env_id} needs pybullet and pybullet_envs_gymnasium (pip install pybullet "
            f"pybullet_envs_gymnasium; on Python > 3.11 pybullet builds from source, several minutes). "
            f"Or use {alternative}, which installs from wheels on every Python.") from err


def _require_mujoco(env_id: str) -> None:
    try:
        import mujoco  # noqa: F401
    except ImportError as err:
        raise ImportError(f'{env_id} needs MuJoCo: pip install -e ".[mujoco]" from this repository '
                          f'(or pip install "gymnasium[mujoco]")') from err


def make_env(env_id: str, seed: int | None = None, render_mode: str | None = None) -> gym.Env:
    """Create ``env_id`` with its 1000-step time limit; with ``seed``, seed its reset and action space.

    What PyBullet's C code prints at import and connect is silenced (with ``seed``; without one, the
    first reset happens later, outside, and prints its ``argv[0]=`` line).

    ``seed`` resets the environment once (``env.reset(seed=seed)``) so that the next
    ``env.reset()`` continues a seeded stream, and seeds ``env.action_space``. The training loop
    passes an explicit seed to every reset instead, which makes each episode reproducible alone.
    """
    check_env_id(env_id)
    simulator = simulator_of(env_id)
    if simulator == "pybullet":
        _register_pybullet(env_id)
    elif simulator == "mujoco":
        _require_mujoco(env_id)
    with quiet_c_output():  # PyBullet connects to its physics server at the first reset
        try:
            env = gym.make(env_id, render_mode=render_mode)
        except gym.error.Error as err:  # an id gymnasium knows of but cannot make here (a missing module, ...)
            raise ValueError(f"env_id {env_id!r}: gymnasium cannot make it ({err})") from None
        if seed is not None:
            env.reset(seed=seed)
    if seed is not None:
        env.action_space.seed(seed)
    return env


def env_dims(env: gym.Env) -> tuple[int, int]:
    """(obs_dim, act_dim) of a flat Box-observation, Box-action environment."""
    obs_space, act_space = env.observation_space, env.action_space
    task = f"env_id {env.spec.id!r}" if env.spec is not None else "the environment"
    if not isinstance(act_space, gym.spaces.Box):
        raise ValueError(f"DDPG needs continuous actions (a Box action space); {task} has {act_space}")
    if not isinstance(obs_space, gym.spaces.Box) or len(obs_space.shape) != 1:
        raise ValueError(f"DDPG here needs flat observations (a 1-d Box); {task} has {obs_space}")
    return int(obs_space.shape[0]), int(act_space.shape[0])


# The PyBullet locomotion envs (Roboschool's WalkerBase) keep the last step's reward in these parts.
PYBULLET_WALKER_TERMS = ("alive", "progress", "electricity_cost", "joints_at_limit_cost", "feet_collision_cost")


def is_locomotion(env_id: str) -> bool:
    """True for the tasks whose robot moves along x (Hopper, Walker, HalfCheetah, Ant, Humanoid)."""
    return any(name in env_id for name in ("Hopper", "Walker", "HalfCheetah", "Ant", "Humanoid"))


def forward_position(env: gym.Env) -> float:
    """The torso's x coordinate in metres for a locomotion task (PyBullet or MuJoCo), else NaN."""
    base = env.unwrapped
    robot = getattr(base, "robot", None)
    if robot is not None and getattr(robot, "body_xyz", None) is not None:
        return float(robot.body_xyz[0])
    if getattr(base, "data", None) is not None and env.spec is not None and is_locomotion(env.spec.id):
        return float(base.data.qpos[0])
    return math.nan


def reward_terms(env: gym.Env, info: dict) -> dict[str, float]:
    """The last step's reward split into its parts, where the environment exposes them.

    PyBullet walkers: alive bonus, progress, electricity, joint-limit and foot-collision costs.
    MuJoCo: the ``reward_*`` entries of ``info`` (forward, ctrl, survive, ...). Elsewhere: empty.
    """
    parts = getattr(env.unwrapped, "rewards", None)
    if parts is not None and len(parts) == len(PYBULLET_WALKER_TERMS):
        return {name: float(v) for name, v in zip(PYBULLET_WALKER_TERMS, parts)}
    return {k[len("reward_"):]: float(v) for k, v in info.items() if k.startswith("reward_")}


def pole_lean(env_id: str, obs: np.ndarray) -> np.ndarray:
    """|sin(theta)| of the pole angle from a batch of inverted-pendulum observations.

    PyBullet's observation is (x, x_dot, cos theta, sin theta, theta_dot); MuJoCo's
    ``InvertedPendulum-v5`` is (x, theta, x_dot, theta_dot).
    """
    obs = np.asarray(obs)
    if env_id == "InvertedPendulumBulletEnv-v0":
        return np.abs(obs[:, 3])
    if env_id == "InvertedPendulum-v5":
        return np.abs(np.sin(obs[:, 1]))
    raise ValueError(f"env_id must be InvertedPendulumBulletEnv-v0 or InvertedPendulum-v5, got {env_id!r}")
