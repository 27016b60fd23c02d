"""The design atlas: every design the lab's controls can reach, solved once into a read-only store.

**What is in it.** :meth:`AtlasGrid.lab` is read off the lab's sliders (:mod:`.designs`:
``THETA_E_SLIDER``, ``MU_A_SLIDER``, the menus ``MA_SHAPES``, ``NORMALIZATION_LABELS``,
``LMI_LABELS``): θ_e = 0.05, 0.10, …, 1.00 (20), μ_a = 10^0, 10^0.25, …, 10^7 and the paper's
preset 5e5 (30), two shapes of M_a, two normalisations of P and two sets of LMIs: 4800 designs.
They fall into 160 *classes* (θ_e, shape, normalisation, LMIs): M_a = μ_a·D enters Theorem 1
only through its shape D (the homogeneity of (19) and (25), :func:`.designs.lab_design`), so a
class costs one solve, and each of its 30 designs is that solve scaled to its μ_a and checked in
numpy at its own M_a. Under the bounded P (``"radius"``) the μ_a whose smallest P would not fit
in the radius are solved directly, as the engine's refusal needs its dual bound. Every design is
stored with its status as computed ("certified" only when the numpy check passed, with its
margins; "infeasible" and "inconclusive" as they are), δ_max and the switching row BᵀP0.

**Where.** ``$ROBSAT_ATLAS``, else ``.cache/atlas`` under the project root (the project's
cache directory; ``$ROBSAT_CACHE`` does not move it, so a classroom's kernels and ``make atlas``
meet the same store). Inside, one directory per *version* ``v<hash>``: a hash of the sources the
designs depend on (building, paper, synthesis, the LMI engine, ``lab/designs.py``, this module),
of numpy, scipy and Clarabel's versions and of the building's matrices, so a change of any of
them starts a new atlas instead of serving stale designs. In it, one JSON file per class
(``<normalization>.<lmis>.<shape>.te<θ_e>.json``: the class's solve — status, P, N, objective,
margin, message, time — and its designs), written to a temporary file, made read-only (0444) and
renamed into place, so a reader never sees half a file; and ``index.json``, rewritten at the end of
each build, listing the classes present.

**Building.** :func:`build_atlas` sends one task per missing class to any
``concurrent.futures.Executor`` (a process pool by default; a ``distributed.Client`` is taken as
it is, through its ``get_executor()``) and writes each class as its result arrives (tqdm shows
the progress). Classes already on disk are skipped, so an interrupted build loses only the classes
in flight and the next call resumes. ``python -m robsat_lib.lab.atlas --workers 2`` (``make atlas``)
builds the lab's grid; ``benchmarks/bench_atlas.py`` times it with 1 and 2 workers. On a dask
cluster (its workers running this version of robsat_lib)::

    from distributed import Client, LocalCluster
    with LocalCluster(n_workers=2, threads_per_worker=1) as cluster, Client(cluster) as client:
        build_atlas(client)            # or Client("tcp://scheduler:8786"), or --scheduler ADDRESS

**Reading.** :func:`lookup` answers (θ_e, M_a, normalisation, LMIs) from the store without
writing anything: a design of the grid as stored, another μ_a of a stored class derived on the
spot (milliseconds: a scaling and the numpy check), or None — then the lab solves
(:func:`.designs.default_designer`). A hit is the design :func:`.designs.lab_design` computes for
the same arguments.

See docs/design.md for the pipeline and the numerics.

References: eqs. (19), (20), (25)-(27) of Lim, Park & Moon.
"""
from __future__ import annotations

import argparse
import concurrent.futures as cf
import contextlib
import dataclasses
import functools
import hashlib
import json
import math
import multiprocessing
import os
import platform
import socket
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..building import paper_building
from .designs import (LMI_LABELS, MA_SHAPES, MU_A_SLIDER, NORMALIZATION_LABELS, PAPER_MU_A, THETA_E_SLIDER,
                      Design, DesignClass, class_key, derive_design, lab_design, ma_shape)

