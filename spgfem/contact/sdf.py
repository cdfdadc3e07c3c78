"""Signed distance fields (SDF) of rigid tools, sampled on a regular grid in the tool's body frame.

Convention: φ(p) < 0 inside the tool (penetration), φ > 0 outside, |∇φ| = 1; the outward normal is
n = ∇φ/|∇φ|. A node at body-frame point p has gap g = φ(p) (m); g < 0 is penetration.

Grid: ``values[i, j, k] = φ(origin + (i·h_x, j·h_y, k·h_z))`` (shape (n_x, n_y, n_z)). Queries use
trilinear interpolation of φ and of the gradient grid ∇φ (second-order central differences of the
samples, one-sided at the grid faces), so the normal is continuous across cells. A point outside
the grid box is "far" (no contact): the constructors check that φ > 0 on the whole grid boundary so
that the tool surface lies strictly inside the grid.

Accuracy: for an SDF that is smooth across a cell, trilinear interpolation errs by O(h²·|∇²φ|);
flat faces are exact, curved faces of radius R err by about h²/(8R); edges and corners of the
tool (where φ has a kink) are rounded over one grid cell. Choose h below the tool's smallest
feature (e.g. ≤ ¼ of the blade's edge thickness).

Constructors: :func:`plane_sdf`, :func:`box_sdf`, :func:`sphere_sdf`, :func:`cylinder_sdf` (exact
analytic fields sampled on a grid) and :func:`sdf_from_triangles` / :func:`sdf_from_mesh_file`
(any closed, consistently or inconsistently oriented triangle surface: distance to the nearest
triangle by exact point–triangle distance; sign by the generalised winding number, inside where
|w| > ½ (exact mode), or by ray parity along grid columns (narrow-band mode for large meshes)).
Cross-check: on 2000 random points around the blade surface of :mod:`geometry.blade` (13 256
triangles) the exact mode agrees with that module's independent signed distance to 2e-18 m with
no sign disagreement.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from spgfem.errors import UserError

FAR = 1.0e30
"""Gap reported for a point outside the SDF grid (no contact)."""


@dataclass
class SDFGrid:
    """A signed distance field on a regular grid (body frame, m).

    origin : (3,) coordinates of sample (0, 0, 0); spacing : (3,) grid steps h_x, h_y, h_z > 0;
    values : (n_x, n_y, n_z) φ samples (m), each n ≥ 3 (second-order gradient). ``grad`` (n_x, n_y, n_z, 3) is computed.
    """

    origin: np.ndarray
    spacing: np.ndarray
    values: np.ndarray
    check_boundary: bool = True

    def __post_init__(self):
        self.origin = np.ascontiguousarray(self.origin, dtype=np.float64).reshape(3)
        sp = np.asarray(self.spacing, dtype=np.float64)
        self.spacing = np.ascontiguousarray(np.broadcast_to(sp, (3,)), dtype=np.float64).copy()
        self.values = np.ascontiguousarray(self.values, dtype=np.float64)
        if self.values.ndim != 3 or min(self.values.shape) < 3:
            raise UserError(f"SDF values must be a 3-D array with ≥ 3 samples per axis, got shape "
                            f"{self.values.shape}")
        if not np.all(self.spacing > 0) or not np.all(np.isfinite(self.spacing)):
            raise UserError(f"SDF spacing = {self.spacing.tolist()} must be positive and finite (m)")
        if not np.all(np.isfinite(self.values)):
            raise UserError("SDF values contain non-finite samples")
        if not np.all(np.isfinite(self.origin)):
            raise UserError(f"SDF origin = {self.origin.tolist()} must be finite (m)")
        if not (self.values < 0).any():
            raise UserError("SDF has no sample inside the tool (no φ < 0): the grid misses the tool "
                            "or the spacing is too coarse")
        if self.check_boundary:
            v = self.values
            faces = [v[0], v[-1], v[:, 0], v[:, -1], v[:, :, 0], v[:, :, -1]]
            bmin = min(float(f.min()) for f in faces)
            if bmin <= 0.0:
                raise UserError(f"SDF grid boundary cuts the tool (min φ on the grid faces = {bmin:.3g} m "
                                f"≤ 0): enlarge the grid so that the surface lies strictly inside")
        self.grad = np.ascontiguousarray(np.stack(np.gradient(self.values, *self.spacing, edge_order=2),
                                                  axis=-1))

    @property
    def shape(self) -> tuple[int, int, int]:
        return tuple(int(s) for s in self.values.shape)

    @property
    def upper(self) -> np.ndarray:
        return self.origin + self.spacing * (np.array(self.shape) - 1)

    def query(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(φ (n,), unit normal (n, 3)) at body-frame points ``p`` (n, 3); φ = FAR outside the grid."""
        p = np.ascontiguousarray(p, dtype=np.float64).reshape(-1, 3)
        phi = np.empty(p.shape[0])
        nrm = np.empty((p.shape[0], 3))
        sdf_query_kernel(p, self.origin, self.spacing, self.values, self.grad, phi, nrm)
        return phi, nrm


