"""The lab's kernel-free twin for the rendered book: plotly sliders over the design atlas.

:func:`twin_grid` reads the designs from the design atlas (:mod:`.atlas`, building the few
classes it needs if they are missing) at the lab's full slider resolution — every θ_e of the
slider (0.4 included), every μ_a (with the paper's 5e5), both sets of LMIs — for the scale-free
normalisation and the paper's shape of M_a, and simulates each distinct law on a few plants
(cached on disk). Under that normalisation the law does not depend on μ_a (the homogeneity of
(19)/(25)), so one simulation per (θ_e, LMIs) serves all 30 μ_a; moving μ_a changes δ_max and P,
not the traces. :func:`twin_figure` is the plotly figure, opening on the paper's design (θ_e = 0.4,
M_a = diag(5e5 ×3, 5e2 ×3), Remark 2's LMIs: :func:`robsat_lib.synthesis.paper_design`);
:func:`twin_html` packs the grid (int16 traces) with the slider script ``twin.js`` (package data),
which also flags a plant outside the design box. plotly.js comes from the book's vendored copy,
so the page works offline.

See docs/design.md for the pipeline and the numerics.
"""
from __future__ import annotations

import base64
import json
import warnings
from importlib import resources

import numpy as np

from .. import synthesis
from ..cache import cached
from ..ground import el_centro
from ..paper import FIG3_THETA, PGA_G, THETA_E, U_MAX
from .designs import LMI_LABELS, PAPER_MU_A, THETA_E_SLIDER, _lqr_on_disk, _paper_building, default_designer
from .designs import ma_shape as ma_shape_of
from .model import Settings, simulate_run
from .render import _COLORS, readable

__all__ = ["twin_grid", "twin_figure", "twin_html", "outside_flags", "TWIN_CASES"]

#: the plants of the twin: the nominal building, Table 4's ±0.4 on every θ_i and Fig. 3's mix
TWIN_CASES = (("nominal", (0.0,) * 6), ("all θᵢ = +0.4", (0.4,) * 6), ("all θᵢ = −0.4", (-0.4,) * 6),
              ("Fig. 3", tuple(FIG3_THETA)))
_LMI_SHORT = {"exact": "Theorem 1's LMIs (13), (15), (19)", "relaxed": "Remark 2's LMIs (25)-(27)"}
_GAIN_RTOL = 1e-9    # two gains this close give the same simulation to rounding: one run serves both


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


def _ensure_atlas(theta_e, mu_a, lmis, ma_shape, normalization, progress):
    """Build the atlas classes the twin reads (skipped when present); solve live if that fails."""
    from .atlas import AtlasBuildError, AtlasGrid, build_atlas
    grid = AtlasGrid(theta_e, mu_a, shapes=(ma_shape,), normalizations=(normalization,), lmis=tuple(lmis))
    try:
        build_atlas(grid=grid, progress=progress, desc="twin's atlas", leave=False)
    except (AtlasBuildError, OSError) as exc:   # the designer below then solves what is missing
        warnings.warn(f"the design atlas could not be built ({exc}); the twin solves its designs live")


