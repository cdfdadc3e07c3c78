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
around each particle; 0.74–0.81 s with the overlapping cells of edge ≥ half the reach — the same
pattern each time.)
The pattern is SYMMETRIC: (N, J) is an entry when X_N lies in J's support *or* X_J in N's support
(cubic box: |ΔX_k| < a_k for all k; sphere: |ΔX| < a). The symmetric pattern is the bond set of
SPG.md §5 and lets the force gather Gᵀ(σV) run row by row: ``tpos`` is the position of the
transposed entry, and the force reads the transposed values from the copy ``SGt`` built through it
(:class:`spgfem.spg.operators.SPGOperators`), so every parallel iteration writes only its own
output. Entries whose kernel value is zero (one-sided pairs) are kept as explicit zeros.
Storage: ``indptr`` int64 (n+1), ``indices`` int32, ``tpos`` int32, values S, Gx, Gy, Gz float64
(and SGt (nnz, 4) float64 in the operators).

Kernel (cubic B-spline, z ≥ 0)
------------------------------
φ(z) = 2/3 − 4z² + 4z³ (z ≤ ½);  4/3 − 4z + 4z² − 4z³/3 (½ < z ≤ 1);  0 beyond.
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
    """φ(z) of the cubic B-spline, z ≥ 0 (SPG.md §2)."""
    if z <= 0.5:
        return 2.0 / 3.0 - 4.0 * z * z + 4.0 * z * z * z
    if z < 1.0:
        return 4.0 / 3.0 - 4.0 * z + 4.0 * z * z - 4.0 * z * z * z / 3.0
    return 0.0


@njit(cache=True, inline="always")
def dcubic(z):
    """dφ/dz."""
    if z <= 0.5:
        return -8.0 * z + 12.0 * z * z
    if z < 1.0:
        return -4.0 + 8.0 * z - 4.0 * z * z
    return 0.0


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
def _gather(X, a, sphere, lo, cs, dims, skeys, Xs, items, level_of, indptr, indices, fill):
    """Row i of the one-sided pattern {j : X_j in the support of i} ∪ {i}, from the cells of i's own
    level that overlap the box [X_i − r_i, X_i + r_i] (r_i = a_i per axis, or a_i for a sphere,
    widened by a relative 1e-9 against rounding): they hold every particle of the support whatever
    the cell edge. ``Xs[lv]`` are the positions in the level's cell order, so a cell's candidates
    are read contiguously. ``fill`` False: counts into indptr[i+1]; True: the sorted row into
    indices[indptr[i]:indptr[i+1]]."""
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
                    if sphere:
                        inside = dx * dx + dy * dy + dz * dz < r2
                    else:
                        inside = abs(dx) < rx and abs(dy) < ry and abs(dz) < rz
                    j = it[p]
                    if inside or j == i:
                        if fill:
                            indices[base + cnt] = j
                        cnt += 1
        if fill:
            indices[base:base + cnt] = np.sort(indices[base:base + cnt])
        else:
            indptr[i + 1] = cnt


@njit(cache=True)
def _transpose_pattern(indptr, indices, tptr, tind):
    """CSR transpose (rows come out sorted: rows are visited in increasing order)."""
    n = indptr.shape[0] - 1
    for p in range(indices.shape[0]):
        tptr[indices[p] + 1] += 1
    for i in range(n):
        tptr[i + 1] += tptr[i]
    nxt = tptr[:-1].copy()
    for i in range(n):
        for p in range(indptr[i], indptr[i + 1]):
            j = indices[p]
            tind[nxt[j]] = i
            nxt[j] += 1


@njit(parallel=True, cache=True)
def _union_rows(aptr, aind, bptr, bind, uptr, uind, fill):
    """Row-wise union of two sorted CSR patterns (count into uptr[i+1], or fill uind)."""
    n = aptr.shape[0] - 1
    for i in prange(n):
        p = aptr[i]
        pe = aptr[i + 1]
        q = bptr[i]
        qe = bptr[i + 1]
        cnt = 0
        base = uptr[i] if fill else 0
        while p < pe or q < qe:
            if q >= qe or (p < pe and aind[p] < bind[q]):
                v = aind[p]
                p += 1
            elif p >= pe or bind[q] < aind[p]:
                v = bind[q]
                q += 1
            else:
                v = aind[p]
                p += 1
                q += 1
            if fill:
                uind[base + cnt] = v
            cnt += 1
        if not fill:
            uptr[i + 1] = cnt


@njit(cache=True)
def _transpose_positions(indptr, indices, tpos):
    """tpos[p] of the entry (i, j) = position of (j, i). Rows i are visited in increasing order, so
    the entries of row j are met in their sorted order: one running pointer per row."""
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


