"""Ctrl-C and SIGTERM: the one place the library installs signal handlers.

A checkpoint must never capture half a step (a transition stored but not yet learned from, an
evaluation half done), so during training the first signal only sets a flag that the loop checks after
each step (:class:`DeferredInterrupt`). A grid forwards the signals to its runs, and a held run lock
turns SIGTERM into ``KeyboardInterrupt`` so that the lock is released; all three install their handler
with :func:`handling_signals`. A run or grid stopped by signal ``signum`` raises :func:`interrupted_by`.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

Handler = Callable[[int, Any], None]


@contextmanager
def handling_signals(handler: Handler, signals: tuple[int, ...] = (signal.SIGINT, signal.SIGTERM)
                     ) -> Iterator[dict[int, Any]]:
    """``handler`` for ``signals`` while the block runs, the previous handlers after it; yields those
    previous handlers by signal. Only in the main thread, and never for a signal the process chose to
    ignore (``nohup``): that one stays ignored."""
    previous: dict[int, Any] = {}
    if threading.current_thread() is threading.main_thread():
        for sig in signals:
            if signal.getsignal(sig) is not signal.SIG_IGN:
                previous[sig] = signal.signal(sig, handler)
    try:
        yield previous
    finally:
        for sig, before in previous.items():
            signal.signal(sig, signal.SIG_DFL if before is None else before)  # None: set outside Python


def interrupted_by(signum: int, message: str | None = None) -> KeyboardInterrupt:
    """The ``KeyboardInterrupt`` a run (or a grid) stopped by signal ``signum`` raises once its checkpoint
    is written, with ``signum`` as an attribute (SIGINT for a ``KeyboardInterrupt`` from the callback).
    Of that exact type, not a subclass: uncaught, it exits the process as Ctrl-C does (status 130)."""
    interrupt = KeyboardInterrupt(message or f"interrupted by {signal.Signals(signum).name}")
    interrupt.signum = signum  # type: ignore[attr-defined]
    return interrupt


def raise_interrupt(signum: int, frame: Any) -> None:
    """A handler that raises :func:`interrupted_by` at once (SIGTERM as Ctrl-C does by default)."""
    raise interrupted_by(signum)


class DeferredInterrupt:
    """Turns the first SIGINT or SIGTERM (what Colab, Ray and cluster schedulers send) into a request,
    :attr:`requested`, that the loop honours at the end of the current step, and records which signal
    it was (:attr:`signum`); a second one interrupts at once."""

    def __init__(self) -> None:
        self.requested = False
        self.signum: int = signal.SIGINT
        self._handlers: Any = None
        self._previous: dict[int, Any] = {}

    def __enter__(self) -> DeferredInterrupt:
        self._handlers = handling_signals(self._handle)
        self._previous = self._handlers.__enter__()
        return self

    def _handle(self, signum: int, frame: Any) -> None:
        self.requested, self.signum = True, signum
        before = self._previous[signum]
        signal.signal(signum, signal.SIG_DFL if before is None else before)  # a second one interrupts at once

    def __exit__(self, *exc: Any) -> None:
        self._handlers.__exit__(*exc)
