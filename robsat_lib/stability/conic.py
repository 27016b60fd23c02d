"""The conic assembly: the LMIs (13)-(15), (19), (25)-(27) as Clarabel's (A, b, cones).

The decision vector holds the scaled P̃_0 … P̃_K (and Ñ_i, λ_i) in the symmetric basis E_k;
every LMI F(x) = F_0 + Σ x_k F_k ⪰ 0 becomes the cone constraint s = b − A x ∈ PSD with
b = svec F_0, A = −[svec F_k]. Everything that does not depend on the box (the basis products
Ã_iᵀE_k + E_kÃ_i, the multi-convexity rows, the norm of the radius normalisation) is computed
once in :class:`ConicForm`; the rows of a box only contract these with the vertex coordinates.
For rank-one A_i, (15) is eliminated as the equalities P_i u = α_i v, α_i ≥ 0
(:func:`rank_one_reduction`). The vertex rows are precomputed in the solver's variables y, so a box
costs one matrix product; their structural nonzeros (:class:`SparsePattern`) are the same for every
box, which is what lets the driver update a Clarabel solver in place instead of building a new one.
See docs/design.md for the pipeline and the numerics.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.linalg as sla

from .checker import rank_one_factors
from .spec import LMIFormulation

try:  # numba is a dependency (the simulator's kernel); without it the loop runs as plain Python
    from numba import njit
except ImportError:  # pragma: no cover
    def njit(*args, **kwargs):
        return (lambda f: f) if not (args and callable(args[0])) else args[0]

__all__ = ["SvecLayout", "svec_layout", "rank_one_reduction", "SparsePattern", "ConicForm"]


@dataclass(frozen=True, eq=False)
class SvecLayout:
    """Clarabel's PSDTriangle layout: upper triangle, column by column, off-diagonals × √2."""

    n: int
    rows: np.ndarray
    cols: np.ndarray
    w: np.ndarray
    basis: np.ndarray           # E_k: 1 at (r, c) and (c, r), shape (m, n, n)

    @property
    def m(self) -> int:
        return self.rows.size

    def svec(self, X):
        return X[..., self.rows, self.cols] * self.w

    def smat(self, v):
        X = np.zeros(v.shape[:-1] + (self.n, self.n))
        X[..., self.rows, self.cols] = v / self.w
        return X + np.swapaxes(np.triu(X, 1), -1, -2)


@lru_cache(maxsize=16)
def svec_layout(n: int) -> SvecLayout:
    """The :class:`SvecLayout` of n × n symmetric matrices."""
    rows, cols = [], []
    for j in range(n):
        for i in range(j + 1):
            rows.append(i)
            cols.append(j)
    rows, cols = np.array(rows), np.array(cols)
    weight = np.where(rows == cols, 1.0, np.sqrt(2.0))
    basis = np.zeros((rows.size, n, n))
    basis[np.arange(rows.size), rows, cols] = 1.0
    basis[np.arange(rows.size), cols, rows] = 1.0
    return SvecLayout(n, rows, cols, weight, basis)


