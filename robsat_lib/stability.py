"""Robust-stability certificates for A(θ) = A0 + Σ θ_i A_i on a parameter box.

Implements Section 2 and the LMIs of Sections 3-4 of Lim, Park & Moon:

* quadratic stability: one P ≻ 0 with A(ω)ᵀP + PA(ω) ≺ 0 at every vertex ω;
* affine quadratic stability (Definition 1, eqs. (5)-(8)) through the vertex
  conditions (13)-(14) and the multi-convexity constraints (15) — ``relax=False``;
* the relaxation of Remark 2, eqs. (25)-(27), with N_i ⪰ 0 decision matrices
  (``relax=True``), N_i = λ_i I with λ_i ≥ 0 decision scalars (``relax="scalar"``)
  or N_i = λ_i I with λ_i fixed (``relax=<array of K floats>``, physical units);
* the same LMIs with the design matrix M_a of Theorem 1, eq. (19) / (25);
* :func:`largest_box`: the largest certified upper bound θ̄ by bisection (Table 1).

Numerics (see DESIGN.md, "Numerics that matter")

* **Scaling.** The state is scaled by a diagonal T (``scipy.linalg.matrix_balance``
  of |A0| + Σ|A_i|; for the building this multiplies displacements by ≈ a natural
  frequency) and time by 1/ω_t (ω_t the spectral radius of the balanced A0). Every LMI
  X ≻ 0 is solved as the congruent T X T / ω_t ≻ 0, which is equivalent; P is returned
  in physical coordinates.
* **Strictness / normalisation.** Conic solvers have no strict inequalities. (14) is
  imposed as L(ω) ⪯ −I in scaled coordinates, (19)/(25) as L(ω) + M̃_a ⪯ −ε‖M̃_a‖I
  (ε = 1e-3). Which of the many feasible P is returned is a choice, and δ_max depends
  on it (by the factor α⁻² when P is scaled by α):
  ``"min_trace"`` (default) minimises trace(P̃0): the smallest P, a scale-free design
  (homogeneous in (P, N, M_a), so M_a = μ_a I gives the same controller for every μ_a).
  ``"plain"``: no objective — whatever feasible point the solver returns, as a plain
  feasibility solve does. ``"radius"``: LMI Lab's feasibility radius — the box is
  accepted only if some solution has ‖(P0…PK, N1…NK)‖_F ≤ R in physical units
  (R = 1e9, feasp's default). We compute the smallest such norm ρ (a second-order
  cone), answer "infeasible" when ρ > R, and otherwise return the solution scaled out
  to the sphere ‖·‖ = R (the largest P the radius allows). Only this normalisation
  breaks the homogeneity and gives μ_a a trend in Tables 1-2. ``"min_norm"``: that
  smallest solution itself, scale-free like ``"min_trace"`` but *unique* (a strictly
  convex objective), whereas ``"min_trace"`` fixes only P0 and leaves P1…PK — on
  which δ_max depends too — to the solver.
* **Multi-convexity (15) as equalities.** For the building every A_i has rank one,
  A_i = u vᵀ, so A_iᵀP_i + P_iA_i = v wᵀ + w vᵀ (w = P_i u) has the eigenvalues
  vᵀw ± ‖v‖‖w‖ and is ⪰ 0 only if w = α_i v, α_i ≥ 0. (15) is then the linear constraint
  P_i u = α_i v with α_i ≥ 0, eliminated by a null-space basis
  (:meth:`LMIProblem._rank_one_reduction`). The PSD cone it replaces has no interior,
  which is the numerical "difficulty" of Remark 2; without it the unrelaxed LMIs solve
  several times faster than the relaxation and certify boxes the cone form of (15) cannot
  (the relaxation, a larger feasible set, can still reach further). Other A_i keep the cone.
* **The solver.** The LMIs are assembled as conic data for Clarabel directly
  (:class:`LMIProblem`): everything that does not depend on the box is computed once,
  a re-solve only contracts it with the vertex coordinates. :class:`CvxpyLMIProblem`
  is the same problem in cvxpy (with (15) as a cone), kept as a readable reference and
  benchmark baseline. A few Clarabel settings are tried in turn (``_ATTEMPTS``), and
  every point returned, whatever the solver's status, goes to the numpy check.
* **Positivity (13) at one point.** Once A(θ)ᵀP(θ) + P(θ)A(θ) ≺ 0 holds on the whole
  box, P(θ) is never singular there (Pv = 0 would give vᵀ(AᵀP+PA)v = 0), so P(θ) ≻ 0 at
  one vertex implies it on the whole (connected) box, and with A(ω) Hurwitz that one
  vertex is implied too (Lyapunov). The solver sees one positivity LMI (like MATLAB's
  ``pdlstab``); the checker still checks every vertex.
* **Certified, never guessed.** "certified" only when :func:`check_certificate` (numpy
  only) proves the LMIs from the returned matrices, including a rigorous allowance for any
  small violation of the non-strict (15)/(26)/(27). "infeasible" only when a vertex A(ω)
  is not Hurwitz, or when the solver's Farkas certificate, checked in numpy (projected
  onto null(Aᵀ), its distance to the dual cone measured), excludes every solution of size
  below ρ with ρ far beyond any P the check could certify (an approximate certificate
  cannot exclude more: the feasible sets are unbounded), or (``"radius"``) when the
  smallest norm exceeds R. Everything else — a failed solve, a point that fails the check,
  a certificate that reaches too short — is "inconclusive".
"""
from __future__ import annotations

import contextlib
import dataclasses
import time
import warnings
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
import scipy.linalg as sla
import cvxpy as cp

from .building import AffineSystem, check_box

__all__ = [
    "Certificate", "CheckResult", "BoxSearch", "LMIProblem", "CvxpyLMIProblem",
    "quadratic_stability", "aqs", "check_certificate", "largest_box", "check_Ma",
    "NORMALIZATIONS", "rank_one_factors", "MARGIN_TOL", "SEARCH_MARGIN", "solver_settings",
]

