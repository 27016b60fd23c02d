"""Tests of the chapter 5-6 helpers in robsat_lib.experiments (δ_max of eq. (20), S(ω) of (18)).

Fast: no LMI solve. P0 … PK are random symmetric matrices with a positive-definite P0; the
reference values come from scipy's generalized symmetric eigensolver and from bisection on
the smallest eigenvalue, not from the functions under test.
"""
import numpy as np
import pytest
import scipy.linalg as sla

from robsat_lib import experiments as ex
from robsat_lib.building import three_story


def _random_P(seed, n=6, K=6):
    rng = np.random.default_rng(seed)
    G = rng.normal(size=(n, n))
    P = [G @ G.T + n * np.eye(n)]
    for _ in range(K):
        H = rng.normal(size=(n, n))
        P.append(0.2 * (H + H.T))
    return np.array(P)


@pytest.fixture
def setup():
    b = three_story()
    P = _random_P(0)
    V = b.vertices(-0.4, 0.4)
    Ma = np.diag([5.0, 5.0, 5.0, 0.5, 0.5, 0.5])
    B = np.random.default_rng(1).normal(size=6)
    return P, Ma, B, V


def test_S_is_the_delta_term_of_the_lyapunov_derivative():
    # −βδ xᵀS(θ)x must equal 2xᵀP(θ)B u with u = −βδ BᵀP0 x (eq. (18))
    rng = np.random.default_rng(2)
    P, B = _random_P(3), rng.normal(size=6)
    for _ in range(20):
        th, x = rng.uniform(-1, 1, 6), rng.normal(size=6)
        Pt = P[0] + np.tensordot(th, P[1:], axes=1)
        u = -0.7 * 3.0 * (B @ P[0] @ x)
        assert np.isclose(2 * x @ Pt @ B * u, -0.7 * 3.0 * x @ ex.theorem1_S(P, B, th) @ x, rtol=1e-10)


def test_delta_max_exact_matches_scipy_generalized_eigenvalues(setup):
    P, Ma, B, V = setup
    ref = np.inf
    for w in V:
        lam = sla.eigh(ex.theorem1_S(P, B, w), Ma, eigvals_only=True)[0]
        if lam < 0:
            ref = min(ref, -1 / lam)
    assert np.isclose(ex.delta_max_exact(P, Ma, B, V), ref, rtol=1e-10)


def test_delta_max_exact_is_the_boundary_of_eq_20(setup):
    P, Ma, B, V = setup
    d = ex.delta_max_exact(P, Ma, B, V)
    worst = lambda delta: min(np.linalg.eigvalsh(Ma + delta * ex.theorem1_S(P, B, w))[0] for w in V)
    assert worst(0.999 * d) > 0 > worst(1.001 * d)


def test_sweep_brackets_the_exact_value_to_one_grid_step(setup):
    P, Ma, B, V = setup
    d = ex.delta_max_exact(P, Ma, B, V)
    # 100 points from d/10 to 10d: the exponents -1 + 2k/99 never hit 0, so no grid point sits on
    # d, where the verdict of (20) would be decided by one rounding unit
    grid = d * np.geomspace(0.1, 10, 100)
    assert np.min(np.abs(grid / d - 1)) > 1e-3
    s = ex.delta_max_sweep(P, Ma, B, V, grid)
    assert s < d < s * grid[1] / grid[0]


def test_delta_max_scales_as_one_over_alpha_squared_and_is_homogeneous(setup):
    P, Ma, B, V = setup
    d = ex.delta_max_exact(P, Ma, B, V)
    assert np.isclose(ex.delta_max_exact(3 * P, Ma, B, V), d / 9, rtol=1e-10)
    # (αP, αM_a): δ_max/α, and the slope δ_max·BᵀP0 is unchanged
    assert np.isclose(ex.delta_max_exact(3 * P, 3 * Ma, B, V) * 3, d, rtol=1e-10)


def test_zero_Ma_gives_zero_delta_when_S_is_indefinite(setup):
    P, _, B, V = setup
    assert ex.delta_max_exact(P, np.zeros((6, 6)), B, V) == 0.0


def test_no_upper_limit_when_every_S_is_semidefinite():
    # P_i = 0: S = 2 P0BBᵀP0 ⪰ 0, so any δ > 0 satisfies (20)
    P = _random_P(4)
    P[1:] = 0
    V = three_story().vertices(-0.4, 0.4)
    assert ex.delta_max_exact(P, np.eye(6), np.ones(6), V) == np.inf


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
