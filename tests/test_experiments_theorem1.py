"""Tests of the chapter 5 helpers in robsat_lib.experiments: Table 1's search, the one design path.

(S(ω) and δ_max of (20) are tested with robsat_lib.synthesis, in tests/test_synthesis.py.)
"""
import numpy as np
import pytest

from robsat_lib import experiments as ex
from robsat_lib.building import three_story


def test_table1_bounds_rows_are_certified_boxes_and_homogeneous_in_mu_a(tmp_path, monkeypatch):
    """A short Table 1 search: each row's bound is a box the engine re-certifies and numpy re-checks,
    μ_a = 10 and 1000 give the same row (homogeneity), and ma_margin reaches the engine."""
    monkeypatch.setenv("ROBSAT_CACHE", str(tmp_path))
    from robsat_lib.stability import aqs, check_certificate
    b = three_story()
    kw = dict(lower=-0.5, upper_bracket=(0.2, 2.0), rtol=0.2)
    t1 = ex.table1_bounds((0.0, 10.0, 1000.0), **kw)
    assert set(t1) == {0.0, 10.0, 1000.0}
    for mu, row in t1.items():
        assert row["n_solves"] == len(row["steps"]) and row["lower"] == -0.5
        assert (row["upper"], "certified") in row["steps"]
        c = aqs(b, -0.5, row["upper"], relax=False, Ma=mu if mu else None)
        assert c.status == "certified"
        M = None if mu == 0 else mu * np.eye(6)
        assert check_certificate(b, -0.5, row["upper"], c.P, Ma=M).margin > 0
    assert t1[10.0]["upper"] == t1[1000.0]["upper"] and t1[10.0]["steps"] == t1[1000.0]["steps"]
    # the μ_a = 0 row is shared with a call that only asks for it (one cache entry per row)
    assert ex.table1_bounds((0.0,), **kw)[0.0]["steps"] == t1[0.0]["steps"]
    with pytest.raises(ValueError, match="ma_margin"):
        ex.table1_bounds((10.0,), ma_margin=-1.0, **kw)


def test_design_is_synthesis_theorem1_with_the_named_variant(tmp_path, monkeypatch):
    """experiments.design is a cache in front of synthesis.theorem1: same δ_max, same slope, and
    the paper's design is the default."""
    monkeypatch.setenv("ROBSAT_CACHE", str(tmp_path))
    from robsat_lib import paper, synthesis
    for lmis in ("exact", "relaxed"):
        d = ex.design(0.4, paper.MA_DIAG, lmis)
        ref = synthesis.paper_design(lmis, system=three_story())
        assert d["status"] == ref.status == "certified" and d["lmis"] == ref.lmis == lmis
        assert np.isclose(d["delta_max"], ref.delta_max, rtol=1e-6)
        np.testing.assert_allclose(d["slope"], ref.gain(), rtol=1e-5)
        np.testing.assert_allclose(d["gain"] * paper.U_MAX, d["slope"], rtol=1e-12)
    assert ex.paper_design()["delta_max"] == ex.design(lmis=synthesis.PAPER_LMIS)["delta_max"]
    with pytest.raises(ValueError, match="lmis"):
        ex.design(0.4, paper.MA_DIAG, "loose")
