"""LAB_direct_shear_roots — the root-reinforced direct shear box gains strength between the fibre-bundle and Wu–Waldron estimates.

Rig :mod:`spgfem.lab.direct_shear` with ``roots = 4``: the 61.8 mm × 20 mm ring on a tetrahedral
mesh with four vertical FEM roots (d = 1.0, 1.5, 2.0, 2.5 mm, card ``maize_root_level_8``,
SIGY = 14.3 MPa) crossing the shear plane on the circle r = R/2 and sharing nodes with the SPG soil
(card ``mohr_coulomb``, c = 10 kPa, φ = ψ = 30°); the roots end on the loading plate and the box
base (roots much longer than the specimen, no pull-out: the Wu–Waldron assumption). Two runs on the
SAME mesh at σn = 100 kPa: with the roots and the control (the root tetrahedra given to the soil).
The gain is Δτ = τ_peak(roots) − τ_peak(control).

Reference (issue #9): Δτ between the fibre-bundle estimate (equal load sharing, roots break one by
one) Δτ_FBM = 1.2 max_k k T_(k) / A and the Wu–Waldron estimate (all roots break together)
Δτ_WW = 1.2 Σ T_r / A, T_r = SIGY · A_r (nominal section), A the specimen area. Rows: Δτ ≥ Δτ_FBM
(mode "ge") and Δτ ≤ Δτ_WW (mode "le"); no tolerance beyond the bracket. The note carries what
explains the number: the roots' mobilised tension at the split plane (|F|/T_r), the share of the
plate load they carry, eroded root elements, the added mass.

Quick and full: the rig's defaults at 100 kPa (6 mm stroke, soil spacing 4 mm); about 3.5 min for
the two runs on the 2-core machine (QUICK = False).

Measured (the rig's run at 100 and 200 kPa; see the rig's docstring): Δτ = 29.25 kPa, below
Δτ_FBM = 36.13 kPa (0.81×) and below Δτ_WW = 60.96 kPa: the lower row FAILS. Not tuned: the roots
all yield together and, tied to the plate and the base, act as vertical ties against the soil's
dilation (the force they carry across the plane is ≈ 11° from the vertical: orientation factor
≈ 0.76, not 1.2), and their meshed section is 12–13 % below πd²/4. Roots inclined 30° the way
the shear stretches them gain 38.97 kPa, inside the bracket.

Without dilatancy (card PSI = 0, everything else the rig's defaults, σn = 100 kPa; measured
2026-12-14): the roots are no longer lifted but stretched by the shear alone and mobilise slowly —
Δτ = 21.00 kPa at 6 mm (0.58 Δτ_FBM; |F|/T_r 0.58/0.44/0.44/0.39), 34.37 kPa at 12 mm (0.95 Δτ_FBM;
|F|/T_r 0.90/0.66/0.70/0.71, still rising). The bracket assumes roots that break (full
mobilisation); the ductile maize card (ETAN ≪ SIGY, erosion at 50 % plastic strain) needs more
shear displacement than the 6 mm stroke to get there. So the failing lower row is the combined
effect of the stroke, the soil's dilatancy and the root orientation, not a lack of root strength.
"""
from __future__ import annotations

from verification.harness import compare

TITLE = "lab direct shear with roots: root gain of the peak τ between fibre-bundle and Wu–Waldron estimates"
QUICK = False  # two runs of ~100 s each (measured, 2 shared cores)
SOURCE = ("Wu–Waldron Δτ = 1.2 ΣT_r/A and the fibre-bundle model 1.2 max_k k T_(k)/A (issue #9); "
          "T_r = SIGY·A_r of the root card (LAB_root_tension)")
SIGMA = 100e3


def run(ctx):
    from spgfem.fem.threads import limited_threads
    from spgfem.lab import direct_shear as ds

    out = ctx.plot_path("LAB_direct_shear_roots")
    cfg = ds.Config(roots=4, normal_stresses=(SIGMA,), vtu=False)
    with limited_threads(1):
        s = ds.run(cfg.validate(), out, progress=False)
    g = s["root_reinforcement"]["per_load"][0]
    fbm, ww, gain = g["reference_gain_fibre_bundle_Pa"], g["reference_gain_wu_waldron_Pa"], g["gain_Pa"]
    mob = ", ".join(f"{m:.2f}" for m in g["root_mobilisation_at_peak"])
    note = (f"σn = {SIGMA / 1e3:g} kPa: peak τ roots {g['peak_tau_roots_Pa'] / 1e3:.2f} kPa, control "
            f"{g['peak_tau_control_Pa'] / 1e3:.2f} kPa → Δτ = {gain / 1e3:.2f} kPa; Δτ_FBM = {fbm / 1e3:.2f}, "
            f"Δτ_WW = {ww / 1e3:.2f} kPa; Δτ/Δτ_WW = {gain / ww:.3f}; root force across the split plane / T_r "
            f"at the peak: {mob}; roots carry {g['root_plate_load_share_at_peak']:+.2f} of the plate load at the "
            f"peak ({g['consolidation_root_load_share']:+.2f} after consolidation; < 0: they pull the plate down); "
            f"direct root share of τ {g['root_shear_stress_at_peak_Pa'] / 1e3:.2f} kPa; eroded root elements "
            f"{g['eroded_root_elements']}; {s['counts']['particles']} particles, "
            f"{s['root_reinforcement']['root_tets']} root tets, {g['steps_roots']} + {g['steps_control']} steps, "
            f"{s['wall_time_s']:.0f} s; added mass {g['added_mass_fraction']:.0%} of the model")
    plots = [str(out / "direct_shear.png")]
    return [
        compare("LAB_direct_shear_roots", f"root gain Δτ at σn = {SIGMA / 1e3:g} kPa ≥ fibre-bundle estimate", gain,
                fbm, 0.0, unit="Pa", mode="ge", source=SOURCE, note=note, plots=plots),
        compare("LAB_direct_shear_roots", f"root gain Δτ at σn = {SIGMA / 1e3:g} kPa ≤ Wu–Waldron estimate 1.2 ΣT_r/A",
                gain, ww, 0.0, unit="Pa", mode="le", source=SOURCE, note=note, plots=plots),
    ]
