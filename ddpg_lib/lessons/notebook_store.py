"""Executed lessons stored light: each slider's picture kept once, as the PNG of its output.

Executing a notebook (``jupyter nbconvert --execute``) stores every widget's state in its metadata, the
slider's picture included: a second copy of the PNG that the output already carries. After executing a
lesson with sliders, run ``python -m ddpg_lib.lessons.notebook_store notebooks/NN_lesson.ipynb``.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

WIDGET_VIEW = "application/vnd.jupyter.widget-view+json"
WIDGET_STATE = "application/vnd.jupyter.widget-state+json"


def store_widgets_as_images(path: str | os.PathLike) -> int:
    """Keep each slider of an executed notebook once, as the PNG of its output; return the bytes saved.

    Executing a notebook stores every widget's state in its metadata, the slider's picture included, a
    second copy of the PNG the output already carries. Here every widget view whose output has a PNG
    is dropped from that output, and the widget state with it once no view needs it: every viewer
    (JupyterLab and Notebook without a kernel, GitHub, nbviewer) then shows the PNG, instead of a widget
    that JupyterLab cannot draw without its state. Rerunning the cell brings the live sliders back.
    """
    path = Path(path)
    text = path.read_text(encoding="utf-8")
    notebook = json.loads(text)
    views_left = 0
    for cell in notebook.get("cells", []):
        for output in cell.get("outputs", []):
            data = output.get("data", {})
            if WIDGET_VIEW in data and "image/png" in data:
                del data[WIDGET_VIEW]
            views_left += WIDGET_VIEW in data
    if not views_left:
        notebook.get("metadata", {}).pop("widgets", None)
    new = json.dumps(notebook, indent=1, sort_keys=True, ensure_ascii=False) + "\n"
    if new != text:
        path.write_text(new, encoding="utf-8")
    return len(text.encode()) - len(new.encode())


def stored_widget_problems(notebook: Mapping[str, Any]) -> list[str]:
    """What is wrong with the widgets stored in a notebook (its JSON as a dict): pictures kept in the
    widget state (``ImageModel``) and widget views whose model is not stored (JupyterLab then shows
    "model not found" instead of the output's picture). Empty when nothing is."""
    state = notebook.get("metadata", {}).get("widgets", {}).get(WIDGET_STATE, {}).get("state", {})
    problems = [f"widget state holds an image ({model_id})" for model_id, model in state.items()
                if model.get("model_name") == "ImageModel"]
    for k, cell in enumerate(notebook.get("cells", [])):
        for output in cell.get("outputs", []):
            view = output.get("data", {}).get(WIDGET_VIEW)
            if view is not None and view.get("model_id") not in state:
                problems.append(f"cell {k}: a widget view without its stored model")
    return problems


if __name__ == "__main__":  # python -m ddpg_lib.lessons.notebook_store NOTEBOOK.ipynb ...
    import sys

    for name in sys.argv[1:]:
        print(f"{name}: {store_widgets_as_images(name):,} bytes saved")
