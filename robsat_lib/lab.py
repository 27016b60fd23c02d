"""The interactive lab: Theorem 1 re-solved and the building re-simulated from sliders.

Two faces of one experiment:

* :class:`Lab` — ipywidgets for a kernel: six θ sliders (the *actual* building, eq. (29)),
  θ_e (the design box |θ_i| ≤ θ_e of (3)), μ_a (M_a = μ_a·D of (19), D = I or the shape of the
  paper's diag(5e5, 5e5, 5e5, 5e2, 5e2, 5e2)), δ as a fraction of δ_max (20), the
  normalisation of P, the LMIs (Theorem 1's own or Remark 2's relaxation) and the record.
  On a change it re-solves Theorem 1 only when the design inputs changed (θ_e, M_a,
  normalisation, LMIs; everything else comes from caches),
  re-simulates, and redraws in place the drift of story 1, the absolute acceleration of
  story 3 and the force (as Figs. 2 and 3), a peak table against no control and the LQR,
  and a status line. The figures are hand-written SVG inside an ``ipywidgets.HTML``: no
  plotting library, a few milliseconds per redraw, and it renders in JupyterLab, Voilà,
  nbval and in the saved widget state of the static book alike.
* :func:`twin_grid` / :func:`twin_html` — the kernel-free twin for the rendered book: plotly
  sliders over a grid precomputed at build time (θ_e × μ_a × a few θ cases), with plotly.js
  loaded from the book's vendored copy, so the page works offline.

Homogeneity (DESIGN.md): (19)-(20) are homogeneous in (P, N_i, M_a), so under a scale-free
normalisation (``"min_trace"``) the gain δ·BᵀP0 at δ = f·δ_max depends on the *shape* of M_a
only, not on μ_a; under a bounded P (``"radius"``, LMI Lab's feasibility radius) it does.
The lab prints the gain norm so the reader can see which case they are in.

References: eqs. (3), (16), (19), (20), (25)-(27) and Figs. 2-3 of Lim, Park & Moon.
"""
from __future__ import annotations

import base64
import functools
import html
import json
import time
from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np

from .building import AffineSystem, three_story
from .controllers import LQR, FeedbackLaw
from .experiments import cached
from .ground import el_centro
from .simulate import simulate

__all__ = ["Design", "Run", "Lab", "theorem1_design", "delta_max_exact", "MA_SHAPES", "NORMALIZATION_LABELS",
           "LMI_LABELS", "twin_grid", "twin_figure", "twin_html", "PAPER_MA"]

PAPER_MA = (5e5, 5e5, 5e5, 5e2, 5e2, 5e2)
#: shape D of M_a = μ_a·D; the paper's preset is μ_a = 5e5 with the "paper" shape
MA_SHAPES = {"identity": (1.0,) * 6, "paper": tuple(v / 5e5 for v in PAPER_MA)}
#: normalisations of P offered by the lab (names of the LMI engine)
NORMALIZATION_LABELS = {"radius": "bounded P (paper: LMI Lab radius 1e9)",
                        "min_trace": "scale-free (smallest trace P0)"}
#: which LMIs certify the design: Theorem 1's own, with (15) solved exactly as equalities
#: (fast), or Remark 2's relaxation with free N_i ⪰ 0 (what LMI Lab was given; slower)
LMI_LABELS = {"exact": "Theorem 1: (13), (15), (19)", "relaxed": "Remark 2: (13), (25)-(27)"}
RECORD_LABELS = {"chopra": "El Centro, Chopra (0.02 s)", "peer": "El Centro, PEER RSN6 (0.01 s)"}
THETA_NAMES = ("k1", "k2", "k3", "c1", "c2", "c3")
FREE_DECAY = 5.0          # s of rest appended to the record: does the response die out?
PLOT_STEP = 0.02          # s between plotted points (full-rate peaks are computed first)
STATUS_COLORS = {"certified": "#1a7f37", "infeasible": "#b42318", "inconclusive": "#b54708"}


# ----------------------------------------------------------------------------- designs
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

    def law(self, delta_fraction: float = 1.0, u_max: float = 700.0) -> FeedbackLaw:
        """The saturated law (16) with δ = ``delta_fraction``·δ_max, as a FeedbackLaw."""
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
    from .synthesis import delta_max
    return delta_max(system, P, Ma, lower, upper)


def theorem1_design(system: AffineSystem, theta_e: float, Ma, normalization: str = "min_trace",
                    lmis: str = "exact") -> Design:
    """Solve Theorem 1 on the box |θ_i| ≤ θ_e with M_a = diag(Ma); never raises on solver trouble.

    Calls :func:`robsat_lib.synthesis.theorem1` (``lmis="exact"``: (13), (15), (19);
    ``"relaxed"``: Remark 2's (13), (25)-(27)) and its exact δ_max. Any exception becomes an
    "inconclusive" Design with the message.
    """
    from .synthesis import theorem1
    if lmis not in LMI_LABELS:
        raise ValueError(f"lmis must be one of {list(LMI_LABELS)}, got {lmis!r}")
    Ma = tuple(float(m) for m in np.broadcast_to(np.asarray(Ma, dtype=float), (system.n,)))
    te = float(theta_e)
    t0 = time.perf_counter()
    out = functools.partial(Design, theta_e=te, Ma=Ma, normalization=normalization, lmis=lmis)
    try:
        d = theorem1(system, -te, te, np.diag(Ma), relax=lmis == "relaxed", normalization=normalization)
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


