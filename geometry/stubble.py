"""Maize stubble from a traits table: stem with a rounded bottom and curved, tapered branching roots.

Frame and units: SI (metres); z up, the ground surface is z = 0, the stem axis is the z axis.
A depth h is z = −h.

Stem (primary paper Section 2.3.1 (2), ``data/maize_composite.toml``)
    Cylinder of radius R_s = d_stem/2 from the stem top z_top (Table 4 stem row: 84 mm above
    ground) down to z_b + c, closed by a half-ellipsoid cap of height c (``stem_cap``, default
    c = R_s, a hemisphere) whose lowest point z_b lies ``stem_below_first_level`` (65 mm, "the first
    layer branching roots are ... 70 mm above and 65 mm below") below the first root level. Stem
    radius at height z::

        R(z) = R_s                                  z ≥ z_b + c
        R(z) = R_s·sqrt(1 − ((z_b + c − z)/c)²)     z_b ≤ z < z_b + c

Branching root (one of the ``count`` roots of a level, azimuth ψ_j = ψ_0 + 2πj/count)
    A planar centreline in the (r, z) half-plane of azimuth ψ_j, parameterised by arclength l:

    1. start inside the stem at r_0 = ``start_inside``·R(−h), z_0 = −h (so that the overlap of
       neighbouring roots where they leave the stem is absorbed by the stem, GEOMETRY_NOTES.md);
    2. a straight run at the Table-4 angle θ to the stem axis (direction (sinθ, −cosθ)) of length
       L_s = (Δr − ρ_c(1 − cosθ)) / sinθ, with Δr = s − r_0;
    3. a circular arc of radius ρ_c (``bend_radius``, the curvature parameter, default 60 mm)
       bending *downward* from θ to vertical: horizontal travel ρ_c(1 − cosθ), drop ρ_c·sinθ.
       When Δr < ρ_c(1 − cosθ) there is no straight run and the arc tightens to
       ρ_c = Δr/(1 − cosθ);
    4. a vertical run at r = s down to the tip depth ``tip_depth`` (default 180 mm, the deepest
       measured composite, Section 3.1: "depth ranged from 100 to 180 mm").

    so that the root "reaches ``distance`` s from the centre at its lowest point" (Table 4) — the
    whole vertical run, tip included, lies at r = s. θ = 0 gives a straight vertical root at r = s
    (level 8, s = 0: on the stem axis below the stem's bottom). The paper gives no curvature; with
    ρ_c = 60 mm the Table-4 levels 1–5 turn vertical between 52 and 118 mm depth and levels 6–7 by
    154 mm, consistent with the paper's C(z) that "stabilised" from 120 mm (Section 3.3.2), where
    a vertical root of slowly varying diameter has a nearly constant section.

    Azimuths: level k's roots are at ψ_0 + 2πj/count. With ``azimuth_mode="stagger"`` (default) each
    level, in order, is rotated by the ψ_0 ∈ [0, 2π/count) (24 candidates) that maximises its smallest
    surface gap to the levels already placed (Table 4 gives no azimuths; with all ψ_0 = 0 roots of
    different levels in the same half-plane cross each other). ``Stubble.clearance`` is that gap.

    Diameter: d (Table 4) where the centreline leaves the stem surface, tapering linearly in l to
    ``taper``·d at the tip (default taper 0.7)::

        D(l) = d                                          l ≤ l_exit
        D(l) = d·(1 − (1 − taper)(l − l_exit)/(L − l_exit))   l > l_exit

    Why d at the stem: the paper's total circumference at 50 mm depth, 1030.466 mm, equals
    π·Σ count·d = π·328 mm = 1030.44 mm (0.002 %), i.e. its sections carry the Table-4 diameter
    near the stem. The taper profile is not given by the paper ("a rotating groove is used to
    roughly simulate the variation in branching root thickness"). The default 0.7 is a choice, and
    the deep part of C(z) depends on it: the variation of the normal-section C over 120–170 mm
    (verification D requires < 20 %, "the circumference value stabilised") measured 21.9 % for
    taper 0.5, 15.4 % for 0.6, 10.3 % for 0.7, 6.2 % for 0.8, 0 for 1.0 (no taper).
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np

from .traits import MM, Traits, TraitsError


@dataclass(frozen=True)
class StubbleParams:
    """Shape parameters of the rebuilt stubble (SI). Defaults documented in the module docstring."""

    taper: float = 0.7                    # tip diameter / diameter at the stem, (0, 1]
    bend_radius: float = 60.0 * MM        # ρ_c: radius of the downward bend [m], > 0
    tip_depth: float = 180.0 * MM         # depth of every root tip [m]
    start_inside: float = 0.5             # centreline start radius / local stem radius, [0, 1)
    stem_cap: float | None = None         # height of the rounded bottom [m]; None → stem radius
    stem_below_first_level: float = 65.0 * MM  # stem bottom below the first root level [m]
    stem_bottom_depth: float | None = None  # depth of the stem bottom [m]; None → first level + the above
    min_diameter: float = 0.3 * MM        # roots with a tip diameter below this are refused [m]
    samples_per_mm: float = 2.0           # centreline sampling density for slicing / classification
    azimuth_mode: str = "stagger"         # "stagger": rotate each level for the largest clearance; "table"
    azimuth_candidates: int = 24          # candidate rotations per level (stagger mode)

    def validate(self) -> None:
        def bad(name, val, rng):
            raise TraitsError(f"StubbleParams.{name} = {val!r} must lie in {rng}")
        if not (0.0 < self.taper <= 1.0):
            bad("taper", self.taper, "(0, 1]")
        if not (0.0 < self.bend_radius < 10.0):
            bad("bend_radius", self.bend_radius, "(0, 10) m")
        if not (0.0 < self.tip_depth < 10.0):
            bad("tip_depth", self.tip_depth, "(0, 10) m")
        if not (0.0 <= self.start_inside < 1.0):
            bad("start_inside", self.start_inside, "[0, 1)")
        if self.stem_cap is not None and not (0.0 < self.stem_cap < 1.0):
            bad("stem_cap", self.stem_cap, "(0, 1) m or None")
        if self.stem_bottom_depth is not None and not (-10.0 < self.stem_bottom_depth < 10.0):
            bad("stem_bottom_depth", self.stem_bottom_depth, "(-10, 10) m or None")
        if not (0.0 < self.stem_below_first_level < 10.0):
            bad("stem_below_first_level", self.stem_below_first_level, "(0, 10) m")
        if self.azimuth_mode not in ("stagger", "table"):
            bad("azimuth_mode", self.azimuth_mode, "{'stagger', 'table'}")
        if not (1 <= int(self.azimuth_candidates) <= 1000):
            bad("azimuth_candidates", self.azimuth_candidates, "[1, 1000]")
        if not (0.0 < self.samples_per_mm <= 100.0):
            bad("samples_per_mm", self.samples_per_mm, "(0, 100]")

    def key(self) -> tuple:
        return tuple(round(float(v), 12) if isinstance(v, float) else v for v in
                     (self.taper, self.bend_radius, self.tip_depth, self.start_inside, self.stem_cap,
                      self.stem_below_first_level, self.stem_bottom_depth, self.min_diameter, self.azimuth_mode,
                      self.azimuth_candidates))


@dataclass(frozen=True)
class Stem:
    radius: float   # R_s [m]
    top: float      # z of the top [m]
    bottom: float   # z_b of the lowest point [m]
    cap: float      # c, height of the rounded bottom [m]

    def radius_at(self, z: np.ndarray) -> np.ndarray:
        """R(z) [m]; 0 outside [bottom, top]."""
        z = np.asarray(z, dtype=float)
        zc = self.bottom + self.cap
        t = np.clip((zc - z) / self.cap, 0.0, 1.0)
        r = np.where(z >= zc, self.radius, self.radius * np.sqrt(np.clip(1.0 - t * t, 0.0, 1.0)))
        return np.where((z < self.bottom) | (z > self.top), 0.0, r)

    def contains(self, pts: np.ndarray) -> np.ndarray:
        pts = np.asarray(pts, dtype=float)
        r = np.hypot(pts[..., 0], pts[..., 1])
        return r < self.radius_at(pts[..., 2])


@dataclass
class Root:
    """One root: centreline samples (SI) and the geometric parameters that made it."""

    level: int
    index: int                 # position in the level's circular array
    azimuth: float             # ψ [rad]
    points: np.ndarray         # (m, 3) centreline [m]
    tangents: np.ndarray       # (m, 3) unit tangents
    arclength: np.ndarray      # (m,) [m]
    radius: np.ndarray         # (m,) local radius D(l)/2 [m]
    l_exit: float              # arclength where the centreline leaves the stem [m]
    segments: dict = field(default_factory=dict)   # arclengths of the straight/arc/vertical pieces

    @property
    def length(self) -> float:
        return float(self.arclength[-1])


@dataclass
class Stubble:
    traits: Traits
    params: StubbleParams
    stem: Stem
    roots: list[Root]
    clearance: float = float("inf")   # smallest gap between roots of different levels [m], outside the root
    # collars (l ≥ l_exit + 3ρ). Negative: some roots cross (Table 4 levels 3 and 4 must: their (r, z)
    # paths cross at 52.7 mm depth and 13 and 7 roots cannot all interleave); the fuse merges them.

    def levels(self) -> list[int]:
        return sorted({r.level for r in self.roots})

    def max_radius_reach(self) -> float:
        """Largest horizontal distance of any root surface point from the axis [m]."""
        return max(float(np.max(np.hypot(r.points[:, 0], r.points[:, 1]) + r.radius)) for r in self.roots)


def make_stem(traits: Traits, params: StubbleParams) -> Stem:
    R = 0.5 * traits.stem_diameter
    if params.stem_bottom_depth is not None:
        bottom = -params.stem_bottom_depth
    else:
        first = min((l.depth for l in traits.levels), default=0.0)
        bottom = -(first + params.stem_below_first_level)
    cap = R if params.stem_cap is None else params.stem_cap
    if bottom + cap > traits.stem_top:
        raise TraitsError(f"stem: the rounded bottom (height {cap / MM:g} mm, bottom at z = {bottom / MM:g} mm) "
                          f"does not fit below the stem top (z = {traits.stem_top / MM:g} mm)")
    return Stem(radius=R, top=traits.stem_top, bottom=bottom, cap=cap)


def _centreline(r0: float, z0: float, theta: float, s: float, rho_c: float, z_tip: float, n_per_m: float):
    """Sample the planar centreline (r(l), z(l)) and its tangent; see the module docstring."""
    pieces = []  # (kind, length)
    if theta < 1e-9:
        r0 = s
        Ls, Rc, arc = 0.0, 0.0, 0.0
    else:
        dr = s - r0
        Rc = min(rho_c, dr / (1.0 - math.cos(theta)))
        Ls = max(0.0, (dr - Rc * (1.0 - math.cos(theta))) / math.sin(theta))
        arc = Rc * theta
    z_arc_end = z0 - Ls * math.cos(theta) - Rc * math.sin(theta)
    Lv = z_arc_end - z_tip
    L = Ls + arc + Lv
    n = max(int(math.ceil(L * n_per_m)), 8)
    # put samples exactly at the piece boundaries
    l = np.unique(np.concatenate([np.linspace(0.0, L, n + 1), [Ls, Ls + arc]]))
    r = np.empty_like(l)
    z = np.empty_like(l)
    phi = np.empty_like(l)  # direction angle from the downward vertical
    m1 = l <= Ls
    r[m1] = r0 + l[m1] * math.sin(theta)
    z[m1] = z0 - l[m1] * math.cos(theta)
    phi[m1] = theta
    m2 = (l > Ls) & (l <= Ls + arc)
    if arc > 0:
        a = theta - (l[m2] - Ls) / Rc  # direction angle along the arc
        r1, z1 = r0 + Ls * math.sin(theta), z0 - Ls * math.cos(theta)
        r[m2] = r1 + Rc * (np.cos(a) - math.cos(theta))
        z[m2] = z1 - Rc * (math.sin(theta) - np.sin(a))
        phi[m2] = a
    m3 = l > Ls + arc
    r[m3] = s
    z[m3] = z_arc_end - (l[m3] - Ls - arc)
    phi[m3] = 0.0
    return l, r, z, phi, {"straight": Ls, "arc": arc, "vertical": Lv, "arc_radius": Rc, "z_vertical": z_arc_end}


def build_stubble(traits: Traits, params: StubbleParams | None = None) -> Stubble:
    """Centrelines and radii of every root (SI). Raises :class:`TraitsError` naming the level when a
    root cannot be built (lowest point inside the stem, bend reaching below the tip depth, ...)."""
    params = params or StubbleParams()
    params.validate()
    stem = make_stem(traits, params)
    z_tip = -params.tip_depth
    n_per_m = params.samples_per_mm / MM
    roots: list[Root] = []
    placed = _Placed()
    clearance = float("inf")
    for lev in traits.levels:
        z0 = -lev.depth
        if z0 <= z_tip:
            raise TraitsError(f"level {lev.level}: depth_mm = {lev.depth / MM:g} lies at or below the root tip "
                              f"depth {params.tip_depth / MM:g} mm (StubbleParams.tip_depth)")
        if lev.diameter * params.taper < params.min_diameter:
            raise TraitsError(f"level {lev.level}: tip diameter {lev.diameter * params.taper / MM:g} mm "
                              f"(mean_diameter_mm × taper) is below StubbleParams.min_diameter = "
                              f"{params.min_diameter / MM:g} mm")
        Rz = float(stem.radius_at(z0))
        r0 = params.start_inside * Rz
        if lev.angle >= 1e-9 and lev.distance <= r0 + 1e-9:
            raise TraitsError(f"level {lev.level}: distance_mm = {lev.distance / MM:g} does not reach beyond the "
                              f"root start (r = {r0 / MM:.3g} mm inside the stem); an inclined root needs a larger distance")
        l, r, z, phi, seg = _centreline(r0, z0, lev.angle, lev.distance, params.bend_radius, z_tip, n_per_m)
        if seg["vertical"] < 0:
            raise TraitsError(f"level {lev.level}: the root bends to vertical at depth {-seg['z_vertical'] / MM:.1f} mm, "
                              f"below the tip depth {params.tip_depth / MM:g} mm; raise StubbleParams.tip_depth "
                              "or lower bend_radius")
        # where the centreline leaves the stem
        inside = r < stem.radius_at(z)
        l_exit = float(l[np.argmax(~inside)]) if inside.any() else 0.0
        if (~inside).sum() == 0:
            raise TraitsError(f"level {lev.level}: the root lies entirely inside the stem")
        L = l[-1]
        frac = np.clip((l - l_exit) / max(L - l_exit, 1e-12), 0.0, 1.0)
        radius = 0.5 * lev.diameter * (1.0 - (1.0 - params.taper) * frac)
        template = (r, z, phi, l, radius, l_exit, seg)
        if params.azimuth_mode == "stagger" and placed:
            psi0, gap = _best_rotation(template, lev.count, placed, params.azimuth_candidates, lev.azimuth0)
        else:
            psi0 = lev.azimuth0
            gap = _gap(template, lev.count, psi0, placed) if placed else float("inf")
        clearance = min(clearance, gap)
        level_pts = []
        for j in range(lev.count):
            psi = psi0 + 2.0 * math.pi * j / lev.count
            c, s_ = math.cos(psi), math.sin(psi)
            pts = np.column_stack([r * c, r * s_, z])
            tan = np.column_stack([np.sin(phi) * c, np.sin(phi) * s_, -np.cos(phi)])
            roots.append(Root(level=lev.level, index=j, azimuth=psi, points=pts, tangents=tan, arclength=l.copy(),
                              radius=radius.copy(), l_exit=l_exit, segments=dict(seg)))
        placed.add(*_level_points(template, lev.count, psi0))
    return Stubble(traits=traits, params=params, stem=stem, roots=roots, clearance=clearance)


def _level_points(template, count: int, psi0: float):
    """Centreline samples of a whole level rotated by psi0 (about 1 per mm, outside the root collar
    l ≥ l_exit + 3ρ_base, where overlaps with neighbours are absorbed by the fuse), and radii."""
    r, z, _phi, l, radius, l_exit, _seg = template
    mask = l >= l_exit + 3.0 * radius[0]
    step = max(1, int(round(len(l) / max(l[-1] / MM, 1.0))))
    idx = np.nonzero(mask)[0][::step]
    r, z, radius = r[idx], z[idx], radius[idx]
    psi = psi0 + 2.0 * np.pi * np.arange(count) / count
    P = np.stack([np.outer(np.cos(psi), r), np.outer(np.sin(psi), r), np.broadcast_to(z, (count, len(z)))], -1)
    return P.reshape(-1, 3), np.tile(radius, count)


class _Placed:
    """Samples of the levels placed so far, with one KD-tree."""

    def __init__(self):
        self.P = np.zeros((0, 3))
        self.rad = np.zeros(0)
        self.tree = None

    def __bool__(self):
        return len(self.P) > 0

    def add(self, P, rad):
        from scipy.spatial import cKDTree

        self.P = np.vstack([self.P, P])
        self.rad = np.concatenate([self.rad, rad])
        self.tree = cKDTree(self.P) if len(self.P) else None


def _gap(template, count: int, psi0: float, placed: _Placed) -> float:
    """Smallest surface gap between this level (rotated by psi0) and the already placed levels:
    min over sample pairs of |x_i − x_j| − ρ_i − ρ_j [m] (negative: the roots intersect)."""
    P, rad = _level_points(template, count, psi0)
    if len(P) == 0 or not placed:
        return float("inf")
    k = min(4, len(placed.P))
    d, idx = placed.tree.query(P, k=k)
    d = d.reshape(len(P), -1)
    idx = idx.reshape(len(P), -1)
    return float(np.min(d - rad[:, None] - placed.rad[idx]))


def _best_rotation(template, count: int, placed: _Placed, n_cand: int, psi_base: float) -> tuple[float, float]:
    """Rotation ψ0 ∈ ψ_base + [0, 2π/count) (``n_cand`` candidates) maximising :func:`_gap`;
    ties go to the smallest rotation, so the result is deterministic."""
    cands = psi_base + 2.0 * np.pi / count * np.arange(n_cand) / n_cand
    gaps = np.array([_gap(template, count, float(p), placed) for p in cands])
    k = int(np.argmax(gaps))
    return float(cands[k]), float(gaps[k])


def check_in_soil(stubble: Stubble, soil_radius: float, soil_height: float, clearance: float,
                  mode: str = "refuse") -> list[str]:
    """Check every root surface stays inside the soil cylinder (r ≤ R − clearance, z ≥ −H + clearance).

    ``mode="refuse"`` raises :class:`TraitsError` naming the level; ``"clip"`` returns the warnings
    (the mesher then intersects the stubble with the soil cylinder: a clipped root ends flush with
    the soil side or bottom) and emits them.
    """
    if mode not in ("refuse", "clip"):
        raise TraitsError(f"outside_soil = {mode!r} must be 'refuse' or 'clip'")
    msgs = []
    for lev in stubble.levels():
        rs = [r for r in stubble.roots if r.level == lev]
        reach = max(float(np.max(np.hypot(r.points[:, 0], r.points[:, 1]) + r.radius)) for r in rs)
        low = min(float(np.min(r.points[:, 2] - r.radius)) for r in rs)
        if reach > soil_radius - clearance:
            msgs.append(f"level {lev}: roots reach r = {reach / MM:.2f} mm, beyond the soil radius "
                        f"{soil_radius / MM:g} mm less the clearance {clearance / MM:g} mm")
        if low < -soil_height + clearance:
            msgs.append(f"level {lev}: roots reach depth {-low / MM:.2f} mm, below the soil bottom "
                        f"{soil_height / MM:g} mm less the clearance {clearance / MM:g} mm")
    if msgs and mode == "refuse":
        raise TraitsError(msgs[0] + " (set outside_soil='clip' to clip it with a warning)")
    for m in msgs:
        warnings.warn(m + ": clipped", stacklevel=2)
    return msgs


def root_stations(root: Root, max_angle: float = math.radians(12.0), max_step: float = 25.0 * MM,
                  max_aspect: float = 3.0) -> np.ndarray:
    """Indices of the centreline samples used as loft sections: both ends, every piece boundary,
    enough on the arc that the tangent turns ≤ ``max_angle`` between stations, and a spacing of at
    most ``max_step`` and ``max_aspect`` × the local circumference (each ruled face between two
    sections then has a well-shaped parametric domain for the surface mesher)."""
    l = root.arclength
    max_step = min(max_step, max_aspect * 2.0 * math.pi * float(root.radius.min()))
    seg = root.segments
    Ls, arc = seg["straight"], seg["arc"]
    targets = [0.0, Ls, Ls + arc, l[-1]]
    if arc > 0:
        n_arc = max(1, int(math.ceil((arc / seg["arc_radius"]) / max_angle)), int(math.ceil(arc / max_step)))
        targets += list(np.linspace(Ls, Ls + arc, n_arc + 1))
    if root.l_exit > 0:
        targets.append(root.l_exit)
    # straight pieces: limited step
    for a, b in ((0.0, Ls), (Ls + arc, l[-1])):
        if b - a > max_step:
            targets += list(np.linspace(a, b, int(math.ceil((b - a) / max_step)) + 1))
    idx = np.unique([int(np.argmin(np.abs(l - t))) for t in targets])
    # drop stations closer than 1 mm (except the ends) to keep the loft well conditioned
    keep = [idx[0]]
    for i in idx[1:]:
        if l[i] - l[keep[-1]] >= 1.0 * MM or i == idx[-1]:
            if i == idx[-1] and l[i] - l[keep[-1]] < 1.0 * MM and len(keep) > 1:
                keep[-1] = i
            else:
                keep.append(i)
    return np.array(keep, dtype=np.int64)


def tube_surface(root: Root, n_around: int = 48, caps: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Triangulated tube surface of a root (vertices (m·n_around [+2], 3), triangles (k, 3) int64).

    Rings of ``n_around`` vertices at every centreline sample, in the plane normal to the tangent;
    each ring is the circle of the local radius. Used by the effective-circumference slicer.
    """
    P, T, rad = root.points, root.tangents, root.radius
    # a normal frame: e1 = horizontal unit vector normal to the (planar) root plane, e2 = T × e1
    psi = root.azimuth
    e1 = np.array([-math.sin(psi), math.cos(psi), 0.0])
    e2 = np.cross(T, e1)
    e2 /= np.linalg.norm(e2, axis=1)[:, None]
    a = 2.0 * math.pi * np.arange(n_around) / n_around
    ca, sa = np.cos(a), np.sin(a)
    V = (P[:, None, :] + rad[:, None, None] * (ca[None, :, None] * e1[None, None, :] + sa[None, :, None] * e2[:, None, :]))
    m = len(P)
    V = V.reshape(-1, 3)
    i = np.arange(m - 1)[:, None] * n_around
    j = np.arange(n_around)[None, :]
    jn = (j + 1) % n_around
    v00, v01, v10, v11 = i + j, i + jn, i + n_around + j, i + n_around + jn
    tris = np.concatenate([np.stack([v00, v10, v11], -1).reshape(-1, 3), np.stack([v00, v11, v01], -1).reshape(-1, 3)])
    if caps:
        c0 = len(V)
        V = np.vstack([V, P[0], P[-1]])
        first = np.arange(n_around)
        last = (m - 1) * n_around + np.arange(n_around)
        tris = np.concatenate([tris, np.stack([np.full(n_around, c0), first[(j[0] + 1) % n_around], first], -1),
                               np.stack([np.full(n_around, c0 + 1), last, last[(j[0] + 1) % n_around]], -1)])
    return V, tris.astype(np.int64)
