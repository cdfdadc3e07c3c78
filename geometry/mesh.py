"""The root–soil composite mesh (gmsh OpenCASCADE), handed to the solver as plain numpy arrays.

    from geometry.mesh import CompositeParams, build
    m = build(CompositeParams(resolution="coarse"))      # MeshArrays, SI (metres)
    m.parts["inner_soil"]  -> ("tetra", conn (n, 4) int64)
    m.to_meshio().write("composite.vtu")

Model (primary paper Sections 2.3–2.4, ``data/maize_composite.toml``, CONTACT_AND_BOUNDARIES.md):
ground surface z = 0, z up, stem axis = z axis.

- stubble (:mod:`geometry.stubble`): stem + branching roots, each root a B-spline loft
  (``occ.addThruSections``) through circles of the local radius normal to its centreline, all
  fused into one solid (the overlaps where roots leave the stem, and where roots of levels 3/4
  cross, are absorbed by the fuse);
- inner soil: cylinder r = 100 mm, h = 200 mm (z ∈ [−H, 0]); ``occ.fragment`` with the stubble makes
  the interface conformal: soil and stubble share the interface nodes (tested);
- outer soil: a hollow box of half-width ``outer_half_width`` (155 mm: with 10 mm hexahedra over
  the 200 mm height it has 16 020 elements, the paper 16 000) around a cylindrical hole of radius
  R + gap (gap 2 mm), meshed with hexahedra by extruding a recombined quad mesh (20 layers of
  10 mm); not connected to the inner soil (the gap);
- the soil-only variant (``stubble=False``) is the same without the stubble.

Mesh size (gmsh background fields, evaluated in C++; SI). Per root level k, with ρ_k,min/ρ_k,max
the level's tip/base radii and d the distance to the level's centrelines::

    h_k(d) = h_k                                  d ≤ ρ_k,max
    h_k(d) = h_k + g·(d − ρ_k,max)                up to h_soil,     h_k = min(f·ρ_k,min, root_size_max)

f = ``root_size_factor`` (size on a root surface / its thinnest radius; ≤ 1, gmsh's 3D mesher fails
when the size exceeds a root's radius, GEOMETRY_NOTES.md), g = ``growth`` (size increase per metre
away from the root), so the size returns to the soil size within (h_soil − h_k)/g of the root.
Stem: ``stem_size`` on its surface, growing with g. Outer soil: ``outer_size`` (10 mm as in the
paper; 20 mm in the "coarse" preset). h = min over all of them, clipped to [min_size, h_soil].

Measured cost (gmsh 4.15.2, a 2-core machine shared with other jobs; full Table-4 stubble). The
root surfaces alone need about Σ 14.6·L/(f²ρ) nodes (L root length, ρ radius) — ≈ 1.3·10⁵ for the
73 roots at f = 1 — and they are soil nodes too (shared), so no preset of the full stubble has a
few thousand soil nodes; reduced stubbles (``levels``, ``max_roots_per_level``) are the way to
small models. ``root_size_segments`` = n sizes each n-th of a root by its own thinnest radius
(tapering roots: fewer nodes than the level's tip radius throughout).

========== ========== ========= =========== ============ ======== ===============================
preset     roots      nodes     inner soil  cells        wall     3D mesher
========== ========== ========= =========== ============ ======== ===============================
coarse     69 (d≥2mm) 154 072*  130 839     835 587*     568 s    Delaunay, 2 threads
default    73         136 962   108 419     661 620      113 s    HXT, 1 thread, 3 size segments
fine       73         459 927   386 314     2 555 374    224 s    HXT, 1 thread
soil-only  —          6 592 / 29 125 / 66 434 (coarse / default / fine; default HXT), 0.5 / 1.3 / 5.8 s
========== ========== ========= =========== ============ ======== ===============================

(* coarse ran while the machine was loaded 3× and before the outer box kept its own size: its
outer soil then had 7 170 hexahedra instead of 2 140. Fine with Delaunay stalled in point insertion
for more than 10 min, hence HXT for "fine", which also gave the best minimum dihedral angle, 4.4°.)
Default, measured on a quiet machine (load ≈ 1), outer soil included: Delaunay with one size over
each root 162 s (226 709 nodes, min dihedral 1.1°), with 3 size segments 119 s (176 167 nodes,
1.3°), HXT with 3 segments 113 s with 1 thread / 98 s with 2 (136 962 / 136 901 nodes, inner soil
min dihedral 3.2°, roots ≥ 3.3°); 27 s of it is the OCC fuse of the stem and the roots (multi-threaded;
51 s on one thread, and 150–220 s when the machine was loaded 7×). HXT on one thread once crashed
gmsh ("double free") on the earlier default sizes, hence ``_mesh_isolated``.

Parts (cell type, meshio names): ``inner_soil`` (tetra), ``outer_soil`` (hexahedron), ``stem``
(tetra), ``root_level_<k>`` (tetra) for every level k in the traits table. Each stubble tetrahedron
is assigned by its centroid: the stem if inside the stem solid, else the root i minimising
d_i/ρ_i (the fused solid has no level boundaries). ``MeshArrays.cell_level`` gives, per stubble
part, the level of every element (0 = stem).

Face sets (boundary faces as ("triangle"|"quad", conn)): ``soil_bottom``, ``soil_side``
(inner soil's cylinder, faces the gap), ``soil_top`` (ground surface of the inner soil),
``interface`` (stubble–soil faces, shared), ``stubble_surface_air`` (stubble above ground),
``outer_bottom``, ``outer_sides`` (the four outer faces of the box), ``outer_inner`` (the hole's
face, faces the gap), ``outer_top``. Node sets: the nodes of each face set and of each part.

Reproducibility (measured, gmsh 4.15.2): with ``threads = 1`` (default) two builds of the same
parameters give identical arrays (Delaunay and HXT); with 2 threads the node count already
differs between runs (15 672 vs 15 679 on a reduced stubble), so ``threads`` is part of the
cache key and > 1 only buys speed.

Cache: ``build`` stores the arrays in ``<cache_dir>/<sha256>.npz`` keyed by every parameter that
changes the mesh and the gmsh version; a rerun loads them (``cache_dir`` argument, else
``$SPGFEM_CACHE_DIR``, else ``~/.cache/spgfem/meshes``).
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import time
import warnings
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from .stubble import Stubble, StubbleParams, build_stubble, check_in_soil, root_stations
from .traits import MM, Traits, TraitsError, load_traits, perturbed

CACHE_FORMAT = 8


class MeshError(ValueError):
    """A mesh parameter is out of range, or gmsh failed (message names the parameter/part)."""


#: resolution presets (SI). The soil particle count follows from h_soil (SPG particles = soil nodes).
PRESETS = {
    "coarse": dict(soil_size=12.0 * MM, root_size_factor=1.0, root_size_max=4.0 * MM, growth=0.8,
                   stem_size=7.0 * MM, min_size=0.25 * MM, outer_size=20.0 * MM, min_root_diameter=2.0 * MM,
                   algorithm3d=1, root_size_segments=1),
    "default": dict(soil_size=8.0 * MM, root_size_factor=1.0, root_size_max=3.0 * MM, growth=0.6,
                    stem_size=5.0 * MM, min_size=0.2 * MM, outer_size=10.0 * MM, min_root_diameter=0.3 * MM,
                    algorithm3d=10, root_size_segments=3),
    "fine": dict(soil_size=5.0 * MM, root_size_factor=0.7, root_size_max=1.8 * MM, growth=0.4,
                 stem_size=3.0 * MM, min_size=0.15 * MM, outer_size=10.0 * MM, min_root_diameter=0.3 * MM,
                 algorithm3d=10, root_size_segments=1),
}
_PRESET_FIELDS = ("soil_size", "root_size_factor", "root_size_max", "growth", "stem_size", "min_size",
                  "outer_size", "min_root_diameter", "algorithm3d", "root_size_segments")
SITES = {"I": 0.0, "II": 40.0 * MM, "soil_only": 0.0}


@dataclass(frozen=True)
class CompositeParams:
    """Everything that defines the composite mesh (SI). ``None`` sizes take the resolution preset.

    Blade sites (primary paper Section 2.4.1): ``site`` "I" (through the stem centre, offset 0),
    "II" (40 mm from the centre) or "soil_only"; ``blade_offset`` overrides the site's offset. They
    are echoed for the model layer and do not change the mesh (not part of the cache key).
    """

    resolution: str = "default"
    stubble: bool = True
    traits_path: str | None = None           # CSV with the columns of maize_stubble_traits.csv
    stubble_params: StubbleParams = field(default_factory=StubbleParams)
    levels: tuple[int, ...] | None = None     # keep only these root levels (None: all)
    max_roots_per_level: int | None = None    # keep only the first n roots of each level (tests)
    perturb_seed: int | None = None           # seeded perturbation of the traits (ensembles)
    soil_radius: float = 100.0 * MM
    soil_height: float = 200.0 * MM
    outer: bool = True
    gap: float = 2.0 * MM
    outer_half_width: float = 155.0 * MM
    outer_size: float | None = None          # preset: 10 mm (paper), 20 mm for "coarse"
    outer_hex: bool = True
    min_root_diameter: float | None = None    # levels thinner than this are dropped (warning); preset
    soil_size: float | None = None
    root_size_factor: float | None = None
    root_size_max: float | None = None
    root_size_segments: int | None = None     # size steps along each root (1: the level's thinnest radius throughout); preset
    growth: float | None = None
    stem_size: float | None = None
    min_size: float | None = None
    cut_band_size: float | None = None        # soil size in the band the blade cuts (None: no band)
    cut_band_y: float = 0.0                   # centre plane y of the band (the blade's offset), m
    cut_band_half_width: float = 10.0 * MM    # half width of the band in y, m
    root_clearance: float = 2.0 * MM          # roots must stay this far inside the soil cylinder
    outside_soil: str = "refuse"              # a root leaving the soil: "refuse" or "clip" (warning)
    site: str = "I"
    blade_offset: float | None = None
    seed: int = 1
    threads: int = 1                          # gmsh threads; > 1 is faster but NOT reproducible (measured)
    algorithm2d: int = 5                      # gmsh Mesh.Algorithm (5 Delaunay, 6 Frontal-Delaunay)
    algorithm3d: int | None = None            # gmsh Mesh.Algorithm3D (1 Delaunay, 10 HXT); preset
    optimize: bool = True
    verbose: bool = False

    # ------------------------------------------------------------------
    def size(self, name: str) -> float:
        v = getattr(self, name)
        return PRESETS[self.resolution][name] if v is None else v

    @property
    def site_offset(self) -> float:
        return SITES[self.site] if self.blade_offset is None else self.blade_offset

    def validate(self) -> None:
        def bad(name, val, rng):
            raise MeshError(f"CompositeParams.{name} = {val!r} must lie in {rng}")
        if self.resolution not in PRESETS:
            bad("resolution", self.resolution, "{" + ", ".join(PRESETS) + "}")
        if self.site not in SITES:
            bad("site", self.site, "{" + ", ".join(SITES) + "}")
        for name, lo, hi in (("soil_radius", 1e-3, 10.0), ("soil_height", 1e-3, 10.0), ("gap", 1e-5, 1.0),
                             ("outer_size", 1e-4, 1.0), ("min_root_diameter", 0.0, 1.0)):
            v = self.size(name) if name in _PRESET_FIELDS else getattr(self, name)
            if not (lo < v < hi):
                bad(name, v, f"({lo:g}, {hi:g}) m")
        if self.outer_half_width <= self.soil_radius + self.gap + self.size("outer_size"):
            bad("outer_half_width", self.outer_half_width,
                f"(> soil_radius + gap + outer_size = {(self.soil_radius + self.gap + self.size('outer_size')):g} m, 10) m")
        for name in ("soil_size", "root_size_max", "stem_size", "min_size"):
            v = self.size(name)
            if not (1e-5 < v < 1.0):
                bad(name, v, "(1e-5, 1) m")
        f = self.size("root_size_factor")
        if not (0.05 <= f <= 1.0):
            bad("root_size_factor", f, "[0.05, 1] (the size on a root surface may not exceed its radius)")
        nseg = self.size("root_size_segments")
        if isinstance(nseg, bool) or not (isinstance(nseg, int) and 1 <= nseg <= 12):
            bad("root_size_segments", nseg, "integers [1, 12]")
        g = self.size("growth")
        if not (0.01 <= g <= 2.0):
            bad("growth", g, "[0.01, 2]")
        if self.size("min_size") > self.size("soil_size"):
            bad("min_size", self.size("min_size"), f"(0, soil_size = {self.size('soil_size'):g} m]")
        if self.cut_band_size is not None and not (self.size("min_size") <= self.cut_band_size <= self.size("soil_size")):
            bad("cut_band_size", self.cut_band_size, f"[min_size, soil_size] = [{self.size('min_size'):g}, {self.size('soil_size'):g}] m")
        if not (0 < self.cut_band_half_width < self.soil_radius):
            bad("cut_band_half_width", self.cut_band_half_width, f"(0, soil_radius = {self.soil_radius:g}) m")
        if self.outside_soil not in ("refuse", "clip"):
            bad("outside_soil", self.outside_soil, "{'refuse', 'clip'}")
        if not (1 <= self.threads <= 64):
            bad("threads", self.threads, "[1, 64]")
        if self.algorithm2d not in (1, 2, 5, 6, 8, 9):
            bad("algorithm2d", self.algorithm2d, "{1, 2, 5, 6, 8, 9}")
        if self.size("algorithm3d") not in (1, 4, 7, 10):
            bad("algorithm3d", self.algorithm3d, "{1, 4, 7, 10}")
        if self.max_roots_per_level is not None and self.max_roots_per_level < 1:
            bad("max_roots_per_level", self.max_roots_per_level, "[1, ∞) or None")
        if self.root_clearance < 0:
            bad("root_clearance", self.root_clearance, "[0, ∞) m")
        self.stubble_params.validate()

    def cache_key(self) -> str:
        import gmsh

        d = asdict(self)
        for k in ("site", "blade_offset", "verbose"):
            d.pop(k)
        d["stubble_params"] = list(self.stubble_params.key())
        for k in _PRESET_FIELDS:
            d[k] = self.size(k)
        if self.traits_path is not None:
            d["traits_sha"] = hashlib.sha256(Path(self.traits_path).read_bytes()).hexdigest()
        d["gmsh"] = gmsh.__version__
        d["format"] = CACHE_FORMAT
        return hashlib.sha256(json.dumps(d, sort_keys=True, default=str).encode()).hexdigest()[:24]

    def echo(self) -> dict:
        d = asdict(self)
        d["stubble_params"] = asdict(self.stubble_params)
        for k in _PRESET_FIELDS:
            d[k] = self.size(k)
        d["site_offset"] = self.site_offset
        return d


@dataclass
class MeshArrays:
    """Plain-array mesh (SI). See the module docstring for the names."""

    nodes: np.ndarray                                  # (n, 3) float64 [m]
    parts: dict[str, tuple[str, np.ndarray]]           # name -> (meshio cell type, (n_cells, k) int64)
    node_sets: dict[str, np.ndarray]                   # name -> int64 node ids
    face_sets: dict[str, tuple[str, np.ndarray]]       # name -> ("triangle"|"quad", conn)
    cell_level: dict[str, np.ndarray]                  # stubble part -> level of every cell (0 = stem)
    quality: dict
    params: dict

    def to_meshio(self):
        """A meshio.Mesh with one cell block per part; cell data "part_id" and "level"."""
        import meshio

        names = list(self.parts)
        cells, pid, lev = [], [], []
        for i, n in enumerate(names):
            ct, conn = self.parts[n]
            cells.append((ct, conn))
            pid.append(np.full(len(conn), i, dtype=np.int64))
            lev.append(self.cell_level.get(n, np.full(len(conn), -1, dtype=np.int64)))
        m = meshio.Mesh(self.nodes, cells, cell_data={"part_id": pid, "level": lev})
        m.field_data = {n: np.array([i, 3]) for i, n in enumerate(names)}
        return m

    def n_soil_nodes(self) -> int:
        ids = [self.node_sets[n] for n in ("inner_soil", "outer_soil") if n in self.node_sets]
        return int(len(np.unique(np.concatenate(ids)))) if ids else 0

    def save(self, path: Path) -> None:
        data = {"nodes": self.nodes, "meta": np.array(json.dumps({
            "parts": {k: v[0] for k, v in self.parts.items()},
            "face_sets": {k: v[0] for k, v in self.face_sets.items()},
            "node_sets": list(self.node_sets), "cell_level": list(self.cell_level),
            "quality": self.quality, "params": self.params}, default=str))}
        for k, (_, c) in self.parts.items():
            data[f"part:{k}"] = c
        for k, (_, c) in self.face_sets.items():
            data[f"face:{k}"] = c
        for k, v in self.node_sets.items():
            data[f"nset:{k}"] = v
        for k, v in self.cell_level.items():
            data[f"level:{k}"] = v
        tmp = path.with_suffix(".tmp.npz")
        np.savez_compressed(tmp, **data)
        os.replace(tmp, path)

    @classmethod
    def load(cls, path: Path) -> "MeshArrays":
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            parts = {k: (ct, z[f"part:{k}"]) for k, ct in meta["parts"].items()}
            faces = {k: (ct, z[f"face:{k}"]) for k, ct in meta["face_sets"].items()}
            nsets = {k: z[f"nset:{k}"] for k in meta["node_sets"]}
            levels = {k: z[f"level:{k}"] for k in meta["cell_level"]}
            return cls(nodes=z["nodes"], parts=parts, node_sets=nsets, face_sets=faces, cell_level=levels,
                       quality=meta["quality"], params=meta["params"])


# ----------------------------------------------------------------------------------------------
def default_cache_dir() -> Path:
    env = os.environ.get("SPGFEM_CACHE_DIR")
    return Path(env) / "meshes" if env else Path.home() / ".cache" / "spgfem" / "meshes"


def make_stubble(params: CompositeParams) -> Stubble:
    """The stubble of ``params`` (traits table, level/count selection, perturbation)."""
    traits: Traits = load_traits(params.traits_path)
    if params.perturb_seed is not None:
        traits = perturbed(traits, params.perturb_seed)
    sp = params.stubble_params
    if sp.stem_bottom_depth is None:  # the stem of the full table, whatever levels are kept
        first = min((l.depth for l in traits.levels), default=0.0)
        sp = replace(sp, stem_bottom_depth=first + sp.stem_below_first_level)
    if params.levels is not None:
        known = {l.level for l in traits.levels}
        missing = [k for k in params.levels if k not in known]
        if missing:
            raise MeshError(f"CompositeParams.levels = {params.levels!r}: level(s) {missing} not in the traits "
                            f"table (levels {sorted(known)})")
        traits = replace(traits, levels=tuple(l for l in traits.levels if l.level in params.levels))
    dmin = params.size("min_root_diameter")
    thin = [l for l in traits.levels if l.diameter < dmin]
    if thin:
        warnings.warn(f"resolution {params.resolution!r}: root level(s) {[l.level for l in thin]} thinner than "
                      f"min_root_diameter = {dmin / MM:g} mm dropped", stacklevel=3)
        traits = replace(traits, levels=tuple(l for l in traits.levels if l.diameter >= dmin))
    if params.max_roots_per_level is not None:
        traits = replace(traits, levels=tuple(replace(l, count=min(l.count, params.max_roots_per_level))
                                              for l in traits.levels))
    st = build_stubble(traits, sp)
    st.outside_messages = check_in_soil(st, params.soil_radius, params.soil_height, params.root_clearance,
                                        params.outside_soil)
    return st


def check_sizes(params: CompositeParams, stubble: Stubble) -> None:
    """Refuse sizes that cannot mesh the thinnest root (GEOMETRY_NOTES.md: gmsh fails when the
    minimum size exceeds a root's radius)."""
    rmin = min(float(r.radius.min()) for r in stubble.roots)
    hmin = params.size("min_size")
    if hmin >= rmin:
        raise MeshError(f"CompositeParams.min_size = {hmin / MM:g} mm is not below the thinnest root radius "
                        f"{rmin / MM:g} mm (tip of a {2 * rmin / MM:g} mm root); lower min_size or raise "
                        "StubbleParams.taper / drop the level")


def _size_fields(gmsh, params: CompositeParams, stubble: Stubble | None, stem_surfaces: list[int],
                 inner_vols: list[int], outer_vols: list[int]) -> dict:
    """gmsh background size field of the module docstring (evaluated in C++ by gmsh).

    Per root level k: a Distance field to the level's centrelines (added as free B-spline curves,
    not part of any volume, their nodes are dropped) and a Threshold: h = h_k for d ≤ ρ_k,max,
    rising linearly to h_soil at d = ρ_k,max + (h_soil − h_k)/g, where
    h_k = min(f·ρ_k,min, root_size_max) and ρ_k,min/ρ_k,max are the level's tip/base radii.
    Stem: Distance to its surfaces, h_stem rising with g. The minimum of these and h_soil is
    restricted to the composite's volumes; the outer soil box gets ``outer_size`` alone.
    The background field is the minimum of all.
    """
    occ = gmsh.model.occ
    f = params.size("root_size_factor")
    g = params.size("growth")
    hs = params.size("soil_size")
    fields = []
    info = {}
    if stubble is not None:
        # one Distance/Threshold pair per (level, segment): each root's centreline is cut into
        # n_seg pieces of equal sample count, each sized by the thinnest radius of its piece
        n_seg = params.size("root_size_segments")
        curves_by_key: dict[tuple[int, int], list[int]] = {}
        rad: dict[tuple[int, int], list[float]] = {}
        length: dict[tuple[int, int], float] = {}
        for r in stubble.roots:
            m = len(r.points)
            edges = np.linspace(0, m - 1, n_seg + 1).round().astype(int)
            for j in range(n_seg):
                a, b = int(edges[j]), int(edges[j + 1])
                if b <= a:
                    continue
                idx = np.unique(np.linspace(a, b, max(4, 25 // n_seg + 1)).round().astype(int))
                pts = [occ.addPoint(*map(float, r.points[i])) for i in idx]
                key = (r.level, j)
                curves_by_key.setdefault(key, []).append(occ.addBSpline(pts, degree=min(3, len(pts) - 1)))
                seg_r = r.radius[a:b + 1]
                lo_hi = rad.setdefault(key, [math.inf, 0.0])
                lo_hi[0] = min(lo_hi[0], float(seg_r.min()))
                lo_hi[1] = max(lo_hi[1], float(seg_r.max()))
                length[key] = max(length.get(key, 0.0), float(r.arclength[b] - r.arclength[a]))
        occ.synchronize()
        for key, curves in curves_by_key.items():
            lev = key[0]
            rmin, rmax = rad[key]
            L = length[key]
            hk = min(f * rmin, params.size("root_size_max"))
            dist = gmsh.model.mesh.field.add("Distance")
            gmsh.model.mesh.field.setNumbers(dist, "CurvesList", curves)
            gmsh.model.mesh.field.setNumber(dist, "Sampling", int(min(20000, max(100, math.ceil(L / (0.5 * hk))))))
            th = gmsh.model.mesh.field.add("Threshold")
            gmsh.model.mesh.field.setNumber(th, "InField", dist)
            gmsh.model.mesh.field.setNumber(th, "SizeMin", hk)
            gmsh.model.mesh.field.setNumber(th, "SizeMax", hs)
            gmsh.model.mesh.field.setNumber(th, "DistMin", rmax)
            gmsh.model.mesh.field.setNumber(th, "DistMax", rmax + max(hs - hk, 0.0) / g)
            fields.append(th)
            name = f"level_{lev}_surface_size_mm"
            info[name] = hk / MM if n_seg == 1 else sorted(info.get(name, []) + [hk / MM])
        info["free_curves"] = [c for cs in curves_by_key.values() for c in cs]
    if stem_surfaces:
        h_stem = params.size("stem_size")
        dist = gmsh.model.mesh.field.add("Distance")
        gmsh.model.mesh.field.setNumbers(dist, "SurfacesList", stem_surfaces)
        gmsh.model.mesh.field.setNumber(dist, "Sampling", 60)
        th = gmsh.model.mesh.field.add("Threshold")
        gmsh.model.mesh.field.setNumber(th, "InField", dist)
        gmsh.model.mesh.field.setNumber(th, "SizeMin", h_stem)
        gmsh.model.mesh.field.setNumber(th, "SizeMax", hs)
        gmsh.model.mesh.field.setNumber(th, "DistMin", 0.0)
        gmsh.model.mesh.field.setNumber(th, "DistMax", max(hs - h_stem, 0.0) / g)
        fields.append(th)
    if params.cut_band_size is not None:
        # refinement band along the cutting plane: the blade (5 mm thick) must meet several particles
        # across its thickness; the size grows back to h_soil over a distance (h_soil − h_band)/g
        hb = float(params.cut_band_size)
        box = gmsh.model.mesh.field.add("Box")
        R, H, w, y0 = params.soil_radius, params.soil_height, params.cut_band_half_width, params.cut_band_y
        for key, val in (("VIn", hb), ("VOut", hs), ("XMin", -R), ("XMax", R), ("YMin", y0 - w),
                         ("YMax", y0 + w), ("ZMin", -H), ("ZMax", 0.0), ("Thickness", max(hs - hb, 0.0) / g)):
            gmsh.model.mesh.field.setNumber(box, key, float(val))
        fields.append(box)
        info["cut_band_size_mm"] = hb / MM
    # the composite (inner soil + stubble) gets min(root/stem fields, h_soil); the outer soil box
    # gets outer_size only (Restrict: each applies to its volumes and their boundaries)
    const = gmsh.model.mesh.field.add("MathEval")
    gmsh.model.mesh.field.setString(const, "F", repr(float(hs)))
    fields.append(const)
    inner_min = gmsh.model.mesh.field.add("Min")
    gmsh.model.mesh.field.setNumbers(inner_min, "FieldsList", fields)
    r_in = gmsh.model.mesh.field.add("Restrict")
    gmsh.model.mesh.field.setNumber(r_in, "InField", inner_min)
    gmsh.model.mesh.field.setNumbers(r_in, "VolumesList", inner_vols)
    gmsh.model.mesh.field.setNumber(r_in, "IncludeBoundary", 1)
    top = [r_in]
    if outer_vols:
        oc = gmsh.model.mesh.field.add("MathEval")
        gmsh.model.mesh.field.setString(oc, "F", repr(float(params.size("outer_size"))))
        r_out = gmsh.model.mesh.field.add("Restrict")
        gmsh.model.mesh.field.setNumber(r_out, "InField", oc)
        gmsh.model.mesh.field.setNumbers(r_out, "VolumesList", outer_vols)
        gmsh.model.mesh.field.setNumber(r_out, "IncludeBoundary", 1)
        top.append(r_out)
    mn = gmsh.model.mesh.field.add("Min")
    gmsh.model.mesh.field.setNumbers(mn, "FieldsList", top)
    gmsh.model.mesh.field.setAsBackgroundMesh(mn)
    return info


# ----------------------------------------------------------------------------------------------
def _occ_stubble(gmsh, stubble: Stubble):
    """OCC solids of the stem and of every root; returns their dimTags (not fused)."""
    occ = gmsh.model.occ
    st = stubble.stem
    R, c = st.radius, st.cap
    zc = st.bottom + c
    cyl = occ.addCylinder(0, 0, zc, 0, 0, st.top - zc, R)
    cap = occ.addSphere(0, 0, zc, R, angle1=-math.pi / 2, angle2=0.0)
    if abs(c - R) > 1e-12:
        occ.dilate([(3, cap)], 0, 0, zc, 1, 1, c / R)
    stem, _ = occ.fuse([(3, cyl)], [(3, cap)])
    solids = list(stem)
    for r in stubble.roots:
        idx = root_stations(r)
        psi = r.azimuth
        e1 = [-math.sin(psi), math.cos(psi), 0.0]
        wires = []
        for i in idx:
            p, t = r.points[i], r.tangents[i]
            circ = occ.addCircle(float(p[0]), float(p[1]), float(p[2]), float(r.radius[i]),
                                 zAxis=[float(v) for v in t], xAxis=e1)
            wires.append(occ.addWire([circ]))
        try:
            vols = occ.addThruSections(wires, makeSolid=True, makeRuled=False)
        except Exception as exc:
            raise MeshError(f"gmsh/OCC could not loft root {r.index} of level {r.level}: {exc}") from None
        solids += [dt for dt in vols if dt[0] == 3]
    return solids


def _boundary_faces(conn: np.ndarray, kind: str):
    """Faces of a volume mesh that belong to one cell only (sorted-key matching)."""
    if kind == "tetra":
        loc = np.array([[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]])
    else:
        loc = np.array([[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]])
    F = conn[:, loc].reshape(-1, loc.shape[1])
    key = np.sort(F, axis=1)
    _, inv, cnt = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    return F[cnt[inv.ravel()] == 1]


def tet_quality(nodes: np.ndarray, tets: np.ndarray) -> dict:
    """Min/mean dihedral angle [deg] and radius ratio ρ = 3·r_in/R_circ (1 for the regular tet)."""
    if len(tets) == 0:
        return {}
    X = nodes[tets]
    a, b, c, d = X[:, 0], X[:, 1], X[:, 2], X[:, 3]
    # face normals (outward-agnostic) of the faces opposite each vertex
    n = np.stack([np.cross(c - b, d - b), np.cross(d - a, c - a), np.cross(b - a, d - a), np.cross(c - a, b - a)], 1)
    area = np.linalg.norm(n, axis=2)
    nu = n / np.maximum(area[..., None], 1e-300)
    vol = np.abs(np.einsum("ij,ij->i", b - a, np.cross(c - a, d - a))) / 6.0
    pairs = [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)]
    dih = np.stack([np.pi - np.arccos(np.clip(np.einsum("ij,ij->i", nu[:, i], nu[:, j]), -1, 1)) for i, j in pairs], 1)
    # orientation-consistent normals: with all normals outward the dihedral is π − angle(n_i, n_j)
    # (our normals are all outward or all inward per tet, so the formula holds either way)
    r_in = 3.0 * vol / np.maximum(0.5 * area.sum(axis=1), 1e-300)
    # circumradius: |a|²(b×c)+|b|²(c×a)+|c|²(a×b) / (12 V) with vertices relative to d
    A, B, C = a - d, b - d, c - d
    num = (np.einsum("ij,ij->i", A, A)[:, None] * np.cross(B, C) + np.einsum("ij,ij->i", B, B)[:, None] * np.cross(C, A)
           + np.einsum("ij,ij->i", C, C)[:, None] * np.cross(A, B))
    R_c = np.linalg.norm(num, axis=1) / np.maximum(12.0 * vol, 1e-300)
    rr = 3.0 * r_in / np.maximum(R_c, 1e-300)
    dd = np.degrees(dih.min(axis=1))
    return {"n": int(len(tets)), "min_dihedral_deg": float(dd.min()), "mean_min_dihedral_deg": float(dd.mean()),
            "min_radius_ratio": float(rr.min()), "mean_radius_ratio": float(rr.mean()),
            "n_radius_ratio_below_0.1": int((rr < 0.1).sum()), "min_volume": float(vol.min())}


def _classify_stubble(stubble: Stubble, centroids: np.ndarray) -> np.ndarray:
    """Level of each stubble element by its centroid: 0 inside the stem, else argmin_i d_i/ρ_i."""
    from scipy.spatial import cKDTree

    lev = np.zeros(len(centroids), dtype=np.int64)
    in_stem = stubble.stem.contains(centroids)
    # above the stem top / below the stem → not stem
    rest = np.nonzero(~in_stem)[0]
    if len(rest) and stubble.roots:
        P, R, L = [], [], []
        for r in stubble.roots:
            l = r.arclength
            step = 0.25 * float(r.radius.min())
            ls = np.linspace(0.0, l[-1], max(int(math.ceil(l[-1] / step)), 2) + 1)
            P.append(np.column_stack([np.interp(ls, l, r.points[:, i]) for i in range(3)]))
            R.append(np.interp(ls, l, r.radius))
            L.append(np.full(len(ls), r.level))
        P, R, L = np.vstack(P), np.concatenate(R), np.concatenate(L)
        tree = cKDTree(P)
        d, i = tree.query(centroids[rest], k=min(32, len(P)))
        d = d.reshape(len(rest), -1)
        i = i.reshape(len(rest), -1)
        score = d / R[i]
        lev[rest] = L[i[np.arange(len(rest)), np.argmin(score, axis=1)]]
    return lev


def _mesh_with_gmsh(params: CompositeParams, stubble: Stubble | None) -> MeshArrays:
    import gmsh

    t0 = time.perf_counter()
    timings = {}
    H, Rs = params.soil_height, params.soil_radius
    was_init = gmsh.isInitialized()
    if not was_init:
        gmsh.initialize(interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 1 if params.verbose else 0)
        gmsh.option.setNumber("General.Verbosity", 5 if params.verbose else 1)
        gmsh.model.add("composite")
        # multi-threaded OCC booleans (the fuse of the stem and 73 lofted roots: 26.9 s with, 51.2 s
        # without on 2 cores; the default composite then meshed to the same 136 962 nodes, and the
        # reproducibility test builds with it); the mesher's threads follow ``threads``
        gmsh.option.setNumber("General.NumThreads", max(2, params.threads))
        gmsh.option.setNumber("Geometry.OCCParallel", 1)
        occ = gmsh.model.occ
        soil = occ.addCylinder(0, 0, -H, 0, 0, H, Rs)
        stub_tags = []
        if stubble is not None:
            solids = _occ_stubble(gmsh, stubble)
            try:
                fused, _ = occ.fuse(solids[:1], solids[1:]) if len(solids) > 1 else (solids, None)
            except Exception as exc:
                raise MeshError(f"gmsh boolean fuse of the stem and {len(solids) - 1} roots failed: {exc}") from None
            if params.outside_soil == "clip" and getattr(stubble, "outside_messages", None):
                # clip at the soil cylinder itself: a clipped root ends flush with the soil side /
                # bottom (a sliver of soil between a clip surface and the side would not mesh)
                top = stubble.stem.top + 1.0
                keep = occ.addCylinder(0, 0, -H, 0, 0, top + H, Rs)
                fused, _ = occ.intersect(fused, [(3, keep)])
            timings["occ_fuse_s"] = time.perf_counter() - t0
            try:
                out, out_map = occ.fragment([(3, soil)], fused)
            except Exception as exc:
                raise MeshError(f"gmsh boolean fragment of soil and stubble failed: {exc}") from None
            # the soil's image holds every piece inside the cylinder, the stubble's below ground too
            stub_tags = sorted({t for m in out_map[1:] for _, t in m})
            soil_vols = sorted({t for _, t in out_map[0]} - set(stub_tags))
            timings["occ_fragment_s"] = time.perf_counter() - t0 - timings["occ_fuse_s"]
        else:
            soil_vols = [soil]
        outer_vols = []
        if params.outer:
            w = params.outer_half_width
            rect = occ.addRectangle(-w, -w, -H, 2 * w, 2 * w)
            hole = occ.addDisk(0, 0, -H, Rs + params.gap, Rs + params.gap)
            ring, _ = occ.cut([(2, rect)], [(2, hole)])
            nl = max(1, int(round(H / params.size("outer_size"))))
            ext = occ.extrude(ring, 0, 0, H, numElements=[nl], recombine=params.outer_hex)
            outer_vols = [t for d, t in ext if d == 3]
            outer_surf = [t for d, t in ring]
        occ.synchronize()
        if not soil_vols:
            raise MeshError("gmsh fragment left no soil volume")
        gmsh.model.addPhysicalGroup(3, soil_vols, name="inner_soil")
        if stub_tags:
            gmsh.model.addPhysicalGroup(3, stub_tags, name="stubble")
        if outer_vols:
            gmsh.model.addPhysicalGroup(3, outer_vols, name="outer_soil")
            if params.outer_hex:
                for s in outer_surf:
                    gmsh.model.mesh.setRecombine(2, s)
        # sizes
        stem_surfaces = []
        if stub_tags:
            bnd = gmsh.model.getBoundary([(3, t) for t in stub_tags], combined=False, oriented=False)
            cents = np.array([occ.getCenterOfMass(2, abs(t)) for _, t in bnd]).reshape(-1, 3)
            lev = _classify_stubble(stubble, cents)
            stem_surfaces = sorted({abs(t) for (_, t), l in zip(bnd, lev) if l == 0})
        gmsh.option.setNumber("Mesh.MeshSizeExtendFromBoundary", 0)
        gmsh.option.setNumber("Mesh.MeshSizeFromPoints", 0)
        gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 0)
        gmsh.option.setNumber("Mesh.MeshSizeMin", params.size("min_size"))
        gmsh.option.setNumber("Mesh.MeshSizeMax", max(params.size("soil_size"), params.size("outer_size")))
        size_info = _size_fields(gmsh, params, stubble, stem_surfaces, list(soil_vols) + list(stub_tags), outer_vols)
        timings["size_fields"] = {k: v for k, v in size_info.items() if k != "free_curves"}
        gmsh.option.setNumber("Mesh.RandomSeed", params.seed)
        gmsh.option.setNumber("Mesh.MaxNumThreads1D", params.threads)
        gmsh.option.setNumber("Mesh.MaxNumThreads2D", params.threads)
        gmsh.option.setNumber("Mesh.MaxNumThreads3D", params.threads)
        gmsh.option.setNumber("General.NumThreads", params.threads)
        gmsh.option.setNumber("Mesh.Algorithm", params.algorithm2d)
        gmsh.option.setNumber("Mesh.Algorithm3D", params.size("algorithm3d"))
        gmsh.option.setNumber("Mesh.Optimize", 1 if params.optimize else 0)
        gmsh.option.setNumber("Mesh.ElementOrder", 1)
        t1 = time.perf_counter()
        try:
            gmsh.model.mesh.generate(3)
        except Exception as exc:
            raise MeshError(f"gmsh 3D meshing failed ({exc}); sizes: min_size {params.size('min_size') / MM:g} mm, "
                            f"root_size_factor {params.size('root_size_factor'):g}, soil_size "
                            f"{params.size('soil_size') / MM:g} mm") from None
        timings["mesh_s"] = time.perf_counter() - t1
        # ---- extract arrays
        tags, coords, _ = gmsh.model.mesh.getNodes()
        tag2idx = np.full(int(tags.max()) + 1, -1, dtype=np.int64)
        coords = coords.reshape(-1, 3)

        def vol_cells(vols, etype):
            conns = []
            for v in vols:
                et, _, nt = gmsh.model.mesh.getElements(3, v)
                for e, n in zip(et, nt):
                    if e == etype:
                        conns.append(np.asarray(n, dtype=np.int64).reshape(-1, 4 if etype == 4 else 8))
                    elif e not in (4, 5):
                        raise MeshError(f"unexpected gmsh element type {e} in volume {v}")
            return np.vstack(conns) if conns else np.zeros((0, 4 if etype == 4 else 8), dtype=np.int64)

        raw = {"inner_soil": ("tetra", vol_cells(soil_vols, 4))}
        if stub_tags:
            raw["stubble"] = ("tetra", vol_cells(stub_tags, 4))
        if outer_vols:
            hexes = vol_cells(outer_vols, 5)
            tets = vol_cells(outer_vols, 4)
            if len(tets):
                raise MeshError(f"outer soil: {len(tets)} tetrahedra among the hexahedra (extrusion not recombined)")
            raw["outer_soil"] = ("hexahedron", hexes)
        used = np.unique(np.concatenate([c.ravel() for _, c in raw.values()]))
        tag2idx[used] = np.arange(len(used))
        node_of = np.full(int(tags.max()) + 1, -1, dtype=np.int64)
        node_of[tags] = np.arange(len(tags))
        nodes = coords[node_of[used]].astype(np.float64)
        parts_all = {k: (ct, tag2idx[c]) for k, (ct, c) in raw.items()}
    finally:
        if not was_init:
            gmsh.finalize()
    return _assemble(params, stubble, nodes, parts_all, timings, t0)


def _assemble(params, stubble, nodes, parts_all, timings, t0) -> MeshArrays:
    parts: dict = {}
    cell_level: dict = {}
    ct, soil = parts_all["inner_soil"]
    parts["inner_soil"] = ("tetra", soil)
    if "outer_soil" in parts_all:
        parts["outer_soil"] = parts_all["outer_soil"]
    stub_faces = np.zeros((0, 3), dtype=np.int64)
    if "stubble" in parts_all:
        _, sc = parts_all["stubble"]
        lev = _classify_stubble(stubble, nodes[sc].mean(axis=1))
        for k in [0] + stubble.levels():
            m = lev == k
            if not m.any():
                continue
            name = "stem" if k == 0 else f"root_level_{k}"
            parts[name] = ("tetra", sc[m])
            cell_level[name] = np.full(int(m.sum()), k, dtype=np.int64)
        stub_faces = _boundary_faces(sc, "tetra")
    # face sets
    X = nodes
    H, Rs = params.soil_height, params.soil_radius
    tol = 1e-6 * max(H, Rs)
    soil_b = _boundary_faces(soil, "tetra")
    fc = X[soil_b].mean(axis=1)
    key_stub = {tuple(sorted(f)) for f in stub_faces.tolist()}
    is_int = np.array([tuple(sorted(f)) in key_stub for f in soil_b.tolist()], dtype=bool) if len(key_stub) else np.zeros(len(soil_b), bool)
    faces = {
        "soil_bottom": ("triangle", soil_b[(np.abs(fc[:, 2] + H) < tol) & ~is_int]),
        "soil_top": ("triangle", soil_b[(np.abs(fc[:, 2]) < tol) & ~is_int]),
        "soil_side": ("triangle", soil_b[(np.abs(np.hypot(fc[:, 0], fc[:, 1]) - Rs) < 0.02 * Rs) & ~is_int
                                           & (np.abs(fc[:, 2] + H) > tol) & (np.abs(fc[:, 2]) > tol)]),
    }
    if len(stub_faces):
        faces["interface"] = ("triangle", soil_b[is_int])
        key_soil = {tuple(sorted(f)) for f in soil_b.tolist()}
        air = np.array([tuple(sorted(f)) not in key_soil for f in stub_faces.tolist()], dtype=bool)
        faces["stubble_surface_air"] = ("triangle", stub_faces[air])
    if "outer_soil" in parts:
        ob = _boundary_faces(parts["outer_soil"][1], "hexahedron")
        oc = X[ob].mean(axis=1)
        w = params.outer_half_width
        faces["outer_bottom"] = ("quad", ob[np.abs(oc[:, 2] + H) < tol])
        faces["outer_top"] = ("quad", ob[np.abs(oc[:, 2]) < tol])
        side = (np.abs(np.abs(oc[:, 0]) - w) < tol) | (np.abs(np.abs(oc[:, 1]) - w) < tol)
        faces["outer_sides"] = ("quad", ob[side & (np.abs(oc[:, 2] + H) > tol) & (np.abs(oc[:, 2]) > tol)])
        faces["outer_inner"] = ("quad", ob[(np.hypot(oc[:, 0], oc[:, 1]) < Rs + params.gap + 0.5 * params.size("outer_size"))
                                           & (np.abs(oc[:, 2] + H) > tol) & (np.abs(oc[:, 2]) > tol)])
    node_sets = {k: np.unique(c).astype(np.int64) for k, (_, c) in faces.items()}
    for k, (_, c) in parts.items():
        node_sets[k] = np.unique(c).astype(np.int64)
    q = {"parts": {}, "timings_s": timings}
    for k, (ct, c) in parts.items():
        if ct == "tetra":
            q["parts"][k] = tet_quality(nodes, c)
        else:
            q["parts"][k] = {"n": int(len(c))}
        q["parts"][k]["nodes"] = int(len(node_sets[k]))
    q["n_nodes"] = int(len(nodes))
    q["n_cells"] = int(sum(len(c) for _, c in parts.values()))
    soil_nodes = np.unique(np.concatenate([node_sets[k] for k in ("inner_soil", "outer_soil") if k in node_sets]))
    q["n_soil_nodes"] = int(len(soil_nodes))
    q["n_inner_soil_nodes"] = int(len(node_sets["inner_soil"]))
    if stubble is not None:
        q["stubble_clearance_mm"] = stubble.clearance / MM if math.isfinite(stubble.clearance) else None
        q["n_roots"] = len(stubble.roots)
    timings["total_s"] = time.perf_counter() - t0
    return MeshArrays(nodes=nodes, parts=parts, node_sets=node_sets, face_sets=faces, cell_level=cell_level,
                      quality=q, params=params.echo())


def build(params: CompositeParams | None = None, *, cache_dir: str | Path | None = None, use_cache: bool = True,
          isolate: bool = True, **overrides) -> MeshArrays:
    """Build (or load from the disk cache) the composite mesh of ``params`` (``overrides`` replace
    fields, e.g. ``build(resolution="coarse", stubble=False)``). ``isolate``: run gmsh in a forked
    child process so that a crash inside gmsh is reported as a :class:`MeshError`."""
    params = params or CompositeParams()
    if overrides:
        try:
            params = replace(params, **overrides)
        except TypeError as exc:
            raise MeshError(f"build: {exc}") from None
    params.validate()
    stubble = make_stubble(params) if params.stubble else None
    if stubble is not None:
        check_sizes(params, stubble)
    path = None
    if use_cache:
        cdir = Path(cache_dir) if cache_dir is not None else default_cache_dir()
        cdir.mkdir(parents=True, exist_ok=True)
        path = cdir / f"composite-{params.cache_key()}.npz"
        if path.is_file():
            m = MeshArrays.load(path)
            m.params = params.echo()
            m.quality["from_cache"] = str(path)
            return m
    m = _mesh_isolated(params, stubble) if isolate else _mesh_with_gmsh(params, stubble)
    if path is not None:
        m.save(path)
    return m


def _child(params, stubble, out):  # pragma: no cover - runs in the forked child
    try:
        _mesh_with_gmsh(params, stubble).save(Path(out))
    except MeshError as exc:
        Path(out + ".err").write_text(str(exc))
        os._exit(3)
    os._exit(0)


def _mesh_isolated(params: CompositeParams, stubble: Stubble | None) -> MeshArrays:
    """Mesh in a forked child process, so that a gmsh crash (e.g. "double free or corruption",
    seen with HXT on one thread for the default composite) becomes a MeshError here."""
    import multiprocessing as mp
    import tempfile

    with tempfile.TemporaryDirectory(prefix="spgfem-mesh-") as tmp:
        out = str(Path(tmp) / "mesh.npz")
        proc = mp.get_context("fork").Process(target=_child, args=(params, stubble, out))
        proc.start()
        proc.join()
        if Path(out + ".err").is_file():
            raise MeshError(Path(out + ".err").read_text())
        if proc.exitcode != 0 or not Path(out).is_file():
            raise MeshError(f"gmsh crashed while meshing (child exit code {proc.exitcode}); "
                            f"3D algorithm {params.size('algorithm3d')}, threads {params.threads}: try "
                            "algorithm3d=1 (Delaunay) or 10 (HXT), or another thread count")
        m = MeshArrays.load(Path(out))
    return m


def report(m: MeshArrays) -> str:
    """Human-readable quality report (counts per part, dihedral angles, radius ratios)."""
    q = m.quality
    lines = [f"nodes {q['n_nodes']}, cells {q['n_cells']}, soil nodes (SPG particles) {q['n_soil_nodes']} "
             f"(inner {q['n_inner_soil_nodes']})"]
    lines.append(f"{'part':16s} {'type':10s} {'cells':>9s} {'nodes':>8s} {'min dih':>8s} {'mean min':>8s} "
                 f"{'min rr':>7s} {'mean rr':>7s}")
    for k, (ct, c) in m.parts.items():
        p = q["parts"].get(k, {})
        if "min_dihedral_deg" in p:
            lines.append(f"{k:16s} {ct:10s} {len(c):9d} {p['nodes']:8d} {p['min_dihedral_deg']:8.2f} "
                         f"{p['mean_min_dihedral_deg']:8.2f} {p['min_radius_ratio']:7.3f} {p['mean_radius_ratio']:7.3f}")
        else:
            lines.append(f"{k:16s} {ct:10s} {len(c):9d} {p.get('nodes', 0):8d}")
    for k, (ct, c) in m.face_sets.items():
        lines.append(f"face set {k:20s} {ct:8s} {len(c):8d}")
    t = q.get("timings_s", {})
    if t:
        lines.append("timings: " + ", ".join(f"{k} {v:.1f}" if isinstance(v, float) else f"{k} {v}" for k, v in t.items()))
    if q.get("from_cache"):
        lines.append(f"(loaded from cache {q['from_cache']})")
    return "\n".join(lines)
