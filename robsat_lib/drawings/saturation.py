"""The saturation characteristic of the fixed-gain law (16): u = −sat_{u_max}(δ s), s = BᵀP0 x.

One picture for chapter 5: the force against the switching variable s = BᵀP0x, for one or
more slopes δ. Each curve is a line of slope −δ through the origin, clipped at ±u_max; the
linear zone |s| ≤ u_max/δ is shaded, so the reader sees what δ does: a steeper slope
(larger δ) narrows the zone in which the law is linear, and the law tends to the bang–bang
law (12) with P(θ) = P0 as δ → ∞.

References
----------
Lim, Park & Moon, eq. (16) (the law) and eq. (17) (β(x) = sat(δs)/(δs)).
"""
from __future__ import annotations

import numpy as np

__all__ = ["draw_saturation", "saturation_force"]


def _check_deltas(delta) -> np.ndarray:
    d = np.atleast_1d(np.asarray(delta, dtype=float))
    if d.ndim != 1 or d.size == 0 or not np.all(np.isfinite(d)) or np.any(d <= 0):
        raise ValueError(f"delta must be one or more finite positive slopes, got {delta!r}")
    return d


def _check_u_max(u_max) -> float:
    u = float(u_max)
    if not (np.isfinite(u) and u > 0):
        raise ValueError(f"u_max must be a finite positive force (N), got {u_max!r}")
    return u


def saturation_force(s, delta: float, u_max: float = 700.0) -> np.ndarray:
    """The force of (16) for the switching variable ``s`` = BᵀP0x: u = −clip(δ s, −u_max, u_max).

    Parameters
    ----------
    s : array_like
        Values of BᵀP0x (units of P0 times state).
    delta : float
        Slope δ > 0 of (16).
    u_max : float
        Force limit (N), > 0.

    Raises
    ------
    ValueError
        Naming ``delta`` or ``u_max`` when it is not a finite positive number.
    """
    if np.ndim(delta) != 0:
        raise ValueError(f"delta must be a single finite positive slope here, got {delta!r}")
    (d,) = _check_deltas(delta)
    u = _check_u_max(u_max)
    return -np.clip(d * np.asarray(s, dtype=float), -u, u)


def _fmt(v: float) -> str:
    """Three significant digits without an exponent in the usual range (1234.5 → "1230")."""
    return f"{float(f'{v:.3g}'):g}" if 1e-3 <= abs(v) < 1e6 else f"{v:.3g}"


def draw_saturation(delta, u_max: float = 700.0, *, labels=None, s_max=None, ax=None):
    """Draw u = −sat_{u_max}(δ s) against s = BᵀP0x for one or more slopes δ.

    Parameters
    ----------
    delta : float or sequence of float
        The slopes δ > 0 to draw (e.g. δ_max and δ_max/4), one curve and one shaded linear
        zone |s| ≤ u_max/δ each.
    u_max : float
        Force limit (N), > 0.
    labels : sequence of str, optional
        A name per δ for the legend (e.g. ``["δ_max", "δ_max/4"]``); the legend always shows
        the value of δ and the half-width u_max/δ of the linear zone as well.
    s_max : float, optional
        Half-width of the s axis; default 2.5 times the widest linear zone.
    ax : matplotlib Axes, optional
        Where to draw; a new figure (6.5 × 3.4 in) when None. The legend goes inside the
        axes, in the lower-left quadrant that the curves never enter.

    Returns
    -------
    matplotlib.axes.Axes

    Raises
    ------
    ValueError
        Naming ``delta``, ``u_max``, ``labels`` or ``s_max`` when it is not of the form above.

    References
    ----------
    Eq. (16) of Lim, Park & Moon.
    """
    import matplotlib.pyplot as plt

    d = _check_deltas(delta)
    u = _check_u_max(u_max)
    if labels is None:
        labels = [f"δ{k + 1}" if d.size > 1 else "δ" for k in range(d.size)]
    labels = [str(x) for x in labels]
    if len(labels) != d.size:
        raise ValueError(f"labels must name each of the {d.size} slopes in delta, got {len(labels)} labels")
    zone = u / d                                               # half-width of the linear zone in s
    if s_max is None:
        s_max = 2.5 * zone.max()
    s_max = float(s_max)
    if not (np.isfinite(s_max) and s_max > 0):
        raise ValueError(f"s_max must be a finite positive half-width of the s axis, got {s_max!r}")
    if ax is None:
        _, ax = plt.subplots(figsize=(6.5, 3.4))

    s = np.linspace(-s_max, s_max, 801)
    order = np.argsort(-zone)                                  # widest zone first, so narrow ones stay visible
    for rank, k in enumerate(order):
        colour = f"C{k}"
        ax.axvspan(-zone[k], zone[k], color=colour, alpha=0.12 + 0.06 * rank, lw=0)
        ax.plot(s, -np.clip(d[k] * s, -u, u), color=colour, lw=2,
                label=f"{labels[k]} = {_fmt(d[k])}: linear for |s| ≤ {_fmt(zone[k])}")
        # the slope, marked on the linear part: a short tangent label at half the zone
        s0 = 0.5 * zone[k]
        ax.annotate(f"slope −{labels[k]}", xy=(s0, -d[k] * s0), xytext=(8, 8 if rank % 2 else -16),
                    textcoords="offset points", fontsize=9, color=colour)
    ax.axhline(0, color="k", lw=0.5)
    ax.axvline(0, color="k", lw=0.5)
    for level in (u, -u):
        ax.axhline(level, color="0.4", lw=0.8, ls=":")
    ax.text(-s_max, 1.06 * u, f" +u_max = {_fmt(u)} N", va="bottom", ha="left", fontsize=9, color="0.3")
    ax.text(s_max, -1.06 * u, f"−u_max = −{_fmt(u)} N ", va="top", ha="right", fontsize=9, color="0.3")
    ax.set_xlim(-s_max, s_max)
    ax.set_ylim(-1.35 * u, 1.35 * u)
    ax.set(xlabel="s = BᵀP₀x", ylabel="force u (N)", title="u = −sat(δ s): the linear zone |s| ≤ u_max/δ shaded")
    # inside, in the quadrant the curves never enter (s < 0 gives u ≥ 0): the plot keeps the
    # figure's whole width and the legend the figure's font size
    ax.legend(loc="lower left", fontsize=9, framealpha=0.9)
    return ax
