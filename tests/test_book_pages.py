"""The built-book scanner of ``tests/test_browser.py`` catches a failed notebook's page.

``test_browser.test_no_page_shows_a_failure`` runs the scanner on a real build (``make
browser``); here it runs in the ordinary suite, in milliseconds, on synthetic pages shaped like
myst-nb's output: one clean page and one for each way a failure shows.
"""

from __future__ import annotations

import pytest

from test_browser import book_failures, page_failures


def page(body: str) -> str:
    return f"""<!DOCTYPE html><html><head><title>Ch. 1</title></head><body>
<main><article class="bd-article"><h1>Ch. 1</h1>{body}</article></main></body></html>"""


# A code cell and its output, as myst-nb renders them (pygments spans in the source).
CELL = """<div class="cell docutils container"><div class="cell_input docutils container">
<div class="highlight-ipython3 notranslate"><div class="highlight"><pre><span></span>
<span class="k">if</span> <span class="n">x</span> <span class="o">&lt;</span> <span class="mi">0</span><span class="p">:</span>
    <span class="k">raise</span> <span class="ne">ValueError</span><span class="p">(</span><span class="s2">"an error"</span><span class="p">)</span>
</pre></div></div></div>
<div class="cell_output docutils container"><div class="output text_plain highlight-myst-ansi notranslate">
<div class="highlight"><pre><span></span>δ_max = 0.42 (no error, no traceback)</pre></div></div></div></div>"""

# myst-nb's error output: the phrase is split over pygments spans.
ERROR_OUTPUT = """<div class="cell_output docutils container">
<div class="output traceback highlight-ipythontb notranslate"><div class="highlight"><pre><span></span>
<span class="gt">---------------------------------------------------------------------------</span>
<span class="ne">ValueError</span><span class="w">                                </span>Traceback<span class="w"> </span>(most recent call last)
<span class="n">Cell</span> <span class="n">In</span><span class="p">[</span><span class="mi">3</span><span class="p">],</span> <span class="n">line</span> <span class="mi">1</span>
<span class="ne">ValueError</span>: an error
</pre></div></div></div>"""

# A SyntaxError's output has no "Traceback (most recent call last)" line: only its class tells.
SYNTAX_ERROR_OUTPUT = """<div class="cell_output docutils container">
<div class="output traceback highlight-ipythontb notranslate"><div class="highlight"><pre>
  Cell In[1], line 1
    x =
       ^
SyntaxError: invalid syntax</pre></div></div></div>"""

BROKEN = {
    "myst-nb error output": ERROR_OUTPUT,
    "SyntaxError output": SYNTAX_ERROR_OUTPUT,
    "traceback printed to a stream": """<div class="cell_output docutils container">
        <div class="output stream highlight-myst-ansi notranslate"><pre>Traceback (most recent call last):
          File "x.py", line 1, in &lt;module&gt;
        KeyError: 'theta'</pre></div></div>""",
    "nbconvert-style error div": '<div class="output error"><pre>ZeroDivisionError</pre></div>',
    "error in an Output widget's saved state": """<script type="application/vnd.jupyter.widget-state+json">
        {"state": {"abc": {"model_name": "OutputModel", "state": {"outputs": [
        {"output_type": "error", "ename": "LinAlgError", "evalue": "singular", "traceback": []}]}}}}</script>""",
    "link to a failed notebook's report": '<p>See <a href="../reports/book/example.err.log">the log</a>.</p>',
    "docutils error box": '<div class="system-message"><p class="system-message-title">System Message: ERROR/3</p></div>',
}


def test_a_clean_page_passes():
    clean = page("<p>An error bound and a traceback-free proof.</p>" + CELL
                 + '<div class="admonition error"><p>An error admonition is prose.</p></div>')
    assert page_failures(clean) == []


@pytest.mark.parametrize("kind", BROKEN)
def test_each_sign_of_a_failure_is_caught(kind):
    found = page_failures(page(CELL + BROKEN[kind]))
    assert found, f"the scanner missed a {kind}"


def test_the_traceback_is_read_through_the_highlighting():
    found = page_failures(page(ERROR_OUTPUT))
    assert any("Python traceback" in f for f in found) and any("output traceback" in f for f in found)


def test_book_failures_names_the_broken_page_and_the_report(tmp_path):
    (tmp_path / "book").mkdir()
    (tmp_path / "index.html").write_text(page(CELL), encoding="utf-8")
    (tmp_path / "book" / "good.html").write_text(page(CELL), encoding="utf-8")
    (tmp_path / "book" / "example.html").write_text(page(CELL + ERROR_OUTPUT), encoding="utf-8")
    assert set(book_failures(tmp_path)) == {"book/example.html"}

    (tmp_path / "reports" / "book").mkdir(parents=True)
    (tmp_path / "reports" / "book" / "lab.err.log").write_text(
        "Traceback (most recent call last):\n  ...\nNameError: name 'slider' is not defined\n")
    failures = book_failures(tmp_path)
    assert set(failures) == {"book/example.html", "reports/book/lab.err.log"}
    assert "NameError" in failures["reports/book/lab.err.log"][0]