@functools.lru_cache(maxsize=1)
def _paper_building() -> AffineSystem:
    """One shared instance: the LMI engine builds its problem structure once per system object."""
    return three_story()


@cached
def _design_on_disk(theta_e: float, Ma: tuple, normalization: str, lmis: str) -> Design:
    return theorem1_design(_paper_building(), theta_e, Ma, normalization, lmis)


def _default_designer(system, theta_e, Ma, normalization, lmis="exact"):
    """Theorem 1 behind the disk cache for the paper's building; a direct solve otherwise."""
    if _same_system(system, _paper_building()):
        return _design_on_disk(float(theta_e), tuple(Ma), normalization, lmis)
    return theorem1_design(system, theta_e, Ma, normalization, lmis)


def _same_system(a, b):
    return (a.A0.shape == b.A0.shape and np.array_equal(a.A0, b.A0) and np.array_equal(a.A_i, b.A_i)
            and np.array_equal(a.B, b.B))


@cached
def _lqr_on_disk(record: str, u_max: float, pga_g: float):
    return LQR(_paper_building(), u_max, motion=el_centro(pga_g, record))


# ----------------------------------------------------------------------------- runs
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


def _run(system, controller, motion, theta, u_max, h) -> Run:
    T = motion.duration
    r = simulate(system, controller, motion, theta=theta, u_max=u_max, h=h, t_end=T + FREE_DECAY)
    during = r.t <= T + 1e-9
    stride = max(1, int(round(PLOT_STEP / h)))
    sl = slice(None, None, stride)
    xn = np.max(np.abs(r.x[:, :system.n_dof]), axis=1)
    last = r.t >= r.t[-1] - 1.0
    peak = float(np.max(xn)) if xn.size else 0.0
    decay = float(np.max(xn[last]) / peak) if peak > 0 and np.any(last) else 0.0
    return Run(t=r.t[sl].copy(), drift1=100 * r.drift[sl, 0], acc3=r.abs_acc[sl, 2].copy(), force=r.u[sl].copy(),
               peak_drift_cm=100 * np.max(np.abs(r.drift[during]), axis=0),
               peak_acc=np.max(np.abs(r.abs_acc[during]), axis=0),
               peak_force=float(np.max(np.abs(r.u))) if r.u.size else 0.0,
               diverged=bool(r.diverged), decay=decay)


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


# ----------------------------------------------------------------------------- SVG plots
_COLORS = {"no control": "#8a8a8a", "LQR": "#1f77b4", "robust saturation": "#d62728"}
_DASH = {"no control": "2,3", "LQR": "7,4", "robust saturation": ""}


def _nice_ticks(lo, hi, n=5):
    if not np.isfinite(lo) or not np.isfinite(hi) or hi <= lo:
        lo, hi = (lo - 1, lo + 1) if np.isfinite(lo) else (-1, 1)
    raw = (hi - lo) / n
    mag = 10 ** np.floor(np.log10(raw))
    step = mag * min((m for m in (1, 2, 2.5, 5, 10) if m * mag >= raw), default=10)
    return np.arange(np.ceil(lo / step) * step, hi + 0.5 * step, step), step


def _fmt(v):
    if abs(v) < 1e-9:
        return "0"
    return f"{v:.0f}" if abs(v) >= 100 else f"{v:.3g}"


