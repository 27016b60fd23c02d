"""The comparison controllers of Table 3 (LQR, suboptimal bang-bang, MBBC, SSMC).

Reference values are computed inside the tests by other routes: the Riccati equation
written out by hand and solved again from the Hamiltonian's stable subspace, the
Lyapunov equation as a residual, the sliding dynamics from a null-space basis of S,
the building's energy from drifts and velocities.
"""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.linalg import null_space, schur

import robsat_lib as rs
from robsat_lib.controllers import (BangBang, ControllerDesign, LQR, MBBC, SSMC, comparison_controllers,
                                    energy_weight, sliding_surface)

SYS = rs.three_story()
U_MAX = 700.0


@pytest.fixture(scope="module")
def chopra():
    return rs.el_centro(record="chopra")


@pytest.fixture(scope="module")
def designs(chopra):
    return comparison_controllers(SYS, U_MAX, motion=chopra)


@pytest.fixture(scope="module")
def uncontrolled(chopra):
    return rs.simulate(SYS, None, chopra)


def _jumps(u, u_max):
    """Number of sub-steps over which the force jumps by more than u_max (a near full-range switch)."""
    return int(np.sum(np.abs(np.diff(u)) > u_max))


# --------------------------------------------------------------------------- weights

def test_energy_weight_is_twice_strain_plus_kinetic_energy():
    rng = np.random.default_rng(0)
    x = rng.normal(size=6) * np.array([1e-2] * 3 + [1e-1] * 3)
    d = np.array([x[0], x[1] - x[0], x[2] - x[1]])
    by_hand = 980e3 * np.sum(d ** 2) + 1000.0 * np.sum(x[3:] ** 2)
    assert x @ energy_weight(SYS) @ x == pytest.approx(by_hand, rel=1e-12)


# --------------------------------------------------------------------------- LQR

def test_lqr_riccati_solution_has_zero_are_residual(designs):
    c = designs["LQR"]
    A, B, P, Q, r = SYS.A0, SYS.B[:, None], c.P, c.Q, c.r
    residual = A.T @ P + P @ A - P @ B @ B.T @ P / r + Q
    assert np.abs(residual).max() < 1e-8 * np.abs(Q).max()
    assert np.allclose(P, P.T) and np.linalg.eigvalsh(P).min() > 0


def test_lqr_riccati_solution_matches_the_hamiltonian_stable_subspace(designs):
    c = designs["LQR"]
    A, B, Q, r, n = SYS.A0, SYS.B[:, None], c.Q, c.r, SYS.n
    H = np.block([[A, -B @ B.T / r], [-Q, -A.T]])
    T, Z, k = schur(H, output="real", sort="lhp")
    assert k == n
    X1, X2 = Z[:n, :n], Z[n:, :n]
    P_ham = X2 @ np.linalg.inv(X1)
    P_ham = 0.5 * (P_ham + P_ham.T)  # this route is less accurate (ARE residual ~1e-6 vs ~1e-13)
    np.testing.assert_allclose(c.P, P_ham, rtol=0, atol=1e-5 * np.abs(P_ham).max())


def test_lqr_gain_is_r_inverse_bt_p_and_closed_loop_is_hurwitz(designs):
    c = designs["LQR"]
    K = SYS.B @ c.P / c.r  # N per unit of state
    np.testing.assert_allclose(c.gain * c.u_max, K, rtol=1e-12)
    assert np.max(np.linalg.eigvals(SYS.A0 - np.outer(SYS.B, K)).real) < 0


def test_tuned_lqr_peak_force_under_design_record_is_u_max(designs, chopra):
    res = rs.simulate(SYS, designs["LQR"], chopra)
    assert 0.97 * U_MAX <= res.peak_force <= U_MAX
    # the linear law itself never asked for more than u_max: the clip was idle
    lin = -(res.x @ designs["LQR"].gain) * U_MAX
    assert np.max(np.abs(lin)) <= U_MAX * (1 + 1e-9)


@pytest.mark.parametrize("u_max, record", [(350.0, "chopra"), (700.0, "peer")])
def test_lqr_retunes_for_another_force_limit_or_record(u_max, record):
    motion = rs.el_centro(record=record)
    c = LQR(SYS, u_max, motion=motion)
    res = rs.simulate(SYS, c, motion, u_max=u_max)
    assert 0.97 * u_max <= res.peak_force <= u_max


