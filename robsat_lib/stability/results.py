"""Result types of the stability pipeline: the three-valued :class:`Status`, the numpy check's
:class:`CheckResult` and the :class:`Certificate` every solve returns.

No equations here: these hold the verdicts of (13)-(15), (19), (25)-(27) and their margins.
See docs/design.md for the pipeline and the numerics.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

import numpy as np

__all__ = ["Status", "CheckResult", "Certificate"]


class Status(str, Enum):
    """A verdict: ``certified`` (the numpy check proved every LMI), ``infeasible`` (a proof that
    no solution exists) or ``inconclusive`` (anything else). A ``str`` enum, so
    ``cert.status == "certified"`` holds and the member prints, formats and hashes as its value."""

    CERTIFIED = "certified"
    INFEASIBLE = "infeasible"
    INCONCLUSIVE = "inconclusive"

    def __str__(self):
        return self.value

    def __repr__(self):          # in sets, dicts and tables a verdict reads as the word it is
        return repr(self.value)

    def __format__(self, spec):
        return format(self.value, spec)

    def __hash__(self):
        return hash(self.value)


@dataclass(frozen=True, eq=False)
class CheckResult:
    """Outcome of the independent numpy check of a set of LMI matrices.

    Attributes
    ----------
    margin : float
        min(lyapunov_margin, positivity_margin): positive means every LMI holds.
    lyapunov_margin : float
        −(upper bound of λ_max of A(θ)ᵀP(θ)+P(θ)A(θ)+M_a over the whole box) divided by the
        size of its terms (scaled coordinates), including the allowance for violated
        multi-convexity / N_i ⪰ 0.
    positivity_margin : float
        min over vertices of λ_min(P(ω)) / λ_max(P(ω)) (scaled coordinates).
    convexity_violation : float
        Largest violation of (15)/(26)/(27) (scaled units; 0 when they hold exactly).
    """

    margin: float
    lyapunov_margin: float
    positivity_margin: float
    convexity_violation: float

    def __repr__(self):
        return (f"CheckResult(margin={self.margin:.3e}: lyapunov {self.lyapunov_margin:.3e}, "
                f"positivity {self.positivity_margin:.3e}, convexity violation {self.convexity_violation:.1e})")


@dataclass(frozen=True, eq=False)
class Certificate:
    """A three-valued robust-stability verdict with the matrices that prove it.

    Build it with keyword arguments.

    Attributes
    ----------
    status : Status
        "certified", "infeasible" or "inconclusive" (compares equal to these strings).
    P : ndarray, shape (K+1, n, n) for AQS (P0 … PK), (n, n) for quadratic stability
        Lyapunov matrices in physical coordinates (state in m, m/s), or None.
    N : ndarray, shape (K, n, n) or None
        Relaxation matrices N_i of (25)-(27) (physical coordinates).
    margin : float
        Smallest normalised eigenvalue margin over all LMIs (numpy check; NaN if unsolved).
    solver : str
    solve_time : float
        Wall-clock time of the solve(s) in s, solver's own time included.
    method : str
        "quadratic", "aqs", "aqs-relaxed", … and the normalisation.
    lower, upper : ndarray, shape (K,)
        The box.
    message : str
        Why the status is what it is.
    solver_time : float
        Wall-clock time inside the solver's solve call(s) (s), setup excluded; NaN if unavailable.
    check : CheckResult or None
        The numpy check of the returned point.
    objective : float
        The normalisation's objective in physical units (NaN if none).
    setup_time : float
        Wall-clock time spent preparing the solver (s): assembling and scaling the conic data and
        building a Clarabel solver or updating a reused one, over every step of the settings
        ladder tried; NaN if unavailable.
    """

    status: Status
    P: np.ndarray | None
    margin: float
    solver: str
    solve_time: float
    method: str = ""
    lower: np.ndarray = field(default=None, repr=False)
    upper: np.ndarray = field(default=None, repr=False)
    N: np.ndarray | None = field(default=None, repr=False)
    message: str = ""
    solver_time: float = float("nan")
    check: CheckResult | None = field(default=None, repr=False)
    objective: float = float("nan")
    setup_time: float = field(default=float("nan"), repr=False)

    def __post_init__(self):
        object.__setattr__(self, "status", Status(self.status))

    @property
    def certified(self) -> bool:
        return self.status == Status.CERTIFIED

    def __bool__(self):
        return self.certified

    def __repr__(self):
        box = ""
        if self.lower is not None:
            lo, up = np.unique(self.lower), np.unique(self.upper)
            box = (f" on [{lo[0]:g}, {up[0]:g}]^{len(self.lower)}" if lo.size == 1 and up.size == 1
                   else f" on box {list(self.lower)}..{list(self.upper)}")
        return (f"Certificate({self.status}: {self.method}{box}, margin={self.margin:.3g}, "
                f"{self.solver}, {self.solve_time:.3f} s)")
