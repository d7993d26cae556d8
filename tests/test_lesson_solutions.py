"""The lessons' self-checking exercises accept their own solutions.

A fill-in cell holds a placeholder (a function that raises ``NotImplementedError``, or ``name = None  #``)
and a check that prints ``Correct`` once the answer is right. Here each such cell is completed with the
solution code given in the collapsed *Solution* just above it (inserted before the cell's first check),
and the whole lesson runs as a script in quick mode: every check must pass.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import jupytext
import pytest

NOTEBOOKS = Path(__file__).resolve().parent.parent / "notebooks"
SOLUTION = re.compile(r"<details><summary>Solution</summary>(.*?)</details>", re.S)
FENCE = re.compile(r"```python\n(.*?)```", re.S)
PLACEHOLDER = re.compile(r"raise NotImplementedError|^\w+ = None  #", re.M)
WITH_FILL_INS = sorted(p.stem for p in NOTEBOOKS.glob("[0-9]*.py") if PLACEHOLDER.search(p.read_text()))


def solved_script(lesson: str) -> tuple[str, int]:
    """The lesson's code cells in order, every fill-in cell completed by the solution before it; and how
    many cells were filled in."""
    script, pending, filled = [], None, 0
    for cell in jupytext.read(NOTEBOOKS / f"{lesson}.py").cells:
        if cell.cell_type == "markdown":
            code = [textwrap.dedent(c) for block in SOLUTION.findall(cell.source) for c in FENCE.findall(block)]
            pending = code[-1] if code else pending
            continue
        source = cell.source
        if PLACEHOLDER.search(source):
            assert pending is not None, f"{lesson}: a fill-in cell without a solution before it:\n{source}"
            lines = source.splitlines()
            check = next(k for k, line in enumerate(lines) if line.startswith(("check_", "if ")))
            source = "\n".join(lines[:check] + [pending] + lines[check:])
            pending, filled = None, filled + 1
        script.append(source)
    return "\n\n".join(script), filled


def test_the_fill_in_lessons_are_found():
    assert {"01_sum_tree", "06_lap_pal"} <= set(WITH_FILL_INS)


@pytest.mark.slow
@pytest.mark.parametrize("lesson", WITH_FILL_INS)
def test_every_fill_in_exercise_accepts_its_solution(tmp_path, lesson):
    script, filled = solved_script(lesson)
    path = tmp_path / f"{lesson}_solved.py"
    path.write_text(script)
    env = {**os.environ, "DDPG_LIB_QUICK": "1", "MPLBACKEND": "Agg"}
    done = subprocess.run([sys.executable, str(path)], cwd=NOTEBOOKS, env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.count("Correct") == filled >= 1, done.stdout[-3000:]
    assert "then rerun this cell" not in done.stdout