def test_lqr_designed_at_a_perturbed_theta_solves_that_riccati_equation():
    c = LQR(SYS, r=1e-3, theta=0.4)
    A, B = SYS.A(0.4), SYS.B[:, None]
    residual = A.T @ c.P + c.P @ A - c.P @ B @ B.T @ c.P / c.r + c.Q
    assert np.abs(residual).max() < 1e-8 * np.abs(c.Q).max()
    assert c.design_peak_force is None


# --------------------------------------------------------------------------- bang-bang family

def test_bang_bang_lyapunov_matrix_solves_the_lyapunov_equation(designs):
    c = designs["suboptimal bang-bang"]
    A, P, Q = SYS.A0, c.P, c.Q
    assert np.abs(A.T @ P + P @ A + Q).max() < 1e-8 * np.abs(Q).max()
    assert np.linalg.eigvalsh(P).min() > 0
    np.testing.assert_allclose(c.gain, SYS.B @ P)
    assert c.law == "sign"


def test_mbbc_uses_the_lqr_riccati_matrix_with_a_narrower_linear_zone(designs):
    lqr, mbbc = designs["LQR"], designs["MBBC"]
    np.testing.assert_allclose(mbbc.P, lqr.P)
    np.testing.assert_allclose(mbbc.gain, SYS.B @ lqr.P / mbbc.boundary_layer)
    assert mbbc.boundary_layer < lqr.boundary_layer  # steeper than the LQR line


def test_mbbc_with_boundary_layer_r_times_u_max_is_the_lqr(designs):
    lqr = designs["LQR"]
    m = MBBC(SYS, U_MAX, r=lqr.r, boundary_layer=lqr.r * U_MAX)
    np.testing.assert_allclose(m.gain, lqr.gain, rtol=1e-12)


def test_mbbc_boundary_layer_follows_the_documented_rule(designs, uncontrolled):
    m = designs["MBBC"]
    sigma_peak = np.max(np.abs(uncontrolled.x @ (SYS.B @ m.P)))
    assert m.boundary_layer == pytest.approx(0.1 * sigma_peak, rel=1e-12)


def test_sign_law_chatters_while_mbbc_does_not(designs, chopra):
    bb = rs.simulate(SYS, designs["suboptimal bang-bang"], chopra)
    mb = rs.simulate(SYS, designs["MBBC"], chopra)
    assert _jumps(bb.u, U_MAX) > 1000          # thousands of ±u_max switches in 31 s
    assert _jumps(mb.u, U_MAX) == 0
    switches = np.sum(np.diff(np.sign(bb.u)) != 0)
    assert switches / bb.t[-1] > 50            # well above any structural frequency (< 9 Hz)


# --------------------------------------------------------------------------- SSMC

def test_ssmc_sliding_surface_makes_the_equivalent_control_loop_hurwitz():
    S, _, poles = sliding_surface(SYS)
    A, B = SYS.A0, SYS.B
    assert S @ B > 0
    A_eq = (np.eye(SYS.n) - np.outer(B, S) / (S @ B)) @ A  # u_eq = -(SB)^-1 S A x keeps s = 0
    N = null_space(S[None, :])                              # basis of the surface s = 0
    np.testing.assert_allclose(S @ A_eq, 0, atol=1e-9 * np.abs(A).max())
    reduced = N.T @ A_eq @ N
    eig = np.linalg.eigvals(reduced)
    assert eig.real.max() < 0
    np.testing.assert_allclose(np.sort_complex(eig), np.sort_complex(poles), rtol=1e-8)


def test_ssmc_reduced_riccati_has_zero_residual():
    S, P1, _ = sliding_surface(SYS)
    v = SYS.B / np.linalg.norm(SYS.B)
    T = np.vstack([null_space(v[None, :]).T, v])
    Az, Qz = T @ SYS.A0 @ T.T, T @ energy_weight(SYS) @ T.T
    A11, A12, Q11, Q12, Q22 = Az[:-1, :-1], Az[:-1, -1:], Qz[:-1, :-1], Qz[:-1, -1:], Qz[-1, -1]
    G = P1 @ A12 + Q12
    residual = A11.T @ P1 + P1 @ A11 - G @ G.T / Q22 + Q11
    assert np.abs(residual).max() < 1e-8 * np.abs(Q11).max()


def test_ssmc_gain_is_surface_over_boundary_layer(designs, uncontrolled):
    c = designs["SSMC"]
    np.testing.assert_allclose(c.gain, c.switching / c.boundary_layer)
    assert c.boundary_layer == pytest.approx(0.1 * np.max(np.abs(uncontrolled.x @ c.switching)), rel=1e-12)


# --------------------------------------------------------------------------- closed loop