def neighbour_search(X: np.ndarray, a: np.ndarray, sphere: bool):
    """Symmetric CSR neighbour pattern (indptr int64, indices int32, tpos int32), self included.

    X (n,3) positions, a (n,3) support sizes (for ``sphere`` all three columns hold a_J).
    Gather the one-sided rows {J : X_J in N's support} on multi-level cells (:func:`_levels`), then
    the symmetric pattern is their union with the transpose.
    """
    X = np.ascontiguousarray(X, dtype=np.float64)
    a = np.ascontiguousarray(a, dtype=np.float64)
    n = X.shape[0]
    reach = a[:, 0].copy() if sphere else a.max(axis=1)
    lo, cs, dims, skeys, Xs, items, level_of = _levels(X, reach)
    gptr = np.zeros(n + 1, dtype=np.int64)
    dummy = np.empty(0, dtype=np.int32)
    _gather(X, a, sphere, lo, cs, dims, skeys, Xs, items, level_of, gptr, dummy, False)
    np.cumsum(gptr, out=gptr)
    gind = np.empty(gptr[-1], dtype=np.int32)
    _gather(X, a, sphere, lo, cs, dims, skeys, Xs, items, level_of, gptr, gind, True)
    del Xs, skeys, items
    tptr = np.zeros(n + 1, dtype=np.int64)
    tind = np.empty(gind.size, dtype=np.int32)
    _transpose_pattern(gptr, gind, tptr, tind)
    indptr = np.zeros(n + 1, dtype=np.int64)
    _union_rows(gptr, gind, tptr, tind, indptr, dummy, False)
    np.cumsum(indptr, out=indptr)
    indices = np.empty(indptr[-1], dtype=np.int32)
    _union_rows(gptr, gind, tptr, tind, indptr, indices, True)
    if indptr[-1] >= 2 ** 31:
        raise ModelError(f"neighbour search: {int(indptr[-1])} neighbour entries exceed the int32 positions "
                         "of the pattern (2^31); coarsen the particles or lower the dilation")
    tpos = np.empty(indptr[-1], dtype=np.int32)
    _transpose_positions(indptr, indices, tpos)
    return indptr, indices, tpos


