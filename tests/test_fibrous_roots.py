"""geometry.fibrous_roots: the random fibrous root generator (reproducible, inside the box, disjoint)
and the conformal box + roots mesh (soil and roots share the interface nodes)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from geometry import fibrous_roots as fr


def test_generator_is_reproducible_and_seeded():
    a = fr.generate(fr.FibrousRootParams(seed=3))
    b = fr.generate(fr.FibrousRootParams(seed=3))
    c = fr.generate(fr.FibrousRootParams(seed=4))
    assert [r.to_dict() for r in a] == [r.to_dict() for r in b]
    assert [r.to_dict() for r in a] != [r.to_dict() for r in c]


def test_generator_respects_ranges_box_and_gaps():
    p = fr.FibrousRootParams(count=12, seed=7)
    roots = fr.generate(p)
    assert len(roots) == 12
    lo, hi = np.array(p.box_lower), np.array(p.box_upper)
    for r in roots:
        assert p.length_min <= r.length <= p.length_max
        assert p.diameter_min <= r.diameter <= p.diameter_max
        assert np.linalg.norm(r.direction) == pytest.approx(1.0)
        assert r.direction[2] < 0                                    # downward from the crown
        tilt = math.acos(-r.direction[2])
        assert p.tilt_min - 1e-12 <= tilt <= p.tilt_max + 1e-12
        for q in (np.array(r.start), r.end):
            assert np.all(q >= lo + r.radius + p.clearance - 1e-12) and np.all(q <= hi - r.radius - p.clearance + 1e-12)
    for i in range(len(roots)):
        for j in range(i):
            a, b = roots[i], roots[j]
            dist = fr._segment_distance(np.array(a.start), a.end, np.array(b.start), b.end)
            assert dist >= a.radius + b.radius + p.min_gap - 1e-12


def test_diameter_distribution_median():
    roots = fr.generate(fr.FibrousRootParams(count=200, seed=1, diameter_min=0.1e-3, diameter_max=10e-3,
                                             length_mean=30e-3, length_min=10e-3, length_sd=5e-3,
                                             crown_radius=100e-3, min_gap=0.0))
    d = np.array([r.diameter for r in roots])
    assert np.median(d) == pytest.approx(1.5e-3, rel=0.1)


def test_segment_distance():
    d = fr._segment_distance(np.zeros(3), np.array([1.0, 0, 0]), np.array([0.5, 1.0, 0]), np.array([0.5, 2.0, 0]))
    assert d == pytest.approx(1.0)
    d = fr._segment_distance(np.zeros(3), np.array([1.0, 0, 0]), np.array([0.5, -1.0, 1.0]), np.array([0.5, 1.0, 1.0]))
    assert d == pytest.approx(1.0)


@pytest.mark.parametrize("kw,match", [(dict(count=0), "count"), (dict(diameter_median=0.0), "diameter_median"),
                                      (dict(tilt_max=2.0), "tilt_max"), (dict(length_max=1e-3), "length_max")])
def test_generator_refuses_bad_parameters(kw, match):
    with pytest.raises(fr.RootGenerationError, match=match):
        fr.generate(fr.FibrousRootParams(**kw))


def test_generator_reports_unplaceable_roots():
    with pytest.raises(fr.RootGenerationError, match="could not be placed"):
        fr.generate(fr.FibrousRootParams(count=3, length_min=0.3, length_max=0.4, length_mean=0.35, max_tries=50))


def test_crossing_roots():
    roots = [fr.StraightRoot((-0.01, 0, -0.01), (1.0, 0, 0), 0.02, 1e-3),
             fr.StraightRoot((0.01, 0, -0.01), (1.0, 0, 0), 0.02, 1e-3)]
    assert fr.crossing_roots(roots, (0, 0, 0), (1, 0, 0)) == [0]
    assert fr.crossing_angle(roots[0], (1, 0, 0)) == pytest.approx(0.0)


def test_box_mesh_shares_interface_nodes():
    roots = [fr.StraightRoot((0.0, 0.0, 0.005), (0.0, 0.0, -1.0), 0.025, 4e-3)]
    m = fr.mesh_box_with_roots((-0.03, -0.03, -0.04), (0.03, 0.03, 0.0), roots, soil_size=0.02,
                               root_size_factor=1.0, growth=1.0)
    assert len(m.soil) and len(m.roots)
    inter = m.node_sets["interface"]
    assert inter.size > 0
    # interface nodes lie on the root's lateral surface (r = d/2) or its tip face (z = −20 mm)
    X = m.nodes[inter]
    r = np.hypot(X[:, 0], X[:, 1])
    on_side = np.abs(r - 2e-3) < 1e-4
    on_tip = np.abs(X[:, 2] + 0.02) < 1e-6
    assert np.all(on_side | on_tip)
    assert "root_0_outside" in m.node_sets and np.all(m.nodes[m.node_sets["root_0_outside"], 2] > 0)
    assert m.quality["min_soil_tet_volume"] > 0 and m.quality["min_root_tet_volume"] > 0
    # the soil box volume is recovered by soil + embedded root
    vs = fr._tet_volume(m.nodes, m.soil).sum()
    assert vs == pytest.approx(0.06 * 0.06 * 0.04 - math.pi * 2e-3 ** 2 * 0.02, rel=0.01)


def test_geometry_does_not_import_spgfem():
    import ast
    import inspect

    tree = ast.parse(inspect.getsource(fr))
    names = [a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
    names += [n.module or "" for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)]
    assert not any(x.startswith("spgfem") for x in names)
