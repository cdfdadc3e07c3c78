"""Neighbour search and reproducing-kernel (RK) shape functions (SPG.md §1–§2), numba kernels.

Neighbour pattern
-----------------
Multi-level linked cells, O(N): grid levels of cell edge r_max/2^(ℓ+1) (r the reach max_k a_k);
each particle gathers the particles in its support from the cells that overlap its support box on
the finest level whose edge is ≥ half its reach (3–5 cells per axis), reading the positions in cell
order, and the symmetric pattern is the union of those one-sided rows with their transpose. (One
grid of edge max(a) made a graded set — 1–3 mm particles at the roots, 8–30 mm in the soil — scan
cells of the largest support for every small particle: 6.1 s per search on the site II default,
108 419 particles, 19.0 M entries; 1.5–1.9 s multi-level with the 27 cells of edge ≥ the reach
around each particle; 0.74–0.81 s with the overlapping cells of edge ≥ half the reach; 0.61–0.63 s
with a branch-free inside test and the rows sorted by a second transpose instead of a sort per
row — the same pattern each time.)
The pattern is SYMMETRIC: (N, J) is an entry when X_N lies in J's support *or* X_J in N's support
(cubic box: |ΔX_k| < a_k for all k; sphere: |ΔX| < a). The symmetric pattern is the bond set of
SPG.md §5 (its ``alive`` mask, per entry, is kept by :class:`spgfem.spg.operators.SPGOperators`);
``tpos`` is the position of the transposed entry. The pattern's entries whose kernel value is zero
(one-sided pairs: X_J in N's support but X_N outside J's, 39 % of the 19.0 M entries of the site II
default, where the graded supports differ most) hold no values: S and G live only in the compact
records below.
Storage: ``indptr`` int64 (n+1), ``indices`` int32, ``tpos`` int32.

Compact operators: the values, on the entries that can be nonzero, in two CSR structures that the
search builds anyway (``neighbour_search(..., one_sided=True)``):
  columns  (fptr, find): the one-sided rows {N : X_N in J's support} = {N : S_NJ ≠ 0} — the force
           gather Gᵀ(σV) over column J, so that every parallel iteration writes only its own output;
  rows     (sptr, sind): their transpose, {J : X_N in J's support} — the strain gather over row N;
both sorted, so each is a subsequence of the symmetric row. Their values are (S, Gx, Gy, Gz) records
SGr (rows) and SGc (columns), written by the row build (:func:`_build_row`, walking the compact row):
each into its row record and into the column record ``cinv[r]`` (the transposed position, recorded
by the search's second transpose). ``spos[r]`` is the record's position in the symmetric pattern
(recorded by the union), where the build reads whether the bond is alive; an entry dead at the
build is a zero record. A left-out zero added exact zeros (x·0 + a = a, a fused multiply-add
included), so every sweep over the records gives the same bits as over the full pattern
(:meth:`spgfem.spg.operators.SPGOperators.full_values` spreads them onto it, for verification).

Kernel (cubic B-spline, z ≥ 0)
------------------------------
φ(z) = 2/3 − 4z² + 4z³ (z ≤ ½);  4/3 − 4z + 4z² − 4z³/3 (½ < z ≤ 1);  0 beyond
(evaluated as (4/3) max(1 − z, 0)³ − (16/3) max(½ − z, 0)³: :func:`cubic`).
``cubic_box`` (ISPLINE 0): φ_J(X) = Π_k φ(|X_k − X_{J,k}| / a_{J,k});
``cubic_sphere`` (ISPLINE 2): φ_J(X) = φ(|X − X_J| / a_J), a_J = dilation · max_k h_{J,k}.

RK shape functions, linear basis
--------------------------------
H(Δ) = [1, Δ_x/s_x, Δ_y/s_y, Δ_z/s_z] (s = a_N, a scaling that leaves Ψ unchanged and makes M
dimensionless), M(X) = Σ_J φ_J H Hᵀ,  b = M⁻¹ H(0),  Ψ_J(X) = bᵀ H(X − X_J) φ_J(X),
∂_k b = −M⁻¹ (∂_k M) b,  ∂_k Ψ_J = (∂_k b)ᵀ H φ_J + bᵀ (∂_k H) φ_J + bᵀ H ∂_k φ_J   (exact).
Evaluated at the particles: S_NJ = Ψ_J(X_N), G^k_NJ = ∂_k Ψ_J(X_N).
Conditioning: κ₁(M) = ‖M‖₁ ‖M⁻¹‖₁ of the scaled 4×4 matrix; rows with κ₁ > ``COND_MAX`` are
refused at construction (particle id named) or, after bond failure, make the particle free; a
particle that has lost a bond is freed already above ``COND_FREE``.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from spgfem.errors import ModelError

COND_MAX = 1.0e8
"""Largest accepted 1-norm condition number of the scaled moment matrix. A regular grid gives
κ₁ ≈ 10–100 at dilations 1.2–2.0 (verification A1); too few or coplanar neighbours give ≫ 1e8."""

COND_FREE = 1.0e4
"""Bond failure: a damaged particle becomes free when its moment matrix has κ₁ above this (the rows
stay valid up to ``COND_MAX``, but their gradients are amplified ~κ₁). "Damaged" is read from the
current neighbour pattern: the particle's row has a dead entry — a broken bond, or a free particle
inside its support (:func:`bonds.damaged_rows_kernel`). A particle whose broken partners have left
its support after a reference update counts as intact again (known limitation). Our choice,
from a measurement (site II, default mesh, 2026-12-18, the cut at 104 mm): unbroken particles have a
median κ₁ of 10 (99 % below 51); particle 87489 kept 5 of its bonds with κ₁ = 6.7e6, its internal
force jumped to 30 N in one step (0.95 g: 0.18 → 2.7 m/s; in the original run 31 m/s, through the
blade) and only then became free. Fifteen freed particles moved at 4–31 m/s against the blade's 0.5."""


