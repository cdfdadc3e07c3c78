"""E4 — resolution: the maximum blade force changes by < 10 % between the default and the next finer
resolution (VERIFICATION.md E4); soil only, and site II on request.

Rows: coarse → default (informative) and default → fine (the bar). Each mesh runs at its default
speed (:func:`spgfem.shear.default_speed`, since 2026-12-25): the soil-only coarse mesh and site
II's coarse and fine meshes at 0.25 m/s, where they are quasi-static, the others at 0.5 m/s (soil
only coarse → default is then 175.5 → 224.7 N, +28.0 %; at 0.5 m/s 183.6 N, +22.4 %; the bar's
default → fine is unchanged). The soil-only fine mesh has
37 390 particles (201 758 tetrahedra) and runs the whole stroke in about 4–10 min on one thread, so
it is part of the case; ``SPGFEM_VERIFY_FINE=0`` skips it (reported as not run). With it come four
informative rows: whether the fine and the default force behave as a plastic limit load (K, G × 2
gives 1, COH × 0.5 gives 0.5 of the Table 3 force): about 10 min more on one thread (2026-12-24:
fine 0.963 and 0.459, default 1.379 and 0.639; below). ``SPGFEM_VERIFY_SOIL_FINER=1`` adds the
soil-only run with 3.5 mm soil (informative: the change from fine, −36.6 %, and the maximum
against the measured 200.1 N, −2.5 %). Six more informative rows run the length-scaled bond
failure (``ShearConfig.bond_fs_length`` = the paper's 3.859 mm spacing; docs/shear.md, *Bond
failure with a length scale*): default → fine −3.2 % at 0.5 m/s and +18.6 % at 0.25 m/s, fine
182.7 N against 200.1 N (−8.7 %) — its mean force levels off from 6 to 3.5 mm soil (2.5 mm +9.6 %),
but its default mesh is rate dependent; and the same with a refinement band along the cutting
plane (``cut_band_size`` = :data:`spgfem.shear.LENGTH_SCALED_CUT_BAND`, 6 / 4 mm on the default /
fine mesh; docs/shear.md, *A refinement band with the length-scaled bond failure*): default → fine
+5.9 % at 0.5 m/s and +2.6 % at 0.25 m/s, default 188.1 N against 200.1 N (−6.0 %) — the bar met
at both speeds. Neither is the default: with the band site II's KE/IE max is 0.054 at 0.5 m/s (E3),
and the composite's fine mesh and site I at 0.25 m/s have not been run with it.

Measured 2026-12-18, after the COND_FREE rule (``spgfem.spg.rk``) — the fine run no longer stops
on the blade's penetration guard: ``spgfem shear --site soil-only --resolution fine`` completed,
4 640 steps, 579 s on one thread (cores shared), F_max 304.0 N at 101 mm cut depth, mean 207.1 N,
KE/IE max 0.013, energy balance error 2.2e-15. Against the default mesh (224.7 N at 115 mm, mean
132.5 N): **+35.3 %** maximum, +56 % mean — E4 fails, and so would E1 on the fine mesh (+51.9 %
of the measured 200.1 N). Over 0–111 mm the fine maximum is 304.0 N, the 308.9 N of the stopped
run below within 1.6 %. With the SPG step rules of the same evening (``SPGPart.raise_point_steps``:
58 dynamic mass events, 45 points and 17 particles raised, 0.038 kg; ``volume_fail``: no particle)
the fine run gives 307.7 N, mean 205.6 N, KE/IE 0.013 (430 s on one thread, cores shared); the
default run is unchanged to the digit (no event): +36.9 %. (The 66 434 recorded for the runs below is the node count geometry/mesh.py
lists for the fine soil-only mesh, outer soil included; today's inner soil has 37 390 particles.)

Measured earlier (soil only, 2026-12-14/15, 2 cores; docs/shear.md): coarse 183.6 N → default
224.7 N (+22 %); fine stopped at 86 mm with ≥ 269 N. Refining only the blade path
(``--cut-band-mm``, ±10 mm around the cutting plane, on the default mesh): 4 mm band 223.9 N
(18 808 particles), 2.5 mm band 161.8 N (47 090 particles, −28 %). The maximum force is not
converged under either refinement, and it depends on the SPG support relative to the 5 mm blade
(dilation 1.3 / 1.5 / 1.8: 352.2 / 224.7 / 89.4 N on the default mesh). With the contact thickness
held fixed (``--sst-mm 1.45``, the 2.5 mm band's median of the default 0.5 V^{1/3}) the 4 mm band
gives 192.2 N: 4 → 2.5 mm is still −16 % at a fixed contact model. Open.

Lead, measured 2026-12-18 (soil only, 0.5 m/s, 2 threads; ``ShearConfig(stabilization_eta=…)``,
not yet a default, so the rows above are unchanged): the SPG displacement-smoothing penalty
carries much of the blade force. Default mesh: F_max 224.7 / 175.9 / 142.9 N at η = 0.05 / 0.01 /
0 (mean 132.5 / 111.2 / 99.4 N; KE/IE max 0.016 / 0.044 / 0.079). Its stiffness W = V η C / h²
resists the cut's displacement jump with a force per area ∝ η C δ / h, which grows under
refinement — and almost no bond breaks (broken-bond fraction at most 2–4·10⁻⁴ in these runs), so
the penalty acts across the cut. At η = 0.01 coarse → default is 173.8 → 175.9 N (+1.2 %, against +22.4 % at η = 0.05) and
the 4 mm cut band gives 189.5 N (+7.7 %; mean 154.2 N, the contact thickness as above); 0.25 vs
0.5 m/s 176.3 vs 175.9 N (+0.2 %). But the coarse run's KE/IE max is 0.075 at η = 0.01 (> 0.05;
0.023 at 0.25 m/s, F_max 166.5 N), E1 would read 175.9 N (−12.1 % of 200.1 N), and the fine mesh
is not run. And the dependence is not smooth: at η = 0.02 coarse → default is 173.5 → 215.7 N
(+24 %; KE/IE 0.059 / 0.025) — the coarse force hardly moves with η (183.6 / 173.5 / 173.8 N at
0.05 / 0.02 / 0.01), the default one jumps between 0.01 and 0.02 — so the +1.2 % at 0.01 may be
a coincidence of two curves.

The fine mesh closes the lead (2026-12-18, 66 434 particles, one thread each, both stopped by
the blade's penetration guard — a particle pushed 2.3–2.5 mm into the 5 mm blade — at 111 mm
(η = 0.05, step 3581) and 86 mm (η = 0.01, step 2768)). Maximum force over the depth both reached:

========  ==============  =========  =========  =========  ========================
η         depth range     coarse     default    fine       default → fine
========  ==============  =========  =========  =========  ========================
0.05      0–111 mm        169.8 N    200.7 N    308.9 N    +54 % (mean 103 → 114 → 193 N)
0.01      0–86 mm         159.4 N    155.0 N    227.0 N    +46 % (mean 86 → 86 → 150 N)
========  ==============  =========  =========  =========  ========================

So the force grows with uniform refinement at either η, and the +1.2 % coarse → default at
η = 0.01 was a coincidence: the penalty is not the cause of the growth, and η stays 0.05. What grows
is not found; candidates are the lateral pressure on the blade faces (about 80 % of the force is
their friction) once the particles are smaller than the 5 mm blade, and the bonds that do not
break (FS = 0.3). Command: ``spgfem.shear.run(ShearConfig(site="soil-only", resolution="fine",
stabilization_eta=η, vtu=False))``.

Stiffness and strength, measured 2026-12-24 (docs/shear.md, "Stiffness, strength and the
resolution"; ``spgfem shear --site soil-only --resolution R --soil K=… --soil G=…`` or ``--soil
COH=…``). Default → fine is a function of the yield strain, about COH/G (0.051 for Table 3),
whichever field sets it: −36 / −28 % at × 0.25 (COH × 0.25; K, G × 4), −2 / −4 % at × 0.5, +37 % at
× 1 (Table 3, and COH, K, G × 2, which scales the force by 1.87–2.00 and keeps +37.2 %), +53 / +72 %
at × 2. So no card converges at these meshes (the small changes at × 0.5 are a zero crossing). On
the fine mesh the force behaves as a plastic limit load — nearly independent of K, G (307.7 /
296.3 / 283.5 N at × 1 / 2 / 4) and nearly proportional to COH (0.22 / 0.46 / 1 / 1.50 of the
Table 3 force at × 0.25 / 0.5 / 1 / 2) — with 1–3 % of the bonds broken; on the default mesh it
follows the stiffness (+38 % at K, G × 2) and the cohesion weakly (0.48 / 0.64 / 1 / 1.19), with
0.04 % broken. If the fine mesh is near the limit-load regime, the converged maximum of the Table 3
card is near its fine values scaled by the cohesion, 231–310 N (+15–55 % of the measured 200.1 N),
and the E1 pass at default is that of an under-resolved mesh — a hypothesis a finer mesh would test.

The finer meshes refute it (2026-12-24, evening; ``ShearConfig.soil_size``, ``spgfem shear --site
soil-only --resolution fine --soil-size-mm H``, 2 threads; docs/shear.md, "A soil mesh finer than
fine"). Maximum force at the soil sizes 12 / 8 / 6 / 5.5 / 5 / 4.5 / 4 / 3.5 / 2.5 mm: 183.6 / 224.7 /
286.8 / 332.3 / 307.7 / 242.0 / 213.5 / 195.1 / 160.7 N (mean 111.9 / 132.5 / 186.4 / 228.7 / 205.6 /
179.5 / 165.4 / 145.2 / 118.6 N; 3.5 mm: 103 014 particles, 10:18 wall; 2.5 mm: 270 968, 37:20,
2.08 GiB, KE/IE 0.056, 0.037 without the debris; at 0.25 m/s over 0–60 mm KE/IE 0.027, the mean
within 3.8 % of the 0.5 m/s run's, the peak 14.7 % lower: 137.0 N). The force peaks at 5.5 mm and falls below it
(4.5 → 3.5 mm −19 %, 3.5 → 2.5 mm −18 %); the turn comes where the broken-bond fraction passes about
0.5 % (0.04 / 0.19 / 0.46 % at 8 / 6 / 5.5 mm, 1.1–1.9 % below). With bond failure off
(``bond_fs=10``) it rises from 4.5 to 3.5 mm (510.6 → 598.4 N). At 3.5 mm the force is a limit
load too (K, G × 2: 0.970; COH × 0.5: 0.558), and a fixed contact thickness (SST 1.45 mm: 187.8 N)
changes it by −3.7 %. Our reading (not proven): two discretisation effects of opposite sign set
the soil-only force, the intact soil's resistance growing and the strain-based bond failure (FS,
no length scale) falling under refinement; none of the meshes run (down to 2.5 mm) converges it.
A lead: with FS = 0.3 × 4.5 mm / H set by hand (``--bond-fs``), 4.5 / 4 / 3.5 mm give a mean force
of 179.5 / 189.4 / 181.0 N (max 242.0 / 267.7 / 241.1 N) instead of 179.5 / 165.4 / 145.2 N. ``SPGFEM_VERIFY_SOIL_FINER=1``
adds the 3.5 mm run as two informative rows (about 10 min on 2 cores).

Two more candidates ruled out, measured 2026-12-23 (soil only, 0.5 m/s, one thread beside a site
run; docs/shear.md):

* the soil on the two faces of the blade, which each reference update reconnects through the 5 mm
  blade (support half-widths about 18 / 13 / 8 mm): with the blade visibility criterion
  (``ShearConfig(tool_visibility=True)``, :mod:`spgfem.spg.visibility`) coarse / default / fine give
  339.5 / 345.7 / 269.4 N (mean 179.7 / 234.3 / 174.9 N) — higher, and no closer to converged;
* the contact thickness that scales with the particles (SST = 0.5 V^{1/3}): held at 4 mm for all
  (``contact_sst=4e-3``) coarse / default / fine give 106.5 / 175.8 / 283.7 N (mean 64.4 / 115.4 /
  211.2 N), +65 % and +61 % — the scaling had hidden part of the growth.

F grows about as h^−1.1…−1.5 with the particle size h ≈ 12 / 8.5 / 5.5 mm, all at or above the
blade's 5 mm thickness: the wedge the blade drives into the soil is not resolved at any of these
resolutions, so no default → fine change can be expected below 10 % until the particles along the
blade path are well below 5 mm. (The yield-strain measurements above refine that reading of
2026-12-23: the change is set by COH/G at these meshes, and it changes sign near half the Table 3
value.)

Site II, the composite (measured 2026-12-24, 2 threads, whole stroke at 0.5 m/s; docs/shear.md,
"Resolution of the composite"): coarse / default / fine (131 406 / 108 419 / 386 595 soil
particles) give a maximum force of 482.5 / 468.0 / 471.9 N — coarse → default −3.0 %, **default →
fine +0.8 %** — and a mean of 250.6 / 277.5 / 266.6 N (−4.0 % default → fine). The split of the
maximum does not converge (roots 337.3 → 378.9 N, soil 130.7 → 93.0 N, default → fine): the total
agrees because the two changes cancel. From 125 mm of cut on, where the soil carries most of the
force, the fine force lies 5–31 % above default, the growth of the soil-only rows. The
fine run took 1:30:44 (5 449 steps, peak memory 6.53 GiB), so it is opt-in
(``SPGFEM_VERIFY_COMPOSITE_FINE=1``). The +0.8 % is at the noise floor of the composite: the same
code and mesh on another machine gave the default run 470.3 N max, 273.4 N mean (round-off parts
the runs once the roots fail; docs/shear.md, "The three cases"), so the rows here compare runs of
one machine. The soil-only rows reproduce to the digit across the two machines.
"""
from __future__ import annotations