__all__ = ["AtlasGrid", "AtlasReport", "AtlasBuildError", "build_atlas", "lookup", "atlas_root", "atlas_dir",
           "atlas_version", "slider_values", "compute_class", "read_index", "clear_read_cache", "main"]

FORMAT = 1
_PACKAGE = Path(__file__).resolve().parents[1]
#: the sources a design depends on (relative to the package): a change starts a new atlas
_SOURCES = ("building.py", "paper.py", "synthesis.py", "stability/*.py", "lab/designs.py", "lab/atlas.py")


# ----------------------------------------------------------------------------- where
def atlas_root() -> Path:
    """``$ROBSAT_ATLAS``, else ``.cache/atlas`` under the project root."""
    env = os.environ.get("ROBSAT_ATLAS")
    return Path(env) if env else _PACKAGE.parent / ".cache" / "atlas"


@functools.lru_cache(maxsize=1)
def atlas_version() -> str:
    """A hash of the design sources, numpy/scipy/Clarabel's versions and the building's matrices."""
    import clarabel
    import scipy
    h = hashlib.sha256(f"atlas format {FORMAT}".encode())
    for pattern in _SOURCES:
        for p in sorted(_PACKAGE.glob(pattern)):
            h.update(p.relative_to(_PACKAGE).as_posix().encode())
            h.update(p.read_bytes())
    for lib in (np, scipy, clarabel):
        h.update(f"{lib.__name__} {lib.__version__}".encode())
    b = paper_building()
    for a in (b.A0, b.A_i, b.B):
        h.update(np.ascontiguousarray(a, dtype=float).tobytes())
    return h.hexdigest()[:12]


def atlas_dir(path=None) -> Path:
    """The directory of this version's atlas under ``path`` (default :func:`atlas_root`)."""
    return Path(atlas_root() if path is None else path) / f"v{atlas_version()}"


# ----------------------------------------------------------------------------- the grid
def slider_values(spec: dict) -> tuple:
    """Every value a slider of :mod:`.designs` (``*_SLIDER``) can take, rounded as the lab's
    Settings rounds it: 6 decimals, or 6 significant digits for a log slider (``base`` given)."""
    lo, hi, step = (float(spec[k]) for k in ("min", "max", "step"))
    if not (step > 0 and hi >= lo):
        raise ValueError(f"spec must have min ≤ max and step > 0, got {spec!r}")
    xs = [lo + k * step for k in range(int(round((hi - lo) / step)) + 1)]
    if "base" in spec:
        return tuple(float(f"{float(spec['base']) ** x:.6g}") for x in xs)
    return tuple(round(x, 6) for x in xs)


def _check_axis(name, values, allowed=None):
    values = tuple(values)
    if not values:
        raise ValueError(f"{name} must not be empty")
    for v in values:
        if allowed is not None:
            if v not in allowed:
                raise ValueError(f"{name} must hold values of {list(allowed)}, got {v!r}")
        elif not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f"{name} must hold finite positive numbers, got {v!r}")
    if len(set(values)) != len(values):
        raise ValueError(f"{name} has repeated values: {values!r}")
    return values


