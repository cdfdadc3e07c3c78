"""verification._shear_runs: a finished run is reused, and its results are recomputed from its
record with the current spgfem.shear.analyse (a run made before a result key existed reports it)."""
import json
import types

import pytest

from spgfem.shear import (LENGTH_SCALED_CUT_BAND, PAPER_PARTICLE_SPACING, ShearConfig, ShearRecord, analyse,
                          default_speed)
from verification._shear_runs import _MEMO, shear_run


def test_a_finished_run_is_reused_with_its_results_recomputed(tmp_path):
    cfg = ShearConfig(site="I", resolution="coarse", vtu=False)
    out = tmp_path / "shear" / "I_coarse_speed0.125"   # the case's default speed, named as it is not 0.5 m/s
    out.mkdir(parents=True)
    (out / "config.json").write_text(json.dumps(cfg.fingerprint_inputs(), default=str))
    rec = ShearRecord()
    for t, d, f, f_stem in ((0.02, 0.0, 900.0, 900.0), (0.04, 0.012, 800.0, 760.0), (0.06, 0.03, 300.0, 9.0)):
        rec.add(t, t, f, d, 0.1, {"stem": f_stem, "soil": f - f_stem})
    rec.write_csv(out / "force_displacement.csv")
    # a summary written before the stem-dependent keys existed
    (out / "summary.json").write_text(json.dumps({"status": "completed", "results": {"max_force_N": 900.0}}))
    _MEMO.clear()
    try:
        with pytest.MonkeyPatch.context() as mp:
            mp.setattr("spgfem.shear.run", _no_new_run)
            s = shear_run(types.SimpleNamespace(out_dir=tmp_path), "I", "coarse")
    finally:
        _MEMO.clear()
    assert s["out_dir"] == str(out) and s["status"] == "completed"   # reused, not run
    assert s["results"] == analyse(ShearRecord.read_csv(out / "force_displacement.csv"), cfg.tau_min_depth)
    r = s["results"]
    assert r["peak_shear_stress_without_stem_Pa"] == pytest.approx(291.0 / (0.1 * 0.03))
    assert r["peak_shear_stress_after_stem_Pa"] == pytest.approx(300.0 / (0.1 * 0.03))   # 9 N of 300 N: 3 %
    assert r["stem_cut_until_depth_m"] == 0.012


def _rows_of(case, out_dir):
    """The rows of a verification case run on the finished runs under ``out_dir``."""
    _MEMO.clear()
    try:
        return case.run(types.SimpleNamespace(out_dir=out_dir))
    finally:
        _MEMO.clear()


def _finished_run(root, site, speed, peak, ke_ie, res="default", summary=None, **extra):
    """A finished run's directory as shear_run leaves it (config, record, summary; ``summary``
    adds keys), with the ShearConfig fields ``extra`` (the directory named by shear_run's _tag);
    ``speed`` None: the case's default."""
    from verification._shear_runs import _tag

    speed = default_speed(site, res) if speed is None else speed
    kw = dict(extra, **({} if speed == default_speed(site, res) else {"speed": speed}))
    cfg = ShearConfig(site=site, resolution=res, vtu=False, **kw)
    named = dict(extra, **({} if speed == 0.5 else {"speed": speed}))   # shear_run's naming
    out = root / "shear" / (f"{site}_{res}" + "".join(_tag(k, v) for k, v in sorted(named.items())))
    out.mkdir(parents=True)
    (out / "config.json").write_text(json.dumps(cfg.fingerprint_inputs(), default=str))
    rec = ShearRecord()
    for t, d, f in ((0.0, 0.0, 0.0), (0.1, 0.05, peak), (0.2, 0.1, 0.5 * peak)):
        rec.add(t, d, f, d, 0.1, {"soil": f})
    rec.write_csv(out / "force_displacement.csv")
    (out / "summary.json").write_text(json.dumps({
        "status": "completed", "inputs": {"config": {"speed": speed, "resolution": res}},
        "energies": {"balance_error": 1e-14},
        "quasi_static": {"energy_ratio": {"ke_ie_max": ke_ie}}, **(summary or {})}))


