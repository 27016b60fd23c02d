"""The shear building with its active brace, shaken at the ground (after Fig. 1 of Lim, Park & Moon).

:func:`draw_building` draws an n-story shear building from an :class:`~robsat_lib.building.AffineSystem`:
the floor masses m_j, each story's spring k_j and damper c_j, the actuator (an active brace) in the
story that the input vector B acts on, its force u, the ground acceleration ẍ_g and the floor
displacements x_1 … x_n relative to the ground. Every number on the picture is read back from the
model's matrices (k_j = −m_j·[A_j]_{n+j, j} for the j-th stiffness matrix, c_j likewise from the
damping matrices), so the drawing cannot disagree with the model it is drawn from.
Only matplotlib patches and lines are used; no image files.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["draw_building", "story_values"]


def story_values(system) -> dict:
    """Masses (kg), stiffnesses (N/m), dampings (N·s/m) and actuator story of a shear building.

    Recovered from the matrices of ``system`` (an :class:`~robsat_lib.building.AffineSystem` made by
    :func:`~robsat_lib.building.shear_building`): θ_j scales k_j, θ_{n+j} scales c_j, and the spring
    of story j pulls floor j back with −k_j/m_j per metre of its own displacement.

    Returns
    -------
    dict with keys ``masses``, ``stiffnesses``, ``dampings`` (arrays of length n) and
    ``actuator_story`` (1-based).

    Raises
    ------
    ValueError
        When ``system`` is not a shear building with masses and 2n parameters.
    """
    from robsat_lib.building import AffineSystem

    if not isinstance(system, AffineSystem):
        raise ValueError(f"system must be an AffineSystem (e.g. rs.three_story()), got {type(system).__name__}")
    n = int(system.n_dof)
    if system.masses is None or system.n != 2 * n or system.K != 2 * n:
        raise ValueError("system must be a shear building from shear_building(): masses and 2·n_dof "
                         f"parameters, got n = {system.n}, K = {system.K}, n_dof = {n}")
    m = np.asarray(system.masses, dtype=float)
    k = np.array([-m[j] * system.A_i[j][n + j, j] for j in range(n)])
    c = np.array([-m[j] * system.A_i[n + j][n + j, n + j] for j in range(n)])
    pushed = np.flatnonzero(system.B[n:] > 0)
    if not (np.all(k > 0) and np.all(c >= 0)) or pushed.size == 0:
        raise ValueError("system must be a shear building from shear_building() with an actuator")
    return {"masses": m, "stiffnesses": k, "dampings": c, "actuator_story": int(pushed[0]) + 1}


def _zigzag(ax, x, y0, y1, width=0.22, turns=5, **kw):
    """A vertical spring from (x, y0) to (x, y1)."""
    lead = 0.18 * (y1 - y0)
    ys = np.linspace(y0 + lead, y1 - lead, 2 * turns + 1)
    xs = x + width / 2 * np.array([0] + [(-1) ** i for i in range(1, 2 * turns)] + [0])
    ax.plot(np.r_[x, xs, x], np.r_[y0, ys, y1], **kw)


def _dashpot(ax, x, y0, y1, width=0.26, **kw):
    """A vertical viscous damper from (x, y0) to (x, y1): a cylinder and a piston."""
    from matplotlib.patches import Polygon

    ym = 0.5 * (y0 + y1)
    h = 0.22 * (y1 - y0)
    ax.plot([x, x], [y0, ym - h], **kw)
    ax.add_patch(Polygon([(x - width / 2, ym + h), (x - width / 2, ym - h), (x + width / 2, ym - h),
                          (x + width / 2, ym + h)], closed=False, fill=False, **kw))
    ax.plot([x - 0.38 * width, x + 0.38 * width], [ym + 0.3 * h] * 2, **kw)
    ax.plot([x, x], [ym + 0.3 * h, y1], **kw)


def draw_building(system=None, ax=None, *, u_max: float = 700.0, pga_g: float | None = 0.112,
                  fontsize: float = 8.5):
    """Draw the shear building of ``system`` with its active brace and the ground motion; return the Axes.

    Parameters
    ----------
    system : AffineSystem, optional
        A building from :func:`~robsat_lib.building.shear_building`; default ``three_story()``, the paper's.
    ax : matplotlib Axes, optional
        Where to draw; default a new figure of 6.6 × 4.6 in.
    u_max : float
        The actuator's force limit (N) written beside u; must be positive and finite.
    pga_g : float or None
        Peak ground acceleration (in g) written beside ẍ_g; None writes none.
    fontsize : float
        Size of the labels (points).

    Raises
    ------
    ValueError
        For a ``system`` that is not a shear building, an ``ax`` that is not a matplotlib Axes, or a
        ``u_max``, ``pga_g`` or ``fontsize`` that is not positive and finite; the message names the argument.
    """
    import matplotlib.pyplot as plt
    from matplotlib.axes import Axes
    from matplotlib.patches import FancyArrowPatch, Polygon, Rectangle

    from robsat_lib.building import three_story

    if system is None:
        system = three_story()
    vals = story_values(system)
    if ax is not None and not isinstance(ax, Axes):
        raise ValueError(f"ax must be a matplotlib Axes or None, got {type(ax).__name__}")
    for name, v in (("u_max", u_max), ("pga_g", pga_g), ("fontsize", fontsize)):
        if name == "pga_g" and v is None:
            continue
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            raise ValueError(f"{name} must be a positive finite number, got {v!r}")
    if ax is None:
        _, ax = plt.subplots(figsize=(6.6, 4.6))

    n = len(vals["masses"])
    s_act = vals["actuator_story"]
    x0, x1 = 0.0, 4.0                    # column lines
    slab, story = 0.34, 1.25             # slab thickness, story height
    col = dict(color="0.15", lw=1.2)
    fs = fontsize

    # ground, hatched
    ax.add_patch(Rectangle((x0 - 0.6, -0.35), x1 - x0 + 1.2, 0.35, facecolor="0.85", edgecolor="0.3",
                           hatch="///", lw=1))
    tops = [0.0]
    for j in range(n):
        yb = tops[-1]                    # top of the slab (or ground) below
        yt = yb + story                  # underside of floor j+1
        # columns: the story's lateral stiffness
        ax.plot([x0, x0], [yb, yt], **col)
        ax.plot([x1, x1], [yb, yt], **col)
        _zigzag(ax, 1.05, yb, yt, color="C0", lw=1.3)
        _dashpot(ax, 1.75, yb, yt, color="C2", lw=1.3)
        k_kn, c_kn = vals["stiffnesses"][j] / 1e3, vals["dampings"][j] / 1e3
        ax.text(x0 - 0.2, yb + 0.5 * story, f"$k_{j + 1}$ = {k_kn:.4g} kN/m\n$c_{j + 1}$ = {c_kn:.4g} kN·s/m",
                ha="right", va="center", fontsize=fs)
        if j + 1 == s_act:               # the active brace: a diagonal with the actuator on it
            a, b = np.array([x1 - 0.15, yb]), np.array([2.45, yt])
            ax.plot(*np.c_[a, b], color="C3", lw=1.6)
            mid, d = 0.5 * (a + b), (b - a) / np.linalg.norm(b - a)
            nrm = np.array([-d[1], d[0]])
            hw, hl = 0.14, 0.32
            box = [mid - hl * d - hw * nrm, mid + hl * d - hw * nrm, mid + hl * d + hw * nrm,
                   mid - hl * d + hw * nrm]
            ax.add_patch(Polygon(box, closed=True, facecolor="mistyrose", edgecolor="C3", lw=1.4, zorder=3))
            # beside the box, on the side towards the ground: the other side runs into the column
            tip = mid + 0.3 * nrm
            ax.text(tip[0], tip[1], "actuator", color="C3", fontsize=fs - 0.5, ha="right", va="top")
        # floor slab: the lumped mass
        ax.add_patch(Rectangle((x0 - 0.25, yt), x1 - x0 + 0.5, slab, facecolor="0.35", edgecolor="0.1",
                               zorder=2))
        ax.text(0.5 * (x0 + x1), yt + slab / 2, f"$m_{j + 1}$ = {vals['masses'][j]:.4g} kg", color="w",
                ha="center", va="center", fontsize=fs, zorder=4)
        # displacement of floor j+1 relative to the ground
        yc = yt + slab / 2
        ax.add_patch(FancyArrowPatch((x1 + 0.35, yc), (x1 + 1.15, yc), arrowstyle="-|>", mutation_scale=10,
                                     color="0.1", lw=1))
        ax.text(x1 + 1.22, yc, f"$x_{j + 1}$", ha="left", va="center", fontsize=fs + 1)
        tops.append(yt + slab)
        if j + 1 == s_act:               # the actuator's force acts on the floor above it
            ax.add_patch(FancyArrowPatch((x0 - 0.25 - 1.0, yc - 0.05), (x0 - 0.27, yc - 0.05),
                                         arrowstyle="-|>", mutation_scale=12, color="C3", lw=1.8, zorder=5))
            # right-aligned, clear of the slab that the arrow pushes
            ax.text(x0 - 0.4, yc + 0.1, f"$u$, $|u| \\leq$ {u_max:g} N", color="C3", ha="right", va="bottom",
                    fontsize=fs)
    # reference line for the displacements: the ground's position
    ax.plot([x1 + 0.35] * 2, [0.0, tops[-1]], color="0.5", lw=0.8, ls="--")
    # ground motion
    yg = -0.62
    ax.add_patch(FancyArrowPatch((0.6, yg), (3.4, yg), arrowstyle="<|-|>", mutation_scale=12, color="C1",
                                 lw=1.8))
    label = r"ground acceleration $\ddot x_g(t)$"
    if pga_g is not None:
        label += f" (peak {pga_g:g} g)"
    ax.text(2.0, yg - 0.12, label, color="C1", ha="center", va="top", fontsize=fs)

    ax.set_xlim(-3.1, x1 + 1.9)
    ax.set_ylim(-1.15, tops[-1] + 0.2)
    ax.set_aspect("equal")
    ax.axis("off")
    return ax