import os

from verification import harness
from verification._shear_runs import shear_run

TITLE = "max blade force: change between resolutions < 10 % (soil only; site II on request)"
QUICK = False
SOURCE = "VERIFICATION.md E4"


def run(ctx):
    rows = []
    runs = {res: shear_run(ctx, "soil-only", res) for res in ("coarse", "default")}
    coarse, default = (runs[res]["results"]["max_force_N"] for res in ("coarse", "default"))
    rows.append(harness.compare("E4_resolution", "max force coarse → default (informative)", default, coarse, 0.10,
                                unit="N", source=SOURCE,
                                note=f"the bar itself is default → fine; {_speeds(runs)}"))
    if os.environ.get("SPGFEM_VERIFY_FINE") != "0":
        runs["fine"] = shear_run(ctx, "soil-only", "fine")
        fine = runs["fine"]["results"]["max_force_N"]
        rows.append(harness.compare("E4_resolution", "max force default → fine", fine, default, 0.10, unit="N",
                                    source=SOURCE, note=_speeds({res: runs[res] for res in ("default", "fine")})))
        rows += _limit_load_rows(ctx)
        rows += _finer_rows(ctx, fine)
        rows += _length_scaled_rows(ctx)
    else:
        rows.append(harness.not_run("E4_resolution", "fine resolution skipped (SPGFEM_VERIFY_FINE=0; about 10 min "
                                    "on one thread)", "max force default → fine"))
        rows += [harness.not_run("E4_resolution", "needs the fine run (SPGFEM_VERIFY_FINE=0)", q)
                 for q in FINER_QUANTITIES + LENGTH_SCALED_QUANTITIES]
    rows += _composite_rows(ctx)
    return rows


