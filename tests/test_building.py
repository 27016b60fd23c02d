"""The building model against eq. (28)-(29) written out by hand."""
import numpy as np
import pytest

import robsat_lib as rs
from robsat_lib.building import affine_P, energy_lyapunov, three_story


def _paper_matrices(m=1000.0, k=980e3, c=1407.0):
    """Eq. (29) of the paper, typed entry by entry (every story identical)."""
    A0 = np.zeros((6, 6))
    A0[0, 3] = A0[1, 4] = A0[2, 5] = 1
    A0[3, :] = [-(k + k) / m, k / m, 0, -(c + c) / m, c / m, 0]
    A0[4, :] = [k / m, -(k + k) / m, k / m, c / m, -(c + c) / m, c / m]
    A0[5, :] = [0, k / m, -k / m, 0, c / m, -c / m]
    A = np.zeros((6, 6, 6))
    A[0][3, 0] = -k / m
    A[1][3, 0:2] = [-k / m, k / m]
    A[1][4, 0:2] = [k / m, -k / m]
    A[2][4, 1:3] = [-k / m, k / m]
    A[2][5, 1:3] = [k / m, -k / m]
    A[3][3, 3] = -c / m
    A[4][3, 3:5] = [-c / m, c / m]
    A[4][4, 3:5] = [c / m, -c / m]
    A[5][4, 4:6] = [-c / m, c / m]
    A[5][5, 4:6] = [c / m, -c / m]
    B = np.array([0, 0, 0, 1 / m, 0, 0])
    E = np.array([0, 0, 0, -1, -1, -1.0])
    return A0, A, B, E


def test_three_story_matches_eq_29_entry_by_entry():
    s = rs.three_story()
    A0, A, B, E = _paper_matrices()
    np.testing.assert_allclose(s.A0, A0, rtol=1e-14)
    np.testing.assert_allclose(s.A_i, A, rtol=1e-14)
    np.testing.assert_array_equal(s.B, B)
    np.testing.assert_array_equal(s.E, E)


def test_A_of_theta_is_the_building_with_scaled_stiffness_and_damping():
    rng = np.random.default_rng(0)
    base = rs.three_story()
    for _ in range(5):
        th = rng.uniform(-0.9, 2.0, size=6)
        k = 980e3 * (1 + th[:3])
        c = 1407.0 * (1 + th[3:])
        direct = rs.shear_building([1000.0] * 3, k, c)
        np.testing.assert_allclose(base.A(th), direct.A0, rtol=1e-12, atol=1e-9)


def test_nominal_modal_frequencies_are_the_papers_building():
    f = rs.modal_frequencies_hz(rs.three_story())
    np.testing.assert_allclose(f, [2.217, 6.213, 8.978], atol=1e-3)


def test_vertices_enumerate_all_corners():
    s = rs.three_story()
    V = s.vertices(-0.4, 0.4)
    assert V.shape == (64, 6)
    assert len({tuple(v) for v in V}) == 64
    assert set(np.unique(V)) == {-0.4, 0.4}


def test_drift_and_acceleration_matrices():
    s = rs.three_story()
    x = np.array([1.0, 3.0, 6.0, 0, 0, 0])
    np.testing.assert_allclose(s.drift_matrix() @ x, [1.0, 2.0, 3.0])
    C, D = s.abs_acc_matrices()
    # absolute acceleration = spring + damper + actuator forces / mass
    np.testing.assert_allclose(C @ x + D * 500.0, (s.A0 @ x)[3:] + s.B[3:] * 500.0)


@pytest.mark.parametrize("kwargs, word", [
    (dict(masses=[1, 1], stiffnesses=[1], dampings=[1, 1]), "stiffnesses"),
    (dict(masses=[1, -1], stiffnesses=[1, 1], dampings=[1, 1]), "masses"),
    (dict(masses=[1, 1], stiffnesses=[1, np.nan], dampings=[1, 1]), "stiffnesses"),
    (dict(masses=[1, 1], stiffnesses=[1, 1], dampings=[1, 1], actuator_story=3), "actuator_story"),
])
def test_bad_building_inputs_name_the_argument(kwargs, word):
    with pytest.raises(ValueError, match=word):
        rs.shear_building(**kwargs)