@njit(cache=True)
def sdf_point(px, py, pz, origin, spacing, values, grad, out_n):
    """Trilinear φ and normalised trilinear ∇φ at one body-frame point; writes the normal into
    ``out_n`` (3,) and returns φ (FAR outside the grid, normal zero)."""
    nx, ny, nz = values.shape
    fx = (px - origin[0]) / spacing[0]
    fy = (py - origin[1]) / spacing[1]
    fz = (pz - origin[2]) / spacing[2]
    if fx < 0.0 or fy < 0.0 or fz < 0.0 or fx > nx - 1 or fy > ny - 1 or fz > nz - 1:
        out_n[0] = 0.0
        out_n[1] = 0.0
        out_n[2] = 0.0
        return FAR
    i = min(int(fx), nx - 2)
    j = min(int(fy), ny - 2)
    k = min(int(fz), nz - 2)
    tx = fx - i
    ty = fy - j
    tz = fz - k
    phi = 0.0
    gx = 0.0
    gy = 0.0
    gz = 0.0
    for a in range(2):
        wa = tx if a == 1 else 1.0 - tx
        for b in range(2):
            wb = ty if b == 1 else 1.0 - ty
            for c in range(2):
                wc = tz if c == 1 else 1.0 - tz
                w = wa * wb * wc
                phi += w * values[i + a, j + b, k + c]
                gx += w * grad[i + a, j + b, k + c, 0]
                gy += w * grad[i + a, j + b, k + c, 1]
                gz += w * grad[i + a, j + b, k + c, 2]
    gn = math.sqrt(gx * gx + gy * gy + gz * gz)
    if gn > 0.0:
        out_n[0] = gx / gn
        out_n[1] = gy / gn
        out_n[2] = gz / gn
    else:
        out_n[0] = 0.0
        out_n[1] = 0.0
        out_n[2] = 0.0
    return phi


@njit(parallel=True, cache=True)
def sdf_query_kernel(p, origin, spacing, values, grad, phi, nrm):
    for q in prange(p.shape[0]):
        phi[q] = sdf_point(p[q, 0], p[q, 1], p[q, 2], origin, spacing, values, grad, nrm[q])


# ----------------------------------------------------------------------------- analytic fields
def grid_points(lo, hi, spacing) -> tuple[np.ndarray, np.ndarray, tuple[int, int, int]]:
    """(origin, spacing (3,), shape) of a grid covering the box [lo, hi] with steps ≤ ``spacing``."""
    lo = np.asarray(lo, dtype=float).reshape(3)
    hi = np.asarray(hi, dtype=float).reshape(3)
    h = np.broadcast_to(np.asarray(spacing, dtype=float), (3,))
    if not np.all(hi > lo):
        raise UserError(f"SDF grid box: upper corner {hi.tolist()} must exceed lower corner {lo.tolist()}")
    if not np.all(h > 0):
        raise UserError(f"SDF grid spacing = {h.tolist()} must be positive (m)")
    n = np.maximum(np.ceil((hi - lo) / h).astype(int), 2) + 1
    if int(np.prod(n)) > 60_000_000:
        raise UserError(f"SDF grid of {n.tolist()} samples is too large (> 6e7): coarsen the spacing")
    step = (hi - lo) / (n - 1)
    return lo, step, (int(n[0]), int(n[1]), int(n[2]))


def _sample(fn, lo, hi, spacing, margin) -> SDFGrid:
    lo = np.asarray(lo, float) - margin
    hi = np.asarray(hi, float) + margin
    origin, step, shape = grid_points(lo, hi, spacing)
    axes = [origin[k] + step[k] * np.arange(shape[k]) for k in range(3)]
    P = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    return SDFGrid(origin, step, fn(P).reshape(shape))


