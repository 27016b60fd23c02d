"""Where each controller sits between the two limits, for one or several readings of the record.

:func:`drift_limits` runs, for one ground motion, the non-causal lower limit
(:func:`robsat_lib.limits.noncausal_drift_bound`), the best saturated feedback found by search
(:func:`robsat_lib.limits.best_saturated_feedback`, started from every controller's gain) and
the controllers of Table 3 (LQR, suboptimal bang-bang, MBBC, SSMC tuned on that motion, and the
proposed law (16)), and returns the story-1 peak drift of each, also as a ratio to no control.
:func:`limits_table` does it for several readings, which is what a figure "between the limits"
needs.

A reading is given by the keyword arguments of :func:`robsat_lib.ground.el_centro`, so any
reading that function learns to produce works here unchanged.

See docs/design.md for the pipeline and the numerics.
"""
from __future__ import annotations

import time

import numpy as np

from . import machine
from .theorem1 import paper_design
from ..cache import cached
from ..ground import GroundMotion, el_centro
from ..paper import PGA_G, U_MAX
from ..simulate import simulate

__all__ = ["reading_key", "drift_limits", "limits_table", "LIMIT_CONTROLLERS", "WITNESS_GAINS", "saturated_witness"]

LIMIT_CONTROLLERS = ("LQR", "suboptimal bang-bang", "MBBC", "SSMC", "Proposed")

#: One saturated law u = −700·sat(g·x) per named reading, g (1/m for displacements, s/m for
#: velocities) to four digits: the law :func:`drift_limits`'s search ended on (seed 0) on the machine
#: that wrote the book. The search's last digits depend on the machine (see :func:`drift_limits`),
#: a fixed law's peak does not, so the book prints the peak of this *witness* — a law that
#: exists — and checks that the search on the reader's machine lands near it.
WITNESS_GAINS = {
    "paper": (-841.7, 762.8, 556.9, 440.2, 566.2, -579.0),
    "chopra": (-23250.0, 2538.0, 11970.0, 597.7, -36.45, -43.13),
    "peer": (1915.0, -1096.0, 220.2, 25.8, 166.3, 197.1),
}


def reading_key(reading) -> tuple:
    """A reading of the record as a sorted tuple of (keyword, value) pairs for :func:`el_centro`.

    ``reading`` may be ``"paper"`` (:data:`robsat_lib.ground.PAPER_READING`), a record name
    ("chopra", "peer", …: own peak at the paper's 0.112 g, as in ``NAMED_READINGS``), a dict of
    el_centro keywords, or a tuple of (keyword, value) pairs. ``pga_g`` defaults to the paper's.

    Raises
    ------
    ValueError
        When ``reading`` is none of these.
    """
    if isinstance(reading, str):
        from ..ground import PAPER_READING
        # "paper" is chapter 6's inferred reading; any other name is a record at its own peak
        items = dict(PAPER_READING) if reading == "paper" else {"record": reading}
    elif isinstance(reading, dict):
        items = dict(reading)
    else:
        try:
            items = dict(reading)
        except (TypeError, ValueError):
            raise ValueError(f"reading must be a record name, a dict or a tuple of (keyword, value) pairs, "
                             f"got {reading!r}") from None
    items.setdefault("pga_g", PGA_G)
    return tuple(sorted(items.items()))


def _motion(key: tuple, duration: float | None) -> GroundMotion:
    motion = el_centro(**dict(key))
    if duration is None:
        return motion
    duration = float(duration)
    if not np.isfinite(duration) or duration <= 0:
        raise ValueError(f"duration must be a positive time in seconds, got {duration}")
    k = min(int(round(duration / motion.dt)) + 1, motion.ag.size)
    return GroundMotion(motion.ag[:k], motion.dt, f"{motion.name}, first {(k - 1) * motion.dt:g} s")


