"""The independent check of a solver's infeasibility (Farkas) certificate, in numpy.

For conic data s = b − A x ∈ K (:mod:`.conic`), a vector z with Aᵀz ≈ 0, z ∈ K* and bᵀz < 0
proves that no x exists; :func:`farkas_reach` measures how large a solution an approximate z
excludes, and :func:`check_farkas` decides whether that reach refutes the LMIs.
See docs/design.md for the pipeline and the numerics.
"""
from __future__ import annotations

import numpy as np

from .conic import svec_layout

__all__ = ["RHO_MIN", "farkas_reach", "check_farkas"]

RHO_MIN = 1e14            # reach a Farkas certificate needs to refute (see check_farkas)


def farkas_reach(A, b, cones, z, n: int):
    """How far a Farkas certificate z reaches: (ρ, bᵀz, η, ‖Aᵀz‖).

    z is projected onto null(Aᵀ) (least squares); then, with η = the distance of z to the
    (self-dual) cone K, r = Aᵀz, and any feasible s = b − Ax ∈ K: z₊ᵀs ≥ 0 for the cone
    part z₊, so bᵀz = zᵀs + rᵀx ≥ −η‖s‖ − ‖r‖‖x‖, which with bᵀz < 0 gives

        ‖x‖ ≥ ρ = (|bᵀz| − η‖b‖) / (η‖A‖ + ‖r‖).

    ``n`` is the size of the PSD blocks. Returns None when z is not finite or zero.
    """
    z = np.asarray(z, dtype=float)
    if not np.all(np.isfinite(z)) or not np.any(z):
        return None
    layout = svec_layout(n)
    z = z / np.linalg.norm(z)
    z = z - A @ np.linalg.lstsq(A, z, rcond=None)[0]       # the part of z in null(Aᵀ)
    gap, r = float(b @ z), float(np.linalg.norm(A.T @ z))
    eta2, off = 0.0, 0
    for kind, dim in cones:
        blk = z[off:off + dim]; off += dim
        if kind == "psd":
            eta2 += float(np.sum(np.minimum(np.linalg.eigvalsh(layout.smat(blk)), 0.0) ** 2))
        elif kind == "nonneg":
            eta2 += float(np.sum(np.minimum(blk, 0.0) ** 2))
        else:
            eta2 += max(0.0, float(np.linalg.norm(blk[1:]) - blk[0])) ** 2 / 2
    eta = float(np.sqrt(eta2))
    rho = (-gap - eta * np.linalg.norm(b)) / (eta * np.linalg.norm(A, 2) + r + 1e-300) if gap < 0 else 0.0
    return rho, gap, eta, r


def check_farkas(A, b, cones, z, n: int, lower=None, upper=None, quadratic=False):
    """Independent check of a Farkas certificate z, and how far it reaches. Returns (ok, message).

    That is all floating point can prove (:func:`farkas_reach`): these LMIs have unbounded
    feasible sets (P → cP), so a certificate that is off by rounding only ever excludes
    solutions smaller than ρ. It counts as a refutation when
    ρ ≥ :data:`RHO_MIN`·(1 + Σ 4·max(1, |θ̲_i|, |θ̄_i|)/w_i) (the bracket only for AQS, i.e. not
    ``quadratic``, and when the box is given): any solution our check could certify
    (margin ≥ 1e-12, solved with the strictness of (14)/(19)) has ‖P̃(ω)‖ ≲ 1e12 in these scaled
    units, and the P̃_i, recovered from vertex differences, are at most the bracket's factor larger.
    A solver's "infeasible" that reaches less far (an almost-certificate) is inconclusive.
    """
    reach = farkas_reach(A, b, cones, z, n)
    if reach is None:
        return False, "no usable infeasibility certificate"
    rho, gap, eta, r = reach
    need = RHO_MIN
    if lower is not None and not quadratic:
        lo, up = np.asarray(lower, float), np.asarray(upper, float)
        need *= 1 + float(np.sum(4 * np.maximum(1, np.maximum(np.abs(lo), np.abs(up))) / (up - lo)))
    ok = rho >= need
    return ok, (f"Farkas certificate: bᵀz = {gap:.3g}, distance to the cone {eta:.2g}, |Aᵀz| = {r:.2g}: "
                f"no solution with |x| < {rho:.3g} (a refutation needs {need:.2g})")
