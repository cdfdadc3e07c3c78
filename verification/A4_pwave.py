"""A4: 1D P-wave in a long bar with the lateral DOFs constrained (VERIFICATION.md A.4).

Bar 1.0 m × 2h × 2h (h = L/200, 201 × 3 × 3 particles), elastic (E = 1e7 Pa, ν = 0.3,
ρ = 1800 kg/m³), lateral velocity components of all particles fixed (uniaxial strain), end x = 0
driven with v_x = v₀ ramped over t_r = 20 h / c_p; explicit central differences
(:class:`spgfem.integrator.Simulation`, TSSFAC 0.9) with the SPG part.
Arrival time at x = 3L/4 = the time the particle velocity there first reaches v₀/2 (linear
interpolation between steps) minus t_r/2 (when the drive reaches v₀/2); reference
(3L/4) / c_p, c_p = √((K + 4G/3)/ρ); tolerance 1 %.
"""
from __future__ import annotations

import numpy as np

from verification.harness import compare

TITLE = "SPG explicit dynamics: 1D P-wave arrival time at 3/4 of a laterally constrained bar"
QUICK = True
SOURCE = "VERIFICATION.md A.4; c_p = √((K + 4G/3)/ρ)"
E, NU, RHO = 1.0e7, 0.3, 1800.0


def simulate(m=200, options=None):
    from spgfem.integrator import Simulation, new_state
    from spgfem.providers import FixedComponents, PrescribedVelocity
    from spgfem.spg import SPGOptions, SPGPart
    from spgfem.spg.particles import lattice_hex_mesh

    L = 1.0
    h = L / m
    X, cells = lattice_hex_mesh(m + 1, 3, 3, L, 2 * h, 2 * h)
    card = {"model": "elastic", "RO": RHO, "E": E, "PR": NU}
    part = SPGPart(X, np.arange(X.shape[0]), cells, "hexahedron", card, options or SPGOptions(), name="bar")
    cp = np.sqrt(part.C / RHO)
    v0 = 1e-3
    tr = 20.0 * h / cp
    left = np.flatnonzero(np.isclose(X[:, 0], 0.0))
    ix = int(round(0.75 * m))
    probe = np.flatnonzero(np.isclose(X[:, 0], ix * h))
    st = new_state(X)
    cons = [FixedComponents(np.arange(X.shape[0]), (1, 2), name="lateral"),
            PrescribedVelocity(left, (v0, None, None), rise_time=tr, name="drive")]
    sim = Simulation(st, [part], cons, tssfac=0.9)
    t_end = 0.9 * L / cp + tr
    ts, vs = [0.0], [0.0]

    def cb(s):
        if s.state.step == 0:
            return
        ts.append(s.state.t - 0.5 * s.dt_last)   # v is at t − Δt/2
        vs.append(float(s.state.v[probe, 0].mean()))

    sim.run(end_time=t_end, callback=cb, callback_every=1)
    ts, vs = np.array(ts), np.array(vs)
    k = int(np.argmax(vs >= 0.5 * v0))
    t_half = ts[k - 1] + (0.5 * v0 - vs[k - 1]) * (ts[k] - ts[k - 1]) / (vs[k] - vs[k - 1])
    t_arr = t_half - 0.5 * tr
    return t_arr, ix * h / cp, ts, vs, v0, tr, sim


def run(ctx):
    t_arr, t_ref, ts, vs, v0, tr, sim = simulate()
    plots = []
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6, 4))
        ax.plot(ts * 1e3, vs / v0, label="SPG particle velocity at x = 3L/4")
        ax.axvline((t_ref + 0.5 * tr) * 1e3, color="k", ls="--", label="reference (3L/4)/c_p + t_r/2")
        ax.axhline(0.5, color="0.6", lw=0.8)
        ax.set_xlabel("t (ms)")
        ax.set_ylabel("v_x / v₀")
        ax.legend()
        fig.tight_layout()
        p = ctx.plot_path("A4_pwave.png")
        fig.savefig(p, dpi=90)
        plt.close(fig)
        plots = [str(p)]
    except Exception:
        pass
    return [compare("A4_pwave", "P-wave arrival time at x = 3L/4", t_arr, t_ref, 0.01, unit="s", source=SOURCE,
                    plots=plots, note=f"{sim.steps_done} steps, Δt = {sim.dt:.4g} s, energy balance error "
                                      f"{sim.energies.balance_error():.2e}")]
