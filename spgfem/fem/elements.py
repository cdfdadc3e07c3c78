"""Reference elements, quadrature, volumes and lumped mass from scikit-fem.

scikit-fem provides (we do not re-derive them):

* the reference shape-function gradients ∂N_a/∂ξ of ``ElementTetP1`` (linear tetrahedron, reference
  tet with vertices (0,0,0), (1,0,0), (0,1,0), (0,0,1)) and ``ElementHex1`` (trilinear hexahedron on
  the unit cube [0, 1]³) — :meth:`skfem.Element.lbasis`;
* the quadrature rule of the reference domain (``skfem.quadrature.get_quadrature``): 1 point for P1
  tets (∂N/∂x constant), 2×2×2 Gauss points for Hex1 (full integration);
* the element volumes V_e = Σ_q |det J| w_q (``Basis.dx``) and the consistent mass matrix
  M_ab = ∫ ρ N_a N_b dV (``skfem.asm``), lumped by row sum m_a = Σ_b M_ab (kg), checked positive.

Node order: meshio/VTK order for both cell types (tetra: the skfem order; hexahedron: VTK corners
(0,0,0), (1,0,0), (1,1,0), (0,1,0), (0,0,1), (1,0,1), (1,1,1), (0,1,1) mapped onto skfem's ``doflocs``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from spgfem.errors import ModelError

NODES_PER_CELL = {"tetra": 4, "hexahedron": 8}

_VTK_HEX_CORNERS = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0],
                             [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]], dtype=float)


@dataclass(frozen=True)
class ReferenceElement:
    """Reference data of one cell type in VTK node order.

    dNdxi : (n_qp, n_nodes, 3) ∂N_a/∂ξ_k at each quadrature point.
    weights : (n_qp,) quadrature weights on the reference domain (Σ w = reference volume).
    xi : (n_qp, 3) reference quadrature points.
    skfem_perm : (n_nodes,) skfem local index of each VTK node (identity for tets).
    """

    cell_type: str
    dNdxi: np.ndarray
    weights: np.ndarray
    xi: np.ndarray
    skfem_perm: np.ndarray
    intorder: int

    @property
    def n_qp(self) -> int:
        return int(self.weights.shape[0])

    @property
    def n_nodes(self) -> int:
        return int(self.dNdxi.shape[1])


def _skfem_element(cell_type: str):
    import skfem

    if cell_type == "tetra":
        return skfem.ElementTetP1(), skfem.MeshTet
    if cell_type == "hexahedron":
        return skfem.ElementHex1(), skfem.MeshHex
    raise ModelError(f"FEM cell type {cell_type!r} is not supported (allowed: tetra, hexahedron)")


def reference_element(cell_type: str) -> ReferenceElement:
    """Reference gradients and quadrature of ``cell_type`` from scikit-fem (module docstring)."""
    from skfem.quadrature import get_quadrature

    elem, _ = _skfem_element(cell_type)
    if cell_type == "tetra":
        intorder = 1
        perm = np.arange(4)
    else:
        intorder = 3  # 2×2×2 Gauss–Legendre: exact for the trilinear stiffness integrand per direction
        dl = np.asarray(elem.doflocs, dtype=float)
        perm = np.array([int(np.flatnonzero(np.all(np.isclose(dl, c), axis=1))[0]) for c in _VTK_HEX_CORNERS])
    X, W = get_quadrature(elem.refdom, intorder)
    nq = W.shape[0]
    nn = NODES_PER_CELL[cell_type]
    dN = np.empty((nq, nn, 3))
    for a in range(nn):
        _, dphi = elem.lbasis(X, int(perm[a]))
        dN[:, a, :] = np.asarray(dphi).T
    return ReferenceElement(cell_type, np.ascontiguousarray(dN), np.ascontiguousarray(W, dtype=float),
                            np.ascontiguousarray(np.asarray(X, dtype=float).T), perm, intorder)


def skfem_mesh(X: np.ndarray, cells: np.ndarray, cell_type: str):
    """scikit-fem mesh of the cells (local node numbering 0..n−1 of the rows of ``X``)."""
    elem, Mesh = _skfem_element(cell_type)
    ref = reference_element(cell_type)
    t = np.empty_like(cells.T)
    t[ref.skfem_perm, :] = cells.T  # skfem local node k = VTK node a with perm[a] = k
    return Mesh(np.ascontiguousarray(X.T, dtype=float), np.ascontiguousarray(t, dtype=np.int64))


def volumes_and_lumped_mass(Xloc: np.ndarray, cells_loc: np.ndarray, cell_type: str,
                            rho: float) -> tuple[np.ndarray, np.ndarray]:
    """(element volumes V_e (m³), lumped nodal mass m_a = Σ_b M_ab (kg) per local node).

    M_ab = ∫ ρ N_a N_b dV assembled by scikit-fem on the part's mesh (intorder 2 for P1 tets, 3 for
    Hex1: exact for the N_a N_b integrand on affine/trilinear cells). Raises :class:`ModelError` when
    a row sum is not positive (node ids listed).
    """
    from skfem import Basis, BilinearForm, asm

    elem, _ = _skfem_element(cell_type)
    mesh = skfem_mesh(Xloc, cells_loc, cell_type)
    basis = Basis(mesh, elem, intorder=2 if cell_type == "tetra" else 3)

    @BilinearForm
    def mass(u, v, w):
        return rho * u * v

    M = asm(mass, basis)
    m = np.asarray(M.sum(axis=1)).ravel()
    vol = np.asarray(basis.dx.sum(axis=1)).ravel()
    bad = np.flatnonzero(~(m > 0.0))
    if bad.size:
        raise ModelError(f"lumped mass is not positive at {bad.size} local node(s) {bad[:10].tolist()} "
                         f"(row sums of the scikit-fem mass matrix)")
    return vol, m
