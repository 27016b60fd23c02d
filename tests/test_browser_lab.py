"""The lab in a real browser: the kernel-free twin in the built book, and the live lab under Voilà.

* ``test_twin_slider_changes_the_displayed_trace``: serves ``_build/html`` on 127.0.0.1, opens
  ``book/lab.html`` in Debian's chromium (Playwright), drags the twin's first plotly slider
  (the helper of ``tests/test_browser.py``) and asserts that the robust-saturation trace data
  changed. Every non-loopback request is blocked: plotly.js must come from the book's copy.
* ``test_voila_live_slider_updates_the_peak_table``: starts ``voila book/lab.ipynb`` on a free
  port of 127.0.0.1, waits for the lab, types a new θ1 into its slider's readout (what a mouse
  release does: one ``value`` change, ``continuous_update=False``) and asserts that the peak
  table's text changed.

Screenshots go to ``_build/screenshots/lab-*.png``. Skipped, with the reason, when chromium,
the built book or Voilà is missing.
"""
from __future__ import annotations

import functools
import http.server
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path
from urllib.parse import urlsplit

import pytest

ROOT = Path(__file__).resolve().parents[1]
HTML = Path(os.environ.get("ROBSAT_BOOK_HTML", ROOT / "_build" / "html")).resolve()
SCREENSHOTS = ROOT / "_build" / "screenshots"
CHROMIUM = os.environ.get("ROBSAT_CHROMIUM") or shutil.which("chromium")
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]
LOOPBACK = {"127.0.0.1", "localhost"}
VOILA = Path(sys.executable).parent / "voila"

# Opening chromium and running the notebook under Voilà takes a minute: these tests run when
# this file is named on the command line (``pytest tests/test_browser_lab.py``) or with
# ROBSAT_BROWSER=1, not as a side effect of ``pytest tests/``.
if not (os.environ.get("ROBSAT_BROWSER") == "1" or any("test_browser_lab" in a for a in sys.argv)):
    pytest.skip("browser test of the lab: run `pytest tests/test_browser_lab.py` or set ROBSAT_BROWSER=1",
                allow_module_level=True)
if not CHROMIUM:
    pytest.skip("chromium is not installed: `apt-get install -y chromium` (or `make chromium`)",
                allow_module_level=True)
sync_api = pytest.importorskip("playwright.sync_api")


@pytest.fixture(scope="module")
def context():
    profile = tempfile.mkdtemp(prefix="robsat-lab-chromium-")   # a fresh user-data-dir
    pw = sync_api.sync_playwright().start()
    try:
        ctx = pw.chromium.launch_persistent_context(profile, executable_path=CHROMIUM, headless=True,
                                                    args=CHROMIUM_ARGS, viewport={"width": 1280, "height": 1000})
        yield ctx
        ctx.close()
    finally:
        pw.stop()
        shutil.rmtree(profile, ignore_errors=True)


def _loopback_only(page, blocked):
    def route(r):
        parts = urlsplit(r.request.url)
        if parts.scheme in ("data", "blob", "about") or parts.hostname in LOOPBACK:
            r.continue_()
        else:
            blocked.append(r.request.url)
            r.abort()
    page.route("**/*", route)


class _Quiet(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):
        pass


@pytest.fixture(scope="module")
def book_server():
    if not (HTML / "book" / "lab.html").exists():
        pytest.skip(f"no built lab page at {HTML / 'book' / 'lab.html'}: run `make book`")
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(_Quiet, directory=str(HTML)))
    threading.Thread(target=httpd.serve_forever, daemon=True).start()
    yield f"http://127.0.0.1:{httpd.server_address[1]}"
    httpd.shutdown()
    httpd.server_close()


def _twin_signature(page) -> str:
    return page.evaluate("""() => {
        const gd = document.querySelector('.robsat-twin');
        return JSON.stringify([gd.getAttribute('data-twin-state'),
            gd.data.map(t => t.y ? Array.from(t.y).filter((_, k) => k % 50 === 0) : null)]);
    }""")


