"""The lessons' sliders in a real JupyterLab: moving one redraws the figure beside it.

For lessons 01 and 04, on a temporary copy of ``notebooks/`` (the committed files are never touched),
the test starts JupyterLab on a free localhost port with no token and ``DDPG_LIB_QUICK=1``, opens the
lesson in headless Chromium (Debian's, driven by Playwright), runs all cells from the Run menu, waits
until every code cell has run, drags the first alpha or beta slider with the mouse and checks that
the picture in the same widget changed, and that no cell shows a traceback or "Error displaying
widget". The server is stopped by its own process id (its process group, which holds the kernels).

The same test runs in the classic Notebook 6 front end with ipywidgets 7.7 (the widget version Colab
ships; ipywidgets 7's front end does not load in JupyterLab 4 or Notebook 7) when
``DDPG_LIB_CLASSIC_PYTHON`` names a Python that has ``notebook<7`` and ``ipywidgets==7.7.*`` (a virtual
environment made with ``--system-site-packages``, so that it sees this library); otherwise that half
is skipped. Colab itself cannot be reached from a test.

Skipped, with the reason, unless ``jupyterlab``, ``ipywidgets`` and ``playwright`` are installed and
Chromium is at ``/usr/bin/chromium``. ``DDPG_LIB_BREAK_SLIDERS=1`` makes every slider callback do
nothing (a first cell in the copied lesson), to show that the test then fails.
"""

from __future__ import annotations

import contextlib
import importlib.util
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = "/usr/bin/chromium"
# Bounds on every wait, generous because a 2-core machine busy with training runs is slow to start
# JupyterLab's front end; none is a timing assertion.
SERVER_START_S = 180
PAGE_LOAD_S = 600
RUN_ALL_S = 900
REDRAW_S = 120
# Front-end parts the test does not use; left out, JupyterLab starts faster.
DISABLED_EXTENSIONS = ["@jupyterlab/debugger-extension", "@jupyterlab/extensionmanager-extension",
                       "@jupyter/lsp-extension", "@jupyterlab/lsp-extension", "@jupyterlab/terminal-extension"]
BREAK_SLIDERS = ("from ddpg_lib.lessons.widgets import SliderPlot\n"
                 "SliderPlot.refresh = lambda self: None  # DDPG_LIB_BREAK_SLIDERS: the callbacks redraw nothing")


@dataclass(frozen=True)
class Frontend:
    """Where one Jupyter front end keeps what the test reads and clicks."""

    name: str
    open_path: str  # URL path under which a notebook opens
    open_query: str  # JupyterLab's ?reset: open this notebook alone, not the last page's layout
    menu: str  # selector of the menu bar's entries; the one whose text is menu_title holds Run All
    menu_title: str
    run_all: str  # selector of the Run All entry
    prompt: str  # selector of code cells' input prompts: "[3]:" once run
    output: str  # selector of output areas
    kernel_idle: str  # JavaScript expression, true while the kernel is idle


LAB = Frontend("jupyterlab", "lab/tree/", "?reset", ".lm-MenuBar-item", "Run",
               ".lm-Menu-item:has-text('Run All Cells')", ".jp-CodeCell .jp-InputPrompt", ".jp-OutputArea-output",
               "/Idle/.test(document.querySelector('#jp-main-statusbar')?.innerText || '')")
CLASSIC = Frontend("classic", "notebooks/", "", "#menubar .dropdown-toggle", "Cell", "#run_all_cells",
                   ".code_cell .input_prompt", ".output_area",
                   "!!document.querySelector('#kernel_indicator_icon.kernel_idle_icon')")


def server_command(frontend: Frontend, port: int, root: Path) -> list[str]:
    """The command that starts ``frontend``'s server on 127.0.0.1:``port`` over ``root``, with no token."""
    if frontend is LAB:
        return [sys.executable, "-m", "jupyterlab", "--no-browser", "--allow-root", f"--port={port}",
                "--ServerApp.ip=127.0.0.1", "--IdentityProvider.token=", "--ServerApp.password=",
                f"--ServerApp.root_dir={root}", "--LabApp.news_url=None",
                "--LabApp.check_for_updates_class=jupyterlab.NeverCheckForUpdate"]
    return [os.environ["DDPG_LIB_CLASSIC_PYTHON"], "-m", "notebook", "--no-browser", "--allow-root", f"--port={port}",
            "--ip=127.0.0.1", "--NotebookApp.token=", "--NotebookApp.password=", f"--notebook-dir={root}"]


