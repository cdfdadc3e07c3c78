"""LAB_direct_shear — the direct shear box rig recovers the Mohr–Coulomb c and φ of its card (5 %).

Rig: :mod:`spgfem.lab.direct_shear` (61.8 mm × 20 mm ring, SPG particles, kinematic box halves,
constant normal stress by a rigid plate under dead load, lower box moved at constant speed). Card:
``mohr_coulomb`` c = 10 kPa, φ = ψ = 30° (VERIFICATION.md B3's example card). With associated flow
(ψ = φ) the horizontal plane of the box is the failure plane, τ_f = c + σ_n tanφ (Davis 1968; for
ψ < φ the box measures tanφ* = sinφ cosψ/(1 − sinφ sinψ), see the rig's docstring).

Rows:

1. **The issue's check** — a soil with σ_n/G ≤ 0.6 % (G = 50 MPa, no displacement-smoothing
   stabilisation: with η > 0 the penalty adds a shear offset ∝ η·G, +2.5 kPa at η = 0.005, G = 50 MPa),
   1.5 mm stroke (the peak is reached by 0.5 mm): fitted c and φ vs the card (5 %). This is the regime
   where τ_f = c + σ_n tanφ is what a shear box measures.
2. **The rig's default card** (G = 5 MPa, a soft soil: σ_n/G up to 6 %) and default options: the fitted
   φ vs the card (5 %) and each peak τ vs c + σ_n tanφ (5 %).
3. **The same soft card against the finite-strain continuum solution of the same rig**: the rig solved
   with FEM hexahedra on the same grid (:func:`fem_box_peaks`: updated-Lagrangian, 2×2×2 Gauss points,
   the rig's box halves, plate, load, damping and schedule), fitted c and φ of the SPG run vs those of
   the FEM run (5 %), SPG on a grid with a finer z spacing (quick 8 × 9, full 16 × 11 cells).

Why the soft card's c is compared with the FEM solution and not with the card (evidence, measured
2026-12-14 at σ_n = 300 kPa, 16 × 5 cells unless said): in a soft specimen the shear box itself does
not measure c + σ_n tanφ. The FEM solution of the rig, converged (peak −1.37 % of c + σ_n tanφ at
16 × 5, −1.32 % at 16 × 9, −1.45 % at 24 × 7 cells; tetrahedra −1.06 %), reads low by an amount that
grows with σ_n/G (−0.04, −0.28, −0.78, −1.37 % at 50, 100, 200, 300 kPa), so its fitted line has
c = 10.70 kPa (+7 %) and φ = 29.57°: a c within 5 % of the card is not a property of this test at
σ_n/G = 6 %. The SPG rig's peak carries an additional deficit from the ring of rim particles (the
particle stress on the split plane is on the Mohr–Coulomb line, 183.9 kPa for 183.2 expected, but the
first Piola–Kirchhoff P_xz of the rim ring, r > 0.95 R, is 134 kPa for a Cauchy σ_xz of 167 kPa —
the kinematic jump of the box at one particle spacing), which depends on the cell aspect ratio h_z/h_xy
and not on the resolution: −3.4 % (16 × 5), −3.6 % (24 × 7), −2.4 % (16 × 7), −2.05 % (16 × 9),
−1.88 % (16 × 11), −2.97 % (24 × 9). It is not removed by VCI integration (−2.8 %), the spherical
kernel (−3.9 %), smooth walls (−3.3 %) or η = 0 (−3.4 %). At 16 × 11 the SPG peaks are within 0.6 %
of FEM's and the fit c = 11.20 kPa, φ = 29.37°. The default-grid c (12.3 kPa) is reported in the notes.

Quick: σ_n = 50, 100, 200 kPa, 8 × 5 cells (soft card: 3 mm stroke). Full: the rig's defaults (50, 100,
200, 300 kPa, 16 × 5 cells; soft card 6 mm).
"""
from __future__ import annotations

import math

import numpy as np

from verification.harness import compare

