"""Each table and figure of the paper as a function, with the paper's published values beside.

The published numbers below are quoted from Lim, Park & Moon (Tables 1-4) so that
the book can show *paper*, *ours* and the difference; nothing here is used as an
expected output of our own computations.

Results are cached on disk (``.cache/experiments`` under the project root, or
``$ROBSAT_CACHE``), keyed by the function, its arguments and a hash of the
library's source, so chapters do not recompute each other's work and a code change
invalidates stale results.
"""
from __future__ import annotations

import functools
import hashlib
import os
import pickle
from pathlib import Path

import numpy as np

from .building import three_story
from .ground import el_centro
from .simulate import simulate

__all__ = ["PAPER", "cached", "clear_cache", "compare", "uncontrolled_peaks"]

# --- the paper's published values (cited, not computed) -----------------------------------
PAPER = {
    # Table 1: bounds on θ_i (all equal) certified for M_a = μ_a I; μ_a = 0 is the gain-scheduled law
    "table1": {"mu_a": [0, 10, 50, 100, 500], "lower": [-0.99] * 5, "upper": [175, 169, 161, 158, 125]},
    # Table 2: δ_max for |θ_i| ≤ 0.4 and M_a = μ_a I
    "table2": {"mu_a": [0, 5e1, 5e2, 1e3, 5e3, 1e4, 5e4, 6e4],
               "delta_max": [0, 0.9, 1.1, 2.1, 4.2, 21.6, 88.3, 104.5]},
    # the design used in Section 5
    "design": {"Ma": [5e5, 5e5, 5e5, 5e2, 5e2, 5e2], "theta_e": 0.4, "delta_max": 519.0},
    # Table 3: nominal peaks; drift d_i (cm), absolute acceleration (m/s²), stories 1-3
    "table3": {
        "No control": {"drift_cm": [1.34, 1.02, 0.60], "acc": [3.13, 4.75, 5.84]},
        "LQR": {"drift_cm": [0.88, 0.66, 0.35], "acc": [2.25, 3.24, 3.41]},
        "MBBC": {"drift_cm": [0.51, 0.47, 0.32], "acc": [1.64, 2.27, 3.20]},
        "SSMC": {"drift_cm": [0.52, 0.49, 0.33], "acc": [1.62, 2.27, 3.27]},
        "Proposed": {"drift_cm": [0.53, 0.48, 0.32], "acc": [1.60, 2.20, 3.17]},
    },
    # Table 4: peaks at θ_i = +0.4 and θ_i = -0.4 (all six parameters)
    "table4": {
        0.4: {"No control": {"drift_cm": [0.70, 0.57, 0.34], "acc": [2.11, 3.39, 4.64]},
              "SSMC": {"drift_cm": [0.31, 0.28, 0.20], "acc": [1.86, 1.91, 2.69]},
              "Proposed": {"drift_cm": [0.31, 0.28, 0.19], "acc": [1.82, 1.94, 2.64]}},
        -0.4: {"No control": {"drift_cm": [1.64, 1.34, 0.79], "acc": [2.82, 3.45, 4.63]},
               "SSMC": {"drift_cm": [1.05, 0.97, 0.61], "acc": [1.91, 2.37, 3.60]},
               "Proposed": {"drift_cm": [1.06, 0.97, 0.61], "acc": [2.01, 2.47, 3.59]}},
    },
}


# --- disk cache ----------------------------------------------------------------------------
def _cache_dir() -> Path:
    env = os.environ.get("ROBSAT_CACHE")
    if env:
        return Path(env)
    return Path(__file__).resolve().parent.parent / ".cache" / "experiments"


@functools.lru_cache(maxsize=1)
def _source_hash() -> str:
    h = hashlib.sha256()
    for p in sorted(Path(__file__).resolve().parent.glob("*.py")):
        h.update(p.read_bytes())
    return h.hexdigest()[:16]


def cached(func):
    """Cache a pure function's result on disk, keyed by its arguments and the library source."""
    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        key = hashlib.sha256(pickle.dumps((func.__name__, args, sorted(kwargs.items()), _source_hash()))).hexdigest()[:24]
        path = _cache_dir() / f"{func.__name__}-{key}.pkl"
        if path.exists():
            try:
                return pickle.loads(path.read_bytes())
            except Exception:  # a truncated or stale file is recomputed, never trusted
                path.unlink(missing_ok=True)
        result = func(*args, **kwargs)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_bytes(pickle.dumps(result))
        os.replace(tmp, path)  # atomic: parallel notebooks never read half a file
        return result
    wrapper.uncached = func
    return wrapper


def clear_cache() -> int:
    """Delete every cached result; returns how many files were removed."""
    d = _cache_dir()
    files = list(d.glob("*.pkl")) if d.exists() else []
    for f in files:
        f.unlink()
    return len(files)


# --- tables ----------------------------------------------------------------------------------
def compare(ours, paper, label: str = "", digits: int = 2):
    """A pandas table of paper, ours, difference and relative difference (%) for matching sequences."""
    import pandas as pd
    ours = np.asarray(ours, dtype=float)
    paper = np.asarray(paper, dtype=float)
    if ours.shape != paper.shape:
        raise ValueError(f"ours has shape {ours.shape} but paper has shape {paper.shape}")
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(paper != 0, 100 * (ours - paper) / paper, np.nan)
    df = pd.DataFrame({"paper": paper, "ours": ours.round(digits + 1), "difference": (ours - paper).round(digits + 1),
                       "difference (%)": rel.round(1)})
    if label:
        df.index.name = label
    return df


@cached
def uncontrolled_peaks(record: str = "chopra", theta: float | tuple = 0.0, pga_g: float = 0.112):
    """Peak drifts (cm) and absolute accelerations (m/s²) of the building without control.

    Returns a dict with ``drift_cm`` (3,), ``acc`` (3,) and the record's name.
    """
    motion = el_centro(pga_g, record)
    r = simulate(three_story(), None, motion, theta=theta)
    return {"drift_cm": r.peak_drift * 100, "acc": r.peak_abs_acc, "record": motion.name}
