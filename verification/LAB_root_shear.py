"""LAB_root_shear — the root shear rig cuts a clamped root; measured vs the double-shear estimate.

Rig :mod:`spgfem.lab.root_shear`: a level-4 maize root (d = 4 mm, ``maize_root_level_4``, primary
paper Table 4, erosion MXEPS = 0.5) clamped at both ends, cut at mid-span by a rigid 4 mm plate
(flat edge, friction 0.6) moving across it at 1 m/s.

Rows:
* "root cut" — PASS/FAIL criterion: the cutter must cut the root within the stroke (2.5 d): the
  eroded elements sever it (no chain of intact elements joins the two clamps).
* breaking force F_b inside the limit-analysis bracket of the clamped root (see the rig's docstring):
  F_b ≥ F_c = 8 M_p/(L − t/2), M_p = SIGY d³/6 (plastic collapse of the fixed–fixed beam under the
  cutter's patch load; a root that is cut has passed its collapse) and F_b ≤ F_t = 2 (SIGY + ETAN) π d²/4
  (tensile capacity of the two arms at 100 % effective plastic strain; more is inertia or a contact
  artefact). Two rows, modes "ge" and "le", no tolerance beyond the bracket. This replaces the former
  "informative" row that passed whenever the force was positive.
* the double-shear estimate 2 · τ_y · A, τ_y = SIGY/√3, stays informative: its ratio is in the notes
  (a ductile clamped root bends and stretches before it is cut; its peak is not a pure shear value).
Measured (2026-12-15): quick F_b = 169.98 N in [67.79, 375.73] N, F_b/(2 τ_y A) = 0.819; full
F_b = 121.37 N in [43.58, 375.73] N, 0.585 (147 s).
Quick variant: span 20 mm, h = 1.2 mm; full: the rig's defaults (span 30 mm, h = 0.8 mm).
"""
from __future__ import annotations

from verification.harness import compare

TITLE = "lab root shear: clamped root cut by a rigid cutter; breaking force between plastic collapse and tensile capacity"
SOURCE_BRACKET = ("limit analysis of the clamped root: plastic collapse of a fixed–fixed beam (lower), fully "
                  "plastic tension of the two arms (upper); card SIGY, ETAN")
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
    ratio_note = (f"F_b = {r['breaking_force_N']:.2f} N in [{r['plastic_collapse_load_N']:.2f}, "
                  f"{r['tensile_capacity_N']:.2f}] N; INFORMATIVE: 2·τy·A = {r['double_shear_estimate_N']:.2f} N "
                  f"(τy = SIGY/√3), F_b/(2 τy A) = {r['ratio_to_double_shear']:.3f}; peak at cutter displacement "
                  f"{r['displacement_at_peak_m'] * 1e3:.2f} mm")
    return [
        compare("LAB_root_shear", "root cut within the stroke (criterion): 1 = yes", 1.0 if r["cut"] else 0.0,
                1.0, 0.0, source="rig behaviour", note=base + f"; cut at cutter displacement "
                f"{r['displacement_at_cut_m'] * 1e3:.2f} mm", plots=plots),
        compare("LAB_root_shear", "breaking force ≥ plastic collapse load 8·M_p/(L − t/2), M_p = SIGY·d³/6",
                r["breaking_force_N"], r["plastic_collapse_load_N"], 0.0, unit="N", mode="ge",
                source=SOURCE_BRACKET, note=ratio_note, plots=plots),
        compare("LAB_root_shear", "breaking force ≤ tensile capacity of the two arms 2·(SIGY + ETAN)·πd²/4",
                r["breaking_force_N"], r["tensile_capacity_N"], 0.0, unit="N", mode="le",
                source=SOURCE_BRACKET, note=ratio_note, plots=plots),
    ]
