"""E2 — root–soil composite: site II peak shear stress > site I, its depth in 100–150 mm, and the
root–soil peak force above the soil-only peak (primary paper §3.3.1–3.3.2, Fig. 13–14).

Shear stress τ = F_z / (w · d) (blade width w = 100 mm, cut depth d); its peak is taken over
d ≥ 10 mm (see :mod:`spgfem.shear`). The paper's simulated peak lies at 116 mm.

Status (2026-12-18, default mesh, one thread per run, far-field step 8.5e-5 s, selective and
dynamic mass scaling — ``spgfem.shear.ShearConfig``):

- Site II runs the whole stroke since a particle that has lost bonds becomes free at κ₁ > 1e4
  (``spgfem.spg.rk.COND_FREE``; before, one was shot through the blade at step 2 856). Rerun on
  2026-12-18 with the contact soft term that follows the added mass and the faster reference
  update (``make run``, 2 threads: 3 912 steps, 24.0 min): F_max 467.4 N at 24 mm depth, a second
  peak of 460 N at 74 mm, against 224.7 N soil only (the max-force row passes); mean 271.5 N; peak
  shear stress 216.8 kPa at 19 mm — the brace roots of levels 1–2 near the surface; in 100–150 mm τ
  is 10–31 kPa, so the depth rows fail; KE/IE max 0.045 (quasi-static), energy balance error
  4.3e-15. (The run before the soft-term change: 499.9 N at 84 mm, 273.3 N, 216.7 kPa at 19 mm,
  KE/IE 0.042.)
- Site I: the stem erodes at ε̄p ≥ 0.1 (``ShearConfig.stem_erosion_strain``). Since the blade contact's
  soft term follows the mass added by dynamic mass scaling (``RigidTool.mass_changed``; before, the run
  stopped at step 3 821 when root co-node 92823, grown to 23 g, was pressed 1.8 mm into the blade) the
  run completes: 5635 steps; max force 1859 N (the stem above the ground),
  1162 N below it, mean 401.4 N; KE/IE max 0.087 (not quasi-static); energy balance
  error 3.0e-15. Peak shear stress 949 kPa at 11 mm — the stem is still being cut below
  the ground — so the site II > site I row fails. At the last step 2.5 J of its 5.4 J kinetic energy
  are in the 31 082 free SPG particles (29 % of the soil; up to 15.6 m/s), 1.7 J in the selective
  added mass of the stubble's deformation modes, 0.26 J in 82 nodes left by eroded elements.

Rerun on 2026-12-23 with the blade force split by part (``force_on_{soil,stem,roots}_N``; site II
by ``make run``, identical to the digit: 468.0 N, 216.7 kPa at 19 mm; site I 5 635 steps, 54 min,
mean 369.7 N, the maxima, the peak τ and KE/IE 0.087 as before). Site II: the roots carry 351.9 of
the 415.4 N at the 19 mm peak. Site I: the stem carries 95–99 % of the force down to 46 mm (its
bottom is at 51 mm) and ≥ 5 % to the end of the stroke — the split top of the stem (nodes that
started 49–76 mm above the ground, of live elements) is clamped on the blade and rides down 192 mm
with it — so "after its stem cut" has no sample (NaN, the row fails); with the stem's force
subtracted from each sample site I peaks at 23.5 kPa at 16 mm and that row passes. §3.2 says only
that the stem-cutting data were omitted; which reading the authors applied is not stated, so the
stem-included row stays, and fails.
Site I at 0.25 m/s over the whole stroke (2026-12-23, 11 269 steps; E3: KE/IE 0.035, but its mean
force differs from the 0.5 m/s run's by 25 %): peak τ 342.2 kPa at 11 mm with the stem, 27.9 kPa at
21 mm without its force, the stem still ≥ 5 % of the force to the end.

Since 2026-12-25 each case runs at its default speed (``spgfem.shear.default_speed``): site I at
0.25 m/s, where it is quasi-static (E3), site II and soil only at 0.5 m/s. Site I's rows are then
those of the 0.25 m/s run (Morton numbering, 2026-12-25, 11 269 steps): peak τ 414.2 kPa at 11 mm
with the stem (site II > site I fails), 30.6 kPa at 21 mm without its force (passes), the stem
≥ 5 % of the force to the end (no sample after the stem cut; fails).
"""
from __future__ import annotations

from math import nan

from verification import harness
from verification._shear_runs import resolution, shear_run

TITLE = "root-soil shear: site II > site I, peak-stress depth 100-150 mm, root-soil > soil-only"
QUICK = False
SOURCE = "maize-root-soil-FEM-SPG paper, Sections 3.3.1-3.3.2 (simulated peak at 116 mm)"


