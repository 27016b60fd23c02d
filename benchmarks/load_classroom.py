"""Load test of the classroom hub: a class of N students arrives at once, works the lab, and leaves.

Everything runs on this machine and talks to 127.0.0.1 only: the script starts its own
JupyterHub from ``classroom/jupyterhub_config.py`` (benchmarks/_hub.py: a free port, a
temporary ``CLASSROOM_RUN``, never ``classroom/run``), signs the lecturer and N students up
through NativeAuthenticator's form, authorises each student as the lecturer does
(``/hub/authorize/NAME``), and then drives N browser tabs at once (Playwright, Debian's
chromium, one browser context per student, every request to another host refused and counted):

1. the lecturer opens the lab once before class (warms the disk cache and the page cache),
   then that server is stopped;
2. all N students at the same moment: the hub's login page, username and password, the hub
   starts their server, which opens on the configured first page (Voilà rendering the lab
   inside the student's own server); "page ready" is the moment the lab's status line, peak
   table and θ_e slider are in the page (time from opening the login page);
3. each student makes ``--design-moves`` moves of θ_e and ``--theta-moves`` moves of θ1 by
   typing into the box beside the slider (or the slider's readout, in a lab without boxes) and
   pressing Enter, ``--think`` seconds apart. A move is timed in the page, from the Enter key to
   the last change of the lab's outputs (status line, figure, peak table) once the table has
   changed and a verdict is back in the status line, with ``--quiet`` ms without further change
   to be sure the update is complete. If the status line reports its own update time ("… N ms"),
   that is collected too;
4. when every student is done, all tabs are closed (``--leave close``: a real close, the page's
   ``beforeunload`` runs; ``--leave crash``: the tab vanishes without it, like a laptop lid
   shut), and the kernels and servers left are counted every ``--poll`` s until none is left
   (or ``--watch`` s pass);
5. the hub is stopped, every process it started that is still alive is ended by its process
   id, the temporary directory is removed (``--keep DIR`` copies the logs there first), and the
   log (hub, proxy, idle culler and single-user servers write to one file) is scanned for
   "Traceback".

Reported: the machine line and load (benchmarks/_common.py) before and after, page-ready time
per student (median, first, last), design-move and θ-move medians, memory per student (RSS and
PSS of the single-user server + kernel, and the drop of MemAvailable per student), CPU seconds
of the server + kernel to open the page and per move, the kernels and servers left over time
after the students leave, the tracebacks, the browsers' JavaScript errors and refused requests.
The last line is the same as JSON. The browsers run on the same machine as the hub (in a room
they run on the students' laptops): they run at niceness ``--browser-nice`` (10), so that the
hub's side has the processors first and the browsers take what is left (their CPU time is
reported; ``--browser-nice 0`` puts them on the same footing).

Culling: the hub's real settings (CLASSROOM_IDLE_KERNEL_S, CLASSROOM_IDLE_SERVER_S,
CLASSROOM_CULL_EVERY_S of the config, or as set in the environment) unless ``--quick``, which
shortens them to 60 s, 120 s and 15 s for a run of a few minutes. The report says which.

The design cache the kernels read is ``$ROBSAT_CACHE`` if set, else the config's default
(``.cache/experiments``); fill it first (``make atlas`` / ``make book``) to measure "atlas warm".

Run (the first needs the classroom packages: ``make .venv/.classroom-stamp
classroom/node_modules/.bin/configurable-http-proxy``):

    .venv/bin/python benchmarks/load_classroom.py -n 1 --rounds 5     # one student, five times
    .venv/bin/python benchmarks/load_classroom.py -n 10               # a class of ten
    .venv/bin/python benchmarks/load_classroom.py -n 10 --quick       # the same, culling shortened

Bounded: ``--timeout`` s in all (default: 20 min + the watch), ``--open-timeout`` s per page,
``--move-timeout`` s per move; every loop has a deadline.
"""
from __future__ import annotations

import argparse
import asyncio
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from urllib.parse import urlsplit

import psutil
import requests

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _hub  # noqa: E402
from _common import load, machine_line  # noqa: E402

CHROMIUM = os.environ.get("ROBSAT_CHROMIUM") or shutil.which("chromium") or "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 "--disable-dev-shm-usage",
                 # every host name resolves to nothing, except this machine's: no request leaves it
                 "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE localhost, EXCLUDE 127.0.0.1"]