# --------------------------------------------------------------------------------------------
# kernel function
# --------------------------------------------------------------------------------------------
@njit(cache=True, inline="always")
def cubic(z):
    """φ(z) of the cubic B-spline, z ≥ 0 (SPG.md §2), as (4/3)t³ − (16/3)u³ with t = max(1 − z, 0),
    u = max(½ − z, 0): the two pieces of the spline in one branch-free expression (for z ≤ ½ it
    expands to 2/3 − 4z² + 4z³, for ½ < z ≤ 1 to (4/3)(1 − z)³, beyond to 0). Branch-free because
    the z of the neighbours of a row fall on both sides of ½ at random: the two-branch form cost
    ~2.6× as much in the shape-function build, almost all in mispredicted branches (measured on
    the 18.8 M entries of the site II default pattern, 2026-12-18)."""
    t = max(1.0 - z, 0.0)
    u = max(0.5 - z, 0.0)
    return (4.0 / 3.0) * t * t * t - (16.0 / 3.0) * u * u * u


@njit(cache=True, inline="always")
def dcubic(z):
    """dφ/dz = 16u² − 4t² (t, u of :func:`cubic`): −8z + 12z² (z ≤ ½), −4(1 − z)² (½ < z ≤ 1), 0 beyond."""
    t = max(1.0 - z, 0.0)
    u = max(0.5 - z, 0.0)
    return 16.0 * u * u - 4.0 * t * t


# --------------------------------------------------------------------------------------------
# neighbour search (multi-level cells)
# --------------------------------------------------------------------------------------------
MAX_LEVELS = 12
"""Most grid levels of :func:`neighbour_search` (cell edges r_max/2, r_max/4, …)."""


@njit(cache=True)
def _cell_keys(X, lo, cs, dims, keys):
    for i in range(X.shape[0]):
        cx = min(max(int((X[i, 0] - lo[0]) / cs), 0), dims[0] - 1)
        cy = min(max(int((X[i, 1] - lo[1]) / cs), 0), dims[1] - 1)
        cz = min(max(int((X[i, 2] - lo[2]) / cs), 0), dims[2] - 1)
        keys[i] = cx + dims[0] * (cy + dims[1] * cz)


@njit(cache=True, inline="always")
def _cell_index(x, lo, c, nc):
    return min(max(int((x - lo) / c), 0), nc - 1)


@njit(parallel=True, cache=True)
def _gather(X, a, sphere, lo, cs, dims, skeys, Xs, items, level_of, indptr, indices, fill, counts):
    """Row i of the one-sided pattern {j : X_j in the support of i} ∪ {i}, from the cells of i's own
    level that overlap the box [X_i − r_i, X_i + r_i] (r_i = a_i per axis, or a_i for a sphere,
    widened by a relative 1e-9 against rounding): they hold every particle of the support whatever
    the cell edge. ``Xs[lv]`` are the positions in the level's cell order, so a cell's candidates
    are read contiguously. counts[i] = the row's length; with ``fill`` the row, in cell order (not
    sorted), goes into indices[indptr[i]:indptr[i+1]] — up to that room: a longer row is cut there
    and its count says so (the one-pass fill of :func:`neighbour_search`)."""
    n = X.shape[0]
    for i in prange(n):
        lv = level_of[i]
        c = cs[lv]
        nx = dims[lv, 0]
        ny = dims[lv, 1]
        nz = dims[lv, 2]
        rx = a[i, 0]
        ry = a[i, 0] if sphere else a[i, 1]
        rz = a[i, 0] if sphere else a[i, 2]
        xi = X[i, 0]
        yi = X[i, 1]
        zi = X[i, 2]
        wx = max(rx, 0.0) * (1.0 + 1e-9) + 1e-12 * abs(xi)   # a negative support still finds i itself
        wy = max(ry, 0.0) * (1.0 + 1e-9) + 1e-12 * abs(yi)
        wz = max(rz, 0.0) * (1.0 + 1e-9) + 1e-12 * abs(zi)
        x0 = _cell_index(xi - wx, lo[0], c, nx)
        x1 = _cell_index(xi + wx, lo[0], c, nx) + 1
        y0 = _cell_index(yi - wy, lo[1], c, ny)
        y1 = _cell_index(yi + wy, lo[1], c, ny) + 1
        z0 = _cell_index(zi - wz, lo[2], c, nz)
        z1 = _cell_index(zi + wz, lo[2], c, nz) + 1
        sk = skeys[lv]
        it = items[lv]
        xs = Xs[lv]
        r2 = rx * rx
        cnt = 0
        base = indptr[i] if fill else 0
        m_i = indptr[i + 1] - base if fill else 0
        for z in range(z0, z1):
            for y in range(y0, y1):
                k0 = nx * (y + ny * z)
                # the cells x0..x1-1 of this (y, z) line are contiguous keys: one range
                p0 = np.searchsorted(sk, k0 + x0)
                p1 = np.searchsorted(sk, k0 + x1)
                for p in range(p0, p1):
                    dx = xi - xs[p, 0]
                    dy = yi - xs[p, 1]
                    dz = zi - xs[p, 2]
                    # non-short-circuit & (no branch per axis: the tests fail at random near the
                    # box faces, and the mispredicted branches cost 40 % of the count pass)
                    if sphere:
                        inside = dx * dx + dy * dy + dz * dz < r2
                    else:
                        inside = (abs(dx) < rx) & (abs(dy) < ry) & (abs(dz) < rz)
                    j = it[p]
                    hit = inside | (j == i)
                    # fill: write every candidate to the next free slot and advance on a hit (slot
                    # k is left holding its hit, the count pass found exactly m_i of them)
                    if fill and cnt < m_i:
                        indices[base + cnt] = j
                    cnt += hit
        counts[i] = cnt


