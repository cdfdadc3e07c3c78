"""E0 — elastic block on an inclined rigid plane under gravity: the Coulomb friction cone.

Set-up: an SPG cube (side 40 mm, elastic E = 10 MPa, ν = 0.3, ρ = 2000 kg/m³) rests with its bottom
face on a rigid plane tool inclined at α (plane SDF, normal n = (sin α, 0, cos α), downhill
s = (cos α, 0, −sin α)), under gravity g = 9.80665 m/s² (:class:`spgfem.boundaries.Gravity`).
Contact: LS-DYNA default penalty, VDC = 20 % (damps the normal bounce of the first contact).

Analytic reference (rigid block, Coulomb friction): the block sticks when tan α ≤ μ_s; otherwise
its centre of mass slides with a = g (sin α − μ cos α); with the velocity-dependent coefficient
μ(v) = FD + (FS − FD) e^{−DC v} the acceleration at velocity v is a(v) = g (sin α − μ(v) cos α).

Rows: (1) α = 30°, μ = 0.3: fitted CoM acceleration along s vs g(sin α − μ cos α);
(2) α = 10° < atan 0.3: slip of the CoM over the run relative to the frictionless distance
½ g sin α T² (≤ 1e-3 = sticking; the slip happens while the block lands, when the normal force
is momentarily small) and (2b) the CoM motion after the landing, which must stay below the
elastic deflection of the tangential contact springs M g sin α / Σk (no creep); (3) α = 30°,
FS = 0.5, FD = 0.2, DC = 10 s/m: the largest relative error of the measured a(v) (5-sample
windows) against g (sin α − μ(v) cos α) after the landing transient (t ≥ 0.075 s).
"""
from __future__ import annotations

import numpy as np

from verification import harness

TITLE = "Block on an inclined rigid plane: sticks below tan α = μ, slides with a = g(sin α − μ cos α)"
QUICK = True
SOURCE = "analytic: rigid block on an incline with Coulomb friction"

E, NU, RHO, L = 1.0e7, 0.3, 2000.0, 0.04
G = 9.80665
T_SETTLE = 0.075
"""End of the landing transient (s): the block starts with zero normal force and bounces once
before VDC damps it; a(v) and the creep are evaluated after it."""


def incline_run(alpha_deg, fs, fd=None, dc=0.0, end_time=0.3, divisions=2, vdc=20.0, sample_every=10):
    """Returns (t, CoM displacement along s, CoM velocity along s) sampled every ``sample_every`` steps."""
    from spgfem.boundaries import Gravity
    from spgfem.contact import RigidTool, group_from_spg, plane_sdf
    from spgfem.integrator import Simulation, new_state
    from spgfem.model import Model, box_mesh
    from spgfem.spg import SPGPart

    a = np.radians(alpha_deg)
    s = np.array([np.cos(a), 0.0, -np.sin(a)])
    n = np.array([np.sin(a), 0.0, np.cos(a)])
    R = np.column_stack([s, [0.0, 1.0, 0.0], n])
    X0, cells, _ = box_mesh((L, L, L), (divisions,) * 3)
    X = X0 @ R.T
    card = {"model": "elastic", "RO": RHO, "E": E, "PR": NU}
    m = Model.from_arrays(X, {"block": dict(kind="spg", cell_type="hexahedron", cells=cells, material=card)})
    p = m.parts["block"]
    spg = SPGPart(m.X, p.node_ids, p.cells, "hexahedron", p.material, name="block")
    reach = 0.5 * G * np.sin(a) * end_time ** 2 + 2 * L
    lo = np.array([-L, -L, -reach * np.sin(a) - 2 * L])
    hi = np.array([reach + L, 2 * L, 2 * L])
    tool = RigidTool(plane_sdf((0, 0, 0), n, lo, hi, L / 4),
                     [group_from_spg(spg, fs=fs, fd=fd, dc=dc, vdc=vdc)], name="incline")
    st = new_state(m.X)
    sim = Simulation(st, [spg, tool, Gravity((0.0, 0.0, -G))])
    mass = st.mass
    mtot = mass.sum()
    rows = []

    def rec(sm):
        xc = (mass[:, None] * sm.state.u).sum(axis=0) / mtot
        vc = (mass[:, None] * sm.state.v).sum(axis=0) / mtot
        rows.append((sm.state.t, xc @ s, vc @ s))

    sim.run(end_time=end_time, callback=rec, callback_every=sample_every)
    out = np.array(rows)
    return out[:, 0], out[:, 1], out[:, 2], sim


