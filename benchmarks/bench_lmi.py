"""Benchmark: Theorem 1 re-solves (K = 6, 64 vertices, the paper's M_a), four ways, one run.

Each re-solve uses a slightly different box |θ_i| ≤ e (e = 0.4, 0.395, …), so nothing carries
over but the structure. Interleaved, box by box:

1. the library's re-solve: ``theorem1`` with the structure's Clarabel solver *updated* with the
   new box (``DefaultSolver.update``; the default);
2. the same with a new Clarabel solver for every box (``reuse=False``): the setup it skips;
3. the same LMIs as a cvxpy problem with Parameters, compiled once and re-solved
   (``CvxpyLMIProblem``, (15) as a PSD cone);
4. the straightforward code: a fresh cvxpy problem in physical units, built and solved each time.

For 1 and 2 each re-solve (the whole ``theorem1`` call) is split into setup (assembling and
scaling the conic data, building or updating the solver: ``Certificate.setup_time``), Clarabel's
iterations (``solver_time``) and the rest (validation, the eigenvalue pre-check, the numpy check
of the certificate, δ_max). Both sets of LMIs
are measured: Theorem 1's own (13), (15), (19) and Remark 2's (13), (25)-(27). The certificates
of 1 and 2 are printed side by side (they must be identical); ``--against REV`` adds those of
the library at an earlier git revision, computed in the same run. Then Table 1 (five μ_a rows,
bisection on θ̄ with θ̲ = −0.99) is timed end to end.

Targets (issue 14): setup ≤ 5 % of a re-solve; naive cvxpy ≥ 15× the re-solve.

Run: .venv/bin/python benchmarks/bench_lmi.py [--repeats 7] [--naive 3] [--no-table1] [--against a1e3f56]
"""
from __future__ import annotations

import argparse
import json
import statistics
import time

import cvxpy as cp
import numpy as np

from robsat_lib import PAPER_MA, theorem1, three_story

from _common import exported, load, machine_line, median_ms, run_against, timed

LMIS = {"exact": "Theorem 1, (13), (15), (19)", "relaxed": "Remark 2, (13), (25)-(27), N_i free"}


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


def boxes(repeats):
    return [round(0.4 - 0.005 * k, 4) for k in range(repeats)]


def certificates(repeats) -> dict:
    """{lmis: [(e, status, margin, δ_max), ...]} of the library on this path (for ``--against``)."""
    s = three_story()
    out = {}
    for lmis in LMIS:
        out[lmis] = []
        for e in boxes(repeats):
            d = theorem1(s, -e, e, PAPER_MA, lmis=lmis)
            out[lmis].append((e, str(d.status), float(d.certificate.margin), float(d.delta_max)))
    return out


