"""Mass scaling: added mass that lifts small elements/particles to a target time step.

The critical step of an element scales with the square root of its mass (Δt ∝ ℓ √(ρ/M) = ℓ √(m/(V M))),
so an element (or SPG particle) whose critical step Δt_e is below the target Δt* reaches it when its
mass becomes m_e (Δt*/Δt_e)² (LS-DYNA *CONTROL_TIMESTEP DT2MS < 0: only where needed):

    Δm_e = m_e · max(0, (Δt*/Δt_e)² − 1)                         (kg)

Conventional scaling (IMSCL = 0, :func:`added_mass_for_dt`): for an FEM element the added mass is
lumped equally onto its n_e nodes (Δm_e / n_e each); every node of the element then carries at
least (m_e + Δm_e)/n_e, so the element-by-element bound gives the element the step Δt* (the FEM
part is told the factor √((m_e + Δm_e)/m_e) so that its ``stable_dt`` reports the scaled step). For
SPG particles (per-node critical steps) Δm_I goes to the node itself. The added mass is real
translational mass: a scaled part is heavier as a whole.

Selective scaling (IMSCL = 1, :class:`SelectiveMassScaling`): the same Δm_e enters a non-diagonal
element matrix that is zero on rigid translation, so the element reaches the same step while the
part's translational mass stays physical.

Δt* is the critical step BEFORE TSSFAC (the integrator multiplies by TSSFAC as usual).

:func:`added_mass_for_dt` returns the global added-mass array (pass it to
``Simulation(..., added_mass=...)``) and a report: ``target_dt``, ``total_added`` (kg),
``total_mass`` (kg, of the scaled parts), ``fraction`` (added / total), ``elements_affected``
(elements + particles with Δm > 0), ``max_factor`` (largest mass factor). Mass scaling changes the
dynamics: keep ``fraction`` small, or its translational part with IMSCL = 1 (quasi-static runs;
the driver reports it).
"""
from __future__ import annotations

import math
from typing import Iterable, Sequence

import numpy as np
from numba import njit

from .errors import UserError
from .setops import unique_sorted


def element_added_mass(target_dt: float, dt_el: np.ndarray, m_el: np.ndarray) -> np.ndarray:
    """Δm_e = m_e max(0, (Δt*/Δt_e)² − 1) per element (kg); inf/0-mass entries get 0."""
    dt_el = np.asarray(dt_el, dtype=np.float64)
    m_el = np.asarray(m_el, dtype=np.float64)
    fac = np.zeros_like(dt_el)
    ok = np.isfinite(dt_el) & (dt_el > 0.0)
    fac[ok] = np.maximum(0.0, (target_dt / dt_el[ok]) ** 2 - 1.0)
    return m_el * fac


def _check_target(target_dt) -> None:
    if not (isinstance(target_dt, (int, float)) and math.isfinite(target_dt) and target_dt > 0):
        raise UserError(f"mass scaling target_dt = {target_dt!r} must be a positive time step in s")


def tet_element_steps(X: np.ndarray, cells: np.ndarray, K: float, G: float, rho: float,
                      chunk: int = 32768) -> np.ndarray:
    """Exact critical step of each linear tetrahedron with its lumped mass, s:

        Δt_e = 2/ω_e,   ω_e² = λ_max(K_e) / (m_e/4),   m_e = ρ V_e,
        K_e[ai, bj] = V_e (λ g_ai g_bj + μ g_aj g_bi + μ δ_ij g_a·g_b)

    (g_a the gradient of shape function a, λ = K − 2G/3, μ = G; the largest eigenvalue of each
    12 × 12 element matrix, numpy's batched ``eigvalsh``). The element's own ℓ/c estimate
    (:attr:`spgfem.fem.FEMPart.dt_el`) lies above it — a median 1.24× and up to 1.71× on the site
    meshes; under conventional scaling the neighbours' lumped added mass covers that, under
    selective scaling nothing does (measured on a jittered bar, 2/ω_max = 0.89 Δt* at scale factors
    ≥ 30 with the ℓ/c steps, below TSSFAC = 0.9), so :meth:`SelectiveMassScaling.for_dt` uses these steps and the
    element-by-element bound ω_max ≤ max_e ω_e then holds exactly.
    """
    X = np.asarray(X, dtype=np.float64)
    cells = np.asarray(cells, dtype=np.int64)
    lam, mu = K - 2.0 * G / 3.0, G
    out = np.empty(cells.shape[0])
    for lo in range(0, cells.shape[0], chunk):
        c = cells[lo:lo + chunk]
        x = X[c]                                       # (n, 4, 3)
        J = x[:, 1:, :] - x[:, :1, :]                  # rows: edges from node 0
        V = np.linalg.det(J) / 6.0
        Ginv = np.linalg.inv(J)                        # columns: gradients of N1..N3
        g = np.empty((c.shape[0], 4, 3))
        g[:, 1:, :] = np.transpose(Ginv, (0, 2, 1))
        g[:, 0, :] = -g[:, 1:, :].sum(axis=1)
        # the three terms as broadcast products (the three-operand einsum with the identity was 2/3
        # of the time): K[a,i,b,j] = λ g_ai g_bj + μ g_aj g_bi + μ δ_ij g_a·g_b
        Ke = lam * (g[:, :, :, None, None] * g[:, None, None, :, :])
        Ke += mu * (g[:, :, None, None, :] * np.transpose(g, (0, 2, 1))[:, None, :, :, None])
        gg = np.einsum("nak,nbk->nab", g, g)
        for i in range(3):
            Ke[:, :, i, :, i] += mu * gg
        lmax = np.linalg.eigvalsh(Ke.reshape(-1, 12, 12))[:, -1] * np.abs(V)
        out[lo:lo + chunk] = 2.0 / np.sqrt(lmax * 4.0 / (rho * np.abs(V)))
    return out


