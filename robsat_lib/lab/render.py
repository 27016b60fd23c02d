"""The lab's rendering: hand-written SVG panels, the peak table and the status line, as HTML strings.

Pure functions of a :class:`~robsat_lib.lab.model.LabState` (or of plain arrays): no plotting
library and no widgets, about two milliseconds per redraw (path coordinates are written as
integers in tenths of a pixel), and the strings render in JupyterLab, Voilà, nbval and the saved
widget state of the static book alike.

See docs/design.md for the pipeline and the numerics.
"""
from __future__ import annotations

import html
import re

import numpy as np

from ..reporting import _SUPERSCRIPT   # the one table of superscript digits
from .designs import LMI_LABELS, NORMALIZATION_LABELS, RECORD_LABELS, STATUS_COLORS
from .model import FREE_DECAY, LabState

__all__ = ["svg_panels", "peak_table_html", "figure_svg", "table_html", "status_html", "plain_text",
           "duration_text", "mu_a_note_html"]

_COLORS = {"no control": "#8a8a8a", "LQR": "#1f77b4", "robust saturation": "#d62728"}
_DASH = {"no control": "2,3", "LQR": "7,4", "robust saturation": ""}


def _nice_ticks(lo, hi, n=5):
    if not np.isfinite(lo) or not np.isfinite(hi) or hi <= lo:
        lo, hi = (lo - 1, lo + 1) if np.isfinite(lo) else (-1, 1)
    raw = (hi - lo) / n
    mag = 10 ** np.floor(np.log10(raw))
    step = mag * min((m for m in (1, 2, 2.5, 5, 10) if m * mag >= raw), default=10)
    return np.arange(np.ceil(lo / step) * step, hi + 0.5 * step, step), step


def readable(v: float, digits: int = 4) -> str:
    """A number for people: "34 320", "0.0317", "5·10⁵" (no e-notation; thin no-break spaces).

    At most ``digits`` significant digits (trailing zeros dropped); 10⁻³ ≤ |v| < 10⁷ prints
    positionally (thousands grouped), anything else as mantissa·10ᵏ.
    """
    v = float(v)
    if not np.isfinite(v):
        return "∞" if v > 0 else ("−∞" if v < 0 else "NaN")
    if v == 0:
        return "0"
    mant, exp = f"{v:.{digits - 1}e}".split("e")
    exp = int(exp)
    if -3 <= exp < 7:
        text = f"{float(f'{v:.{digits}g}'):,.{max(0, digits - 1 - exp)}f}".replace(",", "\u202f")
        text = text.rstrip("0").rstrip(".") if "." in text else text
    else:
        mant = mant.rstrip("0").rstrip(".")
        text = ("" if mant in ("1", "-1") else mant + "·") + "10" + str(exp).translate(_SUPERSCRIPT)
        text = ("−" + text[1:]) if mant == "-1" else text
    return text.replace("-", "−")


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
            # coordinates in tenths of a pixel, as integers (scale(0.1) below): the 0.1 px of "%.1f"
            # at less than half the formatting time, which is most of a redraw
            tenths = np.rint(pts * 10).astype(np.int64).ravel().tolist()
            path = "M" + (("L%d,%d" * len(pts)) % tuple(tenths))[1:] if len(pts) else ""
            dash = ",".join(str(10 * int(v)) for v in _DASH.get(name, "").split(",") if v)
            out.append(f'<path d="{path}" transform="scale(0.1)" fill="none" stroke="{_COLORS.get(name, "#000")}" '
                       f'stroke-width="11" stroke-dasharray="{dash}" data-series="{html.escape(name)}"/>')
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


def figure_svg(state: LabState) -> str:
    """The three panels of Figs. 2-3 (drift of story 1, absolute acceleration of floor 3, force)."""
    runs = state.runs
    panels = [("drift of story 1", "d₁ (cm)", [(n, r.drift1) for n, r in runs]),
              ("absolute acceleration of floor 3", "ẍₐ₃ (m/s²)", [(n, r.acc3) for n, r in runs]),
              ("control force", "u (N)", [(n, r.force) for n, r in runs if n != "no control"])]
    return svg_panels(runs[0][1].t, panels, stale_note=state.stale)


def table_html(state: LabState, pga_g: float, u_max: float) -> str:
    """The peak table of what is shown, with a caption naming θ, the record, u_max and δ."""
    s, design = state.shown, state.shown_design
    th = ", ".join(f"{v:g}" for v in s.theta)
    cap = f"θ = ({th}); {RECORD_LABELS[s.record]} scaled to {pga_g:g}\u00a0g; uₘₐₓ = {u_max:g}\u00a0N"
    if design.usable:
        cap += f"; δ = {s.delta_fraction:g}·δₘₐₓ = {readable(s.delta_fraction * design.delta_max, 3)}"
    if state.stale:
        cap = f"<b style='color:#b42318'>[{html.escape(state.stale)}]</b> " + cap
    return peak_table_html(state.runs, cap)


def solving_html(theta_e, normalization, lmis) -> str:
    """The status line while Theorem 1 is being solved."""
    return (f"<span style='color:#666'>solving {LMI_LABELS[lmis]} on |θᵢ| ≤ {theta_e:g} "
            f"({NORMALIZATION_LABELS[normalization]})…</span>")


