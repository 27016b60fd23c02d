"""The two limits: the non-causal LP bound and the best saturated feedback found by search.

What is asserted is what mathematics guarantees: the LP value is a lower bound on every force
history's peak (so on every controller's), more constrained samples can only raise it, the
search never returns a law worse than its starts or than no control. Reference values come
from independent computations in the test (a dense LP, scipy's ZOH discretisation).
"""
import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings, strategies as st
from scipy.optimize import linprog
from scipy.signal import cont2discrete, dlsim

import robsat_lib as rs
from robsat_lib import limits as lim
from robsat_lib.experiments import paper_design
from robsat_lib.simulate import discretize

SYS = rs.three_story()
U = 700.0


@pytest.fixture(scope="module")
def short():
    """The first 6 s of Chopra's record at 0.112 g (the strong part: the free peak is at 2.1 s)."""
    m = rs.el_centro(0.112, record="chopra")
    return rs.GroundMotion(m.ag[:301], m.dt, "El Centro (Chopra), first 6 s")


@pytest.fixture(scope="module")
def bound(short):
    return rs.noncausal_drift_bound(SYS, short, U, s=20, refine=3)


@pytest.fixture(scope="module")
def controllers(short):
    cc = rs.comparison_controllers(SYS, U, motion=short)
    laws = dict(cc)
    laws["Proposed"] = paper_design()["controller"]
    return laws


@pytest.fixture(scope="module")
def search(short, controllers):
    starts = {k: v for k, v in controllers.items() if v.law == "sat"}
    return rs.best_saturated_feedback(SYS, short, U, starts=starts, n_random=12, n_local=2, maxfev=60,
                                      restarts=1, hops=2, progress=False)


def _tol(b):
    """The gap the result promises between its certified bound and the value its force achieves."""
    return lim.LP_GAP_TOL * b.free_peak


def test_lp_force_respects_the_actuator_limit(bound):
    assert bound.status == "optimal"
    assert np.max(np.abs(bound.u)) <= U


def test_replaying_the_lp_force_independently_reproduces_the_lp_value_at_the_samples(bound, short):
    # scipy's own ZOH discretisation of the force path, plus the uncontrolled run
    n = SYS.n
    Ad, Bd, Cd, Dd, _ = cont2discrete((SYS.A0, SYS.B.reshape(n, 1), SYS.drift_matrix()[:1], np.zeros((1, 1))),
                                      bound.h, method="zoh")
    _, y, _ = dlsim((Ad, Bd, Cd, Dd, bound.h), bound.u.reshape(-1, 1))
    d = rs.simulate(SYS, None, short, h=bound.h).drift[:, 0] + y[:, 0]
    np.testing.assert_allclose(d, bound.drift, atol=1e-9 * bound.free_peak)
    peak_at_samples = np.max(np.abs(d[bound.samples]))
    assert bound.bound <= peak_at_samples + 1e-12 * bound.free_peak
    assert peak_at_samples - bound.bound <= _tol(bound) * (1 + 1e-6)


