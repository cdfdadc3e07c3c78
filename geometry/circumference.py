"""Effective circumference of the branching roots (primary paper, Section 3.3.2, Eq. (8), Fig. 16).

For a horizontal plane at depth z (z = −depth):

    C(z)    total perimeter of all branching-root sections on the plane [mm] — computed here as the
            length of the root–soil interface on the plane: the boundary of the union of the root
            sections, without the parts inside the stem (a root's section inside the stem or inside
            a neighbouring root touches no soil);
    d_b1(z) distance of the outermost branching root from the centre [mm]: the largest r of any
            point on that boundary;
    C_e(z)  = C·d_b1/D                                                         (Eq. 8)

The paper states D = 200 mm ("the circumference of maize root-soil composite, D = 200 mm"), but its
own values at 50 mm depth (C = 1030.466, C_e = 607.480, d_b1 = 58.592 mm) give
D = C·d_b1/C_e = 99.39 mm, i.e. the radius 100 mm: both normalisations are reported.

Geometric slice: every root is a triangulated tube (:func:`geometry.stubble.tube_surface`, rings of
``n_around`` vertices at every centreline sample); each triangle crossing the plane contributes the
segment where it meets it (:func:`slice_triangles`, exact for the triangulated surface). Segments whose
midpoint lies inside the stem or inside another root are dropped. The same slicer takes any closed
triangle surface, e.g. the stubble's gmsh surface mesh (:func:`slice_triangles`).

Analytic cross-check (:func:`ellipse_estimate`): a straight tube of radius ρ whose axis makes the
angle φ with the vertical cuts a horizontal plane in an ellipse of semi-axes a = ρ/cosφ and b = ρ;
Ramanujan's second approximation of its perimeter,

    P ≈ π(a + b)·(1 + 3λ²/(10 + sqrt(4 − 3λ²))),   λ = (a − b)/(a + b),

summed over the roots crossing the plane (no overlap or stem correction: valid where the roots
are separate and locally straight over their section).
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .stubble import Stubble, StubbleParams, build_stubble, tube_surface
from .traits import MM, Traits, load_traits

PAPER_C_PEAK_MM = 1030.466     # primary paper Section 3.3.2: C at 50 mm depth
PAPER_CE_PEAK_MM = 607.480     # C_e at 50 mm depth
PAPER_DB1_PEAK_MM = 58.592     # d_b1 at 50 mm depth
PAPER_PEAK_DEPTH_MM = 50.0
PAPER_STABLE_FROM_MM = 120.0


def slice_triangles(V: np.ndarray, T: np.ndarray, z0: float) -> tuple[np.ndarray, np.ndarray]:
    """Segments where the plane z = z0 cuts the triangles ``T`` of vertices ``V``.

    Returns (a, b), each (k, 3): the two end points of every segment. Vertices exactly on the plane
    are shifted by 1e-12·scale upward (a symbolic perturbation) so no segment is counted twice.
    """
    V = np.asarray(V, dtype=float)
    T = np.asarray(T, dtype=np.int64)
    scale = max(float(np.ptp(V[:, 2])), 1e-9)
    h = V[:, 2] - z0
    h = np.where(h == 0.0, 1e-12 * scale, h)
    hs = h[T]                                   # (nt, 3)
    pos = hs > 0
    npos = pos.sum(axis=1)
    cut = (npos == 1) | (npos == 2)
    Tc, hc, pc = T[cut], hs[cut], pos[cut]
    # the lone vertex (the one on its own side) and the other two
    lone_is_pos = pc.sum(axis=1) == 1
    lone = np.where(lone_is_pos, np.argmax(pc, axis=1), np.argmax(~pc, axis=1))
    o1 = (lone + 1) % 3
    o2 = (lone + 2) % 3
    rows = np.arange(len(Tc))
    P0, P1, P2 = V[Tc[rows, lone]], V[Tc[rows, o1]], V[Tc[rows, o2]]
    h0, h1, h2 = hc[rows, lone], hc[rows, o1], hc[rows, o2]
    t1 = (h0 / (h0 - h1))[:, None]
    t2 = (h0 / (h0 - h2))[:, None]
    a = P0 + t1 * (P1 - P0)
    b = P0 + t2 * (P2 - P0)
    return a, b


@dataclass
class _Centrelines:
    pts: np.ndarray      # (m, 3) all centreline samples
    rad: np.ndarray      # (m,) local radius
    root: np.ndarray     # (m,) root id
    tree: object


def _centrelines(stubble: Stubble) -> _Centrelines:
    from scipy.spatial import cKDTree

    pts, rad, rid = [], [], []
    for k, r in enumerate(stubble.roots):
        # resample so that the spacing is ≤ 0.25 × local radius (inside tests to ~1 % of ρ)
        l = r.arclength
        step = 0.25 * float(r.radius.min())
        n = max(int(math.ceil(l[-1] / step)), 2)
        ls = np.linspace(0.0, l[-1], n + 1)
        P = np.column_stack([np.interp(ls, l, r.points[:, i]) for i in range(3)])
        pts.append(P)
        rad.append(np.interp(ls, l, r.radius))
        rid.append(np.full(len(ls), k))
    pts = np.vstack(pts)
    return _Centrelines(pts=pts, rad=np.concatenate(rad), root=np.concatenate(rid), tree=cKDTree(pts))


def _inside_other_root(cl: _Centrelines, x: np.ndarray, own: np.ndarray, k: int = 96) -> np.ndarray:
    """True where point x (n,3) lies strictly inside a root other than ``own`` (n,)."""
    if len(x) == 0:
        return np.zeros(0, dtype=bool)
    rmax = float(cl.rad.max())
    k = min(k, len(cl.pts))
    d, idx = cl.tree.query(x, k=k, distance_upper_bound=rmax)
    valid = idx < len(cl.pts)
    idc = np.where(valid, idx, 0)
    hit = valid & (d < cl.rad[idc] * (1.0 - 1e-9)) & (cl.root[idc] != own[:, None])
    return hit.any(axis=1)


def ramanujan_perimeter(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Ramanujan's second approximation of an ellipse perimeter (relative error < 4e-5 for a/b ≤ 5)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    lam = (a - b) / (a + b)
    return math.pi * (a + b) * (1.0 + 3.0 * lam ** 2 / (10.0 + np.sqrt(4.0 - 3.0 * lam ** 2)))


@dataclass
class Crossings:
    """Where the root centrelines cross a plane z = z0 (roots outside the stem only)."""

    root: np.ndarray        # (k,) root index in ``stubble.roots``
    point: np.ndarray       # (k, 3) crossing point [m]
    rho: np.ndarray         # (k,) local radius [m]
    cos_phi: np.ndarray     # (k,) |t_z|: cosine of the axis angle to the vertical
    on_arc: np.ndarray      # (k,) bool: the section (l ± ρ(tanφ + 1)) reaches the curved piece


def crossings(stubble: Stubble, z0: float) -> Crossings:
    """Crossings of every root centreline with the plane z = z0, outside the stem (l ≥ l_exit).
    The centrelines are monotone in z, so a root crosses a plane at most once."""
    rid, pts, rho, cphi, arc = [], [], [], [], []
    for k, r in enumerate(stubble.roots):
        z = r.points[:, 2]
        if not (z.min() <= z0 <= z.max()):
            continue
        i = int(np.searchsorted(-z, -z0))          # z decreasing along the root
        i = min(max(i, 1), len(z) - 1)
        j = i - 1
        t = 0.0 if z[i] == z[j] else (z0 - z[j]) / (z[i] - z[j])
        l = r.arclength[j] + t * (r.arclength[i] - r.arclength[j])
        if l < r.l_exit:
            continue
        rid.append(k)
        pts.append(r.points[j] + t * (r.points[i] - r.points[j]))
        rho.append(r.radius[j] + t * (r.radius[i] - r.radius[j]))
        tz = abs(np.interp(l, r.arclength, r.tangents[:, 2]))
        cphi.append(max(tz, 1e-9))
        Ls, a = r.segments["straight"], r.segments["arc"]
        # the section spans l ± ρ(tanφ + 1) along the axis: "on the arc" if that window meets the bend
        half = rho[-1] * (math.sqrt(max(1.0 - tz * tz, 0.0)) / max(tz, 1e-9) + 1.0)
        arc.append(bool(a > 0 and l + half > Ls and l - half < Ls + a))
    return Crossings(root=np.array(rid, dtype=np.int64), point=np.array(pts).reshape(-1, 3),
                     rho=np.array(rho), cos_phi=np.array(cphi), on_arc=np.array(arc, dtype=bool))


def ellipse_estimate(stubble: Stubble, z0: float) -> tuple[float, float, bool]:
    """Σ over roots crossing z = z0 of the ellipse perimeter (a = ρ/cosφ, b = ρ) [m]; the largest
    elongation 1/cosφ met; whether any crossing lies on a curved piece (then the estimate is
    only first-order: the section of a bent tube is not an ellipse, error ~ ρ·tanφ/ρ_c)."""
    c = crossings(stubble, z0)
    if len(c.root) == 0:
        return 0.0, 1.0, False
    per = ramanujan_perimeter(c.rho / c.cos_phi, c.rho)
    return float(per.sum()), float((1.0 / c.cos_phi).max()), bool(c.on_arc.any())


def normal_section_circumference(stubble: Stubble, z0: float) -> tuple[float, float]:
    """C_n = Σ over roots crossing z = z0 (outside the stem) of the perimeter 2πρ of the root's own
    (normal) cross-section [m], and d_b1 = the largest horizontal distance of a crossing root's
    centre from the axis [m]. This is the quantity the paper's published numbers follow: its
    C(50 mm) = 1030.466 mm equals π·Σ count·d of Table 4 (1030.442 mm)."""
    c = crossings(stubble, z0)
    if len(c.root) == 0:
        return 0.0, 0.0
    return float((2.0 * math.pi * c.rho).sum()), float(np.hypot(c.point[:, 0], c.point[:, 1]).max())


@dataclass
class CircumferenceTable:
    """C(z) by both definitions (module docstring), in mm.

    ``C_mm``/``d_b1_mm``: the paper-consistent normal-section circumference and the centre of the
    outermost crossing root; ``C_slice_mm``/``d_b1_slice_mm``: the horizontal slice (union of the
    sections, without the stem) and its outermost point; ``C_ellipse_mm``: the ellipse estimate of
    the slice; ``on_arc``: a crossing lies on a bent piece (ellipse estimate first-order only);
    ``excluded_mm``: slice boundary inside the stem or another root (0 where all sections are separate).
    """

    depth_mm: np.ndarray
    C_mm: np.ndarray
    d_b1_mm: np.ndarray
    C_slice_mm: np.ndarray
    d_b1_slice_mm: np.ndarray
    C_ellipse_mm: np.ndarray
    max_elongation: np.ndarray
    on_arc: np.ndarray
    excluded_mm: np.ndarray     # slice boundary dropped inside the stem / other roots (0: separate)

    def Ce_mm(self, D_mm: float, slice_: bool = False) -> np.ndarray:
        """C_e = C·d_b1/D (Eq. 8)."""
        if slice_:
            return self.C_slice_mm * self.d_b1_slice_mm / D_mm
        return self.C_mm * self.d_b1_mm / D_mm

    @property
    def peak_depth_mm(self) -> float:
        return float(self.depth_mm[int(np.argmax(self.C_mm))])

    @property
    def slice_peak_depth_mm(self) -> float:
        return float(self.depth_mm[int(np.argmax(self.C_slice_mm))])

    def write_csv(self, path: Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        cols = {"depth_mm": self.depth_mm, "C_mm": self.C_mm, "d_b1_mm": self.d_b1_mm,
                "Ce_D200_mm": self.Ce_mm(200.0), "Ce_D100_mm": self.Ce_mm(100.0),
                "C_slice_mm": self.C_slice_mm, "d_b1_slice_mm": self.d_b1_slice_mm,
                "Ce_slice_D200_mm": self.Ce_mm(200.0, True), "Ce_slice_D100_mm": self.Ce_mm(100.0, True),
                "C_ellipse_mm": self.C_ellipse_mm}
        with path.open("w", newline="") as fh:
            fh.write("# Effective circumference C_e = C*d_b1/D (primary paper Eq. 8); C = normal-section "
                     "circumference (paper-consistent), C_slice = horizontal slice; lengths in mm\n")
            w = csv.writer(fh)
            w.writerow(list(cols))
            for i in range(len(self.depth_mm)):
                w.writerow([f"{v[i]:.6f}" for v in cols.values()])
        return path


def circumference_at(stubble: Stubble, depth: float, n_around: int = 64, _cache: dict | None = None,
                     with_excluded: bool = False):
    """(C, d_b1) [m] at ``depth`` [m] by slicing the triangulated root tubes (module docstring);
    with ``with_excluded`` also the length [m] of the section boundaries dropped because they lie
    inside the stem or inside another root (0 where the sections are separate)."""
    cache = _cache if _cache is not None else {}
    if "surf" not in cache:
        surf = []
        for k, r in enumerate(stubble.roots):
            V, T = tube_surface(r, n_around=n_around, caps=True)
            surf.append((V, T, k))
        cache["surf"] = surf
        cache["cl"] = _centrelines(stubble)
    z0 = -depth
    A, B, own = [], [], []
    for V, T, k in cache["surf"]:
        zr = V[:, 2]
        if zr.min() > z0 or zr.max() < z0:
            continue
        a, b = slice_triangles(V, T, z0)
        A.append(a)
        B.append(b)
        own.append(np.full(len(a), k))
    if not A:
        return (0.0, 0.0, 0.0) if with_excluded else (0.0, 0.0)
    A, B, own = np.vstack(A), np.vstack(B), np.concatenate(own)
    mid = 0.5 * (A + B)
    keep = ~stubble.stem.contains(mid) & ~_inside_other_root(cache["cl"], mid, own)
    seg_all = np.linalg.norm(B - A, axis=1)
    excluded = float(seg_all[~keep].sum())
    if not keep.any():
        return (0.0, 0.0, excluded) if with_excluded else (0.0, 0.0)
    rr = np.hypot(np.concatenate([A[keep, 0], B[keep, 0]]), np.concatenate([A[keep, 1], B[keep, 1]]))
    out = (float(seg_all[keep].sum()), float(rr.max()))
    return out + (excluded,) if with_excluded else out


def circumference_profile(stubble: Stubble | None = None, depths_mm=None, n_around: int = 64) -> CircumferenceTable:
    """C(z) by both definitions at ``depths_mm`` (default 10, 20, …, 170 mm)."""
    stubble = stubble or build_stubble(load_traits())
    if depths_mm is None:
        depths_mm = np.arange(10.0, 171.0, 10.0)
    depths_mm = np.asarray(depths_mm, dtype=float)
    if depths_mm.ndim != 1 or len(depths_mm) == 0 or not np.all(np.isfinite(depths_mm)):
        raise ValueError(f"depths_mm = {depths_mm!r} must be a non-empty list of finite depths")
    cache: dict = {}
    rows = []
    for d in depths_mm:
        cs, bs, ex = circumference_at(stubble, d * MM, n_around=n_around, _cache=cache, with_excluded=True)
        cn, bn = normal_section_circumference(stubble, -d * MM)
        e, w, arc = ellipse_estimate(stubble, -d * MM)
        rows.append((cn / MM, bn / MM, cs / MM, bs / MM, e / MM, w, arc, ex / MM))
    a = list(zip(*rows))
    return CircumferenceTable(depth_mm=depths_mm, C_mm=np.array(a[0]), d_b1_mm=np.array(a[1]),
                              C_slice_mm=np.array(a[2]), d_b1_slice_mm=np.array(a[3]),
                              C_ellipse_mm=np.array(a[4]), max_elongation=np.array(a[5]),
                              on_arc=np.array(a[6], dtype=bool), excluded_mm=np.array(a[7]))


def plot_profile(table: CircumferenceTable, path: Path, title: str = "") -> Path:
    """Plot like the paper's Fig. 16: C and C_e vs depth, with the paper's values at 50 mm."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    ax.plot(table.depth_mm, table.C_mm, "o-", label="C, normal sections (paper-consistent)")
    ax.plot(table.depth_mm, table.Ce_mm(100.0), "s-", label="C_e = C·d_b1/D, D = 100 mm")
    ax.plot(table.depth_mm, table.Ce_mm(200.0), "^-", label="C_e, D = 200 mm")
    ax.plot(table.depth_mm, table.C_slice_mm, "--", color="C3", label="C_slice, horizontal slice")
    ax.plot(table.depth_mm, table.C_ellipse_mm, ":", color="grey", label="C_slice, ellipse estimate")
    ax.plot([PAPER_PEAK_DEPTH_MM], [PAPER_C_PEAK_MM], "k*", ms=12, label="paper C(50 mm) = 1030.466")
    ax.plot([PAPER_PEAK_DEPTH_MM], [PAPER_CE_PEAK_MM], "kP", ms=10, label="paper C_e(50 mm) = 607.480")
    ax.axvline(PAPER_STABLE_FROM_MM, color="k", lw=0.6, ls="--")
    ax.set_xlabel("depth [mm]")
    ax.set_ylabel("circumference [mm]")
    ax.set_title(title or "Branching-root circumference vs depth (cf. paper Fig. 16)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def profile_from_traits(traits_path=None, params: StubbleParams | None = None, depths_mm=None) -> CircumferenceTable:
    traits: Traits = load_traits(traits_path)
    return circumference_profile(build_stubble(traits, params), depths_mm)
