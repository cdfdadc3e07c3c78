"""C4 — SPG/FEM shared-node coupling: consistency and static relaxation (VERIFICATION.md C4).

Block 0.5 × 0.25 × 0.25 m on a 8 × 4 × 4 grid (h = 1/16 m, Kuhn tets); the cells with centroid
x < 0.25 m form an SPG part (its particles are the nodes of those cells), the rest an FEM part
(P1 tets); the 25 nodes at x = 0.25 m belong to both — shared-node coupling, no coupling code (both
providers add mass and force into the same global arrays). Elastic card E = 1e6 Pa, ν = 0.3,
ρ = 1000 kg/m³; SPG defaults (dilation 1.5, η = 0.05, DNI).

(a) Consistency: the linear field u = A X on ALL nodes gives, to ≤ 1e-10 (relative to |A|),
    * in the FEM part the exact strain increment: Δε = sym(ΔL), ΔL = A (I + A/2)⁻¹ (the velocity
      gradient × Δt of the motion 0 → u at the midpoint configuration, closed form);
    * in the SPG part F = I + A at every particle, interface particles included;
    * zero SPG stabilisation force (I − S)ᵀ W (I − S) d (≤ 1e-10 relative to max W|d|).
(b) Static: the xmin face fixed, a uniform traction (normal + shear) on xmax as nodal forces; the
    explicit coupled solution (critically damped first mode, central differences) relaxes to a
    steady state. Reference: scikit-fem's static solution of the FEM-only block (all cells P1).
    Pass: the coupled error ‖u − u_FEM‖/‖u_FEM‖ is not larger than the error the SPG-only block
    shows against the same reference (spec: "within the error the SPG-only block shows"; both
    reported); and the explicit coupled state equals the static solution of the coupled discrete
    system (K_SPG + K_FEM on the shared nodes) within 0.5 % — the dynamics converge to the
    coupled statics.
"""
from __future__ import annotations

import numpy as np

from verification.harness import compare

TITLE = "SPG/FEM shared nodes: exact linear fields, zero stabilisation, explicit coupled block vs static"
QUICK = True
SOURCE = "VERIFICATION.md C4; reference solution: scikit-fem static linear elasticity (P1)"
E, NU, RHO = 1.0e6, 0.3, 1000.0
CARD = {"model": "elastic", "RO": RHO, "E": E, "PR": NU}


def build(size=(0.5, 0.25, 0.25), div=(8, 4, 4)):
    from spgfem.fem import FEMPart
    from spgfem.model import box_mesh
    from spgfem.spg import SPGOptions, SPGPart

    X, cells, faces = box_mesh(size, div, cell_type="tetra")
    xc = X[cells].mean(axis=1)[:, 0]
    xi = 0.5 * size[0]
    c_spg, c_fem = cells[xc < xi], cells[xc >= xi]
    spg = SPGPart(X, np.unique(c_spg), c_spg, "tetra", CARD, SPGOptions(), name="soil")
    fem = FEMPart(X, c_fem, "tetra", CARD, name="root")
    return X, cells, faces, spg, fem


def consistency(X, spg, fem):
    from spgfem.integrator import new_state

    A = np.array([[2e-3, 5e-4, -3e-4], [1e-4, -1e-3, 7e-4], [-6e-4, 2e-4, 1.5e-3]])
    st = new_state(X)
    spg.initialize(st)
    fem.initialize(st)
    st.u[:] = X @ A.T
    st.dt = 1e-6
    f = np.zeros_like(X)
    spg.add_forces(st, f)
    fem.add_forces(st, f)
    nA = np.abs(A).max()
    dL = A @ np.linalg.inv(np.eye(3) + 0.5 * A)
    de = 0.5 * (dL + dL.T)
    ref = np.array([de[0, 0], de[1, 1], de[2, 2], de[0, 1], de[1, 2], de[2, 0]])
    e_fem = float(np.abs(fem.deps - ref[None, :]).max() / nA)
    Fref = (np.eye(3) + A).ravel()
    e_spg = float(np.abs(spg.F - Fref[None, :]).max() / nA)
    S = spg.ops.matrices()[0]
    w = spg.Pw[:, 9:12]
    fs = w - S.T @ w
    d = st.u[spg.node_ids]
    scale = float(np.max(spg.W[:, None] * np.abs(d)))
    e_stab = float(np.abs(fs).max() / scale)
    shared = np.intersect1d(spg.node_ids, fem.node_ids)
    return e_fem, e_spg, e_stab, shared


def traction_forces(X, faces, size):
    """Uniform traction t = (1, 0, 0.5)·1e-4·E (Pa) on the xmax face, lumped on its grid nodes."""
    ctype, quads = faces["xmax"]
    f = np.zeros_like(X)
    t = np.array([1e-4, 0.0, 5e-5]) * E
    for q in quads:
        a = np.linalg.norm(np.cross(X[q[1]] - X[q[0]], X[q[3]] - X[q[0]]))
        for n in q:
            f[n] += t * a / 4
    return f


