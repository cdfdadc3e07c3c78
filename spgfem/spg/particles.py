"""Particles from a mesh (SPG.md §1): nodal volumes, lumped masses, nodal spacing, boundary areas.

The soil part is meshed like any solid (tetrahedra or hexahedra); its nodes are the particles and
the cells are used only here, before the run:

* nodal volume  V_I = Σ_{e∋I} V_e / n_e   (n_e = 4 tet, 8 hex), m³; lumped mass m_I = ρ V_I, kg
* nodal spacing h_{I,k} = max |X_{J,k} − X_{I,k}| over nodes J sharing a cell with I, m (k = x, y, z)
* boundary area vectors  n_b A_b  of the faces that belong to one cell only, lumped equally to the
  face's nodes (used by VCI, SPG.md §3, and by traction loads), m²

Cell volumes: tet  V = det[X1−X0, X2−X0, X3−X0] / 6;  hex (VTK/meshio node order) V = ∫ det J over
the trilinear map with 2×2×2 Gauss points (exact for a trilinear hexahedron).
All functions take LOCAL cells (indices into the part's particle array).
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from spgfem.errors import ModelError

TET_FACES = np.array([[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]], dtype=np.int64)
HEX_FACES = np.array([[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6],
                      [3, 0, 4, 7]], dtype=np.int64)
_HEX_XI = np.array([[-1, -1, -1], [1, -1, -1], [1, 1, -1], [-1, 1, -1],
                    [-1, -1, 1], [1, -1, 1], [1, 1, 1], [-1, 1, 1]], dtype=np.float64)


@njit(parallel=True, cache=True)
def _cell_volumes(X, cells, hexa, xi_nodes, out):
    g = 1.0 / np.sqrt(3.0)
    for e in prange(cells.shape[0]):
        if not hexa:
            a0 = X[cells[e, 0]]
            d1 = X[cells[e, 1]] - a0
            d2 = X[cells[e, 2]] - a0
            d3 = X[cells[e, 3]] - a0
            out[e] = (d1[0] * (d2[1] * d3[2] - d2[2] * d3[1]) - d1[1] * (d2[0] * d3[2] - d2[2] * d3[0])
                      + d1[2] * (d2[0] * d3[1] - d2[1] * d3[0])) / 6.0
        else:
            vol = 0.0
            for q in range(8):
                s = xi_nodes[q, 0] * g
                t = xi_nodes[q, 1] * g
                u = xi_nodes[q, 2] * g
                J00 = 0.0; J01 = 0.0; J02 = 0.0
                J10 = 0.0; J11 = 0.0; J12 = 0.0
                J20 = 0.0; J21 = 0.0; J22 = 0.0
                for a in range(8):
                    xa = xi_nodes[a, 0]; ya = xi_nodes[a, 1]; za = xi_nodes[a, 2]
                    dNs = 0.125 * xa * (1 + ya * t) * (1 + za * u)
                    dNt = 0.125 * ya * (1 + xa * s) * (1 + za * u)
                    dNu = 0.125 * za * (1 + xa * s) * (1 + ya * t)
                    p = X[cells[e, a]]
                    J00 += dNs * p[0]; J01 += dNt * p[0]; J02 += dNu * p[0]
                    J10 += dNs * p[1]; J11 += dNt * p[1]; J12 += dNu * p[1]
                    J20 += dNs * p[2]; J21 += dNt * p[2]; J22 += dNu * p[2]
                det = (J00 * (J11 * J22 - J12 * J21) - J01 * (J10 * J22 - J12 * J20)
                       + J02 * (J10 * J21 - J11 * J20))
                vol += det  # Gauss weights are 1
            out[e] = vol


@njit(cache=True)
def _scatter_nodal(X, cells, vols, V, h):
    nn = cells.shape[1]
    for e in range(cells.shape[0]):
        share = vols[e] / nn
        for a in range(nn):
            i = cells[e, a]
            V[i] += share
            for b in range(nn):
                j = cells[e, b]
                for k in range(3):
                    d = abs(X[j, k] - X[i, k])
                    if d > h[i, k]:
                        h[i, k] = d


def cell_volumes(X: np.ndarray, cells: np.ndarray, cell_type: str) -> np.ndarray:
    """Signed cell volumes (m³); ``cells`` local indices into ``X``."""
    hexa = _check_type(cell_type, cells)
    out = np.empty(cells.shape[0])
    _cell_volumes(np.ascontiguousarray(X, dtype=np.float64), np.ascontiguousarray(cells, dtype=np.int64),
                  hexa, _HEX_XI, out)
    return out


def nodal_volumes_and_spacing(X: np.ndarray, cells: np.ndarray, cell_type: str):
    """(V (n,), h (n,3)) from the cells; refuses inverted/degenerate cells and nodes in no cell."""
    vols = cell_volumes(X, cells, cell_type)
    bad = np.flatnonzero(~(vols > 0.0))
    if bad.size:
        raise ModelError(f"spg: cell {int(bad[0])} has non-positive volume {vols[bad[0]]:.4g} m^3 "
                         f"(inverted or degenerate; {bad.size} such cells)")
    n = X.shape[0]
    V = np.zeros(n)
    h = np.zeros((n, 3))
    _scatter_nodal(np.ascontiguousarray(X, dtype=np.float64), np.ascontiguousarray(cells, dtype=np.int64),
                   vols, V, h)
    lonely = np.flatnonzero(V <= 0.0)
    if lonely.size:
        raise ModelError(f"spg: particle {int(lonely[0])} belongs to no cell of the part "
                         f"({lonely.size} such particles); every particle needs a volume")
    flat = np.flatnonzero(np.min(h, axis=1) <= 0.0)
    if flat.size:
        raise ModelError(f"spg: particle {int(flat[0])} has zero nodal spacing in some direction "
                         f"(h = {h[flat[0]].tolist()} m)")
    return V, h


def boundary_area_vectors(X: np.ndarray, cells: np.ndarray, cell_type: str) -> np.ndarray:
    """Outward area vectors n_b A_b (n,3), m², of the boundary faces lumped equally to their nodes.

    A face is on the boundary when exactly one cell has it. The vector area of a polygon
    p_0..p_{k−1} is ½ Σ p_i × p_{i+1} (for a quad: ½ d₁ × d₂ of the diagonals); its sign is made
    outward with respect to the owning cell's centroid.
    """
    hexa = _check_type(cell_type, cells)
    faces_local = HEX_FACES if hexa else TET_FACES
    nf, k = faces_local.shape
    ne = cells.shape[0]
    faces = cells[:, faces_local].reshape(ne * nf, k)
    owner = np.repeat(np.arange(ne), nf)
    key = np.sort(faces, axis=1)
    order = np.lexsort(key.T[::-1])
    ks = key[order]
    same_next = np.all(ks[1:] == ks[:-1], axis=1)
    single = np.ones(len(ks), dtype=bool)
    single[1:] &= ~same_next
    single[:-1] &= ~same_next
    bf = order[single]
    fnodes = faces[bf]
    P = X[fnodes]                                    # (nb, k, 3)
    area = 0.5 * np.sum(np.cross(P, np.roll(P, -1, axis=1)), axis=1)
    cc = X[cells[owner[bf]]].mean(axis=1)
    fc = P.mean(axis=1)
    flip = np.einsum("ij,ij->i", area, fc - cc) < 0.0
    area[flip] *= -1.0
    out = np.zeros((X.shape[0], 3))
    for a in range(k):  # k ≤ 4 face corners, vectorised over faces
        np.add.at(out, fnodes[:, a], area / k)
    return out


def _check_type(cell_type: str, cells: np.ndarray) -> bool:
    if cell_type not in ("tetra", "hexahedron"):
        raise ModelError(f"spg: cell_type = {cell_type!r} is not allowed; choose 'tetra' or 'hexahedron'")
    need = 8 if cell_type == "hexahedron" else 4
    if cells.ndim != 2 or cells.shape[1] != need:
        raise ModelError(f"spg: cells of type {cell_type!r} need {need} nodes each, got shape {cells.shape}")
    if cells.shape[0] == 0:
        raise ModelError("spg: the part has no cells")
    return cell_type == "hexahedron"


def lattice_hex_mesh(nx: int, ny: int, nz: int, lx: float, ly: float, lz: float,
                     jitter: float = 0.0, seed: int = 0, origin=(0.0, 0.0, 0.0)):
    """Structured hex mesh of a block: nodes (nx·ny·nz, 3) x-fastest, cells (VTK order).

    ``jitter`` moves each node by a uniform random fraction in [−jitter, jitter] of the spacing per
    direction (seeded); boundary nodes keep their boundary coordinate so the block stays a block.
    """
    xs = np.linspace(0.0, lx, nx) + origin[0]
    ys = np.linspace(0.0, ly, ny) + origin[1]
    zs = np.linspace(0.0, lz, nz) + origin[2]
    Z, Y, Xg = np.meshgrid(zs, ys, xs, indexing="ij")
    X = np.stack([Xg.ravel(), Y.ravel(), Z.ravel()], axis=1)
    if jitter > 0.0:
        rng = np.random.default_rng(seed)
        hs = np.array([lx / max(nx - 1, 1), ly / max(ny - 1, 1), lz / max(nz - 1, 1)])
        J = rng.uniform(-jitter, jitter, size=X.shape) * hs
        idx = np.stack(np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing="ij"), -1).reshape(-1, 3)[:, ::-1]
        dims = np.array([nx, ny, nz])
        J[(idx == 0) | (idx == dims - 1)] = 0.0
        X = X + J
    i, j, k = np.meshgrid(np.arange(nx - 1), np.arange(ny - 1), np.arange(nz - 1), indexing="ij")
    i, j, k = i.ravel(), j.ravel(), k.ravel()

    def nid(a, b, c):
        return a + nx * (b + ny * c)

    cells = np.stack([nid(i, j, k), nid(i + 1, j, k), nid(i + 1, j + 1, k), nid(i, j + 1, k),
                      nid(i, j, k + 1), nid(i + 1, j, k + 1), nid(i + 1, j + 1, k + 1), nid(i, j + 1, k + 1)],
                     axis=1).astype(np.int64)
    return X, cells


def locality_order(n_nodes: int, cells: np.ndarray) -> np.ndarray:
    """Node permutation (new → old) that makes the SPG gathers cache-friendly: reverse
    Cuthill–McKee on the node graph of the cells (scipy.sparse.csgraph).

    The step's cost depends strongly on the node order (measured, 1 thread, 10 % jittered block):
    lattice order 0.70 / 0.82 µs per particle-step at 24k / 405k particles, Morton order 1.1 / 1.6,
    random order 2.2 / 6.7; at 97k: lattice 0.38, random 1.35, random + this RCM 0.40 (RCM itself
    0.9 s). Apply it to the GLOBAL node numbering before building the parts
    (``X_new = X[perm]``, ``cells_new = inv[cells]`` with ``inv[perm] = arange``).
    """
    import scipy.sparse as sp
    from scipy.sparse.csgraph import reverse_cuthill_mckee

    cells = np.asarray(cells, dtype=np.int64)
    k = cells.shape[1]
    r = np.repeat(cells, k, axis=1).ravel()
    c = np.tile(cells, (1, k)).ravel()
    A = sp.csr_matrix((np.ones(r.size, dtype=np.int8), (r, c)), shape=(n_nodes, n_nodes))
    return np.asarray(reverse_cuthill_mckee(A, symmetric_mode=True), dtype=np.int64)