def test_E3_with_the_composite_checks_both_sites_at_two_speeds(tmp_path, monkeypatch):
    """With SPGFEM_VERIFY_COMPOSITE=1, E3 reports the energy rows of soil only, site II and site I
    and the two-speed rows of all three (site II is the main job; README, E3), and the informative
    rows of the length-scaled FS without and with the default mesh's cut band (site II's energy
    rows at both speeds with the band)."""
    from verification import E3_quasi_static

    monkeypatch.setenv("SPGFEM_VERIFY_COMPOSITE", "1")
    monkeypatch.setattr("spgfem.shear.run", _no_new_run)
    monkeypatch.delenv("SPGFEM_VERIFY_SHEAR_RESOLUTION", raising=False)
    peaks = {("soil-only", 0.5): 200.0, ("soil-only", 0.25): 190.0, ("II", 0.5): 468.0, ("II", 0.25): 400.0,
             ("I", 0.5): 1800.0, ("I", 0.25): 1790.0}
    for (site, v), p in peaks.items():
        _finished_run(tmp_path, site, v, p, 0.04 if v == 0.25 else 0.06)
    # site I's default is 0.25 m/s; its whole stroke is checked against 0.125 m/s over the stem cut
    _finished_run(tmp_path, "I", 0.125, 1760.0, 0.02, stroke=0.06)
    # the directories mean what they did before the per-case defaults: I_default is the 0.5 m/s run
    assert (tmp_path / "shear" / "I_default_speed0.25").is_dir() and (tmp_path / "shear" / "I_default").is_dir()
    for v, p in ((0.5, 188.0), (0.25, 165.0)):
        _finished_run(tmp_path, "soil-only", v, p, 0.02, bond_fs_length=PAPER_PARTICLE_SPACING)
    assert (tmp_path / "shear" / "soil-only_default_bond_fs_length0.00385908_speed0.25").is_dir()
    _band_runs(tmp_path, {("soil-only", 0.5): (188.0, 0.03), ("soil-only", 0.25): (190.0, 0.02),
                          ("II", 0.5): (476.0, 0.054), ("II", 0.25): (471.0, 0.031)})
    assert (tmp_path / "shear" / "II_default_bond_fs_length0.00385908_cut_band_size0.006_speed0.25").is_dir()
    rows = _rows_of(E3_quasi_static, tmp_path)
    by = {r.quantity: r for r in rows}
    peak_II = by["two-speed check, II: peak force 0.25 vs 0.5 m/s"]
    assert peak_II.measured == pytest.approx(68.0 / 468.0) and not peak_II.passed      # 14.5 % > 10 %
    assert by["two-speed check, II: mean force 0.25 vs 0.5 m/s"].measured == pytest.approx(68.0 / 468.0)
    assert by["max KE/IE, II at 0.25 m/s"].passed and not by["max KE/IE, II"].passed
    site_I = "two-speed check, I: peak force 0.125 vs 0.25 m/s, first 60 mm of cut"
    assert by[site_I].passed and by[site_I].measured == pytest.approx(30.0 / 1790.0)
    assert "two-speed check, I: peak force 0.25 vs 0.5 m/s" not in by
    assert by["max KE/IE, I"].passed and "v_sim 0.25 m/s" in by["max KE/IE, I"].note
    assert by["max KE/IE, I at 0.125 m/s, first 60 mm of cut"].passed
    above = by["max KE/IE above 0.05, I at 0.5 m/s (why the default is slower; informative)"]
    assert above.passed and above.measured == pytest.approx(0.06)   # 0.5 m/s still fails the criterion
    assert by["two-speed check, soil-only: peak force 0.25 vs 0.5 m/s"].measured == pytest.approx(0.05)
    scaled = by["two-speed check, soil-only: peak force 0.25 vs 0.5 m/s, length-scaled FS (informative)"]
    assert scaled.measured == pytest.approx(23.0 / 188.0) and not scaled.passed
    band = "length-scaled FS + cut band 6 mm (informative)"
    assert by[f"two-speed check, soil-only: peak force 0.25 vs 0.5 m/s, {band}"].measured == pytest.approx(2.0 / 188.0)
    assert by[f"two-speed check, II: peak force 0.25 vs 0.5 m/s, {band}"].passed
    assert not by[f"max KE/IE, II, {band}"].passed and by[f"max KE/IE, II at 0.25 m/s, {band}"].passed
    assert by[f"max KE/IE, II, {band}"].measured == pytest.approx(0.054)


