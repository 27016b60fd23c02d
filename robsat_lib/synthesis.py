"""Theorem 1: the fixed-gain robust saturation controller (16) and its δ_max.

Implements Section 4 of Lim, Park & Moon:

* the LMIs (13), (15), (19) — or with Remark 2's relaxation (13), (25)-(27) — for a given
  design matrix M_a (solved by :mod:`robsat_lib.stability`);
* δ_max, the largest δ with (20) M_a + δ·S(ω) ≻ 0 at every vertex ω, where
  S(ω) = 2P0BBᵀP0 + Σ ω_i (P0BBᵀP_i + P_iBBᵀP0) = P0B bᵀ + b BᵀP0, b = P(ω)B.
  For fixed P this is a generalized eigenvalue problem: δ_max = min_ω 1/λ_max(−S(ω), M_a)
  (∞ at a vertex where −S(ω) has no positive generalized eigenvalue). The δ sweep of
  Remark 1 is :meth:`Theorem1Design.delta_sweep`, a cross-check only;
* the fixed-gain law (16) u = −sat_{u_max}(δ BᵀP0 x) and the gain-scheduled law (12)
  u = −u_max sgn(BᵀP(θ)x) as :class:`~robsat_lib.controllers.FeedbackLaw` objects;
* :func:`delta_max_table` (Table 2: δ_max against μ_a at |θ_i| ≤ θ_e) and
  :func:`bounds_table` (Table 1: θ̄ against μ_a with θ̲ = −0.99).

The size of P is arbitrary: if P satisfies (19) so does αP (α ≥ 1), and δ_max(αP) =
δ_max(P)/α², while the gain δ_max·BᵀP0 scales as 1/α. ``normalization="min_trace"``
(default) takes the smallest P (trace of P̃0 minimised in the scaled coordinates), which
gives the largest δ_max and a well-defined gain; ``"plain"`` returns whatever feasible
point the solver finds (the paper's feasibility solve); ``"radius"`` imitates LMI Lab's
feasibility radius R: the smallest solution, refused if its norm exceeds R, else scaled out
to norm R; ``"min_norm"`` is that smallest solution itself.

Which LMIs are solved is a named variant, ``lmis`` (:data:`LMI_VARIANTS`): ``"exact"``,
``"scalar"`` or ``"relaxed"``. *The paper's design* — Section 5's box and M_a with the
variant :data:`PAPER_LMIS` — is :func:`paper_design`, the one definition every chapter and
the lab use.

See docs/design.md for the pipeline and the numerics.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla

from . import paper
from .building import AffineSystem, affine_P, check_box, paper_building
from .controllers import FeedbackLaw
from .paper import U_MAX
from .stability import SEARCH_MARGIN, Certificate, aqs, check_Ma, largest_box

__all__ = ["Theorem1Design", "theorem1", "paper_design", "delta_max", "delta_sweep", "S_matrix",
           "condition20_margin", "gain_scheduled_law", "delta_max_table", "bounds_table", "PAPER_MA",
           "LMI_VARIANTS", "LMI_LABELS", "PAPER_LMIS"]

PAPER_MA = paper.MA   # Section 5's design matrix M_a (read-only; defined in robsat_lib.paper)

#: The sets of LMIs Theorem 1 can be solved with: name → the ``relax`` of :func:`robsat_lib.stability.aqs`.
LMI_VARIANTS = {"exact": False, "scalar": "scalar", "relaxed": True}
#: What each variant solves, as the book's tables name it.
LMI_LABELS = {"exact": "Theorem 1: (13), (15), (19)",
              "scalar": "Remark 2 with Nᵢ = λᵢI: (13), (25)-(27)",
              "relaxed": "Remark 2: (13), (25)-(27), Nᵢ ⪰ 0"}
#: The variant of *the paper's design*: Remark 2's relaxation (see :func:`paper_design` for why).
PAPER_LMIS = "relaxed"


def _relax_of(lmis: str):
    if lmis not in LMI_VARIANTS:
        raise ValueError(f"lmis must be one of {list(LMI_VARIANTS)}, got {lmis!r}")
    return LMI_VARIANTS[lmis]


def S_matrix(system: AffineSystem, P, omega) -> np.ndarray:
    """S(ω) of (18) and (20), shape (n, n): 2P0BBᵀP0 + Σ ω_i (P0BBᵀP_i + P_iBBᵀP0) = P0B bᵀ + b BᵀP0, b = P(ω)B.

    Parameters
    ----------
    system : AffineSystem
    P : array_like, shape (K+1, n, n)
    omega : array_like, shape (K,)
        A vertex (or any θ).
    """
    P = np.asarray(P, dtype=float)
    P0B = P[0] @ system.B
    b = affine_P(P, system.theta(omega)) @ system.B
    return np.outer(P0B, b) + np.outer(b, P0B)


def delta_max(system: AffineSystem, P, Ma, lower, upper) -> float:
    """Exact δ_max: the largest δ with M_a + δ S(ω) ≻ 0 at every vertex ω (eq. 20).

    Parameters
    ----------
    system : AffineSystem
    P : ndarray, shape (K+1, n, n)
        P0 … PK (physical coordinates).
    Ma : ndarray, shape (n, n)
        Symmetric positive definite.
    lower, upper : float or array_like (K,)

    Returns
    -------
    float
        δ_max ≥ 0 (dimensionless in the paper's units; 0 when M_a = 0, ∞ if no vertex limits δ:
        every S(ω) ⪰ 0, up to eigenvalues within 1e-12 of its largest in size).
        (20) holds for every 0 < δ < δ_max and fails for δ > δ_max.
    """
    lo, up = check_box(lower, upper, system.K)
    M = check_Ma(Ma, system.n)
    if not np.any(M):
        return 0.0
    P = np.asarray(P, dtype=float)
    # M_a + δS ≻ 0 ⟺ I + δ L⁻¹SL⁻ᵀ ≻ 0 with M_a = LLᵀ (after a diagonal scaling that keeps the
    # Cholesky factor well conditioned): δ_max = 1/λ_max(−L⁻¹SL⁻ᵀ) over the vertices, all at once
    d = 1.0 / np.sqrt(np.diag(M))
    L = np.linalg.cholesky(M * d[:, None] * d[None, :])
    V = system.vertices(lo, up)
    P0B = P[0] @ system.B                                             # (n,)
    b = affine_P(P, V) @ system.B                                     # (V, n): P(ω)B
    Li = sla.solve_triangular(L, np.eye(system.n), lower=True) * d[None, :]   # L⁻¹ D
    x, y = Li @ P0B, b @ Li.T                                          # L⁻¹D P0B and L⁻¹D P(ω)B
    S = x[None, :, None] * y[:, None, :]
    ev = np.linalg.eigvalsh(-(S + np.swapaxes(S, 1, 2)))
    lam = ev[:, -1]
    # an eigenvalue within 1e-12·max|λ| of zero is the rounding of a semidefinite S(ω): no limit
    pos = lam[lam > 1e-12 * np.abs(ev).max(axis=1)]
    return float(1.0 / pos.max()) if pos.size else float("inf")


def condition20_margin(system: AffineSystem, P, Ma, lower, upper, delta: float) -> float:
    """min over vertices of λ_min(M_a + δ S(ω)) relative to λ_min(M_a): > 0 iff (20) holds."""
    lo, up = check_box(lower, upper, system.K)
    M = check_Ma(Ma, system.n)
    d = 1.0 / np.sqrt(np.diag(M))
    Ms = M * d[:, None] * d[None, :]
    ref = np.linalg.eigvalsh(Ms)[0]
    out = np.inf
    for w in system.vertices(lo, up):
        S = S_matrix(system, P, w) * d[:, None] * d[None, :]
        out = min(out, np.linalg.eigvalsh(Ms + delta * S)[0] / ref)
    return float(out)


def delta_sweep(system: AffineSystem, P, Ma, lower, upper, deltas) -> float:
    """Remark 1's sweep: the largest δ of the grid ``deltas`` for which (20) holds at every vertex.

    A cross-check of :func:`delta_max` only. Returns NaN when no δ of the grid passes.
    """
    ok = [d for d in np.sort(np.asarray(deltas, float)) if condition20_margin(system, P, Ma, lower, upper, d) > 0]
    return float(ok[-1]) if ok else float("nan")


def gain_scheduled_law(system: AffineSystem, P, theta, u_max: float = U_MAX) -> FeedbackLaw:
    """The gain-scheduled robust optimal bang-bang law (12) for a known θ.

    u = −u_max sgn(BᵀP(θ)x): a FeedbackLaw with law="sign" and gain BᵀP(θ) (shape (n,)).
    """
    P = np.asarray(P, dtype=float)
    th = system.theta(theta)
    g = affine_P(P, th) @ system.B
    return FeedbackLaw(g / np.max(np.abs(g)), u_max=u_max, law="sign", name=f"gain-scheduled (12), θ={th.round(3).tolist()}")


@dataclass(frozen=True, eq=False)
class Theorem1Design:
    """A solved Theorem 1: the LMIs' certificate, P0 … PK and δ_max.

    Attributes
    ----------
    status : {"certified", "infeasible", "inconclusive"}
    P : ndarray, shape (K+1, n, n) or None
        Physical coordinates.
    delta_max : float
        Exact largest δ of (20) for this P (NaN when not certified).
    Ma : ndarray (n, n)
    lower, upper : ndarray (K,)
    normalization : str
    lmis : str
        The variant solved (:data:`LMI_VARIANTS`; "custom" for a λ_i array).
    certificate : Certificate
    system : AffineSystem
    """

    status: str
    P: np.ndarray | None
    delta_max: float
    Ma: np.ndarray = field(repr=False)
    lower: np.ndarray = field(repr=False)
    upper: np.ndarray = field(repr=False)
    normalization: str = "min_trace"
    certificate: Certificate | None = field(default=None, repr=False)
    system: AffineSystem = field(default=None, repr=False)
    lmis: str = "exact"

    @property
    def solve_time(self):
        return self.certificate.solve_time

    def gain(self, delta=None) -> np.ndarray:
        """The force gain δ BᵀP0 (N per unit state), shape (n,)."""
        d = self.delta_max if delta is None else float(delta)
        return d * (self.P[0] @ self.system.B)

    def controller(self, delta=None, u_max: float = U_MAX) -> FeedbackLaw:
        """The fixed-gain law (16): u = −sat_{u_max}(δ BᵀP0 x) = −u_max clip(δ BᵀP0 x / u_max).

        ``delta=None`` uses δ_max. Raises ValueError for δ ≤ 0 or δ > δ_max (not covered by Theorem 1).
        """
        if self.status != "certified":
            raise ValueError(f"no controller: the design is {self.status}")
        d = self.delta_max if delta is None else float(delta)
        if not (np.isfinite(d) and d > 0):
            raise ValueError(f"delta must be a positive finite number, got {delta}")
        if d > self.delta_max * (1 + 1e-12):
            raise ValueError(f"delta={d:g} exceeds delta_max={self.delta_max:g}: (20) fails")
        return FeedbackLaw(self.gain(d) / u_max, u_max=u_max, law="sat", name=f"robust saturation (16), δ={d:.4g}")

    def gain_scheduled(self, theta, u_max: float = U_MAX) -> FeedbackLaw:
        """The gain-scheduled law (12) with this design's P(θ)."""
        return gain_scheduled_law(self.system, self.P, theta, u_max)

    def condition20(self, delta) -> float:
        """Normalised margin of (20) at δ (> 0 iff it holds at every vertex)."""
        return condition20_margin(self.system, self.P, self.Ma, self.lower, self.upper, delta)

    def delta_sweep(self, deltas) -> float:
        """Remark 1's sweep: the largest δ in ``deltas`` for which (20) holds (NaN if none)."""
        return delta_sweep(self.system, self.P, self.Ma, self.lower, self.upper, deltas)

    def __repr__(self):
        c = self.certificate
        return (f"Theorem1Design({self.status}: δ_max={self.delta_max:.4g} [{self.lmis}, {self.normalization}], "
                f"margin={c.margin:.3g}, {c.solver}, {c.solve_time:.3f} s)")


