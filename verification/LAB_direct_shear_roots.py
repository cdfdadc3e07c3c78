"""LAB_direct_shear_roots — the root-reinforced direct shear box gains strength between the fibre-bundle and Wu–Waldron estimates.

Rig :mod:`spgfem.lab.direct_shear` with ``roots = 4``: the 61.8 mm × 20 mm ring on a tetrahedral
mesh with four vertical FEM roots (d = 1.0, 1.5, 2.0, 2.5 mm, card ``maize_root_level_8``,
SIGY = 14.3 MPa) crossing the shear plane on the circle r = R/2 and sharing nodes with the SPG soil
(card ``mohr_coulomb``, c = 10 kPa, φ = 30°); the roots end on the loading plate and the box base
(roots much longer than the specimen, no pull-out: the Wu–Waldron assumption). Two runs on the SAME
mesh at σn = 100 kPa: with the roots and the control (the root tetrahedra given to the soil). The
gain is Δτ = τ_peak(roots) − τ_peak(control).

Reference (issue #9): Δτ between the fibre-bundle estimate (equal load sharing, roots break one by
one) Δτ_FBM = 1.2 max_k k T_(k) / A and the Wu–Waldron estimate (all roots break together)
Δτ_WW = 1.2 Σ T_r / A, T_r = SIGY · A_r (nominal section), A the specimen area. Rows: Δτ ≥ Δτ_FBM
(mode "ge") and Δτ ≤ Δτ_WW (mode "le"); no tolerance beyond the bracket. The note carries what
explains the number: the roots' mobilised tension at the split plane (|F|/T_r), the share of the
plate load they carry, eroded root elements, the meshed root volume, the added mass.

The case runs the rig under the assumptions of the references, each of which the rig's defaults
break (measured, see below):
* roots of the nominal section: ``preserve_root_volume`` (the rig's default) meshes each root with
  its nominal volume (radius scale 1.059–1.061, meshed volume within 0.5 % of π d²/4 · H); the
  inscribed mesh was 12–13 % below, and T_r with it;
* no volume change of the shear zone: the Wu–Waldron factor 1.2 = sin θ + cos θ tan φ is that of
  roots rotated across a shear zone of constant thickness; the rig's associated card (ψ = φ = 30°)
  lifts the plate by 14 % of H and turns the roots, tied to the plate and the base, into vertical
  ties (force ≈ 11° from the vertical: factor ≈ 0.76). The case takes PSI = 0;
* roots mobilised: the ductile roots need more than the rig's 6 mm stroke to reach their
  strength without dilatancy (measured 2026-12-14, inscribed mesh, ψ = 0: Δτ = 21.0 kPa at 6 mm,
  0.58 Δτ_FBM, still rising; 34.4 kPa at 12 mm). The case
  shears 12 mm (19 % of D); the rooted peak comes at 8.76 mm and falls after it as root elements
  erode, so the peak is a peak, not the end of the stroke.

Measured (2026-12-15, NUMBA_NUM_THREADS=1, 561 s with another job on the second core): τ_peak
100.77 kPa with roots (at 8.76 mm), 61.81 kPa control → Δτ = 38.96 kPa in [Δτ_FBM, Δτ_WW] =
[36.14, 60.99] kPa (1.08 Δτ_FBM, 0.64 Δτ_WW); |F|/T_r at the peak 0.84/0.75/0.78/0.76; the roots
pull the plate down with 0.37 σn·A; direct root share of τ 19.4 kPa; 98 eroded root elements.

The rig's defaults (ψ = 30°, 6 mm, 100 kPa; same mesh): Δτ = 34.14 kPa = 0.945 Δτ_FBM, below the
bracket (|F|/T_r 0.81/0.95/0.96/0.97: yielded, but as vertical ties); with the inscribed root mesh
it was 29.25 kPa (0.81 Δτ_FBM). Roots inclined 30° the way the shear stretches them gained 38.97 kPa
(inscribed mesh, ψ = 30°, 4 mm), inside the bracket.
"""
from __future__ import annotations

