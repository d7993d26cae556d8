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


BUILD_WITH_DEPRECATIONS_AS_ERRORS = """
import sys, warnings
from setuptools.warnings import SetuptoolsDeprecationWarning
warnings.simplefilter("error", SetuptoolsDeprecationWarning)
from setuptools import build_meta
print(build_meta.build_wheel(sys.argv[1]))
"""


def test_the_package_builds_with_setuptools_deprecations_as_errors(tmp_path):
    """The license is an SPDX string (PEP 639): setuptools ends support for the TOML-table form on
    2027-02-18, and every lesson's setup cell installs this repository. The wheel is built from a copy
    of the sources, with setuptools' deprecation warnings turned into errors."""
    import zipfile

    source = tmp_path / "source"
    source.mkdir()
    for name in ("pyproject.toml", "README.md", "LICENSE"):
        shutil.copy(ROOT / name, source / name)
    shutil.copytree(ROOT / "ddpg_lib", source / "ddpg_lib", ignore=shutil.ignore_patterns("__pycache__"))
    (tmp_path / "dist").mkdir()
    built = subprocess.run([sys.executable, "-c", BUILD_WITH_DEPRECATIONS_AS_ERRORS, str(tmp_path / "dist")],
                           cwd=source, capture_output=True, text=True)
    assert built.returncode == 0, built.stderr[-3000:]
    wheel = tmp_path / "dist" / built.stdout.strip().splitlines()[-1]
    with zipfile.ZipFile(wheel) as archive:
        metadata = next(n for n in archive.namelist() if n.endswith(".dist-info/METADATA"))
        text = archive.read(metadata).decode()
        assert "License-Expression: MIT" in text
        assert any(n.endswith(".dist-info/licenses/LICENSE") for n in archive.namelist())
