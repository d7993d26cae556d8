"""The golden-run test: short runs of both algorithms on both tasks reproduce their stored evaluation
returns, losses and final networks bit for bit (see ``tests/golden_runs.py``).

Refactors and speed work must keep this green; a change that alters what a run computes regenerates
the golden files in the same commit and reruns (or flags) the committed results.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from golden_runs import CASES, GOLDEN_DIR, run_case


@pytest.mark.parametrize("case", sorted(CASES))
def test_golden_run_is_reproduced_bit_for_bit(case):
    expected = json.loads((GOLDEN_DIR / f"{case}.json").read_text())
    if expected["torch_version"] != torch.__version__:
        pytest.skip(f"golden files made with torch {expected['torch_version']}; bit-identity is promised "
                    f"for that torch only, this is {torch.__version__}")
    got = json.loads(json.dumps(run_case(case)))  # same float formatting as the stored file
    assert got["eval_steps"] == expected["eval_steps"]
    for key in ("eval_returns", "critic_loss", "mean_q"):  # NaN == NaN here: the first log row has no loss
        np.testing.assert_array_equal(np.asarray(got[key], dtype=float), np.asarray(expected[key], dtype=float),
                                      err_msg=f"{case}: {key}")
    assert got["networks_sha256"] == expected["networks_sha256"]


def test_every_golden_case_has_a_file_and_every_file_a_case():
    assert sorted(p.stem for p in GOLDEN_DIR.glob("*.json")) == sorted(CASES)
    assert len(CASES) == 8
