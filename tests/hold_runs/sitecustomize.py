"""A barrier for tests that signal a grid: on ``PYTHONPATH`` (this folder) with ``DDPG_LIB_TEST_HOLD`` set
to ``FOLDER:STEP``, every training run in every process of the grid stops before its step ``STEP + 1``,
writes ``FOLDER/held-<pid>`` and waits there until a signal has reached it (its deferred interrupt has
fired: the handler it installed is gone), so that the test sends its signal to runs that are certainly in
progress, however fast or loaded the machine is. Without the variable nothing changes."""

import os

_HOLD = os.environ.get("DDPG_LIB_TEST_HOLD")

if _HOLD:
    import signal
    import time
    from pathlib import Path

    import ddpg_lib.run.training as _training

    _folder, _step = _HOLD.rsplit(":", 1)
    _advance = _training.TrainingLoop.advance

    def _handlers():
        return signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)

    def _held_advance(self):
        if self.step == int(_step):
            armed = _handlers()
            Path(_folder, f"held-{os.getpid()}").write_text(str(self.step))
            deadline = time.monotonic() + 300  # a test that never signals fails instead of hanging
            while _handlers() == armed and time.monotonic() < deadline:
                time.sleep(0.02)
        return _advance(self)

    _training.TrainingLoop.advance = _held_advance
