"""Progress bars that read well live and in a saved notebook.

In a terminal this is tqdm's text bar. In Jupyter or Colab it is tqdm's widget bar; when the loop
ends, the widget is replaced by the bar's final line as plain text, so a notebook saved with its
outputs shows where the loop ended (a viewer without widgets, such as GitHub, would otherwise show
the bar's first state, ``0%| 0/30000``).
"""

from __future__ import annotations

from typing import Any


def progress_bar(**kwargs: Any) -> Any:
    """A tqdm bar (``total=``, ``desc=``, ``unit=``, ``disable=``, ...), notebook-aware as above."""
    from tqdm import auto
    from tqdm.notebook import tqdm_notebook

    if issubclass(auto.tqdm, tqdm_notebook):
        return _bar_with_static_end()(**kwargs)
    return auto.tqdm(**kwargs)


def _bar_with_static_end() -> type:
    from IPython.display import Pretty, display
    from tqdm.notebook import tqdm_notebook

    class StaticEndBar(tqdm_notebook):
        """tqdm's widget bar under a display id, swapped for its final text line on ``close``."""

        def __init__(self, **kwargs: Any) -> None:
            super().__init__(display=False, **kwargs)
            self._handle = None if self.disable else display(self.container, display_id=True)
            self.displayed = True

        def close(self) -> None:
            handle, self._handle = getattr(self, "_handle", None), None
            final = None if self.disable else self.format_meter(**self.format_dict)
            super().close()
            if handle is not None and final is not None:
                handle.update(Pretty(final))

    return StaticEndBar
