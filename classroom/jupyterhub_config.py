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
# How many students' servers may run at once, and how many may start at the same moment.
MAX_SERVERS = int(os.environ.get("CLASSROOM_MAX_SERVERS", "30"))
MAX_STARTING = int(os.environ.get("CLASSROOM_MAX_STARTING", "4"))
# A server with no activity for this long (s) is stopped; an idle kernel inside one sooner.
IDLE_SERVER_S = int(os.environ.get("CLASSROOM_IDLE_SERVER_S", "1800"))
IDLE_KERNEL_S = int(os.environ.get("CLASSROOM_IDLE_KERNEL_S", "600"))
# What a student sees first: the lab chapter in JupyterLab.
OPEN_PAGE = "/lab/tree/lab.ipynb"
# ---------------------------------------------------------------------------------------

REPO = Path(__file__).resolve().parent.parent
# the hub's database, cookie secret and the students' home directories
RUN = Path(os.environ.get("CLASSROOM_RUN", REPO / "classroom" / "run"))
VENV_BIN = REPO / ".venv" / "bin"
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

# Students' servers: processes of this machine's user, one home directory each under RUN, all
# with the project's .venv (robsat_lib installed) and one shared design cache on disk.
c.JupyterHub.spawner_class = "jupyterhub.spawner.SimpleLocalProcessSpawner"
c.SimpleLocalProcessSpawner.home_dir_template = str(RUN / "home" / "{username}")
c.Spawner.cmd = [str(VENV_BIN / "jupyterhub-singleuser")]
c.Spawner.default_url = OPEN_PAGE
c.Spawner.environment = {"ROBSAT_CACHE": str(REPO / ".cache"), "PATH": f"{VENV_BIN}:{os.environ.get('PATH', '')}"}
c.Spawner.args = [f"--MappingKernelManager.cull_idle_timeout={IDLE_KERNEL_S}",
                  "--MappingKernelManager.cull_interval=60",
                  "--MappingKernelManager.cull_connected=True"]
if os.geteuid() == 0:                        # a container run as root: Jupyter refuses root without this
    c.Spawner.args.append("--allow-root")
# A local process cannot be capped by the hub: these are advertised to the server (and enforced
# by container spawners such as DockerSpawner), not enforced here. One lab kernel needs ~400 MB.
c.Spawner.mem_limit = "1G"
c.Spawner.cpu_limit = 1.0
c.Spawner.start_timeout = 120
c.Spawner.http_timeout = 90
c.JupyterHub.active_server_limit = MAX_SERVERS
c.JupyterHub.concurrent_spawn_limit = MAX_STARTING


def _copy_lab(spawner):
    """Give each student their own copy of the lab notebook (edits never clash)."""
    home = Path(spawner.home_dir_template.format(username=spawner.user.name))
    home.mkdir(parents=True, exist_ok=True)
    target = home / "lab.ipynb"
    if not target.exists():
        shutil.copy(REPO / "book" / "lab.ipynb", target)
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
    "command": [sys.executable, "-m", "jupyterhub_idle_culler", f"--timeout={IDLE_SERVER_S}", "--cull-every=60"],
}]
