"""The shear blade and generic rigid tools: closed surface mesh + signed distance field (SDF).

Blade (primary paper Section 2.4.1, Fig. 7b; CONTACT_AND_BOUNDARIES.md): 65Mn, rigid, width
w = 100 mm, thickness t = 5 mm, single-edge bevel β = 30°, cutting edge a circular arc. Body frame
(metres): x along the width (x ∈ [−w/2, w/2]), y through the thickness, z up along the direction
opposite to the cut (the blade moves in −z). The flat face is y = −t/2; the bevel face rises from the
edge at the angle β to it, so the solid is

    −t/2 ≤ y ≤ t/2,   e(x) ≤ z ≤ z_top,   y ≤ −t/2 + (z − e(x))·tan β,

with the edge curve e(x) = R − sqrt(R² − x²): e(0) = 0 at the centre and e(±w/2) = s at the
corners, so the centre of the arc leads the cut (a convex edge). The paper does
not give the arc radius: by default the sagitta over the width is s = 10 mm, which gives
R = (w²/4 + s²)/(2s) = 130 mm. ``edge_sagitta = 0`` gives a straight edge. The bevel height is
t/tan β = 8.66 mm. ``height`` (default 60 mm) is the blade's extent above the edge centre.

The surface mesh is built by gmsh OCC (slab minus the swept region below the bevel surface) and
meshed with triangles; :class:`ToolSDF` samples its signed distance on a body-frame grid:
unsigned distance = exact point–triangle distance (numba; triangles culled by a bounding-sphere
test against the nearest-vertex distance), sign from the generalized winding number (solid angles,
Jacobson et al. 2013; inside, winding ≥ 0.5 → negative) in the band |g| ≤ √3·spacing around the
surface and, off the band, per connected component (one winding evaluation each). The gradient is central differences of the sampled field (one-sided at
the grid boundary), normalised. :meth:`ToolSDF.distance` interpolates g and ∇g trilinearly — the
same interpolation the contact kernel uses on ``origin``, ``spacing``, ``values``, ``gradient``.

Generic tools: :func:`load_tool` reads any closed triangle surface (STL, OBJ, PLY, VTU, MSH … via
meshio; a volume mesh is reduced to its boundary), checks it is closed and consistently oriented,
and returns a :class:`ToolSurface`; :func:`tool_sdf` samples its SDF.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numba import njit, prange

MM = 1e-3


class ToolError(ValueError):
    """A tool parameter is out of range, or a tool surface is not a closed triangle surface."""


@dataclass(frozen=True)
class BladeParams:
    width: float = 100.0 * MM
    thickness: float = 5.0 * MM
    bevel_deg: float = 30.0
    edge_sagitta: float = 10.0 * MM   # arc sagitta over the width (0: straight edge)
    height: float = 60.0 * MM         # extent above the edge centre
    mesh_size: float = 3.0 * MM       # surface triangle size (planar faces are exact at any size)

    def validate(self) -> None:
        def bad(name, v, rng):
            raise ToolError(f"BladeParams.{name} = {v!r} must lie in {rng}")
        if not (1e-3 <= self.width <= 2.0):
            bad("width", self.width, "[0.001, 2] m")
        if not (1e-4 <= self.thickness <= 0.2):
            bad("thickness", self.thickness, "[1e-4, 0.2] m")
        if not (5.0 <= self.bevel_deg <= 90.0):
            bad("bevel_deg", self.bevel_deg, "[5, 90] deg")
        if not (0.0 <= self.edge_sagitta < 0.5 * self.width):
            bad("edge_sagitta", self.edge_sagitta, f"[0, width/2 = {0.5 * self.width:g}) m")
        if not (self.bevel_height + self.edge_sagitta < self.height <= 5.0):
            bad("height", self.height, f"({self.bevel_height + self.edge_sagitta:g} m = bevel height + sagitta, 5] m")
        if not (1e-5 <= self.mesh_size <= self.width / 4):
            bad("mesh_size", self.mesh_size, f"[1e-5, width/4] m")

    @property
    def bevel_height(self) -> float:
        """t / tan β [m]."""
        return self.thickness / math.tan(math.radians(self.bevel_deg))

    @property
    def arc_radius(self) -> float:
        """R = (w²/4 + s²)/(2s) [m] (inf for a straight edge)."""
        s = self.edge_sagitta
        return math.inf if s == 0 else (0.25 * self.width ** 2 + s * s) / (2.0 * s)

    def edge(self, x: np.ndarray) -> np.ndarray:
        """Edge height e(x) [m]: 0 at the centre, the sagitta at the corners."""
        x = np.asarray(x, dtype=float)
        if self.edge_sagitta == 0:
            return np.zeros_like(x)
        R = self.arc_radius
        return R - np.sqrt(np.maximum(R * R - x * x, 0.0))

    def contains(self, p: np.ndarray) -> np.ndarray:
        """Analytic inside test of the blade solid (for tests)."""
        p = np.atleast_2d(p)
        x, y, z = p[:, 0], p[:, 1], p[:, 2]
        e = self.edge(x)
        t = self.thickness
        return ((np.abs(x) <= 0.5 * self.width) & (np.abs(y) <= 0.5 * t) & (z >= e) & (z <= self.height)
                & (y <= -0.5 * t + (z - e) * math.tan(math.radians(self.bevel_deg))))


@dataclass
class ToolSurface:
    """Closed, outward-oriented triangle surface (body frame, metres)."""

    vertices: np.ndarray   # (n, 3) float64
    triangles: np.ndarray  # (m, 3) int64
    name: str = "tool"

    def volume(self) -> float:
        a, b, c = (self.vertices[self.triangles[:, i]] for i in range(3))
        return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def check_closed(V: np.ndarray, T: np.ndarray, name: str = "tool") -> None:
    """Every edge shared by exactly two triangles, used once in each direction (consistent)."""
    if T.ndim != 2 or T.shape[1] != 3 or len(T) < 4:
        raise ToolError(f"{name}: needs at least 4 triangles (got shape {T.shape})")
    if T.min() < 0 or T.max() >= len(V):
        raise ToolError(f"{name}: triangle indices out of range [0, {len(V)})")
    e = np.concatenate([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]])
    und = np.sort(e, axis=1)
    _, cnt = np.unique(und, axis=0, return_counts=True)
    if np.any(cnt != 2):
        raise ToolError(f"{name}: surface is not closed: {int(np.sum(cnt == 1))} boundary edge(s), "
                        f"{int(np.sum(cnt > 2))} non-manifold edge(s)")
    _, cnt_dir = np.unique(e, axis=0, return_counts=True)
    if np.any(cnt_dir != 1):
        raise ToolError(f"{name}: triangles are not consistently oriented ({int(np.sum(cnt_dir > 1))} edges "
                        "used twice in the same direction)")


def blade_surface(params: BladeParams | None = None, seed: int = 1) -> ToolSurface:
    """gmsh OCC blade solid → closed outward triangle surface (body frame, metres)."""
    import gmsh

    p = params or BladeParams()
    p.validate()
    w, t, H = p.width, p.thickness, p.height
    hb = p.bevel_height
    was = gmsh.isInitialized()
    if not was:
        gmsh.initialize(interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("blade")
        occ = gmsh.model.occ
        zlow = -1.0 * MM
        slab = occ.addBox(-0.5 * w, -0.5 * t, zlow, w, t, H - zlow)
        # region below the edge curve, in the flat-face plane y = -t/2, extended past the corners
        xm = 0.5 * w + 0.02 * w
        zm = float(p.edge(np.array(xm)))
        a = occ.addPoint(-xm, -0.5 * t, zm)
        b = occ.addPoint(xm, -0.5 * t, zm)
        if p.edge_sagitta == 0:
            edge = occ.addLine(a, b)
        else:
            c = occ.addPoint(0.0, -0.5 * t, p.arc_radius)
            edge = occ.addCircleArc(a, c, b)
        zb = zlow - hb - 1.0 * MM
        lo_r = occ.addPoint(xm, -0.5 * t, zb)
        lo_l = occ.addPoint(-xm, -0.5 * t, zb)
        loop = occ.addCurveLoop([edge, occ.addLine(b, lo_r), occ.addLine(lo_r, lo_l), occ.addLine(lo_l, a)])
        region = occ.addPlaneSurface([loop])
        # sweep along the bevel direction (Δy, Δz) = (2t, 2t·cot β): everything below the bevel
        sweep = occ.extrude([(2, region)], 0.0, 2.0 * t, 2.0 * t / math.tan(math.radians(p.bevel_deg)))
        cutter = [d for d in sweep if d[0] == 3]
        try:
            body, _ = occ.cut([(3, slab)], cutter)
        except Exception as exc:
            raise ToolError(f"blade: gmsh boolean cut failed ({exc})") from None
        occ.synchronize()
        vols = [d for d in body if d[0] == 3]
        if len(vols) != 1:
            raise ToolError(f"blade: the boolean cut gave {len(vols)} volumes, expected 1")
        gmsh.option.setNumber("Mesh.MeshSizeMin", 0.2 * p.mesh_size)
        gmsh.option.setNumber("Mesh.MeshSizeMax", p.mesh_size)
        gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 0)
        gmsh.option.setNumber("Mesh.RandomSeed", seed)
        gmsh.model.mesh.generate(2)
        tags, xyz, _ = gmsh.model.mesh.getNodes()
        idx = np.full(int(tags.max()) + 1, -1, dtype=np.int64)
        idx[tags] = np.arange(len(tags))
        tris = []
        vol = vols[0][1]
        for dim, s in gmsh.model.getBoundary([(3, vol)], oriented=False, combined=False):
            et, _, nt = gmsh.model.mesh.getElements(2, abs(s))
            for e, n in zip(et, nt):
                if e == 2:
                    tris.append(idx[np.asarray(n, dtype=np.int64).reshape(-1, 3)])
        T = np.vstack(tris)
        V = xyz.reshape(-1, 3)
    finally:
        if not was:
            gmsh.finalize()
    V, T = _compact(V, T)
    T = _orient_outward(V, T)
    check_closed(V, T, "blade")
    return ToolSurface(V, T, name="blade")


def _compact(V, T):
    """Merge coincident vertices (gmsh duplicates none, but imported STL does) and drop unused."""
    scale = max(float(np.ptp(V, axis=0).max()), 1e-12)
    key = np.round(V / (1e-9 * scale)).astype(np.int64)
    _, first, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
    T = inv.ravel()[T]
    T = T[(T[:, 0] != T[:, 1]) & (T[:, 1] != T[:, 2]) & (T[:, 0] != T[:, 2])]
    used = np.unique(T)
    remap = np.full(len(first), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return V[first][used].astype(np.float64), remap[T].astype(np.int64)


def _orient_outward(V, T):
    """Make triangle orientation consistent (BFS over edge neighbours) and outward (volume > 0)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import breadth_first_order

    m = len(T)
    e = np.concatenate([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]])
    tri = np.tile(np.arange(m), 3)
    und = np.sort(e, axis=1)
    order = np.lexsort((und[:, 1], und[:, 0]))
    u = und[order]
    same = np.all(u[1:] == u[:-1], axis=1)
    a, b = tri[order][:-1][same], tri[order][1:][same]
    A = coo_matrix((np.ones(len(a)), (a, b)), shape=(m, m))
    A = A + A.T
    flip = np.zeros(m, dtype=bool)
    seen = np.zeros(m, dtype=bool)
    Tl = T.copy()
    # edge direction lookup
    for root in range(m):
        if seen[root]:
            continue
        nodes_bfs, pred = breadth_first_order(A, root, directed=False, return_predecessors=True)
        seen[nodes_bfs] = True
        for k in nodes_bfs[1:]:
            p = pred[k]
            tp = Tl[p]
            tk = Tl[k]
            ep = {(tp[0], tp[1]), (tp[1], tp[2]), (tp[2], tp[0])}
            ek = [(tk[0], tk[1]), (tk[1], tk[2]), (tk[2], tk[0])]
            if any(x in ep for x in ek):  # shared edge in the same direction → inconsistent
                Tl[k] = tk[[0, 2, 1]]
    vol = np.einsum("ij,ij->i", V[Tl[:, 0]], np.cross(V[Tl[:, 1]], V[Tl[:, 2]])).sum()
    if vol < 0:
        Tl = Tl[:, [0, 2, 1]]
    return Tl


