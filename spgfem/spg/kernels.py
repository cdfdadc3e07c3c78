"""Time-step kernels of the SPG operator (SPG.md §3–§4), numba, structure of arrays.

One SPG step is five kernel calls, none of which allocates:

0. :func:`gather_kernel`: d = u − u_ref (displacement since the reference) for the part's nodes;
1. :func:`strain_kernel` (gather over the nonzero entries of row N, parallel, writes row N only):
     F_N = I + Σ_J d_J ⊗ ∇_XΨ_J(X_N)            deformation gradient (reference = X_ref)
     ΔH_N = F_N − F_N,prev (= G Δu, F_prev kept from the last evaluation),  F_mid = F_N − ½ ΔH_N
     L·dt = ΔH_N F_mid⁻¹,  Δε = sym(L dt) (tensor shear), Ω = skew(L dt) → [Ω_xy, Ω_yz, Ω_zx]
     r_N = d_N − Σ_J S_NJ d_J,   w_N = W_N r_N,   W_N = V_N η C_N / h_N²   (stabilisation)
2. the material kernel (common signature, Jaumann rotation inside) updates σ;
3. :func:`pk1_kernel`: P_N = V⁰_N det(F_N) σ_N F_N⁻ᵀ (first Piola–Kirchhoff stress times volume),
   stored with w_N in one (n, 12) array so the force gather reads one contiguous row per neighbour;
4. :func:`force_kernel` (gather over the nonzero entries of column J, parallel, writes node J only):
     g_J,i  = Σ_N P_N,ik ∂_kΨ_J(X_N)                        = (Gᵀ σ V)_J for small strain
     g_J   += (Σ_N P_N S_NJ) ξ_J                             (VCI correction, ξ = 0 for DNI)
     fs_J   = w_J − Σ_N S_NJ w_N                             = ((I − S)ᵀ W (I − S) d)_J
     f[node_ids[J]] −= g_J + fs_J
With u_ref = 0 and small increments this is the linear operator
K d = Gᵀ(V D G d) + (I − S)ᵀ W (I − S) d assembled in :mod:`spgfem.spg.operators`.

The two sweeps read the compact row and column structures of the nonzero entries
(:mod:`spgfem.spg.rk`, "Compact operators": one (S, Gx, Gy, Gz) record per entry). Measured on the
19.0 M entries of the site II default pattern, 11.5 M of them nonzero (2 threads, 2026-12-24):
strain 71 → 33 ms and force 78 → 45 ms per call. Same-machine 60-step profiles (``spgfem bench
shear_profile --site II``, two alternating runs each, 1f30302 against 139faf2): the SPG
``add_forces`` 6.90 / 5.54 → 3.46 / 3.73 s from the start of the stroke, 6.38 / 5.78 → 3.96 /
4.35 s from the end-of-run checkpoint. The results are the same bits, since a skipped zero entry
added exact zeros: force_displacement.csv of the site II default run (3 912 steps) identical to
the byte to that of 2026-12-23, and so are the soil-only default and coarse ``--visibility`` runs.
The other readers of S and G (the deformation gradient after a rebuild, the point frequencies and
the water filling of the dynamic mass scaling, the VCI column sums) read the same records since
2026-12-24: the values are kept nowhere else.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

CONTRACT = {"contract"}
"""numba ``fastmath`` flags of the two per-step sweeps over the neighbour entries: only ``contract``
(a·b + c as one fused multiply-add, rounded once), no reassociation, so a sum keeps its order and
the result does not depend on the thread count. Measured on the 18.8 M entries of the site II
default pattern (2 threads, 2026-12-18): strain 46.7 → 37.8 ms, force 83.7 → 71.6 ms per call;
full ``fastmath=True`` was no faster. The deformation-gradient kernels round the same way, so that
F_prev refreshed on rebuilt rows equals the strain kernel's F to the bit."""


@njit(parallel=True, cache=True)
def gather_kernel(node_ids, u_global, u_ref, d):
    """d[i] = u_global[node_ids[i]] − u_ref[i]  (displacement since the reference, m)."""
    for i in prange(node_ids.shape[0]):
        g = node_ids[i]
        d[i, 0] = u_global[g, 0] - u_ref[i, 0]
        d[i, 1] = u_global[g, 1] - u_ref[i, 1]
        d[i, 2] = u_global[g, 2] - u_ref[i, 2]


