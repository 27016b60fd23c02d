"""Shear-building models with affine parametric uncertainty.

Implements the state-space model (28)-(29) of Lim, Park & Moon: an n-story shear
building with an actuator in one story, uncertain stiffnesses k_j(1 + θ_j) and
dampings c_j(1 + θ_{n+j}) in multiplicative form, so that

    A(θ) = A0 + Σ_i θ_i A_i            (2), (29)
    ẋ = A(θ) x + B u + E ẍ_g           (28)

with the state x = [x_1 … x_n, ẋ_1 … ẋ_n] of floor displacements relative to the
ground (m, m/s). All quantities are SI: kg, N/m, N·s/m, N. Also here: the affine Lyapunov
matrix P(θ) = P0 + Σ θ_i P_i of (6) (:func:`affine_P`), a slice of the parameter space
(:meth:`AffineSystem.restrict`), and the energy certificate of a shear building
(:func:`energy_lyapunov`, with the ε of :func:`energy_eps`).

See docs/design.md for the pipeline and the numerics.
"""
from __future__ import annotations

import functools
import itertools
from dataclasses import dataclass, field

import numpy as np

__all__ = ["AffineSystem", "shear_building", "three_story", "paper_building", "check_box", "affine_P",
           "energy_eps", "energy_lyapunov"]


