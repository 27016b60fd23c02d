"""The built book renders offline in a real browser.

Serves ``_build/html`` on 127.0.0.1, opens every page of ``_toc.yml`` in Debian's
chromium (driven by Playwright, which cannot download its own browsers here) and
aborts every request to any other host.  For each page it checks that

- the page has its title and no docutils error boxes;
- MathJax typeset every equation (one ``mjx-container`` per math element, no ``mjx-merror``);
- every image loaded, every plotly figure drew its SVG and every saved widget was rendered;
- no cell output is an error or a traceback, and no script raised;
- nothing outside 127.0.0.1 was requested and no local file was missing;
- and (``test_page_is_readable``) that a reader can read it: no unparsed MyST in the prose
  (``{glue:``, ``{cite}``, ``{term}``, a ```` ```{ ```` fence, ...), no formula wider than its block
  (display math also not scrolled), no cell output (or ``<pre>``/table inside one) wider than its
  area, and every image of the content loaded with a natural width.

A full-page screenshot of each page goes to ``_build/screenshots/``.

Before any browser, ``test_no_page_shows_a_failure`` reads every ``**/*.html`` file of the
build (no chromium needed, a second or so): no page may hold a Python traceback, an error
output, a docutils error box or a link to a ``.err.log`` report, and the build may hold no
``reports/**/*.err.log`` (myst-nb writes one for each notebook that failed to execute; the
build still succeeds without -W, and the page ships with the traceback and no output after it).  ``page_failures`` / ``book_failures`` do the
scan; ``tests/test_book_pages.py`` tests them on synthetic pages in the ordinary suite.

Run with ``make browser`` (builds the book and installs chromium first).  Without a built
book every test is skipped, without a chromium (or Playwright) the browser tests are.
``ROBSAT_BOOK_HTML`` points it at another build and ``ROBSAT_CHROMIUM`` at another browser
binary.
"""

from __future__ import annotations

import functools
import html.parser
import http.server
import os
import re
import shutil
import tempfile
import threading
from pathlib import Path
from urllib.parse import urlsplit

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
HTML = Path(os.environ.get("ROBSAT_BOOK_HTML", ROOT / "_build" / "html")).resolve()
SOURCE = HTML.parent.parent  # the book's source: <source>/_build/html
SCREENSHOTS = HTML.parent / "screenshots"
CHROMIUM = os.environ.get("ROBSAT_CHROMIUM") or shutil.which("chromium")
CHROMIUM_ARGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
]
LOOPBACK = {"127.0.0.1", "localhost"}

BOOK_BUILT = (HTML / "index.html").exists()
NO_BOOK = f"no built book at {HTML}: run `make book` (or `make browser`)"
# The module imports without a book, a chromium or Playwright (tests/test_book_pages.py
# imports its scanner); the tests that need them skip, saying why.
try:
    from playwright import sync_api
except ImportError:  # playwright is in the test extra
    sync_api = None


def toc_pages(toc: Path = SOURCE / "_toc.yml") -> list[str]:
    """Document names of ``_toc.yml`` in reading order (``book/intro``, ...)."""
    def walk(node):
        if isinstance(node, dict):
            for key in ("root", "file"):
                if key in node:
                    yield str(node[key]).rsplit(".", 1)[0] if str(node[key]).endswith((".md", ".ipynb")) else str(node[key])
            for key in ("parts", "chapters", "sections"):
                for child in node.get(key, []):
                    yield from walk(child)
    return list(walk(yaml.safe_load(toc.read_text())))


PAGES = toc_pages()
# Pages whose figures have a plotly slider, found in the built HTML (sliders are in the layout JSON).
SLIDER_PAGES = [p for p in PAGES if BOOK_BUILT and (HTML / f"{p}.html").exists()
                and re.search(r'"sliders":\s*\[\s*\{', (HTML / f"{p}.html").read_text(errors="replace"))]


# --------------------------------------------------------------------------- static scan