@dataclass(frozen=True)
class AtlasGrid:
    """The settings an atlas holds: θ_e × μ_a × M_a shape × normalisation × LMIs.

    Attributes
    ----------
    theta_e : tuple of float        half-widths of the design box |θ_i| ≤ θ_e
    mu_a : tuple of float           M_a = μ_a·D
    shapes : tuple of str           keys of ``MA_SHAPES`` (D)
    normalizations : tuple of str   keys of ``NORMALIZATION_LABELS``
    lmis : tuple of str             keys of ``LMI_LABELS``
    """

    theta_e: tuple
    mu_a: tuple
    shapes: tuple = tuple(MA_SHAPES)
    normalizations: tuple = tuple(NORMALIZATION_LABELS)
    lmis: tuple = tuple(LMI_LABELS)

    def __post_init__(self):
        fix = object.__setattr__
        fix(self, "theta_e", tuple(round(float(v), 6) for v in _check_axis("theta_e", self.theta_e)))
        fix(self, "mu_a", tuple(float(f"{float(v):.6g}") for v in _check_axis("mu_a", self.mu_a)))
        fix(self, "shapes", _check_axis("shapes", self.shapes, MA_SHAPES))
        fix(self, "normalizations", _check_axis("normalizations", self.normalizations, NORMALIZATION_LABELS))
        fix(self, "lmis", _check_axis("lmis", self.lmis, LMI_LABELS))

    @classmethod
    def lab(cls) -> "AtlasGrid":
        """Everything the lab's controls reach: the θ_e and μ_a sliders (with the paper's preset
        μ_a = 5e5 of the "paper's M_a" button), both shapes, both normalisations, both LMIs."""
        return cls(slider_values(THETA_E_SLIDER), tuple(sorted({*slider_values(MU_A_SLIDER), float(PAPER_MU_A)})))

    def restrict(self, **axes) -> "AtlasGrid":
        """The same grid with some axes replaced, e.g. ``grid.restrict(shapes=("paper",))``."""
        unknown = sorted(set(axes) - {"theta_e", "mu_a", "shapes", "normalizations", "lmis"})
        if unknown:
            raise ValueError(f"unknown axis {unknown[0]!r}")
        return AtlasGrid(**{**self.as_dict(), **axes})

    def as_dict(self) -> dict:
        return {"theta_e": self.theta_e, "mu_a": self.mu_a, "shapes": self.shapes,
                "normalizations": self.normalizations, "lmis": self.lmis}

    @property
    def n_classes(self) -> int:
        return len(self.theta_e) * len(self.shapes) * len(self.normalizations) * len(self.lmis)

    @property
    def n_designs(self) -> int:
        return self.n_classes * len(self.mu_a)

    def tasks(self) -> list:
        """One task (a plain dict, what :func:`compute_class` takes) per class, costliest kinds first."""
        from .model import Settings
        n = paper_building().n
        out = []
        for norm in self.normalizations:
            for lmis in self.lmis:
                for shape in self.shapes:
                    for te in self.theta_e:
                        Ma = [Settings(theta_e=te, mu_a=mu, ma_shape=shape, normalization=norm, lmis=lmis).Ma(n)
                              for mu in self.mu_a]
                        keys = {class_key(te, m)[:2] for m in Ma}
                        if len(keys) != 1:   # cannot happen for the lab's shapes; guards a new one
                            raise ValueError(f"shape {shape!r} gives M_a of several directions: {sorted(keys)}")
                        (_, D), = keys
                        out.append({"theta_e": te, "shape_name": shape, "shape": D, "normalization": norm,
                                    "lmis": lmis, "mu_a": list(self.mu_a), "Ma": [list(m) for m in Ma]})
        # the slowest first (Remark 2's LMIs, the radius's direct solves, the larger boxes): a pool
        # ends with short tasks instead of waiting for one long one
        out.sort(key=lambda t: (t["normalization"] == "radius", t["lmis"] == "relaxed",
                                t["shape_name"] == "identity", t["theta_e"]), reverse=True)
        return out


def _file_name(theta_e, shape, normalization, lmis) -> str:
    names = {_canonical_shape(name): name for name in MA_SHAPES}
    label = names.get(tuple(shape)) or "d" + hashlib.sha256(repr(tuple(shape)).encode()).hexdigest()[:12]
    return f"{normalization}.{lmis}.{label}.te{round(float(theta_e), 6)!r}.json"


@functools.lru_cache(maxsize=None)
def _canonical_shape(name) -> tuple:
    return class_key(1.0, ma_shape(name, paper_building().n))[1]


# ----------------------------------------------------------------------------- records
def _num(x):
    return None if x is None else float(x)


def _array(a):
    return None if a is None else np.asarray(a, dtype=float).tolist()


