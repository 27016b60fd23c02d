"""The interactive lab (robsat_lib.lab): widgets driven from Python, caches, messages, the twin.

Theorem 1 is replaced by a counting stand-in (``FakeDesigner``) so that these tests check the
lab's logic — what is re-solved, what is re-simulated, what is shown — in seconds; the real
LMI engine is exercised by the chapter notebook. δ_max is checked against an independent
bisection on the eigenvalues of (20).
"""
from __future__ import annotations

import json
import re
import time

import numpy as np
import pytest

from robsat_lib.reporting import format_significant

pytest.importorskip("ipywidgets")

import robsat_lib as rs  # noqa: E402
from robsat_lib import lab as L  # noqa: E402
from robsat_lib.building import three_story  # noqa: E402
from robsat_lib.controllers import FeedbackLaw  # noqa: E402

SYSTEM = L._paper_building()


class FakeDesigner:
    """Theorem 1 stand-in: certified up to θ_e = 0.6, infeasible beyond; counts its calls.

    The switching row BᵀP0 is that of P0 = energy-like diag, so the law is a plausible
    velocity-and-displacement feedback; δ_max shrinks as θ_e grows, like the paper's Fig. 4.
    """

    def __init__(self, limit=0.6, raise_above=None):
        self.calls = []
        self.limit, self.raise_above = limit, raise_above

    def __call__(self, system, theta_e, Ma, normalization, lmis="exact"):
        self.calls.append((theta_e, tuple(Ma), normalization, lmis))
        if self.raise_above is not None and theta_e > self.raise_above:
            raise RuntimeError("solver exploded")
        if theta_e > self.limit:
            return L.Design("infeasible", theta_e, tuple(Ma), normalization, lmis=lmis,
                            message="the solver proved the LMIs infeasible")
        P0 = np.diag([2e6, 1e6, 1e6, 1e3, 1e3, 1e3])
        return L.Design("certified", theta_e, tuple(Ma), normalization, 400.0 / (1 + 5 * theta_e),
                        P0 @ system.B, "fake", 0.0, lmis)


def fixed_lqr(record):
    return FeedbackLaw(np.array([0, 0, 0, 30.0, 0, 0]) / 700 * 1000 / 700, 700.0, "sat", "LQR")


@pytest.fixture
def fake():
    return FakeDesigner()


@pytest.fixture
def lab(fake):
    return L.Lab(designer=fake, lqr=fixed_lqr, normalization="min_trace")


def table_numbers(lab):
    return [float(v) for v in re.findall(r"<td>([-\d.]+)</td>", lab.table.value)]


def test_lab_builds_certified_with_figure_and_three_rows(lab, fake):
    assert len(fake.calls) == 1
    assert "data-status='certified'" in lab.status.value
    assert lab.figure.value.startswith("<svg") and lab.figure.value.count("<path") == 8
    assert lab.table.value.count("<tr>") == 5   # two header rows, three controllers
    assert not lab.shown["stale"]


def test_moving_a_theta_slider_changes_the_peak_table_without_a_solve(lab, fake):
    before = table_numbers(lab)
    lab.theta[0].value = 0.3
    after = table_numbers(lab)
    assert after != before
    assert len(fake.calls) == 1          # θ is the plant, not the design: no re-solve
    assert lab.history[-1][0] == "cache"


def test_design_change_solves_once_and_a_repeated_setting_hits_the_cache(lab, fake):
    lab.theta_e.value = 0.2
    assert len(fake.calls) == 2 and lab.history[-1][0] == "solve"
    table_02 = lab.table.value
    lab.theta_e.value = 0.4
    sims = lab.n_sims
    lab.theta_e.value = 0.2            # seen before: neither a solve nor a simulation
    assert len(fake.calls) == 2 and lab.n_solves == 2
    assert lab.n_sims == sims
    assert lab.history[-1][0] == "cache"
    assert lab.table.value == table_02


