"""The root rigs of the virtual laboratory (issue #9 items 3–6) at tiny resolution: root tension,
root shear, pull-out, composite box — outputs, the physics checks that a tiny run can make, and the
refusal of bad input before any work."""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from spgfem.errors import UserError

ROOT = Path(__file__).resolve().parents[1]


def _outputs(out: Path, name: str):
    assert (out / f"{name}.csv").is_file()
    assert (out / f"{name}.png").is_file()
    s = json.loads((out / "summary.json").read_text())
    assert s["rig"] == name and "versions" in s and s["steps"] > 0
    return s


# ------------------------------------------------------------------ root tension
def test_root_tension_tiny_breaks_at_strength_times_area(tmp_path):
    from spgfem.lab import root_tension as rt

    cfg = rt.Config(length=12e-3, mesh_size=1.5e-3, samples=60, vtu_every=20)
    s = rt.run(cfg, tmp_path, progress=False)
    _outputs(tmp_path, "root_tension")
    assert (tmp_path / "fields.pvd").is_file()
    r = s["results"]
    assert s["status"] == "completed (root broken)" and r["broken"]
    # the peak is the tensile strength SIGY·A0 (3 %, issue #9; measured 0.984 at this size)
    assert abs(r["ratio_to_reference"] - 1.0) < 0.03
    assert r["eroded_elements"] > 0
    data = np.loadtxt(tmp_path / "root_tension.csv", delimiter=",", skiprows=1)
    assert data.shape[1] == 4 and np.all(np.diff(data[:, 1]) >= 0)


@pytest.mark.parametrize("field,value,match", [
    ("speed", 0.0, "speed"), ("speed", -1.0, "speed"), ("diameter", 0.0, "diameter"),
    ("diameter", -2e-3, "diameter"), ("mesh_size", 3e-3, "mesh_size"), ("length", 5e-3, "length")])
def test_root_tension_refuses_bad_input(field, value, match):
    from spgfem.lab import root_tension as rt

    with pytest.raises(UserError, match=match):
        rt.Config(**{field: value}).validate()


def test_root_tension_refuses_unknown_card_field():
    from spgfem.lab import root_tension as rt

    with pytest.raises(UserError, match="FOO"):
        rt.Config(card={"FOO": 1.0}).validate()


# ------------------------------------------------------------------ root shear
def test_root_shear_tiny_runs(tmp_path):
    from spgfem.lab import root_shear as rs

    cfg = rs.Config(length=12e-3, mesh_size=1.5e-3, cutter_thickness=3e-3, stroke=2e-3, samples=40,
                    vtu_every=20)
    s = rs.run(cfg, tmp_path, progress=False)
    _outputs(tmp_path, "root_shear")
    r = s["results"]
    assert r["breaking_force_N"] > 0 and np.isfinite(r["ratio_to_double_shear"])
    assert s["reference"]["role"].startswith("bracket")
    # limit-analysis bracket of the clamped level-4 root: collapse 8 M_p/(L − t/2), capacity 2 σ_max A
    assert r["plastic_collapse_load_N"] == pytest.approx(8 * 14.3e6 * 4e-3 ** 3 / 6 / (12e-3 - 1.5e-3))
    assert r["tensile_capacity_N"] == pytest.approx(2 * (14.3e6 + 0.65e6) * np.pi * 4e-3 ** 2 / 4)
    # the double-shear estimate 2·SIGY/√3·πd²/4 of the level-4 card
    assert r["double_shear_estimate_N"] == pytest.approx(2 * 14.3e6 / np.sqrt(3) * np.pi * 4e-3 ** 2 / 4)


