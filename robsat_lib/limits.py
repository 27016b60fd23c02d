"""The two limits between which every causal saturated law must fall.

Section 5 of the paper compares force-limited controllers on the El Centro record (Tables 3-4).
How good could *any* controller with the same actuator be, and how much of that can a law of
the paper's form, u = −u_max·sat(g·x), reach? This module brackets the answer for the peak
drift of one story:

* :func:`noncausal_drift_bound` — the lower limit. The smallest peak drift that any force
  history |u_k| ≤ u_max achieves when the whole record is known in advance, as a linear
  program with a certificate checked in numpy. No law, causal or not, saturated or not, does
  better: its force history is one of the histories the program ranges over.
* :func:`best_saturated_feedback` — the best law u = −u_max·sat(g·x) found by Nelder–Mead
  over all n components of g. It is a law that exists, so the best saturated state feedback is
  at least this good: an upper limit on the best of the class (not on every member).

So for every saturated law of the book (LQR, MBBC, SSMC, the proposed law (16)):
LP bound ≤ best saturated law ≤ searched law, and LP bound ≤ the law's own peak. How far
each controller sits above the searched law is room a fixed gain could still have used; the
distance from the searched law down to the LP bound is what knowing the future (or a law
outside the class) could add at most.

Both limits use the plant (28)-(29) discretised exactly as :func:`robsat_lib.simulate.simulate`
does it (zero-order hold on the force over each step h, ground acceleration linear between
record samples), so they compare with simulated peaks at the same h.

See docs/design.md for the pipeline and the numerics.
"""
from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.optimize import OptimizeWarning, linprog, minimize

from .building import AffineSystem
from .controllers import FeedbackLaw
from .ground import GroundMotion
from .paper import U_MAX
from .simulate import discretize, simulate

try:  # numba is a dependency (the simulator's kernel); the fallback keeps the module importable without it
    from numba import njit
except ImportError:  # pragma: no cover
    def njit(*args, **kwargs):
        return (lambda f: f) if not (args and callable(args[0])) else args[0]

__all__ = ["DriftBound", "SaturatedSearch", "noncausal_drift_bound", "best_saturated_feedback",
           "ForceSchedule", "LP_GAP_TOL"]

LP_GAP_TOL = 1e-6   # relative gap (to the free peak) between the certified bound and the achieved value


# --------------------------------------------------------------------------------------------
# argument checks shared by both limits
# --------------------------------------------------------------------------------------------

def _check_common(system, motion, u_max, story, h):
    if not isinstance(system, AffineSystem):
        raise TypeError(f"system must be an AffineSystem, got {type(system).__name__}")
    if not isinstance(motion, GroundMotion):
        raise TypeError(f"motion must be a GroundMotion, got {type(motion).__name__}")
    u_max = float(u_max)
    if not np.isfinite(u_max) or u_max <= 0:
        raise ValueError(f"u_max must be a positive force in N, got {u_max}")
    n_dof = system.drift_matrix().shape[0]
    if isinstance(story, (bool, np.bool_)) or not isinstance(story, (int, np.integer)) or not 0 <= story < n_dof:
        raise ValueError(f"story must be an integer index in [0, {n_dof}), got {story!r}")
    h = float(h)
    if not np.isfinite(h) or h <= 0:
        raise ValueError(f"h must be a positive time step in seconds, got {h}")
    ratio = motion.dt / h
    if abs(ratio - round(ratio)) > 1e-9 * max(ratio, 1):
        raise ValueError(f"h must divide the record's dt={motion.dt:g} s evenly, got h={h:g} s")
    return u_max, int(story), h


class ForceSchedule:
    """A prescribed force history u_0, u_1, … (N) played back as a "controller" for :func:`simulate`.

    :func:`simulate` calls a plain callable once per step, in order, so this replays the history
    through the very arithmetic (and the same ground interpolation) every feedback law runs on.
    Single use: build a new one for each run.

    Parameters
    ----------
    u : array_like, shape (N,)
        Force at each sub-step (N); held over [t_k, t_k + h).
    """

    def __init__(self, u):
        self.u = np.asarray(u, dtype=float).reshape(-1)
        self._k = 0
        self.name = "non-causal force history"

    def __call__(self, x):
        k = self._k
        self._k += 1
        return self.u[k] if k < self.u.size else 0.0


