"""What makes the lessons run where students open them: the shared setup cell, the badges, finding
the committed results from anywhere, the simulator choice, and stored outputs that read well."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import ddpg_lib
from ddpg_lib import TrainConfig, make_env, train
from ddpg_lib.lessons import paths
from ddpg_lib.lessons.notebook_setup import REPO_SLUG, task_env
from ddpg_lib.lessons.paths import RESULTS_ENV, find_results_dir
from ddpg_lib.run.envs import pole_lean
from ddpg_lib.run.evaluation import evaluate_episodes
from ddpg_lib.run.results import RunResult, content_digest

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOKS = sorted((ROOT / "notebooks").glob("[0-9]*.ipynb"))
sys.path.insert(0, str(ROOT / "scripts"))
from set_repo import set_repo  # noqa: E402  (a maintainer's script, not part of the package)


def colab_url(notebook: str, slug: str = REPO_SLUG) -> str:
    """The "Open in Colab" address of ``notebooks/<notebook>`` on the main branch of ``slug``."""
    return f"https://colab.research.google.com/github/{slug}/blob/main/notebooks/{notebook}"


def code_cells(path: Path) -> list[str]:
    return [c["source"] if isinstance(c["source"], str) else "".join(c["source"])
            for c in json.loads(path.read_text())["cells"] if c["cell_type"] == "code"]


def test_every_lesson_starts_with_the_same_setup_cell_and_slug():
    assert len(NOTEBOOKS) == 7
    first = {code_cells(nb)[0] for nb in NOTEBOOKS}
    assert len(first) == 1, "the setup cells differ"
    cell = first.pop()
    assert f'REPO = "{REPO_SLUG}"' in cell and "DDPG_LIB_REPO_URL" in cell and "prepare_notebook()" in cell
    for tool in ("pytest", "ruff", "nbmake", "jupytext", "hypothesis", "requirements.txt"):
        assert tool not in cell  # Colab installs the library, never the development tools


def test_badges_use_the_one_slug():
    readme = (ROOT / "README.md").read_text()
    for nb in NOTEBOOKS:
        assert colab_url(nb.name) in nb.read_text()
        assert colab_url(nb.name) in readme, nb.name
    slugs = set(re.findall(r"colab\.research\.google\.com/github/([^/]+/[^/]+)/", readme))
    assert slugs == {REPO_SLUG}


def test_set_repo_rewrites_every_place(tmp_path):
    (tmp_path / "notebooks").mkdir()
    (tmp_path / "README.md").write_text(f"see {colab_url('01_sum_tree.ipynb')}\n")
    (tmp_path / "notebooks" / "01_x.py").write_text(f'REPO = "{REPO_SLUG}"\n')
    (tmp_path / "ddpg_lib" / "lessons").mkdir(parents=True)
    source = tmp_path / "ddpg_lib" / "lessons" / "notebook_setup.py"
    source.write_text(f'REPO_SLUG = "{REPO_SLUG}"\n')
    changed = set_repo("someone/fork", root=tmp_path)
    assert (tmp_path / "README.md").read_text() == f"see {colab_url('01_sum_tree.ipynb', 'someone/fork')}\n"
    assert 'REPO = "someone/fork"' in (tmp_path / "notebooks" / "01_x.py").read_text()
    assert changed == [tmp_path / "README.md", tmp_path / "notebooks" / "01_x.py", source]  # the slug's source last
    assert source.read_text() == 'REPO_SLUG = "someone/fork"\n'
    with pytest.raises(ValueError, match="owner/name"):
        set_repo("no-slash", root=tmp_path)


def test_results_are_found_from_an_empty_directory_beside_the_installed_library(tmp_path, monkeypatch):
    monkeypatch.delenv(RESULTS_ENV, raising=False)
    monkeypatch.chdir(tmp_path)  # like Colab's /content: no results/ here or above
    assert find_results_dir() == (Path(ddpg_lib.__file__).resolve().parent.parent / "results").resolve()
    assert paths.PACKAGE_DIR == Path(ddpg_lib.__file__).resolve().parent


def test_results_env_var_wins_and_a_wrong_one_is_named(tmp_path, monkeypatch):
    (tmp_path / "mine" / "runs").mkdir(parents=True)
    monkeypatch.setenv(RESULTS_ENV, str(tmp_path / "mine"))
    assert find_results_dir(ROOT) == (tmp_path / "mine").resolve()
    monkeypatch.setenv(RESULTS_ENV, str(tmp_path / "missing"))
    with pytest.raises(FileNotFoundError, match=f"tried {tmp_path / 'missing' / 'runs'}.*Fix: {RESULTS_ENV}="):
        find_results_dir()


def test_missing_results_error_lists_every_place_and_the_fix(tmp_path, monkeypatch):
    monkeypatch.delenv(RESULTS_ENV, raising=False)
    monkeypatch.setattr(paths, "PACKAGE_DIR", tmp_path / "site" / "ddpg_lib")
    (tmp_path / "a" / "b").mkdir(parents=True)
    with pytest.raises(FileNotFoundError) as err:
        find_results_dir(tmp_path / "a" / "b")
    message = str(err.value)
    for place in (tmp_path / "a" / "b", tmp_path / "a", tmp_path / "site"):
        assert str(place / "results" / "runs") in message
    assert RESULTS_ENV in message and "pip install -e" in message


def test_task_env_choices(capsys):
    assert task_env("pendulum") == "InvertedPendulumBulletEnv-v0"  # pybullet is importable here
    assert task_env("hopper", simulator="mujoco") == "Hopper-v5"
    assert "Using MuJoCo's Hopper-v5" in capsys.readouterr().out
    with pytest.raises(ValueError, match="task must be one of"):
        task_env("cartpole")
    with pytest.raises(ValueError, match="simulator must be one of"):
        task_env("pendulum", simulator="bullet")


@pytest.mark.parametrize("code", [
    "from ddpg_lib import make_env; make_env('HopperBulletEnv-v0', seed=0)",
    "from ddpg_lib.lessons.notebook_setup import task_env; task_env('hopper')",  # the lessons' first import of pybullet
])
def test_pybullet_prints_nothing_from_c(code):
    done = subprocess.run([sys.executable, "-c", code + "; print('done')"], capture_output=True, text=True,
                          check=True)
    assert done.stdout.strip() == "done" and "argv[0]" not in done.stderr and "build time" not in done.stderr


@pytest.mark.parametrize("nb", NOTEBOOKS, ids=lambda p: p.stem)
def test_stored_outputs_read_well(nb):
    """No pybullet noise, no progress bar frozen at its first state, no table printed as raw text."""
    for cell in json.loads(nb.read_text())["cells"]:
        for out in cell.get("outputs", []):
            text = "".join(out.get("text", "")) + "".join(out.get("data", {}).get("text/plain", ""))
            assert "argv[0]=" not in text and "pybullet build time" not in text, nb.name
            assert not re.search(r"(^|\s)0%\|", text), f"{nb.name}: a progress bar saved at 0%"
            if out.get("output_type") == "stream":
                assert "|---" not in text, f"{nb.name}: a table printed as text; display(Markdown(...)) it"


def test_pole_lean_reads_the_angle_for_both_simulators():
    bullet = np.array([[0.1, 0.0, np.cos(0.3), np.sin(0.3), 2.0]])
    mujoco = np.array([[0.1, 0.3, 0.0, 2.0]])
    np.testing.assert_allclose(pole_lean("InvertedPendulumBulletEnv-v0", bullet), [np.sin(0.3)])
    np.testing.assert_allclose(pole_lean("InvertedPendulum-v5", mujoco), [np.sin(0.3)])
    with pytest.raises(ValueError, match="env_id"):
        pole_lean("Hopper-v5", mujoco)


class _Still:
    def act(self, obs, explore=False):
        return np.zeros(3, dtype=np.float32)


def test_hopper_evaluation_records_length_distance_and_reward_parts():
    env = make_env("HopperBulletEnv-v0", seed=0)
    result = evaluate_episodes(_Still(), env, episodes=2, seed=0)
    assert result.lengths.dtype.kind == "i" and (result.lengths > 0).all()
    assert np.isfinite(result.distances).all() and (np.abs(result.distances) < 2).all()
    assert set(result.reward_parts) == {"alive", "progress", "electricity_cost", "joints_at_limit_cost",
                                        "feet_collision_cost"}
    np.testing.assert_allclose(sum(result.reward_parts.values()), result.returns, rtol=1e-9, atol=1e-9)
    pendulum = evaluate_episodes(_Still(), make_env("InvertedPendulumBulletEnv-v0", seed=0), episodes=1, seed=0)
    assert np.isnan(pendulum.distances).all() and pendulum.reward_parts == {}


def test_run_files_keep_the_new_measurements_and_old_files_still_load(tmp_path):
    config = TrainConfig(env_id="HopperBulletEnv-v0", total_steps=200, warmup_steps=300, eval_every=100,
                         eval_episodes=2, buffer_size=500, checkpoint_every=0)
    run = train(config, run_path=tmp_path / "run.json", progress=False)
    loaded = RunResult.load(tmp_path / "run.json")
    assert loaded.eval_lengths.shape == loaded.eval_distances.shape == (2, 2)
    np.testing.assert_array_equal(loaded.eval_lengths, run.eval_lengths)
    assert len(loaded.eval_reward_parts["alive"]) == 2
    data = json.loads((tmp_path / "run.json").read_text())
    for key in ("eval_lengths", "eval_distances", "eval_reward_parts"):  # a file from before the measurements
        del data[key]
    data["sha256"] = content_digest(data)  # with its own checksum, as every run file has one
    (tmp_path / "old.json").write_text(json.dumps(data))
    old = RunResult.load(tmp_path / "old.json")
    assert old.eval_lengths.size == 0 and old.eval_reward_parts == {} and old.best == run.best


def test_prepare_notebook_gives_mujoco_a_headless_backend_only_without_a_display(monkeypatch):
    import ctypes.util

    import ddpg_lib.lessons.notebook_setup as setup

    monkeypatch.setattr(setup.sys, "platform", "linux")
    monkeypatch.setattr(ctypes.util, "find_library", lambda name: "libEGL.so.1" if name == "EGL" else None)
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    monkeypatch.setenv("DISPLAY", ":0")
    setup.prepare_notebook()
    assert "MUJOCO_GL" not in os.environ  # a desktop's display renders as it is
    monkeypatch.delenv("DISPLAY")
    setup.prepare_notebook()
    assert os.environ["MUJOCO_GL"] == "egl"  # a headless server: EGL where it is installed
    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    setup.prepare_notebook()
    assert os.environ["MUJOCO_GL"] == "osmesa"  # the user's choice stays
