"""LAB_composite_box — root-reinforced gain of the blade force lies between the fibre-bundle and Wu–Waldron estimates.

Rig :mod:`spgfem.lab.composite_box`: the 250 × 250 × 200 mm iron-box sample of the wheat root
paper with a seeded random fibrous root system (FEM roots sharing nodes with the SPG soil), cut by
the primary paper's blade through the middle. Two runs on the SAME mesh: with the roots, and the
control where the root tetrahedra are soil (``roots = "none"``). The root contribution is the
largest same-depth difference ΔF = max_d [F_roots(d) − F_control(d)] of the vertical blade force (both
runs are sampled at the same blade positions). The difference of the two maxima over the stroke,
F_max(roots) − F_max(control), is reported in the note: it compares forces at different depths (the
soil-only maximum and the root cuts need not coincide) and understates the roots. The forces are the
rig's interval means (a load cell), not the noisy step values.

Measured at the rig's default 0.3 m/s (2026-12-15, root volume preserved, one thread each):
rooted run KE/IE max 0.084 (the transient when the blade meets the roots; ≤ 0.05 before and after),
F_max 129.9 N, no root element eroded — the blade drags the roots through the coarse soil instead of
cutting them; same-depth gain 82.5 N at 46.4 mm cut depth (control F_max 74.9 N) = 0.45 ΔF_FBM
(``spgfem verify --case LAB_composite_box``, 19 min 16 s for the two runs on one thread): the
quasi-static row and the lower bound FAIL, the upper bound passes. The earlier default 1 m/s, for
the record:

Measured (full variant at 1 m/s, 2026-12-15, root volume preserved,
``spgfem verify --case LAB_composite_box``, 374 s): same-depth gain ΔF = 189.4 N at 16.9 mm cut
depth, inside [ΔF_FBM, ΔF_WW] = [184.6, 200.2] N (0.95 ΔF_WW) for 2 cut roots with ΣT_r = 166.8 N;
F_max roots 232.4 N, control 118.6 N (5102 particles, 5634 root tetrahedra, 2050 steps, 34 eroded
root elements). BUT KE/IE max 0.423: the run is not quasi-static, so the bracket rows are compared on
a dynamic force and their pass is not a verification — the quasi-static row below FAILS, and the case
with it. The pass is also fragile: the same seed with the inscribed root mesh (2026-12-14, 4941
particles, 5225 root tetrahedra) gave ΔF = 145.3 N, below ΔF_FBM, with a control F_max of 92.5 N — a
28 % change of the soil-only force for a slightly different soil mesh, which the coarse 30 mm soil
(six times the blade thickness) does not resolve. The bracket is the shear-plane reinforcement of
Wu–Waldron (orientation factor 1.2 = sinθ + cosθ tanφ with the soil's tanφ), not the mechanics of a
blade cutting roots (the root arms pull on the blade edge; the normal component adds blade friction
μ = 0.313, not soil friction): an analytic reference for the blade cut is still open. Speed study on
the quick variant (roots run only, inscribed mesh, 2026-12-14): 1 m/s F_max 209.9 N, KE/IE 0.387
(117 s); 0.5 m/s 125.7 N, 0.166 (228 s); 0.25 m/s 111.7 N, 0.096 (313 s) — the force still falls
with the speed, so at the default speed about half of it is inertia.

Reference (issue #9): ΔF lies between the fibre-bundle estimate (equal load sharing, roots break one
by one: ΔF_FBM = 1.2 max_k k T_(k)) and the Wu–Waldron estimate (all roots break together:
ΔF_WW = 1.2 Σ T_r, i.e. ΔS_WW = 1.2 Σ T_r A_r / A on the cut area A), T_r = SIGY · A_r the tensile
breaking force of each root the blade cuts (LAB_root_tension verifies T_r). Rows: ΔF ≥ ΔF_FBM
(mode "ge") and ΔF ≤ ΔF_WW (mode "le"); no tolerance beyond the bracket. A third row is their
precondition: the rooted run is quasi-static by the project's criterion (max KE/IE over the loading
phase ≤ 0.05, :func:`spgfem.quasistatic.energy_ratio_check`) — the bracket is a static estimate.
Quick variant: soil spacing 45 mm, stroke 50 mm; full: the rig's defaults (30 mm, 80 mm).
"""
from __future__ import annotations