@njit(cache=True, inline="always", fastmath=CONTRACT)
def _deformation_gradient_row(i, sptr, sind, SGr, d, F):
    a00 = 0.0; a01 = 0.0; a02 = 0.0; a10 = 0.0; a11 = 0.0; a12 = 0.0; a20 = 0.0; a21 = 0.0; a22 = 0.0
    for p in range(sptr[i], sptr[i + 1]):
        j = sind[p]
        d0 = d[j, 0]; d1 = d[j, 1]; d2 = d[j, 2]
        gx = SGr[p, 1]; gy = SGr[p, 2]; gz = SGr[p, 3]
        a00 += d0 * gx; a01 += d0 * gy; a02 += d0 * gz
        a10 += d1 * gx; a11 += d1 * gy; a12 += d1 * gz
        a20 += d2 * gx; a21 += d2 * gy; a22 += d2 * gz
    F[i, 0] = 1.0 + a00; F[i, 1] = a01; F[i, 2] = a02
    F[i, 3] = a10; F[i, 4] = 1.0 + a11; F[i, 5] = a12
    F[i, 6] = a20; F[i, 7] = a21; F[i, 8] = 1.0 + a22


@njit(parallel=True, cache=True, fastmath=CONTRACT)
def deformation_gradient_kernel(sptr, sind, SGr, d, F):
    """F_N = I + Σ_J d_J ⊗ ∇Ψ_J(X_N), row-major into F[N, 0:9] (over the compact rows)."""
    n = sptr.shape[0] - 1
    for i in prange(n):
        _deformation_gradient_row(i, sptr, sind, SGr, d, F)


@njit(parallel=True, cache=True, fastmath=CONTRACT)
def deformation_gradient_rows_kernel(rows, sptr, sind, SGr, d, F):
    """:func:`deformation_gradient_kernel` for the listed rows only (after a partial operator rebuild)."""
    for r in prange(rows.shape[0]):
        _deformation_gradient_row(rows[r], sptr, sind, SGr, d, F)


@njit(parallel=True, cache=True, fastmath=CONTRACT)
def strain_kernel(sptr, sind, SGr, d, F_prev, Wd, F, deps, dspin, Pw):
    """Gather over row N (its nonzero entries: ``sptr, sind, SGr`` of
    :mod:`spgfem.spg.rk`): F, Δε, Ω of the step and the stabilisation
    w_N = W_N (d − S d)_N (into Pw[N, 9:12]); ΔH = F − F_prev (F_prev: F of the previous force
    evaluation)."""
    n = sptr.shape[0] - 1
    for i in prange(n):
        a00 = 0.0; a01 = 0.0; a02 = 0.0; a10 = 0.0; a11 = 0.0; a12 = 0.0; a20 = 0.0; a21 = 0.0; a22 = 0.0
        s0 = 0.0; s1 = 0.0; s2 = 0.0
        for p in range(sptr[i], sptr[i + 1]):
            j = sind[p]
            d0 = d[j, 0]; d1 = d[j, 1]; d2 = d[j, 2]
            sv = SGr[p, 0]; gx = SGr[p, 1]; gy = SGr[p, 2]; gz = SGr[p, 3]
            a00 += d0 * gx; a01 += d0 * gy; a02 += d0 * gz
            a10 += d1 * gx; a11 += d1 * gy; a12 += d1 * gz
            a20 += d2 * gx; a21 += d2 * gy; a22 += d2 * gz
            s0 += sv * d0; s1 += sv * d1; s2 += sv * d2
        F00 = 1.0 + a00; F01 = a01; F02 = a02
        F10 = a10; F11 = 1.0 + a11; F12 = a12
        F20 = a20; F21 = a21; F22 = 1.0 + a22
        b00 = F00 - F_prev[i, 0]; b01 = F01 - F_prev[i, 1]; b02 = F02 - F_prev[i, 2]
        b10 = F10 - F_prev[i, 3]; b11 = F11 - F_prev[i, 4]; b12 = F12 - F_prev[i, 5]
        b20 = F20 - F_prev[i, 6]; b21 = F21 - F_prev[i, 7]; b22 = F22 - F_prev[i, 8]
        F[i, 0] = F00; F[i, 1] = F01; F[i, 2] = F02
        F[i, 3] = F10; F[i, 4] = F11; F[i, 5] = F12
        F[i, 6] = F20; F[i, 7] = F21; F[i, 8] = F22
        # midpoint deformation gradient F_mid = F − ½ ΔH and its adjugate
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
        idet = 1.0 / (m00 * c00 + m01 * c10 + m02 * c20)
        # L dt = ΔH · F_mid⁻¹  (F_mid⁻¹ = adj / det)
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
        Pw[i, 9] = wi * (d[i, 0] - s0)
        Pw[i, 10] = wi * (d[i, 1] - s1)
        Pw[i, 11] = wi * (d[i, 2] - s2)