def drift_limits(reading="chopra", story: int = 0, theta=0.0, s: int = 100, refine: int = 20,
                 search: tuple = (), duration: float | None = None, progress: bool = True) -> dict:
    """The story-1 (``story``) peak drift of every controller between the two limits, for one reading.

    Parameters
    ----------
    reading : str, dict or tuple of pairs
        The ground motion, as keyword arguments of :func:`el_centro` (see :func:`reading_key`).
    story : int
        Story (0 = first).
    theta : float or tuple
        The plant's parameters for every run (the controllers are designed on the nominal plant,
        as in Table 4).
    s, refine : int
        Sample spacing and refinement rounds of :func:`~robsat_lib.limits.noncausal_drift_bound`.
    search : tuple of (keyword, value) pairs
        Extra settings of :func:`~robsat_lib.limits.best_saturated_feedback` (``n_random``,
        ``hops``, ``seed``, …).
    duration : float, optional
        Use only the first ``duration`` seconds of the record (a quick run); default all of it.
    progress : bool
        Progress bar of the search.

    Returns
    -------
    dict
        ``reading`` (the sorted key), ``record`` (the motion's name), ``story``;
        peak drifts in m: ``free``, ``bound`` (the certified non-causal limit), ``best_sat``,
        ``controllers`` {name: peak} for :data:`LIMIT_CONTROLLERS`; ``ratio`` {"bound", "best_sat",
        name: peak / free}; ``bound_status``, ``bound_s``, ``bound_samples``, ``bound_bracket``
        (the all-sample non-causal optimum lies in it, m), ``bound_rounds``; ``best_gain`` (n,),
        ``best_start_peaks`` {start: m}, ``best_evaluations``; ``lp`` {"t" (s), "u" (N),
        "d1" (m)}: the non-causal force and the drift it produces; ``seconds`` {"controllers",
        "bound", "best_sat"} (wall time of the run that filled the cache).

    Notes
    -----
    What survives another machine (:func:`~robsat_lib.experiments.another_machine`): the LP bound
    and the controllers' peaks do not move in the sixth digit. ``best_sat`` does: the search's
    path (thousands of comparisons between nearly equal peaks) changes with the last digits of
    the data, and with them the law it ends on; a 1e-10 change of the building moved the ratio in
    the second decimal on Chopra's record. Every value it returns is the peak of a law that
    exists, so it is an upper limit on the best saturated law wherever it is computed; print it
    as such (e.g. rounded up, with the spread over seeds), and assert only the orderings
    bound ≤ best_sat ≤ each saturated start.
    """
    theta = float(theta) if np.ndim(theta) == 0 else tuple(float(v) for v in np.ravel(theta))
    _PROGRESS[0] = bool(progress)          # not an argument of the cached function: it changes no result
    return _drift_limits(reading_key(reading), int(story), theta, int(s), int(refine),
                         tuple(sorted(dict(search).items())), None if duration is None else float(duration))


_PROGRESS = [True]


@cached
def _drift_limits(key, story, theta, s, refine, search, duration):
    from ..controllers import comparison_controllers
    from ..limits import best_saturated_feedback, noncausal_drift_bound
    system = machine.current_building()
    motion = _motion(key, duration)
    theta = float(theta) if np.ndim(theta) == 0 else np.asarray(theta, dtype=float)

    t0 = time.perf_counter()
    cc = comparison_controllers(system, U_MAX, motion=motion)
    laws = {name: cc[name] for name in LIMIT_CONTROLLERS if name in cc}
    laws["Proposed"] = paper_design()["controller"]
    free = simulate(system, None, motion, theta=theta)
    free_peak = float(free.peak_drift[story])
    peaks = {name: float(simulate(system, law, motion, theta=theta).peak_drift[story]) for name, law in laws.items()}
    t_cc = time.perf_counter() - t0

    bound = noncausal_drift_bound(system, motion, U_MAX, theta=theta, story=story, s=s, refine=refine)

    # the search starts from every saturated law, and from the bang-bang's switching line with a thin
    # boundary layer (gain × 100: a sat law close to the sign law itself)
    starts = {name: law.gain for name, law in laws.items() if law.law == "sat"}
    for name, law in laws.items():
        if law.law == "sign":
            starts[f"{name} (sat, gain x100)"] = 100 * np.asarray(law.gain)
    best = best_saturated_feedback(system, motion, U_MAX, theta=theta, story=story, starts=starts,
                                   progress=_PROGRESS[0], **dict(search))

    ratio = {"bound": bound.bound / free_peak, "best_sat": best.peak / free_peak}
    ratio.update({name: p / free_peak for name, p in peaks.items()})
    return {"reading": key, "record": motion.name, "story": story, "free": free_peak, "bound": bound.bound,
            "best_sat": best.peak, "controllers": peaks, "ratio": ratio,
            "bound_status": bound.status, "bound_s": bound.s, "bound_samples": int(bound.samples.size),
            "bound_bracket": (bound.bound, bound.peak_all), "bound_rounds": bound.rounds,
            "best_gain": np.asarray(best.gain), "best_start_peaks": dict(best.start_peaks),
            "best_evaluations": best.evaluations,
            "lp": {"t": bound.t, "u": bound.u, "d1": bound.drift},
            "seconds": {"controllers": t_cc, "bound": bound.seconds, "best_sat": best.seconds}}


def saturated_witness(reading: str = "paper", story: int = 0) -> dict:
    """The witness law of :data:`WITNESS_GAINS` for a named reading, simulated (h = 1 ms, nominal building).

    Returns {"law" (FeedbackLaw), "gain" (n,), "peak" (m, story ``story``), "free" (m), "ratio"}.

    Raises
    ------
    ValueError
        For a reading without a witness (the message lists those with one).
    """
    from ..controllers import FeedbackLaw
    if reading not in WITNESS_GAINS:
        raise ValueError(f"reading must be one of {sorted(WITNESS_GAINS)}, got {reading!r}")
    from .records import record_motion
    system = machine.current_building()
    motion = record_motion(reading)
    law = FeedbackLaw(np.array(WITNESS_GAINS[reading]), U_MAX, "sat", f"saturated witness ({reading})")
    peak = float(simulate(system, law, motion).peak_drift[story])
    free = float(simulate(system, None, motion).peak_drift[story])
    return {"law": law, "gain": np.asarray(law.gain), "peak": peak, "free": free, "ratio": peak / free}


def limits_table(readings=("chopra", "peer"), **kwargs) -> dict:
    """{reading key: :func:`drift_limits`} for several readings (each cached on its own)."""
    return {reading_key(r): drift_limits(r, **kwargs) for r in readings}
