"""The interactive lab: Theorem 1 re-solved and the building re-simulated from sliders.

Two faces of one experiment, in five modules:

* :mod:`.model` — kernel-free: a :class:`Settings` (θ, θ_e, μ_a, δ/δ_max, normalisation, LMIs,
  record) becomes a :class:`LabState` (design, runs, what to show), with the caches; the
  designs (:class:`Design`, :func:`theorem1_design`) live in :mod:`.designs`.
* :mod:`.render` — the hand-written SVG panels (as Figs. 2 and 3), the peak table and the
  status line, as HTML strings.
* :mod:`.widgets` — :class:`Lab`, ipywidgets built from ``system.parameter_names`` (any K).
* :mod:`.atlas` — the design atlas: every design the controls reach, solved once into a
  read-only store on disk (``make atlas``), which the lab reads before it solves.
* :mod:`.twin` — the kernel-free twin for the rendered book: plotly sliders over the atlas's
  designs and their simulations, its script in the package data file ``twin.js``.

Homogeneity: (19)-(20) are homogeneous in (P, N_i, M_a), so under a scale-free normalisation
(``"min_trace"``) the gain δ·BᵀP0 at δ = f·δ_max depends on the *shape* of M_a only, not on
μ_a; under a bounded P (``"radius"``, LMI Lab's feasibility radius) it does. The lab prints the
gain norm so the reader can see which case they are in.

See docs/design.md for the pipeline and the numerics.

References: eqs. (3), (16), (19), (20), (25)-(27) and Figs. 2-3 of Lim, Park & Moon.
"""
from .designs import (LMI_LABELS, MA_SHAPES, NORMALIZATION_LABELS, PAPER_MA, RECORD_LABELS, STATUS_COLORS,
                      Design, DesignClass, _paper_building, delta_max_exact, lab_design, ma_shape, theorem1_design)
from .model import FREE_DECAY, PAPER_DESIGN, PLOT_STEP, LabModel, LabState, Run, Settings, simulate_run
from .render import peak_table_html, svg_panels
from .twin import TWIN_CASES, _quantize, twin_figure, twin_grid, twin_html
from .widgets import Lab

_run = simulate_run   # the name benchmarks/bench_lab.py uses

__all__ = ["Design", "Run", "Lab", "LabModel", "LabState", "Settings", "theorem1_design", "delta_max_exact",
           "simulate_run", "ma_shape", "MA_SHAPES", "NORMALIZATION_LABELS", "LMI_LABELS", "RECORD_LABELS",
           "STATUS_COLORS", "FREE_DECAY", "PLOT_STEP", "twin_grid", "twin_figure", "twin_html", "svg_panels",
           "peak_table_html", "PAPER_MA", "PAPER_DESIGN", "DesignClass", "lab_design", "AtlasGrid", "build_atlas",
           "lookup", "TWIN_CASES"]


def __getattr__(name):
    # the atlas is imported when first asked for, so `python -m robsat_lib.lab.atlas` runs it once
    if name in ("AtlasGrid", "build_atlas", "lookup"):
        from . import atlas
        return getattr(atlas, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
