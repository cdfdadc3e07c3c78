"""C2 — a meshed root pulled past yield carries SIGY × area (VERIFICATION.md C2).

Specimen: a straight root of level 4 (d = 4 mm, primary paper Table 4: G = 223.85 MPa,
BULK = 485 MPa, SIGY = 14.3 MPa, ETAN = 0.65 MPa, ρ = 264.98 kg/m³; card
``materials.library.maize_root_level_4``, isotropic_plastic), length 16 mm, gmsh tetrahedra of size
1 mm (quick) / 0.6 mm (full). Boundary conditions: the base z = 0 is held in z (SPC) with two nodes
pinned laterally against rigid motion — lateral contraction is free, so the stress is uniaxial; the
top z = L is pulled at a prescribed velocity (ramped over 10 % of the run) to 2 × the yield strain,
slowly (run time 60 L/c), with light mass-proportional damping. The pull force is the sum of the
FEM part's internal force over the top nodes.

References (the root-reinforced-soil PFC2D paper's Table 1 compares simulated and theoretical
tensile strength, F = SIGY × A):
* yield force: the force at the knee (the first recorded step where every element is plastic) vs
  SIGY · A_cur, A_cur = V_cur / L_cur the mean cross-section of the deformed mesh at that instant
  (smaller than A₀ by the elastic Poisson contraction 2ν ε_y ≈ 1.5 %) — within 2 %;
* tensile strength: the maximum pull force vs SIGY · A₀, A₀ = V₀ / L the meshed cross-section —
  within 2 %; the nominal π d²/4 (larger than the polygonal mesh section) is reported in the note.
  After yield the force falls: with ETAN = 0.65 MPa ≪ SIGY the bar is past Considère's point
  (dσ/dε < σ) and necks, so the force at larger strain is NOT SIGY × mean area (measured −4.8 % at
  2 ε_y with the mean area) — the peak is the tensile strength the PFC2D paper's Table 1 compares.
"""
from __future__ import annotations

import numpy as np

from verification.harness import compare

TITLE = "FEM root in tension: yield force = SIGY × cross-section area (2 %)"
QUICK = True
SOURCE = ("root-reinforced-soil PFC2D paper Table 1 (tensile strength = yield stress × area); "
          "card: primary paper Table 4, root level 4")


def pull_root(h: float, d: float = 4e-3, L: float = 16e-3, strain_end_factor: float = 2.0):
    import materials.library as lib
    from spgfem.fem import FEMPart
    from spgfem.fem.meshes import cylinder_tets
    from spgfem.integrator import Simulation, new_state
    from spgfem.providers import FixedComponents, PrescribedVelocity

    card = lib.load("maize_root_level_4")
    X, T = cylinder_tets(d / 2, L, h)
    part = FEMPart(X, T, "tetra", card, name="root")
    K, G = card["BULK"], card["G"]
    E = 9 * K * G / (3 * K + G)
    eps_y = card["SIGY"] / E
    top = np.flatnonzero(X[:, 2] > L - 1e-9)
    base = np.flatnonzero(X[:, 2] < 1e-9)
    # two base nodes pinned against rigid translation/rotation: the centre-most and one off-axis
    r = np.hypot(X[base, 0], X[base, 1])
    c0 = base[np.argmin(r)]
    c1 = base[np.argmax(r)]
    T_run = 60.0 * L / part.c_wave
    delta = strain_end_factor * eps_y * L
    v = delta / (0.95 * T_run)  # ramp over the first 10 %: mean speed 0.95 v
    st = new_state(X)
    cons = [FixedComponents(base, (2,), name="base_z"), FixedComponents(np.array([c0]), (0, 1), name="pin"),
            FixedComponents(np.array([c1]), (0,) if abs(X[c1, 1]) > abs(X[c1, 0]) else (1,), name="pin2"),
            PrescribedVelocity(top, (None, None, v), rise_time=0.1 * T_run, name="pull")]
    # light damping: a few % of critical for the first axial mode ω₁ = π c / (2L)
    w1 = np.pi * np.sqrt(E / card["RO"]) / (2 * L)
    sim = Simulation(st, [part], cons, tssfac=0.9, damping=0.1 * w1)
    ts, Fs, plastic_all, vols, lens = [], [], [], [], []
    fk = sim.f_k[0]

    def record(s):
        ts.append(s.state.t)
        Fs.append(-float(fk[top, 2].sum()))
        plastic_all.append(bool(np.all(part.hist[:, 0] > 0.0)))
        vols.append(float(part.vol.sum()))
        lens.append(L + float(s.state.u[top, 2].mean()))

    sim.run(end_time=T_run, callback=record, callback_every=5)
    stretch = st.u[top, 2].mean() / L
    return dict(part=part, X=X, T=T, L=L, d=d, E=E, eps_y=eps_y, card=card, t=np.array(ts), F=np.array(Fs),
                plastic_all=np.array(plastic_all), vol=np.array(vols), length=np.array(lens), stretch_end=stretch,
                v=v, T_run=T_run, state=st, top=top)


def run(ctx):
    from spgfem.fem.threads import limited_threads

    with limited_threads(1):  # small models: one thread (see spgfem.fem.threads)
        return _run(ctx)


def _run(ctx):
    h = 1.0e-3 if ctx.quick else 0.6e-3
    res = pull_root(h)
    part, L, card = res["part"], res["L"], res["card"]
    A0 = part.V0.sum() / L
    A_nom = np.pi * res["d"] ** 2 / 4
    knee = np.flatnonzero(res["plastic_all"])
    k = int(knee[0]) if knee.size else -1
    F_knee = float(res["F"][k]) if knee.size else float("nan")
    A_knee = float(res["vol"][k] / res["length"][k])
    F_max = float(res["F"].max())
    plots = []
    try:
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(5, 3.5))
        # end displacement history from the prescribed motion
        t = res["t"]
        ramp = 0.1 * res["T_run"]
        disp = np.where(t < ramp, 0.5 * res["v"] * t ** 2 / ramp, res["v"] * (t - 0.5 * ramp))
        ax.plot(disp / L * 100, res["F"], label="spgfem FEM root (level 4)")
        ax.axhline(card["SIGY"] * A0, color="k", ls="--", label="SIGY × A0 (meshed section)")
        ax.set_xlabel("nominal strain (%)")
        ax.set_ylabel("pull force (N)")
        ax.legend()
        fig.tight_layout()
        p = ctx.plot_path("C2_root_tension.png")
        fig.savefig(p, dpi=120)
        plt.close(fig)
        plots.append(str(p))
    except Exception:  # plotting must not decide the verification
        plots = []
    note = (f"h = {h * 1e3:g} mm, {part.n_el} tets; A0 meshed = {A0 * 1e6:.4f} mm², nominal πd²/4 = "
            f"{A_nom * 1e6:.4f} mm² (SIGY·A_nom = {card['SIGY'] * A_nom:.3f} N)")
    return [
        compare("C2_root_tension", "force at yield (first step with every element plastic) vs SIGY·A_current",
                F_knee, card["SIGY"] * A_knee, 0.02, unit="N", source=SOURCE, plots=plots,
                note=f"A_current = V/L of the deformed mesh = {A_knee * 1e6:.4f} mm² (elastic Poisson contraction)"),
        compare("C2_root_tension", "maximum pull force (tensile strength) vs SIGY·A0", F_max, card["SIGY"] * A0,
                0.02, unit="N", source=SOURCE, note=note, plots=plots),
    ]
