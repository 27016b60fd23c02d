# JupyterHub for a class: every student gets their own Jupyter server with the book's lab.
# Started by `make classroom` (which installs JupyterHub, the authenticator, the idle culler and
# the proxy from the project's own files). Read by `jupyterhub -f classroom/jupyterhub_config.py`.
import os
import shutil
import sys
from pathlib import Path

# ---------------------------------------------------------------- what a lecturer changes
# The address the hub listens on. 127.0.0.1 reaches this machine only; for a room, put the
# machine's address on the classroom network here (or CLASSROOM_IP=...) and use HTTPS in front.
HUB_IP = os.environ.get("CLASSROOM_IP", "127.0.0.1")
HUB_PORT = int(os.environ.get("CLASSROOM_PORT", "8000"))
# The lecturer's account: sign up under this name first; it is an admin and authorised at once.
ADMINS = set(filter(None, os.environ.get("CLASSROOM_ADMINS", "lecturer").split(",")))
# Students sign up with a username and a password; an admin authorises each new account at
# /hub/authorize. Set CLASSROOM_OPEN_SIGNUP=1 only on a network that only the class can reach.
OPEN_SIGNUP = os.environ.get("CLASSROOM_OPEN_SIGNUP", "0") == "1"
# How many students' servers may run at once, and how many start at the same moment (the others
# wait their turn on the "server starting" page; nobody is turned away with "too many users").
# By default a class that logs in together starts together: measured with 10 students on 2
# cores, that served the tenth page sooner than starting 2 at a time (the starts wait on the hub
# as much as on the processors).
MAX_SERVERS = int(os.environ.get("CLASSROOM_MAX_SERVERS", "30"))
MAX_STARTING = int(os.environ.get("CLASSROOM_MAX_STARTING", str(MAX_SERVERS)))
# A student's server with no activity for this long (s) is stopped (its memory is freed). A kernel
# that no tab is connected to any more (a closed or reloaded tab: each page load starts a kernel)
# is shut down after this long idle; a kernel with its tab still open is left alone. Both culls
# run every CLASSROOM_CULL_EVERY_S seconds, so a leftover lives at most IDLE + CULL_EVERY.
IDLE_SERVER_S = int(os.environ.get("CLASSROOM_IDLE_SERVER_S", "1800"))
IDLE_KERNEL_S = int(os.environ.get("CLASSROOM_IDLE_KERNEL_S", "300"))
CULL_EVERY_S = int(os.environ.get("CLASSROOM_CULL_EVERY_S", "60"))
# What a student sees first: the lab alone (classroom/lab_app.ipynb, copied as lab.ipynb into
# each home) rendered by Voilà inside the student's own server: controls and plots, no code.
# JupyterLab stays one click away at /user/NAME/lab (the book's chapter is lab_chapter.ipynb).
# CLASSROOM_OPEN_PAGE=/lab/tree/lab_chapter.ipynb opens the chapter in JupyterLab instead.
OPEN_PAGE = os.environ.get("CLASSROOM_OPEN_PAGE", "/voila/render/lab.ipynb")
# ---------------------------------------------------------------------------------------

REPO = Path(__file__).resolve().parent.parent
# the hub's database, cookie secret and the students' home directories
RUN = Path(os.environ.get("CLASSROOM_RUN", REPO / "classroom" / "run"))
# the environment JupyterHub runs from (make classroom: the project's .venv) serves the students too
VENV_BIN = Path(sys.executable).parent
# the design cache every kernel reads (the one `make book` fills) and the design atlas
# (`make atlas`; robsat_lib finds it under .cache/atlas unless ROBSAT_ATLAS says elsewhere)
CACHE = os.environ.get("ROBSAT_CACHE") or str(REPO / ".cache" / "experiments")
ATLAS = os.environ.get("ROBSAT_ATLAS") or str(REPO / ".cache" / "atlas")
# Voilà's page template without a CDN (classroom/share/jupyter/voila/templates/robsat, `make voila`'s)
VOILA_SHARE = str(REPO / "classroom" / "share" / "jupyter")
RUN.mkdir(parents=True, exist_ok=True)

c = get_config()  # noqa: F821  (provided by JupyterHub when it reads this file)

c.JupyterHub.ip = HUB_IP
c.JupyterHub.port = HUB_PORT
c.JupyterHub.hub_ip = "127.0.0.1"            # the hub's API: never beyond this machine
c.JupyterHub.db_url = f"sqlite:///{RUN / 'jupyterhub.sqlite'}"
c.JupyterHub.cookie_secret_file = str(RUN / "jupyterhub_cookie_secret")
c.ConfigurableHTTPProxy.command = [str(REPO / "classroom" / "node_modules" / ".bin" / "configurable-http-proxy")]
c.ConfigurableHTTPProxy.pid_file = str(RUN / "jupyterhub-proxy.pid")

# Accounts: NativeAuthenticator keeps usernames and (hashed) passwords in the hub's database.
c.JupyterHub.authenticator_class = "nativeauthenticator.NativeAuthenticator"
c.Authenticator.admin_users = ADMINS
c.Authenticator.allow_all = True             # who may log in is decided by the admin's authorisation
c.NativeAuthenticator.open_signup = OPEN_SIGNUP
c.NativeAuthenticator.minimum_password_length = 8
c.NativeAuthenticator.check_common_password = True
c.NativeAuthenticator.allowed_failed_logins = 5
c.NativeAuthenticator.seconds_before_next_try = 60


def _templates():
    import nativeauthenticator
    return [str(Path(nativeauthenticator.__file__).parent / "templates")]


c.JupyterHub.template_paths = _templates()


