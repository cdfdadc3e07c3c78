"""Neighbour search and reproducing-kernel (RK) shape functions (SPG.md §1–§2), numba kernels.

Neighbour pattern
-----------------
Linked-cell search, O(N): particles are binned into cubic cells of edge max(a); each particle
visits the 27 cells around its own. The pattern is SYMMETRIC: (N, J) is an entry when X_N lies in
J's support *or* X_J in N's support (cubic box: |ΔX_k| < a_k for all k; sphere: |ΔX| < a).
The symmetric pattern is the bond set of SPG.md §5 and lets the force gather Gᵀ(σV) run row by row
through ``tpos`` (the position of the transposed entry), so every parallel iteration writes only its
own output. Entries whose kernel value is zero (one-sided pairs) are kept as explicit zeros.
Storage: ``indptr`` int64 (n+1), ``indices`` int32, ``tpos`` int32, values S, Gx, Gy, Gz float64.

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
refused at construction (particle id named) or, after bond failure, make the particle free.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

COND_MAX = 1.0e8
"""Largest accepted 1-norm condition number of the scaled moment matrix. A regular grid gives
κ₁ ≈ 10–100 at dilations 1.2–2.0 (verification A1); too few or coplanar neighbours give ≫ 1e8."""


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
# neighbour search (linked cells)
# --------------------------------------------------------------------------------------------
@njit(cache=True)
def _bin_particles(X, lo, cs, dims):
    n = X.shape[0]
    ncell = dims[0] * dims[1] * dims[2]
    cell_of = np.empty(n, dtype=np.int64)
    start = np.zeros(ncell + 1, dtype=np.int64)
    for i in range(n):
        cx = min(max(int((X[i, 0] - lo[0]) / cs), 0), dims[0] - 1)
        cy = min(max(int((X[i, 1] - lo[1]) / cs), 0), dims[1] - 1)
        cz = min(max(int((X[i, 2] - lo[2]) / cs), 0), dims[2] - 1)
        c = cx + dims[0] * (cy + dims[1] * cz)
        cell_of[i] = c
        start[c + 1] += 1
    for c in range(ncell):
        start[c + 1] += start[c]
    fillp = start[:-1].copy()
    items = np.empty(n, dtype=np.int64)
    for i in range(n):
        c = cell_of[i]
        items[fillp[c]] = i
        fillp[c] += 1
    return cell_of, start, items


@njit(cache=True, inline="always")
def _is_pair(X, a, sphere, i, j):
    if sphere:
        d2 = 0.0
        for k in range(3):
            d = X[i, k] - X[j, k]
            d2 += d * d
        r = max(a[i, 0], a[j, 0])
        return d2 < r * r
    ini = True
    inj = True
    for k in range(3):
        d = abs(X[i, k] - X[j, k])
        if d >= a[i, k]:
            ini = False
        if d >= a[j, k]:
            inj = False
    return ini or inj


@njit(parallel=True, cache=True)
def _search(X, a, sphere, lo, cs, dims, cell_of, start, items, indptr, indices, fill):
    n = X.shape[0]
    for i in prange(n):
        c = cell_of[i]
        cx = c % dims[0]
        cy = (c // dims[0]) % dims[1]
        cz = c // (dims[0] * dims[1])
        cnt = 0
        base = indptr[i] if fill else 0
        for dz in range(-1, 2):
            z = cz + dz
            if z < 0 or z >= dims[2]:
                continue
            for dy in range(-1, 2):
                y = cy + dy
                if y < 0 or y >= dims[1]:
                    continue
                for dx in range(-1, 2):
                    x = cx + dx
                    if x < 0 or x >= dims[0]:
                        continue
                    cc = x + dims[0] * (y + dims[1] * z)
                    for p in range(start[cc], start[cc + 1]):
                        j = items[p]
                        if j == i or _is_pair(X, a, sphere, i, j):
                            if fill:
                                indices[base + cnt] = j
                            cnt += 1
        if fill:
            # insertion sort of the row (rows are short, ~27 entries)
            for u in range(base + 1, base + cnt):
                v = indices[u]
                w = u - 1
                while w >= base and indices[w] > v:
                    indices[w + 1] = indices[w]
                    w -= 1
                indices[w + 1] = v
        else:
            indptr[i + 1] = cnt


@njit(parallel=True, cache=True)
def _transpose_positions(indptr, indices, tpos):
    n = indptr.shape[0] - 1
    for i in prange(n):
        for p in range(indptr[i], indptr[i + 1]):
            j = indices[p]
            lo = indptr[j]
            hi = indptr[j + 1] - 1
            while lo < hi:
                mid = (lo + hi) // 2
                if indices[mid] < i:
                    lo = mid + 1
                else:
                    hi = mid
            tpos[p] = lo  # pattern is symmetric: indices[lo] == i


def neighbour_search(X: np.ndarray, a: np.ndarray, sphere: bool):
    """Symmetric CSR neighbour pattern (indptr int64, indices int32, tpos int32), self included.

    X (n,3) positions, a (n,3) support sizes (for ``sphere`` all three columns hold a_J).
    """
    X = np.ascontiguousarray(X, dtype=np.float64)
    a = np.ascontiguousarray(a, dtype=np.float64)
    n = X.shape[0]
    lo = X.min(axis=0)
    ext = X.max(axis=0) - lo
    cs = float(a.max()) * (1.0 + 1e-12)
    dims = np.maximum((ext / cs).astype(np.int64) + 1, 1)
    while int(np.prod(dims)) > 8 * n + 1000:  # very sparse set: coarser cells keep memory O(N)
        cs *= 2.0
        dims = np.maximum((ext / cs).astype(np.int64) + 1, 1)
    cell_of, start, items = _bin_particles(X, lo, cs, dims)
    indptr = np.zeros(n + 1, dtype=np.int64)
    dummy = np.empty(0, dtype=np.int32)
    _search(X, a, sphere, lo, cs, dims, cell_of, start, items, indptr, dummy, False)
    np.cumsum(indptr, out=indptr)
    indices = np.empty(indptr[-1], dtype=np.int32)
    _search(X, a, sphere, lo, cs, dims, cell_of, start, items, indptr, indices, True)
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
    M = np.zeros((4, 4))
    dM = np.zeros((3, 4, 4))
    H = np.empty(4)
    dphi = np.empty(3)
    s0 = a[i, 0]
    s1 = a[i, 1]
    s2 = a[i, 2]
    for p in range(indptr[i], indptr[i + 1]):
        if alive[p] == 0:
            continue
        j = indices[p]
        w = _weight(X, a, sphere, i, j, dphi)
        if w == 0.0 and dphi[0] == 0.0 and dphi[1] == 0.0 and dphi[2] == 0.0:
            continue
        H[0] = 1.0
        H[1] = (X[i, 0] - X[j, 0]) / s0
        H[2] = (X[i, 1] - X[j, 1]) / s1
        H[3] = (X[i, 2] - X[j, 2]) / s2
        for r in range(4):
            for c in range(4):
                hh = H[r] * H[c]
                M[r, c] += w * hh
                for k in range(3):
                    dM[k, r, c] += dphi[k] * hh
        # φ (∂_k H Hᵀ + H ∂_k Hᵀ), ∂_k H = e_{k+1} / s_k
        for k in range(3):
            sk = s0 if k == 0 else (s1 if k == 1 else s2)
            for c in range(4):
                dM[k, k + 1, c] += w * H[c] / sk
                dM[k, c, k + 1] += w * H[c] / sk
    Mi = np.empty((4, 4))
    ok = _inv4(M, Mi)
    if not ok:
        cond[i] = np.inf
    else:
        cond[i] = _norm1(M) * _norm1(Mi)
    if not ok or not (cond[i] <= COND_MAX):
        for p in range(indptr[i], indptr[i + 1]):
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
    for p in range(indptr[i], indptr[i + 1]):
        if alive[p] == 0:
            S[p] = 0.0
            Gx[p] = 0.0
            Gy[p] = 0.0
            Gz[p] = 0.0
            continue
        j = indices[p]
        w = _weight(X, a, sphere, i, j, dphi)
        H[0] = 1.0
        H[1] = (X[i, 0] - X[j, 0]) / s0
        H[2] = (X[i, 1] - X[j, 1]) / s1
        H[3] = (X[i, 2] - X[j, 2]) / s2
        bH = b[0] * H[0] + b[1] * H[1] + b[2] * H[2] + b[3] * H[3]
        S[p] = bH * w
        d0 = db[0, 0] * H[0] + db[0, 1] * H[1] + db[0, 2] * H[2] + db[0, 3] * H[3]
        d1 = db[1, 0] * H[0] + db[1, 1] * H[1] + db[1, 2] * H[2] + db[1, 3] * H[3]
        d2 = db[2, 0] * H[0] + db[2, 1] * H[1] + db[2, 2] * H[2] + db[2, 3] * H[3]
        Gx[p] = d0 * w + b[1] / s0 * w + bH * dphi[0]
        Gy[p] = d1 * w + b[2] / s1 * w + bH * dphi[1]
        Gz[p] = d2 * w + b[3] / s2 * w + bH * dphi[2]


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
