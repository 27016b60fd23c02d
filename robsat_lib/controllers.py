"""Force-limited state-feedback laws u = −u_max·φ(g·x).

Every controller of the book is a :class:`FeedbackLaw`: a gain row g (n,), a force
limit u_max (N) and a shape φ — ``"sat"`` (the line clipped to [−1, 1]) or
``"sign"``. The simulator runs all of them on one compiled kernel.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["FeedbackLaw"]


@dataclass(frozen=True, eq=False)
class FeedbackLaw:
    """u = −u_max·φ(gain·x), φ = clip to [−1, 1] (``law="sat"``) or sign (``law="sign"``).

    Attributes
    ----------
    gain : ndarray, shape (n,)
        Row g (1/unit of state): the force is linear, −u_max·g·x, while |g·x| ≤ 1.
    u_max : float
        Force limit (N).
    law : {"sat", "sign"}
    name : str
        Shown in legends and tables.
    """

    gain: np.ndarray
    u_max: float = 700.0
    law: str = "sat"
    name: str = "feedback"

    def __post_init__(self):
        g = np.asarray(self.gain, dtype=float).reshape(-1)
        if g.size == 0 or not np.all(np.isfinite(g)):
            raise ValueError(f"gain must be a non-empty finite vector, got {self.gain}")
        if not (np.isfinite(self.u_max) and self.u_max > 0):
            raise ValueError(f"u_max must be a positive force in N, got {self.u_max}")
        if self.law not in ("sat", "sign"):
            raise ValueError(f"law must be 'sat' or 'sign', got {self.law!r}")
        g.setflags(write=False)
        object.__setattr__(self, "gain", g)
        object.__setattr__(self, "u_max", float(self.u_max))

    def force(self, x) -> np.ndarray:
        """Force (N) for a state x of shape (n,) or a batch (N, n)."""
        s = np.asarray(x, dtype=float) @ self.gain
        phi = np.clip(s, -1.0, 1.0) if self.law == "sat" else np.sign(s)
        return -self.u_max * phi

    __call__ = force

    def __repr__(self):
        return f"FeedbackLaw({self.name!r}: u = -{self.u_max:g}*{self.law}(g.x), |g|={np.linalg.norm(self.gain):.4g})"