def theorem1(system: AffineSystem, lower, upper, Ma, lmis: str = "exact", normalization="min_trace", radius=1e9,
             solver="CLARABEL", relax=None, **kw) -> Theorem1Design:
    """Solve Theorem 1's LMIs for M_a and return the design with the exact δ_max.

    Parameters
    ----------
    system : AffineSystem
    lower, upper : float or array_like, shape (K,)
        The parameter box (3).
    Ma : array_like, shape (n, n) (or (n,) diagonal, or scalar μ_a for μ_a I)
        Symmetric positive definite design matrix of (19).
    lmis : {"exact", "scalar", "relaxed"}
        Which LMIs (:data:`LMI_VARIANTS`). "exact" (default): Theorem 1 as stated, (13), (15),
        (19); (15) is solved as linear equalities (see :mod:`robsat_lib.stability`), which is
        fast and well conditioned. "relaxed": Remark 2's relaxation, (13), (25)-(27) with
        N_i ⪰ 0 free; "scalar": the same with N_i = λ_i I.
    relax : array (K,), optional
        Fixed N_i = λ_i I instead of a named variant (``lmis`` is then reported as "custom");
        a bool or "scalar" here is the same as the corresponding ``lmis``.
    normalization : {"min_trace", "plain", "radius", "min_norm"}
        Which feasible P to take (module docstring); δ_max depends on it.

    Returns
    -------
    Theorem1Design

    Raises
    ------
    ValueError
        For a bad box or an M_a that is not symmetric positive definite (naming ``Ma``).

    References
    ----------
    Theorem 1, eqs. (16), (19), (20); Remark 2, eqs. (25)-(27).
    """
    M = check_Ma(Ma, system.n)
    if not np.any(M):
        raise ValueError("Ma must be positive definite for Theorem 1, got the zero matrix")
    lo, up = check_box(lower, upper, system.K)
    if relax is None:
        relax = _relax_of(lmis)
    else:
        lmis = ({v: k for k, v in LMI_VARIANTS.items()}.get(relax, "custom")
                if isinstance(relax, (bool, str)) else "custom")
    cert = aqs(system, lo, up, relax=relax, Ma=M, normalization=normalization, radius=radius, solver=solver, **kw)
    if cert.status == "certified":
        dm = delta_max(system, cert.P, M, lo, up)
    else:
        dm = float("nan")
    return Theorem1Design(cert.status, cert.P, dm, M, lo, up, normalization=normalization, certificate=cert,
                          system=system, lmis=lmis)


