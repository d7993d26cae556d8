"""``examples/ddpg_per_loop.py``: the CleanRL-length loop over ``ddpg_lib.core`` alone runs end to end."""

from __future__ import annotations

import ast
import math
import re
import subprocess
import sys
from pathlib import Path

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "ddpg_per_loop.py"
ALLOWED = ("__future__", "argparse", "gymnasium", "numpy", "torch", "ddpg_lib.core")


def test_the_loop_is_short_and_imports_only_the_core():
    source = EXAMPLE.read_text()
    assert len(source.splitlines()) <= 100
    imported = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            imported.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            imported.add(node.module)
    assert imported and all(any(name == ok or name.startswith(ok + ".") for ok in ALLOWED) for name in imported)
    assert "ddpg_lib.run" not in source and "ddpg_lib.experiments" not in source


def test_the_loop_trains_ddpg_per_end_to_end_on_a_short_budget():
    done = subprocess.run([sys.executable, str(EXAMPLE), "--total-steps", "1500", "--warmup-steps", "500",
                           "--eval-every", "500", "--eval-episodes", "1"], capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    rows = re.findall(r"step +(\d+) +evaluation return +(\S+) +buffer (\d+)", done.stdout)
    assert [(int(s), int(n)) for s, _, n in rows] == [(500, 500), (1000, 1000), (1500, 1500)]
    assert all(math.isfinite(float(r)) and float(r) > 0 for _, r, _ in rows)  # the pendulum pays 1 per step
