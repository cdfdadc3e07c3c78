"""Random fibrous root systems and the soil box that embeds them (gmsh OpenCASCADE), as numpy arrays.

A fibrous root system (wheat, the wheat-root-soil-DEM-calibration paper's WRSC samples: many thin
roots leaving the crown of the stubble) is modelled as ``count`` straight cylindrical roots:

    root i:  start s_i = crown + ρ_i (cos β_i, sin β_i, 0),    ρ_i = crown_radius·√U,  β_i ~ U[0, 2π)
             direction a_i = (sin θ_i cos ψ_i, sin θ_i sin ψ_i, −cos θ_i)   (downward, tilt θ from −z)
             cos θ_i ~ U[cos θ_max, cos θ_min],  ψ_i ~ U[0, 2π)            (uniform over the cone band)
             length L_i ~ Normal(length_mean, length_sd) truncated to [length_min, length_max]
             diameter d_i ~ LogNormal(ln diameter_median, diameter_sigma) truncated to [d_min, d_max]

drawn from ``numpy.random.default_rng(seed)`` in a fixed order (reproducible: the same parameters
give the same roots, tested). A draw is rejected and redrawn (up to ``max_tries`` per root) when the
root leaves the box (with ``clearance``) or comes closer than ``min_gap`` (surface to surface) to an
earlier root — the mesher needs disjoint roots. :func:`generate` raises :class:`RootGenerationError`
when a root cannot be placed.

:func:`mesh_box_with_roots` meshes an axis-aligned soil box with such roots (or any straight roots,
e.g. the single pull-out root of :mod:`spgfem.lab.pullout`) the way :mod:`geometry.mesh` meshes the
maize stubble with its soil: ``occ.fragment`` of the box with the root cylinders makes the
interface conformal, so the soil tetrahedra and the root tetrahedra SHARE the interface nodes
(tested). A root may stick out of the box (the pulled end of a pull-out root): the part outside is
meshed as root too. Mesh size (gmsh background fields, as :mod:`geometry.mesh`): per root a
Distance field to its axis (a free line) and a Threshold h = h_r within the root radius rising
with slope ``growth`` to ``soil_size``; h_r = min(root_size_factor · d/2, root_size_max).
(A Distance field to the root SURFACES was measured 1000× slower to evaluate: 595 s for 8 roots.)

This module does not import spgfem (the geometry layer stays solver-free).
"""
from __future__ import annotations

import math
import time
import dataclasses
from dataclasses import asdict, dataclass, field

import numpy as np

MM = 1e-3


class RootGenerationError(ValueError):
    """A parameter of the root generator is out of range, or a root cannot be placed."""


@dataclass(frozen=True)
class StraightRoot:
    """One straight cylindrical root: from ``start`` (3,) along the unit ``direction`` for ``length``
    (m), diameter ``diameter`` (m)."""

    start: tuple
    direction: tuple
    length: float
    diameter: float

    @property
    def end(self) -> np.ndarray:
        return np.asarray(self.start, float) + self.length * np.asarray(self.direction, float)

    @property
    def radius(self) -> float:
        return 0.5 * self.diameter

    @property
    def area(self) -> float:
        return math.pi * self.diameter ** 2 / 4.0

    def to_dict(self) -> dict:
        return {"start": [float(v) for v in self.start], "direction": [float(v) for v in self.direction],
                "length": float(self.length), "diameter": float(self.diameter)}


