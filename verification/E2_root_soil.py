"""E2 — root–soil composite: site II peak shear stress > site I, its depth in 100–150 mm, and the
root–soil peak force above the soil-only peak (primary paper §3.3.1–3.3.2, Fig. 13–14).

Shear stress τ = F_z / (w · d) (blade width w = 100 mm, cut depth d); its peak is taken over
d ≥ 10 mm (see :mod:`spgfem.shear`). The paper's simulated peak lies at 116 mm.

Status (2026-12-18, default mesh, one thread per run): the site runs now take the far-field soil
step (8.5e-5 s, 3 912 steps at site II instead of 16 678) with selective mass scaling from the
exact element steps and dynamic mass scaling of compressed elements (``spgfem.shear.ShearConfig``).
Site I does not run through: the blade meets the stem top 84 mm above the ground and, instead of
cutting it, drives the whole stubble down (instantaneous blade force ≈ 1 900 N at step 472); the
deep roots of levels 6–8 under the stem are crushed (dozens of eroded elements, 2.7 % of the bonds
broken by step 590) and the run diverged — at step 556 before the dynamic mass scaling, at step
708 with it (a stem element's step fell to 9e-6 s between two checks, KE 17 kJ). Cutting the stem
needs a stem failure model that lets the blade through; until then the site I − site II row
cannot be measured. Site II (same settings, one thread, 53 min) reached 104 mm of the 150 mm cut
and stopped at step 2 856 (a soil node pushed through the blade after particles freed by bond
failure were shot out: KE 0.83 → 2.26 J). Up to there: F_max 500.9 N at 94 mm against 224.7 N
soil only (the third row would pass), peak shear stress 216.7 kPa at 19 mm — the brace roots near
the surface, not the paper's 100–150 mm (the depth rows would fail) — and KE/IE up to 0.087 before
the jump, so the run is not quasi-static (E3).
"""
from __future__ import annotations

from verification import harness
from verification._shear_runs import resolution, shear_run

TITLE = "root-soil shear: site II > site I, peak-stress depth 100-150 mm, root-soil > soil-only"
QUICK = False
SOURCE = "maize-root-soil-FEM-SPG paper, Sections 3.3.1-3.3.2 (simulated peak at 116 mm)"


def run(ctx):
    import os

    if os.environ.get("SPGFEM_VERIFY_COMPOSITE") != "1":
        reason = ("composite shear runs (sites I, II): about an hour each on one core at the default mesh, and "
                  "site I diverges where the blade drives the uncut stem down (docstring); "
                  "set SPGFEM_VERIFY_COMPOSITE=1 to run them")
        return [harness.not_run("E2_root_soil", reason, q) for q in
                ("peak shear stress site II − site I", "peak shear stress depth, site II",
                 "max force site II − soil only")]
    s1 = shear_run(ctx, "I")
    s2 = shear_run(ctx, "II")
    s0 = shear_run(ctx, "soil-only")
    r1, r2, r0 = s1["results"], s2["results"], s0["results"]
    note = f"resolution {resolution()}"
    rows = [
        harness.compare("E2_root_soil", "peak shear stress site II − site I", r2["peak_shear_stress_Pa"] - r1["peak_shear_stress_Pa"],
                        0.0, 0.0, unit="Pa", source=SOURCE, mode="ge",
                        note=f"{note}; site I {r1['peak_shear_stress_Pa'] / 1e3:.1f} kPa, site II {r2['peak_shear_stress_Pa'] / 1e3:.1f} kPa"),
        harness.compare("E2_root_soil", "peak shear stress depth, site II (≥ 100 mm)", r2["peak_shear_stress_depth_m"] * 1e3,
                        100.0, 0.0, unit="mm", source=SOURCE, mode="ge", note=note),
        harness.compare("E2_root_soil", "peak shear stress depth, site II (≤ 150 mm)", r2["peak_shear_stress_depth_m"] * 1e3,
                        150.0, 0.0, unit="mm", source=SOURCE, mode="le", note=note),
        harness.compare("E2_root_soil", "max force site II − soil only", r2["max_force_N"] - r0["max_force_N"],
                        0.0, 0.0, unit="N", source=SOURCE, mode="ge",
                        note=f"{note}; site II {r2['max_force_N']:.1f} N, soil only {r0['max_force_N']:.1f} N"),
    ]
    return rows
