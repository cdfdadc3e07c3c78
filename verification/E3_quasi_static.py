"""E3 — the shear runs are quasi-static (max E_kin/E_int ≤ 0.05 over the loading phase, the
criterion of :mod:`spgfem.quasistatic`) and their energy balance error is below 5 %.

The second part of the documented criterion is the two-speed check: the soil-only run at half the
default speed (0.25 m/s) must give a peak and a mean force within 10 % of the default run's, over
their common displacement range (:func:`spgfem.quasistatic.force_difference`).

Each case runs at its default speed (:func:`spgfem.shear.default_speed`, since 2026-12-25): 0.5 m/s
for soil only on the default and fine meshes and for site II on the default mesh, measured
quasi-static there, 0.125 m/s for site I on the coarse mesh, and 0.25 m/s for site I on the other
meshes and every other case, where 0.5 m/s failed or was not measured (docs/shear.md, *The default
speed of each case*); the figures below are those of the default mesh. With ``SPGFEM_VERIFY_COMPOSITE=1`` the rows are: site II against
0.25 m/s; site I's whole stroke at 0.25 m/s against 0.125 m/s over the stem cut (the first
:data:`SITE_I_CHECK_STROKE` of cut; the 0.125 m/s whole stroke would take about 3 h for the part
where the 0.5 and 0.25 m/s runs already agree), with an informative row that site I's KE/IE at
0.5 m/s is still above 0.05; and with ``SPGFEM_VERIFY_COMPOSITE_FINE=1`` site II's fine mesh at
its 0.25 m/s against 0.5 m/s (the cheaper of the two neighbours), with the same informative row
for its 0.5 m/s run. The measurements
below name the speeds they were made at; before 2026-12-25 every default was 0.5 m/s.
Measured (default resolution, 2026-12-15, ``spgfem verify --case E3_quasi_static``, 253 s): on the
common displacement grid 0.25 vs 0.5 m/s peak 216.8 vs 224.2 N (3.3 %), mean 128.1 vs 129.4 N (1.0 %);
KE/IE max 0.006 vs 0.016. At 1 m/s the run is not quasi-static: 269.2 N max (+24 % on 0.25 m/s),
KE/IE max 0.064.

Site II (default mesh, 2026-12-18, two ``spgfem shear --site II`` runs, 2 threads): 0.5 m/s (24.0
min) against 0.25 m/s (7 682 steps, 48 min) over their common range, 0–144 mm of cut: peak 463.4
vs 467.0 N (0.8 %), mean 251.1 vs 250.4 N (0.3 %) — quasi-static by the two-speed check; KE/IE max
0.045 vs 0.024 (0.017 without the free particles' and eroded nodes' kinetic energy). The 0.25 m/s
run stopped at step 7 682 (145 mm of the 150 mm cut) on the blade's penetration guard: soil
particle 63900 (not free, 0.39 g after mass scaling) hit the blade at 28 m/s. Cause and fix
(SPGPart.raise_point_steps, SPGPart.check_volumes): an integration point made unstable by a
reference update, then crushed particles that inverted. Resumed with the volume rule: the whole cut,
467.6 N max, 269.4 N mean, KE/IE 0.024; against the 0.5 m/s run with both rules (474.8 N, 274.2 N,
KE/IE 0.044, 24.1 min) over the whole cut peak 1.5 %, mean 1.3 % (the slow run's first 7 548 steps
ran without the rules). One code on one machine (2026-12-24, the solver of ef39833, ``make run`` and
``spgfem shear --site II --speed 0.25``; the rows with ``SPGFEM_VERIFY_COMPOSITE=1``): peak 470.3
vs 470.1 N (0.04 %), mean 249.5 vs 250.1 N (0.24 %), KE/IE max 0.044 vs 0.023 — passes.

Site I (default mesh, 2026-12-23; the rows with ``SPGFEM_VERIFY_COMPOSITE=1``): at 0.5 m/s KE/IE max
0.087 (fails). ``spgfem shear --site I --speed 0.25`` over the whole stroke (11 269 steps, 1 h 45 min
on 2 threads): KE/IE max 0.035 (0.028 without debris), energy balance error 1.4e-15 — the energy
rows pass; two-speed check over the common range: peak 1815.8 vs 1835.4 N (1.1 %, the stem above
the ground) passes, mean 472.6 vs 631.7 N (25 %) fails. The stem cut below the ground is rate
dependent between the two speeds (max below the ground 506.8 vs 1196.8 N); from about 60 mm of cut
on the two runs agree within the samples' scatter. 0.25 m/s is slow enough (2026-12-25, solver of
9606052; since the per-case default speeds these are this module's site I rows): ``--speed 0.125
--stroke-mm 60`` against ``--speed 0.25 --stroke-mm 60`` over the common 0–148.9 mm of travel (the
stem above the ground and the first 60 mm of cut) gives peak 1766.1 vs 1808.6 N (2.3 % of the
0.25 m/s run's, as E3 reports it), mean 681.6 vs 698.6 N (2.4 %; 2.5 % against the whole-stroke
0.25 m/s run, E3's base), KE/IE max 0.024 and 0.032 — both criteria pass; the 0.25 m/s run's whole stroke (extended by ``--resume``) has KE/IE
max 0.032 and balance error 1.0e-14 (docs/shear.md, *The three cases at the default mesh*).

Site II, fine mesh (the rows with ``SPGFEM_VERIFY_COMPOSITE_FINE=1`` as well; 2026-12-24): at
0.5 m/s KE/IE max 0.055 at 30 mm of cut (fails; 471.9 N max, 266.6 N mean, 5 449 steps, 1:30:44 on
the first machine); at 0.25 m/s (10 899 steps, 2.2 h of integration on the second machine, the
``--stroke-mm 45`` run extended by ``--resume``) KE/IE max 0.037 at 80 mm (0.023 without debris),
472.4 N max, 267.4 N mean; against the 0.5 m/s fine run on the same machine (472.3 N, 267.9 N,
KE/IE 0.055) the two-speed check gives peak 0.31 %, mean 0.26 % — the fine mesh passes at half the
speed.

With the length-scaled bond failure (``ShearConfig.bond_fs_length`` = the paper's spacing, an
option; docs/shear.md, *Bond failure with a length scale*), two informative rows: measured
2026-12-24 on the default mesh, peak 165.0 vs 188.8 N (11.9 %, failed), mean 5.7 % — the default
mesh is then rate dependent (0.125 m/s agrees with 0.25 m/s within 1.6 %), which is why the option
is not the default; the 6 mm and 4 mm soil pass with 0.9 % and 0.6 %.

With a refinement band of 6 mm soil along the cutting plane on the default mesh as well
(``cut_band_size`` = :data:`spgfem.shear.LENGTH_SCALED_CUT_BAND` of the verification's resolution;
informative rows, site II's with ``SPGFEM_VERIFY_COMPOSITE=1``), measured 2026-12-24: soil only
peak 187.6 vs 189.9 N over the common range (1.2 %), mean 2.4 %, KE/IE max 0.032 / 0.018; site II peak 476.5 vs 470.9 N
(1.2 %), mean 2.2 %, but KE/IE max 0.054 at 0.5 m/s (24 mm of cut, as the brace roots fail;
0.046 without debris) against 0.031 at 0.25 m/s — quasi-static by the forces, not by the energy
criterion at the default speed (docs/shear.md, *A refinement band with the length-scaled bond
failure*).
"""
from __future__ import annotations