@dataclass(frozen=True)
class FibrousRootParams:
    """Parameters of the random fibrous root system (SI; angles in rad). Defaults: a coarse wheat-like
    system in the 250 × 250 × 200 mm WRSC box (top face z = 0, crown 10 mm below the surface)."""

    count: int = 8
    length_mean: float = 100.0 * MM
    length_sd: float = 25.0 * MM
    length_min: float = 40.0 * MM
    length_max: float = 160.0 * MM
    diameter_median: float = 1.5 * MM
    diameter_sigma: float = 0.25
    diameter_min: float = 1.0 * MM
    diameter_max: float = 2.5 * MM
    crown: tuple = (0.0, 0.0, -10.0 * MM)
    crown_radius: float = 15.0 * MM
    tilt_min: float = math.radians(15.0)
    tilt_max: float = math.radians(60.0)
    box_lower: tuple = (-125.0 * MM, -125.0 * MM, -200.0 * MM)
    box_upper: tuple = (125.0 * MM, 125.0 * MM, 0.0)
    clearance: float = 3.0 * MM
    min_gap: float = 1.0 * MM
    seed: int = 1
    max_tries: int = 2000

    def validate(self) -> "FibrousRootParams":
        def bad(name, value, rng):
            raise RootGenerationError(f"FibrousRootParams.{name} = {value!r} is outside the allowed range {rng}")

        if not (isinstance(self.count, (int, np.integer)) and 1 <= self.count <= 500):
            bad("count", self.count, "[1, 500] (an integer)")
        for name in ("length_mean", "length_min", "diameter_median", "diameter_min", "crown_radius"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0 if name != "crown_radius" else math.isfinite(v) and v >= 0):
                bad(name, v, "(0, inf) m" if name != "crown_radius" else "[0, inf) m")
        if not (self.length_sd >= 0 and math.isfinite(self.length_sd)):
            bad("length_sd", self.length_sd, "[0, inf) m")
        if not (self.length_max >= self.length_min):
            bad("length_max", self.length_max, f"[length_min = {self.length_min:g}, inf) m")
        if not (self.diameter_max >= self.diameter_min):
            bad("diameter_max", self.diameter_max, f"[diameter_min = {self.diameter_min:g}, inf) m")
        if not (self.diameter_sigma >= 0 and math.isfinite(self.diameter_sigma)):
            bad("diameter_sigma", self.diameter_sigma, "[0, inf)")
        if not (0 <= self.tilt_min <= self.tilt_max < math.pi / 2):
            bad("tilt_max", self.tilt_max, f"[tilt_min = {self.tilt_min:g}, π/2) rad (tilt_min ≥ 0)")
        lo, hi = np.asarray(self.box_lower, float), np.asarray(self.box_upper, float)
        if lo.shape != (3,) or hi.shape != (3,) or not np.all(hi > lo):
            bad("box_upper", self.box_upper, f"> box_lower = {self.box_lower} component-wise (m)")
        if not (self.clearance >= 0 and self.min_gap >= 0):
            bad("clearance", (self.clearance, self.min_gap), "clearance, min_gap ≥ 0 m")
        if not (int(self.max_tries) >= 1):
            bad("max_tries", self.max_tries, "[1, inf)")
        return self


def _segment_distance(p1, q1, p2, q2) -> float:
    """Shortest distance between segments [p1, q1] and [p2, q2] (m) (Ericson, Real-Time Collision
    Detection, §5.1.9)."""
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a, e, f = d1 @ d1, d2 @ d2, d2 @ r
    c = d1 @ r
    b = d1 @ d2
    den = a * e - b * b
    s = np.clip((b * f - c * e) / den, 0.0, 1.0) if den > 1e-30 else 0.0
    t = (b * s + f) / e
    if t < 0.0:
        t, s = 0.0, np.clip(-c / a, 0.0, 1.0)
    elif t > 1.0:
        t, s = 1.0, np.clip((b - c) / a, 0.0, 1.0)
    return float(np.linalg.norm(p1 + d1 * s - (p2 + d2 * t)))


def _inside_box(root: StraightRoot, lo, hi, clearance) -> bool:
    r = root.radius + clearance
    for p in (np.asarray(root.start, float), root.end):
        if np.any(p < lo + r) or np.any(p > hi - r):
            return False
    return True


