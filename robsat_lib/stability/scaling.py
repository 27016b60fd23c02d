"""The state and time scaling every LMI is solved in.

The state is scaled by a diagonal T (``scipy.linalg.matrix_balance`` of |A0| + Σ|A_i|; for the
building this multiplies displacements by ≈ a natural frequency) and time by 1/ω_t (ω_t the
spectral radius of the balanced A0). An LMI X ≻ 0 is solved as the congruent T X T / ω_t ≻ 0,
which is equivalent; P is returned in physical coordinates. No equation of the paper: this is
the conditioning that makes (13)-(15), (19), (25)-(27) solvable for A with entries ~1e3.
See docs/design.md for the pipeline and the numerics.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.linalg as sla

from ..building import AffineSystem

__all__ = ["Scaling", "scaling", "symmetric_part"]


@dataclass(frozen=True, eq=False)
class Scaling:
    """The scaled system: x = T z with T = diag(s), τ = ω_t t."""

    s: np.ndarray       # T = diag(s): x = T z
    w: float            # time scale ω_t: τ = ω_t t
    A0: np.ndarray      # T⁻¹ A0 T / ω_t
    Ai: np.ndarray      # T⁻¹ A_i T / ω_t, (K, n, n)
    B: np.ndarray       # T⁻¹ B  (for δ computations; no time scaling)

    def to_scaled(self, X, time=True):
        """Congruence T X T (/ω_t when ``time``) of a physical symmetric matrix (..., n, n)."""
        Y = X * self.s[:, None] * self.s[None, :]
        return Y / self.w if time else Y

    def to_physical(self, Y, time=False):
        """Inverse of :meth:`to_scaled`: T⁻¹ Y T⁻¹ (×ω_t when ``time``)."""
        X = Y / self.s[:, None] / self.s[None, :]
        return X * self.w if time else X


@lru_cache(maxsize=32)
def scaling(system: AffineSystem) -> Scaling:
    """The :class:`Scaling` of ``system`` (cached per system)."""
    absA = np.abs(system.A0) + np.abs(system.A_i).sum(axis=0)
    _, (s, _perm) = sla.matrix_balance(absA, permute=False, separate=True)
    s = np.asarray(s, dtype=float)
    A0 = system.A0 / s[:, None] * s[None, :]
    w = float(np.max(np.abs(np.linalg.eigvals(A0)))) or 1.0
    Ai = system.A_i / s[None, :, None] * s[None, None, :] / w
    return Scaling(s=s, w=w, A0=A0 / w, Ai=Ai, B=system.B / s)


def symmetric_part(X):
    """(X + Xᵀ)/2 over the last two axes."""
    return 0.5 * (X + np.swapaxes(X, -1, -2))