# --------------------------------------------------------------------------------------------
# the lower limit: the non-causal optimum as a linear program
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class DriftBound:
    """The non-causal lower limit on the peak drift of one story.

    Attributes
    ----------
    status : {"optimal", "inconclusive"}
        "optimal" when the certified bound and the value the LP force achieves agree within
        :data:`LP_GAP_TOL` of the free peak; anything else (a solver failure, a time limit, a
        large gap) is "inconclusive" and ``bound`` is NaN.
    bound : float
        Certified lower bound (m) on max_k |d(k)| over *every* force history |u_k| ≤ u_max,
        hence on the peak drift of every law simulated at the same h. Computed in numpy from
        the LP's dual multipliers by weak duality (see :func:`noncausal_drift_bound`).
    achieved : float
        max over the constrained samples of |d| produced by the LP's force history (m): the LP
        optimum on those samples lies in [bound, achieved].
    peak_all : float
        max over *every* sub-step of |d| of that force history (m), ≥ ``achieved``: the
        all-sample optimum lies in [bound, peak_all].
    free_peak : float
        Peak drift of the story without control (m).
    t : ndarray, shape (N,)
        Time (s) at each sub-step.
    u : ndarray, shape (N,)
        The LP's force history (N), |u| ≤ u_max.
    drift : ndarray, shape (N,)
        Drift of the story (m) when that force is replayed through :func:`simulate`.
    samples : ndarray of int, shape (M,)
        The sub-step indices k_i where the drift was constrained (the last solved set).
    s : int
        Initial spacing of the constrained samples (sub-steps).
    rounds : int
        Constraint-generation rounds solved (sample sets beyond the first).
    story, h, u_max :
        The story index (0 = first), the sub-step (s), the force limit (N).
    history : tuple of (n_samples, n_fine_intervals, bound_m, achieved_m)
        After each LP solve: the sample count, the intervals with a free force, the certified
        bound so far and the best achieved value on that sample set.
    message : str
        Solver message of the last solve.
    seconds : float
        Wall time (s).
    """

    status: str
    bound: float
    achieved: float
    peak_all: float
    free_peak: float
    t: np.ndarray = field(repr=False)
    u: np.ndarray = field(repr=False)
    drift: np.ndarray = field(repr=False)
    samples: np.ndarray = field(repr=False)
    s: int = 1
    rounds: int = 0
    story: int = 0
    h: float = 1e-3
    u_max: float = U_MAX
    history: tuple = ()
    message: str = ""
    seconds: float = 0.0

    @property
    def ratio(self) -> float:
        """bound / free peak: the smallest drift ratio to no control any force history reaches."""
        return self.bound / self.free_peak

    def __repr__(self):
        return (f"DriftBound({self.status}: story {self.story + 1} drift ≥ {self.bound * 100:.4f} cm "
                f"= {self.ratio:.4f} × no control ({self.free_peak * 100:.4f} cm); "
                f"{self.samples.size} samples (s={self.s}, {self.rounds} refinement rounds), "
                f"h={self.h:g} s, u_max={self.u_max:g} N, {self.seconds:.1f} s)")


def _powers(Phi, Gu, length):
    """Columns Φ^j Γ_u for j = 0 … length−1, shape (length, n)."""
    n = Phi.shape[0]
    G = np.empty((length, n))
    v = Gu.copy()
    for j in range(length):
        G[j] = v
        v = Phi @ v
    return G


def _build_lp(Phi, Gu, c, f, samples, fine, u_max, xs, ds):
    """The LP min t s.t. |f_i + c·x_u(k_i)| ≤ t, x_u from rest, |u| ≤ u_max, in scaled variables.

    Parameters: ``samples`` (M,) sorted sub-step indices k_i; ``fine`` (M,) bool: on the interval
    [k_{i−1}, k_i) the force is free at every sub-step (True) or held at one value (False, a
    restriction of the force: see :func:`noncausal_drift_bound`).

    Variables (all O(1)): v = u/u_max (one per held interval, d per fine one), ξ_i = x_u(k_i)/xs
    (n per sample), τ = t/ds. Between consecutive samples (Δ sub-steps) the exact map
    x_u(k_i) = Φ^Δ x_u(k_{i−1}) + Σ_j Φ^{Δ−1−j} Γ_u u_{k_{i−1}+j} is one sparse block row.

    Returns (cost, A_ub, b_ub, A_eq, b_eq, bounds, uoff) with uoff (M + 1,) the first force
    variable of each interval.
    """
    n = Phi.shape[0]
    M = samples.size
    starts = np.concatenate([[0], samples[:-1]])
    deltas = samples - starts
    G = _powers(Phi, Gu, int(deltas.max()))          # row j: Φ^j Γu
    csum = np.cumsum(G, axis=0)                       # row j: Σ_{r≤j} Φ^r Γu (a held interval)
    counts = np.where(fine, deltas, 1)
    uoff = np.concatenate([[0], np.cumsum(counts)])
    nu, nx = int(uoff[-1]), n * M
    nv = nu + nx + 1
    scale = u_max / xs
    rows, cols, vals = [], [], []
    powers = {}
    ar = np.arange(n)
    for i in range(M):
        d = int(deltas[i])
        r0 = n * i
        if fine[i]:
            # coefficient of u_{start+j} is Φ^{d−1−j} Γu
            blk = G[d - 1::-1]
            rows.append(np.tile(r0 + ar, d))
            cols.append(np.repeat(uoff[i] + np.arange(d), n))
            vals.append((blk * scale).ravel())
        else:
            rows.append(r0 + ar)
            cols.append(np.full(n, uoff[i]))
            vals.append(csum[d - 1] * scale)
        rows.append(r0 + ar)                          # −ξ_i
        cols.append(nu + r0 + ar)
        vals.append(-np.ones(n))
        if i > 0:
            P = powers.get(d)
            if P is None:
                P = powers[d] = np.linalg.matrix_power(Phi, d) * xs[None, :] / xs[:, None]
            rows.append(np.repeat(r0 + ar, n))
            cols.append(np.tile(nu + n * (i - 1) + ar, n))
            vals.append(P.ravel())
    A_eq = sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(nx, nv))
    b_eq = np.zeros(nx)
    # ±(c·x_u(k_i))/ds − τ ≤ ∓f_i/ds
    ii = np.repeat(np.arange(M), n)
    top = sp.csc_matrix((np.tile(c * xs / ds, M), (ii, nu + np.arange(nx))), shape=(M, nv))
    tcol = sp.csc_matrix((-np.ones(M), (np.arange(M), np.full(M, nv - 1))), shape=(M, nv))
    A_ub = sp.vstack([top + tcol, -top + tcol]).tocsc()
    b_ub = np.concatenate([-f / ds, f / ds])
    cost = np.zeros(nv)
    cost[-1] = 1.0
    bounds = np.empty((nv, 2))
    bounds[:nu] = (-1.0, 1.0)
    bounds[nu:] = (-np.inf, np.inf)
    bounds[-1] = (0.0, np.inf)
    return cost, A_ub, b_ub, A_eq, b_eq, bounds, uoff


