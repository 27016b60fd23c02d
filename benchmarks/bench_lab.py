"""Lab latency benchmark: slider assignment → figure, table and status updated, from Python.

Drives a :class:`robsat_lib.lab.Lab` the way a student does, by setting ``slider.value``, and
times the synchronous callback (re-solve if needed, re-simulate, redraw the SVG figure, the
peak table and the status line). Three kinds of change, each on settings not seen before
unless stated:

(a) a θ slider (the actual building): three simulations (no control, LQR, robust law) and the
    redraw, no solve;
(b) θ_e or μ_a (the design): one Theorem 1 solve (the engine's conic problem, structure built
    once, its Clarabel solver updated) + one simulation + the redraw;
(c) a setting seen before: cache hit, redraw only.

The naive baseline is a callback without any of the lab's machinery: on every change it builds a
fresh cvxpy problem of the same LMIs (``stability.CvxpyLMIProblem``: build + canonicalise + solve),
computes δ_max and runs the three simulations. Both run in this process, one after the other.
The lab's design cache on disk is bypassed (its designer solves every time) so (b) measures a
real solve. Browser rendering and widget traffic are not included (see tests/test_browser_lab.py
for the page).

``--against REV`` measures (a), (b) and (c) again with the library as it was at git revision REV
(exported to a temporary directory, run in a subprocess right after this one's), so that the
ratio "now / then" comes from one run on one machine. Issue 14's target: (a) ≤ 1/3 of then.

``--lmis`` picks the lab's LMIs ("exact": Theorem 1's (13), (15), (19), the default; "relaxed":
Remark 2's (13), (25)-(27)); the baseline solves the same LMIs.

Run:  .venv/bin/python benchmarks/bench_lab.py [--n 15] [--baseline-n 3] [--lmis exact] [--against a1e3f56]
"""
from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

from robsat_lib import lab as L
from robsat_lib.stability import CvxpyLMIProblem as FreshProblem   # the baseline: cvxpy from scratch

from _common import exported, load, machine_line, median_ms, run_against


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


def build_lab(lmis):
    t0 = time.perf_counter()
    lab = L.Lab(designer=solving_designer, normalization="min_trace", lmis=lmis)   # paper's design
    return lab, time.perf_counter() - t0


