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
path. A third runs every lesson on CPython 3.13, Colab's own Python, where PyBullet truly has no wheel
and no blocker is needed: with ``DDPG_LIB_COLAB_PYTHON313`` naming that interpreter (``.ci/run`` makes
one from Debian 13's packages, ``.ci/python313.sh``); its virtual environment takes torch 2.13.0 from
the package index, the CUDA build Colab has, which runs on the CPU. Slow (virtual environments,
installs, twenty notebook runs: many minutes), so it runs only with ``DDPG_LIB_COLAB_SIM=1``, which
``.ci/run`` sets: ``DDPG_LIB_COLAB_SIM=1 DDPG_LIB_QUICK=1 python -m pytest tests/test_colab_simulation.py
-q``. Per-cell wall times (the install times the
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
# The lessons that show committed results: both simulators' side by side (ddpg_lib.lessons.committed).
WITH_RESULTS = [name for name in LESSONS if any(call in (ROOT / "notebooks" / f"{name}.py").read_text()
                                                for call in ("both_simulators(", "twins("))]
SHOWN = "{}: experiment "  # the line both_simulators prints for each simulator
# What Colab has before any cell runs (ipywidgets: Colab has long shipped 7.7.x).
COLAB_PACKAGES = ["numpy", "scipy", "matplotlib", "ipywidgets==7.7.*", "ipykernel", "nbclient", "nbformat",
                  "tqdm", "numba", "pandas", "pillow"]

pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(os.environ.get("DDPG_LIB_COLAB_SIM") != "1",
                                 reason="the Colab simulation runs with DDPG_LIB_COLAB_SIM=1 (.ci/run sets it)")]


def test_every_lesson_is_simulated():
    assert len(LESSONS) == 7, LESSONS
    assert WITH_RESULTS == ["02_ddpg_pendulum", "03_adding_per", "04_beta_schedules", "05_hopper_comparison",
                            "06_lap_pal", "07_does_it_carry"]
    assert WITH_SIMULATOR == WITH_RESULTS  # a lesson shows the results of the simulator it asks for


PYTHON313 = os.environ.get("DDPG_LIB_COLAB_PYTHON313")


def make_colab(base: Path, interpreter: str) -> dict:
    """A virtual environment of ``interpreter`` with Colab's packages, a bare clone of HEAD and the stub's
    startup file. pip comes from the package index, not from the interpreter's ensurepip (Debian's
    points at wheels of the system's own, older Python)."""
    venv = base / "venv"
    subprocess.run([interpreter, "-m", "venv", "--without-pip", str(venv)], check=True)
    python = venv / "bin" / "python"
    wheels = base / "pip_wheel"
    subprocess.run([sys.executable, "-m", "pip", "download", "--quiet", "--no-deps", "-d", str(wheels), "pip"],
                   check=True)
    pip_wheel = str(next(wheels.glob("pip-*.whl")))
    subprocess.run([str(python), f"{pip_wheel}/pip", "install", "--quiet", "--no-index", pip_wheel], check=True)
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


@pytest.fixture(scope="module")
def colab(tmp_path_factory):
    """Colab on this Python (3.11: both simulators install from wheels)."""
    return make_colab(tmp_path_factory.mktemp("colab"), sys.executable)


@pytest.fixture(scope="module")
def colab313(tmp_path_factory):
    """Colab on its own Python, 3.13."""
    if not PYTHON313:
        pytest.skip("set DDPG_LIB_COLAB_PYTHON313 to a CPython 3.13 (.ci/python313.sh makes one; .ci/run does)")
    version = subprocess.run([PYTHON313, "-c", "import sys; print(sys.version_info[:2])"], capture_output=True,
                             text=True, check=True).stdout.strip()
    assert version == "(3, 13)", f"DDPG_LIB_COLAB_PYTHON313 is Python {version}"
    return make_colab(tmp_path_factory.mktemp("colab313"), PYTHON313)


def run_like_colab(colab: dict, lesson: str, no_pybullet: bool) -> dict:
    name = f"{lesson}{'_mujoco' if no_pybullet else ''}"
    print(f"\n{name} on {colab['python']}")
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
    if lesson in WITH_RESULTS:  # both simulators' committed results, whichever the kernel runs
        assert SHOWN.format("PyBullet") in text and SHOWN.format("MuJoCo") in text


@pytest.mark.parametrize("lesson", WITH_SIMULATOR)
def test_lesson_runs_as_in_colab_without_pybullet(colab, lesson):
    result = run_like_colab(colab, lesson, no_pybullet=True)
    assert_mujoco_path(outputs_text(result["executed"]))


@pytest.mark.parametrize("lesson", LESSONS)
def test_lesson_runs_as_in_colab_on_its_python_313(colab313, lesson):
    """Colab's interpreter: no PyBullet wheel, no blocker; the MuJoCo path is the only one."""
    result = run_like_colab(colab313, lesson, no_pybullet=False)
    text = outputs_text(result["executed"])
    assert "Traceback" not in text
    if lesson in WITH_SIMULATOR:
        assert_mujoco_path(text)
        assert "has no PyBullet wheel" in text


def assert_mujoco_path(text: str) -> None:
    assert "Using MuJoCo" in text
    assert "Traceback" not in text
    # Colab's path still shows both simulators' committed runs, each named by a line of its own.
    assert SHOWN.format("MuJoCo") in text and SHOWN.format("PyBullet") in text
