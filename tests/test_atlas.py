"""The design atlas (robsat_lib.lab.atlas) and the lab's one-solve-per-shape designs (lab.designs).

Small grids on the paper's building in temporary directories: what is stored is certified by the
numpy check, a hit is the design the lab computes live, a build resumes, a lookup writes nothing,
and a dask LocalCluster's client builds the atlas as it is. The derivation from one solve per
shape of M_a is checked against direct solves (the objective the normalisation minimises, to the
solver's accuracy) and against an independent test of δ_max on (20).
"""
from __future__ import annotations

import concurrent.futures as cf
import json
import multiprocessing
import os
import threading

import numpy as np
import pytest

from robsat_lib import synthesis
from robsat_lib.lab import atlas as A
from robsat_lib.lab import designs as D
from robsat_lib.lab.model import Settings
from robsat_lib.stability import MARGIN_TOL, check_certificate

SYSTEM = D._paper_building()
# two classes that solve fast (Theorem 1's LMIs, the paper's shape): a certified box and θ_e = 1,
# whose vertex θ = −1 is not Hurwitz; three μ_a, the paper's among them
TINY = A.AtlasGrid((0.4, 1.0), (1e3, 5e5, 1e7), shapes=("paper",), normalizations=("min_trace",), lmis=("exact",))


def Ma_of(mu, shape="paper", te=0.4, norm="min_trace", lmis="exact"):
    return Settings(theta_e=te, mu_a=mu, ma_shape=shape, normalization=norm, lmis=lmis).Ma(SYSTEM.n)


def snapshot(root):
    out = {}
    for dirpath, _, files in os.walk(root):
        for f in files:
            st = os.stat(os.path.join(dirpath, f))
            out[os.path.join(dirpath, f)] = (st.st_mtime_ns, st.st_size)
    return out


@pytest.fixture(scope="module")
def tiny_atlas(tmp_path_factory):
    """TINY built by a spawned process (the default kind of pool), so hits come from another process."""
    root = tmp_path_factory.mktemp("atlas")
    with cf.ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
        report = A.build_atlas(pool, grid=TINY, path=root, progress=False)
    return root, report


class CountingSolves:
    """Counts the Theorem 1 solves made in this process (the atlas's tasks run in threads here)."""

    def __init__(self, monkeypatch):
        self.n, self.lock = 0, threading.Lock()
        real = synthesis.theorem1

        def counted(*args, **kwargs):
            with self.lock:
                self.n += 1
            return real(*args, **kwargs)
        monkeypatch.setattr(synthesis, "theorem1", counted)


class FailingAfter(cf.ThreadPoolExecutor):
    """An executor that takes ``k`` tasks and then refuses every other (an interrupted build)."""

    def __init__(self, k):
        super().__init__(max_workers=1)
        self.k, self.taken = k, 0

    def submit(self, fn, *args, **kwargs):
        if self.taken >= self.k:
            raise RuntimeError("the cluster went away")
        self.taken += 1
        return super().submit(fn, *args, **kwargs)


# ----------------------------------------------------------------------------- the grid
def test_the_lab_grid_is_read_off_the_sliders_the_widgets_use():
    widgets = pytest.importorskip("ipywidgets")
    from robsat_lib.lab.widgets import build_controls, link_groups
    names = SYSTEM.parameter_names
    c = build_controls(widgets, names, link_groups(names), Settings())
    grid = A.AtlasGrid.lab()
    te = (c.theta_e.min, c.theta_e.max, c.theta_e.step)
    assert (grid.theta_e[0], grid.theta_e[-1]) == pytest.approx(te[:2]) and len(grid.theta_e) == 20
    assert np.allclose(np.diff(grid.theta_e), te[2]) and 0.4 in grid.theta_e
    mu = (c.mu_a.base, c.mu_a.min, c.mu_a.max, c.mu_a.step)
    on_slider = [float(f"{mu[0] ** (mu[1] + k * mu[3]):.6g}") for k in range(round((mu[2] - mu[1]) / mu[3]) + 1)]
    assert set(grid.mu_a) == set(on_slider) | {5e5}          # the slider's values and the paper's preset
    assert grid.shapes == ("identity", "paper") and set(grid.normalizations) == {"radius", "min_trace"}
    assert set(grid.lmis) == {"exact", "relaxed"} and (grid.n_classes, grid.n_designs) == (160, 4800)