def _queued_spawner(at_once):
    """SimpleLocalProcessSpawner that starts ``at_once`` servers at a time and returns once each listens.

    Beyond ``at_once`` a start waits its turn (JupyterHub's own limit would answer "too many
    users, try again in 60 s"). The hub checks a new server with an exponential back-off (0.2 s,
    0.4 s, … up to 5 s): a server ready after 4.4 s was found at 6.2 s. Watching its port every
    0.1 s here lets the hub's first check succeed.
    """
    import asyncio

    from jupyterhub.spawner import SimpleLocalProcessSpawner

    class QueuedSpawner(SimpleLocalProcessSpawner):
        _turns = None                                 # one asyncio.Semaphore for the whole hub

        async def start(self):
            if QueuedSpawner._turns is None:
                QueuedSpawner._turns = asyncio.Semaphore(max(int(at_once), 1))
            async with QueuedSpawner._turns:
                ip, port = await super().start()
                loop = asyncio.get_running_loop()
                deadline = loop.time() + self.http_timeout
                while loop.time() < deadline and self.proc.poll() is None:
                    try:
                        _reader, writer = await asyncio.wait_for(asyncio.open_connection(ip, port), 2)
                        writer.close()
                        break
                    except (OSError, asyncio.TimeoutError):
                        await asyncio.sleep(0.1)
            return ip, port

    return QueuedSpawner


# Students' servers: processes of this machine's user, one home directory each under RUN, all
# with the project's .venv (robsat_lib installed) and one shared design cache on disk. They are
# not isolated from each other or from the hub's files (RUN holds the cookie secret): for a class
# you trust; SystemdSpawner or DockerSpawner give each student a user or a container of their own.
try:
    c.JupyterHub.spawner_class = _queued_spawner(MAX_STARTING)
except ImportError:   # read without JupyterHub installed (tests/test_classroom.py)
    c.JupyterHub.spawner_class = "jupyterhub.spawner.SimpleLocalProcessSpawner"
c.SimpleLocalProcessSpawner.home_dir_template = str(RUN / "home" / "{username}")
c.Spawner.cmd = [str(VENV_BIN / "jupyterhub-singleuser")]
c.Spawner.default_url = OPEN_PAGE
# PYTHONPATH: the kernels import robsat_lib from this checkout (the one the config belongs to)
# JUPYTERHUB_ACTIVITY_INTERVAL: each server tells the hub of its students' activity as often as
# the culler looks (the default, 5 min, let a server look idle up to 5 min longer than it was)
ACTIVITY_S = min(300, CULL_EVERY_S)
c.Spawner.environment = {"ROBSAT_CACHE": CACHE, "ROBSAT_ATLAS": ATLAS, "PYTHONPATH": str(REPO),
                         "PATH": f"{VENV_BIN}:{os.environ.get('PATH', '')}",
                         "JUPYTER_PATH": os.pathsep.join(filter(None, [VOILA_SHARE, os.environ.get("JUPYTER_PATH")])),
                         "JUPYTERHUB_ACTIVITY_INTERVAL": str(ACTIVITY_S)}
c.Spawner.args = [f"--MappingKernelManager.cull_idle_timeout={IDLE_KERNEL_S}",
                  f"--MappingKernelManager.cull_interval={CULL_EVERY_S}",
                  "--MappingKernelManager.cull_connected=False",
                  # Voilà's page, with nothing from a CDN: its template (Font Awesome from npm) and
                  # no MathJax (inside a Jupyter server Voilà's page would fetch it from cdnjs)
                  "--VoilaConfiguration.template=robsat",
                  "--ServerApp.tornado_settings=mathjax_url=null",
                  "--ServerApp.tornado_settings=mathjax_config=null"]
if os.geteuid() == 0:                        # a container run as root: Jupyter refuses root without this
    c.Spawner.args.append("--allow-root")
# A local process cannot be capped by the hub: these are advertised to the server (and enforced
# by container spawners such as DockerSpawner), not enforced here. One lab kernel needs ~400 MB.
c.Spawner.mem_limit = "1G"
c.Spawner.cpu_limit = 1.0
c.Spawner.http_timeout = 90
c.JupyterHub.active_server_limit = MAX_SERVERS
c.JupyterHub.concurrent_spawn_limit = MAX_SERVERS      # waiting in turn (the spawner), never refused
c.Spawner.start_timeout = 120 + 10 * MAX_SERVERS // max(MAX_STARTING, 1)   # a turn at the end of the queue


def _copy_lab(spawner):
    """Give each student their own copy of the lab app and of the lab chapter (edits never clash)."""
    home = Path(spawner.home_dir_template.format(username=spawner.user.name))
    home.mkdir(parents=True, exist_ok=True)
    for source, name in ((REPO / "classroom" / "lab_app.ipynb", "lab.ipynb"),
                         (REPO / "book" / "lab.ipynb", "lab_chapter.ipynb")):
        if not (home / name).exists():
            shutil.copy(source, home / name)
    spawner.notebook_dir = str(home)


c.Spawner.pre_spawn_hook = _copy_lab

# The idle culler as a hub service: stops servers idle for IDLE_SERVER_S, with only the scopes it needs.
c.JupyterHub.load_roles = [{
    "name": "idle-culler",
    "scopes": ["list:users", "read:users:activity", "read:servers", "delete:servers"],
    "services": ["idle-culler"],
}]
c.JupyterHub.services = [{
    "name": "idle-culler",
    "command": [sys.executable, "-m", "jupyterhub_idle_culler", f"--timeout={IDLE_SERVER_S}",
                "--cull-every=" + str(CULL_EVERY_S)],
}]