def test_E3_reports_the_cut_band_rows_as_not_run_at_a_resolution_without_a_band(tmp_path, monkeypatch):
    """At a resolution that LENGTH_SCALED_CUT_BAND has no size for (coarse), E3's cut-band row is
    reported as not run, not dropped, and no band run is started."""
    from verification import E3_quasi_static

    monkeypatch.delenv("SPGFEM_VERIFY_COMPOSITE", raising=False)
    monkeypatch.setenv("SPGFEM_VERIFY_SHEAR_RESOLUTION", "coarse")
    monkeypatch.setattr("spgfem.shear.run", _no_new_run)
    assert "coarse" not in LENGTH_SCALED_CUT_BAND
    for v in (0.25, 0.125):   # the coarse mesh's default is 0.25 m/s
        _finished_run(tmp_path, "soil-only", v, 100.0, 0.01, res="coarse")
        _finished_run(tmp_path, "soil-only", v, 100.0, 0.01, res="coarse", bond_fs_length=PAPER_PARTICLE_SPACING)
    by = {r.quantity: r for r in _rows_of(E3_quasi_static, tmp_path)}
    row = by["two-speed check, length-scaled FS + cut band (informative)"]
    assert row.status == "not run" and "coarse resolution" in row.note
    assert by["two-speed check, soil-only: peak force 0.125 vs 0.25 m/s"].passed
    assert "v_sim 0.25 m/s" in by["max KE/IE, soil-only"].note


def _band_runs(root, runs):
    """Finished runs with the length-scaled FS and the default mesh's cut band: {(site, speed): (peak, KE/IE)}."""
    for (site, v), (peak, ke_ie) in runs.items():
        _finished_run(root, site, v, peak, ke_ie, bond_fs_length=PAPER_PARTICLE_SPACING,
                      cut_band_size=LENGTH_SCALED_CUT_BAND["default"])


def test_E3_with_the_fine_composite_checks_site_II_fine_at_two_speeds(tmp_path, monkeypatch):
    """With SPGFEM_VERIFY_COMPOSITE_FINE=1 as well, E3 adds site II's fine mesh: the energy rows of
    both speeds and the two-speed rows (the fine run at 0.5 m/s is E4's)."""
    from verification import E3_quasi_static

    monkeypatch.setenv("SPGFEM_VERIFY_COMPOSITE", "1")
    monkeypatch.setenv("SPGFEM_VERIFY_COMPOSITE_FINE", "1")
    monkeypatch.setattr("spgfem.shear.run", _no_new_run)
    monkeypatch.delenv("SPGFEM_VERIFY_SHEAR_RESOLUTION", raising=False)
    for site in ("soil-only", "II", "I"):
        for v in (0.5, 0.25):
            _finished_run(tmp_path, site, v, 100.0, 0.01)
    for v in (0.5, 0.25):
        _finished_run(tmp_path, "soil-only", v, 100.0, 0.01, bond_fs_length=PAPER_PARTICLE_SPACING)
    _band_runs(tmp_path, {(site, v): (100.0, 0.01) for site in ("soil-only", "II") for v in (0.5, 0.25)})
    _finished_run(tmp_path, "I", 0.125, 100.0, 0.01, stroke=0.06)
    _finished_run(tmp_path, "II", 0.5, 470.0, 0.055, res="fine")
    _finished_run(tmp_path, "II", 0.25, 460.0, 0.04, res="fine")
    assert (tmp_path / "shear" / "II_fine_speed0.25").is_dir() and (tmp_path / "shear" / "II_fine").is_dir()
    rows = _rows_of(E3_quasi_static, tmp_path)
    by = {r.quantity: r for r in rows}
    # the fine mesh's default is 0.25 m/s; 0.5 m/s is the informative run it is checked against
    assert by["max KE/IE, II fine"].passed and "resolution fine" in by["max KE/IE, II fine"].note
    fast = by["max KE/IE above 0.05, II fine at 0.5 m/s (why the default is slower; informative)"]
    assert fast.passed and fast.measured == pytest.approx(0.055)
    peak = by["two-speed check, II fine: peak force 0.25 vs 0.5 m/s"]
    assert peak.measured == pytest.approx(10.0 / 460.0) and peak.passed and "resolution fine" in peak.note
    assert by["two-speed check, II: peak force 0.25 vs 0.5 m/s"].measured == pytest.approx(0.0)


