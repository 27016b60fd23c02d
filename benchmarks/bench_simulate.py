"""Simulator benchmark: ``simulate`` against the pure stepping kernel and a plain numpy loop, one run.

One 53.7 s El Centro run (PEER RSN6 ELC180, h = 1 ms, 53 711 steps) under an LQR gain clipped
at 700 N, three ways, interleaved so that each sees the same load:

1. ``robsat_lib.simulate``: validation, the resampled record and the exact-ZOH matrices (both
   cached after the first run, as in the lab, which runs one record three times a move), the
   compiled kernel, which stores x, u, the drifts and the absolute accelerations in one pass,
   and the Response;
2. the pure stepping kernel, the floor: the same recursion x_{k+1} = Φx_k + Γ_u u_k + Γ_0 a_k +
   Γ_1 a_{k+1} with u_k = −u_max·sat(g·x_k), compiled with n = 6 fixed, storing x and u only, on
   the already resampled record (no drifts, no accelerations, no checks);
3. the straightforward code: the same recursion in a Python/numpy loop.

Compilation (numba, cached on disk) is timed in fresh subprocesses, once with an empty cache and
once loading it, and excluded from the medians. Targets: simulate ≤ 2× the pure kernel and
≥ 60× faster than the loop (printed, not enforced: a benchmark on a shared machine is a
measurement, not a test).

Run:  .venv/bin/python benchmarks/bench_simulate.py [--repeats 15]
"""
from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np
from numba import njit
from scipy.linalg import solve_continuous_are

import robsat_lib as rs
from robsat_lib.simulate import discretize

from _common import load, machine_line, median_ms


def lqr_law(system, u_max=700.0, r=1e-6):
    Q = np.diag([1e6, 1e6, 1e6, 1.0, 1.0, 1.0])
    P = solve_continuous_are(system.A0, system.B.reshape(-1, 1), Q, np.array([[r]]))
    K = system.B @ P / r
    return rs.FeedbackLaw(K / u_max, u_max, "sat", "LQR (clipped)")


@njit(cache=True)
def _pure_steps(Phi, Gu, G0, G1, ag, gain, u_max, X, U):
    x = np.zeros(6)
    xn = np.empty(6)
    for k in range(ag.size):
        s = 0.0
        for i in range(6):
            X[k, i] = x[i]
            s += gain[i] * x[i]
        u = -u_max * min(max(s, -1.0), 1.0)
        U[k] = u
        if k + 1 < ag.size:
            for i in range(6):
                v = Gu[i] * u + G0[i] * ag[k] + G1[i] * ag[k + 1]
                for j in range(6):
                    v += Phi[i, j] * x[j]
                xn[i] = v
            for i in range(6):
                x[i] = xn[i]


def pure(Phi, Gu, G0, G1, ag, law):
    """The floor: allocate x and u for the run and step the recursion (ag already resampled)."""
    X, U = np.empty((ag.size, 6)), np.empty(ag.size)
    _pure_steps(Phi, Gu, G0, G1, ag, law.gain, law.u_max, X, U)
    return X, U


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
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=15)
    args = ap.parse_args()
    print(machine_line())
    system = rs.three_story()
    motion = rs.el_centro(record="peer")
    law = lqr_law(system)
    with tempfile.TemporaryDirectory() as d:
        cold = first_call_seconds(d)   # compiles into an empty cache
        warm = first_call_seconds(d)   # loads what the first process cached
    r = rs.simulate(system, law, motion)  # warm this process (excluded)
    Phi, Gu, G0, G1 = discretize(system.A0, system.B, system.E, 1e-3)
    ag = np.ascontiguousarray(np.interp(r.t, motion.t, motion.ag))
    pure(Phi, Gu, G0, G1, ag, law)

    fast, floor, slow = [], [], []
    for _ in range(args.repeats):
        t0 = time.perf_counter(); r = rs.simulate(system, law, motion); fast.append(time.perf_counter() - t0)
        t0 = time.perf_counter(); Xp, Up = pure(Phi, Gu, G0, G1, ag, law); floor.append(time.perf_counter() - t0)
        t0 = time.perf_counter(); X, U = naive(system, law, motion); slow.append(time.perf_counter() - t0)
    assert np.allclose(X, r.x, rtol=1e-9, atol=1e-12) and np.allclose(Xp, r.x, rtol=1e-9, atol=1e-12), \
        "simulate, the pure kernel and the loop disagree"
    mf, mp, ms = median_ms(fast), median_ms(floor), median_ms(slow)
    print(f"run: {motion.name}, {r.t.size} steps at h=1 ms, peak force {r.peak_force:.1f} N")
    print(f"first call, empty numba cache (compile): {cold:.2f} s")
    print(f"first call, cache on disk (load):        {warm:.2f} s")
    print(f"medians of {args.repeats}, interleaved:")
    print(f"  simulate (x, u, drifts, abs. accelerations, Response): {mf:8.2f} ms  (min {1e3 * min(fast):.2f})")
    print(f"  pure stepping kernel (x and u only, n = 6 fixed):      {mp:8.2f} ms  (min {1e3 * min(floor):.2f})")
    print(f"  naive numpy loop:                                      {ms:8.2f} ms  (min {1e3 * min(slow):.2f})")
    print(f"  simulate / pure kernel: {mf / mp:5.2f}x   (target <= 2: {'met' if mf / mp <= 2 else 'NOT met'})")
    print(f"  naive loop / simulate:  {ms / mf:5.1f}x   (target >= 60: {'met' if ms / mf >= 60 else 'NOT met'})")
    print(f"  per-sample ratios, median: simulate/pure {statistics.median(f / p for f, p in zip(fast, floor)):.2f}x, "
          f"loop/simulate {statistics.median(s / f for s, f in zip(slow, fast)):.1f}x; {load()}")


if __name__ == "__main__":
    main()
