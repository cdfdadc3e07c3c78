"""LAB_direct_shear — the direct shear box rig recovers the Mohr–Coulomb c and φ of its card (5 %).

Rig: :mod:`spgfem.lab.direct_shear` (61.8 mm × 20 mm ring, SPG particles, kinematic box halves,
constant normal stress by a rigid plate under dead load, lower box moved at constant speed). Card:
``mohr_coulomb`` c = 10 kPa, φ = ψ = 30° (VERIFICATION.md B3's example card). With associated flow
(ψ = φ) the horizontal plane of the box is the failure plane, τ_f = c + σ_n tanφ (Davis 1968; for
ψ < φ the box measures tanφ* = sinφ cosψ/(1 − sinφ sinψ), see the rig's docstring).

Quick: σ_n = 50, 100, 200 kPa, 8 cells across, 5 over the height, 3 mm stroke. Full: the rig's
defaults (50, 100, 200, 300 kPa, 16 × 5 cells, 6 mm). Rows: the fitted c and φ vs the card's (5 %),
and each peak τ vs c + σ_n tanφ (5 %).
"""
from __future__ import annotations

import math

from verification.harness import compare

TITLE = "Direct shear box rig: fitted c and φ vs the mohr_coulomb card (5 %)"
QUICK = True
SOURCE = "card c = 10 kPa, φ = ψ = 30° (VERIFICATION.md B3); τ_f = c + σn tanφ for ψ = φ (Davis 1968)"


def run(ctx):
    from spgfem.lab import direct_shear as ds

    if ctx.quick:
        cfg = ds.Config(normal_stresses=(50e3, 100e3, 200e3), n_across=8, n_z=5, shear_displacement=3e-3, vtu=False)
    else:
        cfg = ds.Config(vtu=False)
    out = ctx.plot_path("LAB_direct_shear")
    s = ds.run(cfg.validate(), out, progress=False)
    card = s["card"]
    c, phi = float(card["CVAL"]), math.degrees(float(card["PHI"]))
    r = s["results"]
    plots = [str(out / "direct_shear.png")]
    bd = s["band_diagnostic"]["fit"]
    note = (f"{s['counts']['particles']} particles, {s['steps']} steps, {s['wall_time_s']:.0f} s; box-force fit r² = "
            f"{r['fit_r2']:.4f}, SE c = {r['c_se_Pa'] / 1e3:.2f} kPa, SE φ = {r['phi_se_deg']:.2f}°; diagnostic, not "
            f"the measured box force: the band particle stress gives c = {bd['c_Pa'] / 1e3:.2f} kPa, "
            f"φ = {bd['phi_deg']:.2f}° (the box force under-reads τ as σn grows, see spgfem.lab.direct_shear)")
    rows = [compare("LAB_direct_shear", "fitted cohesion c vs card CVAL", r["c_Pa"], c, 0.05, unit="Pa",
                    source=SOURCE, note=note, plots=plots),
            compare("LAB_direct_shear", "fitted friction angle φ vs card PHI", r["phi_deg"], phi, 0.05, unit="deg",
                    source=SOURCE, note=note, plots=plots)]
    for p in s["per_load"]:
        sg = p["normal_stress_Pa"]
        rows.append(compare("LAB_direct_shear", f"peak τ at σn = {sg / 1e3:g} kPa vs c + σn tanφ",
                            p["peak_shear_stress_Pa"], c + sg * math.tan(math.radians(phi)), 0.05, unit="Pa",
                            source=SOURCE, plots=plots,
                            note=f"at {p['peak_displacement_m'] * 1e3:.2f} mm; KE/IE max "
                                 f"{p['quasi_static'].get('ke_ie_max', float('nan')):.3f}"))
    return rows
