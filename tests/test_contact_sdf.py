"""Signed distance fields: analytic grids, triangle surfaces (winding-number sign), validation."""
import numpy as np
import pytest

from spgfem.contact import box_sdf, cylinder_sdf, plane_sdf, sdf_from_mesh_file, sdf_from_triangles, sphere_sdf
from spgfem.contact.sdf import FAR, SDFGrid
from spgfem.errors import UserError


def box_surface(lo, hi):
    """The 12 outward-oriented triangles of an axis-aligned box."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    V = np.array([[x, y, z] for z in (lo[2], hi[2]) for y in (lo[1], hi[1]) for x in (lo[0], hi[0])])
    quads = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
    T = []
    for a, b, c, d in quads:
        T += [(a, b, c), (a, c, d)]
    return V, np.array(T)


def icosphere(radius, level):
    t = (1 + 5 ** 0.5) / 2
    V = [[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t], [0, -1, -t], [0, 1, -t],
         [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]]
    F = [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4], [11, 10, 2],
         [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5], [2, 4, 11],
         [6, 2, 10], [8, 6, 7], [9, 8, 1]]
    V = [np.array(v, float) / np.linalg.norm(v) for v in V]
    for _ in range(level):
        cache, F2 = {}, []

        def mid(a, b):
            key = (min(a, b), max(a, b))
            if key not in cache:
                v = V[a] + V[b]
                V.append(v / np.linalg.norm(v))
                cache[key] = len(V) - 1
            return cache[key]

        for a, b, c in F:
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            F2 += [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
        F = F2
    return np.array(V) * radius, np.array(F)


def test_box_sdf_values_and_normals():
    g = box_sdf((0, 0, 0), (1, 2, 3), 0.1)
    p = np.array([[0.5, 1.0, 1.5], [1.2, 1.0, 1.5], [0.5, 1.0, 3.05], [0.5, 0.05, 1.5]])
    phi, n = g.query(p)
    np.testing.assert_allclose(phi, [-0.5, 0.2, 0.05, -0.05], atol=1e-12)
    np.testing.assert_allclose(n[1], [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(n[2], [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(n[3], [0, -1, 0], atol=1e-12)
    far, nf = g.query(np.array([[10.0, 0, 0]]))
    assert far[0] == FAR and not nf.any()


def test_sphere_sdf_interpolation_error_is_second_order():
    """Trilinear interpolation of |p − c| − R errs by O(h²/R) near the surface: the error of the
    shell |φ| < 2h falls ≥ 3.5× when h halves."""
    rng = np.random.default_rng(0)
    errs = []
    R = 0.5
    for h in (0.05, 0.025):
        g = sphere_sdf((0, 0, 0), R, h)
        d = rng.normal(size=(4000, 3))
        d /= np.linalg.norm(d, axis=1)[:, None]
        r = R + rng.uniform(-2 * h, 2 * h, 4000)
        phi, n = g.query(d * r[:, None])
        errs.append(np.abs(phi - (r - R)).max())
        assert np.abs(np.einsum("ij,ij->i", n, d) - 1).max() < 0.01
    assert errs[1] < 0.15 * 0.05 ** 2 / R * 4
    assert errs[0] / errs[1] > 3.5


def test_cylinder_and_plane():
    g = cylinder_sdf((0, 0, 0), (0, 0, 1), 0.2, 1.0, 0.02)
    phi, n = g.query(np.array([[0.0, 0.0, 0.5], [0.25, 0.0, 0.5], [0.0, 0.0, 1.04]]))
    np.testing.assert_allclose(phi, [-0.2, 0.05, 0.04], atol=2e-3)
    np.testing.assert_allclose(n[1], [1, 0, 0], atol=1e-6)
    pl = plane_sdf((0, 0, 0), (0, 0, 2.0), (-1, -1, -1), (1, 1, 1), 0.25)
    phi, n = pl.query(np.array([[0.3, -0.2, 0.37], [0.1, 0.1, -0.5]]))
    np.testing.assert_allclose(phi, [0.37, -0.5], atol=1e-12)
    np.testing.assert_allclose(n, [[0, 0, 1], [0, 0, 1]], atol=1e-12)


def test_triangle_box_equals_analytic_box_and_is_orientation_independent():
    lo, hi = (0.0, 0.0, 0.0), (1.0, 0.5, 0.25)
    V, T = box_surface(lo, hi)
    ref = box_sdf(lo, hi, 0.05, margin=0.15)
    tri = sdf_from_triangles(V, T, 0.05, margin=0.15)
    assert tri.values.shape == ref.values.shape
    np.testing.assert_allclose(tri.values, ref.values, atol=1e-12)
    flipped = sdf_from_triangles(V, T[:, ::-1], 0.05, margin=0.15)
    np.testing.assert_allclose(flipped.values, ref.values, atol=1e-12)


def test_triangle_sphere_accuracy():
    """Icosphere (level 3, 1280 triangles) vs the exact sphere: the samples differ by at most the
    chordal error of the facets, R(1 − cos θ) with θ the largest vertex-to-centroid angle."""
    R = 0.3
    V, T = icosphere(R, 3)
    g = sdf_from_triangles(V, T, 0.03)
    axes = [g.origin[k] + g.spacing[k] * np.arange(g.shape[k]) for k in range(3)]
    P = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    exact = np.linalg.norm(P, axis=1) - R
    cen = V[T].mean(axis=1)
    cosang = np.einsum("ij,ij->i", V[T[:, 0]], cen) / (R * np.linalg.norm(cen, axis=1))
    chord = R * (1 - cosang.min())
    assert np.abs(g.values.ravel() - exact).max() <= chord * 1.01
    assert np.all(np.sign(g.values.ravel()[np.abs(exact) > chord]) == np.sign(exact[np.abs(exact) > chord]))


def test_mesh_file_roundtrip(tmp_path):
    import meshio

    V, T = box_surface((0, 0, 0), (0.4, 0.4, 0.4))
    path = tmp_path / "box.stl"
    meshio.write(path, meshio.Mesh(V * 1000.0, [("triangle", T)]), binary=True)  # mm
    g = sdf_from_mesh_file(path, 0.05, scale=1e-3)
    phi, _ = g.query(np.array([[0.2, 0.2, 0.2], [0.5, 0.2, 0.2]]))
    np.testing.assert_allclose(phi, [-0.2, 0.1], atol=1e-9)


def test_bad_inputs():
    V, T = box_surface((0, 0, 0), (1, 1, 1))
    with pytest.raises(UserError, match="not closed"):
        sdf_from_triangles(V, T[:-1], 0.1)
    with pytest.raises(UserError, match="radius"):
        sphere_sdf((0, 0, 0), -1.0, 0.1)
    with pytest.raises(UserError, match="boundary cuts the tool"):
        SDFGrid((0, 0, 0), 0.1, -np.ones((3, 3, 3)))
    with pytest.raises(UserError, match="spacing"):
        SDFGrid((0, 0, 0), -0.1, np.ones((3, 3, 3)))
    with pytest.raises(UserError, match="3 samples"):
        SDFGrid((0, 0, 0), 0.1, -np.ones((2, 3, 3)), check_boundary=False)
    with pytest.raises(UserError, match="upper"):
        box_sdf((0, 0, 0), (1, -1, 1), 0.1)


def test_narrow_band_equals_exact_within_the_band():
    """Narrow band + ray parity vs the exact all-pairs construction: identical within the band,
    |φ| = band beyond it, same sign everywhere (box and icosphere, both orientations)."""
    for V, T in (box_surface((0.0, 0.0, 0.0), (0.3, 0.2, 0.1)), icosphere(0.1, 2)):
        for tri in (T, T[:, ::-1]):
            ex = sdf_from_triangles(V, tri, 0.01, band=np.inf).values
            band = 0.025
            nb = sdf_from_triangles(V, tri, 0.01, band=band).values
            near = np.abs(ex) < band
            np.testing.assert_allclose(nb[near], ex[near], atol=1e-14)
            np.testing.assert_allclose(np.abs(nb[~near]), band, atol=1e-14)
            off = np.abs(ex) > 1e-12  # samples ON the surface (φ = ±1e-17) may take either sign
            assert np.all(np.sign(nb[off]) == np.sign(ex[off]))
    with pytest.raises(UserError, match="band"):
        sdf_from_triangles(V, T, 0.01, band=-1.0)
