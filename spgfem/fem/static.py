"""scikit-fem's static linear-elastic solve: the independent reference of the explicit FEM tests.

    K u = f,   K = ∫ ε(v) : C : ε(u) dV  (``skfem.models.elasticity.linear_elasticity``),
    C = λ tr(ε) 1 + 2μ ε,  λ = Eν/((1+ν)(1−2ν)),  μ = E/(2(1+ν)),

assembled by ``skfem.asm`` on a ``MeshTet``/``MeshHex`` with ``ElementVector(ElementTetP1/ElementHex1)``;
fixed degrees of freedom removed with ``skfem.condense``; solved with ``skfem.solve``. Nodal forces
are given per node (N), so any traction is applied as the consistent nodal forces of the caller.
Nothing here runs inside the time loop.
"""
from __future__ import annotations

import numpy as np

from .elements import _skfem_element, skfem_mesh


def vector_basis(X: np.ndarray, cells: np.ndarray, cell_type: str, intorder: int | None = None):
    """scikit-fem vector basis of the mesh (local node ids = rows of X)."""
    from skfem import Basis, ElementVector

    elem, _ = _skfem_element(cell_type)
    mesh = skfem_mesh(X, cells, cell_type)
    if intorder is None:
        intorder = 1 if cell_type == "tetra" else 3
    return Basis(mesh, ElementVector(elem), intorder=intorder)


def stiffness(X, cells, cell_type, E: float, nu: float):
    """(K sparse (3n, 3n) N/m, nodal_dofs (3, n)) of linear elasticity (module docstring)."""
    from skfem import asm
    from skfem.models.elasticity import lame_parameters, linear_elasticity

    basis = vector_basis(X, cells, cell_type)
    K = asm(linear_elasticity(*lame_parameters(E, nu)), basis)
    return K.tocsr(), np.asarray(basis.nodal_dofs)


def solve_static(X, cells, cell_type, E: float, nu: float, forces: np.ndarray,
                 fixed: dict[int, np.ndarray]) -> np.ndarray:
    """Displacement (n, 3) m of K u = f with ``forces`` (n, 3) N and ``fixed`` = {component: node ids}
    (zero displacement)."""
    from skfem import condense, solve

    K, nd = stiffness(X, cells, cell_type, E, nu)
    f = np.zeros(K.shape[0])
    for c in range(3):
        f[nd[c]] = forces[:, c]
    D = np.concatenate([nd[c][np.asarray(ids, dtype=np.int64)] for c, ids in fixed.items()]) \
        if fixed else np.empty(0, dtype=np.int64)
    x = solve(*condense(K, f, D=np.unique(D)))
    return np.stack([x[nd[c]] for c in range(3)], axis=1)


def linear_operator(part, v: np.ndarray) -> np.ndarray:
    """K_part · v (N) of an FEM part's OWN kernels at the reference configuration, for a global
    displacement field v (n_nodes, 3); the part's state is not touched.

    The midpoint kinematics are evaluated with u_{n−1} = −v, u_n = +v (so x_mid = X exactly and
    Δu = 2v) on a zero stress, and the force at x = X: f = −Σ V B^T C B (2v), hence K v = −f/2 —
    exactly linear in v, for any elastic response of the part's material (zero initial stress, no
    yield for small v). Used to prove that the explicit operator equals scikit-fem's stiffness.
    """
    from . import kernels

    npt = part.n_el * part.nq
    stress = np.zeros((npt, 6))
    hist = np.zeros((npt, part.model.n_hist))
    deps = np.zeros((npt, 6))
    dspin = np.zeros((npt, 3))
    strain = np.zeros((npt, 6))
    diag = np.zeros((npt, part.diag.shape[1]))
    u_prev = -np.ascontiguousarray(v[part.node_ids], dtype=np.float64)
    xe = np.zeros_like(part._xe)
    du = np.zeros_like(part._du)
    active = np.ones(part.n_el, dtype=np.bool_)
    vv = np.ascontiguousarray(v, dtype=np.float64)
    zero = np.zeros_like(part.X)
    ne = part.n_el
    fe = np.zeros_like(part.fe)
    if part.is_tet:  # the same specialised kernels the part uses in its time loop
        E_prev = np.zeros((ne, 9))
        kernels.tet_edges(part.X, -vv, part.cells, E_prev)
        cof, det = np.zeros((ne, 9)), np.zeros(ne)
        kernels.tet_step_kinematics(part.X, vv, part.cells, active, E_prev, cof, det, deps, dspin, strain, False,
                                    np.zeros(ne))
        part.kernel(stress, hist, deps, dspin, 1.0, part.params, diag)
        kernels.tet_edges(part.X, zero, part.cells, E_prev)   # cofactors at x = X
        kernels.tet_step_kinematics(part.X, zero, part.cells, np.zeros(ne, dtype=np.bool_), E_prev, cof, det,
                                    np.zeros((ne, 6)), np.zeros((ne, 3)), strain, False, np.zeros(ne))
        kernels.tet_forces_from_cofactors(cof, det, stress, active, part.c_wave, np.ones(ne), fe, np.zeros(ne),
                                          np.zeros(ne), np.zeros(ne))
    else:
        kernels.strain_increments(part.X, vv, u_prev, part.cells, part.cells_loc, part.dN, active, deps, dspin,
                                  strain, xe, du)
        part.kernel(stress, hist, deps, dspin, 1.0, part.params, diag)
        kernels.internal_forces(part.X, zero, part.cells, part.dN, part.wq, stress, active, part.c_wave,
                                np.ones(ne), fe, np.zeros(ne), np.zeros(ne), np.zeros(ne), xe)
    f = np.zeros_like(part.X)
    kernels.gather_nodal(fe, part.csr_ptr, part.csr_ent, part.node_ids, f)
    return -0.5 * f