def load_tool(path: str | Path, scale: float = 1.0, name: str | None = None) -> ToolSurface:
    """A user's tool surface from any meshio-readable file (``scale`` converts to metres, e.g.
    1e-3 for an STL in mm). Volume meshes are reduced to their boundary triangles."""
    import meshio

    path = Path(path)
    if not path.is_file():
        raise ToolError(f"tool file {str(path)!r} does not exist")
    if not (scale > 0 and math.isfinite(scale)):
        raise ToolError(f"load_tool: scale = {scale!r} must be a positive number")
    try:
        m = meshio.read(path)
    except Exception as exc:
        raise ToolError(f"tool file {str(path)!r}: meshio could not read it ({exc})") from None
    V = np.asarray(m.points, dtype=float)[:, :3] * scale
    tris = [c.data for c in m.cells if c.type == "triangle"]
    if tris:
        T = np.vstack(tris).astype(np.int64)
    else:
        tets = [c.data for c in m.cells if c.type == "tetra"]
        if not tets:
            raise ToolError(f"tool file {str(path)!r} has no triangles or tetrahedra "
                            f"(cell types: {sorted({c.type for c in m.cells})})")
        C = np.vstack(tets).astype(np.int64)
        F = C[:, [[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]]].reshape(-1, 3)
        key = np.sort(F, axis=1)
        _, inv, cnt = np.unique(key, axis=0, return_inverse=True, return_counts=True)
        T = F[cnt[inv.ravel()] == 1]
    V, T = _compact(V, T)
    nm = name or path.stem
    T = _orient_outward(V, T)
    check_closed(V, T, nm)
    return ToolSurface(V, T, name=nm)