def svg_panels(t, panels, width=760, panel_h=170, stale_note="") -> str:
    """Stacked time-history panels as one SVG string.

    Parameters
    ----------
    t : ndarray (M,) time (s)
    panels : list of (title, ylabel, [(name, y (M,)), ...])
        Series names pick the colour and dash of :data:`_COLORS`.
    stale_note : str
        When non-empty, the panels are greyed and the note is written across them.
    """
    left, right, top, gap, bottom = 62, 12, 30, 34, 36
    H = top + len(panels) * panel_h + (len(panels) - 1) * gap + bottom
    pw = width - left - right
    tmin, tmax = float(t[0]), float(t[-1])
    xs = left + (np.asarray(t) - tmin) / (tmax - tmin) * pw
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{H}" viewBox="0 0 {width} {H}" '
           f'style="font-family:sans-serif;font-size:11px;background:white">']
    # legend, right-aligned above the first panel (its title is on the left)
    x0 = left + pw - sum(40 + 7 * len(name) for name in _COLORS) + 14
    for name in _COLORS:
        out.append(f'<line x1="{x0}" y1="14" x2="{x0 + 26}" y2="14" stroke="{_COLORS[name]}" stroke-width="2" '
                   f'stroke-dasharray="{_DASH[name]}"/><text x="{x0 + 31}" y="18">{name}</text>')
        x0 += 40 + 7 * len(name)
    for k, (title, ylabel, series) in enumerate(panels):
        y0 = top + k * (panel_h + gap)
        ys_all = np.concatenate([np.asarray(y, float) for _, y in series]) if series else np.zeros(1)
        ys_all = ys_all[np.isfinite(ys_all)]
        m = float(np.max(np.abs(ys_all))) if ys_all.size else 1.0
        m = m * 1.08 if m > 0 else 1.0
        ticks, _ = _nice_ticks(-m, m, 4)
        lo, hi = min(-m, ticks[0]), max(m, ticks[-1])

        def ypix(v):
            return y0 + (hi - np.asarray(v, float)) / (hi - lo) * panel_h
        out.append(f'<rect x="{left}" y="{y0}" width="{pw}" height="{panel_h}" fill="none" stroke="#444"/>')
        for tv in ticks:
            yp = float(ypix(tv))
            out.append(f'<line x1="{left - 4}" y1="{yp:.1f}" x2="{left + pw}" y2="{yp:.1f}" stroke="#e5e5e5"/>'
                       f'<text x="{left - 6}" y="{yp + 4:.1f}" text-anchor="end">{_fmt(tv)}</text>')
        out.append(f'<text x="{left + 4}" y="{y0 - 5}" font-weight="bold">{html.escape(title)}</text>')
        out.append(f'<text transform="translate(14,{y0 + panel_h / 2:.0f}) rotate(-90)" text-anchor="middle">'
                   f'{html.escape(ylabel)}</text>')
        for name, y in series:
            y = np.asarray(y, float)
            ok = np.isfinite(y)
            pts = np.column_stack([xs[:y.size][ok[:xs.size]], ypix(np.clip(y[ok], lo, hi))])
            path = "M" + (("L%.1f,%.1f" * len(pts)) % tuple(pts.ravel().tolist()))[1:] if len(pts) else ""
            out.append(f'<path d="{path}" fill="none" stroke="{_COLORS.get(name, "#000")}" stroke-width="1.1" '
                       f'stroke-dasharray="{_DASH.get(name, "")}" data-series="{html.escape(name)}"/>')
    ticks, _ = _nice_ticks(tmin, tmax, 8)
    yb = top + len(panels) * panel_h + (len(panels) - 1) * gap
    for tv in ticks:
        xp = left + (tv - tmin) / (tmax - tmin) * pw
        out.append(f'<text x="{xp:.1f}" y="{yb + 14}" text-anchor="middle">{_fmt(tv)}</text>')
    out.append(f'<text x="{left + pw / 2}" y="{yb + 30}" text-anchor="middle">time (s)</text>')
    if stale_note:
        out.append(f'<rect x="0" y="0" width="{width}" height="{H}" fill="white" fill-opacity="0.55"/>'
                   f'<text x="{width / 2}" y="{H / 2}" text-anchor="middle" font-size="16" fill="#b42318" '
                   f'font-weight="bold">{html.escape(stale_note)}</text>')
    out.append("</svg>")
    return "".join(out)


def peak_table_html(rows, caption="") -> str:
    """Peak drifts (cm), absolute accelerations (m/s²) and force (N) per controller, as an HTML table."""
    head = ("<tr><th rowspan=2>controller</th><th colspan=3>peak drift d<sub>i</sub> (cm)</th>"
            "<th colspan=3>peak abs. acc. (m/s²)</th><th rowspan=2>peak force (N)</th></tr>"
            "<tr>" + "".join(f"<th>{i}</th>" for i in (1, 2, 3)) * 2 + "</tr>")
    body = []
    for name, run in rows:
        cells = "".join(f"<td>{v:.3f}</td>" for v in run.peak_drift_cm)
        cells += "".join(f"<td>{v:.2f}</td>" for v in run.peak_acc)
        flag = " (diverged)" if run.diverged else ""
        body.append(f"<tr><td style='text-align:left'>{html.escape(name)}{flag}</td>{cells}"
                    f"<td>{run.peak_force:.0f}</td></tr>")
    cap = f"<caption style='caption-side:bottom;text-align:left'>{caption}</caption>" if caption else ""
    return ("<table class='robsat-peaks' style='border-collapse:collapse;text-align:right' border=1 cellpadding=3>"
            f"{cap}{head}{''.join(body)}</table>")


