"""Checkpoint files that cannot be resumed from when damaged.

A checkpoint is one line of JSON — the format, the payload's length and its sha256 — followed by the
payload, which ``torch.save`` wrote (networks, optimisers, replay buffer, RNG states, loop state). A
truncated or altered file fails the check and is refused, never resumed. Files are written
atomically (a temporary file, then a rename), so an interruption leaves the previous one intact.
A file without the header (a bare ``torch.save`` zip, as checkpoints were before it existed) is
refused like any other file that is not a checkpoint of this format.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from ddpg_lib.run.files import atomic_write_bytes

FORMAT = "ddpg_lib-checkpoint-1"


def save_checkpoint(state: dict[str, Any], path: str | os.PathLike) -> None:
    import torch

    buffer = io.BytesIO()
    torch.save(state, buffer)
    payload = buffer.getvalue()
    header = {"format": FORMAT, "bytes": len(payload), "sha256": hashlib.sha256(payload).hexdigest()}
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(path, json.dumps(header).encode() + b"\n" + payload)


def load_checkpoint(path: str | os.PathLike, map_location: Any = None) -> dict[str, Any]:
    """The state saved by :func:`save_checkpoint`; ``ValueError`` naming the file if it is damaged."""
    import torch

    raw = Path(path).read_bytes()
    if raw[:2] == b"PK":  # torch's zip format without the header: written before checksums existed
        raise ValueError(f"{path}: a checkpoint without the {FORMAT} header (written before checkpoints had "
                         "checksums), which this library no longer reads: delete it, or train with --overwrite "
                         "to start afresh")
    line, _, payload = raw.partition(b"\n")
    try:
        header = json.loads(line)
    except ValueError:
        raise ValueError(f"{path}: not a ddpg_lib checkpoint; delete it or train with --overwrite") from None
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        raise ValueError(f"{path}: unknown checkpoint format {header!r}; this library reads {FORMAT}")
    if len(payload) != header.get("bytes") or hashlib.sha256(payload).hexdigest() != header.get("sha256"):
        raise ValueError(f"{path}: the checkpoint is truncated or corrupted (checksum mismatch); refusing to "
                         "resume from it: delete it, or train with --overwrite to start afresh")
    try:
        return torch.load(io.BytesIO(payload), weights_only=False, map_location=map_location)
    except Exception as err:  # a payload with a valid checksum that torch cannot read (forged, another format)
        raise ValueError(f"{path}: the checkpoint cannot be read ({type(err).__name__}: {err})") from None


# -- what a checkpoint may hold ---------------------------------------------------------------------------
NETWORKS = ("actor", "critic", "actor_target", "critic_target")
OPTIMISERS = ("actor_opt", "critic_opt")


def check_training_state(state: dict[str, Any], config: Any, obs_dim: int, act_dim: int) -> None:
    """Raise ``ValueError`` naming the part of a training checkpoint that no run with ``config`` (a
    :class:`~ddpg_lib.run.config.TrainConfig`) on a task of these sizes can have reached: counters out of
    range, non-finite network or optimiser values, optimiser step counts that disagree with each other, a
    buffer whose own counts disagree (or that holds more transitions than ``step`` steps can have stored),
    evaluations and log rows other than those due by ``step``. Each part is checked against the counts it
    saved, not against a re-derived cadence of updates, so a loop that updates on another schedule (a
    delayed actor, two updates a step) resumes. A checksum proves a file whole; this proves it a possible
    state."""
    if not isinstance(state, dict):
        raise ValueError(f"the checkpoint holds {type(state).__name__}, not a training state")
    step = _check_counters(state, config, obs_dim, act_dim)
    _check_agent(state.get("agent"))
    _check_buffer(state.get("buffer"), config.buffer_size, step)
    _check_run(state.get("run"), config, step)


def _integer(name: str, value: Any, low: int, high: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ValueError(f"{name} must be an integer in [{low}, {high}], got {value!r}")
    return value


def _finite(name: str, value: Any, shape: tuple[int, ...] | None = None) -> None:
    """``value`` (array-like) finite, and of ``shape`` if given."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be numbers, got {type(value).__name__}") from None
    if shape is not None and arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} holds NaN or infinite values")


def _check_counters(state: dict[str, Any], config: Any, obs_dim: int, act_dim: int) -> int:
    """The loop's counters and its unfinished episode; returns ``step``."""
    step = _integer("step", state.get("step"), 0, config.total_steps)
    _integer("episode", state.get("episode"), 0, step)
    length = _integer("ep_len", state.get("ep_len"), 0, step)
    actions = state.get("episode_actions")
    if not isinstance(actions, list) or len(actions) != length:
        raise ValueError(f"episode_actions must be a list of ep_len={length} actions")
    for k, action in enumerate(actions):
        _finite(f"episode_actions[{k}]", action, (act_dim,))
    _finite("ep_return", state.get("ep_return"), ())
    _finite("obs", state.get("obs"), (obs_dim,))
    return step


