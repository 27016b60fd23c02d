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

Numerics (see docs/design.md for the pipeline and the numerics)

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
  (:func:`~robsat_lib.stability.conic.rank_one_reduction`). The PSD cone it replaces has no interior,
  which is the numerical "difficulty" of Remark 2; without it the unrelaxed LMIs solve
  several times faster than the relaxation and certify boxes the cone form of (15) cannot
  (the relaxation, a larger feasible set, can still reach further). Other A_i keep the cone.
* **The solver.** The LMIs are assembled as conic data for Clarabel directly
  (:class:`LMIProblem`): everything that does not depend on the box is computed once,
  a re-solve only contracts it with the vertex coordinates. :class:`CvxpyLMIProblem`
  is the same problem in cvxpy (with (15) as a cone), kept as a readable reference and
  benchmark baseline. A few Clarabel settings are tried in turn (``driver.ATTEMPTS``), and
  every point returned, whatever the solver's status, goes to the numpy check. A re-solve of
  the same structure updates that structure's Clarabel solver with the new data instead of
  building one (presolve, chordal decomposition and Clarabel's equilibration off, our own
  equilibration of each box's data instead: ``driver.REUSE_SETTINGS``), which returns exactly
  what a new solver would.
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

The package, in the order of the pipeline:

* :mod:`.results`: :class:`Status`, :class:`CheckResult`, :class:`Certificate`;
* :mod:`.scaling`: the state and time scaling (:func:`scaling`);
* :mod:`.checker`: the independent numpy check (:func:`check_certificate`; no solver import);
* :mod:`.spec`: :class:`LMISpec` (the structure of a problem), :class:`SolveContext`, and
  :class:`LMIFormulation`, the shared start and end of a solve;
* :mod:`.conic`: the conic assembly (:class:`ConicForm`, :meth:`LMIProblem.conic_data`);
* :mod:`.driver`: the Clarabel driver with its settings ladder (:class:`LMIProblem`,
  :func:`get_problem`, :func:`solver_settings`);
* :mod:`.farkas`: the check of an infeasibility certificate (:func:`check_farkas`);
* :mod:`.cvxpy_reference`: ``CvxpyLMIProblem``, imported (with cvxpy) only when asked for;
* :mod:`.verdicts`: :func:`quadratic_stability`, :func:`aqs`;
* :mod:`.search`: :func:`largest_box`, :class:`BoxSearch`.

See docs/design.md for the pipeline and the numerics.
"""
from .results import Status, CheckResult, Certificate
from .scaling import Scaling, scaling
from .checker import MARGIN_TOL, SEARCH_MARGIN, check_certificate, check_Ma, rank_one_factors, unstable_vertex
from .spec import NORMALIZATIONS, LMISpec, SolveContext, LMIFormulation
from .conic import ConicForm
from .farkas import check_farkas, farkas_reach
from .driver import LMIProblem, get_problem, solver_settings
from .verdicts import quadratic_stability, aqs
from .search import BoxSearch, largest_box

__all__ = [
    "Certificate", "CheckResult", "BoxSearch", "LMIProblem", "CvxpyLMIProblem",
    "quadratic_stability", "aqs", "check_certificate", "largest_box", "check_Ma",
    "NORMALIZATIONS", "rank_one_factors", "MARGIN_TOL", "SEARCH_MARGIN", "solver_settings",
    "get_problem", "Status", "scaling", "Scaling", "check_farkas", "farkas_reach", "unstable_vertex",
    "LMISpec", "SolveContext", "LMIFormulation", "ConicForm",
]


def __getattr__(name):
    # the cvxpy reference (and cvxpy itself) is imported only by whoever uses it
    if name == "CvxpyLMIProblem":
        from .cvxpy_reference import CvxpyLMIProblem
        return CvxpyLMIProblem
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