def test_mu_a_and_normalization_are_design_inputs(lab, fake):
    lab.mu_a.value = 1e3
    assert fake.calls[-1][1] == pytest.approx(tuple(1e3 * d for d in L.MA_SHAPES["paper"]))
    lab.normalization.value = "radius"
    assert fake.calls[-1][2] == "radius" and len(fake.calls) == 3
    lab.delta_fraction.value = 0.5        # δ is not a design input of the LMIs
    assert len(fake.calls) == 3
    lab.lmis.value = "relaxed"            # Remark 2's LMIs are another design
    assert fake.calls[-1][3] == "relaxed" and len(fake.calls) == 4
    assert "Remark 2" in lab.status.value


def test_paper_button_sets_the_papers_Ma_in_one_update(fake):
    lab = L.Lab(designer=fake, lqr=fixed_lqr, mu_a=10.0, ma_shape="identity")
    n = len(lab.history)
    lab.paper_button.click()
    assert len(lab.history) == n + 1
    assert lab.Ma() == pytest.approx(L.PAPER_MA)


def test_infeasible_setting_shows_a_message_and_keeps_the_last_valid_plot(lab):
    figure, table = lab.figure.value, table_numbers(lab)
    lab.theta_e.value = 0.8
    assert "data-status='infeasible'" in lab.status.value
    assert "infeasible" in lab.status.value and "last valid result" in lab.status.value
    assert lab.shown["stale"] and "last valid result" in lab.figure.value
    assert table_numbers(lab) == table          # same numbers, marked as stale
    assert "last valid result" in lab.table.value
    assert figure.count("<path") == lab.figure.value.count("<path")
    lab.theta_e.value = 0.4                      # back to a certified box: fresh again
    assert not lab.shown["stale"] and "last valid result" not in lab.figure.value


def test_a_designer_that_raises_gives_an_inconclusive_message_not_a_traceback():
    lab = L.Lab(designer=FakeDesigner(raise_above=0.5), lqr=fixed_lqr)
    lab.theta_e.value = 0.55
    assert "data-status='inconclusive'" in lab.status.value
    assert "RuntimeError" in lab.status.value and lab.shown["stale"]


def test_theorem1_design_turns_engine_exceptions_into_inconclusive(monkeypatch):
    import robsat_lib.synthesis as syn

    def boom(*a, **k):
        raise np.linalg.LinAlgError("singular")
    monkeypatch.setattr(syn, "theorem1", boom)
    d = L.theorem1_design(SYSTEM, 0.4, L.PAPER_MA, "min_trace")
    assert d.status == "inconclusive" and "LinAlgError" in d.message and not d.usable
    with pytest.raises(ValueError, match="inconclusive"):
        d.law()


@pytest.mark.parametrize("lmis", ["exact", "relaxed"])
def test_theorem1_design_certifies_the_papers_design_with_either_set_of_lmis(lmis):
    d = L.theorem1_design(SYSTEM, 0.4, L.PAPER_MA, "min_trace", lmis)
    assert d.status == "certified" and d.usable and d.lmis == lmis, d.message
    with pytest.raises(ValueError, match="lmis"):
        L.theorem1_design(SYSTEM, 0.4, L.PAPER_MA, "min_trace", "loose")


def test_theta_outside_the_certified_box_is_flagged_with_what_the_simulation_shows(lab):
    assert "robsat-outside" not in lab.status.value
    lab.theta[4].value = 0.6                     # θ_e = 0.4
    assert "robsat-outside" in lab.status.value
    assert "max|θᵢ| = 0.6 &gt; θₑ = 0.4" in lab.status.value or "max|θᵢ| = 0.6 > θₑ = 0.4" in lab.status.value
    assert "peak drift" in lab.status.value and "free decay" in lab.status.value
    lab.theta_e.value = 0.6                      # now the box covers it
    assert "robsat-outside" not in lab.status.value


