"""The closed loop of Theorem 1 as a block diagram: building, fixed gain, saturation.

The ground acceleration ẍ_g drives the building ẋ = A(θ)x + Bu + Eẍ_g (eq. (9), θ uncertain
in the box (3)); the full state x is fed back through the fixed row δBᵀP0 and a saturation at
±u_max, and the force u = −sat(δBᵀP0x) of eq. (16) acts back on the building through B. The
picture is drawn with matplotlib patches and arrows, so it needs no image file.

References
----------
Lim, Park & Moon, eqs. (9), (10) and (16).
"""
from __future__ import annotations

import numpy as np

__all__ = ["draw_loop"]


def _box(ax, xy, w, h, text, fc, fontsize=9):
    from matplotlib.patches import FancyBboxPatch

    x, y = xy
    ax.add_patch(FancyBboxPatch((x - w / 2, y - h / 2), w, h, boxstyle="round,pad=0.02,rounding_size=0.05",
                                fc=fc, ec="k", lw=1.2))
    ax.text(x, y, text, ha="center", va="center", fontsize=fontsize)


def _three(v: float) -> str:
    """Three significant digits without an exponent in the usual range (1234.5 → "1230")."""
    return f"{float(f'{v:.3g}'):g}" if 1e-3 <= abs(v) < 1e6 else f"{v:.3g}"


def _arrow(ax, points, text=None, text_xy=None, ha="center"):
    """A polyline from points[0] to points[-1] with an arrowhead at the end."""
    pts = np.asarray(points, float)
    if len(pts) > 2:
        ax.plot(pts[:-1, 0], pts[:-1, 1], color="k", lw=1.2)
    ax.annotate("", xy=pts[-1], xytext=pts[-2], arrowprops=dict(arrowstyle="-|>", color="k", lw=1.2))
    if text is not None:
        ax.text(*text_xy, text, ha=ha, va="center", fontsize=9)


def draw_loop(ax=None, *, u_max: float = 700.0, delta=None):
    """Draw the closed loop of the fixed-gain saturation law (16) around the uncertain building.

    Parameters
    ----------
    ax : matplotlib Axes, optional
        Where to draw; a new figure (7.5 × 3.2 in) when None. The axes are switched off.
    u_max : float
        Force limit (N) written in the saturation block, > 0.
    delta : float, optional
        The slope δ > 0, written in the gain block when given (e.g. the design's δ_max).

    Returns
    -------
    matplotlib.axes.Axes

    Raises
    ------
    ValueError
        Naming ``u_max`` or ``delta`` when it is not a finite positive number.
    """
    import matplotlib.pyplot as plt

    u = float(u_max)
    if not (np.isfinite(u) and u > 0):
        raise ValueError(f"u_max must be a finite positive force (N), got {u_max!r}")
    if delta is not None:
        d = float(delta)
        if not (np.isfinite(d) and d > 0):
            raise ValueError(f"delta must be a finite positive slope, got {delta!r}")
    if ax is None:
        _, ax = plt.subplots(figsize=(7.5, 3.2))

    # the forward path (top): ground motion → building → state
    bx, by, bw, bh = 5.0, 3.0, 3.6, 1.3
    _box(ax, (bx, by), bw, bh, "building (9)\nẋ = A(θ)x + Bu + Eẍ_g\nθ uncertain: θ̲ ≤ θ ≤ θ̄", "#dbe9f6")
    _arrow(ax, [(0.4, by + 0.3), (bx - bw / 2, by + 0.3)], "ground motion ẍ_g", (0.4, by + 0.65), ha="left")
    _arrow(ax, [(bx + bw / 2, by), (9.6, by)], "state x", (8.55, by + 0.3))
    # the feedback path (bottom): state → gain → saturation → force
    gx, sx, fy = 8.0, 4.2, 0.9
    gain_text = "gain δBᵀP₀\n(fixed row)" if delta is None else f"gain δBᵀP₀\nδ = {_three(float(delta))}"
    _box(ax, (gx, fy), 1.8, 0.95, gain_text, "#fdebd3")
    _box(ax, (sx, fy - 0.1), 2.5, 1.15, f"saturation\n±u_max = ±{_three(u)} N", "#e3f1dc")
    # a small sat icon at the top of the saturation block
    ix, iy = sx, fy + 0.3
    ax.plot([ix - 0.22, ix - 0.08, ix + 0.08, ix + 0.22], [iy - 0.1, iy - 0.1, iy + 0.1, iy + 0.1],
            color="0.25", lw=1)
    _arrow(ax, [(9.0, by), (9.0, fy), (gx + 0.9, fy)])
    _arrow(ax, [(gx - 0.9, fy), (sx + 1.25, fy)], "δBᵀP₀x", (6.3, fy + 0.3))
    _arrow(ax, [(sx - 1.25, fy), (1.9, fy), (1.9, by - 0.3), (bx - bw / 2, by - 0.3)],
           "u = −sat(δBᵀP₀x)", (1.95, fy + 0.8), ha="left")
    ax.set_xlim(0, 10)
    ax.set_ylim(0, 4.2)
    ax.set_aspect("equal")
    ax.set_axis_off()
    ax.set_title("the closed loop of (16): a fixed row and a saturation, no θ in the controller", fontsize=10)
    return ax
