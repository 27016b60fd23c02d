"""The building every experiment runs on, "another machine", and its response without control.

Shared by every chapter: :func:`current_building` is the building of Section 5
(:func:`robsat_lib.building.paper_building`), replaced by a perturbed copy inside
:func:`another_machine` (tests/test_reproducible.py); :func:`uncontrolled_peaks` is its peak
response to the El Centro record without control (chapters 1 and 6). The state of
:func:`another_machine` lives here only; the other modules of :mod:`robsat_lib.experiments`
import this module and call :func:`current_building`.

See docs/design.md for the pipeline and the numerics.
"""
from __future__ import annotations

import contextlib
import tempfile

from .. import cache
from ..building import paper_building
from ..cache import cached
from ..ground import el_centro
from ..paper import PGA_G
from ..simulate import simulate

__all__ = ["current_building", "another_machine", "uncontrolled_peaks"]

_MACHINE: dict = {}          # set only inside another_machine(): a perturbed building, its own cache


def current_building():
    """The building of Section 5 (:func:`robsat_lib.building.paper_building`; perturbed inside
    :func:`another_machine`)."""
    return _MACHINE.get("building") or paper_building()


@contextlib.contextmanager
def another_machine(relative: float = 1e-10, seed: int = 0, **clarabel_settings):
    """Simulate another machine on this one: every experiment inside the block runs on the
    building with its m, k, c changed by a relative ``relative``
    (:func:`robsat_lib.building.perturbed_three_story`) and with extra Clarabel settings
    (:func:`robsat_lib.stability.solver_settings`), in a fresh cache of its own.

    A printed number that changes inside this block is noise, not a result
    (tests/test_reproducible.py). Not re-entrant.
    """
    from ..building import perturbed_three_story
    from ..stability import solver_settings
    if _MACHINE:
        raise RuntimeError("another_machine() blocks cannot be nested")
    with (tempfile.TemporaryDirectory(prefix="robsat-machine-") as tmp, solver_settings(**clarabel_settings),
          cache.redirected(tmp)):
        _MACHINE.update(building=perturbed_three_story(relative, seed) if relative else None)
        try:
            yield
        finally:
            _MACHINE.clear()


@cached
def uncontrolled_peaks(record: str = "chopra", theta: float | tuple = 0.0, pga_g: float = PGA_G):
    """Peak drifts (cm) and absolute accelerations (m/s²) of the building without control.

    Returns a dict with ``drift_cm`` (3,), ``acc`` (3,) and the record's name.
    """
    motion = el_centro(pga_g, record)
    r = simulate(current_building(), None, motion, theta=theta)
    return {"drift_cm": r.peak_drift * 100, "acc": r.peak_abs_acc, "record": motion.name}
