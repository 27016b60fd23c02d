"""Design atlas benchmark: the lab's full grid built with 2 workers and with 1, in one run; a
lookup (atlas hit) against the live solve the lab would make without it.

(a) ``build_atlas`` of :meth:`AtlasGrid.lab` (160 classes, 4800 designs) into a fresh temporary
    directory with the default process pool of 2 workers, then again into another fresh directory
    with 1 worker: the wall times, one run each, and the speed-up T(1)/T(2) from the same run. Each
    build is what ``make atlas`` runs (``python -m robsat_lib.lab.atlas --workers N``) without the
    interpreter's start.
(b) On the atlas of (a): :func:`lookup` of designs of the grid chosen at random (the first read of
    a class file, then a read from the in-process cache), and of μ_a off the grid (derived from the
    stored class: a scaling and the numpy check), against :func:`lab_design`, the live solve of a
    design move off the atlas (one Theorem 1 solve for the shape of M_a, then the same derivation).
    Medians.

The machine has other work: the load averages are printed with the machine line and after (a).

Run:  .venv/bin/python benchmarks/bench_atlas.py [--workers 2,1] [--grid lab|twin] [--lookups 300] [--solves 6]
"""
from __future__ import annotations

import argparse
import json
import random
import tempfile
import time

from robsat_lib.lab import atlas as A
from robsat_lib.lab import designs as D

from _common import load, machine_line, median_ms


def build(workers: int, grid, root) -> tuple:
    t0 = time.perf_counter()
    rep = A.build_atlas(grid=grid, path=root, workers=workers, progress=False)
    return time.perf_counter() - t0, rep


def lookups(grid, path, n, rng):
    """Medians (ms) of lookups: first read of a class file, cached read, off-grid μ_a."""
    tasks = grid.tasks()
    first, warm, off = [], [], []
    for _ in range(n):
        t = rng.choice(tasks)
        Ma = tuple(rng.choice(t["Ma"]))
        A.clear_read_cache()
        t0 = time.perf_counter()
        d = A.lookup(t["theta_e"], Ma, t["normalization"], t["lmis"], path=path)
        first.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        A.lookup(t["theta_e"], Ma, t["normalization"], t["lmis"], path=path)
        warm.append(time.perf_counter() - t0)
        assert d is not None and d.source == "atlas"
    for _ in range(max(1, n // 10)):
        t = rng.choice([t for t in tasks if t["normalization"] == "min_trace"])
        s = 10 ** rng.uniform(0.1, 6.9)                 # a μ_a between the slider's steps
        Ma = tuple(float(f"{s * v:.6g}") for v in t["shape"])
        t0 = time.perf_counter()
        d = A.lookup(t["theta_e"], Ma, t["normalization"], t["lmis"], path=path)
        off.append(time.perf_counter() - t0)
    return median_ms(first), median_ms(warm), median_ms(off)


def live(grid, n, rng):
    system = D._paper_building()
    tasks = [t for t in grid.tasks() if t["theta_e"] < 1.0]
    times = []
    for _ in range(n):
        t = rng.choice(tasks)
        Ma = tuple(rng.choice(t["Ma"]))
        t0 = time.perf_counter()
        D.lab_design(system, t["theta_e"], Ma, t["normalization"], t["lmis"])
        times.append(time.perf_counter() - t0)
    return median_ms(times)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--workers", default="2,1", help="worker counts to build with, in this order")
    ap.add_argument("--grid", choices=("lab", "twin"), default="lab",
                    help="lab: everything the controls reach; twin: the book's part (40 classes)")
    ap.add_argument("--lookups", type=int, default=300)
    ap.add_argument("--solves", type=int, default=6)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    grid = A.AtlasGrid.lab()
    if args.grid == "twin":
        grid = grid.restrict(shapes=("paper",), normalizations=("min_trace",))
    print(machine_line())
    print(f"grid: {grid.n_classes} classes, {grid.n_designs} designs (atlas version {A.atlas_version()})")
    walls = {}
    rng = random.Random(args.seed)
    with tempfile.TemporaryDirectory(prefix="robsat-atlas-bench-") as base:
        for w in (int(v) for v in args.workers.split(",")):
            wall, rep = build(w, grid, f"{base}/workers-{w}")     # a fresh atlas each time
            walls[w] = wall
            print(f"(a) build with {w} worker{'s' if w > 1 else ''}: {wall:.1f} s wall, {rep.worker_time:.1f} s "
                  f"in the tasks; {dict(sorted(rep.statuses.items()))}; {load()}")
        if 1 in walls and 2 in walls:
            print(f"    speed-up 2 workers vs 1: {walls[1] / walls[2]:.2f}x (same run)")
        first, warm, off = lookups(grid, f"{base}/workers-{next(iter(walls))}", args.lookups, rng)
    solve = live(grid, args.solves, rng)
    print(f"(b) lookup, median of {args.lookups}: {first:.2f} ms (first read of the class file), {warm:.3f} ms "
          f"(cached); off-grid μ_a derived at lookup {off:.1f} ms; live solve of a design move (lab_design, "
          f"median of {args.solves}) {solve:.0f} ms: {solve / first:.0f}x a first read")
    print(json.dumps({"walls_s": walls, "speedup": walls[1] / walls[2] if 1 in walls and 2 in walls else None,
                      "lookup_first_ms": first, "lookup_cached_ms": warm, "lookup_offgrid_ms": off,
                      "live_solve_ms": solve, "load": load()}))


if __name__ == "__main__":
    main()