# ----------------------------------------------------------------------------- the live lab
class Lab:
    """The ipywidgets lab. Build it, display ``lab.widget``, move the sliders.

    Parameters
    ----------
    system : AffineSystem, optional
        Default: the paper's building, :func:`three_story`.
    theta_e, mu_a, ma_shape, delta_fraction, normalization, lmis, record :
        Initial values of the controls (defaults: the paper's design, θ_e = 0.4 and its M_a,
        δ = δ_max, the scale-free normalisation, Theorem 1's own LMIs, Chopra's record).
    u_max : float
        Force limit (N).
    h : float
        Simulation sub-step (s).
    designer : callable(system, theta_e, Ma (n,), normalization, lmis) → Design, optional
        Solves Theorem 1; default :func:`theorem1_design` behind a disk cache. Tests pass a
        counting mock here.
    lqr : FeedbackLaw or callable(record) → FeedbackLaw, optional
        The LQR compared against (default: tuned to u_max on each record, cached on disk).

    Attributes
    ----------
    widget : ipywidgets.VBox
        Controls, status, figure and table.
    n_solves, n_sims : int
        How many Theorem 1 solves / simulations the lab has run (the caches avoid the rest).
    last_latency : float
        Wall-clock time of the last update (s).
    design : Design
        The design of the current setting (possibly not usable).
    shown : dict
        What the figure and table currently show (setting, runs, and whether stale).
    """

    def __init__(self, system=None, *, theta_e=0.4, mu_a=5e5, ma_shape="paper", delta_fraction=1.0,
                 normalization="min_trace", lmis="exact", record="chopra", u_max=700.0, h=1e-3,
                 pga_g=0.112, designer=None, lqr=None):
        import ipywidgets as W

        self.system = _paper_building() if system is None else system
        if normalization not in NORMALIZATION_LABELS:
            raise ValueError(f"normalization must be one of {list(NORMALIZATION_LABELS)}, got {normalization!r}")
        if ma_shape not in MA_SHAPES:
            raise ValueError(f"ma_shape must be one of {list(MA_SHAPES)}, got {ma_shape!r}")
        if lmis not in LMI_LABELS:
            raise ValueError(f"lmis must be one of {list(LMI_LABELS)}, got {lmis!r}")
        if record not in RECORD_LABELS:
            raise ValueError(f"record must be one of {list(RECORD_LABELS)}, got {record!r}")
        self.u_max, self.h, self.pga_g = float(u_max), float(h), float(pga_g)
        self.designer = designer or _default_designer
        self._lqr = lqr
        self._designs = _LRU(256)
        self._runs = _LRU(512)
        self._motions = {}
        self.n_solves = self.n_sims = 0
        self.last_latency = float("nan")
        self.history = []           # (kind, latency) per update, for the benchmark
        self._busy = False
        self.last_valid = None

        style = {"description_width": "70px"}
        lay = W.Layout(width="330px")
        self.theta = [W.FloatSlider(value=0.0, min=-0.9, max=1.5, step=0.05, description=f"θ{i + 1} ({nm})",
                                    continuous_update=False, readout_format=".2f", style=style, layout=lay)
                      for i, nm in enumerate(THETA_NAMES)]
        self.link_k = W.Checkbox(value=False, description="link stiffness (θ1=θ2=θ3)", indent=False)
        self.link_c = W.Checkbox(value=False, description="link damping (θ4=θ5=θ6)", indent=False)
        self.theta_e = W.FloatSlider(value=theta_e, min=0.05, max=1.0, step=0.05, description="θ_e (box)",
                                     continuous_update=False, readout_format=".2f", style=style, layout=lay)
        self.mu_a = W.FloatLogSlider(value=mu_a, base=10, min=0, max=7, step=0.25, description="μ_a",
                                     continuous_update=False, readout_format=".3g", style=style, layout=lay)
        self.ma_shape = W.Dropdown(options=[("M_a = μ_a·I", "identity"),
                                            ("M_a = μ_a·diag(1,1,1,1e-3,1e-3,1e-3)", "paper")],
                                   value=ma_shape, description="shape", style=style, layout=lay)
        self.paper_button = W.Button(description="paper's M_a = diag(5e5,5e5,5e5,5e2,5e2,5e2)",
                                     layout=W.Layout(width="330px"))
        self.delta_fraction = W.FloatSlider(value=delta_fraction, min=0.05, max=1.0, step=0.05,
                                            description="δ / δ_max", continuous_update=False,
                                            readout_format=".2f", style=style, layout=lay)
        self.normalization = W.Dropdown(options=[(v, k) for k, v in NORMALIZATION_LABELS.items()],
                                        value=normalization, description="P", style=style, layout=lay)
        self.lmis = W.Dropdown(options=[(v, k) for k, v in LMI_LABELS.items()], value=lmis,
                               description="LMIs", style=style, layout=lay)
        self.record = W.Dropdown(options=[(v, k) for k, v in RECORD_LABELS.items()], value=record,
                                 description="record", style=style, layout=lay)
        self.status = W.HTML(layout=W.Layout(width="760px"))
        self.figure = W.HTML(layout=W.Layout(width="770px"))
        self.table = W.HTML(layout=W.Layout(width="770px"))

        for s in self.theta:
            s.observe(self._on_theta, names="value")
        for w in (self.link_k, self.link_c):
            w.observe(self._on_link, names="value")
        for w in (self.theta_e, self.mu_a, self.ma_shape, self.delta_fraction, self.normalization, self.lmis,
                  self.record):
            w.observe(self._on_change, names="value")
        self.paper_button.on_click(self._on_paper)

        plant = W.VBox([W.HTML("<b>actual building θ</b>"), *self.theta, self.link_k, self.link_c])
        design = W.VBox([W.HTML("<b>design (Theorem 1)</b>"), self.theta_e, self.mu_a, self.ma_shape,
                         self.paper_button, self.delta_fraction, self.normalization, self.lmis, self.record])
        self.widget = W.VBox([W.HBox([plant, design]), self.status, self.figure, self.table])
        self._initial = {"theta": 0.0, "theta_e": theta_e, "mu_a": mu_a, "ma_shape": ma_shape,
                         "delta_fraction": delta_fraction, "normalization": normalization, "lmis": lmis,
                         "record": record,
                         "link_k": False, "link_c": False}
        self.update()

    # ......................................................................... settings
    def set(self, **values) -> str:
        """Set several controls at once with a single update, e.g. ``lab.set(theta_e=0.2, mu_a=1e3)``.

        Keys: ``theta`` (scalar or 6 values), ``theta_e``, ``mu_a``, ``ma_shape``, ``delta_fraction``,
        ``normalization``, ``lmis``, ``record``, ``link_k``, ``link_c``. Returns the kind of update.
        """
        self._busy = True
        try:
            for key, val in values.items():
                if key == "theta":
                    for sl, v in zip(self.theta, np.broadcast_to(np.asarray(val, dtype=float), (6,))):
                        sl.value = float(v)
                elif key in ("theta_e", "mu_a", "ma_shape", "delta_fraction", "normalization", "lmis",
                             "record", "link_k", "link_c"):
                    getattr(self, key).value = val
                else:
                    raise ValueError(f"unknown control {key!r}")
        finally:
            self._busy = False
        return self.update()

    def reset(self) -> str:
        """Back to the controls' initial values (one update)."""
        return self.set(**self._initial)

    def status_text(self) -> str:
        """The status line as plain text (for printing from Python)."""
        import re
        return html.unescape(re.sub(r"<[^>]+>", "", self.status.value.replace("<br>", "\n")))

    def setting(self) -> dict:
        """The current values of every control, as plain Python numbers."""
        return {"theta": tuple(round(float(s.value), 6) for s in self.theta),
                "theta_e": round(float(self.theta_e.value), 6), "mu_a": float(f"{self.mu_a.value:.6g}"),
                "ma_shape": self.ma_shape.value, "delta_fraction": round(float(self.delta_fraction.value), 6),
                "normalization": self.normalization.value, "lmis": self.lmis.value, "record": self.record.value}

    def Ma(self, setting=None) -> tuple:
        s = setting or self.setting()
        return tuple(float(f"{s['mu_a'] * d:.6g}") for d in MA_SHAPES[s["ma_shape"]])

    # ......................................................................... callbacks
    def _on_theta(self, change):
        if self._busy:
            return
        i = self.theta.index(change["owner"])
        group = None
        if i < 3 and self.link_k.value:
            group = range(3)
        elif i >= 3 and self.link_c.value:
            group = range(3, 6)
        if group is not None:
            self._set_quietly([self.theta[j] for j in group if j != i], change["new"])
        self.update()

    def _on_link(self, change):
        if self._busy or not change["new"]:
            return
        group = range(3) if change["owner"] is self.link_k else range(3, 6)
        self._set_quietly([self.theta[j] for j in group][1:], self.theta[group[0]].value)
        self.update()

    def _on_change(self, change):
        if not self._busy:
            self.update()

    def _on_paper(self, _button=None):
        self._busy = True
        try:
            self.ma_shape.value = "paper"
            self.mu_a.value = 5e5
        finally:
            self._busy = False
        self.update()

    def _set_quietly(self, sliders, value):
        self._busy = True
        try:
            for s in sliders:
                s.value = value
        finally:
            self._busy = False

    # ......................................................................... caches
    def _motion(self, record):
        if record not in self._motions:
            self._motions[record] = el_centro(self.pga_g, record)
        return self._motions[record]

    def lqr(self, record):
        """The LQR for ``record`` (tuned once, then cached)."""
        key = ("lqr", record)
        if key not in self._motions:
            if self._lqr is None:
                if _same_system(self.system, _paper_building()):
                    law = _lqr_on_disk(record, self.u_max, self.pga_g)
                else:
                    law = LQR(self.system, self.u_max, motion=self._motion(record))
            else:
                law = self._lqr(record) if callable(self._lqr) and not isinstance(self._lqr, FeedbackLaw) else self._lqr
            self._motions[key] = law
        return self._motions[key]

    def get_design(self, theta_e, Ma, normalization, lmis="exact") -> tuple:
        """(Design, from_cache) for the design inputs; solves Theorem 1 only on a cache miss."""
        def solve():
            self.n_solves += 1
            self.status.value = (f"<span style='color:#666'>solving {LMI_LABELS[lmis]} on |θ_i| ≤ {theta_e:g} "
                                 f"({NORMALIZATION_LABELS[normalization]})…</span>")
            try:
                return self.designer(self.system, theta_e, Ma, normalization, lmis)
            except Exception as exc:  # a message in the lab, never a traceback
                return Design("inconclusive", theta_e, tuple(Ma), normalization, lmis=lmis,
                              message=f"the designer raised {type(exc).__name__}: {exc}")
        return self._designs.get_or((theta_e, tuple(Ma), normalization, lmis), solve)

    def get_run(self, kind, theta, record, law=None) -> Run:
        key = (kind, theta, record, None if law is None else law.gain.tobytes())

        def make():
            self.n_sims += 1
            return _run(self.system, law, self._motion(record), np.asarray(theta), self.u_max, self.h)
        return self._runs.get_or(key, make)[0]

    # ......................................................................... the update
    def update(self) -> str:
        """Re-solve (if needed), re-simulate (if needed) and redraw; returns the kind of update."""
        t0 = time.perf_counter()
        s = self.setting()
        Ma = self.Ma(s)
        design, hit = self.get_design(s["theta_e"], Ma, s["normalization"], s["lmis"])
        self.design = design
        kind = "cache" if hit else "solve"
        theta = s["theta"]
        base = [("no control", self.get_run("none", theta, s["record"])),
                ("LQR", self.get_run("lqr", theta, s["record"], self.lqr(s["record"])))]
        if design.usable:
            law = design.law(s["delta_fraction"], self.u_max)
            prop = self.get_run("prop", theta, s["record"], law)
            runs = base + [("robust saturation", prop)]
            self.last_valid = {"setting": s, "design": design, "runs": runs, "delta": law.gain}
            self._draw(s, design, runs, stale=None)
            self.status.value = self._status_html(s, design, prop)
        else:
            self.status.value = self._status_html(s, design, None)
            if self.last_valid is None:
                self._draw(s, design, base, stale="no certified design yet")
            else:
                lv = self.last_valid["setting"]
                note = (f"last valid result (θ_e={lv['theta_e']:g}, μ_a={lv['mu_a']:.3g}) — "
                        f"current setting is {design.status}")
                self._draw(lv, self.last_valid["design"], self.last_valid["runs"], stale=note)
        self.last_latency = time.perf_counter() - t0
        self.history.append((kind, self.last_latency))
        return kind

    def _draw(self, s, design, runs, stale):
        t = runs[0][1].t
        panels = [("drift of story 1", "d₁ (cm)", [(n, r.drift1) for n, r in runs]),
                  ("absolute acceleration of floor 3", "ẍ_a3 (m/s²)", [(n, r.acc3) for n, r in runs]),
                  ("control force", "u (N)", [(n, r.force) for n, r in runs if n != "no control"])]
        self.figure.value = svg_panels(t, panels, stale_note=stale or "")
        th = ", ".join(f"{v:g}" for v in s["theta"])
        cap = f"θ = ({th}); {RECORD_LABELS[s['record']]} scaled to {self.pga_g:g} g; u_max = {self.u_max:g} N"
        if design.usable:
            cap += f"; δ = {s['delta_fraction']:g}·δ_max = {s['delta_fraction'] * design.delta_max:.4g}"
        if stale:
            cap = f"<b style='color:#b42318'>[{html.escape(stale)}]</b> " + cap
        self.table.value = peak_table_html(runs, cap)
        self.shown = {"setting": s, "runs": runs, "stale": bool(stale)}

    def _status_html(self, s, design, prop) -> str:
        col = STATUS_COLORS.get(design.status, "#000")
        Ma = self.Ma(s)
        head = (f"<span class='robsat-status' data-status='{design.status}' style='color:{col};font-weight:bold'>"
                f"{design.status.upper()}</span> — {LMI_LABELS[s['lmis']]} on |θ_i| ≤ {s['theta_e']:g}, "
                f"M_a = diag({', '.join(f'{m:.3g}' for m in Ma)}), {NORMALIZATION_LABELS[s['normalization']]}")
        if design.usable:
            g = s["delta_fraction"] * design.delta_max * np.asarray(design.switching)
            head += (f"; δ_max = {design.delta_max:.4g}, gain ‖δ·BᵀP0‖ = {np.linalg.norm(g):.4g} N/(unit state)"
                     f" <span style='color:#666'>(solve {design.solve_time:.2f} s)</span>")
        else:
            head += f". <b>{html.escape(design.message or 'no controller')}</b>"
            head += " The plots keep the last valid result." if self.last_valid else ""
        lines = [head]
        outside = max(abs(v) for v in s["theta"]) > s["theta_e"] + 1e-12
        if outside:
            worst = max(abs(v) for v in s["theta"])
            msg = (f"<span class='robsat-outside' style='color:#b54708;font-weight:bold'>θ outside the certified box"
                   f"</span> (max|θ_i| = {worst:g} > θ_e = {s['theta_e']:g}): Theorem 1 guarantees nothing here.")
            if prop is not None:
                if prop.diverged:
                    msg += " The simulation <b>diverged</b>."
                else:
                    nc = self.get_run("none", s["theta"], s["record"])
                    msg += (f" The simulation shows: no divergence (the force is bounded and the open-loop building "
                            f"is stable); peak drift d₁ = {prop.peak_drift_cm[0]:.3f} cm (no control "
                            f"{nc.peak_drift_cm[0]:.3f} cm); in the last second of {FREE_DECAY:g} s of free decay the "
                            f"motion is {100 * prop.decay:.1f} % of its peak (no control {100 * nc.decay:.1f} %).")
            lines.append(msg)
        return "<br>".join(lines)