def test_root_shear_bracket_formulas_scale_as_beam_theory():
    from spgfem.lab import root_shear as rs

    card = {"SIGY": 10e6, "ETAN": 0.0}
    # collapse ∝ d³ / (L − t/2); capacity ∝ d², independent of the span
    f1 = rs.plastic_collapse_load(card, 2e-3, 20e-3, 4e-3)
    assert rs.plastic_collapse_load(card, 4e-3, 20e-3, 4e-3) == pytest.approx(8 * f1)
    assert rs.plastic_collapse_load(card, 2e-3, 38e-3, 4e-3) == pytest.approx(f1 / 2)
    assert rs.tensile_capacity_bound(card, 2e-3) == pytest.approx(2 * 10e6 * np.pi * 1e-6)
    assert rs.tensile_capacity_bound({"SIGY": 10e6, "ETAN": 1e6}, 2e-3, 0.5) == pytest.approx(2 * 10.5e6 * np.pi * 1e-6)
    # plastic_kinematic: ETAN is the tangent modulus, the bound uses E_p = E·ETAN/(E − ETAN) = 1.1 MPa here
    pk = {"model": "plastic_kinematic", "RO": 300.0, "E": 11e6, "PR": 0.3, "SIGY": 10e6, "ETAN": 1e6}
    assert rs.tensile_capacity_bound(pk, 2e-3, 1.0) == pytest.approx(2 * 11.1e6 * np.pi * 1e-6)


@pytest.mark.parametrize("kw,match", [
    (dict(cutter_offset=10e-3), "misses the root"),                 # beside the root
    (dict(cut_position=0.99), "misses the root's free span"),      # in the grip
    (dict(cut_position=-0.2), "misses the root's free span"),
    (dict(stroke=0.1e-3), "never reaches the root"),                # stops before touching it
    (dict(speed=0.0), "speed"), (dict(speed=-0.5), "speed"), (dict(diameter=0.0), "diameter")])
def test_root_shear_refuses_bad_input(kw, match):
    from spgfem.lab import root_shear as rs

    with pytest.raises(UserError, match=match):
        rs.Config(**kw).validate()


def test_root_shear_cli_refuses_missing_cutter(tmp_path):
    env = dict(os.environ, NUMBA_NUM_THREADS="1")
    p = subprocess.run([sys.executable, "-m", "spgfem.cli", "lab", "root_shear", "--cutter-offset-mm", "20",
                        "--out", str(tmp_path)], capture_output=True, text=True, env=env, cwd=ROOT)
    assert p.returncode != 0
    assert "misses the root" in (p.stdout + p.stderr)
    assert not (tmp_path / "summary.json").exists()