TITLE = "Direct shear box rig: fitted c and φ vs the mohr_coulomb card, and vs the FEM solution of the rig (5 %)"
QUICK = True
SOURCE = "card c = 10 kPa, φ = ψ = 30° (VERIFICATION.md B3); τ_f = c + σn tanφ for ψ = φ (Davis 1968)"
SOURCE_FEM = ("the same rig solved with FEM hexahedra (spgfem.fem, updated Lagrangian, 2×2×2 Gauss points) "
              "on the same grid: the finite-strain continuum solution of the box")
STIFF = {"GMOD": 50e6}


def fem_box_peaks(cfg) -> np.ndarray:
    """Peak box shear stress (Pa) per normal load of the direct shear rig ``cfg`` solved with FEM
    hexahedra on the rig's own grid: the same box halves, plate, dead load, damping and schedule as
    :func:`spgfem.lab.direct_shear.run_one`; τ = the x force of the held upper box nodes / (V/H)."""
    from spgfem.fem import FEMPart
    from spgfem.integrator import Simulation, new_state
    from spgfem.lab import common
    from spgfem.lab import direct_shear as ds
    from spgfem.model import Model
    from spgfem.providers import FixedComponents

    R, H = 0.5 * cfg.diameter, cfg.height
    X, cells, sets, _ = common.cylinder_hex_mesh(R, H, cfg.n_across, cfg.n_z)
    card = cfg.material()
    side, top, bottom = sets["side"], sets["top"], sets["bottom"]
    lower_side, upper_side = ds.box_wall_nodes(X, side, H)
    upper = np.union1d(upper_side, top)
    peaks = []
    for sig in cfg.normal_stresses:
        model = Model.from_arrays(X, {"soil": dict(kind="fem", cell_type="hexahedron", cells=cells, material=card)})
        p = model.parts["soil"]
        fem = FEMPart(model.X, p.cells, p.cell_type, p.material, name="soil")
        area = float(fem.V0.sum()) / H
        c_s = math.sqrt(fem.G / fem.rho)
        alpha_c = math.pi * c_s / (2.0 * H)
        t_c = 40.0 * H / c_s
        rise = 0.05 * cfg.shear_displacement / cfg.speed
        lower = ds.BoxHalf(np.union1d(lower_side, bottom), bottom, cfg.speed, rise, "lower_box")
        cons = [lower, FixedComponents(upper_side, (0, 1), name="upper_box"),
                common.RigidPlateZ(top, fixed_xy=True, name="loading_plate")]
        load = common.PlateLoad(top, area, sig, rise_time=t_c, name="normal_load")
        state = new_state(model.X)
        sim = Simulation(state, [fem, load], cons, tssfac=cfg.tssfac, damping=alpha_c)
        f_fem = sim.f_k[0]
        tau = []
        common.run_simulation(sim, 2.0 * t_c, progress=False)
        sim.damping = alpha_c / 20.0
        lower.start(state.t)
        t_shear = cfg.shear_displacement / cfg.speed + 0.5 * rise
        common.run_simulation(sim, state.t + t_shear, measure=lambda s: tau.append(float(f_fem[upper, 0].sum()) / area),
                              interval=t_shear / cfg.n_output, progress=False)
        peaks.append(max(tau))
    return np.array(peaks)


def _note(s, label):
    r = s["results"]
    bd = s["band_diagnostic"]["fit"]
    return (f"{label}; {s['counts']['particles']} particles, {s['steps']} steps, {s['wall_time_s']:.0f} s; "
            f"fit c = {r['c_Pa'] / 1e3:.2f} kPa, φ = {r['phi_deg']:.2f}°, r² = {r['fit_r2']:.5f}, SE c = "
            f"{r['c_se_Pa'] / 1e3:.2f} kPa, SE φ = {r['phi_se_deg']:.2f}°; diagnostic (not the measured box force): "
            f"the band particle stress gives c = {bd['c_Pa'] / 1e3:.2f} kPa, φ = {bd['phi_deg']:.2f}°")


