"""Tests of robsat_lib.synthesis: Theorem 1, exact δ_max, the laws (12) and (16)."""
import numpy as np
import pytest
import scipy.linalg as sla

from robsat_lib import paper
from robsat_lib.building import AffineSystem, three_story
from robsat_lib.synthesis import (LMI_VARIANTS, PAPER_LMIS, PAPER_MA, S_matrix, delta_max, delta_sweep,
                                  paper_design, theorem1)
from robsat_lib.stability import check_certificate


@pytest.fixture(scope="module")
def building():
    return three_story()


@pytest.fixture(scope="module")
def design(building):
    return theorem1(building, -0.4, 0.4, PAPER_MA)


def test_paper_design_is_certified_and_eq20_holds_below_delta_max(building, design):
    assert design.status == "certified", design.certificate.message
    assert check_certificate(building, -0.4, 0.4, design.P, design.certificate.N, PAPER_MA).margin > 0
    dm = design.delta_max
    assert np.isfinite(dm) and dm > 0
    # independent check of (20), written out term by term in physical coordinates
    P0, B = design.P[0], building.B
    for d, sign in ((0.999 * dm, 1), (1.001 * dm, -1)):
        worst = np.inf
        for w in building.vertices(-0.4, 0.4):
            S = 2 * P0 @ np.outer(B, B) @ P0
            for i in range(6):
                S += w[i] * (P0 @ np.outer(B, B) @ design.P[i + 1] + design.P[i + 1] @ np.outer(B, B) @ P0)
            worst = min(worst, np.linalg.eigvalsh(PAPER_MA + d * S)[0])
        assert sign * worst > 0


def test_delta_sweep_agrees_with_the_generalized_eigenvalue(design):
    dm = design.delta_max
    grid = dm * np.geomspace(0.01, 2, 400)          # no point within 1e-3 of δ_max itself
    assert np.min(np.abs(grid / dm - 1)) > 1e-3
    sweep = design.delta_sweep(grid)
    assert sweep < dm < sweep * grid[1] / grid[0]


def test_scaling_P_divides_delta_max_by_the_square(building, design):
    d2 = delta_max(building, 3.0 * design.P, PAPER_MA, -0.4, 0.4)
    assert d2 == pytest.approx(design.delta_max / 9.0, rel=1e-9)


def test_saturated_law_is_bounded_and_the_closed_loop_decays(building, design):
    law = design.controller(u_max=700.0)
    assert law.law == "sat"
    x = np.random.default_rng(0).normal(size=(100, 6))
    assert np.all(np.abs(law(x)) <= 700.0 + 1e-9)
    # independent integrator: RK4 on ẋ = A(θ)x + B u(x), free decay from a large state
    V0 = design.P[0]
    for th in (np.full(6, 0.4), np.full(6, -0.4), np.r_[0.4, 0.4, 0.4, -0.4, -0.4, -0.4]):
        A = building.A(th)
        f = lambda x: A @ x + building.B * law(x)
        x = np.r_[0.02, 0.03, 0.04, 0, 0, 0]
        h = 2e-4
        Pth = design.P[0] + np.tensordot(th, design.P[1:], axes=1)
        V = [x @ Pth @ x]
        for _ in range(20000):
            k1 = f(x); k2 = f(x + h / 2 * k1); k3 = f(x + h / 2 * k2); k4 = f(x + h * k3)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        V.append(x @ Pth @ x)
        assert V[-1] < 0.5 * V[0]


def test_gain_scheduled_law_is_a_sign_law(building, design):
    law = design.gain_scheduled(np.full(6, 0.2))
    assert law.law == "sign"
    g = (design.P[0] + 0.2 * design.P[1:].sum(0)) @ building.B
    assert np.allclose(law.gain / np.linalg.norm(law.gain), g / np.linalg.norm(g))


@pytest.mark.parametrize("Ma, word", [(np.eye(5), "shape"), (-np.eye(6), "positive"), (np.triu(np.ones((6, 6))), "symmetric"),
                                      (np.full(6, np.nan), "NaN")])
