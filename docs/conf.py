"""Sphinx configuration of the book: the lessons (from their committed outputs), the studies, the API.

Build it with ``python -m sphinx -W --keep-going -b html docs docs/_build/html``. Nothing is fetched
at build or view time: the notebooks are not executed (``nb_execution_mode = "off"``), MathJax comes
from the ``sphinx-mathjax-offline`` package, the ipywidgets embed scripts (a CDN) are left out so
each slider shows its stored PNG, and the Colab badge image is a local copy.
"""

from __future__ import annotations

import re
import shutil
import sys
from pathlib import Path

from docutils import nodes
from sphinx.transforms import SphinxTransform

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
sys.path.insert(0, str(ROOT))

project = "ddpg-per"
author = "the ddpg-per authors"
copyright = "the ddpg-per authors, MIT licence"  # noqa: A001  (Sphinx's name)
REPOSITORY = "https://github.com/ddpg-per/ddpg-per"
COLAB_BADGE = "https://colab.research.google.com/assets/colab-badge.svg"

extensions = [
    "myst_nb",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "sphinx-mathjax-offline",
]
exclude_patterns = ["_build", "**.ipynb_checkpoints", "check_site.py"]
templates_path = ["_templates"]

# MyST and MyST-NB: the lessons' stored outputs, never re-executed; math as in Jupyter.
nb_execution_mode = "off"
nb_ipywidgets_js = {}  # the widget embed scripts load from a CDN: show the stored PNG instead
nb_mime_priority_overrides = [("*", "application/vnd.jupyter.widget-view+json", None)]
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence"]
myst_heading_anchors = 3
nb_merge_streams = True
# A lesson's Markdown outputs (its tables) are parsed as MyST; CommonMark, the default, has no tables.
nb_render_markdown_format = "myst"

# The API reference: one page per module, from the docstrings (reST, ``double backticks``).
autosummary_generate = True
# ``set`` is the method matplotlib generates for every Artist subclass (plotting.ReproducibleFigure).
autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": True,
                           "exclude-members": "set"}
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_mock_imports = ["ray", "pybullet", "pybullet_envs_gymnasium", "mujoco", "jax", "optax"]
napoleon_google_docstring = True
napoleon_numpy_docstring = True

html_theme = "sphinx_book_theme"
html_title = "ddpg-per"
html_static_path = ["_static"]
html_css_files = ["book.css"]
html_theme_options = {
    "repository_url": REPOSITORY,
    "use_repository_button": True,
    "show_toc_level": 2,
    "navigation_with_keys": False,
}
html_last_updated_fmt = None
# The reader's light or dark preference; left empty, the theme logs a console error on every page.
html_context = {"default_mode": "auto"}


def copy_lessons() -> None:
    """Copy the committed notebooks (with their outputs) into ``docs/lessons/``, where Sphinx reads them.

    A copy is rewritten only when its content differs, so an unchanged lesson is not read again.
    """
    target = DOCS / "lessons"
    target.mkdir(exist_ok=True)
    for notebook in sorted((ROOT / "notebooks").glob("[0-9][0-9]_*.ipynb")):
        copy = target / notebook.name
        if not copy.exists() or copy.read_bytes() != notebook.read_bytes():
            shutil.copyfile(notebook, copy)


class LocalColabBadge(SphinxTransform):
    """Point every "Open in Colab" badge image at the local copy; the link itself still goes to Colab."""

    default_priority = 500

    def apply(self, **kwargs) -> None:
        for image in self.document.findall(nodes.image):
            if image.get("uri") == COLAB_BADGE:
                image["uri"] = "/_static/colab-badge.svg"
                image["candidates"] = {"*": "_static/colab-badge.svg"}


def indent_of(line: str) -> int:
    """The number of leading spaces of ``line``."""
    return len(line) - len(line.lstrip(" "))


def formula_blocks_as_literal(lines: list[str]) -> None:
    """Turn "text:" + an indented block (a formula display in the docstrings) into a literal block.

    reST would read such a block as a quotation and join its lines; ``::`` keeps them as written.
    A block that starts with a list marker stays what it is.
    """
    for i in range(len(lines) - 2):
        line, blank, block = lines[i], lines[i + 1], lines[i + 2]
        if (line.rstrip().endswith(":") and not line.rstrip().endswith("::") and not blank.strip()
                and block.strip() and indent_of(block) > indent_of(line)
                and not re.match(r"\s*([*+-]|\d+\.|:)\s", block)):
            lines[i] = line.rstrip() + ":"


def escape_bars(lines: list[str]) -> None:
    """Escape ``|`` outside literals: the docstrings write ``|delta|`` for an absolute value, which reST
    reads as a substitution reference."""
    literal_indent = None
    for i, line in enumerate(lines):
        if literal_indent is not None:
            if line.strip() and indent_of(line) <= literal_indent:
                literal_indent = None
            else:
                continue
        parts = re.split(r"(``.*?``|`[^`]*`)", line)
        lines[i] = "".join(part if k % 2 else part.replace("|", "\\|") for k, part in enumerate(parts))
        if line.rstrip().endswith("::"):
            literal_indent = indent_of(line)


def plain_docstrings(app, what, name, obj, options, lines: list[str]) -> None:
    """autodoc hook: read the docstrings' plain-text math as the authors meant it."""
    formula_blocks_as_literal(lines)
    escape_bars(lines)


def setup(app) -> None:
    """Copy the lessons in; drop the API pages of the last build (a renamed module's page would stay and
    fail the build); register the badge transform and the docstring hook."""
    copy_lessons()
    shutil.rmtree(DOCS / "api" / "generated", ignore_errors=True)
    app.add_transform(LocalColabBadge)
    app.connect("autodoc-process-docstring", plain_docstrings)