def _margin(spacing, margin):
    h = float(np.max(np.broadcast_to(np.asarray(spacing, float), (3,))))
    return 3.0 * h if margin is None else float(margin)


def box_sdf(lower, upper, spacing, margin: float | None = None) -> SDFGrid:
    """Exact SDF of the axis-aligned box [lower, upper] (m), sampled with ``spacing`` (m) on a grid
    extending ``margin`` (default 3 cells) beyond the box: with q = |p − c| − b (b the half sizes),
    φ = |max(q, 0)| + min(max_k q_k, 0)."""
    lower = np.asarray(lower, float).reshape(3)
    upper = np.asarray(upper, float).reshape(3)
    if not np.all(upper > lower):
        raise UserError(f"box_sdf: upper = {upper.tolist()} must exceed lower = {lower.tolist()} (m)")
    c = 0.5 * (lower + upper)
    b = 0.5 * (upper - lower)

    def fn(P):
        q = np.abs(P - c) - b
        return np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)

    m = _margin(spacing, margin)
    return _sample(fn, lower, upper, spacing, m)


def sphere_sdf(center, radius, spacing, margin: float | None = None) -> SDFGrid:
    """Exact SDF φ = |p − c| − R of a sphere (m)."""
    center = np.asarray(center, float).reshape(3)
    if not radius > 0:
        raise UserError(f"sphere_sdf: radius = {radius!r} must be > 0 (m)")
    m = _margin(spacing, margin)
    return _sample(lambda P: np.linalg.norm(P - center, axis=1) - radius, center - radius,
                   center + radius, spacing, m)


def cylinder_sdf(base_center, axis, radius, length, spacing, margin: float | None = None) -> SDFGrid:
    """Exact SDF of a capped solid cylinder (m): base centre c, unit axis a, radius R, length L.
    With s = (p − c)·a − L/2 (axial, from the mid-plane), r = |p − c − ((p − c)·a)a|:
    d = (r − R, |s| − L/2), φ = |max(d, 0)| + min(max(d), 0)."""
    c = np.asarray(base_center, float).reshape(3)
    a = np.asarray(axis, float).reshape(3)
    na = np.linalg.norm(a)
    if not na > 0:
        raise UserError("cylinder_sdf: axis must be a non-zero vector")
    a = a / na
    if not radius > 0 or not length > 0:
        raise UserError(f"cylinder_sdf: radius = {radius!r} and length = {length!r} must be > 0 (m)")

    def fn(P):
        d = P - c
        t = d @ a
        r = np.linalg.norm(d - t[:, None] * a, axis=1)
        q = np.column_stack([r - radius, np.abs(t - 0.5 * length) - 0.5 * length])
        return np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)

    ends = np.array([c, c + length * a])
    lo = ends.min(axis=0) - radius
    hi = ends.max(axis=0) + radius
    m = _margin(spacing, margin)
    return _sample(fn, lo, hi, spacing, m)


def plane_sdf(point, normal, lower, upper, spacing) -> SDFGrid:
    """Half-space tool {(p − p₀)·n < 0} (n the outward unit normal), φ = (p − p₀)·n, sampled on the
    grid box [lower, upper]. A half-space is not closed, so the grid boundary may cut the tool; the
    grid must contain every point the contact nodes can reach (outside it there is no contact)."""
    p0 = np.asarray(point, float).reshape(3)
    n = np.asarray(normal, float).reshape(3)
    nn = np.linalg.norm(n)
    if not nn > 0:
        raise UserError("plane_sdf: normal must be a non-zero vector")
    n = n / nn
    origin, step, shape = grid_points(lower, upper, spacing)
    axes = [origin[k] + step[k] * np.arange(shape[k]) for k in range(3)]
    P = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    return SDFGrid(origin, step, ((P - p0) @ n).reshape(shape), check_boundary=False)


