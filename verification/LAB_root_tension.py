"""LAB_root_tension — the root tension rig breaks the root at strength × area (issue #9, 3 %).

Rig :mod:`spgfem.lab.root_tension`: a level-4 maize root (d = 4 mm, card
``maize_root_level_4``, primary paper Table 4, erosion MXEPS = 0.5) clamped at both ends and pulled
apart at 1 m/s (loading-rate scaled; no rate effects in the card) until it breaks.

Reference (root-reinforced-soil PFC2D paper, Table 1: simulated vs theoretical tensile strength,
T = strength × area): breaking force F_b = max pull force vs SIGY · A₀, A₀ = V₀/L the meshed
cross-section, tolerance 3 % (issue #9). The nominal π d²/4 (larger than the polygonal mesh
section) is reported in the note. Quick variant: L = 20 mm, h = 1.0 mm; full: L = 40 mm, h = 0.8 mm
(the rig's defaults).
"""
from __future__ import annotations

from verification.harness import compare

TITLE = "lab root tension: breaking force = SIGY × cross-section area (3 %)"
QUICK = True


def run(ctx):
    from spgfem.fem.threads import limited_threads
    from spgfem.lab import root_tension as rig

    cfg = rig.Config(length=20e-3, mesh_size=1.0e-3, vtu=False) if ctx.quick else rig.Config(vtu=False)
    with limited_threads(1):
        s = rig.run(cfg, ctx.out_dir / "LAB_root_tension", progress=False)
    r = s["results"]
    plots = [str(ctx.out_dir / "LAB_root_tension" / "root_tension.png")]
    note = (f"L = {cfg.length * 1e3:g} mm, h = {cfg.mesh_size * 1e3:g} mm, {s['counts']['elements']} tets, "
            f"{s['steps']} steps; broken = {r['broken']} at elongation {r['elongation_at_break']:.3g}, "
            f"{r['eroded_elements']} eroded elements; A0 = {r['area_meshed_m2'] * 1e6:.4f} mm² "
            f"(π d²/4 = {r['area_nominal_m2'] * 1e6:.4f} mm², SIGY·πd²/4 = "
            f"{r['reference_strength_nominal_area_N']:.2f} N); ratio F_b/(SIGY·A0) = {r['ratio_to_reference']:.4f}")
    rows = [compare("LAB_root_tension", "breaking force (max pull force) vs SIGY·A0", r["breaking_force_N"],
                    r["reference_strength_area_N"], 0.03, unit="N", source=rig.REFERENCE_SOURCE, note=note,
                    plots=plots)]
    rows.append(compare("LAB_root_tension", "root broken (eroded elements sever it between the grips): 1 = yes",
                        1.0 if r["broken"] else 0.0, 1.0, 0.0, unit="", source="rig behaviour",
                        note="the erosion criterion MXEPS = 0.5 must break the root within the stroke"))
    return rows
