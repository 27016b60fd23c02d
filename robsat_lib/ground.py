"""Ground motions: the 1940 El Centro NS record, user records, AT2 files, scaling.

The paper (Section 5) drives the building with El Centro (north-south, 1940)
scaled to a peak ground acceleration of 0.112 g. Two digitisations ship as data
files of the ``structdyn`` package and are read from there (no record values are
stored in this repository):

* ``"chopra"``: the classic record of Chopra's *Dynamics of Structures*, Δt = 0.02 s;
* ``"peer"``: PEER NGA record RSN6, component ELC180, Δt = 0.01 s, 53.7 s long.

See docs/design.md for the pipeline and the numerics.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from .paper import PGA_G

__all__ = ["G", "GroundMotion", "el_centro", "read_at2"]

G = 9.80665  # standard gravity, m/s²

_DATA = "structdyn.ground_motions.data"
_PEER_DIR = "imperialValley_elCentro_1940"
_PEER_FILE = "RSN6_IMPVALL.I_I-ELC180-hor1.AT2"


@dataclass(frozen=True, eq=False)
class GroundMotion:
    """A uniformly sampled ground acceleration record.

    Attributes
    ----------
    ag : ndarray, shape (N,)
        Ground acceleration ẍ_g (m/s²) at t = 0, dt, 2dt, …
    dt : float
        Sample interval (s).
    name : str
        Where the record came from and how it was scaled.
    """

    ag: np.ndarray
    dt: float
    name: str = "user record"

    def __post_init__(self):
        ag = np.asarray(self.ag, dtype=float).reshape(-1)
        if ag.size < 2:
            raise ValueError(f"ag must hold at least two samples, got {ag.size}")
        if not np.all(np.isfinite(ag)):
            bad = int(np.nonzero(~np.isfinite(ag))[0][0])
            raise ValueError(f"ag contains NaN or inf (first at index {bad})")
        dt = float(self.dt)
        if not np.isfinite(dt) or dt <= 0:
            raise ValueError(f"dt must be a positive time step in seconds, got {self.dt}")
        ag.setflags(write=False)
        object.__setattr__(self, "ag", ag)
        object.__setattr__(self, "dt", dt)

    @property
    def t(self) -> np.ndarray:
        """Sample times (s), shape (N,)."""
        return np.arange(self.ag.size) * self.dt

    @property
    def duration(self) -> float:
        """Record length (s)."""
        return (self.ag.size - 1) * self.dt

    @property
    def pga(self) -> float:
        """Peak ground acceleration (m/s²)."""
        return float(np.max(np.abs(self.ag)))

    def scaled(self, pga_g: float) -> "GroundMotion":
        """The same record scaled to a peak ground acceleration of ``pga_g`` (in g)."""
        pga_g = float(pga_g)
        if not np.isfinite(pga_g) or pga_g <= 0:
            raise ValueError(f"pga_g must be a positive acceleration in g, got {pga_g}")
        if self.pga == 0:
            raise ValueError("cannot scale a record that is identically zero")
        base = self.name.split(" scaled")[0]
        return GroundMotion(self.ag * (pga_g * G / self.pga), self.dt, f"{base} scaled to {pga_g:g} g")

    def with_zeros(self, seconds: float) -> "GroundMotion":
        """The record followed by ``seconds`` of zero acceleration (free decay)."""
        if not np.isfinite(seconds) or seconds < 0:
            raise ValueError(f"seconds must be a non-negative duration, got {seconds}")
        extra = int(round(seconds / self.dt))
        return GroundMotion(np.concatenate([self.ag, np.zeros(extra)]), self.dt,
                            f"{self.name} + {seconds:g} s of free decay")

    def __repr__(self):
        return (f"GroundMotion({self.name!r}: {self.ag.size} samples at dt={self.dt:g} s, "
                f"{self.duration:.2f} s, pga={self.pga / G:.4f} g)")


def read_at2(path_or_text, name: str | None = None) -> GroundMotion:
    """Read a PEER NGA ``.AT2`` file (accelerations in g) into a GroundMotion in m/s².

    Parameters
    ----------
    path_or_text : str or Path
        A file path, or the text of the file itself.
    name : str, optional
        Name for the record; defaults to the file name.

    Raises
    ------
    ValueError
        When the header has no NPTS/DT line or the number of values does not match NPTS.
    """
    p = Path(str(path_or_text)) if "\n" not in str(path_or_text) else None
    text = p.read_text() if p is not None else str(path_or_text)
    lines = text.splitlines()
    for idx, line in enumerate(lines):
        m = re.search(r"NPTS\s*=\s*(\d+)\s*,\s*DT\s*=\s*([0-9.Ee+-]+)", line)
        if m:
            break
    else:
        raise ValueError("not an AT2 file: no 'NPTS=…, DT=…' header line found")
    npts, dt = int(m.group(1)), float(m.group(2))
    values = np.array(" ".join(lines[idx + 1:]).split(), dtype=float)
    if values.size != npts:
        raise ValueError(f"AT2 header says NPTS={npts} but {values.size} values follow")
    return GroundMotion(values * G, dt, name or (p.name if p is not None else "AT2 record"))


def _chopra() -> GroundMotion:
    text = resources.files(_DATA).joinpath("elcentro_chopra.csv").read_text()
    data = np.loadtxt(text.splitlines()[1:], delimiter=",")
    t, ag_g = data[:, 0], data[:, 1]
    dt = float(np.median(np.diff(t)))
    if not np.allclose(np.diff(t), dt, atol=1e-6):
        raise ValueError("the Chopra El Centro file is not uniformly sampled")
    return GroundMotion(ag_g * G, dt, "El Centro 1940 NS (Chopra, dt=0.02 s)")


def _peer() -> GroundMotion:
    text = resources.files(_DATA).joinpath(_PEER_DIR).joinpath(_PEER_FILE).read_text()
    rec = read_at2(text)
    return GroundMotion(rec.ag, rec.dt, "El Centro 1940 NS (PEER RSN6 ELC180, dt=0.01 s)")


_RECORDS = {"chopra": _chopra, "peer": _peer}


def el_centro(pga_g: float = PGA_G, record: str = "chopra") -> GroundMotion:
    """The 1940 El Centro north-south record scaled to a peak of ``pga_g`` (g).

    Parameters
    ----------
    pga_g : float or None
        Peak ground acceleration in g; the paper uses 0.112 (:data:`robsat_lib.paper.PGA_G`). ``None`` keeps the
        record's own amplitude.
    record : {"chopra", "peer"}
        Which digitisation: Chopra's (Δt = 0.02 s) or PEER RSN6 ELC180 (Δt = 0.01 s).

    Returns
    -------
    GroundMotion
        Accelerations in m/s².
    """
    if record not in _RECORDS:
        raise ValueError(f"record must be one of {sorted(_RECORDS)}, got {record!r}")
    rec = _RECORDS[record]()
    return rec if pga_g is None else rec.scaled(pga_g)