def _dual_bound(Phi, Gu, c, f, samples, u_max, w):
    """A lower bound on the fine LP from any weights w, and where holding the force loses.

    For every force history |u_m| ≤ u_max (free at every sub-step) and every ‖w‖₁ ≤ 1,
    max_i |f_i + (Lu)_i| ≥ wᵀ(f + Lu) ≥ wᵀf − u_max‖Lᵀw‖₁, where (Lu)_i = c·x_u(k_i). So the
    value is a lower bound whatever w is (w is rescaled to ‖w‖₁ = 1 and both signs are tried);
    the LP's multipliers only make it tight. Lᵀw comes from the adjoint (costate) recursion
    λ_k = Φᵀλ_{k+1} + cᵀw_i at k = k_i, the coefficient of u_m being Γ_uᵀλ_{m+1}.

    Returns (bound, loss): ``loss`` (M,) is u_max·(Σ_m |g_m| − |Σ_m g_m|) over each interval, what
    a force held over it costs against a free one (zero unless g = Lᵀw changes sign there).
    """
    M = samples.size
    norm = np.sum(np.abs(w))
    if not np.isfinite(norm) or norm == 0:
        return -np.inf, np.zeros(M)
    w = w / norm
    starts = np.concatenate([[0], samples[:-1]])
    deltas = samples - starts
    G = _powers(Phi, Gu, int(deltas.max()))
    lam = np.zeros(Phi.shape[0])
    total = 0.0
    loss = np.zeros(M)
    powers = {}
    for i in range(M - 1, -1, -1):
        lam = lam + c * w[i]                  # λ at k_i
        d = int(deltas[i])
        g = G[:d] @ lam                       # coefficients of u_{k_i−1−r}, r = 0 … d−1: (Φ^r Γu)ᵀ λ_{k_i}
        a = np.sum(np.abs(g))
        total += a
        loss[i] = a - abs(np.sum(g))
        P = powers.get(d)
        if P is None:
            P = powers[d] = np.linalg.matrix_power(Phi, d).T
        lam = P @ lam                         # λ at k_{i−1}
    wf = float(w @ f)
    return max(wf, -wf) - u_max * total, u_max * loss


_LADDER = (("highs-ipm", {"run_crossover": "off"}),   # ~10x faster than the dual simplex on this time-staged LP
           ("highs-ipm", {"run_crossover": "off", "primal_feasibility_tolerance": 1e-8,
                          "dual_feasibility_tolerance": 1e-8}),
           ("highs-ipm", {"run_crossover": "on"}),
           ("highs-ds", {}))


def _solve(cost, A_ub, b_ub, A_eq, b_eq, bounds, time_limit):
    """Solve with HiGHS, down a ladder of methods until one reports success.

    The interior point without crossover comes first: the bound needs only approximate
    multipliers, since it is certified in numpy (:func:`_dual_bound`). After a solve error
    (IPX occasionally stops at once on a sample set with adjacent samples) the interior point with crossover and
    then the dual simplex get their turn. Returns the last result.
    """
    res = None
    for method, extra in _LADDER:
        with warnings.catch_warnings():
            # run_crossover is a HiGHS option that scipy passes through verbatim, with a warning
            warnings.filterwarnings("ignore", message="Unrecognized options", category=OptimizeWarning)
            res = linprog(cost, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=b_eq, bounds=bounds, method=method,
                          options={"time_limit": float(time_limit), **extra})
        if res.status == 0 and res.x is not None and res.ineqlin is not None:
            return res
        if res.status == 1:      # time limit: a slower method will not do better
            return res
    return res


@njit(cache=True)
def _forced_drift(Phi, Gu, c, u):  # pragma: no cover - compiled
    """c·x_u(k) for x_u(k+1) = Φ x_u(k) + Γ_u u_k from rest: the drift due to the force alone, shape (N,)."""
    n = Phi.shape[0]
    N = u.size
    x = np.zeros(n)
    xn = np.zeros(n)
    out = np.zeros(N)
    for k in range(N - 1):
        for i in range(n):
            v = Gu[i] * u[k]
            for j in range(n):
                v += Phi[i, j] * x[j]
            xn[i] = v
        s = 0.0
        for i in range(n):
            x[i] = xn[i]
            s += c[i] * xn[i]
        out[k + 1] = s
    return out