def generate(params: FibrousRootParams | None = None, **overrides) -> list[StraightRoot]:
    """The roots of ``params`` (module docstring); reproducible for a given seed."""
    from dataclasses import replace

    params = replace(params or FibrousRootParams(), **overrides) if overrides else (params or FibrousRootParams())
    params.validate()
    rng = np.random.default_rng(int(params.seed))
    lo, hi = np.asarray(params.box_lower, float), np.asarray(params.box_upper, float)
    crown = np.asarray(params.crown, float)
    roots: list[StraightRoot] = []
    ct_lo, ct_hi = math.cos(params.tilt_max), math.cos(params.tilt_min)
    mu = math.log(params.diameter_median)
    for i in range(int(params.count)):
        for _ in range(int(params.max_tries)):
            rho = params.crown_radius * math.sqrt(rng.random())
            beta = 2 * math.pi * rng.random()
            ct = ct_lo + (ct_hi - ct_lo) * rng.random()
            st = math.sqrt(max(0.0, 1.0 - ct * ct))
            psi = 2 * math.pi * rng.random()
            L = float(np.clip(rng.normal(params.length_mean, params.length_sd), params.length_min, params.length_max))
            d = float(np.clip(math.exp(rng.normal(mu, params.diameter_sigma)), params.diameter_min,
                              params.diameter_max))
            start = crown + np.array([rho * math.cos(beta), rho * math.sin(beta), 0.0])
            a = np.array([st * math.cos(psi), st * math.sin(psi), -ct])
            cand = StraightRoot(tuple(start.tolist()), tuple(a.tolist()), L, d)
            if not _inside_box(cand, lo, hi, params.clearance):
                continue
            ok = all(_segment_distance(np.asarray(cand.start), cand.end, np.asarray(o.start), o.end)
                     >= cand.radius + o.radius + params.min_gap for o in roots)
            if ok:
                roots.append(cand)
                break
        else:
            raise RootGenerationError(f"fibrous roots: root {i + 1} of {params.count} could not be placed in "
                                      f"{params.max_tries} draws (inside the box with clearance "
                                      f"{params.clearance / MM:g} mm, {params.min_gap / MM:g} mm from the others): "
                                      "lower count or length_max, raise crown_radius")
    return roots


def crossing_roots(roots, point, normal) -> list[int]:
    """Indices of the roots that cross the plane through ``point`` with unit ``normal``."""
    p0, n = np.asarray(point, float), np.asarray(normal, float)
    out = []
    for i, r in enumerate(roots):
        a = (np.asarray(r.start, float) - p0) @ n
        b = (r.end - p0) @ n
        if a * b < 0:
            out.append(i)
    return out


def crossing_angle(root: StraightRoot, normal) -> float:
    """Angle (rad) between the root axis and the plane normal ``normal`` (0 = perpendicular to the plane)."""
    n = np.asarray(normal, float)
    c = abs(float(np.asarray(root.direction, float) @ n)) / float(np.linalg.norm(n))
    return math.acos(min(1.0, c))


# ---------------------------------------------------------------------------------------------------
@dataclass
class BoxRootMesh:
    """The meshed soil box with roots (SI).

    nodes (n, 3); soil (n_s, 4) tetrahedra; roots (n_r, 4) tetrahedra; root_of_cell (n_r,) the root
    index of every root tetrahedron; node_sets: ``x_min`` … ``z_max`` (nodes on the soil box faces,
    shared root nodes on the faces included), ``soil``, ``roots``, ``interface`` (nodes in both),
    ``root_<i>`` (nodes of root i), ``root_<i>_outside`` (its nodes outside the box, if any);
    quality: counts, timings, minimum volumes.
    """

    nodes: np.ndarray
    soil: np.ndarray
    roots: np.ndarray
    root_of_cell: np.ndarray
    node_sets: dict
    quality: dict = field(default_factory=dict)


def _tet_volume(X, T):
    a, b, c = (X[T[:, k]] - X[T[:, 0]] for k in (1, 2, 3))
    return np.einsum("ij,ij->i", a, np.cross(b, c)) / 6.0


def _check_sizes(where, soil_size, growth, root_size_factor, root_size_max):
    if not (soil_size > 0 and growth > 0 and root_size_factor > 0 and root_size_max > 0):
        raise RootGenerationError(f"{where}: soil_size, growth, root_size_factor, root_size_max must be > 0")


VOLUME_TOLERANCE = 0.01   # preserve_volume: accept a meshed root volume within 1 % of the exact one
VOLUME_PASSES = 4         # preserve_volume: at most this many meshings