def test_link_stiffness_moves_the_three_stiffness_sliders_in_one_update(lab):
    lab.link_k.value = True
    n = len(lab.history)
    lab.theta[1].value = -0.3
    assert [s.value for s in lab.theta[:3]] == [-0.3] * 3
    assert [s.value for s in lab.theta[3:]] == [0.0] * 3
    assert len(lab.history) == n + 1


def test_the_proposed_law_is_eq16_with_delta_a_fraction_of_delta_max(lab):
    d = lab.design
    law = d.law(0.5, 700.0)
    x = np.array([1e-3, 0, 0, 0.01, 0, 0])
    expected = -np.clip(0.5 * d.delta_max * (np.asarray(d.switching) @ x), -700, 700)
    assert law.force(x) == pytest.approx(expected)


def test_delta_max_exact_matches_a_bisection_on_eq20():
    rng = np.random.default_rng(0)
    n, K = SYSTEM.n, SYSTEM.K
    P = rng.normal(size=(K + 1, n, n)) * 1e2
    P = P + np.swapaxes(P, 1, 2)
    P[0] += 1e3 * np.eye(n)
    Ma = np.diag(rng.uniform(1, 10, n))
    lo, up = -0.3, 0.3
    dmax = L.delta_max_exact(SYSTEM, P, Ma, lo, up)
    B = SYSTEM.B

    def ok(delta):  # eq. (20) at every vertex, written out directly
        for w in SYSTEM.vertices(lo, up):
            S = 2 * np.outer(P[0] @ B, P[0] @ B)
            for i in range(K):
                S += w[i] * (np.outer(P[0] @ B, P[i + 1] @ B) + np.outer(P[i + 1] @ B, P[0] @ B))
            if np.linalg.eigvalsh(Ma + delta * S)[0] <= 0:
                return False
        return True
    a, b = 0.0, 1.0                              # ok(0) holds since M_a ≻ 0
    while ok(b):
        a, b = b, 2 * b
    for _ in range(60):
        mid = 0.5 * (a + b)
        a, b = (mid, b) if ok(mid) else (a, mid)
    assert dmax == pytest.approx(a, rel=1e-6)
    assert np.isfinite(dmax)
    assert ok(dmax * (1 - 1e-6)) and not ok(dmax * (1 + 1e-6))


def test_delta_max_is_infinite_when_eq20_holds_for_every_delta():
    n, K = SYSTEM.n, SYSTEM.K
    P = np.zeros((K + 1, n, n))
    P[0] = np.eye(n)                             # S = 2 P0BBᵀP0 ⪰ 0 at every vertex
    assert L.delta_max_exact(SYSTEM, P, np.eye(n), -0.4, 0.4) == np.inf


def test_svg_panels_and_peak_table_render_numbers():
    t = np.linspace(0, 10, 501)
    svg = L.svg_panels(t, [("a", "y", [("LQR", np.sin(t))]), ("b", "z", [("robust saturation", np.cos(t))])],
                       stale_note="old")
    assert svg.count("<path") == 2 and "time (s)" in svg and "old" in svg