NORMALIZATIONS = ("min_trace", "plain", "radius", "min_norm")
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
_RHO_MIN = 1e14            # reach a Farkas certificate needs to refute (see _dual_certificate_ok)
_EPS_MA = 1e-3             # strict (19)/(25): L + M̃_a ⪯ −_EPS_MA·‖M̃_a‖·I in scaled units
# Clarabel settings tried in turn until the numpy check decides. Iterative refinement costs
# about a third of the time and rarely changes the point; faer (supernodal) is 2-3x faster
# than qdldl here, which is the second opinion after numerical trouble. Each step rescues
# boxes the others do not (on chapter 3's slice, N_i = λ_i I reaches 1.9e4 with all three
# and 1.0e3 without the middle one), so all three are kept.
_ATTEMPTS = (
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


# ----------------------------------------------------------------------------- results
@dataclass(frozen=True, eq=False)
class CheckResult:
    """Outcome of the independent numpy check of a set of LMI matrices.

    Attributes
    ----------
    margin : float
        min(lyapunov_margin, positivity_margin): positive means every LMI holds.
    lyapunov_margin : float
        −(upper bound of λ_max of A(θ)ᵀP(θ)+P(θ)A(θ)+M_a over the whole box) divided by the
        size of its terms (scaled coordinates), including the allowance for violated
        multi-convexity / N_i ⪰ 0.
    positivity_margin : float
        min over vertices of λ_min(P(ω)) / λ_max(P(ω)) (scaled coordinates).
    convexity_violation : float
        Largest violation of (15)/(26)/(27) (scaled units; 0 when they hold exactly).
    """

    margin: float
    lyapunov_margin: float
    positivity_margin: float
    convexity_violation: float

    def __repr__(self):
        return (f"CheckResult(margin={self.margin:.3e}: lyapunov {self.lyapunov_margin:.3e}, "
                f"positivity {self.positivity_margin:.3e}, convexity violation {self.convexity_violation:.1e})")


@dataclass(frozen=True, eq=False)
class Certificate:
    """A three-valued robust-stability verdict with the matrices that prove it.

    Attributes
    ----------
    status : {"certified", "infeasible", "inconclusive"}
    P : ndarray, shape (K+1, n, n) for AQS (P0 … PK), (n, n) for quadratic stability
        Lyapunov matrices in physical coordinates (state in m, m/s), or None.
    N : ndarray, shape (K, n, n) or None
        Relaxation matrices N_i of (25)-(27) (physical coordinates).
    margin : float
        Smallest normalised eigenvalue margin over all LMIs (numpy check; NaN if unsolved).
    solver : str
    solve_time : float
        Wall-clock time of the solve(s) in s, solver's own time included.
    method : str
        "quadratic", "aqs", "aqs-relaxed", … and the normalisation.
    lower, upper : ndarray, shape (K,)
        The box.
    message : str
        Why the status is what it is.
    solver_time : float
        The solver's own reported solve time (s), NaN if unavailable.
    """

    status: str
    P: np.ndarray | None
    margin: float
    solver: str
    solve_time: float
    method: str = ""
    lower: np.ndarray = field(default=None, repr=False)
    upper: np.ndarray = field(default=None, repr=False)
    N: np.ndarray | None = field(default=None, repr=False)
    message: str = ""
    solver_time: float = float("nan")
    check: CheckResult | None = field(default=None, repr=False)
    objective: float = float("nan")

    @property
    def certified(self) -> bool:
        return self.status == "certified"

    def __bool__(self):
        return self.certified

    def __repr__(self):
        box = ""
        if self.lower is not None:
            lo, up = np.unique(self.lower), np.unique(self.upper)
            box = (f" on [{lo[0]:g}, {up[0]:g}]^{len(self.lower)}" if lo.size == 1 and up.size == 1
                   else f" on box {list(self.lower)}..{list(self.upper)}")
        return (f"Certificate({self.status}: {self.method}{box}, margin={self.margin:.3g}, "
                f"{self.solver}, {self.solve_time:.3f} s)")


# ----------------------------------------------------------------------------- scaling
@dataclass(frozen=True, eq=False)
class _Scaling:
    s: np.ndarray       # T = diag(s): x = T z
    w: float            # time scale ω_t: τ = ω_t t
    A0: np.ndarray      # T⁻¹ A0 T / ω_t
    Ai: np.ndarray      # T⁻¹ A_i T / ω_t, (K, n, n)
    B: np.ndarray       # T⁻¹ B  (for δ computations; no time scaling)

    def to_scaled(self, X, time=True):
        """Congruence T X T (/ω_t when ``time``) of a physical symmetric matrix (..., n, n)."""
        Y = X * self.s[:, None] * self.s[None, :]
        return Y / self.w if time else Y

    def to_physical(self, Y, time=False):
        """Inverse of :meth:`to_scaled`: T⁻¹ Y T⁻¹ (×ω_t when ``time``)."""
        X = Y / self.s[:, None] / self.s[None, :]
        return X * self.w if time else X


@lru_cache(maxsize=32)
def _scaling(system: AffineSystem) -> _Scaling:
    absA = np.abs(system.A0) + np.abs(system.A_i).sum(axis=0)
    _, (s, _perm) = sla.matrix_balance(absA, permute=False, separate=True)
    s = np.asarray(s, dtype=float)
    A0 = system.A0 / s[:, None] * s[None, :]
    w = float(np.max(np.abs(np.linalg.eigvals(A0)))) or 1.0
    Ai = system.A_i / s[None, :, None] * s[None, None, :] / w
    return _Scaling(s=s, w=w, A0=A0 / w, Ai=Ai, B=system.B / s)


def _sym(X):
    return 0.5 * (X + np.swapaxes(X, -1, -2))


# ----------------------------------------------------------------------------- input checks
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


def _relax_mode(relax, K):
    if relax is True or relax is False:
        return ("full" if relax else "none"), None
    if isinstance(relax, str):
        if relax == "scalar":
            return "scalar", None
        raise ValueError(f"relax must be True, False, 'scalar' or K fixed λ_i, got {relax!r}")
    lam = np.asarray(relax, dtype=float)
    if lam.ndim == 0:
        lam = np.full(K, float(lam))
    if lam.shape != (K,) or not np.all(np.isfinite(lam)) or np.any(lam < 0):
        raise ValueError(f"relax as fixed λ_i must be {K} finite non-negative numbers, got {relax!r}")
    return "fixed", lam


# ----------------------------------------------------------------------------- the checker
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
    sc = _scaling(system)
    K, n = system.K, system.n
    P = np.asarray(P, dtype=float)
    if P.shape == (n, n):
        P = np.concatenate([P[None], np.zeros((K, n, n))])
    if P.shape != (K + 1, n, n) or not np.all(np.isfinite(P)):
        raise ValueError(f"P must be finite with shape ({K + 1}, {n}, {n}) or ({n}, {n}), got {P.shape}")
    Pt = sc.to_scaled(_sym(P), time=False)
    Nt = None if N is None else sc.to_scaled(_sym(np.asarray(N, dtype=float)), time=True)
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
    Qv = Pt[0][None] + np.tensordot(V, Pt[1:], axes=1)             # (V, n, n)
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
    eq = np.linalg.eigvalsh(_sym(Qv))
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


def _unstable_vertex(system, V):
    """Index of a vertex whose A(ω) is not Hurwitz (max Re λ ≥ −1e-12·|A|), or None."""
    A = system.A0[None] + np.tensordot(V, system.A_i, axes=1)            # every vertex at once
    size = np.maximum(1.0, np.linalg.norm(A, "fro", axis=(1, 2)))         # ≥ the 2-norm: safe side
    bad = np.flatnonzero(np.linalg.eigvals(A).real.max(axis=1) >= -1e-12 * size)
    return int(bad[0]) if bad.size else None


def _init_structure(prob, system, quadratic, relax, normalization, radius, with_Ma, positivity):
    """Validate and store what defines an LMI problem's structure (shared by both formulations)."""
    if normalization not in NORMALIZATIONS:
        raise ValueError(f"normalization must be one of {NORMALIZATIONS}, got {normalization!r}")
    if positivity not in ("one", "all"):
        raise ValueError(f"positivity must be 'one' or 'all', got {positivity!r}")
    if not (np.isfinite(radius) and radius > 0):
        raise ValueError(f"radius must be a positive number, got {radius}")
    prob.system, prob.quadratic, prob.normalization = system, bool(quadratic), normalization
    prob.radius, prob.with_Ma, prob.positivity = float(radius), bool(with_Ma), positivity
    prob.relax_mode, prob.lam = ("none", None) if quadratic else _relax_mode(relax, system.K)
    prob.sc = _scaling(system)


def _begin(prob, lower, upper, Ma, ma_margin=None):
    """Shared start of a solve: validated box and M_a, the method label, the vertices, the
    eigenvalue pre-check, and the strictness matrix of (14)/(19) in scaled units.

    Returns (ctx, certificate): ``certificate`` is the proven "infeasible" verdict when a
    vertex A(ω) is not Hurwitz (then ``ctx`` is None), else None.
    """
    system, n = prob.system, prob.system.n
    lo, up = check_box(lower, upper, system.K)
    M = check_Ma(Ma, n)
    if prob.with_Ma != bool(np.any(M)):
        raise ValueError(f"this problem was built with_Ma={prob.with_Ma} but Ma={Ma!r}")
    method = ("quadratic" if prob.quadratic else
              {"none": "aqs", "full": "aqs-relaxed", "scalar": "aqs-relaxed(λI)",
               "fixed": "aqs-relaxed(fixed λI)"}[prob.relax_mode])
    method += (" +Ma" if prob.with_Ma else "") + f" [{prob.normalization}]"
    t0 = time.perf_counter()
    V = system.vertices(lo, up)
    bad = _unstable_vertex(system, V)
    if bad is not None:
        return None, Certificate("infeasible", None, float("nan"), "eigenvalue pre-check",
                                 time.perf_counter() - t0, method, lo, up,
                                 message=f"A(ω) is not Hurwitz at the vertex ω={V[bad]}: no P can exist")
    Mt = prob.sc.to_scaled(M, time=True)
    if prob.with_Ma:
        # strictness of (19)/(25): L + M̃_a ⪯ −ε‖M̃_a‖I; solved for M̃_a/‖M̃_a‖ and scaled back
        # (homogeneity), so ε is relative
        eps = _EPS_MA if ma_margin is None else float(ma_margin)
        if not (np.isfinite(eps) and eps > 0):
            raise ValueError(f"ma_margin must be a positive number, got {ma_margin!r}")
        cscale = float(np.linalg.norm(Mt, 2))
        Cbase = Mt / cscale + eps * np.eye(n)
    else:
        cscale, Cbase = 1.0, np.eye(n)          # (14) strict: L(ω) ⪯ −I in scaled units
    ctx = dict(lo=lo, up=up, M=M, method=method, t0=t0, V=V, cscale=cscale, Cbase=Cbase)
    return ctx, None


def _finish(prob, ctx, Pphys, Nphys, solver, solver_time, objective, margin_tol, objective_low=None):
    """Shared end of a solve: the numpy check, the feasibility radius, the verdict.

    ``objective`` and ``objective_low`` (a dual lower bound, if the solver gives one) are in
    physical units; for ``"radius"`` they are the smallest norm of the decision vector.
    """
    system, lo, up, method = prob.system, ctx["lo"], ctx["up"], ctx["method"]
    Mchk = ctx["M"] if prob.with_Ma else None
    chk = check_certificate(system, lo, up, Pphys, Nphys, Mchk)
    elapsed = time.perf_counter() - ctx["t0"]
    note = "the numpy check of every LMI passed"
    if prob.normalization == "radius":
        # the smallest decision vector satisfying the LMIs; LMI Lab's test is whether a
        # feasible point lies within the feasibility radius R. The refusal rests on the dual
        # bound where there is one: by weak duality no solution is smaller.
        rho = objective
        rho_low = rho if objective_low is None else objective_low
        if min(rho, rho_low) > prob.radius * (1 + 1e-3):
            return Certificate("infeasible", None, float("nan"), solver, elapsed, method, lo, up, None,
                               f"the smallest P satisfying the LMIs has norm ≥ {rho_low:.4g} > radius "
                               f"R={prob.radius:g}", solver_time, chk, rho)
        if rho > prob.radius * (1 - 1e-3):
            return Certificate("inconclusive", None, float("nan"), solver, elapsed, method, lo, up, None,
                               f"the smallest P has norm {rho:.4g}, too close to R={prob.radius:g}",
                               solver_time, chk, rho)
        # represent the design by the largest P within the radius (scaling up keeps every LMI)
        grow = prob.radius / rho
        Pphys = Pphys * grow
        Nphys = None if Nphys is None else Nphys * grow
        chk = check_certificate(system, lo, up, Pphys, Nphys, Mchk)
        note += f"; smallest norm {rho:.4g}, P scaled out to the radius R={prob.radius:g}"
    if chk.margin > margin_tol:
        return Certificate("certified", Pphys, chk.margin, solver, elapsed, method, lo, up, Nphys,
                           note, solver_time, chk, objective)
    return Certificate("inconclusive", None, float("nan"), solver, elapsed, method, lo, up,
                       message=f"{solver} returned a point whose numpy check margin is {chk.margin:.3g}",
                       solver_time=solver_time, check=chk)


# ----------------------------------------------------------------------------- the cvxpy formulation
class CvxpyLMIProblem:
    """The same LMIs as :class:`LMIProblem`, as a cvxpy problem with Parameters (DPP).

    Kept as the readable reference formulation and as the baseline of the benchmarks;
    :class:`LMIProblem` (Clarabel directly) is what the library uses.

    Built once per structure and re-solved for new box bounds and M_a with :meth:`solve`.
    Every product in the problem is parameter × variable (DPP): each vertex ω has its own
    variable Q_ω, tied to the vertex coordinates (parameters) by Q_ω = P0 + Σ ω_i P_i.
    The parameters are those of :class:`LMIProblem`.
    """

    def __init__(self, system: AffineSystem, quadratic=False, relax=True, normalization="min_trace",
                 radius=1e9, with_Ma=False, positivity="one"):
        _init_structure(self, system, quadratic, relax, normalization, radius, with_Ma, positivity)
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

    # .........................................................................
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
        it gives "inconclusive"; :class:`LMIProblem` checks such claims.
        """
        sc, n = self.sc, self.system.n
        ctx, early = _begin(self, lower, upper, Ma, ma_margin)
        if early is not None:
            return early
        cscale = ctx["cscale"]
        self._set(ctx["lo"], ctx["up"], ctx["Cbase"])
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
            return _finish(self, ctx, Pphys, Nphys, name, solver_time, float(self.problem.value) * cscale,
                           margin_tol)
        return Certificate("inconclusive", None, float("nan"), "+".join(tried),
                           time.perf_counter() - ctx["t0"], ctx["method"], ctx["lo"], ctx["up"],
                           message=last_msg, solver_time=solver_time)


# ----------------------------------------------------------------------------- the conic backend
def _svec_layout(n: int):
    """Clarabel's PSDTriangle layout: upper triangle, column by column, off-diagonals × √2."""
    rows, cols = [], []
    for j in range(n):
        for i in range(j + 1):
            rows.append(i)
            cols.append(j)
    rows, cols = np.array(rows), np.array(cols)
    weight = np.where(rows == cols, 1.0, np.sqrt(2.0))
    basis = np.zeros((rows.size, n, n))          # E_k: 1 at (r, c) and (c, r)
    basis[np.arange(rows.size), rows, cols] = 1.0
    basis[np.arange(rows.size), cols, rows] = 1.0
    return rows, cols, weight, basis


class LMIProblem:
    """The LMIs (13)-(15) / (19) / (25)-(27) assembled for Clarabel directly, structure built once.

    The decision vector holds the scaled P̃_0 … P̃_K (and Ñ_i, λ_i) in the symmetric
    basis E_k; every LMI F(x) = F_0 + Σ x_k F_k ⪰ 0 becomes the cone constraint
    s = b − A x ∈ PSD with b = svec F_0, A = −[svec F_k]. Everything that does not
    depend on the box (the basis products Ã_iᵀE_k + E_kÃ_i, the multi-convexity rows,
    the norm of the radius normalisation) is computed in ``__init__``; a re-solve for
    new bounds or M_a only contracts these with the vertex coordinates (a few
    milliseconds of numpy) and calls the solver. Compared with a cvxpy problem with
    Parameters (DPP), this skips the per-solve canonicalisation and gives us the conic
    data, which the independent check of an infeasibility certificate needs.

    Parameters
    ----------
    system : AffineSystem
    quadratic : bool
        One P (quadratic stability) instead of P(θ) affine.
    relax : bool, "scalar" or array of K λ_i (see module docstring)
    normalization : {"min_trace", "plain", "radius", "min_norm"}
    radius : float
        Feasibility radius R for ``"radius"`` (physical units of P).
    with_Ma : bool
        Whether the LMIs carry M_a (19)/(25).
    positivity : {"one", "all"}
        Impose (13) at one vertex (enough, see module docstring) or at all 2^K.
    """

    def __init__(self, system: AffineSystem, quadratic=False, relax=True, normalization="min_trace",
                 radius=1e9, with_Ma=False, positivity="one"):
        _init_structure(self, system, quadratic, relax, normalization, radius, with_Ma, positivity)
        K, n, sc = system.K, system.n, self.sc
        self.nP = 1 if quadratic else K + 1
        self.nN = K if self.relax_mode == "full" else 0
        self.nL = K if self.relax_mode == "scalar" else 0
        self.nV = 2 ** K
        self._rows, self._cols, self._w, E = _svec_layout(n)
        m = self.m = self._rows.size
        self.nx = (self.nP + self.nN) * m + self.nL + (1 if normalization in ("radius", "min_norm") else 0)
        # Ã_iᵀE_k + E_kÃ_i for i = 0 (Ã_0) … K, in svec: shape (K+1, m basis, m rows)
        Aall = np.concatenate([sc.A0[None], sc.Ai])
        AE = np.einsum("iba,kbc->ikac", Aall, E)
        self._AE = self._svec(AE + np.swapaxes(AE, -1, -2))
        self._I = self._svec(np.eye(n))
        self._Esv = self._svec(E)                         # (m basis, m rows) = diag(w)
        self._D = np.diag(sc.s ** 2) / sc.w               # I in physical units, scaled
        # x = T y: the solver's variables y; T ≠ I only when (15) is reduced to equalities
        self._T, self._alpha = (self._rank_one_reduction() if self.relax_mode == "none" and not quadratic
                                else (None, None))
        self.ny = self.nx if self._T is None else self._T.shape[1]
        self._static = self._static_rows()
        q = np.zeros(self.nx)
        if normalization == "min_trace":
            q[:m] = (self._rows == self._cols).astype(float)   # trace P̃0
        elif normalization in ("radius", "min_norm"):
            q[-1] = 1.0
        self._q = self._to_y(q[None])[0]

    # ..................................................................... assembly
    def _svec(self, X):
        return X[..., self._rows, self._cols] * self._w

    def _smat(self, v):
        n = self.system.n
        X = np.zeros(v.shape[:-1] + (n, n))
        X[..., self._rows, self._cols] = v / self._w
        return X + np.swapaxes(np.triu(X, 1), -1, -2)

    def _to_y(self, A):
        """Rows acting on x, rewritten to act on the solver's variables y (x = T y)."""
        return A if self._T is None else A @ self._T

    def _rank_one_reduction(self):
        """(15) as linear equalities when every Ã_i has rank one; returns (T, alpha) or (None, None).

        With Ã_i = u vᵀ, Ã_iᵀP_i + P_iÃ_i = v wᵀ + w vᵀ with w = P_i u, whose eigenvalues are
        vᵀw ± ‖v‖‖w‖: it is ⪰ 0 exactly when w = α_i v with α_i ≥ 0 (Cauchy-Schwarz with
        equality). So (15) is the linear constraint P_i u = α_i v plus α_i ≥ 0, and the PSD cone
        it replaces has no interior at all (every feasible C_i is singular), which is what makes
        the unrelaxed LMIs hard for an interior-point solver (Remark 2's "difficulty"). The
        equalities are eliminated: (entries of P_i, α_i) = Z_i y_i with Z_i a basis of their
        null space, so the solver sees fewer variables and only the vertex cones and α ≥ 0.

        Returns T, shape (nx, ny), with x = T y, and alpha, shape (K, ny), with α = alpha @ y.
        """
        K, m, n = self.system.K, self.m, self.system.n
        E = np.zeros((m, n, n))
        E[np.arange(m), self._rows, self._cols] = 1.0
        E[np.arange(m), self._cols, self._rows] = 1.0
        blocks = []
        for Ai in self.sc.Ai:
            if not np.any(Ai):                     # θ_i does not enter A: (15) is 0 ⪰ 0
                blocks.append((np.eye(m), np.zeros(m)))
                continue
            try:
                u, v = rank_one_factors(Ai)
            except ValueError:
                return None, None                  # not rank one: keep the cone
            Mmap = np.concatenate([np.einsum("kab,b->ak", E, u), -v[:, None]], axis=1)  # (n, m+1)
            touched = np.flatnonzero(np.any(Mmap != 0, axis=0))
            free = np.setdiff1d(np.arange(m + 1), touched)
            Zt = sla.null_space(Mmap[:, touched])
            Z = np.zeros((m + 1, free.size + Zt.shape[1]))
            Z[free, np.arange(free.size)] = 1.0
            Z[touched, free.size:] = Zt
            blocks.append((Z[:m], Z[m]))
        ny = self.nx - K * m + sum(Zp.shape[1] for Zp, _ in blocks)
        T, alpha = np.zeros((self.nx, ny)), np.zeros((K, ny))
        T[:m, :m] = np.eye(m)
        col = m
        for i, (Zp, za) in enumerate(blocks):
            d = Zp.shape[1]
            T[self._block(i + 1), col:col + d] = Zp
            alpha[i, col:col + d] = za
            col += d
        rest = self.nx - (K + 1) * m                 # the radius's t, if any
        T[(K + 1) * m:, col:] = np.eye(rest)
        return T, alpha

    def _block(self, j):
        """Column slice in x of P̃_j (j = 0 … nP−1) or of Ñ_i (j = nP + i − 1)."""
        return slice(j * self.m, (j + 1) * self.m)

    def _static_rows(self):
        """Rows that do not depend on the box: (15)/(26), (27), λ ≥ 0, the radius cone."""
        K, m, sc = self.system.K, self.m, self.sc
        A, b, cones = [], [], []
        if self._T is not None:                    # (15) as P_i u = α_i v (eliminated), α ≥ 0
            A.append(-self._alpha); b.append(np.zeros(K)); cones.append(("nonneg", K))
        elif not self.quadratic:
            for i in range(K):
                Ai = np.zeros((m, self.nx))
                Ai[:, self._block(i + 1)] = -self._AE[i + 1].T
                bi = np.zeros(m)
                if self.relax_mode == "full":
                    Ai[:, self._block(self.nP + i)] = -self._Esv.T
                elif self.relax_mode == "scalar":
                    Ai[:, (self.nP + self.nN) * m + i] = -self._I
                elif self.relax_mode == "fixed":
                    bi = self.lam[i] * self._svec(self._D)   # divided by the M_a scale at solve time
                A.append(Ai); b.append(bi); cones.append(("psd", m))
                if self.relax_mode == "full":
                    Ni = np.zeros((m, self.nx)); Ni[:, self._block(self.nP + i)] = -self._Esv.T
                    A.append(Ni); b.append(np.zeros(m)); cones.append(("psd", m))
            if self.relax_mode == "scalar":
                Al = np.zeros((K, self.nx)); Al[:, (self.nP + self.nN) * m + np.arange(K)] = -np.eye(K)
                A.append(Al); b.append(np.zeros(K)); cones.append(("nonneg", K))
        if self.normalization in ("radius", "min_norm"):
            # ‖decision vector in physical units‖₂ ≤ t: P_phys = T⁻¹P̃T⁻¹, N_phys = ω_t T⁻¹ÑT⁻¹
            wphys = 1.0 / (sc.s[self._rows] * sc.s[self._cols]) * np.where(self._rows == self._cols, 1.0, np.sqrt(2.0))
            G = np.zeros((self.nx, self.nx))     # rows: t, then every decision entry but t
            G[0, -1] = -1.0
            for j in range(self.nP):
                G[1 + j * m + np.arange(m), j * m + np.arange(m)] = -wphys
            for i in range(self.nN):
                jj = self.nP + i
                G[1 + jj * m + np.arange(m), jj * m + np.arange(m)] = -wphys * sc.w
            if self.nL:
                off = (self.nP + self.nN) * m
                G[1 + off + np.arange(K), off + np.arange(K)] = -sc.w * np.linalg.norm(1.0 / sc.s ** 2)
            A.append(self._to_y(G)); b.append(np.zeros(G.shape[0])); cones.append(("soc", G.shape[0]))
        return A, b, cones

    def _assemble(self, V, Cv, cscale=1.0):
        """(A, b, cones) for vertices V (nV, K) and constant parts Cv (nV, n, n) of the vertex LMIs."""
        K, m, nV = self.system.K, self.m, V.shape[0]
        W = np.concatenate([np.ones((nV, 1)), V], axis=1)                  # (nV, K+1): 1, ω_1 … ω_K
        # L_v(P̃_j) = ω_vj Σ_i ω_vi (Ã_iᵀE + EÃ_i): the vertex's Ã(ω)ᵀE + EÃ(ω), times ω_vj
        AEv = np.einsum("vi,ikr->vkr", W, self._AE)                         # (nV, m basis, m rows)
        Av = np.zeros((nV, m, self.nx))
        if self.quadratic:
            Av[:, :, :m] = np.swapaxes(AEv, 1, 2)
        else:
            Av[:, :, :self.nP * m] = np.einsum("vj,vkr->vrjk", W, AEv).reshape(nV, m, self.nP * m)
        if self.relax_mode == "full":
            Av[:, :, self.nP * m:(self.nP + K) * m] = np.einsum("vi,kr->vrik", V ** 2, self._Esv).reshape(nV, m, K * m)
        elif self.relax_mode == "scalar":
            Av[:, :, (self.nP + self.nN) * m:(self.nP + self.nN) * m + K] = (V ** 2)[:, None, :] * self._I[None, :, None]
        A = [Av.reshape(nV * m, self.nx)]                                   # s = −C − L(x) ⪰ 0
        b = [(-self._svec(Cv)).reshape(-1)]
        cones = [("psd", m)] * nV
        pos = range(nV) if self.positivity == "all" else range(1)
        for v in pos:                                                       # s = P̃(ω_v) ⪰ 0
            Ap = np.zeros((m, self.nx))
            for j in range(self.nP):
                Ap[:, self._block(j)] = -W[v, j] * self._Esv.T
            A.append(Ap); b.append(np.zeros(m)); cones.append(("psd", m))
        sA, sb, sc_ = self._static
        return (np.vstack([self._to_y(np.vstack(A))] + sA), np.concatenate(b + [x / cscale for x in sb]),
                cones + sc_)

    def _clarabel(self, A, b, cones, settings):
        import clarabel
        import scipy.sparse as sp
        ccones = []
        for kind, dim in cones:
            if kind == "psd":
                ccones.append(clarabel.PSDTriangleConeT(self.system.n))
            elif kind == "nonneg":
                ccones.append(clarabel.NonnegativeConeT(dim))
            else:
                ccones.append(clarabel.SecondOrderConeT(dim))
        st = clarabel.DefaultSettings()
        st.verbose = False
        for k, v in settings.items():
            setattr(st, k, v)
        solver = clarabel.DefaultSolver(sp.csc_matrix((self.ny, self.ny)), self._q, sp.csc_matrix(A), b, ccones, st)
        return solver.solve()

    def _dual_certificate_ok(self, A, b, cones, z, lower=None, upper=None):
        """Independent check of a Farkas certificate z, and how far it reaches. Returns (ok, message).

        z is projected onto null(Aᵀ) (least squares); then, with η = the distance of z to the
        (self-dual) cone K, r = Aᵀz, and any feasible s = b − Ax ∈ K: z₊ᵀs ≥ 0 for the cone
        part z₊, so bᵀz = zᵀs + rᵀx ≥ −η‖s‖ − ‖r‖‖x‖, which with bᵀz < 0 gives

            ‖x‖ ≥ ρ = (|bᵀz| − η‖b‖) / (η‖A‖ + ‖r‖).

        That is all floating point can prove: these LMIs have unbounded feasible sets (P → cP),
        so a certificate that is off by rounding only ever excludes solutions smaller than ρ.
        It counts as a refutation when ρ ≥ ``_RHO_MIN``·(1 + Σ 4·max(1, |θ̲_i|, |θ̄_i|)/w_i):
        any solution our check could certify (margin ≥ 1e-12, solved with the strictness of
        (14)/(19)) has ‖P̃(ω)‖ ≲ 1e12 in these scaled units, and the P̃_i, recovered from vertex
        differences, are at most the bracket's factor larger. A solver's "infeasible" that
        reaches less far (an almost-certificate) is inconclusive.
        """
        z = np.asarray(z, dtype=float)
        if not np.all(np.isfinite(z)) or not np.any(z):
            return False, "no usable infeasibility certificate"
        z = z / np.linalg.norm(z)
        z = z - A @ np.linalg.lstsq(A, z, rcond=None)[0]       # the part of z in null(Aᵀ)
        gap, r = float(b @ z), float(np.linalg.norm(A.T @ z))
        eta2, off = 0.0, 0
        for kind, dim in cones:
            blk = z[off:off + dim]; off += dim
            if kind == "psd":
                eta2 += float(np.sum(np.minimum(np.linalg.eigvalsh(self._smat(blk)), 0.0) ** 2))
            elif kind == "nonneg":
                eta2 += float(np.sum(np.minimum(blk, 0.0) ** 2))
            else:
                eta2 += max(0.0, float(np.linalg.norm(blk[1:]) - blk[0])) ** 2 / 2
        eta = float(np.sqrt(eta2))
        rho = (-gap - eta * np.linalg.norm(b)) / (eta * np.linalg.norm(A, 2) + r + 1e-300) if gap < 0 else 0.0
        need = _RHO_MIN
        if lower is not None and not self.quadratic:
            lo, up = np.asarray(lower, float), np.asarray(upper, float)
            need *= 1 + float(np.sum(4 * np.maximum(1, np.maximum(np.abs(lo), np.abs(up))) / (up - lo)))
        ok = rho >= need
        return ok, (f"Farkas certificate: bᵀz = {gap:.3g}, distance to the cone {eta:.2g}, |Aᵀz| = {r:.2g}: "
                    f"no solution with |x| < {rho:.3g} (a refutation needs {need:.2g})")

    # ..................................................................... solve
    def solve(self, lower, upper, Ma=None, solver="CLARABEL", fallback=None, margin_tol=MARGIN_TOL,
              ma_margin=None, first_proof=False, converged_only=False, **settings) -> Certificate:
        """Solve for the box [lower, upper] (and M_a) and return a checked :class:`Certificate`.

        ``settings`` are Clarabel settings (e.g. ``max_iter``, ``tol_gap_rel``). ``solver`` must
        be "CLARABEL" and ``fallback`` is accepted for compatibility with
        :class:`CvxpyLMIProblem` and ignored: trouble gives "inconclusive".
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
        sc, n, K = self.sc, self.system.n, self.system.K
        ctx, early = _begin(self, lower, upper, Ma, ma_margin)
        if early is not None:
            return early
        lo, up, method, t0, V, cscale = (ctx[k] for k in ("lo", "up", "method", "t0", "V", "cscale"))
        Cv = np.broadcast_to(ctx["Cbase"], (V.shape[0], n, n)).copy()
        if self.relax_mode == "fixed":
            Cv = Cv + (V ** 2 @ self.lam)[:, None, None] * self._D[None] / cscale
        A, b, cones = self._assemble(V, Cv, cscale)
        tries, solver_time, last, unconverged = [], 0.0, None, None
        for opts in _ATTEMPTS:
            opts = {**opts, **_EXTRA_SETTINGS, **settings}
            label = opts["direct_solve_method"] + ("" if opts.get("iterative_refinement_enable", True) else "-noIR")
            try:
                sol = self._clarabel(A, b, cones, opts)
            except Exception as exc:  # a solver crash is solver trouble, never a verdict
                tries.append(f"{label}: {exc}")
                continue
            status = str(sol.status)
            tries.append(f"{label}: {status}")
            solver_time += float(sol.solve_time)
            if status in ("PrimalInfeasible", "AlmostPrimalInfeasible"):
                ok, msg = self._dual_certificate_ok(A, b, cones, np.array(sol.z), lo, up)
                if ok:
                    return Certificate("infeasible", None, float("nan"), "CLARABEL", time.perf_counter() - t0,
                                       method, lo, up, message="the solver's infeasibility certificate passed "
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
            cert = _finish(self, ctx, *self._matrices(x, cscale), "CLARABEL", solver_time,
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
        return Certificate("inconclusive", None, float("nan"), "CLARABEL", time.perf_counter() - t0, method,
                           lo, up, message="Clarabel returned " + "; ".join(tries) + (f" ({last})" if last else ""),
                           solver_time=solver_time)

    def _matrices(self, y, cscale):
        """(P, N) in physical coordinates from the solver's variables y (P of shape (n, n) if quadratic)."""
        sc, n, K, m = self.sc, self.system.n, self.system.K, self.m
        x = y if self._T is None else self._T @ y
        P = np.array([self._smat(x[self._block(j)] * self._w) for j in range(self.nP)]) * cscale
        N = None
        if self.relax_mode == "full":
            N = np.array([self._smat(x[self._block(self.nP + i)] * self._w) for i in range(K)]) * cscale
        elif self.relax_mode == "scalar":
            lam = np.maximum(x[(self.nP + self.nN) * m:(self.nP + self.nN) * m + K], 0)
            N = lam[:, None, None] * np.eye(n)[None] * cscale
        elif self.relax_mode == "fixed":
            N = self.lam[:, None, None] * self._D[None]
        Pphys = sc.to_physical(P)
        Nphys = None if N is None else sc.to_physical(N, time=True)
        return (Pphys[0] if self.quadratic else Pphys), Nphys


@lru_cache(maxsize=32)
def _problem(system, quadratic, relax, normalization, radius, with_Ma, positivity) -> LMIProblem:
    return LMIProblem(system, quadratic=quadratic, relax=relax, normalization=normalization, radius=radius,
                      with_Ma=with_Ma, positivity=positivity)


def _hashable_relax(relax):
    if relax is True or relax is False or isinstance(relax, str):
        return relax
    return tuple(np.atleast_1d(np.asarray(relax, dtype=float)).tolist())


def get_problem(system, quadratic=False, relax=True, normalization="min_trace", radius=1e9, with_Ma=False,
                positivity="one") -> LMIProblem:
    """The compiled :class:`LMIProblem` for this structure (cached: built once, re-solved after)."""
    if not isinstance(system, AffineSystem):
        raise TypeError(f"system must be an AffineSystem, got {type(system).__name__}")
    r = _hashable_relax(relax)
    if isinstance(r, tuple):
        r = r if len(r) == system.K else tuple(np.full(system.K, r[0]).tolist())
    return _problem(system, bool(quadratic), r, normalization, float(radius), bool(with_Ma), positivity)


__all__.append("get_problem")


# ----------------------------------------------------------------------------- public verdicts
def quadratic_stability(system: AffineSystem, lower, upper, normalization="min_trace", radius=1e9,
                        solver="CLARABEL", **kw) -> Certificate:
    """Quadratic stability on the box: one P ≻ 0 with A(ω)ᵀP + PA(ω) ≺ 0 at every vertex.

    Parameters
    ----------
    system : AffineSystem
    lower, upper : float or array_like, shape (K,)
        The parameter box (3).
    normalization : {"min_trace", "plain", "radius", "min_norm"}
        How strictness is imposed (module docstring).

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


# ----------------------------------------------------------------------------- largest box
@dataclass(frozen=True, eq=False)
class BoxSearch:
    """Result of :func:`largest_box`.

    Attributes
    ----------
    upper : float
        Largest upper bound θ̄ certified (NaN if none was) with margin above ``margin_tol``.
        Its digits are not reproducible across machines: print ``reported``.
    lower : float
        The fixed lower bound θ̲.
    certificate : Certificate
        The certificate of the box [lower, upper].
    steps : tuple of (float, str)
        Every bound tried and its verdict, in order.
    method : str
    elapsed : float
        Wall-clock time of the search (s).
    margin_tol : float
        The margin every certificate of the search had to exceed.
    """

    upper: float
    lower: float
    certificate: Certificate | None
    steps: tuple
    method: str = ""
    elapsed: float = 0.0
    margin_tol: float = MARGIN_TOL

    @property
    def reported(self) -> float:
        """``upper`` rounded down to a power of ten: the part that holds on every machine
        (:func:`robsat_lib.reporting.floor_decade` says why not one significant digit)."""
        from .reporting import floor_decade
        return floor_decade(self.upper)

    def __repr__(self):
        return (f"BoxSearch({self.method}: θ ∈ [{self.lower:g}, {self.upper:.4g}] (reported {self.reported:g}), "
                f"margin > {self.margin_tol:g}, {len(self.steps)} solves, {self.elapsed:.1f} s)")


def largest_box(system: AffineSystem, lower=-0.99, method="aqs", relax=True, Ma=None,
                normalization="min_trace", radius=1e9, upper_bracket=(0.01, 1000.0), rtol=1e-2,
                max_steps=40, progress=True, desc=None, grid_points=7, margin_tol=SEARCH_MARGIN,
                **kw) -> BoxSearch:
    """The largest certified upper bound θ̄ (same for every θ_i) with θ̲ fixed, by bisection.

    Parameters
    ----------
    system : AffineSystem
    lower : float
        θ̲ for every parameter (Table 1: −0.99).
    method : {"aqs", "quadratic"}
    relax, Ma, normalization, radius
        As in :func:`aqs` (M_a = μ_a I gives Table 1's rows).
    upper_bracket : (float, float)
        θ̄ is searched in this interval: first on ``grid_points`` values spaced geometrically
        in θ̄ − θ̲, from the top down, then by geometric bisection between the largest
        certified grid value and the one above it (numerical trouble can make a box fail
        while a larger one passes, so the grid comes first).
    rtol : float
        Stop when the bracket's relative width is below ``rtol``.
    margin_tol : float
        The numpy check margin a box needs to count as certified in the search: by default
        :data:`SEARCH_MARGIN` (1e-9), at which a 1e-10 change of the data cannot undo a
        certificate; :data:`MARGIN_TOL` (1e-12, the floor of a proof) searches as far as the
        check can vouch for, to a bound whose digits depend on the machine.
    progress : bool
        Show a tqdm.auto progress bar.
    **kw
        Passed to :func:`aqs` / :func:`quadratic_stability` (``ma_margin``,
        Clarabel settings). ``converged_only`` defaults to True here: the verdict at each box
        comes from the normalisation's optimum, not from an unconverged point whose margin
        depends on where the solver stopped, so that the search is reproducible.

    Returns
    -------
    BoxSearch
        ``upper`` is the largest bound whose verdict was "certified"; inconclusive and
        infeasible steps both count as "not certified".

    References
    ----------
    Table 1 of Lim, Park & Moon.
    """
    from tqdm.auto import tqdm

    lo_b, hi_b = map(float, upper_bracket)
    if not (np.isfinite(lower) and lo_b > lower and hi_b > lo_b):
        raise ValueError(f"upper_bracket={upper_bracket} must satisfy lower={lower} < lo < hi")
    if method not in ("aqs", "quadratic"):
        raise ValueError(f"method must be 'aqs' or 'quadratic', got {method!r}")
    M = check_Ma(Ma, system.n)

    kw.setdefault("converged_only", True)     # verdicts of the optimum, not of where a solver stopped
    if not (np.isfinite(margin_tol) and margin_tol > 0):
        raise ValueError(f"margin_tol must be a positive number, got {margin_tol!r}")
    kw["margin_tol"] = float(margin_tol)

    def verdict(ub):
        if method == "quadratic":
            return quadratic_stability(system, lower, ub, normalization=normalization, radius=radius, **kw)
        return aqs(system, lower, ub, relax=relax, Ma=M if np.any(M) else None, normalization=normalization,
                   radius=radius, **kw)

    t0 = time.perf_counter()
    steps = []
    best, best_cert = float("nan"), None
    # A coarse geometric grid first, from the top down: a numerically hard box can fail while
    # a larger one passes, so a plain bisection from the bracket's ends is not reliable.
    span = lambda u: u - lower
    grid = lower + span(lo_b) * (span(hi_b) / span(lo_b)) ** np.linspace(1, 0, int(grid_points))
    n_est = len(grid) + int(np.ceil(np.log2(max(np.log(grid[0] - lower) - np.log(grid[1] - lower), 1e-12)
                                             / np.log1p(rtol)))) + 1
    bar = tqdm(total=n_est, desc=desc or f"largest box ({method})", disable=not progress, leave=False)
    try:
        above = None
        for k, ub in enumerate(grid):
            c = verdict(float(ub)); steps.append((float(ub), c.status)); bar.update()
            if c.certified:
                best, best_cert = float(ub), c
                above = grid[k - 1] if k else None
                break
        if best_cert is None or above is None:
            bar.close()
            return BoxSearch(best, float(lower), best_cert, tuple(steps),
                             best_cert.method if best_cert else method, time.perf_counter() - t0, float(margin_tol))
        a, b = best, float(above)
        for _ in range(max_steps):
            if (b - lower) / (a - lower) - 1 < rtol:
                break
            mid = lower + np.sqrt((a - lower) * (b - lower))
            c = verdict(mid); steps.append((float(mid), c.status)); bar.update()
            if c.certified:
                a, best, best_cert = mid, float(mid), c
            else:
                b = mid
    finally:
        bar.close()
    return BoxSearch(best, float(lower), best_cert, tuple(steps), best_cert.method, time.perf_counter() - t0,
                     float(margin_tol))