# ----------------------------------------------------------------------------- the kernel-free twin
def _quantize(y):
    """int16 codes and a scale so that y ≈ codes·scale (relative error ≤ 1/32767 of the peak)."""
    y = np.asarray(y, dtype=float)
    m = float(np.max(np.abs(y))) if y.size else 0.0
    scale = m / 32767 if m > 0 else 1.0
    return np.round(y / scale).astype("<i2"), scale


@cached
def twin_grid(theta_e_values=(0.1, 0.3, 0.5, 0.7), mu_a_values=(5e3, 5e4, 5e5),
              theta_cases=(("nominal", 0.0), ("θ = +0.4", 0.4), ("θ = −0.4", -0.4)),
              ma_shape="paper", normalization="min_trace", record="chopra", u_max=700.0, pga_g=0.112,
              h=1e-3, progress=True, designer=None, lmis="exact") -> dict:
    """Designs and responses over θ_e × μ_a × θ cases for the kernel-free twin (cached on disk).

    Each design uses δ = δ_max. Traces are downsampled to ``PLOT_STEP`` (quantised to int16 only
    when packed by :func:`twin_html`). ``designer`` replaces the default Theorem 1 solver (tests).

    Returns
    -------
    dict with ``t`` (M,), ``theta_e``, ``mu_a``, ``cases`` (labels), ``designs`` (list of rows of
    dicts with status, delta_max, message), ``base[c]`` (no control and LQR runs per case) and
    ``prop[i][j][c]`` (a Run or None), plus the arguments.
    """
    from tqdm.auto import tqdm

    system = _paper_building()
    motion = el_centro(pga_g, record)
    lqr = _lqr_on_disk(record, u_max, pga_g)
    shape = MA_SHAPES[ma_shape]
    base = [(_run(system, None, motion, np.full(6, th), u_max, h), _run(system, lqr, motion, np.full(6, th), u_max, h))
            for _, th in theta_cases]
    designs, prop = [], []
    bar = tqdm(total=len(theta_e_values) * len(mu_a_values), desc="twin grid", disable=not progress, leave=False)
    for te in theta_e_values:
        drow, prow = [], []
        for mu in mu_a_values:
            Ma = tuple(float(f"{mu * d:.6g}") for d in shape)
            d = (designer or _default_designer)(system, float(te), Ma, normalization, lmis)
            drow.append({"status": d.status, "delta_max": float(d.delta_max), "message": d.message,
                         "gain": float(np.linalg.norm(d.delta_max * np.asarray(d.switching))) if d.usable else float("nan")})
            prow.append([_run(system, d.law(1.0, u_max), motion, np.full(6, th), u_max, h) if d.usable else None
                         for _, th in theta_cases])
            bar.update()
        designs.append(drow)
        prop.append(prow)
    bar.close()
    return {"t": base[0][0].t, "theta_e": list(theta_e_values), "mu_a": list(mu_a_values),
            "cases": [c for c, _ in theta_cases], "case_theta": [th for _, th in theta_cases],
            "designs": designs, "base": base, "prop": prop, "ma_shape": ma_shape,
            "normalization": normalization, "lmis": lmis, "record": record}


