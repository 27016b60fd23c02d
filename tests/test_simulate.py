"""The exact-discretisation simulator against independent integrators."""
import warnings

import numpy as np
import pytest
from scipy import signal
from scipy.integrate import solve_ivp

import robsat_lib as rs

SYS = rs.three_story()


@pytest.fixture(scope="module", params=["chopra", "peer"])
def record(request):
    return rs.el_centro(record=request.param)


def _lsim_peaks(system, motion, h):
    """Uncontrolled peaks from scipy.signal.lsim (linear input interpolation) on a grid of step h."""
    n = system.n
    C = np.vstack([system.drift_matrix(), system.abs_acc_matrices()[0]])
    sysc = signal.StateSpace(system.A0, system.E.reshape(n, 1), C, np.zeros((C.shape[0], 1)))
    t = np.arange(0, motion.duration + h / 2, h)
    ag = np.interp(t, motion.t, motion.ag)
    _, y, _ = signal.lsim(sysc, ag, t)
    return np.max(np.abs(y[:, :3]), axis=0), np.max(np.abs(y[:, 3:]), axis=0)


def test_uncontrolled_peaks_agree_with_lsim_within_half_a_percent(record):
    r = rs.simulate(SYS, None, record)
    d, a = _lsim_peaks(SYS, record, 2.5e-4)
    np.testing.assert_allclose(r.peak_drift, d, rtol=5e-3)
    np.testing.assert_allclose(r.peak_abs_acc, a, rtol=5e-3)


def test_uncontrolled_response_agrees_with_runge_kutta():
    motion = rs.el_centro(record="chopra")
    f = lambda t, x: SYS.A0 @ x + SYS.E * np.interp(t, motion.t, motion.ag)
    r = rs.simulate(SYS, None, motion, t_end=10.0)
    sol = solve_ivp(f, (0, 10.0), np.zeros(6), method="DOP853", t_eval=r.t, rtol=1e-9, atol=1e-12,
                    max_step=motion.dt / 4)
    err = np.max(np.abs(sol.y.T[:, :3] - r.x[:, :3]))
    assert err < 1e-4 * np.max(np.abs(r.x[:, :3]))


def _velocity_feedback(g=50.0):
    return rs.FeedbackLaw(np.array([0, 0, 0, g, 0, 0.0]), 700.0, "sat", "clipped velocity feedback")


def test_halving_the_step_changes_controlled_peaks_by_less_than_half_a_percent(record):
    law = _velocity_feedback()
    r1 = rs.simulate(SYS, law, record, h=1e-3)
    r2 = rs.simulate(SYS, law, record, h=5e-4)
    assert r1.peak_force == pytest.approx(700.0)  # the test really exercises saturation
    np.testing.assert_allclose(r2.peak_drift, r1.peak_drift, rtol=5e-3)
    np.testing.assert_allclose(r2.peak_abs_acc, r1.peak_abs_acc, rtol=5e-3)


def test_force_never_exceeds_u_max_even_when_the_controller_asks_for_more():
    motion = rs.el_centro()
    greedy = lambda x: -1e7 * x[3]
    r = rs.simulate(SYS, greedy, motion, u_max=300.0, t_end=5.0)
    assert np.max(np.abs(r.u)) <= 300.0
    assert np.sum(np.abs(r.u) == 300.0) > 100
    r2 = rs.simulate(SYS, rs.FeedbackLaw(np.full(6, 1e4), 200.0, "sign"), motion, t_end=5.0)
    assert np.max(np.abs(r2.u)) == pytest.approx(200.0)


def _saturating_law(u_max):
    """A velocity feedback whose linear part asks for far more than u_max (1e7 N per m/s of floor 1)."""
    return rs.FeedbackLaw(np.array([0, 0, 0, 1e7, 0, 0]) / u_max, u_max, "sat", f"greedy {u_max:g} N")


