"""Chapters 2-4 (stability, relaxation, bang-bang): certificates and box searches on the building.

The slice of the building to (θ1, θ4) (:func:`slice_system`), the energy certificate, the
affine Lyapunov function P0 … PK on a box (:func:`aqs_lyapunov`, also the P of the
gain-scheduled law (12)), the multi-convexity condition (15) through the rank-one structure
and its two formulations, and the searches for the largest certified box (quadratic
stability, :func:`symmetric_quadratic_radius`; Table 1's search on a slice,
:func:`largest_upper`). Each search result is summarised by :func:`search_summary`, which
chapter 5's Table 1 shares.

See docs/design.md for the pipeline and the numerics.
"""
from __future__ import annotations

import numpy as np

from . import machine
from ..building import energy_eps as _energy_eps, energy_lyapunov as _energy_lyapunov
from ..cache import cached
from ..stability import SEARCH_MARGIN
from ..stability import rank_one_factors  # noqa: F401  (chapter 3 calls ex.rank_one_factors)

__all__ = ["slice_system", "energy_eps", "energy_lyapunov", "rank_one_factors", "aqs_lyapunov", "multiconvexity_report",
           "multiconvexity_formulations", "symmetric_quadratic_radius", "largest_upper", "search_summary"]


def _cert_dict(cert) -> dict:
    """The picklable essentials of a stability Certificate."""
    return {"status": cert.status, "P": cert.P, "N": cert.N, "margin": cert.margin,
            "method": cert.method, "message": cert.message, "solve_time": cert.solve_time}


@cached
def aqs_lyapunov(lower: float = -0.4, upper: float = 0.4, relax=True, Ma=None,
                 normalization: str = "min_trace", margin_tol: float | None = None) -> dict:
    """P0 … PK of an affine Lyapunov function on the box [lower, upper]^K (building of Section 5).

    Solves (13), (25)-(27) (``relax=True``, Remark 2) or (13)-(15) (``relax=False``), with
    M_a added as in (19)/(25) when ``Ma`` is given, and returns the checked certificate's
    essentials: ``status``, ``P`` (K+1, n, n), ``N``, ``margin``, ``method``, ``message``.
    Used for the gain-scheduled law (12) in chapter 5 and for Theorem 1 in chapter 6.
    ``margin_tol`` overrides the smallest normalised margin of the numpy check accepted as a
    proof (the engine's default when None): M_a = μ_a I is badly conditioned in the engine's
    scaled coordinates, and its certified margins are ~1e-10.
    """
    from ..stability import aqs
    Ma = None if Ma is None else (np.asarray(Ma, dtype=float) if np.ndim(Ma) else float(Ma))
    kw = {} if margin_tol is None else {"margin_tol": float(margin_tol)}
    cert = aqs(machine.current_building(), lower, upper, relax=relax, Ma=Ma, normalization=normalization, **kw)
    return _cert_dict(cert)


def search_summary(r) -> dict:
    """The picklable essentials of a :class:`robsat_lib.stability.BoxSearch`."""
    c = r.certificate
    n = len(r.steps)
    return {"upper": r.upper, "reported": r.reported, "lower": r.lower, "steps": list(r.steps), "n_solves": n,
            "elapsed": r.elapsed, "per_solve": r.elapsed / max(n, 1), "method": r.method,
            "margin_tol": r.margin_tol, "margin": float("nan") if c is None else float(c.margin)}


def slice_system(params=(0, 3)):
    """The building of Section 5 restricted to θ_i, i in ``params``: :meth:`~robsat_lib.building.AffineSystem.restrict`."""
    return machine.current_building().restrict(params)


def energy_eps(system=None, *, lower) -> float:
    """:func:`robsat_lib.building.energy_eps`: ε = ½ λ_min(M^{-1/2} C(θ̲) M^{-1/2}) in 1/s.

    Default system: the building of Section 5.
    """
    return _energy_eps(machine.current_building() if system is None else system, lower)


