"""Time-domain simulation of the building under a ground motion and a bounded control force.

The plant ẋ = A(θ)x + B u + E ẍ_g (28) is discretised exactly at a sub-step h:
the control is sampled and held over each step (zero-order hold), and the ground
acceleration is linearly interpolated between record samples (first-order hold),
which the augmented matrix exponential integrates without error. The force is
clipped to ±u_max (10), and u_max has one source: the law's own (a law's ``u_max``
sets its amplitude and its limit; :func:`simulate` refuses a different one).

Every controller of the book has the form u = −u_c·φ(g·x) with φ a clipped line
(``law="sat"``) or a sign (``law="sign"``), so a single compiled kernel (numba)
runs them all; it stores the force, the drifts and the absolute accelerations in the
pass that steps the state (the three-story building has a copy with fixed loop
bounds: the same arithmetic, unrolled). Any Python callable x → u also works, on a
slower path, followed by one compiled pass for the drifts and accelerations.
See docs/design.md for the numerics.
"""
from __future__ import annotations

import threading
import warnings
import weakref
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from scipy.linalg import expm

from .building import AffineSystem
from .ground import GroundMotion
from .paper import U_MAX

try:  # numba is a dependency; the fallback keeps the library importable without it
    from numba import njit
except ImportError:  # pragma: no cover
    def njit(*args, **kwargs):
        return (lambda f: f) if not (args and callable(args[0])) else args[0]

__all__ = ["Response", "simulate", "discretize", "DivergenceWarning", "LAWS"]

LAWS = {"none": 0, "sat": 1, "sign": 2}
DEFAULT_U_MAX = U_MAX   # N: the paper's actuator, for a plain callable x -> u (which carries no limit)
_DIVERGED = 1e6  # |x| beyond a kilometre means the run has blown up


class DivergenceWarning(RuntimeWarning):
    """The simulated state left any physical range; the run was stopped."""


