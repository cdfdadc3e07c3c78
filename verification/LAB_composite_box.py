"""LAB_composite_box — quasi-static, and the root gain of the blade force between the arm-bundle and arm-sum estimates.

Rig :mod:`spgfem.lab.composite_box`: the 250 × 250 × 200 mm iron-box sample of the wheat root
paper with a seeded random fibrous root system (FEM roots sharing nodes with the SPG soil), cut by
the primary paper's blade through the middle. For each seed two runs on the SAME mesh: with the
roots, and the control where the root tetrahedra are soil (``roots = "none"``). The root
contribution is the largest same-depth difference ΔF = max_d [F_roots(d) − F_control(d)] of the
vertical blade force (both runs are sampled at the same blade positions; the forces are the rig's
interval means, a load cell). The difference of the two maxima over the stroke is in the note.

Reference (:func:`spgfem.lab.composite_box.anchorage`): each arm a of each cut root (from the
blade to the root's end) holds C_a = min(T_r, P_a), the lesser of the breaking force T_r = SIGY·A
(LAB_root_tension) and the pull-out force P_a = π d L_a c (LAB_pullout), so
ΔF_bundle = max_k k C_(k) (arms mobilised in turn) ≤ ΔF ≤ ΔF_sum = Σ C_a (all together, pulled
vertical). The earlier reference — the shear-plane estimates 1.2 max_k k T_(k) ≤ ΔF ≤ 1.2 Σ T_r
with every root BREAKING — does not apply to this rig: a default root (d ≈ 3 mm, SIGY = 14.3 MPa)
in the c = 68.5 kPa soil breaks only if both its arms are longer than L* = SIGY d/(4c) ≈ 140–160 mm,
and no arm in the 250 mm box is (it is reported in the note, informative). A precondition row
checks that the rooted run is quasi-static (max KE/IE over the loading phase ≤ 0.05,
:func:`spgfem.quasistatic.energy_ratio_check`); the estimates are static.

Two seeds: 1 (the rig's default, on which the arm bracket was first compared, after the runs) and 4
(blind: its bracket [100.2, 141.5] N was computed before its runs). Measured 2026-12-15 at the rig
default 0.15 m/s (full defaults, root volume preserved, one thread; ``spgfem verify --case
LAB_composite_box``, 2355 s for the four runs: 6 rows, 5 pass, the seed-4 lower row fails):

* seed 1: KE/IE max 0.032; ΔF = 78.5 N at 17.7 mm cut depth, inside [73.4, 100.5] N (2 roots cut,
  4 of 4 arms slip; F_max roots 118.1 N, control 83.6 N; 2 eroded root elements);
* seed 4: KE/IE max 0.039; ΔF = 69.5 N at 17.7 mm, BELOW ΔF_bundle = 100.2 N (3 roots cut, 6 of 6
  arms slip; F_max roots 104.7 N, control 49.1 N; 1 eroded root element).

The case FAILS on the blind seed: the arm model does not predict the gain. In both seeds the gain
peaks when the blade meets the FIRST root (17.7 mm) and the roots' contact force peaks there at
73–81 N whatever the arms' capacities (seed 1: the first root, whose arms hold 2.4 + 36.7 N in the
estimate, carries 80.6 N). Arms that leave the blade downwards are PUSHED into the soil (bending,
bearing), not pulled out; and the root's lateral resistance in this soil mesh is that of a much
wider body (Broms' lateral capacity of a free 3 mm rod in c = 68.5 kPa soil, with its plastic moment
SIGY d³/6, is about 9 N per arm). A reference for roots pushed and dragged through soil, and a soil
resolved at the root diameter along the blade path, are open.

History of the case: at 1 m/s (the default until 2026-12-15) the forces were inertia (KE/IE max
0.423) and the shear-plane bracket rows passed on them (189.4 N in [184.6, 200.2] N); at 0.3 m/s
KE/IE max 0.084 (the precondition failed) and ΔF = 82.5 N.
Quick variant: soil spacing 45 mm, stroke 50 mm, seed 1 only; full: the rig's defaults, seeds 1 and 4.
"""
from __future__ import annotations

import numpy as np

from verification.harness import compare, not_run

TITLE = "lab composite box: quasi-static, and the root gain of the blade force between the arm-bundle and arm-sum estimates"
QUICK = False  # four runs (two seeds, roots + control) at the rig default speed, one thread each (full)
SOURCE = ("each arm of a cut root holds min(breaking force SIGY·A, pull-out force π d L c) (Waldron & Dakessian "
          "1981; Pollen 2007), summed (all together) or fibre-bundle (in turn); spgfem.lab.composite_box.anchorage; "
          "sample: wheat-root-soil-DEM-calibration paper (250 × 250 × 200 mm iron box, 2 mm/s)")
