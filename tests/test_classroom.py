"""The classroom server's configuration (classroom/jupyterhub_config.py), read as JupyterHub reads it.

The settings are checked without JupyterHub installed. ROBSAT_CLASSROOM=1 also starts a hub of
this configuration on a free port of 127.0.0.1 with a temporary CLASSROOM_RUN
(benchmarks/_hub.py; `make classroom` installs JupyterHub and the proxy) and, with Debian's
chromium and Playwright, drives it as students do:

* a sign-up waits for the lecturer's authorisation, and the lecturer reaches JupyterLab;
* a wrong password is refused: the login page shows the error and no login cookie is set;
* a closed tab frees its kernel: closed for real, the page's own shutdown call (Voilà's
  ``beforeunload``) ends it; vanished without that (a laptop lid shut), the kernel culler
  ends it (short culling settings, through the CLASSROOM_* variables).

Every process the hub started is ended by its process id at the end (nothing by name).
"""
import os
import shutil
import sys
import time
import types
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
CONFIG = REPO / "classroom" / "jupyterhub_config.py"


def _load(env=None, monkeypatch=None):
    from traitlets.config import Config
    cfg = Config()
    fake = types.ModuleType("nativeauthenticator")
    fake.__file__ = str(REPO / "nativeauthenticator" / "__init__.py")
    monkeypatch.setitem(sys.modules, "nativeauthenticator", sys.modules.get("nativeauthenticator", fake))
    for k, v in (env or {}).items():
        monkeypatch.setenv(k, v)
    exec(compile(CONFIG.read_text(), str(CONFIG), "exec"), {"get_config": lambda: cfg, "__file__": str(CONFIG)})
    return cfg


def test_the_hub_listens_on_loopback_with_a_real_authenticator_by_default(monkeypatch):
    c = _load(monkeypatch=monkeypatch)
    assert c.JupyterHub.ip == "127.0.0.1" and c.JupyterHub.hub_ip == "127.0.0.1"
    assert c.JupyterHub.authenticator_class == "nativeauthenticator.NativeAuthenticator"
    assert c.NativeAuthenticator.open_signup is False            # an admin authorises every account
    assert c.NativeAuthenticator.minimum_password_length >= 8
    assert "lecturer" in c.Authenticator.admin_users


def test_servers_are_limited_culled_and_open_on_the_lab(monkeypatch):
    c = _load(monkeypatch=monkeypatch)
    assert c.JupyterHub.active_server_limit == 30
    assert c.JupyterHub.concurrent_spawn_limit == 30      # a class that logs in at once is not turned away
    assert c.Spawner.start_timeout >= 120
    culler = [s for s in c.JupyterHub.services if s["name"] == "idle-culler"]
    assert culler and "--timeout=1800" in culler[0]["command"] and "--cull-every=60" in culler[0]["command"]
    role = [r for r in c.JupyterHub.load_roles if "idle-culler" in r["services"]][0]
    assert set(role["scopes"]) == {"list:users", "read:users:activity", "read:servers", "delete:servers"}
    # kernels no tab is connected to are shut down; a kernel with its tab open is left alone
    assert "--MappingKernelManager.cull_idle_timeout=300" in c.Spawner.args
    assert "--MappingKernelManager.cull_connected=False" in c.Spawner.args
    assert c.Spawner.default_url == "/voila/render/lab.ipynb"
    assert Path(c.Spawner.cmd[0]).name == "jupyterhub-singleuser"
    assert Path(c.Spawner.cmd[0]).parent == Path(sys.executable).parent    # the hub's own environment
    env = c.Spawner.environment
    assert env["ROBSAT_CACHE"] == os.environ.get("ROBSAT_CACHE", str(REPO / ".cache" / "experiments"))
    assert env["ROBSAT_ATLAS"] == os.environ.get("ROBSAT_ATLAS", str(REPO / ".cache" / "atlas"))   # make atlas's
    # Voilà's page: the template with nothing from a CDN, found first on the Jupyter data path
    assert "--VoilaConfiguration.template=robsat" in c.Spawner.args
    assert "--ServerApp.tornado_settings=mathjax_url=null" in c.Spawner.args          # no MathJax from cdnjs
    template = Path(env["JUPYTER_PATH"].split(os.pathsep)[0]) / "voila" / "templates" / "robsat" / "index.html.j2"
    assert template.exists()