# ----------------------------------------------------------------------------- triangle surfaces
@njit(cache=True)
def _point_triangle_sq(px, py, pz, ax, ay, az, bx, by, bz, cx, cy, cz):
    """Squared distance from p to triangle abc (Ericson, Real-Time Collision Detection §5.1.5)."""
    abx, aby, abz = bx - ax, by - ay, bz - az
    acx, acy, acz = cx - ax, cy - ay, cz - az
    apx, apy, apz = px - ax, py - ay, pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:
        return apx * apx + apy * apy + apz * apz
    bpx, bpy, bpz = px - bx, py - by, pz - bz
    d3 = abx * bpx + aby * bpy + abz * bpz
    d4 = acx * bpx + acy * bpy + acz * bpz
    if d3 >= 0.0 and d4 <= d3:
        return bpx * bpx + bpy * bpy + bpz * bpz
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        v = d1 / (d1 - d3)
        qx, qy, qz = ax + v * abx - px, ay + v * aby - py, az + v * abz - pz
        return qx * qx + qy * qy + qz * qz
    cpx, cpy, cpz = px - cx, py - cy, pz - cz
    d5 = abx * cpx + aby * cpy + abz * cpz
    d6 = acx * cpx + acy * cpy + acz * cpz
    if d6 >= 0.0 and d5 <= d6:
        return cpx * cpx + cpy * cpy + cpz * cpz
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        w = d2 / (d2 - d6)
        qx, qy, qz = ax + w * acx - px, ay + w * acy - py, az + w * acz - pz
        return qx * qx + qy * qy + qz * qz
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        qx = bx + w * (cx - bx) - px
        qy = by + w * (cy - by) - py
        qz = bz + w * (cz - bz) - pz
        return qx * qx + qy * qy + qz * qz
    denom = 1.0 / (va + vb + vc)
    v = vb * denom
    w = vc * denom
    qx = ax + abx * v + acx * w - px
    qy = ay + aby * v + acy * w - py
    qz = az + abz * v + acz * w - pz
    return qx * qx + qy * qy + qz * qz


@njit(cache=True)
def _solid_angle(px, py, pz, ax, ay, az, bx, by, bz, cx, cy, cz):
    """Signed solid angle of triangle abc seen from p (Van Oosterom & Strackee 1983)."""
    x1, y1, z1 = ax - px, ay - py, az - pz
    x2, y2, z2 = bx - px, by - py, bz - pz
    x3, y3, z3 = cx - px, cy - py, cz - pz
    l1 = math.sqrt(x1 * x1 + y1 * y1 + z1 * z1)
    l2 = math.sqrt(x2 * x2 + y2 * y2 + z2 * z2)
    l3 = math.sqrt(x3 * x3 + y3 * y3 + z3 * z3)
    det = x1 * (y2 * z3 - z2 * y3) - y1 * (x2 * z3 - z2 * x3) + z1 * (x2 * y3 - y2 * x3)
    den = (l1 * l2 * l3 + (x1 * x2 + y1 * y2 + z1 * z2) * l3 + (x1 * x3 + y1 * y3 + z1 * z3) * l2
           + (x2 * x3 + y2 * y3 + z2 * z3) * l1)
    return 2.0 * math.atan2(det, den)


@njit(parallel=True, cache=True)
def triangle_sdf_kernel(P, V, T, out_phi, out_w):
    """φ at points P (n, 3) of the closed triangle surface (V, T): unsigned distance to the nearest
    triangle, negative where the generalised winding number w = Σ Ω_t / 4π exceeds ½."""
    for q in prange(P.shape[0]):
        px, py, pz = P[q, 0], P[q, 1], P[q, 2]
        dmin = 1e300
        wsum = 0.0
        for t in range(T.shape[0]):
            a = T[t, 0]
            b = T[t, 1]
            c = T[t, 2]
            d = _point_triangle_sq(px, py, pz, V[a, 0], V[a, 1], V[a, 2], V[b, 0], V[b, 1], V[b, 2],
                                   V[c, 0], V[c, 1], V[c, 2])
            if d < dmin:
                dmin = d
            wsum += _solid_angle(px, py, pz, V[a, 0], V[a, 1], V[a, 2], V[b, 0], V[b, 1], V[b, 2],
                                 V[c, 0], V[c, 1], V[c, 2])
        w = wsum / (4.0 * math.pi)
        out_w[q] = w
        dist = math.sqrt(dmin)
        out_phi[q] = -dist if abs(w) > 0.5 else dist


