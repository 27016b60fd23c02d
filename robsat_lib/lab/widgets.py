"""The live lab: ipywidgets that drive a :class:`~robsat_lib.lab.model.LabModel`.

One θ slider per uncertain parameter, built from ``system.parameter_names`` (so any K
works), the design controls of Theorem 1 (θ_e, μ_a and the shape of M_a, δ/δ_max, the
normalisation of P, the LMIs, the record), and three outputs: the status line, the SVG
figure and the peak table (:mod:`.render`). Each change is one :meth:`Lab.update`: the
model re-solves and re-simulates only what it has not seen, and the status line says how long
the update took in the kernel. Each slider has a box beside it for typing a value: ipywidgets
clamps a typed value to the slider's range without a word, so the lab reads the box itself and
says when it clamps. A button resets the design to the paper's, and a note under the controls
says when μ_a cannot change the design (the scale-free normalisation).

See docs/design.md for the pipeline and the numerics.
"""
from __future__ import annotations

import functools
import math
import time
from types import SimpleNamespace

import numpy as np

from ..paper import PGA_G, U_MAX
from . import render
from .designs import (DELTA_FRACTION_SLIDER, LMI_LABELS, MU_A_SLIDER, NORMALIZATION_LABELS, RECORD_LABELS,
                      THETA_E_SLIDER, THETA_SLIDER)
from .model import PAPER_DESIGN, LabModel, Settings

__all__ = ["Lab", "build_controls", "link_groups", "slider_range"]

_CONTROLS = ("theta_e", "mu_a", "ma_shape", "delta_fraction", "normalization", "lmis", "record", "link_k", "link_c")


def link_groups(names) -> tuple:
    """Indices of the stiffness (``k…``) and of the damping (``c…``) parameters: what "link" ties together."""
    return tuple([i for i, nm in enumerate(names) if nm.startswith(p)] for p in ("k", "c"))


def slider_range(slider) -> tuple:
    """(lowest, highest) value of an ipywidgets slider (a log slider's bounds are exponents)."""
    if hasattr(slider, "base"):
        return slider.base ** slider.min, slider.base ** slider.max
    return slider.min, slider.max


def build_controls(W, names, groups, s: Settings) -> SimpleNamespace:
    """The widgets (``W`` is ipywidgets) for parameters ``names``, set to ``s`` (θ sliders start at 0).

    Every slider has ``readout=False`` and a ``FloatText`` box beside it (``boxes``: slider → box)
    where a value can be typed; :class:`Lab` keeps the two in step.
    """
    style, lay = {"description_width": "70px"}, W.Layout(width="250px")
    boxes = {}

    def slider(cls=W.FloatSlider, **kw):
        sl = cls(continuous_update=False, readout=False, style=style, layout=lay, **kw)
        boxes[sl] = W.FloatText(value=sl.value, layout=W.Layout(width="80px"),
                                tooltip=f"type a value ({' … '.join(f'{v:g}' for v in slider_range(sl))})")
        return sl

    def menu(labels, value, description):
        return W.Dropdown(options=[(v, k) for k, v in labels.items()], value=value, description=description,
                          style=style, layout=W.Layout(width="330px"))

    def link(what, group):
        eq = "=".join(f"θ{i + 1}" for i in group)
        return W.Checkbox(value=False, description=f"link {what} ({eq})", indent=False, disabled=len(group) < 2)
    P = PAPER_DESIGN
    paper = (f"θ_e = {P['theta_e']:g}, M_a = {P['mu_a']:.3g}·diag(1,1,1,1e-3,1e-3,1e-3), δ = δ_max, "
             f"{NORMALIZATION_LABELS[P['normalization']]}, {LMI_LABELS[P['lmis']]}")
    return SimpleNamespace(
        theta=[slider(value=0.0, **THETA_SLIDER, description=f"θ{i + 1} ({nm})")
               for i, nm in enumerate(names)],
        link_k=link("stiffness", groups[0]), link_c=link("damping", groups[1]),
        theta_e=slider(value=s.theta_e, **THETA_E_SLIDER, description="θₑ (box)"),
        mu_a=slider(W.FloatLogSlider, value=s.mu_a, **MU_A_SLIDER, description="μₐ"),
        ma_shape=menu({"identity": "Mₐ = μₐ·I", "paper": "Mₐ = μₐ·diag(1 ×3, 10⁻³ ×3)"}, s.ma_shape,
                      "shape"),
        paper_button=W.Button(description="paper's Mₐ = diag(5·10⁵ ×3, 500 ×3)",
                              layout=W.Layout(width="330px")),
        delta_fraction=slider(value=s.delta_fraction, **DELTA_FRACTION_SLIDER, description="δ / δₘₐₓ"),
        normalization=menu(NORMALIZATION_LABELS, s.normalization, "P"), lmis=menu(LMI_LABELS, s.lmis, "LMIs"),
        record=menu(RECORD_LABELS, s.record, "record"),
        paper_design_button=W.Button(description="Reset to the paper's design", layout=W.Layout(width="330px"),
                                     tooltip=f"{paper} (the building θ and the record stay)"),
        boxes=boxes, mu_note=W.HTML(layout=W.Layout(width="760px")),
        status=W.HTML(layout=W.Layout(width="760px")), figure=W.HTML(layout=W.Layout(width="770px")),
        table=W.HTML(layout=W.Layout(width="770px")))