def test_the_lecturer_settings_come_from_the_environment(monkeypatch):
    c = _load({"CLASSROOM_IP": "10.0.0.5", "CLASSROOM_MAX_SERVERS": "12", "CLASSROOM_ADMINS": "ada,alan",
               "CLASSROOM_IDLE_KERNEL_S": "45", "CLASSROOM_CULL_EVERY_S": "7", "CLASSROOM_MAX_STARTING": "3",
               "CLASSROOM_OPEN_PAGE": "/lab/tree/lab_chapter.ipynb"}, monkeypatch)
    assert c.JupyterHub.ip == "10.0.0.5" and c.JupyterHub.hub_ip == "127.0.0.1"
    assert c.JupyterHub.active_server_limit == 12 and c.Authenticator.admin_users == {"ada", "alan"}
    assert c.JupyterHub.concurrent_spawn_limit == 12 and c.Spawner.start_timeout == 120 + 10 * 12 // 3
    assert {"--MappingKernelManager.cull_idle_timeout=45", "--MappingKernelManager.cull_interval=7"} <= set(
        c.Spawner.args)
    assert "--cull-every=7" in c.JupyterHub.services[0]["command"]
    # the servers report activity as often as the culler looks, so it never culls on stale news
    assert c.Spawner.environment["JUPYTERHUB_ACTIVITY_INTERVAL"] == "7"
    assert c.Spawner.default_url == "/lab/tree/lab_chapter.ipynb"


def test_each_student_gets_the_lab_app_and_the_chapter(monkeypatch, tmp_path):
    c = _load({"CLASSROOM_RUN": str(tmp_path)}, monkeypatch)
    spawner = types.SimpleNamespace(home_dir_template=c.SimpleLocalProcessSpawner.home_dir_template,
                                    user=types.SimpleNamespace(name="ada"), notebook_dir="")
    c.Spawner.pre_spawn_hook(spawner)
    home = tmp_path / "home" / "ada"
    assert spawner.notebook_dir == str(home)
    assert (home / "lab.ipynb").read_bytes() == (REPO / "classroom" / "lab_app.ipynb").read_bytes()
    assert (home / "lab_chapter.ipynb").read_bytes() == (REPO / "book" / "lab.ipynb").read_bytes()
    (home / "lab.ipynb").write_text("{}")               # a student's own edits survive the next start
    c.Spawner.pre_spawn_hook(spawner)
    assert (home / "lab.ipynb").read_text() == "{}"


# ------------------------------------------------------------------ live: a hub and a browser
LIVE = os.environ.get("ROBSAT_CLASSROOM") == "1"
live = pytest.mark.skipif(not LIVE, reason="set ROBSAT_CLASSROOM=1 after make classroom")
CHROMIUM = os.environ.get("ROBSAT_CHROMIUM") or shutil.which("chromium")
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE localhost, EXCLUDE 127.0.0.1"]
# the culling of the live hub: a kernel no tab is connected to goes after 20 s idle, checked every
# 5 s; servers stay (an hour), so that the tests' own servers are not stopped under them
CULL = {"CLASSROOM_IDLE_KERNEL_S": "20", "CLASSROOM_CULL_EVERY_S": "5", "CLASSROOM_IDLE_SERVER_S": "3600"}
LECTURER, STUDENT = ("lecturer", "Lecturer-pass-2026"), ("student1", "Student-pass-2026")
READY_JS = ("() => !!document.querySelector('.robsat-status') && !!document.querySelector('table.robsat-peaks')"
            " && [...document.querySelectorAll('.widget-slider')].some(e => /θₑ|θ_e/.test(e.textContent))")


def _harness():
    sys.path.insert(0, str(REPO / "benchmarks"))
    try:
        import _hub
    finally:
        sys.path.remove(str(REPO / "benchmarks"))
    return _hub


@pytest.fixture(scope="module")
def hub(tmp_path_factory):
    pytest.importorskip("requests")
    pytest.importorskip("psutil")
    _hub = _harness()
    if _hub.missing():
        pytest.skip(_hub.missing())
    h = _hub.LocalHub(tmp_path_factory.mktemp("classroom-run"),
                      env={**CULL, "CLASSROOM_ADMINS": "lecturer", "CLASSROOM_OPEN_SIGNUP": "0"})
    h.start()
    try:
        h.signup(*LECTURER)
        yield h
    finally:
        h.stop()


@pytest.fixture(scope="module")
def browser():
    if not CHROMIUM:
        pytest.skip("chromium is not installed: `apt-get install -y chromium`")
    sync_api = pytest.importorskip("playwright.sync_api")
    pw = sync_api.sync_playwright().start()
    try:
        b = pw.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)
        yield b
        b.close()
    finally:
        pw.stop()