LOOPBACK = {"127.0.0.1", "localhost"}
QUICK = {"CLASSROOM_IDLE_KERNEL_S": "60", "CLASSROOM_IDLE_SERVER_S": "120", "CLASSROOM_CULL_EVERY_S": "15"}
REAL = {"CLASSROOM_IDLE_KERNEL_S": "300", "CLASSROOM_IDLE_SERVER_S": "1800", "CLASSROOM_CULL_EVERY_S": "60"}
DESIGN_VALUES = (0.35, 0.3, 0.45, 0.25, 0.5, 0.2, 0.55, 0.15, 0.6, 0.1)   # θ_e: on the slider's 0.05 grid
THETA_VALUES = (0.1, 0.2, 0.3, -0.1, -0.2, 0.15, -0.3, 0.25, -0.15, 0.05)  # θ1 (k1)

# ---------------------------------------------------------------- in-page JavaScript
# The lab is ready when its status line (a verdict), its peak table and its θ_e slider are in
# the page. The outputs (the ipywidgets HTML widgets holding status, figure and table) are
# marked once and watched by a MutationObserver that stamps the time of every change.
# The θ_e slider's label: "θₑ (box)" (or "θ_e (box)" in the lab's earlier pages).
THETA_E_LABELS = ("θₑ", "θ_e")
READY_JS = """() => !!document.querySelector('.robsat-status') && !!document.querySelector('table.robsat-peaks')
  && [...document.querySelectorAll('.widget-slider')].some(e => /θₑ|θ_e/.test(e.textContent))"""
INSTALL_JS = """() => {
  const box = el => el && (el.closest('.widget-html') || el.parentElement);
  const status = box(document.querySelector('.robsat-status'));
  const table = box(document.querySelector('table.robsat-peaks'));
  const figure = [...document.querySelectorAll('.widget-html')].find(e => e.querySelector('svg'));
  if (!status || !table) return false;
  status.dataset.loadOut = 'status'; table.dataset.loadOut = 'table';
  if (figure) figure.dataset.loadOut = 'figure';
  const rs = window.__loadtest = {last: 0, count: 0, tIn: null, before: null};
  const obs = new MutationObserver(ms => { rs.last = performance.now(); rs.count += ms.length; });
  for (const el of [status, table, figure]) if (el)
    obs.observe(el, {subtree: true, childList: true, characterData: true});
  document.addEventListener('keydown', e => { if (e.key === 'Enter') rs.tIn = performance.now(); }, true);
  return true;
}"""
ARM_JS = """() => { const rs = window.__loadtest; rs.tIn = null; rs.count = 0;
  const t = document.querySelector('[data-load-out="table"]'); rs.beforeTable = t ? t.innerHTML : ''; }"""
DONE_JS = """quiet => { const rs = window.__loadtest;
  if (rs.tIn === null || rs.count === 0) return false;
  const t = document.querySelector('[data-load-out="table"]');
  const s = document.querySelector('[data-load-out="status"]');
  if (!t || t.innerHTML === rs.beforeTable || !s || !s.querySelector('.robsat-status')) return false;
  return performance.now() - rs.last >= quiet ? {ms: rs.last - rs.tIn, status: s.innerText} : false; }"""


def _median(xs):
    xs = [x for x in xs if x is not None]
    return statistics.median(xs) if xs else float("nan")


def _reported_ms(status_text: str):
    """The update time the status line reports about itself, if it does ('updated in 12 ms', '… 2.41 s')."""
    import re
    m = re.search(r"updated in ([0-9]+(?:\.[0-9]+)?)\s*(ms|s)\b", status_text)
    return None if not m else float(m.group(1)) * (1.0 if m.group(2) == "ms" else 1e3)


class Student:
    def __init__(self, k, name, password):
        self.k, self.name, self.password = k, name, password
        self.ready_s = self.server_s = None
        self.retries = 0
        self.design_ms, self.theta_ms, self.design_reported, self.theta_reported = [], [], [], []
        self.cpu_open = self.cpu_design = self.cpu_theta = None
        self.rss = self.pss = self.kernel_rss = None
        self.errors, self.blocked, self.failure = [], [], ""


def _watch_requests(page, elsewhere):
    """Note every request to another host (chromium's resolver refuses them: CHROMIUM_ARGS). A
    passive listener: intercepting every request would slow the pages and lose unload beacons."""
    def note(request):
        parts = urlsplit(request.url)
        if parts.scheme not in ("data", "blob", "about", "chrome") and parts.hostname not in LOOPBACK:
            elsewhere.append(request.url)
    page.on("request", note)