def _mesh_fragment(name, make_geometry, axes, radii, soil_size, root_size_factor, root_size_max, growth,
                   min_size, seed, threads, algorithm3d, verbose, preserve_volume=False):
    """The gmsh part shared by :func:`mesh_box_with_roots` and :func:`mesh_cylinder_with_roots`.

    ``make_geometry(occ, scales)`` builds the OCC solids, root i with radius ``scales[i]`` · r_i,
    and returns (soil volume tags, [root i's volume tags]) after ``occ.fragment`` (conformal
    interfaces). ``axes``: per root the segment (a, b) of its axis that carries the size field;
    ``radii``: the root radii. Size fields (as geometry.mesh does for the stubble): per root a
    Distance field to its axis (a free line, not part of any volume; its 1-D nodes are dropped), and
    a Threshold h = h_r for distance ≤ r, rising to soil_size at r + (soil_size − h_r)/growth.

    A tetrahedral mesh of a cylinder is inscribed in it: with h_r = r (six to seven surface edges
    around the circumference) its section is 12–13 % below π r², and so is the root's strength
    SIGY·A. ``preserve_volume`` meshes again with each root's radius scaled by
    s_i ← s_i · √(V_i / V_mesh,i) (V_i the exact OCC volume of root i at its nominal radius, V_mesh,i
    the sum of its tetrahedra) until every root is within ``VOLUME_TOLERANCE`` (at most
    ``VOLUME_PASSES`` meshings; the element size h_r on a root keeps its nominal radius, the size
    field's distance threshold follows the scaled one). The meshed root then has the nominal section
    on average (its surface is a polygon of equal area, not an inscribed one). A root still outside
    the tolerance after the last pass is reported (``within_tolerance`` False) and warned about.

    Returns (X, soil tets, [root i's tets], h_root, mesh seconds, volume report): only the nodes of
    3-D cells kept, every tetrahedron of positive volume; the report lists per root the exact
    volume, the meshed volume / exact volume and the radius scale used, and the number of passes.
    """
    h_root = [min(root_size_factor * r, root_size_max) for r in radii]
    hmin = float(min_size) if min_size is not None else (0.4 * min(h_root) if h_root else 0.4 * soil_size)
    scales = [1.0] * len(radii)
    exact = None
    t_total = 0.0
    for n_pass in range(1, (VOLUME_PASSES if preserve_volume and radii else 1) + 1):
        X, soil, rts, t_mesh, vol_geo = _mesh_pass(name, make_geometry, axes, radii, scales, h_root, hmin,
                                                    soil_size, growth, seed, threads, algorithm3d, verbose)
        t_total += t_mesh
        if exact is None:
            exact = vol_geo
        meshed = [float(_tet_volume(X, T).sum()) for T in rts]
        ratio = [m / e if e > 0 else math.nan for m, e in zip(meshed, exact)]
        ok = all(not (q == q) or abs(q - 1.0) <= VOLUME_TOLERANCE for q in ratio)  # NaN: no exact volume
        if not preserve_volume or ok:
            break
        if n_pass < VOLUME_PASSES:
            scales = [sc * math.sqrt(1.0 / q) if q > 0 else sc for sc, q in zip(scales, ratio)]
    report = {"preserve_volume": bool(preserve_volume), "passes": n_pass,
              "root_volume_exact_m3": exact, "root_volume_ratio": ratio, "root_radius_scale": scales,
              "within_tolerance": bool(ok)}
    if preserve_volume and not ok:
        import warnings

        warnings.warn(f"{name}: after {n_pass} meshings the root volumes are {', '.join(f'{q:.3f}' for q in ratio)} "
                      f"of the nominal ones (tolerance {VOLUME_TOLERANCE:.0%}); mesh the roots finer "
                      f"(root_size_factor)", stacklevel=3)
    return X, soil, rts, h_root, t_total, report


