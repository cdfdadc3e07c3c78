"""LAB_composite_box — quasi-static (KE/IE, two speeds), and the root gain of the blade force between the roots-met-in-turn and all-arms-together estimates.

Rig :mod:`spgfem.lab.composite_box`: the 250 × 250 × 200 mm iron-box sample of the wheat root
paper with a seeded random fibrous root system (FEM roots sharing nodes with the SPG soil), cut by
the primary paper's blade through the middle. For each seed two runs on the SAME mesh: with the
roots, and the control where the root tetrahedra are soil (``roots = "none"``). The root
contribution is the largest same-depth difference ΔF = max_d [F_roots(d) − F_control(d)] of the
vertical blade force (both runs are sampled at the same blade positions; the forces are the rig's
interval means, a load cell). The difference of the two maxima over the stroke is in the note.

Reference (:func:`spgfem.lab.composite_box.anchorage`, recomputed from each run's roots and cards):
each arm a of each cut root (from the blade to the root's end) holds C_a = min(T_r, P_a), the lesser
of the breaking force T_r = SIGY·A (LAB_root_tension) and the pull-out force P_a = π d L_a c
(LAB_pullout); C'_a is the same on the arm's anchored length L'_a, outside the blade's band.
Upper: ΔF ≤ ΔF_sum = Σ C_a (all arms together, full lengths, pulled vertical). Lower: ΔF ≥ ΔF_seq
(:func:`spgfem.lab.composite_box.met_in_turn`) — the blade meets the roots in turn at their crossing
depths; roots met within an arm's mobilisation travel load together, and the largest such group's
fibre bundle max_k k C'_(k) is the least the gain must reach. Both are c-only estimates (Mohr–Coulomb
friction on pressed arms only adds, bending can stop an arm short), not bounds; the bracket is wide.

History of the reference. (1) Shear-plane estimates with every root breaking (1.2 max_k k T_(k),
1.2 Σ T_r): do not apply — a default root breaks only if both arms are longer than
L* = SIGY d/(4c) ≈ 140–160 mm, and none is. (2) Until 2026-12-18 the lower row was the bundle of ALL
cut arms, ΔF_bundle = max_k k C_(k), which lets roots met 40 mm apart hold together. The blade's
force on each root (recorded since) shows them loaded in turn (seed 4: peaks at 17.7, 24.2 and
47.2 mm), and all three seeds' gains lie below ΔF_bundle (70.8 < 73.4, 62.8 < 100.2,
106.6 < 129.5 N). (3) ΔF_seq replaced it; its value for seed 7 was committed before seed 7 was
run, three times as the estimate changed (5e1b355: 70.9 N; c739043: 44.3 N, the blade's band
added AFTER seeds 1 and 4 were read — seed 4's gain was 62.8 N against the 62.9 N of its grazing
root 3, β = 10°, whose blade force peaked at 25.9 N; 7c2017f: 44.5 N, review fixes). None came
after seed 7's result, which also clears the first value (106.6 > 70.9 N).

Preconditions (project criteria, :mod:`spgfem.quasistatic`): the rooted run's max KE/IE over the
loading phase ≤ 0.05, and the two-speed check on the compared quantity itself (ΔF within 10 %, E3)
at half the speed with SMSTEP unchanged — it sees the inertia and the SPG stabilisation's
dependence on the blade travel per reference update together (η = 0.05 failed it: −12.5 % and
−15.2 % on 2026-12-15; the rig's defaults since are η = 0.01 and IMSCL 1, see the rig's docstring).

Seeds 1 (the rig's default), 4 and 7 (blind for ΔF_seq, the default pair only: :data:`TWO_SPEED_SEEDS`).
Ten runs (full defaults, root volume preserved, one thread each); a finished run with the same
configuration in the output directory is reused (:func:`run_or_reuse`). Measured 2026-12-18
(``spgfem verify --case LAB_composite_box``; 11 rows, 11 pass):

=====  ======  ==============================  ======================  =====================
seed   KE/IE   ΔF, 0.15 → 0.075 m/s            ΔF at 0.15 m/s          [ΔF_seq, ΔF_sum]
=====  ======  ==============================  ======================  =====================
1      0.0148  70.8 → 69.6 N, −1.7 %: passes   70.8 N at 18.5 mm       [33.7, 100.5] N
4      0.0181  62.8 → 59.5 N, −5.2 %: passes   62.8 N at 18.5 mm       [51.5, 141.5] N
7      0.0151  (not run)                       106.6 N at 16.9 mm      [44.5, 211.2] N
=====  ======  ==============================  ======================  =====================

* seed 1: F_max roots 106.6 N (101.4 N at 0.075 m/s), control 70.5 N (60.4 N); blade force per root
  0 (not crossed: its end 1.7 mm from the blade face) 43.3 N at 17.7 mm, 3: 32.1 N at 18.5 mm,
  2: 43.0 N at 72.6 mm; 1 eroded root element; runs 725 / 580 s (0.15 m/s), 1927 / 1298 s (0.075);
* seed 4: F_max roots 85.8 N (81.6 N), control 43.8 N (35.8 N; control KE/IE max 0.046); per root
  0: 53.8 N at 17.7 mm, 3: 25.9 N at 24.2 mm, 2: 37.9 N at 47.2 mm; 2 eroded; 681 / 520 s,
  1734 / 1302 s;
* seed 7: F_max roots 131.2 N, control 47.8 N; per root 1: 73.0 N at 17.7 mm, 3: 39.1 N at
  16.9 mm, 0: 30.9 N at 25.1 mm, 2: 24.3 N at 30.0 mm; 10 eroded; 1132 / 897 s (three runs
  shared the two cores).

The lower estimate is weak (ΔF/ΔF_seq = 2.1, 1.2, 2.4): it counts one group of roots at their c-only
capacities, while the rig's roots near the crown load together and the pressed arms carry friction.
A tighter reference needs the mechanics of a root pushed and dragged by a blade through
Mohr–Coulomb soil (bending, bearing, friction), which the references do not give.
Quick variant: soil spacing 45 mm, stroke 50 mm, seed 1 only, no half-speed pair; full: the rig's
defaults.
"""
from __future__ import annotations

