"""Sphinx extension: keep the built book offline.

Loaded from ``_config.yml`` (``sphinx.local_extensions``).  It does three things:

1. Jupyter Book adds *every* ``.js`` and ``.css`` file under the top-level
   ``_static/`` to every page.  The vendored copies of MathJax, require.js,
   the widget manager and plotly.js live in ``_static/vendor/`` (copied there
   by ``scripts/vendor_js.sh``) and must only load where they are needed, so
   they are taken out of ``html_js_files``/``html_css_files`` again.
2. plotly.js is added to exactly the pages whose output holds a plotly figure
   (a ``plotly-graph-div``), before any other script, so that the figures'
   inline ``Plotly.newPlot`` calls find it.
3. On pages with saved widgets, two fixes for the vendored widget manager:
   its webpack bundle looks for its fonts beside the AMD module's URL, which
   require.js resolves relative to the *page*, so a ``require`` config maps it to
   ``_static/vendor/html-manager/``; and ipywidgets 8 typesets widget labels with
   the MathJax 2 call ``MathJax.Hub.Queue``, which a small shim forwards to MathJax 3.
4. Inline scripts that two extensions' set-up added twice are written once
   (sphinx-thebe's ``const THEBE_JS_URL = ...`` would otherwise be declared
   twice on every page, a JavaScript SyntaxError).
5. Any page that would still load a script or a stylesheet from another host
   raises a warning (``offline.remote_asset``), which ``-W`` turns into a failed
   build.
"""

from __future__ import annotations

import re

from sphinx.application import Sphinx
from sphinx.config import Config
from sphinx.util import logging

logger = logging.getLogger(__name__)

VENDOR = "vendor/"
PLOTLY_JS = "vendor/plotly/plotly.min.js"
# A page loads a remote resource through a <script src>, a <link href> or a CSS @import.
_REMOTE_IN_BODY = re.compile(
    r"""<script[^>]*\ssrc=["'](?:https?:)?//|<link[^>]*\shref=["'](?:https?:)?//|@import\s+url\(["']?(?:https?:)?//""",
    re.IGNORECASE,
)


def _filename(entry) -> str:
    return entry[0] if isinstance(entry, (tuple, list)) else entry


def _drop_vendor_assets(app: Sphinx, config: Config) -> None:
    for name in ("html_js_files", "html_css_files"):
        kept = [e for e in config[name] if not _filename(e).startswith(VENDOR)]
        config[name] = kept


def _add_plotly(app: Sphinx, pagename: str, templatename: str, context: dict, doctree) -> None:
    if doctree is None or "plotly-graph-div" not in context.get("body", ""):
        return
    # Tell plotly.js not to reconfigure the page's MathJax, then load it before
    # require.js (priority 500): plotly.min.js is UMD and would otherwise register
    # itself as an anonymous AMD module instead of setting window.Plotly.
    app.add_js_file(None, body="window.PlotlyConfig = {MathJaxConfig: 'local'};", priority=150)
    app.add_js_file(PLOTLY_JS, priority=160)


EMBED_AMD = "vendor/html-manager/embed-amd.js"
_MATHJAX2_SHIM = """
document.addEventListener("DOMContentLoaded", function () {
  var mj = window.MathJax;  // MathJax 3 (deferred) has loaded by now, if the page has math
  if (!mj || !mj.startup || mj.Hub) return;
  mj.Hub = {Queue: function () {
    Array.prototype.forEach.call(arguments, function (job) {
      if (Array.isArray(job) && job[0] === "Typeset") {
        mj.startup.promise.then(function () { return mj.typesetPromise(job[2] ? [job[2]] : undefined); });
      }
    });
  }};
});"""


def _widget_support(app: Sphinx, pagename: str, templatename: str, context: dict, doctree) -> None:
    scripts = context.get("script_files", [])
    if not any(str(getattr(js, "filename", "") or "").endswith(EMBED_AMD) for js in scripts):
        return
    fonts = context["pathto"]("_static/vendor/html-manager", 1)
    # A global `require` defined before require.js loads is its configuration.
    config = f'var require = {{paths: {{"@jupyter-widgets/html-manager/dist": "{fonts}"}}}};'
    app.add_js_file(None, body=config + _MATHJAX2_SHIM, priority=150)


def _dedupe_scripts(app: Sphinx, pagename: str, templatename: str, context: dict, doctree) -> None:
    scripts = context.get("script_files")
    if not scripts:
        return
    seen, unique = set(), []
    for js in scripts:
        attrs = getattr(js, "attributes", {})
        key = (getattr(js, "filename", js) or None, tuple(sorted(attrs.items())))  # None and "" both mean inline
        if key not in seen:
            seen.add(key)
            unique.append(js)
    scripts[:] = unique  # in place: Sphinx restores its own list after the page


def _check_offline(app: Sphinx, pagename: str, templatename: str, context: dict, doctree) -> None:
    remote = [
        str(getattr(asset, "filename", asset))
        for key in ("script_files", "css_files")
        for asset in context.get(key, [])
        if "://" in str(getattr(asset, "filename", asset) or "")
    ]
    match = _REMOTE_IN_BODY.search(context.get("body", ""))
    if match:
        remote.append(context["body"][match.start() : match.end() + 60])
    for uri in remote:
        logger.warning(
            "page %s loads a remote resource: %s", pagename, uri,
            type="offline", subtype="remote_asset",
        )


def setup(app: Sphinx) -> dict:
    app.connect("config-inited", _drop_vendor_assets, priority=900)
    app.connect("html-page-context", _add_plotly)
    app.connect("html-page-context", _widget_support, priority=980)  # after myst-nb adds the widget JS
    app.connect("html-page-context", _dedupe_scripts, priority=990)
    app.connect("html-page-context", _check_offline, priority=999)  # after every other handler
    return {"parallel_read_safe": True, "parallel_write_safe": True}