# What a notebook that failed leaves in the built HTML.  myst-nb renders an error output as
# <div class="output traceback highlight-ipythontb ...">, its text split into pygments spans,
# so classes are read from the parsed tags and the traceback phrase from the page's text.
FAILED_OUTPUT_CLASSES = {
    frozenset({"output", "traceback"}): "an error output (myst-nb's `output traceback`)",
    frozenset({"output", "error"}): "an error output (`output error`)",
    frozenset({"highlight-ipythontb"}): "an IPython traceback block (`highlight-ipythontb`)",
    frozenset({"system-message"}): "a docutils error box (`system-message`)",
}
FAILED_TEXT = {
    "Traceback (most recent call last)": "a Python traceback",
}
FAILED_SOURCE = {  # in the raw HTML: attributes, scripts and saved widget state included
    re.compile(r"\.err\.log\b"): "a reference to a `.err.log` report of a failed notebook",
    re.compile(r'"output_type"\s*:\s*"error"'): "a saved error output (`\"output_type\": \"error\"`, "
                                               "e.g. in an Output widget's state)",
}


class _PageText(html.parser.HTMLParser):
    """The class sets of every tag and the whitespace-normalised text of one page."""

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.classes: list[frozenset[str]] = []
        self._text: list[str] = []

    def handle_starttag(self, tag, attrs):
        for key, value in attrs:
            if key == "class" and value:
                self.classes.append(frozenset(value.split()))

    handle_startendtag = handle_starttag

    def handle_data(self, data):
        self._text.append(data)

    @property
    def text(self) -> str:
        return " ".join("".join(self._text).split())


def page_failures(source: str) -> list[str]:
    """What in one built HTML page (its source text) shows a failed notebook; [] if nothing."""
    parsed = _PageText()
    parsed.feed(source)
    parsed.close()
    found = []
    for wanted, what in FAILED_OUTPUT_CLASSES.items():
        n = sum(wanted <= classes for classes in parsed.classes)
        if n:
            found.append(f"{n} × {what}")
    for phrase, what in FAILED_TEXT.items():
        n = parsed.text.count(phrase)
        if n:
            found.append(f"{n} × {what}: {phrase!r}")
    for pattern, what in FAILED_SOURCE.items():
        n = len(pattern.findall(source))
        if n:
            found.append(f"{n} × {what}")
    return found


def book_failures(html_dir: Path) -> dict[str, list[str]]:
    """``page_failures`` of every ``**/*.html`` under ``html_dir`` (by relative path), and
    every ``*.err.log`` file there (myst-nb writes ``reports/<doc>.err.log`` for a notebook
    that failed to execute)."""
    failures: dict[str, list[str]] = {}
    for path in sorted(html_dir.rglob("*.html")):
        found = page_failures(path.read_text(encoding="utf-8", errors="replace"))
        if found:
            failures[path.relative_to(html_dir).as_posix()] = found
    for log in sorted(html_dir.rglob("*.err.log")):
        text = re.sub(r"\x1b\[[0-9;]*m", "", log.read_text(errors="replace"))  # ANSI colours
        last = next(iter(text.strip().splitlines()[-1:]), "")
        failures[log.relative_to(html_dir).as_posix()] = [f"a failed notebook's report, ending {last!r}"]
    return failures


@pytest.mark.skipif(not BOOK_BUILT, reason=NO_BOOK)
def test_no_page_shows_a_failure():
    failures = book_failures(HTML)
    assert not failures, f"the build at {HTML} holds failures:\n" + "\n".join(
        f"  {name}: " + "; ".join(found) for name, found in failures.items())


# --------------------------------------------------------------------------- fixtures

@pytest.fixture(scope="module")
def server():
    if not BOOK_BUILT:
        pytest.skip(NO_BOOK)
    handler = functools.partial(_QuietHandler, directory=str(HTML))
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)  # port 0: a free port
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{httpd.server_address[1]}"
    httpd.shutdown()
    httpd.server_close()


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):
        pass


@pytest.fixture(scope="module")
def browser_context():
    if not CHROMIUM:
        pytest.skip("chromium is not installed: `apt-get install -y chromium` (or `make browser`)")
    if sync_api is None:
        pytest.skip("playwright is not installed (it is in the test extra)")
    profile = tempfile.mkdtemp(prefix="robsat-chromium-")  # a fresh user-data-dir
    pw = sync_api.sync_playwright().start()
    try:
        context = pw.chromium.launch_persistent_context(
            profile, executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS,
            viewport={"width": 1280, "height": 900},
        )
        yield context
        context.close()
    finally:
        pw.stop()
        shutil.rmtree(profile, ignore_errors=True)