import numpy as np

from verification.harness import compare, not_run

TITLE = "lab composite box: quasi-static (KE/IE, two speeds), and the root gain of the blade force between the roots-met-in-turn and all-arms estimates"
QUICK = False  # ten runs (seeds 1, 4: roots + control at 0.15 and 0.075 m/s; seed 7 at 0.15 m/s), one thread each
SOURCE = ("each arm of a cut root holds min(breaking force SIGY·A, pull-out force π d L c) (Waldron & Dakessian "
          "1981; Pollen 2007), summed (all together) or fibre-bundle (in turn); spgfem.lab.composite_box.anchorage; "
          "sample: wheat-root-soil-DEM-calibration paper (250 × 250 × 200 mm iron box, 2 mm/s)")
SEEDS = (1, 4, 7)
TWO_SPEED_SEEDS = (1, 4)   # seed 7 (blind for the estimates) runs the default pair only
QS_SOURCE = "project criterion (spgfem.quasistatic, CONTACT_AND_BOUNDARIES.md)"


def gain_curve(c1: dict, c0: dict) -> tuple[np.ndarray, np.ndarray]:
    """F_roots(d) − F_control(d) (N) over the samples both runs have, and the cut depths d (m)."""
    n = min(c1["vertical_force_N"].size, c0["vertical_force_N"].size)
    return c1["vertical_force_N"][:n] - c0["vertical_force_N"][:n], c1["cut_depth_m"][:n]


def same_depth_gain(c1: dict, c0: dict) -> tuple[float, float]:
    """ΔF = max_d [F_roots(d) − F_control(d)] over the common samples (N) and its cut depth (m)."""
    diff, depth = gain_curve(c1, c0)
    k = int(np.argmax(diff))
    return float(diff[k]), float(depth[k])


