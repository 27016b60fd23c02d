"""The lab's kernel-free twin for the rendered book: plotly sliders over a precomputed grid.

:func:`twin_grid` computes designs and responses over θ_e × μ_a × a few θ cases at build time
(cached on disk); :func:`twin_figure` is the plotly figure; :func:`twin_html` packs the grid
(int16 traces) with the slider script ``twin.js`` (package data), loading plotly.js from the
book's vendored copy, so the page works offline.

See docs/design.md for the pipeline and the numerics.
"""
from __future__ import annotations

import base64
import json
from importlib import resources

import numpy as np

from ..paper import PGA_G, U_MAX
from ..cache import cached
from ..ground import el_centro
from .designs import _lqr_on_disk, _paper_building, default_designer
from .designs import ma_shape as ma_shape_of
from .model import simulate_run
from .render import _COLORS

__all__ = ["twin_grid", "twin_figure", "twin_html"]


def _twin_js() -> str:
    """The slider script template (package data ``twin.js``), without its leading comment."""
    text = resources.files(__package__).joinpath("twin.js").read_text(encoding="utf-8")
    return text.split("*/\n", 1)[1] if text.startswith("/*") else text


def _quantize(y):
    """int16 codes and a scale so that y ≈ codes·scale (relative error ≤ 1/32767 of the peak)."""
    y = np.asarray(y, dtype=float)
    m = float(np.max(np.abs(y))) if y.size else 0.0
    scale = m / 32767 if m > 0 else 1.0
    return np.round(y / scale).astype("<i2"), scale


@cached
def twin_grid(theta_e_values=(0.1, 0.3, 0.5, 0.7), mu_a_values=(5e3, 5e4, 5e5),
              theta_cases=(("nominal", 0.0), ("θ = +0.4", 0.4), ("θ = −0.4", -0.4)),
              ma_shape="paper", normalization="min_trace", record="chopra", u_max=U_MAX, pga_g=PGA_G,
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
    shape = ma_shape_of(ma_shape, system.n)

    def run(law, th):   # every law here is built for u_max: simulate checks that they agree
        return simulate_run(system, law, motion, np.full(system.K, th), u_max, h)
    base = [(run(None, th), run(lqr, th)) for _, th in theta_cases]
    designs, prop = [], []
    bar = tqdm(total=len(theta_e_values) * len(mu_a_values), desc="twin grid", disable=not progress, leave=False)
    for te in theta_e_values:
        drow, prow = [], []
        for mu in mu_a_values:
            Ma = tuple(float(f"{mu * d:.6g}") for d in shape)
            d = (designer or default_designer)(system, float(te), Ma, normalization, lmis)
            drow.append({"status": d.status, "delta_max": float(d.delta_max), "message": d.message,
                         "gain": float(np.linalg.norm(d.delta_max * np.asarray(d.switching))) if d.usable else float("nan")})
            prow.append([run(d.law(1.0, u_max), th) if d.usable else None for _, th in theta_cases])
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
    script = _twin_js() % {"id": json.dumps(div_id), "data": json.dumps(data, separators=(",", ":")),
                         "fig": fig.to_json(), "src": json.dumps(plotly_src)}
    return (f'<div id="{div_id}" class="robsat-twin plotly-graph-div" style="width:100%;min-height:1080px"></div>'
            f'<script type="text/javascript">{script}</script>')