TRANSPOSE_BLOCKS = 8
"""Row blocks of the parallel transpose (:func:`_transpose_pattern`); the result does not depend on
it (nor on the thread count)."""


def _row_blocks(indptr, nblocks):
    """Bounds of ``nblocks`` contiguous row blocks with about equal entries (int64, nblocks + 1)."""
    n = indptr.shape[0] - 1
    targets = np.linspace(0, indptr[-1], nblocks + 1)
    bounds = np.minimum(np.searchsorted(indptr, targets), n).astype(np.int64)
    bounds[0], bounds[-1] = 0, n
    return bounds


@njit(parallel=True, cache=True)
def _block_column_counts(indptr, indices, bounds, cnt):
    for b in prange(bounds.shape[0] - 1):
        for i in range(bounds[b], bounds[b + 1]):
            for p in range(indptr[i], indptr[i + 1]):
                cnt[b, indices[p]] += 1


@njit(parallel=True, cache=True)
def _block_offsets(tptr, cnt):
    """In place, cnt[b, j] ← tptr[j] + Σ_{b' < b} cnt[b', j]: where block b's first entry of
    column j goes."""
    nb = cnt.shape[0]
    for j in prange(cnt.shape[1]):
        r = tptr[j]
        for b in range(nb):
            c = cnt[b, j]
            cnt[b, j] = r
            r += c


@njit(parallel=True, cache=True)
def _block_scatter(indptr, indices, bounds, off, tind, pos):
    write_ind = tind.shape[0] > 0
    record = pos.shape[0] > 0
    for b in prange(bounds.shape[0] - 1):
        for i in range(bounds[b], bounds[b + 1]):
            for p in range(indptr[i], indptr[i + 1]):
                j = indices[p]
                q = off[b, j]
                off[b, j] = q + 1
                if write_ind:
                    tind[q] = i
                if record:
                    pos[p] = q


def _transpose_pattern(indptr, indices, tptr, tind, pos):
    """CSR transpose into ``tptr`` (zeros on entry) and ``tind``; rows come out sorted, since each
    column's entries are placed in the order of their rows. With ``pos.shape[0] > 0`` also
    pos[p] = the position of entry p in the transpose. Parallel over :data:`TRANSPOSE_BLOCKS` row
    blocks: each block places its entries of column j from its own offset (the entries of the
    earlier blocks before them), so the result is that of one serial pass over the rows (0.058 →
    0.038 s per transpose of the 11.5 M one-sided entries of the site II default, 2 threads)."""
    n = indptr.shape[0] - 1
    bounds = _row_blocks(indptr, TRANSPOSE_BLOCKS)
    cnt = np.zeros((bounds.shape[0] - 1, n), dtype=np.int64)
    _block_column_counts(indptr, indices, bounds, cnt)
    np.cumsum(cnt.sum(axis=0), out=tptr[1:])
    _block_offsets(tptr, cnt)
    _block_scatter(indptr, indices, bounds, cnt, tind, pos)


