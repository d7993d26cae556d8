"""One run, one process: a lock beside each run file while it trains.

``<run>.lock`` (:attr:`RunFiles.lock <ddpg_lib.run.run_files.RunFiles.lock>`) is held with an exclusive
``flock`` for as long as the run trains. A second ``reproduce`` or ``train`` of the same run finds it held
and leaves that run to its holder, so concurrent invocations split a grid instead of repeating it. The
system releases a ``flock`` when its process ends, however it ends (a crash, SIGKILL, a restart), so a
lock file left behind by a dead process holds nothing and the next run simply takes it: there is no
staleness to judge and no pid to trust. The file records its holder (host, pid, since when) for the
messages that name it (:func:`lock_owner`). POSIX systems only (Linux, macOS: ``fcntl``).
"""

from __future__ import annotations

import fcntl
import json
import os
import signal
import socket
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

from ddpg_lib.run.interrupts import handling_signals, raise_interrupt
from ddpg_lib.run.run_files import RunFiles


@dataclass(frozen=True)
class LockOwner:
    """Who holds a run's lock: ``host``, ``pid`` and since when (``started``, seconds since the epoch)."""

    host: str
    pid: int
    started: float

    def describe(self) -> str:
        since = datetime.fromtimestamp(self.started, timezone.utc).isoformat(timespec="seconds")
        return f"host {self.host}, pid {self.pid}, since {since}"

    def age(self) -> float:
        """Seconds since the lock was taken."""
        return time.time() - self.started


@contextmanager
def run_lock(run_path: str | os.PathLike) -> Iterator[bool]:
    """Yield True while this process holds the run's lock, False if another process holds it.

    While the lock is held, SIGTERM raises ``KeyboardInterrupt`` (with ``signum`` 15), as Ctrl-C does,
    instead of ending the process on the spot, so that the lock file is removed whatever stops the process
    short of SIGKILL (a training loop defers both signals to the end of its step on its own).
    """
    path = RunFiles(run_path).lock
    path.parent.mkdir(parents=True, exist_ok=True)
    fd = _acquire(path)
    if fd is None:
        yield False
        return
    try:
        with handling_signals(raise_interrupt, (signal.SIGTERM,)):
            yield True
    finally:
        path.unlink(missing_ok=True)  # before the release: a process that opened this file sees it gone
        os.close(fd)  # releases the flock


def _acquire(path: Path) -> int | None:
    """The descriptor of ``path`` flocked by this process, with its record written; None where another
    process holds the lock."""
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            return None
        if _is_current(fd, path):
            record = json.dumps({"host": socket.gethostname(), "pid": os.getpid(), "started": time.time()})
            os.ftruncate(fd, 0)
            os.pwrite(fd, record.encode(), 0)
            return fd
        os.close(fd)  # its holder removed the file between our open and our flock: take the new one


def _is_current(fd: int, path: Path) -> bool:
    """True if the open file ``fd`` is still the file at ``path`` (not removed or replaced since)."""
    try:
        return os.path.samestat(os.fstat(fd), os.stat(path))
    except FileNotFoundError:
        return False


def lock_is_held(run_path: str | os.PathLike) -> bool:
    """True while some process holds the run's lock (one that ended holds nothing)."""
    try:
        fd = os.open(RunFiles(run_path).lock, os.O_RDONLY)
    except FileNotFoundError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    finally:
        os.close(fd)  # releases the shared lock, if it was granted
    return False


def lock_owner(run_path: str | os.PathLike) -> LockOwner | None:
    """The holder recorded in the run's lock file, or None where there is no file or it records none."""
    try:
        record = json.loads(RunFiles(run_path).lock.read_text())
        return LockOwner(host=str(record["host"]), pid=int(record["pid"]), started=float(record["started"]))
    except (OSError, ValueError, KeyError, TypeError, AttributeError, OverflowError):
        return None
