"""LAB_composite_box — root-reinforced gain of the blade force lies between the fibre-bundle and Wu–Waldron estimates.

Rig :mod:`spgfem.lab.composite_box`: the 250 × 250 × 200 mm iron-box sample of the wheat root
paper with a seeded random fibrous root system (FEM roots sharing nodes with the SPG soil), cut by
the primary paper's blade through the middle. Two runs on the SAME mesh: with the roots, and the
control where the root tetrahedra are soil (``roots = "none"``). The root contribution is
ΔF = F_max(roots) − F_max(control) (maximum vertical blade force over the stroke).

Reference (issue #9): ΔF lies between the fibre-bundle estimate (equal load sharing, roots break one
by one: ΔF_FBM = 1.2 max_k k T_(k)) and the Wu–Waldron estimate (all roots break together:
ΔF_WW = 1.2 Σ T_r, i.e. ΔS_WW = 1.2 Σ T_r A_r / A on the cut area A), T_r = SIGY · A_r the tensile
breaking force of each root the blade cuts (LAB_root_tension verifies T_r). Rows: ΔF ≥ ΔF_FBM
(mode "ge") and ΔF ≤ ΔF_WW (mode "le"); no tolerance beyond the bracket. Quick variant: soil
spacing 45 mm, stroke 50 mm; full: the rig's defaults (30 mm, 80 mm).
"""
from __future__ import annotations

from verification.harness import compare, not_run

TITLE = "lab composite box: root gain of the blade force between fibre-bundle and Wu–Waldron estimates"
QUICK = False  # two runs (roots + control): quick variant 450 s measured on 2 shared cores
SOURCE = ("Wu–Waldron ΔS = 1.2 ΣT_r A_r/A and the fibre-bundle model (issue #9); sample: "
          "wheat-root-soil-DEM-calibration paper (250 × 250 × 200 mm iron box, 2 mm/s)")


def run(ctx):
    from spgfem.fem.threads import limited_threads
    from spgfem.lab import composite_box as rig

    kw = dict(vtu=False)
    if ctx.quick:
        kw.update(soil_size=45e-3, stroke=50e-3, samples=50)
    out = ctx.out_dir / "LAB_composite_box"
    with limited_threads(1):
        s1 = rig.run(rig.Config(**kw), out / "roots", progress=False)
        r1 = s1["results"]
        if r1["root_n_cut_roots"] == 0:
            return [not_run("LAB_composite_box", "the blade cuts no root of this seed (nothing to compare)")]
        s0 = rig.run(rig.Config(roots="none", **kw), out / "control", progress=False)
    r0 = s0["results"]
    dF = r1["max_force_N"] - r0["max_force_N"]
    fbm, ww = r1["root_fibre_bundle_N"], r1["root_wu_waldron_N"]
    plots = [str(out / "roots" / "composite_box.png"), str(out / "control" / "composite_box.png")]
    qs1 = s1["quasi_static"]["energy_ratio"].get("ke_ie_max", float("nan"))
    note = (f"F_max roots {r1['max_force_N']:.1f} N, control {r0['max_force_N']:.1f} N → ΔF = {dF:.1f} N; "
            f"{r1['root_n_cut_roots']} roots cut, ΣT_r = {r1['root_sum_breaking_force_N']:.1f} N, ΔF_FBM = {fbm:.1f} N, "
            f"ΔF_WW = {ww:.1f} N; ΔF/ΔF_WW = {dF / ww:.3f}; {s1['counts']['particles']} particles, "
            f"{s1['counts']['elements']} root tets, {s1['steps']} steps; eroded root elements "
            f"{r1['eroded_root_elements']}; KE/IE max {qs1:.3g}; mass scaling +{s1['mass_scaling']['fraction']:.0%}")
    return [
        compare("LAB_composite_box", "root gain ΔF of the max blade force ≥ fibre-bundle estimate", dF, fbm, 0.0,
                unit="N", mode="ge", source=SOURCE, note=note, plots=plots),
        compare("LAB_composite_box", "root gain ΔF of the max blade force ≤ Wu–Waldron estimate 1.2 ΣT_r", dF, ww, 0.0,
                unit="N", mode="le", source=SOURCE, note=note, plots=plots),
    ]
