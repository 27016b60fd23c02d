"""Tests of robsat_lib.stability: certified verdicts are proofs, never guesses."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st, HealthCheck

from robsat_lib.building import AffineSystem, shear_building, three_story
from robsat_lib.stability import (aqs, quadratic_stability, check_certificate, largest_box, check_Ma,
                                  MARGIN_TOL, SEARCH_MARGIN)


@pytest.fixture(scope="module")
def building():
    return three_story()


@pytest.fixture(scope="module")
def one_story():
    return shear_building([1000.0], [980e3], [1407.0])


def _hurwitz(A):
    return np.max(np.linalg.eigvals(A).real) < 0


def test_quadratic_stability_refuses_a_box_that_aqs_certifies(building):
    qs = quadratic_stability(building, -0.4, 0.4)
    assert qs.status != "certified"
    c = aqs(building, -0.4, 0.4, relax=False)
    assert c.status == "certified", c.message
    assert c.P.shape == (7, 6, 6) and c.margin > 0


def test_aqs_certificate_survives_sampling(building):
    c = aqs(building, -0.4, 0.4, relax=False)
    rng = np.random.default_rng(0)
    thetas = rng.uniform(-0.4, 0.4, size=(2000, 6))
    for th in thetas:
        A = building.A(th)
        assert _hurwitz(A)
        Pth = c.P[0] + np.tensordot(th, c.P[1:], axes=1)
        # the Lyapunov inequality itself, checked directly in physical coordinates at each sample
        L = A.T @ Pth + Pth @ A
        assert np.linalg.eigvalsh(Pth)[0] > 0
        assert np.linalg.eigvalsh(L)[-1] < 0


def test_checker_rejects_a_hand_made_wrong_certificate(one_story):
    # independent reference: P = I is not a Lyapunov matrix for a lightly damped oscillator
    P = np.stack([np.eye(2), np.zeros((2, 2)), np.zeros((2, 2))])
    assert check_certificate(one_story, -0.1, 0.1, P).margin < 0
    # the energy-plus-cross-term matrix is one: hand-built from m, k, c
    m, k, c = 1000.0, 980e3, 1407.0
    eps = 0.5 * c / m
    P = np.array([[k + eps * c, eps * m], [eps * m, m]])
    A = one_story.A()
    assert np.linalg.eigvalsh(A.T @ P + P @ A)[-1] < 0       # independent check
    assert check_certificate(one_story, -1e-3, 1e-3, P).margin > 0


def test_the_check_certifies_the_energy_certificate_where_its_margin_is_well_above_the_floor(building):
    """The energy certificate with ε from θ̲ = −0.99 is exact on every [−0.99, θ̄]^6 (tests/test_building.py).
    The numpy check divides by 2‖A(ω)‖‖P(ω)‖, which grows like θ̄², so it can vouch for it only on short
    boxes: on θ̄ ≤ 10 its margin is ≥ 2.8e-10, hundreds of times its floor, and there it certifies; from
    θ̄ = 1e4 on the margin (3e-16 at 1e4) is thousands of times below the floor, and the check must not
    accept it. Between the two we assert no verdict: that is where the margin meets the floor."""
    from robsat_lib.building import energy_lyapunov
    P = energy_lyapunov(building, lower=-0.99)
    for ub in (1.0, 3.0, 10.0):
        assert check_certificate(building, -0.99, ub, P).margin > 100 * MARGIN_TOL
    for ub in (1e4, 1e5):
        r = check_certificate(building, -0.99, ub, P)
        assert abs(r.margin) < MARGIN_TOL / 100 and r.convexity_violation == 0.0


def test_box_with_unstable_vertex_is_never_certified(one_story):
    # stiffness factor 1 + θ1 = -0.5 < 0 at the lower vertex: A is unstable there
    c = aqs(one_story, [-1.5, -0.1], [0.5, 0.1])
    assert c.status == "infeasible"
    c = quadratic_stability(one_story, [-1.5, -0.1], [0.5, 0.1])
    assert c.status == "infeasible"


@pytest.mark.parametrize("bad", [
    dict(lower=0.4, upper=-0.4), dict(lower=[0.0, 0.1, 0.2], upper=1.0), dict(lower=np.nan, upper=1.0),
])
def test_bad_boxes_raise_naming_the_argument(one_story, bad):
    with pytest.raises(ValueError, match="lower|upper"):
        aqs(one_story, bad["lower"], bad["upper"])


@pytest.mark.parametrize("Ma, word", [
    (np.array([[1.0, 2.0], [0.0, 1.0]]), "symmetric"), (-np.eye(2), "positive definite"),
    (np.full((2, 2), np.nan), "NaN"), (np.eye(3), "shape"),
])
def test_bad_Ma_raises_naming_Ma(Ma, word):
    with pytest.raises(ValueError, match=f"Ma.*{word}|{word}.*Ma"):
        check_Ma(Ma, 2)


def test_largest_box_is_the_largest_certified_bound(one_story):
    r = largest_box(one_story, lower=-0.5, method="aqs", upper_bracket=(0.01, 5000.0), rtol=0.1,
                    progress=False)
    certified = [u for u, s in r.steps if s == "certified"]
    assert certified and r.upper == max(certified)
    assert all(s != "certified" for u, s in r.steps if u > r.upper)
    assert r.certificate.certified


def _random_system(draw, rank_one=False):
    n = draw(st.integers(2, 3))
    K = draw(st.integers(1, 2))
    vals = st.floats(-2, 2, allow_nan=False)
    A0 = np.array(draw(st.lists(vals, min_size=n * n, max_size=n * n))).reshape(n, n) - 2.5 * np.eye(n)
    if rank_one:        # A_i = u vᵀ: the unrelaxed LMIs then take (15) as equalities
        u = np.array(draw(st.lists(st.floats(-1, 1), min_size=K * n, max_size=K * n))).reshape(K, n)
        v = np.array(draw(st.lists(st.floats(-1, 1), min_size=K * n, max_size=K * n))).reshape(K, n)
        Ai = u[:, :, None] * v[:, None, :]
    else:
        Ai = np.array(draw(st.lists(st.floats(-1, 1), min_size=K * n * n, max_size=K * n * n))).reshape(K, n, n)
    return AffineSystem(A0, Ai, np.ones(n), np.zeros(n))


@settings(max_examples=12, deadline=None, suppress_health_check=list(HealthCheck))
@given(st.data())
def test_certified_random_boxes_contain_no_unstable_sample(data):
    sys = _random_system(data.draw)
    r = data.draw(st.floats(0.05, 1.5))
    c = aqs(sys, -r, r)
    if c.status == "certified":
        th = np.random.default_rng(1).uniform(-r, r, size=(500, sys.K))
        assert all(_hurwitz(sys.A(t)) for t in th)
        assert all(_hurwitz(sys.A(v)) for v in sys.vertices(-r, r))


@settings(max_examples=12, deadline=None, suppress_health_check=list(HealthCheck))
@given(st.data())
def test_certified_random_rank_one_boxes_contain_no_unstable_sample(data):
    """The same property through the equality form of (15) (relax=False, rank-one A_i)."""
    sys = _random_system(data.draw, rank_one=True)
    r = data.draw(st.floats(0.05, 3.0))
    c = aqs(sys, -r, r, relax=False)
    if c.status == "certified":
        th = np.random.default_rng(1).uniform(-r, r, size=(500, sys.K))
        assert all(_hurwitz(sys.A(t)) for t in th)
        assert all(_hurwitz(sys.A(v)) for v in sys.vertices(-r, r))
        assert check_certificate(sys, -r, r, c.P).margin > 0


@settings(max_examples=8, deadline=None, suppress_health_check=list(HealthCheck))
@given(st.floats(0.05, 2.0), st.floats(0.1, 1.0))
def test_obviously_unstable_system_is_never_certified(shift, r):
    # A0 has an eigenvalue +shift: every A(θ) in a small box is unstable
    A0 = np.diag([shift, -1.0])
    Ai = np.array([[[0.0, 0.1], [0.1, 0.0]]]) * 0.01
    sys = AffineSystem(A0, Ai, np.ones(2), np.zeros(2))
    assert aqs(sys, -r, r).status != "certified"
    assert quadratic_stability(sys, -r, r).status != "certified"


def test_an_infeasibility_claim_needs_a_certificate_that_passes_our_check():
    """A made-up dual vector must not pass as a proof of infeasibility."""
    from robsat_lib.stability import get_problem
    s = three_story()
    prob = get_problem(s, quadratic=True)
    A, b, cones = prob.conic_data(-0.4, 0.4)
    rng = np.random.default_rng(0)
    ok, _ = prob.check_farkas(A, b, cones, rng.normal(size=b.size))
    assert not ok


def test_a_well_posed_infeasible_problem_is_refuted_by_a_checked_farkas_certificate():
    """A(θ) between A1 = [[-1, a], [0, -1]] and A2 = A1ᵀ: both vertices are Hurwitz, but their
    midpoint has the eigenvalue a/2 − 1 > 0, so no common P can exist (it would also prove the
    midpoint stable). The infeasibility is strict (the Farkas vector lies inside the dual cone),
    so its reach ρ ≈ |bᵀz|/|Aᵀz| is set by rounding in |Aᵀz| (~1e-16) and sits about 50 times
    above the 1e14 a refutation needs, whatever the machine's last digits."""
    A1 = np.array([[-1.0, 10.0], [0.0, -1.0]])
    s = AffineSystem((A1 + A1.T) / 2, np.array([(A1 - A1.T) / 2]), np.ones(2), np.zeros(2))
    assert all(_hurwitz(s.A(v)) for v in s.vertices(-1.0, 1.0)) and not _hurwitz(s.A(0.0))
    cert = quadratic_stability(s, -1.0, 1.0)
    assert cert.status == "infeasible" and "passed the numpy check" in cert.message


