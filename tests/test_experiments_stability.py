"""Chapters 3-4 helpers of robsat_lib.experiments: slices, the energy certificate, box searches."""
import numpy as np
import pytest
import cvxpy as cp

from robsat_lib import experiments as ex
from robsat_lib import three_story


def test_slice_system_is_the_restriction_of_the_papers_building():
    s = ex.slice_system((0, 3))
    np.testing.assert_array_equal(s.A_i, three_story().restrict((0, 3)).A_i)


def _inline_quadratic(system, r):
    w = 30.0
    T = np.diag([1 / w] * 3 + [1.0] * 3)
    Pv = cp.Variable((6, 6), symmetric=True)
    cons = [Pv >> np.eye(6)]
    for om in system.vertices(-r, r):
        A = np.linalg.solve(T, system.A(om) @ T) / w
        cons.append(A.T @ Pv + Pv @ A << -np.eye(6))
    prob = cp.Problem(cp.Minimize(0), cons)
    prob.solve(solver="CLARABEL")
    return prob.status


def test_energy_wrappers_pass_every_argument_to_the_building_module():
    from robsat_lib.building import energy_eps, energy_lyapunov
    b = ex.current_building()
    np.testing.assert_array_equal(ex.energy_lyapunov(lower=-0.99), energy_lyapunov(b, lower=-0.99))
    np.testing.assert_array_equal(ex.energy_lyapunov(b, eps=1e-3, damping_term=False),
                                  energy_lyapunov(b, eps=1e-3, damping_term=False))
    assert ex.energy_eps(lower=-0.5) == energy_eps(b, -0.5)
    with pytest.raises(ValueError, match="lower"):
        ex.energy_lyapunov(lower=-1.0)


def test_symmetric_quadratic_radius_brackets_the_inline_lmi_verdict(tmp_path, monkeypatch):
    monkeypatch.setenv("ROBSAT_CACHE", str(tmp_path))
    out = ex.symmetric_quadratic_radius(params=(0, 3), rtol=0.05)
    assert out["radius"] < out["refused"] <= out["radius"] * 1.06
    s = ex.slice_system((0, 3))
    assert _inline_quadratic(s, out["radius"]) == "optimal"
    assert _inline_quadratic(s, out["refused"] * 1.05) == "infeasible"


def test_largest_upper_returns_a_bound_whose_box_is_certified(tmp_path, monkeypatch):
    monkeypatch.setenv("ROBSAT_CACHE", str(tmp_path))
    from robsat_lib.stability import aqs, check_certificate
    out = ex.largest_upper(params=(0,), lower=-0.9, relax=False, upper_bracket=(1.0, 100.0), rtol=0.1)
    s = ex.slice_system((0,))
    assert out["n_solves"] == len(out["steps"]) and out["lower"] == -0.9
    assert (out["upper"], "certified") in [(u, v) for u, v in out["steps"]]
    c = aqs(s, -0.9, out["upper"], relax=False)
    assert c.status == "certified"
    assert check_certificate(s, -0.9, out["upper"], c.P).margin > 0


def test_rank_one_factors_rebuild_every_A_i_and_refuse_other_matrices():
    b = three_story()
    for Ai in b.A_i:
        u, v = ex.rank_one_factors(Ai)
        np.testing.assert_allclose(np.outer(u, v), Ai, rtol=0, atol=1e-12 * np.abs(Ai).max())
        assert np.all((u == 0) | (np.abs(Ai).max(axis=1) > 0))          # exact zeros of A_i stay zeros
    with pytest.raises(ValueError, match="rank one"):
        ex.rank_one_factors(b.A0)
    with pytest.raises(ValueError, match="nonzero"):
        ex.rank_one_factors(np.zeros((3, 3)))


def test_multiconvexity_report_matches_numpy_eigenvalues_of_random_matrices():
    """For any symmetric P_i the extreme eigenvalues of A_iᵀP_i + P_iA_i are vᵀw ∓ ‖v‖‖w‖."""
    b = three_story()
    rng = np.random.default_rng(5)
    for _ in range(5):
        G = rng.normal(size=(7, 6, 6)) * 1e3
        P = G + G.transpose(0, 2, 1)
        rep = ex.multiconvexity_report(b, P)
        for i, Ai in enumerate(b.A_i):
            ev = np.linalg.eigvalsh(Ai.T @ P[i + 1] + P[i + 1] @ Ai)     # the reference: numpy directly
            scale = np.abs(ev).max()
            assert abs(rep["predicted_min"][i] - ev[0]) < 1e-9 * scale
            assert abs(rep["predicted_max"][i] - ev[-1]) < 1e-9 * scale
            assert rep["lam_min"][i] < 0 and rep["rank"][i] == 2        # a random P_i violates (15)


def test_multiconvexity_report_finds_rank_one_when_w_is_parallel_to_v():
    """P_i built by hand so that P_i u = α v (α ≥ 0): C_i = 2α v vᵀ, rank one, cos(w, v) = 1."""
    b = three_story()
    P = np.zeros((7, 6, 6))
    P[0] = np.eye(6)
    alphas = [0.0, 0.5, 2.0, 1.0, 3.0, 0.25]
    for i, (Ai, a) in enumerate(zip(b.A_i, alphas)):
        u, v = ex.rank_one_factors(Ai)
        # symmetric, and P u = a v: (v uᵀ + u vᵀ)u/uᵀu = v + u (vᵀu)/uᵀu, minus the u-component
        uu = u @ u
        Pi = a * (np.outer(v, u) + np.outer(u, v)) / uu - a * (v @ u) * np.outer(u, u) / uu ** 2
        np.testing.assert_allclose(Pi @ u, a * v, atol=1e-12 * max(1, abs(a)) * np.abs(v).max())
        P[i + 1] = Pi
    rep = ex.multiconvexity_report(b, P)
    for i, a in enumerate(alphas):
        C = b.A_i[i].T @ P[i + 1] + P[i + 1] @ b.A_i[i]
        u, v = ex.rank_one_factors(b.A_i[i])
        np.testing.assert_allclose(C, 2 * a * np.outer(v, v), atol=1e-9 * max(np.abs(C).max(), 1e-300))
        assert np.isclose(rep["alpha"][i], a, rtol=1e-9, atol=1e-12)
        assert rep["rank"][i] == (1 if a > 0 else 0)
        if a > 0:
            assert np.isclose(rep["cos_wv"][i], 1.0, rtol=1e-12)


def test_multiconvexity_formulations_agree_on_an_easy_slice_box(tmp_path, monkeypatch):
    """On the slice and an easy box both formulations certify; the cone's C_i is never positive definite."""
    monkeypatch.setenv("ROBSAT_CACHE", str(tmp_path))
    from robsat_lib.stability import check_certificate
    out = ex.multiconvexity_formulations(boxes=((-0.4, 0.4),), params=(0, 3))
    row = out["rows"][0]
    assert row["cone"]["status"] == row["equalities"]["status"] == "certified"
    s = ex.slice_system((0, 3))
    assert check_certificate(s, -0.4, 0.4, out["cone_P"]).margin > 0
    rep = ex.multiconvexity_report(s, out["cone_P"])
    assert np.all(rep["rel_min"] < 1e-9)            # the proposition: (15) holds only on the cone's boundary
