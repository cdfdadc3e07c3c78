"""Bond failure (SPG.md §5), numba kernels.

A bond is an off-diagonal entry (N, J) of the symmetric neighbour pattern of the reference
configuration (N in J's support or J in N's). Criteria, checked after every step:

* IDAM = 1: the bond breaks when ½ (ε̄p_N + ε̄p_J) ≥ FS  (mean of the pair; SPG.md marks mean vs
  max as open — we use the mean, documented here and tested);
* length-scaled IDAM 1 (ours, ``SPGOptions.fs_length`` = L > 0): the caller passes ε̄p_N·h_N/L
  (h_N = V⁰_N^{1/3}) in place of ε̄p_N, so the bond breaks when ½(ε̄p_N h_N + ε̄p_J h_J) ≥ FS·L: a
  plastic displacement across the pair, which a refined mesh reaches at a larger strain. Without
  it the criterion has no length and the soil-only blade force depends on the particle size
  through it (docs/shear.md, *Bond failure with a length scale*);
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
def mark_broken_kernel(indptr, indices, alive, X_ref, x, eps_p, use_fs, fs, use_stretch, stretch, newly,
                       eps_seen, row_marks):
    """newly[p] = 1 where the alive bond p = (N, J), J ≠ N, meets a criterion, and row_marks[N] = the
    number marked in row N; returns how many entries were marked.

    ``newly`` and ``row_marks`` must be all zero on entry (:func:`collect_marked_kernel` clears what
    it collects); only the rows with marks are written. Without STRETCH two exact row skips apply:

    * ½(ε̄p_N + max_J ε̄p_J) < FS: no bond of N can meet the IDAM criterion (floating-point addition
      is monotone), so a step in which no particle is near FS touches no entry;
    * ε̄p_N == eps_seen[N], the value row N was last scanned with (the row's entry in ``eps_seen`` is
      updated whenever it is scanned or skipped). Invariant: after each call, no alive bond meets the
      criterion with the current strains. A bond (N, J) can only start to meet it when ε̄p_N or ε̄p_J
      changed, and then row N or row J is scanned — the pattern is symmetric and a bond is alive in
      both directions, so the pair is found from either side and breaks in both. Hence only a row
      whose strain changed needs a scan; the caller sets ``eps_seen`` to NaN (scan every row) whenever
      the neighbour pattern changes. With this skip a pair may be marked from one side only, so the
      count is of marked entries, not of broken pairs.

    With STRETCH every row is scanned (λ changes with every displacement) and ``eps_seen`` is unused."""
    n = indptr.shape[0] - 1
    inv = 1.0 / stretch
    eps_max = -np.inf
    skip_rows = use_fs and not use_stretch
    if skip_rows:
        for i in range(n):
            if eps_p[i] > eps_max:
                eps_max = eps_p[i]
    total = 0
    for i in prange(n):
        if skip_rows:
            if eps_p[i] == eps_seen[i]:
                continue
            eps_seen[i] = eps_p[i]
            if 0.5 * (eps_p[i] + eps_max) < fs:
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
        if cnt:
            row_marks[i] = cnt
        total += cnt
    return total


@njit(cache=True)
def collect_marked_kernel(indptr, row_marks, newly, out):
    """The entries :func:`mark_broken_kernel` marked, ascending, into ``out`` (room for its return
    value); clears them in ``newly`` and ``row_marks``; returns how many (more than ``out`` holds:
    a broken contract, nothing written beyond it). Visits only the rows with marks:
    np.flatnonzero over the 18.8 M entries of the site II default cost 36 ms a step, the whole of
    the bond check's time."""
    k = 0
    m = out.shape[0]
    for i in range(indptr.shape[0] - 1):
        if row_marks[i] == 0:
            continue
        for p in range(indptr[i], indptr[i + 1]):
            if newly[p] != 0:
                if k < m:
                    out[k] = p
                k += 1
                newly[p] = 0
        row_marks[i] = 0
    return k


