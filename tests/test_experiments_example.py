"""Chapter 7 experiments: short records and few samples, checked against independent computations."""
import numpy as np
import pytest

import robsat_lib as rs
from robsat_lib import experiments as ex


@pytest.fixture(autouse=True)
def _private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("ROBSAT_CACHE", str(tmp_path))


def test_lyapunov_values_equal_the_quadratic_form_by_hand():
    rng = np.random.default_rng(0)
    P = rng.normal(size=(7, 6, 6)); P = P + P.transpose(0, 2, 1)
    th = rng.uniform(-0.4, 0.4, 6)
    x = rng.normal(size=(5, 6))
    Pt = P[0] + sum(th[i] * P[i + 1] for i in range(6))
    np.testing.assert_allclose(ex.lyapunov_values(P, th, x), [xi @ Pt @ xi for xi in x], rtol=1e-12)


def test_paper_vs_ours_reports_percent_differences():
    paper = {"A": {"drift_cm": [1.0, 2.0], "acc": [4.0, 5.0]}}
    ours = {"A": {"drift_cm": np.array([1.1, 1.0]), "acc": np.array([4.0, 6.0])}}
    df = ex.paper_vs_ours(ours, paper)
    np.testing.assert_allclose(df["d diff (%)"], [10.0, -50.0])
    np.testing.assert_allclose(df["acc diff (%)"], [0.0, 20.0])


def test_peak_table_no_control_matches_a_direct_simulation():
    t = ex.peak_table(("No control",), 0.4, "chopra", 5.0)["No control"]
    r = rs.simulate(rs.three_story(), None, rs.el_centro(), theta=0.4, t_end=5.0)
    np.testing.assert_allclose(t["drift_cm"], 100 * r.peak_drift, rtol=1e-12)
    assert t["peak_force"] == 0.0


def test_paper_design_is_certified_and_its_law_respects_the_force_limit_and_decays():
    d = ex.paper_design()
    assert d["status"] == "certified" and np.isfinite(d["delta_max"]) and d["delta_max"] > 0
    assert ex.pointwise_conditions(np.zeros(6))["holds"]             # the proof holds at the nominal point
    assert not ex.pointwise_conditions((-0.8,) * 6)["holds"]          # ...and not far outside the box
    mc = ex.monte_carlo(n_random=2, seed=1, extra=10.0, progress=False)
    assert len(mc["theta"]) == 66 and mc["is_vertex"].sum() == 64
    assert np.all(mc["V_max_rise_after"] < 0) and np.all(mc["V_end"] < mc["V_record_end"])
    # the brace is in story 1: there the control reduces the peak at every vertex (by 3 % or more);
    # the upper stories can come out slightly worse at some vertices (not a guarantee of Theorem 1)
    assert np.all(mc["drift_cm"][:, 0] < 0.99 * mc["drift_cm_free"][:, 0])


def test_reduction_ratios_divide_by_the_uncontrolled_peaks_of_each_table():
    paper = {"No control": {"drift_cm": [2.0], "acc": [4.0]}, "A": {"drift_cm": [1.0], "acc": [1.0]}}
    ours = {"No control": {"drift_cm": np.array([4.0]), "acc": np.array([2.0])},
            "A": {"drift_cm": np.array([1.0]), "acc": np.array([1.0])}}
    df = ex.reduction_ratios(ours, paper)
    assert list(df.index) == [("A", 1)]
    np.testing.assert_allclose(df.loc[("A", 1), ["d/d0 paper", "d/d0 ours", "d/d0 diff"]], [0.5, 0.25, -0.25])
    np.testing.assert_allclose(df.loc[("A", 1), ["a/a0 paper", "a/a0 ours", "a/a0 diff"]], [0.25, 0.5, 0.25])
    with pytest.raises(ValueError, match="baseline 'none'"):
        ex.reduction_ratios(ours, paper, baseline="none")
