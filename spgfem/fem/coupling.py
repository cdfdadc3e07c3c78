"""Shared-node coupling checks between FEM parts and the SPG soil (ARCHITECTURE.md: no coupling code).

An interface node is one global node that belongs to both parts (gmsh ``fragment`` makes the
interface nodes identical, not merely close); both parts add their lumped mass and force into the
same global arrays. What must be refused is a pair of parts that touch or overlap WITHOUT sharing
their nodes — they would pass through each other silently.

:func:`check_interfaces` looks at every pair of parts of which at least one is ``fem`` and the other
``fem`` or ``spg``:

* shared nodes: ``intersect1d`` of the two parts' node ids (returned per pair);
* coincident but distinct nodes: a node of one part within ``tol`` of a node of the other with a
  different id (the mesh was not fragmented) → :class:`ModelError`;
* non-conforming overlap: a node of one part that is not a node of the other but lies inside, or
  within ``tol`` of, a cell of the other (barycentric test on tets; hexahedra split into 6 tets)
  → :class:`ModelError`.

Tolerance: ``tol`` in metres; default ``tol = 1e-3 × h`` with h the median edge length of the two
parts' cells — far below any element size (a conforming mesh has its non-shared nodes at least
one element layer away from the other part) and far above round-off of the mesh coordinates.
"""
from __future__ import annotations

import itertools

import numpy as np

from spgfem.errors import ModelError

_HEX_TETS = np.array([[0, 1, 2, 6], [0, 2, 3, 6], [0, 3, 7, 6], [0, 7, 4, 6], [0, 4, 5, 6], [0, 5, 1, 6]])


def _tets(part) -> np.ndarray:
    if part.cell_type == "tetra":
        return part.cells
    if part.cell_type == "hexahedron":
        return part.cells[:, _HEX_TETS].reshape(-1, 4)
    raise ModelError(f"part {part.name!r}: cell type {part.cell_type!r} has no volume")


def median_edge(X: np.ndarray, cells: np.ndarray) -> float:
    e = X[cells[:, 1]] - X[cells[:, 0]]
    return float(np.median(np.linalg.norm(e, axis=1)))


class TetLocator:
    """The geometry :func:`nodes_inside` needs of one set of tets, built once: vertex coordinates,
    bounding box, centroids, largest centroid–vertex distance and a KD-tree of the centroids (lazily). A part
    paired with several others is then indexed once, not once per pair — the inner soil's 0.44 M
    tets against nine root levels cost 9.9 s of the site II default build before."""

    def __init__(self, X: np.ndarray, tets: np.ndarray):
        self.xc = X[tets]                              # (nt, 4, 3)
        self.n = int(tets.shape[0])
        if self.n:
            self.lo = self.xc.min(axis=(0, 1))
            self.hi = self.xc.max(axis=(0, 1))
            self.cen = self.xc.mean(axis=1)
            self.rad = np.linalg.norm(self.xc - self.cen[:, None, :], axis=2).max(axis=1)
        self._tree = None

    @property
    def tree(self):
        if self._tree is None:
            from scipy.spatial import cKDTree

            self._tree = cKDTree(self.cen)
        return self._tree