def _from_model(name):
    return property(lambda self: getattr(self.model, name), doc=f"The model's ``{name}``.")


class Lab:
    """The ipywidgets lab. Build it, display ``lab.widget``, move the sliders or type in their boxes.

    Parameters
    ----------
    system : AffineSystem, optional
        Default: the paper's building, :func:`~robsat_lib.building.three_story`.
    theta_e, mu_a, ma_shape, delta_fraction, normalization, lmis, record :
        Initial values of the controls (defaults: the paper's box θ_e = 0.4 and M_a, δ = δ_max,
        the scale-free normalisation, Theorem 1's own LMIs — faster than the paper's Remark 2,
        which :meth:`reset_to_paper` selects —, Chopra's record).
    u_max, h, pga_g, designer, lqr :
        Passed to :class:`~robsat_lib.lab.model.LabModel` (force limit in N, sub-step in s, PGA in
        g, the Theorem 1 solver — tests pass a counting mock —, the LQR compared against).

    Attributes
    ----------
    widget : ipywidgets.VBox      controls, μ_a note, status, figure and table
    model : LabModel              the caches; ``n_solves``, ``n_sims``, ``system``, … are the model's
    state : LabState              what is shown now; ``design`` is ``state.design``
    shown : dict                  the shown setting (as a dict), runs, and whether stale
    boxes : dict                  slider → the FloatText beside it
    last_latency : float          wall-clock time of the last update (s); ``history`` has (kind, s) per update
    last_update : float           the time the status line shows: the update up to the status line (s)
    notes : list of str           the notes of the last status line (clamped values)
    """

    system, u_max, h, pga_g, designer = (_from_model(n) for n in ("system", "u_max", "h", "pga_g", "designer"))
    n_solves, n_sims, last_valid = (_from_model(n) for n in ("n_solves", "n_sims", "last_valid"))
    _designs, _runs, _motion, lqr = (_from_model(n) for n in ("designs", "runs", "motion", "lqr"))
    get_design, get_run = _from_model("get_design"), _from_model("get_run")

    def __init__(self, system=None, *, theta_e=0.4, mu_a=5e5, ma_shape="paper", delta_fraction=1.0,
                 normalization="min_trace", lmis="exact", record="chopra", u_max=U_MAX, h=1e-3,
                 pga_g=PGA_G, designer=None, lqr=None):
        import ipywidgets as W

        self.model = LabModel(system, u_max=u_max, h=h, pga_g=pga_g, designer=designer, lqr=lqr)
        names = self.model.system.parameter_names
        start = Settings((0.0,) * len(names), theta_e, mu_a, ma_shape, delta_fraction, normalization, lmis, record)
        self._groups = link_groups(names)
        self.__dict__.update(vars(build_controls(W, names, self._groups, start)))
        self.last_latency = self.last_update = float("nan")
        self.history, self.notes, self._pending, self._busy, self._syncing = [], [], [], False, 0
        for sl, box in self.boxes.items():   # first observers: a box follows its slider before any update
            sl.observe(functools.partial(self._sync_box, box), names="value")
            box.observe(functools.partial(self._on_typed, sl), names="value")
        for s in self.theta:
            s.observe(self._on_theta, names="value")
        for w in (self.link_k, self.link_c):
            w.observe(self._on_link, names="value")
        for name in _CONTROLS[:7]:
            getattr(self, name).observe(self._on_change, names="value")
        self.normalization.observe(self._show_mu_note, names="value")
        self.paper_button.on_click(self._on_paper)
        self.paper_design_button.on_click(lambda _button: self.reset_to_paper())
        row = lambda sl: W.HBox([sl, self.boxes[sl]]).add_class("robsat-entry")  # noqa: E731
        plant = W.VBox([W.HTML("<b>actual building θ</b>"), *map(row, self.theta), self.link_k, self.link_c])
        design = W.VBox([W.HTML("<b>design (Theorem 1)</b>"), row(self.theta_e), row(self.mu_a), self.ma_shape,
                         self.paper_button, row(self.delta_fraction), self.normalization, self.lmis, self.record,
                         self.paper_design_button])
        self.widget = W.VBox([W.HBox([plant, design]), self.mu_note, self.status, self.figure, self.table])
        self._initial = {"theta": 0.0, "theta_e": theta_e, "mu_a": mu_a, "ma_shape": ma_shape,
                         "delta_fraction": delta_fraction, "normalization": normalization, "lmis": lmis,
                         "record": record, "link_k": False, "link_c": False}
        self._show_mu_note()
        self.update()

    # ......................................................................... settings
    def set(self, **values) -> str:
        """Set several controls at once with a single update, e.g. ``lab.set(theta_e=0.2, mu_a=1e3)``.

        Keys: ``theta`` (scalar or K values), ``theta_e``, ``mu_a``, ``ma_shape``, ``delta_fraction``,
        ``normalization``, ``lmis``, ``record``, ``link_k``, ``link_c``. A value outside a slider's
        range is clamped to it, with a note in the status line, as a typed one. Returns the kind of
        update.
        """
        unknown = sorted(set(values) - {"theta", *_CONTROLS})
        if unknown:
            raise ValueError(f"unknown control {unknown[0]!r}")
        self._busy = True
        try:
            for key, val in values.items():
                if key == "theta":
                    for sl, v in zip(self.theta, np.broadcast_to(np.asarray(val, dtype=float), (len(self.theta),))):
                        sl.value = self._clamped(sl, float(v))
                else:
                    w = getattr(self, key)
                    w.value = self._clamped(w, float(val)) if w in self.boxes else val
        finally:
            self._busy = False
        return self.update()

    def reset(self) -> str:
        """Back to the controls' initial values (one update)."""
        return self.set(**self._initial)

    def reset_to_paper(self) -> str:
        """The design controls to *the paper's design* (:data:`~robsat_lib.lab.model.PAPER_DESIGN`:
        θ_e = 0.4, M_a = diag(5e5, 5e5, 5e5, 5e2, 5e2, 5e2), δ = δ_max, the smallest-trace P, Remark 2's
        LMIs), in one update; the building θ and the record stay. What the button does."""
        return self.set(**PAPER_DESIGN)

    def settings(self) -> Settings:
        """The current values of every control."""
        return Settings(tuple(s.value for s in self.theta), self.theta_e.value, self.mu_a.value, self.ma_shape.value,
                        self.delta_fraction.value, self.normalization.value, self.lmis.value, self.record.value)

    def setting(self) -> dict:
        """The current values of every control, as a dict of plain Python numbers."""
        return self.settings().as_dict()

    def Ma(self, setting=None) -> tuple:
        """Diagonal of M_a for ``setting`` (a Settings or its dict; default the current one)."""
        s = self.settings() if setting is None else setting
        return (Settings(**s) if isinstance(s, dict) else s).Ma(self.system.n)

    def status_text(self) -> str:
        """The status line as plain text (for printing from Python)."""
        return render.plain_text(self.status.value)

    # ......................................................................... the update
    def update(self) -> str:
        """Re-solve (if needed), re-simulate (if needed) and redraw; returns the kind of update.

        The status line ends with the time this took in the kernel (``last_update``: the design,
        the simulations and the figure and table, everything but the status line itself) and with
        what it needed (a design from memory or not — then the designer solved it or read it from
        disk —, how many new simulations).
        """
        t0, sims = time.perf_counter(), self.model.n_sims
        solving = lambda *design: setattr(self.status, "value", render.solving_html(*design))  # noqa: E731
        state = self.state = self.model.evaluate(self.settings(), on_solve=solving)
        self.design = state.design
        self.figure.value = render.figure_svg(state)
        self.table.value = render.table_html(state, self.pga_g, self.u_max)
        self.last_update, self._new_sims = time.perf_counter() - t0, self.model.n_sims - sims
        self._render_status()
        self.shown = {"setting": state.shown.as_dict(), "runs": list(state.runs), "stale": bool(state.stale)}
        self.last_latency = time.perf_counter() - t0
        self.history.append((state.kind, self.last_latency))
        return state.kind

    def _render_status(self):
        self.notes, self._pending = self._pending, []
        self.status.value = render.status_html(self.state, self.Ma(self.state.settings), elapsed=self.last_update,
                                               new_sims=self._new_sims, notes=self.notes)

    def _show_mu_note(self, _change=None):
        self.mu_note.value = render.mu_a_note_html(self.normalization.value)

    # ......................................................................... typed values
    def _clamped(self, slider, value: float) -> float:
        """``value`` clamped to the slider's range; a note for the status line when it had to be."""
        lo, hi = slider_range(slider)
        name = slider.description
        if not math.isfinite(value):
            self._pending.append(f"{name}: {value} is not a number; kept {slider.value:g}.")
            return slider.value
        out = min(max(value, lo), hi)
        if out != value:
            self._pending.append(f"{name}: {render.readable(value)} is outside the slider's range "
                                 f"{render.readable(lo)} … {render.readable(hi)}; set to {render.readable(out)}.")
        return out

    def _sync_box(self, box, change):
        self._syncing += 1
        try:
            box.value = change["new"]
        finally:
            self._syncing -= 1

    def _on_typed(self, slider, change):
        if self._syncing:
            return
        value = self._clamped(slider, float(change["new"]))
        if value != change["new"]:
            self._sync_box(self.boxes[slider], {"new": value})
        if value != slider.value:
            slider.value = value          # the slider's own callbacks update the lab
        elif self._pending:
            self._render_status()         # nothing changed but the note: say it

    # ......................................................................... callbacks
    def _on_theta(self, change):
        if self._busy:
            return
        i = self.theta.index(change["owner"])
        for group, box in zip(self._groups, (self.link_k, self.link_c)):
            if i in group and box.value:
                self._set_quietly([self.theta[j] for j in group if j != i], change["new"])
        self.update()

    def _on_link(self, change):
        if self._busy or not change["new"]:
            return
        group = self._groups[0] if change["owner"] is self.link_k else self._groups[1]
        self._set_quietly([self.theta[j] for j in group[1:]], self.theta[group[0]].value)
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