def paper_design(lmis: str = PAPER_LMIS, *, theta_e: float = paper.THETA_E, Ma=paper.MA, system=None,
                 normalization: str = "min_trace", **kw) -> Theorem1Design:
    """*The paper's design*: Theorem 1 for Section 5's box |θ_i| ≤ θ_e = 0.4 and M_a = diag(5e5 ×3, 5e2 ×3).

    The one definition of the design the book simulates (chapters 5, 6, 7 and the lab): the
    building :func:`robsat_lib.building.paper_building`, the min-trace P, and the LMIs
    :data:`PAPER_LMIS` = "relaxed", Remark 2's (13), (25)-(27) with N_i ⪰ 0. Why the relaxation
    and not Theorem 1's own (13), (15), (19), which are what the theorem states and solve faster
    here (our engine writes (15) as linear equalities): the paper's Remark 2 says that (15) is
    the difficulty of a numerical implementation and replaces it by (25)-(27), and Section 5
    computed its δ_max with LMI Lab, which needs strictly feasible LMIs and cannot solve (15)
    as written (it has no interior, chapter 3). So Remark 2 is what the paper most probably
    ran. It is also the larger feasible set (N_i = 0 turns a solution of (15), (19) into one of
    (25)-(27)), and the design whose simulations make Tables 3 and 4. The other variants stay
    one argument away (``lmis="exact"`` or ``"scalar"``) and chapter 5 compares all three.

    Parameters
    ----------
    lmis : {"exact", "scalar", "relaxed"}
        The variant (:data:`LMI_VARIANTS`); the default is the paper's.
    theta_e : float
        Half-width of the box; default :data:`robsat_lib.paper.THETA_E`.
    Ma : array_like
        Design matrix; default :data:`robsat_lib.paper.MA`.
    system : AffineSystem, optional
        Default: the shared building of Section 5.
    normalization : str
        Which feasible P (module docstring); δ_max depends on it.
    **kw
        Passed to :func:`theorem1` (``ma_margin``, ``margin_tol``, …).

    Returns
    -------
    Theorem1Design
    """
    system = paper_building() if system is None else system
    te = float(theta_e)
    return theorem1(system, -te, te, Ma, lmis=lmis, normalization=normalization, **kw)


