"""What a lesson needs where it runs: Colab, Jupyter or a script — in one place.

Every lesson starts with the same setup cell. In Colab it clones the repository and installs the
library without any simulator (a few seconds: Colab already has torch, numpy, matplotlib and
ipywidgets, and they are left as they are), then calls :func:`prepare_notebook`. A lesson that
trains or renders asks for its task with :func:`task_env`, which installs the simulator it needs:

* PyBullet (the report's tasks) where it installs from a wheel: Python <= 3.11, or where the user
  opts into building it from source (``build_pybullet=True``, or ``DDPG_LIB_SIMULATOR=pybullet``);
* otherwise the MuJoCo counterpart (``InvertedPendulum-v5``, ``Hopper-v5``), from wheels on every
  Python. ``DDPG_LIB_SIMULATOR=mujoco`` picks it everywhere.

Outside Colab nothing is installed: the tasks come from what is importable, and the error names
the ``pip install`` that is missing.
"""

from __future__ import annotations

import importlib
import os
import subprocess
import sys
import time
from pathlib import Path

from ddpg_lib.run.tasks import MUJOCO_EQUIVALENT, REPORT_TASKS
from ddpg_lib.run.tasks import SIMULATORS as TASK_SIMULATORS

# The GitHub repository, ``owner/name``: the setup cell clones it, the "Open in Colab" badges link
# to it. A fork changes it everywhere with ``python scripts/set_repo.py OWNER/NAME``.
REPO_SLUG = "ddpg-per/ddpg-per"
SIMULATOR_ENV = "DDPG_LIB_SIMULATOR"
SIMULATORS = ("auto", *TASK_SIMULATORS)  # auto: PyBullet where it installs, else MuJoCo
# How long a source build of pybullet takes (Python >= 3.12 has no wheel): minutes, see the README.
PYBULLET_BUILD_MINUTES = "several"


def in_colab() -> bool:
    return "google.colab" in sys.modules


def prepare_notebook() -> None:
    """Give MuJoCo a headless OpenGL backend for rendering (EGL, else OSMesa, whichever is installed)
    where there is no display (Colab, a server's Jupyter) and ``MUJOCO_GL`` is not set; in Colab, also
    let ipywidgets 8 draw (Colab's custom widget manager; harmless with 7.x)."""
    from ctypes.util import find_library

    headless = in_colab() or (sys.platform.startswith("linux") and not os.environ.get("DISPLAY"))
    if headless and "MUJOCO_GL" not in os.environ:
        backend = "egl" if find_library("EGL") else "osmesa" if find_library("OSMesa") else None
        if backend is not None:
            os.environ["MUJOCO_GL"] = backend
    if not in_colab():
        return
    from google.colab import output

    output.enable_custom_widget_manager()


def task_env(task: str, simulator: str | None = None, build_pybullet: bool = False) -> str:
    """The environment id a lesson uses for ``task`` (``pendulum`` or ``hopper``), installing its
    simulator in Colab if needed.

    ``simulator``: ``auto`` (default; also read from ``DDPG_LIB_SIMULATOR``), ``pybullet`` or
    ``mujoco``. ``build_pybullet=True`` allows building PyBullet from source where it has no wheel
    (Python >= 3.12: several minutes).
    """
    from ddpg_lib.core.validation import choice as check_choice

    check_choice("task", task, sorted(REPORT_TASKS))
    choice = check_choice("simulator", simulator or os.environ.get(SIMULATOR_ENV) or "auto", list(SIMULATORS))
    pybullet_id = REPORT_TASKS[task]
    mujoco_id = MUJOCO_EQUIVALENT[pybullet_id]
    if choice != "mujoco" and _pybullet_ready(allow_build=build_pybullet or choice == "pybullet"):
        return pybullet_id
    if choice == "pybullet":
        raise ImportError("simulator='pybullet' was asked for but pybullet cannot be imported; "
                          "pip install pybullet pybullet_envs_gymnasium")
    _mujoco_ready()
    print(f"Using MuJoCo's {mujoco_id} for {pybullet_id} (Python {sys.version_info.major}.{sys.version_info.minor}"
          f"{'' if sys.version_info < (3, 12) else ' has no PyBullet wheel'}): the lesson trains on MuJoCo; its "
          "evidence shows the committed runs of both simulators, and the report's own numbers are PyBullet's.")
    return mujoco_id


def _importable(*modules: str) -> bool:
    from ddpg_lib.run.envs import quiet_c_output  # pybullet prints a banner from C when imported

    importlib.invalidate_caches()
    try:
        with quiet_c_output():
            for module in modules:
                importlib.import_module(module)
    except ImportError:
        return False
    return True


def _pybullet_ready(allow_build: bool) -> bool:
    if _importable("pybullet", "pybullet_envs_gymnasium"):
        return True
    has_wheel = sys.version_info < (3, 12)
    if not in_colab() or not (has_wheel or allow_build):
        return False
    if not has_wheel:
        print(f"Building pybullet from source for Python {sys.version_info.major}.{sys.version_info.minor}: "
              f"{PYBULLET_BUILD_MINUTES} minutes...")
    _install_extra("pybullet")
    return _importable("pybullet", "pybullet_envs_gymnasium")


def _mujoco_ready() -> None:
    if _importable("mujoco"):
        return
    if not in_colab():
        raise ImportError('the MuJoCo tasks need mujoco: pip install "gymnasium[mujoco]"')
    _install_extra("mujoco")
    if not _importable("mujoco"):
        raise ImportError('installing mujoco failed: pip install "gymnasium[mujoco]"')


def _install_extra(extra: str) -> None:
    """``pip install -e <repository>[extra]``: the library's own extra, nothing else changed."""
    repo = Path(__file__).resolve().parents[2]  # ddpg_lib/lessons/ -> the repository
    started = time.perf_counter()
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "-e", f"{repo}[{extra}]"], check=True)
    print(f"installed the {extra} extra in {time.perf_counter() - started:.0f} s")