# ------------------------------------------------------------------ examples
@pytest.mark.parametrize("script", ["lab_root_tension.py", "lab_root_shear.py"])
def test_root_examples_tiny(script, tmp_path):
    env = dict(os.environ, SPGFEM_EXAMPLE_TINY="1", NUMBA_NUM_THREADS="1")
    p = subprocess.run([sys.executable, str(ROOT / "examples" / script), "--out", str(tmp_path)],
                       capture_output=True, text=True, env=env, cwd=ROOT, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    assert (tmp_path / "summary.json").is_file()


# ------------------------------------------------------------------ pull-out
def _tiny_pullout(**kw):
    from spgfem.lab import pullout as po

    base = dict(box_width=60e-3, box_depth=50e-3, embedded_length=20e-3, soil_size=20e-3, root_size_factor=1.0,
                growth=1.0, stroke=0.3e-3, speed=0.05, samples=20, vtu_every=10)
    base.update(kw)
    return po.Config(**base)


def test_pullout_tiny_runs_with_shared_interface(tmp_path):
    from spgfem.lab import pullout as po

    cfg = _tiny_pullout()
    s = po.run(cfg, tmp_path, progress=False)
    _outputs(tmp_path, "pullout")
    assert (tmp_path / "fields.pvd").is_file()
    r = s["results"]
    assert s["counts"]["interface_nodes"] > 0 and s["counts"]["particles"] > 0
    assert r["peak_pullout_force_N"] > 0 and r["peak_lateral_force_N"] > 0
    # τ of the default Mohr–Coulomb soil at zero normal stress, ψ = 0: c cos φ (Davis 1968)
    assert r["interface_strength_Pa"] == pytest.approx(68.5e3 * np.cos(0.435))
    assert r["bond_reference_N"] == pytest.approx(np.pi * 4e-3 * 20e-3 * r["interface_strength_Pa"])


def test_pullout_shared_nodes_mesh():
    from spgfem.lab import pullout as po

    b = po.build(_tiny_pullout())
    soil_ids, root_ids = b.model.parts["soil"].node_ids, b.model.parts["root"].node_ids
    shared = np.intersect1d(soil_ids, root_ids)
    assert shared.size == b.lateral.size + b.tip.size > 0
    assert np.all(b.model.X[b.grip, 2] > 0)            # the grip is the root end above the ground


def test_pullout_interface_strength_given_and_tresca():
    from spgfem.lab import pullout as po

    assert po.Config(interface_strength=5e3).tau == 5e3
    assert po.Config(card={"PHI": 0.0}).tau == pytest.approx(68.5e3)


@pytest.mark.parametrize("kw,match", [
    (dict(embedded_length=0.1), "longer than the box"), (dict(embedded_length=0.095), "longer than the box"),
    (dict(speed=0.0), "speed"), (dict(speed=-0.1), "speed"), (dict(diameter=0.0), "diameter"),
    (dict(diameter=-1e-3), "diameter"), (dict(soil_model="clay"), "soil_model"), (dict(card={"XX": 1}), "XX")])
def test_pullout_refuses_bad_input(kw, match):
    from spgfem.lab import pullout as po

    with pytest.raises(UserError, match=match):
        po.Config(**kw).validate()


def test_pullout_example_tiny(tmp_path):
    env = dict(os.environ, SPGFEM_EXAMPLE_TINY="1", NUMBA_NUM_THREADS="1")
    p = subprocess.run([sys.executable, str(ROOT / "examples" / "lab_pullout.py"), "--out", str(tmp_path)],
                       capture_output=True, text=True, env=env, cwd=ROOT, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    assert (tmp_path / "summary.json").is_file()


# ------------------------------------------------------------------ composite box
def _tiny_box(**kw):
    from spgfem.lab import composite_box as cb

    base = dict(root_count=2, soil_size=50e-3, stroke=8e-3, dt_target=6e-5, samples=10, vtu_every=5)
    base.update(kw)
    return cb.Config(**base)


def test_composite_box_control_has_the_same_mesh():
    from spgfem.lab import composite_box as cb

    b1 = cb.build(_tiny_box())
    b0 = cb.build(_tiny_box(roots="none"))
    assert b1.model.n_nodes == b0.model.n_nodes
    assert b0.model.parts["soil"].n_cells == b1.model.parts["soil"].n_cells + b1.model.parts["roots"].n_cells
    assert "roots" not in b0.model.parts
    # rooted model: the roots share nodes with the soil
    shared = np.intersect1d(b1.model.parts["soil"].node_ids, b1.model.parts["roots"].node_ids)
    assert shared.size > 0
    assert [r.to_dict() for r in b1.roots] == [r.to_dict() for r in b0.roots]     # seeded: same roots


def test_reinforcement_estimates_and_cut_roots():
    from geometry.fibrous_roots import StraightRoot
    from spgfem.lab import composite_box as cb

    e = cb.reinforcement_estimates([10.0, 30.0, 20.0])
    assert e["wu_waldron_N"] == pytest.approx(1.2 * 60.0)
    assert e["fibre_bundle_N"] == pytest.approx(1.2 * max(30.0, 2 * 20.0, 3 * 10.0))
    assert e["fibre_bundle_N"] <= e["wu_waldron_N"]
    roots = [StraightRoot((0.0, -0.02, -0.01), (0.0, 1.0, 0.0), 0.04, 2e-3),     # crosses y = 0 at x = 0
             StraightRoot((0.08, -0.02, -0.01), (0.0, 1.0, 0.0), 0.04, 2e-3),    # beside the blade (|x| > 50 mm)
             StraightRoot((0.0, -0.02, -0.12), (0.0, 1.0, 0.0), 0.04, 2e-3),     # below the stroke
             StraightRoot((0.0, 0.01, -0.01), (0.0, 1.0, 0.0), 0.04, 2e-3)]      # does not cross
    assert cb.cut_roots(roots, 0.0, 0.1, 0.08) == [0]


def test_anchorage_break_or_slip_per_arm():
    """Arms of the cut root: capacity min(SIGY·A, π d L c); the regime flips at L* = SIGY d/(4c)."""
    from geometry.fibrous_roots import StraightRoot
    from spgfem.lab import composite_box as cb

    d, sigy, c = 2e-3, 14.3e6, 68.5e3
    # crosses y = 0.005 after 25 mm: arms of 25 and 15 mm
    roots = [StraightRoot((0.0, -0.02, -0.01), (0.0, 1.0, 0.0), 0.04, d)]
    a = cb.anchorage(roots, [0], 0.005, sigy, c)
    L = sorted(x["length_m"] for x in a["arms"])
    assert L == pytest.approx([0.015, 0.025])
    T = sigy * math.pi * d ** 2 / 4
    P = [math.pi * d * La * c for La in L]
    assert all(x["regime"] == "slip" and x["breaking_force_N"] == pytest.approx(T) for x in a["arms"])
    assert a["arms"][0]["anchorage_length_m"] == pytest.approx(sigy * d / (4 * c))
    assert all(x["crossing_depth_m"] == pytest.approx(0.01) and x["tilt_from_vertical_deg"] == pytest.approx(90.0)
               for x in a["arms"])                           # horizontal root 10 mm deep
    assert a["blade_sum_N"] == pytest.approx(sum(P))
    assert a["blade_bundle_N"] == pytest.approx(max(P[1], 2 * P[0]))
    assert a["blade_bundle_N"] <= a["blade_sum_N"]
    # a strong soil anchors both arms: the root breaks, each arm holds T_r
    strong = cb.anchorage(roots, [0], 0.005, sigy, 20 * c)
    assert [x["regime"] for x in strong["arms"]] == ["break", "break"]
    assert strong["blade_sum_N"] == pytest.approx(2 * T) and strong["blade_bundle_N"] == pytest.approx(2 * T)
    # the blade's band: an arm anchors only outside |y − offset| ≤ t/2 + r, reached after (t/2 + r)/sin β
    assert all(x["anchored_length_m"] == x["length_m"] for x in a["arms"])        # no band: the whole arm
    band = cb.anchorage(roots, [0], 0.005, sigy, c, band_half_width=2.5e-3)      # β = 90°: t/2 = 2.5 mm of each arm
    assert sorted(x["anchored_length_m"] for x in band["arms"]) == pytest.approx([0.0125, 0.0225])
    tilted = [StraightRoot((0.0, -0.01, -0.01), (0.0, 0.5, -math.sqrt(0.75)), 0.06, d)]    # β = 30°
    t_out = cb.anchorage(tilted, [0], 0.0, sigy, c, young_modulus=5.8e8, band_half_width=2.5e-3)
    t_arms = t_out["arms"]
    assert t_arms[0]["angle_to_blade_plane_deg"] == pytest.approx(30.0)
    in_band = (2.5e-3 + 1e-3 * math.cos(math.radians(30))) / 0.5                  # (t/2 + r cos β)/sin β
    assert [x["anchored_length_m"] for x in t_arms] == pytest.approx([0.02 - in_band, 0.04 - in_band])
    assert all(x["anchored_capacity_N"] == pytest.approx(math.pi * d * x["anchored_length_m"] * c) for x in t_arms)
    assert t_out["blade_sequence_N"] == pytest.approx(cb.bundle_strength([x["anchored_capacity_N"] for x in t_arms]))
    grazing = [StraightRoot((0.0, -0.001, -0.01), (0.0, 0.05, -math.sqrt(1 - 0.0025)), 0.04, d)]   # β ≈ 2.9°
    assert all(x["anchored_length_m"] == 0.0 and x["anchored_capacity_N"] == 0.0       # inside the band throughout
               for x in cb.anchorage(grazing, [0], 0.0, sigy, c, band_half_width=2.5e-3)["arms"])
    assert cb.soil_cohesion({"model": "mohr_coulomb", "CVAL": 5.0}) == 5.0
    assert cb.soil_cohesion({"model": "fhwa", "COH": 7.0}) == 7.0


def test_met_in_turn_groups_roots_by_crossing_depth():
    """Roots met within the largest mobilisation travel δ after one of them load together (a
    sliding window, not a chain); the lower estimate is the largest group's bundle of anchored
    capacities, not the bundle of every arm."""
    from spgfem.lab import composite_box as cb

    def arm(root, depth, cap, length=0.05, d=3e-3, tilt=0.0, anchored=None):
        return {"root": root, "crossing_depth_m": depth, "capacity_N": cap, "length_m": length, "diameter_m": d,
                "tilt_from_vertical_deg": tilt, "anchored_length_m": length,
                "anchored_capacity_N": cap if anchored is None else anchored}

    E = 5.8e8
    travel = cb.mobilisation_travel(arm(0, 0.0, 40.0), E)
    assert travel == pytest.approx(40.0 * 0.05 / (2 * E * math.pi * 9e-6 / 4))
    assert cb.mobilisation_travel(arm(0, 0.0, 40.0, tilt=60.0), E) == pytest.approx(2 * travel)
    assert cb.mobilisation_travel(arm(0, 0.0, 40.0, tilt=90.0), E) == pytest.approx(10 * travel)   # cos θ floored
    arms = [arm(0, 0.010, 40.0), arm(0, 0.010, 5.0),             # root 0 at 10 mm
            arm(1, 0.0101, 30.0), arm(1, 0.0101, 30.0),          # root 1 0.1 mm deeper: with root 0
            arm(2, 0.050, 35.0), arm(2, 0.050, 1.0)]             # root 2 far below: alone
    out = cb.met_in_turn(arms, E)
    assert [g["roots"] for g in out["groups"]] == [[0, 1], [2]]
    assert out["groups"][0]["bundle_N"] == pytest.approx(90.0) and out["groups"][1]["bundle_N"] == pytest.approx(35.0)
    assert out["blade_sequence_N"] == pytest.approx(90.0)
    assert cb.bundle_strength([a["capacity_N"] for a in arms]) == pytest.approx(120.0)   # every arm together
    assert [a["mobilisation_travel_m"] for a in arms[:1]] == pytest.approx([travel])
    # the anchored capacities, not the full ones, make the bundle
    out = cb.met_in_turn([arm(0, 0.01, 40.0, anchored=10.0), arm(0, 0.01, 30.0, anchored=30.0)], E)
    assert out["blade_sequence_N"] == pytest.approx(30.0)
    # a window, not a chain: roots at 0, 0.9δ and 1.8δ give the groups {0, 1} and {1, 2}
    delta = cb.mobilisation_travel(arm(0, 0.0, 40.0), E)
    chain = [arm(r, 0.01 + k * 0.9 * delta, 40.0) for k, r in enumerate((0, 1, 2))]
    out = cb.met_in_turn(chain, E)
    assert [g["roots"] for g in out["groups"]] == [[0, 1], [1, 2]] and out["blade_sequence_N"] == pytest.approx(80.0)
    assert cb.met_in_turn([], E)["blade_sequence_N"] == 0.0
    assert cb.bundle_strength([]) == 0.0 and cb.bundle_strength([10.0, 30.0, 20.0]) == pytest.approx(40.0)


def test_composite_box_blade_force_per_root(tmp_path):
    """The blade's force on each root it touches: disjoint node masks inside the roots' contact
    group, one CSV column per root, the cut flag and peak in the summary."""
    from spgfem.lab import composite_box as cb
    from spgfem.lab.common import read_csv

    cfg = _tiny_box(seed=4, root_count=4, stroke=14e-3, samples=10, vtu=False)
    b = cb.build(cfg)
    assert b.per_root_contact
    stacked = np.vstack(list(b.per_root_contact.values()))
    assert stacked.sum(axis=0).max() == 1                                   # disjoint
    roots_group = b.blade.group_of == b.blade.group_names.index("roots")
    assert np.all(roots_group[stacked.any(axis=0)])                        # root nodes only
    s = cb.run(cfg, tmp_path, progress=False)
    cols = read_csv(tmp_path / "composite_box.csv")
    for i, info in s["results"]["root_contact"].items():
        assert info["max_force_N"] == pytest.approx(cols[f"root_{i}_force_N"].max())
        assert info["cut"] == (int(i) in s["roots"]["cut_by_blade"])
    ref = cb.anchorage_of_run(s)                                           # from the stored summary
    assert ref["blade_sequence_N"] == pytest.approx(b.anchorage["blade_sequence_N"])
    assert ref["blade_sum_N"] == pytest.approx(b.anchorage["blade_sum_N"]) and ref["groups"] == b.anchorage["groups"]
    total = sum(cols[f"root_{i}_force_N"] for i in s["results"]["root_contact"])
    assert np.allclose(total, cols["root_force_N"], atol=1e-9 * max(1.0, np.abs(cols["root_force_N"]).max()))


@pytest.mark.parametrize("kw,match", [
    (dict(speed=0.0), "speed"), (dict(speed=-1.0), "speed"), (dict(root_diameter_median=0.0), "root_diameter_median"),
    (dict(root_diameter_min=-1e-3), "root_diameter_min"), (dict(root_length_mean=0.3), "longer than the box"),
    (dict(roots="maybe"), "roots"), (dict(stroke=0.3), "stroke"), (dict(offset=0.2), "outside the box"),
    (dict(smstep=0), "smstep"), (dict(smstep=2.5), "smstep"), (dict(imscl=2), "imscl"),
    (dict(stabilization_eta=-0.1), "stabilization_eta")])
def test_composite_box_refuses_bad_input(kw, match):
    from spgfem.lab import composite_box as cb

    with pytest.raises(UserError, match=match):
        cb.Config(**kw).validate()


def test_composite_box_example_tiny(tmp_path):
    env = dict(os.environ, SPGFEM_EXAMPLE_TINY="1", NUMBA_NUM_THREADS="1")
    p = subprocess.run([sys.executable, str(ROOT / "examples" / "lab_composite_box.py"), "--out", str(tmp_path)],
                       capture_output=True, text=True, env=env, cwd=ROOT, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    s = _outputs(tmp_path, "composite_box")
    assert s["results"]["max_force_N"] > 0
    assert s["quasi_static"]["loading_rate"]["v_real"] == pytest.approx(0.002)
    assert len(s["roots"]["roots"]) == 2


def test_composite_box_selective_mass_scaling_keeps_the_roots_light(tmp_path):
    """IMSCL = 1: the roots' added mass leaves translation (the same step, the same mesh)."""
    from spgfem.lab import composite_box as cb

    kw = dict(seed=1, root_count=2, soil_size=50e-3, stroke=4e-3, dt_target=6e-5, samples=10, vtu=False)
    s = cb.run(cb.Config(imscl=1, **kw), tmp_path / "sms", progress=False)
    ms = s["mass_scaling"]
    assert s["status"] == "completed" and np.isfinite(s["results"]["max_force_N"])
    assert ms["imscl"] == 1 and ms["parts"] == ["roots"] and ms["coupled_nodes"] > 0
    assert ms["selective_added"] > 20 * ms["translational_added"]
    assert ms["total_added"] == pytest.approx(ms["selective_added"] + ms["translational_added"], rel=1e-9)
    b = cb.build(cb.Config(imscl=0, **kw))
    # selective scaling lifts the exact element steps, conventional the ℓ/c estimates (at or above
    # the exact ones): more added mass, none of it in translation
    assert ms["total_added"] > b.mass_scaling.report["total_added"]
    assert s["dt"] == pytest.approx(b.mass_scaling.summary()["dt"])


# ------------------------------------------------------------------ calibration responses, CLI refusals
def test_root_tension_response_for_calibrate():
    from spgfem.lab import root_tension as rt

    out = rt.response({"length": 12e-3, "mesh_size": 1.5e-3, "card.SIGY": 10e6})
    assert set(out) == set(rt.response.responses)
    A = np.pi * 4e-3 ** 2 / 4
    assert 0.9 * 10e6 * A < out["breaking_force_N"] < 1.0 * 10e6 * A     # meshed section < π d²/4
    for rig in ("root_tension", "root_shear", "pullout", "composite_box"):
        from spgfem import lab

        mod = lab.load(rig)
        assert mod.response.parameters and mod.response.responses
        with pytest.raises(UserError, match="unknown parameter"):
            mod.response({"no_such_field": 1.0})


@pytest.mark.parametrize("args,match", [
    (["pullout", "--length-mm", "120"], "longer than the box"),
    (["pullout", "--speed", "0"], "speed"),
    (["root_tension", "--diameter-mm", "0"], "diameter"),
    (["composite_box", "--speed", "-1"], "speed"),
    (["composite_box", "--sfs", "0"], "contact_sfs"),
    (["composite_box", "--smstep", "0"], "smstep")])
def test_cli_refuses_bad_input_before_any_work(args, match, tmp_path):
    p = subprocess.run([sys.executable, "-m", "spgfem.cli", "lab", *args, "--out", str(tmp_path)],
                       capture_output=True, text=True, env=dict(os.environ, NUMBA_NUM_THREADS="1"), cwd=ROOT)
    assert p.returncode != 0 and match in (p.stdout + p.stderr)
    assert not (tmp_path / "summary.json").exists()


def test_composite_box_case_rows_bracket_the_same_depth_gain():
    """The verification case's rows: ΔF = max_d (F_roots − F_control) against [ΔF_seq, ΔF_sum]."""
    from verification.LAB_composite_box import seed_rows

    c1 = {"vertical_force_N": np.array([0.0, 50.0, 120.0, 90.0]), "cut_depth_m": np.array([0.0, 0.01, 0.02, 0.03])}
    c0 = {"vertical_force_N": np.array([0.0, 40.0, 45.0, 60.0]), "cut_depth_m": np.array([0.0, 0.01, 0.02, 0.03])}
    res = {"max_force_N": 120.0, "root_blade_bundle_N": 90.0, "root_blade_sequence_N": 70.0, "root_blade_sum_N": 100.0,
           "max_root_force_share_N": 80.0, "root_n_cut_roots": 2, "root_slipping_arms": 4, "root_arms": 4,
           "root_fibre_bundle_N": 184.0, "root_wu_waldron_N": 200.0, "eroded_root_elements": 0,
           "root_contact": {"0": {"cut": True, "max_force_N": 60.0, "cut_depth_at_max_m": 0.02}}}
    anchor = {"groups": [{"roots": [0], "depths_m": [0.01], "bundle_N": 70.0, "sum_N": 72.0},
                         {"roots": [1], "depths_m": [0.025], "bundle_N": 20.0, "sum_N": 28.0}],
              "mobilisation_travel_max_m": 1e-3}
    s1 = {"results": res, "quasi_static": {"energy_ratio": {"ke_ie_max": 0.03, "limit": 0.05}}, "config": {"speed": 0.15},
          "counts": {"particles": 10, "elements": 5}, "steps": 3, "mass_scaling": {"fraction": 0.2}, "dt": 4e-5,
          "reference": {"anchorage": anchor}}
    s0 = {"results": {"max_force_N": 60.0}, "quasi_static": {"energy_ratio": {"ke_ie_max": 0.01}}}
    rows = seed_rows(1, s1, s0, c1, c0, [])
    assert [r.passed for r in rows] == [True, True, True]
    assert rows[1].measured == pytest.approx(75.0) and rows[1].reference == pytest.approx(70.0)   # at 20 mm: 120 − 45
    # the note gives each group's gain peak before the next group (75 N in [10, 25) mm, 30 N from 25 mm on)
    assert "gain peak before the next group 75.0 N" in rows[1].note and "30.0 N" in rows[1].note
    assert "root 0 (cut) 60.0 N at 20.0 mm" in rows[1].note
    s1_low = dict(s1, results=dict(res, root_blade_sequence_N=80.0))
    assert [r.passed for r in seed_rows(4, s1_low, s0, c1, c0, [])] == [True, False, True]
    s1_none = dict(s1, results={k: v for k, v in res.items() if k != "root_blade_sequence_N"}, reference={})
    none_rows = seed_rows(1, s1_none, s0, c1, c0, [])                      # nothing to recompute ΔF_seq from
    assert none_rows[1].status == "not run" and none_rows[2].passed
    s1_fast = dict(s1, quasi_static={"energy_ratio": {"ke_ie_max": 0.08, "limit": 0.05}})
    assert [r.passed for r in seed_rows(1, s1_fast, s0, c1, c0, [])] == [False, True, True]
    # the two-speed precondition on ΔF itself: 75 N at v; at v/2 72 N (−4 %) passes, 60 N (−20 %) fails
    s1_half = dict(s1, config={"speed": 0.075, "smstep": 15})
    for f_half, ok in ((117.0, True), (105.0, False)):
        c1_half = dict(c1, vertical_force_N=np.array([0.0, 50.0, f_half, 90.0]))
        rows = seed_rows(1, s1, s0, c1, c0, [], half=(s1_half, s0, c1_half, c0))
        assert len(rows) == 4 and "two-speed" in rows[1].quantity and "0.075 vs 0.15 m/s" in rows[1].quantity
        assert rows[1].passed is ok and rows[1].reference == pytest.approx(75.0)
        assert "travel per SPG reference update 45 vs 90 µm" in rows[1].note
        assert [r.passed for r in rows[2:]] == [True, True]


def test_composite_box_case_reuses_only_a_completed_run_of_the_same_configuration(tmp_path, monkeypatch):
    """run_or_reuse: same config (vtu aside) and completed → the stored summary; otherwise a new run."""
    import dataclasses
    import json

    from spgfem.lab import composite_box as rig
    from verification import LAB_composite_box as case

    calls = []
    monkeypatch.setattr(rig, "run", lambda cfg, out, progress=True: calls.append(cfg) or {"status": "completed", "new": True})
    cfg = rig.Config(seed=4, vtu=False)
    stored = {"status": "completed", "config": json.loads(json.dumps(dataclasses.asdict(rig.Config(seed=4, vtu=True))))}
    (tmp_path / "composite_box.csv").write_text("x\n")
    (tmp_path / "summary.json").write_text(json.dumps(stored))
    assert case.run_or_reuse(cfg, tmp_path) == stored and not calls
    old_defaults = rig.Config(seed=4, imscl=0, stabilization_eta=0.05, vtu=False)   # the defaults until 2026-12-18
    older = dict(stored, config={k: v for k, v in dataclasses.asdict(old_defaults).items()
                                 if k not in ("contact_sfs", "imscl", "smstep", "stabilization_eta")})
    (tmp_path / "summary.json").write_text(json.dumps(older))   # stored before the fields existed
    assert case.run_or_reuse(old_defaults, tmp_path) == older and not calls
    assert case.run_or_reuse(cfg, tmp_path)["new"] and len(calls) == 1     # the new defaults are another run
    calls.clear()
    (tmp_path / "summary.json").write_text(json.dumps(stored))
    assert case.run_or_reuse(rig.Config(seed=4, contact_sfs=10.0, vtu=False), tmp_path)["new"] and len(calls) == 1
    calls.clear()
    control = {"status": "completed", "config": json.loads(json.dumps(dataclasses.asdict(rig.Config(seed=4, roots="none"))))}
    (tmp_path / "summary.json").write_text(json.dumps(control))  # IMSCL does nothing without roots
    assert case.run_or_reuse(rig.Config(seed=4, roots="none", imscl=0, vtu=False), tmp_path) == control and not calls
    assert case.run_or_reuse(rig.Config(seed=4, roots="none", smstep=30, vtu=False), tmp_path)["new"] and len(calls) == 1
    calls.clear()
    (tmp_path / "summary.json").write_text(json.dumps(stored))
    assert case.run_or_reuse(rig.Config(seed=4, speed=0.075, vtu=False), tmp_path)["new"] and len(calls) == 1
    assert not (tmp_path / "summary.json").exists()       # the other configuration's summary is gone
    (tmp_path / "summary.json").write_text(json.dumps(dict(stored, status="interrupted")))
    assert case.run_or_reuse(cfg, tmp_path)["new"] and len(calls) == 2