def split(designs, wall):
    """Medians (ms) of the re-solve's wall time, its setup, Clarabel's iterations and the rest
    (pre-check, numpy check, δ_max, Python), and the median share of setup in a re-solve."""
    setup = [d.certificate.setup_time for d in designs]
    solver = [d.certificate.solver_time for d in designs]
    rest = [w - a - b for w, a, b in zip(wall, setup, solver)]
    return (median_ms(wall), median_ms(setup), median_ms(solver), median_ms(rest),
            statistics.median(a / w for a, w in zip(setup, wall)))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7, help="boxes re-solved each way")
    ap.add_argument("--naive", type=int, default=3, help="boxes solved by the naive fresh cvxpy code")
    ap.add_argument("--no-table1", action="store_true")
    ap.add_argument("--against", metavar="REV", help="also print the certificates of the library at git REV")
    ap.add_argument("--certificates-json", action="store_true", help=argparse.SUPPRESS)   # for --against
    args = ap.parse_args()
    if args.certificates_json:
        print(json.dumps(certificates(args.repeats)))
        return
    from robsat_lib.stability import CvxpyLMIProblem
    print(machine_line())
    s = three_story()
    earlier = None
    if args.against:
        with exported(args.against) as tree:
            earlier = run_against(tree, "bench_lmi.py", "--certificates-json", "--repeats", str(args.repeats))
    for lmis, label in LMIS.items():
        relax = lmis == "relaxed"
        theorem1(s, -0.4, 0.4, PAPER_MA, lmis=lmis)                  # structure and solver built (excluded)
        theorem1(s, -0.4, 0.4, PAPER_MA, lmis=lmis, reuse=False)
        cvx = CvxpyLMIProblem(s, relax=relax, with_Ma=True)
        cvx.solve(-0.4, 0.4, PAPER_MA)                               # first solve canonicalises (excluded)
        kept, new, t_kept, t_new, t_cvx, t_naive, naive_status = [], [], [], [], [], [], set()
        for k, e in enumerate(boxes(args.repeats)):
            t, d = timed(theorem1, s, -e, e, PAPER_MA, lmis=lmis); t_kept.append(t); kept.append(d)
            t, d = timed(theorem1, s, -e, e, PAPER_MA, lmis=lmis, reuse=False); t_new.append(t); new.append(d)
            t, _ = timed(cvx.solve, -e, e, PAPER_MA, fallback=None); t_cvx.append(t)
            if k < args.naive:
                t, st = timed(naive, s, -e, e, PAPER_MA, relax); t_naive.append(t); naive_status.add(st)
        mk, mn, mc, mv = (median_ms(x) for x in (t_kept, t_new, t_cvx, t_naive))
        print(f"\n{label}: {args.repeats} boxes |θ_i| ≤ {boxes(args.repeats)[0]} … {boxes(args.repeats)[-1]}; {load()}")
        print("  theorem1 re-solve, median ms     wall   setup  Clarabel   rest   setup share")
        for name, ds, ts in (("solver updated (library)", kept, t_kept), ("new solver every box", new, t_new)):
            w, a, b, r, share = split(ds, ts)
            print(f"    {name:26s} {w:8.1f} {a:7.2f} {b:8.1f} {r:7.2f}   {100 * share:5.1f} %")
        print(f"  cvxpy Parameters, compiled once:   {mc:8.1f} ms")
        print(f"  naive fresh cvxpy build + solve:   {mv:8.1f} ms ({len(t_naive)} boxes; statuses {sorted(naive_status, key=str)})")
        share = split(kept, t_kept)[-1]
        print(f"  ratio new-solver / library re-solve:   {mn / mk:5.2f}x")
        print(f"  ratio compiled cvxpy / library:        {mc / mk:5.1f}x")
        print(f"  ratio naive cvxpy / library:           {mv / mk:5.1f}x   (target >= 15: {'met' if mv / mk >= 15 else 'NOT met'})")
        print(f"  setup share of the library re-solve:   {100 * share:5.1f} %  (target <= 5 %: {'met' if share <= 0.05 else 'NOT met'})")
        print("  certificates (status, margin, δ_max), library | new solver" + (f" | at {args.against}" if earlier else ""))
        for k, (a, b) in enumerate(zip(kept, new)):
            same = (a.status == b.status and a.certificate.margin == b.certificate.margin
                    and a.delta_max == b.delta_max and np.array_equal(a.P, b.P))
            row = (f"    e = {boxes(args.repeats)[k]:<6g} {a.status} {a.certificate.margin:.4g} {a.delta_max:.5g} | "
                   f"{'identical' if same else 'DIFFERENT: ' + f'{b.status} {b.certificate.margin:.4g} {b.delta_max:.5g}'}")
            if earlier:
                _, st, m, dm = earlier[lmis][k]
                row += f" | {st} {m:.4g} {dm:.5g}"
            print(row)
    if not args.no_table1:
        from robsat_lib.experiments import PAPER
        from robsat_lib.synthesis import bounds_table
        t0 = time.perf_counter()
        rows = bounds_table(s, progress=False)
        total = time.perf_counter() - t0
        print(f"\nTable 1, exact LMIs, min-trace P, five rows: {total:.1f} s in all; {load()}")
        for (mu, r), paper in zip(rows, PAPER["table1"]["upper"]):
            print(f"  μ_a = {mu:5g}: θ̄ = {r.upper:7.2f} (paper {paper:g}), {len(r.steps)} solves, {r.elapsed:.1f} s")


if __name__ == "__main__":
    main()