def delta_max_table(system: AffineSystem, mus=(50, 5e2, 1e3, 5e3, 1e4, 5e4, 6e4), theta_e=paper.THETA_E,
                    normalization="radius", radius=1e9, lmis: str = PAPER_LMIS, progress=True):
    """Table 2: δ_max against μ_a (M_a = μ_a I) on |θ_i| ≤ θ_e.

    Returns
    -------
    list of (μ_a, status, δ_max)
        μ_a = 0 gives δ_max = 0 by definition (M_a = 0 admits no δ > 0).
    """
    from tqdm.auto import tqdm
    rows = []
    for mu in tqdm(list(mus), desc="Table 2", disable=not progress, leave=False):
        if mu == 0:
            cert = aqs(system, -theta_e, theta_e, relax=_relax_of(lmis))
            rows.append((0.0, "certified" if cert.certified else "not", 0.0))
            continue
        d = theorem1(system, -theta_e, theta_e, float(mu), lmis=lmis, normalization=normalization, radius=radius)
        rows.append((float(mu), d.status, d.delta_max))
    return rows


def bounds_table(system: AffineSystem, mus=(0, 10, 50, 100, 500), lower=paper.TABLE1_LOWER, normalization="min_trace",
                 radius=1e9, relax=False, upper_bracket=(0.5, 1000.0), rtol=2e-2, progress=True, ma_margin=None,
                 margin_tol=SEARCH_MARGIN):
    """Table 1: the largest certified θ̄ (θ̲ fixed) against μ_a with M_a = μ_a I.

    Defaults: Theorem 1's own LMIs (13), (15), (19) with the min-trace P (scale-free, so
    every μ_a > 0 has the same box in exact arithmetic). ``ma_margin`` is the slack ε
    demanded beyond M_a (see :meth:`robsat_lib.stability.LMIProblem.solve`): on boxes this
    large the default 1e-3 leaves a margin too thin for floating point to vouch for, and
    ε = 1 recovers the μ_a = 0 box. ``margin_tol`` is the check margin each certificate of the
    search must exceed (:data:`robsat_lib.stability.SEARCH_MARGIN` by default; print the rows'
    ``reported`` values, the digits that hold on every machine).

    Returns
    -------
    list of (μ_a, BoxSearch)
    """
    rows = []
    extra = {} if ma_margin is None else {"ma_margin": ma_margin}
    for mu in mus:
        r = largest_box(system, lower=lower, method="aqs", relax=relax, Ma=float(mu) if mu else None,
                        normalization=normalization, radius=radius, upper_bracket=upper_bracket, rtol=rtol,
                        progress=progress, desc=f"Table 1, μ_a={mu:g}", margin_tol=margin_tol,
                        **(extra if mu else {}))
        rows.append((float(mu), r))
    return rows
