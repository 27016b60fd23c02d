"""The live lab: ipywidgets that drive a :class:`~robsat_lib.lab.model.LabModel`.

One θ slider per uncertain parameter, built from ``system.parameter_names`` (so any K
works), the design controls of Theorem 1 (θ_e, μ_a and the shape of M_a, δ/δ_max, the
normalisation of P, the LMIs, the record), and three outputs: the status line, the SVG
figure and the peak table (:mod:`.render`). Each change is one :meth:`Lab.update`: the
model re-solves and re-simulates only what it has not seen.

See docs/design.md for the pipeline and the numerics.
"""
from __future__ import annotations

import time
from types import SimpleNamespace

import numpy as np

from ..paper import PGA_G, U_MAX
from . import render
from .designs import (DELTA_FRACTION_SLIDER, LMI_LABELS, MU_A_SLIDER, NORMALIZATION_LABELS, RECORD_LABELS,
                      THETA_E_SLIDER, THETA_SLIDER)
from .model import LabModel, Settings

__all__ = ["Lab", "build_controls", "link_groups"]

_CONTROLS = ("theta_e", "mu_a", "ma_shape", "delta_fraction", "normalization", "lmis", "record", "link_k", "link_c")


def link_groups(names) -> tuple:
    """Indices of the stiffness (``k…``) and of the damping (``c…``) parameters: what "link" ties together."""
    return tuple([i for i, nm in enumerate(names) if nm.startswith(p)] for p in ("k", "c"))


def build_controls(W, names, groups, s: Settings) -> SimpleNamespace:
    """The widgets (``W`` is ipywidgets) for parameters ``names``, set to ``s`` (θ sliders start at 0)."""
    style, lay = {"description_width": "70px"}, W.Layout(width="330px")

    def slider(cls=W.FloatSlider, fmt=".2f", **kw):
        return cls(continuous_update=False, readout_format=fmt, style=style, layout=lay, **kw)

    def menu(labels, value, description):
        return W.Dropdown(options=[(v, k) for k, v in labels.items()], value=value, description=description,
                          style=style, layout=lay)

    def link(what, group):
        eq = "=".join(f"θ{i + 1}" for i in group)
        return W.Checkbox(value=False, description=f"link {what} ({eq})", indent=False, disabled=len(group) < 2)
    return SimpleNamespace(
        theta=[slider(value=0.0, **THETA_SLIDER, description=f"θ{i + 1} ({nm})")
               for i, nm in enumerate(names)],
        link_k=link("stiffness", groups[0]), link_c=link("damping", groups[1]),
        theta_e=slider(value=s.theta_e, **THETA_E_SLIDER, description="θ_e (box)"),
        mu_a=slider(W.FloatLogSlider, ".3g", value=s.mu_a, **MU_A_SLIDER, description="μ_a"),
        ma_shape=menu({"identity": "M_a = μ_a·I", "paper": "M_a = μ_a·diag(1,1,1,1e-3,1e-3,1e-3)"}, s.ma_shape,
                      "shape"),
        paper_button=W.Button(description="paper's M_a = diag(5e5,5e5,5e5,5e2,5e2,5e2)",
                              layout=W.Layout(width="330px")),
        delta_fraction=slider(value=s.delta_fraction, **DELTA_FRACTION_SLIDER, description="δ / δ_max"),
        normalization=menu(NORMALIZATION_LABELS, s.normalization, "P"), lmis=menu(LMI_LABELS, s.lmis, "LMIs"),
        record=menu(RECORD_LABELS, s.record, "record"),
        status=W.HTML(layout=W.Layout(width="760px")), figure=W.HTML(layout=W.Layout(width="770px")),
        table=W.HTML(layout=W.Layout(width="770px")))


def _from_model(name):
    return property(lambda self: getattr(self.model, name), doc=f"The model's ``{name}``.")