def test_twin_html_embeds_the_grid_and_loads_plotly_locally(fake):
    grid = L.twin_grid.uncached(theta_e_values=(0.2, 0.4, 0.8), mu_a_values=(1e3, 5e5), lmis_values=("relaxed",),
                                theta_cases=(("nominal", 0.0), ("θ = +0.4", 0.4)),
                                designer=fake, progress=False, h=2e-3)
    # the fake certifies up to θ_e = 0.6 with a gain that does not depend on μ_a: one run per θ_e
    assert grid["designs"][2][0][0]["status"] == "infeasible" and grid["law"][2][0] == [-1, -1]
    assert grid["designs"][0][0][1]["status"] == "certified" and grid["law"][0][0] == [0, 0]
    assert len(grid["prop"][0][0]) == 1 and grid["prop"][0][0][0][1] is not None
    page = L.twin_html(grid, plotly_src="vendor/plotly.min.js")
    assert '"vendor/plotly.min.js"' in page and not re.search(r"https?://", page)
    fig = json.loads(re.search(r"var fig = (\{.*?\});\n", page, re.S).group(1))
    assert [len(s["steps"]) for s in fig["layout"]["sliders"]] == [3, 2, 1, 2]
    assert all(st["method"] == "skip" for s in fig["layout"]["sliders"] for st in s["steps"])
    assert len(fig["data"]) == 8
    # it opens on the paper's design, θ_e = 0.4 and μ_a = 5e5, on the nominal plant
    assert [s["active"] for s in fig["layout"]["sliders"]] == [1, 1, 0, 0]
    data = json.loads(re.search(r"data = (\{.*?\}), L = data.labels;", page, re.S).group(1))
    # a plant at θ = 0.4 is outside the box |θ_i| ≤ 0.2, not outside 0.4 or 0.8; the nominal never
    assert [bool(f) for f in data["labels"]["outside"][0]] == [False, True]
    assert not any(data["labels"]["outside"][1]) and not any(data["labels"]["outside"][2])
    assert "outside the design box" in data["labels"]["outside"][0][1]
    # quantisation round trip is within 1/32767 of the peak
    y = grid["prop"][0][0][0][0].drift1
    q, s = L._quantize(y)
    assert np.max(np.abs(q * s - y)) <= np.max(np.abs(y)) / 32767 + 1e-15


def test_set_and_reset_change_several_controls_in_one_update(lab, fake):
    start = lab.table.value
    n = len(lab.history)
    lab.set(theta=0.2, theta_e=0.2, delta_fraction=0.5)
    assert len(lab.history) == n + 1 and lab.table.value != start
    lab.reset()
    assert lab.setting()["theta"] == (0.0,) * 6 and lab.table.value == start
    with pytest.raises(ValueError, match="unknown control"):
        lab.set(bogus=1)


def test_status_text_is_plain(lab):
    lab.theta[0].value = 0.9
    text = lab.status_text()
    assert "<" not in text and "CERTIFIED" in text and "θ outside the certified box" in text


def test_the_lab_builds_one_slider_per_parameter_of_any_system():
    two = rs.shear_building([1000.0, 1000.0], [980e3, 980e3], [1407.0, 1407.0])   # K = 4, n = 4
    lqr = FeedbackLaw(np.array([0, 0, 30.0, 0]) / 700, 700.0, "sat", "LQR")

    def designer(system, theta_e, Ma, normalization, lmis="exact"):   # any n: P0 = diag(1e6·I, 1e3·I)
        P0 = np.diag([1e6] * system.n_dof + [1e3] * system.n_dof)
        return L.Design("certified", theta_e, tuple(Ma), normalization, 100.0, P0 @ system.B, "fake", 0.0, lmis)
    lab = L.Lab(two, designer=designer, lqr=lambda record: lqr)
    assert [s.description for s in lab.theta] == ["θ1 (k1)", "θ2 (k2)", "θ3 (c1)", "θ4 (c2)"]
    assert len(lab.Ma()) == two.n and "data-status='certified'" in lab.status.value
    lab.link_c.value = True
    lab.theta[2].value = 0.3                     # the damping sliders move together, the stiffness ones not
    assert [s.value for s in lab.theta] == [0.0, 0.0, 0.3, 0.3]
    lab.set(theta=0.2)
    assert lab.setting()["theta"] == (0.2,) * 4 and lab.shown["runs"][0][1].peak_drift_cm.shape == (2,)


def test_the_model_runs_without_widgets_and_refuses_a_theta_of_the_wrong_length(fake):
    model = L.LabModel(designer=fake, lqr=fixed_lqr)
    state = model.evaluate(L.Settings((0.0,) * 6))
    assert state.kind == "solve" and state.design.usable and [n for n, _ in state.runs][-1] == "robust saturation"
    assert model.evaluate(L.Settings((0.1,) * 6)).kind == "cache" and len(fake.calls) == 1
    with pytest.raises(ValueError, match="theta must have 6 values"):
        model.evaluate(L.Settings((0.0,) * 4))
    with pytest.raises(ValueError, match="record"):
        L.Settings(record="kobe")


