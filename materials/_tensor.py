"""Small numba helpers on symmetric 3×3 tensors stored as Voigt rows [xx, yy, zz, xy, yz, zx].

All helpers work on scalars and tuples only (no heap allocation), so kernels can call them inside
``prange`` loops over millions of points.

* :func:`sym_eig3` — eigenvalues (descending) and eigenvectors by cyclic Jacobi rotations; robust
  for repeated eigenvalues (triaxial states σ₁ = σ₂), accurate to ~1e-15 relative.
* :func:`from_principal` — σ = Σ_k λ_k n_k ⊗ n_k.
* :func:`invariants` — I₁, J₂ = ½ s:s, J₃ = det s.
"""
from __future__ import annotations

import math

from numba import njit


@njit(cache=True, inline="always")
def _rot(app, aqq, apq, arp, arq):
    """One Jacobi rotation zeroing a_pq; returns new (a_pp, a_qq, a_rp, a_rq, c, s)."""
    theta = (aqq - app) / (2.0 * apq)
    if theta >= 0.0:
        t = 1.0 / (theta + math.sqrt(theta * theta + 1.0))
    else:
        t = -1.0 / (-theta + math.sqrt(theta * theta + 1.0))
    c = 1.0 / math.sqrt(t * t + 1.0)
    s = t * c
    return app - t * apq, aqq + t * apq, c * arp - s * arq, s * arp + c * arq, c, s


@njit(cache=True)
def sym_eig3(xx, yy, zz, xy, yz, zx):
    """Eigen-decomposition of the symmetric tensor [[xx, xy, zx], [xy, yy, yz], [zx, yz, zz]].

    Returns ``(l1, l2, l3, v11, v21, v31, v12, v22, v32, v13, v23, v33)`` with l1 ≥ l2 ≥ l3 and
    eigenvector k = (v1k, v2k, v3k) (unit, columns of V: A = V diag(l) Vᵀ).
    """
    a00 = xx
    a11 = yy
    a22 = zz
    a01 = xy
    a12 = yz
    a02 = zx
    v00 = 1.0
    v01 = 0.0
    v02 = 0.0
    v10 = 0.0
    v11 = 1.0
    v12 = 0.0
    v20 = 0.0
    v21 = 0.0
    v22 = 1.0
    scale = abs(a00) + abs(a11) + abs(a22) + abs(a01) + abs(a12) + abs(a02)
    if scale > 0.0:
        for _sweep in range(30):
            off = abs(a01) + abs(a02) + abs(a12)
            if off <= 1e-17 * scale:
                break
            # pair (0, 1), r = 2
            if a01 != 0.0:
                a00, a11, a02, a12, c, s = _rot(a00, a11, a01, a02, a12)
                a01 = 0.0
                v00, v01 = c * v00 - s * v01, s * v00 + c * v01
                v10, v11 = c * v10 - s * v11, s * v10 + c * v11
                v20, v21 = c * v20 - s * v21, s * v20 + c * v21
            # pair (0, 2), r = 1
            if a02 != 0.0:
                a00, a22, a01, a12, c, s = _rot(a00, a22, a02, a01, a12)
                a02 = 0.0
                v00, v02 = c * v00 - s * v02, s * v00 + c * v02
                v10, v12 = c * v10 - s * v12, s * v10 + c * v12
                v20, v22 = c * v20 - s * v22, s * v20 + c * v22
            # pair (1, 2), r = 0
            if a12 != 0.0:
                a11, a22, a01, a02, c, s = _rot(a11, a22, a12, a01, a02)
                a12 = 0.0
                v01, v02 = c * v01 - s * v02, s * v01 + c * v02
                v11, v12 = c * v11 - s * v12, s * v11 + c * v12
                v21, v22 = c * v21 - s * v22, s * v21 + c * v22
    # sort descending (3-element network)
    l0, l1, l2 = a00, a11, a22
    c0 = (v00, v10, v20)
    c1 = (v01, v11, v21)
    c2 = (v02, v12, v22)
    if l0 < l1:
        l0, l1 = l1, l0
        c0, c1 = c1, c0
    if l1 < l2:
        l1, l2 = l2, l1
        c1, c2 = c2, c1
    if l0 < l1:
        l0, l1 = l1, l0
        c0, c1 = c1, c0
    return (l0, l1, l2, c0[0], c0[1], c0[2], c1[0], c1[1], c1[2], c2[0], c2[1], c2[2])


@njit(cache=True)
def sym_eigvals3(xx, yy, zz, xy, yz, zx):
    """Eigenvalues only, descending (same Jacobi sweep)."""
    e = sym_eig3(xx, yy, zz, xy, yz, zx)
    return e[0], e[1], e[2]


@njit(cache=True, inline="always")
def from_principal(l1, l2, l3, e):
    """Voigt tensor Σ_k l_k n_k⊗n_k with the eigenvectors of ``e`` (output of :func:`sym_eig3`)."""
    a1, b1, c1 = e[3], e[4], e[5]
    a2, b2, c2 = e[6], e[7], e[8]
    a3, b3, c3 = e[9], e[10], e[11]
    xx = l1 * a1 * a1 + l2 * a2 * a2 + l3 * a3 * a3
    yy = l1 * b1 * b1 + l2 * b2 * b2 + l3 * b3 * b3
    zz = l1 * c1 * c1 + l2 * c2 * c2 + l3 * c3 * c3
    xy = l1 * a1 * b1 + l2 * a2 * b2 + l3 * a3 * b3
    yz = l1 * b1 * c1 + l2 * b2 * c2 + l3 * b3 * c3
    zx = l1 * c1 * a1 + l2 * c2 * a2 + l3 * c3 * a3
    return xx, yy, zz, xy, yz, zx


@njit(cache=True, inline="always")
def invariants(xx, yy, zz, xy, yz, zx):
    """(I₁, J₂, J₃, sxx, syy, szz) of a Voigt tensor; s = σ − I₁/3·1, J₂ = ½ s:s, J₃ = det s."""
    i1 = xx + yy + zz
    m = i1 / 3.0
    sx = xx - m
    sy = yy - m
    sz = zz - m
    j2 = 0.5 * (sx * sx + sy * sy + sz * sz) + xy * xy + yz * yz + zx * zx
    j3 = sx * (sy * sz - yz * yz) - xy * (xy * sz - yz * zx) + zx * (xy * yz - sy * zx)
    return i1, j2, j3, sx, sy, sz