def _check_record(chk):
    if chk is None:
        return None
    return {"margin": float(chk.margin), "lyapunov": float(chk.lyapunov_margin),
            "positivity": float(chk.positivity_margin), "convexity_violation": float(chk.convexity_violation)}


def _design_record(mu, d: Design) -> dict:
    return {"mu_a": float(mu), "Ma": list(d.Ma), "status": d.status, "delta_max": float(d.delta_max),
            "switching": _array(d.switching), "message": d.message, "solve_time": float(d.solve_time),
            "margin": float(d.margin), "check": _check_record(d.check), "source": d.source}


def compute_class(task: dict) -> dict:
    """Solve one class of the atlas and its designs (what a worker runs); a JSON-ready dict.

    ``task`` is one of :meth:`AtlasGrid.tasks`. Each design is :func:`.designs.lab_design` for
    its M_a with this class's solve, so the record equals what the lab would compute live.
    """
    t0 = time.perf_counter()
    system = paper_building()
    from .designs import solve_class
    cls = solve_class(system, task["theta_e"], task["shape"], task["normalization"], task["lmis"])
    designs = [_design_record(mu, lab_design(system, task["theta_e"], tuple(Ma), task["normalization"],
                                             task["lmis"], class_solver=lambda *_: cls))
               for mu, Ma in zip(task["mu_a"], task["Ma"])]
    return {"format": FORMAT, "version": atlas_version(),
            "class": {"theta_e": cls.theta_e, "shape_name": task["shape_name"], "shape": list(cls.shape),
                      "normalization": cls.normalization, "lmis": cls.lmis, "status": cls.status,
                      "P": _array(cls.P), "N": _array(cls.N), "objective": _num(cls.objective),
                      "margin": _num(cls.margin), "message": cls.message, "solve_time": cls.solve_time},
            "designs": designs,
            "worker": {"host": socket.gethostname(), "pid": os.getpid(), "wall_time": time.perf_counter() - t0}}


def _class_of(rec: dict) -> DesignClass:
    c = rec["class"]
    return DesignClass(c["status"], c["theta_e"], tuple(c["shape"]), c["normalization"], c["lmis"],
                       P=None if c["P"] is None else np.array(c["P"]), N=None if c["N"] is None else np.array(c["N"]),
                       objective=c["objective"], margin=c["margin"], message=c["message"], solve_time=c["solve_time"])


def _design_of(cls: DesignClass, r: dict) -> Design:
    from ..stability import CheckResult
    sw = None
    if r["switching"] is not None:
        sw = np.array(r["switching"], dtype=float)
        sw.setflags(write=False)
    c = r["check"]
    chk = None if c is None else CheckResult(c["margin"], c["lyapunov"], c["positivity"], c["convexity_violation"])
    return Design(r["status"], cls.theta_e, tuple(r["Ma"]), cls.normalization, r["delta_max"], sw, r["message"],
                  r["solve_time"], cls.lmis, r["margin"], "atlas", chk)


def _valid(rec, version) -> bool:
    return (isinstance(rec, dict) and rec.get("format") == FORMAT and rec.get("version") == version
            and isinstance(rec.get("class"), dict) and isinstance(rec.get("designs"), list))


@functools.lru_cache(maxsize=512)
def _read(path: str, mtime_ns: int, size: int):
    """A class file parsed: (DesignClass, {Ma: record}) or None (unreadable or another version).
    Keyed by mtime and size too: a file replaced by a newer build is read again."""
    try:
        rec = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not _valid(rec, atlas_version()):
        return None
    return _class_of(rec), {tuple(r["Ma"]): r for r in rec["designs"]}, rec


def clear_read_cache():
    """Forget the class files read so far in this process (the next lookup reads from disk)."""
    _read.cache_clear()


def _load(path: Path):
    try:
        st = path.stat()
    except OSError:
        return None
    return _read(str(path), st.st_mtime_ns, st.st_size)