def _mesh_pass(name, make_geometry, axes, radii, scales, h_root, hmin, soil_size, growth, seed, threads,
               algorithm3d, verbose):
    """One gmsh meshing of :func:`_mesh_fragment`; returns (X, soil, [root tets], mesh s, [exact root
    volumes of this geometry])."""
    import gmsh

    init = not gmsh.isInitialized()
    if init:
        gmsh.initialize(interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 1 if verbose else 0)
        gmsh.model.add(name)
        occ = gmsh.model.occ
        soil_vols, root_pieces = make_geometry(occ, scales)
        occ.synchronize()
        if not soil_vols:
            raise RootGenerationError(f"{name}: the fragment left no soil volume")
        vol_geo = [float(sum(occ.getMass(3, t) for t in piece)) for piece in root_pieces]
        fields = []
        for i, ((a, b), r) in enumerate(zip(axes, (sc * r for sc, r in zip(scales, radii)))):
            pa = occ.addPoint(*map(float, a))
            pb = occ.addPoint(*map(float, b))
            line = occ.addLine(pa, pb)
            occ.synchronize()
            length = float(np.linalg.norm(np.asarray(b, float) - np.asarray(a, float)))
            dist = gmsh.model.mesh.field.add("Distance")
            gmsh.model.mesh.field.setNumbers(dist, "CurvesList", [line])
            gmsh.model.mesh.field.setNumber(dist, "Sampling", int(min(2000, max(20, math.ceil(length / (0.5 * h_root[i]))))))
            th = gmsh.model.mesh.field.add("Threshold")
            gmsh.model.mesh.field.setNumber(th, "InField", dist)
            gmsh.model.mesh.field.setNumber(th, "SizeMin", h_root[i])
            gmsh.model.mesh.field.setNumber(th, "SizeMax", soil_size)
            gmsh.model.mesh.field.setNumber(th, "DistMin", r)
            gmsh.model.mesh.field.setNumber(th, "DistMax", r + max(soil_size - h_root[i], 0.0) / growth)
            fields.append(th)
        const = gmsh.model.mesh.field.add("MathEval")
        gmsh.model.mesh.field.setString(const, "F", repr(float(soil_size)))
        fields.append(const)
        mn = gmsh.model.mesh.field.add("Min")
        gmsh.model.mesh.field.setNumbers(mn, "FieldsList", fields)
        gmsh.model.mesh.field.setAsBackgroundMesh(mn)
        for key, val in (("Mesh.MeshSizeExtendFromBoundary", 0), ("Mesh.MeshSizeFromPoints", 0),
                         ("Mesh.MeshSizeFromCurvature", 0), ("Mesh.MeshSizeMin", hmin),
                         ("Mesh.MeshSizeMax", soil_size), ("Mesh.RandomSeed", seed),
                         ("Mesh.MaxNumThreads1D", threads), ("Mesh.MaxNumThreads2D", threads),
                         ("Mesh.MaxNumThreads3D", threads), ("General.NumThreads", threads),
                         ("Mesh.Algorithm", 5), ("Mesh.Algorithm3D", algorithm3d), ("Mesh.Optimize", 1),
                         ("Mesh.ElementOrder", 1)):
            gmsh.option.setNumber(key, val)
        t1 = time.perf_counter()
        try:
            gmsh.model.mesh.generate(3)
        except Exception as exc:
            raise RootGenerationError(f"gmsh 3D meshing of {name} failed ({exc}); soil_size "
                                      f"{soil_size / MM:g} mm, root sizes {min(h_root, default=0) / MM:g}–"
                                      f"{max(h_root, default=0) / MM:g} mm") from None
        t_mesh = time.perf_counter() - t1
        tags, coords, _ = gmsh.model.mesh.getNodes()
        coords = coords.reshape(-1, 3)

        def tets_of(vols):
            conns = []
            for v in vols:
                et, _, nt = gmsh.model.mesh.getElements(3, v)
                for e, n in zip(et, nt):
                    if e == 4:
                        conns.append(np.asarray(n, dtype=np.int64).reshape(-1, 4))
                    else:
                        raise RootGenerationError(f"unexpected gmsh element type {e} in volume {v}")
            return np.vstack(conns) if conns else np.zeros((0, 4), np.int64)

        soil_raw = tets_of(soil_vols)
        root_raw = [tets_of(p) for p in root_pieces]
    finally:
        gmsh.model.remove()
        if init:
            gmsh.finalize()
    allc = np.concatenate([soil_raw.ravel()] + [r.ravel() for r in root_raw])
    used = np.unique(allc)
    tag2 = np.full(int(tags.max()) + 1, -1, np.int64)
    node_of = np.full(int(tags.max()) + 1, -1, np.int64)
    node_of[tags] = np.arange(tags.size)
    tag2[used] = np.arange(used.size)
    X = np.ascontiguousarray(coords[node_of[used]], dtype=np.float64)
    soil = tag2[soil_raw]
    rts = [tag2[r] for r in root_raw]
    for T in [soil] + rts:  # orientation: positive volumes
        if len(T):
            neg = _tet_volume(X, T) < 0
            T[neg] = T[neg][:, [0, 2, 1, 3]]
    return X, soil, rts, t_mesh, vol_geo