from pathlib import Path

from verification import harness
from verification._shear_runs import resolution, shear_run

TITLE = "shear runs: quasi-static verdict and energy balance < 5 %"
QUICK = False
SOURCE = "VERIFICATION.md E3; CONTACT_AND_BOUNDARIES.md (quasi-static loading)"


def _energy_rows(s, label: str) -> list:
    qs = s["quasi_static"]["energy_ratio"]
    res = s["inputs"]["config"]["resolution"]
    every = s.get("energies_sampled_every_m", s["inputs"]["config"].get("energy_every"))
    sampled = ""
    if every is not None and every > 0.5e-3 * (1 + 1e-9):
        sampled = (f"; energies sampled every {every * 1e3:g} mm (a run from before energy_every): the "
                   "maximum may lie between the samples, up to about 10 % higher (docs/shear.md)")
    return [harness.compare("E3_quasi_static", f"max KE/IE, {label}", qs.get("ke_ie_max", float("nan")), 0.05, 0.0,
                            source=SOURCE, mode="le",
                            note=f"resolution {res}, v_sim {s['inputs']['config']['speed']} m/s{sampled}"),
            harness.compare("E3_quasi_static", f"energy balance error, {label}", s["energies"]["balance_error"], 0.05,
                            0.0, source=SOURCE, mode="le", note=f"resolution {res}")]


