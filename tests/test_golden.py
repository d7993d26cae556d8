"""The golden-run test: short runs of every algorithm reproduce their stored evaluation returns, losses
and final networks bit for bit, each in a process of its own with torch's CPU dispatch pinned (see
``tests/golden_runs.py``), so the files hold on any x86-64 CPU and not only on the one that made them.

Refactors and speed work must keep this green; a change that alters what a run computes regenerates
the golden files in the same commit and reruns (or flags) the committed results.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from golden_runs import CASES, GOLDEN_DIR, PINNED_ENV, run_case


def assert_same_run(got: dict, expected: dict, case: str) -> None:
    assert got["eval_steps"] == expected["eval_steps"]
    for key in ("eval_returns", "critic_loss", "mean_q"):  # NaN == NaN here: the first log row has no loss
        np.testing.assert_array_equal(np.asarray(got[key], dtype=float), np.asarray(expected[key], dtype=float),
                                      err_msg=f"{case}: {key}")
    assert got["networks_sha256"] == expected["networks_sha256"]


@pytest.mark.parametrize("case", sorted(CASES))
def test_golden_run_is_reproduced_bit_for_bit(case):
    expected = json.loads((GOLDEN_DIR / f"{case}.json").read_text())
    if expected["torch_version"] != torch.__version__:
        pytest.skip(f"golden files made with torch {expected['torch_version']}; bit-identity is promised "
                    f"for that torch only, this is {torch.__version__}")
    assert expected["pinned_env"] == PINNED_ENV, "the pins changed: regenerate the golden files"
    got = json.loads(json.dumps(run_case(case)))  # same float formatting as the stored file
    assert got["cpu_capability"] == "DEFAULT"
    assert_same_run(got, expected, case)


def test_the_same_unpinned_run_is_bit_identical_in_two_processes():
    """What holds on any machine without the pins: this CPU's own dispatch, twice, gives one result."""
    case = "InvertedPendulumBulletEnv-v0__ddpg_per"
    first, second = (run_case(case, pinned=False) for _ in range(2))
    assert_same_run(second, first, case)


def test_every_golden_case_has_a_file_and_every_file_a_case():
    assert sorted(p.stem for p in GOLDEN_DIR.glob("*.json")) == sorted(CASES)
    assert len(CASES) == 8