def measure_moves(lab, n):
    """Timings (s) of n changes of each kind (a), (b), (c), and the median Theorem 1 solve time.

    Uses only what the lab offered before issue 14 too (sliders, history, designs), so that
    ``--against`` can run it on an older library.
    """
    lab.theta[0].value = 0.05             # warm-up: one change of each kind
    lab.mu_a.value = 10 ** 5.5
    a = []
    for k in range(n):                    # (a) θ: fresh plant values each time
        slider = lab.theta[k % 6]
        a.append(timed(lambda: setattr(slider, "value", round(0.1 + 0.05 * (k // 6) + 0.01 * k, 2))))
        assert lab.history[-1][0] == "cache" and lab.design.status in L.STATUS_COLORS
    solves_before = lab.n_solves
    b = []                                # (b) θ_e / μ_a: fresh design inputs each time (alternating)
    exps = [4.0, 4.25, 4.5, 4.75, 5.0, 5.25, 5.75, 6.0, 6.25, 6.5, 6.75, 7.0]
    for k in range(n):
        if k % 2:
            b.append(timed(lambda: setattr(lab.theta_e, "value", [0.3, 0.35, 0.45, 0.5, 0.25, 0.2][k // 2 % 6])))
        else:
            b.append(timed(lambda: setattr(lab.mu_a, "value", 10 ** exps[k // 2 % len(exps)])))
        assert lab.history[-1][0] == "solve"
    assert lab.n_solves - solves_before == n
    solve = statistics.median([lab._designs[key].solve_time for key in list(lab._designs)[-n:]])
    c = []                                # (c) one slider toggled between two cached settings
    lab.set(theta_e=0.3)
    lab.set(theta_e=0.4)
    for k in range(n):
        c.append(timed(lambda: setattr(lab.theta_e, "value", (0.3, 0.4)[k % 2])))
        assert lab.history[-1][0] == "cache"
    statuses = sorted({lab._designs[key].status for key in lab._designs})
    return {"a": a, "b": b, "c": c, "solve": solve, "statuses": statuses}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=15, help="samples per kind of change")
    ap.add_argument("--baseline-n", type=int, default=3, help="samples of the naive baseline")
    ap.add_argument("--lmis", choices=list(L.LMI_LABELS), default="exact", help="the lab's LMIs")
    ap.add_argument("--against", metavar="REV", help="also measure the lab of git revision REV")
    ap.add_argument("--moves-json", action="store_true", help=argparse.SUPPRESS)    # for --against
    args = ap.parse_args()
    if args.moves_json:
        lab, _ = build_lab(args.lmis)
        print(json.dumps(measure_moves(lab, args.n)))
        return

    print(machine_line())
    lab, t_build = build_lab(args.lmis)
    print(f"lab built in {t_build:.2f} s (first compile of the LMI problem, LQR, numba); "
          f"opening design: {lab.design}; LMIs: {L.LMI_LABELS[args.lmis]}")
    now = measure_moves(lab, args.n)
    load_now = load()
    base = []
    for k in range(args.baseline_n):      # naive baseline: fresh build + solve + three simulations
        Ma = tuple(10 ** (4 + 0.5 * k) * d for d in L.MA_SHAPES["paper"])
        base.append(timed(lambda: naive_update(lab, (0.1 * k,) * 6, 0.4, Ma, lmis=args.lmis)))
    then = None
    if args.against:
        with exported(args.against) as tree:
            then = run_against(tree, "bench_lab.py", "--moves-json", "--n", str(args.n), "--lmis", args.lmis)
        load_then = load()

    med = {k: statistics.median(now[k]) for k in "abc"}
    mb = statistics.median(base)
    print(f"\nmedian latency, slider assignment → figure/table/status updated ({args.n} samples each; {load_now}):")
    print(f"  (a) θ change (3 simulations + redraw)  {1e3 * med['a']:8.1f} ms   baseline/lab = {mb / med['a']:7.1f}x")
    print(f"  (b) θ_e / μ_a change (re-solve)        {1e3 * med['b']:8.1f} ms   baseline/lab = {mb / med['b']:7.1f}x")
    print(f"  (c) repeated setting (cache)           {1e3 * med['c']:8.1f} ms   baseline/lab = {mb / med['c']:7.1f}x")
    print(f"  naive baseline (fresh cvxpy build + solve + 3 simulations, {args.baseline_n} samples) {1e3 * mb:8.1f} ms")
    print(f"  of (b), the LMI engine's solve (theorem1, median): {1e3 * now['solve']:8.1f} ms; "
          f"the lab's own share (simulation + redraw) ≈ {1e3 * (med['b'] - now['solve']):.0f} ms")
    print(f"  design verdicts met in (b): {now['statuses']}")
    if then is not None:
        tm = {k: statistics.median(then[k]) for k in "abc"}
        print(f"\nthe same moves with the library at {args.against} (measured right after, {load_then}):")
        for k, name in (("a", "(a) θ change"), ("b", "(b) θ_e / μ_a change"), ("c", "(c) repeated setting")):
            print(f"  {name:24s} {1e3 * tm[k]:8.1f} ms then, {1e3 * med[k]:8.1f} ms now: now/then = {med[k] / tm[k]:5.2f}")
        print(f"  of (b) then, the LMI engine's solve: {1e3 * then['solve']:8.1f} ms; verdicts {then['statuses']}")
        print(f"  target (a) now ≤ 1/3 of then: {'met' if med['a'] <= tm['a'] / 3 else 'NOT met'}")
    target = 0.5
    for k, name in (("a", "θ"), ("b", "design"), ("c", "repeat")):
        print(f"  target ≤ {target:g} s for {name:6s}: {'met' if med[k] <= target else 'NOT met'}")


if __name__ == "__main__":
    main()