class Lab:
    """The ipywidgets lab. Build it, display ``lab.widget``, move the sliders.

    Parameters
    ----------
    system : AffineSystem, optional
        Default: the paper's building, :func:`~robsat_lib.building.three_story`.
    theta_e, mu_a, ma_shape, delta_fraction, normalization, lmis, record :
        Initial values of the controls (defaults: the paper's design, θ_e = 0.4 and its M_a,
        δ = δ_max, the scale-free normalisation, Theorem 1's own LMIs, Chopra's record).
    u_max, h, pga_g, designer, lqr :
        Passed to :class:`~robsat_lib.lab.model.LabModel` (force limit in N, sub-step in s, PGA in
        g, the Theorem 1 solver — tests pass a counting mock —, the LQR compared against).

    Attributes
    ----------
    widget : ipywidgets.VBox      controls, status, figure and table
    model : LabModel              the caches; ``n_solves``, ``n_sims``, ``system``, … are the model's
    state : LabState              what is shown now; ``design`` is ``state.design``
    shown : dict                  the shown setting (as a dict), runs, and whether stale
    last_latency : float          wall-clock time of the last update (s); ``history`` has (kind, s) per update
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
        self.last_latency, self.history, self._busy = float("nan"), [], False
        for s in self.theta:
            s.observe(self._on_theta, names="value")
        for w in (self.link_k, self.link_c):
            w.observe(self._on_link, names="value")
        for name in _CONTROLS[:7]:
            getattr(self, name).observe(self._on_change, names="value")
        self.paper_button.on_click(self._on_paper)
        plant = W.VBox([W.HTML("<b>actual building θ</b>"), *self.theta, self.link_k, self.link_c])
        design = W.VBox([W.HTML("<b>design (Theorem 1)</b>"), self.theta_e, self.mu_a, self.ma_shape,
                         self.paper_button, self.delta_fraction, self.normalization, self.lmis, self.record])
        self.widget = W.VBox([W.HBox([plant, design]), self.status, self.figure, self.table])
        self._initial = {"theta": 0.0, "theta_e": theta_e, "mu_a": mu_a, "ma_shape": ma_shape,
                         "delta_fraction": delta_fraction, "normalization": normalization, "lmis": lmis,
                         "record": record, "link_k": False, "link_c": False}
        self.update()

    # ......................................................................... settings
    def set(self, **values) -> str:
        """Set several controls at once with a single update, e.g. ``lab.set(theta_e=0.2, mu_a=1e3)``.

        Keys: ``theta`` (scalar or K values), ``theta_e``, ``mu_a``, ``ma_shape``, ``delta_fraction``,
        ``normalization``, ``lmis``, ``record``, ``link_k``, ``link_c``. Returns the kind of update.
        """
        unknown = sorted(set(values) - {"theta", *_CONTROLS})
        if unknown:
            raise ValueError(f"unknown control {unknown[0]!r}")
        self._busy = True
        try:
            for key, val in values.items():
                if key == "theta":
                    for sl, v in zip(self.theta, np.broadcast_to(np.asarray(val, dtype=float), (len(self.theta),))):
                        sl.value = float(v)
                else:
                    getattr(self, key).value = val
        finally:
            self._busy = False
        return self.update()

    def reset(self) -> str:
        """Back to the controls' initial values (one update)."""
        return self.set(**self._initial)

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
        """Re-solve (if needed), re-simulate (if needed) and redraw; returns the kind of update."""
        t0 = time.perf_counter()
        solving = lambda *design: setattr(self.status, "value", render.solving_html(*design))  # noqa: E731
        state = self.state = self.model.evaluate(self.settings(), on_solve=solving)
        self.design = state.design
        self.figure.value = render.figure_svg(state)
        self.table.value = render.table_html(state, self.pga_g, self.u_max)
        self.status.value = render.status_html(state, self.Ma(state.settings))
        self.shown = {"setting": state.shown.as_dict(), "runs": list(state.runs), "stale": bool(state.stale)}
        self.last_latency = time.perf_counter() - t0
        self.history.append((state.kind, self.last_latency))
        return state.kind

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