def _force(v, samples, fine, uoff, N, u_max):
    """The force history (N,) in N from the LP's scaled force variables (zero after the last sample)."""
    u = np.zeros(N)
    v = np.clip(v[:uoff[-1]], -1.0, 1.0) * u_max    # an interior-point solution may overshoot by its tolerance
    starts = np.concatenate([[0], samples[:-1]])
    for i in range(samples.size):
        u[starts[i]:samples[i]] = v[uoff[i]:uoff[i + 1]] if fine[i] else v[uoff[i]]
    return u


def _replay(system, motion, u, u_max, theta, h, t_end, story):
    r = simulate(system, ForceSchedule(u), motion, theta=theta, u_max=u_max, h=h, t_end=t_end)
    return r.t, r.drift[:, story], r.u


def noncausal_drift_bound(system: AffineSystem, motion: GroundMotion, u_max: float = U_MAX, theta=None,
                          h: float = 1e-3, story: int = 0, s: int = 100, refine: int = 20,
                          refine_tol: float = 1e-4, t_end: float | None = None, max_solves: int = 30,
                          time_limit: float = 300.0) -> DriftBound:
    """The smallest peak drift of ``story`` that any force history |u_k| ≤ u_max can achieve.

    The force may be anything the actuator can produce, chosen with the whole record known in
    advance; it is held over each sub-step h exactly as :func:`~robsat_lib.simulate.simulate`
    holds a controller's force. By superposition the drift is d = d_free + c·x_u, with d_free
    the uncontrolled response (simulate's own run) and x_u the response to u from rest, so

        OPT(S) = min_u max_{k ∈ S} |d_free(k) + c·x_u(k)|   s.t.  |u_k| ≤ u_max for every k

    is a linear program. Constraining the drift only on a sample set S relaxes the problem, so
    OPT(S) is a lower bound on the peak over all sub-steps, hence on the peak of every law
    simulated at h (its force history is one of the u the program ranges over). The state x_u
    is a variable only at the samples k_1 < k_2 < …, linked by the exact map
    x_u(k_i) = Φ^Δ x_u(k_{i−1}) + Σ_j Φ^{Δ−1−j} Γ_u u_{k_{i−1}+j}: a sparse LP of about
    |S|·(n + 2) rows, solved by HiGHS's interior point.

    **Three refinements, each sound.**

    * *Held force first.* The force starts held over each interval between samples (one
      variable per interval, a restriction: its optimum is ≥ OPT(S), and its force is
      admissible). The certificate below is evaluated with the force free at every sub-step;
      it loses exactly u_max·(Σ|g_m| − |Σg_m|) on each interval where g = Lᵀw changes sign.
      Those intervals are freed (a variable per sub-step) and the LP re-solved, until the
      certified value and the achieved value agree within :data:`LP_GAP_TOL` of the free peak.
      The LP thus stays small: only the intervals where the optimal force switches are fine.
    * *Samples.* S starts as every ``s``-th sub-step. Then up to ``refine`` rounds of
      constraint generation add, for each stretch of sub-steps where the current force's drift
      exceeds the LP value, its worst sub-step, while the all-sample optimum is not yet
      bracketed within ``refine_tol`` × free peak. Samples are only ever added, so the bound
      only rises, and it never exceeds the all-sample optimum.
    * *The certificate.* The number reported is not the solver's objective. For any weights w
      with ‖w‖₁ ≤ 1 and any admissible u, max_i |d(k_i)| ≥ wᵀd_free − u_max‖Lᵀw‖₁ (weak
      duality; L maps u to the sampled drifts). The LP's multipliers give w, and the expression
      is evaluated in numpy by the adjoint recursion with the force free at every sub-step, so
      no solver tolerance can lift it above the optimum (floating-point rounding of a few ulps
      of the drift remains). The best force found, replayed through :func:`simulate`, gives
      ``achieved`` ≥ OPT(S); the result is "optimal" when the two agree within
      :data:`LP_GAP_TOL` × free peak, and "inconclusive" (bound NaN) otherwise.

    With ``refine=0`` the result is OPT of every ``s``-th sub-step; with s₂ a multiple of s₁
    the s₁ set contains the s₂ set, so the s₁ bound is at least the s₂ bound. ``peak_all`` is
    the best force's peak over every sub-step, so the all-sample optimum lies in
    [bound, peak_all].

    Parameters
    ----------
    system : AffineSystem
    motion : GroundMotion
        Ground acceleration (m/s²).
    u_max : float
        Force limit (N).
    theta : scalar or array_like (K,), optional
        Actual parameters; default nominal.
    h : float
        Sub-step (s) of the force hold; must divide the record's dt. Default 1 ms.
    story : int
        Story whose peak drift is minimised (0 = first story).
    s : int
        Initial spacing of the constrained samples (sub-steps), ≥ 1.
    refine : int
        Largest number of constraint-generation rounds (0: none).
    refine_tol : float
        Stop adding samples once peak_all − bound ≤ refine_tol × free peak.
    t_end : float, optional
        End of the run (s); default the record's length (past it the ground is at rest).
    max_solves : int
        Largest number of LP solves in all.
    time_limit : float
        HiGHS time limit per solve (s); hitting it on the first solve gives "inconclusive".

    Returns
    -------
    DriftBound

    Raises
    ------
    ValueError
        For a non-positive ``u_max``, ``h``, ``refine_tol`` or ``time_limit``, an ``h`` that does
        not divide the record's dt, a ``story`` out of range, ``s`` < 1, ``refine`` < 0,
        ``max_solves`` < 1, or a run too short for one sample.

    References
    ----------
    The plant (28)-(29) and the force limit (10); Tables 3-4 give the peaks the bound is
    compared with.
    """
    t0 = time.perf_counter()
    u_max, story, h = _check_common(system, motion, u_max, story, h)
    if isinstance(s, (bool, np.bool_)) or not isinstance(s, (int, np.integer)) or s < 1:
        raise ValueError(f"s must be a positive integer number of sub-steps, got {s!r}")
    if isinstance(refine, (bool, np.bool_)) or not isinstance(refine, (int, np.integer)) or refine < 0:
        raise ValueError(f"refine must be a non-negative integer, got {refine!r}")
    if not np.isfinite(time_limit) or time_limit <= 0:
        raise ValueError(f"time_limit must be a positive time in seconds, got {time_limit}")
    if not np.isfinite(refine_tol) or refine_tol <= 0:
        raise ValueError(f"refine_tol must be a positive fraction of the free peak, got {refine_tol}")
    if isinstance(max_solves, (bool, np.bool_)) or not isinstance(max_solves, (int, np.integer)) or max_solves < 1:
        raise ValueError(f"max_solves must be a positive integer, got {max_solves!r}")
    free = simulate(system, None, motion, theta=theta, h=h, t_end=t_end)
    N = free.t.size
    if N - 1 < s:
        raise ValueError(f"the run has {N - 1} sub-steps, fewer than s={s}: no sample to constrain")
    th = system.theta(theta)
    Phi, Gu, _, _ = discretize(system.A(th), system.B, system.E, h)
    c = system.drift_matrix()[story]
    d_free = free.drift[:, story]
    free_peak = float(np.max(np.abs(d_free)))
    xs = np.maximum(np.max(np.abs(free.x), axis=0), 1e-12)     # per-state scale of the LP variables
    ds = max(free_peak, 1e-12)

    samples = np.arange(s, N, s)
    fine = np.zeros(samples.size, dtype=bool)       # start with the force held over each interval
    solved = samples                                 # the sample set of the last successful solve
    history = []
    message = ""
    bound = -np.inf                                  # best certified lower bound so far
    best = None                                      # the best force found so far (an achieved value)
    tol = LP_GAP_TOL * ds
    for _ in range(max_solves):
        f = d_free[samples]
        cost, A_ub, b_ub, A_eq, b_eq, bounds, uoff = _build_lp(Phi, Gu, c, f, samples, fine, u_max, xs, ds)
        res = _solve(cost, A_ub, b_ub, A_eq, b_eq, bounds, time_limit)
        if res.status != 0 or res.x is None or res.ineqlin is None:
            message = (f"{res.message}" if best is None else
                       f"{message} | a later solve on {samples.size} samples failed ({res.message}): "
                       f"the result is that of the last solved sample set")
            break
        message = str(res.message)
        solved = samples
        M = samples.size
        mu = -np.asarray(res.ineqlin.marginals)     # ≥ 0: multipliers of the two inequality blocks
        b_i, loss = _dual_bound(Phi, Gu, c, f, samples, u_max, mu[:M] - mu[M:])
        bound = max(bound, b_i)                      # every round's value bounds the same all-sample optimum
        u = _force(res.x, samples, fine, uoff, N, u_max)
        drift = d_free + _forced_drift(Phi, Gu, c, u)  # superposition; replayed through simulate at the end
        achieved = float(np.max(np.abs(drift[samples])))
        if best is None or achieved < best["achieved"]:
            best = dict(achieved=achieved, u=u, drift=drift)
        history.append((int(M), int(fine.sum()), float(bound), float(best["achieved"])))
        # (a) the held force costs too much somewhere: free it where Lᵀw changes sign
        newly = ~fine & (loss > tol / M) if best["achieved"] - bound > tol else np.zeros(M, dtype=bool)
        # (b) constraint generation: a new sample at the worst point of each stretch where this force's drift
        #     exceeds the LP value, while the all-sample optimum is not yet bracketed within refine_tol
        new = np.empty(0, dtype=samples.dtype)
        if len({hh[0] for hh in history}) - 1 < refine and \
                np.max(np.abs(best["drift"])) - bound > refine_tol * free_peak:
            excess = np.abs(drift) > achieved + tol
            excess[samples] = False
            excess[0] = False
            if excess.any():
                idx = np.flatnonzero(excess)
                new = np.array([seg[np.argmax(np.abs(drift[seg]))]
                                for seg in np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1)], dtype=samples.dtype)
        if not newly.any() and new.size == 0:
            break
        fine = fine | newly
        if new.size:
            # each new sample splits an interval [k_{i−1}, k_i), and both halves keep its hold; a sample past the
            # last one (where the force is still zero) starts a held interval
            owner = np.searchsorted(samples, new)
            fine = np.concatenate([fine, fine[np.minimum(owner, M - 1)] & (owner < M)])
            samples = np.concatenate([samples, new])
            order = np.argsort(samples, kind="stable")
            samples, fine = samples[order], fine[order]
            best["achieved"] = float(np.max(np.abs(best["drift"][samples])))

    rounds = max(len({hh[0] for hh in history}) - 1, 0)
    seconds = time.perf_counter() - t0
    if best is None:
        return DriftBound("inconclusive", float("nan"), float("nan"), float("nan"), free_peak, free.t,
                          np.zeros(N), d_free.copy(), solved, int(s), rounds, story, h, u_max, tuple(history),
                          message, seconds)
    # the check: replay the force through simulate itself (the arithmetic every law runs on)
    t, drift, _ = _replay(system, motion, best["u"], u_max, theta, h, t_end, story)
    achieved = float(np.max(np.abs(drift[solved])))
    ok = bool(np.isfinite(bound) and bound >= 0 and achieved - bound <= tol)
    if not ok:
        message += (f" | certified {bound:.9g} m and achieved {achieved:.9g} m differ by more than "
                    f"LP_GAP_TOL = {LP_GAP_TOL:g} of the free peak")
    seconds = time.perf_counter() - t0
    return DriftBound("optimal" if ok else "inconclusive", float(bound) if ok else float("nan"), achieved,
                      float(np.max(np.abs(drift))), free_peak, t, best["u"], drift, solved, int(s), rounds, story,
                      h, u_max, tuple(history), message, seconds)


