"""Chapter 6 (the numerical example): the controllers, Tables 3-4, Figs. 2-3 and 5, robust stability.

The four controllers of Table 3 (:func:`example_controllers`), their peak responses
(:func:`peak_table`, :func:`table3`, :func:`table4`) and time histories (:func:`histories`),
Fig. 5's forces for designs on several boxes (:func:`fig5_forces`), V(x, θ) along a run
(:func:`lyapunov_values`, :func:`lyapunov_trace`), the Monte Carlo over the design box
(:func:`monte_carlo`), and what the certificate does not cover: the proof of Theorem 1 at one
θ (:func:`pointwise_conditions`) and runs outside the box (:func:`outside_box`); how the
boundary layer of MBBC and SSMC moves their peaks (:func:`boundary_sensitivity`).

``record`` is a name of :data:`~robsat_lib.experiments.records.NAMED_READINGS`: ``"paper"``
(the reading of El Centro the forensics selects, the default for every comparison with the
paper), ``"chopra"`` or ``"peer"`` (each digitisation's own peak scaled to 0.112 g).

See docs/design.md for the pipeline and the numerics.
"""
from __future__ import annotations

import numpy as np

from . import machine
from .records import record_motion
from .theorem1 import design
from ..building import affine_P
from ..cache import cached
from ..paper import FIG3_THETA, PAPER, THETA_E, U_MAX
from ..simulate import simulate
from ..synthesis import S_matrix

__all__ = ["example_controllers", "peak_table", "table3", "table4", "histories", "fig5_forces", "lyapunov_values",
           "pointwise_conditions", "monte_carlo", "lyapunov_trace", "outside_box", "boundary_sensitivity",
           "TABLE4_THETA_READINGS", "table4_readings"]


@cached
def example_controllers(record: str = "paper", theta_e: float = THETA_E) -> dict:
    """The controllers of Table 3: LQR, MBBC, SSMC (tuned on ``record``) and the proposed law (16).

    Returns {"LQR", "MBBC", "SSMC", "Proposed"} → FeedbackLaw (u_max = 700 N).
    """
    from ..controllers import comparison_controllers
    cc = comparison_controllers(machine.current_building(), U_MAX, motion=record_motion(record))
    out = {k: cc[k] for k in ("LQR", "MBBC", "SSMC")}
    out["Proposed"] = design(theta_e)["controller"]
    return out


def _law(name: str, record: str, theta_e: float = THETA_E):
    return None if name == "No control" else example_controllers(record, theta_e)[name]


@cached
def peak_table(names: tuple = ("No control", "LQR", "MBBC", "SSMC", "Proposed"), theta=0.0,
               record: str = "paper", t_end: float | None = None) -> dict:
    """Peak drifts (cm), absolute accelerations (m/s²) and force (N) of each controller at θ.

    Returns {name: {"drift_cm" (3,), "acc" (3,), "peak_force"}} — the rows of Tables 3-4.
    """
    system, motion = machine.current_building(), record_motion(record)
    out = {}
    for name in names:
        r = simulate(system, _law(name, record), motion, theta=theta, t_end=t_end)
        out[name] = {"drift_cm": r.peak_drift * 100, "acc": r.peak_abs_acc, "peak_force": r.peak_force}
    return out


def table3(record: str = "paper", t_end: float | None = None) -> dict:
    """Table 3 (nominal system): :func:`peak_table` for the five columns of the paper."""
    return peak_table(("No control", "LQR", "MBBC", "SSMC", "Proposed"), 0.0, record, t_end)


def table4(record: str = "paper", t_end: float | None = None) -> dict:
    """Table 4: {θ: peak_table} for θ_i = +0.4 and θ_i = −0.4 (all six), No control / SSMC / Proposed."""
    return {th: peak_table(("No control", "SSMC", "Proposed"), th, record, t_end) for th in (0.4, -0.4)}


