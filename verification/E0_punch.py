"""E0 — rigid flat punch on a laterally constrained elastic column (rigid-tool contact check).

Set-up: an SPG column W × W × H (elastic, E = 1 MPa, ν = 0.3, ρ = 1000 kg/m³, VCI), bottom fixed,
sides on rollers (SPC of the normal component), pushed by a rigid box tool (:class:`RigidTool`,
box SDF) that covers the whole top face. The tool starts 1 mm above the column, moves down with a
trapezoidal velocity table to a total travel of gap + δ (δ = 1 mm, ε = δ/H = 0.5 %) and holds; the
column relaxes under mass-proportional damping α = 2ω₁ (ω₁ = πc/(2H)).

Analytic reference (uniaxial strain, laterally constrained column): σ_zz = M ε_zz,
M = K + 4G/3. The elastic models are hypoelastic with the Jaumann rate, which under uniaxial strain
(no spin) integrates to the logarithmic strain: σ_zz = M ln λ, λ = 1 − u_top/H, so the punch force is
F = M·A·|ln(1 − u_top/H)| (the linear M·A·u_top/H differs by u_top/(2H) ≈ 0.05–0.25 % here, shown
in the notes); for a rigid punch behind penalty springs k_i in series, F = M·A·|ln(1 − (δ − F/Σk)/H)|.

Rows: (1) LS-DYNA default penalty SFS = 1: F vs M·A·ū_top/H, ū_top the mean top displacement;
(2) SFS = 100 (near-rigid punch): the same; (3) SFS = 100: F vs the series-spring formula with the
tool travel δ; (4) global equilibrium: tool reaction = base reaction of the column; (5) energy
balance of the integrator; (6, 7) the same column as trilinear FEM hexahedra (:class:`FEMPart`, exact
for uniaxial strain) with the mass-proportional penalty only (SLSFAC → 1e-6): k_i = 0.05 m_i/Δt² is
proportional to each top node's tributary area, so the traction is uniform, the top stays flat and
F must equal M·A·|ln(1 − u_top/H)| to the relaxation error (measured 1.9e-11).

Finding (penalty): LS-DYNA's SLSFAC term k ∝ K V^{1/3} is NOT proportional to a node's tributary
area (face corner/edge/interior nodes of a hex face get k ratios 0.5 : 0.63 : 0.79 of an interior
node's where the area ratios are 0.25 : 0.5 : 1), so on coarse meshes a flat punch presses
corners and edges harder: on the 3×3×6 FEM column the default SFS = 1 gives a top spread of 23 %
and F 3.7 % below the uniaxial value (6×6×12: 17.6 % and 1.7 %).

Measured deviations come from the SPG discretisation, not the contact: on this coarse column the
SPG nodal forces of a linear field are not area-proportional (top-face corner/edge/interior nodal
forces 0.315/0.528/0.879 of M ε h² instead of 0.25/0.5/1, interior residual 3.5 %), and the SLSFAC
penalty k ∝ V^{1/3} is not area-proportional either, so the top face is not exactly flat; both
effects shrink as SFS grows (the punch imposes a flat top).

Finding (for the SPG core): with ``integration = "vci"`` the SPG internal forces do not sum to zero
(Σ_I f_I,z = 0.068 N = 0.34 % of the punch load on the 3×3×6 column), because the VCI test gradient
∇̂Ψ = ∇Ψ + ξΨ gives Σ_I ∇̂Ψ_I = ξ ≠ 0: VCI does not conserve linear momentum. DNI does (1e-15), so
the equilibrium row (tool reaction = base reaction) uses DNI.
"""
from __future__ import annotations

import numpy as np

from verification import harness

TITLE = "Rigid flat punch on a laterally constrained SPG column: force vs M·A·u/H (contact + penalty)"
QUICK = True
SOURCE = "analytic: uniaxial strain σ = (K + 4G/3) ε of a laterally constrained column"

E, NU, RHO = 1.0e6, 0.3, 1000.0
W, H = 0.1, 0.2
GAP0, DELTA = 1.0e-3, 1.0e-3


