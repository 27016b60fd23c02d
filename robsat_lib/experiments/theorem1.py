"""Chapter 5 (Theorem 1): the design, Tables 1-2 and Fig. 4.

:func:`design` is the cached form of :func:`robsat_lib.synthesis.theorem1` on the building of
Section 5, :func:`paper_design` the paper's design (its defaults); Table 1's largest certified
boxes (:func:`table1_bounds`), Table 2's δ_max against μ_a (:func:`table2_delta`, and under
LMI Lab's feasibility radius, :func:`table2_radius`) and Fig. 4's δ_max against θ_e
(:func:`fig4_curve`).

See docs/design.md for the pipeline and the numerics.
"""
from __future__ import annotations

import numpy as np

from . import machine
from .certificates import aqs_lyapunov, search_summary
from ..cache import cached
from ..paper import MA_DIAG, THETA_E, U_MAX
from ..stability import SEARCH_MARGIN
from ..synthesis import LMI_VARIANTS, PAPER_LMIS

__all__ = ["design", "paper_design", "table1_bounds", "table2_delta", "table2_radius", "fig4_curve"]


@cached
def design(theta_e: float = THETA_E, Ma=MA_DIAG, lmis: str = PAPER_LMIS, normalization: str = "min_trace",
           margin_tol: float | None = None) -> dict:
    """Theorem 1 on |θ_i| ≤ θ_e for the building of Section 5, as picklable essentials.

    One call of :func:`robsat_lib.synthesis.theorem1` (the only Theorem 1 path) with the LMI
    variant ``lmis`` (:data:`robsat_lib.synthesis.LMI_VARIANTS`; default the paper's,
    :data:`robsat_lib.synthesis.PAPER_LMIS`) and its exact δ_max of (20). The defaults are *the
    paper's design* (:func:`paper_design`).

    Parameters
    ----------
    theta_e : float
    Ma : float or tuple
        Scalar μ_a (M_a = μ_a I; 0 gives plain AQS, the gain-scheduled case, with δ_max = 0) or
        the length-n diagonal.
    lmis : {"exact", "scalar", "relaxed"}
    normalization : str
    margin_tol : float or None
        Overrides the smallest check margin accepted as a proof (M_a = μ_a I is badly
        conditioned in the engine's scaled coordinates; its certified margins are ~1e-10).

    Returns
    -------
    dict
        ``status``, ``P`` (K+1, n, n), ``Ma`` (n, n), ``theta_e``, ``lmis``, ``delta_max``
        (exact; NaN unless certified), ``slope`` = δ_max·BᵀP0 (N per unit of state: the slope of
        the saturation function of (16)), ``controller`` (the law (16) with δ = δ_max and
        u_max = U_MAX, a FeedbackLaw; None unless certified with a finite δ_max > 0), ``gain``
        (its row g: u = −u_max·sat(g·x), 1/unit of state), ``margin``, ``message``, ``repr``,
        ``convexity_violation`` (how far the solver's (15)/(26)/(27) and N_i ⪰ 0 are violated, in the
        check's scaled coordinates; the check charges it to the margin).
    """
    from ..synthesis import theorem1
    system = machine.current_building()
    M = float(Ma) * np.eye(system.n) if np.ndim(Ma) == 0 else np.diag(np.asarray(Ma, dtype=float))
    kw = {} if margin_tol is None else {"margin_tol": float(margin_tol)}
    te = float(theta_e)
    out = {"Ma": M, "theta_e": te, "lmis": lmis, "delta_max": float("nan"), "slope": None, "controller": None,
           "gain": None}
    if not np.any(M):  # M_a = 0: the AQS P of the gain-scheduled law; no δ > 0 satisfies (20)
        cert = aqs_lyapunov(-te, te, relax=LMI_VARIANTS[lmis], normalization=normalization, margin_tol=margin_tol)
        out.update(status=cert["status"], P=cert["P"], margin=cert["margin"], message=cert["message"],
                   repr=f"AQS ({cert['status']}, no M_a)")
        if cert["status"] == "certified":
            out.update(delta_max=0.0, slope=np.zeros(system.n))
        return out
    d = theorem1(system, -te, te, M, lmis=lmis, normalization=normalization, **kw)
    check = getattr(d.certificate, "check", None)
    out.update(status=d.status, P=None if d.P is None else np.asarray(d.P), margin=d.certificate.margin,
               message=d.certificate.message, repr=repr(d), delta_max=float(d.delta_max),
               convexity_violation=float("nan") if check is None else float(check.convexity_violation))
    if d.status == "certified" and np.isfinite(d.delta_max):
        out["slope"] = d.gain()
        if d.delta_max > 0:
            law = d.controller(u_max=U_MAX)
            out.update(controller=law, gain=np.asarray(law.gain))
    return out