def duration_text(seconds: float) -> str:
    """A wall-clock duration for the status line: "0.8 ms", "12 ms", "2.41 s"."""
    ms = 1e3 * float(seconds)
    if ms < 10:
        return f"{ms:.1f} ms"
    return f"{ms:.0f} ms" if ms < 1000 else f"{seconds:.2f} s"


def _timing_html(elapsed, kind, new_sims) -> str:
    """What the last update cost, as the kernel measured it (see :meth:`Lab.update`)."""
    # "solve": the model asked its designer (which solves, or reads the disk cache); "cache": it had it
    what = {"solve": "design not in memory", "cache": "design from memory"}.get(kind, f"design: {kind}")
    sims = ("runs from memory" if not new_sims else
            f"{new_sims} new simulation{'s' if new_sims != 1 else ''}")
    return (f"<span class='robsat-timing' style='color:#666'>updated in {duration_text(elapsed)} "
            f"({what}, {sims})</span>")


def status_html(state: LabState, Ma, *, elapsed=None, new_sims=None, notes=()) -> str:
    """The status line: verdict, design, δ_max and gain; a warning when θ leaves the certified box.

    Parameters
    ----------
    state : LabState
    Ma : sequence of float (n,)    the diagonal of M_a, as shown
    elapsed : float, optional      wall-clock time of the update (s), measured in the kernel
    new_sims : int, optional       how many simulations that update ran
    notes : sequence of str        plain-text notes about the controls (e.g. a clamped value),
                                   one line each, under the verdict
    """
    s, design, prop = state.settings, state.design, state.proposed
    col = STATUS_COLORS.get(design.status, "#000")
    head = (f"<span class='robsat-status' data-status='{design.status}' style='color:{col};font-weight:bold'>"
            f"{design.status.upper()}</span> — {LMI_LABELS[s.lmis]} on |θᵢ| ≤ {s.theta_e:g}, "
            f"Mₐ = diag({', '.join(readable(m, 3) for m in Ma)}), {NORMALIZATION_LABELS[s.normalization]}")
    if design.usable:
        g = s.delta_fraction * design.delta_max * np.asarray(design.switching)
        head += (f"; δₘₐₓ = {readable(design.delta_max, 3)}, gain ‖δ·BᵀP₀‖ = {readable(np.linalg.norm(g), 3)}"
                 " N/(unit state)"
                 f" <span style='color:#666'>(LMIs solved in {design.solve_time:.2f} s"
                 f"{', read from the design atlas' if design.source == 'atlas' else ''})</span>")
    else:
        head += f". <b>{html.escape(design.message or 'no controller')}</b>"
        head += " The plots keep the last valid result." if state.kept_last_valid else ""
    if elapsed is not None:
        head += " · " + _timing_html(elapsed, state.kind, new_sims)
    lines = [head]
    lines += [f"<span class='robsat-clamped' style='color:#b54708;font-weight:bold'>{html.escape(n)}</span>"
              for n in notes]
    worst = max(abs(v) for v in s.theta)
    if worst > s.theta_e + 1e-12:
        msg = (f"<span class='robsat-outside' style='color:#b54708;font-weight:bold'>θ outside the certified box"
               f"</span> (max|θᵢ| = {worst:g} > θₑ = {s.theta_e:g}): Theorem 1 guarantees nothing here.")
        if prop is not None:
            if prop.diverged:
                msg += " The simulation <b>diverged</b>."
            else:
                nc = state.no_control
                msg += (f" The simulation shows: no divergence (the force is bounded and the open-loop building "
                        f"is stable); peak drift d₁ = {prop.peak_drift_cm[0]:.3f} cm (no control "
                        f"{nc.peak_drift_cm[0]:.3f} cm); in the last second of {FREE_DECAY:g} s of free decay the "
                        f"motion is {100 * prop.decay:.1f} % of its peak (no control {100 * nc.decay:.1f} %).")
        lines.append(msg)
    return "<br>".join(lines)


#: Why μ_a cannot change a design under the scale-free normalisation (see :func:`mu_a_note_html`).
MU_A_NOTE = ("μₐ cannot change this design. With the scale-free P the LMIs are homogeneous in (P, Nᵢ, Mₐ) "
             "and are solved for Mₐ/‖Mₐ‖: multiplying μₐ by c multiplies P by c and divides δₘₐₓ by c, "
             "and nothing else — the verdict, the gain δ·BᵀP₀ at a given δ/δₘₐₓ, the law (16) and the plots "
             "stay the same, up to rounding. Only the shape of Mₐ acts here; with the bounded P, μₐ does.")


def mu_a_note_html(normalization: str) -> str:
    """The note shown under the controls when μ_a cannot change the design, else ""."""
    if normalization != "min_trace":
        return ""
    return (f"<div class='robsat-mu-note' style='color:#555;font-size:90%;line-height:1.35'>"
            f"<b>Note:</b> {html.escape(MU_A_NOTE)}</div>")


def plain_text(markup: str) -> str:
    """An HTML status line as plain text (tags dropped, ``<br>`` as newlines)."""
    return html.unescape(re.sub(r"<[^>]+>", "", markup.replace("<br>", "\n")))
