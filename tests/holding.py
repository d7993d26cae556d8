"""Hold training runs in other processes at a step until a signal reaches them (``hold_runs/sitecustomize.py``):
tests that signal a run in progress use it instead of hoping the run is still going when the signal lands."""

from __future__ import annotations

import os
import subprocess
import time
from pathlib import Path

HOLD_RUNS = Path(__file__).resolve().parent / "hold_runs"


def holding_env(env: dict[str, str], held: Path, step: int) -> dict[str, str]:
    """``env`` for a process whose runs stop before step ``step + 1`` and wait there for a signal;
    each held run writes ``held/held-<pid>``."""
    held.mkdir(parents=True, exist_ok=True)
    path = os.pathsep.join(p for p in (str(HOLD_RUNS), env.get("PYTHONPATH", "")) if p)
    return {**env, "PYTHONPATH": path, "DDPG_LIB_TEST_HOLD": f"{held}:{step}"}


def wait_until_held(held: Path, count: int, proc: subprocess.Popen, timeout: float = 300) -> list[int]:
    """The pids of the ``count`` held runs, once they are all held; fails if ``proc`` ends first. The
    timeout bounds a broken run only: a working one waits for the signal however slow the machine."""
    deadline = time.monotonic() + timeout
    while len(list(held.iterdir())) < count and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    pids = sorted(int(f.name.split("-")[1]) for f in held.iterdir())
    assert len(pids) == count and proc.poll() is None, f"{len(pids)} of {count} runs held, exit {proc.poll()}"
    return pids