@cached
def twin_grid(theta_e_values=None, mu_a_values=None, lmis_values=("exact", "relaxed"), theta_cases=TWIN_CASES,
              ma_shape="paper", normalization="min_trace", record="chopra", u_max=U_MAX, pga_g=PGA_G,
              h=1e-3, progress=True, designer=None) -> dict:
    """Designs and responses for the kernel-free twin (cached on disk).

    Parameters
    ----------
    theta_e_values, mu_a_values : sequence of float, optional
        Default: every value of the lab's θ_e slider and the atlas's μ_a (the μ_a slider and the
        paper's 5e5).
    lmis_values : sequence of {"exact", "relaxed"}
    theta_cases : sequence of (label, θ)
        The plants; θ a number (every θ_i) or K numbers.
    ma_shape, normalization, record, u_max (N), pga_g (g), h (s) :
        The lab's settings; each design uses δ = δ_max.
    designer : callable, optional
        Replaces the atlas-backed :func:`~robsat_lib.lab.designs.default_designer` (tests); then
        no atlas is built.

    Returns
    -------
    dict with ``t`` (M,), ``theta_e``, ``mu_a``, ``lmis``, ``cases``, ``case_theta`` (K-vectors),
    ``designs[i][l][j]`` (dicts: status, delta_max, gain, message, source), ``law[i][l][j]`` (index
    of the run list ``prop[i][l]`` that the design drives, or −1 without a controller),
    ``prop[i][l][g][c]`` (Runs), ``base[c]`` (no control and LQR runs per case), plus the
    arguments.
    """
    from tqdm.auto import tqdm

    from .atlas import AtlasGrid, slider_values
    theta_e_values = tuple(slider_values(THETA_E_SLIDER) if theta_e_values is None else theta_e_values)
    mu_a_values = tuple(AtlasGrid.lab().mu_a if mu_a_values is None else mu_a_values)
    lmis_values = tuple(lmis_values)
    for lm in lmis_values:
        if lm not in LMI_LABELS:
            raise ValueError(f"lmis_values must hold values of {list(LMI_LABELS)}, got {lm!r}")
    system = _paper_building()
    cases = [(str(c), tuple(float(v) for v in np.broadcast_to(np.asarray(th, dtype=float), (system.K,))))
             for c, th in theta_cases]
    if designer is None:
        _ensure_atlas(theta_e_values, mu_a_values, lmis_values, ma_shape, normalization, progress)
    design_of = designer or default_designer
    motion = el_centro(pga_g, record)
    lqr = _lqr_on_disk(record, u_max, pga_g)

    def run(law, th):   # every law here is built for u_max: simulate checks that they agree
        return simulate_run(system, law, motion, np.asarray(th), u_max, h)
    base = [(run(None, th), run(lqr, th)) for _, th in cases]
    designs, laws, prop = [], [], []
    bar = tqdm(total=len(theta_e_values) * len(lmis_values), desc="twin", disable=not progress, leave=False)
    for te in theta_e_values:
        drow, lrow, prow = [], [], []
        for lm in lmis_values:
            dcol, lcol, gains, runs = [], [], [], []
            for mu in mu_a_values:
                Ma = Settings(theta_e=te, mu_a=mu, ma_shape=ma_shape, normalization=normalization, lmis=lm).Ma(system.n)
                d = design_of(system, float(te), Ma, normalization, lm)
                gain = d.delta_max * np.asarray(d.switching) if d.usable else None
                dcol.append({"status": d.status, "delta_max": float(d.delta_max), "message": d.message,
                             "gain": float(np.linalg.norm(gain)) if gain is not None else float("nan"),
                             "source": d.source})
                if gain is None:
                    lcol.append(-1)
                    continue
                g = next((k for k, other in enumerate(gains)
                          if np.allclose(gain, other, rtol=_GAIN_RTOL, atol=0)), None)
                if g is None:
                    g = len(gains)
                    gains.append(gain)
                    runs.append([run(d.law(1.0, u_max), th) for _, th in cases])
                lcol.append(g)
            drow.append(dcol)
            lrow.append(lcol)
            prow.append(runs)
            bar.update()
        designs.append(drow)
        laws.append(lrow)
        prop.append(prow)
    bar.close()
    return {"t": base[0][0].t, "theta_e": list(theta_e_values), "mu_a": list(mu_a_values), "lmis": list(lmis_values),
            "cases": [c for c, _ in cases], "case_theta": [list(th) for _, th in cases],
            "designs": designs, "law": laws, "base": base, "prop": prop, "ma_shape": ma_shape,
            "normalization": normalization, "record": record, "u_max": float(u_max)}


def _pack(run):
    if run is None:
        return None
    out = {}
    for name in ("drift1", "acc3", "force"):
        q, s = _quantize(getattr(run, name))
        out[name] = [base64.b64encode(q.tobytes()).decode(), s]
    out["peaks"] = [f"{run.peak_drift_cm[0]:.3f}", f"{run.peak_acc[2]:.2f}", f"{run.peak_force:.0f}"]
    return out


def _opening(grid) -> tuple:
    """Indices (i, j, l, c) of the paper's design — θ_e = 0.4, μ_a = 5e5, Remark 2's LMIs — or the
    nearest the grid has, on the nominal plant."""
    def near(values, target):
        return min(range(len(values)), key=lambda k: abs(np.log(values[k] / target)))
    lm = grid["lmis"]
    return (near(grid["theta_e"], THETA_E), near(grid["mu_a"], PAPER_MU_A),
            lm.index(synthesis.PAPER_LMIS) if synthesis.PAPER_LMIS in lm else 0, 0)


def outside_flags(grid) -> list:
    """``flags[i][c]``: the flag text when plant c leaves the box |θ_i| ≤ θ_e[i], else ""."""
    out = []
    for te in grid["theta_e"]:
        row = []
        for th in grid["case_theta"]:
            m = float(np.max(np.abs(th)))
            row.append(f"plant outside the design box: max|θᵢ| = {m:g} > θₑ = {te:g}, so Theorem 1 "
                       "guarantees nothing here" if m > te * (1 + 1e-12) else "")
        out.append(row)
    return out


def _labels(grid) -> dict:
    """The pieces the title is made of (also used by ``twin.js``): pre-formatted text."""
    status = [[[[d["status"], readable(d["delta_max"], 3), readable(d["gain"], 3)] for d in col] for col in row]
              for row in grid["designs"]]
    shape = "the paper's shape of Mₐ" if grid["ma_shape"] == "paper" else f"Mₐ shape {grid['ma_shape']}"
    cases = [c if len(set(th)) == 1 else f"{c}, θ = ({', '.join(f'{v:+g}' for v in th)})"
             for c, th in zip(grid["cases"], grid["case_theta"])]
    return {"te": [f"{v:g}" for v in grid["theta_e"]], "mu": [readable(v, 3) for v in grid["mu_a"]], "shape": shape,
            "lmis": [_LMI_SHORT.get(k, k) for k in grid["lmis"]], "cases": cases,
            "designs": status, "outside": outside_flags(grid)}