def test_every_ma_of_a_class_has_the_class_shape_bit_for_bit():
    for task in A.AtlasGrid.lab().tasks():
        for Ma in task["Ma"]:
            te, shape, s = D.class_key(task["theta_e"], Ma)
            assert shape == tuple(task["shape"]) and te == task["theta_e"]
            assert max(shape) == 1.0 and s == max(Ma)


# ----------------------------------------------------------------------------- what is stored
def test_stored_designs_are_certified_by_the_numpy_check_with_an_exact_delta_max(tiny_atlas):
    root, report = tiny_atlas
    assert report.built == 2 and report.complete and report.statuses == {"certified": 3, "infeasible": 3}
    for mu in TINY.mu_a:
        d = A.lookup(0.4, Ma_of(mu), "min_trace", "exact", path=root)
        assert d.status == "certified" and d.source == "atlas" and d.margin > MARGIN_TOL
        assert d.check.margin == d.margin and d.check.lyapunov_margin > 0 and d.check.positivity_margin > 0
        # the stored matrices, scaled to this M_a, pass the check again, and δ_max is where (20) fails
        rec = json.loads(next(A.atlas_dir(root).glob("min_trace.exact.paper.te0.4.json")).read_text())
        P = max(Ma_of(mu)) * np.array(rec["class"]["P"])
        assert check_certificate(SYSTEM, -0.4, 0.4, P, None, np.diag(Ma_of(mu))).margin > MARGIN_TOL
        assert np.allclose(P[0] @ SYSTEM.B, d.switching, rtol=1e-12, atol=0)
        assert synthesis.condition20_margin(SYSTEM, P, np.diag(Ma_of(mu)), -0.4, 0.4, 0.999 * d.delta_max) > 0
        assert synthesis.condition20_margin(SYSTEM, P, np.diag(Ma_of(mu)), -0.4, 0.4, 1.001 * d.delta_max) < 0
        bad = A.lookup(1.0, Ma_of(mu, te=1.0), "min_trace", "exact", path=root)
        assert bad.status == "infeasible" and not bad.usable and "Hurwitz" in bad.message


def test_an_atlas_hit_is_the_design_the_lab_solves_live(tiny_atlas):
    root, _ = tiny_atlas
    for mu in (1e3, 5e5):
        hit = A.lookup(0.4, Ma_of(mu), "min_trace", "exact", path=root)
        live = D.lab_design(SYSTEM, 0.4, Ma_of(mu), "min_trace", "exact")
        assert (hit.status, hit.Ma, live.source) == (live.status, live.Ma, "derived")
        np.testing.assert_allclose(hit.delta_max, live.delta_max, rtol=1e-12, atol=0)
        np.testing.assert_allclose(hit.switching, live.switching, rtol=1e-12, atol=0)


def test_an_off_grid_mu_a_of_a_stored_class_is_derived_at_lookup(tiny_atlas):
    root, _ = tiny_atlas
    Ma = Ma_of(2.5e4)                               # not on the grid, the same shape and box
    hit = A.lookup(0.4, Ma, "min_trace", "exact", path=root)
    live = D.lab_design(SYSTEM, 0.4, Ma, "min_trace", "exact")
    assert hit.source == "atlas" and hit.status == "certified" and hit.margin > MARGIN_TOL
    np.testing.assert_allclose(hit.switching, live.switching, rtol=1e-12, atol=0)
    assert A.lookup(0.45, Ma_of(5e5, te=0.45), "min_trace", "exact", path=root) is None    # no such box
    assert A.lookup(0.4, Ma_of(5e5, shape="identity"), "min_trace", "exact", path=root) is None
    assert A.lookup(0.4, Ma_of(5e5), "radius", "exact", path=root) is None


