"""geometry: traits table, stubble, effective circumference, composite mesh, blade SDF, tools, CLI."""
from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from geometry import circumference as circ
from geometry.blade import BladeParams, ToolError, ToolSurface, blade_surface, load_tool, tool_sdf
from geometry.stubble import StubbleParams, build_stubble, check_in_soil, tube_surface
from geometry.traits import MM, TraitsError, load_traits, parse_traits, perturbed

HEADER = "level,part,mean_diameter_mm,count,depth_mm,distance_mm,angle_deg\n0,stem,29,1,-84,,\n"


# ---------------------------------------------------------------- traits
def test_default_traits_table4_in_si():
    t = load_traits()
    assert [l.level for l in t.levels] == list(range(1, 9))
    assert t.n_roots == 73
    assert t.stem_diameter == pytest.approx(0.029) and t.stem_top == pytest.approx(0.084)
    l1 = t.levels[0]
    assert (l1.diameter, l1.count, l1.depth, l1.distance) == pytest.approx((0.005, 21, -0.014, 0.091))
    assert l1.angle == pytest.approx(math.radians(79.0))
    assert t.levels[0].extra["E_MPa"] == "109"


@pytest.mark.parametrize("row,needle", [
    ("1,root,-5,21,-14,91,79", "mean_diameter_mm = -5"),
    ("1,root,5,2.5,-14,91,79", "count"),
    ("1,root,5,21,-14,91,95", "angle_deg = 95"),
    ("1,root,5,21,-14,-3,79", "distance_mm = -3"),
    ("1,root,5,21,-14,abc,79", "'abc' is not a number"),
])
def test_bad_traits_rows_name_row_and_column(row, needle):
    with pytest.raises(TraitsError) as e:
        parse_traits(HEADER + row + "\n", source="t.csv")
    assert "t.csv row 2 (level 1)" in str(e.value) and needle in str(e.value)


def test_missing_column_and_missing_stem():
    with pytest.raises(TraitsError, match="missing column.*angle_deg"):
        parse_traits("level,part,mean_diameter_mm,count,depth_mm,distance_mm\n0,stem,29,1,-84,\n")
    with pytest.raises(TraitsError, match="no stem row"):
        parse_traits("level,part,mean_diameter_mm,count,depth_mm,distance_mm,angle_deg\n1,root,5,2,10,50,40\n")


def test_capillary_roots_dropped_with_warning():
    with pytest.warns(UserWarning, match="capillary"):
        t = parse_traits(HEADER + "1,root,0.3,5,10,50,40\n2,root,2,3,20,50,40\n")
    assert [l.level for l in t.levels] == [2]


def test_perturbation_is_seeded():
    t = load_traits()
    a, b, c = perturbed(t, 7), perturbed(t, 7), perturbed(t, 8)
    assert a.key() == b.key() and a.key() != c.key()


# ---------------------------------------------------------------- stubble
def test_root_geometry_follows_table4():
    t = load_traits()
    p = StubbleParams()
    st = build_stubble(t, p)
    assert len(st.roots) == 73
    for lev in t.levels:
        r = next(r for r in st.roots if r.level == lev.level)
        rr = np.hypot(r.points[:, 0], r.points[:, 1])
        # lowest point (the tip) at the Table-4 distance, at the tip depth
        assert rr[-1] == pytest.approx(lev.distance, abs=1e-9)
        assert r.points[-1, 2] == pytest.approx(-p.tip_depth, abs=1e-12)
        assert r.points[:, 2].min() == pytest.approx(-p.tip_depth)
        # leaves at depth h with the angle θ to the stem axis
        assert r.points[0, 2] == pytest.approx(-lev.depth)
        assert math.acos(-r.tangents[0, 2]) == pytest.approx(lev.angle, abs=1e-9)
        # diameter d where it leaves the stem, taper·d at the tip; monotone descent
        assert 2 * r.radius[0] == pytest.approx(lev.diameter)
        assert 2 * r.radius[-1] == pytest.approx(p.taper * lev.diameter)
        assert np.all(np.diff(r.points[:, 2]) <= 1e-15)
        # centreline leaves the stem where l = l_exit
        j = np.searchsorted(r.arclength, r.l_exit)
        assert not st.stem.contains(r.points[j + 1:]).any()
        # the bend is a circular arc of the bend radius (when the root has a straight run)
        if r.segments["straight"] > 0:
            assert r.segments["arc_radius"] == pytest.approx(p.bend_radius)
    assert st.stem.bottom == pytest.approx(-0.051)  # 65 mm below the first level (14 mm above ground)


