# Voilà's configuration for the lab page (`make voila`). Voilà reads voila.py from the directory
# it is started in, so `make voila` starts it here, on lab_app.ipynb (the lab alone), and
# tests/test_browser_lab.py does the same: the page a test checks is the page `make voila` serves.
import os
from pathlib import Path

# Voilà has no authentication: the page stays on loopback (reach it from elsewhere through an
# SSH tunnel, or use `make classroom`, which has logins).
c.Voila.ip = "127.0.0.1"
c.Voila.open_browser = False

# Two kernels kept pre-heated: a page opens on a kernel that has already built the lab.
c.VoilaConfiguration.preheat_kernel = True
c.VoilaConfiguration.default_pool_size = 2

# A closed tab's kernel is shut down after 10 min without activity (checked every minute).
c.MappingKernelManager.cull_idle_timeout = 600
c.MappingKernelManager.cull_interval = 60

# The page's template: Voilà's "lab" with no asset from a CDN (share/jupyter/voila/templates/
# robsat/index.html.j2 says how). Voilà looks templates up on the Jupyter data path, so this
# directory's share/jupyter goes first on it (the kernels inherit the variable; it holds nothing
# else).
_share = str(Path(__file__).resolve().parent / "share" / "jupyter")
os.environ["JUPYTER_PATH"] = os.pathsep.join([_share, *filter(None, [os.environ.get("JUPYTER_PATH")])])
c.VoilaConfiguration.template = "robsat"