# ---------------------------------------------------------------------------------------------
@njit(cache=True)
def _pt_tri_dist2(p, a, b, c):
    """Squared distance point–triangle (Ericson, Real-Time Collision Detection, 5.1.5)."""
    ab = b - a
    ac = c - a
    ap = p - a
    d1 = ab @ ap
    d2 = ac @ ap
    if d1 <= 0.0 and d2 <= 0.0:
        q = a
    else:
        bp = p - b
        d3 = ab @ bp
        d4 = ac @ bp
        if d3 >= 0.0 and d4 <= d3:
            q = b
        else:
            vc = d1 * d4 - d3 * d2
            if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
                q = a + (d1 / (d1 - d3)) * ab
            else:
                cp = p - c
                d5 = ab @ cp
                d6 = ac @ cp
                if d6 >= 0.0 and d5 <= d6:
                    q = c
                else:
                    vb = d5 * d2 - d1 * d6
                    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
                        q = a + (d2 / (d2 - d6)) * ac
                    else:
                        va = d3 * d6 - d5 * d4
                        if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
                            q = b + ((d4 - d3) / ((d4 - d3) + (d5 - d6))) * (c - b)
                        else:
                            den = 1.0 / (va + vb + vc)
                            q = a + ab * (vb * den) + ac * (vc * den)
    d = p - q
    return d @ d