def _two_speed_rows(ctx, site: str, res: str | None = None, label: str = "", factor: float = 0.5,
                    other: dict | None = None, **kw) -> tuple[list, dict]:
    """Peak and mean force rows of the two-speed check of the case's default-speed run against a run
    at ``factor`` × that speed (half by default; 2 where the faster run is the cheaper one and the
    check is that the default's force does not change with the speed) at the verification's
    resolution or ``res``, with the ShearConfig fields ``kw`` (the other run also with ``other``,
    e.g. a shorter stroke: the comparison is over the common range); ``label`` ends the row's name;
    the differences are relative to the default-speed run's. Returns the rows and the other run's
    summary."""
    from spgfem.quasistatic import force_difference
    from spgfem.shear import ShearRecord

    res = res or resolution()
    base = shear_run(ctx, site, res, **kw)
    v0 = float(base["inputs"]["config"]["speed"])
    v1 = factor * v0
    run1 = shear_run(ctx, site, res, speed=v1, **dict(kw, **(other or {})))
    a = ShearRecord.read_csv(Path(base["out_dir"]) / "force_displacement.csv").arrays()
    b = ShearRecord.read_csv(Path(run1["out_dir"]) / "force_displacement.csv").arrays()
    cmp = force_difference(a["displacement"], a["force"], b["displacement"], b["force"])
    note = (f"resolution {res}: {v0:g} m/s (default) peak {cmp['peak_a']:.1f} N, mean {cmp['mean_a']:.1f} N; "
            f"{v1:g} m/s peak {cmp['peak_b']:.1f} N, mean {cmp['mean_b']:.1f} N (common displacement range); "
            f"KE/IE max {run1['quasi_static']['energy_ratio'].get('ke_ie_max', float('nan')):.3g} at {v1:g} m/s")
    where = site if res == resolution() else f"{site} {res}"
    lo, hi = sorted((v0, v1))
    rows = [harness.compare("E3_quasi_static", f"two-speed check, {where}: {q} force {lo:g} vs {hi:g} m/s{label}",
                            cmp[f"{q}_diff"], cmp["limit"], 0.0, source=SOURCE, mode="le", note=note)
            for q in ("peak", "mean")]
    return rows, run1


def _above_limit_row(s, label: str) -> object:
    """Informative: a run at a speed above the case's default is still not quasi-static (KE/IE max
    > 0.05) — why the default is the slower speed; the row fails, and flags, when the faster speed
    would pass the energy criterion."""
    qs = s["quasi_static"]["energy_ratio"]
    return harness.compare("E3_quasi_static", f"max KE/IE above 0.05, {label} (why the default is slower; informative)",
                           qs.get("ke_ie_max", float("nan")), 0.05, 0.0, source=SOURCE, mode="ge",
                           note=f"resolution {s['inputs']['config']['resolution']}, v_sim {s['inputs']['config']['speed']} m/s")