# ----------------------------------------------------------------------------- (15) as equalities
def test_rank_one_multiconvexity_as_equalities_is_never_worse_than_the_cone(building):
    """(15) for rank-one A_i is P_i u = α_i v, α_i ≥ 0: fewer variables, the same feasible set.

    The cvxpy reference keeps (15) as a PSD cone, which has no interior; what its solver returns
    is solver-dependent (here it may end "optimal_inaccurate" and be inconclusive). Only the
    guaranteed half is asserted: the equality form certifies, and when the cone form certifies
    too, its objective cannot beat the exact optimum by more than its feasibility tolerance.
    """
    from robsat_lib.stability import get_problem, CvxpyLMIProblem, scaling
    prob = get_problem(building, relax=False)
    assert prob.uses_rank_one_reduction and prob.ny < prob.nx
    c = prob.solve(-0.4, 0.4)
    assert c.status == "certified", c.message
    ref = CvxpyLMIProblem(building, relax=False).solve(-0.4, 0.4, fallback=None)
    assert ref.status != "infeasible"                   # the box is feasible: never refuted
    if ref.certified:
        assert c.objective <= ref.objective * (1 + 1e-3)
    # each A_iᵀP_i + P_iA_i is 2α_i v vᵀ: rank one and ⪰ 0 up to rounding
    sc = scaling(building)
    Pt = sc.to_scaled(c.P, time=False)
    for i in range(building.K):
        Ci = sc.Ai[i].T @ Pt[i + 1] + Pt[i + 1] @ sc.Ai[i]
        ev = np.linalg.eigvalsh(Ci)
        assert ev[0] >= -1e-12 * max(ev[-1], 1e-300)
        assert np.sum(np.abs(ev) > 1e-9 * np.abs(ev).max()) <= 1