def energy_lyapunov(system=None, *, lower=None, eps=None, damping_term: bool = True) -> np.ndarray:
    """:func:`robsat_lib.building.energy_lyapunov` (default system: the building of Section 5).

    Give the box's lower bound ``lower`` (ε = ½ λ_min(M^{-1/2} C(θ̲) M^{-1/2})) or an explicit ``eps``.
    """
    return _energy_lyapunov(machine.current_building() if system is None else system,
                            lower=lower, eps=eps, damping_term=damping_term)


def multiconvexity_report(system, P, rank_rtol: float = 1e-9) -> dict:
    """(15) for each θ_i through the rank-one structure A_i = u vᵀ: C_i = A_iᵀP_i + P_iA_i = v wᵀ + w vᵀ.

    With w = P_i u the nonzero eigenvalues of C_i are vᵀw ± ‖v‖‖w‖, so C_i ⪰ 0 exactly when w is
    a non-negative multiple α_i v of v; C_i is then 2α_i v vᵀ, of rank one (or zero).

    Parameters
    ----------
    system : AffineSystem
        Every A_i must have rank one (:func:`rank_one_factors`).
    P : array_like, shape (K+1, n, n)
        P0 … PK (physical coordinates).
    rank_rtol : float
        Eigenvalues of C_i above ``rank_rtol``·max|eigenvalue| count towards its numerical rank.

    Returns
    -------
    dict of arrays, shape (K,)
        ``rank`` (numerical rank of C_i), ``lam_min``, ``lam_max`` (extreme eigenvalues of C_i
        by numpy), ``predicted_min``, ``predicted_max`` (vᵀw ∓ ‖v‖‖w‖), ``cos_wv`` (cosine of the
        angle between w and v, NaN if w = 0), ``alpha`` (vᵀw/‖v‖²) and ``rel_min`` (λ_min/max|λ|,
        0 when C_i = 0).
    """
    P = np.asarray(P, dtype=float)
    keys = ("rank", "lam_min", "lam_max", "predicted_min", "predicted_max", "cos_wv", "alpha", "rel_min")
    out = {k: [] for k in keys}
    for i, Ai in enumerate(system.A_i):
        u, v = rank_one_factors(Ai)
        w = P[i + 1] @ u
        C = Ai.T @ P[i + 1] + P[i + 1] @ Ai
        ev = np.linalg.eigvalsh(0.5 * (C + C.T))
        big = float(np.max(np.abs(ev)))
        nv, nw, vw = float(np.linalg.norm(v)), float(np.linalg.norm(w)), float(v @ w)
        out["rank"].append(int(np.sum(np.abs(ev) > rank_rtol * big)) if big > 0 else 0)
        out["lam_min"].append(float(ev[0]))
        out["lam_max"].append(float(ev[-1]))
        out["predicted_min"].append(vw - nv * nw)
        out["predicted_max"].append(vw + nv * nw)
        out["cos_wv"].append(vw / (nv * nw) if nw > 0 else float("nan"))
        out["alpha"].append(vw / nv ** 2)
        out["rel_min"].append(float(ev[0]) / big if big > 0 else 0.0)
    return {k: np.array(val) for k, val in out.items()}


@cached
def multiconvexity_formulations(boxes: tuple = ((-0.4, 0.4), (-0.99, 10.0), (-0.99, 50.0), (-0.99, 113.3)),
                                params: tuple | None = None) -> dict:
    """The unrelaxed LMIs (13)-(15) on each box, with (15) as a PSD cone and as linear equalities.

    The cone: :class:`robsat_lib.stability.CvxpyLMIProblem` (the readable cvxpy reference,
    A_iᵀP_i + P_iA_i ⪰ 0 imposed as written, Clarabel without a fallback). The equalities: the
    engine, :func:`robsat_lib.stability.aqs` with ``relax=False``, which solves (15) as
    P_i u = α_i v, α_i ≥ 0. Both verdicts come from the same numpy check.

    Returns
    -------
    dict
        ``rows``: one dict per box with ``lower``, ``upper`` and, for ``cone`` and ``equalities``,
        the ``status``, ``margin``, ``solver_time`` (s, the solver's own: for the equalities the
        time inside Clarabel's solve, for the cone form cvxpy's figure, which includes Clarabel's
        setup of a few ms) and ``message``;
        ``cone_P``: P0 … PK of the first box's cone solution (None if it was not certified).
    """
    from ..stability import CvxpyLMIProblem, aqs
    system = machine.current_building() if params is None else slice_system(params)
    cone = CvxpyLMIProblem(system, relax=False)
    rows, cone_P = [], None
    for k, (lo, up) in enumerate(boxes):
        row = {"lower": float(lo), "upper": float(up)}
        for name, cert in (("cone", cone.solve(lo, up, fallback=None)), ("equalities", aqs(system, lo, up, relax=False))):
            row[name] = {"status": cert.status, "margin": float(cert.margin), "solver_time": float(cert.solver_time),
                         "message": cert.message}
            if name == "cone" and k == 0 and cert.certified:
                cone_P = np.array(cert.P)
        rows.append(row)
    return {"rows": rows, "cone_P": cone_P}


