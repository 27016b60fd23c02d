"""Benchmark: Theorem 1 (K = 6, 64 vertices) re-solved on the compiled problem vs a fresh naive cvxpy problem.

Run: .venv/bin/python benchmarks/bench_lmi.py [repeats]
Prints medians (s) and the ratio, both measured in this run, and Clarabel's own solve time.
"""
import statistics
import sys
import time

import cvxpy as cp
import numpy as np

from robsat_lib import three_story, theorem1, PAPER_MA


def naive(system, lo, up, Ma):
    """Fresh problem each time, physical coordinates, (13) at every vertex, (25)-(27): the straightforward code."""
    n, K = system.n, system.K
    P = [cp.Variable((n, n), symmetric=True) for _ in range(K + 1)]
    N = [cp.Variable((n, n), symmetric=True) for _ in range(K)]
    cons = []
    for w in system.vertices(lo, up):
        A = system.A(w)
        Pw = P[0] + sum(w[i] * P[i + 1] for i in range(K))
        cons += [Pw >> np.eye(n), A.T @ Pw + Pw @ A + Ma + sum(w[i] ** 2 * N[i] for i in range(K)) << 0]
    for i in range(K):
        cons += [system.A_i[i].T @ P[i + 1] + P[i + 1] @ system.A_i[i] + N[i] >> 0, N[i] >> 0]
    prob = cp.Problem(cp.Minimize(0), cons)
    try:
        prob.solve(solver="CLARABEL")
    except cp.error.SolverError:
        pass
    return prob.status


def main(repeats=5):
    s = three_story()
    theorem1(s, -0.4, 0.4, PAPER_MA)  # compile once
    fast, clar = [], []
    for k in range(repeats):
        e = 0.4 - 0.01 * k
        t = time.perf_counter(); d = theorem1(s, -e, e, PAPER_MA); fast.append(time.perf_counter() - t)
        clar.append(d.certificate.solver_time)
    slow = []
    for k in range(max(2, repeats // 2)):
        t = time.perf_counter(); st = naive(s, -0.4, 0.4, PAPER_MA); slow.append(time.perf_counter() - t)
    mf, ms = statistics.median(fast), statistics.median(slow)
    print(f"theorem1 re-solve (compiled, K=6): median {mf:.3f} s   Clarabel's own solve time median {statistics.median(clar):.3f} s")
    print(f"naive fresh cvxpy build+solve:     median {ms:.3f} s   (last status {st})")
    print(f"ratio naive / compiled:            {ms / mf:.2f}x")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 5)
