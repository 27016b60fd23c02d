"""The Clarabel driver: :class:`LMIProblem` solves the conic data of :mod:`.conic` with a ladder of
Clarabel settings, sends every point to the numpy check and every infeasibility claim to the
Farkas check, and caches compiled problems per structure (:func:`get_problem`).

A re-solve of the same structure (a new box or M_a) reuses the Clarabel solver of its settings:
the constraint matrix keeps one sparsity pattern for every box (:class:`~.conic.SparsePattern`),
so ``DefaultSolver.update`` can replace the data and skip the setup (KKT symbolic analysis). An
updated solver must give what a new one would, bit for bit, whatever was solved before it; that
fixes the settings of the reusable path (see :data:`REUSE_SETTINGS`).

Implements the solves of (13)-(15), (19) and (25)-(27); the verdict is never the solver's word.
See docs/design.md for the pipeline and the numerics.
"""
from __future__ import annotations

import contextlib
import dataclasses
import threading
import time
from functools import lru_cache

import numpy as np

from ..building import AffineSystem
from .checker import MARGIN_TOL
from .conic import ConicForm, SparsePattern
from .farkas import check_farkas
from .results import Certificate, Status
from .spec import LMISpec

try:  # numba is a dependency (the simulator's kernel); without it the loop runs as plain Python
    from numba import njit
except ImportError:  # pragma: no cover
    def njit(*args, **kwargs):
        return (lambda f: f) if not (args and callable(args[0])) else args[0]

__all__ = ["ATTEMPTS", "REUSE_SETTINGS", "solver_settings", "run_clarabel", "equilibrate", "LMIProblem",
           "get_problem"]

# Clarabel settings tried in turn until the numpy check decides. Iterative refinement costs
# about a third of the time and rarely changes the point; faer (supernodal) is 2-3x faster
# than qdldl here, which is the second opinion after numerical trouble. Each step rescues
# boxes the others do not (on chapter 3's slice, N_i = λ_i I reaches 1.9e4 with all three
# and 1.0e3 without the middle one), so all three are kept.
ATTEMPTS = (
    {"direct_solve_method": "faer", "max_threads": 1, "iterative_refinement_enable": False},
    {"direct_solve_method": "faer", "max_threads": 1},
    {"direct_solve_method": "qdldl", "max_threads": 1},
)

# The reusable path (a structure whose PSD blocks Clarabel cannot split): these settings are forced,
# because ``DefaultSolver.update`` is only equivalent to a new solver under them.
# * presolve and chordal decomposition off: Clarabel refuses updates once either has changed the
#   problem (``is_data_update_allowed``). Both are no-ops on this path: presolve only drops rows
#   with infinite bounds (there are none), and a PSD block whose every entry is present has no
#   chordal split.
# * Clarabel's own equilibration off: an update re-applies the scaling computed from the *first*
#   data the solver saw, so a reused solver would depend on what it solved before (~1e-6 relative
#   in x on the paper's design). :func:`equilibrate` computes the same kind of Ruiz scaling from
#   each solve's own data instead, so the result depends on that data only.
REUSE_SETTINGS = {"presolve_enable": False, "chordal_decomposition_enable": False, "equilibrate_enable": False}

_EXTRA_SETTINGS: dict = {}


@contextlib.contextmanager
def solver_settings(**settings):
    """Extra Clarabel settings for every solve inside the ``with`` block (e.g. tighter tolerances).

    They apply on top of each step of the settings ladder, as keyword settings of
    :meth:`LMIProblem.solve` do, and are restored on exit. Used to check that a result does
    not depend on the solver's settings (tests/test_reproducible.py).
    """
    global _EXTRA_SETTINGS
    old = _EXTRA_SETTINGS
    _EXTRA_SETTINGS = {**old, **settings}
    try:
        yield
    finally:
        _EXTRA_SETTINGS = old


def _clarabel_cones(cones, n: int):
    import clarabel
    out = []
    for kind, dim in cones:
        if kind == "psd":
            out.append(clarabel.PSDTriangleConeT(n))
        elif kind == "nonneg":
            out.append(clarabel.NonnegativeConeT(dim))
        else:
            out.append(clarabel.SecondOrderConeT(dim))
    return out


