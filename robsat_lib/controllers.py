"""Force-limited state-feedback laws u = −u_max·φ(g·x), and the comparison controllers of Table 3.

Every controller of the book is a :class:`FeedbackLaw`: a gain row g (n,), a force
limit u_max (N) and a shape φ — ``"sat"`` (the line clipped to [−1, 1]) or
``"sign"``. The simulator runs all of them on one compiled kernel.

The comparison controllers of Section 5 (Table 3) are built here as
:class:`ControllerDesign` objects — FeedbackLaws that also carry their design data:

=====================  ==========================================  ==========================
constructor            law                                         P from
=====================  ==========================================  ==========================
:func:`LQR`            u = −sat_{u_max}(R⁻¹BᵀP x)                  Riccati, R tuned to u_max
:func:`BangBang`       u = −u_max·sgn(BᵀP x)  (suboptimal b–b)     Lyapunov AᵀP + PA = −Q
:func:`MBBC`           u = −u_max·sat(BᵀP x / ε)                   Riccati (the LQR's)
:func:`SSMC`           u = −u_max·sat(S x / ε)                     LQR on the regular form
=====================  ==========================================  ==========================

Written as σ = w·x (the *switching function*, ``switching`` = w) and a boundary
layer ε, all four are u = −u_max·sat(σ/ε): ε = r·u_max gives the LQR, ε → 0 the
sign law. The paper (Lim, Park & Moon) does not give the tuning it used for this
example, so the rules below are ours and are stated in each docstring:

* **State weight** Q = blockdiag(K_s, M) (:func:`energy_weight`): xᵀQx is twice the
  strain plus kinetic energy of the building, a physical and positive-definite choice.
* **LQR control weight** r: a 1-D bisection on log r so that the peak of the
  *unclipped* linear force under the design record is u_max (paper: "adjusted so
  that maximum control force is about 700 N"). The result never exceeds u_max,
  and is within 0.1 % of it.
* **Boundary layers** of MBBC and SSMC: ε = β·max_t |σ(t)| along the *uncontrolled*
  response to the design record, β = 0.1 (the force is linear only in the inner tenth
  of the range σ sweeps without control). Between β = 0.3 and 0.01 the peak drifts
  change by a few per cent; smaller β brings back full-range force jumps.

References: Wu & Soong (1996) for the suboptimal and modified bang–bang laws;
Yang, Wu, Agrawal et al. (1995–96) for sliding-mode control of seismically excited
buildings; Utkin & Young (1978) for the LQR design of a sliding surface.

See docs/design.md for the pipeline and the numerics.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import null_space, solve_continuous_are, solve_continuous_lyapunov

from .paper import U_MAX

__all__ = ["FeedbackLaw", "ControllerDesign", "energy_weight", "LQR", "BangBang", "MBBC", "SSMC",
           "sliding_surface", "comparison_controllers"]


@dataclass(frozen=True, eq=False)
class FeedbackLaw:
    """u = −u_max·φ(gain·x), φ = clip to [−1, 1] (``law="sat"``) or sign (``law="sign"``).

    Attributes
    ----------
    gain : ndarray, shape (n,)
        Row g (1/unit of state): the force is linear, −u_max·g·x, while |g·x| ≤ 1.
    u_max : float
        Force limit (N).
    law : {"sat", "sign"}
    name : str
        Shown in legends and tables.
    """

    gain: np.ndarray
    u_max: float = U_MAX
    law: str = "sat"
    name: str = "feedback"

    def __post_init__(self):
        g = np.asarray(self.gain, dtype=float).reshape(-1)
        if g.size == 0 or not np.all(np.isfinite(g)):
            raise ValueError(f"gain must be a non-empty finite vector, got {self.gain}")
        if not (np.isfinite(self.u_max) and self.u_max > 0):
            raise ValueError(f"u_max must be a positive force in N, got {self.u_max}")
        if self.law not in ("sat", "sign"):
            raise ValueError(f"law must be 'sat' or 'sign', got {self.law!r}")
        g.setflags(write=False)
        object.__setattr__(self, "gain", g)
        object.__setattr__(self, "u_max", float(self.u_max))

    def force(self, x) -> np.ndarray:
        """Force (N) for a state x of shape (n,) or a batch (N, n)."""
        s = np.asarray(x, dtype=float) @ self.gain
        phi = np.clip(s, -1.0, 1.0) if self.law == "sat" else np.sign(s)
        return -self.u_max * phi

    __call__ = force

    def __repr__(self):
        return f"FeedbackLaw({self.name!r}: u = -{self.u_max:g}*{self.law}(g.x), |g|={np.linalg.norm(self.gain):.4g})"


@dataclass(frozen=True, eq=False)
class ControllerDesign(FeedbackLaw):
    """A :class:`FeedbackLaw` together with the data it was designed from.

    The law is u = −u_max·φ(σ/ε) with the switching function σ = ``switching``·x and
    the boundary layer ε = ``boundary_layer`` (so ``gain`` = switching/ε); ε = 0 means
    the sign law.

    Attributes
    ----------
    P : ndarray or None
        Riccati solution (LQR, MBBC; shape (n, n)), Lyapunov solution (BangBang; (n, n)),
        or the Riccati solution of the reduced problem (SSMC; (n−1, n−1)).
    Q : ndarray, shape (n, n)
        State weight used in the design.
    r : float or None
        Control weight of the LQR problem (1/N² in the units of xᵀQx), None if unused.
    switching : ndarray, shape (n,)
        The row w of σ = w·x: BᵀP (bang–bang family) or the sliding surface S (SSMC).
    boundary_layer : float
        ε in the units of σ; 0 for the sign law.
    design_record : str
        Name of the ground motion used in the tuning ("" when nothing was tuned).
    design_peak_force : float or None
        LQR only: the peak of the unclipped linear force under the design record (N).
    rule : str
        One line saying how the free parameters were chosen.
    """

    P: np.ndarray = None
    Q: np.ndarray = None
    r: float = None
    switching: np.ndarray = None
    boundary_layer: float = 0.0
    design_record: str = ""
    design_peak_force: float = None
    rule: str = ""

    def __post_init__(self):
        super().__post_init__()
        for attr in ("P", "Q", "switching"):
            val = getattr(self, attr)
            if val is not None:
                arr = np.array(val, dtype=float)
                arr.setflags(write=False)
                object.__setattr__(self, attr, arr)

    def __repr__(self):
        shape = "sign" if self.law == "sign" else "sat"
        extra = f", r={self.r:.4g}" if self.r is not None else ""
        if self.law == "sat":
            extra += f", eps={self.boundary_layer:.4g}"
        if self.design_peak_force is not None:
            extra += f", design peak force {self.design_peak_force:.1f} N"
        return f"ControllerDesign({self.name!r}: u = -{self.u_max:g}*{shape}(sigma/eps){extra})"


# ----------------------------------------------------------------------------- validation

def _check_system(system):
    from .building import AffineSystem
    if not isinstance(system, AffineSystem):
        raise TypeError(f"system must be an AffineSystem, got {type(system).__name__}")


def _check_positive(name: str, value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a positive number, got {value!r}") from None
    if not (np.isfinite(v) and v > 0):
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return v


def _check_Q(Q, n: int) -> np.ndarray:
    Q = np.asarray(Q, dtype=float)
    if Q.shape != (n, n):
        raise ValueError(f"Q must have shape ({n}, {n}), got {Q.shape}")
    if not np.all(np.isfinite(Q)):
        raise ValueError("Q contains NaN or inf")
    if not np.allclose(Q, Q.T, rtol=1e-10, atol=1e-12 * np.abs(Q).max()):
        raise ValueError("Q must be symmetric")
    Q = 0.5 * (Q + Q.T)
    if np.linalg.eigvalsh(Q).min() < -1e-10 * max(np.abs(Q).max(), 1e-300):
        raise ValueError("Q must be positive semidefinite")
    return Q


def _setup(system, u_max, Q, theta, motion):
    """Validated (u_max, A, Q, θ, motion) shared by every constructor."""
    _check_system(system)
    u_max = _check_positive("u_max", u_max)
    th = system.theta(theta)
    A = system.A(th)
    Q = energy_weight(system, th) if Q is None else _check_Q(Q, system.n)
    if motion is None:
        from .ground import el_centro
        motion = el_centro()
    return u_max, A, Q, th, motion


def _simulate(system, law, motion, theta, u_max, h):
    from .simulate import simulate
    return simulate(system, law, motion, theta=theta, u_max=u_max, h=h)


def _uncontrolled_peak(system, w, motion, theta, h) -> float:
    """max_t |w·x(t)| along the uncontrolled response (the scale of σ = w·x)."""
    x = _simulate(system, None, motion, theta, 1.0, h).x
    peak = float(np.max(np.abs(x @ w)))
    if not peak > 0:
        raise ValueError("the design record leaves the switching function at zero; pass boundary_layer")
    return peak


def _check_boundary(boundary_layer, boundary_fraction):
    """Validate the boundary-layer arguments up front (before any tuning is spent)."""
    if boundary_layer is not None:
        return _check_positive("boundary_layer", boundary_layer), None
    beta = _check_positive("boundary_fraction", boundary_fraction)
    if beta > 1:
        raise ValueError(f"boundary_fraction must be in (0, 1], got {boundary_fraction!r}")
    return None, beta


def _boundary(system, w, eps, beta, motion, theta, h):
    """ε given, or β·max|w·x| along the uncontrolled design response; with the rule as text."""
    if eps is not None:
        return eps, f"eps={eps:.4g} given"
    eps = beta * _uncontrolled_peak(system, w, motion, theta, h)
    return eps, f"eps = {beta:g} x max|sigma| uncontrolled on {motion.name}"


# ----------------------------------------------------------------------------- weights, Riccati

def energy_weight(system, theta=None) -> np.ndarray:
    """The energy state weight Q = blockdiag(K_s, M), shape (n, n).

    xᵀQx = xᵀK_s x + ẋᵀMẋ is twice the strain plus kinetic energy of the building
    (floor displacements relative to the ground). K_s = −M·A(θ)[ẋ rows, x columns].

    Raises
    ------
    ValueError
        When the system carries no floor masses (not a building): pass Q explicitly.
    """
    _check_system(system)
    if system.masses is None or system.n != 2 * system.n_dof:
        raise ValueError("energy_weight needs a building model with masses; pass Q explicitly")
    nd = system.n_dof
    M = np.diag(np.asarray(system.masses, dtype=float))
    Ks = -M @ system.A(theta)[nd:, :nd]
    Ks = 0.5 * (Ks + Ks.T)
    Z = np.zeros((nd, nd))
    return np.block([[Ks, Z], [Z, M]])


def _riccati(A, B, Q, r):
    P = solve_continuous_are(A, B[:, None], Q, np.array([[r]]))
    return 0.5 * (P + P.T)


def _tune_r(system, A, Q, u_max, motion, theta, h, rtol=1e-3):
    """Bisection on log r: the largest-force r whose unclipped LQR peak is ≤ u_max, to rtol."""
    big = 1e12  # no clipping: we want the peak of the linear law itself

    def peak(r):
        K = system.B @ _riccati(A, system.B, Q, r) / r
        return _simulate(system, FeedbackLaw(K / big, big), motion, theta, big, h).peak_force

    scale = float(np.trace(Q)) / u_max ** 2  # a first guess with the right units
    lo = hi = scale
    p_lo = p_hi = peak(scale)
    for _ in range(60):  # bracket: peak(lo) > u_max >= peak(hi)
        if p_hi > u_max:
            lo, p_lo = hi, p_hi
            hi *= 10.0
            p_hi = peak(hi)
        elif p_lo <= u_max:
            hi, p_hi = lo, p_lo
            lo /= 10.0
            p_lo = peak(lo)
        else:
            break
    else:  # pragma: no cover - would need a peak force that does not depend on r
        raise RuntimeError("could not bracket the LQR weight r")
    while p_hi < (1 - rtol) * u_max and hi / lo > 1 + 1e-12:
        mid = np.sqrt(lo * hi)
        p_mid = peak(mid)
        if p_mid > u_max:
            lo, p_lo = mid, p_mid
        else:
            hi, p_hi = mid, p_mid
    return hi, p_hi


# ----------------------------------------------------------------------------- controllers

def LQR(system, u_max: float = U_MAX, Q=None, r: float | None = None, motion=None, theta=None,
        h: float = 1e-3) -> ControllerDesign:
    """The linear quadratic regulator, tuned so that its peak force under the design record is u_max.

    Minimises ∫ xᵀQx + r u² dt for ẋ = A(θ)x + Bu: u = −K x with K = r⁻¹BᵀP and
    AᵀP + PA − r⁻¹PBBᵀP + Q = 0. As a FeedbackLaw: u = −u_max·sat(K x / u_max), which
    is the plain linear law whenever |Kx| ≤ u_max, i.e. throughout the design record.

    Parameters
    ----------
    system : AffineSystem
        Design model; A(θ) at ``theta`` (default nominal).
    u_max : float
        Force limit (N); also the target of the tuning.
    Q : array_like (n, n), optional
        Symmetric positive-semidefinite state weight; default :func:`energy_weight`.
    r : float, optional
        Control weight. Default: tuned by bisection on log r so that the peak of the
        unclipped force −Kx under ``motion`` is u_max (never above it, within 0.1 %).
    motion : GroundMotion, optional
        Design record; default ``el_centro()`` (Chopra, 0.112 g).
    theta : scalar or array_like (K,), optional
        Parameters of the design model.
    h : float
        Simulation sub-step (s) used in the tuning.

    Returns
    -------
    ControllerDesign
        ``law="sat"``, ``switching`` = BᵀP, ``boundary_layer`` = r·u_max, ``P``, ``Q``, ``r``,
        ``design_peak_force``.

    Raises
    ------
    ValueError
        For u_max ≤ 0 or NaN, a Q of the wrong shape / not symmetric PSD / with NaN, r ≤ 0.

    References
    ----------
    Table 3 of Lim, Park & Moon ("LQR", adjusted to a peak force of about 700 N).
    """
    u_max, A, Q, th, motion = _setup(system, u_max, Q, theta, motion)
    if r is None:
        r, peak = _tune_r(system, A, Q, u_max, motion, th, h)
        rule = f"r tuned: peak unclipped force = {peak:.1f} N on {motion.name}"
        record = motion.name
    else:
        r = _check_positive("r", r)
        peak, rule, record = None, "r given", ""
    P = _riccati(A, system.B, Q, r)
    w = system.B @ P
    return ControllerDesign(w / (r * u_max), u_max, "sat", "LQR", P=P, Q=Q, r=r, switching=w,
                            boundary_layer=r * u_max, design_record=record, design_peak_force=peak,
                            rule=rule)


def BangBang(system, u_max: float = U_MAX, Q=None, theta=None) -> ControllerDesign:
    """The suboptimal bang–bang law u = −u_max·sgn(BᵀP x) of Wu & Soong (1996).

    P solves the Lyapunov equation A(θ)ᵀP + PA(θ) = −Q, so V = xᵀPx decreases along the
    free building, and u minimises V̇ = −xᵀQx + 2xᵀPB u over |u| ≤ u_max; it is the
    nominal, fixed-P version of the paper's (12). The law switches at every crossing
    of BᵀPx = 0 and chatters at the sampling rate near it. No tuning: the sign law
    does not depend on the scale of Q.

    Parameters
    ----------
    system : AffineSystem
        Design model (A(θ) must be Hurwitz).
    u_max : float
        Force limit (N).
    Q : array_like (n, n), optional
        Symmetric positive-semidefinite weight; default :func:`energy_weight`.
    theta : optional
        Parameters of the design model (default nominal).

    Returns
    -------
    ControllerDesign
        ``law="sign"``, ``gain`` = ``switching`` = BᵀP, ``boundary_layer`` = 0.

    References
    ----------
    Eq. (12) of Lim, Park & Moon with P(θ) = P fixed; Wu & Soong (1996).
    """
    _check_system(system)
    u_max = _check_positive("u_max", u_max)
    th = system.theta(theta)
    A = system.A(th)
    Q = energy_weight(system, th) if Q is None else _check_Q(Q, system.n)
    if not system.is_hurwitz(th):
        raise ValueError("the Lyapunov design needs a Hurwitz A(theta)")
    P = solve_continuous_lyapunov(A.T, -Q)
    P = 0.5 * (P + P.T)
    w = system.B @ P
    return ControllerDesign(w, u_max, "sign", "suboptimal bang-bang", P=P, Q=Q, switching=w,
                            boundary_layer=0.0, rule="P from A'P + PA = -Q; sign law, no tuning")


def MBBC(system, u_max: float = U_MAX, Q=None, r: float | None = None, boundary_fraction: float = 0.1,
         boundary_layer: float | None = None, motion=None, theta=None, h: float = 1e-3) -> ControllerDesign:
    """The modified bang–bang controller u = −u_max·sat(BᵀP x / ε) of Wu & Soong (1996).

    The sign of the suboptimal bang–bang law is replaced by a line of slope 1/ε inside
    the boundary layer |BᵀPx| ≤ ε, which removes the chattering; P is the LQR Riccati
    solution (the choice Wu & Soong found to perform best). Equivalently, the LQR gain
    amplified by r·u_max/ε and clipped at u_max.

    Parameters
    ----------
    system, u_max, Q, motion, theta, h
        As in :func:`LQR`.
    r : float, optional
        LQR control weight defining P; default the one :func:`LQR` tunes for u_max.
    boundary_fraction : float
        β in (0, 1]: ε = β·max_t |BᵀP x(t)| along the uncontrolled response to ``motion``.
        Default 0.1.
    boundary_layer : float, optional
        ε itself (units of BᵀPx); overrides ``boundary_fraction``.

    Returns
    -------
    ControllerDesign
        ``law="sat"``, ``switching`` = BᵀP, ``gain`` = BᵀP/ε.

    References
    ----------
    Table 3 of Lim, Park & Moon ("MBBC"); Wu & Soong (1996).
    """
    u_max, A, Q, th, motion = _setup(system, u_max, Q, theta, motion)
    eps, beta = _check_boundary(boundary_layer, boundary_fraction)
    if r is None:
        r, _ = _tune_r(system, A, Q, u_max, motion, th, h)
        r_rule = "LQR r tuned to u_max"
    else:
        r = _check_positive("r", r)
        r_rule = f"r={r:.4g} given"
    P = _riccati(A, system.B, Q, r)
    w = system.B @ P
    eps, eps_rule = _boundary(system, w, eps, beta, motion, th, h)
    return ControllerDesign(w / eps, u_max, "sat", "MBBC", P=P, Q=Q, r=r, switching=w, boundary_layer=eps,
                            design_record=motion.name, rule=f"{r_rule}; {eps_rule}")


def sliding_surface(system, Q=None, theta=None):
    """The LQR sliding surface s = S x of the regular form (Utkin & Young 1978).

    With an orthogonal T = [N ᵀ; bᵀ/|b|] (N an orthonormal basis of b's complement),
    z = Tx = (z1, z2) has ż1 = A11 z1 + A12 z2, ż2 = A21 z1 + A22 z2 + |b|u. On s = 0,
    z2 = −K1 z1 acts as the control of the reduced system; K1 minimises ∫ zᵀ(TQTᵀ)z dt,
    i.e. K1 = Q22⁻¹(A12ᵀP1 + Q21) with P1 the Riccati solution of
    (A11, A12, Q11, Q22, cross term Q12). Then S = [K1, 1]·T, so S·B = |B| > 0.

    Returns
    -------
    S : ndarray (n,)
    P1 : ndarray (n−1, n−1)
    poles : ndarray (n−1,)  eigenvalues of A11 − A12 K1 (the sliding dynamics)
    """
    _check_system(system)
    th = system.theta(theta)
    A = system.A(th)
    Q = energy_weight(system, th) if Q is None else _check_Q(Q, system.n)
    b = system.B
    v = b / np.linalg.norm(b)
    T = np.vstack([null_space(v[None, :]).T, v])
    Az, Qz = T @ A @ T.T, T @ Q @ T.T
    A11, A12 = Az[:-1, :-1], Az[:-1, -1:]
    Q11, Q12, Q22 = Qz[:-1, :-1], Qz[:-1, -1:], Qz[-1:, -1:]
    if not Q22[0, 0] > 0:
        raise ValueError("Q must weight the actuated direction B (B'QB > 0) to design a sliding surface")
    P1 = solve_continuous_are(A11, A12, Q11, Q22, s=Q12)
    P1 = 0.5 * (P1 + P1.T)
    K1 = np.linalg.solve(Q22, A12.T @ P1 + Q12.T)
    S = np.concatenate([K1.ravel(), [1.0]]) @ T
    return S, P1, np.linalg.eigvals(A11 - A12 @ K1)


def SSMC(system, u_max: float = U_MAX, Q=None, boundary_fraction: float = 0.1,
         boundary_layer: float | None = None, motion=None, theta=None, h: float = 1e-3) -> ControllerDesign:
    """Saturated sliding-mode control u = −u_max·sat(S x / ε) (after Yang, Wu, Agrawal et al. 1995–96).

    The sliding surface S x = 0 is designed by LQR on the reduced system in regular form
    (:func:`sliding_surface`, the approach of Yang et al.), so the motion on s = 0 is
    stable with the sliding poles. The discontinuous reaching law −u_max·sgn(s) is
    smoothed by a boundary layer |s| ≤ ε (the usual chattering fix). The equivalent-control
    term of the unconstrained SMC is left out: with the force limit it would be clipped
    most of the time, and the law stays in the common form u = −u_max·φ(g·x).

    Parameters
    ----------
    system, u_max, motion, theta, h
        As in :func:`LQR`.
    Q : array_like (n, n), optional
        Weight of the sliding-surface LQR; default :func:`energy_weight`. Must have BᵀQB > 0.
    boundary_fraction : float
        β in (0, 1]: ε = β·max_t |S x(t)| along the uncontrolled response. Default 0.1.
    boundary_layer : float, optional
        ε itself (units of s); overrides ``boundary_fraction``.

    Returns
    -------
    ControllerDesign
        ``law="sat"``, ``switching`` = S (normalised so S·B = |B|), ``gain`` = S/ε,
        ``P`` = the reduced Riccati solution P1.

    References
    ----------
    Tables 3-4 of Lim, Park & Moon ("SSMC"); Yang et al. (1995-96); Utkin & Young (1978).
    """
    u_max, A, Q, th, motion = _setup(system, u_max, Q, theta, motion)
    eps, beta = _check_boundary(boundary_layer, boundary_fraction)
    S, P1, _ = sliding_surface(system, Q, th)
    eps, eps_rule = _boundary(system, S, eps, beta, motion, th, h)
    return ControllerDesign(S / eps, u_max, "sat", "SSMC", P=P1, Q=Q, switching=S, boundary_layer=eps,
                            design_record=motion.name, rule=f"surface by LQR on the regular form; {eps_rule}")


def comparison_controllers(system, u_max: float = U_MAX, motion=None, theta=None,
                           h: float = 1e-3) -> dict:
    """The comparison controllers of Table 3 with the default rules, tuning the LQR once.

    Returns
    -------
    dict
        {"LQR", "suboptimal bang-bang", "MBBC", "SSMC"} → ControllerDesign.
    """
    lqr = LQR(system, u_max, motion=motion, theta=theta, h=h)
    return {
        "LQR": lqr,
        "suboptimal bang-bang": BangBang(system, u_max, theta=theta),
        "MBBC": MBBC(system, u_max, r=lqr.r, motion=motion, theta=theta, h=h),
        "SSMC": SSMC(system, u_max, motion=motion, theta=theta, h=h),
    }