def _fem_added_mass(target_dt: float, part, apply: bool = True,
                    element_steps: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(m_e, Δm_e) per element of an FEM part (kg); eroded elements get none. With ``apply`` the
    part's ``stable_dt`` is told the element factor √((m_e + Δm_e)/m_e). ``element_steps``: the
    unscaled steps to lift (e.g. :func:`tet_element_steps`) instead of the part's ℓ/c estimate."""
    m_el = part.rho * part.vol
    # unscaled element steps (a previous call's factor removed), so repeated calls do not compound
    steps = part.dt_el / part.dt_scale if element_steps is None else element_steps
    dt_el = np.where(part.active, steps, np.inf)
    dm = element_added_mass(target_dt, dt_el, m_el)
    if apply:
        part.set_mass_scaling(np.sqrt((m_el + dm) / m_el))
    return m_el, dm


def _report(target_dt: float) -> dict:
    return {"target_dt": float(target_dt), "total_added": 0.0, "total_mass": 0.0, "fraction": 0.0,
            "elements_affected": 0, "max_factor": 1.0}


def _tally(report: dict, m: np.ndarray, dm: np.ndarray) -> None:
    """Add entities of mass ``m`` with added mass ``dm`` (kg) to a report (module docstring)."""
    report["total_added"] += float(dm.sum())
    report["total_mass"] += float(m.sum())
    report["elements_affected"] += int(np.count_nonzero(dm > 0))
    if dm.size:
        report["max_factor"] = max(report["max_factor"], float(np.max((m + dm) / np.where(m > 0, m, np.inf))))
    report["fraction"] = report["total_added"] / report["total_mass"] if report["total_mass"] > 0 else 0.0


def combine_reports(a: dict, b: dict) -> dict:
    """The report of two scalings to the same step (e.g. lumped and selective) taken together."""
    out = dict(a)
    for k in ("total_added", "total_mass", "elements_affected"):
        out[k] = a[k] + b[k]
    out["max_factor"] = max(a["max_factor"], b["max_factor"])
    out["fraction"] = out["total_added"] / out["total_mass"] if out["total_mass"] > 0 else 0.0
    return out


def added_mass_for_dt(target_dt: float, n_nodes: int, fem_parts: Iterable = (),
                      nodal: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]] = (),
                      apply: bool = True, fem_target_dt: float | None = None) -> tuple[np.ndarray, dict]:
    """Added nodal mass (n_nodes,) kg and a report dict (module docstring).

    fem_target_dt : the step the FEM parts are lifted to (default ``target_dt``; under stiffness
        damping the undamped step whose damped step is ``target_dt``, see
        :func:`spgfem.fem.damping.undamped_step_for`).

    fem_parts : :class:`spgfem.fem.FEMPart` objects (their current per-element steps ``dt_el``, element
        masses ρV_e and global cells are used; eroded elements are skipped). With ``apply`` the parts'
        ``stable_dt`` is told the element factor √((m_e + Δm_e)/m_e).
    nodal : ``(node_ids, dt_node, mass_node)`` triples for parts with per-node critical steps (SPG):
        Δm_I = m_I max(0, (Δt*/Δt_I)² − 1) on node I.
    """
    _check_target(target_dt)
    if int(n_nodes) <= 0:
        raise UserError(f"mass scaling n_nodes = {n_nodes!r} must be ≥ 1")
    added = np.zeros(int(n_nodes))
    report = _report(target_dt)
    fem_target_dt = target_dt if fem_target_dt is None else fem_target_dt
    _check_target(fem_target_dt)
    for part in fem_parts:
        m_el, dm = _fem_added_mass(fem_target_dt, part, apply)
        nn = part.cells.shape[1]
        np.add.at(added, part.cells.ravel(), np.repeat(dm / nn, nn))
        _tally(report, m_el, dm)
    for ids, dt_node, m_node in nodal:
        ids = np.asarray(ids, dtype=np.int64)
        m_node = np.asarray(m_node, dtype=np.float64)
        if ids.shape != m_node.shape or ids.shape != np.shape(dt_node):
            raise UserError("mass scaling: node_ids, dt_node and mass_node must have the same shape")
        dm = element_added_mass(target_dt, dt_node, m_node)
        added[ids] += dm
        _tally(report, m_node, dm)
    report["total_added"] = float(added.sum())
    report["fraction"] = report["total_added"] / report["total_mass"] if report["total_mass"] > 0 else 0.0
    return added, report


# ---------------------------------------------------------------------------------------------
# Selective mass scaling (LS-DYNA *CONTROL_TIMESTEP IMSCL = 1; Olovsson, Simonsson & Unosson 2005)
# ---------------------------------------------------------------------------------------------
@njit(cache=True)
def _csc_lower_solve(indptr, indices, data, diag, x):
    """x ← L⁻¹ x in place, L lower triangular in CSC (diagonal given in ``diag``)."""
    n = x.shape[0]
    for j in range(n):
        xj = x[j] / diag[j]
        x[j] = xj
        if xj != 0.0:
            for p in range(indptr[j], indptr[j + 1]):
                i = indices[p]
                if i > j:
                    x[i] -= data[p] * xj


