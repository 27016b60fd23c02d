"""The building model against eq. (28)-(29) written out by hand."""
import numpy as np
import pytest

import robsat_lib as rs
from robsat_lib.building import affine_P, energy_eps, energy_lyapunov, three_story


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


def _chain(v):
    """Stiffness-like matrix of a three-story chain with story values v (hand-written, not the library's)."""
    return np.diag([v[0] + v[1], v[1] + v[2], v[2]]) - np.diag(v[1:], 1) - np.diag(v[1:], -1)


def _paper_KC(th, k=980e3, c=1407.0):
    """K(θ), C(θ) of the paper's building rebuilt from the physical story values."""
    return _chain(k * (1 + th[:3])), _chain(c * (1 + th[3:]))


def test_energy_lyapunov_derivative_is_exactly_block_diagonal():
    """AᵀP + PA = −blockdiag(2εK, 2(C − εM)) for P = [[K + εC, εM], [εM, M]], at random θ of a long box."""
    b = three_story()
    M = 1000.0 * np.eye(3)
    rng = np.random.default_rng(0)
    for lower in (-0.99, -0.4, rng.uniform(-0.99, 0.0, 6)):
        P = energy_lyapunov(b, lower=lower)
        eps = P[0][0, 3] / 1000.0
        for th in np.vstack([b.vertices(lower, 1e5)[::9], rng.uniform(lower, 1e5, (20, 6))]):
            A = b.A(th)
            Q = affine_P(P, th)
            K, C = _paper_KC(th)
            Z = np.zeros((3, 3))
            # rounding is a few ulps of the terms summed, not of the result: P0 + Σθ_iP_i cancels K0 down
            # to 0.01 K0 at θ = −0.99, and the q-q̇ block of AᵀP + PA cancels K(θ) against K(θ)
            Qabs = np.abs(P[0]) + np.tensordot(np.abs(th), np.abs(P[1:]), axes=1)
            Aabs = np.abs(b.A0) + np.tensordot(np.abs(th), np.abs(b.A_i), axes=1)
            np.testing.assert_allclose(Q, np.block([[K + eps * C, eps * M], [eps * M, M]]), rtol=1e-12,
                                       atol=1e-12 * Qabs.max())
            L_ref = -np.block([[2 * eps * K, Z], [Z, 2 * (C - eps * M)]])
            terms = Aabs.T @ Qabs                       # entry by entry: the sizes summed into AᵀP + PA
            assert np.all(np.abs(A.T @ Q + Q @ A - L_ref) <= 1e-12 * (terms + terms.T))
    for i in range(6):      # (15) with equality, exactly: A_i and P_i touch disjoint blocks
        assert np.abs(b.A_i[i].T @ P[i + 1] + P[i + 1] @ b.A_i[i]).max() == 0.0


def test_energy_eps_is_half_the_smallest_damping_rate_at_the_lower_bound():
    import scipy.linalg as sla
    b = three_story()
    pattern = np.linalg.eigvalsh(_chain(np.ones(3)))[0]             # λ_min of [[2,-1,0],[-1,2,-1],[0,-1,1]]
    for lo in (-0.99, -0.4, 0.0, 2.0):                               # equal masses: ½ λ_min(C(θ̲))/m
        assert energy_eps(b, lo) == pytest.approx(0.5 * pattern * 1407.0 * (1 + lo) / 1000.0, rel=1e-12)
    lo = np.array([0.5, -0.9, 0.1, -0.99, -0.5, 0.3])                # per parameter: only the dampings count
    ref = 0.5 * np.linalg.eigvalsh(_chain(1407.0 * (1 + lo[3:])))[0] / 1000.0
    assert energy_eps(b, lo) == pytest.approx(ref, rel=1e-12)
    # unequal masses: the generalized eigenvalue of (C, M), by scipy
    m, k, c = [800.0, 1000.0, 1500.0], [9e5, 1e6, 1.1e6], [1200.0, 1400.0, 900.0]
    s = rs.shear_building(m, k, c)
    ref = 0.5 * sla.eigh(_chain(np.array(c) * 0.2), np.diag(m), eigvals_only=True)[0]
    assert energy_eps(s, -0.8) == pytest.approx(ref, rel=1e-12)
    # a slice keeps the others at θ = 0
    sl = b.restrict((0, 3))
    ref = 0.5 * np.linalg.eigvalsh(_chain(1407.0 * np.array([0.01, 1, 1])))[0] / 1000.0
    assert energy_eps(sl, -0.99) == pytest.approx(ref, rel=1e-12)
    assert energy_lyapunov(sl, lower=-0.99).shape == (3, 6, 6)