def rank_one_reduction(layout: SvecLayout, Ai, nx: int):
    """(15) as linear equalities when every Ã_i has rank one; returns (T, alpha) or (None, None).

    With Ã_i = u vᵀ, Ã_iᵀP_i + P_iÃ_i = v wᵀ + w vᵀ with w = P_i u, whose eigenvalues are
    vᵀw ± ‖v‖‖w‖: it is ⪰ 0 exactly when w = α_i v with α_i ≥ 0 (Cauchy-Schwarz with
    equality). So (15) is the linear constraint P_i u = α_i v plus α_i ≥ 0, and the PSD cone
    it replaces has no interior at all (every feasible C_i is singular), which is what makes
    the unrelaxed LMIs hard for an interior-point solver (Remark 2's "difficulty"). The
    equalities are eliminated: (entries of P_i, α_i) = Z_i y_i with Z_i a basis of their
    null space, so the solver sees fewer variables and only the vertex cones and α ≥ 0.

    ``Ai`` are the scaled Ã_i, shape (K, n, n); ``nx`` the length of the full decision vector.
    Returns T, shape (nx, ny), with x = T y, and alpha, shape (K, ny), with α = alpha @ y.
    """
    K, m, n = len(Ai), layout.m, layout.n
    E = np.zeros((m, n, n))
    E[np.arange(m), layout.rows, layout.cols] = 1.0
    E[np.arange(m), layout.cols, layout.rows] = 1.0
    blocks = []
    for A in Ai:
        if not np.any(A):                      # θ_i does not enter A: (15) is 0 ⪰ 0
            blocks.append((np.eye(m), np.zeros(m)))
            continue
        try:
            u, v = rank_one_factors(A)
        except ValueError:
            return None, None                  # not rank one: keep the cone
        Mmap = np.concatenate([np.einsum("kab,b->ak", E, u), -v[:, None]], axis=1)  # (n, m+1)
        touched = np.flatnonzero(np.any(Mmap != 0, axis=0))
        free = np.setdiff1d(np.arange(m + 1), touched)
        Zt = sla.null_space(Mmap[:, touched])
        Z = np.zeros((m + 1, free.size + Zt.shape[1]))
        Z[free, np.arange(free.size)] = 1.0
        Z[touched, free.size:] = Zt
        blocks.append((Z[:m], Z[m]))
    ny = nx - K * m + sum(Zp.shape[1] for Zp, _ in blocks)
    T, alpha = np.zeros((nx, ny)), np.zeros((K, ny))
    T[:m, :m] = np.eye(m)
    col = m
    for i, (Zp, za) in enumerate(blocks):
        d = Zp.shape[1]
        T[(i + 1) * m:(i + 2) * m, col:col + d] = Zp
        alpha[i, col:col + d] = za
        col += d
    rest = nx - (K + 1) * m                      # the radius's t, if any
    T[(K + 1) * m:, col:] = np.eye(rest)
    return T, alpha


@dataclass(frozen=True, eq=False)
class SparsePattern:
    """The structural nonzeros of a structure's constraint matrix A (nrows, ny), in CSC order.

    Structural means "nonzero for some box": the same for every box and M_a, so a Clarabel solver
    built for one box can take another box's values (:meth:`values`) in place. An entry that a
    particular box happens to make zero is kept as an explicit zero.

    Attributes
    ----------
    shape : (nrows, ny)
    indptr, indices : CSC column pointers and row indices, shapes (ny + 1,), (nnz,)
    cols : ndarray (nnz,)       column of each entry
    flat : ndarray (nnz,)       index of each entry in the C-ordered dense matrix
    row_order : ndarray (nnz,)  the entries sorted by row (then column)
    row_starts : ndarray (nrows,)  where each row starts in ``row_order``
    """

    shape: tuple
    indptr: np.ndarray
    indices: np.ndarray
    cols: np.ndarray
    flat: np.ndarray
    row_order: np.ndarray
    row_starts: np.ndarray

    @classmethod
    def from_mask(cls, mask) -> "SparsePattern":
        """The pattern of a boolean (nrows, ny) mask of structural nonzeros."""
        mask = np.asarray(mask, dtype=bool)
        rows, cols = np.nonzero(mask)
        return cls.from_entries(rows, cols, mask.shape)[0]

    @classmethod
    def from_entries(cls, rows, cols, shape):
        """(pattern, order): the pattern of distinct entries (rows[k], cols[k]), and the permutation
        that puts values listed in that order into CSC order (``values[order]``)."""
        rows, cols = np.asarray(rows), np.asarray(cols)
        nrows, ny = shape
        order = np.lexsort((rows, cols))                 # by column, then row: CSC order
        r, c = rows[order], cols[order]
        if r.size > 1 and np.any((np.diff(c) == 0) & (np.diff(r) == 0)):
            raise ValueError("the entries of a sparsity pattern must be distinct")
        indptr = np.concatenate([[0], np.cumsum(np.bincount(c, minlength=ny))])
        by_row = np.lexsort((c, r))                      # by row, then column
        starts = np.concatenate([[0], np.cumsum(np.bincount(r, minlength=nrows))[:-1]])
        return cls((nrows, ny), indptr, r, c, r * ny + c, by_row, starts), order

    @property
    def nnz(self) -> int:
        return self.indices.size

    def values(self, A) -> np.ndarray:
        """The entries of the dense (nrows, ny) matrix ``A`` at the pattern, in CSC order.

        Raises ValueError if ``A`` has a nonzero outside the pattern (a structure the pattern
        was not built for).
        """
        A = np.ascontiguousarray(A, dtype=float)
        if A.shape != self.shape:
            raise ValueError(f"A must have shape {self.shape}, got {A.shape}")
        v = A.ravel()[self.flat]
        if np.count_nonzero(A) > np.count_nonzero(v):
            raise ValueError("A has nonzeros outside the structural pattern")
        return v

    def csc(self, values):
        """A scipy CSC matrix with this pattern and ``values`` (nnz,), explicit zeros kept."""
        import scipy.sparse as sp
        return sp.csc_matrix((values, self.indices, self.indptr), shape=self.shape)

    def col_max(self, v) -> np.ndarray:
        """max |v| over each column's entries (0 for an empty column), shape (ny,)."""
        return _segment_max(np.abs(v), self.indptr[:-1], self.shape[1])

    def row_max(self, v) -> np.ndarray:
        """max |v| over each row's entries (0 for an empty row), shape (nrows,)."""
        return _segment_max(np.abs(v)[self.row_order], self.row_starts, self.shape[0])


