"""The Clarabel driver: :class:`LMIProblem` solves the conic data of :mod:`.conic` with a ladder of
Clarabel settings, sends every point to the numpy check and every infeasibility claim to the
Farkas check, and caches compiled problems per structure (:func:`get_problem`).

Implements the solves of (13)-(15), (19) and (25)-(27); the verdict is never the solver's word.
See docs/design.md for the pipeline and the numerics.
"""
from __future__ import annotations

import contextlib
import dataclasses
import time
from functools import lru_cache

import numpy as np

from ..building import AffineSystem
from .checker import MARGIN_TOL
from .conic import ConicForm
from .farkas import check_farkas
from .results import Certificate, Status
from .spec import LMISpec

__all__ = ["ATTEMPTS", "solver_settings", "run_clarabel", "LMIProblem", "get_problem"]

# Clarabel settings tried in turn until the numpy check decides. Iterative refinement costs
# about a third of the time and rarely changes the point; faer (supernodal) is 2-3x faster
# than qdldl here, which is the second opinion after numerical trouble. Each step rescues
# boxes the others do not (on chapter 3's slice, N_i = λ_i I reaches 1.9e4 with all three
# and 1.0e3 without the middle one), so all three are kept.
ATTEMPTS = (
    {"direct_solve_method": "faer", "max_threads": 1, "iterative_refinement_enable": False},
    {"direct_solve_method": "faer", "max_threads": 1},
    {"direct_solve_method": "qdldl", "max_threads": 1},
)

_EXTRA_SETTINGS: dict = {}


@contextlib.contextmanager
def solver_settings(**settings):
    """Extra Clarabel settings for every solve inside the ``with`` block (e.g. tighter tolerances).

    They apply on top of each step of the settings ladder, as keyword settings of
    :meth:`LMIProblem.solve` do, and are restored on exit. Used to check that a result does
    not depend on the solver's settings (tests/test_reproducible.py).
    """
    global _EXTRA_SETTINGS
    old = _EXTRA_SETTINGS
    _EXTRA_SETTINGS = {**old, **settings}
    try:
        yield
    finally:
        _EXTRA_SETTINGS = old


def run_clarabel(A, b, cones, q, n: int, settings: dict):
    """One Clarabel solve of min qᵀy s.t. b − A y ∈ cones (PSD blocks of size n); the solution object."""
    import clarabel
    import scipy.sparse as sp
    ccones = []
    for kind, dim in cones:
        if kind == "psd":
            ccones.append(clarabel.PSDTriangleConeT(n))
        elif kind == "nonneg":
            ccones.append(clarabel.NonnegativeConeT(dim))
        else:
            ccones.append(clarabel.SecondOrderConeT(dim))
    st = clarabel.DefaultSettings()
    st.verbose = False
    for k, v in settings.items():
        setattr(st, k, v)
    ny = A.shape[1]
    solver = clarabel.DefaultSolver(sp.csc_matrix((ny, ny)), q, sp.csc_matrix(A), b, ccones, st)
    return solver.solve()


