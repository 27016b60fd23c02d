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
3. Any page that would still load a script or a stylesheet from another host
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
    app.connect("html-page-context", _check_offline, priority=999)  # after every other handler
    return {"parallel_read_safe": True, "parallel_write_safe": True}