# --------------------------------------------------------------------------------------------
# RK shape functions
# --------------------------------------------------------------------------------------------
@njit(cache=True, inline="always")
def _weight(X, a, sphere, i, j, dphi):
    """φ_J(X_i) and ∂φ_J/∂X_i (into dphi[0:3])."""
    if sphere:
        d0 = X[i, 0] - X[j, 0]
        d1 = X[i, 1] - X[j, 1]
        d2 = X[i, 2] - X[j, 2]
        r = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        aj = a[j, 0]
        z = r / aj
        w = cubic(z)
        if r > 0.0 and z < 1.0:
            g = dcubic(z) / (aj * r)
            dphi[0] = g * d0
            dphi[1] = g * d1
            dphi[2] = g * d2
        else:
            dphi[0] = 0.0
            dphi[1] = 0.0
            dphi[2] = 0.0
        return w
    f0 = 0.0
    f1 = 0.0
    f2 = 0.0
    g0 = 0.0
    g1 = 0.0
    g2 = 0.0
    for k in range(3):
        d = X[i, k] - X[j, k]
        ak = a[j, k]
        z = abs(d) / ak
        f = cubic(z)
        g = dcubic(z) / ak
        if d < 0.0:
            g = -g
        if k == 0:
            f0 = f
            g0 = g
        elif k == 1:
            f1 = f
            g1 = g
        else:
            f2 = f
            g2 = g
    dphi[0] = g0 * f1 * f2
    dphi[1] = f0 * g1 * f2
    dphi[2] = f0 * f1 * g2
    return f0 * f1 * f2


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
def _build_row(i, X, a, sphere, indptr, indices, alive, S, Gx, Gy, Gz, cond):
    """Row i: M = Σ_J φ_J H Hᵀ and its derivatives ∂_k M over the alive entries, b = M⁻¹ e₀ and
    ∂_k b = −M⁻¹ ∂_k M b, then S_iJ = bᵀH φ_J and G^k_iJ = ∂_k(bᵀH φ_J) (SPG.md §2).

    M and ∂_k M are symmetric: only the upper triangle is accumulated and then mirrored (the
    products H_r H_c are commutative, so this is the full sum to the bit). φ_J, ∇φ_J and H of each
    entry are kept from the first pass for the second."""
    start = indptr[i]
    m = indptr[i + 1] - start
    M = np.zeros((4, 4))
    dM = np.zeros((3, 4, 4))
    H = np.empty(4)
    dphi = np.empty(3)
    row = np.empty((m, 7))   # φ, ∂φ/∂x, ∂φ/∂y, ∂φ/∂z, H1, H2, H3 of each entry
    s0 = a[i, 0]
    s1 = a[i, 1]
    s2 = a[i, 2]
    for q in range(m):
        p = start + q
        if alive[p] == 0:
            continue
        j = indices[p]
        w = _weight(X, a, sphere, i, j, dphi)
        H[0] = 1.0
        H[1] = (X[i, 0] - X[j, 0]) / s0
        H[2] = (X[i, 1] - X[j, 1]) / s1
        H[3] = (X[i, 2] - X[j, 2]) / s2
        row[q, 0] = w
        row[q, 1] = dphi[0]
        row[q, 2] = dphi[1]
        row[q, 3] = dphi[2]
        row[q, 4] = H[1]
        row[q, 5] = H[2]
        row[q, 6] = H[3]
        if w == 0.0 and dphi[0] == 0.0 and dphi[1] == 0.0 and dphi[2] == 0.0:
            continue
        for r in range(4):
            for c in range(r, 4):
                hh = H[r] * H[c]
                M[r, c] += w * hh
                for k in range(3):
                    dM[k, r, c] += dphi[k] * hh
        # φ (∂_k H Hᵀ + H ∂_k Hᵀ), ∂_k H = e_{k+1} / s_k: row k+1 and column k+1 of the upper triangle
        for k in range(3):
            sk = s0 if k == 0 else (s1 if k == 1 else s2)
            for c in range(k + 1, 4):
                dM[k, k + 1, c] += w * H[c] / sk
            for c in range(0, k + 2):
                dM[k, c, k + 1] += w * H[c] / sk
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
        for p in range(start, start + m):
            S[p] = 0.0
            Gx[p] = 0.0
            Gy[p] = 0.0
            Gz[p] = 0.0
        return
    b = np.empty(4)
    for r in range(4):
        b[r] = Mi[r, 0]
    db = np.zeros((3, 4))
    t = np.empty(4)
    for k in range(3):
        for r in range(4):
            acc = 0.0
            for c in range(4):
                acc += dM[k, r, c] * b[c]
            t[r] = acc
        for r in range(4):
            acc = 0.0
            for c in range(4):
                acc += Mi[r, c] * t[c]
            db[k, r] = -acc
    for q in range(m):
        p = start + q
        if alive[p] == 0:
            S[p] = 0.0
            Gx[p] = 0.0
            Gy[p] = 0.0
            Gz[p] = 0.0
            continue
        w = row[q, 0]
        h1 = row[q, 4]
        h2 = row[q, 5]
        h3 = row[q, 6]
        bH = b[0] * 1.0 + b[1] * h1 + b[2] * h2 + b[3] * h3
        S[p] = bH * w
        d0 = db[0, 0] * 1.0 + db[0, 1] * h1 + db[0, 2] * h2 + db[0, 3] * h3
        d1 = db[1, 0] * 1.0 + db[1, 1] * h1 + db[1, 2] * h2 + db[1, 3] * h3
        d2 = db[2, 0] * 1.0 + db[2, 1] * h1 + db[2, 2] * h2 + db[2, 3] * h3
        Gx[p] = d0 * w + b[1] / s0 * w + bH * row[q, 1]
        Gy[p] = d1 * w + b[2] / s1 * w + bH * row[q, 2]
        Gz[p] = d2 * w + b[3] / s2 * w + bH * row[q, 3]


@njit(parallel=True, cache=True)
def build_rows(rows, X, a, sphere, indptr, indices, alive, S, Gx, Gy, Gz, cond):
    """(Re)build S and G for the listed rows (each iteration writes only its own row)."""
    for r in prange(rows.shape[0]):
        _build_row(rows[r], X, a, sphere, indptr, indices, alive, S, Gx, Gy, Gz, cond)


def shape_functions(X, a, sphere, indptr, indices, alive=None, rows=None, out=None):
    """S, Gx, Gy, Gz (values on the CSR pattern) and κ₁ per row. ``rows`` limits the rebuild;
    ``out`` = (S, Gx, Gy, Gz, cond) arrays updated in place."""
    nnz = indices.shape[0]
    n = indptr.shape[0] - 1
    if alive is None:
        alive = np.ones(nnz, dtype=np.uint8)
    if out is None:
        out = (np.zeros(nnz), np.zeros(nnz), np.zeros(nnz), np.zeros(nnz), np.zeros(n))
    if rows is None:
        rows = np.arange(n, dtype=np.int64)
    build_rows(np.asarray(rows, dtype=np.int64), np.ascontiguousarray(X, dtype=np.float64),
               np.ascontiguousarray(a, dtype=np.float64), bool(sphere), indptr, indices, alive, *out)
    return out