SEEDS = (1, 4)
QS_SOURCE = "project criterion (spgfem.quasistatic, CONTACT_AND_BOUNDARIES.md)"


def seed_rows(seed: int, s1: dict, s0: dict, c1: dict, c0: dict, plots: list[str]) -> list:
    """The three rows of one seed from the summaries (s1 roots, s0 control) and CSV columns (c1, c0)."""
    from spgfem.lab import composite_box as rig

    r1, r0 = s1["results"], s0["results"]
    n = min(c1["vertical_force_N"].size, c0["vertical_force_N"].size)
    diff = c1["vertical_force_N"][:n] - c0["vertical_force_N"][:n]
    k = int(np.argmax(diff))
    dF, depth_dF = float(diff[k]), float(c1["cut_depth_m"][k])
    lo, hi = r1["root_blade_bundle_N"], r1["root_blade_sum_N"]
    qs1 = s1["quasi_static"]["energy_ratio"].get("ke_ie_max", float("nan"))
    tag = f"seed {seed}: "
    note = (f"same-depth gain ΔF = {dF:.1f} N at cut depth {depth_dF * 1e3:.1f} mm; F_max roots "
            f"{r1['max_force_N']:.1f} N, control {r0['max_force_N']:.1f} N (difference of the maxima "
            f"{r1['max_force_N'] - r0['max_force_N']:.1f} N); roots' contact force max {r1['max_root_force_share_N']:.1f} N; "
            f"{r1['root_n_cut_roots']} roots cut, {r1['root_slipping_arms']} of {r1['root_arms']} arms shorter than "
            f"their anchorage length (slip); ΔF_bundle = {lo:.1f} N, ΔF_sum = {hi:.1f} N, ΔF/ΔF_sum = {dF / hi:.3f}; "
            f"break-assumed shear-plane estimates (do not apply) ΔF_FBM = {r1['root_fibre_bundle_N']:.1f} N, "
            f"ΔF_WW = {r1['root_wu_waldron_N']:.1f} N; {s1['counts']['particles']} particles, "
            f"{s1['counts']['elements']} root tets, {s1['steps']} steps; eroded root elements "
            f"{r1['eroded_root_elements']}; KE/IE max {qs1:.3g}; mass scaling +{s1['mass_scaling']['fraction']:.0%}")
    qs_limit = s1["quasi_static"]["energy_ratio"].get("limit", 0.05)
    return [
        compare("LAB_composite_box", tag + "precondition: rooted run quasi-static, max KE/IE over the loading phase",
                qs1, qs_limit, 0.0, mode="le", source=QS_SOURCE,
                note=f"speed {s1['config']['speed']:g} m/s (real test {rig.REAL_SPEED * 1e3:g} mm/s); control KE/IE max "
                     f"{s0['quasi_static']['energy_ratio'].get('ke_ie_max', float('nan')):.3g}", plots=plots),
        compare("LAB_composite_box", tag + "same-depth root gain ΔF ≥ ΔF_bundle = max_k k C_(k), C_a = min(T_r, π d L_a c)",
                dF, lo, 0.0, unit="N", mode="ge", source=SOURCE, note=note, plots=plots),
        compare("LAB_composite_box", tag + "same-depth root gain ΔF ≤ ΔF_sum = Σ_a min(T_r, π d L_a c) over the cut arms",
                dF, hi, 0.0, unit="N", mode="le", source=SOURCE, note=note, plots=plots),
    ]


def run(ctx):
    from spgfem.fem.threads import limited_threads
    from spgfem.lab import composite_box as rig
    from spgfem.lab.common import read_csv

    kw = dict(vtu=False)
    seeds = SEEDS
    if ctx.quick:
        kw.update(soil_size=45e-3, stroke=50e-3, samples=50)
        seeds = SEEDS[:1]
    rows = []
    for seed in seeds:
        out = ctx.out_dir / "LAB_composite_box" / f"seed{seed}"
        with limited_threads(1):
            s1 = rig.run(rig.Config(seed=seed, **kw), out / "roots", progress=False)
            if s1["results"]["root_n_cut_roots"] == 0:
                rows.append(not_run("LAB_composite_box", f"the blade cuts no root of seed {seed} (nothing to compare)"))
                continue
            s0 = rig.run(rig.Config(seed=seed, roots="none", **kw), out / "control", progress=False)
        c1, c0 = read_csv(out / "roots" / "composite_box.csv"), read_csv(out / "control" / "composite_box.csv")
        plots = [str(out / "roots" / "composite_box.png"), str(out / "control" / "composite_box.png")]
        rows += seed_rows(seed, s1, s0, c1, c0, plots)
    return rows
