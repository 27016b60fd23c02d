"""Lab latency benchmark: slider assignment → figure, table and status updated, from Python.

Drives a :class:`robsat_lib.lab.Lab` the way a student does, by setting ``slider.value``, and
times the synchronous callback (re-solve if needed, re-simulate, redraw the SVG figure, the
peak table and the status line). Three kinds of change, each on settings not seen before
unless stated:

(a) a θ slider (the actual building): three simulations (no control, LQR, robust law), no solve;
(b) θ_e or μ_a (the design): one Theorem 1 solve (the engine's conic problem, structure built once) + one simulation;
(c) a setting seen before: cache hit, redraw only.

The naive baseline is a callback without any of the lab's machinery: on every change it builds a
fresh cvxpy problem of the same LMIs (``stability.CvxpyLMIProblem``: build + canonicalise + solve),
computes δ_max and runs the three simulations. Both run in this process, one after the other.
The lab's design cache on disk is bypassed (its designer solves every time) so (b) measures a
real solve. Browser rendering is not included (see tests/test_browser_lab.py for the page).

``--lmis`` picks the lab's LMIs ("exact": Theorem 1's (13), (15), (19), the default; "relaxed":
Remark 2's (13), (25)-(27)); the baseline solves the same LMIs.

Run:  .venv/bin/python benchmarks/bench_lab.py [--n 9] [--baseline-n 3] [--lmis exact]
"""
from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

import numpy as np

from robsat_lib import lab as L
from robsat_lib.stability import CvxpyLMIProblem as FreshProblem   # the baseline: cvxpy from scratch


def solving_designer(system, theta_e, Ma, normalization, lmis="exact"):
    """Theorem 1 every time (no disk cache): what a fresh design change costs."""
    return L.theorem1_design(system, theta_e, Ma, normalization, lmis)


def naive_update(lab, theta, theta_e, Ma, normalization="min_trace", lmis="exact"):
    """A cache-free callback: fresh cvxpy build + solve, exact δ_max, three simulations."""
    system = lab.system
    prob = FreshProblem(system, relax=lmis == "relaxed", normalization=normalization, with_Ma=True)
    cert = prob.solve(-theta_e, theta_e, Ma=np.diag(Ma))
    motion = lab._motion("chopra")
    runs = [L._run(system, None, motion, np.asarray(theta), lab.u_max, lab.h),
            L._run(system, lab.lqr("chopra"), motion, np.asarray(theta), lab.u_max, lab.h)]
    if cert.status == "certified":
        dmax = L.delta_max_exact(system, cert.P, np.diag(Ma), -theta_e, theta_e)
        d = L.Design("certified", theta_e, tuple(Ma), normalization, dmax, cert.P[0] @ system.B)
        runs.append(L._run(system, d.law(1.0, lab.u_max), motion, np.asarray(theta), lab.u_max, lab.h))
    return cert.status


def timed(fn):
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=9, help="samples per kind of change")
    ap.add_argument("--baseline-n", type=int, default=3, help="samples of the naive baseline")
    ap.add_argument("--lmis", choices=list(L.LMI_LABELS), default="exact", help="the lab's LMIs")
    args = ap.parse_args()

    t0 = time.perf_counter()
    lab = L.Lab(designer=solving_designer, normalization="min_trace", lmis=args.lmis)   # paper's design
    t_build = time.perf_counter() - t0
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores; "
          f"lab built in {t_build:.2f} s (first compile of the LMI problem, LQR, numba); "
          f"opening design: {lab.design}; LMIs: {L.LMI_LABELS[args.lmis]}; "
          f"load average {os.getloadavg()[0]:.2f}")

    # warm-up: one change of each kind
    lab.theta[0].value = 0.05
    lab.mu_a.value = 10 ** 5.5

    # (a) θ: fresh plant values each time
    a = []
    for k in range(args.n):
        slider = lab.theta[k % 6]
        a.append(timed(lambda: setattr(slider, "value", round(0.1 + 0.05 * (k // 6) + 0.01 * k, 2))))
        assert lab.history[-1][0] == "cache" and lab.design.status in L.STATUS_COLORS
    solves_before = lab.n_solves
    # (b) θ_e / μ_a: fresh design inputs each time (alternating sliders)
    b = []
    exps = [4.0, 4.25, 4.5, 4.75, 5.0, 5.25, 5.75, 6.0, 6.25, 6.5, 6.75, 7.0]
    for k in range(args.n):
        if k % 2:
            b.append(timed(lambda: setattr(lab.theta_e, "value", [0.3, 0.35, 0.45, 0.5, 0.25, 0.2][k // 2 % 6])))
        else:
            b.append(timed(lambda: setattr(lab.mu_a, "value", 10 ** exps[k // 2 % len(exps)])))
        assert lab.history[-1][0] == "solve"
    assert lab.n_solves - solves_before == args.n
    statuses = sorted({lab._designs[k].status for k in lab._designs})
    solve_med = statistics.median([lab._designs[k].solve_time for k in list(lab._designs)[-args.n:]])
    # (c) repeated settings: one slider toggled between two values whose designs and runs are cached
    c = []
    lab.set(theta_e=0.3)
    lab.set(theta_e=0.4)
    for k in range(args.n):
        c.append(timed(lambda: setattr(lab.theta_e, "value", (0.3, 0.4)[k % 2])))
        assert lab.history[-1][0] == "cache"

    # naive baseline: fresh build + solve + three simulations on every change
    base = []
    for k in range(args.baseline_n):
        Ma = tuple(10 ** (4 + 0.5 * k) * d for d in L.MA_SHAPES["paper"])
        base.append(timed(lambda: naive_update(lab, (0.1 * k,) * 6, 0.4, Ma, lmis=args.lmis)))

    med = {k: statistics.median(v) for k, v in (("a", a), ("b", b), ("c", c), ("base", base))}
    print(f"\nmedian latency, slider assignment → figure/table/status updated ({args.n} samples each):")
    print(f"  (a) θ change (simulate only)        {1e3 * med['a']:8.1f} ms   baseline/lab = {med['base'] / med['a']:7.1f}x")
    print(f"  (b) θ_e / μ_a change (re-solve)     {1e3 * med['b']:8.1f} ms   baseline/lab = {med['base'] / med['b']:7.1f}x")
    print(f"  (c) repeated setting (cache)        {1e3 * med['c']:8.1f} ms   baseline/lab = {med['base'] / med['c']:7.1f}x")
    print(f"  naive baseline (fresh cvxpy build + solve + 3 simulations, {args.baseline_n} samples) "
          f"{1e3 * med['base']:8.1f} ms")
    print(f"  of (b), the LMI engine's solve (theorem1, median): {1e3 * solve_med:8.1f} ms; "
          f"the lab's own share (simulation + redraw) ≈ {1e3 * (med['b'] - solve_med):.0f} ms")
    print(f"  design verdicts met in (b): {statuses}")
    target = 0.5
    for k, name in (("a", "θ"), ("b", "design"), ("c", "repeat")):
        print(f"  target ≤ {target:g} s for {name:6s}: {'met' if med[k] <= target else 'NOT met'}")


if __name__ == "__main__":
    main()
