"""One training run: its config (``TrainConfig``, presets, the same-config rule) and the task table,
the loop, environments, evaluation, seeding, checkpoints and atomic files, interrupts, progress, saved
policies and the run's result file.

Imports :mod:`ddpg_lib.core` only.
"""