def test_stubble_bad_inputs():
    t = parse_traits(HEADER + "1,root,5,3,20,5,40\n")  # lowest point inside the stem start
    with pytest.raises(TraitsError, match="level 1: distance_mm = 5"):
        build_stubble(t)
    with pytest.raises(TraitsError, match="StubbleParams.taper"):
        build_stubble(load_traits(), StubbleParams(taper=0.0))
    wide = parse_traits(HEADER + "1,root,5,3,20,99,40\n")
    st = build_stubble(wide)
    with pytest.raises(TraitsError, match=r"level 1: roots reach r = 100\.\d\d mm, beyond the soil radius 100 mm"):
        check_in_soil(st, 0.1, 0.2, 0.002)
    with pytest.warns(UserWarning, match="clipped"):
        assert check_in_soil(st, 0.1, 0.2, 0.002, mode="clip")


def test_stagger_avoids_same_plane_roots():
    t = load_traits()
    a = build_stubble(t)
    b = build_stubble(t, StubbleParams(azimuth_mode="table"))
    assert a.clearance > b.clearance
    assert build_stubble(t).clearance == a.clearance  # deterministic


# ---------------------------------------------------------------- circumference
def test_slice_of_vertical_cylinder_is_its_circumference():
    t = parse_traits(HEADER + "1,root,4,1,60,30,0\n")  # vertical root at r = 30 mm
    st = build_stubble(t, StubbleParams(taper=1.0))
    c, d = circ.circumference_at(st, 0.1, n_around=256)
    assert c == pytest.approx(2 * math.pi * 0.002, rel=2 * (math.pi / 256) ** 2)
    assert d == pytest.approx(0.032, rel=1e-3)
    cn, dn = circ.normal_section_circumference(st, -0.1)
    assert cn == pytest.approx(2 * math.pi * 0.002) and dn == pytest.approx(0.03)


def test_slice_of_inclined_root_matches_ellipse():
    t = parse_traits(HEADER + "1,root,5,1,35.5,73,51.5\n")
    st = build_stubble(t, StubbleParams(bend_radius=2e-3))
    for depth in (0.06, 0.07):
        c, _ = circ.circumference_at(st, depth, n_around=128)
        e, elong, on_arc = circ.ellipse_estimate(st, -depth)
        assert not on_arc and elong == pytest.approx(1 / math.cos(math.radians(51.5)), rel=1e-6)
        assert c == pytest.approx(e, rel=2e-4)


def test_ramanujan_circle_and_flat_limit():
    assert circ.ramanujan_perimeter(1.0, 1.0) == pytest.approx(2 * math.pi)
    assert circ.ramanujan_perimeter(1.0, 1e-9) == pytest.approx(4.0, rel=1e-3)


def test_verification_case_D_passes(tmp_path):
    from verification import harness

    rows = harness.run_case("D1_effective_circumference", out_dir=tmp_path, quick=True)
    assert rows and all(r.status == "passed" for r in rows), [(r.quantity, r.measured, r.note) for r in rows]
    assert (tmp_path / "D1_circumference.png").is_file() and (tmp_path / "D1_circumference.csv").is_file()


# ---------------------------------------------------------------- mesh
@pytest.fixture(scope="module")
def small_mesh(tmp_path_factory):
    from geometry.mesh import CompositeParams, build

    cache = tmp_path_factory.mktemp("meshcache")
    p = CompositeParams(resolution="coarse", levels=(3, 6), max_roots_per_level=1, outer=True)
    return build(p, cache_dir=cache), p, cache


