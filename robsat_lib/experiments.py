"""Each table and figure of the paper as a cached function: orchestration only.

The mathematics lives where it belongs (:mod:`robsat_lib.building`, :mod:`robsat_lib.stability`,
:mod:`robsat_lib.synthesis`, :mod:`robsat_lib.simulate`); the paper's published values and
settings in :mod:`robsat_lib.paper`; the disk cache in :mod:`robsat_lib.cache`. What stays here
runs them on the building of Section 5 for each chapter, caches the results, and formats the
numbers the book prints (:func:`headline_numbers`).

See docs/design.md for the pipeline and the numerics.
"""
from __future__ import annotations

import contextlib
import functools
import tempfile

import numpy as np

from . import cache
from .building import affine_P, paper_building
from .building import energy_lyapunov as _energy_lyapunov
from .cache import cached, clear_cache
from .ground import el_centro
from .simulate import simulate
from .paper import FIG3_THETA, MA_DIAG, PAPER, PGA_G, THETA_E, U_MAX
from .stability import SEARCH_MARGIN
from .synthesis import LMI_VARIANTS, PAPER_LMIS, S_matrix
from .stability import rank_one_factors  # noqa: F401  (chapter 3 calls ex.rank_one_factors)

__all__ = ["PAPER", "cached", "clear_cache", "compare", "uncontrolled_peaks"]

# --- the building every experiment uses, and "another machine" -----------------------------
_MACHINE: dict = {}          # set only inside another_machine(): a perturbed building, its own cache


def _building():
    """The building of Section 5 (:func:`robsat_lib.building.paper_building`; perturbed inside
    :func:`another_machine`)."""
    return _MACHINE.get("building") or paper_building()


@contextlib.contextmanager
def another_machine(relative: float = 1e-10, seed: int = 0, **clarabel_settings):
    """Simulate another machine on this one: every experiment inside the block runs on the
    building with its m, k, c changed by a relative ``relative``
    (:func:`robsat_lib.building.perturbed_three_story`) and with extra Clarabel settings
    (:func:`robsat_lib.stability.solver_settings`), in a fresh cache of its own.

    A printed number that changes inside this block is noise, not a result
    (tests/test_reproducible.py). Not re-entrant.
    """
    from .building import perturbed_three_story
    from .stability import solver_settings
    if _MACHINE:
        raise RuntimeError("another_machine() blocks cannot be nested")
    with (tempfile.TemporaryDirectory(prefix="robsat-machine-") as tmp, solver_settings(**clarabel_settings),
          cache.redirected(tmp)):
        _MACHINE.update(building=perturbed_three_story(relative, seed) if relative else None)
        try:
            yield
        finally:
            _MACHINE.clear()


# --- tables ----------------------------------------------------------------------------------
def compare(ours, paper, label: str = "", digits: int = 2):
    """A pandas table of paper, ours, difference and relative difference (%) for matching sequences."""
    import pandas as pd
    ours = np.asarray(ours, dtype=float)
    paper = np.asarray(paper, dtype=float)
    if ours.shape != paper.shape:
        raise ValueError(f"ours has shape {ours.shape} but paper has shape {paper.shape}")
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(paper != 0, 100 * (ours - paper) / paper, np.nan)
    df = pd.DataFrame({"paper": paper, "ours": ours.round(digits + 1), "difference": (ours - paper).round(digits + 1),
                       "difference (%)": rel.round(1)})
    if label:
        df.index.name = label
    return df


@cached
def uncontrolled_peaks(record: str = "chopra", theta: float | tuple = 0.0, pga_g: float = PGA_G):
    """Peak drifts (cm) and absolute accelerations (m/s²) of the building without control.

    Returns a dict with ``drift_cm`` (3,), ``acc`` (3,) and the record's name.
    """
    motion = el_centro(pga_g, record)
    r = simulate(_building(), None, motion, theta=theta)
    return {"drift_cm": r.peak_drift * 100, "acc": r.peak_abs_acc, "record": motion.name}