@njit(cache=True)
def collapsed_particles_kernel(V0, Jdet, V_init, free, volume_fail, out):
    """Writes into ``out`` the bonded particles N with V⁰_N det F_N ≤ volume_fail · V_init,N (the
    volume of the last force evaluation against the initial one); returns how many. Serial: the
    usual answer is none, and a pass over n doubles costs less than a parallel launch."""
    k = 0
    for i in range(V0.shape[0]):
        if free[i] == 0 and V0[i] * Jdet[i] <= volume_fail * V_init[i]:
            out[k] = i
            k += 1
    return k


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


@njit(parallel=True, cache=True)
def alive_mask_kernel(indptr, indices, free, bptr, bcol, alive):
    """alive[p] = 0 for the off-diagonal entries p = (N, J) of a new pattern that are broken bonds or
    touch a free particle, 1 otherwise.

    The broken bonds come as a per-particle CSR (``bptr``, ``bcol``: the broken partners of N, sorted,
    both directions listed — :func:`broken_partners`), so each row looks its columns up in its own
    short list (binary search) instead of searching all pair keys for every entry."""
    n = indptr.shape[0] - 1
    for i in prange(n):
        s = bptr[i]
        e = bptr[i + 1]
        fi = free[i] != 0
        for p in range(indptr[i], indptr[i + 1]):
            j = indices[p]
            if j == i:
                alive[p] = 1
                continue
            if fi or free[j] != 0:
                alive[p] = 0
                continue
            dead = False
            if e > s:
                lo = s
                hi = e
                while lo < hi:  # first position with bcol >= j
                    mid = (lo + hi) // 2
                    if bcol[mid] < j:
                        lo = mid + 1
                    else:
                        hi = mid
                dead = lo < e and bcol[lo] == j
            alive[p] = 0 if dead else 1


@njit(cache=True)
def _partners_fill(lo, hi, bptr, bcol):
    """Counting sort of the pairs (lo, hi) into the rows of both ends: first every row hi gets its
    lo, then every row lo gets its hi, each in the keys' order — for sorted keys lo·n + hi the
    columns of a row then come out ascending (its partners below it, ascending in lo, before those
    above it, ascending in hi)."""
    nxt = bptr[:-1].copy()
    for k in range(lo.shape[0]):
        r = hi[k]
        bcol[nxt[r]] = lo[k]
        nxt[r] += 1
    for k in range(lo.shape[0]):
        r = lo[k]
        bcol[nxt[r]] = hi[k]
        nxt[r] += 1


def broken_partners(keys: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-particle CSR (bptr int64 (n+1), bcol int64) of the broken partners of each particle, from
    the pair keys min·n + max (:func:`pair_keys`); each row's columns sorted ascending.

    The rows are filled by a linear counting sort of the keys in ascending order
    (:func:`_partners_fill`; for the 4.7 million broken bonds at the end of a site I run the whole
    call takes 0.17 s, against 0.7–0.9 s with a stable argsort of all 9.3 million entries); keys
    in another order (the set a part keeps is sorted already) are sorted first. A key given twice
    lists its partners twice."""
    keys = np.asarray(keys, dtype=np.int64).ravel()
    if keys.size > 1 and not bool(np.all(keys[1:] >= keys[:-1])):
        keys = np.sort(keys)
    lo, hi = np.divmod(keys, n)
    bptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(lo, minlength=n) + np.bincount(hi, minlength=n), out=bptr[1:])
    bcol = np.empty(2 * keys.size, dtype=np.int64)
    _partners_fill(lo, hi, bptr, bcol)
    return bptr, bcol


def pair_keys(rows: np.ndarray, cols: np.ndarray, n: int) -> np.ndarray:
    """Order-free int64 key min·n + max of particle pairs."""
    lo = np.minimum(rows, cols).astype(np.int64)
    hi = np.maximum(rows, cols).astype(np.int64)
    return lo * n + hi