# --------------------------------------------------------------------------------------------
# the upper limit of the saturated class: the best u = −u_max·sat(g·x) found by search
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class SaturatedSearch:
    """The best saturated state feedback u = −u_max·sat(g·x) found for the peak drift of one story.

    Attributes
    ----------
    gain : ndarray, shape (n,)
        The row g (1/unit of state: 1/m for displacements, s/m for velocities).
    peak : float
        Peak drift of the story (m) under that law, simulated at the reporting step ``h``.
    free_peak : float
        Peak drift without control (m) at ``h``.
    law : FeedbackLaw
        The law itself (``law="sat"``, ``u_max``).
    evaluations : int
        Simulations run (search and final re-evaluation).
    start_peaks : dict
        {name: peak drift (m) at ``h``} for each starting gain and for "no control" (g = 0).
    h, h_search : float
        Reporting and search sub-steps (s).
    story : int
    seconds : float
        Wall time (s).
    """

    gain: np.ndarray
    peak: float
    free_peak: float
    law: FeedbackLaw = field(repr=False)
    evaluations: int = 0
    start_peaks: dict = field(default_factory=dict, repr=False)
    h: float = 1e-3
    h_search: float = 5e-3
    story: int = 0
    seconds: float = 0.0

    @property
    def ratio(self) -> float:
        """peak / free peak: the drift ratio to no control of the best law found."""
        return self.peak / self.free_peak

    def __repr__(self):
        return (f"SaturatedSearch(story {self.story + 1} drift {self.peak * 100:.4f} cm = {self.ratio:.4f} × no "
                f"control; |g| = {np.linalg.norm(self.gain):.4g}; {self.evaluations} simulations "
                f"(search at h={self.h_search:g} s, reported at h={self.h:g} s), {self.seconds:.1f} s)")


