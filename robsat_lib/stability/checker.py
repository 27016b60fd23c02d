"""The independent numpy check of a certificate (no solver is imported here).

:func:`check_certificate` proves (13), (14) or (19), and (15) or (25)-(27), on the whole box from
the matrices a solver returned; :func:`unstable_vertex` is the eigenvalue pre-check (a vertex
A(ω) that is not Hurwitz refutes every P); :func:`check_Ma` validates Theorem 1's M_a;
:func:`rank_one_factors` splits a rank-one A_i = u vᵀ (eq. (29)). The margins a proof needs are
:data:`MARGIN_TOL` and, for searched bounds, :data:`SEARCH_MARGIN`.
See docs/design.md for the pipeline and the numerics.
"""
from __future__ import annotations

import numpy as np

from ..building import AffineSystem, affine_P, check_box
from .results import CheckResult
from .scaling import scaling, symmetric_part

__all__ = ["check_certificate", "check_Ma", "rank_one_factors", "unstable_vertex", "MARGIN_TOL", "SEARCH_MARGIN"]

# Smallest normalised margin accepted as a proof. Each margin is an eigenvalue divided by
# the size of its own matrix; numpy's symmetric eigenvalues (and forming AᵀP + PA) are
# accurate to a few ulps of that size (≈ n·2.2e-16 ≈ 1e-15 for n = 6), so 1e-12 keeps a
# safety factor of about a thousand above rounding.
MARGIN_TOL = 1e-12
# Smallest margin a *searched* bound (largest_box: Table 1, the slice's reach, ...) must have.
# A relative change ε of m, k, c (or another machine's rounding in forming the data) changes the
# entries k/m, c/m of A0 and A_i by at most 2ε, so for a fixed Q it moves A(ω)ᵀQ + QA(ω) by at most
# 2‖ΔA‖‖Q‖ ≤ 4√n·ε‖A‖‖Q‖ = 2√n·ε·size: a size-relative margin moves by at most 2√6·ε ≈ 4.9ε. At 1e-9
# a certificate survives any change of the data up to 2e-10 (twice the 1e-10 that
# tests/test_reproducible.py applies), and it sits a thousand times above MARGIN_TOL.
SEARCH_MARGIN = 1e-9


def check_Ma(Ma, n: int) -> np.ndarray:
    """Validate the design matrix M_a of Theorem 1: symmetric positive definite (n, n).

    A scalar μ means μ·I; a length-n vector means diag. μ = 0 (or None) is allowed and
    means "no M_a" (the gain-scheduled case of Table 1).

    Raises
    ------
    ValueError
        Naming ``Ma`` when it has NaN, the wrong shape, is not symmetric or not positive definite.
    """
    if Ma is None:
        return np.zeros((n, n))
    M = np.asarray(Ma, dtype=float)
    if not np.all(np.isfinite(M)):
        raise ValueError(f"Ma contains NaN or inf: {Ma}")
    if M.ndim == 0:
        if M < 0:
            raise ValueError(f"Ma must be positive definite; scalar Ma={float(M)} < 0")
        return float(M) * np.eye(n)
    if M.ndim == 1:
        if M.shape != (n,):
            raise ValueError(f"Ma as a diagonal must have length {n}, got shape {M.shape}")
        M = np.diag(M)
    if M.shape != (n, n):
        raise ValueError(f"Ma must have shape ({n}, {n}), got {M.shape}")
    if not np.allclose(M, M.T, rtol=1e-12, atol=0):
        raise ValueError(f"Ma must be symmetric; max |Ma - Ma.T| = {np.max(np.abs(M - M.T)):.3g}")
    if np.any(M):
        lmin = np.linalg.eigvalsh(M).min()
        if not lmin > 0:
            raise ValueError(f"Ma must be positive definite; its smallest eigenvalue is {lmin:.3g}")
    return 0.5 * (M + M.T)



