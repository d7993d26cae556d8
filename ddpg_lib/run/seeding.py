"""Reset seeds for every episode of a run, from independent ``np.random.SeedSequence`` streams.

A run uses three streams of episode seeds: training episodes, evaluation episodes, and the one reset
each environment gets when it is created. Seeding every reset makes each episode reproducible on its
own, which is what lets an interrupted run resume exactly.

The agent and the replay buffer draw from generators of their own; :func:`generator_seeds` seeds them.
"""

from __future__ import annotations

import numpy as np

TRAIN_STREAM, EVAL_STREAM, SETUP_STREAM = 0, 1, 2
GeneratorSeed = int | np.random.SeedSequence


def episode_seed(run_seed: int, stream: int, index: int) -> int:
    """The reset seed of episode ``index`` of ``stream`` in run ``run_seed``.

    Derived as ``SeedSequence([run_seed, stream, index])``, so that streams and runs never share seeds.
    """
    return int(np.random.SeedSequence([run_seed, stream, index]).generate_state(1)[0])


def generator_seeds(run_seed: int, independent: bool) -> tuple[GeneratorSeed, GeneratorSeed]:
    """Seeds of the agent's and the buffer's ``np.random.default_rng``.

    ``independent=False``: ``run_seed`` for both, as in every committed run, so that the buffer reads
    the agent's stream of numbers at another offset. ``independent=True``: the two children of
    ``SeedSequence(run_seed).spawn(2)``, streams with no overlap.
    """
    if independent:
        agent, buffer = np.random.SeedSequence(run_seed).spawn(2)
        return agent, buffer
    return run_seed, run_seed