def test_a_full_rank_parameter_keeps_the_cone(one_story):
    """A_i of rank two (θ scales the whole A) cannot use the reduction; the cone stays, verdicts hold."""
    from robsat_lib.stability import get_problem
    A0 = one_story.A0
    s = AffineSystem(A0, np.stack([A0]), one_story.B, one_story.E)
    prob = get_problem(s, relax=False)
    assert not prob.uses_rank_one_reduction
    assert aqs(s, -0.5, 0.5, relax=False).status == "certified"     # A(θ) = (1+θ)A0: stable for θ > −1
    assert aqs(s, -1.5, 0.5, relax=False).status == "infeasible"    # (1+θ) < 0 at a vertex


def test_exact_multiconvexity_certifies_nested_table1_boxes(building):
    """θ ∈ [−0.99, θ̄]^6 (μ_a = 0, the shape of Table 1): the nested boxes on the way to the
    searched bound are all certified, with margins thousands of times above the check's floor
    (with (15) as a PSD cone, CvxpyLMIProblem, Clarabel calls θ̄ = 8 "infeasible": a wrong claim)."""
    for ub in (0.5, 1.0, 2.0):
        c = aqs(building, -0.99, ub, relax=False)
        assert c.status == "certified", (ub, c.message)
        assert check_certificate(building, -0.99, ub, c.P).margin > 1000 * MARGIN_TOL