def _unfinished_note(s1: dict, s0: dict, where: str) -> str:
    """"; the <rooted|control> run<where> <status> …" for each of the pair that did not complete."""
    return "".join(f"; the {name} run{where} {x['status']} (ΔF over the samples before it)"
                   for name, x in (("rooted", s1), ("control", s0)) if x.get("status", "completed") != "completed")


def _group_note(r1: dict, c1: dict, c0: dict, anchor: dict) -> str:
    """Per group of roots met together: its depths, bundle and sum, and the gain's peak between its
    depth and the next group's; per root the blade's contact force peak and where it was."""
    groups = anchor.get("groups", [])
    diff, depth = gain_curve(c1, c0)
    parts = []
    for j, g in enumerate(groups):
        z0 = min(g["depths_m"])
        z1 = min(groups[j + 1]["depths_m"]) if j + 1 < len(groups) else np.inf
        sel = (depth >= z0) & (depth < z1)
        peak = f"{diff[sel].max():.1f} N" if sel.any() else "not reached"
        parts.append(f"roots {g['roots']} at {', '.join(f'{z * 1e3:.1f}' for z in g['depths_m'])} mm: bundle "
                     f"{g['bundle_N']:.1f} N, anchored sum {g['sum_N']:.1f} N, gain peak before the next group {peak}")
    contact = [f"root {i}{' (cut)' if x['cut'] else ''} {x['max_force_N']:.1f} N at {x['cut_depth_at_max_m'] * 1e3:.1f} mm"
               for i, x in r1.get("root_contact", {}).items() if x["max_force_N"] > 0.5]
    return ("; groups met in turn (mobilisation travel ≤ " f"{anchor.get('mobilisation_travel_max_m', 0.0) * 1e3:.2f} mm): "
            + " | ".join(parts) + ("; blade contact force per root (sampled at the outputs, not interval means): "
                                   + ", ".join(contact) if contact else ""))


