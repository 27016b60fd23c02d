"""The disk cache of the experiments: a pure function's result, keyed by its arguments and the source.

Results live in ``.cache/experiments`` under the project root, or ``$ROBSAT_CACHE``, or in
the directory of an active :func:`redirected` block (``experiments.another_machine`` uses
one). The key hashes every ``*.py`` file of the package, subpackages included, so any code
change invalidates stale results. Writes are atomic, so parallel notebooks never read half a
file; a file that cannot be read is recomputed, never trusted.

See docs/design.md for the pipeline and the numerics.
"""
from __future__ import annotations

import contextlib
import functools
import hashlib
import os
import pickle
from pathlib import Path

__all__ = ["cached", "clear_cache", "cache_dir", "source_hash", "redirected"]

_PACKAGE = Path(__file__).resolve().parent
_REDIRECT: list = []         # a stack of directories set by redirected()


def cache_dir() -> Path:
    """Where results are stored now: the innermost :func:`redirected` directory, else
    ``$ROBSAT_CACHE``, else ``.cache/experiments`` beside the package."""
    if _REDIRECT:
        return _REDIRECT[-1]
    env = os.environ.get("ROBSAT_CACHE")
    if env:
        return Path(env)
    return _PACKAGE.parent / ".cache" / "experiments"


@contextlib.contextmanager
def redirected(directory):
    """Store and look up every cached result in ``directory`` inside the block."""
    _REDIRECT.append(Path(directory))
    try:
        yield
    finally:
        _REDIRECT.pop()


@functools.lru_cache(maxsize=1)
def source_hash() -> str:
    """A hash of every source file of the package (``rglob("*.py")``, in a fixed order)."""
    h = hashlib.sha256()
    for p in sorted(_PACKAGE.rglob("*.py")):
        h.update(p.relative_to(_PACKAGE).as_posix().encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:16]


def cached(func):
    """Cache a pure function's result on disk, keyed by its arguments and the library source.

    The undecorated function stays reachable as ``wrapper.uncached``.
    """
    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        key = hashlib.sha256(pickle.dumps((func.__name__, args, sorted(kwargs.items()), source_hash()))).hexdigest()[:24]
        path = cache_dir() / f"{func.__name__}-{key}.pkl"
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
    """Delete every cached result in :func:`cache_dir`; returns how many files were removed."""
    d = cache_dir()
    files = list(d.glob("*.pkl")) if d.exists() else []
    for f in files:
        f.unlink()
    return len(files)