def test_mesh_arrays_contract(small_mesh):
    m, p, _ = small_mesh
    assert m.nodes.dtype == np.float64 and m.nodes.shape[1] == 3
    assert np.abs(m.nodes).max() < 0.5  # metres
    assert set(m.parts) == {"inner_soil", "outer_soil", "stem", "root_level_3", "root_level_6"}
    for name, (ct, conn) in m.parts.items():
        assert conn.dtype == np.int64 and conn.min() >= 0 and conn.max() < len(m.nodes)
        assert ct == ("hexahedron" if name == "outer_soil" else "tetra")
        assert len(conn) > 0
    assert set(m.cell_level["root_level_6"]) == {6} and set(m.cell_level["stem"]) == {0}
    # the stem of the full table (bottom 65 mm below level 1), whichever levels are kept
    assert m.nodes[np.unique(m.parts["stem"][1]), 2].min() == pytest.approx(-0.051, abs=2e-4)
    for fs in ("soil_bottom", "soil_top", "soil_side", "interface", "outer_bottom", "outer_sides", "outer_top"):
        ct, conn = m.face_sets[fs]
        assert len(conn) > 0 and ct in ("triangle", "quad")
    zb = m.nodes[m.node_sets["soil_bottom"], 2]
    assert np.allclose(zb, -0.2)
    xs = m.nodes[m.node_sets["outer_sides"]]
    assert np.allclose(np.max(np.abs(xs[:, :2]), axis=1), p.outer_half_width)
    # every node belongs to a part
    used = np.unique(np.concatenate([c.ravel() for _, c in m.parts.values()]))
    assert len(used) == len(m.nodes)
    q = m.quality["parts"]["inner_soil"]
    assert q["min_dihedral_deg"] > 1.0 and 0 < q["min_radius_ratio"] <= q["mean_radius_ratio"] <= 1.0


def test_interface_is_conformal(small_mesh):
    """Every stubble surface node below ground is a soil node (shared nodes, no duplicates)."""
    from geometry.mesh import _boundary_faces

    m, _, _ = small_mesh
    stub = np.vstack([m.parts[k][1] for k in m.parts if k == "stem" or k.startswith("root_level")])
    bnodes = np.unique(_boundary_faces(stub, "tetra"))
    below = bnodes[m.nodes[bnodes, 2] < -1e-9]
    soil = set(m.node_sets["inner_soil"].tolist())
    assert len(below) > 100 and all(int(n) in soil for n in below)
    # no two distinct nodes at the same place
    key = np.round(m.nodes / 1e-9).astype(np.int64)
    assert len(np.unique(key, axis=0)) == len(m.nodes)
    # the interface face set is made of faces of both the soil and the stubble
    inter = m.face_sets["interface"][1]
    assert np.isin(inter, m.node_sets["inner_soil"]).all() and np.isin(inter, bnodes).all()


def test_mesh_cache_and_meshio(small_mesh, tmp_path):
    from geometry.mesh import build

    m, p, cache = small_mesh
    m2 = build(p, cache_dir=cache)
    assert "from_cache" in m2.quality
    assert np.array_equal(m.nodes, m2.nodes)
    for k in m.parts:
        assert np.array_equal(m.parts[k][1], m2.parts[k][1])
    mm = m2.to_meshio()
    mm.write(tmp_path / "c.vtu")
    assert sum(len(c.data) for c in mm.cells) == m.quality["n_cells"]


def test_soil_only_mesh(tmp_path):
    from geometry.mesh import CompositeParams, build

    m = build(CompositeParams(resolution="coarse", stubble=False), cache_dir=tmp_path)
    assert set(m.parts) == {"inner_soil", "outer_soil"}
    assert 2000 < m.quality["n_inner_soil_nodes"] < 15000
    vol = 0.0
    X = m.nodes[m.parts["inner_soil"][1]]
    vol = np.abs(np.einsum("ij,ij->i", X[:, 1] - X[:, 0], np.cross(X[:, 2] - X[:, 0], X[:, 3] - X[:, 0]))).sum() / 6
    assert vol == pytest.approx(math.pi * 0.1 ** 2 * 0.2, rel=5e-3)  # polygonal cylinder


