"""The lab's Voilà app (`make voila`): its configuration, its template and its notebook, without a browser.

``tests/test_browser_lab.py`` serves the page and records its requests; these checks say why it
can pass: classroom/voila.py selects the template, Voilà finds it, the template rewrites the very
CDN link that the installed Voilà writes, and the notebook holds nothing but the lab.
"""
from __future__ import annotations

import json
import os
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CLASSROOM = ROOT / "classroom"
TEMPLATE = CLASSROOM / "share" / "jupyter" / "voila" / "templates" / "robsat"

traitlets_loader = pytest.importorskip("traitlets.config.loader")


@pytest.fixture
def config(monkeypatch):
    monkeypatch.setenv("JUPYTER_PATH", "/elsewhere")     # restored after the test
    loader = traitlets_loader.PyFileConfigLoader("voila.py", path=str(CLASSROOM))
    return loader.load_config()


def test_make_voila_serves_on_loopback_with_preheated_kernels_and_culling(config):
    assert config.Voila.ip == "127.0.0.1" and config.Voila.open_browser is False
    assert config.VoilaConfiguration.preheat_kernel is True and config.VoilaConfiguration.default_pool_size == 2
    assert config.MappingKernelManager.cull_idle_timeout == 600 and config.MappingKernelManager.cull_interval == 60
    assert config.VoilaConfiguration.template == "robsat"
    assert os.environ["JUPYTER_PATH"].split(os.pathsep) == [str(CLASSROOM / "share" / "jupyter"), "/elsewhere"]


def test_voila_finds_the_template_and_it_rewrites_the_cdn_link_voila_writes(config):
    paths = pytest.importorskip("voila.paths")
    found = paths.collect_template_paths(["voila", "nbconvert"], "robsat", prune=True)
    assert found[0] == str(TEMPLATE)                      # ours first, then Voilà's lab and base
    ours = (TEMPLATE / "index.html.j2").read_text()
    cdn = re.search(r"replace\('([^']+)'", ours).group(1)
    lab = next(Path(p) / "index.html.j2" for p in found[1:] if (Path(p) / "index.html.j2").exists()
               and "voila" in Path(p).parts)
    assert lab.read_text().count(cdn) == 2               # all.min.css and v4-shims.min.css, both rewritten
    assert "block html_head_js_mermaidjs" in ours          # nbconvert's mermaid loader (cdnjs) left out
    # the rewritten links point to /voila/static/vendor/fontawesome/css/, which Voilà serves from the
    # template's static/: where `make vendor` copies the npm package
    assert "voila/static/vendor/fontawesome/css/" in ours
    target = (TEMPLATE / "static" / "vendor" / "fontawesome").relative_to(ROOT)
    assert f"fa={target}" in (ROOT / "scripts" / "vendor_js.sh").read_text()


def test_the_slim_notebook_holds_only_the_lab():
    nb = json.loads((CLASSROOM / "lab_app.ipynb").read_text())
    code = [c for c in nb["cells"] if c["cell_type"] == "code"]
    text = "".join("".join(c["source"]) for c in nb["cells"])
    assert len(code) == 1 and "rlab.Lab(" in "".join(code[0]["source"])
    assert not re.search(r"\{(cite|term|glue|doc|ref|numref)[:}]", text), "a MyST role Voilà cannot render"
    assert all(not c.get("outputs") for c in code)