@njit(cache=True)
def _contract(coef, G):  # pragma: no cover - compiled
    """coef @ G, (nV, nt) × (nt, p): one thread, no BLAS (a two-thread BLAS call waits for a core
    on a shared machine), and zero coefficients (a bound at 0) skipped."""
    out = np.zeros((coef.shape[0], G.shape[1]))
    for v in range(coef.shape[0]):
        for t in range(coef.shape[1]):
            c = coef[v, t]
            if c != 0.0:
                for p in range(G.shape[1]):
                    out[v, p] += c * G[t, p]
    return out


def _segment_max(v, starts, count):
    out = np.zeros(count)
    if v.size:
        nonempty = np.diff(np.append(starts, v.size)) > 0
        out[nonempty] = np.maximum.reduceat(v, starts[nonempty])
    return out


def static_rows(form: "ConicForm"):
    """Rows that do not depend on the box: (15)/(26), (27), λ ≥ 0, the radius cone. (A, b, cones) lists."""
    K, m, sc, L = form.system.K, form.m, form.sc, form.layout
    A, b, cones = [], [], []
    if form.T is not None:                     # (15) as P_i u = α_i v (eliminated), α ≥ 0
        A.append(-form.alpha); b.append(np.zeros(K)); cones.append(("nonneg", K))
    elif not form.quadratic:
        for i in range(K):
            Ai = np.zeros((m, form.nx))
            Ai[:, form.block(i + 1)] = -form.AE[i + 1].T
            bi = np.zeros(m)
            if form.relax_mode == "full":
                Ai[:, form.block(form.nP + i)] = -form.Esv.T
            elif form.relax_mode == "scalar":
                Ai[:, (form.nP + form.nN) * m + i] = -form.Isv
            elif form.relax_mode == "fixed":
                bi = form.lam[i] * L.svec(form.D)   # divided by the M_a scale at solve time
            A.append(Ai); b.append(bi); cones.append(("psd", m))
            if form.relax_mode == "full":
                Ni = np.zeros((m, form.nx)); Ni[:, form.block(form.nP + i)] = -form.Esv.T
                A.append(Ni); b.append(np.zeros(m)); cones.append(("psd", m))
        if form.relax_mode == "scalar":
            Al = np.zeros((K, form.nx)); Al[:, (form.nP + form.nN) * m + np.arange(K)] = -np.eye(K)
            A.append(Al); b.append(np.zeros(K)); cones.append(("nonneg", K))
    if form.normalization in ("radius", "min_norm"):
        # ‖decision vector in physical units‖₂ ≤ t: P_phys = T⁻¹P̃T⁻¹, N_phys = ω_t T⁻¹ÑT⁻¹
        wphys = 1.0 / (sc.s[L.rows] * sc.s[L.cols]) * np.where(L.rows == L.cols, 1.0, np.sqrt(2.0))
        G = np.zeros((form.nx, form.nx))     # rows: t, then every decision entry but t
        G[0, -1] = -1.0
        for j in range(form.nP):
            G[1 + j * m + np.arange(m), j * m + np.arange(m)] = -wphys
        for i in range(form.nN):
            jj = form.nP + i
            G[1 + jj * m + np.arange(m), jj * m + np.arange(m)] = -wphys * sc.w
        if form.nL:
            off = (form.nP + form.nN) * m
            G[1 + off + np.arange(K), off + np.arange(K)] = -sc.w * np.linalg.norm(1.0 / sc.s ** 2)
        A.append(form.to_y(G)); b.append(np.zeros(G.shape[0])); cones.append(("soc", G.shape[0]))
    return A, b, cones