def test_mesh_bad_inputs(tmp_path):
    from geometry.mesh import CompositeParams, MeshError, build

    with pytest.raises(MeshError, match="min_size = 0.4 mm is not below the thinnest root radius 0.35 mm"):
        build(CompositeParams(resolution="default", levels=(7,), min_size=0.4e-3), cache_dir=tmp_path)
    with pytest.raises(MeshError, match="resolution"):
        build(CompositeParams(resolution="huge"), cache_dir=tmp_path)
    with pytest.raises(MeshError, match="root_size_factor = 1.5"):
        build(CompositeParams(root_size_factor=1.5), cache_dir=tmp_path)
    with pytest.raises(MeshError, match="levels"):
        build(CompositeParams(levels=(12,)), cache_dir=tmp_path)
    with pytest.raises(TraitsError, match="level 1: roots reach"):
        bad = tmp_path / "wide.csv"
        bad.write_text(HEADER + "1,root,5,3,20,99,40\n")
        build(CompositeParams(traits_path=str(bad)), cache_dir=tmp_path)


# ---------------------------------------------------------------- blade and tools
@pytest.fixture(scope="module")
def blade():
    p = BladeParams()
    return p, blade_surface(p)


def test_blade_surface_closed_with_analytic_volume(blade):
    p, s = blade
    w, t, H, hb, R = p.width, p.thickness, p.height, p.bevel_height, p.arc_radius
    a = w / 2
    int_e = R * w - (a * math.sqrt(R * R - a * a) + R * R * math.asin(a / R))
    vol = t * (H * w - int_e) - 0.5 * t * hb * w
    assert s.volume() == pytest.approx(vol, rel=2e-3)  # chordal arc: O((h/R)²)
    assert p.arc_radius == pytest.approx(0.130)


def test_blade_sdf_sign_and_gradient(blade):
    p, s = blade
    sdf = tool_sdf(s, spacing=2.0e-3, padding=6e-3)
    t = p.thickness
    pts = np.array([[0.0, -t / 2 - 3e-3, 0.03],     # 3 mm off the flat face
                    [0.0, t / 2 + 2e-3, 0.03],       # 2 mm off the back face
                    [0.01, 0.0, p.height + 4e-3],    # above the top
                    [0.0, 0.0, 0.03],                # inside, mid-thickness
                    [0.0, -t / 2, -3e-3]])           # below the edge centre
    g, n = sdf.distance(pts)
    exact = [3e-3, 2e-3, 4e-3, -t / 2, 3e-3]
    # the arc edge is a polygon of 3 mm chords: sagitta error h²/(8R) = 8.7e-6 m below the edge
    assert sdf.exact(pts) == pytest.approx(exact, abs=(3e-3) ** 2 / (8 * p.arc_radius))
    # trilinear interpolation is exact for a planar distance; mid-thickness is the medial kink
    assert g[[0, 1, 2, 4]] == pytest.approx([exact[i] for i in (0, 1, 2, 4)], abs=5e-5)
    assert -t / 2 <= g[3] <= -t / 2 + 0.5 * 2.0e-3
    # central differences on a 2 mm grid feel the blade's edges 2.5 mm away: O(h) normal error
    assert n[0] == pytest.approx([0, -1, 0], abs=1e-2)
    assert n[1] == pytest.approx([0, 1, 0], abs=1e-2)
    assert n[2] == pytest.approx([0, 0, 1], abs=1e-2)
    assert n[4] == pytest.approx([0, 0, -1], abs=0.05)
    # sign agrees with the analytic solid on random points away from the surface
    rng = np.random.default_rng(3)
    X = rng.uniform([-0.055, -0.006, -0.01], [0.055, 0.006, 0.065], (3000, 3))
    ge = sdf.exact(X)
    far = np.abs(ge) > 2e-4
    assert np.array_equal(ge[far] < 0, p.contains(X[far]))
    gi, _ = sdf.distance(X)
    err = np.abs(gi - ge)
    # trilinear interpolation is exact where the distance is planar and errs near the medial
    # surfaces (slope kinks): bounded by h/2 there; near the arc edge O(h²/R); half the points < 1 µm
    assert err.max() < 0.5 * 2.0e-3 and np.median(err) < 1e-6


