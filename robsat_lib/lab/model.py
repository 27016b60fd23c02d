"""The lab's kernel-free model: a :class:`Settings` in, a :class:`LabState` out, with the caches.

:class:`LabModel` re-solves Theorem 1 only when the design inputs change (θ_e, M_a,
normalisation, LMIs), re-simulates only settings it has not seen (LRU caches of designs and
runs), tunes each record's LQR once, and keeps the last valid result to show while the
current setting has no controller. Nothing here imports ipywidgets: the widgets
(:mod:`.widgets`) and a script drive the same model. Works for any system (any K and n).

See docs/design.md for the pipeline and the numerics.

References: eqs. (16), (19), (20) and Figs. 2-3 of Lim, Park & Moon.
"""
from __future__ import annotations

from collections import OrderedDict
from dataclasses import asdict, dataclass

import numpy as np

try:  # numba is a dependency (the simulator's kernel); without it the loop runs as plain Python
    from numba import njit
except ImportError:  # pragma: no cover
    def njit(*args, **kwargs):
        return (lambda f: f) if not (args and callable(args[0])) else args[0]

from ..paper import MA_DIAG, PGA_G, THETA_E, U_MAX
from ..synthesis import PAPER_LMIS
from ..building import AffineSystem
from ..controllers import FeedbackLaw
from ..ground import el_centro
from ..simulate import simulate
from .designs import (LMI_LABELS, MA_SHAPES, NORMALIZATION_LABELS, RECORD_LABELS, Design,
                      _paper_building, default_designer, default_lqr, ma_shape)

__all__ = ["Settings", "Run", "LabState", "LabModel", "FREE_DECAY", "PLOT_STEP", "PAPER_DESIGN"]

FREE_DECAY = 5.0          # s of rest appended to the record: does the response die out?
PLOT_STEP = 0.02          # s between plotted points (full-rate peaks are computed first)


def _check(name, value, allowed):
    if value not in allowed:
        raise ValueError(f"{name} must be one of {list(allowed)}, got {value!r}")


@dataclass(frozen=True)
class Settings:
    """Every control of the lab, as plain numbers (rounded as the sliders show them).

    Attributes
    ----------
    theta : tuple of float, length K   the actual building θ (eq. (29))
    theta_e : float                    design box |θ_i| ≤ θ_e (3)
    mu_a : float                       M_a = μ_a·D (19), D given by ``ma_shape``
    ma_shape : {"identity", "paper"}
    delta_fraction : float             δ = delta_fraction·δ_max (20)
    normalization : {"min_trace", "radius"}
    lmis : {"exact", "relaxed"}
    record : {"chopra", "peer"}
    """

    theta: tuple = (0.0,) * 6
    theta_e: float = 0.4
    mu_a: float = 5e5
    ma_shape: str = "paper"
    delta_fraction: float = 1.0
    normalization: str = "min_trace"
    lmis: str = "exact"
    record: str = "chopra"

    def __post_init__(self):
        _check("normalization", self.normalization, NORMALIZATION_LABELS)
        _check("ma_shape", self.ma_shape, MA_SHAPES)
        _check("lmis", self.lmis, LMI_LABELS)
        _check("record", self.record, RECORD_LABELS)
        fix = object.__setattr__
        fix(self, "theta", tuple(round(float(v), 6) for v in np.atleast_1d(self.theta)))
        fix(self, "theta_e", round(float(self.theta_e), 6))
        fix(self, "mu_a", float(f"{float(self.mu_a):.6g}"))
        fix(self, "delta_fraction", round(float(self.delta_fraction), 6))

    def Ma(self, n: int) -> tuple:
        """Diagonal of M_a = μ_a·D, length n (the state dimension)."""
        return tuple(float(f"{self.mu_a * d:.6g}") for d in ma_shape(self.ma_shape, n))

    def design_key(self, n: int) -> tuple:
        """What Theorem 1 depends on: (θ_e, M_a, normalisation, LMIs)."""
        return self.theta_e, self.Ma(n), self.normalization, self.lmis

    def as_dict(self) -> dict:
        return asdict(self)


#: *The paper's design* as the lab's design controls: what :func:`robsat_lib.synthesis.paper_design`
#: solves (Section 5's box θ_e = 0.4 and M_a = diag(5e5, 5e5, 5e5, 5e2, 5e2, 5e2) = 5e5·D with D
#: the "paper" shape, the smallest-trace P, Remark 2's LMIs), used at δ = δ_max. The building θ
#: and the record are not part of a design.
PAPER_DESIGN = {"theta_e": THETA_E, "mu_a": MA_DIAG[0], "ma_shape": "paper", "delta_fraction": 1.0,
                "normalization": "min_trace", "lmis": PAPER_LMIS}

