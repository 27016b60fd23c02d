"""Which El Centro did the paper use? The readings of "El Centro NS 1940 scaled to 0.112 g", tried.

Section 5 of the paper names the earthquake, the component and the peak, and nothing else. A
reader must still choose a digitisation and its sampling, the component, how "scaled to 0.112 g"
turns into a factor, the value of g and how the ground moves between samples. :data:`READINGS`
lists the readings we try (:class:`Reading`), :data:`FREE_CHOICES` the choices themselves,
:func:`record_forensics` runs the building without control (θ = 0) under each one and compares
the six peaks with the "No control" column of Table 3, and :func:`chosen_reading` is the reading
it selects, which :data:`robsat_lib.ground.PAPER_READING` records (tests/test_records.py keeps
the two equal).

Only the uncontrolled column is used to choose, so the controlled columns of Tables 3-4 remain
an independent test of the choice.

See docs/design.md for the pipeline and the numerics.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass, field, replace

import numpy as np

from . import machine
from ..cache import cached
from ..ground import G, PAPER_READING, el_centro
from ..paper import PAPER, PGA_G
from ..simulate import simulate

__all__ = ["Reading", "READINGS", "FREE_CHOICES", "QUOTED_PGAS", "G_ALTERNATIVE", "DECIMATED_DT", "TIE_TOL",
           "free_choices", "neighbours", "record_forensics", "chosen_reading", "NAMED_READINGS", "record_motion"]

#: El Centro NS PGAs (g) quoted in the literature, from which a factor 0.112 / PGA may have been computed.
QUOTED_PGAS = (0.3188, 0.348, 0.319)
#: The other g (m/s²) a reader may have used to turn g-units into m/s².
G_ALTERNATIVE = 9.81
#: The sampling step (s) of the PEER record decimated by two (Chopra's step).
DECIMATED_DT = 0.02
#: Two readings whose criteria differ by less than this (absolute, in relative-error units: 0.1 %)
#: count as tied; a g of 9.81 instead of 9.80665 moves every peak by 0.034 %, inside it.
TIE_TOL = 1e-3

_DIGITISATIONS = {"chopra": ("chopra", None), "peer": ("peer", None), "peer@0.02s": ("peer", DECIMATED_DT)}
_COMPONENT_RECORD = {("chopra", "NS"): "chopra", ("peer", "NS"): "peer", ("peer", "EW"): "peer-ew"}
_SCALING_OPTIONS = {"own peak": ("peak", None), **{f"{PGA_G:g}/{q:g}": ("quoted", q) for q in QUOTED_PGAS}}

#: The free choices of a reading and the options tried for each (the digitisation includes its sampling).
FREE_CHOICES = {
    "digitisation": tuple(_DIGITISATIONS),
    "component": ("NS", "EW"),
    "scaling": tuple(_SCALING_OPTIONS),
    "g": (G, G_ALTERNATIVE),
    "interpolation": ("linear", "hold"),
}


@dataclass(frozen=True)
class Reading:
    """One reading of "El Centro NS 1940 scaled to 0.112 g": the arguments of :func:`robsat_lib.el_centro`.

    Attributes
    ----------
    record : {"chopra", "peer", "peer-ew"}
        Digitisation and component (``"peer-ew"`` is PEER's ELC270, the EW component).
    scaling : {"peak", "quoted"}
        Own peak → ``pga_g``, or the factor ``pga_g / quoted_pga_g``.
    quoted_pga_g : float or None
        The quoted PGA (g) of ``scaling="quoted"``.
    g : float
        Gravity (m/s²) used for g-units.
    dt : float or None
        Resampling step (s) before scaling; None keeps the record's own.
    interpolation : {"linear", "hold"}
        Ground between samples: linear, or held piecewise-constant.
    pga_g : float
        Target PGA (g), the paper's 0.112.
    label : str
        A short name for tables; not part of equality.
    """

    record: str
    scaling: str = "peak"
    quoted_pga_g: float | None = None
    g: float = G
    dt: float | None = None
    interpolation: str = "linear"
    pga_g: float = PGA_G
    label: str = field(default="", compare=False)

    def __post_init__(self):
        # refuse here what el_centro would refuse later, so a bad grid fails where it is written
        if self.record not in ("chopra", "peer", "peer-ew"):
            raise ValueError(f"record must be 'chopra', 'peer' or 'peer-ew', got {self.record!r}")
        if self.scaling not in ("peak", "quoted"):
            raise ValueError(f"scaling must be 'peak' or 'quoted', got {self.scaling!r}")
        if (self.scaling == "quoted") != (self.quoted_pga_g is not None):
            raise ValueError(f"quoted_pga_g={self.quoted_pga_g!r} goes with scaling='quoted' and only with it, "
                             f"got scaling={self.scaling!r}")
        if self.interpolation not in ("linear", "hold"):
            raise ValueError(f"interpolation must be 'linear' or 'hold', got {self.interpolation!r}")
        if not self.label:
            object.__setattr__(self, "label", self._make_label())

    def _make_label(self) -> str:
        base = {"chopra": "Chopra NS", "peer": "PEER NS", "peer-ew": "PEER EW"}[self.record]
        parts = [base + (f" @{self.dt:g} s" if self.dt is not None else "")]
        parts.append("own peak" if self.scaling == "peak" else f"{self.pga_g:g}/{self.quoted_pga_g:g}")
        parts.append(self.interpolation)
        if self.g != G:
            parts.append(f"g={self.g:g}")
        return ", ".join(parts)

    @property
    def kwargs(self) -> dict:
        """Keyword arguments of :func:`robsat_lib.el_centro` besides ``pga_g`` (the form of ``PAPER_READING``)."""
        return {"record": self.record, "scaling": self.scaling, "quoted_pga_g": self.quoted_pga_g, "g": self.g,
                "dt": self.dt, "interpolation": self.interpolation}

    @property
    def choices(self) -> dict:
        """The value of each of :data:`FREE_CHOICES` that this reading takes."""
        digit = "peer" if self.record.startswith("peer") else "chopra"
        if self.dt is not None:
            digit = f"{digit}@{self.dt:g}s"
        scaling = "own peak" if self.scaling == "peak" else f"{self.pga_g:g}/{self.quoted_pga_g:g}"
        return {"digitisation": digit, "component": "EW" if self.record == "peer-ew" else "NS",
                "scaling": scaling, "g": self.g, "interpolation": self.interpolation}

    @property
    def simplicity(self) -> tuple:
        """Tie-break key, smaller is simpler: non-standard g, then hold, then resampling."""
        return (self.g != G, self.interpolation != "linear", self.dt is not None)

    def motion(self):
        """The GroundMotion of this reading (m/s²)."""
        return el_centro(self.pga_g, **self.kwargs)


def _from_choices(choices: dict) -> Reading | None:
    """The Reading that takes these values of :data:`FREE_CHOICES`; None when it does not exist (Chopra EW)."""
    record_name, dt = _DIGITISATIONS[choices["digitisation"]]
    record = _COMPONENT_RECORD.get((record_name, choices["component"]))
    if record is None:
        return None
    scaling, q = _SCALING_OPTIONS[choices["scaling"]]
    return Reading(record, scaling, q, choices["g"], dt, choices["interpolation"])


def neighbours(reading: Reading) -> list[Reading]:
    """Every existing reading that differs from ``reading`` in exactly one of :data:`FREE_CHOICES`."""
    out = []
    for name, options in FREE_CHOICES.items():
        for option in options:
            if option == reading.choices[name]:
                continue
            r = _from_choices({**reading.choices, name: option})
            if r is not None:
                out.append(r)
    return out


def _grid() -> tuple[Reading, ...]:
    # the choices that move the peaks by per cents, crossed: NS component, standard g
    core = [_from_choices({"digitisation": d, "component": "NS", "scaling": s, "g": G, "interpolation": i})
            for d, s, i in itertools.product(FREE_CHOICES["digitisation"], FREE_CHOICES["scaling"],
                                             FREE_CHOICES["interpolation"])]
    # g (a uniform 0.034 %) and the EW component only as checks, against our reading
    checks = [*neighbours(Reading(**PAPER_READING)), Reading("peer-ew")]
    out = []
    for r in [*core, *checks]:
        if r not in out:
            out.append(r)
    return tuple(out)


#: The readings :func:`record_forensics` tries: digitisation × scaling × interpolation for the NS
#: component at standard g, plus every one-choice neighbour of ``ground.PAPER_READING`` (so g = 9.81
#: and the EW component are tried against it) and the EW component scaled to its own peak.
READINGS = _grid()


def free_choices() -> dict:
    """How many free choices a reading makes, and how many readings they allow.

    Returns
    -------
    dict
        ``choices`` (int, the number of independent choices), ``options`` ({choice: number of options}),
        ``combinations`` (int, the existing readings in the full product: Chopra has no EW component),
        ``tried`` (int, ``len(READINGS)``).
    """
    combos = sum(_from_choices(dict(zip(FREE_CHOICES, values))) is not None
                 for values in itertools.product(*FREE_CHOICES.values()))
    return {"choices": len(FREE_CHOICES), "options": {k: len(v) for k, v in FREE_CHOICES.items()},
            "combinations": combos, "tried": len(READINGS)}


_PEAKS = ("d1", "d2", "d3", "a1", "a2", "a3")


def _paper_peaks() -> np.ndarray:
    p = PAPER["table3"]["No control"]
    return np.array([*p["drift_cm"], *p["acc"]], dtype=float)


def _same_up_to(a: Reading, b: Reading) -> bool:
    """Whether two readings differ at most in g and in how many digits the quoted PGA was given."""
    q = lambda r: None if r.quoted_pga_g is None else float(f"{r.quoted_pga_g:.3g}")
    return replace(a, g=b.g, quoted_pga_g=q(a), label="") == replace(b, quoted_pga_g=q(b), label="")


def _rank(rows: list[dict]) -> tuple[int, int | None, int | None]:
    """Indices of the chosen row, of the runner-up (the best row differing in more than g) and of
    the next distinct row (differing in more than g and the rounding of the quoted PGA)."""
    best = min(r["criterion"] for r in rows)
    tied = [i for i, r in enumerate(rows) if r["criterion"] <= best + TIE_TOL]
    chosen = min(tied, key=lambda i: (rows[i]["_reading"].simplicity, rows[i]["criterion"], i))
    c = rows[chosen]["_reading"]

    def best_of(keep):
        idx = [i for i, r in enumerate(rows) if keep(r["_reading"])]
        return min(idx, key=lambda i: rows[i]["criterion"]) if idx else None

    runner = best_of(lambda r: replace(r, g=c.g, label="") != c)
    distinct = best_of(lambda r: not _same_up_to(r, c))
    return chosen, runner, distinct


@cached
def record_forensics(readings: tuple = READINGS) -> dict:
    """The uncontrolled building (θ = 0) under each reading, scored against Table 3's "No control" column.

    Criterion: for a reading, the six peaks (drifts d1-d3 in cm, absolute accelerations a1-a3
    in m/s²) are compared with the paper's, and the score is the largest |relative error| of
    the six. The chosen reading has the smallest score, with ties broken towards the simplest
    reading: every reading whose score is within :data:`TIE_TOL` (0.1 %, absolute) of the
    smallest counts as tied, and among those standard g beats 9.81, linear interpolation beats
    hold, native sampling beats resampling (:attr:`Reading.simplicity`), then the lower score.
    A tolerance band rather than rounding, because rounding splits two readings 0.03 % apart
    whenever they straddle a rounding boundary.

    Parameters
    ----------
    readings : tuple of Reading
        The readings to try; default :data:`READINGS`.

    Returns
    -------
    dict
        ``rows``: list of dicts, one per reading sorted by ``criterion`` (``pd.DataFrame(rows)``
        is the table): ``label``, the five choices, ``pga_eff_g`` (the effective PGA, in units of
        the reading's g), ``duration_s``, ``n_samples``, peaks ``d1``-``d3`` (cm) and ``a1``-``a3`` (m/s²),
        relative errors ``err_d1``-``err_a3`` (fractions, signed), ``criterion`` (fraction) and
        ``selected`` (bool). ``chosen``: the selected Reading. ``runner_up``: the best Reading
        that differs from it in more than g; ``next_distinct``: the best that also differs in more
        than the digits of the quoted PGA (0.3188 and 0.319 g are one value quoted to four and to
        three digits); ``runner_up_margin`` and ``next_distinct_margin``: their criterion minus the
        chosen's (fractions). ``paper``: {peak: the paper's value}.
    """
    paper = _paper_peaks()
    system = machine.current_building()
    rows = []
    for reading in readings:
        motion = reading.motion()
        r = simulate(system, None, motion, theta=0.0)
        peaks = np.concatenate([r.peak_drift * 100, r.peak_abs_acc])
        err = (peaks - paper) / paper
        row = {"label": reading.label, **reading.choices, "pga_eff_g": motion.pga / reading.g,
               "duration_s": motion.duration, "n_samples": int(motion.ag.size)}
        row.update({k: float(v) for k, v in zip(_PEAKS, peaks)})
        row.update({f"err_{k}": float(v) for k, v in zip(_PEAKS, err)})
        row["criterion"] = float(np.max(np.abs(err)))
        row["_reading"] = reading
        rows.append(row)
    chosen, runner, distinct = _rank(rows)
    for i, row in enumerate(rows):
        row["selected"] = i == chosen
    out = {"chosen": rows[chosen]["_reading"], "paper": dict(zip(_PEAKS, paper.tolist()))}
    for name, i in (("runner_up", runner), ("next_distinct", distinct)):
        out[name] = None if i is None else rows[i]["_reading"]
        out[f"{name}_margin"] = None if i is None else rows[i]["criterion"] - rows[chosen]["criterion"]
    for row in rows:
        del row["_reading"]
    out["rows"] = sorted(rows, key=lambda row: row["criterion"])
    return out


def chosen_reading() -> Reading:
    """The reading :func:`record_forensics` selects (its ``chosen``); ``ground.PAPER_READING`` holds its kwargs."""
    return record_forensics()["chosen"]


#: The readings the example chapter runs every comparison under: ``"paper"`` is the reading the
#: forensics selects (:data:`robsat_lib.ground.PAPER_READING`), ``"chopra"`` and ``"peer"`` the
#: physical one of each digitisation (its own peak scaled to 0.112 g).
NAMED_READINGS = {
    "paper": Reading(**PAPER_READING, label="paper's reading (inferred)"),
    "chopra": Reading("chopra", label="Chopra, own peak to 0.112 g"),
    "peer": Reading("peer", label="PEER ELC180, own peak to 0.112 g"),
}


def record_motion(record: str = "paper"):
    """The GroundMotion (m/s²) of a named reading: a key of :data:`NAMED_READINGS`.

    Raises
    ------
    ValueError
        For any other name (the message lists the names).
    """
    if record not in NAMED_READINGS:
        raise ValueError(f"record must be one of {sorted(NAMED_READINGS)}, got {record!r}")
    return NAMED_READINGS[record].motion()