@dataclass(frozen=True, eq=False)
class Response:
    """A simulated time history.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Time (s), at every sub-step h.
    x : ndarray, shape (N, n)
        State [x_1 … x_n, ẋ_1 … ẋ_n] relative to the ground (m, m/s).
    u : ndarray, shape (N,)
        Control force (N), held over [t_k, t_k + h).
    drift : ndarray, shape (N, n_dof)
        Interstory drifts (m).
    abs_acc : ndarray, shape (N, n_dof)
        Absolute floor accelerations (m/s²).
    diverged : bool
        True when the run was stopped because the state blew up (arrays are then truncated).
    label : str
        Controller, θ and record used.
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    drift: np.ndarray
    abs_acc: np.ndarray
    diverged: bool = False
    label: str = ""
    theta: np.ndarray = field(default=None, repr=False)

    @property
    def peak_drift(self) -> np.ndarray:
        """max_t |d_j(t)| for each story (m), shape (n_dof,)."""
        return np.max(np.abs(self.drift), axis=0)

    @property
    def peak_abs_acc(self) -> np.ndarray:
        """max_t |ẍ_aj(t)| for each floor (m/s²), shape (n_dof,)."""
        return np.max(np.abs(self.abs_acc), axis=0)

    @property
    def peak_force(self) -> float:
        """max_t |u(t)| (N)."""
        return float(np.max(np.abs(self.u)))

    def __repr__(self):
        d = ", ".join(f"{v * 100:.3f}" for v in self.peak_drift)
        a = ", ".join(f"{v:.3f}" for v in self.peak_abs_acc)
        flag = " DIVERGED" if self.diverged else ""
        return (f"Response({self.label}{flag}: {self.t.size} steps to t={self.t[-1]:.2f} s; "
                f"peak drift [{d}] cm, peak abs. acc. [{a}] m/s², peak force {self.peak_force:.1f} N)")


@lru_cache(maxsize=256)
def _discretize_cached(A_bytes: bytes, B_bytes: bytes, E_bytes: bytes, n: int, h: float):
    A = np.frombuffer(A_bytes).reshape(n, n)
    B = np.frombuffer(B_bytes)
    E = np.frombuffer(E_bytes)
    M = np.zeros((n + 3, n + 3))
    M[:n, :n] = A
    M[:n, n] = B
    M[:n, n + 1] = E
    M[n + 1, n + 2] = 1.0  # the ramp: a(τ) = a_k + s τ, ṡ = 0
    F = expm(M * h)
    Phi = F[:n, :n].copy()
    Gu = F[:n, n].copy()
    G0 = F[:n, n + 1] - F[:n, n + 2] / h
    G1 = F[:n, n + 2] / h
    for arr in (Phi, Gu, G0, G1):
        arr.setflags(write=False)
    return Phi, Gu, G0, G1


def discretize(A: np.ndarray, B: np.ndarray, E: np.ndarray, h: float):
    """Exact discretisation at step h (s): ZOH on u, FOH on ẍ_g.

    Returns (Φ, Γ_u, Γ_0, Γ_1) with x_{k+1} = Φ x_k + Γ_u u_k + Γ_0 a_k + Γ_1 a_{k+1},
    shapes (n, n), (n,), (n,), (n,). Results are cached per (A, B, E, h).
    """
    A = np.ascontiguousarray(A, dtype=float)
    B = np.ascontiguousarray(B, dtype=float)
    E = np.ascontiguousarray(E, dtype=float)
    return _discretize_cached(A.tobytes(), B.tobytes(), E.tobytes(), A.shape[0], float(h))


@njit(cache=True, inline="always")
def _run(Phi, Gu, G0, G1, ag, gain, u_c, u_max, law, x0, Cd, Ca, Da, X, U, Dr, Aa, n, nd):  # pragma: no cover
    """Steps x and, in the same pass, stores u, the drifts Cd·x and the accelerations Ca·x + Da·u.

    n, nd are the state and story counts, passed in so that a caller with constants gets loops
    the compiler unrolls. Returns the number of rows filled when the next state leaves ±1e6
    (the run stops there), else -1.
    """
    N = ag.size
    x = np.empty(n)
    xn = np.empty(n)
    for i in range(n):
        x[i] = x0[i]
    for k in range(N):
        s = 0.0
        for i in range(n):
            X[k, i] = x[i]
            s += gain[i] * x[i]
        if law == 1:
            if s > 1.0:
                s = 1.0
            elif s < -1.0:
                s = -1.0
            u = -u_c * s
        elif law == 2:
            u = -u_c if s > 0.0 else (u_c if s < 0.0 else 0.0)
        else:
            u = 0.0
        if u > u_max:
            u = u_max
        elif u < -u_max:
            u = -u_max
        U[k] = u
        _outputs_row(x, u, Cd, Ca, Da, Dr, Aa, k, n, nd)
        if k == N - 1:
            break
        a0 = ag[k]
        a1 = ag[k + 1]
        bad = False
        for i in range(n):
            v = Gu[i] * u + G0[i] * a0 + G1[i] * a1
            for j in range(n):
                v += Phi[i, j] * x[j]
            xn[i] = v
            if not (abs(v) < 1e6):
                bad = True
        if bad:
            return k + 1
        for i in range(n):
            x[i] = xn[i]
    return -1


@njit(cache=True)
def _kernel(Phi, Gu, G0, G1, ag, gain, u_c, u_max, law, x0, Cd, Ca, Da, X, U, Dr, Aa):  # pragma: no cover
    """:func:`_run` for any n."""
    return _run(Phi, Gu, G0, G1, ag, gain, u_c, u_max, law, x0, Cd, Ca, Da, X, U, Dr, Aa, Phi.shape[0], Cd.shape[0])


@njit(cache=True)
def _kernel_6_3(Phi, Gu, G0, G1, ag, gain, u_c, u_max, law, x0, Cd, Ca, Da, X, U, Dr, Aa):  # pragma: no cover
    """:func:`_run` for the three-story building (n = 6, 3 stories): unrolled loops, ~1.7x faster,
    the same arithmetic in the same order (so the same bits)."""
    return _run(Phi, Gu, G0, G1, ag, gain, u_c, u_max, law, x0, Cd, Ca, Da, X, U, Dr, Aa, 6, 3)


@njit(cache=True, inline="always")
def _outputs_row(x, u, Cd, Ca, Da, Dr, Aa, k, n, nd):  # pragma: no cover - compiled
    # the sums in the order of X @ C.T + outer(U, D): the products first, then D·u
    for j in range(nd):
        dr = 0.0
        aa = 0.0
        for i in range(n):
            dr += Cd[j, i] * x[i]
            aa += Ca[j, i] * x[i]
        Dr[k, j] = dr
        Aa[k, j] = aa + Da[j] * u


@njit(cache=True)
def _outputs(X, U, Cd, Ca, Da, Dr, Aa):  # pragma: no cover - compiled
    """Drifts and accelerations of a stored run (the callable path), as the kernel computes them."""
    for k in range(X.shape[0]):
        _outputs_row(X[k], U[k], Cd, Ca, Da, Dr, Aa, k, X.shape[1], Cd.shape[0])


def _python_loop(Phi, Gu, G0, G1, ag, controller, u_max, x0, X, U):
    x = x0.copy()
    N = ag.size
    for k in range(N):
        X[k] = x
        u = float(controller(x))
        if not np.isfinite(u):
            raise ValueError(f"controller returned a non-finite force {u} at step {k}")
        U[k] = min(max(u, -u_max), u_max)
        if k == N - 1:
            break
        x = Phi @ x + Gu * U[k] + G0 * ag[k] + G1 * ag[k + 1]
        if not np.all(np.abs(x) < _DIVERGED):
            return k + 1
    return -1


def _resample(motion: GroundMotion, h: float, t_end: float | None):
    ratio = motion.dt / h
    if abs(ratio - round(ratio)) > 1e-9 * max(ratio, 1):
        raise ValueError(f"h must divide the record's dt={motion.dt:g} s evenly, got h={h:g} s")
    t_end = motion.duration if t_end is None else float(t_end)
    if not np.isfinite(t_end) or t_end <= 0:
        raise ValueError(f"t_end must be a positive time in seconds, got {t_end}")
    N = int(round(t_end / h)) + 1
    t = np.arange(N) * h
    key = (N, h)
    with _RESAMPLED_LOCK:
        per_motion = _RESAMPLED.setdefault(motion, {})
        ag = per_motion.get(key)
    if ag is None:
        # piecewise-linear between record samples; zero after the record ends (free decay)
        ag = np.ascontiguousarray(np.interp(t, motion.t, motion.ag, right=0.0))
        ag.setflags(write=False)
        with _RESAMPLED_LOCK:
            if len(per_motion) >= 8:
                per_motion.pop(next(iter(per_motion)))
            per_motion[key] = ag
    return t, ag


# The resampled record of a GroundMotion (its ag is read-only), per (steps, h): the lab runs three
# simulations of one record per move. Held only as long as the motion itself.
_RESAMPLED: "weakref.WeakKeyDictionary[GroundMotion, dict]" = weakref.WeakKeyDictionary()
_RESAMPLED_LOCK = threading.Lock()


def controller_law(controller, u_max: float):
    """(law, gain, u_c) of a controller for the kernel, or None for a plain callable.

    ``u_max`` is the run's force limit (N) as :func:`_force_limit` resolved it: the law's own.
    """
    if controller is None:
        return LAWS["none"], None, 0.0
    law = getattr(controller, "law", None)
    gain = getattr(controller, "gain", None)
    if law in ("sat", "sign") and gain is not None:
        return LAWS[law], np.ascontiguousarray(gain, dtype=float).reshape(-1), float(u_max)
    if callable(controller):
        return None
    raise TypeError(f"controller must be None, a controller with `law` and `gain`, or a callable x -> u; got {controller!r}")


def _force_limit(controller, u_max):
    """The actuator limit (N) of a run: the law's own ``u_max``; ``u_max`` only where the law has none.

    Raises ValueError when ``u_max`` is given and differs from the law's (naming both), or is
    not a positive force.
    """
    if u_max is not None:
        u_max = float(u_max)
        if not np.isfinite(u_max) or u_max <= 0:
            raise ValueError(f"u_max must be a positive force in N, got {u_max}")
    own = getattr(controller, "u_max", None) if controller is not None else None
    if own is None:
        # no law (no force: the limit is idle), or a law without a limit of its own
        return DEFAULT_U_MAX if u_max is None else u_max
    own = float(own)
    if u_max is not None and u_max != own:
        name = getattr(controller, "name", None) or type(controller).__name__
        raise ValueError(f"u_max={u_max:g} N conflicts with the controller's own u_max={own:g} N ({name!r}): "
                         "the law's u_max sets both its amplitude and the limit; leave u_max out, or build the "
                         "law for the force you mean")
    return own


def simulate(system: AffineSystem, controller, motion: GroundMotion, theta=None, u_max: float | None = None,
             h: float = 1e-3, x0=None, t_end: float | None = None, on_divergence: str = "warn") -> Response:
    """Simulate the building under ``motion`` with a force-limited controller.

    Parameters
    ----------
    system : AffineSystem
        The model (28); ``theta`` picks the actual plant A(θ).
    controller : None, controller object, or callable
        None means no control. An object with ``law`` ("sat" or "sign"), ``gain`` (n,)
        and optionally ``u_max`` gives u = −u_max·φ(gain·x) on the compiled kernel;
        any callable x → u (N) runs on a Python loop.
    motion : GroundMotion
        Ground acceleration (m/s²), linearly interpolated between its samples.
    theta : scalar or array_like (K,), optional
        Actual parameter values; default nominal.
    u_max : float, optional
        Actuator limit (N). It has one source: a controller with its own ``u_max`` (every
        FeedbackLaw) is simulated at that limit, so leave this out (or pass the same value).
        Only a controller without one — a plain callable x → u — is clipped to ±u_max, by
        default ``DEFAULT_U_MAX`` = 700 N. An uncontrolled run (None) has no force, so no limit.
    h : float
        Sub-step (s); must divide the record's dt. Default 1 ms.
    x0 : array_like (n,), optional
        Initial state (default rest).
    t_end : float, optional
        End time (s); past the record the ground is at rest (free decay). Default: record length.
    on_divergence : {"warn", "raise"}
        What to do when the state blows up: a single DivergenceWarning (the Response is
        truncated and flagged ``diverged``), or a RuntimeError.

    Returns
    -------
    Response

    Raises
    ------
    ValueError
        For a ``u_max`` that differs from the controller's own (the message names both), and for
        a non-positive ``u_max``, ``h`` or ``t_end``, a wrong-length ``theta`` or ``x0``.
    """
    if not isinstance(system, AffineSystem):
        raise TypeError(f"system must be an AffineSystem, got {type(system).__name__}")
    if not isinstance(motion, GroundMotion):
        raise TypeError(f"motion must be a GroundMotion, got {type(motion).__name__}")
    u_max = _force_limit(controller, u_max)
    h = float(h)
    if not np.isfinite(h) or h <= 0:
        raise ValueError(f"h must be a positive time step in seconds, got {h}")
    if on_divergence not in ("warn", "raise"):
        raise ValueError(f"on_divergence must be 'warn' or 'raise', got {on_divergence!r}")
    th = system.theta(theta)
    n = system.n
    x0 = np.zeros(n) if x0 is None else np.asarray(x0, dtype=float).reshape(-1)
    if x0.shape != (n,) or not np.all(np.isfinite(x0)):
        raise ValueError(f"x0 must be a finite vector of length {n}, got {x0}")

    t, ag = _resample(motion, h, t_end)
    A = system.A(th)
    Phi, Gu, G0, G1 = discretize(A, system.B, system.E, h)
    Cd = np.ascontiguousarray(system.drift_matrix(), dtype=float)
    try:
        Ca, Da = system.abs_acc_matrices(th)
        outputs_error = None
    except ValueError as exc:             # not a building: raised after the run, as before
        Ca, Da, outputs_error = np.zeros_like(Cd), np.zeros(Cd.shape[0]), exc
    # every array the Response returns, filled in the run's own pass (no N-row temporaries), as
    # C-contiguous views of one allocation: first touch of fresh memory costs a page fault per
    # 4 kB, and numpy asks for huge pages for a block this size (53 711 steps: 5.6 MB)
    N, nd = t.size, Cd.shape[0]
    block = np.empty(N * (n + 2 * nd + 1))
    X = block[:N * n].reshape(N, n)
    drift = block[N * n:N * (n + nd)].reshape(N, nd)
    abs_acc = block[N * (n + nd):N * (n + 2 * nd)].reshape(N, nd)
    U = block[N * (n + 2 * nd):]
    spec = controller_law(controller, u_max)
    if spec is None:
        stop = _python_loop(Phi, Gu, G0, G1, ag, controller, u_max, x0, X, U)
    else:
        law, gain, u_c = spec
        if gain is None:
            gain = np.zeros(n)
        if gain.shape != (n,) or not np.all(np.isfinite(gain)):
            raise ValueError(f"controller gain must be a finite vector of length {n}, got {gain}")
        kernel = _kernel_6_3 if (n, nd) == (6, 3) else _kernel
        stop = kernel(Phi, Gu, G0, G1, ag, gain, u_c, u_max, law, x0, Cd, Ca, Da, X, U, drift, abs_acc)

    diverged = stop >= 0
    if diverged:
        msg = (f"state exceeded {_DIVERGED:g} at t={t[stop]:.3f} s (theta={th}); the run was stopped "
               "and the Response truncated")
        if on_divergence == "raise":
            raise RuntimeError(msg)
        warnings.warn(msg, DivergenceWarning, stacklevel=2)
        t, X, U, drift, abs_acc = t[:stop], X[:stop], U[:stop], drift[:stop], abs_acc[:stop]
    if outputs_error is not None:
        raise outputs_error
    if spec is None:                      # the callable's loop stored x and u only
        _outputs(X, U, Cd, Ca, Da, drift, abs_acc)
    name = getattr(controller, "name", None) or ("no control" if controller is None else type(controller).__name__)
    label = f"{name}, theta={'nominal' if not th.any() else np.round(th, 3).tolist()}, {motion.name}"
    return Response(t, X, U, drift, abs_acc, diverged, label, th)
