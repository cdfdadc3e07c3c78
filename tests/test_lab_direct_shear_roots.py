"""Direct shear box with embedded roots (issue #9 item 1): the cylinder + roots mesh, bad input, a tiny
rooted run with its control."""
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from geometry import fibrous_roots as fr
from spgfem.errors import UserError
from spgfem.lab import direct_shear as ds

ROOT = Path(__file__).resolve().parents[1]
R, H = 30.9e-3, 20e-3
TINY = dict(roots=2, root_diameters=(2e-3, 3e-3), normal_stresses=(100e3,), soil_size=8e-3,
            shear_displacement=0.8e-3, n_output=12, vtu_every=6)


def _faces(T):
    f = np.vstack([T[:, [0, 1, 2]], T[:, [0, 1, 3]], T[:, [0, 2, 3]], T[:, [1, 2, 3]]])
    return np.sort(f, axis=1)


# ------------------------------------------------------------------------------------- mesh
def test_cylinder_mesh_node_sets_and_conformal_roots():
    cfg = ds.Config(roots=2, root_diameters=(2e-3, 3e-3), root_inclination=(0.0, math.radians(20.0)),
                    soil_size=8e-3).validate()
    roots = ds.root_geometry(cfg)
    m = fr.mesh_cylinder_with_roots(R, H, roots, soil_size=8e-3)
    X, s = m.nodes, m.node_sets
    assert np.allclose(np.hypot(X[s["side"], 0], X[s["side"], 1]), R, rtol=1e-6)
    assert np.allclose(X[s["top"], 2], H) and np.allclose(X[s["bottom"], 2], 0.0)
    for i, r in enumerate(roots):
        ids = s[f"root_{i}"]
        # the root ends on the top and bottom faces, and those nodes belong to the face sets
        assert np.isclose(X[ids, 2].min(), 0.0) and np.isclose(X[ids, 2].max(), H)
        assert np.intersect1d(ids, s["top"]).size and np.intersect1d(ids, s["bottom"]).size
        assert not np.intersect1d(ids, s["side"]).size
    # conformal: every face of a root tetrahedron that is not on the top/bottom faces and not
    # shared by two root tetrahedra is a face of a soil tetrahedron (the nodes are shared)
    rf, cnt = np.unique(_faces(m.roots), axis=0, return_counts=True)
    outer = rf[cnt == 1]
    z = X[outer][:, :, 2]
    lateral = outer[~(np.all(np.isclose(z, 0.0), axis=1) | np.all(np.isclose(z, H), axis=1))]
    soil_faces = {tuple(f) for f in _faces(m.soil)}
    assert lateral.size and all(tuple(f) in soil_faces for f in lateral)
    assert np.array_equal(s["interface"], np.intersect1d(s["soil"], s["roots"]))
    assert m.quality["min_soil_tet_volume"] > 0 and m.quality["min_root_tet_volume"] > 0
    V = fr._tet_volume(X, np.vstack([m.soil, m.roots])).sum()
    assert V == pytest.approx(math.pi * R * R * H, rel=0.01)
    Vr = fr._tet_volume(X, m.roots[m.root_of_cell == 1]).sum()
    assert Vr == pytest.approx(roots[1].area * roots[1].length, rel=0.2)   # inscribed polygon section


def test_cylinder_mesh_preserves_the_root_volume():
    cfg = ds.Config(roots=2, root_diameters=(2e-3, 3e-3), root_inclination=(0.0, math.radians(20.0)),
                    soil_size=8e-3).validate()
    roots = ds.root_geometry(cfg)
    plain = fr.mesh_cylinder_with_roots(R, H, roots, soil_size=8e-3)
    kept = fr.mesh_cylinder_with_roots(R, H, roots, soil_size=8e-3, preserve_volume=True)
    vp, vk = plain.quality["root_volume"], kept.quality["root_volume"]
    assert not vp["preserve_volume"] and vp["passes"] == 1 and vp["root_radius_scale"] == [1.0, 1.0]
    # the inscribed mesh loses volume; the scaled one is within VOLUME_TOLERANCE of the exact
    # OCC volume of the NOMINAL root (the same reference in both reports)
    assert vk["root_volume_exact_m3"] == pytest.approx(vp["root_volume_exact_m3"], rel=1e-9)
    assert all(q < 0.97 for q in vp["root_volume_ratio"])
    assert all(abs(q - 1.0) <= fr.VOLUME_TOLERANCE for q in vk["root_volume_ratio"])
    assert all(1.0 < sc < 1.2 for sc in vk["root_radius_scale"]) and vk["passes"] > 1
    for i in range(2):  # the reported ratio is the mesh's own
        v = fr._tet_volume(kept.nodes, kept.roots[kept.root_of_cell == i]).sum()
        assert v == pytest.approx(vk["root_volume_ratio"][i] * vk["root_volume_exact_m3"][i], rel=1e-9)
    # still conformal and filling the specimen
    V = fr._tet_volume(kept.nodes, np.vstack([kept.soil, kept.roots])).sum()
    assert V == pytest.approx(math.pi * R * R * H, rel=0.01)


def test_cylinder_mesh_refuses_a_root_through_the_side():
    r = fr.StraightRoot((0.0, 0.0, 0.0), (math.sin(1.2), 0.0, math.cos(1.2)), 0.06, 2e-3)
    with pytest.raises(fr.RootGenerationError, match="leaves the specimen through the side"):
        fr.mesh_cylinder_with_roots(R, H, [r], soil_size=8e-3)