def test_load_tool_cube_and_open_surface(tmp_path):
    import meshio

    V = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float) * 0.02
    hexa = np.array([[0, 4, 6, 2, 1, 5, 7, 3]])
    quads = [[0, 2, 6, 4], [1, 5, 7, 3], [0, 4, 5, 1], [2, 3, 7, 6], [0, 1, 3, 2], [4, 6, 7, 5]]
    T = np.array([[q[0], q[1], q[2]] for q in quads] + [[q[0], q[2], q[3]] for q in quads])
    meshio.write(tmp_path / "cube.stl", meshio.Mesh(V * 1e3, [("triangle", T)]))
    s = load_tool(tmp_path / "cube.stl", scale=1e-3)
    assert s.volume() == pytest.approx(0.02 ** 3, rel=1e-9)
    sdf = tool_sdf(s, spacing=2e-3, padding=4e-3)
    g, n = sdf.distance(np.array([[0.01, 0.01, 0.01], [0.01, 0.01, 0.023]]))
    assert g == pytest.approx([-0.01, 0.003], abs=1e-9)
    assert n[1] == pytest.approx([0, 0, 1], abs=1e-9)
    meshio.write(tmp_path / "open.stl", meshio.Mesh(V, [("triangle", T[:-1])]))
    with pytest.raises(ToolError, match="not closed"):
        load_tool(tmp_path / "open.stl")
    with pytest.raises(ToolError, match="does not exist"):
        load_tool(tmp_path / "none.stl")
    del hexa


def test_blade_bad_params():
    with pytest.raises(ToolError, match="BladeParams.bevel_deg = 2"):
        BladeParams(bevel_deg=2).validate()


# ---------------------------------------------------------------- CLI
def test_cli_circumference_and_mesh(tmp_path, capsys, monkeypatch):
    from spgfem.cli import main

    assert main(["circumference", "--out", str(tmp_path / "c"), "--depths", "40", "50", "60"]) == 0
    txt = (tmp_path / "c" / "circumference.csv").read_text().splitlines()
    assert txt[1].startswith("depth_mm,C_mm,d_b1_mm,Ce_D200_mm,Ce_D100_mm") and len(txt) == 5
    assert (tmp_path / "c" / "circumference.png").is_file()
    assert main(["mesh", "soil-only", "--resolution", "coarse", "--out", str(tmp_path / "m"),
                 "--cache-dir", str(tmp_path / "cache")]) == 0
    assert (tmp_path / "m" / "soil-only_coarse.vtu").is_file()
    out = capsys.readouterr().out
    assert "inner_soil" in out and "outer_soil" in out
    bad = tmp_path / "bad.csv"
    bad.write_text("level,part\n0,stem\n")
    assert main(["circumference", "--traits", str(bad)]) == 2
    assert "missing column" in capsys.readouterr().err


def test_meshed_root_surface_matches_centreline_model(small_mesh):
    """The gmsh lofts are the tubes of geometry.stubble: slicing the meshed interface at 100 mm
    depth (roots separate, below the stem) gives the tube slice, less the inscribed-polygon deficit
    of a surface mesh of size h on a radius ρ, ≈ (h/ρ)²/24 per root."""
    from geometry.mesh import make_stubble

    m, p, _ = small_mesh
    st = make_stubble(p)
    tri = m.face_sets["interface"][1]
    a, b = circ.slice_triangles(m.nodes, tri, -0.1)
    c_mesh = float(np.linalg.norm(b - a, axis=1).sum())
    c_tube, _ = circ.circumference_at(st, 0.1, n_around=256)
    sizes = m.quality["timings_s"]["size_fields"]
    num = den = 0.0
    for r in st.roots:
        rho = float(np.interp(-0.1, r.points[::-1, 2], r.radius[::-1]))
        h = sizes[f"level_{r.level}_surface_size_mm"] * 1e-3
        num += rho * (h / rho) ** 2 / 24
        den += rho
    deficit = num / den
    assert 1 - 2 * deficit - 2e-3 < c_mesh / c_tube < 1 + 2e-3, (c_mesh, c_tube, deficit)


