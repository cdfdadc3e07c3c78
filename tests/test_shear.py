"""The in-situ blade shear driver at a tiny resolution: outputs, restart, bad input."""
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from spgfem.errors import UserError
from spgfem.shear import ShearConfig, ShearRecord, analyse, build, run

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def mesh_cache(tmp_path_factory):
    return str(tmp_path_factory.mktemp("meshes"))


def tiny(mesh_cache, **kw):
    base = dict(site="soil-only", resolution="tiny", speed=2.0, stroke=0.03, output_every=0.005,
                checkpoint_every=0.01, mesh_cache=mesh_cache, vtu=True)
    base.update(kw)
    return ShearConfig(**base)


def test_soil_only_tiny_run_writes_every_output(tmp_path, mesh_cache):
    s = run(tiny(mesh_cache), tmp_path, progress=False)
    assert s["status"] == "completed"
    for name in ("force_displacement.csv", "force_displacement.png", "energies.csv", "summary.json",
                 "fields.pvd", "checkpoint.npz"):
        assert (tmp_path / name).is_file(), name
    rec = ShearRecord.read_csv(tmp_path / "force_displacement.csv")
    a = rec.arrays()
    assert a["depth"].max() == pytest.approx(0.03, abs=1e-9)
    assert np.all(np.diff(a["displacement"]) > 0)
    cut = a["depth"] > 0.01
    assert np.all(a["force"][cut] > 0), "the soil resists the blade once it cuts"
    assert np.allclose(a["shear_stress"][cut], a["force"][cut] / (0.1 * a["depth"][cut]))
    np.testing.assert_allclose(a["force_soil"] + a["force_stem"] + a["force_roots"], a["force"], rtol=1e-9, atol=1e-9)
    assert np.all(a["force_stem"] == 0) and np.all(a["force_roots"] == 0)
    r = s["results"]
    assert r["max_force_N"] == pytest.approx(a["force"].max())
    assert s["energies"]["balance_error"] < 0.05
    assert s["counts"]["particles"] > 500 and s["counts"]["elements"] == 0
    assert s["mass_scaling"]["target_dt"] > 0 and s["mass_scaling"]["dt"] > 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["inputs"]["config"]["site"] == "soil-only"
    # where KE/IE peaks, as a cut depth: the edge below the ground at that sample of energies.csv
    from spgfem.output import read_history
    qs, hist = s["quasi_static"]["energy_ratio"], read_history(tmp_path / "energies.csv")
    i = qs["index_of_max"]
    assert hist["kinetic_energy"][i] / abs(hist["internal_energy"][i]) == pytest.approx(qs["ke_ie_max"])
    assert qs["cut_depth_at_max_m"] == pytest.approx(max(0.0, 2.0 * hist["time"][i] - s["inputs"]["blade_start_edge_z"]))
    assert 0.0 <= qs["cut_depth_at_max_m"] <= 0.03 + 1e-9
    assert qs["travel_at_max_m"] == pytest.approx(2.0 * hist["time"][i])