@njit(parallel=True, cache=True)
def pk1_kernel(F, stress, V0, Pw, J, F_prev):
    """P_N = V⁰_N det F σ_N F⁻ᵀ (row-major 3×3 into Pw[N, 0:9]); J[N] = det F; F_prev ← F."""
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
        J[i] = F00 * c00 + F01 * c10 + F02 * c20
        # det F · F⁻ᵀ = cof(F), cof_kl = adj_lk = c_lk:  P_ik = V0 Σ_l σ_il c_kl
        sxx = stress[i, 0]; syy = stress[i, 1]; szz = stress[i, 2]
        sxy = stress[i, 3]; syz = stress[i, 4]; szx = stress[i, 5]
        v = V0[i]
        Pw[i, 0] = v * (sxx * c00 + sxy * c01 + szx * c02)
        Pw[i, 1] = v * (sxx * c10 + sxy * c11 + szx * c12)
        Pw[i, 2] = v * (sxx * c20 + sxy * c21 + szx * c22)
        Pw[i, 3] = v * (sxy * c00 + syy * c01 + syz * c02)
        Pw[i, 4] = v * (sxy * c10 + syy * c11 + syz * c12)
        Pw[i, 5] = v * (sxy * c20 + syy * c21 + syz * c22)
        Pw[i, 6] = v * (szx * c00 + syz * c01 + szz * c02)
        Pw[i, 7] = v * (szx * c10 + syz * c11 + szz * c12)
        Pw[i, 8] = v * (szx * c20 + syz * c21 + szz * c22)
        for k in range(9):
            F_prev[i, k] = F[i, k]


@njit(cache=True, inline="always", fastmath=CONTRACT)
def _force_column(jj, fptr, find, SGc, Pw, xi, vci, fs_acc, node_ids, f, f_loc):
    g0 = 0.0; g1 = 0.0; g2 = 0.0
    q0 = 0.0; q1 = 0.0; q2 = 0.0
    t00 = 0.0; t01 = 0.0; t02 = 0.0; t10 = 0.0; t11 = 0.0; t12 = 0.0; t20 = 0.0; t21 = 0.0; t22 = 0.0
    for p in range(fptr[jj], fptr[jj + 1]):
        nn = find[p]
        sv = SGc[p, 0]; gx = SGc[p, 1]; gy = SGc[p, 2]; gz = SGc[p, 3]
        g0 += Pw[nn, 0] * gx + Pw[nn, 1] * gy + Pw[nn, 2] * gz
        g1 += Pw[nn, 3] * gx + Pw[nn, 4] * gy + Pw[nn, 5] * gz
        g2 += Pw[nn, 6] * gx + Pw[nn, 7] * gy + Pw[nn, 8] * gz
        q0 += sv * Pw[nn, 9]
        q1 += sv * Pw[nn, 10]
        q2 += sv * Pw[nn, 11]
        if vci:
            t00 += Pw[nn, 0] * sv; t01 += Pw[nn, 1] * sv; t02 += Pw[nn, 2] * sv
            t10 += Pw[nn, 3] * sv; t11 += Pw[nn, 4] * sv; t12 += Pw[nn, 5] * sv
            t20 += Pw[nn, 6] * sv; t21 += Pw[nn, 7] * sv; t22 += Pw[nn, 8] * sv
    if vci:
        x0 = xi[jj, 0]; x1 = xi[jj, 1]; x2 = xi[jj, 2]
        g0 += t00 * x0 + t01 * x1 + t02 * x2
        g1 += t10 * x0 + t11 * x1 + t12 * x2
        g2 += t20 * x0 + t21 * x1 + t22 * x2
    r0 = g0 + Pw[jj, 9] - q0 + fs_acc[jj, 0]
    r1 = g1 + Pw[jj, 10] - q1 + fs_acc[jj, 1]
    r2 = g2 + Pw[jj, 11] - q2 + fs_acc[jj, 2]
    f_loc[jj, 0] = r0
    f_loc[jj, 1] = r1
    f_loc[jj, 2] = r2
    gid = node_ids[jj]
    f[gid, 0] -= r0
    f[gid, 1] -= r1
    f[gid, 2] -= r2