@cached
def histories(names: tuple = ("No control", "LQR", "Proposed"), theta=0.0, record: str = "paper",
              t_end: float | None = None) -> dict:
    """Time histories for Figs. 2-3: {name: {"t" (s), "d1" (m), "a3" (m/s²), "u" (N)}}."""
    system, motion = machine.current_building(), record_motion(record)
    out = {}
    for name in names:
        r = simulate(system, _law(name, record), motion, theta=theta, t_end=t_end)
        out[name] = {"t": r.t, "d1": r.drift[:, 0], "a3": r.abs_acc[:, 2], "u": r.u}
    return out


@cached
def fig5_forces(theta_es: tuple = (0.01, 0.2, 0.4), record: str = "paper", t_end: float | None = None) -> dict:
    """Fig. 5: the proposed law designed for |θ_i| ≤ θ_e, each run on the nominal building.

    Returns {θ_e: {"delta_max", "gain" (n,), "status", "t", "u" (N), "drift_cm" (3,), "saturated"}};
    ``saturated`` is the fraction of time steps with |u| = u_max.
    """
    system, motion = machine.current_building(), record_motion(record)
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
    system = machine.current_building()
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
    # the step after t_rec still ramps the ground from the record's last sample down to 0
    # (a record need not end at rest): the free decay starts one step later
    Vr = V[k + 1:]
    steps = np.diff(Vr)
    rise = np.max(steps / np.maximum(Vr[:-1], 1e-300))  # largest relative one-step increase after the record
    return r, V, k, {"peak_drift_cm": r.peak_drift * 100, "peak_acc": r.peak_abs_acc,
                     "V_record_end": float(V[k]), "V_end": float(V[-1]), "V_max_rise_after": float(rise),
                     "V_rises_after": int(np.sum(steps > 0)), "V_steps_after": int(steps.size),
                     "x_end": float(np.max(np.abs(r.x[-1]))), "x_record_end": float(np.max(np.abs(r.x[k])))}


@cached
def monte_carlo(n_random: int = 200, seed: int = 0, theta_e: float = THETA_E, record: str = "paper",
                extra: float = 20.0, h: float = 2e-3, progress: bool = True) -> dict:
    """Robust stability over the design box |θ_i| ≤ θ_e: all 2^K vertices plus ``n_random`` uniform samples.

    Each θ is run with no control and with the proposed law (16) for the record plus ``extra``
    seconds of free decay (ground at rest), at sub-step ``h`` (2 ms by default: the discretisation
    is exact, only the hold of the force is coarser; peaks move by < 0.1 %). For the controlled runs V(x, θ) = xᵀP(θ)x is
    evaluated along the trajectory.

    Returns a dict of arrays over samples: ``theta`` (S, K), ``is_vertex`` (S,), ``drift_cm`` and
    ``drift_cm_free`` (S, 3) peaks with / without control, ``acc``, ``acc_free`` (S, 3),
    ``V_record_end``, ``V_end``, ``V_max_rise_after`` (largest relative one-step increase of V
    after the record; ≤ 0 means V decreased at every step), ``V_rises_after`` (how many steps
    after the record V rose) out of ``V_steps_after`` (how many steps were compared), ``x_record_end``, ``x_end``
    (max |state| at the record's end and at the end of the free decay), plus ``t_record``, ``t_end``.
    """
    from tqdm.auto import tqdm
    system = machine.current_building()
    motion = record_motion(record)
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
def lyapunov_trace(theta=FIG3_THETA, theta_e: float = THETA_E, record: str = "paper", extra: float = 20.0) -> dict:
    """One controlled run with free decay and V(x, θ) along it (decimated to 10 ms for plotting).

    Returns ``t`` (s), ``V`` (J-like units of xᵀPx), ``d1`` (m), ``u`` (N), ``t_record`` and the
    summary of :func:`monte_carlo` for this θ (``drift_cm``, ``acc``, ``V_record_end``, …).
    """
    system = machine.current_building()
    motion = record_motion(record)
    d = design(theta_e)
    r, V, k, summary = _free_decay_run(system, d["controller"], motion, theta, d["P"],
                                       motion.duration + extra, motion.duration)
    s = slice(None, None, 10)
    summary["drift_cm"] = summary.pop("peak_drift_cm")
    summary["acc"] = summary.pop("peak_acc")
    return {"t": r.t[s], "V": V[s], "d1": r.drift[s, 0], "u": r.u[s], "t_record": motion.duration, **summary}


