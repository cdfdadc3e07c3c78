"""A5: 3D cantilever under an end load vs Timoshenko beam theory (VERIFICATION.md A.5).

Beam 1.0 × 0.2 × 0.2 m, E = 1e4 Pa, ν = 0.3, end load P = 0.1 N (−z), clamped end (all particle
DOFs on x = 0 fixed), tip load spread over the tip face by face area and applied consistently
(f_J = Σ_b Ψ_J(X_b) t_b A_b); static linear solve with the assembled SPG stiffness (dilation 1.5,
default η, cubic box); tip deflection = area-weighted mean of the RK field (S d)_z over the tip face.
Reference: δ = PL³/(3EI) + PL/(κGA), κ = 5/6 (Timoshenko), I = H⁴/12, A = H².

Measured facts (this implementation, SPG.md cross-check: −12.0 %, −4.35 %, −2.15 %):
the error does not come from the boundary DOF treatment — clamping the RK field (S d = 0) instead
of the particle DOFs, consistent vs direct load, VCI, or η change it by < 0.3 % — but from
(i) the nodal quadrature: lumped nodal volumes integrate the bending energy ∫ z² dA with the
trapezoidal rule, which overestimates the bending stiffness by 2 (h/H)² (12.5 %, 3.1 %, 0.78 % at
L/20, L/40, L/80; with ν = 0 the measured errors −9.85 % / −2.67 % match this prediction
−10.8 % / −2.9 %), and (ii) the 3D clamp (Poisson contraction restrained at the wall), ≈ 1.4 %
stiffer than Timoshenko theory independently of h. Both make the SPG beam stiffer.
(ii) is confirmed independently with scikit-fem (27-node hexahedra, ElementHex2, same clamp and
traction): −1.83 %, −1.49 %, −1.38 % vs Timoshenko at 10×2×2, 20×4×4, 40×8×8 cells, i.e. the 3D
elastic solution is ≈ 1.35 % stiffer than the Timoshenko formula the tolerance is written against.
The full run computes the 40×8×8 FE reference and checks the SPG L/80 deflection against it
(the remaining 0.8 % is the trapezoidal-quadrature term 2 (h/H)² = 0.78 %).
"""
from __future__ import annotations

import numpy as np
import scipy.sparse.linalg as spla

from verification.harness import compare

TITLE = "SPG 3D cantilever tip deflection vs Timoshenko (L/20, L/40 quick; L/80 and convergence order full)"
QUICK = True
E, NU, P, L, H = 1.0e4, 0.3, 0.1, 1.0, 0.2
SOURCE = ("VERIFICATION.md A.5; Timoshenko beam PL³/(3EI) + PL/(κGA), κ = 5/6; prototype cross-check "
          "−12.0 %, −4.35 %, −2.15 %")
PROTOTYPE = {20: 0.120, 40: 0.0435, 80: 0.0215}


def reference() -> float:
    I = H ** 4 / 12.0
    G = E / (2.0 * (1.0 + NU))
    return P * L ** 3 / (3.0 * E * I) + P * L / (5.0 / 6.0 * G * H * H)


def tip_deflection(m: int, integration: str = "dni", eta: float | None = None) -> float:
    """Tip deflection (m) at h = L/m."""
    from spgfem.spg import SPGOptions, SPGPart
    from spgfem.spg.particles import boundary_area_vectors, lattice_hex_mesh

    nx, ny = m + 1, m // 5 + 1
    X, cells = lattice_hex_mesh(nx, ny, ny, L, H, H, origin=(0.0, -H / 2, -H / 2))
    opts = SPGOptions(integration=integration) if eta is None else SPGOptions(integration=integration,
                                                                             stabilization_eta=eta)
    part = SPGPart(X, np.arange(X.shape[0]), cells, "hexahedron", {"model": "elastic", "RO": 1000.0, "E": E, "PR": NU},
                   opts)
    n = X.shape[0]
    K = part.stiffness().tocsr()
    S = part.matrices()[0]
    Ab = boundary_area_vectors(X, cells, "hexahedron")
    tip = np.flatnonzero(np.isclose(X[:, 0], L))
    root = np.flatnonzero(np.isclose(X[:, 0], 0.0))
    wt = np.abs(Ab[tip, 0])
    wt = wt / wt.sum()
    q = np.zeros(n)
    q[tip] = -P * wt
    f = np.zeros((n, 3))
    f[:, 2] = S.T @ q
    f = f.ravel()
    free = np.ones(3 * n, dtype=bool)
    for k in range(3):
        free[3 * root + k] = False
    d = np.zeros(3 * n)
    Kff = K[free][:, free].tocsc()
    d[free] = spla.spsolve(Kff, f[free], permc_spec="COLAMD")
    u = S @ d.reshape(-1, 3)
    return float(-(u[tip, 2] * wt).sum())