def test_lp_bound_agrees_with_a_dense_lp_over_every_fine_force():
    # a 2 s synthetic record: the dense formulation (drift = free + L u, L the Markov parameters) is small
    rng = np.random.default_rng(3)
    motion = rs.GroundMotion(rng.normal(0.0, 1.0, 201), 0.01, "white noise, 2 s")
    h, s = 1e-3, 10
    b = rs.noncausal_drift_bound(SYS, motion, U, h=h, s=s, refine=0)
    assert b.status == "optimal"
    free = rs.simulate(SYS, None, motion, h=h).drift[:, 0]
    Phi, Gu, _, _ = discretize(SYS.A0, SYS.B, SYS.E, h)
    c = SYS.drift_matrix()[0]
    N = free.size
    markov = np.empty(N)
    v = Gu.copy()
    for j in range(N):
        markov[j] = c @ v
        v = Phi @ v
    ks = np.arange(s, N, s)
    K = ks[-1]
    L = np.zeros((ks.size, K))
    for i, k in enumerate(ks):
        L[i, :k] = markov[:k][::-1]            # coefficient of u_m is c Φ^{k−1−m} Γu
    sc = b.free_peak
    A = sp.csr_matrix(np.block([[L * U / sc, -np.ones((ks.size, 1))], [-L * U / sc, -np.ones((ks.size, 1))]]))
    bub = np.concatenate([-free[ks], free[ks]]) / sc
    cost = np.zeros(K + 1)
    cost[-1] = 1.0
    res = linprog(cost, A_ub=A, b_ub=bub, bounds=[(-1, 1)] * K + [(0, None)], method="highs")
    assert res.status == 0
    assert b.bound == pytest.approx(res.fun * sc, abs=2 * _tol(b))


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_any_weights_give_a_lower_bound_on_any_admissible_force(seed):
    # weak duality: for every w and every |u| <= u_max, w·f − u_max‖Lᵀw‖₁ ≤ max_i |f_i + (Lu)_i|
    rng = np.random.default_rng(seed)
    h = 1e-3
    Phi, Gu, _, _ = discretize(SYS.A0, SYS.B, SYS.E, h)
    c = SYS.drift_matrix()[0]
    samples = np.sort(rng.choice(np.arange(1, 400), size=25, replace=False))
    f = rng.normal(0.0, 1e-2, samples.size)
    w = rng.normal(size=samples.size) * (rng.random(samples.size) < 0.5)
    lower, _ = lim._dual_bound(Phi, Gu, c, f, samples, U, w)
    for u in (rng.uniform(-U, U, 400), U * np.sign(rng.normal(size=400)), np.zeros(400)):
        d = lim._forced_drift(Phi, Gu, c, u)
        assert lower <= np.max(np.abs(f + d[samples])) * (1 + 1e-12) + 1e-15


def test_no_controller_beats_the_noncausal_bound(bound, controllers, short):
    for name, law in controllers.items():
        peak = rs.simulate(SYS, law, short, h=bound.h).peak_drift[0]
        assert peak >= bound.bound * (1 - 1e-12), name


def test_bound_is_below_the_best_saturated_law_which_is_below_no_control(bound, search):
    assert bound.bound <= search.peak * (1 - 1e-12)
    assert search.peak <= search.free_peak
    np.testing.assert_allclose(search.free_peak, bound.free_peak, rtol=1e-12)


def test_searched_law_is_never_worse_than_its_starts_nor_than_no_control(search, short):
    assert "no control" in search.start_peaks
    assert all(search.peak <= p for p in search.start_peaks.values())
    # the reported peak is the law's own, simulated at the reporting step
    assert rs.simulate(SYS, search.law, short, h=search.h).peak_drift[0] == pytest.approx(search.peak, rel=1e-12)


def test_search_kernel_keeps_the_simulators_peak(short, controllers):
    law = controllers["Proposed"]
    ev = lim._PeakEvaluator(SYS, short, None, 5e-3, U, 0)
    ref = rs.simulate(SYS, law, short, h=5e-3).peak_drift[0]
    assert ev(law.gain) == pytest.approx(ref, rel=1e-12)


def test_more_samples_never_lower_the_bound(short):
    # with refine=0 the sample sets are nested: every 10th sub-step ⊃ every 20th ⊃ every 40th
    b = {s: rs.noncausal_drift_bound(SYS, short, U, s=s, refine=0) for s in (40, 20, 10)}
    assert all(r.status == "optimal" for r in b.values())
    tol = 2 * _tol(b[10])
    assert b[10].bound >= b[20].bound - tol
    assert b[20].bound >= b[40].bound - tol
    # refinement adds samples to the s = 20 set, so it can only raise that bound
    assert rs.noncausal_drift_bound(SYS, short, U, s=20, refine=3).bound >= b[20].bound - tol
    # and every bound stays below the all-sample optimum, which the refined force brackets
    assert max(r.bound for r in b.values()) <= min(r.peak_all for r in b.values()) + tol