def test_a_law_is_simulated_at_its_own_u_max_not_at_700_n():
    motion = rs.el_centro()
    r = rs.simulate(SYS, _saturating_law(1000.0), motion, t_end=5.0)
    assert r.peak_force == 1000.0                       # saturated: the clip is the law's, exactly
    assert np.sum(np.abs(r.u) == 1000.0) > 100
    same = rs.simulate(SYS, _saturating_law(1000.0), motion, u_max=1000.0, t_end=5.0)   # the same value: allowed
    np.testing.assert_array_equal(same.u, r.u)
    # the force is the law's own u = −u_max·sat(g·x), evaluated on the simulated states
    np.testing.assert_array_equal(r.u, _saturating_law(1000.0).force(r.x))


@pytest.mark.parametrize("given", [700.0, 1500.0])
def test_a_u_max_that_conflicts_with_the_laws_is_refused_naming_both(given):
    with pytest.raises(ValueError, match=rf"u_max={given:g} N.*u_max=1000 N"):
        rs.simulate(SYS, _saturating_law(1000.0), rs.el_centro(), u_max=given, t_end=1.0)


def test_an_uncontrolled_run_has_no_force_and_no_limit_to_conflict_with():
    motion = rs.el_centro()
    free = rs.simulate(SYS, None, motion, t_end=5.0)
    assert not np.any(free.u)
    np.testing.assert_array_equal(rs.simulate(SYS, None, motion, u_max=123.0, t_end=5.0).x, free.x)


def test_a_plain_callable_is_clipped_at_the_papers_700_n_by_default():
    r = rs.simulate(SYS, lambda x: -1e7 * x[3], rs.el_centro(), t_end=5.0)
    assert r.peak_force == 700.0