# ----------------------------------------------------------------------------- reading
def lookup(theta_e, Ma, normalization, lmis="exact", *, path=None) -> Design | None:
    """The atlas's design for (θ_e, M_a, normalisation, LMIs) on the paper's building, or None.

    Reads only (no file is created or changed). A design stored for exactly this M_a is returned
    as stored; another M_a of a stored class (the same θ_e and shape of M_a) is derived from the
    class's solve (:func:`.designs.derive_design`: a scaling and the numpy check, milliseconds),
    unless only a direct solve can decide. ``source`` is "atlas" either way.

    Parameters
    ----------
    theta_e : float
    Ma : sequence of float, length n          diagonal of M_a
    normalization : {"min_trace", "radius"}
    lmis : {"exact", "relaxed"}
    path : path-like, optional                the atlas root (default :func:`atlas_root`)

    Raises
    ------
    ValueError
        For a normalisation or LMIs the lab does not offer (naming the argument).
    """
    if normalization not in NORMALIZATION_LABELS:
        raise ValueError(f"normalization must be one of {list(NORMALIZATION_LABELS)}, got {normalization!r}")
    if lmis not in LMI_LABELS:
        raise ValueError(f"lmis must be one of {list(LMI_LABELS)}, got {lmis!r}")
    try:
        te, D, _ = class_key(theta_e, Ma)
    except ValueError:
        return None
    Ma = tuple(float(m) for m in Ma)
    if len(Ma) != paper_building().n:
        return None
    got = _load(atlas_dir(path) / _file_name(te, D, normalization, lmis))
    if got is None:
        return None
    cls, stored, _ = got
    if Ma in stored:
        return _design_of(cls, stored[Ma])
    d = derive_design(paper_building(), cls, Ma)
    return None if d is None else dataclasses.replace(d, source="atlas")