@njit(parallel=True, cache=True, fastmath=CONTRACT)
def force_kernel(fptr, find, SGc, Pw, xi, use_vci, fs_acc, node_ids, f, f_loc):
    """Gather over column J: f[node_ids[J]] −= g_J + fs_J + fs_acc_J (also into f_loc[J]), over the
    column's nonzero entries ``fptr, find, SGc`` (records (S_NJ, ∇Ψ_J(X_N)) of the N with S_NJ ≠ 0;
    :mod:`spgfem.spg.rk`); ``fs_acc`` is the stabilisation force carried over
    reference resets (zero for the Lagrangian reference). One loop per integration (the VCI test
    is a constant inside each: a test per entry cost 17 % of the DNI sweep, measured on the site II
    default pattern)."""
    n = fptr.shape[0] - 1
    if use_vci:
        for jj in prange(n):
            _force_column(jj, fptr, find, SGc, Pw, xi, True, fs_acc, node_ids, f, f_loc)
    else:
        for jj in prange(n):
            _force_column(jj, fptr, find, SGc, Pw, xi, False, fs_acc, node_ids, f, f_loc)


@njit(parallel=True, cache=True)
def column_sums_kernel(fptr, find, SGc, V, A, colS, colG, colA):
    """colS_J = Σ_N V_N S_NJ, colG_J = Σ_N V_N ∇Ψ_J(X_N), colA_J = Σ_b S_bJ A_b (VCI, SPG.md §3), over
    the compact columns."""
    n = fptr.shape[0] - 1
    for jj in prange(n):
        s = 0.0; g0 = 0.0; g1 = 0.0; g2 = 0.0; b0 = 0.0; b1 = 0.0; b2 = 0.0
        for p in range(fptr[jj], fptr[jj + 1]):
            nn = find[p]
            v = V[nn]
            sv = SGc[p, 0]
            s += v * sv
            g0 += v * SGc[p, 1]; g1 += v * SGc[p, 2]; g2 += v * SGc[p, 3]
            b0 += sv * A[nn, 0]; b1 += sv * A[nn, 1]; b2 += sv * A[nn, 2]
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


@njit(cache=True, inline="always")
def _grad_sq(SG, p):
    """|∇Ψ|² of record p."""
    return SG[p, 1] * SG[p, 1] + SG[p, 2] * SG[p, 2] + SG[p, 3] * SG[p, 3]


@njit(parallel=True, cache=True)
def point_frequency_kernel(rows, sptr, sind, SGr, V0, C1, free, node_ids, mass, out):
    """ω_N = √(C₁ V⁰_N Σ_J |∇Ψ_J(X_N)|² / m_J) of the integration points N = rows (over the compact
    row; a broken bond's record is zero; 0 for a free particle), C₁ = (1 + η) C, m_J the current
    lumped masses (global).

    Integration point N alone contributes V⁰_N B_Nᵀ D B_N to the stiffness, B_N its row of ∇Ψ; its
    largest frequency against the lumped masses is at most ω_N/√(1 + η): with A = Σ_J u_J ⊗ ∇Ψ_J,
    ε:D:ε = λ(tr A)² + 2μ|sym A|² and Cauchy–Schwarz gives (tr A)², |A|² ≤ (Σ m_J|u_J|²)(Σ |∇Ψ_J|²/m_J),
    so the bound holds with C = λ + 2μ (equality for a scalar field: the matrix is of rank one) —
    the SPG counterpart of an element's frequency (:meth:`spgfem.spg.part.SPGPart.raise_point_steps`)."""
    for r in prange(rows.shape[0]):
        i = rows[r]
        s = 0.0
        if free[i] == 0:
            for p in range(sptr[i], sptr[i + 1]):
                s += _grad_sq(SGr, p) / mass[node_ids[sind[p]]]
        out[r] = np.sqrt(C1 * V0[i] * s)