def test_a_search_certifies_every_step_above_its_margin(building):
    """largest_box's verdicts use SEARCH_MARGIN, and its reported bound is certified and rounded down."""
    r = largest_box(building, lower=-0.99, relax=False, upper_bracket=(0.5, 20.0), grid_points=3, rtol=0.2,
                    progress=False)
    assert r.margin_tol == SEARCH_MARGIN and r.certificate.margin > SEARCH_MARGIN
    assert 0 < r.reported <= r.upper
    assert check_certificate(building, -0.99, r.reported, r.certificate.P).margin > 0   # a sub-box


def test_an_almost_certificate_of_infeasibility_does_not_refute_a_feasible_box():
    """Clarabel calls [−0.999, 1000]² of the (θ1, θ4) slice (almost) infeasible, but the box is
    AQS: the energy Lyapunov function of chapter 2 proves it for any box in θ > −1. Its Farkas
    vector is off the dual cone by ~1e-10 and excludes only solutions of size ≲ 1e4, so the
    verdict must not be "infeasible"."""
    from robsat_lib import experiments as ex
    s = ex.slice_system((0, 3))
    c = aqs(s, -0.999, 1000.0, relax=False)
    assert c.status != "infeasible", c.message


# ----------------------------------------------------------------------------- reused Clarabel solvers
def _same_certificate(a, b):
    """Everything but the timings, compared exactly."""
    def same(x, y):
        return (x is None and y is None) or (x is not None and y is not None and np.array_equal(x, y, equal_nan=True))
    return (a.status == b.status and a.message == b.message and same(a.P, b.P) and same(a.N, b.N)
            and np.array_equal([a.margin, a.objective], [b.margin, b.objective], equal_nan=True))


@pytest.mark.parametrize("structure, boxes, extra", [
    # Theorem 1 with the paper's M_a: the re-solve of the lab and of the benchmark
    (dict(relax=False, with_Ma=True), [(-0.4, 0.4, "paper"), (-0.3, 0.35, "paper"), (-0.2, 0.2, "paper")], {}),
    # a Farkas certificate (z mapped back through the scaling) between two certificates
    (dict(quadratic=True), [(-0.05, 0.05, None), (-0.01, 0.01, None), (-0.2, 0.2, None)], {}),
    # every step of the ladder runs (max_iter stops each early): three solvers, each reused
    (dict(relax=False, with_Ma=True), [(-0.4, 0.4, "paper"), (-0.3, 0.35, "paper")], {"max_iter": 4}),
    # N_i ⪰ 0 and the radius's second-order cone
    (dict(relax=True, normalization="radius"), [(-0.5, 0.5, None), (-0.3, 0.6, None)], {}),
])
def test_a_reused_solver_gives_what_a_new_solver_gives_bit_for_bit(building, structure, boxes, extra):
    """A Clarabel solver updated with a box's data returns exactly what a new one returns, whatever
    it solved before (its own equilibration would carry over from the first data: it is off, and
    the scaling is computed from each box's data); the first box is solved again at the end."""
    from robsat_lib.paper import MA
    from robsat_lib.stability import get_problem
    prob = get_problem(building, **structure)
    assert prob.reusable(extra)
    first = None
    for lo, up, Ma in boxes + boxes[:1]:
        M = np.diag(MA) if Ma == "paper" else None
        kept = prob.solve(lo, up, M, **extra)
        new = prob.solve(lo, up, M, reuse=False, **extra)
        assert _same_certificate(kept, new), (lo, up, kept.message, new.message)
        first = kept if first is None else first
    assert _same_certificate(first, kept)
    assert prob.kept_solvers >= 1


def test_reuse_does_not_change_the_verdicts_or_the_margins_of_the_benchmark_boxes(building):
    """The benchmark's Theorem 1 boxes: certified, with the margin and δ_max a new solver gives."""
    from robsat_lib import theorem1, PAPER_MA
    for e in (0.4, 0.385, 0.37):
        kept = theorem1(building, -e, e, PAPER_MA)
        new = theorem1(building, -e, e, PAPER_MA, reuse=False)
        assert kept.status == new.status == "certified"
        assert kept.certificate.margin == new.certificate.margin and kept.delta_max == new.delta_max
        assert check_certificate(building, -e, e, kept.P, Ma=PAPER_MA).margin == kept.certificate.margin


def test_a_structure_clarabel_can_split_falls_back_to_a_new_solver_each_time(building):
    """N_i = λ_i I leaves entries of the (26) blocks empty, so Clarabel's chordal decomposition may
    split them and then refuses data updates: such a structure keeps no solver, and still certifies."""
    from robsat_lib.stability import get_problem
    prob = get_problem(building, relax="scalar")
    assert not prob.psd_blocks_dense and not prob.reusable()
    for e in (0.5, 0.4):
        c = prob.solve(-e, e)
        assert c.status == "certified", c.message
        assert check_certificate(building, -e, e, c.P, c.N).margin > MARGIN_TOL
    assert prob.kept_solvers == 0


