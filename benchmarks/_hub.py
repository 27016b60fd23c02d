"""A throw-away JupyterHub of the classroom configuration on 127.0.0.1, for the load test and the live tests.

:class:`LocalHub` starts ``jupyterhub -f classroom/jupyterhub_config.py`` through a small wrapper
config (``load_subconfig``) that adds one API token for the harness, on a free port of
127.0.0.1 and with a temporary ``CLASSROOM_RUN`` (database, cookie secret, homes, logs): it
never touches ``classroom/run``. Every process the hub starts (the proxy, the idle culler, the
students' servers and their kernels) is recorded by process id while it lives, and
:meth:`LocalHub.stop` ends the hub and then exactly those processes that are still alive
(same id *and* same start time), nothing found by name. The hub, the proxy, the culler and
the single-user servers all write to one log file, ``hub.log`` in the run directory.

Needs the classroom packages (``make classroom`` installs them) and ``requests``/``psutil``.
"""
from __future__ import annotations

import os
import re
import secrets
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import psutil
import requests

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "classroom" / "jupyterhub_config.py"
JUPYTERHUB = Path(sys.executable).parent / "jupyterhub"
PROXY = ROOT / "classroom" / "node_modules" / ".bin" / "configurable-http-proxy"
#: what the harness's token may do: list users and servers, reach the servers' APIs, stop servers
HARNESS_SCOPES = ["list:users", "read:users", "read:servers", "access:servers", "delete:servers"]


def missing() -> str:
    """Why a hub cannot be started here ('' when it can)."""
    if not JUPYTERHUB.exists():
        return f"JupyterHub is not installed at {JUPYTERHUB}: run `make classroom` once (or its pip line)"
    if not PROXY.exists():
        return f"configurable-http-proxy is missing at {PROXY}: `cd classroom && npm ci`"
    return ""


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _xsrf(text: str) -> str:
    m = re.search(r'name="_xsrf" value="([^"]+)"', text)
    if not m:
        raise RuntimeError("no _xsrf field in the hub's form")
    return m.group(1)