def paper_design() -> dict:
    """*The paper's design*, Section 5's box and M_a with :data:`robsat_lib.synthesis.PAPER_LMIS`:
    :func:`design` at its defaults (the cached form of :func:`robsat_lib.synthesis.paper_design`)."""
    return design()


@cached
def table2_delta(mu_as=(0.0, 5e1, 5e2, 1e3, 5e3, 1e4, 5e4, 6e4), theta_e: float = THETA_E, lmis: str = PAPER_LMIS,
                 solve_at=(5e2, 5e4), margin_tol: float = 1e-12) -> dict:
    """Table 2: δ_max for M_a = μ_a I on |θ_i| ≤ θ_e, with our min-trace normalisation of P.

    The LMIs are solved at μ_a = 0 and at ``solve_at``; the other rows follow exactly from the
    homogeneity in (P, N, M_a) (min-trace P scales with μ_a, δ_max as 1/μ_a) — the solved
    rows check it (``solved`` says which rows were solved).

    Returns {μ_a: {"delta_max", "gain_norm" (|δ_max BᵀP0|), "P0_norm" (‖P0‖₂), "status"}};
    μ_a = 0 uses the plain AQS P (no M_a), for which δ_max = 0.
    """
    out = {}
    base = {}
    for mu in (0.0,) + tuple(solve_at):
        base[mu] = design(theta_e, float(mu), lmis, margin_tol=margin_tol)
    ref = float(solve_at[0])
    for mu in map(float, mu_as):
        if mu in base:
            d, a = base[mu], 1.0
        else:  # homogeneity of (13), (19), (25)-(27): P(μ) = (μ/ref)·P(ref) for the min-trace P
            d, a = base[ref], mu / ref
        out[mu] = {"delta_max": d["delta_max"] / a, "status": d["status"], "solved": mu in base,
                   "gain_norm": float(np.linalg.norm(d["slope"])) if d["slope"] is not None else 0.0,
                   "P0_norm": a * float(np.linalg.norm(d["P"][0], 2)) if d["P"] is not None else float("nan")}
    return out


@cached
def fig4_curve(theta_es=(0.1, 0.2, 0.3, 0.4), Ma=MA_DIAG, lmis: str = PAPER_LMIS,
               margin_tol: float = 1e-12) -> dict:
    """Fig. 4: δ_max and the gain δ_max·BᵀP0 of (16) against the bound θ_e of the box |θ_i| ≤ θ_e.

    Returns {"theta_e", "delta_max", "gain_norm", "P0_norm", "status"} as lists (min-trace P).
    """
    rows = [design(te, Ma, lmis, margin_tol=margin_tol) for te in theta_es]
    return {"theta_e": list(map(float, theta_es)), "delta_max": [r["delta_max"] for r in rows],
            "gain_norm": [float(np.linalg.norm(r["slope"])) if r["slope"] is not None else float("nan") for r in rows],
            "P0_norm": [float(np.linalg.norm(r["P"][0], 2)) if r["P"] is not None else float("nan") for r in rows],
            "status": [r["status"] for r in rows]}