def test_resume_continues_to_identical_results(tmp_path, mesh_cache):
    full = run(tiny(mesh_cache, vtu=False), tmp_path / "full", progress=False)
    part = tiny(mesh_cache, vtu=False, max_steps=full["steps"] // 2)
    s1 = run(part, tmp_path / "split", progress=False)
    assert s1["status"].startswith("stopped")
    s2 = run(tiny(mesh_cache, vtu=False), tmp_path / "ignored", resume=tmp_path / "split", progress=False)
    assert s2["steps"] == full["steps"]
    a = ShearRecord.read_csv(tmp_path / "full" / "force_displacement.csv").arrays()
    b = ShearRecord.read_csv(tmp_path / "split" / "force_displacement.csv").arrays()
    assert np.allclose(a["time"], b["time"], rtol=0, atol=1e-12)
    assert np.allclose(a["force"], b["force"], rtol=1e-9, atol=1e-9)
    from spgfem.output import read_history
    ha, hb = read_history(tmp_path / "full" / "energies.csv"), read_history(tmp_path / "split" / "energies.csv")
    assert ha["time"].size == hb["time"].size > 5 * a["time"].size   # the energies' own, finer schedule
    assert np.array_equal(ha["time"], hb["time"])
    for k in ("kinetic_energy", "internal_energy", "kinetic_energy_physical"):
        assert np.allclose(ha[k], hb[k], rtol=1e-9, atol=1e-15), k


def test_energies_on_their_own_schedule_leave_the_force_record_unchanged(tmp_path, mesh_cache):
    """energy_every = 0.5 mm writes ten rows of energies.csv per force sample; the force record is
    the one of energies sampled with it (the same steps, the same bits), and the rows on the force
    schedule are its rows."""
    from spgfem.output import read_history

    run(tiny(mesh_cache, vtu=False), tmp_path / "dense", progress=False)
    run(tiny(mesh_cache, vtu=False, energy_every=0.005), tmp_path / "sparse", progress=False)
    assert (tmp_path / "dense" / "force_displacement.csv").read_bytes() == \
        (tmp_path / "sparse" / "force_displacement.csv").read_bytes()
    hd, hs = read_history(tmp_path / "dense" / "energies.csv"), read_history(tmp_path / "sparse" / "energies.csv")
    assert hd["time"].size > 5 * hs["time"].size     # 76 against 9 rows (a step is about 0.5 mm here)
    rows = np.searchsorted(hd["time"], hs["time"])
    assert np.array_equal(hd["time"][rows], hs["time"])
    for k in hs:
        assert np.array_equal(hd[k][rows], hs[k], equal_nan=True), k


def test_ctrl_c_writes_the_last_sample_and_a_resume_continues_identically(tmp_path, mesh_cache, monkeypatch):
    """Ctrl-C mid-interval: the partial outputs end on the interrupted step (a force sample, an
    energies row, a checkpoint, summary status 'interrupted'); resumed, the run writes the rows of
    an uninterrupted one."""
    from spgfem import integrator
    from spgfem.output import read_history

    slow = dict(speed=0.5, stroke=0.02)   # steps of about 0.13 mm: several per energy row
    full = run(tiny(mesh_cache, vtu=False, **slow), tmp_path / "full", progress=False)
    energy_steps = set(read_history(tmp_path / "full" / "energies.csv")["step"].astype(int))
    step = integrator.Simulation.step
    stop_at = next(k for k in range(full["steps"] // 2, full["steps"]) if k not in energy_steps)   # off schedule

    def step_then_interrupt(sim):
        step(sim)
        if sim.state.step == stop_at:
            raise KeyboardInterrupt

    monkeypatch.setattr(integrator.Simulation, "step", step_then_interrupt)
    with pytest.raises(KeyboardInterrupt):
        run(tiny(mesh_cache, vtu=False, **slow), tmp_path / "split", progress=False)
    monkeypatch.setattr(integrator.Simulation, "step", step)
    s = json.loads((tmp_path / "split" / "summary.json").read_text())
    assert s["status"] == "interrupted" and s["steps"] == stop_at
    t_stop = s["time"]
    rec = ShearRecord.read_csv(tmp_path / "split" / "force_displacement.csv")
    assert rec.time[-1] == t_stop and read_history(tmp_path / "split" / "energies.csv")["time"][-1] == t_stop
    run(tiny(mesh_cache, vtu=False, **slow), None, resume=tmp_path / "split", progress=False)
    for name, t in (("force_displacement.csv", "time_s"), ("energies.csv", "time")):
        a, b = (read_history(tmp_path / d / name) for d in ("full", "split"))
        assert a[t].size > 4 and np.array_equal(a[t], b[t]), name
        for k in a:
            assert np.allclose(a[k], b[k], rtol=1e-9, atol=1e-12, equal_nan=True), (name, k)


def test_a_run_resumed_from_5_mm_energy_rows_says_so(tmp_path, mesh_cache):
    """A directory written with energies every 5 mm (as before energy_every) and resumed with
    0.5 mm rows: the summary notes that part of energies.csv is sampled coarsely."""
    slow = dict(speed=0.5, stroke=0.02, vtu=False)
    first = run(tiny(mesh_cache, energy_every=0.005, max_steps=80, **slow), tmp_path, progress=False)
    assert "sampling_note" not in first["quasi_static"]      # its rows are as dense as it asked for
    s = run(tiny(mesh_cache, **slow), None, resume=tmp_path, progress=False)
    assert s["status"] == "completed"
    assert "rows up to 5" in s["quasi_static"]["sampling_note"] and "energy_every = 0.5 mm" in s["quasi_static"]["sampling_note"]


def test_resume_with_a_longer_stroke_extends_a_finished_run(tmp_path, mesh_cache):
    full = run(tiny(mesh_cache, vtu=False), tmp_path / "full", progress=False)
    short = run(tiny(mesh_cache, vtu=False, stroke=0.015), tmp_path / "ext", progress=False)
    assert short["status"] == "completed" and short["steps"] < full["steps"]
    with pytest.raises(UserError, match=r"stroke = 10 mm is outside the allowed range \[15, 200\] mm for --resume"):
        run(tiny(mesh_cache, vtu=False, stroke=0.01), None, resume=tmp_path / "ext", progress=False)
    ext = run(tiny(mesh_cache, vtu=False), None, resume=tmp_path / "ext", progress=False)
    assert ext["status"] == "completed" and ext["steps_this_run"] == ext["steps"] - short["steps"]
    assert ext["inputs"]["stroke_extended_from"] == [pytest.approx(0.015)]
    assert json.loads((tmp_path / "ext" / "config.json").read_text())["stroke"] == pytest.approx(0.03)
    a = ShearRecord.read_csv(tmp_path / "full" / "force_displacement.csv").arrays()
    b = ShearRecord.read_csv(tmp_path / "ext" / "force_displacement.csv").arrays()
    assert b["depth"].max() == pytest.approx(0.03, abs=1e-9)
    # up to the short stroke's end the same steps, so the same samples and forces
    assert b["time"].size == a["time"].size
    before = a["depth"] < 0.015 - 1e-9
    np.testing.assert_allclose(b["time"][before], a["time"][before], rtol=0, atol=1e-12)
    np.testing.assert_allclose(b["force"][before], a["force"][before], rtol=1e-9, atol=1e-9)
    # after it, the short run's last step (shortened to land on its end) shifts the steps: the
    # samples fall within one step of the full run's, and the extended run is the same solution,
    # not the same bytes
    assert np.all(np.abs(b["time"] - a["time"]) < 1.01 * full["mass_scaling"]["dt"])
    assert abs(ext["steps"] - full["steps"]) <= 1
    after = ~before
    after[-1] = False   # the row at the stroke's end is the mean over a part of an interval: a few steps
    np.testing.assert_allclose(b["force"][after], a["force"][after], rtol=0.05, atol=1.0)
    # the directory is the extended case's now: resuming it again with the long stroke is a no-op that
    # keeps every row, the last one (off the sample schedule, at the stroke's end) included
    again = run(tiny(mesh_cache, vtu=False), None, resume=tmp_path / "ext", progress=False)
    assert again["steps"] == ext["steps"] and again["steps_this_run"] == 0
    assert again["inputs"]["stroke_extended_from"] == [pytest.approx(0.015)]
    c = ShearRecord.read_csv(tmp_path / "ext" / "force_displacement.csv").arrays()
    for k in ("time", "force", "depth"):
        np.testing.assert_array_equal(c[k], b[k])
    assert again["results"] == ext["results"]
    # the energies: the same rows up to the short stroke's end, minus its off-schedule last row,
    # then rows every energy_every on; the no-op resume keeps them all
    from spgfem.output import read_history
    ha, hb = read_history(tmp_path / "full" / "energies.csv"), read_history(tmp_path / "ext" / "energies.csv")
    t_short = short["time"]
    assert t_short not in set(hb["time"]) or t_short in set(ha["time"])
    early = ha["time"] < t_short * (1 - 1e-12)
    np.testing.assert_array_equal(hb["time"][: early.sum()], ha["time"][early])
    np.testing.assert_allclose(hb["kinetic_energy"][: early.sum()], ha["kinetic_energy"][early], rtol=1e-9, atol=1e-15)
    assert abs(hb["time"].size - ha["time"].size) <= 1
    assert "sampling_note" not in again["quasi_static"] and "sampling_note" not in ext["quasi_static"]


def test_an_extension_that_dies_before_its_config_is_written_resumes(tmp_path, mesh_cache, monkeypatch):
    """The extension re-saves the checkpoint for the longer case, then rewrites config.json; a crash
    between the two leaves a directory that still resumes (either fingerprint is accepted)."""
    import spgfem.shear as shear

    run(tiny(mesh_cache, vtu=False, stroke=0.015), tmp_path, progress=False)

    def die(out_dir, cfg):
        raise OSError("disk full")

    with monkeypatch.context() as m:
        m.setattr(shear, "_write_config", die)
        with pytest.raises(OSError, match="disk full"):
            run(tiny(mesh_cache, vtu=False), None, resume=tmp_path, progress=False)
    assert json.loads((tmp_path / "config.json").read_text())["stroke"] == pytest.approx(0.015)
    ext = run(tiny(mesh_cache, vtu=False), None, resume=tmp_path, progress=False)
    assert ext["status"] == "completed" and ext["inputs"]["stroke_extended_from"] == [pytest.approx(0.015)]
    assert ShearRecord.read_csv(tmp_path / "force_displacement.csv").arrays()["depth"].max() == pytest.approx(0.03)


def test_resume_from_another_case_is_refused(tmp_path, mesh_cache):
    run(tiny(mesh_cache, vtu=False, max_steps=5), tmp_path, progress=False)
    with pytest.raises(UserError, match="from another case"):
        run(tiny(mesh_cache, vtu=False, speed=1.0), tmp_path / "x", resume=tmp_path, progress=False)


def test_resume_of_a_run_at_the_old_default_speed_names_the_option(tmp_path, mesh_cache, monkeypatch):
    """A run made at a former default speed (0.5 m/s for every case before 2026-12-25, 0.25 m/s for
    site I's coarse mesh until late that day), resumed without a speed where the case's default is
    now another: the refusal names the run's speed, the new default and how to continue the run; a
    speed given by the user gets no such hint."""
    run(tiny(mesh_cache, vtu=False, speed=0.5, max_steps=2), tmp_path, progress=False)
    monkeypatch.setattr("spgfem.shear.default_speed", lambda *a: 0.25)   # the tiny preset's is 0.5 m/s
    with pytest.raises(UserError, match=r"speed: 0.5 there, 0.25 here\); this run used 0.5 m/s and the case's "
                                        r"default speed is now 0.25 m/s: give --speed 0.5 to continue this run$"):
        run(tiny(mesh_cache, vtu=False, speed=None), None, resume=tmp_path, progress=False)
    monkeypatch.setattr("spgfem.shear.default_speed", lambda *a: 0.125)   # a default changed again (site I coarse)
    with pytest.raises(UserError, match=r"this run used 0.5 m/s and the case's default speed is now 0.125 m/s: "
                                        r"give --speed 0.5"):
        run(tiny(mesh_cache, vtu=False, speed=None), None, resume=tmp_path, progress=False)
    with pytest.raises(UserError, match=r"speed: 0.5 there, 1.0 here\)$"):
        run(tiny(mesh_cache, vtu=False, speed=1.0), None, resume=tmp_path, progress=False)


@pytest.mark.parametrize("kw,match", [
    (dict(speed=0.0), r"speed = 0.0 is outside the allowed range \(0, inf\) m/s"),
    (dict(speed=-1.0), "speed"),
    (dict(offset=0.099), "outside the composite"),
    (dict(site="III"), "site = 'III' is not one of"),
    (dict(tool_visibility=True, kernel_update="lagrangian"), "tool_visibility = true needs kernel_update = 'updated'"),
    (dict(clearance=-0.01), "blade must start outside the soil"),
    (dict(resolution="ultra"), "resolution"),
    (dict(soil={"COHX": 1e5}), r"soil.COHX is not a field of the inner-soil card .*did you mean 'COH'"),
    (dict(soil={"COH": -5.0}), r"COH = -5 is outside the allowed range"),
    (dict(soil={"model": "elastic"}), "cannot be overridden"),
    (dict(contact_sst_factor=3.0), r"contact_sst_factor = 3.0 is outside the allowed range \[0, 2\]"),
    (dict(contact_vdc=150.0), r"contact_vdc = 150.0 is outside the allowed range \[0, 100\]"),
    (dict(contact_sst=-1e-3), r"contact_sst = -0.001 is outside the allowed range \[0, 0.02\] m"),
    (dict(soil_size=1e-3), r"soil_size = 0.001 is outside the allowed range \[0.002, 0.02\] m"),
    (dict(soil_size=0.05), r"soil_size = 0.05 is outside the allowed range"),
    (dict(bond_fs_length=0.0), r"bond_fs_length = 0.0 is outside the allowed range \[0.0005, 0.05\] m"),
    (dict(cut_band_size=9e-3), r"default mesh: CompositeParams.cut_band_size = 0.009 must lie in \[min_size, soil_size\] = \[0.0002, 0.008\] m"),
    (dict(cut_band_size=1e-4, resolution="fine"), r"fine mesh: CompositeParams.cut_band_size = 0.0001 must lie in \[min_size, soil_size\] = \[0.00015, 0.005\] m"),
    (dict(cut_band_size=7e-3, soil_size=6e-3), r"default, soil 6 mm mesh: CompositeParams.cut_band_size = 0.007 .* = \[0.0002, 0.006\] m"),
    (dict(energy_every=0.0), r"energy_every = 0.0 is outside the allowed range \(0, output_every = 0.005\] m with output_every a whole multiple"),
    (dict(energy_every=0.0015), r"energy_every = 0.0015 is outside the allowed range \(0, output_every = 0.005\] m"),
    (dict(energy_every=0.01), r"energy_every = 0.01 is outside the allowed range"),
    (dict(imscl=2), r"imscl = 2 is outside the allowed range 0 \(conventional"),
    (dict(volume_fail=1.0), r"volume_fail = 1.0 is outside the allowed range \[0, 1\) \(0 = off\)"),
    (dict(stem_erosion_strain=-0.1), r"stem_erosion_strain = -0.1 is outside the allowed range \[0, inf\)"),
    (dict(stiffness_damping=-0.01), r"stiffness_damping = -0.01 is outside the allowed range \[0, 0.25\]"),
    (dict(stiffness_damping=0.3), r"stiffness_damping = 0.3 is outside the allowed range \[0, 0.25\] \(COEF"),
    (dict(stiffness_damping=0.05, site="soil-only"), "soil only has none"),
])
def test_bad_input_is_refused_before_any_work(kw, match):
    with pytest.raises(UserError, match=match):
        ShearConfig(**kw).validate()


@pytest.mark.parametrize("kw,speed", [
    (dict(site="soil-only"), 0.5), (dict(site="soil-only", resolution="fine"), 0.5),
    (dict(site="soil-only", resolution="coarse"), 0.25), (dict(site="II"), 0.5),
    (dict(site="II", resolution="coarse"), 0.25), (dict(site="II", resolution="fine"), 0.25),
    (dict(site="I"), 0.25), (dict(site="I", resolution="coarse"), 0.125), (dict(site="I", resolution="fine"), 0.25),
    (dict(site="II", offset=0.02), 0.25),      # a plane of neither site: not measured
    (dict(site="II", offset=-0.04), 0.25),     # the mirror of site II's plane cuts other roots
    (dict(site="I", offset=0.04), 0.5),        # site II's plane, whatever the label
    (dict(site="II", offset=0.0), 0.25),       # site I's plane, through the stem
    (dict(site="II", offset=0.0, resolution="coarse"), 0.125),   # ... on the coarse mesh
    (dict(site="I", resolution="tiny"), 0.5),  # the test preset
    (dict(site="I", speed=0.5), 0.5), (dict(site="soil-only", speed=1.5), 1.5)])
def test_default_speed_is_the_speed_measured_quasi_static_for_the_case(kw, speed):
    """ShearConfig.speed None resolves to spgfem.shear.default_speed: 0.5 m/s where the case passed
    E3 at it (soil only default and fine, site II's plane on the default mesh), 0.125 m/s for site
    I's plane on the coarse mesh (0.25 m/s failed there), 0.25 m/s for site I's plane (through the
    stem) on the other meshes, the other meshes and unmeasured planes; a given speed is kept."""
    from spgfem.shear import default_speed

    cfg = ShearConfig(**kw).validate()
    assert cfg.speed == speed
    assert cfg.fingerprint_inputs()["speed"] == speed   # the resolved speed is what a resume compares
    if "speed" not in kw:
        assert default_speed(cfg.site, cfg.resolution, cfg.offset) == speed


def test_a_speed_that_is_not_a_number_is_refused():
    import numpy as np

    assert ShearConfig(speed=np.float32(0.5)).validate().speed == 0.5
    for bad in (True, "0.5"):
        with pytest.raises(UserError, match="speed"):
            ShearConfig(speed=bad).validate()


def test_a_replaced_site_keeps_the_speed_unless_it_is_reset():
    import dataclasses

    cfg = ShearConfig(site="II")
    assert dataclasses.replace(cfg, site="I").speed == 0.5
    assert dataclasses.replace(cfg, site="I", speed=None).speed == 0.25


def test_cli_takes_the_case_default_speed_unless_given():
    from spgfem.cli import build_parser
    from spgfem.commands.shear import config_from_args

    def cfg(*argv):
        return config_from_args(build_parser().parse_args(["shear", *argv]))

    assert cfg().speed == 0.5 and cfg("--site", "I").speed == 0.25
    assert cfg("--site", "I", "--resolution", "coarse").speed == 0.125
    assert cfg("--resolution", "fine").speed == 0.25 and cfg("--site", "I", "--speed", "0.5").speed == 0.5
    assert cfg("--offset-mm", "10").speed == 0.25   # a plane through the stem
    assert cfg("--site", "I", "--offset-mm", "40").speed == 0.5   # site II's plane


def test_cli_refuses_bad_speed_with_one_line():
    exe = Path(sys.executable).with_name("spgfem")
    r = subprocess.run([str(exe), "shear", "--speed", "-2", "--resolution", "tiny"], capture_output=True,
                       text=True, cwd=ROOT, timeout=300)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == ["spgfem shear: error: shear: speed = -2.0 is outside the allowed range (0, inf) m/s"]


def test_cli_report_says_where_KE_IE_peaks_and_advises_a_slower_run():
    from spgfem.commands.shear import report_lines

    s = {"status": "completed", "counts": {"particles": 10, "elements": 0}, "steps": 5, "run_wall_time_s": 1.0,
         "results": {"max_force_N": 400.0, "mean_force_N": 200.0, "peak_shear_stress_Pa": 2e5,
                     "peak_shear_stress_depth_m": 0.02},
         "quasi_static": {"verdict": False, "energy_ratio": {"ke_ie_max": 0.055, "cut_depth_at_max_m": 0.030}},
         "energies": {"balance_error": 1e-14}}
    cfg = ShearConfig(site="II", resolution="fine", speed=0.5)
    lines = report_lines(s, cfg, "out")
    assert "KE/IE max 0.055 at 30 mm of cut -> NOT passed" in lines[2]
    assert "rerun at --speed 0.25" in lines[3]
    s["quasi_static"] = {"verdict": True, "energy_ratio": {"ke_ie_max": 0.04, "cut_depth_at_max_m": 0.030}}
    assert len(report_lines(s, cfg, "out")) == 3
    s["quasi_static"]["kinetic_energy_split_at_max"] = {"total_J": 0.2676, "physical_fraction": 0.253,
                                                        "added_lumped_fraction": 0.527, "selective_fraction": 0.22}
    assert report_lines(s, cfg, "out")[3] == ("  its kinetic energy 0.268 J: 25 % in the physical mass, 53 % in the "
                                              "lumped added mass, 22 % in the selective mass (mass scaling)")
    assert len(report_lines(s, cfg, "out")) == 4
    s["quasi_static"]["kinetic_energy_split_at_max"]["by_part_fraction"] = {
        "inner_soil": 0.41, "shared_nodes": 0.30, "selective": 0.2, "root_level_2": 0.086, "stem": 0.004}
    assert report_lines(s, cfg, "out")[4] == ("  where it moves: inner soil 41 %, shared nodes 30 %, element deformation modes "
                                              "(selective mass) 20 %, "
                                              "root level 2 9 % (shared nodes: those of two or more parts, e.g. soil and roots)")
    s["quasi_static"]["kinetic_energy_split_at_max"]["by_part_fraction"] = {"inner_soil": 0.004}
    assert len(report_lines(s, cfg, "out")) == 4      # nothing of 0.5 % or more: no line
    del s["quasi_static"]["kinetic_energy_split_at_max"]
    s["quasi_static"]["energy_ratio"].update(cut_depth_at_max_m=0.0, travel_at_max_m=0.040)   # site I: the stem
    assert "KE/IE max 0.040 at 40 mm of blade travel, the edge above the ground" in report_lines(s, cfg, "out")[2]


def test_analyse_peak_shear_depth_ignores_the_first_millimetres():
    rec = ShearRecord()
    for d, f in ((0.001, 10.0), (0.02, 100.0), (0.05, 300.0), (0.1, 400.0)):
        rec.add(d, d, f, d, 0.1)
    r = analyse(rec, tau_min_depth=0.01)
    assert r["max_force_N"] == 400.0
    assert r["peak_shear_stress_depth_m"] == pytest.approx(0.05)
    assert r["peak_shear_stress_Pa"] == pytest.approx(300.0 / (0.1 * 0.05))
    assert r["max_force_depth_m"] == pytest.approx(0.1)    # the peak of F at a constant area


def test_analyse_max_force_below_ground_leaves_out_the_stem_above_it():
    rec = ShearRecord()
    for s, f, d in ((0.01, 1800.0, 0.0), (0.05, 900.0, 0.0), (0.08, 700.0, 0.01), (0.1, 500.0, 0.03)):
        rec.add(s, s, f, d, 0.1)
    r = analyse(rec, tau_min_depth=0.01)
    assert r["max_force_N"] == 1800.0 and r["max_force_below_ground_N"] == 700.0
    assert r["max_force_depth_m"] == pytest.approx(0.01)
    assert r["mean_force_N"] == pytest.approx(600.0)


def test_analyse_leaves_out_the_stem_cut_for_the_peak_after_the_stem():
    """The paper omitted site I's stem-cutting data (§3.2): the peak after the stem skips every
    sample up to the last one in which the stem carries ≥ 5 % of the force, below the ground too;
    the other reading subtracts the stem's force from every sample."""
    rec = ShearRecord()
    rows = ((0.01, 0.0, 1800.0, 1800.0), (0.03, 0.011, 1100.0, 900.0), (0.05, 0.03, 600.0, 200.0),
            (0.07, 0.05, 500.0, 10.0), (0.09, 0.07, 700.0, 0.0), (0.11, 0.09, 650.0, 0.0))
    for s, d, f, f_stem in rows:
        rec.add(s, s, f, d, 0.1, {"stem": f_stem, "roots": 0.5 * (f - f_stem), "soil": 0.5 * (f - f_stem)})
    r = analyse(rec, tau_min_depth=0.01)
    assert r["peak_shear_stress_depth_m"] == pytest.approx(0.011)          # the stem below the ground
    assert r["stem_cut_until_depth_m"] == pytest.approx(0.03)              # 10 N of 500 N is 2 %: not stem
    assert r["peak_shear_stress_after_stem_depth_m"] == pytest.approx(0.05)
    assert r["peak_shear_stress_after_stem_Pa"] == pytest.approx(500.0 / (0.1 * 0.05))
    assert r["max_force_on_stem_N"] == 1800.0 and r["max_force_on_roots_N"] == pytest.approx(350.0)
    # the other reading subtracts the stem's share from every sample: τ′ = (F − F_stem)/(w·d)
    tau_no_stem = [(f - f_stem) / (0.1 * d) for _, d, f, f_stem in rows if d >= 0.01]
    assert r["peak_shear_stress_without_stem_Pa"] == pytest.approx(max(tau_no_stem))
    assert r["peak_shear_stress_without_stem_Pa"] == pytest.approx(200.0 / (0.1 * 0.011))
    assert r["peak_shear_stress_without_stem_depth_m"] == pytest.approx(0.011)
    # without stem contact the two peaks agree
    rec2 = ShearRecord()
    for s, d, f, _ in rows:
        rec2.add(s, s, f, d, 0.1, {"soil": f})
    r2 = analyse(rec2, tau_min_depth=0.01)
    assert r2["stem_cut_until_depth_m"] is None
    assert r2["peak_shear_stress_after_stem_Pa"] == r2["peak_shear_stress_Pa"]
    assert r2["peak_shear_stress_without_stem_Pa"] == pytest.approx(r2["peak_shear_stress_Pa"], rel=1e-14)
    # a stem that carries ≥ 5 % to the end leaves no sample after its cut
    rec3 = ShearRecord()
    for s, d, f, _ in rows:
        rec3.add(s, s, f, d, 0.1, {"stem": 0.5 * f, "soil": 0.5 * f})
    r3 = analyse(rec3, tau_min_depth=0.01)
    assert np.isnan(r3["peak_shear_stress_after_stem_Pa"]) and r3["stem_cut_until_depth_m"] == pytest.approx(0.09)
    assert r3["peak_shear_stress_without_stem_Pa"] == pytest.approx(0.5 * r3["peak_shear_stress_Pa"])


def test_record_csv_keeps_the_part_split_and_reads_older_files(tmp_path):
    rec = ShearRecord()
    rec.add(0.1, 0.01, 5.0, 0.002, 0.1, {"soil": 2.0, "stem": 1.0, "roots": 2.0})
    rec.add(0.2, 0.02, 7.0, 0.012, 0.1, {"soil": 7.0})
    back = ShearRecord.read_csv(rec.write_csv(tmp_path / "f.csv")).arrays()
    for k, v in rec.arrays().items():
        np.testing.assert_array_equal(back[k], v)
    old = tmp_path / "old.csv"
    old.write_text("time_s,blade_displacement_m,vertical_force_N,cut_depth_m,shear_stress_Pa\n0.1,0.01,5.0,0.02,2500.0\n")
    a = ShearRecord.read_csv(old).arrays()
    assert a["force"][0] == 5.0 and np.isnan(a["force_stem"][0])
    r = analyse(ShearRecord.read_csv(old), tau_min_depth=0.01)
    assert r["peak_shear_stress_Pa"] == 2500.0 and np.isnan(r["peak_shear_stress_after_stem_Pa"])
    assert np.isnan(r["peak_shear_stress_without_stem_Pa"])


def test_outer_soil_as_particles_with_gap_contact(tmp_path, mesh_cache):
    s = run(tiny(mesh_cache, outer_soil="particles", vtu=False, max_steps=30), tmp_path, progress=False)
    assert s["status"].startswith("stopped")
    assert s["build"]["outer_soil"] == "particles" and s["build"]["gap_contact_radius"] == pytest.approx(1e-3)
    assert s["counts"]["particles"] > 2000  # inner + outer soil


def test_soil_card_overrides_reach_the_particles(mesh_cache):
    sm = build(tiny(mesh_cache, vtu=False, soil={"COH": 1.5e5, "PHIMAX": 0.5}))
    card = sm.model.parts["inner_soil"].material
    assert card["COH"] == 1.5e5 and card["PHIMAX"] == 0.5 and card["model"] == "fhwa_soil"


def test_soil_particles_with_contact_thickness_meet_the_blade_earlier(mesh_cache):
    """SST = V^{1/3}: the blade starts SST/2 higher and touches the particles at distance SST/2."""
    a = build(tiny(mesh_cache, vtu=False, contact_sst_factor=0.0))
    b = build(tiny(mesh_cache, vtu=False, contact_sst_factor=1.0))
    vol = b.model.nodal_volume("inner_soil")[b.model.parts["inner_soil"].node_ids]
    assert b.edge_z0 - a.edge_z0 == pytest.approx(0.5 * np.cbrt(vol).max(), rel=1e-12)
    ids = b.blade.ids
    assert np.allclose(b.blade.half_sst, 0.5 * np.cbrt(b.model.nodal_volume("inner_soil")[ids]), rtol=1e-12)
    assert np.all(a.blade.half_sst == 0.0)


def test_absolute_contact_thickness_is_the_same_for_every_particle(mesh_cache):
    """contact_sst (LS-DYNA SST, m) replaces the size-scaled thickness: SST/2 on every soil particle."""
    a = build(tiny(mesh_cache, vtu=False, contact_sst_factor=0.0))
    b = build(tiny(mesh_cache, vtu=False, contact_sst=3e-3, contact_sst_factor=1.0))
    assert np.all(b.blade.half_sst == pytest.approx(1.5e-3, rel=1e-12))
    assert b.edge_z0 - a.edge_z0 == pytest.approx(1.5e-3, rel=1e-12)
    c = build(tiny(mesh_cache, vtu=False, contact_sst=0.0, contact_sst_factor=1.0))   # 0: point contact
    assert np.all(c.blade.half_sst == 0.0)


def test_soil_work_stays_positive_while_the_blade_cuts(tmp_path, mesh_cache):
    """The soil's internal energy (stored + dissipated, the work of the internal forces) cannot be
    negative: with the stabilisation force carried over reference resets as constant nodal forces
    it went to −27.8 J at the coarse resolution (spgfem.spg.part.SPGPart.update_reference)."""
    from spgfem.output import read_history

    s = run(tiny(mesh_cache, vtu=False, contact_sst_factor=1.0, stroke=0.06), tmp_path, progress=False)
    assert s["status"] == "completed"
    h = read_history(tmp_path / "energies.csv")
    ie = h["internal_energy"]
    assert ie[-1] > 0 and ie.min() >= -1e-6 * ie.max()
    assert s["energies"]["balance_error"] < 1e-6
    assert s["results"]["max_force_N"] > 0


def test_site_with_selective_mass_scaling_of_the_stubble(tmp_path, mesh_cache):
    """IMSCL = 1 on the stem and roots: same step, added mass out of translation, the run completes."""
    s = run(tiny(mesh_cache, site="II", imscl=1, vtu=False, max_steps=40), tmp_path, progress=False)
    ms = s["mass_scaling"]
    assert ms["imscl"] == 1 and ms["selective_added"] > 0 and len(ms["parts"]) >= 1
    assert ms["translational_added"] < ms["total_added"]
    assert np.isfinite(s["results"]["max_force_N"])
    # the kinetic energy of the KE/IE maximum, split by mass, adds up to the verdict's sample
    from spgfem.output import read_history
    qs = s["quasi_static"]
    split, hist = qs["kinetic_energy_split_at_max"], read_history(tmp_path / "energies.csv")
    i = qs["energy_ratio"]["index_of_max"]
    assert split["index"] == i and split["total_J"] == pytest.approx(hist["kinetic_energy"][i], rel=1e-12)
    assert split["physical_J"] + split["added_lumped_J"] + split["selective_J"] == pytest.approx(split["total_J"], rel=1e-12)
    assert split["physical_J"] > 0 and split["selective_J"] > 0 and split["added_lumped_J"] > -1e-12 * split["total_J"]
    assert qs["energy_ratio_physical_mass"]["ke_ie_max"] < qs["energy_ratio"]["ke_ie_max"]
    assert ShearConfig(imscl=0).fingerprint_inputs() == {k: v for k, v in ShearConfig(imscl=1).fingerprint_inputs().items()
                                                         if k != "imscl"}


def test_composite_step_is_the_far_field_soil_step(mesh_cache):
    """Default Δt* of a site run: the median critical step of the soil beyond soil_size/growth of
    the stubble — larger than the median over the graded soil, and the soil-only rule unchanged."""
    from spgfem.quasistatic import provider_node_dt
    from spgfem.integrator import new_state
    from spgfem.shear import FAR_FIELD_MIN_PARTICLES, _far_field, composite_params

    b = build(tiny(mesh_cache, site="II", imscl=1))
    soil = next(p for p in b.providers if getattr(p, "name", "") == "inner_soil")
    d = provider_node_dt(soil, new_state(b.model.X), np.empty(b.model.n_nodes))[soil.node_ids]
    params = composite_params(b.cfg)
    reach = params.size("soil_size") / params.size("growth")
    far = _far_field(d, b.model, {"inner_soil": soil}, b.model.node_sets["interface"], reach)
    assert FAR_FIELD_MIN_PARTICLES <= far.size < d.size
    assert b.mass_scaling.dt_target == pytest.approx(np.median(far))
    assert np.median(far) > np.median(d)
    assert _far_field(d, b.model, {"inner_soil": soil}, None, reach) is d
    # the rule is an absolute count, not a share: the coarse preset's far field is 0.69 % of its soil
    ids = soil.node_ids
    from scipy.spatial import cKDTree
    dist, _ = cKDTree(b.model.X[b.model.node_sets["interface"]]).query(b.model.X[ids], k=1)
    r_few = np.sort(dist)[-FAR_FIELD_MIN_PARTICLES]           # exactly FAR_FIELD_MIN_PARTICLES that far
    assert _far_field(d, b.model, {"inner_soil": soil}, b.model.node_sets["interface"], r_few).size == FAR_FIELD_MIN_PARTICLES
    r_fewer = np.sort(dist)[-(FAR_FIELD_MIN_PARTICLES - 1)] + 1e-12
    assert _far_field(d, b.model, {"inner_soil": soil}, b.model.node_sets["interface"], r_fewer) is d


def test_stem_erosion_strain_is_the_stem_cards_fs(mesh_cache):
    """The stem erodes at ε̄p ≥ stem_erosion_strain (*MAT_003 FS, folded into the erosion add-on as
    FAIL); 0 switches it off; a soil-only run's fingerprint does not carry it."""
    from materials import erosion

    def stem(**kw):
        b = build(tiny(mesh_cache, site="I", vtu=False, **kw))
        return next(p for p in b.providers if getattr(p, "name", "") == "stem")

    s = stem()
    assert s.erosion_on and s.erosion_params[erosion.P_FAIL] == 0.1
    s = stem(stem_erosion_strain=0.3)
    assert s.erosion_params[erosion.P_FAIL] == 0.3
    assert not stem(stem_erosion_strain=0.0).erosion_on
    assert "stem_erosion_strain" not in ShearConfig(site="soil-only").fingerprint_inputs()
    assert ShearConfig(site="I").fingerprint_inputs()["stem_erosion_strain"] == 0.1


def test_blade_force_is_split_into_stem_roots_and_soil_at_site_I(mesh_cache):
    """Site I's blade candidates carry the part labels: stem nodes (shared ones included) as stem,
    the other stubble nodes as roots, the rest as soil; every candidate has a label."""
    b = build(tiny(mesh_cache, site="I", vtu=False))
    blade = b.blade
    assert blade.part_names == ["stem", "roots", "soil"]
    stem_nodes = set(b.model.parts["stem"].node_ids.tolist())
    lab = dict(zip(blade.ids.tolist(), blade.part_of.tolist()))
    assert any(v == 0 for v in lab.values()) and any(v == 2 for v in lab.values())
    assert all((v == 0) == (i in stem_nodes) for i, v in lab.items())


def test_soil_size_replaces_the_presets_soil_mesh_size(mesh_cache):
    """soil_size sets the inner soil's mesh size (the particle spacing) in place of the preset's: a
    finer soil has more particles and a smaller far-field step; unset, it is not in the fingerprint
    (runs from before it resume), set, it is; the CLI's default directory names it."""
    from spgfem.commands.shear import config_from_args, default_out_name
    from spgfem.shear import composite_params

    assert composite_params(tiny(mesh_cache)).size("soil_size") == pytest.approx(0.016)
    assert composite_params(tiny(mesh_cache, soil_size=0.012)).size("soil_size") == pytest.approx(0.012)
    a, b = build(tiny(mesh_cache)), build(tiny(mesh_cache, soil_size=0.012))
    n_a, n_b = (x.model.parts["inner_soil"].node_ids.size for x in (a, b))
    assert n_b > 1.5 * n_a                                   # (16/12)³ = 2.4 for a uniform mesh
    assert b.mass_scaling.dt_target < a.mass_scaling.dt_target
    assert "soil_size" not in ShearConfig().fingerprint_inputs()
    assert ShearConfig(soil_size=0.004).fingerprint_inputs()["soil_size"] == 0.004
    assert default_out_name(ShearConfig(site="soil-only", resolution="fine", soil_size=0.0035)) == "soil-only_fine_soil3.5mm"
    assert default_out_name(ShearConfig(site="II")) == "II_default"
    assert default_out_name(ShearConfig(site="I")) == "I_default"           # its default 0.25 m/s
    assert default_out_name(ShearConfig(site="I", speed=0.5)) == "I_default_v0.5"
    assert default_out_name(ShearConfig(site="II", resolution="fine", speed=0.5)) == "II_fine_v0.5"
    assert ShearConfig(resolution="fine", soil_size=0.0035).mesh_label == "fine, soil 3.5 mm"
    assert ShearConfig(resolution="fine").mesh_label == "fine"
    from spgfem.cli import build_parser

    for mm, si in (("3.5", 3.5e-3), ("4.5", 4.5e-3), ("2.5", 2.5e-3)):   # the CLI's value is the Python literal's
        args = build_parser().parse_args(["shear", "--site", "soil-only", "--soil-size-mm", mm])
        assert config_from_args(args).fingerprint_inputs() == ShearConfig(site="soil-only", soil_size=si).fingerprint_inputs()


def test_bond_fs_length_reaches_the_soil_and_is_named_in_fingerprint_summary_and_directory(mesh_cache):
    """bond_fs_length = L sets every soil particle's critical strain to FS·L/V^{1/3} (the build
    reports the range); unset it is left out of the fingerprint; the CLI's 'paper' is the paper's
    spacing (π r² h / 109 327)^{1/3}, a number is mm; a bad word is refused."""
    from spgfem.cli import build_parser
    from spgfem.commands.shear import config_from_args, default_out_name
    from spgfem.shear import PAPER_PARTICLE_SPACING

    assert PAPER_PARTICLE_SPACING == pytest.approx(3.859e-3, abs=1e-6)
    b = build(tiny(mesh_cache, bond_fs_length=4e-3, bond_fs=0.2))
    soil = next(p for p in b.providers if getattr(p, "name", "") == "inner_soil")
    np.testing.assert_allclose(soil.bond_fs(), 0.2 * 4e-3 / np.cbrt(soil.V_init), rtol=1e-12)
    assert b.info["bond_fs"]["inner_soil"]["median"] == pytest.approx(np.median(soil.bond_fs()))
    plain = next(p for p in build(tiny(mesh_cache)).providers if getattr(p, "name", "") == "inner_soil")
    assert np.all(plain.bond_fs() == 0.3)
    assert "bond_fs_length" not in ShearConfig().fingerprint_inputs()
    assert ShearConfig(bond_fs_length=4e-3).fingerprint_inputs()["bond_fs_length"] == 4e-3
    parse = lambda *a: config_from_args(build_parser().parse_args(["shear", "--site", "soil-only", *a]))
    assert parse("--bond-fs-length", "paper").bond_fs_length == PAPER_PARTICLE_SPACING
    assert parse("--bond-fs-length", "3.9").bond_fs_length == 3.9e-3
    with pytest.raises(UserError, match=r"--bond-fs-length 'papr': expected a length in mm, \[0.5, 50\], or 'paper'"):
        parse("--bond-fs-length", "papr")
    assert default_out_name(parse("--bond-fs-length", "paper")) == "soil-only_default_fsLpaper"
    assert default_out_name(parse("--bond-fs-length", "3.859")) == "soil-only_default_fsL3.859mm"


def test_cut_band_from_the_cli_is_the_literal_and_names_its_directory():
    """--cut-band-mm X gives cut_band_size = X·10⁻³ as the Python literal (9 mm: 9e-3, not
    9 * 1e-3, so that a run from the CLI matches verify's and resumes) and ``_bandXmm`` in the
    default directory, after the length-scaled FS's ``_fsLpaper``."""
    from spgfem.cli import build_parser
    from spgfem.commands.shear import config_from_args, default_out_name
    from spgfem.shear import LENGTH_SCALED_CUT_BAND

    parse = lambda *a: config_from_args(build_parser().parse_args(["shear", "--site", "II", *a]))
    for res, mm, si in (("coarse", "9", 9e-3), ("default", "6", LENGTH_SCALED_CUT_BAND["default"]),
                        ("fine", "4", LENGTH_SCALED_CUT_BAND["fine"])):
        assert (parse("--resolution", res, "--cut-band-mm", mm).fingerprint_inputs()
                == ShearConfig(resolution=res, cut_band_size=si).fingerprint_inputs())
    assert default_out_name(parse("--bond-fs-length", "paper", "--cut-band-mm", "6")) == "II_default_fsLpaper_band6mm"
    assert default_out_name(parse()) == "II_default"


def test_cli_writes_a_soil_size_run_into_its_own_directory(tmp_path, mesh_cache, monkeypatch):
    """spgfem shear --soil-size-mm without --out: results/shear/SITE_RES_soilHmm, the size in the
    summary and in the figure's title."""
    from spgfem.cli import main

    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("SPGFEM_CACHE_DIR", mesh_cache)
    assert main(["shear", "--site", "soil-only", "--resolution", "tiny", "--soil-size-mm", "14", "--max-steps", "3",
                 "--no-vtu", "--no-progress"]) == 0
    out = tmp_path / "results" / "shear" / "soil-only_tiny_soil14mm"
    s = json.loads((out / "summary.json").read_text())
    assert s["inputs"]["config"]["soil_size"] == 0.014 and (out / "force_displacement.png").is_file()


def test_fingerprint_lets_runs_from_before_the_spg_rules_resume_under_them():
    """volume_fail and the soil-only dynamic scaling were added on 2026-12-18: at their defaults the
    fingerprint leaves them out (older runs resume under them); changed, they are part of it."""
    assert "volume_fail" not in ShearConfig().fingerprint_inputs()
    assert ShearConfig(volume_fail=0.0).fingerprint_inputs()["volume_fail"] == 0.0
    assert "dynamic_mass_scaling" not in ShearConfig(site="soil-only").fingerprint_inputs()
    assert ShearConfig(site="soil-only", dynamic_mass_scaling=False).fingerprint_inputs()["dynamic_mass_scaling"] is False
    assert ShearConfig(site="II").fingerprint_inputs()["dynamic_mass_scaling"] is True


def test_soil_only_builds_dynamic_scaling_of_its_particles(mesh_cache):
    b = build(tiny(mesh_cache, site="soil-only", vtu=False))
    dyn = b.mass_scaling.dynamic
    assert dyn is not None and not dyn.parts and [p.name for p in dyn.spg_parts] == ["inner_soil"]
    assert next(p for p in b.providers if p.name == "inner_soil").options.volume_fail == 0.1
    assert build(tiny(mesh_cache, site="soil-only", vtu=False, dynamic_mass_scaling=False)).mass_scaling.dynamic is None


def test_blade_visibility_cuts_the_soil_across_the_blade_and_resumes_identically(tmp_path, mesh_cache):
    full = run(tiny(mesh_cache, vtu=False, tool_visibility=True), tmp_path / "full", progress=False)
    assert full["status"] == "completed"
    import csv

    rows = list(csv.DictReader(open(tmp_path / "full" / "energies.csv")))
    key = next(k for k in rows[0] if k.endswith("occluded_entries"))
    assert float(rows[-1][key]) > 0, "the blade is in the soil at the end: entries through it are cut"
    s1 = run(tiny(mesh_cache, vtu=False, tool_visibility=True, max_steps=full["steps"] // 2), tmp_path / "split",
             progress=False)
    assert s1["status"].startswith("stopped")
    s2 = run(tiny(mesh_cache, vtu=False, tool_visibility=True), tmp_path / "x", resume=tmp_path / "split",
             progress=False)
    assert s2["steps"] == full["steps"]
    a = ShearRecord.read_csv(tmp_path / "full" / "force_displacement.csv").arrays()
    b = ShearRecord.read_csv(tmp_path / "split" / "force_displacement.csv").arrays()
    assert np.allclose(a["force"], b["force"], rtol=1e-9, atol=1e-9)
    with pytest.raises(UserError, match="from another case"):   # a run without it is another case
        run(tiny(mesh_cache, vtu=False), tmp_path / "y", resume=tmp_path / "split", progress=False)


def test_cli_visibility_flag_sets_the_config():
    import argparse

    from spgfem.commands import shear as cmd

    ap = argparse.ArgumentParser()
    cmd.register(ap.add_subparsers())
    assert cmd.config_from_args(ap.parse_args(["shear", "--visibility"])).tool_visibility is True
    assert cmd.config_from_args(ap.parse_args(["shear"])).tool_visibility is False


def test_blade_force_parts_split_the_force_into_friction_and_normal(tmp_path, mesh_cache):
    """blade_force_parts: F = F_fric + F_n over the rows past min_depth; friction pushes back on a
    blade moving down (F_fric > 0); the faces' squeeze Σ|f_n| is at least the normal reaction; a
    run from before the friction columns gives NaN."""
    from spgfem.output import read_history
    from spgfem.shear import blade_force_parts

    from spgfem.shear import cut_depth

    s = run(tiny(mesh_cache, vtu=False), tmp_path, progress=False)
    p = blade_force_parts(tmp_path, min_depth=0.005)
    h = read_history(tmp_path / "energies.csv")
    z0 = s["inputs"]["blade_start_edge_z"]
    rows = np.array([cut_depth(z0, -dz) >= 0.005 for dz in h["blade.disp_z"]])   # selected independently
    assert rows.any() and not rows.all()
    assert p["mean_force_N"] == pytest.approx(h["blade.force_z"][rows].mean(), rel=1e-12)
    assert p["mean_friction_force_N"] == pytest.approx(h["blade.friction_force_z"][rows].mean(), rel=1e-12)
    assert p["mean_normal_force_sum_N"] == pytest.approx(h["blade.normal_force_sum"][rows].mean(), rel=1e-12)
    assert p["mean_force_N"] > 0 and p["mean_friction_force_N"] > 0          # friction resists the blade moving down
    assert p["mean_friction_force_N"] + p["mean_normal_force_N"] == pytest.approx(p["mean_force_N"], rel=1e-12)
    assert p["mean_normal_force_sum_N"] >= abs(p["mean_normal_force_N"])
    assert 0 < p["friction_share"] < 1
    deeper = blade_force_parts(tmp_path, min_depth=0.02)
    assert deeper["mean_force_N"] != p["mean_force_N"]                 # the depth selects the rows
    assert math.isnan(blade_force_parts(tmp_path, min_depth=0.5)["mean_force_N"])
    lines = (tmp_path / "energies.csv").read_text().splitlines()
    cols = lines[0].split(",")
    keep = [i for i, c in enumerate(cols) if not c.startswith("blade.friction") and c != "blade.normal_force_sum"]
    (tmp_path / "energies.csv").write_text("\n".join(",".join(l.split(",")[i] for i in keep) for l in lines) + "\n")
    assert all(math.isnan(v) for v in blade_force_parts(tmp_path).values())


def test_stiffness_damping_follows_each_stubble_part_with_beta_from_the_step(tmp_path, mesh_cache):
    """stiffness_damping = COEF puts a StiffnessDamping (β = COEF·Δt*) right after each FEM part;
    the stubble is mass-scaled to √(Δt*² + 2Δt*β), whose damped step is Δt*, at set-up and in the
    dynamic scaling (the soil keeps Δt*); the build and summary report it; its work is damping
    energy (in the balance); a resume continues identically; unset it stays out of the
    fingerprint; the CLI names its directory."""
    from spgfem.cli import build_parser
    from spgfem.commands.shear import config_from_args, default_out_name
    from spgfem.fem import FEMPart
    from spgfem.fem.damping import StiffnessDamping, damped_stable_dt

    cfg = tiny(mesh_cache, site="II", vtu=False, max_steps=40, stiffness_damping=0.05)
    s = run(cfg, tmp_path, progress=False)
    b = build(cfg)
    t = b.mass_scaling.dt_target
    beta = 0.05 * t
    rep = b.mass_scaling.report
    assert rep["stiffness_damping_beta"] == pytest.approx(beta)
    assert rep["stubble_target_dt"] == pytest.approx(np.sqrt(t * t + 2 * t * beta))
    assert damped_stable_dt(rep["stubble_target_dt"], beta) == pytest.approx(t, rel=1e-12)
    assert b.mass_scaling.dynamic.fem_target_dt == rep["stubble_target_dt"]
    assert b.mass_scaling.dynamic.target_dt == t
    plain = build(tiny(mesh_cache, site="II"))
    assert plain.mass_scaling.dt_target == t and "stubble_target_dt" not in plain.mass_scaling.report
    assert b.mass_scaling.selective.total_added > plain.mass_scaling.selective.total_added
    kinds = [type(p) for p in b.providers]
    for k, p in enumerate(b.providers):
        if isinstance(p, FEMPart):
            assert kinds[k + 1] is StiffnessDamping and b.providers[k + 1].part is p
            assert b.providers[k + 1].beta == pytest.approx(beta)
    assert kinds.count(StiffnessDamping) == kinds.count(FEMPart) >= 2
    info = s["build"]["stiffness_damping"]
    assert info["COEF"] == 0.05 and info["beta_s"] == pytest.approx(beta)
    from spgfem.output import read_history
    h = read_history(tmp_path / "energies.csv")
    assert h["damping_energy"][-1] > 0 and h["damping_energy"].min() >= -1e-9 * h["damping_energy"].max()
    assert abs(h["energy_balance_error"][-1]) < 1e-6
    # a resume continues the damping identically (the providers' step bookkeeping is checkpointed)
    half = tiny(mesh_cache, site="II", vtu=False, max_steps=20, stiffness_damping=0.05)
    assert run(half, tmp_path / "split", progress=False)["status"].startswith("stopped")
    s2 = run(half, tmp_path / "ignored", resume=tmp_path / "split", progress=False)   # 20 more steps
    assert s2["steps"] == s["steps"] == 40
    hb = read_history(tmp_path / "split" / "energies.csv")
    assert np.array_equal(h["time"], hb["time"])
    for k in ("damping_energy", "kinetic_energy", "internal_energy"):
        assert np.allclose(h[k], hb[k], rtol=1e-9, atol=1e-15), k
    assert "stiffness_damping" not in ShearConfig().fingerprint_inputs()
    assert ShearConfig(stiffness_damping=0.05).fingerprint_inputs()["stiffness_damping"] == 0.05
    assert "contact_vdc_rule" not in ShearConfig().fingerprint_inputs()
    assert ShearConfig(contact_vdc=20.0).fingerprint_inputs()["contact_vdc_rule"] == 2
    c = config_from_args(build_parser().parse_args(["shear", "--stiffness-damping", "0.05"]))
    assert c.stiffness_damping == 0.05 and default_out_name(c) == "II_default_sd0.05"


def test_contact_vdc_acts_on_every_blade_contact_group(mesh_cache):
    """VDC (% of critical) reaches the soil, stubble and straw nodes of the blade contact alike, and
    lowers their contact step by √(1 + ζ²) − ζ, so they get more added mass."""
    b = build(tiny(mesh_cache, site="II", contact_vdc=20.0))
    plain = build(tiny(mesh_cache, site="II"))
    assert b.mass_scaling.added_mass[b.blade.ids].sum() > plain.mass_scaling.added_mass[plain.blade.ids].sum()
    assert b.blade.vdc.size == b.blade.ids.size > 0 and np.all(b.blade.vdc == 20.0)
    stubble = np.concatenate([b.model.parts[n].node_ids for n in b.model.parts if b.model.parts[n].kind == "fem"])
    assert np.isin(b.blade.ids, stubble).any()
    assert np.all(build(tiny(mesh_cache, site="II")).blade.vdc == 0.0)
