"""Benchmark: Theorem 1 (K = 6, 64 vertices, the paper's M_a on |θ_i| ≤ 0.4), three ways, one run.

1. the library: conic data assembled once per structure, Clarabel called directly (``theorem1``);
   for the exact LMIs (13), (15), (19), (15) is solved as linear equalities (rank-one A_i);
2. the same LMIs as a cvxpy problem with Parameters, compiled once and re-solved (``CvxpyLMIProblem``,
   (15) as a PSD cone);
3. the straightforward code: a fresh cvxpy problem in physical units built and solved each time.

Each re-solve uses a slightly different box, so nothing is reused but the structure. Both sets of
LMIs are measured: Theorem 1's own (13), (15), (19) and Remark 2's (13), (25)-(27). Then Table 1
(five μ_a rows, bisection on θ̄ with θ̲ = −0.99) is timed end to end.
Run: .venv/bin/python benchmarks/bench_lmi.py [repeats] [--no-table1]
"""
import os
import platform
import statistics
import sys
import time

import cvxpy as cp
import numpy as np

from robsat_lib import three_story, theorem1, PAPER_MA
from robsat_lib.stability import CvxpyLMIProblem
from robsat_lib.synthesis import bounds_table
from robsat_lib.experiments import PAPER


def naive(system, lo, up, Ma, relax):
    """Fresh problem each time, physical coordinates, (13) at every vertex; (15), (19) or (25)-(27)."""
    n, K = system.n, system.K
    P = [cp.Variable((n, n), symmetric=True) for _ in range(K + 1)]
    N = [cp.Variable((n, n), symmetric=True) for _ in range(K)] if relax else [0] * K
    cons = []
    for w in system.vertices(lo, up):
        A = system.A(w)
        Pw = P[0] + sum(w[i] * P[i + 1] for i in range(K))
        cons += [Pw >> np.eye(n), A.T @ Pw + Pw @ A + Ma + sum(w[i] ** 2 * N[i] for i in range(K)) << 0]
    for i in range(K):
        cons += [system.A_i[i].T @ P[i + 1] + P[i + 1] @ system.A_i[i] + N[i] >> 0]
        if relax:
            cons += [N[i] >> 0]
    prob = cp.Problem(cp.Minimize(0), cons)
    try:
        prob.solve(solver="CLARABEL")
    except cp.error.SolverError:
        pass
    return prob.status


def timed(f, repeats):
    out = []
    for k in range(repeats):
        t = time.perf_counter()
        r = f(0.4 - 0.005 * k)
        out.append((time.perf_counter() - t, r))
    return [t for t, _ in out], [r for _, r in out]


def main(repeats=7, table1=True):
    s = three_story()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores; load average {os.getloadavg()[0]:.2f}")
    for relax in (False, True):
        theorem1(s, -0.4, 0.4, PAPER_MA, relax=relax)  # structure built once (excluded)
        fast, designs = timed(lambda e: theorem1(s, -e, e, PAPER_MA, relax=relax), repeats)
        status = {d.status for d in designs}
        clar = statistics.median(d.certificate.solver_time for d in designs)
        t0 = time.perf_counter()
        cvx = CvxpyLMIProblem(s, relax=relax, with_Ma=True)
        t_compile = time.perf_counter() - t0
        cvx.solve(-0.4, 0.4, PAPER_MA)  # first solve canonicalises (excluded)
        mid, _ = timed(lambda e: cvx.solve(-e, e, PAPER_MA, fallback=None), max(3, repeats // 2))
        label = "Remark 2, (13), (25)-(27), N_i free" if relax else "Theorem 1, (13), (15), (19)"
        mf, mm = statistics.median(fast), statistics.median(mid)
        print(f"\n{label}:")
        print(f"  library re-solve (direct Clarabel): median {mf:.3f} s, Clarabel's own {clar:.3f} s, statuses {status}")
        print(f"  cvxpy Parameters, compiled once:    median {mm:.3f} s (build {t_compile:.2f} s excluded)")
        slow, st = timed(lambda e: naive(s, -e, e, PAPER_MA, relax), 3)
        ms = statistics.median(slow)
        print(f"  naive fresh cvxpy build + solve:    median {ms:.3f} s (statuses {set(st)})")
        print(f"  ratio naive / library:              {ms / mf:.1f}x")
        print(f"  ratio compiled cvxpy / library:     {mm / mf:.1f}x")
    if table1:
        t0 = time.perf_counter()
        rows = bounds_table(s, progress=False)
        total = time.perf_counter() - t0
        print(f"\nTable 1, exact LMIs, min-trace P, five rows: {total:.1f} s in all")
        for (mu, r), paper in zip(rows, PAPER["table1"]["upper"]):
            print(f"  μ_a = {mu:5g}: θ̄ = {r.upper:7.2f} (paper {paper:g}), {len(r.steps)} solves, {r.elapsed:.1f} s")


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    main(int(args[0]) if args else 7, table1="--no-table1" not in sys.argv)
