"""The algorithm, with nothing about runs or files: the sum tree and replay buffers, the networks, the
DDPG agent with its own settings (``AgentConfig``) and its losses, exploration noise, action scaling, β
schedules, input validation, and the speed helpers with their plain twins. The run's config, presets and
task table live in :mod:`ddpg_lib.run`.

Imports nothing from the other layers (``run``, ``experiments``, ``lessons``).
"""
