"""What an LMI problem is, before any solver sees it.

:class:`LMISpec` is the structure of a problem (quadratic stability, (13)-(15), the relaxations
(25)-(27) with N_i ⪰ 0, N_i = λ_i I decided or fixed, M_a of (19), the normalisation, the
positivity (13) at one vertex or all); it is hashable, so compiled problems are cached per spec.
:class:`SolveContext` holds what one solve shares between its start and its end (the box, M_a,
the vertices, the strictness matrix of (14)/(19)). :class:`LMIFormulation` is the base of both
formulations: it validates, runs the eigenvalue pre-check (:meth:`~LMIFormulation.begin`) and
turns a solver's point into a verdict through the numpy check (:meth:`~LMIFormulation.finish`).
See docs/design.md for the pipeline and the numerics.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..building import AffineSystem, check_box
from .checker import check_certificate, check_Ma, unstable_vertex
from .results import Certificate, Status
from .scaling import Scaling, scaling

__all__ = ["NORMALIZATIONS", "EPS_MA", "LMISpec", "SolveContext", "LMIFormulation"]

NORMALIZATIONS = ("min_trace", "plain", "radius", "min_norm")
EPS_MA = 1e-3             # strict (19)/(25): L + M̃_a ⪯ −EPS_MA·‖M̃_a‖·I in scaled units
_METHODS = {"none": "aqs", "full": "aqs-relaxed", "scalar": "aqs-relaxed(λI)", "fixed": "aqs-relaxed(fixed λI)"}


def _relax_mode(relax, K):
    """("none" | "full" | "scalar" | "fixed", λ as a tuple or None) from the ``relax`` argument."""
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
    return "fixed", tuple(lam.tolist())


@dataclass(frozen=True)
class LMISpec:
    """The structure of an LMI problem (everything but the box and M_a's value).

    Build it with :meth:`build`, which validates the arguments of :func:`robsat_lib.stability.aqs`.
    ``relax_mode`` is "none" ((15) exactly), "full" (N_i ⪰ 0), "scalar" (N_i = λ_i I, λ_i decided)
    or "fixed" (N_i = λ_i I with ``lam`` given, physical units).
    """

    system: AffineSystem
    quadratic: bool
    relax_mode: str
    lam: tuple | None
    normalization: str
    radius: float
    with_Ma: bool
    positivity: str

    @classmethod
    def build(cls, system, quadratic=False, relax=True, normalization="min_trace", radius=1e9,
              with_Ma=False, positivity="one") -> "LMISpec":
        """Validate and return the spec; raises ValueError naming the bad argument."""
        if normalization not in NORMALIZATIONS:
            raise ValueError(f"normalization must be one of {NORMALIZATIONS}, got {normalization!r}")
        if positivity not in ("one", "all"):
            raise ValueError(f"positivity must be 'one' or 'all', got {positivity!r}")
        if not (np.isfinite(radius) and radius > 0):
            raise ValueError(f"radius must be a positive number, got {radius}")
        mode, lam = ("none", None) if quadratic else _relax_mode(relax, system.K)
        return cls(system, bool(quadratic), mode, lam, normalization, float(radius), bool(with_Ma), positivity)

    @property
    def method(self) -> str:
        """The label of :attr:`Certificate.method`, e.g. "aqs-relaxed +Ma [min_trace]"."""
        m = "quadratic" if self.quadratic else _METHODS[self.relax_mode]
        return m + (" +Ma" if self.with_Ma else "") + f" [{self.normalization}]"


@dataclass(frozen=True, eq=False)
class SolveContext:
    """What one solve shares between :meth:`LMIFormulation.begin` and :meth:`LMIFormulation.finish`."""

    lo: np.ndarray       # the box, (K,)
    up: np.ndarray
    M: np.ndarray        # M_a, physical (n, n) (zero without M_a)
    method: str
    t0: float            # perf_counter at the start
    V: np.ndarray        # vertices (2^K, K)
    cscale: float        # ‖M̃_a‖ (1 without M_a): the LMIs are solved for M̃_a / ‖M̃_a‖
    Cbase: np.ndarray    # constant part of every vertex LMI, scaled: M̃_a/‖M̃_a‖ + εI, or I


class LMIFormulation:
    """Base of :class:`~robsat_lib.stability.LMIProblem` and ``CvxpyLMIProblem``: the spec and the
    shared start and end of a solve."""

    def __init__(self, system: AffineSystem, quadratic=False, relax=True, normalization="min_trace",
                 radius=1e9, with_Ma=False, positivity="one"):
        self.spec = LMISpec.build(system, quadratic, relax, normalization, radius, with_Ma, positivity)
        self.sc: Scaling = scaling(system)
        self.lam = None if self.spec.lam is None else np.array(self.spec.lam)

    system = property(lambda self: self.spec.system)
    quadratic = property(lambda self: self.spec.quadratic)
    relax_mode = property(lambda self: self.spec.relax_mode)
    normalization = property(lambda self: self.spec.normalization)
    radius = property(lambda self: self.spec.radius)
    with_Ma = property(lambda self: self.spec.with_Ma)
    positivity = property(lambda self: self.spec.positivity)

    def begin(self, lower, upper, Ma, ma_margin=None):
        """Start of a solve: validated box and M_a, the method label, the vertices, the
        eigenvalue pre-check, and the strictness matrix of (14)/(19) in scaled units.

        Returns (context, certificate): ``certificate`` is the proven "infeasible" verdict when a
        vertex A(ω) is not Hurwitz (then ``context`` is None), else None.
        """
        system, n = self.system, self.system.n
        lo, up = check_box(lower, upper, system.K)
        M = check_Ma(Ma, n)
        if self.with_Ma != bool(np.any(M)):
            raise ValueError(f"this problem was built with_Ma={self.with_Ma} but Ma={Ma!r}")
        method = self.spec.method
        t0 = time.perf_counter()
        V = system.vertices(lo, up)
        bad = unstable_vertex(system, V)
        if bad is not None:
            return None, Certificate(status=Status.INFEASIBLE, P=None, margin=float("nan"),
                                     solver="eigenvalue pre-check", solve_time=time.perf_counter() - t0,
                                     method=method, lower=lo, upper=up,
                                     message=("A(ω) is not Hurwitz at the vertex ω = ("
                                              + ", ".join(f"{v:+g}" for v in V[bad]) + "): no P can exist."))
        Mt = self.sc.to_scaled(M, time=True)
        if self.with_Ma:
            # strictness of (19)/(25): L + M̃_a ⪯ −ε‖M̃_a‖I; solved for M̃_a/‖M̃_a‖ and scaled back
            # (homogeneity), so ε is relative
            eps = EPS_MA if ma_margin is None else float(ma_margin)
            if not (np.isfinite(eps) and eps > 0):
                raise ValueError(f"ma_margin must be a positive number, got {ma_margin!r}")
            cscale = float(np.linalg.norm(Mt, 2))
            Cbase = Mt / cscale + eps * np.eye(n)
        else:
            cscale, Cbase = 1.0, np.eye(n)          # (14) strict: L(ω) ⪯ −I in scaled units
        return SolveContext(lo=lo, up=up, M=M, method=method, t0=t0, V=V, cscale=cscale, Cbase=Cbase), None

    def inconclusive(self, ctx: SolveContext, solver, message, solver_time=float("nan"), check=None):
        """The "inconclusive" certificate of this solve."""
        return Certificate(status=Status.INCONCLUSIVE, P=None, margin=float("nan"), solver=solver,
                           solve_time=time.perf_counter() - ctx.t0, method=ctx.method, lower=ctx.lo, upper=ctx.up,
                           message=message, solver_time=solver_time, check=check)

    def finish(self, ctx: SolveContext, Pphys, Nphys, solver, solver_time, objective, margin_tol,
               objective_low=None) -> Certificate:
        """End of a solve: the numpy check, the feasibility radius, the verdict.

        ``objective`` and ``objective_low`` (a dual lower bound, if the solver gives one) are in
        physical units; for ``"radius"`` they are the smallest norm of the decision vector.
        """
        system, lo, up, method = self.system, ctx.lo, ctx.up, ctx.method
        Mchk = ctx.M if self.with_Ma else None
        chk = check_certificate(system, lo, up, Pphys, Nphys, Mchk)
        elapsed = time.perf_counter() - ctx.t0
        common = dict(margin=float("nan"), solver=solver, solve_time=elapsed, method=method, lower=lo, upper=up,
                      solver_time=solver_time, check=chk)
        note = "the numpy check of every LMI passed"
        if self.normalization == "radius":
            # the smallest decision vector satisfying the LMIs; LMI Lab's test is whether a
            # feasible point lies within the feasibility radius R. The refusal rests on the dual
            # bound where there is one: by weak duality no solution is smaller.
            rho = objective
            rho_low = rho if objective_low is None else objective_low
            if min(rho, rho_low) > self.radius * (1 + 1e-3):
                return Certificate(status=Status.INFEASIBLE, P=None, N=None, objective=rho, **common,
                                   message=f"the smallest P satisfying the LMIs has norm ≥ {rho_low:.4g} > radius "
                                   f"R={self.radius:g}")
            if rho > self.radius * (1 - 1e-3):
                return Certificate(status=Status.INCONCLUSIVE, P=None, N=None, objective=rho, **common,
                                   message=f"the smallest P has norm {rho:.4g}, too close to R={self.radius:g}")
            # represent the design by the largest P within the radius (scaling up keeps every LMI)
            grow = self.radius / rho
            Pphys = Pphys * grow
            Nphys = None if Nphys is None else Nphys * grow
            chk = check_certificate(system, lo, up, Pphys, Nphys, Mchk)
            note += f"; smallest norm {rho:.4g}, P scaled out to the radius R={self.radius:g}"
        if chk.margin > margin_tol:
            return Certificate(status=Status.CERTIFIED, P=Pphys, margin=chk.margin, solver=solver, solve_time=elapsed,
                               method=method, lower=lo, upper=up, N=Nphys, message=note, solver_time=solver_time,
                               check=chk, objective=objective)
        return Certificate(status=Status.INCONCLUSIVE, P=None, margin=float("nan"), solver=solver,
                           solve_time=elapsed, method=method, lower=lo, upper=up,
                           message=f"{solver} returned a point whose numpy check margin is {chk.margin:.3g}",
                           solver_time=solver_time, check=chk)