def _root_sets(X, soil, rts):
    """roots (n_r, 4), root_of_cell, and the node sets soil, roots, interface, root_<i>."""
    roots_T = np.vstack(rts) if rts else np.zeros((0, 4), np.int64)
    root_of = np.concatenate([np.full(len(r), i, np.int64) for i, r in enumerate(rts)]) if rts else np.zeros(0, np.int64)
    sets = {"soil": np.unique(soil), "roots": np.unique(roots_T) if len(roots_T) else np.zeros(0, np.int64)}
    sets["interface"] = np.intersect1d(sets["soil"], sets["roots"])
    for i, T in enumerate(rts):
        sets[f"root_{i}"] = np.unique(T)
    return roots_T, root_of, sets


def _quality(X, soil, roots_T, sets, h_root, soil_size, t_mesh, t0, n_roots, volume_report) -> dict:
    return {"root_volume": volume_report, "n_nodes": int(len(X)), "n_soil_nodes": int(sets["soil"].size),
            "n_soil_tets": int(len(soil)), "n_root_tets": int(len(roots_T)), "n_interface_nodes": int(sets["interface"].size),
            "root_surface_size_mm": [h / MM for h in h_root], "soil_size_mm": soil_size / MM,
            "min_soil_tet_volume": float(_tet_volume(X, soil).min()) if len(soil) else None,
            "min_root_tet_volume": float(_tet_volume(X, roots_T).min()) if len(roots_T) else None,
            "mesh_s": t_mesh, "total_s": time.perf_counter() - t0, "n_roots": n_roots}


def mesh_box_with_roots(lower, upper, roots, soil_size: float, root_size_factor: float = 1.0,
                        root_size_max: float = 3.0 * MM, growth: float = 0.5, min_size: float | None = None,
                        seed: int = 1, threads: int = 1, algorithm3d: int = 1, verbose: bool = False,
                        preserve_volume: bool = False) -> BoxRootMesh:
    """Mesh the box [lower, upper] (m) with the straight ``roots`` (module docstring).

    soil_size : size away from the roots (m); root size on root i: min(root_size_factor·r_i,
    root_size_max); growth : size increase per metre away from a root surface; min_size (default
    0.4 × the smallest root size). gmsh runs with ``threads`` (1: reproducible). preserve_volume :
    mesh each root with the exact volume of its nominal cylinder (:func:`_mesh_fragment`;
    ``quality["root_volume"]`` reports it).
    """
    lo, hi = np.asarray(lower, float).reshape(3), np.asarray(upper, float).reshape(3)
    if not np.all(hi > lo):
        raise RootGenerationError(f"mesh_box_with_roots: upper {hi.tolist()} must exceed lower {lo.tolist()}")
    _check_sizes("mesh_box_with_roots", soil_size, growth, root_size_factor, root_size_max)
    roots = list(roots)
    t0 = time.perf_counter()

    def geometry(occ, scales):
        box = occ.addBox(*lo.tolist(), *(hi - lo).tolist())
        cyl = [occ.addCylinder(*map(float, r.start), *(float(v) * r.length for v in r.direction), sc * r.radius)
               for r, sc in zip(roots, scales)]
        if not cyl:
            return [box], []
        _, out_map = occ.fragment([(3, box)], [(3, c) for c in cyl])
        root_pieces = [sorted({t for _, t in m}) for m in out_map[1:]]
        all_root = {t for p in root_pieces for t in p}
        return sorted({t for _, t in out_map[0]} - all_root), root_pieces

    X, soil, rts, h_root, t_mesh, vrep = _mesh_fragment(
        "box_roots", geometry, [(r.start, r.end) for r in roots], [r.radius for r in roots], soil_size,
        root_size_factor, root_size_max, growth, min_size, seed, threads, algorithm3d, verbose, preserve_volume)
    roots_T, root_of, sets = _root_sets(X, soil, rts)
    tol = 1e-7 * float(np.max(hi - lo))
    soil_nodes = sets["soil"]
    Xs = X[soil_nodes]
    for k, ax in enumerate("xyz"):
        sets[f"{ax}_min"] = soil_nodes[np.abs(Xs[:, k] - lo[k]) < tol]
        sets[f"{ax}_max"] = soil_nodes[np.abs(Xs[:, k] - hi[k]) < tol]
    inside = np.all((X >= lo - tol) & (X <= hi + tol), axis=1)
    for i in range(len(rts)):
        ids = sets[f"root_{i}"]
        outside = ids[~inside[ids]]
        if outside.size:
            sets[f"root_{i}_outside"] = outside
    q = _quality(X, soil, roots_T, sets, h_root, soil_size, t_mesh, t0, len(roots), vrep)
    return BoxRootMesh(nodes=X, soil=soil, roots=roots_T, root_of_cell=root_of, node_sets=sets, quality=q)