# --- chapters 4-5 (bang-bang, Theorem 1) ---------------------------------------------------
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
    from .stability import aqs
    Ma = None if Ma is None else (np.asarray(Ma, dtype=float) if np.ndim(Ma) else float(Ma))
    kw = {} if margin_tol is None else {"margin_tol": float(margin_tol)}
    cert = aqs(_building(), lower, upper, relax=relax, Ma=Ma, normalization=normalization, **kw)
    return _cert_dict(cert)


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
        (its row g: u = −u_max·sat(g·x), 1/unit of state), ``margin``, ``message``, ``repr``.
    """
    from .synthesis import theorem1
    system = _building()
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
    out.update(status=d.status, P=None if d.P is None else np.asarray(d.P), margin=d.certificate.margin,
               message=d.certificate.message, repr=repr(d), delta_max=float(d.delta_max))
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


def _search_summary(r) -> dict:
    """The picklable essentials of a :class:`robsat_lib.stability.BoxSearch`."""
    c = r.certificate
    n = len(r.steps)
    return {"upper": r.upper, "reported": r.reported, "lower": r.lower, "steps": list(r.steps), "n_solves": n,
            "elapsed": r.elapsed, "per_solve": r.elapsed / max(n, 1), "method": r.method,
            "margin_tol": r.margin_tol, "margin": float("nan") if c is None else float(c.margin)}


@cached
def _table1_row(mu_a: float, lower: float, upper_bracket: tuple, rtol: float, relax, ma_margin,
                margin_tol: float) -> dict:
    """One row of Table 1 (called by :func:`table1_bounds` with canonical positional arguments,
    so that chapters asking for the same row share one cache entry)."""
    from .synthesis import bounds_table
    extra = {} if ma_margin is None else {"ma_margin": float(ma_margin)}
    (_, r), = bounds_table(_building(), mus=(mu_a,), lower=lower, normalization="min_trace", relax=relax,
                           upper_bracket=upper_bracket, rtol=rtol, progress=False, margin_tol=margin_tol, **extra)
    return _search_summary(r)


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
    from .synthesis import delta_max_table
    rows = delta_max_table(_building(), mus=tuple(mu_as), theta_e=theta_e, normalization="radius",
                           radius=radius, progress=False)
    return {float(mu): (status, float(d)) for mu, status, d in rows}


# --- chapter 6 (numerical example) ---------------------------------------------------------


def paper_vs_ours(ours: dict, paper: dict) -> "pd.DataFrame":
    """One table of paper / ours / difference (%) per (controller, story), drift (cm) and acceleration (m/s²).

    ``ours`` and ``paper`` map a controller name to {"drift_cm": (3,), "acc": (3,)}; the
    controllers of ``paper`` are shown, in its order.
    """
    import pandas as pd
    rows = []
    for name, p in paper.items():
        o = ours[name]
        for j in range(len(p["drift_cm"])):
            rows.append({"controller": name, "story": j + 1,
                         "d paper (cm)": p["drift_cm"][j], "d ours (cm)": o["drift_cm"][j],
                         "d diff (%)": 100 * (o["drift_cm"][j] / p["drift_cm"][j] - 1),
                         "acc paper (m/s²)": p["acc"][j], "acc ours (m/s²)": o["acc"][j],
                         "acc diff (%)": 100 * (o["acc"][j] / p["acc"][j] - 1)})
    return pd.DataFrame(rows).set_index(["controller", "story"])


@cached
def example_controllers(record: str = "chopra", theta_e: float = THETA_E) -> dict:
    """The controllers of Table 3: LQR, MBBC, SSMC (tuned on ``record``) and the proposed law (16).

    Returns {"LQR", "MBBC", "SSMC", "Proposed"} → FeedbackLaw (u_max = 700 N).
    """
    from .controllers import comparison_controllers
    cc = comparison_controllers(_building(), U_MAX, motion=el_centro(PGA_G, record))
    out = {k: cc[k] for k in ("LQR", "MBBC", "SSMC")}
    out["Proposed"] = design(theta_e)["controller"]
    return out


def _law(name: str, record: str, theta_e: float = THETA_E):
    return None if name == "No control" else example_controllers(record, theta_e)[name]


@cached
def peak_table(names: tuple = ("No control", "LQR", "MBBC", "SSMC", "Proposed"), theta=0.0,
               record: str = "chopra", t_end: float | None = None) -> dict:
    """Peak drifts (cm), absolute accelerations (m/s²) and force (N) of each controller at θ.

    Returns {name: {"drift_cm" (3,), "acc" (3,), "peak_force"}} — the rows of Tables 3-4.
    """
    system, motion = _building(), el_centro(PGA_G, record)
    out = {}
    for name in names:
        r = simulate(system, _law(name, record), motion, theta=theta, t_end=t_end)
        out[name] = {"drift_cm": r.peak_drift * 100, "acc": r.peak_abs_acc, "peak_force": r.peak_force}
    return out


def table3(record: str = "chopra", t_end: float | None = None) -> dict:
    """Table 3 (nominal system): :func:`peak_table` for the five columns of the paper."""
    return peak_table(("No control", "LQR", "MBBC", "SSMC", "Proposed"), 0.0, record, t_end)


def table4(record: str = "chopra", t_end: float | None = None) -> dict:
    """Table 4: {θ: peak_table} for θ_i = +0.4 and θ_i = −0.4 (all six), No control / SSMC / Proposed."""
    return {th: peak_table(("No control", "SSMC", "Proposed"), th, record, t_end) for th in (0.4, -0.4)}


@cached
def histories(names: tuple = ("No control", "LQR", "Proposed"), theta=0.0, record: str = "chopra",
              t_end: float | None = None) -> dict:
    """Time histories for Figs. 2-3: {name: {"t" (s), "d1" (m), "a3" (m/s²), "u" (N)}}."""
    system, motion = _building(), el_centro(PGA_G, record)
    out = {}
    for name in names:
        r = simulate(system, _law(name, record), motion, theta=theta, t_end=t_end)
        out[name] = {"t": r.t, "d1": r.drift[:, 0], "a3": r.abs_acc[:, 2], "u": r.u}
    return out


@cached
def fig5_forces(theta_es: tuple = (0.01, 0.2, 0.4), record: str = "chopra", t_end: float | None = None) -> dict:
    """Fig. 5: the proposed law designed for |θ_i| ≤ θ_e, each run on the nominal building.

    Returns {θ_e: {"delta_max", "gain" (n,), "status", "t", "u" (N), "drift_cm" (3,), "saturated"}};
    ``saturated`` is the fraction of time steps with |u| = u_max.
    """
    system, motion = _building(), el_centro(PGA_G, record)
    out = {}
    for te in theta_es:
        d = design(te)
        if d["controller"] is None:  # not certified: no law to run, and never "no control" in disguise
            out[te] = {"delta_max": d["delta_max"], "gain": None, "status": d["status"], "t": None, "u": None,
                       "drift_cm": None, "saturated": float("nan")}
            continue
        r = simulate(system, d["controller"], motion, t_end=t_end)
        out[te] = {"delta_max": d["delta_max"], "gain": d["gain"], "status": d["status"], "t": r.t, "u": r.u,
                   "drift_cm": r.peak_drift * 100,
                   "saturated": float(np.mean(np.abs(r.u) >= U_MAX * (1 - 1e-9)))}
    return out


def lyapunov_values(P: np.ndarray, theta, x: np.ndarray) -> np.ndarray:
    """V(x, θ) = xᵀP(θ)x (eq. (5)) along a trajectory x (N, n), with P(θ) of (6) (:func:`~robsat_lib.building.affine_P`)."""
    Pt = affine_P(P, theta)
    return np.sum((x @ Pt) * x, axis=1)


def pointwise_conditions(theta, theta_e: float = THETA_E) -> dict:
    """The proof of Theorem 1 evaluated at one θ (in or out of the design box).

    V̇ ≤ xᵀ[A(θ)ᵀP(θ) + P(θ)A(θ) + M_a]x − xᵀ[M_a + βδ S(θ)]x with 0 < β ≤ 1 (eq. (21)), so
    V is a Lyapunov function of the saturated loop at this θ when P(θ) ≻ 0, the first bracket
    ≺ 0 and M_a + δ_max S(θ) ≻ 0. Returns the three extreme eigenvalues (normalised by the
    size of the terms: positive / negative / positive means the condition holds) and ``holds``.
    """
    d = design(theta_e)
    system = _building()
    th = system.theta(theta)
    P, Ma = d["P"], d["Ma"]
    Pt = affine_P(P, th)
    A = system.A(th)
    L = A.T @ Pt + Pt @ A + Ma
    S = S_matrix(system, P, th)
    # congruence by Ma^{-1/2} makes the three tests comparable (eigenvalues relative to M_a)
    W = np.diag(1 / np.sqrt(np.diag(Ma)))
    pos = float(np.linalg.eigvalsh(W @ Pt @ W).min() / np.linalg.eigvalsh(W @ Pt @ W).max())
    lyap = float(np.linalg.eigvalsh(W @ L @ W).max())
    gain = float(np.linalg.eigvalsh(W @ (Ma + d["delta_max"] * S) @ W).min())
    return {"P_positive": pos, "lyapunov_19": lyap, "force_20": gain,
            "holds": bool(pos > 0 and lyap < 0 and gain > 0)}


def _free_decay_run(system, law, motion, theta, P, t_end, t_rec, h=1e-3):
    r = simulate(system, law, motion, theta=theta, t_end=t_end, h=h)
    V = lyapunov_values(P, theta, r.x)
    k = int(np.searchsorted(r.t, t_rec))
    Vr = V[k:]
    rise = np.max(np.diff(Vr) / np.maximum(Vr[:-1], 1e-300))  # largest relative one-step increase after the record
    return r, V, k, {"peak_drift_cm": r.peak_drift * 100, "peak_acc": r.peak_abs_acc,
                     "V_record_end": float(V[k]), "V_end": float(V[-1]), "V_max_rise_after": float(rise),
                     "x_end": float(np.max(np.abs(r.x[-1]))), "x_record_end": float(np.max(np.abs(r.x[k])))}


@cached
def monte_carlo(n_random: int = 200, seed: int = 0, theta_e: float = THETA_E, record: str = "chopra",
                extra: float = 20.0, h: float = 2e-3, progress: bool = True) -> dict:
    """Robust stability over the design box |θ_i| ≤ θ_e: all 2^K vertices plus ``n_random`` uniform samples.

    Each θ is run with no control and with the proposed law (16) for the record plus ``extra``
    seconds of free decay (ground at rest), at sub-step ``h`` (2 ms by default: the discretisation
    is exact, only the hold of the force is coarser; peaks move by < 0.1 %). For the controlled runs V(x, θ) = xᵀP(θ)x is
    evaluated along the trajectory.

    Returns a dict of arrays over samples: ``theta`` (S, K), ``is_vertex`` (S,), ``drift_cm`` and
    ``drift_cm_free`` (S, 3) peaks with / without control, ``acc``, ``acc_free`` (S, 3),
    ``V_record_end``, ``V_end``, ``V_max_rise_after`` (largest relative one-step increase of V
    after the record; ≤ 0 means V decreased at every step), ``x_record_end``, ``x_end``
    (max |state| at the record's end and at the end of the free decay), plus ``t_record``, ``t_end``.
    """
    from tqdm.auto import tqdm
    system = _building()
    motion = el_centro(PGA_G, record)
    d = design(theta_e)
    law, P = d["controller"], d["P"]
    rng = np.random.default_rng(seed)
    thetas = np.vstack([system.vertices(-theta_e, theta_e),
                        rng.uniform(-theta_e, theta_e, size=(n_random, system.K))])
    t_rec = motion.duration
    t_end = t_rec + extra
    rows, free = [], []
    for th in tqdm(thetas, desc="Monte Carlo over the box", disable=not progress):
        rows.append(_free_decay_run(system, law, motion, th, P, t_end, t_rec, h)[3])
        rf = simulate(system, None, motion, theta=th, h=h)
        free.append((rf.peak_drift * 100, rf.peak_abs_acc))
    out = {k: np.array([r[k] for r in rows]) for k in rows[0]}
    out["drift_cm"] = out.pop("peak_drift_cm")
    out["acc"] = out.pop("peak_acc")
    out["drift_cm_free"] = np.array([f[0] for f in free])
    out["acc_free"] = np.array([f[1] for f in free])
    out.update(theta=thetas, is_vertex=np.arange(len(thetas)) < 2 ** system.K, t_record=t_rec, t_end=t_end)
    return out


@cached
def lyapunov_trace(theta=FIG3_THETA, theta_e: float = THETA_E, record: str = "chopra", extra: float = 20.0) -> dict:
    """One controlled run with free decay and V(x, θ) along it (decimated to 10 ms for plotting).

    Returns ``t`` (s), ``V`` (J-like units of xᵀPx), ``d1`` (m), ``u`` (N), ``t_record`` and the
    summary of :func:`monte_carlo` for this θ (``drift_cm``, ``acc``, ``V_record_end``, …).
    """
    system = _building()
    motion = el_centro(PGA_G, record)
    d = design(theta_e)
    r, V, k, summary = _free_decay_run(system, d["controller"], motion, theta, d["P"],
                                       motion.duration + extra, motion.duration)
    s = slice(None, None, 10)
    summary["drift_cm"] = summary.pop("peak_drift_cm")
    summary["acc"] = summary.pop("peak_acc")
    return {"t": r.t[s], "V": V[s], "d1": r.drift[s, 0], "u": r.u[s], "t_record": motion.duration, **summary}


@cached
def outside_box(thetas: tuple = ((-0.8,) * 6, (1.5,) * 6), theta_e: float = THETA_E, record: str = "chopra",
                extra: float = 20.0) -> dict:
    """What the certificate does not cover: θ outside |θ_i| ≤ θ_e.

    For each θ: :func:`pointwise_conditions` (does the proof of Theorem 1 still go through at
    this θ?), the controlled run with free decay (summary as in :func:`monte_carlo`), the
    uncontrolled peaks, and V along the run (decimated to 10 ms).
    """
    system = _building()
    motion = el_centro(PGA_G, record)
    d = design(theta_e)
    out = {}
    for th in thetas:
        r, V, k, summary = _free_decay_run(system, d["controller"], motion, th, d["P"],
                                           motion.duration + extra, motion.duration)
        rf = simulate(system, None, motion, theta=th)
        summary["drift_cm"] = summary.pop("peak_drift_cm")
        summary["acc"] = summary.pop("peak_acc")
        out[tuple(th)] = {"conditions": pointwise_conditions(th, theta_e), **summary,
                          "drift_cm_free": rf.peak_drift * 100, "t": r.t[::10], "V": V[::10],
                          "t_record": motion.duration}
    return out


# --- chapters 2-3 (stability, relaxation) ----------------------------------------------------
def slice_system(params=(0, 3)):
    """The building of Section 5 restricted to θ_i, i in ``params``: :meth:`~robsat_lib.building.AffineSystem.restrict`."""
    return _building().restrict(params)


def energy_lyapunov(system=None, eps: float = 1e-3) -> np.ndarray:
    """:func:`robsat_lib.building.energy_lyapunov` (default: the building of Section 5)."""
    return _energy_lyapunov(_building() if system is None else system, eps)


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
        the ``status``, ``margin``, ``solver_time`` (s, the solver's own) and ``message``;
        ``cone_P``: P0 … PK of the first box's cone solution (None if it was not certified).
    """
    from .stability import CvxpyLMIProblem, aqs
    system = _building() if params is None else slice_system(params)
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
    from .reporting import floor_decade
    from .stability import quadratic_stability
    system = _building() if params is None else slice_system(params)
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
    from .stability import largest_box
    system = _building() if params is None else slice_system(params)
    if not isinstance(relax, (bool, str)):
        relax = np.asarray(relax, dtype=float)
    r = largest_box(system, lower, method=method, relax=relax, upper_bracket=upper_bracket, rtol=rtol,
                    normalization=normalization, progress=False, fallback=fallback, margin_tol=margin_tol)
    return _search_summary(r)


# --- the numbers the book prints, as printed ---------------------------------------------------
#: Table 1 as the book prints it (θ̲ = −0.99, Theorem 1's own LMIs, margin ≥ SEARCH_MARGIN).
TABLE1_MUS = (0.0, 10.0, 50.0, 100.0, 500.0)
#: The (θ1, θ4) slice of chapters 2-3: stiffness and damping of story 1.
SLICE = (0, 3)
SLICE_SEARCH = {"lower": -0.99, "upper_bracket": (1.0, 1e5), "rtol": 0.02}


def headline_numbers(table1_mus: tuple = TABLE1_MUS, tables34: bool = True) -> dict:
    """Every headline number of the book, as the text that the book prints (glued into its prose).

    Each value is formatted to the digits its computation makes meaningful: searched bounds rounded
    down to a power of ten (:func:`robsat_lib.reporting.format_bound`), δ_max of the paper's
    design to three (it moves by ~1e-4 between machines), peak responses to the paper's two decimals.
    Inside :func:`another_machine` every one of them must come out the same
    (tests/test_reproducible.py).

    Parameters
    ----------
    table1_mus : tuple of float
        The μ_a of the Table 1 rows to include (keys ``t1_mu<μ_a>``).
    tables34 : bool
        Include the peaks of Tables 3 and 4 (keys ``t3_<controller>_d<story>`` in cm and
        ``t3_<controller>_a<story>`` in m/s²; ``t4p_…`` for θ_i = +0.4, ``t4m_…`` for −0.4).

    Returns
    -------
    dict of str
        {name: printed text}.
    """
    from .reporting import format_bound, format_significant
    out = {}
    for mu, row in table1_bounds(tuple(map(float, table1_mus))).items():
        out[f"t1_mu{mu:g}"] = format_bound(row["reported"])
    out["slice_reach"] = format_bound(largest_upper(params=SLICE, relax=False, **SLICE_SEARCH)["reported"])
    out["qs_radius"] = format_bound(symmetric_quadratic_radius()["reported"])
    out["design_delta_max"] = format_significant(paper_design()["delta_max"], 3)
    if tables34:
        key = lambda name: name.lower().replace(" ", "")
        for prefix, table in (("t3", table3()), ("t4p", table4()[0.4]), ("t4m", table4()[-0.4])):
            for name, peaks in table.items():
                for j in range(3):
                    out[f"{prefix}_{key(name)}_d{j + 1}"] = f"{peaks['drift_cm'][j]:.2f}"
                    out[f"{prefix}_{key(name)}_a{j + 1}"] = f"{peaks['acc'][j]:.2f}"
    return out


__all__ += ["another_machine", "headline_numbers", "design", "paper_design", "TABLE1_MUS", "SLICE", "SLICE_SEARCH",
            "FIG3_THETA", "MA_DIAG", "U_MAX", "PGA_G", "THETA_E"]