def _clarabel_settings(settings: dict):
    import clarabel
    st = clarabel.DefaultSettings()
    st.verbose = False
    for k, v in settings.items():
        setattr(st, k, v)
    return st


def _fresh_solve(A, b, cones, q, n: int, settings: dict):
    """(solution, setup seconds, solve seconds) of a new Clarabel solver on the nonzeros of A
    (dense or sparse; explicit zeros dropped)."""
    import clarabel
    import scipy.sparse as sp
    t0 = time.perf_counter()
    M = sp.csc_matrix(A, copy=True)
    M.eliminate_zeros()
    solver = clarabel.DefaultSolver(_zero_objective(M.shape[1]), q, M, b, _clarabel_cones(cones, n),
                                    _clarabel_settings(settings))
    t1 = time.perf_counter()
    sol = solver.solve()
    return sol, t1 - t0, time.perf_counter() - t1


def run_clarabel(A, b, cones, q, n: int, settings: dict):
    """One Clarabel solve of min qᵀy s.t. b − A y ∈ cones (PSD blocks of size n); the solution object.

    A new solver on the nonzeros of the dense ``A``, with Clarabel's own equilibration, presolve
    and chordal decomposition unless ``settings`` say otherwise: the path of the structures that
    cannot reuse a solver.
    """
    return _fresh_solve(A, b, cones, q, n, settings)[0]


def equilibrate(values, pattern: SparsePattern, cones, iterations: int = 10, smallest: float = 1e-4,
                largest: float = 1e4):
    """Ruiz equilibration of a constraint matrix, as Clarabel does it, computed from its own values.

    ``iterations`` times: divide every column and every row by the square root of its largest
    |entry| (a largest |entry| below ``smallest`` is left alone, one above ``largest`` capped, as
    Clarabel limits them); then one scale per PSD or second-order cone block (the mean of its rows'
    scales), since only a uniform scaling keeps a cone a cone. The objective has no quadratic
    term, so, as in Clarabel, there is no cost scaling.

    Parameters
    ----------
    values : ndarray (nnz,)
        The entries of A in the CSC order of ``pattern``.
    pattern : SparsePattern
    cones : list of (kind, dimension)
        In row order.

    Returns
    -------
    d, e : ndarray (ny,), ndarray (nrows,)
        Column and row scales: the solver sees diag(e)·A·diag(d), diag(e)·b and diag(d)·q; its
        x, s and z map back as x = d·x̄, s = s̄/e, z = e·z̄.
    """
    nrows, ny = pattern.shape
    d, e = _ruiz(np.abs(np.asarray(values, dtype=float)), pattern.indices, pattern.indptr, nrows, ny,
                 int(iterations), float(smallest), float(largest))
    sizes = np.array([dim for _, dim in cones])
    means = np.add.reduceat(e, np.concatenate([[0], np.cumsum(sizes)[:-1]])) / sizes
    uniform = np.repeat([kind != "nonneg" for kind, _ in cones], sizes)
    return d, np.where(uniform, np.repeat(means, sizes), e)


@njit(cache=True)
def _ruiz(v, rows, indptr, nrows, ny, iterations, smallest, largest):  # pragma: no cover - compiled
    d, e = np.ones(ny), np.ones(nrows)
    cn, rn = np.empty(ny), np.empty(nrows)
    for _ in range(iterations):
        rn[:] = 0.0
        for j in range(ny):                     # largest |entry| of every column and row (CSC order)
            c = 0.0
            for k in range(indptr[j], indptr[j + 1]):
                a = v[k]
                c = max(c, a)
                if a > rn[rows[k]]:
                    rn[rows[k]] = a
            cn[j] = c
        for arr in (cn, rn):                    # → the step's scale 1/√norm, within the limits
            for i in range(arr.size):
                x = arr[i]
                x = 1.0 if x < smallest else min(x, largest)
                arr[i] = 1.0 / np.sqrt(x)
        for j in range(ny):
            d[j] *= cn[j]
            for k in range(indptr[j], indptr[j + 1]):
                v[k] = v[k] * rn[rows[k]] * cn[j]
        for i in range(nrows):
            e[i] *= rn[i]
    return d, e