def _soil_only_run(root, res, peak, summary=None, speed=None, **kw):
    """A finished soil-only run of E4 whose force peaks at ``peak`` (:func:`_finished_run`; at the
    case's default speed unless ``speed`` is given)."""
    _finished_run(root, "soil-only", speed, peak, 0.01, res=res, summary=summary, **kw)


def test_E4_reports_whether_the_soil_only_force_is_a_limit_load(tmp_path, monkeypatch):
    """E4's informative rows: the fine and default maxima with K, G × 2 and with COH × 0.5 relative
    to the Table 3 card's (a plastic limit load gives 1 and 0.5), read from runs in directories
    named by the card override (``_soil-COH34250``)."""
    from verification import E4_resolution
    from verification._shear_runs import _tag

    monkeypatch.delenv("SPGFEM_VERIFY_COMPOSITE", raising=False)
    monkeypatch.delenv("SPGFEM_VERIFY_FINE", raising=False)
    monkeypatch.setattr(E4_resolution, "_length_scaled_rows", lambda ctx: [])
    card = ShearConfig().soil_card()
    cases = {None: {"coarse": 180.0, "default": 220.0, "fine": 300.0},
             "COH": {"default": 145.0, "fine": 140.0},
             "KG": {"default": 310.0, "fine": 297.0}}
    for which, peaks in cases.items():
        soil = ({} if which is None else {"COH": 0.5 * card["COH"]} if which == "COH"
                else {"K": 2.0 * card["K"], "G": 2.0 * card["G"]})
        for res, peak in peaks.items():
            _soil_only_run(tmp_path, res, peak, **({"soil": soil} if soil else {}))
    assert _tag("soil", {"COH": 34250.0}) == "_soil-COH34250"
    rows = _rows_of(E4_resolution, tmp_path)
    by = {r.quantity: r for r in rows}
    assert by["max force default → fine"].measured == pytest.approx(300.0) and not by["max force default → fine"].passed
    assert by["max force default → fine"].note == "default / fine at 0.5 / 0.5 m/s"
    assert by["max force coarse → default (informative)"].note.endswith("coarse / default at 0.25 / 0.5 m/s")
    fine_kg = by["fine: max force at K, G × 2 / at Table 3 (informative)"]
    assert fine_kg.measured == pytest.approx(297.0 / 300.0) and fine_kg.reference == 1.0 and fine_kg.passed
    default_kg = by["default: max force at K, G × 2 / at Table 3 (informative)"]
    assert default_kg.measured == pytest.approx(310.0 / 220.0) and not default_kg.passed
    fine_coh = by["fine: max force at COH × 0.5 / at Table 3 (informative)"]
    assert fine_coh.measured == pytest.approx(140.0 / 300.0) and fine_coh.reference == 0.5 and fine_coh.passed
    assert not by["default: max force at COH × 0.5 / at Table 3 (informative)"].passed      # 0.66 against 0.5


def _no_new_run(*a, **k):
    raise AssertionError("a verification case started a run instead of reusing the fixture's")


