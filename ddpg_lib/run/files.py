"""Atomic file writes: a temporary file beside the target, then a rename, so that a reader (or a
resumed run) never sees half a file. Run files, checkpoints and saved actors all go through here."""

from __future__ import annotations

import glob
import io
import os
import tempfile
from pathlib import Path
from typing import Any


def atomic_write_bytes(path: str | os.PathLike, payload: bytes) -> None:
    """Write ``payload`` to a temporary file beside ``path``, then rename it into place; the file
    gets the usual permissions (``0o666`` less the umask), not ``mkstemp``'s private ``0o600``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.{os.getpid()}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(payload)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def remove_orphaned_temporaries(path: str | os.PathLike) -> list[Path]:
    """Remove the temporary files that writers of ``path`` killed mid-write (``kill -9``, a lost machine)
    left beside it: ``.NAME.PID.*.tmp`` of a process no longer running, and ``.NAME.*.tmp`` without a pid
    (the naming before the pid was added). A live writer's file stays. Returns what was removed."""
    path = Path(path)
    removed = []
    for tmp in path.parent.glob(f".{glob.escape(path.name)}.*.tmp"):
        writer = tmp.name[len(path.name) + 2:-len(".tmp")].split(".")
        if len(writer) == 2 and writer[0].isdigit() and pid_is_alive(int(writer[0])):
            continue
        tmp.unlink(missing_ok=True)
        removed.append(tmp)
    return removed


def pid_is_alive(pid: int) -> bool:
    """True if a process of id ``pid`` runs on this host (another user's too); 0 and negative pids name
    process groups, never one process."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except (ProcessLookupError, OverflowError):
        return False
    except PermissionError:  # another user's process
        return True
    return True


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_torch_save(obj: Any, path: str | os.PathLike) -> None:
    """``torch.save(obj)``, written atomically."""
    import torch

    buffer = io.BytesIO()
    torch.save(obj, buffer)
    atomic_write_bytes(path, buffer.getvalue())


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