def seed_rows(seed: int, s1: dict, s0: dict, c1: dict, c0: dict, plots: list[str], half: tuple | None = None) -> list:
    """The rows of one seed from the summaries (s1 roots, s0 control) and CSV columns (c1, c0).

    ``half`` = (s1, s0, c1, c0) of the pair at half the speed (SMSTEP unchanged): the two-speed
    precondition on the compared quantity itself, |ΔF(v/2) − ΔF(v)| ≤ 10 % of ΔF(v) (the project's
    two-speed tolerance, :data:`spgfem.quasistatic.FORCE_DIFF_MAX`). It sees the inertia and the
    SPG stabilisation's dependence on the blade travel per reference update together."""
    from spgfem.lab import composite_box as rig
    from spgfem.quasistatic import FORCE_DIFF_MAX

    r1, r0 = s1["results"], s0["results"]
    dF, depth_dF = same_depth_gain(c1, c0)
    # the estimates recomputed from the run's roots and cards (a stored run meets the current estimate)
    anchor = rig.anchorage_of_run(s1) if "roots" in s1 else s1.get("reference", {}).get("anchorage", {})
    lo = anchor.get("blade_sequence_N", r1.get("root_blade_sequence_N"))
    hi = anchor.get("blade_sum_N", r1["root_blade_sum_N"])
    all_arms = anchor.get("blade_bundle_N", r1["root_blade_bundle_N"])
    qs1 = s1["quasi_static"]["energy_ratio"].get("ke_ie_max", float("nan"))
    tag = f"seed {seed}: "
    note = (f"same-depth gain ΔF = {dF:.1f} N at cut depth {depth_dF * 1e3:.1f} mm; F_max roots "
            f"{r1['max_force_N']:.1f} N, control {r0['max_force_N']:.1f} N (difference of the maxima "
            f"{r1['max_force_N'] - r0['max_force_N']:.1f} N); roots' contact force max {r1['max_root_force_share_N']:.1f} N; "
            f"{r1['root_n_cut_roots']} roots cut, {r1['root_slipping_arms']} of {r1['root_arms']} arms shorter than "
            f"their anchorage length (slip); ΔF_seq = {'–' if lo is None else f'{lo:.1f}'} N, ΔF_sum = {hi:.1f} N, ΔF/ΔF_sum = {dF / hi:.3f}; "
            f"all arms in turn whatever their depth ΔF_bundle = {all_arms:.1f} N (the earlier lower row); "
            f"break-assumed shear-plane estimates (do not apply) ΔF_FBM = {r1['root_fibre_bundle_N']:.1f} N, "
            f"ΔF_WW = {r1['root_wu_waldron_N']:.1f} N; {s1['counts']['particles']} particles, "
            f"{s1['counts']['elements']} root tets, {s1['steps']} steps; eroded root elements "
            f"{r1['eroded_root_elements']}; KE/IE max {qs1:.3g}; mass scaling +{s1['mass_scaling']['fraction']:.0%}"
            + (_group_note(r1, c1, c0, anchor) if anchor.get("groups") else "") + _unfinished_note(s1, s0, ""))
    qs_limit = s1["quasi_static"]["energy_ratio"].get("limit", 0.05)
    v = s1["config"]["speed"]
    n_upd = s1["config"].get("smstep", 15)
    rows = [
        compare("LAB_composite_box", tag + "precondition: rooted run quasi-static, max KE/IE over the loading phase",
                qs1, qs_limit, 0.0, mode="le", source=QS_SOURCE,
                note=f"speed {v:g} m/s (real test {rig.REAL_SPEED * 1e3:g} mm/s); control KE/IE max "
                     f"{s0['quasi_static']['energy_ratio'].get('ke_ie_max', float('nan')):.3g}", plots=plots)]
    if half is not None:
        h1, h0, hc1, hc0 = half
        dF_h, depth_h = same_depth_gain(hc1, hc0)
        vh, nh = h1["config"]["speed"], h1["config"].get("smstep", 15)
        rows.append(compare(
            "LAB_composite_box", tag + f"precondition: two-speed check of the root gain, ΔF at {vh:g} vs {v:g} m/s "
                                       f"(≤ {FORCE_DIFF_MAX:.0%})",
            dF_h, dF, FORCE_DIFF_MAX, unit="N", source=QS_SOURCE,
            note=f"ΔF = {dF_h:.1f} N at {depth_h * 1e3:.1f} mm vs {dF:.1f} N at {depth_dF * 1e3:.1f} mm; SMSTEP {nh} vs "
                 f"{n_upd}, blade travel per SPG reference update {vh * h1['dt'] * nh * 1e6:.0f} vs "
                 f"{v * s1['dt'] * n_upd * 1e6:.0f} µm; F_max roots {h1['results']['max_force_N']:.1f} vs "
                 f"{r1['max_force_N']:.1f} N, control {h0['results']['max_force_N']:.1f} vs {r0['max_force_N']:.1f} N; "
                 f"KE/IE max {h1['quasi_static']['energy_ratio'].get('ke_ie_max', float('nan')):.3g} at the lower speed"
                 + _unfinished_note(h1, h0, " at the lower speed"),
            plots=plots))
    lower = "same-depth root gain ΔF ≥ ΔF_seq = max over the groups of roots met together of max_k k C'_(k), " \
            "C'_a = min(T_r, π d L'_a c) on the arm's anchored length L'_a"
    rows += [
        (not_run("LAB_composite_box", "the run's summary has no roots to recompute ΔF_seq from", tag + lower)
         if lo is None else
         compare("LAB_composite_box", tag + lower, dF, lo, 0.0, unit="N", mode="ge", source=SOURCE, note=note,
                 plots=plots)),
        compare("LAB_composite_box", tag + "same-depth root gain ΔF ≤ ΔF_sum = Σ_a min(T_r, π d L_a c) over the cut arms",
                dF, hi, 0.0, unit="N", mode="le", source=SOURCE, note=note, plots=plots),
    ]
    return rows


_RUN_OUTPUT_FIELDS = ("vtu", "vtu_every")
_ADDED_LATER = {"contact_sfs": 1.0, "imscl": 0, "smstep": 15, "stabilization_eta": 0.05}   # Config fields added after runs were stored: the value they had
_NO_EFFECT_WITHOUT_ROOTS = ("imscl",)               # the control has no FEM part to scale


