"""Time-step kernels of the SPG operator (SPG.md §3–§4), numba, structure of arrays.

One SPG step is four kernel calls, none of which allocates:

1. :func:`strain_kernel` (gather over row N, parallel, writes row N only):
     d = u − u_ref (displacement since the reference),  Δ = u − u_prev (increment of this step)
     F_N = I + Σ_J d_J ⊗ ∇_XΨ_J(X_N)            deformation gradient (reference = X_ref)
     ΔH_N = Σ_J Δ_J ⊗ ∇_XΨ_J(X_N),  F_mid = F_N − ½ ΔH_N
     L·dt = ΔH_N F_mid⁻¹,  Δε = sym(L dt) (tensor shear), Ω = skew(L dt) → [Ω_xy, Ω_yz, Ω_zx]
     r_N = d_N − Σ_J S_NJ d_J,   w_N = W_N r_N,   W_N = V_N η C_N / h_N²   (stabilisation)
2. the material kernel (common signature, Jaumann rotation inside) updates σ;
3. :func:`pk1_kernel`: P_N = V⁰_N det(F_N) σ_N F_N⁻ᵀ (first Piola–Kirchhoff stress times volume);
4. :func:`force_kernel` (gather over column J through ``tpos``, parallel, writes node J only):
     g_J,i  = Σ_N P_N,ik ∂_kΨ_J(X_N)                        = (Gᵀ σ V)_J for small strain
     g_J   += (Σ_N P_N S_NJ) ξ_J                             (VCI correction, ξ = 0 for DNI)
     fs_J   = w_J − Σ_N S_NJ w_N                             = ((I − S)ᵀ W (I − S) d)_J
     f[node_ids[J]] −= g_J + fs_J
With u = u_prev = u_ref = 0 … and small increments this is the linear operator
K d = Gᵀ(V D G d) + (I − S)ᵀ W (I − S) d assembled in :mod:`spgfem.spg.operators`.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange


@njit(parallel=True, cache=True)
def gather_kernel(node_ids, u_global, u_loc):
    """u_loc[i] = u_global[node_ids[i]]."""
    for i in prange(node_ids.shape[0]):
        g = node_ids[i]
        u_loc[i, 0] = u_global[g, 0]
        u_loc[i, 1] = u_global[g, 1]
        u_loc[i, 2] = u_global[g, 2]


@njit(parallel=True, cache=True)
def strain_kernel(indptr, indices, S, Gx, Gy, Gz, u, u_prev, u_ref, Wd, F, deps, dspin, w):
    n = indptr.shape[0] - 1
    for i in prange(n):
        a00 = 0.0; a01 = 0.0; a02 = 0.0; a10 = 0.0; a11 = 0.0; a12 = 0.0; a20 = 0.0; a21 = 0.0; a22 = 0.0
        b00 = 0.0; b01 = 0.0; b02 = 0.0; b10 = 0.0; b11 = 0.0; b12 = 0.0; b20 = 0.0; b21 = 0.0; b22 = 0.0
        s0 = 0.0; s1 = 0.0; s2 = 0.0
        for p in range(indptr[i], indptr[i + 1]):
            j = indices[p]
            d0 = u[j, 0] - u_ref[j, 0]
            d1 = u[j, 1] - u_ref[j, 1]
            d2 = u[j, 2] - u_ref[j, 2]
            e0 = u[j, 0] - u_prev[j, 0]
            e1 = u[j, 1] - u_prev[j, 1]
            e2 = u[j, 2] - u_prev[j, 2]
            gx = Gx[p]; gy = Gy[p]; gz = Gz[p]; sv = S[p]
            a00 += d0 * gx; a01 += d0 * gy; a02 += d0 * gz
            a10 += d1 * gx; a11 += d1 * gy; a12 += d1 * gz
            a20 += d2 * gx; a21 += d2 * gy; a22 += d2 * gz
            b00 += e0 * gx; b01 += e0 * gy; b02 += e0 * gz
            b10 += e1 * gx; b11 += e1 * gy; b12 += e1 * gz
            b20 += e2 * gx; b21 += e2 * gy; b22 += e2 * gz
            s0 += sv * d0; s1 += sv * d1; s2 += sv * d2
        # F = I + grad d
        F00 = 1.0 + a00; F01 = a01; F02 = a02
        F10 = a10; F11 = 1.0 + a11; F12 = a12
        F20 = a20; F21 = a21; F22 = 1.0 + a22
        F[i, 0] = F00; F[i, 1] = F01; F[i, 2] = F02
        F[i, 3] = F10; F[i, 4] = F11; F[i, 5] = F12
        F[i, 6] = F20; F[i, 7] = F21; F[i, 8] = F22
        # midpoint deformation gradient and its inverse
        m00 = F00 - 0.5 * b00; m01 = F01 - 0.5 * b01; m02 = F02 - 0.5 * b02
        m10 = F10 - 0.5 * b10; m11 = F11 - 0.5 * b11; m12 = F12 - 0.5 * b12
        m20 = F20 - 0.5 * b20; m21 = F21 - 0.5 * b21; m22 = F22 - 0.5 * b22
        c00 = m11 * m22 - m12 * m21
        c01 = m02 * m21 - m01 * m22
        c02 = m01 * m12 - m02 * m11
        c10 = m12 * m20 - m10 * m22
        c11 = m00 * m22 - m02 * m20
        c12 = m02 * m10 - m00 * m12
        c20 = m10 * m21 - m11 * m20
        c21 = m01 * m20 - m00 * m21
        c22 = m00 * m11 - m01 * m10
        det = m00 * c00 + m01 * c10 + m02 * c20
        idet = 1.0 / det
        # L dt = ΔH · F_mid⁻¹  (F_mid⁻¹ = c / det)
        l00 = (b00 * c00 + b01 * c10 + b02 * c20) * idet
        l01 = (b00 * c01 + b01 * c11 + b02 * c21) * idet
        l02 = (b00 * c02 + b01 * c12 + b02 * c22) * idet
        l10 = (b10 * c00 + b11 * c10 + b12 * c20) * idet
        l11 = (b10 * c01 + b11 * c11 + b12 * c21) * idet
        l12 = (b10 * c02 + b11 * c12 + b12 * c22) * idet
        l20 = (b20 * c00 + b21 * c10 + b22 * c20) * idet
        l21 = (b20 * c01 + b21 * c11 + b22 * c21) * idet
        l22 = (b20 * c02 + b21 * c12 + b22 * c22) * idet
        deps[i, 0] = l00
        deps[i, 1] = l11
        deps[i, 2] = l22
        deps[i, 3] = 0.5 * (l01 + l10)
        deps[i, 4] = 0.5 * (l12 + l21)
        deps[i, 5] = 0.5 * (l20 + l02)
        dspin[i, 0] = 0.5 * (l01 - l10)
        dspin[i, 1] = 0.5 * (l12 - l21)
        dspin[i, 2] = 0.5 * (l20 - l02)
        wi = Wd[i]
        w[i, 0] = wi * ((u[i, 0] - u_ref[i, 0]) - s0)
        w[i, 1] = wi * ((u[i, 1] - u_ref[i, 1]) - s1)
        w[i, 2] = wi * ((u[i, 2] - u_ref[i, 2]) - s2)


@njit(parallel=True, cache=True)
def pk1_kernel(F, stress, V0, P, J):
    """P_N = V⁰_N det F σ F⁻ᵀ (row-major 3×3 into P[N, 0:9]); J[N] = det F."""
    for i in prange(F.shape[0]):
        F00 = F[i, 0]; F01 = F[i, 1]; F02 = F[i, 2]
        F10 = F[i, 3]; F11 = F[i, 4]; F12 = F[i, 5]
        F20 = F[i, 6]; F21 = F[i, 7]; F22 = F[i, 8]
        c00 = F11 * F22 - F12 * F21
        c01 = F02 * F21 - F01 * F22
        c02 = F01 * F12 - F02 * F11
        c10 = F12 * F20 - F10 * F22
        c11 = F00 * F22 - F02 * F20
        c12 = F02 * F10 - F00 * F12
        c20 = F10 * F21 - F11 * F20
        c21 = F01 * F20 - F00 * F21
        c22 = F00 * F11 - F01 * F10
        det = F00 * c00 + F01 * c10 + F02 * c20
        J[i] = det
        # det F · F⁻ᵀ = cofactor matrix = cᵀ (c is the adjugate)
        # P = V0 σ · cof(F),  cof_kl = c_lk
        sxx = stress[i, 0]; syy = stress[i, 1]; szz = stress[i, 2]
        sxy = stress[i, 3]; syz = stress[i, 4]; szx = stress[i, 5]
        v = V0[i]
        P[i, 0] = v * (sxx * c00 + sxy * c01 + szx * c02)
        P[i, 1] = v * (sxx * c10 + sxy * c11 + szx * c12)
        P[i, 2] = v * (sxx * c20 + sxy * c21 + szx * c22)
        P[i, 3] = v * (sxy * c00 + syy * c01 + syz * c02)
        P[i, 4] = v * (sxy * c10 + syy * c11 + syz * c12)
        P[i, 5] = v * (sxy * c20 + syy * c21 + syz * c22)
        P[i, 6] = v * (szx * c00 + syz * c01 + szz * c02)
        P[i, 7] = v * (szx * c10 + syz * c11 + szz * c12)
        P[i, 8] = v * (szx * c20 + syz * c21 + szz * c22)


@njit(parallel=True, cache=True)
def force_kernel(indptr, indices, tpos, S, Gx, Gy, Gz, P, w, xi, use_vci, node_ids, f, f_loc):
    """f[node_ids[J]] −= g_J + fs_J; the same vector is written to f_loc[J] (internal force)."""
    n = indptr.shape[0] - 1
    for jj in prange(n):
        g0 = 0.0; g1 = 0.0; g2 = 0.0
        t00 = 0.0; t01 = 0.0; t02 = 0.0; t10 = 0.0; t11 = 0.0; t12 = 0.0; t20 = 0.0; t21 = 0.0; t22 = 0.0
        q0 = 0.0; q1 = 0.0; q2 = 0.0
        for p in range(indptr[jj], indptr[jj + 1]):
            nn = indices[p]
            q = tpos[p]
            gx = Gx[q]; gy = Gy[q]; gz = Gz[q]; sv = S[q]
            g0 += P[nn, 0] * gx + P[nn, 1] * gy + P[nn, 2] * gz
            g1 += P[nn, 3] * gx + P[nn, 4] * gy + P[nn, 5] * gz
            g2 += P[nn, 6] * gx + P[nn, 7] * gy + P[nn, 8] * gz
            q0 += sv * w[nn, 0]
            q1 += sv * w[nn, 1]
            q2 += sv * w[nn, 2]
            if use_vci:
                t00 += P[nn, 0] * sv; t01 += P[nn, 1] * sv; t02 += P[nn, 2] * sv
                t10 += P[nn, 3] * sv; t11 += P[nn, 4] * sv; t12 += P[nn, 5] * sv
                t20 += P[nn, 6] * sv; t21 += P[nn, 7] * sv; t22 += P[nn, 8] * sv
        if use_vci:
            x0 = xi[jj, 0]; x1 = xi[jj, 1]; x2 = xi[jj, 2]
            g0 += t00 * x0 + t01 * x1 + t02 * x2
            g1 += t10 * x0 + t11 * x1 + t12 * x2
            g2 += t20 * x0 + t21 * x1 + t22 * x2
        r0 = g0 + w[jj, 0] - q0
        r1 = g1 + w[jj, 1] - q1
        r2 = g2 + w[jj, 2] - q2
        f_loc[jj, 0] = r0
        f_loc[jj, 1] = r1
        f_loc[jj, 2] = r2
        gid = node_ids[jj]
        f[gid, 0] -= r0
        f[gid, 1] -= r1
        f[gid, 2] -= r2


@njit(parallel=True, cache=True)
def column_sums_kernel(indptr, indices, tpos, S, Gx, Gy, Gz, V, A, colS, colG, colA):
    """colS_J = Σ_N V_N S_NJ, colG_J = Σ_N V_N ∇Ψ_J(X_N), colA_J = Σ_b S_bJ A_b (VCI, SPG.md §3)."""
    n = indptr.shape[0] - 1
    for jj in prange(n):
        s = 0.0; g0 = 0.0; g1 = 0.0; g2 = 0.0; b0 = 0.0; b1 = 0.0; b2 = 0.0
        for p in range(indptr[jj], indptr[jj + 1]):
            nn = indices[p]
            q = tpos[p]
            v = V[nn]
            s += v * S[q]
            g0 += v * Gx[q]; g1 += v * Gy[q]; g2 += v * Gz[q]
            b0 += S[q] * A[nn, 0]; b1 += S[q] * A[nn, 1]; b2 += S[q] * A[nn, 2]
        colS[jj] = s
        colG[jj, 0] = g0; colG[jj, 1] = g1; colG[jj, 2] = g2
        colA[jj, 0] = b0; colA[jj, 1] = b1; colA[jj, 2] = b2


@njit(parallel=True, cache=True)
def min_bond_length_kernel(indptr, indices, alive, x, ell):
    """ℓ_N = smallest current distance to a bonded (alive) neighbour; inf for a free particle."""
    n = indptr.shape[0] - 1
    for i in prange(n):
        best = np.inf
        for p in range(indptr[i], indptr[i + 1]):
            j = indices[p]
            if j == i or alive[p] == 0:
                continue
            d0 = x[i, 0] - x[j, 0]
            d1 = x[i, 1] - x[j, 1]
            d2 = x[i, 2] - x[j, 2]
            d = d0 * d0 + d1 * d1 + d2 * d2
            if d < best:
                best = d
        ell[i] = np.sqrt(best)


@njit(parallel=True, cache=True)
def copy3_kernel(src, dst):
    for i in prange(src.shape[0]):
        dst[i, 0] = src[i, 0]
        dst[i, 1] = src[i, 1]
        dst[i, 2] = src[i, 2]