@njit(cache=True)
def _peak_kernel(Phi, Gu, G0, G1, ag, gain, u_max, c):  # pragma: no cover - compiled
    """max_k |c·x_k| under u = −u_max·sat(gain·x) from rest: the simulator's recursion, keeping only the peak."""
    n = Phi.shape[0]
    x = np.zeros(n)
    xn = np.zeros(n)
    peak = 0.0
    for k in range(ag.size - 1):
        s = 0.0
        for i in range(n):
            s += gain[i] * x[i]
        if s > 1.0:
            s = 1.0
        elif s < -1.0:
            s = -1.0
        u = -u_max * s
        a0 = ag[k]
        a1 = ag[k + 1]
        d = 0.0
        for i in range(n):
            v = Gu[i] * u + G0[i] * a0 + G1[i] * a1
            for j in range(n):
                v += Phi[i, j] * x[j]
            xn[i] = v
            d += c[i] * v
        for i in range(n):
            x[i] = xn[i]
        if abs(d) > peak:
            peak = abs(d)
    return peak


class _PeakEvaluator:
    """Peak drift of one story under u = −u_max·sat(g·x), for many g on one plant, record and step.

    The search's cheap evaluation: the discretisation and the ground samples are prepared once
    (ground linear between record samples, zero after the record, as in
    :func:`~robsat_lib.simulate.simulate`), and the compiled loop keeps only the running peak.
    Every number this module *reports* comes from :func:`simulate` itself.
    """

    def __init__(self, system, motion, theta, h, u_max, story):
        th = system.theta(theta)
        self.Phi, self.Gu, self.G0, self.G1 = discretize(system.A(th), system.B, system.E, h)
        t = np.arange(int(round(motion.duration / h)) + 1) * h
        self.ag = np.ascontiguousarray(np.interp(t, motion.t, motion.ag, right=0.0))
        self.c = np.ascontiguousarray(system.drift_matrix()[story], dtype=float)
        self.u_max = float(u_max)
        self.calls = 0

    def __call__(self, gain) -> float:
        self.calls += 1
        g = np.ascontiguousarray(gain, dtype=float)
        return float(_peak_kernel(self.Phi, self.Gu, self.G0, self.G1, self.ag, g, self.u_max, self.c))


