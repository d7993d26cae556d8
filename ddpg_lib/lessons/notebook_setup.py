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
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

from ddpg_lib.run.files import atomic_write_text
from ddpg_lib.run.tasks import MUJOCO_EQUIVALENT, REPORT_TASKS
from ddpg_lib.run.tasks import SIMULATORS as TASK_SIMULATORS

# The GitHub repository, ``owner/name``: the setup cell clones it, the "Open in Colab" badges link
# to it. A fork changes it everywhere with ``python -m ddpg_lib.lessons.notebook_setup set-repo OWNER/NAME``.
REPO_SLUG = "ddpg-per/ddpg-per"
SIMULATOR_ENV = "DDPG_LIB_SIMULATOR"
SIMULATORS = ("auto", *TASK_SIMULATORS)  # auto: PyBullet where it installs, else MuJoCo
# How long a source build of pybullet takes (Python >= 3.12 has no wheel): minutes, see the README.
PYBULLET_BUILD_MINUTES = "several"


def in_colab() -> bool:
    return "google.colab" in sys.modules


def colab_url(notebook: str, slug: str = REPO_SLUG) -> str:
    """The "Open in Colab" address of ``notebooks/<notebook>`` on the main branch."""
    return f"https://colab.research.google.com/github/{slug}/blob/main/notebooks/{notebook}"


def colab_badge(notebook: str, slug: str = REPO_SLUG) -> str:
    """The Markdown of the badge that opens ``notebook`` in Colab."""
    return (f"[![Open in Colab](https://colab.research.google.com/assets/colab-badge.svg)]"
            f"({colab_url(notebook, slug)})")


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


# GitHub's rules: an owner (user or organisation) has 1-39 letters, digits or single hyphens, neither
# first nor last; a repository name 1-100 letters, digits, ".", "-" or "_", other than "." and "..".
OWNER_PATTERN = re.compile(r"[A-Za-z0-9](?:-?[A-Za-z0-9]){0,38}")
NAME_PATTERN = re.compile(r"[A-Za-z0-9._-]{1,100}")
_SLUG_LINE = re.compile(r'^REPO_SLUG = "([^"\n]*)"$', re.MULTILINE)


def check_slug(slug: str) -> str:
    """``slug`` if it is a GitHub ``owner/name``, else ``ValueError`` saying which rule it breaks."""
    if not isinstance(slug, str) or slug.count("/") != 1:
        raise ValueError(f"slug must look like owner/name, got {slug!r}")
    owner, name = slug.split("/")
    if len(owner) > 39 or not OWNER_PATTERN.fullmatch(owner):
        raise ValueError(f"slug: the owner {owner!r} must be 1-39 letters, digits or single hyphens, "
                         "not starting or ending with a hyphen (GitHub's rule)")
    if not NAME_PATTERN.fullmatch(name) or name in (".", "..") or name.lower().endswith(".git"):
        raise ValueError(f"slug: the repository name {name!r} must be 1-100 letters, digits, '.', '-' or '_', "
                         "not '.', '..' or ending in .git (GitHub's rule)")
    return slug


def set_repo(slug: str, root: Path | None = None) -> list[Path]:
    """Replace the repository slug in this file and in the README and every lesson under ``root``
    (default: this checkout), for a fork; returns the files changed.

    The slug is checked against GitHub's rules first, and every new text is checked to still parse
    (the notebooks as JSON, this file as Python) before anything is written. Each file is written
    atomically, this one last, so that an interrupted run leaves every file whole and running the
    command again (it reads the current slug from this file) finishes the job or undoes it.
    """
    check_slug(slug)
    root = Path(root) if root is not None else Path(__file__).resolve().parents[2]
    source = Path(__file__).resolve()
    current = _current_slug(source)
    files = [root / "README.md", *sorted((root / "notebooks").glob("[0-9]*.*")), source]
    new_texts = {}
    for path in files:
        text = path.read_text(encoding="utf-8") if path.is_file() else ""
        if current != slug and current in text:
            new_texts[path] = _still_valid(path, text.replace(current, slug))
    for path, text in new_texts.items():
        atomic_write_text(path, text)
    return list(new_texts)


def _current_slug(source: Path) -> str:
    """The slug that ``REPO_SLUG = "..."`` in ``source`` holds (what an earlier ``set-repo`` wrote)."""
    found = _SLUG_LINE.search(source.read_text(encoding="utf-8"))
    if found is None:
        raise ValueError(f"{source}: no REPO_SLUG line to read the current slug from")
    return found.group(1)


def _still_valid(path: Path, text: str) -> str:
    """``text`` if it still parses as what ``path`` is (JSON for ``.ipynb``, Python for ``.py``)."""
    try:
        if path.suffix == ".ipynb":
            json.loads(text)
        elif path.suffix == ".py":
            compile(text, str(path), "exec")
    except (ValueError, SyntaxError) as err:
        raise ValueError(f"{path}: the new slug would break the file ({type(err).__name__}: {err}); "
                         "nothing was written") from None
    return text


def _main(argv: list[str]) -> int:
    """``set-repo OWNER/NAME``: one line on success per file, one line on stderr and exit code 2 on error."""
    if len(argv) != 2 or argv[0] != "set-repo":
        print("usage: python -m ddpg_lib.lessons.notebook_setup set-repo OWNER/NAME", file=sys.stderr)
        return 2
    try:
        changed = set_repo(argv[1])
    except (ValueError, OSError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    for path in changed:
        print(f"updated {path}")
    if not changed:
        print(f"the repository is {argv[1]} already: nothing to change")
    return 0


if __name__ == "__main__":
    sys.exit(_main(sys.argv[1:]))