def punch_column(divisions=(3, 3, 6), sfs=1.0, slsfac=0.1, travel_time=0.1, end_time=0.4, integration="vci",
                 damping=None, body="spg"):
    """Run the punch; returns a dict with the force, displacements, reference values, the sampled
    ``curve`` (tool travel, force, kinetic energy, internal energy) and the run. ``damping`` α (1/s)
    defaults to 2ω₁."""
    from spgfem.contact import RigidTool, box_sdf, group_from_spg
    from spgfem.integrator import Simulation, new_state
    from spgfem.model import Model, box_mesh
    from spgfem.providers import FixedComponents
    from spgfem.spg import SPGOptions, SPGPart

    X, cells, faces = box_mesh((W, W, H), divisions)
    card = {"model": "elastic", "RO": RHO, "E": E, "PR": NU}
    m = Model.from_arrays(X, {"col": dict(kind=body, cell_type="hexahedron", cells=cells, material=card)},
                          face_sets=faces)
    part = m.parts["col"]
    if body == "spg":
        spg = SPGPart(m.X, part.node_ids, part.cells, "hexahedron", part.material,
                      options=SPGOptions(integration=integration), name="col")
        group = group_from_spg(spg, sfs=sfs)
    else:
        from spgfem.contact import group_from_model
        from spgfem.fem import FEMPart

        spg = FEMPart(m.X, part, name="col")
        group = group_from_model(m, "col", sfs=sfs)
    K = E / (3 * (1 - 2 * NU))
    M = K + 4.0 * E / (2 * (1 + NU)) / 3.0
    c = np.sqrt(M / RHO)
    h = W / divisions[0]
    sdf = box_sdf((-0.5 * W, -0.5 * W, H + GAP0), (1.5 * W, 1.5 * W, H + GAP0 + 0.5 * W), h / 3)
    ramp = 0.1 * travel_time
    vmax = (GAP0 + DELTA) / (travel_time - ramp)
    tt = np.array([0.0, ramp, travel_time - ramp, travel_time, travel_time + 1.0])
    vv = np.zeros((5, 3))
    vv[1:3, 2] = -vmax
    tool = RigidTool(sdf, [group], velocity=(tt, vv), slsfac=slsfac, name="punch")
    ns = m.node_sets
    cons = [FixedComponents(ns["zmin"], (0, 1, 2), name="base"),
            FixedComponents(np.union1d(ns["xmin"], ns["xmax"]), (0,), name="x_rollers"),
            FixedComponents(np.union1d(ns["ymin"], ns["ymax"]), (1,), name="y_rollers")]
    st = new_state(m.X)
    alpha = 2.0 * np.pi * c / (2.0 * H) if damping is None else damping
    sim = Simulation(st, [spg, tool], cons, damping=alpha)
    curve = []
    sim.run(end_time=end_time, callback=lambda s: curve.append((-tool.history()["disp_z"],
                                                                tool.history()["force_z"],
                                                                s.energies.kinetic, s.energies.internal)),
            callback_every=5)
    hist = tool.history()
    top = ns["zmax"]
    u_top = -st.u[top, 2]
    F = hist["force_z"]
    base = ns["zmin"]
    f_spg = sim.f_k[0]
    R_base = -float(f_spg[base, 2].sum())
    ksum = float(tool.k[np.isin(tool.ids, top)].sum())
    A = W * W
    F_log = M * A * float(-np.log(1.0 - u_top.mean() / H))
    # rigid punch behind penalty springs: F = M A |ln(1 − (δ − F/Σk)/H)|, root in (0, δ Σk)
    from scipy.optimize import brentq

    Fs = brentq(lambda F: F + M * A * np.log(1.0 - (DELTA - F / ksum) / H), 0.0, DELTA * ksum, xtol=1e-14)
    return {"F": F, "u_top_mean": float(u_top.mean()), "u_top_spread": float(np.ptp(u_top) / u_top.mean()),
            "F_ref_mean": F_log, "F_ref_linear": M * A * float(u_top.mean()) / H,
            "F_ref_series": Fs, "F_rigid": M * A * float(-np.log(1.0 - DELTA / H)), "R_base": R_base,
            "balance": sim.energies.balance_error(),
            "kinetic": sim.energies.kinetic, "internal": sim.energies.internal, "steps": st.step,
            "curve": np.array(curve), "M": M, "tool": tool, "sim": sim}