@njit(cache=True)
def _winding(p, V, T):
    """Generalized winding number of the closed surface (V, T) at p (solid angles, Van Oosterom &
    Strackee): 1 inside, 0 outside."""
    wsum = 0.0
    for k in range(T.shape[0]):
        ra = V[T[k, 0]] - p
        rb = V[T[k, 1]] - p
        rc = V[T[k, 2]] - p
        la = math.sqrt(ra @ ra)
        lb = math.sqrt(rb @ rb)
        lc = math.sqrt(rc @ rc)
        num = ra[0] * (rb[1] * rc[2] - rb[2] * rc[1]) - ra[1] * (rb[0] * rc[2] - rb[2] * rc[0]) \
            + ra[2] * (rb[0] * rc[1] - rb[1] * rc[0])
        den = la * lb * lc + (ra @ rb) * lc + (rb @ rc) * la + (rc @ ra) * lb
        wsum += 2.0 * math.atan2(num, den)
    return wsum / (4.0 * math.pi)


@njit(cache=True, parallel=True)
def unsigned_distance_points(P, V, T, C, Rc, d0):
    """Exact distance of points P to the triangles (V, T): a triangle is skipped when the distance
    to its centroid C minus its bounding radius Rc exceeds the best so far (started at d0, the
    distance to the nearest vertex, an upper bound)."""
    n = P.shape[0]
    out = np.empty(n)
    for i in prange(n):
        p = P[i]
        best = d0[i] * d0[i]
        bs = d0[i]
        for k in range(T.shape[0]):
            dx = p[0] - C[k, 0]
            dy = p[1] - C[k, 1]
            dz = p[2] - C[k, 2]
            dc = math.sqrt(dx * dx + dy * dy + dz * dz) - Rc[k]
            if dc > bs:
                continue
            d2 = _pt_tri_dist2(p, V[T[k, 0]], V[T[k, 1]], V[T[k, 2]])
            if d2 < best:
                best = d2
                bs = math.sqrt(d2)
        out[i] = bs
    return out