def test_solver_trouble_is_never_a_bound(short):
    b = rs.noncausal_drift_bound(SYS, short, U, s=20, refine=0, time_limit=1e-9)
    assert b.status in ("optimal", "inconclusive")
    assert np.isnan(b.bound) == (b.status != "optimal")


@pytest.mark.parametrize("kwargs, name", [
    ({"u_max": -1.0}, "u_max"), ({"story": 3}, "story"), ({"story": 1.0}, "story"), ({"s": 0}, "s"),
    ({"h": 3e-3}, "h"), ({"refine": -1}, "refine"), ({"time_limit": 0.0}, "time_limit"),
    ({"refine_tol": 0.0}, "refine_tol"), ({"max_solves": 0}, "max_solves"), ({"s": 100000}, "s="),
])
def test_bad_arguments_of_the_bound_raise_naming_them(short, kwargs, name):
    with pytest.raises(ValueError, match=name):
        rs.noncausal_drift_bound(SYS, short, **kwargs)


@pytest.mark.parametrize("kwargs, name", [
    ({"u_max": 0.0}, "u_max"), ({"story": -1}, "story"), ({"n_random": -1}, "n_random"), ({"hops": -2}, "hops"),
    ({"h_search": 3e-3}, "h_search"), ({"h_search": -1.0}, "h_search"), ({"starts": [np.ones(5)]}, "starts"),
    ({"starts": {"bad": [np.nan] * 6}}, "starts"),
])
def test_bad_arguments_of_the_search_raise_naming_them(short, kwargs, name):
    with pytest.raises(ValueError, match=name):
        rs.best_saturated_feedback(SYS, short, progress=False, **kwargs)


def test_drift_limits_orders_every_controller_between_the_limits(tmp_path):
    from robsat_lib import cache, experiments as ex
    assert ex.reading_key("peer") == ex.reading_key({"record": "peer"}) == \
        ex.reading_key((("record", "peer"), ("pga_g", 0.112)))
    with pytest.raises(ValueError, match="reading"):
        ex.reading_key(3.0)
    small = (("n_random", 8), ("n_local", 1), ("maxfev", 40), ("restarts", 0), ("hops", 1))
    with cache.redirected(tmp_path):
        r = ex.drift_limits("chopra", duration=6.0, search=small, progress=False)
        again = ex.drift_limits({"record": "chopra"}, duration=6.0, search=small, progress=False)
    assert again["bound"] == r["bound"] and len(list(tmp_path.glob("_drift_limits-*.pkl"))) == 1  # one reading, one entry
    assert r["bound_status"] == "optimal"
    assert r["bound"] <= r["best_sat"] <= r["free"]
    assert set(r["controllers"]) == set(ex.LIMIT_CONTROLLERS)
    for name, peak in r["controllers"].items():
        assert r["bound"] <= peak, name
        assert r["ratio"][name] == pytest.approx(peak / r["free"], rel=1e-12)
    for name in ("LQR", "MBBC", "SSMC", "Proposed"):        # the saturated laws were starts of the search
        assert r["best_sat"] <= r["controllers"][name], name


def test_each_saturated_witness_lies_between_the_noncausal_limit_and_no_control():
    from robsat_lib import experiments as ex
    from robsat_lib.ground import GroundMotion
    system = ex.current_building()
    for reading in ex.WITNESS_GAINS:
        w = ex.saturated_witness(reading)
        m = ex.record_motion(reading)
        # the first 15 s decide a lower limit for the whole run (causality): cheap and still a bound
        k = int(round(15.0 / m.dt)) + 1
        b = lim.noncausal_drift_bound(system, GroundMotion(m.ag[:k], m.dt, "first 15 s"))
        assert b.status == "optimal"
        assert b.bound <= w["peak"] < w["free"]
    with pytest.raises(ValueError, match="reading must be one of"):
        ex.saturated_witness("nowhere")
