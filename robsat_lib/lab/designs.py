"""The lab's designs: Theorem 1 reduced to what the lab shows, and the disk-cached defaults.

:class:`Design` holds one outcome of Theorem 1 for a (θ_e, M_a, normalisation, LMIs);
:func:`theorem1_design` computes it and never raises on solver trouble; the paper's building,
its design and its LQR are cached on disk (``robsat_lib.cache.cached``). Also the
choices the lab offers (M_a shapes, normalisations, LMIs, records) and their labels.

See docs/design.md for the pipeline and the numerics.

References: eqs. (3), (16), (19), (20), (25)-(27) of Lim, Park & Moon.
"""
from __future__ import annotations

import functools
import time
from dataclasses import dataclass, field

import numpy as np

from .. import synthesis as _synthesis
from ..building import AffineSystem, paper_building
from ..controllers import LQR, FeedbackLaw
from ..cache import cached
from ..ground import el_centro
from ..paper import MA_DIAG, U_MAX

__all__ = ["Design", "theorem1_design", "delta_max_exact", "ma_shape", "PAPER_MA", "MA_SHAPES",
           "NORMALIZATION_LABELS", "LMI_LABELS", "RECORD_LABELS", "STATUS_COLORS"]

PAPER_MA = MA_DIAG          # Section 5's M_a (robsat_lib.paper)
#: shape D of M_a = μ_a·D for the paper's building; the paper's preset is μ_a = 5e5 with "paper"
MA_SHAPES = {"identity": (1.0,) * 6, "paper": tuple(v / 5e5 for v in PAPER_MA)}
#: normalisations of P offered by the lab (names of the LMI engine)
NORMALIZATION_LABELS = {"radius": "bounded P (paper: LMI Lab radius 1e9)",
                        "min_trace": "scale-free (smallest trace P0)"}
#: which LMIs certify the design (names and labels of robsat_lib.synthesis): Theorem 1's own, with
#: (15) solved exactly as equalities (fast, the lab's default), or Remark 2's relaxation with free
#: N_i ⪰ 0 (synthesis.PAPER_LMIS: the paper's design of chapters 5 and 6; slower)
LMI_LABELS = {k: _synthesis.LMI_LABELS[k] for k in ("exact", "relaxed")}
RECORD_LABELS = {"chopra": "El Centro, Chopra (0.02 s)", "peer": "El Centro, PEER RSN6 (0.01 s)"}
STATUS_COLORS = {"certified": "#1a7f37", "infeasible": "#b42318", "inconclusive": "#b54708"}