class _ReusableSolvers:
    """One Clarabel solver per settings key for one structure, updated in place for each new box.

    A solver busy in another thread is never waited for: that solve builds its own, which gives
    the same result (an update is equivalent to a new solver on this path).
    """

    def __init__(self):
        self._slots: dict = {}
        self._lock = threading.Lock()

    def solve(self, pattern: SparsePattern, values, b, q, cones, n: int, settings: dict, reuse: bool):
        """(solution, setup seconds, solve seconds, reused?) of one solve of the scaled data."""
        import clarabel
        key = tuple(sorted(settings.items()))
        t0 = time.perf_counter()
        with self._lock:
            slot = self._slots.get(key)
            if slot is not None and (not reuse or not slot[1].acquire(blocking=False)):
                slot = None
        if slot is not None:
            solver, busy = slot
            try:
                # lists: pyo3 reads them several times faster than numpy arrays
                solver.update(A=values.tolist(), b=b.tolist(), q=q.tolist())
            except Exception:        # a refused update: forget this solver, build a new one below
                with self._lock:
                    self._slots.pop(key, None)
                busy.release()
            else:
                try:
                    t1 = time.perf_counter()
                    sol = solver.solve()
                    return sol, t1 - t0, time.perf_counter() - t1, True
                except Exception:    # a crashed solver is not reused
                    with self._lock:
                        self._slots.pop(key, None)
                    raise
                finally:
                    busy.release()
        ny = pattern.shape[1]
        solver = clarabel.DefaultSolver(_zero_objective(ny), q, pattern.csc(values), b, _clarabel_cones(cones, n),
                                        _clarabel_settings(settings))
        t1 = time.perf_counter()
        sol = solver.solve()
        t2 = time.perf_counter()
        if reuse and solver.is_data_update_allowed():
            with self._lock:
                self._slots.setdefault(key, (solver, threading.Lock()))
        return sol, t1 - t0, t2 - t1, False

    def __len__(self):
        return len(self._slots)


def _zero_objective(n: int):
    import scipy.sparse as sp
    return sp.csc_matrix((n, n))        # P = 0: the LMIs have a linear objective