async def _open_lab(page, hub, st, deadline):
    """Log in through the hub's form and wait for the lab; returns when ready (raises on failure)."""
    t0 = time.monotonic()
    await page.goto(f"{hub.base}/hub/login", timeout=120_000)
    await page.fill("#username_input", st.name)
    await page.fill("#password_input", st.password)
    await page.click("#login_submit", no_wait_after=True)
    while True:
        left = deadline - time.monotonic()
        if left <= 0:
            raise TimeoutError(f"no lab after {time.monotonic() - t0:.0f} s (at {page.url})")
        if st.server_s is None and f"/user/{st.name}/" in page.url:
            st.server_s = time.monotonic() - t0
        try:
            await page.wait_for_function(READY_JS, timeout=min(left, 5.0) * 1000, polling=100)
            if st.server_s is None:
                st.server_s = time.monotonic() - t0
            return time.monotonic() - t0
        except Exception:   # not yet: an error page of the hub asks the student to try again
            try:
                text = await page.inner_text("body", timeout=2000)
            except Exception:
                continue
            if "Spawn failed" in text or "Internal Server Error" in text or "Server not running" in text:
                raise RuntimeError(f"the hub could not start the server: {' '.join(text.split())[:300]}")
            if "Too many users" in text or "429" in text[:200]:
                st.retries += 1
                await asyncio.sleep(3)
                await page.goto(f"{hub.base}/hub/spawn/{st.name}", timeout=120_000)
            elif "/hub/login" in page.url and "Sign In" in text and st.retries < 3:
                st.retries += 1            # the login did not go through: type it again
                await page.fill("#username_input", st.name)
                await page.fill("#password_input", st.password)
                await page.click("#login_submit", no_wait_after=True)


async def _label(page, labels):
    """The first of ``labels`` that a slider of the page shows."""
    for label in labels:
        if await page.locator(".widget-slider", has_text=label).count():
            return label
    raise RuntimeError(f"no slider labelled {' or '.join(labels)} in the page")


async def _move(page, slider_text, value, quiet_ms, timeout_s):
    """Type ``value`` where the slider labelled ``slider_text`` takes typed input (the box beside
    it, ``.robsat-entry``, or else the slider's own readout) and press Enter; (ms, status text)."""
    slider = page.locator(".widget-slider", has_text=slider_text).first
    box = page.locator(".robsat-entry", has=page.locator(".widget-slider", has_text=slider_text)).locator("input")
    target = box.first if await box.count() else slider.locator(".widget-readout")
    await page.evaluate(ARM_JS)
    await target.click()
    await page.keyboard.press("Control+A")
    await page.keyboard.type(f"{value:g}")
    await page.keyboard.press("Enter")
    handle = await page.wait_for_function(DONE_JS, arg=quiet_ms, timeout=timeout_s * 1000, polling=50)
    out = await handle.json_value()
    return out["ms"], out["status"]


async def _student(browser, hub, st, args, arrive, all_done, leave):
    ctx = await browser.new_context(viewport={"width": 1280, "height": 1000})
    page = await ctx.new_page()
    _watch_requests(page, st.blocked)
    page.on("pageerror", lambda exc: st.errors.append(str(exc)[:300]))
    try:
        await arrive.wait()
        st.ready_s = await _open_lab(page, hub, st, time.monotonic() + args.open_timeout)
        procs = hub.processes(st.name)
        st.cpu_open = _hub.cpu_seconds(procs)
        if not await page.evaluate(INSTALL_JS):
            raise RuntimeError("the lab's outputs were not found in the page")
        for kind, label, values, out, rep in (
                ("design", await _label(page, THETA_E_LABELS), DESIGN_VALUES, st.design_ms, st.design_reported),
                ("theta", "θ1", THETA_VALUES, st.theta_ms, st.theta_reported)):
            n = args.design_moves if kind == "design" else args.theta_moves
            seq = [values[(st.k + i) % len(values)] for i in range(n)]
            c0 = _hub.cpu_seconds(hub.processes(st.name))
            for v in seq:
                await asyncio.sleep(args.think)
                ms, status = await _move(page, label, v, args.quiet, args.move_timeout)
                out.append(ms)
                rep.append(_reported_ms(status))
            c1 = _hub.cpu_seconds(hub.processes(st.name))
            if kind == "design":
                st.cpu_design = (c1 - c0) / max(n, 1)
            else:
                st.cpu_theta = (c1 - c0) / max(n, 1)
        procs = hub.processes(st.name)
        st.rss, st.pss = _hub.memory_mb(procs)
        st.kernel_rss = _hub.memory_mb(_hub.kernel_processes(procs))[0]
    except Exception as exc:   # this student failed; the class goes on
        st.failure = f"{type(exc).__name__}: {str(exc)[:300]}"
    finally:
        all_done.release()
        await leave.wait()
        try:
            await page.close(run_before_unload=args.leave == "close")
            await asyncio.sleep(3)     # the page's unload beacon leaves before the browser context goes
        finally:
            await ctx.close()


