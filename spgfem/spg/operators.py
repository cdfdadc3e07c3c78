"""SPG operators on a particle set: neighbour pattern, S and G (CSR), VCI correction, linear stiffness.

:class:`SPGOperators` owns the symmetric CSR pattern of SPG.md §2 (int32 ``indices``, ``tpos`` the
position of each transposed entry, the ``alive`` mask of the bonds), the compact row and column
structures of the entries with nonzero values and their (S, Gx, Gy, Gz) records, which hold the
values (:mod:`spgfem.spg.rk`, "Compact operators": ``sptr, sind, SGr`` and ``fptr, find, SGc``, kept
in step by :meth:`SPGOperators.rebuild_rows`), and gives them to scipy as ``scipy.sparse.csr_matrix``
on the symmetric pattern for verification (:meth:`full_values`, :meth:`matrices`, :meth:`stiffness`).

Linear stiffness (small strain, the operator the explicit step applies to a small increment):
    K = Bᵀ diag(V) D B  +  ((I − S)ᵀ W (I − S)) ⊗ I₃,     W = diag(V η C / h²)
with B the engineering-strain operator from G ([ε_xx, ε_yy, ε_zz, γ_xy, γ_yz, γ_zx] = B d), D the
isotropic elasticity matrix, DOFs interleaved (3J + i). With VCI the test side uses
∇̂Ψ_J = ∇Ψ_J + ξ_J Ψ_J (B̂ᵀ instead of Bᵀ; K is then not symmetric).
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from spgfem.errors import ModelError
from spgfem.setops import unique_sorted

from . import kernels, rk


class SPGOperators:
    """Neighbour pattern and RK operators of one particle set.

    Parameters: X (n,3) positions the operators are built on (m); a (n,3) support sizes (m);
    sphere: spherical support. ``alive`` (uint8 per entry) masks broken bonds. ``value_buffers``: a
    one-element list holding the ``value_buffers`` (:class:`_BufferPool`: every array with one
    value per entry) of the operators being replaced; they are taken out of the list (so that one
    too small is freed before its replacement is allocated) and written over. ``row_hint``: the
    replaced operators' ``gather_counts`` (one-pass search).
    """

    def __init__(self, X: np.ndarray, a: np.ndarray, sphere: bool, alive_fn=None, check: bool = True,
                 ids: np.ndarray | None = None, value_buffers: list | None = None,
                 row_hint: np.ndarray | None = None):
        self.X = np.ascontiguousarray(X, dtype=np.float64)
        self.a = np.ascontiguousarray(a, dtype=np.float64)
        self.sphere = bool(sphere)
        self.n = self.X.shape[0]
        # the buffers of the replaced operators (now the only reference to them) are written over
        self.value_buffers = _BufferPool(value_buffers.pop() if value_buffers else None)
        take = self.value_buffers.take
        self.indptr, self.indices, self.tpos, self.gather_counts, one_sided = rk.neighbour_search(
            self.X, self.a, self.sphere, row_hint=row_hint, return_counts=True, one_sided=True, alloc=take)
        self.sptr, self.sind = one_sided["sptr"], one_sided["sind"]
        self.fptr, self.find = one_sided["fptr"], one_sided["find"]
        self.cinv, self.spos = one_sided["cinv"], one_sided["spos"]
        del one_sided
        self.alive = take("alive", (self.nnz,), np.uint8)
        self.alive.fill(1)
        if alive_fn is not None:
            alive_fn(self)
        m = self.nnz_compact
        self.SGr, self.SGc = take("SGr", (m, 4), np.float64), take("SGc", (m, 4), np.float64)
        self.value_buffers.release_unused()
        self.cond = np.empty(self.n)
        rk.compact_shape_functions(self.X, self.a, self.sphere, self.sptr, self.sind, self.spos, self.cinv,
                                   self.alive, self.SGr, self.SGc, self.cond)
        if check:
            self.check(ids)

    # ------------------------------------------------------------------------------------
    @property
    def nnz(self) -> int:
        return int(self.indices.shape[0])

    def row_of(self) -> np.ndarray:
        """Row index of every CSR entry (int64)."""
        return np.repeat(np.arange(self.n, dtype=np.int64), np.diff(self.indptr))

    def check(self, ids: np.ndarray | None = None) -> None:
        """Refuse particles with too few (or coplanar) neighbours, naming the particle."""
        bad = np.flatnonzero(~(self.cond <= rk.COND_MAX))
        if bad.size:
            i = int(bad[0])
            gid = int(ids[i]) if ids is not None else i
            cnt = int(np.sum(self.alive[self.indptr[i]:self.indptr[i + 1]]))
            raise ModelError(
                f"spg: particle {gid} has an ill-conditioned moment matrix (condition number "
                f"{self.cond[i]:.3g} > {rk.COND_MAX:.0e}) with {cnt} neighbours in its support; too "
                f"few or coplanar neighbours: refine the mesh or raise the dilation "
                f"({bad.size} such particles)")

    @property
    def nnz_compact(self) -> int:
        """Entries of the compact row and column structures (those whose values can be nonzero)."""
        return int(self.sind.shape[0])

    def operator_bytes(self) -> int:
        """Bytes of the operator storage: the row pointers and the buffer pool (the pattern, the
        compact indices and records, the alive mask and the search's scratch, with their headroom:
        the memory the operators hold)."""
        return int(self.indptr.nbytes + self.sptr.nbytes + self.fptr.nbytes + self.value_buffers.nbytes())

    def rebuild_rows(self, rows: np.ndarray) -> None:
        """Rebuild the compact records (S, G) and κ₁ of ``rows``; a row listed twice is built once
        (no two parallel iterations may write the same entries)."""
        rows = unique_sorted(np.asarray(rows, dtype=np.int64))
        rk.compact_shape_functions(self.X, self.a, self.sphere, self.sptr, self.sind, self.spos, self.cinv,
                                   self.alive, self.SGr, self.SGc, self.cond, rows=rows)

    # ------------------------------------------------------------------------------------
    def _spread(self, values: np.ndarray) -> np.ndarray:
        """Values of the compact row records placed on the symmetric pattern (at ``spos``), exact
        zeros elsewhere (a new array)."""
        out = np.zeros((self.nnz,) + values.shape[1:])
        out[self.spos] = values
        return out

    def full_values(self) -> np.ndarray:
        """(nnz, 4) records (S, Gx, Gy, Gz) on every entry of the symmetric pattern (for verification)."""
        return self._spread(self.SGr)

    def matrix(self, k: int) -> sp.csr_matrix:
        """Component k of (S, Gx, Gy, Gz) as a scipy CSR matrix (n × n) on the symmetric pattern (the
        one-sided entries explicit zeros), on a copy of the pattern: its buffers are written over by
        the next reference update (:class:`_BufferPool`), so a matrix kept across one must not share
        them."""
        return sp.csr_matrix((self._spread(self.SGr[:, k]), self.indices.copy(), self.indptr.copy()),
                             shape=(self.n, self.n))

    def matrices(self):
        """(S, Gx, Gy, Gz) as scipy CSR matrices (:meth:`matrix`)."""
        return tuple(self.matrix(k) for k in range(4))

    def vci_xi(self, V: np.ndarray, A: np.ndarray) -> np.ndarray:
        """VCI vectors ξ_J (n,3), 1/m: Σ_N V_N (∇Ψ_J + ξ_J Ψ_J)(X_N) = Σ_b Ψ_J(X_b) A_b.

        ξ_J = (Σ_b S_bJ A_b − Σ_N V_N ∇Ψ_J(X_N)) / Σ_N V_N S_NJ   (A: boundary area vectors, m²).
        """
        colS = np.empty(self.n)
        colG = np.empty((self.n, 3))
        colA = np.empty((self.n, 3))
        kernels.column_sums_kernel(self.fptr, self.find, self.SGc, np.ascontiguousarray(V, dtype=np.float64),
                                   np.ascontiguousarray(A, dtype=np.float64), colS, colG, colA)
        xi = np.zeros((self.n, 3))
        ok = np.abs(colS) > 0.0
        xi[ok] = (colA[ok] - colG[ok]) / colS[ok, None]
        return xi

    def strain_matrix(self, xi: np.ndarray | None = None) -> sp.csr_matrix:
        """B (6n × 3n): engineering strain [xx, yy, zz, γxy, γyz, γzx] per particle from the DOFs
        (interleaved 3J + i). With ``xi`` the VCI-corrected gradients ∇̂ = ∇ + ξ Ψ are used."""
        S, Gx, Gy, Gz = self.matrices()
        if xi is not None:
            # ∇̂Ψ_J(X_N) = ∇Ψ_J(X_N) + ξ_J Ψ_J(X_N): column scaling of S
            Gx = (Gx + S @ sp.diags(xi[:, 0])).tocsr()
            Gy = (Gy + S @ sp.diags(xi[:, 1])).tocsr()
            Gz = (Gz + S @ sp.diags(xi[:, 2])).tocsr()
        n = self.n
        Z = None
        blocks = [[Gx, Z, Z], [Z, Gy, Z], [Z, Z, Gz], [Gy, Gx, Z], [Z, Gz, Gy], [Gz, Z, Gx]]
        B = sp.bmat(blocks, format="csr")  # rows: component-major (6 blocks of n); cols: [ux; uy; uz]
        # reorder to interleaved rows (6N + c) and DOFs (3J + i)
        rperm = (np.arange(6)[None, :] * n + np.arange(n)[:, None]).ravel()
        cperm = (np.arange(3)[None, :] * n + np.arange(n)[:, None]).ravel()
        return B[rperm][:, cperm].tocsr()

    def stiffness(self, V: np.ndarray, K_bulk: float, G_shear: float, W: np.ndarray | None = None,
                  xi: np.ndarray | None = None, fixed_dofs: np.ndarray | None = None) -> sp.csr_matrix:
        """Assembled linear stiffness (3n × 3n, N/m) of SPG.md §3 for an isotropic elastic solid.

        V (n,) particle volumes (m³), K_bulk, G_shear (Pa), W (n,) stabilisation weights
        V η C / h² (N/m), xi VCI vectors (test side only).
        """
        lam = K_bulk - 2.0 * G_shear / 3.0
        D = np.zeros((6, 6))
        D[:3, :3] = lam
        D[[0, 1, 2], [0, 1, 2]] += 2.0 * G_shear
        D[[3, 4, 5], [3, 4, 5]] = G_shear
        B = self.strain_matrix()
        DV = sp.kron(sp.diags(np.asarray(V, dtype=np.float64)), sp.csr_matrix(D), format="csr")
        Bt = B.T if xi is None else self.strain_matrix(xi).T
        K = (Bt @ (DV @ B)).tocsr()
        if W is not None and np.any(W != 0.0):
            S = self.matrix(0)
            IS = (sp.identity(self.n, format="csr") - S).tocsr()
            Ks = (IS.T @ sp.diags(np.asarray(W, dtype=np.float64)) @ IS).tocsr()
            K = (K + sp.kron(Ks, sp.identity(3), format="csr")).tocsr()
        return K


VALUE_HEADROOM = 1.1
"""Capacity of newly allocated value buffers, relative to what the pattern needs, so that the next
reference updates (whose patterns differ by a few per cent) can write into the same memory."""


class _BufferPool:
    """Per-entry buffers by name (pattern, compact structures, values, the search's scratch),
    handed from the operators being replaced to the new ones: a buffer large enough is written
    over, one too small is freed before a new one (with :data:`VALUE_HEADROOM`) is allocated.
    Reusing them matters: 1.2 GB of fresh value pages per reference update of the site II default
    (18.8 M entries, when S and G were also kept on the full pattern) cost their page faults on the
    first write every time, and the pattern's own arrays (0.37 GB) did so too until 2026-12-24.
    ``take(name, shape, dtype)`` returns a view of the first ``shape[0]`` rows."""

    def __init__(self, recycled: "_BufferPool | None" = None):
        self.buffers = recycled.buffers if recycled is not None else {}
        self._taken = set()

    def take(self, name: str, shape: tuple, dtype) -> np.ndarray:
        need = int(shape[0])
        buf = self.buffers.get(name)
        if buf is None or buf.dtype != np.dtype(dtype) or buf.shape[1:] != tuple(shape[1:]) or buf.shape[0] < need:
            self.buffers.pop(name, None)
            del buf
            cap = int(np.ceil(need * VALUE_HEADROOM)) + 16
            buf = np.empty((cap,) + tuple(shape[1:]), dtype=dtype)
            self.buffers[name] = buf
        self._taken.add(name)
        return buf[:need]

    def release_unused(self) -> None:
        for name in set(self.buffers) - self._taken:
            del self.buffers[name]

    def __getitem__(self, name: str) -> np.ndarray:
        return self.buffers[name]

    def nbytes(self) -> int:
        return int(sum(b.nbytes for b in self.buffers.values()))


def support_sizes(h: np.ndarray, dilation: float, sphere: bool) -> np.ndarray:
    """a_{I,k} = dilation · h_{I,k} (box) or a_I = dilation · max_k h_{I,k} in all columns (sphere)."""
    if not (1.0 <= dilation <= 2.0):
        raise ModelError(f"spg.dilation = {dilation:g} is outside the allowed range [1, 2]")
    if sphere:
        return np.repeat(dilation * h.max(axis=1)[:, None], 3, axis=1)
    return dilation * h