def test_energy_certificate_conditions_hold_at_every_vertex_of_long_boxes():
    """With ε from θ̲ = −0.99: K(ω) ≻ 0, C(ω) − εM ⪰ εM and K + εC − ε²M ≻ 0 (P ≻ 0) at every
    vertex of [−0.99, θ̄]^6, θ̄ up to 1e5, in closed form (no cancellation, so far from rounding)."""
    b = three_story()
    eps = energy_eps(b, -0.99)
    M = 1000.0 * np.eye(3)
    for ub in (1.0, 1e2, 1e4, 1e5):
        for w in b.vertices(-0.99, ub):
            K, C = _paper_KC(w)
            d = 1 / np.sqrt(np.diag(K))
            assert np.linalg.eigvalsh(K * d[:, None] * d).min() > 1e-8      # ≈ 1e-7 at worst: stiffness contrast
            assert np.linalg.eigvalsh(C / 1000.0).min() - eps >= eps * (1 - 1e-9)
            X = K + eps * C - eps ** 2 * M
            d = 1 / np.sqrt(np.diag(X))
            assert np.linalg.eigvalsh(X * d[:, None] * d).min() > 1e-8


def test_plain_energy_with_a_fixed_eps_fails_on_a_long_box():
    """The old P = [[K, εM], [εM, M]] with ε = 1e-3 is no certificate on [−0.99, 1e5]^6: its derivative
    −[[2εK, εC], [εC, 2(C − εM)]] is indefinite at ω = (−0.99, −0.99, −0.99, 1e5, 1e5, 1e5)."""
    b = three_story()
    eps = 1e-3
    P = energy_lyapunov(b, eps=eps, damping_term=False)
    w = np.r_[np.full(3, -0.99), np.full(3, 1e5)]
    K, C = _paper_KC(w)
    M = 1000.0 * np.eye(3)
    np.testing.assert_allclose(affine_P(P, w), np.block([[K, eps * M], [eps * M, M]]), rtol=1e-12,
                               atol=1e-12 * np.abs(K).max())
    L = -np.block([[2 * eps * K, eps * C], [eps * C, 2 * (C - eps * M)]])      # closed form
    d = 1 / np.sqrt(np.diag(-L))
    lam, vec = np.linalg.eigh(L * d[:, None] * d)
    assert lam[-1] > 1.0                          # ≈ 1.67 on a unit diagonal: rounding is ~1e-15
    # the formed AᵀP + PA agrees: a direction of clear increase of V
    A = b.A(w)
    x = d * vec[:, -1]
    Lf = A.T @ affine_P(P, w) + affine_P(P, w) @ A
    assert x @ Lf @ x > 0.5 * lam[-1] * (x / d) @ (x / d)
    # the same vertex with the rule's ε and the damping term: negative definite
    Pn = energy_lyapunov(b, lower=-0.99)
    Qn = affine_P(Pn, w)
    Ln = A.T @ Qn + Qn @ A
    dn = 1 / np.sqrt(np.diag(-Ln))
    assert np.linalg.eigvalsh(-Ln * dn[:, None] * dn).min() > 1e-9


@pytest.mark.parametrize("kwargs, word", [
    (dict(), "exactly one of lower"), (dict(lower=-0.5, eps=1e-3), "exactly one of lower"),
    (dict(lower=-1.0), "lower"), (dict(lower=[-0.5] * 5), "lower"), (dict(lower=np.nan), "lower"),
    (dict(eps=0.0), "eps"), (dict(eps=-1e-3), "eps"), (dict(eps=np.inf), "eps"), (dict(eps="x"), "eps"),
    (dict(lower=-0.5, damping_term=False), "eps"),
])
def test_energy_lyapunov_bad_inputs_name_the_argument(kwargs, word):
    with pytest.raises(ValueError, match=word):
        energy_lyapunov(three_story(), **kwargs)


def test_energy_lyapunov_needs_damping_and_masses():
    with pytest.raises(ValueError, match="positive definite"):
        energy_lyapunov(rs.shear_building([1e3] * 3, [1e6] * 3, [1e3, 0.0, 1e3]), lower=-0.5)
    b = three_story()
    with pytest.raises(ValueError, match="building model"):
        energy_lyapunov(rs.AffineSystem(b.A0, b.A_i, b.B, b.E), lower=-0.5)
    with pytest.raises(TypeError):                # lower and eps are keyword-only: no silent mix-up
        energy_lyapunov(b, 1e-3)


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
