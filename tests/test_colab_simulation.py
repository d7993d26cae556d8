"""Every lesson, run the way Colab runs it (issue: lessons stopped in Colab with FileNotFoundError).

What Colab does, and this simulation with it:

* the kernel starts in an empty working directory (Colab's ``/content``), and the notebook file is
  not on that disk;
* ``google.colab`` is imported before the first cell (an IPython startup file imports a stub with
  ``output.enable_custom_widget_manager``);
* the setup cell clones the repository (here from a local bare clone of this checkout's HEAD, through
  ``DDPG_LIB_REPO_URL``, which the cell honours) and installs the library, and the lessons install
  their simulator; all into a virtual environment of their own, which starts with what Colab
  ships (torch, numpy, scipy, matplotlib, ipywidgets 7.7, tqdm, numba, pillow), so nothing touches the
  test environment;
* quick mode (``DDPG_LIB_QUICK=1``).

A second pass makes pybullet unimportable, so the lessons that need a simulator take their MuJoCo
path. Slow (a virtual environment, installs, eight notebook runs: several minutes), so it runs only
with ``DDPG_LIB_COLAB_SIM=1``, which ``.ci/run`` sets: ``DDPG_LIB_COLAB_SIM=1 DDPG_LIB_QUICK=1
python -m pytest tests/test_colab_simulation.py -q``. Per-cell wall times (the install times the
README quotes) are printed with ``-s``.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import nbformat
import pytest

ROOT = Path(__file__).resolve().parent.parent
SIM = Path(__file__).resolve().parent / "colab_sim"
LESSONS = sorted(p.stem for p in (ROOT / "notebooks").glob("[0-9]*.ipynb"))
WITH_SIMULATOR = [name for name in LESSONS if 'task_env("' in (ROOT / "notebooks" / f"{name}.py").read_text()]
# The lessons that show committed results: each prints which simulator's (ddpg_lib.lessons.committed).
WITH_RESULTS = [name for name in LESSONS if "committed_experiment(" in (ROOT / "notebooks" / f"{name}.py").read_text()]
SHOWN = "Committed results shown: {}"
# What Colab has before any cell runs (ipywidgets: Colab has long shipped 7.7.x).
COLAB_PACKAGES = ["numpy", "scipy", "matplotlib", "ipywidgets==7.7.*", "ipykernel", "nbclient", "nbformat",
                  "tqdm", "numba", "pillow"]

pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(os.environ.get("DDPG_LIB_COLAB_SIM") != "1",
                                 reason="the Colab simulation runs with DDPG_LIB_COLAB_SIM=1 (.ci/run sets it)")]


def test_every_lesson_is_simulated():
    assert len(LESSONS) == 6, LESSONS
    assert WITH_RESULTS == ["02_ddpg_pendulum", "03_adding_per", "04_beta_schedules", "05_hopper_comparison",
                            "06_lap_pal"]
    assert WITH_SIMULATOR == WITH_RESULTS  # a lesson shows the results of the simulator it asks for


@pytest.fixture(scope="module")
def colab(tmp_path_factory):
    """A virtual environment with Colab's packages, a bare clone of HEAD and the stub's startup file."""
    base = tmp_path_factory.mktemp("colab")
    venv = base / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    python = venv / "bin" / "python"
    pip = [str(python), "-m", "pip", "install", "--quiet", "--disable-pip-version-check"]
    subprocess.run([*pip, "torch==2.13.0"], check=True)
    subprocess.run([*pip, *COLAB_PACKAGES], check=True)
    bare = base / "repo.git"
    subprocess.run(["git", "clone", "--bare", "--quiet", str(ROOT), str(bare)], check=True)
    ipython_dir = base / "ipython"
    (ipython_dir / "profile_default" / "startup").mkdir(parents=True)
    shutil.copy(SIM / "startup.py", ipython_dir / "profile_default" / "startup" / "00-colab.py")
    store = base / "notebook_store"  # the notebook lives here, not in the working directory
    store.mkdir()
    return dict(base=base, python=python, bare=bare, ipython_dir=ipython_dir, store=store)


def run_like_colab(colab: dict, lesson: str, no_pybullet: bool) -> dict:
    name = f"{lesson}{'_mujoco' if no_pybullet else ''}"
    workdir = colab["base"] / f"content_{name}"
    workdir.mkdir()
    notebook = colab["store"] / f"{lesson}.ipynb"
    shutil.copy(ROOT / "notebooks" / f"{lesson}.ipynb", notebook)
    env = {k: v for k, v in os.environ.items() if not k.startswith(("DDPG_LIB_", "PYTHON", "VIRTUAL_ENV"))}
    env.update(DDPG_LIB_QUICK="1", DDPG_LIB_REPO_URL=f"file://{colab['bare']}", PYTHONPATH=str(SIM),
               IPYTHONDIR=str(colab["ipython_dir"]), COLAB_SIM_NO_PYBULLET="1" if no_pybullet else "0",
               PATH=f"{colab['python'].parent}:{env.get('PATH', '')}")
    out = colab["base"] / f"{name}.out.ipynb"
    done = subprocess.run([str(colab["python"]), str(SIM / "run_notebook.py"), str(notebook), str(workdir), str(out)],
                          env=env, cwd=workdir, capture_output=True, text=True)
    assert done.returncode == 0, f"{name} failed:\n{done.stderr[-4000:]}"
    assert (workdir / "ddpg-per" / "results" / "runs").is_dir(), "the setup cell did not clone the repository"
    timings = json.loads(done.stdout.strip().splitlines()[-1])
    executed = nbformat.read(out, as_version=4)
    code = [k for k, c in enumerate(executed.cells) if c.cell_type == "code"]
    setup_s = timings["cells"].get(f"cell {code[0]}", 0.0)
    task = [k for k in code if 'task_env("' in executed.cells[k].source]
    task_s = timings["cells"].get(f"cell {task[0]}", 0.0) if task else 0.0
    print(f"\n{name}: total {timings['total_s']} s, setup cell {setup_s} s, cell with task_env {task_s} s")
    return {"executed": executed, "setup_s": setup_s, "task_s": task_s}


def outputs_text(nb) -> str:
    return "\n".join(str(o.get("text", "")) + str(o.get("data", {}).get("text/plain", ""))
                     for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []))


@pytest.mark.parametrize("lesson", LESSONS)
def test_lesson_runs_as_in_colab(colab, lesson):
    result = run_like_colab(colab, lesson, no_pybullet=False)
    text = outputs_text(result["executed"])
    assert "Using MuJoCo" not in text  # PyBullet installs from its wheel on this Python
    assert "Traceback" not in text
    if lesson in WITH_RESULTS:  # the committed results of the simulator it runs, PyBullet's here
        assert SHOWN.format("PyBullet") in text and SHOWN.format("MuJoCo") not in text


@pytest.mark.parametrize("lesson", WITH_SIMULATOR)
def test_lesson_runs_as_in_colab_without_pybullet(colab, lesson):
    result = run_like_colab(colab, lesson, no_pybullet=True)
    text = outputs_text(result["executed"])
    assert "Using MuJoCo" in text
    assert "Traceback" not in text
    # Colab's path: the committed MuJoCo runs, or, for an experiment whose MuJoCo runs are not committed
    # yet, a line that says so before PyBullet's are shown; never PyBullet's as if they were the student's.
    fallback = "No committed MuJoCo runs"
    assert SHOWN.format("MuJoCo") in text or fallback in text, "the lesson did not say which runs it shows"
    assert SHOWN.format("PyBullet") not in text
    for line in (ln for ln in text.splitlines() if ln.startswith(fallback)):
        assert "not what a MuJoCo run should do" in line