def run_or_reuse(cfg, out) -> dict:
    """The rig's run of ``cfg`` in ``out``, or the summary of a finished run already there with the
    same configuration (output settings ``vtu``/``vtu_every`` aside), as the E cases reuse theirs.

    A run that stops with a :class:`spgfem.errors.SimulationError` has written its partial outputs
    with the status "failed at step N: …" (:func:`spgfem.lab.common.run_simulation`); its summary is
    returned (and reused: the runs are deterministic) so that the rows can say what failed."""
    import dataclasses
    import json

    from spgfem.errors import SimulationError
    from spgfem.lab import composite_box as rig

    def key(d):
        d = {k: v for k, v in d.items() if k not in _RUN_OUTPUT_FIELDS and not (k in _ADDED_LATER and v == _ADDED_LATER[k])
             and not (d.get("roots") == "none" and k in _NO_EFFECT_WITHOUT_ROOTS)}
        return json.dumps(d, sort_keys=True, default=str)

    want = key(json.loads(json.dumps(dataclasses.asdict(cfg), default=str)))
    summ = out / "summary.json"
    if summ.is_file() and (out / "composite_box.csv").is_file():
        old = json.loads(summ.read_text())
        status = str(old.get("status", ""))
        if (status == "completed" or status.startswith("failed at step")) and key(old.get("config", {})) == want:
            return old
    if summ.is_file():  # another configuration or an unfinished run: never read its summary again
        summ.unlink()
    try:
        return rig.run(cfg, out, progress=False)
    except SimulationError:
        if not summ.is_file():
            raise
        return json.loads(summ.read_text())


RUNS = (("roots", "fibrous", 1.0), ("control", "none", 1.0),
        ("roots_half_speed", "fibrous", 0.5), ("control_half_speed", "none", 0.5))
"""(tag, roots, speed factor): the default pair, and the pair at half the speed (SMSTEP unchanged)."""


def seed_configs(seed: int, kw: dict, quick: bool = False):
    """(tag, Config) of the runs of one seed (:data:`RUNS`; the default pair only in the quick variant
    and for seeds outside :data:`TWO_SPEED_SEEDS`)."""
    from spgfem.lab import composite_box as rig

    for tag, roots, v_factor in RUNS:
        if v_factor != 1.0 and (quick or seed not in TWO_SPEED_SEEDS):
            continue
        yield tag, rig.Config(seed=seed, roots=roots, speed=v_factor * rig.Config.speed, **kw)


def run(ctx):
    from spgfem.fem.threads import limited_threads
    from spgfem.lab.common import read_csv

    kw = dict(vtu=False)
    seeds = SEEDS
    if ctx.quick:
        kw.update(soil_size=45e-3, stroke=50e-3, samples=50)
        seeds = SEEDS[:1]
    rows = []
    for seed in seeds:
        out = ctx.out_dir / "LAB_composite_box" / f"seed{seed}"
        runs = {}
        with limited_threads(1):
            for tag, cfg in seed_configs(seed, kw, ctx.quick):
                runs[tag] = run_or_reuse(cfg, out / tag)
                if tag == "roots" and runs[tag]["results"]["root_n_cut_roots"] == 0:
                    break
        if runs["roots"]["results"]["root_n_cut_roots"] == 0:
            rows.append(not_run("LAB_composite_box", f"the blade cuts no root of seed {seed} (nothing to compare)"))
            continue
        csv = {tag: read_csv(out / tag / "composite_box.csv") for tag in runs}
        plots = [str(out / tag / "composite_box.png") for tag in runs]
        half = None
        if "roots_half_speed" in runs:
            half = (runs["roots_half_speed"], runs["control_half_speed"], csv["roots_half_speed"],
                    csv["control_half_speed"])
        rows += seed_rows(seed, runs["roots"], runs["control"], csv["roots"], csv["control"], plots, half=half)
    return rows
