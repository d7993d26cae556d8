"""The book in ``docs/``: no README section lost on the way into it, and the built site checked in Chromium.

The heading test needs no build. The browser test runs ``docs/check_site.py`` on the built site and is
skipped (with the reason) unless the site has been built, ``playwright`` is installed and Chromium is
at ``/usr/bin/chromium``:

    python -m sphinx -W --keep-going -b html docs docs/_build/html
    python -m pytest tests/test_book.py -q
"""

from __future__ import annotations

import importlib.util
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
SITE = DOCS / "_build" / "html"
SCREENSHOTS = DOCS / "_build" / "screenshots"

# Every ``##`` and ``###`` heading of the README before its sections moved into the book. Each must
# keep a home: a heading of the README as it is now, or of a book page.
README_HEADINGS = [
    "Quickstart",
    "Notebooks",
    "The protocol",
    "The ablation: warm-up and batch norm",
    "Reproduction",
    "Table 1 (seeds 0–2 as in the report; Hopper also over seeds 0–9)",
    "What the Hopper score measures",
    "Why DDPG + PER fails on the pendulum here",
    "The report's likely code path: the `td3-repo` preset",
    "Beyond the report: LAP and PAL",
    "Figure 1 (β schedules, DDPG + PER on the pendulum)",
    "Wall time",
    "Sweeps on a Ray cluster",
    "Reliability",
    "Performance",
    "Library tour",
    "Development",
]


def markdown_headings(text: str) -> set[str]:
    """The text of every ATX heading (``#`` to ``######``) outside fenced code blocks."""
    headings, fenced = set(), False
    for line in text.splitlines():
        if line.lstrip().startswith(("```", "~~~")):
            fenced = not fenced
        elif not fenced and (match := re.match(r"#{1,6} +(.+?) *#* *$", line)):
            headings.add(match.group(1))
    return headings


def book_sources() -> list[Path]:
    """The book's own Markdown pages (not the build, not the lessons copied in at build time)."""
    return sorted(p for p in DOCS.rglob("*.md") if "_build" not in p.parts)


def homeless(headings: list[str], texts: list[str]) -> list[str]:
    """The headings that are a heading in none of ``texts``."""
    homes = set().union(*(markdown_headings(t) for t in texts))
    return [h for h in headings if h not in homes]


def test_headings_are_read_from_markdown():
    text = "# Title\n\n## A `code` heading\n\n```bash\n# not a heading\n```\n### Last ##\n"
    assert markdown_headings(text) == {"Title", "A `code` heading", "Last"}


def test_a_lost_section_is_reported():
    assert homeless(["Kept", "Lost"], ["## Kept\n", "text that mentions Lost\n"]) == ["Lost"]


def test_every_readme_heading_has_a_home():
    texts = [(ROOT / "README.md").read_text(encoding="utf-8")]
    texts += [p.read_text(encoding="utf-8") for p in book_sources()]
    assert len(book_sources()) >= 20, "the book's pages are missing"
    assert homeless(README_HEADINGS, texts) == []


def test_every_lesson_is_in_the_book():
    lessons = sorted(p.stem for p in (ROOT / "notebooks").glob("[0-9][0-9]_*.ipynb"))
    assert len(lessons) == 7, lessons
    index = (DOCS / "index.md").read_text(encoding="utf-8")
    assert [name for name in lessons if f"lessons/{name}" not in index] == []


def browser_missing() -> str | None:
    """Why the browser check cannot run here, or None."""
    if not (SITE / "index.html").exists():
        return "the book is not built (python -m sphinx -W --keep-going -b html docs docs/_build/html)"
    if importlib.util.find_spec("playwright") is None:
        return "playwright is not installed (pip install playwright)"
    if not Path("/usr/bin/chromium").exists():
        return "Chromium is not installed (apt-get install chromium)"
    return None


@pytest.mark.skipif(browser_missing() is not None, reason=str(browser_missing()))
def test_every_page_of_the_built_book_passes_in_chromium():
    sys.path.insert(0, str(DOCS))
    try:
        import check_site
    finally:
        sys.path.remove(str(DOCS))
    report = check_site.check_site(SITE, SCREENSHOTS)
    assert report.problems == []
    assert len(report.screenshots) == len(check_site.site_pages(SITE)) >= 20