def test_a_lookup_writes_nothing(tiny_atlas, monkeypatch):
    root, _ = tiny_atlas
    before = snapshot(root)

    def refuse(*args, **kwargs):
        raise AssertionError("a lookup tried to write")
    monkeypatch.setattr(A.os, "replace", refuse)
    monkeypatch.setattr(A.tempfile, "mkstemp", refuse)
    for mu in (1e3, 2.5e4, 5e5, 1e7):
        assert A.lookup(0.4, Ma_of(mu), "min_trace", "exact", path=root) is not None
    assert A.lookup(0.3, Ma_of(5e5, te=0.3), "min_trace", "exact", path=root) is None
    assert snapshot(root) == before
    assert all(os.stat(p).st_mode & 0o222 == 0 for p in before)       # stored files are read-only


# ----------------------------------------------------------------------------- the derivation
# min_trace's solves converge at the first step of the engine's ladder (relative gap 1e-8); the
# radius's smallest norm comes from its second step after a NumericalError and moves by ~3e-6
# when the solver's data change in the last bit (D's rounding) or its settings tighten: the
# homogeneity is asserted to those accuracies (a wrong scaling, s² or 1, would be off by O(1))
@pytest.mark.parametrize("norm, rtol", [("min_trace", 1e-6), ("radius", 1e-4)])
def test_one_solve_per_shape_matches_direct_solves_to_solver_accuracy(norm, rtol):
    """(19) is homogeneous in (P, M_a): the objective of the normalisation scales with μ_a
    (min_trace: trace P̃0; radius: the smallest norm ρ), so the scaled solve of the shape and a
    direct solve at μ_a·D must agree on it to the solver's accuracy."""
    cls = D.solve_class(SYSTEM, 0.4, D.class_key(0.4, Ma_of(1.0))[1], norm, "exact")
    assert cls.status == "certified"
    for mu in (5623.41, 5e5):                      # 5623.41: D's rounding gives the solver other data
        direct = synthesis.theorem1(SYSTEM, -0.4, 0.4, np.diag(Ma_of(mu)), lmis="exact", normalization=norm,
                                    radius=D.RADIUS)
        derived = D.derive_design(SYSTEM, cls, Ma_of(mu))
        assert direct.status == derived.status == "certified"
        np.testing.assert_allclose(direct.certificate.objective, mu * cls.objective, rtol=rtol)


def test_mu_a_does_not_move_the_scale_free_law_and_scales_delta_max_under_the_radius():
    te, shape, _ = D.class_key(0.4, Ma_of(1.0))
    mt = D.solve_class(SYSTEM, te, shape, "min_trace", "exact")
    rad = D.solve_class(SYSTEM, te, shape, "radius", "exact")
    gains, deltas, rows = [], [], []
    for mu in (1.0, 1e3, 5e5):
        d = D.derive_design(SYSTEM, mt, Ma_of(mu))
        gains.append(d.delta_max * d.switching)
        r = D.derive_design(SYSTEM, rad, Ma_of(mu))
        deltas.append(r.delta_max / mu)
        rows.append(r.switching)
    # exact in arithmetic; in floating point δ_max is an eigenvalue of a differently scaled matrix
    np.testing.assert_allclose(gains, [gains[0]] * 3, rtol=1e-10, atol=0)
    np.testing.assert_allclose(deltas, [deltas[0]] * 3, rtol=1e-10)
    assert all(np.array_equal(r, rows[0]) for r in rows)             # the same P for every μ_a
    # beyond the radius (ρ = μ_a·ρ_D > R) only a direct solve decides: derive_design says so
    big = 2 * D.RADIUS / rad.objective
    assert D.derive_design(SYSTEM, rad, Ma_of(big)) is None
    assert D.lab_design(SYSTEM, 0.4, Ma_of(big), "radius", "exact").status == "infeasible"


def test_derive_design_refuses_an_ma_of_another_class():
    cls = D.solve_class(SYSTEM, 1.0, (1.0,) * 6, "min_trace", "exact")      # instant: not Hurwitz
    assert cls.status == "infeasible"
    with pytest.raises(ValueError, match="not s·D"):
        D.derive_design(SYSTEM, cls, Ma_of(5e5, te=1.0))                   # the paper's shape
    with pytest.raises(ValueError, match="Ma must be finite positive"):
        D.class_key(0.4, (1.0, 0.0, 1.0, 1.0, 1.0, 1.0))