def check_certificate(system: AffineSystem, lower, upper, P, N=None, Ma=None) -> CheckResult:
    """Independent numpy check of (13)-(15), (19) or (25)-(27) on the box.

    Parameters
    ----------
    system : AffineSystem
    lower, upper : float or array_like, shape (K,)
    P : ndarray, shape (K+1, n, n) (P0 … PK) or (n, n) (quadratic stability), physical coordinates
    N : ndarray, shape (K, n, n), optional
        Relaxation matrices of (25)-(27); None means multi-convexity (15).
    Ma : ndarray (n, n), optional
        Design matrix of (19); None means (14).

    Returns
    -------
    CheckResult
        ``margin > 0`` proves: P(θ) ≻ 0 at every vertex and A(θ)ᵀP(θ) + P(θ)A(θ) + M_a ≺ 0 on
        the *whole* box. Violations of the non-strict (15)/(26)/(27) by ν_i are not ignored:
        g(θ) − Σν_i(θ_i−θ̲_i)(θ̄_i−θ_i)I is multi-convex, so they cost Σν_i w_i²/4 (w_i the
        box widths) and, for N_i ⪰ −η_i I, Σ η_i max(θ̲_i², θ̄_i²).
    """
    lo, up = check_box(lower, upper, system.K)
    sc = scaling(system)
    K, n = system.K, system.n
    P = np.asarray(P, dtype=float)
    if P.shape == (n, n):
        P = np.concatenate([P[None], np.zeros((K, n, n))])
    if P.shape != (K + 1, n, n) or not np.all(np.isfinite(P)):
        raise ValueError(f"P must be finite with shape ({K + 1}, {n}, {n}) or ({n}, {n}), got {P.shape}")
    Pt = sc.to_scaled(symmetric_part(P), time=False)
    Nt = None if N is None else sc.to_scaled(symmetric_part(np.asarray(N, dtype=float)), time=True)
    Mt = np.zeros((n, n)) if Ma is None else sc.to_scaled(check_Ma(Ma, n), time=True)
    V = system.vertices(lo, up)

    # multi-convexity (15) / (26) and (27)
    C = Pt[1:] @ sc.Ai
    C = C + np.swapaxes(C, -1, -2)
    if Nt is not None:
        C = C + Nt
    nu = np.maximum(0.0, -np.linalg.eigvalsh(C)[:, 0]) if K else np.zeros(0)
    eta = np.maximum(0.0, -np.linalg.eigvalsh(Nt)[:, 0]) if Nt is not None else np.zeros(K)
    # P(θ) itself is affine: only the part of P_i "seen" by the second derivative matters,
    # and for quadratic stability (P_i = 0) ν = 0 exactly.
    width = up - lo
    allowance = float(np.sum(nu * width ** 2 / 4) + np.sum(eta * np.maximum(lo ** 2, up ** 2)))

    Av = sc.A0[None] + np.tensordot(V, sc.Ai, axes=1)             # (V, n, n)
    Qv = affine_P(Pt, V)                                            # P(ω) at every vertex, (V, n, n)
    X = np.swapaxes(Av, -1, -2) @ Qv
    L = X + np.swapaxes(X, -1, -2) + Mt[None]
    size = 2 * np.linalg.norm(Av, 2, axis=(1, 2)) * np.linalg.norm(Qv, 2, axis=(1, 2)) + np.linalg.norm(Mt, 2)
    if Nt is not None:
        L = L + np.tensordot(V ** 2, Nt, axes=1)
        size = size + (V ** 2) @ np.linalg.norm(Nt, 2, axis=(1, 2))
    lmax = np.linalg.eigvalsh(L)[:, -1]
    # each vertex against its own size: rounding in forming and diagonalising L(ω) is a
    # few ulps of that size, so this is the margin that floating point can vouch for
    lyap = float(np.min(-(lmax + allowance) / np.maximum(size, 1e-300)))
    eq = np.linalg.eigvalsh(symmetric_part(Qv))
    pos = float(np.min(eq[:, 0] / np.maximum(np.abs(eq[:, -1]), 1e-300)))
    return CheckResult(margin=min(lyap, pos), lyapunov_margin=lyap, positivity_margin=pos,
                       convexity_violation=float(max(np.max(nu, initial=0.0), np.max(eta, initial=0.0))) + 0.0)


def rank_one_factors(Ai, rtol: float = 1e-12):
    """u, v with A_i = u vᵀ for a rank-one matrix (the form of every A_i of the building, eq. (29)).

    u is the column of A_i through its largest entry and v that entry's row divided by it, so
    exact zeros of A_i stay exact zeros of u and v.

    Raises
    ------
    ValueError
        If ``Ai`` is zero or not of rank one to the relative tolerance ``rtol``.
    """
    Ai = np.asarray(Ai, dtype=float)
    size = float(np.max(np.abs(Ai))) if Ai.size else 0.0
    if Ai.ndim != 2 or size == 0:
        raise ValueError(f"Ai must be a nonzero matrix, got shape {Ai.shape} with max |entry| {size}")
    r, c = np.unravel_index(np.argmax(np.abs(Ai)), Ai.shape)
    u, v = Ai[:, c].copy(), Ai[r, :] / Ai[r, c]
    err = float(np.max(np.abs(Ai - np.outer(u, v))))
    if err > rtol * size:
        raise ValueError(f"Ai is not of rank one: |Ai - u vᵀ| = {err:.3g} > {rtol:g}·{size:.3g}")
    return u, v


def unstable_vertex(system, V):
    """Index of a vertex whose A(ω) is not Hurwitz (max Re λ ≥ −1e-12·|A|), or None."""
    A = system.A0[None] + np.tensordot(V, system.A_i, axes=1)            # every vertex at once
    size = np.maximum(1.0, np.linalg.norm(A, "fro", axis=(1, 2)))         # ≥ the 2-norm: safe side
    bad = np.flatnonzero(np.linalg.eigvals(A).real.max(axis=1) >= -1e-12 * size)
    return int(bad[0]) if bad.size else None