@dataclass(frozen=True, eq=False)
class AffineSystem:
    """An uncertain LTI system ẋ = A(θ)x + Bu + E ẍ_g with A affine in θ.

    Attributes
    ----------
    A0 : ndarray, shape (n, n)
        Nominal system matrix (θ = 0).
    A_i : ndarray, shape (K, n, n)
        The matrices multiplying θ_1 … θ_K in (2).
    B : ndarray, shape (n,)
        Control input vector (force in N to state derivative).
    E : ndarray, shape (n,)
        Ground-acceleration input vector (m/s² to state derivative).
    parameter_names : tuple of str, length K
        Human-readable name of each θ_i.
    n_dof : int
        Number of stories (state dimension is 2·n_dof for a building).
    """

    A0: np.ndarray
    A_i: np.ndarray
    B: np.ndarray
    E: np.ndarray
    parameter_names: tuple = ()
    n_dof: int = 0
    masses: np.ndarray = field(default=None, repr=False)

    def __post_init__(self):
        A0 = np.asarray(self.A0, dtype=float)
        A_i = np.asarray(self.A_i, dtype=float)
        n = A0.shape[0]
        if A0.ndim != 2 or A0.shape != (n, n):
            raise ValueError(f"A0 must be square, got shape {A0.shape}")
        if A_i.ndim != 3 or A_i.shape[1:] != (n, n):
            raise ValueError(f"A_i must have shape (K, {n}, {n}), got {A_i.shape}")
        B = np.asarray(self.B, dtype=float).reshape(-1)
        E = np.asarray(self.E, dtype=float).reshape(-1)
        if B.shape != (n,) or E.shape != (n,):
            raise ValueError(f"B and E must have length {n}, got {B.shape} and {E.shape}")
        for name, arr in (("A0", A0), ("A_i", A_i), ("B", B), ("E", E)):
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"{name} contains NaN or inf")
        names = tuple(self.parameter_names) or tuple(f"theta{i + 1}" for i in range(A_i.shape[0]))
        if len(names) != A_i.shape[0]:
            raise ValueError(f"parameter_names has {len(names)} entries, expected {A_i.shape[0]}")
        for arr in (A0, A_i, B, E):
            arr.setflags(write=False)
        object.__setattr__(self, "A0", A0)
        object.__setattr__(self, "A_i", A_i)
        object.__setattr__(self, "B", B)
        object.__setattr__(self, "E", E)
        object.__setattr__(self, "parameter_names", names)
        object.__setattr__(self, "n_dof", int(self.n_dof) or n // 2)

    @property
    def n(self) -> int:
        """State dimension."""
        return self.A0.shape[0]

    @property
    def K(self) -> int:
        """Number of uncertain parameters."""
        return self.A_i.shape[0]

    def theta(self, theta=None, name: str = "theta") -> np.ndarray:
        """Validate θ and return it as a float array of shape (K,); None means nominal.

        ``name`` is the argument the error messages name (e.g. "lower" for a box's lower bound).
        """
        if theta is None:
            return np.zeros(self.K)
        th = np.asarray(theta, dtype=float)
        if th.ndim == 0:
            th = np.full(self.K, float(th))
        if th.shape != (self.K,):
            raise ValueError(f"{name} must be a scalar or have length {self.K}, got shape {th.shape}")
        if not np.all(np.isfinite(th)):
            raise ValueError(f"{name} contains NaN or inf: {th}")
        return th

    def A(self, theta=None) -> np.ndarray:
        """System matrix A(θ) = A0 + Σ θ_i A_i, shape (n, n). θ: scalar or (K,)."""
        th = self.theta(theta)
        return self.A0 + np.tensordot(th, self.A_i, axes=1)

    def vertices(self, lower, upper) -> np.ndarray:
        """The 2^K corners ω of the box [lower, upper] (eq. 4), shape (2^K, K)."""
        lo, up = check_box(lower, upper, self.K)
        return np.array(list(itertools.product(*zip(lo, up))), dtype=float)

    def is_hurwitz(self, theta=None) -> bool:
        """True when every eigenvalue of A(θ) has negative real part."""
        return bool(np.max(np.linalg.eigvals(self.A(theta)).real) < 0)

    def abs_acc_matrices(self, theta=None):
        """(C, D) with absolute floor accelerations = C x + D u (m/s²), shapes (n_dof, n), (n_dof,).

        The relative acceleration is row n_dof: of A x + B u + E ẍ_g with E = −1 on
        those rows, so adding ẍ_g cancels the ground term exactly.
        """
        if not np.allclose(self.E[self.n_dof:], -1.0) or self.n != 2 * self.n_dof:
            raise ValueError("absolute accelerations need a building model (E = -1 on velocity rows)")
        A = self.A(theta)
        return A[self.n_dof:].copy(), self.B[self.n_dof:].copy()

    def drift_matrix(self) -> np.ndarray:
        """Matrix T with interstory drifts d = T x (m), shape (n_dof, n): d_1 = x_1, d_j = x_j − x_{j−1}."""
        nd = self.n_dof
        T = np.zeros((nd, self.n))
        for j in range(nd):
            T[j, j] = 1.0
            if j:
                T[j, j - 1] = -1.0
        return T

    def restrict(self, params) -> "AffineSystem":
        """The slice with only θ_i, i in ``params`` (0-based), uncertain; the others fixed at 0.

        Returns an AffineSystem with K = len(params) and the same A0, B, E (e.g. (0, 3) on the
        three-story building: θ1 stiffness and θ4 damping of story 1). Raises ValueError unless
        ``params`` are distinct indices in 0..K-1.
        """
        idx = [int(i) for i in params]
        if not idx or len(set(idx)) != len(idx) or min(idx) < 0 or max(idx) >= self.K:
            raise ValueError(f"params must be distinct indices in 0..{self.K - 1}, got {params!r}")
        return AffineSystem(self.A0, self.A_i[idx], self.B, self.E,
                            parameter_names=tuple(self.parameter_names[i] for i in idx),
                            n_dof=self.n_dof, masses=self.masses)

    def __repr__(self):
        return (f"AffineSystem(n={self.n}, K={self.K}, parameters={list(self.parameter_names)}, "
                f"stable at nominal={self.is_hurwitz()})")


def affine_P(P, theta) -> np.ndarray:
    """P(θ) = P0 + Σ θ_i P_i (eq. (6)) for one θ or many.

    Parameters
    ----------
    P : array_like, shape (K+1, n, n)
        P0 … PK.
    theta : float or array_like, shape (K,) or (V, K)
        A scalar means θ_i = theta for every i.

    Returns
    -------
    ndarray, shape (n, n), or (V, n, n) for a stack of θ.
    """
    P = np.asarray(P, dtype=float)
    th = np.asarray(theta, dtype=float)
    if th.ndim == 0:
        th = np.full(P.shape[0] - 1, float(th))
    if th.shape[-1] != P.shape[0] - 1:
        raise ValueError(f"theta must have {P.shape[0] - 1} entries per point, got shape {th.shape}")
    return P[0] + np.tensordot(th, P[1:], axes=1)


def check_box(lower, upper, K: int):
    """Validate the parameter box (3) and return (lower, upper) as arrays of shape (K,).

    Raises ValueError naming the argument when a bound is NaN, has the wrong shape,
    or when lower ≥ upper in some coordinate.
    """
    out = []
    for name, val in (("lower", lower), ("upper", upper)):
        arr = np.asarray(val, dtype=float)
        if arr.ndim == 0:
            arr = np.full(K, float(arr))
        if arr.shape != (K,):
            raise ValueError(f"{name} must be a scalar or have length {K}, got shape {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} contains NaN or inf: {arr}")
        out.append(arr)
    lo, up = out
    bad = np.nonzero(lo >= up)[0]
    if bad.size:
        i = int(bad[0])
        raise ValueError(f"lower must be < upper in every coordinate; lower[{i}]={lo[i]} >= upper[{i}]={up[i]}")
    return lo, up


def _chain_matrix(values: np.ndarray) -> np.ndarray:
    """Stiffness-like matrix of a chain of springs values[j] between floor j−1 and j (floor −1 is the ground)."""
    n = len(values)
    K = np.zeros((n, n))
    for j, v in enumerate(values):
        K[j, j] += v
        if j:
            K[j - 1, j - 1] += v
            K[j - 1, j] -= v
            K[j, j - 1] -= v
    return K


def shear_building(masses, stiffnesses, dampings, actuator_story: int = 1) -> AffineSystem:
    """An n-story shear building with multiplicative uncertainty on each k_j and c_j.

    Parameters
    ----------
    masses, stiffnesses, dampings : array_like, shape (n,)
        Floor masses m_j (kg), story stiffnesses k_j (N/m) and story dampings c_j (N·s/m),
        story 1 at the bottom.
    actuator_story : int
        Story (1-based) whose brace carries the actuator. The force u acts on floor
        ``actuator_story`` and, by reaction, on the floor below (none for story 1).

    Returns
    -------
    AffineSystem
        With K = 2n parameters: θ_1 … θ_n scale the stiffnesses k_j(1 + θ_j),
        θ_{n+1} … θ_{2n} the dampings c_j(1 + θ_{n+j}).

    References
    ----------
    Eqs. (28)-(29) of Lim, Park & Moon for n = 3 and an actuator in story 1.
    """
    m = np.asarray(masses, dtype=float).reshape(-1)
    k = np.asarray(stiffnesses, dtype=float).reshape(-1)
    c = np.asarray(dampings, dtype=float).reshape(-1)
    n = m.size
    for name, arr in (("masses", m), ("stiffnesses", k), ("dampings", c)):
        if arr.size != n or n == 0:
            raise ValueError(f"{name} must have the same nonzero length as masses ({n}), got {arr.size}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} contains NaN or inf: {arr}")
    if np.any(m <= 0):
        raise ValueError(f"masses must be positive, got {m}")
    if np.any(k <= 0):
        raise ValueError(f"stiffnesses must be positive, got {k}")
    if np.any(c < 0):
        raise ValueError(f"dampings must be non-negative, got {c}")
    if not (1 <= int(actuator_story) <= n):
        raise ValueError(f"actuator_story must be between 1 and {n}, got {actuator_story}")

    Minv = np.diag(1.0 / m)
    Z, I = np.zeros((n, n)), np.eye(n)

    def state(Kmat, Cmat):
        return np.block([[Z, I * 0], [-Minv @ Kmat, -Minv @ Cmat]])

    A0 = np.block([[Z, I], [-Minv @ _chain_matrix(k), -Minv @ _chain_matrix(c)]])
    A_i = []
    for j in range(n):  # stiffness of story j alone
        e = np.zeros(n); e[j] = k[j]
        A_i.append(state(_chain_matrix(e), Z))
    for j in range(n):  # damping of story j alone
        e = np.zeros(n); e[j] = c[j]
        A_i.append(state(Z, _chain_matrix(e)))

    B = np.zeros(2 * n)
    s = int(actuator_story) - 1
    B[n + s] = 1.0 / m[s]
    if s:
        B[n + s - 1] = -1.0 / m[s - 1]
    E = np.concatenate([np.zeros(n), -np.ones(n)])
    names = tuple(f"k{j + 1}" for j in range(n)) + tuple(f"c{j + 1}" for j in range(n))
    return AffineSystem(A0, np.array(A_i), B, E, parameter_names=names, n_dof=n, masses=m)


def three_story(m: float = 1000.0, k: float = 980e3, c: float = 1407.0) -> AffineSystem:
    """The paper's three-story scaled building with an active brace in story 1 (Section 5).

    Parameters
    ----------
    m : float
        Mass of each floor (kg); default 1000.
    k : float
        Stiffness of each story (N/m); default 980 kN/m.
    c : float
        Damping of each story (N·s/m); default 1.407 kN·s/m.

    Returns
    -------
    AffineSystem
        n = 6 states, K = 6 parameters (θ1–θ3 stiffness, θ4–θ6 damping), eq. (29).
    """
    return shear_building([m] * 3, [k] * 3, [c] * 3, actuator_story=1)


def perturbed_three_story(relative: float = 1e-10, seed: int = 0) -> AffineSystem:
    """The building of :func:`three_story` with every m_j, k_j, c_j multiplied by 1 ± ``relative``.

    The signs are drawn at random (``seed``), one per floor mass, story stiffness and damping.
    A change far below any physical uncertainty and far above rounding (1e-10 by default): a
    result that moves under it depends on the machine, not on the building.

    Raises
    ------
    ValueError
        If ``relative`` is not a finite number in [0, 0.1].
    """
    r = float(relative)
    if not (np.isfinite(r) and 0 <= r <= 0.1):
        raise ValueError(f"relative must be a number in [0, 0.1], got {relative!r}")
    signs = np.random.default_rng(seed).choice([-1.0, 1.0], size=(3, 3))
    m, k, c = (base * (1 + r * sg) for base, sg in zip((1000.0, 980e3, 1407.0), signs))
    return shear_building(m, k, c, actuator_story=1)


__all__.append("perturbed_three_story")


@functools.lru_cache(maxsize=1)
def paper_building() -> AffineSystem:
    """The one shared :func:`three_story` building of Section 5.

    The LMI engine compiles its problem once per system object, so every caller that means the
    paper's building should take this instance rather than build a new one.
    """
    return three_story()


def _damping_floor(system: AffineSystem, lower) -> float:
    """λ_min(M^{-1/2} C(θ̲) M^{-1/2}) (1/s) for a box with lower bound ``lower``, after validating ``lower``."""
    lo = system.theta(lower, name="lower")
    bad = np.nonzero(lo <= -1.0)[0]
    if bad.size:
        i = int(bad[0])
        raise ValueError(f"lower must be > -1 in every coordinate (a stiffness or damping factor 1 + θ must stay "
                         f"positive); lower[{i}]={lo[i]}")
    nd = system.n_dof
    s = 1.0 / np.sqrt(system.masses)
    C = -np.diag(system.masses) @ system.A(lo)[nd:, nd:]          # C(θ̲), N·s/m
    lam = float(np.linalg.eigvalsh(0.5 * (C + C.T) * s[:, None] * s[None, :])[0])
    if not lam > 0:
        raise ValueError(f"the damping matrix C(lower) must be positive definite (a story without damping has no "
                         f"energy certificate of this form); lambda_min(M^-1/2 C M^-1/2) = {lam:.3g} 1/s at lower={lo}")
    return lam


def energy_eps(system: AffineSystem, lower) -> float:
    """The ε (1/s) of :func:`energy_lyapunov` on boxes with lower bound θ̲ = ``lower``.

    ε = ½ λ_min(M^{-1/2} C(θ̲) M^{-1/2}); for equal floor masses m, ½ λ_min(C(θ̲))/m. It depends on
    the lower bound only (the box's weakest damping), not on the upper bound.

    Parameters
    ----------
    system : AffineSystem
        A shear building (:func:`shear_building`, or a :meth:`~AffineSystem.restrict` of one).
    lower : float or array_like, shape (K,)
        θ̲; every entry must be > −1.

    Raises
    ------
    ValueError
        For a system without masses, a ``lower`` of the wrong shape, NaN or ≤ −1, or a damping matrix
        C(θ̲) that is not positive definite.
    """
    if system.masses is None:
        raise ValueError("energy_eps needs a building model (AffineSystem with masses)")
    return 0.5 * _damping_floor(system, lower)


def energy_lyapunov(system: AffineSystem, *, lower=None, eps=None, damping_term: bool = True) -> np.ndarray:
    """P0 … PK of the energy certificate V(x, θ) = xᵀP(θ)x of a shear building, affine in θ as in (6).

    With q the floor displacements (m), q̇ their velocities (m/s), M, K(θ), C(θ) the mass, stiffness
    and damping matrices (M q̈ = −K(θ)q − C(θ)q̇ for the free building),

        V = q̇ᵀMq̇ + qᵀ(K(θ) + εC(θ))q + 2ε qᵀMq̇,     P(θ) = [[K(θ) + εC(θ), εM], [εM, M]],

    twice the mechanical energy plus two terms weighted by the rate ε (V in J, ε in 1/s). Along the
    free building, exactly,

        A(θ)ᵀP(θ) + P(θ)A(θ) = −blockdiag(2εK(θ), 2(C(θ) − εM)).

    P(θ) is affine in every θ_i (stiffness parameters enter K, damping parameters εC), and
    A_iᵀP_i + P_iA_i = 0 for every i, so the multi-convexity condition (15) holds with equality.

    ε rule. When ``eps`` is None, ε = ½ λ_min(M^{-1/2} C(θ̲) M^{-1/2}) (½ λ_min(C(θ̲))/m for equal
    masses m), from the box's lower bound θ̲ = ``lower``. On a box θ ≥ θ̲ > −1, C(θ) ⪰ C(θ̲) ⪰ 2εM
    (C is a combination of positive semidefinite story matrices with coefficients c_j(1 + θ)), so
    C(θ) − εM ⪰ εM ≻ 0 and K(θ) ≻ 0: the derivative is negative definite on the whole box,
    whatever its upper bound. And P(θ) ≻ 0 ⇔ K + εC − ε²M ≻ 0 (Schur complement of M), which holds
    because εC − ε²M ⪰ ε²M: positivity never limits this ε. An explicit ``eps`` works on a box
    exactly when ε < λ_min(M^{-1/2} C(θ̲) M^{-1/2}).

    ``damping_term=False`` builds the plain energy plus cross term P = [[K(θ), εM], [εM, M]]
    instead (chapter 2's counterexample; needs ``eps``). Its derivative,
    −[[2εK, εC], [εC, 2(C − εM)]], has the off-diagonal εC(θ): for a fixed ε it fails on long enough
    boxes (large dampings against small stiffnesses), so ε would have to shrink with the upper bound.

    Parameters
    ----------
    system : AffineSystem
        A shear building (:func:`shear_building`, or a :meth:`~AffineSystem.restrict` of one).
    lower : float or array_like, shape (K,), optional
        θ̲ of the box, each entry > −1; sets ε by the rule above. Give ``lower`` or ``eps``, not both.
    eps : float, optional
        ε (1/s), > 0, used as given.
    damping_term : bool
        Add εC(θ) to the displacement block (default). False: the plain form above.

    Returns
    -------
    ndarray, shape (K+1, n, n)
        P0 … PK in physical coordinates (xᵀPx in J for x = (q, q̇) in m, m/s).

    Raises
    ------
    ValueError
        For a system without masses (not a building model); when neither or both of ``lower``
        and ``eps`` are given, or ``damping_term=False`` without ``eps``; for ε ≤ 0 or not finite;
        and as :func:`energy_eps` for a bad ``lower``.

    References
    ----------
    Definition 1 and (13)-(15) of Lim, Park & Moon; the model (28)-(29).
    """
    if system.masses is None:
        raise ValueError("energy_lyapunov needs a building model (AffineSystem with masses)")
    if (lower is None) == (eps is None):
        raise ValueError("energy_lyapunov needs exactly one of lower (the box's lower bound, which sets eps) "
                         f"and eps; got lower={lower!r}, eps={eps!r}")
    if eps is None:
        if not damping_term:
            raise ValueError("damping_term=False has no rule for eps: pass eps explicitly")
        eps = energy_eps(system, lower)
    else:
        given = eps
        try:
            eps = float(eps)
        except (TypeError, ValueError):
            raise ValueError(f"eps must be a positive number (1/s), got {given!r}") from None
        if not (np.isfinite(eps) and eps > 0):
            raise ValueError(f"eps must be a positive finite number (1/s), got {given!r}")
    nd = system.n_dof
    M = np.diag(system.masses)
    Z = np.zeros((nd, nd))
    w = eps if damping_term else 0.0

    def disp_block(A):            # K (+ εC) from the rows of q̈ = −M⁻¹Kq − M⁻¹Cq̇, symmetrised
        X = -M @ (A[nd:, :nd] + w * A[nd:, nd:])
        return 0.5 * (X + X.T)

    P0 = np.block([[disp_block(system.A0), eps * M], [eps * M, M]])
    Pi = [np.block([[disp_block(Ai), Z], [Z, Z]]) for Ai in system.A_i]
    return np.array([P0] + Pi)


def modal_frequencies_hz(system: AffineSystem, theta=None) -> np.ndarray:
    """Undamped natural frequencies (Hz) of a building model, ascending, shape (n_dof,)."""
    nd = system.n_dof
    Kover_m = -system.A(theta)[nd:, :nd]
    w2 = np.sort(np.linalg.eigvals(Kover_m).real)
    return np.sqrt(w2) / (2 * np.pi)


__all__.append("modal_frequencies_hz")
