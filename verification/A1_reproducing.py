"""A1: reproducing conditions of the RK shape functions and their gradients (VERIFICATION.md A.1).

At every particle, for regular and jittered (±20 % of the spacing) particle sets, dilations
1.2 / 1.5 / 1.8, cubic box and spherical kernels:
    Σ_J Ψ_J = 1,  Σ_J Ψ_J X_J = X,  Σ_J ∂_kΨ_J = 0,  Σ_J ∂_kΨ_J X_{J,l} = δ_kl   (≤ 1e-10).
The measured value is the largest deviation over the four conditions (dimensionless; positions are
scaled by the block edge 1 m). Also reports the largest moment-matrix condition number.
"""
from __future__ import annotations

import numpy as np

from verification.harness import compare

TITLE = "SPG RK shape functions: reproducing conditions of Ψ and ∇Ψ (regular/jittered, 3 dilations, box/sphere)"
QUICK = True
SOURCE = "VERIFICATION.md A.1; SPG.md §2 (linear-basis RK, exact derivatives)"


def reproducing_errors(X, a, sphere):
    from spgfem.spg.operators import SPGOperators

    ops = SPGOperators(X, a, sphere)
    S, Gx, Gy, Gz = ops.matrices()
    one = np.ones(ops.n)
    e = max(np.abs(S @ one - 1.0).max(), np.abs(S @ X - X).max())
    for k, G in enumerate((Gx, Gy, Gz)):
        e = max(e, np.abs(G @ one).max(), np.abs(G @ X - np.eye(3)[k]).max())
    return e, float(ops.cond.max()), ops.nnz / ops.n


def run(ctx):
    from spgfem.spg.operators import support_sizes
    from spgfem.spg.particles import lattice_hex_mesh, nodal_volumes_and_spacing

    rows = []
    n = 7 if ctx.quick else 11
    for jitter in (0.0, 0.2):
        X, cells = lattice_hex_mesh(n, n, n, 1.0, 1.0, 1.0, jitter=jitter, seed=11)
        _, h = nodal_volumes_and_spacing(X, cells, "hexahedron")
        for dil in (1.2, 1.5, 1.8):
            for shape in ("cubic_box", "cubic_sphere"):
                sphere = shape == "cubic_sphere"
                err, cond, nb = reproducing_errors(X, support_sizes(h, dil, sphere), sphere)
                rows.append(compare(
                    "A1_reproducing", f"max reproducing error, {'jittered 20%' if jitter else 'regular'}, "
                    f"dilation {dil}, {shape}", err, 0.0, 1e-10, relative=False, source=SOURCE,
                    note=f"{n}^3 particles, {nb:.1f} neighbours/particle, max cond {cond:.3g}"))
    return rows
