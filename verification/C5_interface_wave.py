"""C5 — a P-wave through an SPG/FEM interface of identical material reflects < 2 % (VERIFICATION.md C5).

Bar 1.0 m × 2h × 2h (h = L/160 quick, L/240 full; lattice of hexahedra, 3 × 3 nodes across), elastic
E = 1e7 Pa, ν = 0.3, ρ = 1800 kg/m³; lateral velocity components of all nodes fixed (uniaxial
strain, 1-D P-wave at c_p = √((K + 4G/3)/ρ)). x < L/2: SPG particles (defaults); x ≥ L/2: FEM
hexahedra; the nodes at x = L/2 are shared. The end x = 0 is driven with one smooth velocity pulse
v(t) = v₀ sin²(π t / t_p), t_p = 40 h / c_p (pulse length 40 h), then held.

Measured at t_m = t_p + 0.6 L / c_p, when the incident pulse is entirely in the FEM half and a
reflected pulse would be inside the SPG half, not yet back at x = 0:
    E_left = kinetic energy of the nodes with x < L/2 (shared nodes counted half)
             + elastic energy stored by the SPG part (− the work of its forces, integrator books)
    E_in = work done by the driven end (constraint work).
Pass: E_left / E_in < 2 % (spec), and the energy in the FEM half (kinetic + elastic) ≥ 98 % of E_in
(the pulse did cross). The same measure on an SPG-only bar (no interface) is reported in
the note: it is the energy the SPG discretisation leaves behind the pulse by dispersion, which the
interface measure includes too.
"""
from __future__ import annotations

import numpy as np

from spgfem.providers import Constraint
from verification.harness import compare

TITLE = "P-wave through an SPG/FEM shared-node interface: reflected energy < 2 %"
QUICK = True
SOURCE = "VERIFICATION.md C5 (identical material: no physical reflection)"
E, NU, RHO = 1.0e7, 0.3, 1800.0
CARD = {"model": "elastic", "RO": RHO, "E": E, "PR": NU}


class PulseDrive(Constraint):
    """v_x = v₀ sin²(π t/t_p) for t < t_p, then 0, on a node set."""

    def __init__(self, ids, v0, tp):
        self.ids, self.v0, self.tp = ids, v0, tp
        self.name = "pulse"

    def apply(self, state, v, t_half):
        v[self.ids, 0] = self.v0 * np.sin(np.pi * t_half / self.tp) ** 2 if t_half < self.tp else 0.0


def simulate(m: int, coupled: bool = True):
    from spgfem.fem import FEMPart
    from spgfem.integrator import Simulation, new_state
    from spgfem.providers import FixedComponents
    from spgfem.spg import SPGOptions, SPGPart
    from spgfem.spg.particles import lattice_hex_mesh

    L = 1.0
    h = L / m
    X, cells = lattice_hex_mesh(m + 1, 3, 3, L, 2 * h, 2 * h)
    xc = X[cells].mean(axis=1)[:, 0]
    providers = []
    if coupled:
        cl, cr = cells[xc < 0.5 * L], cells[xc >= 0.5 * L]
        spg = SPGPart(X, np.unique(cl), cl, "hexahedron", CARD, SPGOptions(), name="soil")
        providers = [spg, FEMPart(X, cr, "hexahedron", CARD, name="fem")]
    else:
        spg = SPGPart(X, np.arange(X.shape[0]), cells, "hexahedron", CARD, SPGOptions(), name="soil")
        providers = [spg]
    cp = np.sqrt(spg.C / RHO)
    tp = 40.0 * h / cp
    left = np.flatnonzero(np.isclose(X[:, 0], 0.0))
    st = new_state(X)
    cons = [FixedComponents(np.arange(X.shape[0]), (1, 2), name="lateral"), PulseDrive(left, 1e-3, tp)]
    sim = Simulation(st, providers, cons, tssfac=0.9)
    t_m = tp + 0.6 * L / cp
    sim.run(end_time=t_m)
    w = np.where(X[:, 0] < 0.5 * L - 1e-9, 1.0, np.where(np.isclose(X[:, 0], 0.5 * L), 0.5, 0.0))
    ke_left = 0.5 * float(np.sum(w * st.mass * (st.v ** 2).sum(axis=1)))
    ke_right = 0.5 * float(np.sum((1.0 - w) * st.mass * (st.v ** 2).sum(axis=1)))
    if coupled:
        se_left = -sim.energies.provider["soil"]
        sim.transmitted = (ke_right - sim.energies.provider["fem"]) / sim.energies.constraint_work
    else:  # SPG-only: the left half's share of the stored energy is not separable; use 2 × KE (equipartition)
        se_left = ke_left
    e_in = sim.energies.constraint_work
    return (ke_left + se_left) / e_in, sim, X, st


def run(ctx):
    from spgfem.fem.threads import limited_threads

    with limited_threads(1):  # small models: one thread (see spgfem.fem.threads)
        return _run(ctx)


def _run(ctx):
    m = 160 if ctx.quick else 240
    r_cpl, sim, X, st = simulate(m, coupled=True)
    r_spg, _, _, _ = simulate(m, coupled=False)
    plots = []
    try:
        import matplotlib.pyplot as plt

        line = np.isclose(X[:, 1], 0.0) & np.isclose(X[:, 2], 0.0)
        order = np.argsort(X[line, 0])
        fig, ax = plt.subplots(figsize=(6, 3.5))
        ax.plot(X[line, 0][order], st.v[line, 0][order] / 1e-3)
        ax.axvline(0.5, color="k", ls="--", lw=0.8, label="SPG | FEM interface")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("v_x / v₀ at t_m")
        ax.legend()
        fig.tight_layout()
        p = ctx.plot_path("C5_interface_wave.png")
        fig.savefig(p, dpi=100)
        plt.close(fig)
        plots = [str(p)]
    except Exception:
        pass
    return [compare("C5_interface_wave", "energy in the FEM half (transmitted) / incident energy", sim.transmitted,
                    0.98, 0.0, relative=False, mode="ge", source=SOURCE,
                    note="kinetic + elastic energy of the FEM half; shows the pulse did cross"),
            compare("C5_interface_wave", "energy left behind the interface / incident energy", r_cpl, 0.02, 0.0,
                    relative=False, mode="le", source=SOURCE, plots=plots,
                    note=f"h = L/{m}; SPG-only bar, same measure (2×KE of the left half): {r_spg:.4f}; "
                         f"{sim.steps_done} steps, energy balance error {sim.energies.balance_error():.1e}")]