# ----------------------------------------------------------------------------- building
def test_a_build_skips_what_is_stored_and_solves_only_the_new_classes(tmp_path, monkeypatch):
    count = CountingSolves(monkeypatch)
    with cf.ThreadPoolExecutor(1) as ex:
        first = A.build_atlas(ex, grid=TINY, path=tmp_path, progress=False)
    assert (first.built, first.skipped, count.n) == (2, 0, 2)
    with cf.ThreadPoolExecutor(1) as ex:
        again = A.build_atlas(ex, grid=TINY, path=tmp_path, progress=False)
    assert (again.built, again.skipped, count.n) == (0, 2, 2)          # nothing solved
    bigger = TINY.restrict(theta_e=(0.3, 0.4, 1.0))
    with cf.ThreadPoolExecutor(1) as ex:
        more = A.build_atlas(ex, grid=bigger, path=tmp_path, progress=False)
    assert (more.built, more.skipped, count.n) == (1, 2, 3)            # only θ_e = 0.3
    index = A.read_index(tmp_path)
    assert index["last_grid_complete"] and len(index["classes"]) == 3


def test_an_interrupted_build_keeps_what_completed_and_resumes(tmp_path, monkeypatch):
    count = CountingSolves(monkeypatch)
    grid = TINY.restrict(theta_e=(0.3, 0.4, 1.0))
    ex = FailingAfter(1)
    with pytest.raises(A.AtlasBuildError, match="build again to resume") as err:
        A.build_atlas(ex, grid=grid, path=tmp_path, progress=False)
    ex.shutdown()
    assert err.value.report.built == 1 and count.n == 1 and not err.value.report.complete
    assert len(list(A.atlas_dir(tmp_path).glob("*.te*.json"))) == 1
    with cf.ThreadPoolExecutor(1) as ex:
        rest = A.build_atlas(ex, grid=grid, path=tmp_path, progress=False)
    assert (rest.built, rest.skipped, count.n) == (2, 1, 3) and rest.complete


def test_a_failed_task_is_reported_and_not_stored(tmp_path):
    class Breaks(cf.ThreadPoolExecutor):
        def submit(self, fn, task):
            if task["theta_e"] == 1.0:
                return super().submit(lambda: 1 / 0)
            return super().submit(fn, task)
    with Breaks(1) as ex, pytest.raises(A.AtlasBuildError) as err:
        A.build_atlas(ex, grid=TINY, path=tmp_path, progress=False)
    (name, why), = err.value.report.failed
    assert name.endswith("te1.0.json") and "ZeroDivisionError" in why and err.value.report.built == 1
    assert [p.name for p in A.atlas_dir(tmp_path).glob("*.te*.json")] == ["min_trace.exact.paper.te0.4.json"]


def test_ctrl_c_keeps_the_classes_that_completed(tmp_path):
    class Interrupted(cf.ThreadPoolExecutor):       # one thread: the first task completes, the second stops
        taken = 0

        def submit(self, fn, task):
            self.taken += 1
            if self.taken == 2:
                def stop():
                    raise KeyboardInterrupt
                return super().submit(stop)
            return super().submit(fn, task)
    with Interrupted(1) as ex, pytest.raises(KeyboardInterrupt):
        A.build_atlas(ex, grid=TINY, path=tmp_path, progress=False)
    stored = list(A.atlas_dir(tmp_path).glob("*.te*.json"))
    assert len(stored) == 1                          # the first task (the costliest first: θ_e = 1)
    assert A.lookup(1.0, Ma_of(5e5, te=1.0), "min_trace", "exact", path=tmp_path).status == "infeasible"
    assert A.lookup(0.4, Ma_of(5e5), "min_trace", "exact", path=tmp_path) is None


