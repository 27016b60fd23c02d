"""Simulator benchmark: compiled kernel against a straightforward numpy loop, same run.

One 53.7 s El Centro run (PEER RSN6 ELC180, h = 1 ms, 53 711 steps) under an LQR
gain clipped at 700 N. The baseline steps the same exact-ZOH matrices in a plain
Python/numpy loop. Compilation (numba, cached on disk) is timed in fresh
subprocesses -- once with an empty cache, once loading the cache -- and excluded
from the medians.

Run:  .venv/bin/python benchmarks/bench_simulate.py
"""
from __future__ import annotations

import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np
from scipy.linalg import solve_continuous_are

import robsat_lib as rs
from robsat_lib.simulate import discretize

REPEATS = 15


def lqr_law(system, u_max=700.0, r=1e-6):
    Q = np.diag([1e6, 1e6, 1e6, 1.0, 1.0, 1.0])
    P = solve_continuous_are(system.A0, system.B.reshape(-1, 1), Q, np.array([[r]]))
    K = system.B @ P / r
    return rs.FeedbackLaw(K / u_max, u_max, "sat", "LQR (clipped)")


def naive(system, law, motion, h=1e-3):
    Phi, Gu, G0, G1 = discretize(system.A0, system.B, system.E, h)
    t = np.arange(int(round(motion.duration / h)) + 1) * h
    ag = np.interp(t, motion.t, motion.ag)
    x = np.zeros(system.n)
    X = np.empty((t.size, system.n))
    U = np.empty(t.size)
    for k in range(t.size):
        X[k] = x
        U[k] = -law.u_max * np.clip(law.gain @ x, -1, 1)
        if k + 1 < t.size:
            x = Phi @ x + Gu * U[k] + G0 * ag[k] + G1 * ag[k + 1]
    return X, U


def first_call_seconds(cache_dir: str | None) -> float:
    code = ("import time, robsat_lib as rs; s=rs.three_story(); m=rs.el_centro(record='peer'); "
            "law=rs.FeedbackLaw([0,0,0,50.,0,0],700.,'sat'); t=time.perf_counter(); "
            "rs.simulate(s, law, m); print(time.perf_counter()-t)")
    env = dict(os.environ)
    if cache_dir:
        env["NUMBA_CACHE_DIR"] = cache_dir
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def main():
    system = rs.three_story()
    motion = rs.el_centro(record="peer")
    law = lqr_law(system)
    with tempfile.TemporaryDirectory() as d:
        cold = first_call_seconds(d)   # compiles into an empty cache
        warm = first_call_seconds(d)   # loads what the first process cached
    rs.simulate(system, law, motion)  # warm this process (excluded)

    fast, slow = [], []
    for _ in range(REPEATS):
        t0 = time.perf_counter(); r = rs.simulate(system, law, motion); fast.append(time.perf_counter() - t0)
        t0 = time.perf_counter(); X, U = naive(system, law, motion); slow.append(time.perf_counter() - t0)
    assert np.allclose(X, r.x, rtol=1e-9, atol=1e-12), "kernel and baseline disagree"
    mf, ms = statistics.median(fast), statistics.median(slow)
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}")
    print(f"run: {motion.name}, {r.t.size} steps at h=1 ms, peak force {r.peak_force:.1f} N")
    print(f"first call, empty numba cache (compile): {cold:.2f} s")
    print(f"first call, cache on disk (load):        {warm:.2f} s")
    print(f"simulate (numba kernel), median of {REPEATS}: {mf * 1e3:.2f} ms")
    print(f"naive numpy loop,        median of {REPEATS}: {ms * 1e3:.2f} ms")
    print(f"speed-up: {ms / mf:.1f}x")
    if ms / mf < 30:
        print("FAIL: speed-up below the 30x goal")
        sys.exit(1)


if __name__ == "__main__":
    main()
