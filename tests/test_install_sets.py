"""What a user installs stays apart from the development set: the user's extras bring no test, lint or
cluster tools, the dev extra (which requirements.txt installs) has them all, and the bounds are
lower bounds, never pins; train's default output folder is git-ignored."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    tomllib = pytest.importorskip("tomli")

ROOT = Path(__file__).resolve().parent.parent
EXTRAS = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
DEV_TOOLS = ("pytest", "hypothesis", "nbmake", "ruff", "ray", "jupytext")


def _names(requirements: list[str]) -> set[str]:
    return {re.split(r"[\[<>=!~ ]", r, maxsplit=1)[0].lower() for r in requirements}


def _expanded(extra: str) -> set[str]:
    """The package names an extra brings, with the library's own extras it names expanded."""
    names = set()
    for requirement in EXTRAS[extra]:
        own = re.fullmatch(r"ddpg-lib\[(.+)\]", requirement)
        names |= set().union(*(_expanded(e) for e in own.group(1).split(","))) if own else _names([requirement])
    return names


@pytest.mark.parametrize("extra", ["pybullet", "mujoco", "notebooks"])
def test_user_extras_bring_no_development_tools(extra):
    assert not _expanded(extra) & set(DEV_TOOLS)


def test_dev_extra_has_every_development_tool_and_requirements_installs_it():
    assert set(DEV_TOOLS) | {"pybullet", "mujoco", "ipykernel"} <= _expanded("dev")
    lines = [line.strip() for line in (ROOT / "requirements.txt").read_text().splitlines()]
    assert "-e .[dev,docs]" in lines  # and the book's tools, which CI builds and checks
    assert {"sphinx", "myst-nb", "playwright", "jupyterlab"} <= _expanded("docs")


def test_bounds_are_lower_bounds_not_pins():
    for requirements in EXTRAS.values():
        assert not [r for r in requirements if "==" in r or "<" in r], requirements
    lines = [line for line in (ROOT / "requirements.txt").read_text().splitlines() if not line.startswith("#")]
    assert not [line for line in lines if "==" in line or "<" in line]


@pytest.mark.skipif(shutil.which("git") is None or not (ROOT / ".git").exists(), reason="not a git checkout")
def test_trains_default_output_folder_is_ignored_and_the_committed_runs_are_not():
    def ignored(path: str) -> bool:
        return subprocess.run(["git", "check-ignore", "-q", path], cwd=ROOT).returncode == 0

    assert ignored("runs/InvertedPendulumBulletEnv-v0__ddpg__seed0.json")
    assert not ignored("results/runs/InvertedPendulumBulletEnv-v0__ddpg__seed0.json")