@njit(cache=True, parallel=True)
def winding_points(P, V, T):
    n = P.shape[0]
    out = np.empty(n)
    for i in prange(n):
        out[i] = _winding(P[i], V, T)
    return out


def _unsigned(P, V, T):
    from scipy.spatial import cKDTree

    A, B, Cc = V[T[:, 0]], V[T[:, 1]], V[T[:, 2]]
    C = (A + B + Cc) / 3.0
    Rc = np.sqrt(np.max(np.stack([((A - C) ** 2).sum(1), ((B - C) ** 2).sum(1), ((Cc - C) ** 2).sum(1)]), axis=0))
    d0, _ = cKDTree(V).query(P)
    return unsigned_distance_points(P, V, T, np.ascontiguousarray(C), Rc, d0 + 1e-15)


def signed_distance_points(P, V, T):
    """Signed distance of points P (n,3) to the closed outward surface (V, T): exact unsigned
    distance, sign by the generalized winding number (w ≥ 0.5 → inside → negative)."""
    P = np.ascontiguousarray(P, dtype=np.float64)
    d = _unsigned(P, V, T)
    w = winding_points(P, V, T)
    return np.where(w >= 0.5, -d, d)


def _signed_grid(G, shape, spacing, V, T):
    """Signed distance on a grid: exact unsigned distance everywhere; the sign by the winding
    number only in the band |d| ≤ spacing·√3 around the surface, elsewhere by connected
    components of the off-band points (a component touching the grid boundary is outside; the
    grid is padded so that the boundary is outside the tool), each checked at one point."""
    from scipy import ndimage

    d = _unsigned(G, V, T).reshape(shape)
    band = d <= spacing * math.sqrt(3.0)
    sign = np.ones(shape)
    idx = np.nonzero(band.ravel())[0]
    if len(idx):
        w = winding_points(np.ascontiguousarray(G[idx]), V, T)
        sign.ravel()[idx] = np.where(w >= 0.5, -1.0, 1.0)
    lab, nlab = ndimage.label(~band)
    for k in range(1, nlab + 1):
        m = lab == k
        i0 = int(np.argmax(m.ravel()))
        w = winding_points(np.ascontiguousarray(G[i0:i0 + 1]), V, T)[0]
        sign[m] = -1.0 if w >= 0.5 else 1.0
    return sign * d


@njit(cache=True)
def sdf_trilinear(x, origin, spacing, values, gradient):
    """g and ∇g at a body-frame point x by trilinear interpolation of the grid (clamped to the
    grid: outside it, g is extrapolated along the boundary cell's gradient)."""
    nx, ny, nz = values.shape
    f = np.empty(3)
    idx = np.empty(3, dtype=np.int64)
    dims = (nx, ny, nz)
    extra = 0.0
    for a in range(3):
        u = (x[a] - origin[a]) / spacing[a]
        i = int(math.floor(u))
        i = min(max(i, 0), dims[a] - 2)
        t = u - i
        if t < 0.0:
            t = 0.0
        elif t > 1.0:
            t = 1.0
        idx[a] = i
        f[a] = t
    g = 0.0
    grad = np.zeros(3)
    for di in range(2):
        wx = f[0] if di else 1.0 - f[0]
        for dj in range(2):
            wy = f[1] if dj else 1.0 - f[1]
            for dk in range(2):
                wz = f[2] if dk else 1.0 - f[2]
                w = wx * wy * wz
                ii, jj, kk = idx[0] + di, idx[1] + dj, idx[2] + dk
                g += w * values[ii, jj, kk]
                for a in range(3):
                    grad[a] += w * gradient[ii, jj, kk, a]
    # outside the grid: add the clamped offset along the gradient
    for a in range(3):
        lo = origin[a]
        hi = origin[a] + spacing[a] * (dims[a] - 1)
        if x[a] < lo:
            extra += (lo - x[a]) * (-grad[a])
        elif x[a] > hi:
            extra += (x[a] - hi) * grad[a]
    nrm = math.sqrt(grad @ grad)
    if nrm > 0:
        grad /= nrm
    return g + extra, grad