def test_E4_reports_the_length_scaled_bond_failure_default_to_fine(tmp_path, monkeypatch):
    """E4's informative rows for the length-scaled bond failure: the soil-only default and fine runs
    with bond_fs_length = the paper's spacing (their own directories), the change default → fine
    and the fine maximum against 200.1 N, without and with the cut band of
    LENGTH_SCALED_CUT_BAND (6 / 4 mm) and at both speeds; not run when the fine run is skipped."""
    from spgfem.shear import PAPER_PARTICLE_SPACING
    from verification import E4_resolution

    monkeypatch.delenv("SPGFEM_VERIFY_COMPOSITE", raising=False)
    monkeypatch.delenv("SPGFEM_VERIFY_FINE", raising=False)
    monkeypatch.delenv("SPGFEM_VERIFY_SOIL_FINER", raising=False)
    monkeypatch.setattr(E4_resolution, "_limit_load_rows", lambda ctx: [])
    monkeypatch.setattr("spgfem.shear.run", _no_new_run)
    for res, peak in (("coarse", 180.0), ("default", 220.0), ("fine", 300.0)):
        _soil_only_run(tmp_path, res, peak)
    for res, peak in (("default", 190.0), ("fine", 205.0)):
        _soil_only_run(tmp_path, res, peak, bond_fs_length=PAPER_PARTICLE_SPACING)
    for res, peak in (("default", 165.0), ("fine", 196.0)):
        _soil_only_run(tmp_path, res, peak, bond_fs_length=PAPER_PARTICLE_SPACING, speed=0.25)
    for speed, peaks in ((0.5, {"default": 188.0, "fine": 199.0}), (0.25, {"default": 191.0, "fine": 230.0})):
        for res, peak in peaks.items():
            _soil_only_run(tmp_path, res, peak, bond_fs_length=PAPER_PARTICLE_SPACING,
                           cut_band_size=LENGTH_SCALED_CUT_BAND[res], speed=speed)
    assert (tmp_path / "shear" / "soil-only_fine_bond_fs_length0.00385908_cut_band_size0.004").is_dir()
    by = {r.quantity: r for r in _rows_of(E4_resolution, tmp_path)}
    change = by["length-scaled FS: max force default → fine (informative)"]
    assert change.measured == pytest.approx(205.0) and change.reference == pytest.approx(190.0) and change.passed
    assert by["max force default → fine"].measured == pytest.approx(300.0)      # the plain runs, not these
    vs = by["length-scaled FS: fine max force vs measured 200.1 N (informative)"]
    assert vs.measured == pytest.approx(205.0) and vs.passed and "mean force default / fine" in vs.note
    slow = by["length-scaled FS at 0.25 m/s: max force default → fine (informative)"]
    assert slow.measured == pytest.approx(196.0) and slow.reference == pytest.approx(165.0) and not slow.passed
    band = by["length-scaled FS + cut band: max force default → fine (informative)"]
    assert band.measured == pytest.approx(199.0) and band.reference == pytest.approx(188.0) and band.passed
    assert band.note.startswith("cut band 6 / 4 mm; ")
    band_slow = by["length-scaled FS + cut band at 0.25 m/s: max force default → fine (informative)"]
    assert band_slow.reference == pytest.approx(191.0) and not band_slow.passed        # 230 / 191: +20 %
    band_vs = by["length-scaled FS + cut band: default max force vs measured 200.1 N (informative)"]
    assert band_vs.measured == pytest.approx(188.0) and band_vs.passed
    monkeypatch.setenv("SPGFEM_VERIFY_FINE", "0")
    by = {r.quantity: r for r in _rows_of(E4_resolution, tmp_path)}
    from verification.E4_resolution import LENGTH_SCALED_QUANTITIES
    assert [by[q].status for q in LENGTH_SCALED_QUANTITIES] == ["not run"] * 6