@dataclass(frozen=True, eq=False)
class Run:
    """A simulation reduced to what the lab shows: downsampled traces and full-rate peaks.

    Attributes
    ----------
    t : ndarray (M,)       time (s), every ``PLOT_STEP``
    drift1 : ndarray (M,)  drift of story 1 (cm)
    acc3 : ndarray (M,)    absolute acceleration of floor 3 (m/s²)
    force : ndarray (M,)   control force (N)
    peak_drift_cm, peak_acc : ndarray (3,)   full-rate peaks over the record
    peak_force : float     (N)
    diverged : bool
    decay : float          max|x| over the last second of free decay / max|x| overall
    """

    t: np.ndarray
    drift1: np.ndarray
    acc3: np.ndarray
    force: np.ndarray
    peak_drift_cm: np.ndarray
    peak_acc: np.ndarray
    peak_force: float
    diverged: bool
    decay: float


def simulate_run(system, controller, motion, theta, u_max=None, h=1e-3) -> Run:
    """Simulate the record plus ``FREE_DECAY`` s of rest and reduce it to a :class:`Run`.

    ``u_max`` (N) may be left out: a law is simulated at its own limit (see :func:`simulate`).
    """
    T = motion.duration
    r = simulate(system, controller, motion, theta=theta, u_max=u_max, h=h, t_end=T + FREE_DECAY)
    stride = max(1, int(round(PLOT_STEP / h)))
    sl = slice(None, None, stride)
    top = min(3, system.n_dof) - 1     # the lab plots story 1's drift and the top floor's (≤ 3rd) acceleration
    # rows during the record (t ≤ T) and in the last second (t is increasing, and a run has ≥ 1 row)
    during = int(np.searchsorted(r.t, T + 1e-9, side="right"))
    last = int(np.searchsorted(r.t, r.t[-1] - 1.0, side="left"))
    pd, pa, pf, peak, tail = _peaks(r.x, r.drift, r.abs_acc, r.u, system.n_dof, during, last)
    decay = float(tail / peak) if peak > 0 else 0.0
    return Run(t=r.t[sl].copy(), drift1=100 * r.drift[sl, 0], acc3=r.abs_acc[sl, top].copy(), force=r.u[sl].copy(),
               peak_drift_cm=100 * pd, peak_acc=pa, peak_force=float(pf), diverged=bool(r.diverged), decay=decay)


@njit(cache=True)
def _peaks(x, drift, acc, u, n_dof, during, last):  # pragma: no cover - compiled
    """One pass over a run: max |drift| and max |acc| per story over the first ``during`` rows,
    max |u|, and max over the rows of max_i<n_dof |x_i|, overall and from row ``last`` on.
    (A maximum of absolute values is exact, so this is what numpy's reductions give.)"""
    nd = drift.shape[1]
    pd, pa = np.zeros(nd), np.zeros(nd)
    pf, peak, tail = 0.0, 0.0, 0.0
    for k in range(x.shape[0]):
        if k < during:
            for j in range(nd):
                pd[j] = max(pd[j], abs(drift[k, j]))
                pa[j] = max(pa[j], abs(acc[k, j]))
        pf = max(pf, abs(u[k]))
        m = 0.0
        for i in range(n_dof):
            m = max(m, abs(x[k, i]))
        peak = max(peak, m)
        if k >= last:
            tail = max(tail, m)
    return pd, pa, pf, peak, tail


class _LRU(OrderedDict):
    def __init__(self, size):
        super().__init__()
        self.size = size

    def get_or(self, key, make):
        if key in self:
            self.move_to_end(key)
            return self[key], True
        val = make()
        self[key] = val
        if len(self) > self.size:
            self.popitem(last=False)
        return val, False


@dataclass(frozen=True, eq=False)
class LabState:
    """What the lab shows for one :class:`Settings`.

    Attributes
    ----------
    settings : Settings         the current controls
    design : Design             Theorem 1 for them (possibly not usable)
    kind : {"solve", "cache"}   whether this evaluation solved Theorem 1
    current : tuple of (name, Run)   runs at the current θ: no control, LQR (+ robust saturation if usable)
    shown : Settings            whose runs are plotted: ``settings``, or the last valid ones
    shown_design : Design
    runs : tuple of (name, Run) what is plotted and tabulated
    stale : str                 "" when fresh, else the note written across the plot
    kept_last_valid : bool      an unusable setting keeps an earlier valid plot
    """

    settings: Settings
    design: Design
    kind: str
    current: tuple
    shown: Settings
    shown_design: Design
    runs: tuple
    stale: str = ""
    kept_last_valid: bool = False

    @property
    def proposed(self):
        """The robust saturation run at the current setting, or None."""
        return dict(self.current).get("robust saturation")

    @property
    def no_control(self) -> Run:
        return dict(self.current)["no control"]