def _speeds(runs: dict) -> str:
    """``coarse / default at 0.25 / 0.5 m/s``: the speeds of the runs {resolution: summary} (each
    resolution's default, spgfem.shear.default_speed)."""
    return (" / ".join(runs) + " at " + " / ".join(f"{s['inputs']['config']['speed']:g}" for s in runs.values())
            + " m/s")


def _limit_load_rows(ctx):
    """Informative: does the soil-only force behave as a plastic limit load (proportional to the
    strength, independent of the stiffness)? The fine and default maxima with K, G × 2 and with
    COH × 0.5, relative to the Table 3 card's, against 1 and 0.5 (module docstring: the fine mesh
    does, the default one does not; about 10 min more on one thread)."""
    from spgfem.shear import ShearConfig

    card = ShearConfig().soil_card()
    rows = []
    for label, override, limit in (("K, G × 2", {"K": 2.0 * card["K"], "G": 2.0 * card["G"]}, 1.0),
                                   ("COH × 0.5", {"COH": 0.5 * card["COH"]}, 0.5)):
        for res in ("fine", "default"):
            base = shear_run(ctx, "soil-only", res)["results"]["max_force_N"]
            scaled = shear_run(ctx, "soil-only", res, soil=override)["results"]["max_force_N"]
            rows.append(harness.compare("E4_resolution", f"{res}: max force at {label} / at Table 3 (informative)",
                                        scaled / base, limit, 0.10, source=SOURCE,
                                        note=f"a plastic limit load gives {limit:g}; {scaled:.1f} / {base:.1f} N"))
    return rows