class LocalHub:
    """The classroom hub on ``127.0.0.1:port`` with its state in ``run`` (a directory that exists).

    ``env`` adds or overrides environment variables (``CLASSROOM_*`` settings). Use as a context
    manager, or call :meth:`start` and :meth:`stop` (always stop: it ends every process).
    """

    def __init__(self, run, env=None, port=None):
        self.run = Path(run)
        self.port = port or free_port()
        self.base = f"http://127.0.0.1:{self.port}"
        self.token = secrets.token_hex(24)
        self.log_path = self.run / "hub.log"
        self.env = {**os.environ, **(env or {}), "CLASSROOM_PORT": str(self.port), "CLASSROOM_IP": "127.0.0.1",
                    "CLASSROOM_RUN": str(self.run)}
        self.proc = None
        self.seen = {}                  # pid -> (create_time, name): every process the hub started
        self._stop_watch = threading.Event()
        self._watch = None

    # ..................................................................... lifecycle
    def start(self, timeout=90):
        wrapper = self.run / "load_test_config.py"
        wrapper.write_text(
            "c = get_config()  # noqa: F821\n"
            f"load_subconfig({str(CONFIG)!r})  # noqa: F821\n"
            "c.JupyterHub.services = list(c.JupyterHub.services) + "
            f"[{{'name': 'load-harness', 'api_token': {self.token!r}}}]\n"
            "c.JupyterHub.load_roles = list(c.JupyterHub.load_roles) + "
            f"[{{'name': 'load-harness', 'scopes': {HARNESS_SCOPES!r}, 'services': ['load-harness']}}]\n"
            f"c.ConfigurableHTTPProxy.api_url = 'http://127.0.0.1:{free_port()}'\n"
            f"c.JupyterHub.hub_port = {free_port()}\n")
        self._log = open(self.log_path, "ab")
        self.proc = subprocess.Popen([str(JUPYTERHUB), "-f", str(wrapper)], cwd=self.run, env=self.env,
                                     stdout=self._log, stderr=subprocess.STDOUT, start_new_session=True)
        self._watch = threading.Thread(target=self._record_children, daemon=True)
        self._watch.start()
        deadline = time.monotonic() + timeout
        while True:
            if self.proc.poll() is not None:
                raise RuntimeError(f"jupyterhub exited with {self.proc.returncode}:\n{self.log_tail()}")
            try:
                if requests.get(f"{self.base}/hub/login", timeout=3).status_code == 200:
                    return self
            except requests.RequestException:
                pass
            if time.monotonic() > deadline:
                raise RuntimeError(f"the hub did not answer on {self.base} within {timeout} s:\n{self.log_tail()}")
            time.sleep(0.5)

    def _record_children(self):
        hub = psutil.Process(self.proc.pid)
        self.seen[hub.pid] = (hub.create_time(), "jupyterhub")
        while not self._stop_watch.is_set():
            self.snapshot()
            self._stop_watch.wait(1.0)

    def snapshot(self):
        """Record the hub's descendants now (also called by the harness at moments that matter)."""
        try:
            kids = psutil.Process(self.proc.pid).children(recursive=True)
        except psutil.Error:
            kids = []
        # the students' servers run in sessions of their own but stay the hub's children; a
        # server's kernels are its children (recorded while the server lives)
        for p in kids:
            try:
                self.seen.setdefault(p.pid, (p.create_time(), p.name()))
            except psutil.Error:
                pass

    def alive(self):
        """The recorded processes that still run (same pid and start time)."""
        out = []
        for pid, (created, _name) in list(self.seen.items()):
            try:
                p = psutil.Process(pid)
                if abs(p.create_time() - created) < 1e-3 and p.status() != psutil.STATUS_ZOMBIE:
                    out.append(p)
            except psutil.Error:
                pass
        return out

    def stop(self, timeout=30) -> list:
        """End the hub (it stops its servers and the proxy), then any recorded process left;
        returns the names of the processes that had to be killed after the hub's own shutdown."""
        if self.proc is None:
            return []
        self.snapshot()
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(10)
        self._stop_watch.set()
        if self._watch is not None:
            self._watch.join(5)
        left = [p for p in self.alive() if p.pid != self.proc.pid]
        names = []
        for p in left:
            try:
                names.append(f"{p.name()}[{p.pid}]")
                p.terminate()
            except psutil.Error:
                pass
        _gone, still = psutil.wait_procs(left, timeout=10)
        for p in still:
            try:
                p.kill()
            except psutil.Error:
                pass
        self._log.close()
        return names

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()

    def log_tail(self, n=4000) -> str:
        try:
            return self.log_path.read_text(errors="replace")[-n:]
        except OSError:
            return ""

    # ..................................................................... accounts
    def signup(self, user: str, password: str) -> requests.Response:
        """NativeAuthenticator's sign-up form, as a student fills it."""
        s = requests.Session()
        r = s.get(f"{self.base}/hub/signup", timeout=30)
        return s.post(f"{self.base}/hub/signup", timeout=30,
                      data={"username": user, "signup_password": password,
                            "signup_password_confirmation": password, "_xsrf": _xsrf(r.text)})

    def login(self, user: str, password: str) -> requests.Session:
        """A session logged in through the hub's login form (its cookies are the hub's)."""
        s = requests.Session()
        r = s.get(f"{self.base}/hub/login", timeout=30)
        s.post(f"{self.base}/hub/login", data={"username": user, "password": password, "_xsrf": _xsrf(r.text)},
               timeout=60, allow_redirects=False)
        return s

    def authorize(self, admin: requests.Session, user: str):
        """The lecturer's click on /hub/authorize: NativeAuthenticator toggles ``user``'s authorisation."""
        r = admin.get(f"{self.base}/hub/authorize/{user}", timeout=30)
        r.raise_for_status()

    # ..................................................................... what runs
    def api(self, path: str, **kw):
        """GET the hub's REST API (``/hub/api/...``) with the harness's token; the decoded JSON."""
        r = requests.get(f"{self.base}/hub/api/{path}", headers={"Authorization": f"token {self.token}"},
                         timeout=30, **kw)
        r.raise_for_status()
        return r.json()

    def running_servers(self) -> dict:
        """{user: server model} of every server that runs or is starting."""
        return {u["name"]: u["servers"][""] for u in self.api("users") if u.get("servers", {}).get("")}

    def kernels(self, user: str):
        """The kernels that ``user``'s server lists (``/api/kernels``); None when it does not run.

        Asked of the server's own port, not through the proxy: the proxy counts every request
        on a student's route as the student's activity, and the idle culler would never stop a
        server that the harness keeps asking; ``no_track_activity`` keeps the server's own
        count out of it too."""
        port = self.server_port(user)
        if port is None:
            return None
        try:
            r = requests.get(f"http://127.0.0.1:{port}/user/{user}/api/kernels", params={"no_track_activity": "1"},
                             headers={"Authorization": f"token {self.token}"}, timeout=15, allow_redirects=False)
        except requests.RequestException:
            return None
        return r.json() if r.status_code == 200 else None

    def server_port(self, user: str):
        """The port ``user``'s single-user server listens on (None if it does not run)."""
        for p in self.processes(user):
            try:
                if not any("jupyterhub-singleuser" in a for a in p.cmdline()):
                    continue
                ports = [c.laddr.port for c in p.net_connections(kind="tcp") if c.status == psutil.CONN_LISTEN]
            except psutil.Error:
                continue
            if ports:
                return ports[0]
        return None

    def processes(self, user: str) -> list:
        """The recorded live processes of ``user``'s server: the single-user server and its kernels."""
        self.snapshot()
        out = []
        for p in self.alive():
            try:
                if p.environ().get("JUPYTERHUB_USER") == user:
                    out.append(p)
            except psutil.Error:
                pass
        return out


