"""The seven lessons exist, are paired with their .py source, in sync, and collected by nbmake."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import jupytext

NOTEBOOKS = Path(__file__).resolve().parent.parent / "notebooks"
LESSONS = ["01_sum_tree", "02_ddpg_pendulum", "03_adding_per", "04_beta_schedules", "05_hopper_comparison",
           "06_lap_pal", "07_does_it_carry"]


def test_all_seven_lessons_are_paired_and_in_sync():
    assert sorted(p.stem for p in NOTEBOOKS.glob("[0-9]*.ipynb")) == LESSONS
    assert sorted(p.stem for p in NOTEBOOKS.glob("[0-9]*.py")) == LESSONS
    def cells(path):
        return [(c.cell_type, c.source.strip()) for c in jupytext.read(path).cells]

    for name in LESSONS:
        assert cells(NOTEBOOKS / f"{name}.ipynb") == cells(NOTEBOOKS / f"{name}.py"), \
            f"{name}: the pair is out of sync; run `jupytext --sync notebooks/{name}.py`"


def test_notebooks_stay_small_and_carry_outputs():
    for name in LESSONS:
        path = NOTEBOOKS / f"{name}.ipynb"
        assert path.stat().st_size < 2_000_000, name
        nb = jupytext.read(path)
        assert any(cell.get("outputs") for cell in nb.cells if cell.cell_type == "code"), name


def test_nbmake_collects_every_lesson():
    out = subprocess.run([sys.executable, "-m", "pytest", "--nbmake", "--collect-only", "-q", str(NOTEBOOKS)],
                         capture_output=True, text=True).stdout
    collected = [line.split("::")[0] for line in out.splitlines() if "::" in line]
    assert sorted(Path(path).stem for path in collected) == LESSONS, out


def test_every_lesson_ends_with_a_summary_and_exercises_with_solutions():
    import re

    for name in LESSONS:
        text = "\n".join(c.source for c in jupytext.read(NOTEBOOKS / f"{name}.py").cells if c.cell_type == "markdown")
        assert "## Summary" in text, name
        exercises = text[text.index("## Exercises"):]
        numbered = re.findall(r"^\d+\. ", exercises, flags=re.MULTILINE)
        solutions = exercises.count("<summary>Solution</summary>")
        assert len(numbered) >= 3, f"{name}: {len(numbered)} exercises"
        assert solutions == len(numbered), f"{name}: {len(numbered)} exercises, {solutions} solutions"
        assert exercises.count("</details>") == solutions, name