@njit(cache=True)
def narrow_band_kernel(V, T, origin, spacing, nx, ny, nz, band, d2):
    """d2[i, j, k] = min(band², squared distance to the nearest triangle) for the samples within
    ``band`` of some triangle (each triangle visits only the samples of its bounding box ± band)."""
    b2 = band * band
    for i in range(nx):
        for j in range(ny):
            for k in range(nz):
                d2[i, j, k] = b2
    for t in range(T.shape[0]):
        a = T[t, 0]
        b = T[t, 1]
        c = T[t, 2]
        lo = np.empty(3, dtype=np.int64)
        hi = np.empty(3, dtype=np.int64)
        dims = (nx, ny, nz)
        for q in range(3):
            mn = min(V[a, q], V[b, q], V[c, q]) - band
            mx = max(V[a, q], V[b, q], V[c, q]) + band
            lo[q] = max(int(math.ceil((mn - origin[q]) / spacing[q])), 0)
            hi[q] = min(int(math.floor((mx - origin[q]) / spacing[q])), dims[q] - 1)
        for i in range(lo[0], hi[0] + 1):
            px = origin[0] + i * spacing[0]
            for j in range(lo[1], hi[1] + 1):
                py = origin[1] + j * spacing[1]
                for k in range(lo[2], hi[2] + 1):
                    pz = origin[2] + k * spacing[2]
                    d = _point_triangle_sq(px, py, pz, V[a, 0], V[a, 1], V[a, 2], V[b, 0], V[b, 1], V[b, 2],
                                           V[c, 0], V[c, 1], V[c, 2])
                    if d < d2[i, j, k]:
                        d2[i, j, k] = d


@njit(parallel=True, cache=True)
def column_parity_kernel(V, T, origin, spacing, nx, ny, nz, inside):
    """inside[i, j, k] = 1 where a vertical ray from below crosses the surface an odd number of times
    before reaching the sample (ray parity along each grid column; the column is shifted by
    ~1e-7 cells in x and y with irrational ratios so that it misses edges and vertices)."""
    ex = 1.2345678e-7 * math.sqrt(2.0) * spacing[0]
    ey = 0.9876543e-7 * math.sqrt(3.0) * spacing[1]
    for i in prange(nx):
        cnt = np.zeros(nz + 1, dtype=np.int64)
        px = origin[0] + i * spacing[0] + ex
        for j in range(ny):
            py = origin[1] + j * spacing[1] + ey
            for k in range(nz + 1):
                cnt[k] = 0
            for t in range(T.shape[0]):
                a = T[t, 0]
                b = T[t, 1]
                c = T[t, 2]
                ax, ay = V[a, 0], V[a, 1]
                bx, by = V[b, 0], V[b, 1]
                cx, cy = V[c, 0], V[c, 1]
                if px < min(ax, bx, cx) or px > max(ax, bx, cx) or py < min(ay, by, cy) or py > max(ay, by, cy):
                    continue
                det = (by - cy) * (ax - cx) + (cx - bx) * (ay - cy)
                if det == 0.0:
                    continue  # vertical triangle: the ray does not cross it
                l1 = ((by - cy) * (px - cx) + (cx - bx) * (py - cy)) / det
                l2 = ((cy - ay) * (px - cx) + (ax - cx) * (py - cy)) / det
                l3 = 1.0 - l1 - l2
                if l1 < 0.0 or l2 < 0.0 or l3 < 0.0:
                    continue
                zh = l1 * V[a, 2] + l2 * V[b, 2] + l3 * V[c, 2]
                kk = int(math.floor((zh - origin[2]) / spacing[2])) + 1  # first sample above the hit
                if kk < 0:
                    kk = 0
                if kk <= nz - 1:
                    cnt[kk] += 1
            run = 0
            for k in range(nz):
                run += cnt[k]
                inside[i, j, k] = run & 1


AUTO_EXACT_LIMIT = 2.0e8
"""Samples × triangles up to which :func:`sdf_from_triangles` uses the exact all-pairs kernel by
default; above it the narrow-band + ray-parity construction."""