def test_E4_with_a_finer_soil_reports_the_change_from_fine(tmp_path, monkeypatch):
    """With SPGFEM_VERIFY_SOIL_FINER=1, E4 adds the soil-only run with 3.5 mm soil: its change from
    the fine preset and its maximum against the measured 200.1 N (both informative); without it
    they are reported as not run."""
    from verification import E4_resolution

    monkeypatch.delenv("SPGFEM_VERIFY_COMPOSITE", raising=False)
    monkeypatch.delenv("SPGFEM_VERIFY_FINE", raising=False)
    monkeypatch.setattr(E4_resolution, "_limit_load_rows", lambda ctx: [])
    monkeypatch.setattr(E4_resolution, "_length_scaled_rows", lambda ctx: [])
    monkeypatch.setattr("spgfem.shear.run", _no_new_run)
    for res, peak in (("coarse", 180.0), ("default", 220.0), ("fine", 300.0)):
        _soil_only_run(tmp_path, res, peak)
    _soil_only_run(tmp_path, "fine", 195.0, summary={"counts": {"particles": 103014}},
                   soil_size=E4_resolution.FINER_SOIL_SIZE)
    assert (tmp_path / "shear" / "soil-only_fine_soil_size0.0035").is_dir()
    monkeypatch.delenv("SPGFEM_VERIFY_SOIL_FINER", raising=False)
    by = {r.quantity: r for r in _rows_of(E4_resolution, tmp_path)}
    assert by["max force fine → soil 3.5 mm (informative)"].status == "not run"
    monkeypatch.setenv("SPGFEM_VERIFY_SOIL_FINER", "1")
    by = {r.quantity: r for r in _rows_of(E4_resolution, tmp_path)}
    change = by["max force fine → soil 3.5 mm (informative)"]
    assert change.measured == pytest.approx(195.0) and change.reference == pytest.approx(300.0) and not change.passed
    measured = by["soil 3.5 mm: max force vs measured 200.1 N (informative)"]
    assert measured.reference == pytest.approx(200.1) and measured.passed and "103014 particles" in measured.note
    monkeypatch.setenv("SPGFEM_VERIFY_FINE", "0")
    by = {r.quantity: r for r in _rows_of(E4_resolution, tmp_path)}
    assert by["max force fine → soil 3.5 mm (informative)"].status == "not run"   # reported, not dropped


def test_E3_says_when_a_reused_run_sampled_its_energies_every_5_mm(tmp_path):
    """A run from before ShearConfig.energy_every sampled KE/IE with the force, every 5 mm: reused,
    it is marked so, and its E3 energy row says that the maximum may lie between the samples; a run
    with 0.5 mm rows is not."""
    from verification import E3_quasi_static

    _finished_run(tmp_path, "soil-only", 0.5, 200.0, 0.02)
    _finished_run(tmp_path, "soil-only", 0.25, 195.0, 0.01, summary={"inputs": {"config": {
        "speed": 0.25, "resolution": "default", "energy_every": 0.0005}}})
    _MEMO.clear()
    try:
        ctx = types.SimpleNamespace(out_dir=tmp_path)
        old, new = shear_run(ctx, "soil-only", "default"), shear_run(ctx, "soil-only", "default", speed=0.25)
    finally:
        _MEMO.clear()
    assert old["energies_sampled_every_m"] == 0.005 and new["energies_sampled_every_m"] == 0.0005
    assert "energies sampled every 5 mm" in E3_quasi_static._energy_rows(old, "soil-only")[0].note
    assert "sampled every" not in E3_quasi_static._energy_rows(new, "soil-only at 0.25 m/s")[0].note


def test_E2_reads_each_site_at_its_default_speed(tmp_path, monkeypatch):
    """With SPGFEM_VERIFY_COMPOSITE=1, E2 compares site I's run at its default 0.25 m/s (quasi-static
    there, E3) with site II's and soil only's at 0.5 m/s, and says so in its notes."""
    from verification import E2_root_soil

    monkeypatch.setenv("SPGFEM_VERIFY_COMPOSITE", "1")
    monkeypatch.setattr("spgfem.shear.run", _no_new_run)
    monkeypatch.delenv("SPGFEM_VERIFY_SHEAR_RESOLUTION", raising=False)
    for site, peak in (("I", 300.0), ("II", 470.0), ("soil-only", 220.0)):
        _finished_run(tmp_path, site, None, peak, 0.03)
    _finished_run(tmp_path, "I", 0.5, 900.0, 0.09)   # not the default: not read
    by = {r.quantity: r for r in _rows_of(E2_root_soil, tmp_path)}
    row = by["peak shear stress site II − site I, stem cut included"]
    assert row.passed and row.measured == pytest.approx((470.0 - 300.0) / (0.1 * 0.05))
    assert "site I / II / soil only at 0.25 / 0.5 / 0.5 m/s" in row.note
    assert by["max force site II − soil only"].measured == pytest.approx(250.0)