def nodes_inside(X: np.ndarray, tets: np.ndarray | None, pts: np.ndarray, tol: float, chunk: int = 200_000,
                 locator: TetLocator | None = None) -> np.ndarray:
    """Boolean per point: inside (or within ≈ tol of) the union of the tets (or of ``locator``'s).

    Candidates from a KD-tree of the tet centroids (radius = largest centroid–vertex distance + tol),
    points outside the tets' bounding box skipped, candidate pairs processed in chunks of ``chunk``
    (memory stays bounded for 10⁵-element parts); barycentric coordinates λ ≥ −tol/ℓ_tet decide.
    """
    out = np.zeros(pts.shape[0], dtype=bool)
    loc = locator if locator is not None else TetLocator(X, tets)
    if pts.shape[0] == 0 or loc.n == 0:
        return out
    xc = loc.xc
    sel = np.flatnonzero(np.all((pts >= loc.lo - tol) & (pts <= loc.hi + tol), axis=1))
    if sel.size == 0:
        return out
    cen, rad = loc.cen, loc.rad
    cand = loc.tree.query_ball_point(pts[sel], r=float(rad.max()) + tol)
    lens = np.fromiter((len(c) for c in cand), dtype=np.int64, count=len(cand))
    if lens.sum() == 0:
        return out
    pi_all = np.repeat(sel, lens)
    ti_all = np.fromiter(itertools.chain.from_iterable(cand), dtype=np.int64, count=int(lens.sum()))
    faces = ((1, 2, 3), (0, 2, 3), (0, 1, 3), (0, 1, 2))
    for s0 in range(0, ti_all.size, chunk):
        pi = pi_all[s0:s0 + chunk]
        ti = ti_all[s0:s0 + chunk]
        # cheap sphere filter before the barycentric solve
        near = np.linalg.norm(pts[pi] - cen[ti], axis=1) <= rad[ti] + tol
        pi, ti = pi[near], ti[near]
        if ti.size == 0:
            continue
        a = xc[ti, 0]
        T = np.stack([xc[ti, 1] - a, xc[ti, 2] - a, xc[ti, 3] - a], axis=2)  # columns = edges
        lam123 = np.linalg.solve(T, (pts[pi] - a)[..., None])[..., 0]
        lam = np.concatenate([1.0 - lam123.sum(axis=1, keepdims=True), lam123], axis=1)
        # barycentric tolerance: tol divided by the tet's smallest altitude 3V/A_max
        V = np.abs(np.linalg.det(T)) / 6.0
        amax = np.zeros(ti.size)
        for f in faces:
            p0, p1, p2 = xc[ti, f[0]], xc[ti, f[1]], xc[ti, f[2]]
            amax = np.maximum(amax, 0.5 * np.linalg.norm(np.cross(p1 - p0, p2 - p0), axis=1))
        lt = tol / np.maximum(3.0 * V / np.maximum(amax, 1e-300), 1e-300)
        hit = (lam >= -lt[:, None]).all(axis=1)
        out[pi[hit]] = True
    return out


def check_interfaces(model, tol: float | None = None) -> dict[tuple[str, str], np.ndarray]:
    """Shared node ids per pair of parts (FEM–FEM and FEM–SPG); refuses overlap without shared nodes.

    Returns ``{(part_a, part_b): sorted global node ids}`` for every checked pair (possibly empty
    arrays for parts that do not touch). Raises :class:`spgfem.errors.ModelError` naming the pair, the
    number of offending nodes, the first ids and the tolerance (module docstring).
    """
    from scipy.spatial import cKDTree

    if tol is not None and not (tol > 0 and np.isfinite(tol)):
        raise ModelError(f"check_interfaces: tol = {tol!r} must be a positive length in m")
    X = model.X
    parts = [p for p in model.parts.values() if p.kind in ("fem", "spg")]
    out: dict[tuple[str, str], np.ndarray] = {}
    locators: dict[str, TetLocator] = {}
    for pa, pb in itertools.combinations(parts, 2):
        if pa.kind != "fem" and pb.kind != "fem":
            continue
        shared = np.intersect1d(pa.node_ids, pb.node_ids, assume_unique=True)
        out[(pa.name, pb.name)] = shared
        t = tol if tol is not None else 1e-3 * min(median_edge(X, pa.cells), median_edge(X, pb.cells))
        # coincident but distinct nodes
        only_a = np.setdiff1d(pa.node_ids, shared, assume_unique=True)
        only_b = np.setdiff1d(pb.node_ids, shared, assume_unique=True)
        if only_a.size and only_b.size:
            tree = cKDTree(X[only_b])
            d, j = tree.query(X[only_a], k=1, distance_upper_bound=t)
            close = np.flatnonzero(np.isfinite(d))
            if close.size:
                pairs = ", ".join(f"{int(only_a[i])}~{int(only_b[j[i]])}" for i in close[:5])
                raise ModelError(
                    f"parts {pa.name!r} and {pb.name!r}: {close.size} node(s) coincide within tol = {t:.3g} m "
                    f"but are different nodes ({pairs}); the interface must share its nodes "
                    f"(fragment the geometry, e.g. gmsh occ.fragment, before meshing)")
        # non-conforming overlap: a node of one part inside the other part's cells
        for p, q, only in ((pa, pb, only_a), (pb, pa, only_b)):
            if only.size == 0:
                continue
            if q.name not in locators:
                locators[q.name] = TetLocator(X, _tets(q))
            inside = nodes_inside(X, None, X[only], t, locator=locators[q.name])
            if inside.any():
                ids = only[inside]
                shown = ", ".join(str(int(i)) for i in ids[:10])
                raise ModelError(
                    f"parts {p.name!r} and {q.name!r} overlap without sharing nodes: {ids.size} node(s) of "
                    f"{p.name!r} lie inside or within tol = {t:.3g} m of cells of {q.name!r} (node ids {shown}"
                    f"{', …' if ids.size > 10 else ''}); mesh the parts conformally (shared interface nodes)")
    return out