def fe_reference(nx: int = 40) -> float:
    """Tip deflection (m) of the same 3D clamped cantilever by scikit-fem, 27-node hexahedra
    (ElementHex2, 4th-order quadrature), nx × nx/5 × nx/5 cells, u = 0 on x = 0, uniform traction
    P/H² in −z on x = L; mean u_z over the tip face."""
    from skfem import Basis, ElementHex2, ElementVector, FacetBasis, Functional, LinearForm, MeshHex, asm, condense, solve
    from skfem.models.elasticity import lame_parameters, linear_elasticity

    ny = max(2, nx // 5)
    m = MeshHex.init_tensor(np.linspace(0, L, nx + 1), np.linspace(-H / 2, H / 2, ny + 1),
                            np.linspace(-H / 2, H / 2, ny + 1))
    e = ElementVector(ElementHex2())
    ib = Basis(m, e, intorder=4)
    K = asm(linear_elasticity(*lame_parameters(E, NU)), ib)
    fb = FacetBasis(m, e, facets=m.facets_satisfying(lambda x: np.isclose(x[0], L)), intorder=4)

    @LinearForm
    def load(v, w):
        return -P / (H * H) * v[2]

    @Functional
    def uz(w):
        return w["u"][2]

    D = ib.get_dofs(lambda x: np.isclose(x[0], 0.0)).all()
    u = solve(*condense(K, asm(load, fb), D=D))
    return float(-asm(uz, fb, u=fb.interpolate(u)) / (H * H))


def run(ctx):
    ref = reference()
    ms = (20, 40) if ctx.quick else (20, 40, 80)
    errs = {m: tip_deflection(m) / ref - 1.0 for m in ms}
    rows = []
    for m in ms:
        if m == 80:
            rows.append(compare("A5_cantilever", f"tip deflection, h = L/{m}", ref * (1 + errs[m]), ref, 0.025,
                                unit="m", source=SOURCE,
                                note=f"error {100 * errs[m]:+.2f} % (prototype −{100 * PROTOTYPE[m]:.2f} %)"))
        else:
            # no tolerance is given at L/20, L/40: cross-check against the spec's dense prototype
            # of the same formulation (−12.0 %, −4.35 %) within 0.1 percentage point
            rows.append(compare("A5_cantilever", f"tip deflection error vs Timoshenko, h = L/{m} "
                                "(cross-check with the spec's dense prototype)", errs[m], -PROTOTYPE[m], 0.001,
                                relative=False, source=SOURCE,
                                note=f"error {100 * errs[m]:+.3f} % vs prototype −{100 * PROTOTYPE[m]:.2f} %; "
                                     "cause: trapezoidal nodal quadrature 2(h/H)^2 + 3D clamp ≈ 1.4 % (module doc)"))
    hs = np.array([1.0 / m for m in ms])
    es = np.array([abs(errs[m]) for m in ms])
    order = float(np.polyfit(np.log(hs), np.log(es), 1)[0])
    rows.append(compare("A5_cantilever", f"observed convergence order over h = L/{', L/'.join(map(str, ms))}",
                        order, 0.9, None, relative=False, mode="ge", source=SOURCE,
                        note="least-squares slope of log|error| vs log h"))
    if not ctx.quick:
        fe = fe_reference(40)
        rows.append(compare("A5_cantilever", "3D elasticity (scikit-fem Hex2, 40×8×8) vs Timoshenko tip deflection "
                            "(the clamp effect the Timoshenko reference omits)", fe, ref, 0.02, unit="m",
                            source="scikit-fem ElementHex2, same geometry, clamp and traction",
                            note=f"3D FE error vs Timoshenko {100 * (fe / ref - 1):+.2f} %"))
        rows.append(compare("A5_cantilever", "SPG tip deflection at h = L/80 vs 3D elasticity (scikit-fem Hex2)",
                            ref * (1 + errs[80]), fe, 0.01, unit="m", source="scikit-fem ElementHex2 40×8×8",
                            note=f"SPG − FE {100 * (ref * (1 + errs[80]) / fe - 1):+.2f} % (trapezoidal nodal "
                                 "quadrature predicts −0.78 %)"))
    m_v = 40
    e_v = tip_deflection(m_v, integration="vci") / ref - 1.0
    rows.append(compare("A5_cantilever", f"VCI − DNI tip deflection error difference, h = L/{m_v}",
                        abs(e_v - errs[m_v]), 0.0, 0.003, relative=False, source=SOURCE,
                        note=f"VCI {100 * e_v:+.2f} % vs DNI {100 * errs[m_v]:+.2f} % (prototype: < 0.3 %)"))
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(5, 4))
        ax.loglog(hs, es * 100, "o-", label="spgfem SPG (DNI, η default)")
        ax.loglog([1 / m for m in PROTOTYPE], [100 * v for v in PROTOTYPE.values()], "s--", label="dense prototype (spec)")
        ax.set_xlabel("h / L")
        ax.set_ylabel("|tip deflection error| vs Timoshenko (%)")
        ax.legend()
        fig.tight_layout()
        p = ctx.plot_path("A5_cantilever_convergence.png")
        fig.savefig(p, dpi=90)
        plt.close(fig)
        for r in rows:
            r.plots = [str(p)]
    except Exception:
        pass
    return rows
