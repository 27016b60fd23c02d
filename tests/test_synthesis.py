"""Tests of robsat_lib.synthesis: Theorem 1, exact δ_max, the laws (12) and (16)."""
import numpy as np
import pytest

from robsat_lib.building import three_story
from robsat_lib.synthesis import theorem1, delta_max, PAPER_MA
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


@pytest.mark.parametrize("relax", [False, True])
def test_radius_normalisation_puts_P_on_the_sphere_and_refuses_a_too_small_radius(building, relax):
    """LMI Lab's feasibility radius: the design is the smallest solution scaled out to ‖(P, N)‖_F = R."""
    R = 1e9
    d = theorem1(building, -0.4, 0.4, 5e4, normalization="radius", radius=R, relax=relax)
    assert d.status == "certified"
    norm = _norm(d)
    assert norm == pytest.approx(R, rel=1e-6)
    rho = d.certificate.objective                      # the smallest norm the solver found
    assert 0 < rho < R
    # a radius below that smallest norm admits no solution: refused, with the reason
    tight = theorem1(building, -0.4, 0.4, 5e4, normalization="radius", radius=0.5 * rho, relax=relax)
    assert tight.status == "infeasible" and "radius" in tight.certificate.message
    # with P pinned to the sphere, δ_max grows linearly with μ_a (homogeneity of the LMIs)
    d_tenth = theorem1(building, -0.4, 0.4, 5e3, normalization="radius", radius=R, relax=relax)
    assert d_tenth.delta_max == pytest.approx(d.delta_max / 10, rel=1e-3)


@pytest.mark.parametrize("relax", [False, True])
def test_min_norm_is_the_radius_design_before_scaling(building, relax):
    """"radius" is "min_norm" scaled out to R, so δ_max differs exactly by (‖(P, N)‖/R)²."""
    R = 1e9
    m = theorem1(building, -0.4, 0.4, PAPER_MA, normalization="min_norm", relax=relax)
    r = theorem1(building, -0.4, 0.4, PAPER_MA, normalization="radius", radius=R, relax=relax)
    assert m.status == r.status == "certified"
    norm = _norm(m)
    assert r.delta_max == pytest.approx(m.delta_max * (norm / R) ** 2, rel=1e-6)