def static_solutions(X, cells, faces, spg_full, spg, fem, Fg):
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    from spgfem.fem.static import solve_static, stiffness

    fix = np.unique(faces["xmin"][1])
    u_fem = solve_static(X, cells, "tetra", E, NU, Fg, {0: fix, 1: fix, 2: fix})
    n = X.shape[0]
    free = np.ones(3 * n, dtype=bool)
    for c in range(3):
        free[3 * fix + c] = False

    def solve(K):
        u = np.zeros(3 * n)
        Kf = K.tocsr()[free][:, free]
        u[free] = spla.spsolve(Kf.tocsc(), Fg.ravel()[free])
        return u.reshape(n, 3)

    # SPG-only block (all nodes are particles): its own assembled stiffness, DOFs 3I + i
    Ks = spg_full.stiffness().tocsr()
    P = sp.csr_matrix((np.ones(3 * spg_full.n), (np.ravel(3 * spg_full.node_ids[:, None] + np.arange(3)),
                                                   np.arange(3 * spg_full.n))), shape=(3 * n, 3 * spg_full.n))
    u_spg = solve(P @ Ks @ P.T)
    # coupled: K_SPG(left particles) + K_FEM(right cells), interleaved global DOFs
    Kl = spg.stiffness().tocsr()
    Pl = sp.csr_matrix((np.ones(3 * spg.n), (np.ravel(3 * spg.node_ids[:, None] + np.arange(3)),
                                             np.arange(3 * spg.n))), shape=(3 * n, 3 * spg.n))
    Kf_loc, nd = stiffness(X[fem.node_ids], fem.cells_loc, "tetra", E, NU)
    rows = np.empty(Kf_loc.shape[0], dtype=np.int64)
    for c in range(3):
        rows[nd[c]] = 3 * fem.node_ids + c
    Pf = sp.csr_matrix((np.ones(rows.size), (rows, np.arange(rows.size))), shape=(3 * n, rows.size))
    u_cpl = solve(Pl @ Kl @ Pl.T + Pf @ Kf_loc @ Pf.T)
    return u_fem, u_spg, u_cpl, fix


def run(ctx):
    from spgfem.fem.threads import limited_threads

    with limited_threads(1):  # small models: one thread (see spgfem.fem.threads)
        return _run(ctx)


def _run(ctx):
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    from spgfem.fem.loads import NodalForces
    from spgfem.fem.static import stiffness
    from spgfem.integrator import Simulation, new_state
    from spgfem.providers import FixedComponents
    from spgfem.spg import SPGOptions, SPGPart

    size = (0.5, 0.25, 0.25)
    X, cells, faces, spg, fem = build(size)
    e_fem, e_spg, e_stab, shared = consistency(X, spg, fem)
    rows = [
        compare("C4_coupled_consistency", "linear field: FEM strain increment error / |A|", e_fem, 1e-10, 0.0,
                relative=False, mode="le", source=SOURCE, note=f"{fem.n_el} tets"),
        compare("C4_coupled_consistency", "linear field: SPG deformation gradient error / |A| (all particles)",
                e_spg, 1e-10, 0.0, relative=False, mode="le", source=SOURCE,
                note=f"{spg.n} particles, {shared.size} shared with the FEM part"),
        compare("C4_coupled_consistency", "linear field: SPG stabilisation force / max W|d|", e_stab, 1e-10, 0.0,
                relative=False, mode="le", source=SOURCE),
    ]
    # ---- static part: fresh parts (the consistency check advanced their state)
    X, cells, faces, spg, fem = build(size)
    spg_full = SPGPart(X, np.arange(X.shape[0]), cells, "tetra", CARD, SPGOptions(), name="spg_only")
    Fg = traction_forces(X, faces, size)
    u_fem, u_spg, u_cpl, fix = static_solutions(X, cells, faces, spg_full, spg, fem, Fg)
    # critical damping of the first mode of the coupled system
    n = X.shape[0]
    K_all, nd = stiffness(X, cells, "tetra", E, NU)
    mass = np.zeros(n)
    spg.add_mass(mass)
    fem.add_mass(mass)
    free = np.setdiff1d(np.arange(n), fix)
    dofs = np.sort(np.concatenate([nd[c][free] for c in range(3)]))
    m = np.zeros(K_all.shape[0])
    for c in range(3):
        m[nd[c]] = mass
    Mi = sp.diags(1 / np.sqrt(m[dofs]))
    w1 = float(np.sqrt(spla.eigsh(Mi @ K_all[dofs][:, dofs] @ Mi, k=1, sigma=0, which="LM")[0][0]))
    tip = np.flatnonzero(np.abs(Fg).sum(axis=1) > 0)
    st = new_state(X)
    sim = Simulation(st, [spg, fem, NodalForces(tip, Fg[tip])], [FixedComponents(fix)], tssfac=0.9,
                     damping=2.0 * w1)
    sim.run(end_time=14.0 / w1)
    nrm = np.linalg.norm(u_fem)
    err_cpl = float(np.linalg.norm(st.u - u_fem) / nrm)
    err_spg = float(np.linalg.norm(u_spg - u_fem) / nrm)
    err_stat = float(np.linalg.norm(st.u - u_cpl) / np.linalg.norm(u_cpl))
    err_cpl_static = float(np.linalg.norm(u_cpl - u_fem) / nrm)
    rows += [
        compare("C4_coupled_consistency", "traction load: explicit coupled vs scikit-fem FEM-only static, "
                "‖Δu‖/‖u‖ ≤ SPG-only error", err_cpl, err_spg, 0.0, relative=False, mode="le", source=SOURCE,
                note=f"SPG-only static vs FEM static: {err_spg:.4f}; coupled static vs FEM static: "
                     f"{err_cpl_static:.4f}; {sim.steps_done} steps, energy balance error "
                     f"{sim.energies.balance_error():.1e}"),
        compare("C4_coupled_consistency", "traction load: explicit coupled vs static coupled (K_SPG + K_FEM)",
                err_stat, 0.005, 0.0, relative=False, mode="le", source="ours: relaxation to the discrete statics"),
    ]
    return rows
