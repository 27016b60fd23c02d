"""The classroom server's configuration (classroom/jupyterhub_config.py), read as JupyterHub reads it.

The settings are checked without JupyterHub installed; ROBSAT_CLASSROOM=1 also starts a hub
(`make classroom` installs it) and drives a sign-up, a login and a student's server.
"""
import os
import re
import subprocess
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
    assert c.JupyterHub.active_server_limit == 30 and c.JupyterHub.concurrent_spawn_limit >= 1
    culler = [s for s in c.JupyterHub.services if s["name"] == "idle-culler"]
    assert culler and any(a.startswith("--timeout=") for a in culler[0]["command"])
    role = [r for r in c.JupyterHub.load_roles if "idle-culler" in r["services"]][0]
    assert set(role["scopes"]) == {"list:users", "read:users:activity", "read:servers", "delete:servers"}
    assert any("cull_idle_timeout" in a for a in c.Spawner.args)   # idle kernels inside a server too
    assert c.Spawner.default_url.endswith("lab.ipynb")
    assert Path(c.Spawner.cmd[0]).name == "jupyterhub-singleuser"


def test_the_lecturer_settings_come_from_the_environment(monkeypatch):
    c = _load({"CLASSROOM_IP": "10.0.0.5", "CLASSROOM_MAX_SERVERS": "12", "CLASSROOM_ADMINS": "ada,alan"},
              monkeypatch)
    assert c.JupyterHub.ip == "10.0.0.5" and c.JupyterHub.hub_ip == "127.0.0.1"
    assert c.JupyterHub.active_server_limit == 12 and c.Authenticator.admin_users == {"ada", "alan"}


@pytest.mark.skipif(os.environ.get("ROBSAT_CLASSROOM") != "1", reason="set ROBSAT_CLASSROOM=1 after make classroom")
def test_a_student_signs_up_waits_for_authorisation_and_the_lecturer_gets_the_lab(tmp_path):
    requests = pytest.importorskip("requests")
    port = "18123"
    env = {**os.environ, "CLASSROOM_PORT": port, "CLASSROOM_RUN": str(tmp_path)}
    hub = subprocess.Popen([str(REPO / ".venv" / "bin" / "jupyterhub"), "-f", str(CONFIG)], cwd=tmp_path, env=env,
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    base = f"http://127.0.0.1:{port}"
    try:
        for _ in range(60):
            try:
                requests.get(f"{base}/hub/login", timeout=2)
                break
            except requests.ConnectionError:
                time.sleep(1)

        def session(user, password):
            s = requests.Session()
            for page, data in (("signup", {"signup_password": password, "signup_password_confirmation": password}),
                               ("login", {"password": password})):
                token = re.search(r'name="_xsrf" value="([^"]+)"', s.get(f"{base}/hub/{page}").text).group(1)
                s.post(f"{base}/hub/{page}", data={"username": user, "_xsrf": token, **data})
            return s

        student = session("student1", "Student-pass-2026")
        assert student.get(f"{base}/hub/home").url.startswith(f"{base}/hub/login")   # not yet authorised
        lecturer = session("lecturer", "Lecturer-pass-2026")
        for _ in range(120):
            r = lecturer.get(f"{base}/user/lecturer/lab/tree/lab.ipynb")
            if r.status_code == 200 and "JupyterLab" in r.text:
                break
            time.sleep(1)
        assert r.status_code == 200 and "JupyterLab" in r.text
    finally:
        hub.terminate()
        hub.wait(30)
        subprocess.run(["pkill", "-f", "jupyterhub-singleuser"], check=False)