class PageVisit:
    """A page opened with every non-loopback request blocked and recorded."""

    def __init__(self, context, url: str):
        self.blocked: list[str] = []
        self.missing: list[str] = []
        self.js_errors: list[str] = []
        self.page = context.new_page()
        self.page.route("**/*", self._route)
        self.page.on("pageerror", lambda exc: self.js_errors.append(str(exc)))
        self.page.on("response", lambda r: r.status >= 400 and self.missing.append(f"{r.status} {r.url}"))
        self.page.goto(url, wait_until="load")
        self.page.wait_for_load_state("networkidle")

    def _route(self, route):
        url = route.request.url
        parts = urlsplit(url)
        if parts.scheme in ("data", "blob", "about") or parts.hostname in LOOPBACK:
            route.continue_()
        else:
            self.blocked.append(url)
            route.abort()

    def count(self, selector: str) -> int:
        return self.page.locator(selector).count()


@pytest.fixture(scope="module")
def visits(server, browser_context):
    """Each toc page, opened once and shared by the checks below."""
    opened: dict[str, PageVisit] = {}

    def visit(name: str) -> PageVisit:
        if name not in opened:
            opened[name] = v = PageVisit(browser_context, f"{server}/{name}.html")
            _wait_for_mathjax(v.page)
        return opened[name]

    yield visit
    for v in opened.values():
        v.page.close()


def _wait_for_mathjax(page) -> None:
    # MathJax is loaded (deferred) only on pages with math; wait for its first typeset pass.
    page.evaluate("""() => (window.MathJax && MathJax.startup && MathJax.startup.promise)
                           ? MathJax.startup.promise.then(() => true) : null""")


# --------------------------------------------------------------------------- checks

def _wait_for_count(page, selector, n, timeout=15_000) -> bool:
    """Wait until the page holds at least n elements matching selector; False on time-out."""
    try:
        page.wait_for_function(f"document.querySelectorAll('{selector}').length >= {n}", timeout=timeout)
        return True
    except sync_api.TimeoutError:
        return False


@pytest.mark.parametrize("name", PAGES)
def test_page_renders_offline(visits, name):
    v = visits(name)
    page = v.page
    problems: list[str] = []

    # Rendered, with a title, without docutils error boxes.
    h1 = page.locator("main h1, article h1").first
    if not page.title().strip() or h1.count() == 0 or not h1.inner_text().strip():
        problems.append("no title / h1")
    if v.count(".system-message") or v.count("div.error"):
        problems.append("docutils error box on the page")

    # MathJax typeset every equation.
    n_math = v.count("span.math, div.math")
    n_mjx = v.count("mjx-container")
    if n_math and n_mjx < n_math:
        problems.append(f"MathJax typeset {n_mjx} of {n_math} math elements")
    if v.count("mjx-merror"):
        problems.append(f"{v.count('mjx-merror')} MathJax errors (mjx-merror)")

    # Figures: images loaded, plotly figures drawn, widgets rendered.
    broken = page.evaluate("""() => Array.from(document.querySelectorAll('main img'))
                                   .filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.src)""")
    problems += [f"image did not load: {src}" for src in broken]
    n_plotly = v.count(".plotly-graph-div")
    if n_plotly:
        if not _wait_for_count(page, ".plotly-graph-div .main-svg", n_plotly):
            problems.append(f"only {v.count('.plotly-graph-div .main-svg')} of {n_plotly} plotly figures drew")
    n_views = v.count('script[type="application/vnd.jupyter.widget-view+json"]')
    if n_views and not v.count('script[type="application/vnd.jupyter.widget-state+json"]'):
        problems.append(f"{n_views} widget views but no saved widget state (did the notebook run to the end?)")
    elif n_views:
        if not _wait_for_count(page, ".jupyter-widgets", n_views):
            problems.append(f"{n_views} saved widget views but only {v.count('.jupyter-widgets')} rendered")

    # No error outputs (myst-nb renders them as `.output.traceback`) and no script errors.
    if v.count(".cell_output .traceback, .cell_output .output.error"):
        problems.append("an output cell holds an error/traceback")
    outputs = " ".join(page.locator(".cell_output").all_inner_texts())
    if "Traceback (most recent call last)" in outputs:
        problems.append("'Traceback' text in an output cell")
    problems += [f"JavaScript error: {e}" for e in v.js_errors]

    # MyST that was not parsed shows up as its source text (e.g. a directive fence whose title
    # holds a backtick role, which CommonMark does not accept as a fence).
    prose = page.locator("article").inner_text()
    for raw in ("```{", ":::{", "{cite}`", "{prf:", "{exercise}", "{solution}"):
        if raw in prose:
            problems.append(f"unrendered MyST source {raw!r} in the page text")

    # Nothing needed from the network, nothing missing locally.
    problems += [f"blocked non-loopback request: {u}" for u in v.blocked]
    problems += [f"missing local file: {m}" for m in v.missing]

    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(SCREENSHOTS / f"{name.replace('/', '__')}.png"), full_page=True)
    assert not problems, f"{name}:\n  " + "\n  ".join(problems)