@njit(cache=True)
def _csc_upper_solve(indptr, indices, data, diag, x):
    """x ← U⁻¹ x in place, U upper triangular in CSC (diagonal given in ``diag``)."""
    n = x.shape[0]
    for j in range(n - 1, -1, -1):
        xj = x[j] / diag[j]
        x[j] = xj
        if xj != 0.0:
            for p in range(indptr[j], indptr[j + 1]):
                i = indices[p]
                if i < j:
                    x[i] -= data[p] * xj


@njit(cache=True)
def _csc_triangular_solve3(indptr, indices, data, diag, x, lower):
    """:func:`_csc_lower_solve` (``lower``) or :func:`_csc_upper_solve` for the three columns of
    x (n, 3) in one pass over the factor (the same operations per column; a column whose x_j is 0
    gets zeros subtracted, which can change only the sign of a zero)."""
    n = x.shape[0]
    for k in range(n):
        j = k if lower else n - 1 - k
        d = diag[j]
        x0 = x[j, 0] / d
        x1 = x[j, 1] / d
        x2 = x[j, 2] / d
        x[j, 0] = x0
        x[j, 1] = x1
        x[j, 2] = x2
        if x0 != 0.0 or x1 != 0.0 or x2 != 0.0:
            for p in range(indptr[j], indptr[j + 1]):
                i = indices[p]
                if (i > j) if lower else (i < j):
                    v = data[p]
                    x[i, 0] -= v * x0
                    x[i, 1] -= v * x1
                    x[i, 2] -= v * x2


@njit(cache=True)
def _sms_solve(f, acc, nodes, perm_r, perm_c, Lp, Li, Lx, Ld, Up, Ui, Ux, Ud, w3):
    """acc[nodes] = A⁻¹ f[nodes] for the three components, with Pr A Pc = L U (SuperLU); the three
    right-hand sides go through L and U together (w3 (n, 3) work array): one pass over the factor
    instead of three, 2× faster on the site II default (1.9 M factor entries)."""
    n = nodes.shape[0]
    for i in range(n):
        g = nodes[i]
        r = perm_r[i]
        w3[r, 0] = f[g, 0]
        w3[r, 1] = f[g, 1]
        w3[r, 2] = f[g, 2]
    _csc_triangular_solve3(Lp, Li, Lx, Ld, w3, True)
    _csc_triangular_solve3(Up, Ui, Ux, Ud, w3, False)
    for i in range(n):
        g = nodes[i]
        c = perm_c[i]
        acc[g, 0] = w3[c, 0]
        acc[g, 1] = w3[c, 1]
        acc[g, 2] = w3[c, 2]


@njit(cache=True)
def _lu_unit_solve(q, perm_r, perm_c, Lp, Li, Lx, Ld, Up, Ui, Ux, Ud, w, out):
    """out = A⁻¹ e_q (local index q), with Pr A Pc = L U: one column of the Woodbury correction."""
    n = w.shape[0]
    for i in range(n):
        w[i] = 0.0
    w[perm_r[q]] = 1.0
    _csc_lower_solve(Lp, Li, Lx, Ld, w)
    _csc_upper_solve(Up, Ui, Ux, Ud, w)
    for i in range(n):
        out[i] = w[perm_c[i]]


@njit(cache=True)
def _sms_correct(acc, nodes, mod, Z, W, t, s):
    """acc[R] ← acc[R] − Z W acc[R][mod] (each component): with acc[R] = A⁻¹ f this makes it
    (A + U Δ Uᵀ)⁻¹ f (Woodbury; W = (I + Δ UᵀZ)⁻¹ Δ, Z = A⁻¹ U, U the unit columns of ``mod``).
    t, s: (k, 3) work arrays; one pass over the rows of Z for the three components."""
    k = mod.shape[0]
    n = nodes.shape[0]
    for a in range(k):
        for c in range(3):
            t[a, c] = acc[nodes[mod[a]], c]
    for a in range(k):
        for c in range(3):
            v = 0.0
            for b in range(k):
                v += W[a, b] * t[b, c]
            s[a, c] = v
    for i in range(n):
        c0 = 0.0
        c1 = 0.0
        c2 = 0.0
        for a in range(k):
            z = Z[i, a]
            c0 += z * s[a, 0]
            c1 += z * s[a, 1]
            c2 += z * s[a, 2]
        g = nodes[i]
        acc[g, 0] -= c0
        acc[g, 1] -= c1
        acc[g, 2] -= c2


@njit(cache=True)
def _sms_quadratic(a, b, cells, dm_node):
    """Σ_e (Δm_e/n) Σ_{i∈e} (a_i − ā_e)·(b_i − b̄_e): the added matrix's bilinear form aᵀ M_s b (J/(m/s)²·...)."""
    s = 0.0
    ne, nn = cells.shape
    av = np.empty((nn, 3))   # the element's rows of a and b, read once (the same sums, in the same order)
    bv = np.empty((nn, 3))
    for e in range(ne):
        w = dm_node[e]
        if w == 0.0:
            continue
        for q in range(nn):
            g = cells[e, q]
            av[q, 0] = a[g, 0]; av[q, 1] = a[g, 1]; av[q, 2] = a[g, 2]
            bv[q, 0] = b[g, 0]; bv[q, 1] = b[g, 1]; bv[q, 2] = b[g, 2]
        for k in range(3):
            ma = 0.0
            mb = 0.0
            for q in range(nn):
                ma += av[q, k]
                mb += bv[q, k]
            ma /= nn
            mb /= nn
            for q in range(nn):
                s += w * (av[q, k] - ma) * (bv[q, k] - mb)
    return s


