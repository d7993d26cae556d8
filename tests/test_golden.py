"""The golden-run test: short runs of both algorithms on both tasks reproduce their stored evaluation
returns, losses and final networks bit for bit (see ``tests/golden_runs.py``).

Refactors and speed work must keep this green; a change that alters what a run computes regenerates
the golden files in the same commit and reruns (or flags) the committed results.
"""

from __future__ import annotations

import json

import pytest
from golden_runs import CASES, GOLDEN_DIR, run_case


@pytest.mark.parametrize("case", sorted(CASES))
def test_golden_run_is_reproduced_bit_for_bit(case):
    expected = json.loads((GOLDEN_DIR / f"{case}.json").read_text())
    got = json.loads(json.dumps(run_case(case)))  # same float formatting as the stored file
    assert got["eval_steps"] == expected["eval_steps"]
    assert got["eval_returns"] == expected["eval_returns"]
    assert got["critic_loss"] == expected["critic_loss"]
    assert got["mean_q"] == expected["mean_q"]
    assert got["networks_sha256"] == expected["networks_sha256"]