def kernel_processes(procs) -> list:
    """The ipykernel processes among ``procs``."""
    out = []
    for p in procs:
        try:
            if any("ipykernel" in a for a in p.cmdline()):
                out.append(p)
        except psutil.Error:
            pass
    return out


def cpu_seconds(procs) -> float:
    """User + system CPU seconds of ``procs`` (children they have reaped included)."""
    total = 0.0
    for p in procs:
        try:
            t = p.cpu_times()
            total += t.user + t.system + t.children_user + t.children_system
        except psutil.Error:
            pass
    return total


def memory_mb(procs) -> tuple:
    """(RSS, PSS) of ``procs`` in MB (PSS shares each shared page among the processes mapping it)."""
    rss = pss = 0
    for p in procs:
        try:
            m = p.memory_full_info()
            rss, pss = rss + m.rss, pss + getattr(m, "pss", m.rss)
        except psutil.Error:
            pass
    return rss / 2**20, pss / 2**20


def mem_available_mb() -> float:
    """MemAvailable of /proc/meminfo, MB."""
    with open("/proc/meminfo") as f:
        for line in f:
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) / 1024
    return float("nan")


_STAMP = r"\[\w (\d{4}-\d\d-\d\d \d\d:\d\d:\d\d\.\d+) "


def stages(text: str, users) -> dict:
    """Each user's way to the lab as the hub's log tells it (first page load only), seconds:
    ``login`` (the hub's answer to the login form), ``start`` (the server's start as the hub timed
    it), ``render`` (Voilà running the notebook and sending the page), ``connect`` (from the page
    sent to the page's websocket to its kernel: the browser loading the page's scripts), and
    ``served`` (from the login form's arrival to the lab's page sent: the hub's side of the wait,
    what a class would see on laptops of its own, before their browsers' share)."""
    from datetime import datetime
    fmt = "%Y-%m-%d %H:%M:%S.%f"
    out = {}
    for u in users:
        row = {}
        m = re.search(rf"{_STAMP}JupyterHub log:\d+\] 302 POST /hub/login\S* -> \S+ \({u}@[^)]*\) ([0-9.]+)ms",
                      text)
        t_login = None
        if m:
            row["login"] = float(m.group(2)) / 1e3
            t_login = datetime.strptime(m.group(1), fmt).timestamp() - row["login"]
        m = re.search(rf"User {u} took ([0-9.]+) seconds to start", text)
        if m:
            row["start"] = float(m.group(1))
        m = re.search(rf"{_STAMP}ServerApp\] 200 GET /user/{u}/voila/render/\S+ \({u}@[^)]*\) ([0-9.]+)ms", text)
        if m:
            row["render"] = float(m.group(2)) / 1e3
            if t_login is not None:
                row["served"] = datetime.strptime(m.group(1), fmt).timestamp() - t_login
            w = re.search(rf"{_STAMP}ServerApp\] 101 GET /user/{u}/api/kernels/", text[m.end():])
            if w:
                row["connect"] = (datetime.strptime(w.group(1), fmt) - datetime.strptime(m.group(1), fmt)
                                  ).total_seconds()
        out[u] = row
    return out


def tracebacks(text: str) -> list:
    """Each 'Traceback' block of a log: (log line before it, the block's first 12 lines)."""
    lines = text.splitlines()
    out = []
    for i, line in enumerate(lines):
        if "Traceback" in line:
            before = next((lines[j] for j in range(i - 1, -1, -1) if lines[j].startswith("[")), "")
            out.append((before, "\n".join(lines[i:i + 12])))
    return out