def test_bad_Ma_raises(building, Ma, word):
    with pytest.raises(ValueError, match=word):
        theorem1(building, -0.4, 0.4, Ma)


def test_controller_refuses_delta_beyond_delta_max(design):
    with pytest.raises(ValueError, match="delta"):
        design.controller(delta=2 * design.delta_max)


def _norm(design):
    """‖(P0…PK, N1…NK)‖_F in physical units (no N for the unrelaxed LMIs)."""
    N = design.certificate.N
    return np.sqrt(np.sum(design.P ** 2) + (0.0 if N is None else np.sum(N ** 2)))


@pytest.mark.parametrize("lmis", ["exact", "relaxed"])
def test_radius_normalisation_puts_P_on_the_sphere_and_refuses_a_too_small_radius(building, lmis):
    """LMI Lab's feasibility radius: the design is the smallest solution scaled out to ‖(P, N)‖_F = R."""
    R = 1e9
    d = theorem1(building, -0.4, 0.4, 5e4, normalization="radius", radius=R, lmis=lmis)
    assert d.status == "certified"
    norm = _norm(d)
    assert norm == pytest.approx(R, rel=1e-6)
    rho = d.certificate.objective                      # the smallest norm the solver found
    assert 0 < rho < R
    # a radius below that smallest norm admits no solution: refused, with the reason
    tight = theorem1(building, -0.4, 0.4, 5e4, normalization="radius", radius=0.5 * rho, lmis=lmis)
    assert tight.status == "infeasible" and "radius" in tight.certificate.message
    # with P pinned to the sphere, δ_max grows linearly with μ_a (homogeneity of the LMIs)
    d_tenth = theorem1(building, -0.4, 0.4, 5e3, normalization="radius", radius=R, lmis=lmis)
    assert d_tenth.delta_max == pytest.approx(d.delta_max / 10, rel=1e-3)


@pytest.mark.parametrize("lmis", ["exact", "relaxed"])
def test_min_norm_is_the_radius_design_before_scaling(building, lmis):
    """"radius" is "min_norm" scaled out to R, so δ_max differs exactly by (‖(P, N)‖/R)²."""
    R = 1e9
    m = theorem1(building, -0.4, 0.4, PAPER_MA, normalization="min_norm", lmis=lmis)
    r = theorem1(building, -0.4, 0.4, PAPER_MA, normalization="radius", radius=R, lmis=lmis)
    assert m.status == r.status == "certified"
    norm = _norm(m)
    assert r.delta_max == pytest.approx(m.delta_max * (norm / R) ** 2, rel=1e-6)


def test_the_papers_design_is_section5s_box_and_Ma_with_the_named_variant(building):
    assert PAPER_LMIS in LMI_VARIANTS and np.array_equal(PAPER_MA, np.diag(paper.MA_DIAG))
    d = paper_design(system=building)
    ref = theorem1(building, -paper.THETA_E, paper.THETA_E, np.diag(paper.MA_DIAG), lmis=PAPER_LMIS)
    assert d.status == ref.status == "certified" and d.lmis == PAPER_LMIS
    assert np.isclose(d.delta_max, ref.delta_max, rtol=1e-9)
    # the raw ``relax`` form names its variant, and a bad name is refused where it enters
    assert theorem1(building, -0.4, 0.4, PAPER_MA, relax=True).lmis == "relaxed"
    with pytest.raises(ValueError, match="lmis"):
        theorem1(building, -0.4, 0.4, PAPER_MA, lmis="loose")


def _random_P(seed, n=6, K=6):
    rng = np.random.default_rng(seed)
    G = rng.normal(size=(n, n))
    P = [G @ G.T + n * np.eye(n)]
    for _ in range(K):
        H = rng.normal(size=(n, n))
        P.append(0.2 * (H + H.T))
    return np.array(P)


def _with_B(B):
    b = three_story()
    return AffineSystem(b.A0, b.A_i, B, b.E)


