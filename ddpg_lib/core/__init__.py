"""The algorithm, with nothing about runs or files: the sum tree and replay buffers, the networks, the
DDPG agent and its losses, exploration noise, action scaling, β schedules, the training config and the
task ids it checks against, input validation, and the speed helpers with their plain twins.

Imports nothing from the other layers (``run``, ``experiments``, ``lessons``).
"""