@njit(parallel=True, cache=True)
def _union_rows(aptr, aind, bptr, bind, uptr, uind, fill, bpos):
    """Row-wise union of two sorted CSR patterns (count into uptr[i+1], or fill uind). With
    ``fill`` and ``bpos.shape[0] > 0`` also bpos[q] = the position in the union of entry q of b."""
    n = aptr.shape[0] - 1
    record = bpos.shape[0] > 0
    for i in prange(n):
        p = aptr[i]
        pe = aptr[i + 1]
        q = bptr[i]
        qe = bptr[i + 1]
        cnt = 0
        base = uptr[i] if fill else 0
        while p < pe or q < qe:
            from_b = False
            if q >= qe or (p < pe and aind[p] < bind[q]):
                v = aind[p]
                p += 1
            elif p >= pe or bind[q] < aind[p]:
                v = bind[q]
                from_b = True
                q += 1
            else:
                v = aind[p]
                from_b = True
                p += 1
                q += 1
            if fill:
                uind[base + cnt] = v
                if record and from_b:
                    bpos[q - 1] = base + cnt
            cnt += 1
        if not fill:
            uptr[i + 1] = cnt


@njit(cache=True)
def _transpose_positions(indptr, indices, tpos):
    """tpos[p] of the entry (i, j) = position of (j, i). Rows i are visited in increasing order, so
    the entries of row j are met in their sorted order: one running pointer per row (serial: one
    pass, 0.036 s on the site II default pattern; the blocked parallel form of
    :func:`_transpose_pattern` needs a counting pass and took 0.047 s)."""
    n = indptr.shape[0] - 1
    nxt = indptr[:-1].copy()
    for i in range(n):
        for p in range(indptr[i], indptr[i + 1]):
            j = indices[p]
            tpos[p] = nxt[j]
            nxt[j] += 1


def _levels(X, reach):
    """Grid levels for the gather: cell edges c_ℓ = r_max/2^(ℓ+1); particle i goes to the finest level
    with c_ℓ ≥ r_i/2, so the cells overlapping its support box are at most 3–5 per axis and the
    volume they cover at most (3 r_i)³ against the box's (2 r_i)³ (unless r_max/r_i > 2^MAX_LEVELS, or
    the finer grids would need more cells than int64 keys hold: then it stays on the finest level
    there is, and scans more, smaller cells). Levels no particle is on are not binned.

    Returns lo, cs, dims, skeys, Xs, items, level_of: per level the sorted cell keys, the positions
    and the particle indices in that order."""
    if not (reach.size and np.all(np.isfinite(reach)) and reach.max() > 0):
        raise ModelError("neighbour search: the supports must be finite and not all zero "
                         f"(largest reach {float(reach.max()) if reach.size else float('nan'):g} m)")
    lo = X.min(axis=0)
    ext = X.max(axis=0) - lo
    half = 0.5 * reach
    r_max = float(half.max()) * (1.0 + 1e-12)
    pos = half[half > 0]
    r_min = float(pos.min())
    n_lv = int(min(MAX_LEVELS, max(1, np.floor(np.log2(r_max / r_min)) + 1)))
    cs = r_max / 2.0 ** np.arange(n_lv)
    n_cells = lambda c: np.prod(np.maximum(ext / c, 0.0) + 1.0)  # noqa: E731
    while n_lv > 1 and n_cells(cs[n_lv - 1]) > 4.0e18:   # keys would overflow int64: fewer levels
        n_lv -= 1
    cs = cs[:n_lv]
    while n_cells(cs[0]) > 4.0e18:                        # a single grid: coarser cells (any size works)
        cs = cs * 2.0
    level_of = np.zeros(X.shape[0], dtype=np.int64)
    for lv in range(1, n_lv):
        level_of[half <= cs[lv]] = lv
    used = np.bincount(level_of, minlength=n_lv) > 0
    n = X.shape[0]
    dims = np.ones((n_lv, 3), dtype=np.int64)
    skeys = np.zeros((n_lv, n), dtype=np.int64)
    items = np.zeros((n_lv, n), dtype=np.int64)
    Xs = np.zeros((n_lv, n, 3))
    keys = np.empty(n, dtype=np.int64)
    for lv in np.flatnonzero(used):
        d = np.maximum((ext / cs[lv]).astype(np.int64) + 1, 1)
        dims[lv] = d
        _cell_keys(X, lo, float(cs[lv]), d, keys)
        order = np.argsort(keys, kind="stable")
        items[lv] = order
        skeys[lv] = keys[order]
        Xs[lv] = X[order]
    return lo, cs, dims, skeys, Xs, items, level_of


ROW_SLACK = 0.25
"""Room per row of the one-pass gather, relative to the row's length at the previous search (plus
8 entries): particles move little between reference updates, so the rows rarely outgrow it; when
one does, the search falls back to counting first."""


@njit(parallel=True, cache=True)
def _compact_rows(bptr, buf, counts, gptr, gind):
    """gind[gptr[i]:gptr[i+1]] = buf[bptr[i]:bptr[i] + counts[i]] (the rows of the one-pass fill)."""
    for i in prange(counts.shape[0]):
        s = bptr[i]
        d = gptr[i]
        for k in range(counts[i]):
            gind[d + k] = buf[s + k]


def _fresh(name, shape, dtype):
    return np.empty(shape, dtype=dtype)