def run(ctx):
    case = "E0_friction"
    T = 0.3
    # (1) sliding, constant mu
    mu = 0.3
    t, x, v, _ = incline_run(30.0, mu, end_time=T)
    sel = t >= 0.5 * T
    a_fit = np.polyfit(t[sel], v[sel], 1)[0]
    a_ref = G * (np.sin(np.radians(30)) - mu * np.cos(np.radians(30)))
    # (2) sticking
    t2, x2, v2, sim2 = incline_run(10.0, mu, end_time=T)
    tool2 = sim2.providers[1]
    inside = tool2.contact_mask()
    mblock = float(sim2.state.mass.sum())
    d_spring = mblock * G * np.sin(np.radians(10)) / float(tool2.k[inside].sum())
    free = 0.5 * G * np.sin(np.radians(10)) * T ** 2
    slip = abs(x2[-1]) / free
    creep = abs(x2[-1] - x2[np.searchsorted(t2, T_SETTLE)]) / free
    # (3) velocity-dependent mu
    FS, FD, DC = 0.5, 0.2, 10.0
    t3, x3, v3, _ = incline_run(30.0, FS, fd=FD, dc=DC, end_time=T)
    vm = 0.5 * (v3[1:] + v3[:-1])
    am = np.diff(v3) / np.diff(t3)
    k = 5  # windows of 5 samples smooth the elastic ringing of the block
    am_w = np.convolve(am, np.ones(k) / k, mode="valid")
    vm_w = np.convolve(vm, np.ones(k) / k, mode="valid")
    tm_w = np.convolve(0.5 * (t3[1:] + t3[:-1]), np.ones(k) / k, mode="valid")
    keep = tm_w >= T_SETTLE
    a_of_v = G * (np.sin(np.radians(30)) - (FD + (FS - FD) * np.exp(-DC * vm_w)) * np.cos(np.radians(30)))
    err3 = float(np.max(np.abs(am_w[keep] - a_of_v[keep]) / np.abs(a_of_v[keep]))) if keep.any() else np.inf
    plot = ctx.plot_path("E0_friction.png")
    plots = []
    try:
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(1, 2, figsize=(8, 3.2))
        ax[0].plot(t, v, label="α = 30°, μ = 0.3")
        ax[0].plot(t, a_ref * (t - t[sel][0]) + v[sel][0], "k--", lw=0.8, label="a = g(sin α − μ cos α)")
        ax[0].plot(t2, v2, label="α = 10° (sticks)")
        ax[0].set_xlabel("t (s)")
        ax[0].set_ylabel("CoM velocity along slope (m/s)")
        ax[0].legend(fontsize=7)
        ax[1].plot(vm_w, am_w, ".", ms=3, label="measured")
        vv = np.linspace(0, max(vm_w.max(), 0.1), 50)
        ax[1].plot(vv, G * (np.sin(np.radians(30)) - (FD + (FS - FD) * np.exp(-DC * vv)) * np.cos(np.radians(30))),
                   "k--", label="g(sin α − μ(v) cos α)")
        ax[1].set_xlabel("v (m/s)")
        ax[1].set_ylabel("a (m/s²)")
        ax[1].legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(plot, dpi=110)
        plt.close(fig)
        plots = [plot.name]
    except Exception:
        pass
    return [
        harness.compare(case, "sliding acceleration, α = 30°, μ = 0.3", a_fit, a_ref, 0.01, unit="m/s^2",
                        source=SOURCE, plots=plots),
        harness.compare(case, "stick slip / frictionless distance, α = 10°, μ = 0.3", slip, 1e-3, 0.0,
                        source=SOURCE, mode="le", note=f"frictionless distance {free:.4g} m"),
        harness.compare(case, "stick creep after landing / frictionless distance, α = 10°", creep,
                        d_spring / free, 0.0, source=SOURCE, mode="le",
                        note=f"t ≥ {T_SETTLE} s; bound = tangential spring deflection M g sin α / Σk = "
                             f"{d_spring:.3g} m"),
        harness.compare(case, "max |a(v) − g(sin α − μ(v) cos α)| / a(v), FS 0.5 FD 0.2 DC 10", err3, 0.02, 0.0,
                        source=SOURCE, mode="le", plots=plots),
    ]