def move_first_plotly_slider(page) -> tuple[str, str]:
    """Drag the first plotly slider on the page to its far end, like a reader would.

    The grip goes to the last step, or to the first if it already sits on the last.

    Returns a signature of the figure's trace data (visibility and the first values of x, y)
    before and after, so the caller can assert that moving the slider changed the figure.
    """
    signature = """() => {
        const gd = Array.from(document.querySelectorAll('.plotly-graph-div'))
                        .find(g => g.layout && g.layout.sliders && g.layout.sliders.length);
        return JSON.stringify(gd.data.map(t => [t.visible,
            t.x ? Array.from(t.x).slice(0, 20) : null, t.y ? Array.from(t.y).slice(0, 20) : null]));
    }"""
    page.wait_for_function("""() => Array.from(document.querySelectorAll('.plotly-graph-div'))
        .some(g => g.layout && g.layout.sliders && g.layout.sliders.length && g.querySelector('.slider-rail-touch-rect'))""",
        timeout=15_000)
    before = page.evaluate(signature)
    figure = page.locator(".plotly-graph-div:has(.slider-rail-touch-rect)").first
    figure.scroll_into_view_if_needed()
    rail = figure.locator(".slider-rail-touch-rect").first.bounding_box()
    grip = figure.locator(".slider-grip-rect").first.bounding_box()
    at_last = figure.evaluate("gd => { const s = gd.layout.sliders[0]; "
                              "return (s.active || 0) >= s.steps.length - 1; }")
    target_x = rail["x"] + 2 if at_last else rail["x"] + rail["width"] - 2
    page.mouse.move(grip["x"] + grip["width"] / 2, grip["y"] + grip["height"] / 2)
    page.mouse.down()
    page.mouse.move(target_x, rail["y"] + rail["height"] / 2, steps=10)
    page.mouse.up()
    try:
        page.wait_for_function(f"() => ({signature})() !== {before!r}", timeout=5_000)
    except sync_api.TimeoutError:
        pass  # the caller's assertion reports it
    return before, page.evaluate(signature)


@pytest.mark.parametrize("name", SLIDER_PAGES or [pytest.param(None, marks=pytest.mark.skip(
    reason="no page of the book has a plotly slider yet"))])
def test_plotly_slider_changes_the_figure(visits, name):
    before, after = move_first_plotly_slider(visits(name).page)
    assert after != before, f"{name}: moving the first plotly slider did not change the trace data"


# --------------------------------------------------------------------------- readability

# MyST source text that means a role or a directive was not parsed. Code blocks and inline
# code are left out of the text searched (a page may *show* MyST syntax in code).
RAW_MYST = ("{glue:", "{glue}`", "{cite}`", "{cite:", "{term}`", "{ref}`", "{numref}`", "{eq}`",
            "{math}`", "```{", ":::{", "{margin}", "{exercise}", "{solution}", "{prf:", "{figure}")