def _authorised_student(hub, name, password):
    hub.signup(name, password)
    hub.authorize(hub.login(*LECTURER), name)


def _log_in(page, hub, name, password):
    page.goto(f"{hub.base}/hub/login")
    page.fill("#username_input", name)
    page.fill("#password_input", password)
    page.click("#login_submit")


@live
def test_a_student_signs_up_waits_for_authorisation_and_the_lecturer_gets_the_lab(hub):
    hub.signup(*STUDENT)
    student = hub.login(*STUDENT)
    assert student.get(f"{hub.base}/hub/home").url.startswith(f"{hub.base}/hub/login")   # not yet authorised
    lecturer = hub.login(*LECTURER)
    lecturer.get(f"{hub.base}/hub/spawn", timeout=120)
    for _ in range(120):
        r = lecturer.get(f"{hub.base}/user/lecturer/lab/tree/lab.ipynb", timeout=60)
        if r.status_code == 200 and "JupyterLab" in r.text:
            break
        time.sleep(1)
    assert r.status_code == 200 and "JupyterLab" in r.text      # JupyterLab stays at hand
    hub.authorize(lecturer, STUDENT[0])
    assert hub.login(*STUDENT).get(f"{hub.base}/hub/home", timeout=60).url == f"{hub.base}/hub/home"


@live
def test_the_hub_refuses_a_wrong_password(hub, browser):
    _authorised_student(hub, "student2", "Student2-pass-2026")
    ctx = browser.new_context()
    try:
        page = ctx.new_page()
        _log_in(page, hub, "student2", "not-the-password-2026")
        error = page.locator(".login_error")
        error.wait_for(timeout=30_000)
        assert "Invalid username or password" in error.inner_text()
        assert "/hub/login" in page.url
        names = {c["name"] for c in ctx.cookies()}
        assert not names & {"jupyterhub-hub-login", "jupyterhub-session-id"}, names
        page.goto(f"{hub.base}/hub/home")
        assert "/hub/login" in page.url                           # no way past the login page
        # the same form with the right password does log in (so the checks above can fail)
        _log_in(page, hub, "student2", "Student2-pass-2026")
        page.wait_for_url(lambda url: "/hub/login" not in url, timeout=60_000)
        assert "jupyterhub-hub-login" in {c["name"] for c in ctx.cookies()}
    finally:
        ctx.close()


def _open_lab(browser, hub, name, password):
    """A browser context logged in as ``name`` on the lab (Voilà in the student's server);
    (context, page, the one kernel's id)."""
    ctx = browser.new_context(viewport={"width": 1280, "height": 1000})
    page = ctx.new_page()
    _log_in(page, hub, name, password)
    page.wait_for_function(READY_JS, timeout=600_000, polling=200)   # the server starts, Voilà runs the lab
    assert f"/user/{name}/voila/render/lab.ipynb" in page.url
    kernels = hub.kernels(name)
    assert kernels is not None and len(kernels) == 1, kernels
    return ctx, page, kernels[0]["id"]


def _no_kernel_within(hub, name, seconds) -> bool:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if hub.kernels(name) == []:
            return True
        time.sleep(2)
    return False


@live
def test_closing_a_tab_frees_its_kernel(hub, browser):
    _hub = _harness()
    user, password = "student3", "Student3-pass-2026"
    _authorised_student(hub, user, password)
    bound = int(CULL["CLASSROOM_IDLE_KERNEL_S"]) + 3 * int(CULL["CLASSROOM_CULL_EVERY_S"]) + 60
    # a real close: the page's beforeunload asks the server to shut its kernel down
    ctx, page, kernel = _open_lab(browser, hub, user, password)
    page.close(run_before_unload=True)
    time.sleep(3)
    ctx.close()
    assert _no_kernel_within(hub, user, bound), hub.kernels(user)
    assert f"POST /user/{user}/voila/api/shutdown/{kernel}" in hub.log_path.read_text()
    # the tab vanishes without its beforeunload (a laptop lid shut): the kernel culler frees it
    ctx, page, kernel = _open_lab(browser, hub, user, password)
    ctx.close()
    assert _no_kernel_within(hub, user, bound), hub.kernels(user)
    log = hub.log_path.read_text()
    assert f"kernel 'python3' ({kernel}) with 0 connections due to" in log
    assert f"/voila/api/shutdown/{kernel}" not in log
    assert not _hub.kernel_processes(hub.processes(user))           # its process is gone too
    assert user in hub.running_servers()                            # the student's server stays
    assert not _hub.tracebacks(log), _hub.tracebacks(log)[:1]
