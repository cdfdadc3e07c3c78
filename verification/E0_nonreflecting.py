"""E0 — a plane P-wave leaving an SPG bar through Lysmer–Kuhlemeyer non-reflecting ends.

Set-up: an SPG bar 50 mm × 50 mm × 1 m (elastic E = 1 MPa, ν = 0.3, ρ = 1000 kg/m³, 2 × 2 × 40
cells, lateral faces on rollers so that the motion is 1-D: c_p = √((K + 4G/3)/ρ)). At t = 0 a smooth
axial velocity bump v_z = v₀ cos²(π(z − L/2)/w), |z − L/2| < w/2, w = 0.2 m (8 particle spacings),
splits into two P pulses that run to the ends. Both end faces carry :class:`NonReflecting` dashpots
(ρc_p normal, ρc_s tangential). At t = 0.9 L/c_p, after both pulses have reached the ends and any
reflection would still be inside the bar, the energy left in the bar (kinetic + internal) divided
by the initial kinetic energy is the reflected energy fraction.

Reference: the brief's acceptance bound, reflected energy < 10 % (an exact LK boundary absorbs a
normally incident plane wave completely in the continuum). Control row: the same bar with free
ends keeps its energy (the row checks that the measurement can fail: retained ≥ 0.9).
Measured (P): 5.4 % left at 40 cells (quick), 2.0 % at 80 cells, 0.38 % at 40 cells with w = 0.4 m —
what stays is the dispersed high-frequency tail of the discrete pulse, still in transit at 0.9 L/c
(at 1.5 L/c: 2.9 % and 0.54 %), so the LK boundary itself reflects less. S wave: 3.4 % (40 cells),
0.19 % (80 cells).
The same with a shear pulse (v_x bump, y and z fixed everywhere: a 1-D S wave at c_s) checks the
tangential ρc_s dashpots. Energy accounting: the absorbed energy booked as "boundary" must match the lost bar energy
(integrator balance error).
"""
from __future__ import annotations

import numpy as np

from verification import harness

TITLE = "P-wave through Lysmer-Kuhlemeyer non-reflecting ends of an SPG bar: reflected energy < 10 %"
QUICK = True
SOURCE = "Lysmer & Kuhlemeyer (1969); acceptance bound of issue 7 (reflected energy < 10 %)"

E, NU, RHO = 1.0e6, 0.3, 1000.0
A_SIDE, L = 0.05, 1.0


def bar_run(absorbing=True, n_cells=40, width=0.2, v0=1e-3, t_factor=0.9, wave="P"):
    """P wave: axial velocity bump, lateral faces on rollers. S wave: velocity bump in x, y and z of
    every node fixed (a 1-D shear wave u_x(z, t), speed c_s), absorbed by the tangential dashpots."""
    from spgfem.boundaries import NonReflecting
    from spgfem.integrator import Simulation, new_state
    from spgfem.model import Model, box_mesh
    from spgfem.providers import FixedComponents
    from spgfem.spg import SPGPart

    X, cells, faces = box_mesh((A_SIDE, A_SIDE, L), (2, 2, n_cells))
    card = {"model": "elastic", "RO": RHO, "E": E, "PR": NU}
    m = Model.from_arrays(X, {"bar": dict(kind="spg", cell_type="hexahedron", cells=cells, material=card)},
                          face_sets=faces)
    p = m.parts["bar"]
    spg = SPGPart(m.X, p.node_ids, p.cells, "hexahedron", p.material, name="bar")
    provs = [spg]
    centre = np.array([0.5 * A_SIDE, 0.5 * A_SIDE, 0.5 * L])
    if absorbing:
        for f in ("zmin", "zmax"):
            ct, conn = m.face_sets[f]
            provs.append(NonReflecting.from_card(m.X, ct, conn, p.material, inside_point=centre, name=f"nrb_{f}"))
    ns = m.node_sets
    if wave == "P":
        cons = [FixedComponents(np.union1d(ns["xmin"], ns["xmax"]), (0,)),
                FixedComponents(np.union1d(ns["ymin"], ns["ymax"]), (1,))]
        comp = 2
        cp = np.sqrt((spg.K_bulk + 4 * spg.G_shear / 3) / RHO)
    else:
        cons = [FixedComponents(np.arange(m.n_nodes), (1, 2))]
        comp = 0
        cp = np.sqrt(spg.G_shear / RHO)
    st = new_state(m.X)
    xi = (m.X[:, 2] - 0.5 * L) / width
    st.v[:, comp] = np.where(np.abs(xi) < 0.5, v0 * np.cos(np.pi * xi) ** 2, 0.0)
    sim = Simulation(st, provs, cons)
    e0 = sim.energies.kinetic
    sim.run(end_time=t_factor * L / cp)
    E_ = sim.energies
    left = (E_.kinetic + E_.internal) / e0
    return {"fraction": float(left), "absorbed": float(-E_.boundary / e0), "balance": E_.balance_error(),
            "steps": st.step, "cp": cp}


def run(ctx):
    case = "E0_nonreflecting"
    n = 40 if ctx.quick else 80
    a = bar_run(True, n_cells=n)
    b = bar_run(False, n_cells=n)
    c = bar_run(True, n_cells=n, wave="S")
    return [
        harness.compare(case, "reflected energy fraction, LK ends", a["fraction"], 0.10, 0.0, mode="le",
                        source=SOURCE, note=f"absorbed {a['absorbed']:.4f} of E0, {a['steps']} steps"),
        harness.compare(case, "reflected energy fraction, S wave, LK ends", c["fraction"], 0.10, 0.0, mode="le",
                        source=SOURCE, note=f"absorbed {c['absorbed']:.4f} of E0 by the ρc_s dashpots"),
        harness.compare(case, "retained energy fraction, free ends (control)", b["fraction"], 0.9, 0.0,
                        mode="ge", source="energy conservation"),
        harness.compare(case, "energy balance error with LK ends", a["balance"], 0.0, 1e-9, relative=False,
                        source="exact discrete balance of the integrator"),
    ]