def test_root_leaving_the_soil_is_refused_or_clipped(tmp_path):
    from geometry.mesh import CompositeParams, build

    wide = tmp_path / "wide.csv"
    wide.write_text(HEADER + "1,root,4,1,20,99,60\n")
    with pytest.raises(TraitsError, match=r"level 1: roots reach r = 100\.\d\d mm.*outside_soil='clip'"):
        build(CompositeParams(resolution="coarse", traits_path=str(wide), outer=False), cache_dir=tmp_path)
    with pytest.warns(UserWarning, match="clipped"):
        m = build(CompositeParams(resolution="coarse", traits_path=str(wide), outer=False, outside_soil="clip"),
                  cache_dir=tmp_path)
    X = m.nodes[np.unique(m.parts["root_level_1"][1])]
    assert np.hypot(X[:, 0], X[:, 1]).max() == pytest.approx(0.1, abs=1e-9)


def test_mesh_is_reproducible_single_threaded(tmp_path):
    from geometry.mesh import CompositeParams, build

    p = CompositeParams(resolution="coarse", levels=(6,), max_roots_per_level=1, outer=False)
    a, b = build(p, use_cache=False), build(p, use_cache=False)
    assert np.array_equal(a.nodes, b.nodes)
    assert all(np.array_equal(a.parts[k][1], b.parts[k][1]) for k in a.parts)


def test_gmsh_crash_becomes_mesh_error(tmp_path, monkeypatch):
    import os

    import geometry.mesh as gm

    monkeypatch.setattr(gm, "_mesh_with_gmsh", lambda params, stubble: os._exit(6))
    with pytest.raises(gm.MeshError, match="gmsh crashed while meshing \\(child exit code 6\\)"):
        gm.build(gm.CompositeParams(resolution="coarse", stubble=False), cache_dir=tmp_path)

    def fail(params, stubble):
        raise gm.MeshError("gmsh 3D meshing failed (Invalid boundary mesh)")
    monkeypatch.setattr(gm, "_mesh_with_gmsh", fail)
    with pytest.raises(gm.MeshError, match="Invalid boundary mesh"):
        gm.build(gm.CompositeParams(resolution="coarse", stubble=False), cache_dir=tmp_path)


def test_segmented_root_sizes_mesh_fewer_nodes_and_stay_conformal(tmp_path):
    """root_size_segments = 3: each third of a root is sized by its own thinnest radius instead of
    the level's tip radius — fewer nodes, the same conformal interface."""
    from geometry.mesh import CompositeParams, _boundary_faces, build

    base = dict(resolution="coarse", levels=(3,), max_roots_per_level=2, outer=False)
    one = build(CompositeParams(**base), cache_dir=tmp_path)
    three = build(CompositeParams(**base, root_size_segments=3), cache_dir=tmp_path)
    assert len(three.nodes) < 0.95 * len(one.nodes)  # measured 6 719 vs 7 692 (the stem and soil dominate here)
    stub = np.vstack([three.parts[k][1] for k in three.parts if k == "stem" or k.startswith("root_level")])
    bnodes = np.unique(_boundary_faces(stub, "tetra"))
    below = bnodes[three.nodes[bnodes, 2] < -1e-9]
    assert np.isin(below, three.node_sets["inner_soil"]).all()
    with pytest.raises(Exception, match="root_size_segments"):
        build(CompositeParams(**base, root_size_segments=0), cache_dir=tmp_path)
