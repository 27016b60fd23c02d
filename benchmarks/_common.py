"""Shared by the benchmarks: the machine line, medians, and an earlier commit to measure against.

``--against REV`` (bench_lab.py, bench_lmi.py) exports the library as it was at a git
revision into a temporary directory and runs the same measurement there in a subprocess, in
the same benchmark run, so "before" and "after" meet the same machine and the same load.
"""
from __future__ import annotations

import contextlib
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def load() -> str:
    """The 1, 5 and 15 minute load averages, as text."""
    return "load average " + ", ".join(f"{v:.2f}" for v in os.getloadavg())


def machine_line() -> str:
    """platform, processor, core count and Python: the first line of every benchmark."""
    return (f"machine: {platform.platform()}, {platform.processor() or platform.machine()}, "
            f"{os.cpu_count()} cores, Python {platform.python_version()}; {load()}")


def median_ms(samples) -> float:
    return 1e3 * statistics.median(samples)


def timed(fn, *args, **kwargs):
    """(seconds, result) of one call."""
    t0 = time.perf_counter()
    out = fn(*args, **kwargs)
    return time.perf_counter() - t0, out


@contextlib.contextmanager
def exported(rev: str):
    """A temporary directory holding the repository's tree at ``rev`` (``git archive``)."""
    with tempfile.TemporaryDirectory(prefix="robsat-bench-") as tmp:
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev], check=True, capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", tmp], input=archive, check=True)
        yield Path(tmp)


def run_against(tree: Path, script: str, *args) -> dict:
    """Run ``benchmarks/<script>`` of *this* tree with the library of ``tree`` first on the path;
    the script prints one JSON line last, which is returned."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    # a cache of its own: the older library must not read (or write) this one's results
    with tempfile.TemporaryDirectory(prefix="robsat-bench-cache-") as cache:
        env["ROBSAT_CACHE"] = cache
        out = subprocess.run([sys.executable, str(ROOT / "benchmarks" / script), *args], env=env, check=True,
                             capture_output=True, text=True, cwd=str(tree)).stdout
    return json.loads(out.strip().splitlines()[-1])