def _check_agent(agent: Any) -> None:
    """Finite parameters and buffers in all four networks; each optimiser's state finite, with one step
    count for all its parameters (Adam steps them together), the actor's no more than the critic's."""
    import torch

    if not isinstance(agent, dict):
        raise ValueError("agent must be a dict of state dicts")
    for name in NETWORKS:
        for key, tensor in _items(agent, name):
            if not torch.is_tensor(tensor) or not torch.isfinite(tensor).all():
                raise ValueError(f"agent.{name}[{key!r}] holds NaN or infinite values (or is not a tensor)")
    counts = {name: _optimiser_steps(agent, name) for name in OPTIMISERS}
    if counts["actor_opt"] > counts["critic_opt"]:
        raise ValueError(f"agent.actor_opt took {counts['actor_opt']} steps, more than the critic's "
                         f"{counts['critic_opt']}: every update steps the critic")


def _optimiser_steps(agent: dict[str, Any], name: str) -> int:
    """The one step count of optimiser ``name`` (0 before its first step); its state must be finite."""
    import torch

    steps = set()
    for index, values in _items(agent, name, "state"):
        for key, tensor in values.items():
            value = tensor if torch.is_tensor(tensor) else torch.as_tensor(tensor)
            if not torch.isfinite(value).all():
                raise ValueError(f"agent.{name} state[{index}][{key!r}] holds NaN or infinite values")
            if key == "step":
                steps.add(value.item())
    if len(steps) > 1 or any(s < 0 or s != int(s) for s in steps):
        raise ValueError(f"agent.{name} took {sorted(steps)} steps for its parameters: Adam steps them together")
    return int(steps.pop()) if steps else 0


def _items(container: dict[str, Any], name: str, inner: str | None = None) -> list[tuple[Any, Any]]:
    """The items of ``container[name]`` (or of ``container[name][inner]``), which must be a dict."""
    value = container.get(name)
    if inner is not None and isinstance(value, dict):
        value = value.get(inner)
    if not isinstance(value, dict):
        raise ValueError(f"agent.{name} must be a state dict, got {type(value).__name__}")
    return list(value.items())


def _check_buffer(buffer: Any, capacity: int, step: int) -> None:
    """The buffer's own counts agree (``size`` transitions, the next slot ``next``: ``next == size`` until it
    is full, then ``size == capacity``), it holds no more transitions than ``step`` steps can have stored,
    and its stored values and priorities are finite (priorities >= 0)."""
    if not isinstance(buffer, dict):
        raise ValueError("buffer must be a dict")
    size, slot = buffer.get("size"), buffer.get("next")
    if not all(isinstance(n, int) and not isinstance(n, bool) for n in (size, slot)):
        raise ValueError(f"buffer size and next slot must be integers, got {size!r} and {slot!r}")
    if not (0 <= slot < capacity and 0 <= size <= min(step, capacity) and (slot == size or size == capacity)):
        raise ValueError(f"buffer holds {size} transitions with next slot {slot}: a buffer of capacity {capacity} "
                         f"fills its slots in order, and {step} steps store at most {step} transitions")
    for name in ("obs", "action", "reward", "next_obs", "terminated", "priorities"):
        if name in buffer:
            _finite(f"buffer[{name!r}]", buffer[name])
    if "priorities" in buffer and (np.asarray(buffer["priorities"]) < 0).any():
        raise ValueError("buffer['priorities'] holds negative values")
    if "max_priority" in buffer:
        _finite("buffer['max_priority']", buffer["max_priority"], ())


def _check_run(run: Any, config: Any, step: int) -> None:
    """The run so far: a valid run (:func:`ddpg_lib.run.results.check_run_data`) of this config, with exactly
    the evaluations and log rows due by ``step``."""
    from ddpg_lib.run.results import check_run_data

    if not isinstance(run, dict):
        raise ValueError("run must be a dict")
    try:
        check_run_data(run)
    except ValueError as err:
        raise ValueError(f"run: {err}") from None
    for name, every, got in (("eval_steps", config.eval_every, run["eval_steps"]),
                             ("log steps", config.log_every, run["log"].get("step", []))):
        due = list(range(every, step + 1, every))
        if step == config.total_steps and step % every:
            due.append(step)
        if [int(s) for s in got] != due:
            raise ValueError(f"run {name} {_short(got)} are not those due by step {step} "
                             f"(every {every}: {_short(due)})")


def _short(values: list) -> str:
    values = [int(v) for v in values]
    return str(values) if len(values) <= 4 else f"[{values[0]}, {values[1]}, ..., {values[-1]}] ({len(values)})"