def run(ctx):
    div = (3, 3, 6) if ctx.quick else (6, 6, 12)
    case = "E0_punch"
    a = punch_column(div, sfs=1.0)
    b = punch_column(div, sfs=100.0)
    d = punch_column(div, sfs=1.0, integration="dni")
    plot = ctx.plot_path("E0_punch_force.png")
    try:
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(5, 3.5))
        for r, lab in ((a, "SFS = 1"), (b, "SFS = 100")):
            cv = r["curve"]
            line, = ax.plot(cv[:, 0] * 1e3, cv[:, 1], lw=1, label=f"spgfem, {lab} (loading: damped, dynamic)")
            ax.plot([(GAP0 + DELTA) * 1e3], [r["F"]], "o", color=line.get_color(),
                    label=f"static, {lab}: {r['F']:.3g} N (ref. {r['F_ref_series'] if lab.endswith('100') else r['F_ref_mean']:.3g} N)")
        dd = np.linspace(GAP0, GAP0 + DELTA, 20)
        ax.plot(dd * 1e3, a["M"] * W * W * -np.log(1 - (dd - GAP0) / H), "k--", label="rigid punch M·A·|ln(1 − δ/H)|")
        ax.set_xlabel("tool travel (mm)")
        ax.set_ylabel("punch force (N)")
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(plot, dpi=110)
        plt.close(fig)
        plots = [plot.name]
    except Exception:  # plotting is not the check
        plots = []
    fm = punch_column(div, slsfac=1e-6, body="fem")
    fd = punch_column(div, sfs=1.0, body="fem")
    note = f"{div[0]}x{div[1]}x{div[2]} cells, steps {a['steps']}/{b['steps']}"
    lin = "linear-strain reference M·A·ū/H would give"
    return [
        harness.compare(case, "SPG: F vs M·A·|ln(1 − ū_top/H)|, SFS = 1", a["F"], a["F_ref_mean"], 0.02, unit="N",
                        source=SOURCE, plots=plots,
                        note=note + f"; top spread {a['u_top_spread']:.2%}; {lin} {a['F'] / a['F_ref_linear'] - 1:+.3%}"),
        harness.compare(case, "SPG: F vs M·A·|ln(1 − ū_top/H)|, SFS = 100", b["F"], b["F_ref_mean"], 0.005, unit="N",
                        source=SOURCE, plots=plots,
                        note=f"top spread {b['u_top_spread']:.2%}; {lin} {b['F'] / b['F_ref_linear'] - 1:+.3%}"),
        harness.compare(case, "SPG: F vs rigid punch behind penalty springs, SFS = 100", b["F"], b["F_ref_series"],
                        0.005, unit="N", source=SOURCE,
                        note=f"F = M·A·|ln(1 − (δ − F/Σk)/H)|; rigid-punch limit {b['F_rigid']:.4g} N"),
        harness.compare(case, "tool reaction = base reaction (SPG, SFS = 1, DNI)", d["F"], d["R_base"], 1e-6,
                        unit="N", source="static equilibrium",
                        note=f"with VCI the SPG forces do not sum to zero: base reaction {a['R_base']:.5g} N "
                             f"vs tool {a['F']:.5g} N"),
        harness.compare(case, "energy balance error (SPG, SFS = 100)", b["balance"], 0.0, 1e-9, relative=False,
                        source="exact discrete balance of the integrator"),
        harness.compare(case, "FEM hex: F vs M·A·|ln(1 − ū_top/H)|, mass-proportional penalty", fm["F"],
                        fm["F_ref_mean"], 1e-8, unit="N", source=SOURCE,
                        note=f"SLSFAC = 1e-6: k = 0.05 m/Δt², ∝ tributary area on a hex face, so the traction "
                             f"is uniform; default SFS = 1 (k ∝ V^(1/3)) gives {fd['F'] / fd['F_ref_mean'] - 1:+.2%} "
                             f"with top spread {fd['u_top_spread']:.1%}"),
        harness.compare(case, "FEM hex: top-face displacement spread, mass-proportional penalty",
                        fm["u_top_spread"], 1e-12, 0.0, mode="le", source="uniform traction on a uniaxial column"),
    ]