class LMIProblem(ConicForm):
    """The LMIs (13)-(15) / (19) / (25)-(27) assembled for Clarabel directly, structure built once.

    Everything that does not depend on the box is computed at construction
    (:class:`~robsat_lib.stability.conic.ConicForm`); a re-solve for new bounds or M_a only
    contracts it with the vertex coordinates (a few milliseconds of numpy) and calls the solver.
    Compared with a cvxpy problem with Parameters (DPP), this skips the per-solve
    canonicalisation and gives us the conic data, which the independent check of an
    infeasibility certificate needs.

    Parameters
    ----------
    system : AffineSystem
    quadratic : bool
        One P (quadratic stability) instead of P(θ) affine.
    relax : bool, "scalar" or array of K λ_i (see :func:`robsat_lib.stability.aqs`)
    normalization : {"min_trace", "plain", "radius", "min_norm"}
    radius : float
        Feasibility radius R for ``"radius"`` (physical units of P).
    with_Ma : bool
        Whether the LMIs carry M_a (19)/(25).
    positivity : {"one", "all"}
        Impose (13) at one vertex (enough, see the package docstring) or at all 2^K.
    """

    def check_farkas(self, A, b, cones, z, lower=None, upper=None):
        """:func:`~robsat_lib.stability.farkas.check_farkas` for this problem's data: (ok, message)."""
        return check_farkas(A, b, cones, z, self.system.n, lower, upper, quadratic=self.quadratic)

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._solvers = _ReusableSolvers()

    def __getstate__(self):          # Clarabel solvers do not pickle; a copy builds its own
        state = self.__dict__.copy()
        state["_solvers"] = None
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._solvers = _ReusableSolvers()

    @property
    def kept_solvers(self) -> int:
        """How many Clarabel solvers this problem keeps for updates (one per step of the ladder
        and set of extra settings used so far; 0 for a structure that is not :meth:`reusable`)."""
        return len(self._solvers)

    def reusable(self, settings: dict | None = None) -> bool:
        """Whether solves of this structure (with these extra Clarabel ``settings``) update one
        solver in place: every PSD block dense, and none of :data:`REUSE_SETTINGS` switched on."""
        settings = {**_EXTRA_SETTINGS, **(settings or {})}
        return self.psd_blocks_dense and not any(settings.get(k) for k in REUSE_SETTINGS)

    def solve(self, lower, upper, Ma=None, solver="CLARABEL", fallback=None, margin_tol=MARGIN_TOL,
              ma_margin=None, first_proof=False, converged_only=False, reuse=True, **settings) -> Certificate:
        """Solve for the box [lower, upper] (and M_a) and return a checked :class:`Certificate`.

        ``settings`` are Clarabel settings (e.g. ``max_iter``, ``tol_gap_rel``). ``solver`` must
        be "CLARABEL" and ``fallback`` is accepted for compatibility with
        ``CvxpyLMIProblem`` and ignored: trouble gives "inconclusive".
        ``ma_margin`` (default 1e-3) is ε of the strict (19)/(25), L + M̃_a ⪯ −ε‖M̃_a‖I: the
        slack demanded beyond M_a. A larger ε gives a larger P (so a smaller δ_max) but a
        numpy margin that floating point can still vouch for on very large boxes.
        A point that passes the check but comes from an unconverged solve is a proof, not
        necessarily the normalisation's optimum, so the other settings are tried first; with
        ``first_proof=True`` it is returned at once. With ``converged_only=True`` such points
        do not count at all: only a converged solve decides, so the verdict is a property of the
        normalisation's optimum (unique for ``"min_norm"``) rather than of where the solver
        happened to stop, whose margin can be twice the optimum's or less (searches use this).

        ``reuse`` (default True): on a :meth:`reusable` structure, update this problem's Clarabel
        solver for each step of the ladder instead of building a new one. The result is the same
        bit for bit (tests/test_stability.py); False builds a new solver every time (the
        benchmark's comparison). A structure that is not reusable (a PSD block Clarabel can split:
        ``relax="scalar"`` or fixed λ_i on the building) always builds a new solver, with Clarabel's
        own equilibration, presolve and chordal decomposition.
        """
        if str(solver).upper() != "CLARABEL":
            raise ValueError(f"solver must be 'CLARABEL' for the direct formulation, got {solver!r}")
        ctx, early = self.begin(lower, upper, Ma, ma_margin)
        if early is not None:
            return early
        t_setup = time.perf_counter()
        lo, up, cscale, n = ctx.lo, ctx.up, ctx.cscale, self.system.n
        values, b, cones = self.assemble_values(ctx.V, self.vertex_constants(ctx), cscale)
        pattern = self.pattern
        user = {**_EXTRA_SETTINGS, **settings}
        updatable = self.reusable(settings)
        dense = None

        def dense_A():                              # for the Farkas check only
            nonlocal dense
            if dense is None:
                dense = pattern.csc(values).toarray(order="C")
            return dense
        if updatable:
            # the solver sees diag(e)·A·diag(d): scaled from this box's own data (see REUSE_SETTINGS)
            if "equilibrate_enable" in user:         # explicitly False here: no scaling at all
                d, e = np.ones(self.ny), np.ones(b.size)
            else:
                d, e = equilibrate(values, pattern, cones)
            scaled = (values * e[pattern.indices] * d[pattern.cols], b * e, self.q * d)
        setup = time.perf_counter() - t_setup
        tries, solver_time, last, unconverged = [], 0.0, None, None

        def timed(cert):
            return dataclasses.replace(cert, setup_time=setup)
        for opts in ATTEMPTS:
            opts = {**opts, **user}
            label = opts["direct_solve_method"] + ("" if opts.get("iterative_refinement_enable", True) else "-noIR")
            try:
                if updatable:
                    sol, t_build, t_solve, _ = self._solvers.solve(pattern, *scaled, cones, n,
                                                                   {**opts, **REUSE_SETTINGS}, reuse)
                    x, z = np.array(sol.x) * d, np.array(sol.z) * e
                else:
                    sol, t_build, t_solve = _fresh_solve(pattern.csc(values), b, cones, self.q, n, opts)
                    x, z = np.array(sol.x), np.array(sol.z)
            except Exception as exc:  # a solver crash is solver trouble, never a verdict
                tries.append(f"{label}: {exc}")
                continue
            setup += t_build
            status = str(sol.status)
            tries.append(f"{label}: {status}")
            solver_time += t_solve
            if status in ("PrimalInfeasible", "AlmostPrimalInfeasible"):
                ok, msg = self.check_farkas(dense_A(), b, cones, z, lo, up)
                if ok:
                    return timed(Certificate(status=Status.INFEASIBLE, P=None, margin=float("nan"), solver="CLARABEL",
                                             solve_time=time.perf_counter() - ctx.t0, method=ctx.method, lower=lo,
                                             upper=up, message="the solver's infeasibility certificate passed "
                                             "the numpy check (" + msg + ")", solver_time=solver_time))
                last = f"the solver reports infeasibility but its certificate fails our check ({msg})"
                continue
            if not np.all(np.isfinite(x)):
                continue
            # whatever the status, the point is worth our own check: only the check certifies.
            # Not for "radius", whose scaling to R trusts the objective t = ‖x‖ of a converged solve.
            converged = status in ("Solved", "AlmostSolved")
            if not converged and self.normalization == "radius":
                last = f"Clarabel stopped with {status}"
                continue
            # q̄ᵀx̄ = qᵀx and b̄ᵀz̄ = bᵀz: Clarabel's objectives need no unscaling
            cert = self.finish(ctx, *self.matrices(x, cscale), "CLARABEL", solver_time,
                               float(sol.obj_val) * cscale, margin_tol,
                               objective_low=float(sol.obj_val_dual) * cscale if converged else None)
            if converged and cert.status in ("certified", "infeasible"):
                return timed(dataclasses.replace(cert, message=cert.message + " (Clarabel " + "; ".join(tries) + ")"))
            if cert.status == "certified" and unconverged is None and not converged_only:
                unconverged = cert      # a proof, but maybe not the normalisation's optimum: last resort
                if first_proof:
                    break
            last = cert.message
        if unconverged is not None:
            return timed(dataclasses.replace(unconverged, message=unconverged.message + " (Clarabel " + "; ".join(tries)
                                             + "; a feasible point, not necessarily the optimum of the normalisation)"))
        return timed(self.inconclusive(ctx, "CLARABEL", "Clarabel returned " + "; ".join(tries)
                                       + (f" ({last})" if last else ""), solver_time=solver_time))


@lru_cache(maxsize=32)
def _problem(spec: LMISpec) -> LMIProblem:
    relax = {"none": False, "full": True, "scalar": "scalar"}.get(spec.relax_mode, spec.lam)
    return LMIProblem(spec.system, quadratic=spec.quadratic, relax=relax, normalization=spec.normalization,
                      radius=spec.radius, with_Ma=spec.with_Ma, positivity=spec.positivity)


def get_problem(system, quadratic=False, relax=True, normalization="min_trace", radius=1e9, with_Ma=False,
                positivity="one") -> LMIProblem:
    """The compiled :class:`LMIProblem` for this structure (cached: built once, re-solved after).

    A ``relax`` array whose length is not K is read as its first value for every θ_i.
    """
    if not isinstance(system, AffineSystem):
        raise TypeError(f"system must be an AffineSystem, got {type(system).__name__}")
    if not (relax is True or relax is False or isinstance(relax, str)):
        r = tuple(np.atleast_1d(np.asarray(relax, dtype=float)).tolist())
        relax = r if len(r) == system.K else tuple(np.full(system.K, r[0]).tolist())
    spec = LMISpec.build(system, quadratic, relax, normalization, float(radius), with_Ma, positivity)
    return _problem(spec)