@cached
def symmetric_quadratic_radius(params: tuple | None = None, rmin: float = 1e-4, rmax: float = 0.5,
                               rtol: float = 0.02, margin_tol: float = SEARCH_MARGIN) -> dict:
    """Largest r with quadratic stability certified on the box |θ_i| ≤ r (bisection, geometric).

    ``params`` selects a slice (see :func:`slice_system`); None means all six parameters.
    Every certificate must come from a converged solve with a check margin above ``margin_tol``.
    Returns ``radius`` (largest certified r), ``reported`` (radius rounded down to a power of ten), ``refused``
    (smallest r not certified) and ``steps``.
    """
    from ..reporting import floor_decade
    from ..stability import quadratic_stability
    system = machine.current_building() if params is None else slice_system(params)
    steps = []
    verdict = lambda r: quadratic_stability(system, -r, r, margin_tol=margin_tol, converged_only=True).status
    for r in (rmax, rmin):
        steps.append((r, verdict(r)))
    if steps[0][1] == "certified":
        return {"radius": rmax, "reported": floor_decade(rmax), "refused": float("nan"), "steps": steps}
    if steps[1][1] != "certified":
        return {"radius": float("nan"), "reported": float("nan"), "refused": rmin, "steps": steps}
    lo, hi = rmin, rmax
    while hi / lo - 1 > rtol:
        mid = float(np.sqrt(lo * hi))
        st = verdict(mid)
        steps.append((mid, st))
        lo, hi = (mid, hi) if st == "certified" else (lo, mid)
    return {"radius": lo, "reported": floor_decade(lo), "refused": hi, "steps": steps}


@cached
def largest_upper(params: tuple | None = None, lower: float = -0.99, method: str = "aqs", relax=False,
                  upper_bracket: tuple = (1.0, 1000.0), rtol: float = 1e-2, normalization: str = "min_trace",
                  fallback: str | None = None, margin_tol: float = SEARCH_MARGIN) -> dict:
    """Table 1's search (θ̲ fixed, largest certified θ̄) through :func:`robsat_lib.stability.largest_box`.

    ``params`` selects a slice (see :func:`slice_system`); None means the six-parameter building.
    ``relax`` is passed to :func:`robsat_lib.stability.aqs` (False: (13)-(15); True: (25)-(27);
    an array: N_i = λ_i I fixed). ``fallback`` is the engine's second solver (None: CLARABEL only; a
    failed solve then counts as "not certified" instead of costing a slow SCS run). ``margin_tol`` is
    the check margin each certificate must exceed (:data:`robsat_lib.stability.SEARCH_MARGIN`).
    Returns ``upper``, ``reported`` (rounded down to a power of ten), ``steps`` ((θ̄, verdict)
    pairs), ``n_solves``, ``elapsed`` (s, wall clock of the whole search), ``per_solve`` (s),
    ``method``, ``margin`` and ``margin_tol``.
    """
    from ..stability import largest_box
    system = machine.current_building() if params is None else slice_system(params)
    if not isinstance(relax, (bool, str)):
        relax = np.asarray(relax, dtype=float)
    r = largest_box(system, lower, method=method, relax=relax, upper_bracket=upper_bracket, rtol=rtol,
                    normalization=normalization, progress=False, fallback=fallback, margin_tol=margin_tol)
    return search_summary(r)