def neighbour_search(X: np.ndarray, a: np.ndarray, sphere: bool, row_hint: np.ndarray | None = None,
                     return_counts: bool = False, one_sided: bool = False, alloc=None):
    """Symmetric CSR neighbour pattern (indptr int64, indices int32, tpos int32), self included.

    X (n,3) positions, a (n,3) support sizes (for ``sphere`` all three columns hold a_J).
    Gather the one-sided rows {J : X_J in N's support} on multi-level cells (:func:`_levels`), then
    the symmetric pattern is their union with the transpose.

    ``row_hint`` (n,): the one-sided row lengths of a previous search of the same particles (the
    fourth value returned with ``return_counts``). With it the rows are gathered in one pass into
    room for :data:`ROW_SLACK` more, instead of a counting pass and a filling pass (0.10 s of the
    0.55 s search on the site II default); the pattern is the same either way.

    ``one_sided``: also return the compact structures of the module docstring as a dict (after
    the counts): ``fptr, find`` (the sorted one-sided rows), ``sptr, sind`` (their transpose),
    ``cinv`` (int32: the position in ``find`` of each row entry of ``sind``) and ``spos`` (int32:
    its position in the symmetric pattern, recorded by the union's filling pass).

    ``alloc(name, shape, dtype)`` provides the arrays with one value per entry (``buf``, ``find``,
    ``sind``, ``cinv``, ``indices``, ``spos``, ``tpos``): the buffers of the pattern being replaced
    (:class:`spgfem.spg.operators.SPGOperators`), whose pages are already mapped; default ``np.empty``.
    """
    if alloc is None:
        alloc = _fresh
    X = np.ascontiguousarray(X, dtype=np.float64)
    a = np.ascontiguousarray(a, dtype=np.float64)
    n = X.shape[0]
    reach = a[:, 0].copy() if sphere else a.max(axis=1)
    lo, cs, dims, skeys, Xs, items, level_of = _levels(X, reach)
    counts = np.empty(n, dtype=np.int64)
    gptr = np.zeros(n + 1, dtype=np.int64)
    gind = None
    if row_hint is not None and row_hint.shape == (n,):
        cap = row_hint + (row_hint * ROW_SLACK).astype(np.int64) + 8
        bptr = np.zeros(n + 1, dtype=np.int64)
        np.cumsum(cap, out=bptr[1:])
        buf = alloc("buf", (int(bptr[-1]),), np.int32)
        _gather(X, a, sphere, lo, cs, dims, skeys, Xs, items, level_of, bptr, buf, True, counts)
        if np.all(counts <= cap):
            np.cumsum(counts, out=gptr[1:])
            gind = alloc("find", (int(gptr[-1]),), np.int32)
            _compact_rows(bptr, buf, counts, gptr, gind)
        del buf, bptr
    if gind is None:
        dummy = np.empty(0, dtype=np.int32)
        _gather(X, a, sphere, lo, cs, dims, skeys, Xs, items, level_of, gptr, dummy, False, counts)
        np.cumsum(counts, out=gptr[1:])
        gind = alloc("find", (int(gptr[-1]),), np.int32)
        _gather(X, a, sphere, lo, cs, dims, skeys, Xs, items, level_of, gptr, gind, True, counts)
    del Xs, skeys, items
    tptr = np.zeros(n + 1, dtype=np.int64)
    tind = alloc("sind", (gind.size,), np.int32)
    nopos = np.empty(0, dtype=np.int32)
    _transpose_pattern(gptr, gind, tptr, tind, nopos)
    # the gathered rows are in cell order; the transpose of the transpose is the same pattern with
    # sorted rows, for the merge (0.04 s on the site II default pattern, against 0.18 s for a sort
    # of each row on 2 threads)
    gptr[:] = 0
    cinv = alloc("cinv", (tind.size,), np.int32) if one_sided else nopos
    _transpose_pattern(tptr, tind, gptr, gind, cinv)
    indptr = np.zeros(n + 1, dtype=np.int64)
    dummy = np.empty(0, dtype=np.int32)
    _union_rows(gptr, gind, tptr, tind, indptr, dummy, False, nopos)
    np.cumsum(indptr, out=indptr)
    indices = alloc("indices", (int(indptr[-1]),), np.int32)
    spos = alloc("spos", (tind.size,), np.int32) if one_sided else nopos
    _union_rows(gptr, gind, tptr, tind, indptr, indices, True, spos)
    if indptr[-1] >= 2 ** 31:
        raise ModelError(f"neighbour search: {int(indptr[-1])} neighbour entries exceed the int32 positions "
                         "of the pattern (2^31); coarsen the particles or lower the dilation")
    tpos = alloc("tpos", (int(indptr[-1]),), np.int32)
    _transpose_positions(indptr, indices, tpos)
    out = (indptr, indices, tpos) + ((counts,) if return_counts else ())
    if one_sided:
        out += ({"fptr": gptr, "find": gind, "sptr": tptr, "sind": tind, "cinv": cinv, "spos": spos},)
    return out