@njit(cache=True, parallel=True)
def sdf_trilinear_many(X, origin, spacing, values, gradient, g_out, n_out):
    for i in prange(X.shape[0]):
        g, n = sdf_trilinear(X[i], origin, spacing, values, gradient)
        g_out[i] = g
        n_out[i, 0] = n[0]
        n_out[i, 1] = n[1]
        n_out[i, 2] = n[2]


@dataclass
class ToolSDF:
    """Signed distance field on a body-frame grid: numba-friendly arrays + :meth:`distance`.

    ``values[i, j, k]`` = g at ``origin + (i, j, k)·spacing`` [m]; ``gradient[i, j, k]`` = unit ∇g.
    g < 0 inside the tool (penetration), n = ∇g points out of the tool.
    """

    origin: np.ndarray      # (3,)
    spacing: np.ndarray     # (3,)
    values: np.ndarray      # (nx, ny, nz)
    gradient: np.ndarray    # (nx, ny, nz, 3)
    surface: ToolSurface

    def distance(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(g (n,), n (n, 3)) at body-frame points by trilinear interpolation."""
        X = np.ascontiguousarray(np.atleast_2d(points), dtype=np.float64)
        g = np.empty(len(X))
        n = np.empty((len(X), 3))
        sdf_trilinear_many(X, self.origin, self.spacing, self.values, self.gradient, g, n)
        return g, n

    def exact(self, points: np.ndarray) -> np.ndarray:
        """Exact signed distance to the surface mesh (no grid), for checks."""
        X = np.ascontiguousarray(np.atleast_2d(points), dtype=np.float64)
        return signed_distance_points(X, self.surface.vertices, self.surface.triangles)


def tool_sdf(surface: ToolSurface, spacing: float = 1.0 * MM, padding: float = 10.0 * MM) -> ToolSDF:
    """Sample the SDF of ``surface`` on a grid covering its bounding box + ``padding``."""
    if not (spacing > 0 and padding >= 0):
        raise ToolError(f"tool_sdf: spacing = {spacing!r} must be > 0 and padding = {padding!r} >= 0")
    V = surface.vertices
    lo = V.min(axis=0) - padding
    hi = V.max(axis=0) + padding
    n = np.maximum(np.ceil((hi - lo) / spacing).astype(np.int64) + 1, 2)
    if np.prod(n) > 2e7:
        raise ToolError(f"tool_sdf: grid {tuple(n)} has more than 2e7 points; raise spacing ({spacing:g} m)")
    axes = [lo[a] + spacing * np.arange(n[a]) for a in range(3)]
    G = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    vals = _signed_grid(np.ascontiguousarray(G), tuple(n), float(spacing), V, surface.triangles)
    grad = np.stack(np.gradient(vals, spacing, spacing, spacing, edge_order=2), -1)
    nrm = np.linalg.norm(grad, axis=-1, keepdims=True)
    grad = np.where(nrm > 0, grad / np.maximum(nrm, 1e-300), 0.0)
    return ToolSDF(origin=lo.astype(np.float64), spacing=np.full(3, float(spacing)), values=vals,
                   gradient=np.ascontiguousarray(grad), surface=surface)


def blade_sdf(params: BladeParams | None = None, spacing: float = 1.0 * MM, padding: float = 10.0 * MM) -> ToolSDF:
    """The blade's surface mesh and SDF (body frame)."""
    return tool_sdf(blade_surface(params), spacing=spacing, padding=padding)