# ------------------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("kw, match", [
    (dict(roots=4, root_inclination=math.radians(60.0)),
     r"root 0 .* longer than the box allows: root_inclination = 60° .* allowed .* \|root_inclination\| ≤ 54.6°"),
    (dict(roots=1, root_diameters=(2e-3,), root_positions=((30e-3, 0.0),)),
     "allowed for this position and diameter: none"),
    (dict(roots=4, root_diameters=(0.0,)), r"root_diameters = 0.0 is outside the allowed range \(0, 0.01545\] m"),
    (dict(roots=2, root_diameters=(-1e-3, 2e-3)), "root_diameters = -0.001"),
    (dict(roots=3), "root_diameters has 4 values for roots = 3"),
    (dict(roots=2, root_diameters=(2e-3,), root_inclination=(0.1, 0.2, 0.3)), "root_inclination has 3 values for roots = 2"),
    (dict(roots=2, root_diameters=(2e-3,), root_positions=((0.0, 0.0),)), r"root_positions has shape \(1, 2\) for roots = 2"),
    (dict(roots=2, root_diameters=(2e-3,), root_positions=((0.0, 0.0), (2.2e-3, 0.0))), "roots 0 and 1 are"),
    (dict(roots=-1), r"roots = -1 is outside the allowed range \[0, 50\]"),
    (dict(control=True), "control = True needs roots ≥ 1"),
    (dict(roots=4, root_card_name="no_such_card"), "no_such_card"),
])
def test_bad_root_input_is_refused(kw, match):
    with pytest.raises(UserError, match=match):
        ds.Config(**kw).validate()


def test_cli_root_arguments_and_refusal(tmp_path):
    import argparse

    ap = argparse.ArgumentParser()
    ds.add_arguments(ap)
    cfg = ds.config_from_args(ap.parse_args(["--roots", "4", "--root-inclination-deg", "10"]))
    assert cfg.normal_stresses == ds.ROOT_NORMAL_STRESSES and cfg.root_diameters == ds.DEFAULT_ROOT_DIAMETERS
    assert cfg.root_inclination == pytest.approx((math.radians(10.0),) * 4)
    cfg = ds.config_from_args(ap.parse_args(["--roots", "2", "--normal-kpa", "50"]))
    assert cfg.root_diameters == ds.DEFAULT_ROOT_DIAMETERS[:2] and cfg.normal_stresses == (50e3,)
    assert ds.config_from_args(ap.parse_args([])).roots == 0
    p = subprocess.run([sys.executable, "-m", "spgfem.cli", "lab", "direct_shear", "--roots", "4",
                        "--root-inclination-deg", "70", "--out", str(tmp_path)], capture_output=True, text=True,
                       env=dict(os.environ, NUMBA_NUM_THREADS="1"), cwd=ROOT)
    assert p.returncode == 2 and "longer than the box allows" in p.stderr
    assert not (tmp_path / "summary.json").exists()


def test_no_roots_keeps_the_hex_rig():
    sp = ds.build(ds.Config().validate(), 100e3)
    assert sp.spg.cell_type == "hexahedron" and sp.root_part is None and sp.mass_scaling is None
    assert "roots" not in sp.model.parts


# ------------------------------------------------------------------------------------- a tiny run
def test_tiny_rooted_run_and_control(tmp_path):
    s = ds.run(ds.Config(**TINY), tmp_path, progress=False)
    assert s["status"] == "completed"
    for f in ("direct_shear.csv", "direct_shear.png", "summary.json", "sigma_100kPa/fields.pvd",
              "sigma_100kPa_control/fields.pvd"):
        assert (tmp_path / f).is_file(), f
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    g = on_disk["root_reinforcement"]["per_load"][0]
    for k in ("peak_tau_roots_Pa", "peak_tau_control_Pa", "gain_Pa", "reference_gain_wu_waldron_Pa",
              "reference_gain_fibre_bundle_Pa", "added_mass_fraction", "root_shear_stress_at_peak_Pa",
              "consolidation_root_load_share"):
        assert math.isfinite(g[k]), k
    assert g["peak_tau_roots_Pa"] > 0 and g["peak_tau_control_Pa"] > 0
    assert np.all(np.isfinite(g["root_plane_force_at_peak_N"])) and g["eroded_root_elements"] >= 0
    # references: T_r = SIGY·A_r, Δτ_WW = 1.2 ΣT_r / A ≥ Δτ_FBM
    T = np.array(on_disk["root_reinforcement"]["root_breaking_forces_N"])
    A = on_disk["per_load"][0]["specimen"]["area_m2"]
    assert g["reference_gain_wu_waldron_Pa"] == pytest.approx(1.2 * T.sum() / A)
    assert g["reference_gain_fibre_bundle_Pa"] < g["reference_gain_wu_waldron_Pa"]
    # the control is the same mesh: same nodes, no root elements
    c_roots, c_ctrl = on_disk["per_load"][0]["counts"], on_disk["per_load_control"][0]["counts"]
    assert c_roots["nodes"] == c_ctrl["nodes"] and c_ctrl["particles"] == c_ctrl["nodes"]
    assert c_roots["elements"] == on_disk["root_reinforcement"]["root_tets"] > 0 and c_ctrl["elements"] == 0
    assert "gain_100kPa_Pa" in on_disk["results"]
    cols = (tmp_path / "direct_shear.csv").read_text().splitlines()[0].split(",")
    assert {"tau_100kPa_Pa", "tau_100kPa_control_Pa", "root_0_force_100kPa_N"} <= set(cols)