def test_the_proposed_law_runs_at_the_labs_force_limit():
    def greedy(system, theta_e, Ma, normalization, lmis="exact"):   # a large δ: the law saturates
        P0 = np.diag([2e6, 1e6, 1e6, 1e3, 1e3, 1e3])
        return L.Design("certified", theta_e, tuple(Ma), normalization, 1e5, P0 @ system.B, "fake", 0.0, lmis)
    lab = L.Lab(designer=greedy, lqr=fixed_lqr, u_max=1000.0)
    prop = dict(lab.shown["runs"])["robust saturation"]
    assert prop.peak_force == pytest.approx(1000.0)      # saturated (Fig. 5): the law's own limit, not 700 N
    assert "uₘₐₓ = 1000\u00a0N" in lab.table.value


def test_the_twin_script_is_package_data():
    from importlib import resources
    js = resources.files("robsat_lib.lab").joinpath("twin.js").read_text(encoding="utf-8")
    assert "plotly_sliderchange" in js and "%(data)s" in js


def test_a_runs_peaks_are_the_maxima_of_its_response():
    """simulate_run reduces a run in one pass: its peaks must be numpy's maxima of the same
    Response (during the record for drift and acceleration, over the whole run for the force),
    and its decay ratio the last second's max|x_story| over the run's; a run that diverges too."""
    import warnings
    motion = rs.el_centro()
    for theta, law in ((np.full(6, 0.2), FeedbackLaw([0, 0, 0, 40.0, 0, 0], 700.0, "sat")),
                       (np.array([0, 0, 0, -3.0, -3.0, -3.0]), None)):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", rs.DivergenceWarning)
            run = L.simulate_run(SYSTEM, law, motion, theta)
            r = rs.simulate(SYSTEM, law, motion, theta=theta, t_end=motion.duration + L.FREE_DECAY)
        during = r.t <= motion.duration + 1e-9
        np.testing.assert_array_equal(run.peak_drift_cm, 100 * np.abs(r.drift[during]).max(axis=0))
        np.testing.assert_array_equal(run.peak_acc, np.abs(r.abs_acc[during]).max(axis=0))
        assert run.peak_force == np.abs(r.u).max() and run.diverged == r.diverged
        xn = np.abs(r.x[:, :3]).max(axis=1)
        assert run.decay == xn[r.t >= r.t[-1] - 1.0].max() / xn.max()


def test_the_svg_paths_draw_the_data_at_tenths_of_a_pixel():
    """Path coordinates are written in tenths of a pixel under scale(0.1): scaled back, the first
    series' points are the data's pixel positions to within rounding."""
    t = np.linspace(0, 10, 501)
    y = np.sin(t)
    svg = L.svg_panels(t, [("a", "y", [("LQR", y)])])
    path = re.search(r'<path d="M([^"]*)" transform="scale\(0.1\)"', svg).group(1)
    pts = np.array([p.split(",") for p in path.split("L")], dtype=float) / 10
    left, width = 62, 760 - 62 - 12                      # the panel's frame (svg_panels' layout)
    np.testing.assert_allclose(pts[:, 0], left + t / 10 * width, atol=0.051)
    top = re.search(r'<rect x="62" y="(\d+)" width="\d+" height="(\d+)"', svg)
    y0, h = float(top.group(1)), float(top.group(2))
    # the y axis is symmetric about 0: the data's ordering and its centre line must survive
    assert np.all(np.diff(pts[:, 1])[np.diff(y) > 1e-3] < 0) and abs(pts[0, 1] - (y0 + h / 2)) < 0.051