def _pack(run):
    if run is None:
        return None
    out = {}
    for name in ("drift1", "acc3", "force"):
        q, s = _quantize(getattr(run, name))
        out[name] = [base64.b64encode(q.tobytes()).decode(), s]
    out["peaks"] = [round(float(run.peak_drift_cm[0]), 4), round(float(run.peak_acc[2]), 4), round(run.peak_force, 1)]
    return out


def _summary(i, j, c, grid):
    d = grid["designs"][i][j]
    head = f"design |θ_i| ≤ {grid['theta_e'][i]:g}, μ_a = {grid['mu_a'][j]:.3g}; plant {grid['cases'][c]}: "
    if d["status"] != "certified" or grid["prop"][i][j][c] is None:
        return head + f"{d['status'].upper()} — no controller (traces: no control, LQR)"
    p = grid["prop"][i][j][c]
    return (head + f"CERTIFIED, δ_max = {d['delta_max']:.4g}, gain ‖δ_max·BᵀP0‖ = {d['gain']:.4g}<br>"
            f"robust saturation peaks: d₁ {p.peak_drift_cm[0]:.3f} cm, "
            f"ẍ_a3 {p.peak_acc[2]:.2f} m/s², |u| {p.peak_force:.0f} N")


def twin_figure(grid, i0=None, j0=None, c0=0):
    """The plotly figure of the twin at grid indices (i0, j0, c0), with three sliders (θ_e, μ_a, θ case).

    The sliders use method "skip": :func:`twin_html` attaches the script that swaps the traces.
    """
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    nI, nJ = len(grid["theta_e"]), len(grid["mu_a"])
    i0 = min(range(nI), key=lambda i: abs(grid["theta_e"][i] - 0.4)) if i0 is None else i0
    j0 = nJ - 1 if j0 is None else j0
    t = grid["t"]
    fig = make_subplots(rows=3, cols=1, shared_xaxes=True, vertical_spacing=0.06,
                        subplot_titles=("drift of story 1", "absolute acceleration of floor 3", "control force"))
    nc, lq = grid["base"][c0]
    p = grid["prop"][i0][j0][c0]
    for row, name, unit in ((1, "drift1", "d₁ (cm)"), (2, "acc3", "ẍ_a3 (m/s²)"), (3, "force", "u (N)")):
        for label, run in (("no control", nc), ("LQR", lq), ("robust saturation", p)):
            if row == 3 and label == "no control":
                continue
            y = getattr(run, name) if run is not None else []
            fig.add_trace(go.Scatter(x=t, y=y, name=label, legendgroup=label, showlegend=row == 1,
                                     line=dict(color=_COLORS[label], width=1.2,
                                               dash={"no control": "dot", "LQR": "dash", "robust saturation": "solid"}[label])),
                          row=row, col=1)
        fig.update_yaxes(title_text=unit, row=row, col=1)
    fig.update_xaxes(title_text="time (s)", row=3, col=1)

    def slider(key, labels, active, prefix, y):
        return dict(active=active, currentvalue=dict(prefix=prefix), pad=dict(t=8, b=0), y=y, len=1.0,
                    steps=[dict(method="skip", label=lab, value=f"{key}:{k}", args=[None]) for k, lab in enumerate(labels)])
    fig.update_layout(
        height=900, margin=dict(t=110, b=10, l=70, r=20), template="plotly_white",
        title=dict(text=_summary(i0, j0, c0, grid), font=dict(size=13), x=0.01),
        legend=dict(orientation="h", yanchor="bottom", y=1.035, x=1.0, xanchor="right"),
        sliders=[slider("te", [f"{v:g}" for v in grid["theta_e"]], i0, "design box θ_e = ", -0.08),
                 slider("mu", [f"{v:.3g}" for v in grid["mu_a"]], j0, "μ_a = ", -0.19),
                 slider("th", grid["cases"], c0, "actual plant: ", -0.30)])
    fig.update_layout(height=1080, margin=dict(b=260))
    return fig


