"""The public verdicts: :func:`quadratic_stability` (one P, the vertex form of (13)-(14) with
P_i = 0) and :func:`aqs` (Definition 1 via (13)-(15), with M_a (19), or relaxed (25)-(27)).

Each builds (or takes from the cache) the :class:`~robsat_lib.stability.LMIProblem` of its
structure and solves it for the box.
See docs/design.md for the pipeline and the numerics.
"""
from __future__ import annotations

import numpy as np

from ..building import AffineSystem
from .checker import check_Ma
from .driver import get_problem
from .results import Certificate

__all__ = ["quadratic_stability", "aqs"]


def quadratic_stability(system: AffineSystem, lower, upper, normalization="min_trace", radius=1e9,
                        solver="CLARABEL", **kw) -> Certificate:
    """Quadratic stability on the box: one P ≻ 0 with A(ω)ᵀP + PA(ω) ≺ 0 at every vertex.

    Parameters
    ----------
    system : AffineSystem
    lower, upper : float or array_like, shape (K,)
        The parameter box (3).
    normalization : {"min_trace", "plain", "radius", "min_norm"}
        How strictness is imposed (package docstring).

    Returns
    -------
    Certificate
        ``P`` has shape (n, n), physical coordinates.

    References
    ----------
    Section 2 (the classical test AQS improves on); vertex conditions as in (13)-(14) with P_i = 0.
    """
    prob = get_problem(system, quadratic=True, normalization=normalization, radius=radius)
    return prob.solve(lower, upper, solver=solver, **kw)


def aqs(system: AffineSystem, lower, upper, relax=True, Ma=None, normalization="min_trace", radius=1e9,
        solver="CLARABEL", positivity="one", **kw) -> Certificate:
    """Affine quadratic stability (Definition 1) via vertex LMIs and multi-convexity.

    Parameters
    ----------
    system : AffineSystem
    lower, upper : float or array_like, shape (K,)
    relax : bool, "scalar" or array_like (K,)
        False: exactly (13)-(15). True: (13), (25)-(27) with N_i ⪰ 0 decision matrices.
        "scalar": N_i = λ_i I, λ_i ≥ 0 decided by the solver. Array: N_i = λ_i I fixed
        (physical units) — Remark 2's "simple remedy".
    Ma : array_like (n, n), scalar or None
        Adds M_a as in (19)/(25) (Theorem 1); None for plain AQS.
    normalization : {"min_trace", "plain", "radius", "min_norm"}
    radius : float
        Feasibility radius R (only for ``normalization="radius"``).

    Returns
    -------
    Certificate
        ``P`` of shape (K+1, n, n): P0 … PK in physical coordinates.

    References
    ----------
    Eqs. (5)-(8), (13)-(15), (19), (25)-(27).
    """
    M = check_Ma(Ma, system.n)
    prob = get_problem(system, quadratic=False, relax=relax, normalization=normalization, radius=radius,
                       with_Ma=bool(np.any(M)), positivity=positivity)
    return prob.solve(lower, upper, Ma=M if np.any(M) else None, solver=solver, **kw)