import numpy as np

from verification.harness import compare, not_run

TITLE = "lab composite box: quasi-static, and the root gain of the blade force between fibre-bundle and Wu–Waldron estimates"
QUICK = False  # two runs (roots + control) at 0.3 m/s: about 10 min each on one thread (full)
SOURCE = ("Wu–Waldron ΔS = 1.2 ΣT_r A_r/A and the fibre-bundle model (issue #9); sample: "
          "wheat-root-soil-DEM-calibration paper (250 × 250 × 200 mm iron box, 2 mm/s)")


def run(ctx):
    from spgfem.fem.threads import limited_threads
    from spgfem.lab import composite_box as rig
    from spgfem.lab.common import read_csv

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
    c1, c0 = read_csv(out / "roots" / "composite_box.csv"), read_csv(out / "control" / "composite_box.csv")
    n = min(c1["vertical_force_N"].size, c0["vertical_force_N"].size)
    diff = c1["vertical_force_N"][:n] - c0["vertical_force_N"][:n]
    k = int(np.argmax(diff))
    dF, depth_dF = float(diff[k]), float(c1["cut_depth_m"][k])
    dF_max = r1["max_force_N"] - r0["max_force_N"]
    fbm, ww = r1["root_fibre_bundle_N"], r1["root_wu_waldron_N"]
    plots = [str(out / "roots" / "composite_box.png"), str(out / "control" / "composite_box.png")]
    qs1 = s1["quasi_static"]["energy_ratio"].get("ke_ie_max", float("nan"))
    note = (f"same-depth gain ΔF = {dF:.1f} N at cut depth {depth_dF * 1e3:.1f} mm; F_max roots "
            f"{r1['max_force_N']:.1f} N, control {r0['max_force_N']:.1f} N (difference of the maxima {dF_max:.1f} N); "
            f"{r1['root_n_cut_roots']} roots cut, ΣT_r = {r1['root_sum_breaking_force_N']:.1f} N, ΔF_FBM = {fbm:.1f} N, "
            f"ΔF_WW = {ww:.1f} N; ΔF/ΔF_WW = {dF / ww:.3f}; {s1['counts']['particles']} particles, "
            f"{s1['counts']['elements']} root tets, {s1['steps']} steps; eroded root elements "
            f"{r1['eroded_root_elements']}; KE/IE max {qs1:.3g}; mass scaling +{s1['mass_scaling']['fraction']:.0%}")
    qs_limit = s1["quasi_static"]["energy_ratio"].get("limit", 0.05)
    return [
        compare("LAB_composite_box", "precondition: rooted run quasi-static, max KE/IE over the loading phase",
                qs1, qs_limit, 0.0, mode="le", source="project criterion (spgfem.quasistatic, CONTACT_AND_BOUNDARIES.md)",
                note=f"speed {s1['config']['speed']:g} m/s (real test {rig.REAL_SPEED * 1e3:g} mm/s); control KE/IE max "
                     f"{s0['quasi_static']['energy_ratio'].get('ke_ie_max', float('nan')):.3g}", plots=plots),
        compare("LAB_composite_box", "same-depth root gain ΔF of the blade force ≥ fibre-bundle estimate", dF, fbm, 0.0,
                unit="N", mode="ge", source=SOURCE, note=note, plots=plots),
        compare("LAB_composite_box", "same-depth root gain ΔF of the blade force ≤ Wu–Waldron estimate 1.2 ΣT_r", dF, ww, 0.0,
                unit="N", mode="le", source=SOURCE, note=note, plots=plots),
    ]
