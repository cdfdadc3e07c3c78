"""LAB_root_shear — the root shear rig cuts a clamped root; measured vs the double-shear estimate.

Rig :mod:`spgfem.lab.root_shear`: a level-4 maize root (d = 4 mm, ``maize_root_level_4``, primary
paper Table 4, erosion MXEPS = 0.5) clamped at both ends, cut at mid-span by a rigid 4 mm plate
(flat edge, friction 0.6) moving across it at 1 m/s.

Rows:
* "root cut" — PASS/FAIL criterion: the cutter must cut the root within the stroke (2.5 d): the
  eroded elements sever it (no chain of intact elements joins the two clamps).
* breaking force vs the double-shear estimate 2 · τ_y · A, τ_y = SIGY/√3 (von Mises), A = π d²/4 —
  INFORMATIVE, not a pass/fail criterion: a ductile clamped root (ETAN ≪ SIGY) under a blunt
  cutter bends and stretches before it is cut, so its peak is not a pure double-shear value (the
  issue gives no tolerance for it). The row is built with mode "ge" against 0 (it passes whenever
  the force is positive) and its note states the measured ratio F_b / (2 τ_y A).
Quick variant: span 20 mm, h = 1.2 mm; full: the rig's defaults (span 30 mm, h = 0.8 mm).
"""
from __future__ import annotations

from verification.harness import compare

TITLE = "lab root shear: clamped root cut by a rigid cutter (cut = criterion; ratio to 2·τy·A informative)"
QUICK = True


def run(ctx):
    from spgfem.fem.threads import limited_threads
    from spgfem.lab import root_shear as rig

    cfg = rig.Config(length=20e-3, mesh_size=1.2e-3, vtu=False) if ctx.quick else rig.Config(vtu=False)
    with limited_threads(1):
        s = rig.run(cfg, ctx.out_dir / "LAB_root_shear", progress=False)
    r = s["results"]
    plots = [str(ctx.out_dir / "LAB_root_shear" / "root_shear.png")]
    base = (f"span {cfg.length * 1e3:g} mm, h = {cfg.mesh_size * 1e3:g} mm, {s['counts']['elements']} tets, "
            f"{s['steps']} steps, {r['eroded_elements']} eroded elements")
    return [
        compare("LAB_root_shear", "root cut within the stroke (criterion): 1 = yes", 1.0 if r["cut"] else 0.0,
                1.0, 0.0, source="rig behaviour", note=base + f"; cut at cutter displacement "
                f"{r['displacement_at_cut_m'] * 1e3:.2f} mm", plots=plots),
        compare("LAB_root_shear", "INFORMATIVE: breaking force (reference 2·SIGY/√3·πd²/4 shown in the note)",
                r["breaking_force_N"], 0.0, 0.0, unit="N", mode="ge",
                source="double-shear estimate, von Mises τy = SIGY/√3 (informative, no tolerance)",
                note=(f"F_b = {r['breaking_force_N']:.2f} N, 2·τy·A = {r['double_shear_estimate_N']:.2f} N, "
                      f"measured ratio F_b/(2 τy A) = {r['ratio_to_double_shear']:.3f}; peak at cutter "
                      f"displacement {r['displacement_at_peak_m'] * 1e3:.2f} mm"), plots=plots),
    ]