def ma_shape(name: str, n: int) -> tuple:
    """The diagonal D (length n) of M_a = μ_a·D for a state of n = 2·n_dof entries.

    ``"identity"``: all ones; ``"paper"``: 1 on the displacements, 1e-3 on the velocities (the
    shape of the paper's diag(5e5, 5e5, 5e5, 5e2, 5e2, 5e2)).
    """
    if name not in MA_SHAPES:
        raise ValueError(f"ma_shape must be one of {list(MA_SHAPES)}, got {name!r}")
    if n == len(MA_SHAPES[name]):
        return MA_SHAPES[name]
    if name == "identity":
        return (1.0,) * n
    return (1.0,) * (n // 2) + (PAPER_MA[-1] / PAPER_MA[0],) * (n - n // 2)


@dataclass(frozen=True, eq=False)
class Design:
    """The outcome of Theorem 1 for one (θ_e, M_a, normalisation, LMIs), reduced to what the lab needs.

    Attributes
    ----------
    status : {"certified", "infeasible", "inconclusive"}
    theta_e : float
        The design box is |θ_i| ≤ θ_e.
    Ma : tuple of float, length n
        Diagonal of M_a (physical units).
    normalization : str
    delta_max : float
        Largest δ of (20) for the returned P (exact; NaN unless certified).
    switching : ndarray (n,) or None
        Row BᵀP0 (N per unit state, up to δ): the law (16) is u = −sat(δ·BᵀP0·x).
    message : str
        Why the status is what it is (shown in the lab).
    solve_time : float
        Wall-clock time of the solve (s).
    lmis : {"exact", "relaxed"}
        Theorem 1's LMIs (13), (15), (19) or Remark 2's (13), (25)-(27).
    """

    status: str
    theta_e: float
    Ma: tuple
    normalization: str
    delta_max: float = float("nan")
    switching: np.ndarray | None = field(default=None, repr=False)
    message: str = ""
    solve_time: float = float("nan")
    lmis: str = "exact"

    @property
    def usable(self) -> bool:
        """Certified with a finite positive δ_max: a controller can be built."""
        return (self.status == "certified" and self.switching is not None
                and np.isfinite(self.delta_max) and self.delta_max > 0)

    def law(self, delta_fraction: float = 1.0, u_max: float = U_MAX) -> FeedbackLaw:
        """The saturated law (16) with δ = ``delta_fraction``·δ_max and force limit ``u_max`` (N).

        The law carries its ``u_max``: :func:`robsat_lib.simulate.simulate` runs it at that limit.
        """
        if not self.usable:
            raise ValueError(f"design is {self.status}: no controller ({self.message})")
        delta = float(delta_fraction) * self.delta_max
        return FeedbackLaw(delta * np.asarray(self.switching) / u_max, u_max, "sat",
                           f"robust saturation (δ={delta:.4g})")

    def __repr__(self):
        dm = f", δ_max={self.delta_max:.4g}" if np.isfinite(self.delta_max) else ""
        return (f"Design({self.status}: |θ_i| ≤ {self.theta_e:g}, M_a=diag{tuple(float(f'{m:.3g}') for m in self.Ma)}, "
                f"[{self.normalization}, {self.lmis}]{dm}, {self.solve_time:.3f} s)")


def delta_max_exact(system: AffineSystem, P, Ma, lower, upper) -> float:
    """The largest δ with M_a + δ·S(ω) ≻ 0 at every vertex ω (eq. (20)): :func:`robsat_lib.synthesis.delta_max`.

    ``Ma`` may be an (n, n) matrix or its (n,) diagonal; +inf when no vertex limits δ.
    """
    from ..synthesis import delta_max
    return delta_max(system, P, Ma, lower, upper)


def theorem1_design(system: AffineSystem, theta_e: float, Ma, normalization: str = "min_trace",
                    lmis: str = "exact") -> Design:
    """Solve Theorem 1 on the box |θ_i| ≤ θ_e with M_a = diag(Ma); never raises on solver trouble.

    Calls :func:`robsat_lib.synthesis.theorem1` (``lmis="exact"``: (13), (15), (19);
    ``"relaxed"``: Remark 2's (13), (25)-(27)) and its exact δ_max. Any exception becomes an
    "inconclusive" Design with the message.
    """
    from .. import synthesis
    if lmis not in LMI_LABELS:
        raise ValueError(f"lmis must be one of {list(LMI_LABELS)}, got {lmis!r}")
    Ma = tuple(float(m) for m in np.broadcast_to(np.asarray(Ma, dtype=float), (system.n,)))
    te = float(theta_e)
    t0 = time.perf_counter()
    out = functools.partial(Design, theta_e=te, Ma=Ma, normalization=normalization, lmis=lmis)
    try:
        d = synthesis.theorem1(system, -te, te, np.diag(Ma), lmis=lmis, normalization=normalization)
        msg = d.certificate.message
        if d.status != "certified":
            return out(d.status, message=msg or d.status, solve_time=time.perf_counter() - t0)
        P = np.asarray(d.P, dtype=float)
        dmax = float(d.delta_max)
        sw = P[0] @ system.B
        sw.setflags(write=False)
        if not (np.isfinite(dmax) and dmax > 0):
            return out("inconclusive", delta_max=dmax, switching=sw,
                       message=f"certified P but δ_max={dmax:.3g}: (20) gives no usable δ",
                       solve_time=time.perf_counter() - t0)
        return out("certified", delta_max=dmax, switching=sw, message=msg, solve_time=time.perf_counter() - t0)
    except Exception as exc:  # solver trouble is never a verdict, and never a traceback in the lab
        return out("inconclusive", message=f"the LMI engine raised {type(exc).__name__}: {exc}",
                   solve_time=time.perf_counter() - t0)


_paper_building = paper_building      # the one shared building of Section 5 (already cached)


@cached
def _design_on_disk(theta_e: float, Ma: tuple, normalization: str, lmis: str) -> Design:
    return theorem1_design(_paper_building(), theta_e, Ma, normalization, lmis)


def default_designer(system, theta_e, Ma, normalization, lmis="exact") -> Design:
    """Theorem 1 behind the disk cache for the paper's building; a direct solve otherwise."""
    if same_system(system, _paper_building()):
        return _design_on_disk(float(theta_e), tuple(Ma), normalization, lmis)
    return theorem1_design(system, theta_e, Ma, normalization, lmis)


def same_system(a: AffineSystem, b: AffineSystem) -> bool:
    """The same matrices A0, A_i, B (so a cached result for b holds for a)."""
    return (a.A0.shape == b.A0.shape and np.array_equal(a.A0, b.A0) and np.array_equal(a.A_i, b.A_i)
            and np.array_equal(a.B, b.B))


@cached
def _lqr_on_disk(record: str, u_max: float, pga_g: float):
    return LQR(_paper_building(), u_max, motion=el_centro(pga_g, record))


def default_lqr(system: AffineSystem, record: str, u_max: float, pga_g: float) -> FeedbackLaw:
    """The LQR tuned to ``u_max`` on ``record`` (cached on disk for the paper's building)."""
    if same_system(system, _paper_building()):
        return _lqr_on_disk(record, u_max, pga_g)
    return LQR(system, u_max, motion=el_centro(pga_g, record))
