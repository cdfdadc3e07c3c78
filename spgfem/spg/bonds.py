"""Bond failure (SPG.md §5), numba kernels.

A bond is an off-diagonal entry (N, J) of the symmetric neighbour pattern of the reference
configuration (N in J's support or J in N's). Criteria, checked after every step:

* IDAM = 1: the bond breaks when ½ (ε̄p_N + ε̄p_J) ≥ FS  (mean of the pair; SPG.md marks mean vs
  max as open — we use the mean, documented here and tested);
* STRETCH: the bond breaks when λ = |x_N − x_J| / |X_N − X_J| ≥ STRETCH or λ ≤ 1/STRETCH, X the
  configuration the operators were built on.

Both criteria are symmetric in (N, J), so each row marks its own entries and the pair breaks in
both directions; breaking is permanent. The caller zeroes the kernel weight of broken entries,
rebuilds the affected rows of S and G (moment matrices re-inverted: the reproducing conditions hold
for the remaining neighbours) and turns particles with a singular moment matrix into free
particles (all bonds broken, no internal force, mass and velocity kept). "Singular" after bond
failure means κ₁ > :data:`spgfem.spg.rk.COND_FREE` (1e4) for a particle with a dead entry, not
only the construction limit ``COND_MAX`` (1e8): between the two the remaining neighbours lie on one
side, the gradients are amplified ~κ₁ and the particle is kicked (measured, see ``COND_FREE``).
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange


@njit(parallel=True, cache=True)
def mark_broken_kernel(indptr, indices, alive, X_ref, x, eps_p, use_fs, fs, use_stretch, stretch, newly):
    """newly[p] = 1 where the alive bond p = (N, J), J ≠ N, meets a criterion; returns how many.

    ``newly`` must be all zero on entry (the caller clears the entries it used); only the broken
    entries are written. Without STRETCH a row N is skipped when ½(ε̄p_N + max_J ε̄p_J) < FS: then no
    bond of N can meet the IDAM criterion (floating-point addition is monotone, so the skip is
    exact), and a step in which no particle is near FS touches no entry."""
    n = indptr.shape[0] - 1
    inv = 1.0 / stretch
    eps_max = -np.inf
    if use_fs and not use_stretch:
        for i in range(n):
            if eps_p[i] > eps_max:
                eps_max = eps_p[i]
    total = 0
    for i in prange(n):
        if use_fs and not use_stretch and 0.5 * (eps_p[i] + eps_max) < fs:
            continue
        cnt = 0
        for p in range(indptr[i], indptr[i + 1]):
            j = indices[p]
            if j == i or alive[p] == 0:
                continue
            brk = False
            if use_fs:
                if 0.5 * (eps_p[i] + eps_p[j]) >= fs:
                    brk = True
            if use_stretch and not brk:
                L0 = 0.0
                L1 = 0.0
                for k in range(3):
                    d0 = X_ref[i, k] - X_ref[j, k]
                    d1 = x[i, k] - x[j, k]
                    L0 += d0 * d0
                    L1 += d1 * d1
                lam = np.sqrt(L1 / L0)
                if lam >= stretch or lam <= inv:
                    brk = True
            if brk:
                newly[p] = 1
                cnt += 1
        total += cnt
    return total


@njit(parallel=True, cache=True)
def bond_counts_kernel(indptr, indices, alive, out):
    """Alive bonds per particle (self excluded)."""
    n = indptr.shape[0] - 1
    for i in prange(n):
        c = 0
        for p in range(indptr[i], indptr[i + 1]):
            if indices[p] != i and alive[p] != 0:
                c += 1
        out[i] = c


@njit(parallel=True, cache=True)
def damaged_rows_kernel(indptr, indices, alive, rows, out):
    """out[q] = 1 when particle rows[q] has a dead off-diagonal entry in the current pattern: a broken
    bond, or a free particle inside its support."""
    for q in prange(rows.shape[0]):
        i = rows[q]
        d = 0
        for p in range(indptr[i], indptr[i + 1]):
            if indices[p] != i and alive[p] == 0:
                d = 1
                break
        out[q] = d


def pair_keys(rows: np.ndarray, cols: np.ndarray, n: int) -> np.ndarray:
    """Order-free int64 key min·n + max of particle pairs."""
    lo = np.minimum(rows, cols).astype(np.int64)
    hi = np.maximum(rows, cols).astype(np.int64)
    return lo * n + hi
