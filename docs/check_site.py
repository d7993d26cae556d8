"""Open every page of the built book in headless Chromium and report what a reader would see broken.

Usage: ``python docs/check_site.py [docs/_build/html] [--screenshots DIR]``; exit code 1 on a problem.

The site is served over http on 127.0.0.1 (a free port, a server thread stopped at the end) and every
``.html`` page is loaded in Chromium from Debian's package, driven by Playwright
(``executable_path``: Playwright's own browser download is never used). A page passes when

* it logs no console error and raises no JavaScript exception;
* it requests nothing from another host (the book is built to work offline) and no request fails;
* every ``<img>`` has loaded (``naturalWidth > 0``);
* every link into the site answers 200, and a link's ``#fragment`` names an id on its target page;
* a lesson page shows at least as many images in its cell outputs as its notebook stores
  (the widget sliders' static PNGs among them), and at least as many tables as its notebook's
  Markdown outputs hold, with no output paragraph that is a table's pipes left as text.

A full-page screenshot of each page goes into the screenshots folder.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import http.server
import json
import threading
import urllib.error
import urllib.parse
import urllib.request
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

CHROMIUM = "/usr/bin/chromium"
DOCS = Path(__file__).resolve().parent
LESSONS = DOCS / "lessons"  # the copies of the notebooks that the site was built from (conf.py)
PAGE_TIMEOUT_MS = 120_000  # generous: a loaded 2-core machine can take seconds per page
IMAGE_MIMES = ("image/png", "image/gif", "image/jpeg", "image/svg+xml")


class QuietHandler(http.server.SimpleHTTPRequestHandler):
    """Serves the site's files without logging each request."""

    def log_message(self, format: str, *args) -> None:  # noqa: A002  (the base class's name)
        pass


@contextlib.contextmanager
def serve(root: Path) -> Iterator[str]:
    """Serve ``root`` on 127.0.0.1 at a free port in a thread; yield the base URL; stop on exit."""
    handler = functools.partial(QuietHandler, directory=str(root))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}/"
    finally:
        server.shutdown()
        server.server_close()
        thread.join(timeout=10)


def site_pages(root: Path) -> list[str]:
    """Every HTML page of the site, as paths relative to ``root`` (the theme's own files left out)."""
    return sorted(p.relative_to(root).as_posix() for p in root.rglob("*.html")
                  if not p.relative_to(root).parts[0].startswith("_"))


def lesson_outputs(page: str) -> list[dict] | None:
    """For a lesson page, the outputs its notebook stores (each a dict of mime type to content);
    None for any other page."""
    if not page.startswith("lessons/") or page == "lessons/index.html":
        return None
    cells = json.loads((LESSONS / (Path(page).stem + ".ipynb")).read_text(encoding="utf-8"))["cells"]
    return [out.get("data", {}) for cell in cells for out in cell.get("outputs", [])]


def expected_images(page: str) -> int | None:
    """For a lesson page, how many image outputs its notebook stores; None for any other page."""
    outputs = lesson_outputs(page)
    return None if outputs is None else sum(any(m in data for m in IMAGE_MIMES) for data in outputs)


def expected_tables(page: str) -> int | None:
    """For a lesson page, how many Markdown tables (a ``|---|`` delimiter row each) its notebook's
    Markdown outputs hold; None for any other page."""
    outputs = lesson_outputs(page)
    if outputs is None:
        return None
    texts = ("".join(data.get("text/markdown", "")) for data in outputs)
    return sum(line.startswith("|---") for text in texts for line in text.splitlines())


def url_status(url: str) -> int:
    """The HTTP status of a HEAD request to ``url`` (10 s at most)."""
    request = urllib.request.Request(url, method="HEAD")
    try:
        with urllib.request.urlopen(request, timeout=10) as response:
            return response.status
    except urllib.error.HTTPError as err:
        return err.code


@dataclass
class SiteReport:
    """What the check found: problems per page, the ids of each page, the links with fragments."""

    problems: list[str] = field(default_factory=list)
    ids: dict[str, set[str]] = field(default_factory=dict)
    fragments: dict[tuple[str, str], str] = field(default_factory=dict)  # (page, id) -> linking page
    screenshots: list[Path] = field(default_factory=list)


PAGE_FACTS_JS = """() => ({
  images: [...document.images].map(i => ({src: i.currentSrc || i.src, ok: i.complete && i.naturalWidth > 0})),
  links: [...document.querySelectorAll('a[href]')].map(a => a.href),
  ids: [...document.querySelectorAll('[id]')].map(e => e.id),
  outputImages: document.querySelectorAll('.cell_output img').length,
  outputTables: document.querySelectorAll('.cell_output table').length,
  pipeParagraphs: [...document.querySelectorAll('.cell_output p')]
      .filter(p => p.innerText.trim().startsWith('|') && p.innerText.includes('|---')).length,
  widgetErrors: [...document.querySelectorAll('.cell_output')]
      .filter(o => o.innerText.includes('Error displaying widget')).length,
})"""