def test_a_result_from_another_version_is_refused(tmp_path):
    class OtherVersion(cf.ThreadPoolExecutor):
        def submit(self, fn, task):
            return super().submit(lambda: {**fn(task), "version": "0123456789ab"})
    with OtherVersion(1) as ex, pytest.raises(A.AtlasBuildError, match="version"):
        A.build_atlas(ex, grid=TINY.restrict(theta_e=(1.0,)), path=tmp_path, progress=False)
    assert not list(A.atlas_dir(tmp_path).glob("*.te*.json"))


def test_bad_arguments_are_named():
    with pytest.raises(TypeError, match="executor must be"):
        A.build_atlas("a pool", grid=TINY)
    with pytest.raises(TypeError, match="grid must be an AtlasGrid"):
        A.build_atlas(grid={"theta_e": (0.4,)})
    with pytest.raises(ValueError, match="workers must be a positive integer"):
        A.build_atlas(workers=0, grid=TINY)
    with cf.ThreadPoolExecutor(1) as ex, pytest.raises(ValueError, match="either executor or workers"):
        A.build_atlas(ex, workers=2, grid=TINY)
    with pytest.raises(ValueError, match="theta_e must hold finite positive"):
        A.AtlasGrid((0.4, -0.1), (1.0,))
    with pytest.raises(ValueError, match="shapes must hold values of"):
        A.AtlasGrid((0.4,), (1.0,), shapes=("round",))
    with pytest.raises(ValueError, match="mu_a must not be empty"):
        A.AtlasGrid((0.4,), ())
    with pytest.raises(ValueError, match="unknown axis 'theta'"):
        TINY.restrict(theta=(0.1,))
    with pytest.raises(ValueError, match="normalization must be one of"):
        A.lookup(0.4, Ma_of(5e5), "plain")
    with pytest.raises(ValueError, match="lmis must be one of"):
        A.lookup(0.4, Ma_of(5e5), "min_trace", "loose")
    with pytest.raises(ValueError, match="step > 0"):
        A.slider_values({"min": 0, "max": 1, "step": 0})


# ----------------------------------------------------------------------------- the lab reads it
def test_the_labs_designer_answers_from_the_atlas_and_solves_only_off_it(tiny_atlas, monkeypatch):
    root, _ = tiny_atlas
    monkeypatch.setenv("ROBSAT_ATLAS", str(root))
    hit = D.default_designer(SYSTEM, 0.4, Ma_of(5e5), "min_trace", "exact")
    assert hit.source == "atlas" and hit.status == "certified"
    off = D.default_designer(SYSTEM, 0.3, Ma_of(5e5, te=0.3), "min_trace", "exact")   # not in TINY: solved
    assert off.source == "derived" and off.status == "certified"


def test_a_damaged_atlas_makes_the_lab_solve_not_fail(monkeypatch):
    def broken(*args, **kwargs):
        raise KeyError("switching")      # a class file that parses but lacks a field
    monkeypatch.setattr(A, "lookup", broken)
    d = D.default_designer(SYSTEM, 0.4, Ma_of(5e5), "min_trace", "exact")
    assert d.source != "atlas" and d.status == "certified"


# ----------------------------------------------------------------------------- dask
def test_a_dask_local_cluster_client_builds_the_atlas_unchanged(tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  silence_logs=40) as cluster, distributed.Client(cluster) as client:
        report = A.build_atlas(client, grid=TINY, path=tmp_path, progress=False)
        pids = set(client.run(os.getpid).values())
    assert report.built == 2 and report.complete and "Client" in report.workers
    recs = [json.loads(p.read_text()) for p in A.atlas_dir(tmp_path).glob("*.te*.json")]
    assert {r["worker"]["pid"] for r in recs} <= pids and os.getpid() not in {r["worker"]["pid"] for r in recs}
    hit = A.lookup(0.4, Ma_of(5e5), "min_trace", "exact", path=tmp_path)
    live = D.lab_design(SYSTEM, 0.4, Ma_of(5e5), "min_trace", "exact")
    np.testing.assert_allclose(hit.switching, live.switching, rtol=1e-12, atol=0)
    np.testing.assert_allclose(hit.delta_max, live.delta_max, rtol=1e-12, atol=0)