# --------------------------------------------------------------------------------------------
# RK shape functions
# --------------------------------------------------------------------------------------------
@njit(cache=True, inline="always")
def _weight(X, a, sphere, i, j):
    """φ_J(X_i) and ∂φ_J/∂X_i: (w, ∂_x w, ∂_y w, ∂_z w); branch-free in the box case (:func:`cubic`)."""
    d0 = X[i, 0] - X[j, 0]
    d1 = X[i, 1] - X[j, 1]
    d2 = X[i, 2] - X[j, 2]
    if sphere:
        r = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        aj = a[j, 0]
        z = r / aj
        w = cubic(z)
        if r > 0.0:
            g = dcubic(z) / (aj * r)   # 0 beyond the support
            return w, g * d0, g * d1, g * d2
        return w, 0.0, 0.0, 0.0
    a0 = a[j, 0]
    a1 = a[j, 1]
    a2 = a[j, 2]
    z0 = abs(d0) / a0
    z1 = abs(d1) / a1
    z2 = abs(d2) / a2
    f0 = cubic(z0)
    f1 = cubic(z1)
    f2 = cubic(z2)
    # ∂/∂X_i φ(|d|/a) = φ'(z) sign(d) / a  (φ'(0) = 0, so the sign at d = 0 does not matter)
    g0 = math.copysign(1.0, d0) * dcubic(z0) / a0
    g1 = math.copysign(1.0, d1) * dcubic(z1) / a1
    g2 = math.copysign(1.0, d2) * dcubic(z2) / a2
    return f0 * f1 * f2, g0 * f1 * f2, f0 * g1 * f2, f0 * f1 * g2


@njit(cache=True)
def _inv4(M, Mi):
    """Inverse of a 4×4 matrix by Gauss–Jordan with partial pivoting; returns False if singular."""
    A = np.empty((4, 8))
    for r in range(4):
        for c in range(4):
            A[r, c] = M[r, c]
            A[r, c + 4] = 1.0 if r == c else 0.0
    for c in range(4):
        piv = c
        best = abs(A[c, c])
        for r in range(c + 1, 4):
            if abs(A[r, c]) > best:
                best = abs(A[r, c])
                piv = r
        if best == 0.0 or not np.isfinite(best):
            return False
        if piv != c:
            for k in range(8):
                t = A[c, k]
                A[c, k] = A[piv, k]
                A[piv, k] = t
        inv = 1.0 / A[c, c]
        for k in range(8):
            A[c, k] *= inv
        for r in range(4):
            if r != c:
                fct = A[r, c]
                if fct != 0.0:
                    for k in range(8):
                        A[r, k] -= fct * A[c, k]
    for r in range(4):
        for c in range(4):
            Mi[r, c] = A[r, c + 4]
    return True


@njit(cache=True)
def _norm1(M):
    best = 0.0
    for c in range(4):
        s = 0.0
        for r in range(4):
            s += abs(M[r, c])
        if s > best:
            best = s
    return best


