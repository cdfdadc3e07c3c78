"""C6 — Rayleigh stiffness damping β K of an FEM part (ours; the shear test's ``stiffness_damping``).

A free block of P1 tetrahedra (1 × 0.3 × 0.3 m, 10 × 3 × 3 Kuhn grid, 540 tets, elastic E = 1 MPa,
ν = 0.3, ρ = 1000 kg/m³) starts with the velocity of its lowest non-rigid mode (lumped mass,
scikit-fem stiffness, dense generalized eigensolve; amplitude 1 µm) and runs with
:class:`spgfem.fem.damping.StiffnessDamping` of β = 2ζ/ω₁ for ζ = 0.02 and 0.1.

Reference (analytic, linear modal damping): C = β K damps the mode ω at ζ = βω/2 of critical, and
over whole periods the mode's energy is E₀ exp(−2ζωt). Pass: the ζ fitted to KE + IE at the ends
of the first six (ζ = 0.02) / three (ζ = 0.1) periods within 1 % of βω/2, and KE + IE + the
damping energy equal to E₀ within 1e-10 (the integrator's balance, damping booked apart from the
internal energy). Last rows (tetrahedra and hexahedra): one step of a tiny velocity field gives the force −β K v to 1e-6.
"""
from __future__ import annotations

import numpy as np

from verification.harness import compare

TITLE = "FEM stiffness damping β K: a mode decays at ζ = βω/2; the force is −β K v"
QUICK = True
SOURCE = "ours: Rayleigh damping C = βK, modal fraction of critical ζ = βω/2 (analytic)"
ELASTIC = {"model": "elastic", "RO": 1000.0, "E": 1e6, "PR": 0.3}


def _dofs(field, nd):
    x = np.zeros(3 * field.shape[0])
    for c in range(3):
        x[nd[c]] = field[:, c]
    return x


def lowest_mode(X, cells, part):
    """(ω₁ rad/s, M-normalised shape (n, 3)) of the lowest non-rigid mode of the free block."""
    import scipy.linalg as sl

    from spgfem.fem.static import stiffness

    K, nd = stiffness(X, cells, "tetra", ELASTIC["E"], ELASTIC["PR"])
    m = _dofs(np.repeat(part.mass_loc[:, None], 3, axis=1), nd)
    w2, vec = sl.eigh(K.toarray(), np.diag(m), subset_by_index=[6, 6])
    phi = vec[:, 0]
    return float(np.sqrt(w2[0])), np.stack([phi[nd[c]] for c in range(3)], axis=1)


def free_decay(zeta: float, periods: int):
    """(ω₁, fitted ζ, max |KE + IE + E_damp − E₀| / E₀, times, energies / E₀) of the block's decay."""
    from spgfem.fem import FEMPart
    from spgfem.fem.damping import StiffnessDamping
    from spgfem.integrator import Simulation, new_state
    from spgfem.model import box_mesh

    X, cells, _ = box_mesh((1.0, 0.3, 0.3), (10, 3, 3), cell_type="tetra")
    part = FEMPart(X, cells, "tetra", ELASTIC)
    w, phi = lowest_mode(X, cells, part)
    damp = StiffnessDamping(part, 2.0 * zeta / w)
    st = new_state(X)
    amp = 1e-6 / np.abs(phi).max()
    st.v[:] = amp * w * phi
    sim = Simulation(st, [part, damp], tssfac=0.5)
    e0 = 0.5 * amp ** 2 * w ** 2
    period = 2.0 * np.pi / w
    t, e, bal = [], [], 0.0
    for k in range(1, periods + 1):
        sim.run(end_time=k * period)
        E = sim.energies
        t.append(k * period)
        e.append((E.kinetic + E.internal) / e0)
        bal = max(bal, abs(E.kinetic + E.internal + E.damping - e0) / e0)
    t, e = np.array(t), np.array(e)
    zeta_fit = -np.polyfit(t, np.log(e), 1)[0] / (2.0 * w)
    return w, float(zeta_fit), bal, t, e


def force_check(cell_type: str = "tetra") -> float:
    """|f_d + β K v| / |β K v| after one step of a tiny random velocity from the reference (jittered
    3 × 2 × 4 box of ``cell_type``: the tet kernels or the generic ones of hexahedra)."""
    from spgfem.fem import FEMPart
    from spgfem.fem.damping import StiffnessDamping
    from spgfem.fem.static import stiffness
    from spgfem.integrator import new_state
    from spgfem.model import box_mesh

    X, cells, _ = box_mesh((1.0, 1.3, 0.7), (3, 2, 4), cell_type=cell_type)
    X = X + np.random.default_rng(2).uniform(-0.03, 0.03, X.shape)
    part = FEMPart(X, cells, cell_type, ELASTIC)
    beta, dt = 2.5e-4, 1e-4
    damp = StiffnessDamping(part, beta)
    v = np.random.default_rng(4).standard_normal(X.shape) * 1e-6
    st = new_state(X)
    part.initialize(st)
    st.u[:] = dt * v
    st.dt = dt
    f = np.zeros_like(X)
    part.add_forces(st, np.zeros_like(X))
    damp.add_forces(st, f)
    K, nd = stiffness(X, cells, cell_type, ELASTIC["E"], ELASTIC["PR"])
    ref = -beta * (K @ _dofs(v, nd))
    return float(np.linalg.norm(_dofs(f, nd) - ref) / np.linalg.norm(ref))


def run(ctx):
    from spgfem.fem.threads import limited_threads

    with limited_threads(1):  # small models: one thread (see spgfem.fem.threads)
        return _run(ctx)


def _run(ctx):
    rows, curves = [], []
    for zeta, periods in ((0.02, 6), (0.1, 3)):
        w, z_fit, bal, t, e = free_decay(zeta, periods)
        curves.append((zeta, w, t, e))
        rows.append(compare("C6_stiffness_damping", f"fitted ζ of the lowest mode, β = 2·{zeta:g}/ω₁",
                            z_fit, zeta, 0.01, source=SOURCE,
                            note=f"ω₁ = {w:.3f} rad/s; KE + IE at the ends of {periods} periods"))
        rows.append(compare("C6_stiffness_damping", f"max |KE + IE + E_damp − E₀| / E₀, ζ = {zeta:g}", bal,
                            1e-10, 0.0, relative=False, mode="le", source="ours: energy balance with damping booked apart",
                            note="the integrator books the damping force's work by the same midpoint rule as the rest: round-off"))
    for cell_type in ("tetra", "hexahedron"):
        rows.append(compare("C6_stiffness_damping", f"|f_d + βKv| / |βKv|, one step of a tiny velocity field, {cell_type}",
                            force_check(cell_type), 1e-6, 0.0, relative=False, mode="le",
                            source="scikit-fem linear_elasticity stiffness"))
    try:
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6, 3.5))
        for zeta, w, t, e in curves:
            tt = np.linspace(0.0, t[-1], 200)
            ax.semilogy(tt * w / (2 * np.pi), np.exp(-2 * zeta * w * tt), "k--", lw=0.8)
            ax.semilogy(t * w / (2 * np.pi), e, "o", label=f"ζ = {zeta:g}: KE + IE at period ends")
        ax.set_xlabel("periods of the lowest mode")
        ax.set_ylabel("E / E₀ (dashed: exp(−2ζωt))")
        ax.legend()
        fig.tight_layout()
        p = ctx.plot_path("C6_stiffness_damping.png")
        fig.savefig(p, dpi=100)
        plt.close(fig)
        rows[0].plots.append(str(p))
    except Exception:
        pass
    return rows