def missing() -> str | None:
    """Why the test cannot run here, or None."""
    for module in ("jupyterlab", "ipywidgets", "playwright"):
        if importlib.util.find_spec(module) is None:
            return f"{module} is not installed (pip install -e '.[docs]')"
    if not Path(CHROMIUM).exists():
        return "Chromium is not installed (apt-get install chromium)"
    return None


pytestmark = pytest.mark.skipif(missing() is not None, reason=str(missing()))


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on now."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def write_json(path: Path, value: object) -> None:
    """Write ``value`` as JSON to ``path``, creating its folders."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(value), encoding="utf-8")


def lab_settings(home: Path) -> dict[str, str]:
    """Settings and config folders of the test's own: every cell in the DOM (no windowing), no news
    or update checks, unused extensions off. Returns the environment variables that point at them."""
    settings, config = home / "settings", home / "config"
    write_json(settings / "@jupyterlab/notebook-extension/tracker.jupyterlab-settings", {"windowingMode": "none"})
    write_json(settings / "@jupyterlab/apputils-extension/notification.jupyterlab-settings",
               {"fetchNews": "false", "checkForUpdates": False})
    write_json(config / "labconfig/page_config.json", {"disabledExtensions": dict.fromkeys(DISABLED_EXTENSIONS, True)})
    return {"JUPYTERLAB_SETTINGS_DIR": str(settings), "JUPYTERLAB_WORKSPACES_DIR": str(home / "workspaces"),
            "JUPYTER_CONFIG_DIR": str(config), "JUPYTER_RUNTIME_DIR": str(home / "runtime")}


def copy_lessons(folder: Path) -> None:
    """Copy the lessons into ``folder``; with ``DDPG_LIB_BREAK_SLIDERS=1`` break their slider callbacks."""
    folder.mkdir()
    for notebook in (ROOT / "notebooks").glob("[0-9][0-9]_*.ipynb"):
        shutil.copyfile(notebook, folder / notebook.name)
        if os.environ.get("DDPG_LIB_BREAK_SLIDERS") == "1":
            nb = json.loads(notebook.read_text(encoding="utf-8"))
            nb["cells"].insert(0, {"cell_type": "code", "metadata": {}, "execution_count": None, "outputs": [],
                                   "source": BREAK_SLIDERS})
            (folder / notebook.name).write_text(json.dumps(nb), encoding="utf-8")


def wait_for_server(url: str, proc: subprocess.Popen, log: Path) -> None:
    """Poll ``url`` until it answers 200, for ``SERVER_START_S`` at most; fail early if the server exits."""
    deadline = time.monotonic() + SERVER_START_S
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            pytest.fail(f"JupyterLab exited with {proc.returncode}:\n{log.read_text()[-3000:]}")
        with contextlib.suppress(OSError):
            with urllib.request.urlopen(url, timeout=5) as response:
                if response.status == 200:
                    return
        time.sleep(1)
    pytest.fail(f"JupyterLab did not answer within {SERVER_START_S} s:\n{log.read_text()[-3000:]}")


def stop(proc: subprocess.Popen) -> None:
    """Stop the server by its process id, then its process group (the kernels it started)."""
    proc.terminate()
    try:
        proc.wait(timeout=30)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(timeout=30)
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGKILL)


@pytest.fixture(scope="module", params=[LAB, CLASSIC], ids=lambda f: f.name)
def lab(request, tmp_path_factory) -> Iterator[tuple[Frontend, str]]:
    """A Jupyter server on a copy of the lessons, in quick mode; yields its front end and base URL."""
    frontend = request.param
    if frontend is CLASSIC and not os.environ.get("DDPG_LIB_CLASSIC_PYTHON"):
        pytest.skip("DDPG_LIB_CLASSIC_PYTHON is not set (a Python with notebook<7 and ipywidgets==7.7.*)")
    home = tmp_path_factory.mktemp(frontend.name)
    lessons = home / "notebooks"
    copy_lessons(lessons)
    port = free_port()
    env = dict(os.environ, DDPG_LIB_QUICK="1", **lab_settings(home))
    log = home / "server.log"
    with log.open("w") as out:
        proc = subprocess.Popen(server_command(frontend, port, lessons), cwd=lessons, env=env, stdout=out,
                                stderr=subprocess.STDOUT, start_new_session=True)
    try:
        base = f"http://127.0.0.1:{port}/"
        wait_for_server(base + "api/status", proc, log)
        yield frontend, base
    finally:
        stop(proc)


@pytest.fixture(scope="module")
def browser():
    """Headless Chromium from Debian's package."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        chromium = playwright.chromium.launch(executable_path=CHROMIUM)
        try:
            yield chromium
        finally:
            chromium.close()