@njit(cache=True)
def _build_row(i, X, a, sphere, ptr, ind, alive, apos, cond, R, cinv, C):
    """Row i: M = Σ_J φ_J H Hᵀ and ∂_k M over the alive entries, b = M⁻¹ e₀ and
    ∂_k b = −M⁻¹ ∂_k M b, then S_iJ = bᵀH φ_J and G^k_iJ = ∂_k(bᵀH φ_J) (SPG.md §2), as records
    R[p] = (S, Gx, Gy, Gz) of the row's entries p = ptr[i] … ptr[i+1] − 1 (columns ind[p]). The row
    is either the compact row (module docstring; ``apos`` its entries' positions in the symmetric
    pattern, where ``alive`` is kept; ``cinv``: each record is also written to the column record
    C[cinv[p]] — each record belongs to one row: one writer) or, with ``apos`` and ``cinv`` empty,
    a row of the symmetric pattern itself (``alive`` per entry; the reference form, which also
    evaluates the one-sided zero entries).

    ∂_k M = Σ_J ∂_kφ_J H Hᵀ + Σ_J φ_J (∂_k H Hᵀ + H ∂_k Hᵀ), and with ∂_k H = e_{k+1}/s_k the second
    sum is (e_{k+1} m₀ᵀ + m₀ e_{k+1}ᵀ)/s_k, m₀ = M e₀ = Σ_J φ_J H (H₀ = 1): it is added once per row,
    not per entry. M and the three Σ ∂_kφ H Hᵀ are symmetric: their 10 upper-triangle entries are
    accumulated in scalars (registers) and mirrored. The compact row leaves out the entries with X_i
    outside J's support (φ_J(X_i) = 0 and ∇φ_J(X_i) = 0 exactly: they would add exact zeros), 39 %
    of the site II default pattern. Each entry's φ, ∇φ and H are kept from the first pass for the
    second (0.59 s against 0.75 s for evaluating them again, on the site II default pattern).
    Walking the compact row itself instead of merging it into the symmetric row, and writing no
    full S and G beside the records: 0.69 → 0.53 s (median of 7, same process, 2 threads, site II
    default, 2026-12-24)."""
    start = ptr[i]
    end = ptr[i + 1]
    s0 = a[i, 0]
    s1 = a[i, 1]
    s2 = a[i, 2]
    xi0 = X[i, 0]
    xi1 = X[i, 1]
    xi2 = X[i, 2]
    # upper triangles: M (m..), Σ ∂_xφ HHᵀ (x..), Σ ∂_yφ HHᵀ (y..), Σ ∂_zφ HHᵀ (z..)
    m00 = 0.0; m01 = 0.0; m02 = 0.0; m03 = 0.0; m11 = 0.0; m12 = 0.0; m13 = 0.0; m22 = 0.0; m23 = 0.0; m33 = 0.0
    x00 = 0.0; x01 = 0.0; x02 = 0.0; x03 = 0.0; x11 = 0.0; x12 = 0.0; x13 = 0.0; x22 = 0.0; x23 = 0.0; x33 = 0.0
    y00 = 0.0; y01 = 0.0; y02 = 0.0; y03 = 0.0; y11 = 0.0; y12 = 0.0; y13 = 0.0; y22 = 0.0; y23 = 0.0; y33 = 0.0
    z00 = 0.0; z01 = 0.0; z02 = 0.0; z03 = 0.0; z11 = 0.0; z12 = 0.0; z13 = 0.0; z22 = 0.0; z23 = 0.0; z33 = 0.0
    row = np.empty((end - start, 7))   # φ, ∂φ/∂x, ∂φ/∂y, ∂φ/∂z, H1, H2, H3 of each entry, for the second pass
    by_pos = apos.shape[0] > 0
    write_c = cinv.shape[0] > 0
    for p in range(start, end):
        if alive[apos[p] if by_pos else p] == 0:
            continue
        j = ind[p]
        w, gx, gy, gz = _weight(X, a, sphere, i, j)
        h1 = (xi0 - X[j, 0]) / s0
        h2 = (xi1 - X[j, 1]) / s1
        h3 = (xi2 - X[j, 2]) / s2
        q = p - start
        row[q, 0] = w; row[q, 1] = gx; row[q, 2] = gy; row[q, 3] = gz; row[q, 4] = h1; row[q, 5] = h2; row[q, 6] = h3
        q11 = h1 * h1; q12 = h1 * h2; q13 = h1 * h3; q22 = h2 * h2; q23 = h2 * h3; q33 = h3 * h3
        m00 += w; m01 += w * h1; m02 += w * h2; m03 += w * h3
        m11 += w * q11; m12 += w * q12; m13 += w * q13; m22 += w * q22; m23 += w * q23; m33 += w * q33
        x00 += gx; x01 += gx * h1; x02 += gx * h2; x03 += gx * h3
        x11 += gx * q11; x12 += gx * q12; x13 += gx * q13; x22 += gx * q22; x23 += gx * q23; x33 += gx * q33
        y00 += gy; y01 += gy * h1; y02 += gy * h2; y03 += gy * h3
        y11 += gy * q11; y12 += gy * q12; y13 += gy * q13; y22 += gy * q22; y23 += gy * q23; y33 += gy * q33
        z00 += gz; z01 += gz * h1; z02 += gz * h2; z03 += gz * h3
        z11 += gz * q11; z12 += gz * q12; z13 += gz * q13; z22 += gz * q22; z23 += gz * q23; z33 += gz * q33
    M = np.empty((4, 4))
    M[0, 0] = m00; M[0, 1] = m01; M[0, 2] = m02; M[0, 3] = m03
    M[1, 1] = m11; M[1, 2] = m12; M[1, 3] = m13; M[2, 2] = m22; M[2, 3] = m23; M[3, 3] = m33
    dM = np.empty((3, 4, 4))
    dM[0, 0, 0] = x00; dM[0, 0, 1] = x01; dM[0, 0, 2] = x02; dM[0, 0, 3] = x03
    dM[0, 1, 1] = x11; dM[0, 1, 2] = x12; dM[0, 1, 3] = x13; dM[0, 2, 2] = x22; dM[0, 2, 3] = x23; dM[0, 3, 3] = x33
    dM[1, 0, 0] = y00; dM[1, 0, 1] = y01; dM[1, 0, 2] = y02; dM[1, 0, 3] = y03
    dM[1, 1, 1] = y11; dM[1, 1, 2] = y12; dM[1, 1, 3] = y13; dM[1, 2, 2] = y22; dM[1, 2, 3] = y23; dM[1, 3, 3] = y33
    dM[2, 0, 0] = z00; dM[2, 0, 1] = z01; dM[2, 0, 2] = z02; dM[2, 0, 3] = z03
    dM[2, 1, 1] = z11; dM[2, 1, 2] = z12; dM[2, 1, 3] = z13; dM[2, 2, 2] = z22; dM[2, 2, 3] = z23; dM[2, 3, 3] = z33
    # + (e_{k+1} m₀ᵀ + m₀ e_{k+1}ᵀ)/s_k on the upper triangle (both terms at the diagonal (k+1, k+1))
    for k in range(3):
        sk = s0 if k == 0 else (s1 if k == 1 else s2)
        for c in range(k + 1, 4):
            dM[k, k + 1, c] += M[0, c] / sk
        for c in range(0, k + 2):
            dM[k, c, k + 1] += M[0, c] / sk
    for r in range(4):
        for c in range(r + 1, 4):
            M[c, r] = M[r, c]
            for k in range(3):
                dM[k, c, r] = dM[k, r, c]
    Mi = np.empty((4, 4))
    ok = _inv4(M, Mi)
    if not ok:
        cond[i] = np.inf
    else:
        cond[i] = _norm1(M) * _norm1(Mi)
    if not ok or not (cond[i] <= COND_MAX):
        for p in range(start, end):
            _put_record(p, R, 0.0, 0.0, 0.0, 0.0)
            if write_c:
                _put_record(cinv[p], C, 0.0, 0.0, 0.0, 0.0)
        return
    b0 = Mi[0, 0]
    b1 = Mi[1, 0]
    b2 = Mi[2, 0]
    b3 = Mi[3, 0]
    db = np.empty((3, 4))
    tv = np.empty(4)
    for k in range(3):
        for r in range(4):
            acc = 0.0
            for c in range(4):
                acc += dM[k, r, c] * Mi[c, 0]
            tv[r] = acc
        for r in range(4):
            acc = 0.0
            for c in range(4):
                acc += Mi[r, c] * tv[c]
            db[k, r] = -acc
    e00 = db[0, 0]; e01 = db[0, 1]; e02 = db[0, 2]; e03 = db[0, 3]
    e10 = db[1, 0]; e11 = db[1, 1]; e12 = db[1, 2]; e13 = db[1, 3]
    e20 = db[2, 0]; e21 = db[2, 1]; e22 = db[2, 2]; e23 = db[2, 3]
    c1 = b1 / s0
    c2 = b2 / s1
    c3 = b3 / s2
    for p in range(start, end):
        if alive[apos[p] if by_pos else p] == 0:
            sv = 0.0; g0 = 0.0; g1 = 0.0; g2 = 0.0
        else:
            q = p - start
            w = row[q, 0]; dx = row[q, 1]; dy = row[q, 2]; dz = row[q, 3]
            h1 = row[q, 4]; h2 = row[q, 5]; h3 = row[q, 6]
            bH = b0 + b1 * h1 + b2 * h2 + b3 * h3
            sv = bH * w
            g0 = (e00 + e01 * h1 + e02 * h2 + e03 * h3) * w + c1 * w + bH * dx
            g1 = (e10 + e11 * h1 + e12 * h2 + e13 * h3) * w + c2 * w + bH * dy
            g2 = (e20 + e21 * h1 + e22 * h2 + e23 * h3) * w + c3 * w + bH * dz
        _put_record(p, R, sv, g0, g1, g2)
        if write_c:
            _put_record(cinv[p], C, sv, g0, g1, g2)