@pytest.fixture
def setup():
    """Random P0 … PK (P0 ≻ 0) and B: fast, no LMI solve; references from scipy and bisection."""
    P = _random_P(0)
    Ma = np.diag([5.0, 5.0, 5.0, 0.5, 0.5, 0.5])
    s = _with_B(np.random.default_rng(1).normal(size=6))
    return P, Ma, s, s.vertices(-0.4, 0.4)


def test_S_is_the_delta_term_of_the_lyapunov_derivative():
    # −βδ xᵀS(θ)x must equal 2xᵀP(θ)B u with u = −βδ BᵀP0 x (eq. (18))
    rng = np.random.default_rng(2)
    P, B = _random_P(3), rng.normal(size=6)
    s = _with_B(B)
    for _ in range(20):
        th, x = rng.uniform(-1, 1, 6), rng.normal(size=6)
        Pt = P[0] + np.tensordot(th, P[1:], axes=1)
        u = -0.7 * 3.0 * (B @ P[0] @ x)
        assert np.isclose(2 * x @ Pt @ B * u, -0.7 * 3.0 * x @ S_matrix(s, P, th) @ x, rtol=1e-10)


def test_delta_max_matches_scipy_generalized_eigenvalues(setup):
    P, Ma, s, V = setup
    ref = np.inf
    for w in V:
        lam = sla.eigh(S_matrix(s, P, w), Ma, eigvals_only=True)[0]
        if lam < 0:
            ref = min(ref, -1 / lam)
    assert np.isclose(delta_max(s, P, Ma, -0.4, 0.4), ref, rtol=1e-10)


def test_delta_max_is_the_boundary_of_eq_20(setup):
    P, Ma, s, V = setup
    d = delta_max(s, P, Ma, -0.4, 0.4)
    worst = lambda delta: min(np.linalg.eigvalsh(Ma + delta * S_matrix(s, P, w))[0] for w in V)
    assert worst(0.999 * d) > 0 > worst(1.001 * d)


def test_sweep_brackets_the_exact_value_to_one_grid_step(setup):
    P, Ma, s, V = setup
    d = delta_max(s, P, Ma, -0.4, 0.4)
    # 100 points from d/10 to 10d: the exponents -1 + 2k/99 never hit 0, so no grid point sits on
    # d, where the verdict of (20) would be decided by one rounding unit
    grid = d * np.geomspace(0.1, 10, 100)
    assert np.min(np.abs(grid / d - 1)) > 1e-3
    s = delta_sweep(s, P, Ma, -0.4, 0.4, grid)
    assert s < d < s * grid[1] / grid[0]


def test_delta_max_scales_as_one_over_alpha_squared_and_is_homogeneous(setup):
    P, Ma, s, V = setup
    d = delta_max(s, P, Ma, -0.4, 0.4)
    assert np.isclose(delta_max(s, 3 * P, Ma, -0.4, 0.4), d / 9, rtol=1e-10)
    # (αP, αM_a): δ_max/α, and the slope δ_max·BᵀP0 is unchanged
    assert np.isclose(delta_max(s, 3 * P, 3 * Ma, -0.4, 0.4) * 3, d, rtol=1e-10)


def test_zero_Ma_gives_zero_delta_when_S_is_indefinite(setup):
    P, _, s, V = setup
    assert delta_max(s, P, np.zeros((6, 6)), -0.4, 0.4) == 0.0


def test_no_upper_limit_when_every_S_is_semidefinite():
    # P_i = 0: S = 2 P0BBᵀP0 ⪰ 0, so any δ > 0 satisfies (20)
    P = _random_P(4)
    P[1:] = 0
    assert delta_max(_with_B(np.ones(6)), P, np.eye(6), -0.4, 0.4) == np.inf


def test_sweep_finds_nothing_below_the_grid(setup):
    P, Ma, s, V = setup
    d = delta_max(s, P, Ma, -0.4, 0.4)
    assert np.isnan(delta_sweep(s, P, Ma, -0.4, 0.4, d * np.geomspace(2, 10, 5)))
