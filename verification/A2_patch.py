"""A2: patch tests of the SPG operator (VERIFICATION.md A.2).

(a) consistency: a linear DOF field d = A X + c gives ∇u = G d = A at every particle (≤ 1e-10,
    relative to |A|);
(b) traction patch test: a jittered block loaded by the tractions of a constant stress σ⁰,
    f_J = σ⁰ · Σ_b Ψ_J(X_b) n_b A_b (area vectors of the boundary faces lumped to the boundary
    particles), rigid modes removed by Lagrange multipliers; with ``integration = "vci"`` the
    computed strain equals D⁻¹σ⁰ at every particle (≤ 1e-8); with plain DNI the error is reported
    (percent level expected; the row checks that it is indeed not exact, ≥ 1e-4);
(c) the stabilisation force (I − S)ᵀ W (I − S) d of a linear field is zero (≤ 1e-12 relative to
    max_N W_N |d_N|);
(d) linear momentum (SPG.md §3): the net internal force |Σ_J f_J| / Σ_J |f_J| of a random
    displacement field is zero to round-off with DNI (Σ_J ∇Ψ_J = 0), and not zero with VCI (which
    does not conserve momentum when the stress varies — reported, the row checks it is > 1e-10).
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from verification.harness import compare

TITLE = "SPG patch tests: linear consistency, traction patch test (VCI exact, DNI reported), stabilisation of linear fields"
QUICK = True
SOURCE = "VERIFICATION.md A.2; SPG.md §3 (VCI: Chen, Hillman & Rüter, IJNME 95 (2013) 387-418)"

CARD = {"model": "elastic", "RO": 1800.0, "E": 1.0e7, "PR": 0.3}


def rigid_modes(X):
    n = X.shape[0]
    R = np.zeros((3 * n, 6))
    c = X - X.mean(axis=0)
    for k in range(3):
        R[k::3, k] = 1.0
    R[0::3, 3], R[1::3, 3] = -c[:, 1], c[:, 0]
    R[1::3, 4], R[2::3, 4] = -c[:, 2], c[:, 1]
    R[2::3, 5], R[0::3, 5] = -c[:, 0], c[:, 2]
    return R


def traction_patch(part, sigma0):
    """Solve K d = f for the constant-stress tractions; return (max relative strain error, d)."""
    from spgfem.spg import particles

    ops = part.ops
    A = particles.boundary_area_vectors(ops.X, part.cells, part.cell_type)
    S = ops.matrices()[0]
    colA = (S.T @ A)                                     # Σ_b S_bJ A_b  (n,3)
    sig = np.array([[sigma0[0], sigma0[3], sigma0[5]],
                    [sigma0[3], sigma0[1], sigma0[4]],
                    [sigma0[5], sigma0[4], sigma0[2]]])
    f = (colA @ sig.T).ravel()                           # f_J,i = σ_ik colA_J,k
    K = part.stiffness()
    R = rigid_modes(ops.X)
    Kaug = sp.bmat([[K, sp.csr_matrix(R)], [sp.csr_matrix(R.T), None]], format="csc")
    sol = spla.spsolve(Kaug, np.concatenate([f, np.zeros(6)]))
    d = sol[:-6].reshape(-1, 3)
    K_b, G_s = part.K_bulk, part.G_shear
    lam = K_b - 2 * G_s / 3
    tr = np.trace(sig)
    eps0 = (sig - lam / (3 * lam + 2 * G_s) * tr * np.eye(3)) / (2 * G_s)
    _, Gx, Gy, Gz = ops.matrices()
    grad = np.stack([Gx @ d, Gy @ d, Gz @ d], axis=2)    # (n, i, k) = ∂u_i/∂X_k
    eps = 0.5 * (grad + grad.transpose(0, 2, 1))
    err = np.abs(eps - eps0).max() / np.abs(eps0).max()
    return float(err), float(np.abs(sol[-6:]).max() / max(np.abs(f).max(), 1e-300))


def run(ctx):
    from spgfem.spg import SPGOptions, SPGPart
    from spgfem.spg.particles import lattice_hex_mesh

    rows = []
    n = 7 if ctx.quick else 9
    X, cells = lattice_hex_mesh(n, n, n, 1.0, 1.0, 1.0, jitter=0.15, seed=5)
    ids = np.arange(X.shape[0])
    A = np.array([[1.0, 0.2, -0.3], [0.4, -0.7, 0.1], [-0.2, 0.5, 0.9]])
    c = np.array([0.1, -0.2, 0.3])
    d = X @ A.T + c
    for shape in ("cubic_box", "cubic_sphere"):
        part = SPGPart(X, ids, cells, "hexahedron", CARD, SPGOptions(kernel_shape=shape))
        _, Gx, Gy, Gz = part.matrices()
        grad = np.stack([Gx @ d, Gy @ d, Gz @ d], axis=2)
        err = np.abs(grad - A[None]).max() / np.abs(A).max()
        rows.append(compare("A2_patch", f"(a) linear field: max |G d − A| / |A|, {shape}", err, 0.0, 1e-10,
                            relative=False, source=SOURCE, note=f"{n}^3 particles, 15 % jitter"))
        S = part.matrices()[0]
        r = d - S @ d
        fs = (r * part.W[:, None]) - S.T @ (r * part.W[:, None])
        scale = np.max(part.W[:, None] * np.abs(d))
        rows.append(compare("A2_patch", f"(c) stabilisation force of a linear field / max W|d|, {shape}",
                            np.abs(fs).max() / scale, 0.0, 1e-12, relative=False, source=SOURCE))
    rng = np.random.default_rng(2)
    dr = 1e-6 * rng.standard_normal(X.shape)
    for integ in ("dni", "vci"):
        part = SPGPart(X, ids, cells, "hexahedron", CARD, SPGOptions(integration=integ))
        fnet = (part.stiffness() @ dr.ravel()).reshape(-1, 3)
        rel = float(np.abs(fnet.sum(axis=0)).max() / np.abs(fnet).sum(axis=0).max())
        if integ == "dni":
            rows.append(compare("A2_patch", "(d) net internal force of a random field / Σ|f|, DNI", rel, 0.0, 1e-12,
                                relative=False, source=SOURCE))
        else:
            rows.append(compare("A2_patch", "(d) net internal force of a random field / Σ|f|, VCI (reported; not "
                                "momentum conserving)", rel, 1e-10, None, relative=False, mode="ge", source=SOURCE,
                                note=f"VCI net force {rel:.3g} of Σ|f|"))
    sigma0 = np.array([1.0e3, -2.0e3, 5.0e2, 4.0e2, -3.0e2, 2.5e2])
    part_v = SPGPart(X, ids, cells, "hexahedron", CARD, SPGOptions(integration="vci"))
    err_v, lam_v = traction_patch(part_v, sigma0)
    rows.append(compare("A2_patch", "(b) traction patch test, VCI: max strain error / |ε⁰|", err_v, 0.0, 1e-8,
                        relative=False, source=SOURCE,
                        note=f"{n}^3 jittered particles, general σ⁰, multipliers/|f| = {lam_v:.2g}"))
    part_d = SPGPart(X, ids, cells, "hexahedron", CARD, SPGOptions(integration="dni"))
    err_d, lam_d = traction_patch(part_d, sigma0)
    rows.append(compare("A2_patch", "(b) traction patch test, plain DNI: max strain error / |ε⁰| (reported; "
                        "not exact)", err_d, 1e-4, None, relative=False, mode="ge", source=SOURCE,
                        note=f"DNI error {100 * err_d:.2f} % (percent level expected per VERIFICATION.md)"))
    Xr, cr = lattice_hex_mesh(n, n, n, 1.0, 1.0, 1.0)
    part_r = SPGPart(Xr, np.arange(Xr.shape[0]), cr, "hexahedron", CARD, SPGOptions(integration="dni"))
    err_r, _ = traction_patch(part_r, sigma0)
    rows.append(compare("A2_patch", "(b) traction patch test, plain DNI, regular grid: max strain error / |ε⁰| "
                        "(reported; not exact)", err_r, 1e-4, None, relative=False, mode="ge", source=SOURCE,
                        note=f"DNI error {100 * err_r:.2f} % on a regular {n}^3 grid (SPG.md measured 7.3 % on 7^3)"))
    return rows