def _mm(depth_m) -> str:
    return "never" if depth_m is None else f"{depth_m * 1e3:.0f} mm of cut"


def _after_stem(r) -> str:
    tau = r.get("peak_shear_stress_after_stem_Pa", nan)
    until = _mm(r.get("stem_cut_until_depth_m"))
    if tau == tau:
        return (f"site I {tau / 1e3:.1f} kPa at {r['peak_shear_stress_after_stem_depth_m'] * 1e3:.0f} mm once the stem "
                f"carries < 5 % of the force (until {until})")
    return f"site I: no sample once the stem carries < 5 % of the force (it does until {until})"


def run(ctx):
    import os

    if os.environ.get("SPGFEM_VERIFY_COMPOSITE") != "1":
        reason = ("composite shear runs (sites I, II) at the default mesh, 2 cores: site II 14 min (make run), "
                  "site I about 1.5 h at its default 0.25 m/s (its blade starts above the 84 mm stem; see the docstring); "
                  "set SPGFEM_VERIFY_COMPOSITE=1 to run them")
        return [harness.not_run("E2_root_soil", reason, q) for q in
                ("peak shear stress site II − site I, stem cut included",
                 "peak shear stress site II − site I after its stem cut",
                 "peak shear stress site II − site I, site I's stem force subtracted", "peak shear stress depth, site II (≥ 100 mm)",
                 "peak shear stress depth, site II (≤ 150 mm)", "max force site II − soil only")]
    s1 = shear_run(ctx, "I")
    s2 = shear_run(ctx, "II")
    s0 = shear_run(ctx, "soil-only")
    r1, r2, r0 = s1["results"], s2["results"], s0["results"]
    speeds = " / ".join(f"{s['inputs']['config']['speed']:g}" for s in (s1, s2, s0))
    note = f"resolution {resolution()}, site I / II / soil only at {speeds} m/s (each case's default)"
    rows = [
        harness.compare("E2_root_soil", "peak shear stress site II − site I, stem cut included", r2["peak_shear_stress_Pa"] - r1["peak_shear_stress_Pa"],
                        0.0, 0.0, unit="Pa", source=SOURCE, mode="ge",
                        note=f"{note}; site I {r1['peak_shear_stress_Pa'] / 1e3:.1f} kPa, site II {r2['peak_shear_stress_Pa'] / 1e3:.1f} kPa"),
        harness.compare("E2_root_soil", "peak shear stress site II − site I after its stem cut",
                        r2.get("peak_shear_stress_after_stem_Pa", nan) - r1.get("peak_shear_stress_after_stem_Pa", nan),
                        0.0, 0.0, unit="Pa", source=SOURCE + "; site I without its stem-cutting data, as the paper's §3.2",
                        mode="ge",
                        note=f"{note}; {_after_stem(r1)}, site II {r2.get('peak_shear_stress_after_stem_Pa', nan) / 1e3:.1f} kPa"),
        harness.compare("E2_root_soil", "peak shear stress site II − site I, site I's stem force subtracted",
                        r2.get("peak_shear_stress_without_stem_Pa", nan) - r1.get("peak_shear_stress_without_stem_Pa", nan),
                        0.0, 0.0, unit="Pa", mode="ge",
                        source=SOURCE + "; the other reading of §3.2: τ′ = (F − F_stem)/(w·d), the soil and roots alone",
                        note=(f"{note}; site I {r1.get('peak_shear_stress_without_stem_Pa', nan) / 1e3:.1f} kPa at "
                              f"{r1.get('peak_shear_stress_without_stem_depth_m', nan) * 1e3:.0f} mm, site II "
                              f"{r2.get('peak_shear_stress_without_stem_Pa', nan) / 1e3:.1f} kPa")),
        harness.compare("E2_root_soil", "peak shear stress depth, site II (≥ 100 mm)", r2["peak_shear_stress_depth_m"] * 1e3,
                        100.0, 0.0, unit="mm", source=SOURCE, mode="ge",
                        note=(f"{note}; the maximum force (the peak of F/A at a constant area A) lies at "
                              f"{r2.get('max_force_depth_m', nan) * 1e3:.0f} mm")),
        harness.compare("E2_root_soil", "peak shear stress depth, site II (≤ 150 mm)", r2["peak_shear_stress_depth_m"] * 1e3,
                        150.0, 0.0, unit="mm", source=SOURCE, mode="le", note=note),
        harness.compare("E2_root_soil", "max force site II − soil only", r2["max_force_N"] - r0["max_force_N"],
                        0.0, 0.0, unit="N", source=SOURCE, mode="ge",
                        note=f"{note}; site II {r2['max_force_N']:.1f} N, soil only {r0['max_force_N']:.1f} N"),
    ]
    return rows