def watch(page, base: str, events: list[str]) -> None:
    """Record console errors, exceptions, failed requests and requests that leave the local server."""
    page.on("console", lambda m: m.type == "error" and events.append(f"console error: {m.text}"))
    page.on("pageerror", lambda e: events.append(f"JavaScript exception: {e}"))
    page.on("requestfailed", lambda r: events.append(f"request failed: {r.url} ({r.failure})"))

    def gate(route) -> None:
        if route.request.url.startswith(base) or route.request.url.startswith("data:"):
            route.continue_()
        else:
            events.append(f"request to another host: {route.request.url}")
            route.abort()

    page.route("**/*", gate)


def check_page(browser, base: str, path: str, shots: Path, report: SiteReport, checked: dict[str, int]) -> None:
    """Load one page, check it (see the module docstring), screenshot it, add what it found to ``report``."""
    page = browser.new_page(viewport={"width": 1280, "height": 900})
    events: list[str] = []
    watch(page, base, events)
    try:
        page.goto(base + path, wait_until="load", timeout=PAGE_TIMEOUT_MS)
        with contextlib.suppress(Exception):  # a page that keeps a connection open still gets checked
            page.wait_for_load_state("networkidle", timeout=5_000)
        facts = page.evaluate(PAGE_FACTS_JS)
        shot = shots / (path.replace("/", "__").removesuffix(".html") + ".png")
        page.screenshot(path=str(shot), full_page=True)
        report.screenshots.append(shot)
    finally:
        page.close()
    report.problems += [f"{path}: {e}" for e in events]
    report.problems += [f"{path}: image not loaded: {i['src']}" for i in facts["images"] if not i["ok"]]
    report.ids[path] = set(facts["ids"])
    check_links(base, path, facts["links"], report, checked)
    want = expected_images(path)
    if want is not None and facts["outputImages"] < max(want, 1):
        report.problems.append(f"{path}: {facts['outputImages']} images in cell outputs, the notebook has {want}")
    tables = expected_tables(path)
    if tables is not None and facts["outputTables"] < tables:
        report.problems.append(f"{path}: {facts['outputTables']} tables in cell outputs, the notebook has {tables}")
    if facts["pipeParagraphs"]:
        report.problems.append(f"{path}: {facts['pipeParagraphs']} output paragraphs are a table's pipes as text")
    if facts["widgetErrors"]:
        report.problems.append(f"{path}: 'Error displaying widget' in {facts['widgetErrors']} outputs")


def check_links(base: str, path: str, links: list[str], report: SiteReport, checked: dict[str, int]) -> None:
    """Every link into the site must answer 200; fragments are kept to be checked once all ids are known."""
    for link in links:
        if not link.startswith(base):
            continue
        target, _, fragment = link[len(base):].partition("#")
        target = urllib.parse.unquote(target) or "index.html"
        if target.endswith("/"):
            target += "index.html"
        if target not in checked:
            checked[target] = url_status(base + target)
        if checked[target] != 200:
            report.problems.append(f"{path}: link to {target} answers {checked[target]}")
        elif fragment and target.endswith(".html"):
            report.fragments.setdefault((target, urllib.parse.unquote(fragment)), path)


def check_fragments(report: SiteReport) -> None:
    """A link's ``#fragment`` must name an element id on the page it points to."""
    for (target, fragment), source in sorted(report.fragments.items()):
        if target in report.ids and fragment not in report.ids[target]:
            report.problems.append(f"{source}: link to {target}#{fragment}: no such id there")


def check_site(root: Path, shots: Path, executable: str = CHROMIUM) -> SiteReport:
    """Check every page of the site built in ``root``; screenshots go to ``shots``."""
    from playwright.sync_api import sync_playwright

    shots.mkdir(parents=True, exist_ok=True)
    report, checked = SiteReport(), {}
    pages = site_pages(root)
    if not pages:
        report.problems.append(f"no HTML pages under {root}")
        return report
    with serve(root) as base, sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=executable)
        try:
            for path in pages:
                check_page(browser, base, path, shots, report, checked)
        finally:
            browser.close()
    check_fragments(report)
    return report


def main(argv: list[str] | None = None) -> int:
    """Command line: check the site, print each problem, exit 1 if there was any."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("site", nargs="?", type=Path, default=DOCS / "_build" / "html")
    parser.add_argument("--screenshots", type=Path, default=DOCS / "_build" / "screenshots")
    args = parser.parse_args(argv)
    report = check_site(args.site, args.screenshots)
    for problem in report.problems:
        print(problem)
    print(f"{len(report.ids)} pages checked, {len(report.problems)} problems; screenshots in {args.screenshots}")
    return 1 if report.problems else 0


if __name__ == "__main__":
    raise SystemExit(main())