def test_compiled_kernel_and_python_callable_agree():
    motion = rs.el_centro()
    law = _velocity_feedback()
    fast = rs.simulate(SYS, law, motion, t_end=8.0)
    slow = rs.simulate(SYS, lambda x: float(law.force(x)), motion, t_end=8.0)
    np.testing.assert_allclose(fast.x, slow.x, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(fast.u, slow.u, rtol=1e-9, atol=1e-9)


def test_control_reduces_drift_and_acceleration_relations_hold():
    motion = rs.el_centro()
    free = rs.simulate(SYS, None, motion)
    ctl = rs.simulate(SYS, _velocity_feedback(), motion)
    assert np.all(ctl.peak_drift < free.peak_drift)
    # absolute acceleration of floor 1 is the force balance on its mass
    k, c, m = 980e3, 1407.0, 1000.0
    x, v = ctl.x[:, :3], ctl.x[:, 3:]
    f1 = -k * x[:, 0] + k * (x[:, 1] - x[:, 0]) - c * v[:, 0] + c * (v[:, 1] - v[:, 0]) + ctl.u
    np.testing.assert_allclose(ctl.abs_acc[:, 0], f1 / m, atol=1e-9)


def test_free_decay_after_the_record():
    motion = rs.el_centro()
    r = rs.simulate(SYS, None, motion, t_end=motion.duration + 20.0)
    tail = np.abs(r.drift[r.t > motion.duration + 15.0]).max()
    assert tail < 0.05 * r.peak_drift.max()


def test_a_diverging_run_is_flagged_once_not_a_wall_of_overflows():
    motion = rs.el_centro()
    unstable = [0, 0, 0, -3.0, -3.0, -3.0]  # negative damping: every c(1+θ) < 0
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        r = rs.simulate(SYS, None, motion, theta=unstable, t_end=100.0)
    assert r.diverged and r.t[-1] < 100.0
    kinds = [w.category for w in caught]
    assert kinds == [rs.DivergenceWarning]
    with pytest.raises(RuntimeError, match="exceeded"):
        rs.simulate(SYS, None, motion, theta=unstable, t_end=100.0, on_divergence="raise")


@pytest.mark.parametrize("kwargs, word", [
    (dict(h=3e-3), "h must divide"), (dict(h=-1.0), "h"), (dict(u_max=0.0), "u_max"),
    (dict(theta=[0.1, 0.2]), "theta"), (dict(x0=[1.0]), "x0"), (dict(t_end=-1.0), "t_end"),
])
def test_bad_simulation_inputs_raise_named_errors(kwargs, word):
    with pytest.raises(ValueError, match=word):
        rs.simulate(SYS, None, rs.el_centro(), **kwargs)


def test_wrong_controller_type_is_refused():
    with pytest.raises(TypeError, match="controller"):
        rs.simulate(SYS, "lqr", rs.el_centro())


def _reference_outputs(system, r):
    """Drifts and absolute accelerations by the formulas the simulator used to apply after the run."""
    C, D = system.abs_acc_matrices(r.theta)
    return r.x @ system.drift_matrix().T, r.x @ C.T + np.outer(r.u, D)


@pytest.mark.parametrize("case", ["three-story law", "three-story callable", "two-story law", "diverged"])
def test_drifts_and_accelerations_filled_in_the_run_match_the_state_and_force(case):
    """The kernel fills drift and abs_acc in the same pass as x (the three-story building has its
    own unrolled kernel, other sizes the generic one; a callable gets one fused pass after its
    loop): they must be T x and C x + D u of the returned x and u, to rounding."""
    motion = rs.el_centro()
    system = rs.shear_building([1000.0, 1000.0], [980e3, 980e3], [1407.0, 1407.0]) if case == "two-story law" else SYS
    law = rs.FeedbackLaw(np.r_[np.zeros(system.n_dof), 40.0, np.zeros(system.n_dof - 1)], 700.0, "sat")
    theta = [0, 0, 0, -3.0, -3.0, -3.0] if case == "diverged" else 0.2
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", rs.DivergenceWarning)
        r = rs.simulate(system, (lambda x: float(law.force(x))) if case.endswith("callable") else law, motion,
                        theta=theta, t_end=12.0)
    assert r.diverged == (case == "diverged") and r.drift.shape == r.abs_acc.shape == (r.t.size, system.n_dof)
    drift, acc = _reference_outputs(system, r)
    np.testing.assert_allclose(r.drift, drift, rtol=0, atol=1e-12 * np.abs(drift).max())
    np.testing.assert_allclose(r.abs_acc, acc, rtol=0, atol=1e-12 * np.abs(acc).max())
    if case != "diverged":
        assert np.abs(r.u).max() > 0                       # the force term is really exercised


def test_the_kernel_steps_the_same_recursion_as_a_plain_numpy_loop():
    """x_{k+1} = Φx_k + Γ_u u_k + Γ_0 a_k + Γ_1 a_{k+1} with u_k = −u_max·sat(g·x_k), written out in numpy."""
    from robsat_lib.simulate import discretize
    motion = rs.el_centro(record="peer")
    law = _velocity_feedback()
    r = rs.simulate(SYS, law, motion, t_end=6.0)
    Phi, Gu, G0, G1 = discretize(SYS.A0, SYS.B, SYS.E, 1e-3)
    ag = np.interp(r.t, motion.t, motion.ag)
    x, X = np.zeros(6), []
    for k in range(r.t.size):
        X.append(x)
        u = -700.0 * np.clip(law.gain @ x, -1, 1)
        if k + 1 < r.t.size:
            x = Phi @ x + Gu * u + G0 * ag[k] + G1 * ag[k + 1]
    X = np.array(X)
    np.testing.assert_allclose(r.x, X, rtol=0, atol=1e-12 * np.abs(X).max())
    np.testing.assert_allclose(r.u, -700.0 * np.clip(X @ law.gain, -1, 1), rtol=0, atol=1e-9)


def test_a_record_resampled_once_serves_every_run_length_and_step_correctly():
    """The resampled record is kept per (motion, steps, h): runs of other lengths or steps on the
    same motion object must give what a fresh copy of the record gives."""
    motion = rs.el_centro()
    law = _velocity_feedback()
    for t_end, h in ((3.0, 1e-3), (8.0, 1e-3), (3.0, 5e-4), (motion.duration + 2.0, 1e-3), (3.0, 1e-3)):
        kept = rs.simulate(SYS, law, motion, t_end=t_end, h=h)
        fresh = rs.simulate(SYS, law, rs.GroundMotion(motion.ag.copy(), motion.dt, motion.name), t_end=t_end, h=h)
        np.testing.assert_array_equal(kept.x, fresh.x)
        np.testing.assert_array_equal(kept.u, fresh.u)