def test_twin_slider_changes_the_displayed_trace(context, book_server):
    page = context.new_page()
    blocked, errors = [], []
    _loopback_only(page, blocked)
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    page.goto(f"{book_server}/book/lab.html", wait_until="load")
    page.wait_for_function("() => { const g = document.querySelector('.robsat-twin');"
                           " return g && g.getAttribute('data-twin-ready') === '1'; }", timeout=30_000)
    before = _twin_signature(page)
    try:
        from tests.test_browser import move_first_plotly_slider   # the shared helper, when importable
    except BaseException:   # test_browser skips itself at import without a full build
        move_first_plotly_slider = None
    twin = page.locator(".robsat-twin")
    twin.scroll_into_view_if_needed()
    if move_first_plotly_slider is not None and page.locator(".plotly-graph-div").first.get_attribute("id") == "robsat-twin":
        move_first_plotly_slider(page)
    else:   # drag the twin's first slider grip to the first step ourselves
        rail = twin.locator(".slider-rail-touch-rect").first.bounding_box()
        grip = twin.locator(".slider-grip-rect").first.bounding_box()
        page.mouse.move(grip["x"] + grip["width"] / 2, grip["y"] + grip["height"] / 2)
        page.mouse.down()
        page.mouse.move(rail["x"] + 2, rail["y"] + rail["height"] / 2, steps=10)
        page.mouse.up()
    page.wait_for_function(f"() => document.querySelector('.robsat-twin').getAttribute('data-twin-state') !== null",
                           timeout=5_000)
    after = _twin_signature(page)
    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    twin.screenshot(path=str(SCREENSHOTS / "lab-twin.png"))
    page.close()
    assert after != before, "moving the twin's slider did not change the displayed traces"
    assert not errors, f"JavaScript errors: {errors}"
    assert not blocked, f"non-loopback requests: {blocked}"


# ----------------------------------------------------------------------------- Voilà
def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def voila_server():
    if not VOILA.exists():
        pytest.skip(f"voila is not installed at {VOILA}")
    port = _free_port()
    log = tempfile.NamedTemporaryFile(prefix="robsat-voila-", suffix=".log", delete=False)
    proc = subprocess.Popen([str(VOILA), "book/lab.ipynb", "--no-browser", f"--port={port}", "--Voila.ip=127.0.0.1"],
                            cwd=ROOT, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    url = f"http://127.0.0.1:{port}/"
    try:
        deadline = time.time() + 60
        while True:
            if proc.poll() is not None:
                pytest.fail(f"voila exited with {proc.returncode}: {Path(log.name).read_text()[-2000:]}")
            try:   # any HTTP answer (even 403 on this probe path) means the server is up
                with urllib.request.urlopen(url + "api", timeout=2):
                    break
            except urllib.error.HTTPError:
                break
            except Exception:
                if time.time() > deadline:
                    pytest.fail(f"voila did not answer on {url}: {Path(log.name).read_text()[-2000:]}")
                time.sleep(0.5)
        yield url
    finally:
        os.killpg(proc.pid, signal.SIGTERM)   # the process group this fixture started
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
        log.close()


def test_voila_live_slider_updates_the_peak_table(context, voila_server):
    page = context.new_page()
    blocked = []
    _loopback_only(page, blocked)
    page.goto(voila_server, wait_until="load", timeout=600_000)   # Voilà runs the notebook first
    table = page.locator("table.robsat-peaks").first
    table.wait_for(timeout=600_000)
    before = table.inner_text()
    slider = page.locator(".widget-slider", has_text="θ1 (k1)").first
    slider.scroll_into_view_if_needed()
    readout = slider.locator(".widget-readout")
    readout.click()
    page.keyboard.press("Control+A")
    page.keyboard.type("0.3")
    page.keyboard.press("Enter")
    page.wait_for_function("before => { const t = document.querySelector('table.robsat-peaks');"
                           " return t && t.innerText !== before; }", arg=before, timeout=60_000)
    after = table.inner_text()
    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    page.locator(".robsat-status").first.scroll_into_view_if_needed()   # Voilà scrolls inside its own pane
    page.screenshot(path=str(SCREENSHOTS / "lab-voila.png"))
    table.scroll_into_view_if_needed()
    page.screenshot(path=str(SCREENSHOTS / "lab-voila-table.png"))
    status = page.locator(".robsat-status").first.inner_text()
    page.close()
    assert after != before
    assert "θ = (0.3, 0, 0, 0, 0, 0)" in after
    assert status in ("CERTIFIED", "INFEASIBLE", "INCONCLUSIVE")
