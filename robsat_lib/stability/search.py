"""The box search of Table 1: :func:`largest_box`, the largest certified upper bound θ̄ with θ̲
fixed (a geometric grid, then bisection), and its result :class:`BoxSearch`.

Each step is a verdict of :func:`~robsat_lib.stability.aqs` or
:func:`~robsat_lib.stability.quadratic_stability` at the search margin :data:`SEARCH_MARGIN`.
See docs/design.md for the pipeline and the numerics.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..building import AffineSystem
from .checker import MARGIN_TOL, SEARCH_MARGIN, check_Ma
from .results import Certificate
from .verdicts import aqs, quadratic_stability

__all__ = ["BoxSearch", "largest_box"]


@dataclass(frozen=True, eq=False)
class BoxSearch:
    """Result of :func:`largest_box`.

    Attributes
    ----------
    upper : float
        Largest upper bound θ̄ certified (NaN if none was) with margin above ``margin_tol``.
        Its digits are not reproducible across machines: print ``reported``.
    lower : float
        The fixed lower bound θ̲.
    certificate : Certificate
        The certificate of the box [lower, upper].
    steps : tuple of (float, str)
        Every bound tried and its verdict, in order.
    method : str
    elapsed : float
        Wall-clock time of the search (s).
    margin_tol : float
        The margin every certificate of the search had to exceed.
    """

    upper: float
    lower: float
    certificate: Certificate | None
    steps: tuple
    method: str = ""
    elapsed: float = 0.0
    margin_tol: float = MARGIN_TOL

    @property
    def reported(self) -> float:
        """``upper`` rounded down to a power of ten: the part that holds on every machine
        (:func:`robsat_lib.reporting.floor_decade` says why not one significant digit)."""
        from ..reporting import floor_decade
        return floor_decade(self.upper)

    def __repr__(self):
        return (f"BoxSearch({self.method}: θ ∈ [{self.lower:g}, {self.upper:.4g}] (reported {self.reported:g}), "
                f"margin > {self.margin_tol:g}, {len(self.steps)} solves, {self.elapsed:.1f} s)")


def largest_box(system: AffineSystem, lower=-0.99, method="aqs", relax=True, Ma=None,
                normalization="min_trace", radius=1e9, upper_bracket=(0.01, 1000.0), rtol=1e-2,
                max_steps=40, progress=True, desc=None, grid_points=7, margin_tol=SEARCH_MARGIN,
                **kw) -> BoxSearch:
    """The largest certified upper bound θ̄ (same for every θ_i) with θ̲ fixed, by bisection.

    Parameters
    ----------
    system : AffineSystem
    lower : float
        θ̲ for every parameter (Table 1: −0.99).
    method : {"aqs", "quadratic"}
    relax, Ma, normalization, radius
        As in :func:`aqs` (M_a = μ_a I gives Table 1's rows).
    upper_bracket : (float, float)
        θ̄ is searched in this interval: first on ``grid_points`` values spaced geometrically
        in θ̄ − θ̲, from the top down, then by geometric bisection between the largest
        certified grid value and the one above it (numerical trouble can make a box fail
        while a larger one passes, so the grid comes first).
    rtol : float
        Stop when the bracket's relative width is below ``rtol``.
    margin_tol : float
        The numpy check margin a box needs to count as certified in the search: by default
        :data:`SEARCH_MARGIN` (1e-9), at which a 1e-10 change of the data cannot undo a
        certificate; :data:`MARGIN_TOL` (1e-12, the floor of a proof) searches as far as the
        check can vouch for, to a bound whose digits depend on the machine.
    progress : bool
        Show a tqdm.auto progress bar.
    **kw
        Passed to :func:`aqs` / :func:`quadratic_stability` (``ma_margin``,
        Clarabel settings). ``converged_only`` defaults to True here: the verdict at each box
        comes from the normalisation's optimum, not from an unconverged point whose margin
        depends on where the solver stopped, so that the search is reproducible.

    Returns
    -------
    BoxSearch
        ``upper`` is the largest bound whose verdict was "certified"; inconclusive and
        infeasible steps both count as "not certified".

    References
    ----------
    Table 1 of Lim, Park & Moon.
    """
    from tqdm.auto import tqdm

    lo_b, hi_b = map(float, upper_bracket)
    if not (np.isfinite(lower) and lo_b > lower and hi_b > lo_b):
        raise ValueError(f"upper_bracket={upper_bracket} must satisfy lower={lower} < lo < hi")
    if method not in ("aqs", "quadratic"):
        raise ValueError(f"method must be 'aqs' or 'quadratic', got {method!r}")
    M = check_Ma(Ma, system.n)

    kw.setdefault("converged_only", True)     # verdicts of the optimum, not of where a solver stopped
    if not (np.isfinite(margin_tol) and margin_tol > 0):
        raise ValueError(f"margin_tol must be a positive number, got {margin_tol!r}")
    kw["margin_tol"] = float(margin_tol)

    def verdict(ub):
        if method == "quadratic":
            return quadratic_stability(system, lower, ub, normalization=normalization, radius=radius, **kw)
        return aqs(system, lower, ub, relax=relax, Ma=M if np.any(M) else None, normalization=normalization,
                   radius=radius, **kw)

    t0 = time.perf_counter()
    steps = []
    best, best_cert = float("nan"), None
    # A coarse geometric grid first, from the top down: a numerically hard box can fail while
    # a larger one passes, so a plain bisection from the bracket's ends is not reliable.
    span = lambda u: u - lower
    grid = lower + span(lo_b) * (span(hi_b) / span(lo_b)) ** np.linspace(1, 0, int(grid_points))
    n_est = len(grid) + int(np.ceil(np.log2(max(np.log(grid[0] - lower) - np.log(grid[1] - lower), 1e-12)
                                             / np.log1p(rtol)))) + 1
    bar = tqdm(total=n_est, desc=desc or f"largest box ({method})", disable=not progress, leave=False)
    try:
        above = None
        for k, ub in enumerate(grid):
            c = verdict(float(ub)); steps.append((float(ub), c.status)); bar.update()
            if c.certified:
                best, best_cert = float(ub), c
                above = grid[k - 1] if k else None
                break
        if best_cert is None or above is None:
            bar.close()
            return BoxSearch(upper=best, lower=float(lower), certificate=best_cert, steps=tuple(steps),
                             method=best_cert.method if best_cert else method, elapsed=time.perf_counter() - t0,
                             margin_tol=float(margin_tol))
        a, b = best, float(above)
        for _ in range(max_steps):
            if (b - lower) / (a - lower) - 1 < rtol:
                break
            mid = lower + np.sqrt((a - lower) * (b - lower))
            c = verdict(mid); steps.append((float(mid), c.status)); bar.update()
            if c.certified:
                a, best, best_cert = mid, float(mid), c
            else:
                b = mid
    finally:
        bar.close()
    return BoxSearch(upper=best, lower=float(lower), certificate=best_cert, steps=tuple(steps),
                     method=best_cert.method, elapsed=time.perf_counter() - t0, margin_tol=float(margin_tol))