def _starts(starts, n):
    """{name: gain (n,)} from a dict, or a sequence of gains / laws."""
    items = starts.items() if isinstance(starts, dict) else (
        (getattr(g, "name", None) or f"start {i}", g) for i, g in enumerate(starts))
    out = {}
    for name, g in items:
        g = np.asarray(getattr(g, "gain", g), dtype=float).reshape(-1)
        if g.shape != (n,) or not np.all(np.isfinite(g)):
            raise ValueError(f"starts: {name!r} must be a finite gain of length {n}, got {g}")
        key, k = str(name), 1
        while key in out:
            k += 1
            key = f"{name} ({k})"
        out[key] = g
    return out


def _search_step(motion, h):
    """The default search sub-step: the largest step ≤ 5 ms that divides the record's dt (never below h)."""
    k = int(np.ceil(motion.dt / 5e-3 - 1e-9))
    return max(motion.dt / max(k, 1), h)


def best_saturated_feedback(system: AffineSystem, motion: GroundMotion, u_max: float = U_MAX, theta=None,
                            story: int = 0, starts=(), n_random: int = 500, n_local: int = 12, maxfev: int = 400,
                            restarts: int = 2, hops: int = 30, chains: int = 1, seed: int = 0, h: float = 1e-3,
                            h_search: float | None = None, n_final: int = 4, progress: bool = True) -> SaturatedSearch:
    """The best law u = −u_max·sat(g·x) found for the peak drift of ``story``, over all n components of g.

    The search runs in the scaled gain z_i = g_i·x̂_i, with x̂_i the peak |x_i| without control:
    z_i = 1 alone saturates the force when x_i reaches its free peak, whatever the unit of x_i,
    so every component is O(1)-sensitive. The steps:

    1. a pool: g = 0 (no control, itself a valid law), the ``starts`` and ``n_random`` random z
       (uniform direction, magnitude log-uniform on [0.3, 300]);
    2. Nelder–Mead from the ``n_local`` best points of the pool (the starts ranked first), each
       run restarted up to ``restarts`` times from a fresh simplex while it still improves (the
       peak is not smooth in g, and a simplex collapses on a ridge);
    3. ``hops`` rounds of basin hopping around the ``chains`` best results: perturb each
       component by about half its size, descend, keep the result if it is lower;
    4. the starts, g = 0 and the ``n_final`` best results are simulated by
       :func:`~robsat_lib.simulate.simulate` at the reporting step ``h``; the best one there is
       returned.

    Steps 1-3 evaluate the peak on a coarser step ``h_search`` with a compiled loop that keeps
    only the running peak (the same recursion as the simulator). Step 4 makes the result, by
    construction, never worse at ``h`` than any start nor than no control. It is a law that
    exists, so it bounds the best saturated feedback from above; nothing says it is the best one
    (the landscape has many local minima; another seed may find a lower one).

    Parameters
    ----------
    system : AffineSystem
    motion : GroundMotion
        Ground acceleration (m/s²).
    u_max : float
        Force limit (N).
    theta : scalar or array_like (K,), optional
        Actual parameters; default nominal.
    story : int
        Story whose peak drift is minimised (0 = first).
    starts : dict or sequence
        Starting gains, shape (n,), or laws (their ``gain`` is used; a sign law's gain is taken
        as a sat law's, i.e. with the boundary layer |g·x| ≤ 1). A dict names them.
    n_random, n_local, maxfev, restarts, hops, chains : int
        Random points; local searches; evaluations per Nelder–Mead run; fresh-simplex restarts;
        basin-hopping rounds; incumbents they cycle through.
    seed : int
        Seed of the random points and hops: a given seed gives the same search.
    h : float
        Reporting sub-step (s). Default 1 ms.
    h_search : float, optional
        Search sub-step (s); default the largest step ≤ 5 ms that divides the record's dt.
    n_final : int
        Search results re-evaluated at ``h``.
    progress : bool
        Show a progress bar (tqdm.auto).

    Returns
    -------
    SaturatedSearch

    Raises
    ------
    ValueError
        For a non-positive ``u_max``, ``h`` or ``h_search``, steps that do not divide the record's
        dt, a ``story`` out of range, a negative count, or a malformed start.

    References
    ----------
    The law (16), u = −sat_{u_max}(δ BᵀP0 x), is of this form with g = δ BᵀP0/u_max; so are the
    saturated LQR, MBBC and SSMC of Table 3.
    """
    from tqdm.auto import tqdm
    t0 = time.perf_counter()
    u_max, story, h = _check_common(system, motion, u_max, story, h)
    hs = _search_step(motion, h) if h_search is None else float(h_search)
    if not np.isfinite(hs) or hs <= 0:
        raise ValueError(f"h_search must be a positive time step in seconds, got {h_search}")
    ratio = motion.dt / hs
    if abs(ratio - round(ratio)) > 1e-9 * max(ratio, 1):
        raise ValueError(f"h_search must divide the record's dt={motion.dt:g} s evenly, got h_search={hs:g} s")
    for name, v in (("n_random", n_random), ("n_local", n_local), ("restarts", restarts), ("n_final", n_final),
                    ("maxfev", maxfev), ("hops", hops), ("chains", chains)):
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)) or v < 0:
            raise ValueError(f"{name} must be a non-negative integer, got {v!r}")
    n = system.n
    named = _starts(starts, n)

    free = simulate(system, None, motion, theta=theta, h=h)
    free_peak = float(free.peak_drift[story])
    xhat = np.maximum(np.max(np.abs(free.x), axis=0), 1e-12)
    search = _PeakEvaluator(system, motion, theta, hs, u_max, story)
    reported = [0]

    def peak(g):
        """At the reporting step, through simulate itself."""
        reported[0] += 1
        return float(simulate(system, FeedbackLaw(g, u_max), motion, theta=theta, h=h).peak_drift[story])

    def cost(z):
        return search(np.asarray(z) / xhat)

    rng = np.random.default_rng(seed)
    pool = [("no control", np.zeros(n))] + [(k, g * xhat) for k, g in named.items()]
    dirs = rng.standard_normal((n_random, n))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    mags = 10 ** rng.uniform(np.log10(0.3), np.log10(300.0), n_random)
    pool += [(f"random {i}", d * m) for i, (d, m) in enumerate(zip(dirs, mags))]
    bar = tqdm(total=len(pool) + n_local + hops, desc="saturated feedback search", disable=not progress)
    values = []
    for _, z in pool:
        values.append(cost(z))
        bar.update()
    # local searches: the starts first (best first), then the best random points
    # (pool[0] is g = 0: it stays a candidate, but a simplex around no control has nowhere to go)
    n_given = 1 + len(named)
    order = sorted(range(1, n_given), key=lambda i: values[i]) + \
        sorted(range(n_given, len(pool)), key=lambda i: values[i])
    def descend(z, v):
        """Nelder–Mead from z (value v), restarted from a fresh simplex while it still improves."""
        for _ in range(restarts + 1):
            # a fresh simplex: a quarter of each component, at least 5 % of the largest (or of 1)
            step = 0.25 * np.maximum(np.abs(z), 0.05 * max(np.max(np.abs(z)), 1.0))
            res = minimize(cost, z, method="Nelder-Mead",
                           options={"initial_simplex": np.vstack([z, z + np.diag(step)]), "maxfev": maxfev,
                                    "xatol": 1e-4, "fatol": 1e-6 * free_peak})
            improved = res.fun < v * (1 - 1e-6)
            if res.fun < v:
                z, v = res.x, float(res.fun)
            if not improved:
                break
        return v, z

    local = []
    for i in order[:n_local]:
        local.append(descend(pool[i][1], values[i]))
        bar.update()
    # basin hopping: ``chains`` incumbents (the best local results), each perturbed in turn by ~half of each
    # component, descended, and replaced when the descent ends lower
    local.sort(key=lambda p: p[0])
    i0 = int(np.argmin(values))
    chain = [list(p) for p in local[:max(chains, 1)]] or [[values[i0], pool[i0][1]]]
    for j in range(hops):
        cur = chain[j % len(chain)]
        zc = cur[1]
        z = zc + rng.standard_normal(n) * (0.5 * np.abs(zc) + 0.1 * max(np.max(np.abs(zc)), 1.0))
        v, z = descend(z, cost(z))
        local.append((v, z))
        if v < cur[0]:
            cur[0], cur[1] = v, z
        bar.update()
    bar.close()
    # final: every start, no control and the best local results, at the reporting step
    local.sort(key=lambda p: p[0])
    finals = [(k, np.zeros(n) if k == "no control" else named[k]) for k in ["no control", *named]]
    finals += [(f"search {j}", z / xhat) for j, (_, z) in enumerate(local[:n_final])]
    start_peaks = {}
    best_name, best_g, best_v = None, None, np.inf
    for k, g in finals:
        v = free_peak if k == "no control" else peak(g)
        if not k.startswith("search "):
            start_peaks[k] = v
        if v < best_v:
            best_name, best_g, best_v = k, g, v
    law = FeedbackLaw(best_g, u_max, "sat", name=f"best saturated feedback (story {story + 1})")
    return SaturatedSearch(np.asarray(law.gain), float(best_v), free_peak, law, search.calls + reported[0], start_peaks, h, hs, story,
                           time.perf_counter() - t0)