#: the soil mesh size of the informative run finer than the fine preset (5 mm), m
FINER_SOIL_SIZE = 3.5e-3
FINER_QUANTITIES = ("max force fine → soil 3.5 mm (informative)",
                    "soil 3.5 mm: max force vs measured 200.1 N (informative)")


def _finer_rows(ctx, fine: float):
    """Informative, with ``SPGFEM_VERIFY_SOIL_FINER=1``: soil only with the soil meshed at 3.5 mm
    (``spgfem shear --site soil-only --resolution fine --soil-size-mm 3.5``: 103 014 particles,
    about 10 min on 2 cores): the change from the fine preset, and its maximum against the
    measured 200.1 N (E1's reference; the bar stays E1's at the default mesh)."""
    if os.environ.get("SPGFEM_VERIFY_SOIL_FINER") != "1":
        reason = ("soil only with 3.5 mm soil (103 014 particles, about 10 min on 2 cores); "
                  "set SPGFEM_VERIFY_SOIL_FINER=1 to run it")
        return [harness.not_run("E4_resolution", reason, q) for q in FINER_QUANTITIES]
    s = shear_run(ctx, "soil-only", "fine", soil_size=FINER_SOIL_SIZE)
    finer, mean = s["results"]["max_force_N"], s["results"]["mean_force_N"]
    note = f"{s['counts']['particles']} particles; mean force {mean:.1f} N"
    return [harness.compare("E4_resolution", FINER_QUANTITIES[0], finer, fine, 0.10, unit="N", source=SOURCE, note=note),
            harness.compare("E4_resolution", FINER_QUANTITIES[1], finer, 200.1, 0.15, unit="N",
                            source="maize-root-soil-FEM-SPG paper, Section 3.2 (measured 200.1 N)", note=note)]