class ConicForm(LMIFormulation):
    """The conic data of an :class:`~robsat_lib.stability.spec.LMISpec`, structure built once.

    Attributes: ``nx`` (the decision vector x: P̃_j, Ñ_i, λ_i, the radius's t), ``ny`` (the
    solver's variables y, x = T y; fewer than ``nx`` when (15) is eliminated), ``layout``.
    """

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        K, n, sc = self.system.K, self.system.n, self.sc
        self.nP = 1 if self.quadratic else K + 1
        self.nN = K if self.relax_mode == "full" else 0
        self.nL = K if self.relax_mode == "scalar" else 0
        self.nV = 2 ** K
        L = self.layout = svec_layout(n)
        m = self.m = L.m
        self.nx = (self.nP + self.nN) * m + self.nL + (1 if self.normalization in ("radius", "min_norm") else 0)
        # Ã_iᵀE_k + E_kÃ_i for i = 0 (Ã_0) … K, in svec: shape (K+1, m basis, m rows)
        Aall = np.concatenate([sc.A0[None], sc.Ai])
        AE = np.einsum("iba,kbc->ikac", Aall, L.basis)
        self.AE = L.svec(AE + np.swapaxes(AE, -1, -2))
        self.Isv = L.svec(np.eye(n))
        self.Esv = L.svec(L.basis)                         # (m basis, m rows) = diag(w)
        self.D = np.diag(sc.s ** 2) / sc.w                 # I in physical units, scaled
        # x = T y: the solver's variables y; T ≠ I only when (15) is reduced to equalities
        self.T, self.alpha = (rank_one_reduction(L, sc.Ai, self.nx)
                              if self.relax_mode == "none" and not self.quadratic else (None, None))
        self.ny = self.nx if self.T is None else self.T.shape[1]
        self.static = static_rows(self)
        q = np.zeros(self.nx)
        if self.normalization == "min_trace":
            q[:m] = (L.rows == L.cols).astype(float)   # trace P̃0
        elif self.normalization in ("radius", "min_norm"):
            q[-1] = 1.0
        self.q = self.to_y(q[None])[0]
        self._precompute_rows()

    def _precompute_rows(self):
        """The box-independent tensors of the vertex and positivity rows, in y, and the pattern.

        Vertex v's rows are Σ_t c_t(ω_v) G_t with c_t = ω_vi·ω_vj for the pairs (i ≤ j) of the
        affine P(ω)ᵀÃ(ω) + … (ω_v0 = 1), or ω_vi² for the relaxation's N_i / λ_i; G_t (m, ny)
        is already multiplied by T and kept only at the entries that are nonzero for some t, so a
        box costs one (nV, nt) × (nt, entries) product.
        """
        K, m, nx, nP = self.system.K, self.m, self.nx, self.nP
        AEt = np.swapaxes(self.AE, 1, 2)                        # (K+1, m rows, m basis)
        terms, pairs = [], []
        if self.quadratic:
            for i in range(K + 1):
                G = np.zeros((m, nx)); G[:, :m] = AEt[i]
                terms.append(G); pairs.append((i, 0))
        else:
            for i in range(K + 1):
                for j in range(i, K + 1):                        # ω_i ω_j (Ã_iᵀP̃_j + …) + (i ↔ j)
                    G = np.zeros((m, nx)); G[:, self.block(j)] += AEt[i]
                    if i != j:
                        G[:, self.block(i)] += AEt[j]
                    terms.append(G); pairs.append((i, j))
        self._pairs = np.array(pairs)
        self._n_square = 0
        if self.relax_mode == "full":                            # ω_i² Ñ_i
            for i in range(K):
                G = np.zeros((m, nx)); G[:, self.block(nP + i)] = self.Esv.T
                terms.append(G)
            self._n_square = K
        elif self.relax_mode == "scalar":                        # ω_i² λ_i I
            for i in range(K):
                G = np.zeros((m, nx)); G[:, (nP + self.nN) * m + i] = self.Isv
                terms.append(G)
            self._n_square = K
        G = self.to_y(np.concatenate(terms)).reshape(len(terms), m * self.ny)
        pos = np.zeros((nP, m, nx))
        for j in range(nP):                                      # s = P̃(ω_v) = Σ_j ω_vj P̃_j
            pos[j][:, self.block(j)] = -self.Esv.T
        pos = self.to_y(pos.reshape(nP * m, nx)).reshape(nP, m * self.ny)
        sA, sb, sc_ = self.static
        static_A = np.vstack(sA) if sA else np.zeros((0, self.ny))
        self._static_b = np.concatenate(sb) if sb else np.zeros(0)
        # the structural nonzeros: every vertex block shares one pattern, every positivity block
        # another; only those entries are ever computed
        npos = self.nV if self.positivity == "all" else 1
        vpos, ppos = np.flatnonzero(np.any(G != 0, axis=0)), np.flatnonzero(np.any(pos != 0, axis=0))
        self._vertex_G = np.ascontiguousarray(G[:, vpos])          # (terms, entries of a vertex block)
        self._pos_G = np.ascontiguousarray(pos[:, ppos])
        srow, scol = np.nonzero(static_A)
        self._static_values = static_A[srow, scol]
        r0 = (self.nV + npos) * m
        rows = np.concatenate([(np.arange(self.nV)[:, None] * m + vpos // self.ny).ravel(),
                               (self.nV * m + np.arange(npos)[:, None] * m + ppos // self.ny).ravel(), r0 + srow])
        cols = np.concatenate([np.tile(vpos % self.ny, self.nV), np.tile(ppos % self.ny, npos), scol])
        self.pattern, self._order = SparsePattern.from_entries(rows, cols, (r0 + static_A.shape[0], self.ny))
        # Clarabel can split a PSD cone whose entries are not all present (chordal decomposition),
        # and then refuses data updates; a block with every row present cannot be split
        present = np.zeros(self.pattern.shape[0], dtype=bool)
        present[self.pattern.indices] = True
        off, dense = 0, True
        for kind, dim in self.cones:
            if kind == "psd" and not np.all(present[off:off + dim]):
                dense = False
            off += dim
        self.psd_blocks_dense = dense

    @property
    def cones(self) -> list:
        """The cones of every box, in row order: ("psd" | "nonneg" | "soc", dimension)."""
        npos = self.nV if self.positivity == "all" else 1
        return [("psd", self.m)] * (self.nV + npos) + list(self.static[2])

    @property
    def uses_rank_one_reduction(self) -> bool:
        """Whether (15) is solved as the equalities P_i u = α_i v (every A_i of rank one)."""
        return self.T is not None

    def block(self, j):
        """Column slice in x of P̃_j (j = 0 … nP−1) or of Ñ_i (j = nP + i − 1)."""
        return slice(j * self.m, (j + 1) * self.m)

    def to_y(self, A):
        """Rows acting on x, rewritten to act on the solver's variables y (x = T y)."""
        return A if self.T is None else A @ self.T

    def vertex_constants(self, ctx):
        """Constant parts C_v (nV, n, n) of the vertex LMIs of a solve (M̃_a, εI, fixed λ_i)."""
        V, n = ctx.V, self.system.n
        Cv = np.broadcast_to(ctx.Cbase, (V.shape[0], n, n)).copy()
        if self.relax_mode == "fixed":
            Cv = Cv + (V ** 2 @ self.lam)[:, None, None] * self.D[None] / ctx.cscale
        return Cv

    def conic_data(self, lower, upper, Ma=None, ma_margin=None):
        """Clarabel's (A, b, cones) for the box [lower, upper] (and M_a): s = b − A y ∈ cones.

        ``cones`` is a list of ("psd" | "nonneg" | "soc", dimension). Raises ValueError for a bad
        box or M_a, and for a box with a vertex A(ω) that is not Hurwitz (no LMI to assemble).
        """
        ctx, early = self.begin(lower, upper, Ma, ma_margin)
        if early is not None:
            raise ValueError(early.message)
        return self.assemble(ctx.V, self.vertex_constants(ctx), ctx.cscale)

    def assemble_values(self, V, Cv, cscale=1.0):
        """(values, b, cones) for vertices V (nV, K) and constant parts Cv (nV, n, n) of the vertex
        LMIs: the entries of A at :attr:`pattern`, in its CSC order, and b. s = b − A y ∈ cones."""
        nV = V.shape[0]
        W = np.concatenate([np.ones((nV, 1)), V], axis=1)                  # (nV, K+1): 1, ω_1 … ω_K
        coef = W[:, self._pairs[:, 0]] * W[:, self._pairs[:, 1]]
        if self._n_square:
            coef = np.concatenate([coef, V ** 2], axis=1)
        Wp = W[:, :self.nP] if self.positivity == "all" else W[:1, :self.nP]
        block = np.concatenate([_contract(coef, self._vertex_G).ravel(),      # s = −C − L(x) ⪰ 0
                                _contract(np.ascontiguousarray(Wp), self._pos_G).ravel(),   # s = P̃(ω_v) ⪰ 0
                                self._static_values])
        npos = Wp.shape[0]
        b = np.concatenate([(-self.layout.svec(Cv)).reshape(-1), np.zeros(npos * self.m), self._static_b / cscale])
        return block[self._order], b, self.cones

    def assemble(self, V, Cv, cscale=1.0):
        """(A, b, cones) for vertices V (nV, K) and constant parts Cv (nV, n, n) of the vertex LMIs.

        ``A`` is dense, shape (nrows, ny): :meth:`assemble_values` written out.
        """
        values, b, cones = self.assemble_values(V, Cv, cscale)
        return self.pattern.csc(values).toarray(order="C"), b, cones

    def matrices(self, y, cscale):
        """(P, N) in physical coordinates from the solver's variables y (P of shape (n, n) if quadratic)."""
        sc, n, K, m, L = self.sc, self.system.n, self.system.K, self.m, self.layout
        x = y if self.T is None else self.T @ y
        P = np.array([L.smat(x[self.block(j)] * L.w) for j in range(self.nP)]) * cscale
        N = None
        if self.relax_mode == "full":
            N = np.array([L.smat(x[self.block(self.nP + i)] * L.w) for i in range(K)]) * cscale
        elif self.relax_mode == "scalar":
            lam = np.maximum(x[(self.nP + self.nN) * m:(self.nP + self.nN) * m + K], 0)
            N = lam[:, None, None] * np.eye(n)[None] * cscale
        elif self.relax_mode == "fixed":
            N = self.lam[:, None, None] * self.D[None]
        Pphys = sc.to_physical(P)
        Nphys = None if N is None else sc.to_physical(N, time=True)
        return (Pphys[0] if self.quadratic else Pphys), Nphys