def _title(lab, i, j, l, c, peaks) -> str:
    """The figure's title for indices (i, j, l, c); ``twin.js`` builds the same text in the browser."""
    st, dm, gain = lab["designs"][i][l][j]
    text = (f"design |θᵢ| ≤ {lab['te'][i]}, μₐ = {lab['mu'][j]} ({lab['shape']}), {lab['lmis'][l]}; "
            f"plant: {lab['cases'][c]}")
    flag = lab["outside"][i][c]
    if flag:
        text += f"<br><span style='color:#b42318'><b>⚠ {flag}</b></span>"
    if st != "certified" or peaks is None:
        return text + f"<br>{st.upper()}: no controller (traces: no control, LQR)"
    return (text + f"<br>CERTIFIED, δₘₐₓ = {dm}, gain ‖δₘₐₓ·BᵀP₀‖ = {gain}<br>robust saturation peaks: "
            f"d₁ {peaks[0]} cm, ẍₐ₃ {peaks[1]} m/s², |u| {peaks[2]} N")


def _prop_run(grid, i, j, l, c):
    g = grid["law"][i][l][j]
    return None if g < 0 else grid["prop"][i][l][g][c]


def twin_figure(grid, i0=None, j0=None, l0=None, c0=None):
    """The plotly figure of the twin at grid indices (θ_e i0, μ_a j0, LMIs l0, plant c0), with four
    sliders; by default at the paper's design on the nominal plant.

    The sliders use method "skip": :func:`twin_html` attaches the script that swaps the traces.
    """
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    o = _opening(grid)
    i0, j0, l0, c0 = (o[k] if v is None else v for k, v in enumerate((i0, j0, l0, c0)))
    t = grid["t"]
    fig = make_subplots(rows=3, cols=1, shared_xaxes=True, vertical_spacing=0.06,
                        subplot_titles=("drift of story 1", "absolute acceleration of floor 3", "control force"))
    nc, lq = grid["base"][c0]
    p = _prop_run(grid, i0, j0, l0, c0)
    for row, name, unit in ((1, "drift1", "d₁ (cm)"), (2, "acc3", "ẍₐ₃ (m/s²)"), (3, "force", "u (N)")):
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
    lab = _labels(grid)

    def slider(key, labels, active, prefix, y, x=0.0, length=1.0):
        return dict(active=active, currentvalue=dict(prefix=prefix), pad=dict(t=8, b=0), y=y, x=x, len=length,
                    font=dict(size=10),
                    steps=[dict(method="skip", label=lb, value=f"{key}:{k}", args=[None]) for k, lb in enumerate(labels)])
    peaks = _pack(p)["peaks"] if p is not None else None
    fig.update_layout(
        height=1240, margin=dict(t=160, b=380, l=70, r=20), template="plotly_white",
        title=dict(text=_title(lab, i0, j0, l0, c0, peaks), font=dict(size=12), x=0.01, y=0.99, yanchor="top"),
        legend=dict(orientation="h", yanchor="bottom", y=1.02, x=1.0, xanchor="right"),
        sliders=[slider("te", lab["te"], i0, "design box θₑ = ", -0.07),
                 slider("mu", lab["mu"], j0, "μₐ = ", -0.16),
                 slider("lm", ["Theorem 1", "Remark 2 (paper)"] if grid["lmis"] == ["exact", "relaxed"]
                        else lab["lmis"], l0, "LMIs: ", -0.25, x=0.08, length=0.5),
                 slider("th", list(grid["cases"]), c0, "actual plant: ", -0.34, x=0.04, length=0.86)])
    return fig


def twin_html(grid, plotly_src="../_static/vendor/plotly/plotly.min.js", div_id="robsat-twin") -> str:
    """Self-contained HTML for the twin: a div, the figure, the packed grid and the slider script.

    plotly.js is loaded from ``plotly_src`` (the book's vendored copy, relative to the page)
    unless the page already has ``window.Plotly``; nothing is fetched from a CDN.
    """
    fig = twin_figure(grid)
    i0, j0, l0, c0 = (s.active for s in fig.layout.sliders)
    base = []
    for nc, lq in grid["base"]:
        b = _pack(nc)
        b["lqr"] = _pack(lq)
        base.append(b)
    data = {"i0": i0, "j0": j0, "l0": l0, "c0": c0, "base": base, "law": grid["law"],
            "prop": [[[[_pack(r) for r in runs] for runs in col] for col in row] for row in grid["prop"]],
            "labels": _labels(grid)}
    script = _twin_js() % {"id": json.dumps(div_id), "data": json.dumps(data, separators=(",", ":"), ensure_ascii=False),
                           "fig": fig.to_json(), "src": json.dumps(plotly_src)}
    return (f'<div id="{div_id}" class="robsat-twin plotly-graph-div" style="width:100%;min-height:1240px"></div>'
            f'<script type="text/javascript">{script}</script>')
