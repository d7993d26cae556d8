"""Ctrl-C and SIGTERM that wait for the end of the current training step.

A checkpoint must never capture half a step (a transition stored but not yet learned from, an
evaluation half done), so the first signal only sets a flag that the loop checks after each step.
"""

from __future__ import annotations

import signal
import threading
from typing import Any


class DeferredInterrupt:
    """Turns the first Ctrl-C into a request that the loop honours at the end of the current step,
    so that a checkpoint never captures half a step (a transition stored but not yet learned from,
    an evaluation half done)."""

    def __init__(self) -> None:
        self.requested = False
        self._previous: dict[int, Any] = {}

    def __enter__(self) -> DeferredInterrupt:
        # Only in the main thread, and never for a signal the process chose to ignore (nohup).
        # SIGTERM (what Colab, Ray and cluster schedulers send) is handled like the first Ctrl-C.
        self._previous = {}
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                if signal.getsignal(sig) is not signal.SIG_IGN:
                    self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def _handle(self, signum: int, frame: Any) -> None:
        self.requested = True
        signal.signal(signum, self._previous[signum])  # a second one interrupts at once

    def __exit__(self, *exc: Any) -> None:
        for sig, previous in self._previous.items():
            signal.signal(sig, previous)