_TWIN_JS = r"""
(function () {
  var id = %(id)s, data = %(data)s;
  function dec(pair) {
    var bin = atob(pair[0]), n = bin.length / 2, out = new Array(n), s = pair[1];
    for (var k = 0; k < n; k++) {
      var v = bin.charCodeAt(2 * k) | (bin.charCodeAt(2 * k + 1) << 8);
      if (v >= 32768) v -= 65536;
      out[k] = v * s;
    }
    return out;
  }
  function wire(gd) {
    var idx = {te: data.i0, mu: data.j0, th: data.c0};
    gd.on('plotly_sliderchange', function (e) {
      var kv = String(e.step.value).split(':');
      idx[kv[0]] = parseInt(kv[1], 10);
      var b = data.base[idx.th], p = data.prop[idx.te][idx.mu][idx.th];
      var empty = [];
      var ys = [dec(b.drift1), dec(b.lqr.drift1), p ? dec(p.drift1) : empty,
                dec(b.acc3), dec(b.lqr.acc3), p ? dec(p.acc3) : empty,
                dec(b.lqr.force), p ? dec(p.force) : empty];
      Plotly.restyle(gd, {y: ys}, [0, 1, 2, 3, 4, 5, 6, 7]);
      Plotly.relayout(gd, {'title.text': data.titles[idx.te][idx.mu][idx.th]});
      gd.setAttribute('data-twin-state', idx.te + ',' + idx.mu + ',' + idx.th);
    });
    gd.setAttribute('data-twin-ready', '1');
  }
  function draw() {
    var fig = %(fig)s;
    Plotly.newPlot(id, fig.data, fig.layout, {responsive: true, displaylogo: false}).then(wire);
  }
  if (window.Plotly) { draw(); return; }
  var s = document.createElement('script');
  s.src = %(src)s;
  s.onload = draw;
  s.onerror = function () {
    document.getElementById(id).innerHTML = '<p><i>plotly.js was not found at ' + s.src +
      ': this figure is meant for the rendered book (run the live lab above in a kernel).</i></p>';
  };
  document.head.appendChild(s);
})();
"""


