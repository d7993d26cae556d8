"""Where the committed files are: the run files, figures and saved actors under ``results/``.

Lessons and scripts find them from wherever they run: a checkout's ``notebooks/`` folder, its root,
or Colab's ``/content`` with the repository cloned into ``/content/ddpg-per``. The places tried, in
order:

1. the folder named by the environment variable ``DDPG_LIB_RESULTS``, if it is set (then only it);
2. ``results/`` in the working directory or any of its parents;
3. ``results/`` beside the imported ``ddpg_lib`` package (the repository it was installed from).
"""

from __future__ import annotations

import os
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parents[1]
"""The imported ``ddpg_lib`` package's folder; ``results/`` beside it is the last place looked at."""
RESULTS_ENV = "DDPG_LIB_RESULTS"


def results_candidates(start: str | os.PathLike = ".") -> list[Path]:
    """Every folder :func:`find_results_dir` looks at, in order."""
    if os.environ.get(RESULTS_ENV):  # an explicit choice is the only place looked at
        return [Path(os.environ[RESULTS_ENV]).expanduser()]
    places = []
    here = Path(start).resolve()
    places += [folder / "results" for folder in (here, *here.parents)]
    places.append(PACKAGE_DIR.parent / "results")
    return places


def find_results_dir(start: str | os.PathLike = ".") -> Path:
    """The first folder with a ``runs/`` subfolder among :func:`results_candidates`.

    Raises ``FileNotFoundError`` naming every place tried and the fix.
    """
    candidates = results_candidates(start)
    for folder in candidates:
        if (folder / "runs").is_dir():
            return folder.resolve()
    if os.environ.get(RESULTS_ENV):
        hint = f"{RESULTS_ENV}={os.environ[RESULTS_ENV]} has no runs/ folder; point it at a results/ folder"
    else:
        hint = (f"set {RESULTS_ENV} to a folder holding runs/ (e.g. the results/ folder of a clone), or install "
                "the library from a clone of the repository (pip install -e <clone>)")
    tried = ", ".join(str(c / "runs") for c in dict.fromkeys(candidates))
    raise FileNotFoundError(f"no results/runs folder found; tried {tried}. Fix: {hint}")
