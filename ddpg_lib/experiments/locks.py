"""One run, one process: a lock file beside each run file while it trains.

``<run>.lock`` (:attr:`RunFiles.lock <ddpg_lib.run.run_files.RunFiles.lock>`) is created atomically
(``O_CREAT | O_EXCL``) and records its owner: host name, process id, when it was taken and, on Linux,
which process that pid was (boot and start time, so that a pid reused by another process is not
mistaken for the owner). A second ``reproduce`` or ``train`` of the
same run finds the lock and leaves that run to its owner, so concurrent invocations split a grid
instead of repeating it. A lock whose process is gone (killed, machine restarted, pid reused) is
stale: it is detected on this host and taken over. A lock this host cannot vouch for either way (a
live pid without the record of its start, another host's) is left alone, and :func:`lock_owner`
says who holds it.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager, nullcontext
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

from ddpg_lib.run.files import pid_is_alive
from ddpg_lib.run.interrupts import handling_signals, raise_interrupt
from ddpg_lib.run.run_files import RunFiles


@dataclass(frozen=True)
class LockOwner:
    """Who holds a run's lock: ``host``, ``pid``, since when (``started``, seconds since the epoch) and
    the pid's process identity (``process``, None where unrecorded or not Linux)."""

    host: str
    pid: int
    started: float
    process: str | None = None

    def describe(self) -> str:
        since = datetime.fromtimestamp(self.started, timezone.utc).isoformat(timespec="seconds")
        return f"host {self.host}, pid {self.pid}, since {since}"

    def age(self) -> float:
        """Seconds since the lock was taken."""
        return time.time() - self.started


@contextmanager
def run_lock(run_path: str | os.PathLike) -> Iterator[bool]:
    """Yield True while this process holds the run's lock, False if another live process holds it.

    While the lock is held, SIGTERM raises ``KeyboardInterrupt`` (with ``signum`` 15), as Ctrl-C does,
    instead of ending the process on the spot, so that the lock is released whatever stops the process
    short of SIGKILL (a training loop defers both signals to the end of its step on its own).
    """
    path = RunFiles(run_path).lock
    path.parent.mkdir(parents=True, exist_ok=True)
    acquired = _try_create(path) or (_is_stale(path) and _take_over(path))
    try:
        with handling_signals(raise_interrupt, (signal.SIGTERM,)) if acquired else nullcontext():
            yield acquired
    finally:
        if acquired:
            path.unlink(missing_ok=True)


def lock_owner(run_path: str | os.PathLike) -> LockOwner | None:
    """The owner recorded in the run's lock, or None where there is no lock or it records none (garbage)."""
    return _read_owner(RunFiles(run_path).lock)


def _read_owner(path: Path) -> LockOwner | None:
    """The owner in lock file ``path`` (``process`` is None where the host could not record it)."""
    try:
        record = json.loads(path.read_text())
        return LockOwner(host=str(record["host"]), pid=int(record["pid"]), started=float(record["started"]),
                         process=record.get("process"))
    except (OSError, ValueError, KeyError, TypeError, AttributeError, OverflowError):
        return None


def owner_is_running(owner: LockOwner) -> bool:
    """True only where the owner is verifiably alive: a process of this host with the recorded pid and
    the recorded process identity (so neither a dead owner nor a reused pid counts)."""
    return (owner.host == socket.gethostname() and owner.process is not None
            and pid_is_alive(owner.pid) and _process_identity(owner.pid) == owner.process)


def _try_create(path: Path) -> bool:
    """Create the lock with its owner's record in one step: the record goes to a temporary file, which is
    then hard-linked to ``path`` (fails if the lock exists). A lock created empty and written after would
    be read meanwhile as garbage by another process, which would take it over: two owners of one run."""
    record = json.dumps({"host": socket.gethostname(), "pid": os.getpid(), "started": time.time(),
                         "process": _process_identity(os.getpid())})
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.{os.getpid()}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(record)
        os.chmod(tmp, 0o644)
        os.link(tmp, path)
    except FileExistsError:
        return False
    finally:
        os.unlink(tmp)
    return True


def _is_stale(path: Path) -> bool:
    """True if the lock's owner is a process of this host that no longer runs, its pid now belongs to
    another process, or the file records no owner (garbage)."""
    owner = _read_owner(path)
    if owner is None:
        return True  # garbage, or released meanwhile: either way, try to take it
    if owner.host != socket.gethostname():
        return False  # another machine's process: we cannot tell, so we leave it alone
    if not pid_is_alive(owner.pid):
        return True
    return owner.process is not None and _process_identity(owner.pid) not in (None, owner.process)


def _process_identity(pid: int) -> str | None:
    """``<boot id>:<start time>`` of process ``pid`` (Linux ``/proc``), None where it cannot be read:
    unique to one process on one host, unlike its pid, which the system reuses."""
    try:
        boot = Path("/proc/sys/kernel/random/boot_id").read_text().strip()
        stat = Path(f"/proc/{pid}/stat").read_text()
        start = stat.rsplit(")", 1)[1].split()[19]  # field 22, starttime; the name before ")" may hold spaces
    except (OSError, IndexError):
        return None
    return f"{boot}:{start}"


def _take_over(path: Path) -> bool:
    path.unlink(missing_ok=True)
    return _try_create(path)  # two processes taking over at once: only one create succeeds