def twin_html(grid, plotly_src="../_static/vendor/plotly/plotly.min.js", div_id="robsat-twin") -> str:
    """Self-contained HTML for the twin: a div, the figure, the packed grid and the slider script.

    plotly.js is loaded from ``plotly_src`` (the book's vendored copy, relative to the page)
    unless the page already has ``window.Plotly``; nothing is fetched from a CDN.
    """
    fig = twin_figure(grid)
    i0, j0 = fig.layout.sliders[0].active, fig.layout.sliders[1].active
    nI, nJ, nC = len(grid["theta_e"]), len(grid["mu_a"]), len(grid["cases"])
    base = []
    for nc, lq in grid["base"]:
        b = _pack(nc)
        b["lqr"] = _pack(lq)
        base.append(b)
    data = {"i0": i0, "j0": j0, "c0": 0, "base": base,
            "prop": [[[_pack(grid["prop"][i][j][c]) for c in range(nC)] for j in range(nJ)] for i in range(nI)],
            "titles": [[[_summary(i, j, c, grid) for c in range(nC)] for j in range(nJ)] for i in range(nI)]}
    script = _TWIN_JS % {"id": json.dumps(div_id), "data": json.dumps(data, separators=(",", ":")),
                         "fig": fig.to_json(), "src": json.dumps(plotly_src)}
    return (f'<div id="{div_id}" class="robsat-twin plotly-graph-div" style="width:100%;min-height:1080px"></div>'
            f'<script type="text/javascript">{script}</script>')