from verification.harness import compare

TITLE = "lab direct shear with roots: root gain of the peak τ between fibre-bundle and Wu–Waldron estimates"
QUICK = False  # two runs of 12 mm: 561 s measured on one thread with the second core busy
SOURCE = ("Wu–Waldron Δτ = 1.2 ΣT_r/A and the fibre-bundle model 1.2 max_k k T_(k)/A (issue #9); "
          "T_r = SIGY·A_r of the root card (LAB_root_tension); run without dilatancy (ψ = 0) to 12 mm")
SIGMA = 100e3
STROKE = 12e-3    # m: full mobilisation of the ductile roots without dilatancy (see the docstring)
CARD = {"PSI": 0.0}  # no volume change: the Wu–Waldron assumption


def run(ctx):
    from spgfem.fem.threads import limited_threads
    from spgfem.lab import direct_shear as ds

    out = ctx.plot_path("LAB_direct_shear_roots")
    cfg = ds.Config(roots=4, normal_stresses=(SIGMA,), vtu=False, card=dict(CARD), shear_displacement=STROKE)
    with limited_threads(1):
        s = ds.run(cfg.validate(), out, progress=False)
    g = s["root_reinforcement"]["per_load"][0]
    fbm, ww, gain = g["reference_gain_fibre_bundle_Pa"], g["reference_gain_wu_waldron_Pa"], g["gain_Pa"]
    vol = s["root_reinforcement"]["mesh"].get("root_volume", {})
    mob = ", ".join(f"{m:.2f}" for m in g["root_mobilisation_at_peak"])
    note = (f"σn = {SIGMA / 1e3:g} kPa: peak τ roots {g['peak_tau_roots_Pa'] / 1e3:.2f} kPa, control "
            f"{g['peak_tau_control_Pa'] / 1e3:.2f} kPa → Δτ = {gain / 1e3:.2f} kPa; Δτ_FBM = {fbm / 1e3:.2f}, "
            f"Δτ_WW = {ww / 1e3:.2f} kPa; Δτ/Δτ_WW = {gain / ww:.3f}; root force across the split plane / T_r "
            f"at the peak: {mob}; roots carry {g['root_plate_load_share_at_peak']:+.2f} of the plate load at the "
            f"peak ({g['consolidation_root_load_share']:+.2f} after consolidation; < 0: they pull the plate down); "
            f"direct root share of τ {g['root_shear_stress_at_peak_Pa'] / 1e3:.2f} kPa; eroded root elements "
            f"{g['eroded_root_elements']}; peak at {g['peak_displacement_roots_m'] * 1e3:.2f} mm (stroke "
            f"{STROKE * 1e3:g} mm, ψ = 0); meshed/nominal root volume "
            f"{', '.join(f'{q:.3f}' for q in vol.get('root_volume_ratio', []))}; {s['counts']['particles']} particles, "
            f"{s['root_reinforcement']['root_tets']} root tets, {g['steps_roots']} + {g['steps_control']} steps, "
            f"{s['wall_time_s']:.0f} s; added mass {g['added_mass_fraction']:.0%} of the model")
    plots = [str(out / "direct_shear.png")]
    return [
        compare("LAB_direct_shear_roots", f"root gain Δτ at σn = {SIGMA / 1e3:g} kPa ≥ fibre-bundle estimate", gain,
                fbm, 0.0, unit="Pa", mode="ge", source=SOURCE, note=note, plots=plots),
        compare("LAB_direct_shear_roots", f"root gain Δτ at σn = {SIGMA / 1e3:g} kPa ≤ Wu–Waldron estimate 1.2 ΣT_r/A",
                gain, ww, 0.0, unit="Pa", mode="le", source=SOURCE, note=note, plots=plots),
    ]