async def _lecturer_warmup(browser, hub, password, args):
    """The lecturer opens the lab before class; returns the page-ready time (s)."""
    st = Student(0, "lecturer", password)
    ctx = await browser.new_context(viewport={"width": 1280, "height": 1000})
    page = await ctx.new_page()
    try:
        return await _open_lab(page, hub, st, time.monotonic() + args.open_timeout)
    finally:
        await page.close(run_before_unload=True)
        await ctx.close()


def _stop_server(hub, user, timeout=60):
    requests.delete(f"{hub.base}/hub/api/users/{user}/server", headers={"Authorization": f"token {hub.token}"},
                    timeout=30)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and user in hub.running_servers():
        time.sleep(1)


def _count_left(hub, names):
    """(kernels listed by the servers, running servers, kernel processes, server processes)."""
    running = hub.running_servers()
    listed = 0
    for n in names:
        if n in running:
            ks = hub.kernels(n)
            listed += len(ks) if ks else 0
    hub.snapshot()
    alive = hub.alive()
    kprocs = len(_hub.kernel_processes(alive))
    sprocs = 0
    for p in alive:
        try:
            sprocs += any("jupyterhub-singleuser" in a for a in p.cmdline())
        except psutil.Error:
            pass
    return listed, len(running), kprocs, sprocs


def _hub_side(hub):
    """The hub, the proxy and the idle culler (the recorded processes that are no student's)."""
    out = []
    for p in hub.alive():
        try:
            if "JUPYTERHUB_USER" not in p.environ():
                out.append(p)
        except psutil.Error:
            pass
    return out


def _browser_processes(hub):
    """Playwright's driver and the chromium it runs: this script's children outside the hub's tree."""
    out = []
    for child in psutil.Process().children():
        if hub.proc is not None and child.pid == hub.proc.pid:
            continue
        try:
            out += [child, *child.children(recursive=True)]
        except psutil.Error:
            pass
    return out


def _renice_browsers(hub, nice):
    """Lower the priority of the browsers (the students' laptops in a room) so that the hub's side
    of the machine comes first; chromium's renderers forked later inherit it from its zygote."""
    for p in _browser_processes(hub):
        try:
            if p.nice() < nice:
                p.nice(nice)
        except psutil.Error:
            pass


async def _class(args, hub, names, passwords, report):
    from playwright.async_api import async_playwright
    async with async_playwright() as pw:
        browser = await pw.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)
        _renice_browsers(hub, args.browser_nice)
        try:
            if args.warmup:
                report["warmup_ready_s"] = await _lecturer_warmup(browser, hub, passwords["lecturer"], args)
                await asyncio.get_running_loop().run_in_executor(None, _stop_server, hub, "lecturer")
            students = []
            for r in range(args.rounds):
                group = [Student(k, names[r * args.students + k], passwords[names[r * args.students + k]])
                         for k in range(args.students)]
                arrive, leave = asyncio.Event(), asyncio.Event()
                all_done = asyncio.Semaphore(0)
                mem0 = _hub.mem_available_mb()
                cpu_hub0 = _hub.cpu_seconds(_hub_side(hub))
                tasks = [asyncio.create_task(_student(browser, hub, st, args, arrive, all_done, leave))
                         for st in group]
                await asyncio.sleep(1)            # every tab open on about:blank, then all at once
                _renice_browsers(hub, args.browser_nice)
                arrive.set()
                for _ in group:
                    await all_done.acquire()
                mem1 = _hub.mem_available_mb()
                report.setdefault("mem_drop_per_student_mb", []).append((mem0 - mem1) / len(group))
                cpu_hub1 = _hub.cpu_seconds(_hub_side(hub))
                report.setdefault("hub_proxy_cpu_s", []).append(cpu_hub1 - cpu_hub0)
                leave.set()
                await asyncio.gather(*tasks)
                students.extend(group)
            report["t_leave"] = time.monotonic()
            report["browser_cpu_s"] = _hub.cpu_seconds(_browser_processes(hub))
        finally:
            await browser.close()
    return students


