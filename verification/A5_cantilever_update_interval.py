"""A5 (ablation, SPG.md §4): the cantilever's static deflection does not depend on the reference
update in the elastic range.

The A5 cantilever at h = L/20 (21 × 5 × 5 particles; E = 1e4 Pa, ν = 0.3, ρ = 1000 kg/m³, tip
load 0.1 N spread by face area, clamped particle DOFs) is run to rest with the explicit integrator
(:class:`spgfem.integrator.Simulation`, TSSFAC 0.9) and mass-proportional damping α = 2ω₁
(ω₁ from the Euler–Bernoulli first mode, 1.875² √(EI/(ρAL⁴))), for t = 40 s ≈ 4 periods, with
``kernel_update = "lagrangian"`` and ``"updated"`` with ``update_interval`` 15 (SMSTEP default)
and 5. Checks: the Lagrangian dynamic-relaxation deflection equals the linear static solution of
the same discretisation within 0.5 % (geometric nonlinearity at 2.5 % deflection is < 0.1 %), and
each updated-reference run equals the Lagrangian one within 0.2 % (measured: 0.047 %, 0.033 %,
0.033 % since the stabilisation acts on the displacement since the last reset; 0.023 %, 0.024 % when
carried over resets).
"""
from __future__ import annotations

import numpy as np

from spgfem.providers import ForceProvider
from verification.harness import compare

TITLE = "SPG cantilever ablation: dynamic relaxation, Lagrangian vs updated reference (intervals 15, 5)"
QUICK = True
SOURCE = "SPG.md §4 (show that results do not depend on the reference-update interval in the elastic range)"


class NodalLoad(ForceProvider):
    """Constant applied nodal forces (N), booked as external work."""

    energy_kind = "external"

    def __init__(self, f, name="tip_load"):
        self.f_const = np.asarray(f, dtype=np.float64)
        self.name = name

    def add_forces(self, state, f):
        f += self.f_const


def relax(opts, m=20, t_end=40.0):
    from spgfem.integrator import Simulation, new_state
    from spgfem.providers import FixedComponents
    from spgfem.spg import SPGPart
    from spgfem.spg.particles import boundary_area_vectors, lattice_hex_mesh
    from verification.A5_cantilever import E, H, L, NU, P

    nx, ny = m + 1, m // 5 + 1
    X, cells = lattice_hex_mesh(nx, ny, ny, L, H, H, origin=(0.0, -H / 2, -H / 2))
    rho = 1000.0
    part = SPGPart(X, np.arange(X.shape[0]), cells, "hexahedron", {"model": "elastic", "RO": rho, "E": E, "PR": NU},
                   opts, name="beam")
    S = part.matrices()[0]
    Ab = boundary_area_vectors(X, cells, "hexahedron")
    tip = np.flatnonzero(np.isclose(X[:, 0], L))
    root = np.flatnonzero(np.isclose(X[:, 0], 0.0))
    wt = np.abs(Ab[tip, 0])
    wt /= wt.sum()
    q = np.zeros(X.shape[0])
    q[tip] = -P * wt
    f = np.zeros_like(X)
    f[:, 2] = S.T @ q
    I = H ** 4 / 12.0
    w1 = 1.875 ** 2 * np.sqrt(E * I / (rho * H * H * L ** 4))
    st = new_state(X)
    sim = Simulation(st, [part, NodalLoad(f)], [FixedComponents(root, (0, 1, 2), name="clamp")], tssfac=0.9,
                     damping=2.0 * w1)
    sim.run(end_time=t_end)
    u = S @ st.u  # RK field of the initial configuration evaluated at the particles
    return float(-(u[tip, 2] * wt).sum()), sim


def run(ctx):
    from spgfem.spg import SPGOptions
    from verification.A5_cantilever import tip_deflection

    static = tip_deflection(20)
    lag, sim = relax(SPGOptions())
    rows = [compare("A5_cantilever_update_interval", "dynamic relaxation (Lagrangian) vs linear static tip deflection, "
                    "h = L/20", lag, static, 0.005, unit="m", source=SOURCE,
                    note=f"{sim.steps_done} steps, energy balance error {sim.energies.balance_error():.2e}")]
    for k in (15, 5):
        upd, sim_u = relax(SPGOptions(kernel_update="updated", update_interval=k))
        rows.append(compare("A5_cantilever_update_interval", f"updated reference every {k} steps vs Lagrangian tip "
                            "deflection", upd, lag, 0.002, unit="m", source=SOURCE,
                            note=f"{sim_u.steps_done} steps"))
    return rows
