"""LAB_direct_shear — the direct shear box rig recovers the Mohr–Coulomb c and φ of its card (5 %).

Rig: :mod:`spgfem.lab.direct_shear` (61.8 mm × 20 mm ring, SPG particles, kinematic box halves,
constant normal stress by a rigid plate under dead load, lower box moved at constant speed). Card:
``mohr_coulomb`` c = 10 kPa, φ = ψ = 30° (VERIFICATION.md B3's example card). With associated flow
(ψ = φ) the horizontal plane of the box is the failure plane, τ_f = c + σ_n tanφ (Davis 1968; for
ψ < φ the box measures tanφ* = sinφ cosψ/(1 − sinφ sinψ), see the rig's docstring).

Two soils, both rows reported:

1. the rig's default card (G = 5 MPa, a soft soil: σ_n/G up to 6 %) and default options — the fit of
   the box-force peaks. Measured: φ within 4 %, but c fails: the box under-reads τ by an amount
   that grows with σ_n/G (−3.3 % at 300 kPa; 24 × 7 cells: −3.6 %; smooth walls: −3.3 %; G = 50 MPa:
   +0.1 %), so the slope is low and the intercept c comes out high (+23 %);
2. the same card with G = 50 MPa (σ_n/G ≤ 0.6 %) and no displacement-smoothing stabilisation
   (η = 0: with η > 0 the penalty adds a shear offset ∝ η·G, +2.5 kPa at η = 0.005, G = 50 MPa),
   1.5 mm stroke (the peak is reached by 0.5 mm): the strength of the method itself.

Quick: σ_n = 50, 100, 200 kPa, 8 × 5 cells (soil 1: 3 mm stroke). Full: the rig's defaults (50, 100,
200, 300 kPa, 16 × 5 cells; soil 1: 6 mm). Rows: fitted c and φ vs the card's (5 %) for each soil,
and each peak τ of soil 1 vs c + σ_n tanφ (5 %).
"""
from __future__ import annotations

import math

from verification.harness import compare

TITLE = "Direct shear box rig: fitted c and φ vs the mohr_coulomb card (5 %)"
QUICK = True
SOURCE = "card c = 10 kPa, φ = ψ = 30° (VERIFICATION.md B3); τ_f = c + σn tanφ for ψ = φ (Davis 1968)"
STIFF = {"GMOD": 50e6}


def _fit_rows(s, label, plots):
    card = s["card"]
    c, phi = float(card["CVAL"]), math.degrees(float(card["PHI"]))
    r = s["results"]
    bd = s["band_diagnostic"]["fit"]
    note = (f"{label}; {s['counts']['particles']} particles, {s['steps']} steps, {s['wall_time_s']:.0f} s; "
            f"box-force fit r² = {r['fit_r2']:.5f}, SE c = {r['c_se_Pa'] / 1e3:.2f} kPa, SE φ = {r['phi_se_deg']:.2f}°; "
            f"diagnostic (not the measured box force): the band particle stress gives c = {bd['c_Pa'] / 1e3:.2f} kPa, "
            f"φ = {bd['phi_deg']:.2f}°")
    return [compare("LAB_direct_shear", f"{label}: fitted cohesion c vs card CVAL", r["c_Pa"], c, 0.05, unit="Pa",
                    source=SOURCE, note=note, plots=plots),
            compare("LAB_direct_shear", f"{label}: fitted friction angle φ vs card PHI", r["phi_deg"], phi, 0.05,
                    unit="deg", source=SOURCE, note=note, plots=plots)]


def run(ctx):
    from spgfem.lab import direct_shear as ds

    if ctx.quick:
        grid = dict(normal_stresses=(50e3, 100e3, 200e3), n_across=8, n_z=5)
        soft = ds.Config(shear_displacement=3e-3, vtu=False, **grid)
    else:
        grid = {}
        soft = ds.Config(vtu=False)
    stiff = ds.Config(card=dict(STIFF), stabilization_eta=0.0, shear_displacement=1.5e-3, vtu=False, **grid)
    out1, out2 = ctx.plot_path("LAB_direct_shear"), ctx.plot_path("LAB_direct_shear_stiff")
    s1 = ds.run(soft.validate(), out1, progress=False)
    s2 = ds.run(stiff.validate(), out2, progress=False)
    plots1, plots2 = [str(out1 / "direct_shear.png")], [str(out2 / "direct_shear.png")]
    rows = _fit_rows(s1, "default card (G = 5 MPa)", plots1)
    rows += _fit_rows(s2, "G = 50 MPa, η = 0", plots2)
    card = s1["card"]
    c, tphi = float(card["CVAL"]), math.tan(float(card["PHI"]))
    for p in s1["per_load"]:
        sg = p["normal_stress_Pa"]
        rows.append(compare("LAB_direct_shear", f"default card: peak τ at σn = {sg / 1e3:g} kPa vs c + σn tanφ",
                            p["peak_shear_stress_Pa"], c + sg * tphi, 0.05, unit="Pa", source=SOURCE, plots=plots1,
                            note=f"at {p['peak_displacement_m'] * 1e3:.2f} mm; KE/IE max "
                                 f"{p['quasi_static'].get('ke_ie_max', float('nan')):.3f}"))
    return rows