def prompts(page, frontend: Frontend) -> list[str]:
    """The input prompts of every code cell: ``[3]:`` once run, ``[*]:`` while queued or running."""
    return page.eval_on_selector_all(frontend.prompt, "els => els.map(e => e.innerText.trim())")


def run_all_cells(page, frontend: Frontend) -> None:
    """Run All from the menu bar, then wait until every code cell shows its execution count."""
    page.locator(frontend.menu, has_text=re.compile(f"^{frontend.menu_title}$")).click()
    page.locator(frontend.run_all).first.click()
    deadline = time.monotonic() + RUN_ALL_S
    while time.monotonic() < deadline:
        shown = prompts(page, frontend)
        if shown and all(re.search(r"\[\d+\]", p) for p in shown):
            return
        if error_outputs(page, frontend):  # Run All stops at the first error
            pytest.fail(f"a cell failed: {error_outputs(page, frontend)}")
        time.sleep(2)
    pytest.fail(f"the cells had not all run after {RUN_ALL_S} s: {prompts(page, frontend)}")


def wait_for_kernel(page, frontend: Frontend) -> None:
    """Wait until the front end says the kernel is idle."""
    page.wait_for_function(f"() => {frontend.kernel_idle}", timeout=PAGE_LOAD_S * 1000, polling=1000)


def first_parameter_slider(page):
    """The first slider of a widget labelled alpha or beta, and the picture of the same widget."""
    label = page.locator(".widget-label", has_text=re.compile(r"^(alpha|beta)$"))
    slider = page.locator(".widget-slider").filter(has=label).first
    slider.wait_for(timeout=REDRAW_S * 1000)
    widget = slider.locator("xpath=ancestor::div[contains(concat(' ', @class, ' '), ' widget-vbox ')][1]")
    return slider, widget.locator("img").first


def error_outputs(page, frontend: Frontend) -> list[str]:
    """Outputs that show a traceback, and widgets that failed to display."""
    texts = page.eval_on_selector_all(frontend.output, "els => els.map(e => e.innerText)")
    return [t[:300] for t in texts if "Traceback" in t or "Error displaying widget" in t]


def picture(image) -> tuple[str, bytes]:
    """The image's ``src`` and its pixels as a PNG screenshot."""
    image.scroll_into_view_if_needed()
    return image.get_attribute("src") or "", image.screenshot()


def drag(page, slider, pixels: int = 60) -> None:
    """Drag the slider's handle ``pixels`` to the right, as a reader would (the value is sent on release)."""
    handle = slider.locator(".noUi-handle, .ui-slider-handle").first
    handle.scroll_into_view_if_needed()
    box = handle.bounding_box()
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(x, y)
    page.mouse.down()
    page.mouse.move(x + pixels, y, steps=6)
    page.mouse.up()


def wait_for_redraw(image, before: tuple[str, bytes]) -> tuple[str, bytes]:
    """Poll the picture until its source changes, for ``REDRAW_S`` at most; return what it shows then."""
    deadline = time.monotonic() + REDRAW_S
    now = before
    while time.monotonic() < deadline and now[0] == before[0]:
        time.sleep(1)
        now = (image.get_attribute("src") or "", b"")
    return picture(image)


@pytest.mark.parametrize("lesson", ["01_sum_tree.ipynb", "04_beta_schedules.ipynb"])
def test_moving_a_slider_redraws_its_figure(lab, browser, lesson, tmp_path):
    frontend, base = lab
    page = browser.new_page(viewport={"width": 1400, "height": 1000})
    page.set_default_timeout(REDRAW_S * 1000)
    try:
        url = f"{base}{frontend.open_path}{lesson}{frontend.open_query}"
        page.goto(url, wait_until="domcontentloaded", timeout=PAGE_LOAD_S * 1000)
        page.locator(frontend.prompt).first.wait_for(timeout=PAGE_LOAD_S * 1000)
        wait_for_kernel(page, frontend)
        run_all_cells(page, frontend)
        wait_for_kernel(page, frontend)
        assert error_outputs(page, frontend) == []
        slider, image = first_parameter_slider(page)
        before = picture(image)
        value = slider.locator(".widget-readout").first.inner_text()
        drag(page, slider)
        after = wait_for_redraw(image, before)
        page.screenshot(path=str(tmp_path / f"{lesson}.png"))
        assert slider.locator(".widget-readout").first.inner_text() != value, "the slider did not move"
        assert after[0] != before[0], "the picture's source did not change after the slider moved"
        assert after[1] != before[1], "the picture's pixels did not change after the slider moved"
        assert error_outputs(page, frontend) == []
    finally:
        with contextlib.suppress(Exception):  # what the page showed, for a failure's diagnosis
            page.screenshot(path=str(tmp_path / f"{lesson}.end.png"))
        page.close()