class LMIProblem(ConicForm):
    """The LMIs (13)-(15) / (19) / (25)-(27) assembled for Clarabel directly, structure built once.

    Everything that does not depend on the box is computed at construction
    (:class:`~robsat_lib.stability.conic.ConicForm`); a re-solve for new bounds or M_a only
    contracts it with the vertex coordinates (a few milliseconds of numpy) and calls the solver.
    Compared with a cvxpy problem with Parameters (DPP), this skips the per-solve
    canonicalisation and gives us the conic data, which the independent check of an
    infeasibility certificate needs.

    Parameters
    ----------
    system : AffineSystem
    quadratic : bool
        One P (quadratic stability) instead of P(θ) affine.
    relax : bool, "scalar" or array of K λ_i (see :func:`robsat_lib.stability.aqs`)
    normalization : {"min_trace", "plain", "radius", "min_norm"}
    radius : float
        Feasibility radius R for ``"radius"`` (physical units of P).
    with_Ma : bool
        Whether the LMIs carry M_a (19)/(25).
    positivity : {"one", "all"}
        Impose (13) at one vertex (enough, see the package docstring) or at all 2^K.
    """

    def check_farkas(self, A, b, cones, z, lower=None, upper=None):
        """:func:`~robsat_lib.stability.farkas.check_farkas` for this problem's data: (ok, message)."""
        return check_farkas(A, b, cones, z, self.system.n, lower, upper, quadratic=self.quadratic)

    def solve(self, lower, upper, Ma=None, solver="CLARABEL", fallback=None, margin_tol=MARGIN_TOL,
              ma_margin=None, first_proof=False, converged_only=False, **settings) -> Certificate:
        """Solve for the box [lower, upper] (and M_a) and return a checked :class:`Certificate`.

        ``settings`` are Clarabel settings (e.g. ``max_iter``, ``tol_gap_rel``). ``solver`` must
        be "CLARABEL" and ``fallback`` is accepted for compatibility with
        ``CvxpyLMIProblem`` and ignored: trouble gives "inconclusive".
        ``ma_margin`` (default 1e-3) is ε of the strict (19)/(25), L + M̃_a ⪯ −ε‖M̃_a‖I: the
        slack demanded beyond M_a. A larger ε gives a larger P (so a smaller δ_max) but a
        numpy margin that floating point can still vouch for on very large boxes.
        A point that passes the check but comes from an unconverged solve is a proof, not
        necessarily the normalisation's optimum, so the other settings are tried first; with
        ``first_proof=True`` it is returned at once. With ``converged_only=True`` such points
        do not count at all: only a converged solve decides, so the verdict is a property of the
        normalisation's optimum (unique for ``"min_norm"``) rather than of where the solver
        happened to stop, whose margin can be twice the optimum's or less (searches use this).
        """
        if str(solver).upper() != "CLARABEL":
            raise ValueError(f"solver must be 'CLARABEL' for the direct formulation, got {solver!r}")
        ctx, early = self.begin(lower, upper, Ma, ma_margin)
        if early is not None:
            return early
        lo, up, cscale = ctx.lo, ctx.up, ctx.cscale
        A, b, cones = self.assemble(ctx.V, self.vertex_constants(ctx), cscale)
        tries, solver_time, last, unconverged = [], 0.0, None, None
        for opts in ATTEMPTS:
            opts = {**opts, **_EXTRA_SETTINGS, **settings}
            label = opts["direct_solve_method"] + ("" if opts.get("iterative_refinement_enable", True) else "-noIR")
            try:
                sol = run_clarabel(A, b, cones, self.q, self.system.n, opts)
            except Exception as exc:  # a solver crash is solver trouble, never a verdict
                tries.append(f"{label}: {exc}")
                continue
            status = str(sol.status)
            tries.append(f"{label}: {status}")
            solver_time += float(sol.solve_time)
            if status in ("PrimalInfeasible", "AlmostPrimalInfeasible"):
                ok, msg = self.check_farkas(A, b, cones, np.array(sol.z), lo, up)
                if ok:
                    return Certificate(status=Status.INFEASIBLE, P=None, margin=float("nan"), solver="CLARABEL",
                                       solve_time=time.perf_counter() - ctx.t0, method=ctx.method, lower=lo,
                                       upper=up, message="the solver's infeasibility certificate passed "
                                       "the numpy check (" + msg + ")", solver_time=solver_time)
                last = f"the solver reports infeasibility but its certificate fails our check ({msg})"
                continue
            x = np.array(sol.x)
            if not np.all(np.isfinite(x)):
                continue
            # whatever the status, the point is worth our own check: only the check certifies.
            # Not for "radius", whose scaling to R trusts the objective t = ‖x‖ of a converged solve.
            converged = status in ("Solved", "AlmostSolved")
            if not converged and self.normalization == "radius":
                last = f"Clarabel stopped with {status}"
                continue
            cert = self.finish(ctx, *self.matrices(x, cscale), "CLARABEL", solver_time,
                               float(sol.obj_val) * cscale, margin_tol,
                               objective_low=float(sol.obj_val_dual) * cscale if converged else None)
            if converged and cert.status in ("certified", "infeasible"):
                return dataclasses.replace(cert, message=cert.message + " (Clarabel " + "; ".join(tries) + ")")
            if cert.status == "certified" and unconverged is None and not converged_only:
                unconverged = cert      # a proof, but maybe not the normalisation's optimum: last resort
                if first_proof:
                    break
            last = cert.message
        if unconverged is not None:
            return dataclasses.replace(unconverged, message=unconverged.message + " (Clarabel " + "; ".join(tries)
                                       + "; a feasible point, not necessarily the optimum of the normalisation)")
        return self.inconclusive(ctx, "CLARABEL", "Clarabel returned " + "; ".join(tries)
                                 + (f" ({last})" if last else ""), solver_time=solver_time)


@lru_cache(maxsize=32)
def _problem(spec: LMISpec) -> LMIProblem:
    relax = {"none": False, "full": True, "scalar": "scalar"}.get(spec.relax_mode, spec.lam)
    return LMIProblem(spec.system, quadratic=spec.quadratic, relax=relax, normalization=spec.normalization,
                      radius=spec.radius, with_Ma=spec.with_Ma, positivity=spec.positivity)


def get_problem(system, quadratic=False, relax=True, normalization="min_trace", radius=1e9, with_Ma=False,
                positivity="one") -> LMIProblem:
    """The compiled :class:`LMIProblem` for this structure (cached: built once, re-solved after).

    A ``relax`` array whose length is not K is read as its first value for every θ_i.
    """
    if not isinstance(system, AffineSystem):
        raise TypeError(f"system must be an AffineSystem, got {type(system).__name__}")
    if not (relax is True or relax is False or isinstance(relax, str)):
        r = tuple(np.atleast_1d(np.asarray(relax, dtype=float)).tolist())
        relax = r if len(r) == system.K else tuple(np.full(system.K, r[0]).tolist())
    spec = LMISpec.build(system, quadratic, relax, normalization, float(radius), with_Ma, positivity)
    return _problem(spec)