# ----------------------------------------------------------------------------- the Voilà app's controls
def test_the_status_line_shows_the_update_time_measured_in_the_kernel(fake):
    def slow(*args, **kw):   # a designer that takes at least 50 ms: the time shown must include it
        time.sleep(0.05)
        return fake(*args, **kw)
    lab = L.Lab(designer=slow, lqr=fixed_lqr)
    timing = lambda: re.search(r"updated in ([\d.]+ m?s) \(([^)]*)\)", lab.status_text())  # noqa: E731
    assert timing().group(1) == L.render.duration_text(lab.last_update)
    assert lab.last_update >= 0.05 and lab.last_update <= lab.last_latency
    assert timing().group(2) == "design not in memory, 3 new simulations"
    lab.theta[0].value = 0.3
    assert timing().group(2) == "design from memory, 3 new simulations" and lab.last_update < lab.last_latency
    lab.theta[0].value = 0.0                 # seen before: nothing computed
    assert timing().group(2) == "design from memory, runs from memory"
    assert timing().group(1) == L.render.duration_text(lab.last_update)
    lab.theta_e.value = 0.2
    assert timing().group(2).startswith("design not in memory") and lab.last_update >= 0.05


def test_duration_text_picks_a_readable_unit():
    assert [L.render.duration_text(t) for t in (0.00042, 0.0123, 0.4567, 2.414)] == \
        ["0.4 ms", "12 ms", "457 ms", "2.41 s"]


def test_a_typed_value_outside_the_range_is_clamped_with_a_note(lab):
    th1 = lab.theta[0]
    box = lab.boxes[th1]
    assert not th1.readout and box.value == th1.value == 0.0
    n = len(lab.history)
    box.value = 5.0                            # what typing 5 + Enter in the box sends
    assert th1.value == 1.5 and box.value == 1.5 and len(lab.history) == n + 1
    assert "robsat-clamped" in lab.status.value
    assert "θ1 (k1): 5 is outside the slider's range −0.9 … 1.5; set to 1.5." in lab.status_text()
    assert lab.setting()["theta"][0] == 1.5 and "θ outside the certified box" in lab.status_text()
    box.value = 7.0                            # clamps to the value it has: no update, still a note
    assert len(lab.history) == n + 1 and box.value == 1.5 and "7 is outside" in lab.status_text()
    box.value = 0.3                            # inside the range: taken as typed, no note
    assert th1.value == 0.3 and len(lab.history) == n + 2 and "robsat-clamped" not in lab.status.value
    th1.value = 0.2                            # a slider moved with the mouse: its box follows, no note
    assert box.value == 0.2 and "robsat-clamped" not in lab.status.value
    mu = lab.boxes[lab.mu_a]
    mu.value = 1e9                             # the log slider's range is 10**0 … 10**7
    assert lab.mu_a.value == 1e7 and "μₐ: 10⁹ is outside the slider's range 1 … 10⁷" in lab.status_text()
    mu.value = -3.0
    assert lab.mu_a.value == 1.0 and mu.value == 1.0 and "set to 1." in lab.status_text()
    lab.set(theta_e=3.0, delta_fraction=0.0)   # from Python: the same clamp, the same notes
    assert lab.theta_e.value == 1.0 and lab.delta_fraction.value == 0.05
    assert lab.status_text().count("is outside the slider's range") == 2 and lab.notes[0].startswith("θₑ (box)")
    lab.link_k.value = True
    lab.boxes[lab.theta[1]].value = -2.0       # a linked slider: the group follows the clamped value
    assert [s.value for s in lab.theta[:3]] == [-0.9] * 3 and [lab.boxes[s].value for s in lab.theta[:3]] == [-0.9] * 3