SMS_UPDATE_MAX = 48
"""Most coupled nodes whose lumped diagonal may have changed since the last factorisation of
D_R + M_s; up to it the change is applied as a low-rank (Woodbury) correction, beyond it the matrix
is refactorised (:meth:`SelectiveMassScaling.update_diagonal`)."""
SMS_UPDATE_MAX_GROWTH = 1.0e4
"""Largest growth D'/D of a node's diagonal kept in the low-rank correction: its round-off grows
with the ratio (measured on a scaled bar: 1.6e-13 relative at 1e4, 2e-9 at 1e8), so beyond it the
matrix is refactorised."""


class SelectiveMassScaling:
    """Added mass that scales an element's deformation modes but not its translation (IMSCL = 1).

    Conventional mass scaling lumps Δm_e onto the element's nodes: it lifts the element's step to
    Δt* but also makes the part Δm_e heavier in translation — a root of a few grams weighs kilograms
    and its inertia enters the tool force. Selective mass scaling (Olovsson, Simonsson & Unosson,
    IJNME 63, 2005) adds instead, per element e of n nodes with lumped node masses m_e/n,

        M_s,e = (Δm_e / n) (I_n − 1 1ᵀ / n)      (kg, the same for x, y and z)

    which is zero on a rigid translation (1ᵀ M_s,e = 0) and (Δm_e/n) on every mode orthogonal to
    it. The element's stiffness K_e annihilates translations, so every deformation mode sees the
    mass (m_e + Δm_e)/n per node: the element's frequencies drop by √((m_e + Δm_e)/m_e), as under
    conventional scaling with the same Δm_e, and the element-by-element bound gives Δt*, while the
    part's translational mass — and so the force to accelerate it as a whole — stays physical.
    The bound needs the elements' exact steps (:func:`tet_element_steps`): conventional scaling
    has the margin of a node's lumped added mass slowing the neighbouring elements too, selective
    scaling none. With the ℓ/c estimates the true step 2/ω_max of a jittered tetrahedral bar was
    0.97 Δt* at a scale factor 4 and 0.89 Δt* at 30–3000, below the TSSFAC·Δt* = 0.9 Δt* used; on
    the site meshes the ℓ/c estimate lies a median 1.24× and up to 1.71× above the exact step, and
    a site I run (Δt 8.5e-5 s, factors up to 9·10⁶) diverged at step 611 in the crossing deep roots.
    With the exact steps the bar's true step is 1.09–1.16 Δt* (tests/test_selective_mass.py). The
    parts' ``stable_dt`` keeps their ℓ/c estimate × the factor, up to 1.71× the exact scaled step:
    run a selectively scaled model with the fixed step TSSFAC·Δt* (as :mod:`spgfem.shear` does), not
    with an automatic one. Rotations
    of an element do carry the added mass (a bending wave of length λ over elements of size h has
    its inertia raised by about Δm_e/m_e (h/λ)², not Δm_e/m_e).

    The mass matrix is no longer diagonal: on the nodes R of the scaled elements the integrator
    solves (D_R + M_s) a_R = f_R each step (D the lumped diagonal, including any lumped added mass);
    the matrix is constant and factorised once (SuperLU, ``scipy.sparse.linalg.splu``), each step
    is a forward and a backward sparse triangular solve per component (numba, no allocation).
    Kinetic energy ½ vᵀ(D + M_s)v includes the added part (:meth:`quadratic`). An eroded element
    keeps its added mass, as eroded elements keep their nodal mass (the matrix stays constant; a
    smaller stiffness with the same mass never lowers the stable step). Constrained nodes must not
    be in R (the constraint would overwrite one row of a coupled solve): :meth:`lump_constrained`
    moves the elements that touch them back to conventional scaling (:attr:`lumped`), which the
    integrator adds to the lumped diagonal.

    Only tetrahedral parts (equal lumped node masses m_e/4, for which the bound above is exact).
    """

    def __init__(self, n_nodes: int, cells: np.ndarray, dm: np.ndarray, part_names: Sequence[str] = ()):
        cells = np.ascontiguousarray(cells, dtype=np.int64)
        dm = np.asarray(dm, dtype=np.float64)
        if cells.ndim != 2 or dm.shape != (cells.shape[0],):
            raise UserError(f"selective mass scaling: cells {cells.shape} and added masses {dm.shape} do not match")
        if dm.size and (not np.all(np.isfinite(dm)) or dm.min() < 0):
            raise UserError("selective mass scaling: added element masses must be finite and ≥ 0 kg")
        keep = dm > 0.0
        self.n_nodes = int(n_nodes)
        self.cells = np.ascontiguousarray(cells[keep])
        self.dm = dm[keep]
        self.dm_node = self.dm / max(1, cells.shape[1])
        self.part_names = list(part_names)
        self.lumped = np.zeros(self.n_nodes)
        self.matrix = None        # D_R + M_s (scipy CSC) after factorize
        self.nnz_factor = 0
        self.refactorizations = 0
        self.low_rank_updates = 0
        self._factor = None
        self._assembled = None    # (nodes, M_s on them as CSC): constant until lump_constrained
        self._reset_update(np.zeros(0))
        self.element_steps = {}   # part name -> exact unscaled element steps (for_dt), s

    @property
    def lumped_back(self) -> float:
        """Σ Δm_e (kg) of the elements moved back to lumped scaling by :meth:`lump_constrained`."""
        return float(self.lumped.sum())

    @classmethod
    def for_dt(cls, target_dt: float, n_nodes: int, fem_parts: Iterable) -> tuple["SelectiveMassScaling", dict]:
        """The selective added mass that lifts every element of ``fem_parts`` to the step ``target_dt``
        (Δm_e as :func:`element_added_mass`); the parts' ``stable_dt`` is told the scaled steps."""
        _check_target(target_dt)
        cells, dms, names, exact = [], [], [], {}
        report = _report(target_dt)
        for part in fem_parts:
            if part.cell_type != "tetra":
                raise UserError(f"selective mass scaling (IMSCL = 1): part {part.name!r} has {part.cell_type} cells; "
                                "it is implemented for tetra parts only (use conventional mass scaling, IMSCL = 0)")
            steps = tet_element_steps(part.X, part.cells, part.K, part.G, part.rho)
            m_el, dm = _fem_added_mass(target_dt, part, element_steps=steps)
            exact[part.name] = steps
            cells.append(part.cells)
            dms.append(dm)
            names.append(part.name)
            _tally(report, m_el, dm)
        if not cells:
            raise UserError("selective mass scaling (IMSCL = 1): no FEM part to scale")
        sms = cls(n_nodes, np.vstack(cells), np.concatenate(dms), names)
        sms.element_steps = exact
        return sms, report

    @property
    def nodes(self) -> np.ndarray:
        """Global ids of the nodes R coupled by the added matrix."""
        return unique_sorted(self.cells)

    @property
    def total_added(self) -> float:
        """Σ Δm_e (kg) still in the selective matrix (none of it in translation)."""
        return float(self.dm.sum())

    def lump_constrained(self, constrained: np.ndarray) -> int:
        """Move the elements with a node in ``constrained`` to conventional scaling: their Δm_e/n goes
        to :attr:`lumped` (kg per node, to be added to the lumped diagonal; it accumulates, so a
        second Simulation on the same object sees the same mass). Returns the number of elements moved."""
        flag = np.zeros(self.n_nodes, dtype=bool)
        flag[np.asarray(constrained, dtype=np.int64)] = True
        touch = flag[self.cells].any(axis=1)
        if touch.any():
            nn = self.cells.shape[1]
            np.add.at(self.lumped, self.cells[touch].ravel(), np.repeat(self.dm_node[touch], nn))
            self.cells = np.ascontiguousarray(self.cells[~touch])
            self.dm = self.dm[~touch]
            self.dm_node = self.dm_node[~touch]
            self._factor = None
            self._assembled = None
        return int(np.count_nonzero(touch))

    def _assemble(self):
        """(nodes R, M_s on R as CSC); cached: the cells and their added masses stay constant."""
        import scipy.sparse as sp

        if self._assembled is None:
            nodes = self.nodes
            loc = np.full(self.n_nodes, -1, dtype=np.int64)
            loc[nodes] = np.arange(nodes.size)
            c = loc[self.cells]
            nn = c.shape[1]
            rows = np.repeat(c, nn, axis=1).ravel()
            cols = np.tile(c, (1, nn)).ravel()
            w = self.dm_node[:, None, None] * (np.eye(nn)[None] - 1.0 / nn)
            self._assembled = (nodes, sp.csc_matrix((w.ravel(), (rows, cols)), shape=(nodes.size, nodes.size)))
        return self._assembled

    def _reset_update(self, base: np.ndarray) -> None:
        self._base = base                                 # D_R the factor was computed with, kg
        self._mod = np.zeros(0, dtype=np.int64)           # local indices whose diagonal changed since, in order
        self._Z = np.zeros((base.size, 0))                # A⁻¹ U, one column per entry of _mod
        self._W = np.zeros((0, 0))                        # (I + Δ UᵀZ)⁻¹ Δ
        self._dmod = np.zeros(0)                          # D of the _mod nodes when _W was formed
        self._tk = np.zeros((0, 3))
        self._sk = np.zeros((0, 3))

    def factorize(self, mass: np.ndarray) -> None:
        """Assemble A = D_R + Σ_e M_s,e on the nodes R (``mass`` the lumped diagonal, kg) and factorise it."""
        import scipy.sparse as sp
        from scipy.sparse.linalg import splu

        nodes, Ms = self._assemble()
        if nodes.size == 0:
            self._factor = ()
            self._reset_update(np.zeros(0))
            return
        d = np.asarray(mass, dtype=np.float64)[nodes]
        if np.any(d <= 0):
            bad = int(nodes[np.flatnonzero(d <= 0)[0]])
            raise UserError(f"selective mass scaling: node {bad} has no lumped mass (it belongs to no part)")
        A = Ms + sp.diags(d, format="csc")
        lu = splu(A.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
        L, U = lu.L.tocsc(), lu.U.tocsc()
        L.sort_indices()
        U.sort_indices()
        self._factor = (nodes, lu.perm_r.astype(np.int64), lu.perm_c.astype(np.int64),
                        L.indptr.astype(np.int64), L.indices.astype(np.int64), L.data, L.diagonal().copy(),
                        U.indptr.astype(np.int64), U.indices.astype(np.int64), U.data, U.diagonal().copy(),
                        np.zeros(nodes.size))
        self._w3 = np.zeros((nodes.size, 3))
        self.nnz_factor = int(L.nnz + U.nnz)
        self.matrix = A
        self.refactorizations += 1
        self._reset_update(d.copy())

    def update_diagonal(self, mass: np.ndarray, order: np.ndarray | None = None) -> None:
        """The lumped diagonal grew on some nodes (dynamic mass scaling): solve with
        A' = A + U Δ Uᵀ without refactorising (A the factorised matrix, U the unit columns of the k
        changed nodes, Δ their mass increase, kg), by the Woodbury identity

            A'⁻¹ f = A⁻¹ f − Z (I + Δ UᵀZ)⁻¹ Δ Uᵀ A⁻¹ f,     Z = A⁻¹ U   (k solves, once per change)

        — exact up to round-off, O(n k) a step instead of a refactorisation (at site II a growth
        event touches one tetrahedron's four nodes). Beyond :data:`SMS_UPDATE_MAX` changed nodes
        the matrix is refactorised with the current diagonal, and also when a node's diagonal grew
        more than :data:`SMS_UPDATE_MAX_GROWTH` times (round-off). :attr:`matrix` stays the factorised
        A (the base diagonal), not A'. ``order`` (checkpoint restore) gives
        the changed nodes in the order their columns were added, so a resumed run repeats the same
        arithmetic."""
        if self._factor is None:
            raise RuntimeError("selective mass scaling: update_diagonal before factorize")
        if not self._factor:
            return
        nodes = self._factor[0]
        d = np.asarray(mass, dtype=np.float64)[nodes]
        changed = np.flatnonzero(d != self._base)
        if order is not None:
            order = np.asarray(order, dtype=np.int64)
            if (np.unique(order).size != order.size or not np.all(np.isin(changed, order))
                    or (order.size and not (0 <= order.min() and order.max() < nodes.size))):
                raise UserError("selective mass scaling: the checkpoint's changed nodes do not match its masses")
            new = order
        else:
            new = changed[~np.isin(changed, self._mod)]
        if new.size == 0 and changed.size == self._mod.size and np.array_equal(d[self._mod], self._dmod):
            return
        mod = np.concatenate([self._mod, new])
        if mod.size > SMS_UPDATE_MAX or np.any(d[mod] > SMS_UPDATE_MAX_GROWTH * self._base[mod]):
            self.factorize(mass)
            return
        (_, perm_r, perm_c, Lp, Li, Lx, Ld, Up, Ui, Ux, Ud, w) = self._factor
        Z = np.empty((nodes.size, mod.size))
        Z[:, :self._mod.size] = self._Z
        col = np.empty(nodes.size)
        for a in range(self._mod.size, mod.size):
            _lu_unit_solve(int(mod[a]), perm_r, perm_c, Lp, Li, Lx, Ld, Up, Ui, Ux, Ud, w, col)
            Z[:, a] = col
        delta = d[mod] - self._base[mod]
        k = mod.size
        self._W = np.linalg.solve(np.eye(k) + delta[:, None] * Z[mod, :], np.diag(delta))
        self._Z = np.ascontiguousarray(Z)
        self._mod = mod
        self._dmod = d[mod].copy()
        self._tk = np.zeros((k, 3))
        self._sk = np.zeros((k, 3))
        self.low_rank_updates += 1

    def state_dict(self) -> dict:
        """What a restore needs to repeat the run's arithmetic: the diagonal of the last
        factorisation and the changed nodes in their order."""
        return {"base": self._base, "mod": self._mod}

    def load_state_dict(self, data: dict, mass: np.ndarray) -> None:
        """Factorise with the saved base diagonal, then re-apply the low-rank update to ``mass``."""
        base = np.asarray(data["base"], dtype=np.float64)
        nodes = self._assemble()[0]
        if base.shape != nodes.shape:
            raise UserError(f"selective mass scaling: the checkpoint has {base.size} coupled nodes, this model "
                            f"{nodes.size}")
        m = np.array(mass, dtype=np.float64)
        m[nodes] = base
        self.factorize(m)
        self.update_diagonal(mass, order=np.asarray(data["mod"], dtype=np.int64))

    def solve(self, f: np.ndarray, acc: np.ndarray) -> None:
        """acc[R] = (D_R + M_s)⁻¹ f[R] (m/s²); the other rows of ``acc`` are left as they are."""
        if self._factor is None:
            raise RuntimeError("selective mass scaling: solve before factorize")
        if self._factor:
            _sms_solve(f, acc, *self._factor[:-1], self._w3)
            if self._mod.size:
                _sms_correct(acc, self._factor[0], self._mod, self._Z, self._W, self._tk, self._sk)

    def quadratic(self, a: np.ndarray, b: np.ndarray) -> float:
        """aᵀ M_s b over the three components (kg·[a][b])."""
        return float(_sms_quadratic(a, b, self.cells, self.dm_node)) if self.cells.size else 0.0

    def summary(self) -> dict:
        return {"imscl": 1, "selective_added": self.total_added, "lumped_back_constrained": self.lumped_back,
                "parts": self.part_names, "coupled_nodes": int(self.nodes.size),
                "factor_nonzeros": self.nnz_factor, "refactorizations": self.refactorizations,
                "low_rank_updates": self.low_rank_updates}


class DynamicMassScaling:
    """Mass added during a fixed-step run to the FEM elements whose step fell below Δt* (LS-DYNA
    *CONTROL_TIMESTEP DT2MS < 0 re-evaluates the element steps every cycle in the same way).

    The set-up scaling (:func:`added_mass_for_dt`, :class:`SelectiveMassScaling`) lifts every
    element to Δt* in the reference geometry; the run then takes the fixed step TSSFAC·Δt*. An
    element compressed by more than 1 − TSSFAC in its critical dimension has a step below the one
    taken and the explicit update diverges there — measured at site I, default mesh, Δt 8.5e-5 s:
    the blade pushes the stem and the whole stubble down, the deep roots' ℓ/c steps fall from
    9.67e-5 to 7.3e-5 s (level 7) within 472 steps and the run diverged at step 556, in root tips
    100 mm below the blade. Each step, after the forces (which refresh the elements' ℓ/c step
    ``dt_el`` in the current geometry), every active element e with

        Δt_e = b_e · dt_el,e < θ Δt*        (θ = ``threshold``, default 0.97)

    gets the lumped mass Δm_e = m_eff,e ((hΔt*/Δt_e)² − 1) on its nodes (m_eff,e = m_e · s_e², s_e its
    current step factor, which grows by hΔt*/Δt_e), so that its step is hΔt* (h = ``headroom``,
    default 1.1, so that an element compressed further is not raised again at once: a selective
    matrix is refactorised each time, 1.1 s at site II on the default mesh, against 0.6 s for a
    step). The check runs every ``every`` steps (default 10: the blade then travels 0.42 mm at
    site II, and the margin from θ = 0.97 to the instability at TSSFAC = 0.9 covers 7 % more
    compression). b_e = Δt_exact,e /
    dt_el,e at set-up: 1 for conventionally scaled parts (their ℓ/c steps were used), the exact
    over the ℓ/c step (:func:`tet_element_steps`; ``exact_steps``, part name → steps, passes those
    :meth:`SelectiveMassScaling.for_dt` computed) for the selectively scaled ones; the ratio of the
    two screens the candidates (b_e dt_el,e < θΔt*), whose exact step in the current geometry then
    decides and re-anchors b_e (selective parts; the ratio changes with the shape — by 5 % on a tet
    compressed 25 %, so an element can pass the screen with its exact step a few % under θΔt*;
    measured ≥ 0.91 Δt*, above TSSFAC). The lumped diagonal changes, so a selective
    matrix is refactorised (SuperLU) on the steps that add mass. The kinetic energy ½Δm|v|² that
    the added mass carries at once is booked as ``Energies.added_mass_energy`` (an input of the
    balance); the mass arrives at the node's velocity, so it also carries the momentum Δm v (not
    booked). Element factors, the global mass and this object's ratios and parameters are in the
    checkpoint; a checkpoint of another scheme is refused. The exact steps of the candidates take
    the current volume as their mass (smaller under compression: the step is underestimated, the
    safe side). Open: between two checks (``every``) an element crushed fast at the blade can pass
    below TSSFAC·Δt*; ``every = 1`` closes that at the cost of a mask over the elements per step.

    ``fem_target_dt`` (default Δt*): the step the FEM elements are held at, in place of Δt* — under
    stiffness damping β the undamped step √(Δt*² + 2Δt*β) whose damped step is Δt*
    (:func:`spgfem.fem.damping.undamped_step_for`); the SPG particles keep Δt*.

    SPG parts (``spg_parts``, scheme 3): on every call, the particles and integration points whose
    operator rows changed since the last one (a reference update, bond failure, a freed particle)
    and whose step indicator 2/ω is below θΔt* get masses raised until it is hΔt*
    (:meth:`spgfem.spg.part.SPGPart.raise_point_steps`, which gives the indicators and the
    measurement that called for them). The check follows the row changes, not ``every``: the unstable point of site II diverged two
    steps after the update that made it.
    """

    SCHEME = 3.0   # version of the rules below, in the checkpoint

    def __init__(self, target_dt: float, fem_parts: Iterable, selective_parts: Iterable = (),
                 threshold: float = 0.97, headroom: float = 1.1, every: int = 10,
                 exact_steps: dict | None = None, spg_parts: Iterable = (), fem_target_dt: float | None = None):
        _check_target(target_dt)
        if fem_target_dt is not None:
            _check_target(fem_target_dt)
        if not (0.5 <= threshold <= 1.0):
            raise UserError(f"dynamic mass scaling: threshold = {threshold!r} is outside [0.5, 1]")
        if not (1.0 <= headroom <= 2.0):
            raise UserError(f"dynamic mass scaling: headroom = {headroom!r} is outside [1, 2]")
        if not (isinstance(every, int) and every >= 1):
            raise UserError(f"dynamic mass scaling: every = {every!r} must be an integer ≥ 1 (steps)")
        self.target_dt = float(target_dt)
        self.fem_target_dt = float(target_dt if fem_target_dt is None else fem_target_dt)
        self.threshold = float(threshold)
        self.headroom = float(headroom)
        self.every = every
        self._calls = 0
        sel = {id(p) for p in selective_parts}
        self.parts = []
        self.base = []
        self.exact = []
        for part in fem_parts:
            self.exact.append(id(part) in sel)
            if id(part) in sel:
                if part.cell_type != "tetra":
                    raise UserError(f"dynamic mass scaling: selective part {part.name!r} is not tetrahedral")
                steps = (exact_steps or {}).get(part.name)
                if steps is None:
                    steps = tet_element_steps(part.X, part.cells, part.K, part.G, part.rho)
                exact = steps * part.dt_scale
                b = np.where(np.isfinite(part.dt_el) & (part.dt_el > 0), exact / part.dt_el, 1.0)
            else:
                b = np.ones(part.n_el)
            self.parts.append(part)
            self.base.append(np.minimum(b, 1.0))
        self.base_min = [float(b.min()) if b.size else 1.0 for b in self.base]
        self.spg_parts = list(spg_parts)
        self.added = 0.0
        self.events = 0
        self.elements = 0
        self.spg_added = 0.0
        self.spg_events = 0

    def update(self, mass: np.ndarray, u: np.ndarray | None = None, step: int | None = None):
        """Raise the elements below θΔt* to Δt* (``mass`` is the global lumped diagonal, kg, changed
        in place; ``u`` the displacements, m, for the exact steps of the candidates of selective
        parts in the current geometry; ``step`` the step number: the check runs when it is a
        multiple of ``every``, so a resumed run checks on the same steps — without it, every
        ``every``-th call). Returns (node ids, added kg per id) or None."""
        self._calls += 1
        n = (self._calls - 1) if step is None else int(step)
        limit = self.threshold * self.target_dt
        ids, dms = [], []
        for part in self.spg_parts:
            got = part.raise_point_steps(mass, limit, self.headroom * self.target_dt)
            if got is not None:
                ids.append(got[0])
                dms.append(got[1])
                self.spg_added += float(got[1].sum())
                self.spg_events += 1
        if n % self.every:
            return (np.concatenate(ids), np.concatenate(dms)) if ids else None
        n_spg = len(ids)
        limit = self.threshold * self.fem_target_dt
        for k, (part, b, exact) in enumerate(zip(self.parts, self.base, self.exact)):
            if part.stable_dt() * self.base_min[k] >= limit:
                continue
            cand = np.flatnonzero(part.active & (part.dt_el * b < limit))
            if cand.size == 0:
                continue
            if exact and u is not None:  # the exact step in the current shape; re-anchor the ratio
                dt_c = tet_element_steps(part.X + u, part.cells[cand], part.K, part.G, part.rho) * part.dt_scale[cand]
                b[cand] = np.minimum(dt_c / part.dt_el[cand], 1.0)
                self.base_min[k] = float(b.min())
            else:
                dt_c = part.dt_el[cand] * b[cand]
            low = dt_c < limit
            bad = cand[low]
            if bad.size == 0:
                continue
            g = self.headroom * self.fem_target_dt / dt_c[low]
            m_eff = part.rho * part.V0[bad] * part.dt_scale[bad] ** 2
            dm = m_eff * (g * g - 1.0)
            factor = part.dt_scale.copy()
            factor[bad] *= g
            part.set_mass_scaling(factor)
            nn = part.cells.shape[1]
            nodes = part.cells[bad].ravel()
            per = np.repeat(dm / nn, nn)
            np.add.at(mass, nodes, per)
            ids.append(nodes)
            dms.append(per)
            self.added += float(dm.sum())
            self.elements += int(bad.size)
        if not ids:
            return None
        if len(ids) > n_spg:
            self.events += 1
        return np.concatenate(ids), np.concatenate(dms)

    def state_dict(self) -> dict:
        out = {f"base{k}": b.copy() for k, b in enumerate(self.base)}
        out["counters"] = np.array([self.added, float(self.events), float(self.elements), float(self._calls),
                                    self.spg_added, float(self.spg_events)])
        out["scheme"] = np.array([self.SCHEME, self.target_dt, self.threshold, self.headroom, float(self.every)])
        out["fem_target_dt"] = np.array([self.fem_target_dt])
        return out

    def load_state_dict(self, data) -> None:
        mine = np.array([self.SCHEME, self.target_dt, self.threshold, self.headroom, float(self.every)])
        theirs = np.asarray(data.get("scheme", np.zeros(0)), dtype=np.float64)
        if theirs.shape == mine.shape and theirs[0] == 2.0:
            # scheme 2 is scheme 3 without the SPG points: a run from before resumes under them (its
            # rows count as changed after the restore, so every point is checked at the first step)
            theirs = np.concatenate([[self.SCHEME], theirs[1:]])
        if theirs.shape != mine.shape or not np.allclose(theirs, mine, rtol=1e-12, atol=0):
            raise UserError("dynamic mass scaling: the checkpoint was written with another scheme or "
                            f"parameters (version, Δt*, θ, headroom, every = {theirs.tolist()}; this run "
                            f"{mine.tolist()}): refusing to resume")
        fem_t = float(np.asarray(data.get("fem_target_dt", [self.target_dt]), dtype=np.float64)[0])
        if not np.isclose(fem_t, self.fem_target_dt, rtol=1e-12, atol=0):
            raise UserError(f"dynamic mass scaling: the checkpoint holds the FEM elements at {fem_t:.6g} s, this run "
                            f"at {self.fem_target_dt:.6g} s (stiffness damping differs): refusing to resume")
        for k in range(len(self.base)):
            b = np.asarray(data[f"base{k}"], dtype=np.float64)
            if b.shape != self.base[k].shape:
                raise UserError(f"dynamic mass scaling: checkpoint base{k} has shape {b.shape}, expected {self.base[k].shape}")
            self.base[k][:] = b
            self.base_min[k] = float(b.min()) if b.size else 1.0
        c = np.asarray(data["counters"], dtype=np.float64)
        self.added, self.events, self.elements, self._calls = float(c[0]), int(c[1]), int(c[2]), int(c[3])
        self.spg_added, self.spg_events = (float(c[4]), int(c[5])) if c.size >= 6 else (0.0, 0)

    def summary(self) -> dict:
        return {"dynamic_added": self.added, "dynamic_events": self.events, "dynamic_element_updates": self.elements,
                "dynamic_spg_added": self.spg_added, "dynamic_spg_events": self.spg_events,
                "dynamic_spg_points": int(sum(p.points_raised for p in self.spg_parts)),
                "dynamic_spg_particles": int(sum(p.particles_raised for p in self.spg_parts)),
                "dynamic_threshold": self.threshold, "dynamic_headroom": self.headroom, "dynamic_every": self.every}
