"""Checkpoint files that cannot be resumed from when damaged.

A checkpoint is one line of JSON — the format, the payload's length and its sha256 — followed by the
payload, which ``torch.save`` wrote (networks, optimisers, replay buffer, RNG states, loop state). A
truncated or altered file fails the check and is refused, never resumed. Files are written
atomically (a temporary file, then a rename), so an interruption leaves the previous one intact.
Checkpoints written before the header existed (a bare ``torch.save`` zip) still load, unchecked.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
from pathlib import Path
from typing import Any

from ddpg_lib.files import atomic_write_bytes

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
    if raw[:2] == b"PK":  # a checkpoint from before the header: torch's zip format, unchecked
        payload = raw
    else:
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
    except Exception as err:  # an unchecked legacy file can fail anywhere inside torch
        raise ValueError(f"{path}: the checkpoint cannot be read ({type(err).__name__}: {err})") from None
