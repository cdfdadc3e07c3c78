"""A3: spurious (zero-energy) modes of direct nodal integration and the stabilisation (VERIFICATION.md A.3).

Free regular block of 9³ particles (2187 DOFs), linear elastic stiffness K of SPG.md §3, dense
eigenvalues, dilations 1.5 and 2.0, η = 0 (plain DNI) and the default η:
* the default η raises the lowest non-rigid eigenvalue at dilation 2.0 at least 3× over plain DNI;
* the default η leaves exactly 6 zero eigenvalues (|λ| < 1e-8 λ_max) at both dilations;
* checkerboard mode d_J = (−1)^{i+j+k} e_x: Rayleigh quotient dᵀKd / dᵀd / λ_max is reported.
The four spectra are plotted (``A3_spectra.png``; dense eigenvalues in the full run, the 16 lowest
(ARPACK shift-invert) and the largest in the quick run).
"""
from __future__ import annotations

import numpy as np

from verification.harness import compare

TITLE = "SPG spurious modes: spectra of the free-block stiffness with and without the displacement-smoothing stabilisation"
QUICK = True
SOURCE = ("VERIFICATION.md A.3; SPG.md §3 (prototype: η = 0.05 raised the lowest non-rigid eigenvalue at "
          "dilation 2.0 from 0.0026 to 0.014 of the largest)")
CARD = {"model": "elastic", "RO": 1800.0, "E": 1.0e7, "PR": 0.3}
ZERO_TOL = 1e-8


def spectrum(n, dilation, eta, dense=True):
    from spgfem.spg import SPGOptions, SPGPart
    from spgfem.spg.particles import lattice_hex_mesh

    X, cells = lattice_hex_mesh(n, n, n, 1.0, 1.0, 1.0)
    part = SPGPart(X, np.arange(X.shape[0]), cells, "hexahedron", CARD,
                   SPGOptions(dilation=dilation, stabilization_eta=eta))
    Ks = part.stiffness()
    Ks = (0.5 * (Ks + Ks.T)).tocsc()
    if dense:
        K = Ks.toarray()
        lam = np.linalg.eigvalsh(K)
    else:
        # quick variant: the 16 lowest (shift-invert just below 0; K is singular) and the largest
        import scipy.sparse.linalg as spla

        lmax = float(spla.eigsh(Ks, k=1, which="LA", return_eigenvectors=False, tol=1e-10)[0])
        low = np.sort(spla.eigsh(Ks, k=16, sigma=-1e-6 * lmax, which="LM", return_eigenvectors=False, tol=1e-12))
        lam = np.concatenate([low, [lmax]])
        K = Ks
    ijk = np.stack(np.meshgrid(np.arange(n), np.arange(n), np.arange(n), indexing="ij"), -1).reshape(-1, 3)[:, ::-1]
    d = np.zeros((X.shape[0], 3))
    d[:, 0] = (-1.0) ** ijk.sum(axis=1)
    d = d.ravel()
    rq = float(d @ (K @ d) / (d @ d))
    return lam, rq


def run(ctx):
    from spgfem.spg import SPGOptions

    eta_def = SPGOptions().stabilization_eta
    n = 9
    res = {}
    for dil in (1.5, 2.0):
        for eta in (0.0, eta_def):
            res[(dil, eta)] = spectrum(n, dil, eta, dense=not ctx.quick)
    rows = []
    plots = []
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(1, 2, figsize=(10, 4))
        for k, dil in enumerate((1.5, 2.0)):
            for eta, st in ((0.0, "--"), (eta_def, "-")):
                lam = res[(dil, eta)][0]
                ax[k].semilogy(np.arange(7, lam.size + 1), lam[6:] / lam[-1], st + ("" if not ctx.quick else "o"),
                               label=f"η = {eta:g}" + (" (16 lowest + largest)" if ctx.quick else ""))
            ax[k].set_title(f"dilation {dil}: {n}³ free block")
            ax[k].set_xlabel("mode number")
            ax[k].set_ylabel("λ / λ_max")
            ax[k].legend()
        fig.tight_layout()
        p = ctx.plot_path("A3_spectra.png")
        fig.savefig(p, dpi=90)
        plt.close(fig)
        plots = [str(p)]
    except Exception:  # plotting is not the check
        plots = []
    for dil in (1.5, 2.0):
        for eta in (0.0, eta_def):
            lam, rq = res[(dil, eta)]
            nz = int(np.sum(np.abs(lam) < ZERO_TOL * lam[-1]))
            note = (f"lowest non-rigid λ7/λmax = {lam[6] / lam[-1]:.4g}, λ8 = {lam[7] / lam[-1]:.4g}, "
                    f"λ_max = {lam[-1]:.4g} N/m; checkerboard dᵀKd/dᵀd/λmax = {rq / lam[-1]:.4g}")
            if eta > 0:
                rows.append(compare("A3_spurious_modes", f"zero eigenvalues, dilation {dil}, η = {eta:g}", nz, 6, 0,
                                    relative=False, source=SOURCE, note=note, plots=plots))
            else:
                rows.append(compare("A3_spurious_modes", f"zero eigenvalues, dilation {dil}, η = 0 (control, "
                                    "reported)", nz, 6, None, relative=False, mode="ge", source=SOURCE, note=note,
                                    plots=plots))
    lo0 = res[(2.0, 0.0)][0][6]
    lo1 = res[(2.0, eta_def)][0][6]
    rows.append(compare("A3_spurious_modes", f"lowest non-rigid eigenvalue ratio η = {eta_def:g} / η = 0, dilation 2.0",
                        lo1 / lo0, 3.0, None, relative=False, mode="ge", source=SOURCE, plots=plots,
                        note=f"λ7: {lo0:.4g} → {lo1:.4g} N/m"))
    r15 = res[(1.5, eta_def)][0][6] / res[(1.5, 0.0)][0][6]
    rows.append(compare("A3_spurious_modes", f"lowest non-rigid eigenvalue ratio η = {eta_def:g} / η = 0, dilation 1.5 "
                        "(physical lowest mode, should stay within 10 %)", r15, 1.0, 0.10, relative=True,
                        source=SOURCE, plots=plots))
    cb = [res[(d, e)][1] for d in (1.5, 2.0) for e in (0.0, eta_def)]
    rows.append(compare("A3_spurious_modes", "checkerboard energy ratio η default / η = 0, dilation 2.0 "
                        "(raised by the stabilisation)", cb[3] / cb[2], 1.0, None, relative=False, mode="ge", source=SOURCE, plots=plots,
                        note=f"Rayleigh quotients (N/m): d1.5: {cb[0]:.4g} / {cb[1]:.4g}; d2.0: {cb[2]:.4g} / {cb[3]:.4g}"))
    return rows