NAMES = ["LQR", "suboptimal bang-bang", "MBBC", "SSMC"]


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("theta", [0.0, 0.4, -0.4])
def test_every_controller_respects_u_max_and_reduces_every_peak_drift(designs, chopra, name, theta):
    c = designs[name]
    res = rs.simulate(SYS, c, chopra, theta=theta)
    free = rs.simulate(SYS, None, chopra, theta=theta)
    assert not res.diverged
    assert np.max(np.abs(res.u)) <= U_MAX
    # the law itself respects the limit: the simulator's clip did nothing
    np.testing.assert_allclose(res.u, c.force(res.x), rtol=0, atol=1e-9)
    assert np.all(res.peak_drift < free.peak_drift)


@pytest.mark.parametrize("name", ["MBBC", "SSMC"])
def test_saturation_controllers_beat_the_lqr_on_first_story_drift(designs, chopra, name):
    lqr = rs.simulate(SYS, designs["LQR"], chopra)
    sat = rs.simulate(SYS, designs[name], chopra)
    assert sat.peak_drift[0] < 0.95 * lqr.peak_drift[0]


@pytest.mark.parametrize("name", NAMES)
def test_free_decay_after_the_record_goes_to_rest(designs, chopra, name):
    res = rs.simulate(SYS, designs[name], chopra.with_zeros(20.0))
    tail = res.t > res.t[-1] - 1.0
    assert np.max(np.abs(res.drift[tail])) < 1e-2 * np.max(np.abs(res.drift))


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-1e3, 1e3, allow_nan=False), min_size=6, max_size=6))
def test_force_never_exceeds_u_max_for_any_state(designs, x):
    for c in designs.values():
        assert abs(float(c.force(np.array(x) * 1e-3))) <= c.u_max


def test_designs_are_feedback_laws_with_readable_repr(designs):
    for name, c in designs.items():
        assert isinstance(c, rs.FeedbackLaw) and isinstance(c, ControllerDesign)
        assert c.name == name and c.u_max == U_MAX and c.law in ("sat", "sign")
        assert name in repr(c)
        with pytest.raises(AttributeError):
            c.u_max = 1.0
        with pytest.raises(ValueError):
            c.gain[0] = 1.0


# --------------------------------------------------------------------------- bad inputs

@pytest.mark.parametrize("ctor", [LQR, BangBang, MBBC, SSMC])
@pytest.mark.parametrize("u_max", [0.0, -700.0, float("nan"), float("inf")])
def test_bad_u_max_is_refused_by_name(ctor, u_max):
    with pytest.raises(ValueError, match="u_max"):
        ctor(SYS, u_max)


@pytest.mark.parametrize("ctor", [LQR, BangBang, MBBC, SSMC])
@pytest.mark.parametrize("Q", [np.eye(5), np.full((6, 6), np.nan), np.diag([1, 1, 1, 1, 1, -1.0]),
                               np.triu(np.ones((6, 6)))])
def test_bad_Q_is_refused_by_name(ctor, Q):
    with pytest.raises(ValueError, match="Q"):
        ctor(SYS, U_MAX, Q=Q)


@pytest.mark.parametrize("ctor", [MBBC, SSMC])
@pytest.mark.parametrize("kwargs, name", [
    (dict(boundary_fraction=0.0), "boundary_fraction"), (dict(boundary_fraction=1.5), "boundary_fraction"),
    (dict(boundary_fraction=float("nan")), "boundary_fraction"),
    (dict(boundary_layer=float("nan")), "boundary_layer"), (dict(boundary_layer=-1.0), "boundary_layer"),
])
def test_bad_boundary_layers_are_refused_by_name(ctor, kwargs, name):
    with pytest.raises(ValueError, match=name):
        ctor(SYS, U_MAX, **kwargs)


@pytest.mark.parametrize("ctor", [LQR, MBBC])
@pytest.mark.parametrize("r", [0.0, -1.0, float("nan")])
def test_bad_control_weight_is_refused_by_name(ctor, r):
    with pytest.raises(ValueError, match="r must"):
        ctor(SYS, U_MAX, r=r)


def test_ssmc_refuses_a_Q_that_ignores_the_actuated_direction():
    Q = energy_weight(SYS).copy()
    Q[3, :] = Q[:, 3] = 0.0  # no weight on the first-floor velocity, the direction of B
    with pytest.raises(ValueError, match="Q"):
        SSMC(SYS, U_MAX, Q=Q)


def test_bad_theta_and_system_are_refused():
    with pytest.raises(ValueError, match="theta"):
        BangBang(SYS, theta=[np.nan] * 6)
    with pytest.raises(TypeError, match="system"):
        LQR("building")