@njit(cache=True)
def point_mass_fill_kernel(rows, omega_target, sptr, sind, SGr, V0, C1, node_ids, mass, added):
    """Lower ω_N of each integration point N in ``rows`` to ``omega_target`` by raising the masses of
    its particles with the largest terms t_J = |∇Ψ_J(X_N)|²/m_J to m_J = |∇Ψ_J(X_N)|²/τ, τ the level
    at which Σ_J min(t_J, τ) = ω_target² / (C₁ V⁰_N) (water filling: only the particles with the
    largest terms gain mass; not the least total mass, which would make the terms ∝ |∇Ψ_J|). Serial,
    rows in order, each with the masses the earlier ones left;
    ``mass`` (global) is raised in place and the increments are added to ``added`` (global). Returns
    the number of particles whose mass grew. Over the compact rows (a broken bond's record is zero)."""
    grown = 0
    for r in range(rows.shape[0]):
        i = rows[r]
        a = sptr[i]
        b = sptr[i + 1]
        t = np.empty(b - a)
        s = 0.0
        for p in range(a, b):
            v = _grad_sq(SGr, p) / mass[node_ids[sind[p]]]
            t[p - a] = v
            s += v
        cap = omega_target * omega_target / (C1 * V0[i])
        if s <= cap:
            continue
        srt = np.sort(t)[::-1]
        nt = srt.shape[0]
        suffix = np.zeros(nt + 1)        # suffix[k] = Σ_{q ≥ k} srt[q], summed from the smallest
        for k in range(nt - 1, -1, -1):
            suffix[k] = suffix[k + 1] + srt[k]
        tau = cap / nt
        for k in range(nt):              # cap the k + 1 largest terms at τ
            tau = (cap - suffix[k + 1]) / (k + 1)
            if k + 1 == nt or tau >= srt[k + 1]:
                break
        if not (tau > 0.0):              # round-off with cap ≪ s: cap every term
            tau = cap / nt
        for p in range(a, b):
            if t[p - a] > tau:
                g = node_ids[sind[p]]
                m_new = _grad_sq(SGr, p) / tau
                if m_new > mass[g]:
                    added[g] += m_new - mass[g]
                    mass[g] = m_new
                    grown += 1
    return grown


@njit(parallel=True, cache=True)
def diagonal_frequency_kernel(cols, fptr, find, SGc, V0, C1, free, node_ids, mass, out):
    """ω_J = √(C₁ Σ_N V⁰_N |∇Ψ_J(X_N)|² / m_J) of the particles J = cols (0 for a free particle): the
    frequency of particle J alone against its bonded integration points N (the diagonal of the
    stiffness, bounded with ‖D‖ ≤ C₁). The column records ``SGc`` of J hold ∇Ψ_J(X_N) (zero for a
    broken bond: the rows of both its entries are rebuilt when it breaks)."""
    for r in prange(cols.shape[0]):
        j = cols[r]
        s = 0.0
        if free[j] == 0:
            for p in range(fptr[j], fptr[j + 1]):
                s += V0[find[p]] * (SGc[p, 1] * SGc[p, 1] + SGc[p, 2] * SGc[p, 2] + SGc[p, 3] * SGc[p, 3])
        out[r] = np.sqrt(C1 * s / mass[node_ids[j]])


@njit(cache=True)
def mark_neighbours_kernel(rows, indptr, indices, flag):
    """flag[J] = 1 for every particle J in the rows ``rows`` (their neighbours, themselves included)."""
    for r in range(rows.shape[0]):
        i = rows[r]
        for p in range(indptr[i], indptr[i + 1]):
            flag[indices[p]] = 1