@njit(cache=True, inline="always")
def _put_record(q, rec, sv, g0, g1, g2):
    rec[q, 0] = sv
    rec[q, 1] = g0
    rec[q, 2] = g1
    rec[q, 3] = g2


@njit(parallel=True, cache=True)
def build_rows(rows, X, a, sphere, ptr, ind, alive, apos, cond, R, cinv, C):
    """(Re)build the records of the listed rows (:func:`_build_row`); each iteration writes only its
    own row and its entries' column records, so ``rows`` must hold each row once."""
    for r in prange(rows.shape[0]):
        _build_row(rows[r], X, a, sphere, ptr, ind, alive, apos, cond, R, cinv, C)


def _all_rows(rows, n):
    return np.arange(n, dtype=np.int64) if rows is None else np.asarray(rows, dtype=np.int64)


def shape_functions(X, a, sphere, indptr, indices, alive=None, rows=None):
    """S, Gx, Gy, Gz on every entry of a CSR pattern (new arrays; rows not in ``rows`` are zero)
    and κ₁ per row: the reference form, which evaluates every entry, the one-sided zeros included
    (the time step's operators are :func:`compact_shape_functions`)."""
    nnz = indices.shape[0]
    n = indptr.shape[0] - 1
    if alive is None:
        alive = np.ones(nnz, dtype=np.uint8)
    R = np.zeros((nnz, 4))
    cond = np.zeros(n)
    none = np.empty(0, dtype=np.int32)
    build_rows(_all_rows(rows, n), np.ascontiguousarray(X, dtype=np.float64), np.ascontiguousarray(a, dtype=np.float64),
               bool(sphere), indptr, indices, alive, none, cond, R, none, np.empty((0, 4)))
    return R[:, 0].copy(), R[:, 1].copy(), R[:, 2].copy(), R[:, 3].copy(), cond


def compact_shape_functions(X, a, sphere, sptr, sind, spos, cinv, alive, SGr, SGc, cond, rows=None):
    """The compact row and column records (module docstring) of ``rows`` (default all; each row
    once), written in place into SGr, SGc and cond; ``alive`` is the symmetric pattern's mask,
    read at ``spos``."""
    n = sptr.shape[0] - 1
    build_rows(_all_rows(rows, n), np.ascontiguousarray(X, dtype=np.float64), np.ascontiguousarray(a, dtype=np.float64),
               bool(sphere), sptr, sind, alive, spos, cond, SGr, cinv, SGc)