def test_reset_to_the_papers_design_sets_every_design_control_in_one_update(fake):
    lab = L.Lab(designer=fake, lqr=fixed_lqr, theta_e=0.2, mu_a=10.0, ma_shape="identity", delta_fraction=0.5,
                normalization="radius", lmis="exact", record="peer")
    lab.theta[0].value = 0.3
    n = len(lab.history)
    lab.paper_design_button.click()
    assert len(lab.history) == n + 1
    s = lab.setting()
    assert {k: s[k] for k in L.PAPER_DESIGN} == L.PAPER_DESIGN
    assert lab.Ma() == pytest.approx(L.PAPER_MA) and fake.calls[-1] == (0.4, tuple(L.PAPER_MA), "min_trace", "relaxed")
    assert s["theta"][0] == 0.3 and s["record"] == "peer"          # the building and the record are not the design
    assert [lab.boxes[w].value for w in (lab.theta_e, lab.mu_a, lab.delta_fraction)] == [0.4, 5e5, 1.0]


def test_the_labs_paper_design_is_synthesis_paper_design():
    import inspect
    from robsat_lib import synthesis
    defaults = {k: p.default for k, p in inspect.signature(synthesis.paper_design).parameters.items()}
    P = L.PAPER_DESIGN
    assert (P["theta_e"], P["normalization"], P["lmis"]) == (defaults["theta_e"], defaults["normalization"],
                                                             defaults["lmis"])
    assert L.Settings(**P).Ma(SYSTEM.n) == tuple(np.diag(defaults["Ma"])) and P["delta_fraction"] == 1.0


def test_the_reset_button_solves_the_papers_design_with_the_real_engine():
    lab = L.Lab(lqr=fixed_lqr)                 # the real Theorem 1 (disk cache), not a stand-in
    lab.reset_to_paper()
    ref = rs.synthesis.paper_design()
    assert lab.design.status == ref.status == "certified"
    # The same problem, but two cached computations: when the disk cache was filled under another
    # BLAS kernel they differ by solver noise (5e-8 in δ_max seen), so what holds is what is printed:
    # δ_max to the 3 digits the book shows (headline_numbers), the gain to the ~1e-4 machines move it.
    assert format_significant(lab.design.delta_max, 3) == format_significant(ref.delta_max, 3)
    assert np.allclose(lab.design.switching, ref.P[0] @ SYSTEM.B, rtol=1e-4, atol=0)


def test_the_mu_a_note_is_shown_exactly_under_the_scale_free_normalisation(lab):
    assert "μₐ cannot change this design" in lab.mu_note.value and lab.normalization.value == "min_trace"
    lab.normalization.value = "radius"
    assert lab.mu_note.value == ""
    lab.normalization.value = "min_trace"
    assert "robsat-mu-note" in lab.mu_note.value
    assert lab.widget.children[1] is lab.mu_note          # under the controls, above the status line


def test_under_the_scale_free_p_mu_a_only_rescales_p_and_delta_max():
    """What the μ_a note says, with the real engine: μ_a·c gives P·c and δ_max/c, the same gain and verdict."""
    shape = L.ma_shape("paper", SYSTEM.n)
    d = {(norm, mu): L.theorem1_design(SYSTEM, 0.4, tuple(mu * v for v in shape), norm, "exact")
         for norm in ("min_trace", "radius") for mu in (5e3, 5e5)}
    a, b = d["min_trace", 5e3], d["min_trace", 5e5]
    assert a.status == b.status == "certified"
    assert b.delta_max * 100 == pytest.approx(a.delta_max, rel=1e-6)
    assert np.allclose(b.switching, 100 * a.switching, rtol=1e-6, atol=0)           # P0·B scales with μ_a
    ga, gb = (x.delta_max * np.asarray(x.switching) for x in (a, b))
    assert np.allclose(ga, gb, rtol=1e-6, atol=0)                                   # the law does not move
    r_a, r_b = d["radius", 5e3], d["radius", 5e5]                                   # the bounded P: μ_a acts
    assert r_a.status == r_b.status == "certified"
    assert np.linalg.norm(r_b.delta_max * r_b.switching) > 10 * np.linalg.norm(r_a.delta_max * r_a.switching)
