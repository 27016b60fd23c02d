"""The cvxpy reference formulation of the LMIs (13)-(15), (19), (25)-(27), with (15) as a PSD cone.

The readable reference and the benchmarks' baseline; the library solves with
:class:`~robsat_lib.stability.LMIProblem`. This is the only module of the package that imports
cvxpy, and nothing imports it unless ``CvxpyLMIProblem`` is asked for.
See docs/design.md for the pipeline and the numerics.
"""
from __future__ import annotations

import warnings

import cvxpy as cp
import numpy as np

from ..building import AffineSystem
from .checker import MARGIN_TOL
from .results import Certificate
from .spec import LMIFormulation

__all__ = ["CvxpyLMIProblem"]


class CvxpyLMIProblem(LMIFormulation):
    """The same LMIs as :class:`~robsat_lib.stability.LMIProblem`, as a cvxpy problem with Parameters (DPP).

    Kept as the readable reference formulation and as the baseline of the benchmarks;
    :class:`~robsat_lib.stability.LMIProblem` (Clarabel directly) is what the library uses.

    Built once per structure and re-solved for new box bounds and M_a with :meth:`solve`.
    Every product in the problem is parameter × variable (DPP): each vertex ω has its own
    variable Q_ω, tied to the vertex coordinates (parameters) by Q_ω = P0 + Σ ω_i P_i.
    The parameters are those of :class:`~robsat_lib.stability.LMIProblem`.
    """

    def __init__(self, system: AffineSystem, quadratic=False, relax=True, normalization="min_trace",
                 radius=1e9, with_Ma=False, positivity="one"):
        super().__init__(system, quadratic, relax, normalization, radius, with_Ma, positivity)
        K, n, sc = system.K, system.n, self.sc
        nP = 1 if quadratic else K + 1
        nN = K if self.relax_mode == "full" else 0
        nV = 2 ** K
        self.nP, self.nN, self.nV = nP, nN, nV
        self.Pv = [cp.Variable((n, n), symmetric=True, name=f"P{j}") for j in range(nP)]
        self.Nv = [cp.Variable((n, n), symmetric=True, name=f"N{i + 1}") for i in range(nN)]
        self.lamv = cp.Variable(K, nonneg=True, name="lambda") if self.relax_mode == "scalar" else None
        # per-vertex Q_ω = P(ω) keeps every product parameter × variable and the data sparse
        self.Om = cp.Parameter((nV, K), name="omega")
        self.Om2 = cp.Parameter((nV, K), name="omega2")
        self.C = cp.Parameter((nV * n, n), name="C")          # constant part per vertex (M_a, fixed N)
        I = np.eye(n)
        cons = []
        self.Qv = []
        for v in range(nV):
            if quadratic:
                Q = self.Pv[0]
                Lv = sc.A0.T @ Q + Q @ sc.A0
                for i in range(K):
                    Lv = Lv + self.Om[v, i] * (sc.Ai[i].T @ Q + Q @ sc.Ai[i])
            else:
                Q = cp.Variable((n, n), symmetric=True, name=f"Q{v}")
                cons.append(Q == self.Pv[0] + sum(self.Om[v, j] * self.Pv[j + 1] for j in range(K)))
                Lv = sc.A0.T @ Q + Q @ sc.A0
                for i in range(K):
                    Lv = Lv + self.Om[v, i] * (sc.Ai[i].T @ Q + Q @ sc.Ai[i])
                if self.relax_mode == "full":
                    Lv = Lv + sum(self.Om2[v, i] * self.Nv[i] for i in range(K))
                elif self.relax_mode == "scalar":
                    Lv = Lv + (self.Om2[v, :] @ self.lamv) * I
            self.Qv.append(Q)
            Lv = Lv + self.C[v * n:(v + 1) * n, :]
            cons.append(-Lv >> 0)
        for Q in (self.Qv if positivity == "all" else self.Qv[:1]):
            cons.append(Q >> 0)
        if not quadratic:  # (15) / (26), (27)
            for i in range(K):
                Ci = sc.Ai[i].T @ self.Pv[i + 1] + self.Pv[i + 1] @ sc.Ai[i]
                if self.relax_mode == "full":
                    Ci = Ci + self.Nv[i]
                    cons.append(self.Nv[i] >> 0)
                elif self.relax_mode == "scalar":
                    Ci = Ci + self.lamv[i] * I
                elif self.relax_mode == "fixed":
                    Ci = Ci + self.lam[i] * (np.diag(sc.s ** 2) / sc.w)
                cons.append(Ci >> 0)
        if normalization in ("radius", "min_norm"):
            # the smallest decision vector, measured as LMI Lab measures it: ‖(P0…PK, N1…NK)‖_F
            # in physical coordinates (P_phys = T⁻¹ P̃ T⁻¹, N_phys = ω_t T⁻¹ Ñ T⁻¹)
            Wm = 1.0 / np.outer(sc.s, sc.s)
            blocks = [cp.multiply(Wm, p) for p in self.Pv] + [cp.multiply(Wm * sc.w, q) for q in self.Nv]
            if self.lamv is not None:
                blocks.append(cp.reshape(self.lamv * (sc.w * np.linalg.norm(1.0 / sc.s ** 2)), (K, 1), order="F"))
            obj = cp.Minimize(cp.norm(cp.vstack([cp.vec(b, order="F") for b in blocks]), 2))
        elif normalization == "min_trace":
            obj = cp.Minimize(cp.trace(self.Pv[0]))
        else:
            obj = cp.Minimize(0)
        self.problem = cp.Problem(obj, cons)
        assert self.problem.is_dcp(dpp=True)

    def _set(self, lo, up, Mt):
        sc, n, K = self.sc, self.system.n, self.system.K
        V = self.system.vertices(lo, up)
        C = np.broadcast_to(Mt, (self.nV, n, n)).copy()
        if self.relax_mode == "fixed":
            C = C + (V ** 2 @ self.lam)[:, None, None] * (np.diag(sc.s ** 2) / sc.w)[None]
        self.Om.value = V
        self.Om2.value = V ** 2
        self.C.value = C.reshape(self.nV * n, n)
        return V

    def solve(self, lower, upper, Ma=None, solver="CLARABEL", fallback="SCS", margin_tol=MARGIN_TOL,
              ma_margin=None, **solver_opts) -> Certificate:
        """Solve for the box [lower, upper] (and M_a) and return a checked :class:`Certificate`.

        A solver's claim of infeasibility is not checked here (cvxpy hides the conic data), so
        it gives "inconclusive"; :class:`~robsat_lib.stability.LMIProblem` checks such claims.
        """
        sc, n = self.sc, self.system.n
        ctx, early = self.begin(lower, upper, Ma, ma_margin)
        if early is not None:
            return early
        cscale = ctx.cscale
        self._set(ctx.lo, ctx.up, ctx.Cbase)
        tried, last_msg = [], ""
        solver_time = float("nan")
        for name in [solver] + ([fallback] if fallback else []):
            tried.append(name)
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    opts = solver_opts if name == solver else {"time_limit_secs": 10.0, "eps_abs": 1e-9, "eps_rel": 1e-9}
                    self.problem.solve(solver=name, **opts)
            except cp.error.SolverError as exc:
                last_msg = f"{name} failed: {exc}"
                continue
            st = self.problem.status
            stats = self.problem.solver_stats
            solver_time = getattr(stats, "solve_time", float("nan")) if stats else float("nan")
            if st != cp.OPTIMAL:
                last_msg = f"{name} returned status {st!r}" + (" (not independently checked)"
                                                              if st == cp.INFEASIBLE else "")
                continue
            P = np.array([p.value for p in self.Pv]) * cscale
            N = None
            if self.relax_mode == "full":
                N = np.array([q.value for q in self.Nv]) * cscale
            elif self.relax_mode == "scalar":
                N = np.maximum(self.lamv.value, 0)[:, None, None] * np.eye(n)[None] * cscale
            elif self.relax_mode == "fixed":
                N = self.lam[:, None, None] * np.diag(sc.s ** 2)[None] / sc.w
            Pphys = sc.to_physical(P)
            Nphys = None if N is None else sc.to_physical(N, time=True)
            if self.quadratic:
                Pphys = Pphys[0]
            return self.finish(ctx, Pphys, Nphys, name, solver_time, float(self.problem.value) * cscale, margin_tol)
        return self.inconclusive(ctx, "+".join(tried), last_msg, solver_time=solver_time)