def _cut_band_rows(ctx, sites) -> list:
    """Informative: the two-speed rows of the length-scaled FS with the cut band of the
    verification's resolution (:data:`spgfem.shear.LENGTH_SCALED_CUT_BAND`), and at the composite
    sites the energy rows of both speeds (site II's KE/IE at 0.5 m/s is why it is not the default)."""
    from spgfem.shear import LENGTH_SCALED_CUT_BAND, PAPER_PARTICLE_SPACING

    res = resolution()
    if res not in LENGTH_SCALED_CUT_BAND:
        return [harness.not_run("E3_quasi_static", f"no cut band of the length-scaled FS at the {res} resolution "
                                f"(LENGTH_SCALED_CUT_BAND: {', '.join(LENGTH_SCALED_CUT_BAND)})",
                                "two-speed check, length-scaled FS + cut band (informative)")]
    band = dict(bond_fs_length=PAPER_PARTICLE_SPACING, cut_band_size=LENGTH_SCALED_CUT_BAND[res])
    label = f"length-scaled FS + cut band {band['cut_band_size'] * 1e3:g} mm (informative)"
    rows = []
    for site in sites:
        two, slow = _two_speed_rows(ctx, site, label=", " + label, **band)
        if site != "soil-only":
            rows += (_energy_rows(shear_run(ctx, site, **band), f"{site}, {label}")
                     + _energy_rows(slow, f"{site} at {slow['inputs']['config']['speed']:g} m/s, {label}"))
        rows += two
    return rows


SITE_I_CHECK_STROKE = 0.06   # m of cut: the stem cut, where site I's 0.5 and 0.25 m/s runs differ


def _site_I_rows(ctx) -> list:
    """Site I at its default speed (its energy rows are run()'s), as on the default mesh: the
    two-speed check of its whole-stroke 0.25 m/s run against 0.125 m/s (on the coarse mesh 0.125
    against 0.0625 m/s) over the first :data:`SITE_I_CHECK_STROKE` of cut — the stem
    cut, where 0.5 and 0.25 m/s differ; beyond it they agree within the samples' scatter, and the
    whole stroke at 0.125 m/s would take about 3 h — with the 0.125 m/s run's energy rows, and the
    0.5 m/s run's KE/IE above 0.05 (informative: why the default is 0.25 m/s)."""
    label = f", first {SITE_I_CHECK_STROKE * 1e3:g} mm of cut"
    two, slow = _two_speed_rows(ctx, "I", label=label, other=dict(stroke=SITE_I_CHECK_STROKE))
    v0 = shear_run(ctx, "I")["inputs"]["config"]["speed"]
    fast = shear_run(ctx, "I", speed=2.0 * v0)
    return (_energy_rows(slow, f"I at {slow['inputs']['config']['speed']:g} m/s{label}") + two
            + [_above_limit_row(fast, f"I at {2.0 * v0:g} m/s")])


def run(ctx):
    import os

    composite = os.environ.get("SPGFEM_VERIFY_COMPOSITE") == "1"
    rows = []
    for site in ("soil-only", "II", "I") if composite else ("soil-only",):
        rows += _energy_rows(shear_run(ctx, site), site)
    two, _ = _two_speed_rows(ctx, "soil-only")
    rows += two
    # the length-scaled bond failure (an option): why it is not the default (docstring), and the
    # same with the refinement band along the cutting plane that removes the rate dependence
    from spgfem.shear import PAPER_PARTICLE_SPACING
    rows += _two_speed_rows(ctx, "soil-only", label=", length-scaled FS (informative)",
                            bond_fs_length=PAPER_PARTICLE_SPACING)[0]
    rows += _cut_band_rows(ctx, ("soil-only", "II") if composite else ("soil-only",))
    # site II is the main job's case: its default speed (0.5 m/s on the default mesh) against half of
    # it, with the half-speed run's energy rows
    if composite:
        two, slow = _two_speed_rows(ctx, "II")
        rows += _energy_rows(slow, f"II at {slow['inputs']['config']['speed']:g} m/s") + two
        rows += _site_I_rows(ctx)
    # site II's fine mesh (E4's fine run), at its default 0.25 m/s against 0.5 m/s: about 2.3 h + 1.5 h on 2 cores
    if composite and os.environ.get("SPGFEM_VERIFY_COMPOSITE_FINE") == "1" and resolution() != "fine":
        rows += _energy_rows(shear_run(ctx, "II", "fine"), "II fine")
        two, fast = _two_speed_rows(ctx, "II", "fine", factor=2.0)
        rows += [_above_limit_row(fast, f"II fine at {fast['inputs']['config']['speed']:g} m/s")] + two
    return rows