def read_index(path=None) -> dict | None:
    """The atlas's ``index.json`` (what the last build listed), or None."""
    try:
        return json.loads((atlas_dir(path) / "index.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


# ----------------------------------------------------------------------------- writing
def _write_atomic(path: Path, text: str):
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.chmod(tmp, 0o444)              # the store is read-only: entries are replaced, never edited
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def _present(d: Path, task) -> bool:
    got = _load(d / _file_name(task["theta_e"], task["shape"], task["normalization"], task["lmis"]))
    return got is not None and all(tuple(m) in got[1] for m in task["Ma"])


def _store(d: Path, task, rec):
    path = d / _file_name(task["theta_e"], task["shape"], task["normalization"], task["lmis"])
    old = _load(path)
    if old is not None:   # a class stored for other μ_a keeps them (the same solve, so the same designs)
        have = {tuple(r["Ma"]) for r in rec["designs"]}
        rec = {**rec, "designs": rec["designs"] + [r for m, r in old[1].items() if m not in have]}
    _write_atomic(path, json.dumps(rec, separators=(",", ":")))


def _write_index(d: Path, grid: AtlasGrid):
    classes = {}
    for p in sorted(d.glob("*.te*.json")):
        got = _load(p)
        if got is None:
            continue
        cls, stored, _ = got
        statuses = [r["status"] for r in stored.values()]
        classes[p.name] = {"theta_e": cls.theta_e, "shape": list(cls.shape), "normalization": cls.normalization,
                           "lmis": cls.lmis, "status": cls.status, "solve_time": cls.solve_time,
                           "designs": len(statuses),
                           "certified": sum(s == "certified" for s in statuses)}
    present = sum(_present(d, t) for t in grid.tasks())
    index = {"format": FORMAT, "version": atlas_version(), "updated": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
             "last_grid": {k: list(v) for k, v in grid.as_dict().items()},
             "last_grid_complete": present == grid.n_classes, "classes": classes}
    _write_atomic(d / "index.json", json.dumps(index, indent=1, ensure_ascii=False) + "\n")


# ----------------------------------------------------------------------------- building
@dataclass(frozen=True)
class AtlasReport:
    """What :func:`build_atlas` did.

    Attributes
    ----------
    path : Path                 the version's directory
    n_classes, n_designs : int  size of the grid
    skipped : int               classes already present
    built : int                 classes computed and written by this call
    failed : tuple              (file name, error text) of the classes that did not complete
    wall_time : float           s, the whole call
    worker_time : float         s, summed over the tasks (the workers' own wall time)
    workers : str               what ran the tasks
    """

    path: Path
    n_classes: int
    n_designs: int
    skipped: int
    built: int
    failed: tuple
    wall_time: float
    worker_time: float
    workers: str = ""
    statuses: dict = field(default_factory=dict)

    @property
    def complete(self) -> bool:
        return self.skipped + self.built == self.n_classes

    def __repr__(self):
        return (f"AtlasReport({self.built} built, {self.skipped} present, {len(self.failed)} failed of "
                f"{self.n_classes} classes ({self.n_designs} designs) in {self.wall_time:.1f} s "
                f"[{self.workers}] at {self.path})")


class AtlasBuildError(RuntimeError):
    """Some classes did not complete (the others are on disk: build again to resume). ``.report``."""

    def __init__(self, message, report):
        super().__init__(message)
        self.report = report


def _default_workers() -> int:
    return max(1, min(2, os.cpu_count() or 1))


def _as_executor(executor, workers):
    """(executor, owned, label) from build_atlas's arguments."""
    if workers is not None:
        if executor is not None:
            raise ValueError("workers sizes the default process pool; pass either executor or workers, not both")
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ValueError(f"workers must be a positive integer, got {workers!r}")
    if executor is None:
        n = workers or _default_workers()
        return (cf.ProcessPoolExecutor(max_workers=n, mp_context=multiprocessing.get_context("spawn")), True,
                f"process pool of {n}")
    if not isinstance(executor, cf.Executor) and callable(getattr(executor, "get_executor", None)):
        return executor.get_executor(), False, f"{type(executor).__name__} {getattr(executor, 'id', '')}".strip()
    if not isinstance(executor, cf.Executor):
        raise TypeError(f"executor must be a concurrent.futures.Executor or a distributed.Client, "
                        f"got {type(executor).__name__}")
    return executor, False, type(executor).__name__


def build_atlas(executor=None, *, grid: AtlasGrid | None = None, path=None, workers: int | None = None,
                progress: bool = True, desc: str = "design atlas", leave: bool = True) -> AtlasReport:
    """Compute every class of ``grid`` not yet on disk and store it (resumable).

    Parameters
    ----------
    executor : concurrent.futures.Executor or distributed.Client, optional
        Runs :func:`compute_class`, one task per class. Default: a process pool (spawned
        processes) of ``workers`` workers, shut down at the end. A ``distributed.Client`` is used
        through ``client.get_executor()``; its workers must run this version of robsat_lib (a
        result of another version is refused).
    grid : AtlasGrid, optional
        Default :meth:`AtlasGrid.lab`, everything the lab reaches.
    path : path-like, optional
        The atlas root (default :func:`atlas_root`).
    workers : int, optional
        Size of the default process pool (default min(2, cpu_count)); only without ``executor``.
    progress : bool
        A tqdm bar over the classes (those already present count as done); ``desc`` labels it and
        ``leave=False`` removes it when done.

    Returns
    -------
    AtlasReport

    Raises
    ------
    AtlasBuildError
        When a task failed or the executor refused a task; every class that completed is stored.
    TypeError, ValueError
        For a bad ``executor``, ``grid`` or ``workers`` (naming it).
    KeyboardInterrupt
        Passed on after cancelling the tasks not started; what completed is stored.
    """
    from tqdm.auto import tqdm

    t0 = time.perf_counter()
    grid = AtlasGrid.lab() if grid is None else grid
    if not isinstance(grid, AtlasGrid):
        raise TypeError(f"grid must be an AtlasGrid, got {type(grid).__name__}")
    executor, owned, label = _as_executor(executor, workers)
    d = atlas_dir(path)
    tasks = grid.tasks()
    todo = [t for t in tasks if not _present(d, t)]
    skipped, built, failed, worker_time, statuses = len(tasks) - len(todo), 0, [], 0.0, {}
    bar = tqdm(total=len(tasks), initial=skipped, desc=desc, unit="class", disable=not progress, leave=leave)
    futures, refused, interrupted = {}, None, False
    try:
        for task in todo:
            try:
                futures[executor.submit(compute_class, task)] = task
            except Exception as exc:   # an executor that refuses work: keep what it took
                refused = f"{type(exc).__name__}: {exc}"
                break
        for fut in cf.as_completed(futures):
            task = futures[fut]
            name = _file_name(task["theta_e"], task["shape"], task["normalization"], task["lmis"])
            try:
                rec = fut.result()
            except Exception as exc:   # the task or its worker failed: not stored, redone next time
                failed.append((name, f"{type(exc).__name__}: {exc}"))
                continue
            if not _valid(rec, atlas_version()):
                failed.append((name, f"the worker runs atlas version {rec.get('version')!r}, "
                                     f"this process {atlas_version()!r}"))
                continue
            _store(d, task, rec)
            built += 1
            worker_time += float(rec["worker"]["wall_time"])
            for r in rec["designs"]:
                statuses[r["status"]] = statuses.get(r["status"], 0) + 1
            bar.update()
    except BaseException:
        interrupted = True
        for fut in futures:
            fut.cancel()
        raise
    finally:
        bar.close()
        if owned:
            executor.shutdown(wait=not interrupted, cancel_futures=True)
        if built or not (d / "index.json").exists():
            with contextlib.suppress(OSError):
                _write_index(d, grid)
    not_sent = len(todo) - len(futures)
    report = AtlasReport(d, grid.n_classes, grid.n_designs, skipped, built,
                         tuple(failed) + ((("(not submitted)", f"{not_sent} classes: {refused}"),) if refused else ()),
                         time.perf_counter() - t0, worker_time, label, statuses)
    if failed or refused:
        raise AtlasBuildError(f"{len(failed)} classes failed and {not_sent} were not submitted "
                              f"({refused or (failed[0][1] if failed else '')}); the {built} that completed are "
                              f"stored: build again to resume", report)
    return report


# ----------------------------------------------------------------------------- command line
def main(argv=None) -> int:
    """``python -m robsat_lib.lab.atlas [--workers N] [--scheduler ADDRESS] [--path DIR]``."""
    ap = argparse.ArgumentParser(prog="python -m robsat_lib.lab.atlas",
                                 description="Build the lab's design atlas (resumes where a previous run stopped).")
    ap.add_argument("--workers", type=int, default=None, help="processes of the default pool (default: min(2, cores))")
    ap.add_argument("--scheduler", default=None,
                    help="address of a dask scheduler (tcp://host:8786): build on that cluster instead")
    ap.add_argument("--path", default=None, help="atlas root (default $ROBSAT_ATLAS or .cache/atlas)")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    args = ap.parse_args(argv)
    executor = None
    if args.scheduler:
        from distributed import Client
        executor = Client(args.scheduler)
    try:
        rep = build_atlas(executor, workers=args.workers, path=args.path, progress=not args.quiet)
    except AtlasBuildError as exc:
        print(f"design atlas: {exc}", file=sys.stderr)
        return 1
    finally:
        if executor is not None:
            executor.close()
    counts = ", ".join(f"{v} {k}" for k, v in sorted(rep.statuses.items())) or "nothing new"
    print(f"design atlas: {rep.n_classes} classes ({rep.n_designs} designs) at {rep.path}\n"
          f"  built {rep.built}, already present {rep.skipped}; new designs: {counts}\n"
          f"  wall time {rep.wall_time:.1f} s with {rep.workers} (task time {rep.worker_time:.1f} s) "
          f"on {platform.node()}, {os.cpu_count()} cores; load average "
          + ", ".join(f"{v:.2f}" for v in os.getloadavg()))
    return 0


if __name__ == "__main__":
    # run the package's module, not this __main__ copy, so that workers get its compute_class
    from robsat_lib.lab.atlas import main as _main
    sys.exit(_main())