@cached
def outside_box(thetas: tuple = ((-0.8,) * 6, (0.8,) * 6, (1.5,) * 6), theta_e: float = THETA_E, record: str = "paper",
                extra: float = 20.0) -> dict:
    """What the certificate does not cover: θ outside |θ_i| ≤ θ_e.

    For each θ: :func:`pointwise_conditions` (does the proof of Theorem 1 still go through at
    this θ?), the controlled run with free decay (summary as in :func:`monte_carlo`), the
    uncontrolled peaks, and V along the run (decimated to 10 ms).
    """
    system = machine.current_building()
    motion = record_motion(record)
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


@cached
def boundary_sensitivity(betas: tuple = (0.3, 0.1, 0.03, 0.01, 0.003), record: str = "paper") -> dict:
    """Peak drifts of MBBC and SSMC (nominal building) against the boundary-layer fraction β.

    ε = β·max_t |σ(t)| along the uncontrolled response to ``record`` (the rule of
    :mod:`robsat_lib.controllers`; the tables use β = 0.1); MBBC keeps the LQR's Riccati P.
    Returns {"betas", "free_drift_cm" (3,), "MBBC": (B, 3) cm, "SSMC": (B, 3) cm}.
    """
    from ..controllers import MBBC, SSMC
    system, motion = machine.current_building(), record_motion(record)
    r = example_controllers(record)["LQR"].r
    free = simulate(system, None, motion).peak_drift * 100
    out = {"betas": tuple(map(float, betas)), "free_drift_cm": free}
    for name, build in (("MBBC", lambda b: MBBC(system, U_MAX, r=r, boundary_fraction=b, motion=motion)),
                        ("SSMC", lambda b: SSMC(system, U_MAX, boundary_fraction=b, motion=motion))):
        out[name] = np.array([simulate(system, build(b), motion).peak_drift * 100 for b in out["betas"]])
    return out


#: Readings of Table 4's "θ_i = ±0.4" tried against its no-control columns: which parameters move, and how.
TABLE4_THETA_READINGS = {
    "all six": (1, 1, 1, 1, 1, 1),
    "stiffness only": (1, 1, 1, 0, 0, 0),
    "damping only": (0, 0, 0, 1, 1, 1),
    "stiffness +, damping −": (1, 1, 1, -1, -1, -1),
    "story 1 only": (1, 0, 0, 1, 0, 0),
}


@cached
def table4_readings(records: tuple = ("paper", "chopra", "peer")) -> list:
    """Table 4's no-control columns under every θ reading of :data:`TABLE4_THETA_READINGS` and record.

    θ = ±0.4 times the pattern. Returns rows {"record", "theta reading", "sign" (+1/−1), "peaks"
    (6,): d1-d3 (cm), a1-a3 (m/s²), "errors" (6,) relative to the paper, "worst" = max |error|}.
    """
    system = machine.current_building()
    rows = []
    for record in records:
        motion = record_motion(record)
        for name, pattern in TABLE4_THETA_READINGS.items():
            for sign in (1, -1):
                th = 0.4 * sign
                r = simulate(system, None, motion, theta=th * np.asarray(pattern, dtype=float))
                peaks = np.r_[r.peak_drift * 100, r.peak_abs_acc]
                p = PAPER["table4"][th]["No control"]
                err = peaks / np.r_[p["drift_cm"], p["acc"]] - 1
                rows.append({"record": record, "theta reading": name, "sign": sign, "peaks": peaks,
                             "errors": err, "worst": float(np.max(np.abs(err)))})
    return rows
