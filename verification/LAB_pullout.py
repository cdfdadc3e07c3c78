"""LAB_pullout — peak pull-out force of a root bonded to a Tresca soil vs the bond value π d L τ.

Rig :mod:`spgfem.lab.pullout`: a level-4 maize root (d = 4 mm, ``maize_root_level_4``) embedded
L = 50 mm in a 100 × 100 × 100 mm SPG soil box, shared interface nodes (the soil fails around the
root), pulled at 0.02 m/s. Soil: the rig's Mohr–Coulomb card (maize inner soil constants, primary
paper Table 3, c = 68.5 kPa) with φ = ψ = 0 (Tresca): the interface shear strength is then τ = c
whatever the normal stress on the interface (no gravity in the rig).

Reference: the rigid-plastic bond value F_b = π d L τ for the soil's force on the root's LATERAL
surface (the rig measures it separately from the tip; the tip adds a reverse end bearing that
π d L τ does not contain). Tolerance, fixed before the run from the discretisation (not fitted):
the failing cylinder cannot lie inside the root (F ≥ π d L τ, less 5 % for the polygonal mesh
section and the force noise), and it lies within the first particle spacing h_r of the root
surface, where the nodal integration of the interface particles places it: its diameter is at most
d + h_r, so F ≤ π (d + h_r) L τ. Rows: F_lat ≥ 0.95 π d L τ and F_lat ≤ (1 + h_r/d) π d L τ
(h_r = root_size_factor · d/2 = 1 mm: upper bound 1.25 π d L τ). The total pull force (lateral +
tip + root inertia) is reported in the note. Quick variant: soil spacing 20 mm, stroke 2 mm;
full: 12 mm, stroke 3 mm (the rig's defaults).
"""
from __future__ import annotations

from verification.harness import compare

TITLE = "lab pull-out: soil force on the root's lateral surface vs π d L τ (Tresca soil, τ = c)"
QUICK = False  # minutes, not seconds: quick variant 170–510 s, full 245–360 s measured on 2 shared cores
SOURCE = "rigid-plastic bond F = π d L τ (issue #9); soil constants: primary paper Table 3"


def run(ctx):
    from spgfem.fem.threads import limited_threads
    from spgfem.lab import pullout as rig

    kw = dict(card={"PHI": 0.0, "PSI": 0.0}, vtu=False)
    cfg = rig.Config(soil_size=20e-3, stroke=2e-3, samples=50, **kw) if ctx.quick else rig.Config(**kw)
    with limited_threads(1):
        s = rig.run(cfg, ctx.out_dir / "LAB_pullout", progress=False)
    r = s["results"]
    ref = r["bond_reference_N"]
    hr = r["root_surface_mesh_size_m"]
    upper = 1.0 + hr / cfg.diameter
    plots = [str(ctx.out_dir / "LAB_pullout" / "pullout.png")]
    note = (f"{s['counts']['particles']} particles, {s['counts']['elements']} root tets, {s['steps']} steps; "
            f"τ = c = {r['interface_strength_Pa'] / 1e3:g} kPa, π d L τ = {ref:.2f} N; F_lat/(πdLτ) = "
            f"{r['ratio_lateral_to_reference']:.3f}; total peak pull force {r['peak_pullout_force_N']:.2f} N "
            f"(ratio {r['ratio_peak_to_reference']:.3f}), tip {r['peak_tip_force_N']:.2f} N; "
            f"KE/IE max {s['quasi_static']['energy_ratio'].get('ke_ie_max', float('nan')):.3g}")
    return [
        compare("LAB_pullout", "peak soil force on the lateral root surface ≥ 0.95 π d L τ", r["peak_lateral_force_N"],
                0.95 * ref, 0.0, unit="N", mode="ge", source=SOURCE, note=note, plots=plots),
        compare("LAB_pullout", f"peak soil force on the lateral root surface ≤ (1 + h_r/d) π d L τ = {upper:.2f} π d L τ",
                r["peak_lateral_force_N"], upper * ref, 0.0, unit="N", mode="le", source=SOURCE, note=note,
                plots=plots),
    ]