def clip_to_slab(root: StraightRoot, z0: float, z1: float) -> tuple[np.ndarray, np.ndarray]:
    """The points where the axis of ``root`` (extended both ways) crosses z = z0 and z = z1."""
    a, s = np.asarray(root.direction, float), np.asarray(root.start, float)
    if abs(a[2]) < 1e-12:
        raise RootGenerationError(f"root {root.to_dict()} is horizontal: it does not cross z = {z0:g} … {z1:g} m")
    return s + a * ((z0 - s[2]) / a[2]), s + a * ((z1 - s[2]) / a[2])


def cylinder_exit_radius(root: StraightRoot, z0: float, z1: float) -> float:
    """Largest distance from the z axis reached by the surface of ``root`` clipped to z ∈ [z0, z1] (m):
    the end faces are ellipses with the semi-axis r/cos θ along the tilt (θ the angle to z)."""
    a = np.asarray(root.direction, float)
    p0, p1 = clip_to_slab(root, z0, z1)
    cos_t = abs(a[2]) / float(np.linalg.norm(a))
    return float(max(np.hypot(p0[0], p0[1]), np.hypot(p1[0], p1[1])) + root.radius / cos_t)


def mesh_cylinder_with_roots(radius: float, height: float, roots, soil_size: float, root_size_factor: float = 1.0,
                             root_size_max: float = 3.0 * MM, growth: float = 0.5, min_size: float | None = None,
                             seed: int = 1, threads: int = 1, algorithm3d: int = 1,
                             verbose: bool = False, preserve_volume: bool = False) -> BoxRootMesh:
    """Mesh the cylinder r ≤ ``radius``, z ∈ [0, ``height``] (m, axis z) with straight ``roots`` that
    cross it from the bottom face to the top face (the direct shear specimen).

    Each root cylinder is first made long enough to pass through both faces, then intersected with
    the specimen cylinder (``occ.intersect``), so that its end faces lie on z = 0 and z = H; the
    clipped roots are fragmented with the specimen (conformal: soil and roots share the interface
    nodes). A root that would leave through the side (:func:`cylinder_exit_radius` ≥ radius) is
    refused with :class:`RootGenerationError` (also when a radius scaled by ``preserve_volume``
    would). Sizes and ``preserve_volume`` as :func:`mesh_box_with_roots` (the shared
    :func:`_mesh_fragment`). Node sets: ``side`` (r = R), ``top`` (z = H), ``bottom`` (z = 0) — all
    nodes on those faces, root nodes included —, ``soil``, ``roots``, ``interface``, ``root_<i>``.
    """
    R, H = float(radius), float(height)
    if not (R > 0 and H > 0):
        raise RootGenerationError(f"mesh_cylinder_with_roots: radius = {radius!r} and height = {height!r} m must be > 0")
    _check_sizes("mesh_cylinder_with_roots", soil_size, growth, root_size_factor, root_size_max)
    roots = list(roots)
    axes = []
    for i, r in enumerate(roots):
        rmax = cylinder_exit_radius(r, 0.0, H)
        if rmax >= R:
            raise RootGenerationError(f"mesh_cylinder_with_roots: root {i} leaves the specimen through the side "
                                      f"(it reaches r = {rmax / MM:.3g} mm ≥ R = {R / MM:g} mm)")
        axes.append(clip_to_slab(r, 0.0, H))
    t0 = time.perf_counter()

    def geometry(occ, scales):
        spec = occ.addCylinder(0.0, 0.0, 0.0, 0.0, 0.0, H, R)
        clipped = []
        for i, ((p0, p1), r, sc) in enumerate(zip(axes, roots, scales)):
            rs = sc * r.radius
            if sc != 1.0 and cylinder_exit_radius(dataclasses.replace(r, diameter=2.0 * rs), 0.0, H) >= R:
                raise RootGenerationError(f"mesh_cylinder_with_roots: root {i} with its radius scaled by {sc:.4f} "
                                          f"(preserve_volume) leaves the specimen through the side; move it "
                                          f"inwards or mesh it finer (root_size_factor)")
            d = p1 - p0
            e = d / np.linalg.norm(d)
            over = 2.0 * rs + 0.1 * H  # overshoot beyond both faces, cut back by the intersection
            a = p0 - over * e
            cyl = occ.addCylinder(*map(float, a), *map(float, d + 2.0 * over * e), rs)
            tool = occ.copy([(3, spec)])
            out, _ = occ.intersect([(3, cyl)], tool, removeObject=True, removeTool=True)
            clipped.append([t for dim, t in out if dim == 3])
        if not clipped:
            return [spec], []
        _, out_map = occ.fragment([(3, spec)], [(3, t) for c in clipped for t in c])
        pieces, k = [], 1
        for c in clipped:
            pieces.append(sorted({t for m in out_map[k:k + len(c)] for _, t in m}))
            k += len(c)
        all_root = {t for p in pieces for t in p}
        return sorted({t for _, t in out_map[0]} - all_root), pieces

    X, soil, rts, h_root, t_mesh, vrep = _mesh_fragment(
        "cylinder_roots", geometry, axes, [r.radius for r in roots], soil_size, root_size_factor, root_size_max,
        growth, min_size, seed, threads, algorithm3d, verbose, preserve_volume)
    roots_T, root_of, sets = _root_sets(X, soil, rts)
    tol = 1e-7 * max(R, H)
    rr = np.hypot(X[:, 0], X[:, 1])
    sets["side"] = np.flatnonzero(np.abs(rr - R) < 1e-6 * R)
    sets["top"] = np.flatnonzero(np.abs(X[:, 2] - H) < tol)
    sets["bottom"] = np.flatnonzero(np.abs(X[:, 2]) < tol)
    q = _quality(X, soil, roots_T, sets, h_root, soil_size, t_mesh, t0, len(roots), vrep)
    return BoxRootMesh(nodes=X, soil=soil, roots=roots_T, root_of_cell=root_of, node_sets=sets, quality=q)


def describe(roots) -> dict:
    """Summary of a root set: count, total cross-section Σ A_r, lengths and diameters (SI)."""
    d = np.array([r.diameter for r in roots])
    L = np.array([r.length for r in roots])
    return {"count": len(roots), "sum_area_m2": float(np.sum(np.pi * d ** 2 / 4)),
            "diameter_m": {"min": float(d.min()), "mean": float(d.mean()), "max": float(d.max())} if len(d) else {},
            "length_m": {"min": float(L.min()), "mean": float(L.mean()), "max": float(L.max())} if len(L) else {},
            "roots": [r.to_dict() for r in roots]}


def params_dict(params: FibrousRootParams) -> dict:
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(params).items()}