_PROSE_TEXT = """() => {
    const root = document.querySelector('article') || document.querySelector('main');
    if (!root) return '';
    const copy = root.cloneNode(true);
    copy.querySelectorAll('pre, code, .highlight, script, style, .cell_input').forEach(e => e.remove());
    return copy.textContent;
}"""

# Every display equation and every inline formula must fit its block: MathJax's rendered
# formula (mjx-math) may not reach past the left or right edge of the nearest block ancestor
# of the math element, and a display element may not have content scrolled out of sight.
_MATH_OVERFLOW = """() => {
    const block = el => {
        let b = el.parentElement;
        while (b && getComputedStyle(b).display.startsWith('inline')) b = b.parentElement;
        return b;
    };
    const bad = [];
    document.querySelectorAll('main .math, main mjx-container[display="true"]').forEach(el => {
        const formula = el.querySelector('mjx-math') || el;
        const r = formula.getBoundingClientRect();
        if (r.width === 0) return;                         // not rendered (hidden dropdown etc.)
        // inline math (the theme makes span.math inline-flex) is measured against its paragraph;
        // a display element also by its own scroll width (its formula scrolled out of sight)
        const inline = getComputedStyle(el).display.startsWith('inline');
        const box = inline ? block(el) : el;
        const c = box ? box.getBoundingClientRect() : null;
        const scrolled = !inline && el.clientWidth > 0 && el.scrollWidth > el.clientWidth + 2;
        if (scrolled || (c && (r.right > c.right + 1 || r.left < c.left - 1))) {
            bad.push(`${Math.round(r.width)} px formula in a ${c ? Math.round(c.width) : '?'} px block: `
                     + (el.textContent || '').trim().slice(0, 60));
        }
    });
    return [...new Set(bad)];
}"""

# A printed output, a table or a code line wider than the column is clipped (or hidden behind a
# scroll bar): the output area and every <pre> inside it must fit. Interactive figures (plotly,
# widgets) size themselves and are left out.
_OUTPUT_OVERFLOW = """() => {
    const bad = [];
    document.querySelectorAll('main .cell_output').forEach(out => {
        if (out.querySelector('.plotly-graph-div, .jupyter-widgets, .widget-subarea')) return;
        [out, ...out.querySelectorAll('pre, .output, table')].forEach(el => {
            if (el.clientWidth > 0 && el.scrollWidth > el.clientWidth + 1) {
                bad.push(`${el.scrollWidth} px of content in ${el.clientWidth} px: `
                         + (el.textContent || '').trim().split('\\n')[0].slice(0, 60));
            }
        });
    });
    return [...new Set(bad)];
}"""

# Every figure present: each image of the content loaded with a real size (a broken or
# missing PNG has naturalWidth 0), lazy images included (scrolled into view first).
_IMAGES = """async () => {
    const imgs = Array.from(document.querySelectorAll('main img'));
    for (const i of imgs) {
        i.loading = 'eager';
        if (!i.complete) await new Promise(ok => { i.onload = i.onerror = ok; setTimeout(ok, 5000); });
    }
    return imgs.filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.getAttribute('src'));
}"""


def readability_problems(page) -> list[str]:
    """What on one opened page a reader could not read: raw MyST, clipped math, clipped
    outputs, missing figures ([] if nothing)."""
    problems = []
    prose = page.evaluate(_PROSE_TEXT)
    problems += [f"unrendered MyST {raw!r} in the prose" for raw in RAW_MYST if raw in prose]
    problems += [f"math wider than its container: {m}" for m in page.evaluate(_MATH_OVERFLOW)]
    problems += [f"output wider than its area: {m}" for m in page.evaluate(_OUTPUT_OVERFLOW)]
    problems += [f"figure missing (image not loaded): {src}" for src in page.evaluate(_IMAGES)]
    return problems


@pytest.mark.parametrize("name", PAGES)
def test_page_is_readable(visits, name):
    """No raw MyST, no math or output wider than the column, every figure loaded."""
    problems = readability_problems(visits(name).page)
    assert not problems, f"{name}:\n  " + "\n  ".join(problems)