class LabModel:
    """Settings → :class:`LabState` for one system, with the caches (no widgets).

    Parameters
    ----------
    system : AffineSystem, optional        default the paper's building
    u_max : float                          force limit (N) of the robust law and the tuned LQR
    h : float                              simulation sub-step (s)
    pga_g : float                          peak ground acceleration of the records (g)
    designer : callable(system, theta_e, Ma (n,), normalization, lmis) → Design, optional
        Default :func:`~robsat_lib.lab.designs.theorem1_design` behind a disk cache.
    lqr : FeedbackLaw or callable(record) → FeedbackLaw, optional
        The LQR compared against (default: tuned to u_max on each record, cached on disk).
    """

    def __init__(self, system: AffineSystem | None = None, *, u_max=U_MAX, h=1e-3, pga_g=PGA_G,
                 designer=None, lqr=None):
        self.system = _paper_building() if system is None else system
        self.u_max, self.h, self.pga_g = float(u_max), float(h), float(pga_g)
        self.designer = designer or default_designer
        self._lqr_source = lqr
        self.designs = _LRU(256)
        self.runs = _LRU(512)
        self._motions, self._lqrs = {}, {}
        self.n_solves = self.n_sims = 0
        self.last_valid: LabState | None = None

    def motion(self, record):
        if record not in self._motions:
            self._motions[record] = el_centro(self.pga_g, record)
        return self._motions[record]

    def lqr(self, record) -> FeedbackLaw:
        """The LQR for ``record`` (tuned once, then cached)."""
        if record not in self._lqrs:
            src = self._lqr_source
            if src is None:
                law = default_lqr(self.system, record, self.u_max, self.pga_g)
            else:
                law = src(record) if callable(src) and not isinstance(src, FeedbackLaw) else src
            self._lqrs[record] = law
        return self._lqrs[record]

    def get_design(self, theta_e, Ma, normalization, lmis="exact", on_solve=None) -> tuple:
        """(Design, from_cache); solves Theorem 1 only on a cache miss (``on_solve()`` is called first)."""
        def solve():
            self.n_solves += 1
            if on_solve is not None:
                on_solve(theta_e, normalization, lmis)
            try:
                return self.designer(self.system, theta_e, Ma, normalization, lmis)
            except Exception as exc:  # a message in the lab, never a traceback
                return Design("inconclusive", theta_e, tuple(Ma), normalization, lmis=lmis,
                              message=f"the designer raised {type(exc).__name__}: {exc}")
        return self.designs.get_or((theta_e, tuple(Ma), normalization, lmis), solve)

    def get_run(self, kind, theta, record, law=None) -> Run:
        """The (cached) run of ``law`` (None: no control) on the plant θ under ``record``."""
        key = (kind, tuple(theta), record, None if law is None else law.gain.tobytes())

        def make():
            self.n_sims += 1
            return simulate_run(self.system, law, self.motion(record), np.asarray(theta), None, self.h)
        return self.runs.get_or(key, make)[0]

    def evaluate(self, s: Settings, on_solve=None) -> LabState:
        """Design (if needed), simulate (if needed) and say what to show for the settings ``s``."""
        if len(s.theta) != self.system.K:
            raise ValueError(f"theta must have {self.system.K} values, got {len(s.theta)}")
        design, hit = self.get_design(*s.design_key(self.system.n), on_solve=on_solve)
        current = [("no control", self.get_run("none", s.theta, s.record)),
                   ("LQR", self.get_run("lqr", s.theta, s.record, self.lqr(s.record)))]
        kind = "cache" if hit else "solve"
        if design.usable:
            law = design.law(s.delta_fraction, self.u_max)
            current.append(("robust saturation", self.get_run("prop", s.theta, s.record, law)))
            state = LabState(s, design, kind, tuple(current), s, design, tuple(current))
            self.last_valid = state
            return state
        lv = self.last_valid
        if lv is None:
            return LabState(s, design, kind, tuple(current), s, design, tuple(current), "no certified design yet")
        note = (f"last valid result (θ_e={lv.shown.theta_e:g}, μ_a={lv.shown.mu_a:.3g}) — "
                f"current setting is {design.status}")
        return LabState(s, design, kind, tuple(current), lv.shown, lv.shown_design, lv.runs, note, True)
