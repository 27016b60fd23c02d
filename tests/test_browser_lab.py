"""The lab in a real browser: the kernel-free twin in the built book, and the live lab under Voilà.

* ``test_twin_slider_changes_the_displayed_trace``: serves ``_build/html`` on 127.0.0.1, opens
  ``book/lab.html`` in Debian's chromium (Playwright), drags the twin's first plotly slider
  (the helper of ``tests/test_browser.py``) and asserts that the robust-saturation trace data
  changed. Every non-loopback request is blocked: plotly.js must come from the book's copy.
* The Voilà tests start what ``make voila`` starts — ``voila lab_app.ipynb`` in ``classroom/``,
  which reads ``classroom/voila.py`` (pre-heated kernels, culling, the template without CDN
  assets) — on a free port of 127.0.0.1 and open the page once (``voila_page``), recording every
  request. ``test_voila_page_requests_nothing_outside_the_machine``: no request left 127.0.0.1
  while the page loaded and the lab became ready, every local asset was found (Font Awesome
  from ``make vendor``'s copy), and the page's HTML names no remote script or style sheet (which
  would catch a loader that fires only on some content, as nbconvert's mermaid one does).
  ``test_voila_live_box_updates_the_peak_table_and_says_when_it_clamps``: types a new θ1 into
  the box beside its slider (one ``value`` change, on Enter) and asserts that the peak table
  changed and the status line gives the kernel's update time; types 5 and reads the clamp note;
  clicks "Reset to the paper's design" and reads Remark 2's LMIs in the status line; the μ_a
  note is visible.

Screenshots go to ``_build/screenshots/lab-*.png``. Skipped, with the reason, when chromium,
the built book or Voilà is missing.
"""
from __future__ import annotations

import functools
import http.server
import os
import re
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
from types import SimpleNamespace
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


VOILA_DIR = ROOT / "classroom"
FONT_AWESOME = VOILA_DIR / "share/jupyter/voila/templates/robsat/static/vendor/fontawesome/css/all.min.css"


@pytest.fixture(scope="module")
def voila_server():
    if not VOILA.exists():
        pytest.skip(f"voila is not installed at {VOILA}")
    if not FONT_AWESOME.exists():
        pytest.skip(f"no {FONT_AWESOME.relative_to(ROOT)}: run `make vendor`")
    port = _free_port()
    log = tempfile.NamedTemporaryFile(prefix="robsat-voila-", suffix=".log", delete=False)
    proc = subprocess.Popen([str(VOILA), "lab_app.ipynb", f"--port={port}"],   # as `make voila`
                            cwd=VOILA_DIR, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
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


@pytest.fixture(scope="module")
def voila_page(context, voila_server):
    """The lab's Voilà page, loaded once until the lab is ready, with what it requested."""
    page = context.new_page()
    blocked, requests, failed = [], [], []
    _loopback_only(page, blocked)
    page.on("request", lambda r: requests.append(r.url))
    page.on("response", lambda r: failed.append(f"{r.status} {r.url}") if r.status >= 400 else None)
    page.on("websocket", lambda ws: requests.append(ws.url))
    response = page.goto(voila_server, wait_until="load", timeout=600_000)
    html = response.text()
    page.locator("table.robsat-peaks").first.wait_for(timeout=600_000)
    page.locator(".robsat-status").first.wait_for(timeout=60_000)
    page.wait_for_load_state("networkidle", timeout=60_000)   # the lazily loaded assets too
    yield SimpleNamespace(page=page, html=html, blocked=blocked, requests=requests, failed=failed)
    page.close()


def test_voila_page_requests_nothing_outside_the_machine(voila_page):
    v = voila_page
    hosts = {urlsplit(u).hostname for u in v.requests} - {None}
    assert v.requests and hosts <= LOOPBACK, f"requests to {sorted(hosts - LOOPBACK)}"
    assert not v.blocked, f"non-loopback requests: {v.blocked}"
    assert not v.failed, f"local requests that failed: {v.failed}"
    assert any(u.endswith("/vendor/fontawesome/css/all.min.css") for u in v.requests)
    remote = re.findall(r"""(?:src|href)\s*=\s*["'](?:https?:)?//([^/"']+)|import\(\s*["'](?:https?:)?//([^/"']+)""",
                        v.html)
    assert not [h for pair in remote for h in pair if h and urlsplit("//" + h).hostname not in LOOPBACK], remote


def _box(page, label):
    """The text box beside the slider labelled ``label``."""
    return page.locator(".robsat-entry", has=page.locator(".widget-slider", has_text=label)).locator("input").first


def _type(page, box, text):
    box.scroll_into_view_if_needed()
    box.click()
    page.keyboard.press("Control+A")
    page.keyboard.type(text)
    page.keyboard.press("Enter")


def test_voila_live_box_updates_the_peak_table_and_says_when_it_clamps(voila_page):
    page = voila_page.page
    table = page.locator("table.robsat-peaks").first
    status = lambda: page.locator(".robsat-status").first.locator("xpath=..").inner_text()  # noqa: E731
    before = table.inner_text()
    assert re.search(r"updated in [\d.]+ m?s", status())
    assert page.locator(".robsat-mu-note").first.is_visible()
    _type(page, _box(page, "θ1 (k1)"), "0.3")
    page.wait_for_function("before => { const t = document.querySelector('table.robsat-peaks');"
                           " return t && t.innerText !== before; }", arg=before, timeout=60_000)
    after = table.inner_text()
    timing = re.search(r"updated in [\d.]+ m?s \(design from memory, 3 new simulations\)", status())
    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    page.locator(".robsat-status").first.scroll_into_view_if_needed()   # Voilà scrolls inside its own pane
    page.screenshot(path=str(SCREENSHOTS / "lab-voila.png"))
    assert after != before and "θ = (0.3, 0, 0, 0, 0, 0)" in after
    assert timing, status()
    assert page.locator(".robsat-status").first.inner_text() in ("CERTIFIED", "INFEASIBLE", "INCONCLUSIVE")

    _type(page, _box(page, "θ1 (k1)"), "5")
    page.locator(".robsat-clamped").first.wait_for(timeout=60_000)
    assert "θ1 (k1): 5 is outside the slider's range −0.9 … 1.5; set to 1.5." in status()
    assert _box(page, "θ1 (k1)").input_value() == "1.5"
    page.locator(".robsat-clamped").first.scroll_into_view_if_needed()
    page.screenshot(path=str(SCREENSHOTS / "lab-voila-clamped.png"))

    page.get_by_role("button", name="Reset to the paper's design").click()
    page.wait_for_function("() => { const s = document.querySelector('.robsat-status');"   # not while solving
                           " return s && s.parentElement.innerText.includes('Remark 2'); }", timeout=120_000)
    assert _box(page, "θₑ (box)").input_value() == "0.4" and "θ = (1.5, 0, 0, 0, 0, 0)" in table.inner_text()
    table.scroll_into_view_if_needed()
    page.screenshot(path=str(SCREENSHOTS / "lab-voila-table.png"))