@cached
def _table1_row(mu_a: float, lower: float, upper_bracket: tuple, rtol: float, relax, ma_margin,
                margin_tol: float) -> dict:
    """One row of Table 1 (called by :func:`table1_bounds` with canonical positional arguments,
    so that chapters asking for the same row share one cache entry)."""
    from ..synthesis import bounds_table
    extra = {} if ma_margin is None else {"ma_margin": float(ma_margin)}
    (_, r), = bounds_table(machine.current_building(), mus=(mu_a,), lower=lower, normalization="min_trace", relax=relax,
                           upper_bracket=upper_bracket, rtol=rtol, progress=False, margin_tol=margin_tol, **extra)
    return search_summary(r)


@cached
def table1_bounds(mu_as=(0.0, 10.0, 50.0, 100.0, 500.0), lower: float = -0.99, upper_bracket=(0.5, 1000.0),
                  rtol: float = 2e-2, relax=False, ma_margin: float | None = None,
                  margin_tol: float = SEARCH_MARGIN) -> dict:
    """Table 1: the largest certified θ̄ with θ̲ = ``lower`` for M_a = μ_a I (μ_a = 0: plain AQS, law (12)).

    Each row is :func:`robsat_lib.synthesis.bounds_table` (the search of
    :func:`robsat_lib.stability.largest_box`: a geometric grid from the top of
    ``upper_bracket`` down, then bisection to relative width ``rtol``), min-trace P.

    Parameters
    ----------
    mu_as : tuple of float
        The μ_a of the rows (0 gives the gain-scheduled law's box, no M_a).
    relax : bool, "scalar" or tuple
        False (default): Theorem 1's own LMIs (13), (15), (19), with (15) as linear equalities.
        True: Remark 2's (13), (25)-(27) with N_i free; "scalar": N_i = λ_i I.
    ma_margin : float or None
        ε of the strict (19), L + M̃_a ⪯ −ε‖M̃_a‖I (engine default 1e-3 when None); ignored for
        μ_a = 0, which has no M_a.
    margin_tol : float
        Check margin every certificate of the search must exceed (default
        :data:`robsat_lib.stability.SEARCH_MARGIN`, at which a 1e-10 change of the data cannot
        undo a verdict; 1e-12 searches to the floor of the check, where the digits are noise).

    Returns
    -------
    dict
        {μ_a: {"upper" (NaN if nothing was certified), "reported" (upper rounded down to a power
        of ten: what the book prints), "steps" [(θ̄, verdict)], "n_solves",
        "elapsed" (s), "per_solve" (s), "margin" (numpy check margin of the last certificate),
        "margin_tol", "method"}}.
    """
    lo_b, hi_b = map(float, upper_bracket)
    relax = relax if isinstance(relax, (bool, str)) else tuple(np.atleast_1d(np.asarray(relax, float)).tolist())
    out = {}
    for mu in map(float, mu_as):
        eps = None if (mu == 0 or ma_margin is None) else float(ma_margin)
        out[mu] = _table1_row(mu, float(lower), (lo_b, hi_b), float(rtol), relax, eps, float(margin_tol))
    return out


@cached
def table2_radius(mu_as=(5e1, 5e2, 1e3, 5e3, 1e4, 5e4, 6e4), theta_e: float = THETA_E, radius: float = 1e9) -> dict:
    """Table 2 under LMI Lab's feasibility radius: {μ_a: (status, δ_max)} for M_a = μ_a I on |θ_i| ≤ θ_e.

    Uses :func:`robsat_lib.synthesis.delta_max_table` with ``normalization="radius"``: the smallest
    decision vector satisfying (13), (25)-(27), scaled out to the sphere of radius R.
    """
    from ..synthesis import delta_max_table
    rows = delta_max_table(machine.current_building(), mus=tuple(mu_as), theta_e=theta_e, normalization="radius",
                           radius=radius, progress=False)
    return {float(mu): (status, float(d)) for mu, status, d in rows}