LENGTH_SCALED_QUANTITIES = ("length-scaled FS: max force default → fine (informative)",
                            "length-scaled FS: fine max force vs measured 200.1 N (informative)",
                            "length-scaled FS at 0.25 m/s: max force default → fine (informative)",
                            "length-scaled FS + cut band: max force default → fine (informative)",
                            "length-scaled FS + cut band at 0.25 m/s: max force default → fine (informative)",
                            "length-scaled FS + cut band: default max force vs measured 200.1 N (informative)")


def _length_scaled_rows(ctx):
    """Informative: the soil-only default and fine runs with the length-scaled bond failure
    (``ShearConfig.bond_fs_length`` = the paper's particle spacing, 3.859 mm: FS = 0.3 there and
    0.3·L/h elsewhere): the change default → fine and the fine maximum against the measured
    200.1 N at 0.5 m/s (about 3 min more on 2 cores), and the change default → fine at 0.25 m/s,
    where the default mesh is quasi-static in the force (about 7 min more). Measured 2026-12-24:
    188.8 → 182.7 N (−3.2 %), 182.7 N against 200.1 N (−8.7 %), at 0.25 m/s 165.0 → 195.7 N
    (+18.6 %): the default mesh's 0.5 m/s maximum is partly dynamic (docs/shear.md).

    Then the same with a refinement band along the cutting plane
    (:data:`spgfem.shear.LENGTH_SCALED_CUT_BAND`: 6 mm on the default mesh, 4 mm on the fine one;
    about 12 min more): measured 2026-12-24, 188.1 → 199.1 N (+5.9 %) at 0.5 m/s, 191.0 → 196.0 N
    (+2.6 %) at 0.25 m/s, and the default 188.1 N against 200.1 N (−6.0 %)."""
    from spgfem.shear import LENGTH_SCALED_CUT_BAND, PAPER_PARTICLE_SPACING

    def results(band: bool, **speed):
        return {res: shear_run(ctx, "soil-only", res, bond_fs_length=PAPER_PARTICLE_SPACING,
                               **({"cut_band_size": LENGTH_SCALED_CUT_BAND[res]} if band else {}), **speed)["results"]
                for res in ("default", "fine")}

    band = f"cut band {LENGTH_SCALED_CUT_BAND['default'] * 1e3:g} / {LENGTH_SCALED_CUT_BAND['fine'] * 1e3:g} mm; "

    def note(r, prefix=""):
        return prefix + f"mean force default / fine {r['default']['mean_force_N']:.1f} / {r['fine']['mean_force_N']:.1f} N"

    def change(q, r, prefix=""):
        return harness.compare("E4_resolution", q, r["fine"]["max_force_N"], r["default"]["max_force_N"], 0.10,
                               unit="N", source=SOURCE, note=note(r, prefix))

    def vs_measured(q, value, r, prefix=""):
        return harness.compare("E4_resolution", q, value, 200.1, 0.15, unit="N",
                               source="maize-root-soil-FEM-SPG paper, Section 3.2 (measured 200.1 N)",
                               note=note(r, prefix))

    fast, slow = results(False), results(False, speed=0.25)
    band_fast, band_slow = results(True), results(True, speed=0.25)
    q = LENGTH_SCALED_QUANTITIES
    return [change(q[0], fast), vs_measured(q[1], fast["fine"]["max_force_N"], fast), change(q[2], slow),
            change(q[3], band_fast, band), change(q[4], band_slow, band),
            vs_measured(q[5], band_fast["default"]["max_force_N"], band_fast, band)]


