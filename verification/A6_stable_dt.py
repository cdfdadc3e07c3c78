"""A6: the SPG stable time-step estimate vs the true bound of the linear operator (VERIFICATION.md A.6).

Estimate (SPG.md §6, with our factor β/√(1+η), β = 0.9: plain ℓ/c measured up to 8 % above the
bound on regular blocks, see :mod:`spgfem.spg.part`): Δt_est = β min_N ℓ_N / (c_N √(1+η)), ℓ_N the smallest current distance to a bonded
neighbour, c = √((K + 4G/3)/ρ) (TSSFAC applied by the integrator, not here, so the check is the
strict one). True bound of central differences: Δt_crit = 2/ω_max, ω_max² the largest eigenvalue
of M⁻¹K (lumped mass, assembled linear stiffness incl. the stabilisation), from a power iteration
on M^{-1/2} K M^{-1/2} (checked against ARPACK ``eigsh``). Blocks: regular and 20 % jittered,
dilations 1.5 and 2.0, cubic box and sphere, default η; passes when Δt_est / Δt_crit ≤ 1.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from verification.harness import compare

TITLE = "SPG stable time step: estimate min ℓ/c ≤ 2/ω_max of M⁻¹K (power iteration)"
QUICK = True
SOURCE = "VERIFICATION.md A.6; SPG.md §6"
CARD = {"model": "elastic", "RO": 1800.0, "E": 1.0e7, "PR": 0.3}


def power_iteration(A, iters=500, seed=0, tol=1e-10):
    """Largest eigenvalue of the symmetric PSD operator A by power iteration (Rayleigh quotient)."""
    rng = np.random.default_rng(seed)
    x = rng.standard_normal(A.shape[0])
    x /= np.linalg.norm(x)
    lam = 0.0
    for _ in range(iters):
        y = A @ x
        lam_new = float(x @ y)
        x = y / np.linalg.norm(y)
        if abs(lam_new - lam) <= tol * abs(lam_new):
            lam = lam_new
            break
        lam = lam_new
    return lam


def case(n, jitter, dilation, shape, eta=None, integration="dni"):
    from spgfem.spg import SPGOptions, SPGPart
    from spgfem.spg.particles import lattice_hex_mesh

    X, cells = lattice_hex_mesh(n, n, n, 1.0, 1.0, 1.0, jitter=jitter, seed=3)
    kw = dict(dilation=dilation, kernel_shape=shape, integration=integration)
    if eta is not None:
        kw["stabilization_eta"] = eta
    part = SPGPart(X, np.arange(X.shape[0]), cells, "hexahedron", CARD, SPGOptions(**kw))
    K = part.stiffness()
    K = 0.5 * (K + K.T)
    m = np.repeat(part.lumped_mass(), 3)
    Dm = sp.diags(1.0 / np.sqrt(m))
    A = (Dm @ K @ Dm).tocsr()
    lam_p = power_iteration(A)
    lam_a = float(spla.eigsh(A, k=1, which="LA", return_eigenvectors=False, tol=1e-10)[0])
    return part.stable_dt(), 2.0 / np.sqrt(max(lam_p, lam_a)), lam_p, lam_a


def run(ctx):
    rows = []
    n = 9 if ctx.quick else 13
    for eta in (1.0, 10.0):  # large η: the stabilisation raises ω_max
        est, crit, lp, la = case(n, 0.0, 2.0, "cubic_sphere", eta=eta)
        rows.append(compare("A6_stable_dt", f"Δt_est / (2/ω_max), regular, dilation 2.0, cubic_sphere, η = {eta:g}",
                            est / crit, 1.0, None, relative=False, mode="le", source=SOURCE,
                            note=f"Δt_est = {est:.4g} s, 2/ω_max = {crit:.4g} s"))
    for jitter in (0.0, 0.2):
        for dil in (1.5, 2.0):
            for shape in ("cubic_box", "cubic_sphere"):
                est, crit, lp, la = case(n, jitter, dil, shape)
                rows.append(compare("A6_stable_dt", f"Δt_est / (2/ω_max), {'jittered 20%' if jitter else 'regular'}, "
                                    f"dilation {dil}, {shape}", est / crit, 1.0, None, relative=False, mode="le",
                                    source=SOURCE,
                                    note=f"Δt_est = {est:.4g} s, 2/ω_max = {crit:.4g} s; ω²: power {lp:.6g}, "
                                         f"eigsh {la:.6g}"))
    return rows