def run(ctx):
    from spgfem.lab import direct_shear as ds

    if ctx.quick:
        grid = dict(normal_stresses=(50e3, 100e3, 200e3), n_across=8, n_z=5)
        soft = ds.Config(shear_displacement=3e-3, vtu=False, **grid)
        fine_z = dict(grid, n_z=9)
    else:
        grid = {}
        soft = ds.Config(vtu=False)
        fine_z = dict(n_z=11)
    stiff = ds.Config(card=dict(STIFF), stabilization_eta=0.0, shear_displacement=1.5e-3, vtu=False, **grid)
    soft_fz = ds.Config(shear_displacement=soft.shear_displacement, vtu=False, **fine_z)
    out1, out2, out3 = (ctx.plot_path(n) for n in ("LAB_direct_shear", "LAB_direct_shear_stiff",
                                                   "LAB_direct_shear_fine_z"))
    s1 = ds.run(soft.validate(), out1, progress=False)
    s2 = ds.run(stiff.validate(), out2, progress=False)
    s3 = ds.run(soft_fz.validate(), out3, progress=False)
    fem_peaks = fem_box_peaks(soft_fz.validate())
    sig = np.array(soft_fz.normal_stresses)
    fem_fit = ds.fit_mohr_coulomb(sig, fem_peaks)
    plots1, plots2, plots3 = ([str(o / "direct_shear.png")] for o in (out1, out2, out3))
    card = s1["card"]
    c, phi = float(card["CVAL"]), math.degrees(float(card["PHI"]))
    tphi = math.tan(float(card["PHI"]))
    rows = []
    n2 = _note(s2, "G = 50 MPa, η = 0")
    r2 = s2["results"]
    rows.append(compare("LAB_direct_shear", "G = 50 MPa, η = 0 (σn/G ≤ 0.6 %): fitted cohesion c vs card CVAL",
                        r2["c_Pa"], c, 0.05, unit="Pa", source=SOURCE, note=n2, plots=plots2))
    rows.append(compare("LAB_direct_shear", "G = 50 MPa, η = 0 (σn/G ≤ 0.6 %): fitted friction angle φ vs card PHI",
                        r2["phi_deg"], phi, 0.05, unit="deg", source=SOURCE, note=n2, plots=plots2))
    n1 = _note(s1, "default card (G = 5 MPa), default grid") + " (c is compared with the FEM solution below)"
    rows.append(compare("LAB_direct_shear", "default card (G = 5 MPa): fitted friction angle φ vs card PHI",
                        s1["results"]["phi_deg"], phi, 0.05, unit="deg", source=SOURCE, note=n1, plots=plots1))
    for p in s1["per_load"]:
        sg = p["normal_stress_Pa"]
        rows.append(compare("LAB_direct_shear", f"default card: peak τ at σn = {sg / 1e3:g} kPa vs c + σn tanφ",
                            p["peak_shear_stress_Pa"], c + sg * tphi, 0.05, unit="Pa", source=SOURCE, plots=plots1,
                            note=f"at {p['peak_displacement_m'] * 1e3:.2f} mm; KE/IE max "
                                 f"{p['quasi_static'].get('ke_ie_max', float('nan')):.3f}"))
    r3 = s3["results"]
    n3 = (_note(s3, f"default card, {soft_fz.n_across} × {soft_fz.n_z} cells") +
          f"; FEM hexahedra on the same grid: c = {fem_fit['c_Pa'] / 1e3:.2f} kPa ({fem_fit['c_Pa'] / c - 1:+.1%} "
          f"of the card), φ = {fem_fit['phi_deg']:.2f}°; peaks SPG/FEM − 1: " +
          ", ".join(f"{sg / 1e3:g} kPa {p['peak_shear_stress_Pa'] / fp - 1:+.2%}"
                    for sg, p, fp in zip(sig, s3["per_load"], fem_peaks)))
    rows.append(compare("LAB_direct_shear", "default card (σn/G up to 6 %): fitted c vs the FEM solution of the rig",
                        r3["c_Pa"], fem_fit["c_Pa"], 0.05, unit="Pa", source=SOURCE_FEM, note=n3, plots=plots3))
    rows.append(compare("LAB_direct_shear", "default card (σn/G up to 6 %): fitted φ vs the FEM solution of the rig",
                        r3["phi_deg"], fem_fit["phi_deg"], 0.05, unit="deg", source=SOURCE_FEM, note=n3, plots=plots3))
    return rows