def _composite_rows(ctx):
    """Site II, the composite: coarse → default with ``SPGFEM_VERIFY_COMPOSITE=1`` (the default run
    is E2's), default → fine with ``SPGFEM_VERIFY_COMPOSITE_FINE=1`` as well (about 2.3 h on 2 cores
    at the fine mesh's default 0.25 m/s)."""
    if os.environ.get("SPGFEM_VERIFY_COMPOSITE") != "1":
        reason = ("composite runs (site II coarse at 0.25 m/s and default at 0.5 m/s, about 30 and 15 min on 2 cores); "
                  "set SPGFEM_VERIFY_COMPOSITE=1 to run them")
        return [harness.not_run("E4_resolution", reason, q) for q in
                ("site II max force coarse → default", "site II max force default → fine")]
    runs = {res: shear_run(ctx, "II", res) for res in ("coarse", "default")}
    coarse, default = (runs[res]["results"]["max_force_N"] for res in ("coarse", "default"))
    rows = [harness.compare("E4_resolution", "site II max force coarse → default (informative)", default, coarse,
                            0.10, unit="N", source=SOURCE, note=f"the bar itself is default → fine; {_speeds(runs)}")]
    if os.environ.get("SPGFEM_VERIFY_COMPOSITE_FINE") == "1":
        runs["fine"] = shear_run(ctx, "II", "fine")
        fine = runs["fine"]["results"]["max_force_N"]
        rows.append(harness.compare("E4_resolution", "site II max force default → fine", fine, default, 0.10,
                                    unit="N", source=SOURCE, note=_speeds({res: runs[res] for res in ("default", "fine")})))
    else:
        rows.append(harness.not_run("E4_resolution", "site II fine run (386 595 particles, 0.25 m/s, about 2.3 h on 2 cores); set "
                                    "SPGFEM_VERIFY_COMPOSITE_FINE=1 as well to run it",
                                    "site II max force default → fine"))
    return rows