def _watch(hub, names, args, report):
    """Count what is left after the students leave, every ``--poll`` s, until nothing is."""
    rows = []
    t_leave = report["t_leave"]
    deadline = t_leave + args.watch
    while True:
        t = time.monotonic() - t_leave
        listed, servers, kprocs, sprocs = _count_left(hub, names + ["lecturer"])
        rows.append((round(t), listed, servers, kprocs, sprocs))
        print(f"  +{t:5.0f} s: kernels {listed} (processes {kprocs}), servers {servers} (processes {sprocs})",
              flush=True)
        if listed == servers == kprocs == sprocs == 0:
            break
        if time.monotonic() + args.poll > deadline:
            break
        time.sleep(args.poll)
    report["left"] = rows
    report["kernels_gone_s"] = next((r[0] for r in rows if r[1] == 0 and r[3] == 0), None)
    report["servers_gone_s"] = next((r[0] for r in rows if r[2] == 0 and r[4] == 0), None)


def _print_report(args, settings, students, report):
    ok = [s for s in students if not s.failure]
    ready = sorted(s.ready_s for s in ok)
    print(f"students: {len(students)} ({args.students} at once × {args.rounds} round(s)), "
          f"{len(ok)} reached the lab and finished their moves")
    for s in students:
        if s.failure:
            print(f"  FAILED {s.name}: {s.failure}")
    if "warmup_ready_s" in report:
        print(f"lecturer's warm-up visit (before class): page ready in {report['warmup_ready_s']:.1f} s")
    if ready:
        print(f"page ready (s, login page → widgets): median {_median(ready):.1f}, first {ready[0]:.1f}, "
              f"last {ready[-1]:.1f}; all: {', '.join(f'{x:.1f}' for x in ready)}")
        print(f"  of which login + server start (s, until /user/NAME/): median "
              f"{_median([s.server_s for s in ok]):.1f}; retries after 'too many users': "
              f"{sum(s.retries for s in students)}")
    dm = [m for s in ok for m in s.design_ms]
    tm = [m for s in ok for m in s.theta_ms]
    if dm:
        print(f"design move (θ_e, Enter → outputs updated, ms): median {_median(dm):.0f} "
              f"(min {min(dm):.0f}, max {max(dm):.0f}, n {len(dm)})")
    if tm:
        print(f"θ move (θ1, Enter → outputs updated, ms): median {_median(tm):.0f} "
              f"(min {min(tm):.0f}, max {max(tm):.0f}, n {len(tm)})")
    rd = [x for s in ok for x in s.design_reported if x is not None]
    rt = [x for s in ok for x in s.theta_reported if x is not None]
    if rd or rt:
        print(f"  the status line's own update time (ms): design median {_median(rd):.0f}, "
              f"θ median {_median(rt):.0f}")
    if ok:
        print(f"memory per student (single-user server + kernel, MB): RSS median {_median([s.rss for s in ok]):.0f} "
              f"(kernel {_median([s.kernel_rss for s in ok]):.0f}), PSS median {_median([s.pss for s in ok]):.0f}; "
              f"machine's MemAvailable dropped by {_median(report.get('mem_drop_per_student_mb', [])):.0f} MB per "
              f"student (browsers included; other work on the machine shows here too)")
        print(f"CPU seconds per student (server + kernel): to open {_median([s.cpu_open for s in ok]):.2f} "
              f"(max {max(s.cpu_open for s in ok):.2f}), per design move {_median([s.cpu_design for s in ok]):.3f}, "
              f"per θ move {_median([s.cpu_theta for s in ok]):.3f}; hub + proxy + culler during the class "
              f"{sum(report.get('hub_proxy_cpu_s', [])):.1f}; the browsers {report.get('browser_cpu_s', 0):.1f}")
    errors = [e for s in students for e in s.errors]
    blocked = sorted({u.split("?")[0] for s in students for u in s.blocked})[:4]
    print(f"browsers: {len(errors)} JavaScript error(s){': ' + errors[0] if errors else ''}; "
          f"{sum(len(s.blocked) for s in students)} request(s) to other hosts (refused) {blocked if blocked else ''}")
    print(f"culling ({settings['which']}): kernel idle {settings['CLASSROOM_IDLE_KERNEL_S']} s, "
          f"server idle {settings['CLASSROOM_IDLE_SERVER_S']} s, every {settings['CLASSROOM_CULL_EVERY_S']} s; "
          f"tabs left by {'closing (beforeunload ran)' if args.leave == 'close' else 'vanishing (no beforeunload)'}"
          f"; browsers at niceness {args.browser_nice}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("-n", "--students", type=int, default=10, help="students arriving at once (default 10)")
    ap.add_argument("--rounds", type=int, default=1, help="classes arriving one after the other (new accounts)")
    ap.add_argument("--design-moves", type=int, default=5)
    ap.add_argument("--theta-moves", type=int, default=5)
    ap.add_argument("--think", type=float, default=1.0, help="seconds between a student's moves")
    ap.add_argument("--quiet", type=float, default=500, help="ms without change that close a move")
    ap.add_argument("--leave", choices=("close", "crash"), default="close")
    ap.add_argument("--browser-nice", type=int, default=10,
                    help="niceness of the browsers (they stand for the students' laptops; 0: same footing)")
    ap.add_argument("--quick", action="store_true", help="shortened culling (60/120/15 s) instead of the real one")
    ap.add_argument("--no-warmup", dest="warmup", action="store_false", help="skip the lecturer's visit")
    ap.add_argument("--open-timeout", type=float, default=600, help="s a student waits for the lab")
    ap.add_argument("--move-timeout", type=float, default=120, help="s a move may take")
    ap.add_argument("--poll", type=float, default=15, help="s between counts after the students leave")
    ap.add_argument("--watch", type=float, default=None, help="s to watch after leaving (default: culling + 2 min)")
    ap.add_argument("--timeout", type=float, default=None, help="hard limit for the whole run, s")
    ap.add_argument("--keep", default=None, help="copy the run's logs into this directory")
    args = ap.parse_args(argv)
    if min(args.students, args.rounds) < 1 or args.students > 60:
        ap.error(f"--students must be 1..60 and --rounds ≥ 1, got {args.students} and {args.rounds}")

    settings = {k: os.environ.get(k, REAL[k]) for k in REAL}
    settings["which"] = "the hub's real settings"
    if any(k in os.environ for k in REAL):
        settings["which"] = "as set in the environment"
    if args.quick:
        settings.update(QUICK, which="shortened by --quick")
    if args.watch is None:
        args.watch = (max(int(settings["CLASSROOM_IDLE_SERVER_S"]), int(settings["CLASSROOM_IDLE_KERNEL_S"]))
                      + 2 * int(settings["CLASSROOM_CULL_EVERY_S"]) + 120)
    if args.timeout is None:
        args.timeout = 1200 + args.watch + 300 * (args.rounds - 1)
    why = _hub.missing()
    if why:
        sys.exit(why)
    if not Path(CHROMIUM).exists():
        sys.exit(f"chromium is not installed at {CHROMIUM}: apt-get install -y chromium")

    print(machine_line(), flush=True)
    up0 = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    print(f"uptime before: {up0}")
    run = Path(tempfile.mkdtemp(prefix="robsat-classroom-load-"))
    env = {k: settings[k] for k in REAL}
    env.update(CLASSROOM_ADMINS="lecturer", CLASSROOM_OPEN_SIGNUP="0",
               CLASSROOM_MAX_SERVERS=str(max(30, args.students * args.rounds + 1)))
    hub = _hub.LocalHub(run, env=env)
    report = {}
    students = []
    killed = []
    finished = threading.Event()

    def watchdog():   # the hard limit: whatever hangs, everything this run started ends
        if not finished.wait(args.timeout):
            print(f"TIMEOUT after {args.timeout:.0f} s: stopping everything", flush=True)
            for p in psutil.Process().children(recursive=True):
                try:
                    p.kill()
                except psutil.Error:
                    pass
            hub.stop(timeout=10)
            shutil.rmtree(run, ignore_errors=True)
            os._exit(3)
    threading.Thread(target=watchdog, daemon=True).start()

    try:
        hub.start()
        print(f"hub: {hub.base} (run directory {run}), ROBSAT_CACHE "
              f"{os.environ.get('ROBSAT_CACHE') or 'the config default (.cache/experiments)'}", flush=True)
        names = [f"student{i + 1:02d}" for i in range(args.students * args.rounds)]
        passwords = {n: f"Load-{n}-pass-2026" for n in ["lecturer", *names]}
        hub.signup("lecturer", passwords["lecturer"])
        lecturer = hub.login("lecturer", passwords["lecturer"])
        for n in names:
            hub.signup(n, passwords[n])
            hub.authorize(lecturer, n)
        students = asyncio.run(asyncio.wait_for(_class(args, hub, names, passwords, report), args.timeout))
        _print_report(args, settings, students, report)
        print("kernels and servers left after the students closed their tabs:", flush=True)
        _watch(hub, names, args, report)
        print(f"after the students left: no kernel from +{report.get('kernels_gone_s')} s, no server from "
              f"+{report.get('servers_gone_s')} s (None: still there when the watch of {args.watch:.0f} s ended)")
    finally:
        killed = hub.stop()
        log = hub.log_path.read_text(errors="replace") if hub.log_path.exists() else ""
        tbs = _hub.tracebacks(log)
    if students:
        st = _hub.stages(log, [x.name for x in students])
        keys = ("login", "start", "render", "connect", "served")
        report["stages"] = {k: _median([r.get(k) for r in st.values()]) for k in keys}
        report["served_s"] = sorted(r["served"] for r in st.values() if "served" in r)
        print("the way to the lab, from the hub's log (s, median / max over the students): " + ", ".join(
            f"{k} {report['stages'][k]:.1f} / {max((r.get(k) or 0) for r in st.values()):.1f}" for k in keys) +
            "  (login: the hub checks the password; start: the server starts; render: Voilà runs the lab and"
            " sends the page; connect: the browser loads the page's scripts and connects to the kernel;"
            " served: from the login form's arrival to the lab's page sent, the hub's side of page ready)")
        if report["served_s"]:
            print("  served, per student (s): " + ", ".join(f"{x:.1f}" for x in report["served_s"]))
        if args.keep:
            Path(args.keep).mkdir(parents=True, exist_ok=True)
            shutil.copy(hub.log_path, Path(args.keep) / "hub.log")
        shutil.rmtree(run, ignore_errors=True)
        finished.set()
    print(f"logs (hub, proxy, idle culler, single-user servers; {len(log.splitlines())} lines): "
          f"{len(tbs)} Traceback(s)")
    for before, block in tbs[:5]:
        print(f"  after: {before[:160]}\n    " + block.replace("\n", "\n    "))
    print(f"processes still alive after the hub's shutdown, ended by id: {killed or 'none'}")
    up1 = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    print(f"{load()} (after); uptime after: {up1}")
    ok = [s for s in students if not s.failure]
    ready = sorted(s.ready_s for s in ok)
    print(json.dumps({
        "students": args.students, "rounds": args.rounds, "ok": len(ok), "culling": settings,
        "leave": args.leave, "warmup_ready_s": report.get("warmup_ready_s"),
        "ready_s": ready, "ready_median_s": _median(ready), "ready_last_s": ready[-1] if ready else None,
        "design_ms_median": _median([m for s in ok for m in s.design_ms]),
        "theta_ms_median": _median([m for s in ok for m in s.theta_ms]),
        "rss_mb_median": _median([s.rss for s in ok]), "pss_mb_median": _median([s.pss for s in ok]),
        "mem_drop_per_student_mb": _median(report.get("mem_drop_per_student_mb", [])),
        "cpu_open_s_median": _median([s.cpu_open for s in ok]),
        "cpu_design_s_median": _median([s.cpu_design for s in ok]),
        "cpu_theta_s_median": _median([s.cpu_theta for s in ok]),
        "kernels_gone_s": report.get("kernels_gone_s"), "servers_gone_s": report.get("servers_gone_s"),
        "left": report.get("left"), "stages_median_s": report.get("stages"), "served_s": report.get("served_s"),
        "tracebacks": len(tbs), "killed_after_shutdown": killed,
        "js_errors": sum(len(s.errors) for s in students), "refused": sum(len(s.blocked) for s in students),
        "failures": [s.failure for s in students if s.failure], "load_before": up0, "load_after": up1}))
    # exit 1: a student who did not get through, a traceback in a log, or a kernel left at the end
    return 0 if ok and len(ok) == len(students) and not tbs and report.get("kernels_gone_s") is not None else 1


if __name__ == "__main__":
    sys.exit(main())
