"""One run, one process: a lock file beside each run file while it trains.

``<run>.lock`` is created atomically (``O_CREAT | O_EXCL``) and holds the owner's host name and
process id. A second ``reproduce`` on the same folder finds the lock and leaves that run to its
owner, so concurrent invocations split a grid instead of repeating it. A lock whose process is
gone (killed, machine restarted) is stale: it is detected on this host and taken over.
"""

from __future__ import annotations

import json
import os
import socket
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


def lock_path_for(run_path: str | os.PathLike) -> Path:
    return Path(run_path).with_suffix(".lock")


@contextmanager
def run_lock(run_path: str | os.PathLike) -> Iterator[bool]:
    """Yield True while this process holds the run's lock, False if another live process holds it."""
    path = lock_path_for(run_path)
    path.parent.mkdir(parents=True, exist_ok=True)
    acquired = _try_create(path) or (_is_stale(path) and _take_over(path))
    try:
        yield acquired
    finally:
        if acquired:
            path.unlink(missing_ok=True)


def _try_create(path: Path) -> bool:
    try:
        fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o666)
    except FileExistsError:
        return False
    with os.fdopen(fd, "w") as f:
        json.dump({"host": socket.gethostname(), "pid": os.getpid()}, f)
    return True


def _is_stale(path: Path) -> bool:
    """True if the lock's owner is a process of this host that no longer runs (or the file is garbage)."""
    try:
        owner = json.loads(path.read_text())
        host, pid = owner["host"], int(owner["pid"])
    except (OSError, ValueError, KeyError, TypeError):
        return True
    if host != socket.gethostname():
        return False  # another machine's process: we cannot tell, so we leave it alone
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except PermissionError:
        return False
    return False


def _take_over(path: Path) -> bool:
    path.unlink(missing_ok=True)
    return _try_create(path)  # two processes taking over at once: only one create succeeds
