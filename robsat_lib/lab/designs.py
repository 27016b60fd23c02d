"""The lab's designs: Theorem 1 reduced to what the lab shows, and the disk-cached defaults.

:class:`Design` holds one outcome of Theorem 1 for a (θ_e, M_a, normalisation, LMIs);
:func:`theorem1_design` computes it and never raises on solver trouble; the paper's building,
its design and its LQR are cached on disk (``robsat_lib.cache.cached``). Also the
choices the lab offers (M_a shapes, normalisations, LMIs, records) with their labels, and the
ranges of its sliders (``*_SLIDER``: the one definition the widgets and the design atlas read).

**One solve per shape of M_a** (:func:`lab_design`). (19) and (25) are homogeneous in
(P, N_i, M_a), and the LMI engine solves them for M̃_a/‖M̃_a‖ and scales the result back, so
M_a enters the solve only through its direction D = M_a/s (s = max_j M_a,jj):

* ``"min_trace"``: the design for s·D is (s·P_D, s·N_D), so δ_max = δ_max,D / s and the gain
  δ_max·BᵀP0 does not depend on s;
* ``"radius"``: the smallest solution for s·D has norm ρ = s·ρ_D, and whenever
  ρ ≤ R(1 − 10⁻³) the engine returns it scaled out to norm R: the same P for every s, so
  δ_max grows linearly in s. Beyond that band the engine's refusal rests on its own dual bound,
  so those M_a are solved as they are.

:func:`solve_class` solves D once (a :class:`DesignClass`); :func:`derive_design` scales it to
s·D and re-checks the scaled matrices in numpy *at the requested M_a*
(:func:`robsat_lib.stability.check_certificate`, the check every certificate passes), so a
derived design is certified by the same test as a solved one. A direct solve at s·D gives the
same design up to the solver's accuracy, which its rounding of D makes depend on s (up to 1e-3
relative in δ_max under ``"radius"``); solving D itself makes the lab's designs exactly
consistent across μ_a, and :mod:`.atlas` stores them for every setting of the sliders.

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

__all__ = ["Design", "DesignClass", "theorem1_design", "solve_class", "derive_design", "lab_design",
           "class_key", "delta_max_exact", "ma_shape", "PAPER_MA", "PAPER_MU_A", "MA_SHAPES",
           "NORMALIZATION_LABELS", "LMI_LABELS", "RECORD_LABELS", "STATUS_COLORS", "THETA_SLIDER",
           "THETA_E_SLIDER", "MU_A_SLIDER", "DELTA_FRACTION_SLIDER", "RADIUS"]

PAPER_MA = MA_DIAG          # Section 5's M_a (robsat_lib.paper)
#: μ_a of the paper's M_a in the "paper" shape: the lab's preset button
PAPER_MU_A = PAPER_MA[0]
#: shape D of M_a = μ_a·D for the paper's building; the paper's preset is μ_a = 5e5 with "paper"
MA_SHAPES = {"identity": (1.0,) * 6, "paper": tuple(v / PAPER_MU_A for v in PAPER_MA)}
#: The lab's sliders as ipywidgets keyword arguments, read by :mod:`.widgets` and :mod:`.atlas`:
#: each θ_i of the actual building, the design box θ_e, μ_a (a FloatLogSlider: exponents of
#: ``base``) and δ/δ_max.
THETA_SLIDER = {"min": -0.9, "max": 1.5, "step": 0.05}
THETA_E_SLIDER = {"min": 0.05, "max": 1.0, "step": 0.05}
MU_A_SLIDER = {"base": 10, "min": 0, "max": 7, "step": 0.25}
DELTA_FRACTION_SLIDER = {"min": 0.05, "max": 1.0, "step": 0.05}
#: LMI Lab's feasibility radius (``normalization="radius"``), the engine's default
RADIUS = 1e9
#: the engine refuses a smallest norm ρ > R(1 + b) and calls ρ within R(1 ± b) inconclusive
_RADIUS_BAND = 1e-3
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
    margin : float
        The numpy check's margin of the returned matrices (> 1e-12 when certified; NaN if none).
    source : str
        Where it came from: "solve" (Theorem 1 at this M_a), "derived" (scaled from the solve
        of its shape, :func:`derive_design`) or "atlas" (read from :mod:`.atlas`).
    check : CheckResult or None
        The numpy check of the returned matrices (:func:`robsat_lib.stability.check_certificate`).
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
    margin: float = float("nan")
    source: str = "solve"
    check: object = field(default=None, repr=False)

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
        d = synthesis.theorem1(system, -te, te, np.diag(Ma), lmis=lmis, normalization=normalization,
                               radius=RADIUS)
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
        return out("certified", delta_max=dmax, switching=sw, message=msg, solve_time=time.perf_counter() - t0,
                   margin=float(d.certificate.margin), check=d.certificate.check)
    except Exception as exc:  # solver trouble is never a verdict, and never a traceback in the lab
        return out("inconclusive", message=f"the LMI engine raised {type(exc).__name__}: {exc}",
                   solve_time=time.perf_counter() - t0)


@dataclass(frozen=True, eq=False)
class DesignClass:
    """Theorem 1 solved once for the shape D of M_a (max_j D_jj = 1): what every s·D derives from.

    Attributes
    ----------
    status : {"certified", "infeasible", "inconclusive"}
    theta_e : float
    shape : tuple of float, length n
        D, the direction of M_a (12 significant digits, largest entry 1).
    normalization, lmis : str
    P : ndarray (K+1, n, n) or None
        P0 … PK for M_a = diag(D), physical coordinates (for ``"radius"``: scaled out to R).
    N : ndarray (K, n, n) or None
        Remark 2's N_i (``lmis="relaxed"``).
    objective : float
        The normalisation's objective for D (for ``"radius"``: the smallest norm ρ_D).
    margin : float
        The numpy check's margin (NaN unless certified).
    message : str
    solve_time : float
        Wall-clock time of the solve (s).
    """

    status: str
    theta_e: float
    shape: tuple
    normalization: str
    lmis: str
    P: np.ndarray | None = field(default=None, repr=False)
    N: np.ndarray | None = field(default=None, repr=False)
    objective: float = float("nan")
    margin: float = float("nan")
    message: str = ""
    solve_time: float = float("nan")


def class_key(theta_e, Ma) -> tuple:
    """(θ_e, D, s) with M_a = s·D: θ_e to 6 decimals (as the lab's Settings), s = max_j M_a,jj and
    D = M_a/s to 12 significant digits, so every M_a = μ·D of the lab has one D, bit for bit.

    Raises ValueError (naming ``Ma``) unless every entry is finite and positive.
    """
    m = np.asarray(Ma, dtype=float).ravel()
    if m.size == 0 or not np.all(np.isfinite(m)) or not np.all(m > 0):
        raise ValueError(f"Ma must be finite positive diagonal entries, got {tuple(Ma)!r}")
    s = float(m.max())
    return round(float(theta_e), 6), tuple(float(f"{v / s:.12g}") for v in m), s


def solve_class(system: AffineSystem, theta_e: float, shape, normalization: str = "min_trace",
                lmis: str = "exact") -> DesignClass:
    """Theorem 1 on |θ_i| ≤ θ_e for M_a = diag(``shape``); never raises on solver trouble.

    ``shape`` is D of :func:`class_key` (largest entry 1). Calls :func:`robsat_lib.synthesis.theorem1`
    with the lab's radius :data:`RADIUS`.
    """
    if lmis not in LMI_LABELS:
        raise ValueError(f"lmis must be one of {list(LMI_LABELS)}, got {lmis!r}")
    if normalization not in NORMALIZATION_LABELS:
        raise ValueError(f"normalization must be one of {list(NORMALIZATION_LABELS)}, got {normalization!r}")
    D = tuple(float(v) for v in shape)
    te = float(theta_e)
    out = functools.partial(DesignClass, theta_e=te, shape=D, normalization=normalization, lmis=lmis)
    t0 = time.perf_counter()
    try:
        d = _synthesis.theorem1(system, -te, te, np.diag(D), lmis=lmis, normalization=normalization, radius=RADIUS)
        c = d.certificate
        return out(str(d.status), P=None if d.P is None else np.asarray(d.P, dtype=float),
                   N=None if c.N is None else np.asarray(c.N, dtype=float), objective=float(c.objective),
                   margin=float(c.margin), message=c.message or str(d.status), solve_time=time.perf_counter() - t0)
    except Exception as exc:  # solver trouble is never a verdict
        return out("inconclusive", message=f"the LMI engine raised {type(exc).__name__}: {exc}",
                   solve_time=time.perf_counter() - t0)


def derive_design(system: AffineSystem, cls: DesignClass, Ma) -> Design | None:
    """The design for M_a = diag(``Ma``) = s·D from the solve of its shape D, or None when only a
    direct solve can decide (``"radius"`` with ρ = s·ρ_D ≥ R(1 − 10⁻³), or with s < 1 and no
    certified class).

    ``"min_trace"``: P = s·P_D, N = s·N_D; ``"radius"``: P = P_D, N = N_D (module docstring).
    The scaled matrices are checked in numpy at this M_a (margin > ``MARGIN_TOL``, else
    "inconclusive") and δ_max is computed for this M_a (eq. (20)). A class that is not certified
    gives every s·D its status (the engine solves the same normalised problem for every s).

    Raises ValueError when ``Ma`` is not in the class (another θ_e or another shape).
    """
    from ..stability import MARGIN_TOL, check_certificate
    te, D, s = class_key(cls.theta_e, Ma)
    if D != tuple(cls.shape) or te != round(cls.theta_e, 6):
        raise ValueError(f"Ma={tuple(Ma)!r} is not s·D for the class's D={cls.shape!r}")
    Ma = tuple(float(m) for m in Ma)
    out = functools.partial(Design, theta_e=cls.theta_e, Ma=Ma, normalization=cls.normalization, lmis=cls.lmis,
                            solve_time=cls.solve_time, source="derived")
    radius = cls.normalization == "radius"
    if cls.status != "certified":
        if radius and s < 1:
            return None
        return out(cls.status, message=f"{cls.message} [solved once for the shape of M_a; the same for every μ_a]")
    if radius:
        if not s * cls.objective <= RADIUS * (1 - _RADIUS_BAND):
            return None
        P, N = cls.P, cls.N
    else:
        P, N = s * cls.P, (None if cls.N is None else s * cls.N)
    M = np.diag(Ma)
    chk = check_certificate(system, -cls.theta_e, cls.theta_e, P, N, M)
    how = f"solved for the shape of M_a, scaled by {s:.6g} and checked at this M_a"
    if not chk.margin > MARGIN_TOL:
        return out("inconclusive", margin=float(chk.margin), check=chk,
                   message=f"{how}: the numpy check margin is {chk.margin:.3g}")
    dmax = float(_synthesis.delta_max(system, P, M, -cls.theta_e, cls.theta_e))
    sw = P[0] @ system.B
    sw.setflags(write=False)
    if not (np.isfinite(dmax) and dmax > 0):
        return out("inconclusive", delta_max=dmax, switching=sw, margin=float(chk.margin), check=chk,
                   message=f"certified P but δ_max={dmax:.3g}: (20) gives no usable δ")
    return out("certified", delta_max=dmax, switching=sw, margin=float(chk.margin), check=chk,
               message=f"{cls.message}; {how}")


def lab_design(system: AffineSystem, theta_e: float, Ma, normalization: str = "min_trace", lmis: str = "exact",
               class_solver=None) -> Design:
    """The lab's design for (θ_e, M_a, normalisation, LMIs): its shape solved once, then scaled.

    :func:`solve_class` (or ``class_solver``, same signature, e.g. a cached one) for D, then
    :func:`derive_design`; a direct :func:`theorem1_design` where the derivation cannot decide,
    or for an M_a that is not positive. Never raises on solver trouble.
    """
    try:
        te, D, _ = class_key(theta_e, Ma)
    except ValueError:
        return theorem1_design(system, theta_e, Ma, normalization, lmis)
    cls = (class_solver or solve_class)(system, te, D, normalization, lmis)
    d = derive_design(system, cls, Ma)
    return d if d is not None else theorem1_design(system, te, Ma, normalization, lmis)


_paper_building = paper_building      # the one shared building of Section 5 (already cached)


@cached
def _class_on_disk(theta_e: float, shape: tuple, normalization: str, lmis: str) -> DesignClass:
    return solve_class(_paper_building(), theta_e, shape, normalization, lmis)


def _cached_class(system, theta_e, shape, normalization, lmis):
    return _class_on_disk(float(theta_e), tuple(shape), normalization, lmis)


@cached
def _design_on_disk(theta_e: float, Ma: tuple, normalization: str, lmis: str) -> Design:
    return lab_design(_paper_building(), theta_e, Ma, normalization, lmis, class_solver=_cached_class)


def default_designer(system, theta_e, Ma, normalization, lmis="exact") -> Design:
    """The lab's designer: for the paper's building the design atlas (:func:`.atlas.lookup`,
    read-only, milliseconds), else :func:`lab_design` behind the disk cache; for another system
    a direct :func:`theorem1_design`."""
    if same_system(system, _paper_building()):
        from .atlas import lookup
        try:
            hit = lookup(theta_e, Ma, normalization, lmis)
        except Exception:   # a damaged atlas file must never put a traceback in the lab: solve instead
            hit = None
        if hit is not None:
            return hit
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