def test_asking_for_clarabels_own_equilibration_falls_back_to_a_new_solver(building):
    from robsat_lib.stability import get_problem, solver_settings
    prob = get_problem(building, relax=False, positivity="all")
    with solver_settings(equilibrate_enable=True):
        assert not prob.reusable()
        c = prob.solve(-0.3, 0.3)
    assert c.status == "certified", c.message
    assert prob.kept_solvers == 0
    assert prob.reusable() and prob.solve(-0.3, 0.3).status == "certified" and prob.kept_solvers == 1


@settings(max_examples=25, deadline=None, suppress_health_check=list(HealthCheck))
@given(st.lists(st.floats(-0.99, 2.0), min_size=12, max_size=12), st.sampled_from(["none", "full", "radius", "quadratic"]))
def test_every_box_fits_the_structures_sparsity_pattern(bounds, kind):
    """The pattern a reused solver is built on holds every box's nonzeros (boxes with a bound at 0
    included: their zeros stay explicit), so an update never meets an entry it has no place for."""
    from robsat_lib.stability import get_problem
    s = three_story()
    lo = np.minimum(bounds[:6], bounds[6:])
    up = np.maximum(bounds[:6], bounds[6:]) + 1e-3
    lo[0] = 0.0                                  # a zero coordinate on every vertex
    kw = {"none": dict(relax=False), "full": dict(relax=True), "radius": dict(relax=False, normalization="radius"),
          "quadratic": dict(quadratic=True)}[kind]
    prob = get_problem(s, **kw)
    try:
        A, b, cones = prob.conic_data(lo, up)
    except ValueError:                           # a vertex that is not Hurwitz: nothing to assemble
        return
    pat = prob.pattern
    outside = np.ones(A.size, dtype=bool)
    outside[pat.flat] = False
    assert not np.any(A.ravel()[outside])
    np.testing.assert_array_equal(pat.csc(pat.values(A)).toarray(), A)


def test_the_pattern_refuses_a_matrix_with_an_entry_outside_it(building):
    from robsat_lib.stability import get_problem
    prob = get_problem(building, quadratic=True)
    A, b, cones = prob.conic_data(-0.01, 0.01)
    hole = np.setdiff1d(np.arange(A.size), prob.pattern.flat)[0]
    A.ravel()[hole] = 1.0
    with pytest.raises(ValueError, match="outside the structural pattern"):
        prob.pattern.values(A)


def test_the_equilibration_balances_rows_and_columns_and_keeps_each_cone_a_cone(building):
    """Ruiz scaling narrows the spread of the rows' and columns' largest |entries| of
    diag(e)·A·diag(d) (the radius normalisation's cone rows span five decades here), and scales
    each PSD or second-order block by one number (else s ∈ K would not map to s̄ ∈ K)."""
    from robsat_lib.stability import get_problem
    from robsat_lib.stability.driver import equilibrate
    prob = get_problem(building, relax=False, normalization="radius")
    A, b, cones = prob.conic_data(-0.4, 0.4)
    d, e = equilibrate(prob.pattern.values(A), prob.pattern, cones)

    def spread(M, axis):
        m = np.abs(M).max(axis=axis)
        return m.max() / m[m > 0].min()
    S = A * e[:, None] * d[None, :]
    assert spread(S, 0) < spread(A, 0) / 10 and spread(S, 1) < spread(A, 1) / 10
    off = 0
    for kind, dim in cones:
        if kind != "nonneg":
            assert np.ptp(e[off:off + dim]) <= 1e-12 * e[off]
        off += dim
    assert any(kind == "soc" for kind, _ in cones)


def test_concurrent_solves_of_one_structure_agree(building):
    """Two threads solving at once: one updates the kept solver, the other builds its own."""
    from concurrent.futures import ThreadPoolExecutor
    from robsat_lib.stability import get_problem
    prob = get_problem(building, relax=False, normalization="min_norm")
    ref = prob.solve(-0.3, 0.3, reuse=False)
    with ThreadPoolExecutor(2) as pool:
        out = list(pool.map(lambda _: prob.solve(-0.3, 0.3), range(2)))
    assert all(_same_certificate(ref, c) for c in out)