def sdf_from_triangles(vertices, triangles, spacing, margin: float | None = None,
                       lower=None, upper=None, band: float | None = None) -> SDFGrid:
    """SDF grid of a closed triangle surface (vertices (n_v, 3) m, triangles (n_t, 3) int).

    Two constructions:

    * exact (``band = inf``, the default when samples × triangles ≤ 2e8): at every sample the exact
      distance to the nearest triangle and the sign of the generalised winding number, |w| > ½
      inside (orientation-independent, robust to small defects); O(n_grid · n_t), parallel numba;
    * narrow band (``band`` > 0 in m; default 4 grid steps for larger problems): the exact distance
      within ``band`` of the surface (each triangle visits the samples of its bounding box ± band),
      |φ| clamped to ``band`` beyond, sign by ray parity along the grid's z columns;
      O(n_t · (size + 2 band)³/h³ + n_x n_y n_t). Cross-checked against the exact construction in the
      tests. Beyond the band the field is flat: the tool's inner depth (:attr:`RigidTool.depth`)
      is then ``band``, and the pass-through guard of :class:`RigidTool` stops a node that goes that
      deep — keep the band above the penetration a run may reach (≥ half a thin blade's thickness).

    The grid covers the surface's bounding box (or [lower, upper]) enlarged by ``margin``
    (default 3 cells).
    """
    V = np.ascontiguousarray(vertices, dtype=np.float64)
    T = np.ascontiguousarray(triangles, dtype=np.int64)
    if V.ndim != 2 or V.shape[1] != 3 or V.shape[0] < 4:
        raise UserError(f"triangle surface: vertices must have shape (n ≥ 4, 3), got {V.shape}")
    if T.ndim != 2 or T.shape[1] != 3 or T.shape[0] < 4:
        raise UserError(f"triangle surface: triangles must have shape (n ≥ 4, 3), got {T.shape}")
    if T.min() < 0 or T.max() >= V.shape[0]:
        raise UserError(f"triangle surface: vertex ids outside [0, {V.shape[0] - 1}]")
    if not np.all(np.isfinite(V)):
        raise UserError("triangle surface: non-finite vertex coordinates")
    check_closed(T)
    m = _margin(spacing, margin)
    lo = V.min(axis=0) if lower is None else np.asarray(lower, float)
    hi = V.max(axis=0) if upper is None else np.asarray(upper, float)
    origin, step, shape = grid_points(lo - m, hi + m, spacing)
    n_grid = int(np.prod(shape))
    if band is None:
        band = np.inf if n_grid * T.shape[0] <= AUTO_EXACT_LIMIT else 4.0 * float(step.max())
    if not band > 0:
        raise UserError(f"sdf_from_triangles: band = {band!r} must be > 0 (m) or inf")
    if np.isinf(band):
        axes = [origin[k] + step[k] * np.arange(shape[k]) for k in range(3)]
        P = np.ascontiguousarray(np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3))
        phi = np.empty(P.shape[0])
        w = np.empty(P.shape[0])
        triangle_sdf_kernel(P, V, T, phi, w)
        return SDFGrid(origin, step, phi.reshape(shape))
    d2 = np.empty(shape)
    narrow_band_kernel(V, T, origin, step, shape[0], shape[1], shape[2], float(band), d2)
    inside = np.zeros(shape, dtype=np.int64)
    column_parity_kernel(V, T, origin, step, shape[0], shape[1], shape[2], inside)
    phi = np.sqrt(d2)
    phi[inside == 1] *= -1.0
    return SDFGrid(origin, step, phi)


def check_closed(T: np.ndarray) -> None:
    """Refuse a triangle surface with boundary edges (an edge used by one triangle only)."""
    e = np.sort(np.concatenate([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]]), axis=1)
    _, counts = np.unique(e, axis=0, return_counts=True)
    open_edges = int(np.count_nonzero(counts == 1))
    if open_edges:
        raise UserError(f"triangle surface is not closed: {open_edges} boundary edge(s) used by one "
                        "triangle only")


def sdf_from_mesh_file(path, spacing, scale: float = 1.0, margin: float | None = None) -> SDFGrid:
    """SDF grid of the closed triangle surface in a mesh file readable by meshio (STL, OBJ, PLY,
    VTU, MSH...); quads are split into two triangles; ``scale`` converts the file's units to m."""
    import meshio

    try:
        mesh = meshio.read(path)
    except Exception as exc:
        raise UserError(f"tool surface {str(path)!r} could not be read: {exc}") from None
    tris = []
    for block in mesh.cells:
        if block.type == "triangle":
            tris.append(block.data)
        elif block.type == "quad":
            q = block.data
            tris.append(np.vstack([q[:, [0, 1, 2]], q[:, [0, 2, 3]]]))
    if not tris:
        raise UserError(f"tool surface {str(path)!r} has no triangle or quad cells")
    V = np.asarray(mesh.points, float)[:, :3] * float(scale)
    T = np.vstack(tris)
    # merge duplicate vertices (STL stores each triangle's corners separately)
    Vu, inv = np.unique(np.round(V / (1e-9 * max(np.ptp(V), 1e-30))), axis=0, return_inverse=True)
    inv = inv.ravel()
    Vm = np.zeros((Vu.shape[0], 3))
    Vm[inv] = V
    return sdf_from_triangles(Vm, inv[T], spacing, margin=margin)