@pytest.mark.parametrize("lower, upper, word", [
    (0.4, -0.4, "lower"), ([0.1] * 5, 0.4, "lower"), (-0.4, np.nan, "upper"),
])
def test_bad_boxes_name_the_argument(lower, upper, word):
    with pytest.raises(ValueError, match=word):
        rs.three_story().vertices(lower, upper)


def test_theta_of_wrong_length_is_refused():
    with pytest.raises(ValueError, match="theta"):
        rs.three_story().A([0.1, 0.2])


def test_actuator_in_upper_story_pushes_both_floors():
    s = rs.shear_building([1000.0] * 3, [1e6] * 3, [1e3] * 3, actuator_story=2)
    np.testing.assert_allclose(s.B, [0, 0, 0, -1e-3, 1e-3, 0])


def test_restrict_keeps_only_the_chosen_parameters():
    b = three_story()
    s = b.restrict((0, 3))
    assert s.K == 2 and s.parameter_names == ("k1", "c1")
    th = np.array([0.3, -0.5])
    full = np.zeros(6); full[[0, 3]] = th
    np.testing.assert_allclose(s.A(th), b.A(full), rtol=1e-14)
    for bad in ((), (0, 0), (6,), (-1,)):
        with pytest.raises(ValueError, match="params"):
            b.restrict(bad)


def test_energy_lyapunov_is_an_aqs_certificate_on_a_huge_box():
    b = three_story()
    P = energy_lyapunov(b, eps=1e-3)
    M = np.diag(b.masses)
    rng = np.random.default_rng(0)
    for th in np.vstack([b.vertices(-0.99, 1000.0)[::7], rng.uniform(-0.99, 1000.0, (20, 6))]):
        A = b.A(th)
        Q = P[0] + np.tensordot(th, P[1:], axes=1)
        # independent reference: stiffness and damping matrices rebuilt from the physical parameters
        k, c = 980e3 * (1 + th[:3]), 1407.0 * (1 + th[3:])
        Kc = np.diag([k[0] + k[1], k[1] + k[2], k[2]]) - np.diag(k[1:], 1) - np.diag(k[1:], -1)
        Cc = np.diag([c[0] + c[1], c[1] + c[2], c[2]]) - np.diag(c[1:], 1) - np.diag(c[1:], -1)
        L_ref = -np.block([[2e-3 * Kc, 1e-3 * Cc], [1e-3 * Cc, 2 * (Cc - 1e-3 * M)]])
        L = A.T @ Q + Q @ A
        np.testing.assert_allclose(L, L_ref, rtol=1e-9, atol=1e-9 * np.abs(L_ref).max())
        d = 1 / np.sqrt(np.diag(-L))
        assert np.linalg.eigvalsh(-L * d[:, None] * d).min() > 0
        assert np.linalg.eigvalsh(Q).min() > 0
    for i in range(6):
        assert np.abs(b.A_i[i].T @ P[i + 1] + P[i + 1] @ b.A_i[i]).max() == 0.0
    with pytest.raises(ValueError, match="eps"):
        energy_lyapunov(b, eps=0.0)


def test_affine_P_is_P0_plus_the_weighted_sum_for_one_theta_and_a_stack():
    rng = np.random.default_rng(0)
    P = rng.normal(size=(7, 6, 6))
    th = rng.uniform(-1, 1, size=(4, 6))
    ref = [P[0] + sum(t[i] * P[i + 1] for i in range(6)) for t in th]
    np.testing.assert_allclose(affine_P(P, th), ref, rtol=1e-13)
    np.testing.assert_allclose(affine_P(P, th[0]), ref[0], rtol=1e-13)
    np.testing.assert_allclose(affine_P(P, 0.5), P[0] + 0.5 * P[1:].sum(axis=0), rtol=1e-13)
    with pytest.raises(ValueError, match="theta"):
        affine_P(P, np.zeros(5))
