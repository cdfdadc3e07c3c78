"""FEM solid part: elements and mass from scikit-fem, operator = scikit-fem stiffness, explicit
relaxation to scikit-fem's static solution, stable step, erosion, bad input, restart, threads."""
from __future__ import annotations

import numba
import numpy as np
import pytest

from spgfem.errors import ModelError, SimulationError, UserError
from spgfem.fem import FEMOptions, FEMPart
from spgfem.fem.elements import reference_element
from spgfem.fem.static import linear_operator, solve_static, stiffness
from spgfem.integrator import Simulation, new_state
from spgfem.model import box_mesh, tet_volumes
from spgfem.providers import FixedComponents

ELASTIC = {"model": "elastic", "RO": 1000.0, "E": 1e6, "PR": 0.3}
ROOT = {"model": "isotropic_plastic", "RO": 264.98, "G": 223.85e6, "SIGY": 14.3e6, "ETAN": 0.65e6, "BULK": 485e6}


pytestmark = pytest.mark.usefixtures("one_thread")


def jittered_box(cell_type, div=(3, 2, 4), size=(1.0, 1.3, 0.7), jitter=0.05, seed=1):
    X, cells, faces = box_mesh(size, div, cell_type=cell_type)
    rng = np.random.default_rng(seed)
    return X + rng.uniform(-jitter, jitter, X.shape), cells, faces


@pytest.mark.parametrize("cell_type", ["tetra", "hexahedron"])
def test_reference_element_is_vtk_ordered_and_partition_of_unity(cell_type):
    ref = reference_element(cell_type)
    # ∑_a ∂N_a/∂ξ = 0 at every quadrature point; weights sum to the reference volume
    assert np.abs(ref.dNdxi.sum(axis=1)).max() < 1e-14
    assert ref.weights.sum() == pytest.approx(1 / 6 if cell_type == "tetra" else 1.0, rel=1e-14)
    if cell_type == "hexahedron":
        import skfem

        corners = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1.]])
        e = skfem.ElementHex1()
        for a in range(8):
            phi, _ = e.lbasis(corners.T, int(ref.skfem_perm[a]))
            assert np.allclose(phi, np.eye(8)[a])


@pytest.mark.parametrize("cell_type", ["tetra", "hexahedron"])
def test_volume_and_lumped_mass_from_skfem(cell_type):
    X, cells, _ = jittered_box(cell_type)
    p = FEMPart(X, cells, cell_type, ELASTIC)
    assert np.allclose(p.V0, p.V0_skfem, rtol=1e-12)
    assert p.mass_loc.min() > 0
    assert p.mass_loc.sum() == pytest.approx(1000.0 * p.V0.sum(), rel=1e-12)
    if cell_type == "tetra":  # row sum of the P1 consistent mass = ρV/4 per node
        m = np.zeros(p.node_ids.size)
        np.add.at(m, p.cells_loc.ravel(), np.repeat(1000.0 * p.V0 / 4, 4))
        assert np.allclose(p.mass_loc, m, rtol=1e-12)
    mass = np.zeros(X.shape[0])
    p.add_mass(mass)
    p.add_mass(mass)  # a second part on the same nodes (shared-node coupling) adds its own mass
    assert np.allclose(mass[p.node_ids], 2 * p.mass_loc)


@pytest.mark.parametrize("cell_type", ["tetra", "hexahedron"])
def test_explicit_operator_equals_skfem_stiffness(cell_type):
    X, cells, _ = jittered_box(cell_type)
    p = FEMPart(X, cells, cell_type, ELASTIC)
    K, nd = stiffness(X, cells, cell_type, 1e6, 0.3)
    rng = np.random.default_rng(3)
    v = rng.standard_normal(X.shape)
    x = np.zeros(K.shape[0])
    for c in range(3):
        x[nd[c]] = v[:, c]
    y = K @ x
    ref = np.stack([y[nd[c]] for c in range(3)], axis=1)
    assert np.linalg.norm(linear_operator(p, v) - ref) <= 1e-12 * np.linalg.norm(ref)


def test_tet_kernels_equal_generic_kernels():
    """The specialised P1-tet time-loop kernels (edges kept per element, cofactor forces) reproduce the
    generic reference-gradient kernels on a random motion and a random stress."""
    from spgfem.fem import kernels as K

    X, cells, _ = jittered_box("tetra", div=(4, 3, 3), jitter=0.05)
    p = FEMPart(X, cells, "tetra", ROOT)
    rng = np.random.default_rng(5)
    u = 0.01 * rng.standard_normal(X.shape)
    up = 0.01 * rng.standard_normal((p.node_ids.size, 3))
    up_glob = np.zeros_like(X)
    up_glob[p.node_ids] = up
    stress = rng.standard_normal((p.n_el, 6))
    out = []
    for tet in (True, False):
        deps, dspin, strain = np.zeros((p.n_el, 6)), np.zeros((p.n_el, 3)), np.full((p.n_el, 6), 1e-3)
        fe, dt_el, vol, dmin = np.zeros_like(p.fe), np.zeros(p.n_el), np.zeros(p.n_el), np.zeros(p.n_el)
        if tet:
            E_prev, cof, det = np.zeros((p.n_el, 9)), np.zeros((p.n_el, 9)), np.zeros(p.n_el)
            K.tet_edges(X, up_glob, p.cells, E_prev)
            K.tet_step_kinematics(X, u, p.cells, p.active, E_prev, cof, det, deps, dspin, strain, True,
                                  np.zeros(p.n_el))
            K.tet_forces_from_cofactors(cof, det, stress, p.active, p.c_wave, p.dt_scale, fe, dt_el, vol, dmin)
        else:
            K.strain_increments(X, u, up, p.cells, p.cells_loc, p.dN, p.active, deps, dspin, strain, p._xe, p._du)
            K.internal_forces(X, u, p.cells, p.dN, p.wq, stress, p.active, p.c_wave, p.dt_scale, fe, dt_el, vol,
                              dmin, p._xe)
        out.append((deps, dspin, strain, fe, dt_el, vol, dmin))
    for a, b in zip(out[0], out[1]):
        assert np.allclose(a, b, rtol=1e-11, atol=1e-13 * np.abs(b).max())


@pytest.mark.parametrize("cell_type", ["tetra", "hexahedron"])
def test_constant_strain_patch(cell_type):
    """A linear displacement gives the same stress at every point and no force on interior nodes."""
    X, cells, faces = jittered_box(cell_type, div=(3, 3, 3), size=(1, 1, 1), jitter=0.04)
    p = FEMPart(X, cells, cell_type, ELASTIC)
    st = new_state(X)
    p.initialize(st)
    A = np.array([[1e-4, 2e-5, 0], [0, -5e-5, 3e-5], [1e-5, 0, 2e-4]])
    st.u[:] = X @ A.T
    f = np.zeros_like(X)
    p.add_forces(st, f)
    s = p.stress
    assert np.abs(s - s[0]).max() <= 1e-10 * np.abs(s[0]).max()
    bnd = np.unique(np.concatenate([c for _, c in faces.values()]))
    interior = np.setdiff1d(np.arange(X.shape[0]), bnd)
    assert interior.size > 0
    assert np.abs(f[interior]).max() <= 1e-10 * np.abs(f).max()
    # small-strain check: σ = λ tr ε 1 + 2 μ ε within the O(|∇u|) midpoint-configuration effect
    lam, mu = 1e6 * 0.3 / (1.3 * 0.4), 1e6 / 2.6
    eps = 0.5 * (A + A.T)
    sig = lam * np.trace(eps) * np.eye(3) + 2 * mu * eps
    ref = np.array([sig[0, 0], sig[1, 1], sig[2, 2], sig[0, 1], sig[1, 2], sig[2, 0]])
    assert np.abs(s[0] - ref).max() <= 1e-3 * np.abs(ref).max()


def test_explicit_relaxes_to_skfem_static_solution():
    """Issue 5: the explicit solution of an FEM-only block relaxes to scikit-fem's static solution (≤ 0.5 %)."""
    import scipy.sparse as sp
    import scipy.sparse.linalg as sla

    from spgfem.fem.loads import NodalForces

    E, nu = 1e6, 0.3
    X, cells, faces = box_mesh((1.0, 0.4, 0.4), (10, 4, 4), cell_type="tetra")
    p = FEMPart(X, cells, "tetra", ELASTIC)
    fix = np.unique(faces["xmin"][1])
    tip = np.unique(faces["xmax"][1])
    F = np.zeros((tip.size, 3))
    F[:, 2] = -1.6e-3 / tip.size  # bending + tension, strains ~1e-5 (geometric nonlinearity negligible)
    F[:, 0] = 1.6e-4 / tip.size
    Fg = np.zeros_like(X)
    Fg[tip] = F
    us = solve_static(X, cells, "tetra", E, nu, Fg, {0: fix, 1: fix, 2: fix})
    # critical damping of the first mode: ω₁ from the same stiffness and lumped mass
    K, nd = stiffness(X, cells, "tetra", E, nu)
    free = np.setdiff1d(np.arange(X.shape[0]), fix)
    m = np.zeros(K.shape[0])
    for c in range(3):
        m[nd[c]] = p.mass_loc
    dofs = np.sort(np.concatenate([nd[c][free] for c in range(3)]))
    Mi = sp.diags(1 / np.sqrt(m[dofs]))
    w1 = float(np.sqrt(sla.eigsh(Mi @ K[dofs][:, dofs] @ Mi, k=1, sigma=0, which="LM")[0][0]))
    st = new_state(X)
    sim = Simulation(st, [p, NodalForces(tip, F)], [FixedComponents(fix)], tssfac=0.9, damping=2 * w1)
    sim.run(end_time=12.0 / w1)
    err = np.linalg.norm(st.u - us) / np.linalg.norm(us)
    assert err <= 5e-3, err
    assert sim.energies.balance_error() < 1e-6


@pytest.mark.parametrize("cell_type", ["tetra", "hexahedron"])
def test_stable_dt_against_true_bound(cell_type):
    """Δt_e = κ ℓ_e / c ≤ 2/ω_max (lumped mass, scikit-fem stiffness) on regular meshes — where plain
    ℓ/c is up to 13 % (tet) / 21 % (hex) above the bound — and on jittered ones; and not wastefully
    small on the regular cube (≥ 0.9 of the bound)."""
    import scipy.sparse as sp
    import scipy.sparse.linalg as sla

    ratios = []
    for jitter in (0.0, 0.02):
        for size, div in (((1, 1, 1), (4, 4, 4)), ((1, 1, 1), (5, 3, 3)), ((1, 0.5, 0.5), (5, 3, 3))):
            for nu in (0.0, 0.3, 0.49, 0.499):
                X, cells, _ = jittered_box(cell_type, div=div, size=size, jitter=jitter * min(size))
                p = FEMPart(X, cells, cell_type, dict(ELASTIC, PR=nu))
                K, nd = stiffness(X, cells, cell_type, 1e6, nu)
                m = np.zeros(K.shape[0])
                for c in range(3):
                    m[nd[c]] = p.mass_loc
                Mi = sp.diags(1 / np.sqrt(m))
                w2 = sla.eigsh(Mi @ K @ Mi, k=1, which="LA", tol=1e-10)[0][0]
                ratios.append(p.stable_dt() * np.sqrt(w2) / 2)
    assert max(ratios) <= 1.0, max(ratios)
    assert max(ratios) >= 0.9, max(ratios)


def test_inverted_tets_are_refused_with_ids():
    X, cells, _ = box_mesh((1, 1, 1), (2, 2, 2), cell_type="tetra")
    cells = cells.copy()
    cells[[3, 7]] = cells[[3, 7]][:, [1, 0, 2, 3]]
    with pytest.raises(ModelError, match=r"2 inverted .*cell ids 3, 7"):
        FEMPart(X, cells, "tetra", ELASTIC)


def test_inversion_during_run_is_an_error_or_erodes():
    X, cells, _ = box_mesh((1, 1, 1), (1, 1, 1), cell_type="tetra")
    st = new_state(X)
    for mode in ("error", "erode"):
        p = FEMPart(X, cells, "tetra", ELASTIC, options=FEMOptions(on_inversion=mode))
        p.initialize(st)
        st.u[:] = 0.0
        st.u[6] = -2.0 * X[6]  # node 6 = (1,1,1) pushed through the block to (−1,−1,−1)
        bad = np.flatnonzero(tet_volumes(X + st.u, cells) <= 0)  # independent check of which invert
        assert 0 < bad.size < 6
        f = np.zeros_like(X)
        if mode == "error":
            with pytest.raises(SimulationError, match=r"inverted .*cell ids " + ", ".join(map(str, bad)) + ";"):
                p.add_forces(st, f)
        else:
            p.add_forces(st, f)
            assert p.n_eroded == bad.size and np.all(p.eroded_reason[bad] == 11)
            assert np.all(p.fe[bad] == 0.0) and np.isfinite(f).all()
    with pytest.raises(UserError, match="on_inversion"):
        FEMOptions(on_inversion="ignore").validate()


def test_card_that_does_not_fit_an_fem_part_is_refused():
    X, cells, _ = box_mesh((1, 1, 1), (1, 1, 1), cell_type="tetra")
    with pytest.raises(ModelError, match=r"'rigid' cannot be used by an FEM part"):
        FEMPart(X, cells, "tetra", {"model": "rigid", "RO": 7850.0, "E": 2e11, "PR": 0.3})
    with pytest.raises(ModelError, match="unknown material model"):
        FEMPart(X, cells, "tetra", {"model": "steel"})
    with pytest.raises(ModelError, match=r"isotropic_plastic.SIGY = -1 is outside"):
        FEMPart(X, cells, "tetra", dict(ROOT, SIGY=-1.0))
    with pytest.raises(ModelError, match="'model' field"):
        FEMPart(X, cells, "tetra", {"E": 1.0})
    with pytest.raises(ModelError, match="cell type 'wedge'"):
        FEMPart(X, cells, "wedge", ELASTIC)
    with pytest.raises(ModelError, match=r"shape \(n_cells ≥ 1, 4\)"):
        FEMPart(X, cells[:, :3], "tetra", ELASTIC)


def test_model_part_form_and_card_idempotence():
    from spgfem.model import Model

    X, cells, _ = box_mesh((1, 1, 1), (2, 1, 1), cell_type="tetra")
    model = Model.from_arrays(X, {"root": dict(kind="fem", cell_type="tetra", cells=cells, material=ROOT)})
    p = FEMPart(model.X, model.parts["root"], name="root")
    q = FEMPart(X, cells, "tetra", ROOT, name="root")
    assert np.array_equal(p.params, q.params) and p.card == q.card
    m = np.zeros(model.n_nodes)
    p.add_mass(m)
    assert np.allclose(m, model.lumped_mass(), rtol=1e-12)


def _pulled_bar(card, n_steps=400):
    X, cells, faces = box_mesh((0.04, 0.01, 0.01), (8, 2, 2), cell_type="tetra")
    p = FEMPart(X, cells, "tetra", card, name="bar")
    st = new_state(X)
    p.initialize(st)
    f = np.zeros_like(X)
    for n in range(1, n_steps + 1):  # prescribed uniaxial stretch to 10 %
        st.u[:, 0] = 0.10 * n / n_steps * X[:, 0]
        st.u[:, 1] = -0.03 * n / n_steps * (X[:, 1] - 0.005)
        st.u[:, 2] = -0.03 * n / n_steps * (X[:, 2] - 0.005)
        st.dt = 1e-7
        f.fill(0.0)
        p.add_forces(st, f)
        p.post_step(st)
    return p, st, f


def test_erosion_by_plastic_strain_stops_force_keeps_mass():
    card = dict(ROOT, erosion={"FAIL": 0.05})
    p, st, f = _pulled_bar(card)
    assert p.n_eroded == p.n_el
    assert p.history()["eroded_elements"] == p.n_el
    assert np.all(p.eroded_reason == 1)
    assert p.cell_fields()["eroded"].sum() == p.n_el
    f.fill(0.0)
    p.add_forces(st, f)
    assert np.all(f == 0.0)           # eroded elements contribute no force ...
    m = np.zeros(st.n_nodes)
    p.add_mass(m)
    assert m.sum() == pytest.approx(264.98 * 0.04 * 1e-4, rel=1e-12)  # ... and keep their mass
    assert p.stable_dt() == np.inf
    # without the erosion table nothing erodes
    q, _, _ = _pulled_bar(ROOT)
    assert q.n_eroded == 0 and q.element_eps_p().min() > 0.05


def test_state_dict_roundtrip_and_fields():
    p, st, f = _pulled_bar(ROOT, n_steps=50)
    sd = p.state_dict()
    q = FEMPart(p.X, p.cells, "tetra", ROOT, name="bar")
    q.load_state_dict(sd)
    st2 = new_state(p.X)
    st2.u[:] = st.u
    st.u[:, 0] *= 1.01
    st2.u[:, 0] *= 1.01
    f1 = np.zeros_like(st.u)
    f2 = np.zeros_like(st.u)
    p.add_forces(st, f1)
    q.add_forces(st2, f2)
    assert np.array_equal(f1, f2) and np.array_equal(p.stress, q.stress)
    ids, s = p.point_fields()["stress"]
    assert np.array_equal(ids, p.node_ids) and s.shape == (ids.size, 6)
    cf = p.cell_fields()
    assert all(v.shape == (p.n_el,) for v in cf.values())
    with pytest.raises(UserError, match="checkpoint stress has shape"):
        q.load_state_dict(dict(sd, stress=np.zeros((3, 6))))


def test_thread_count_independence():
    X, cells, _ = jittered_box("tetra", div=(6, 6, 6), size=(1, 1, 1), jitter=0.03)
    out = []
    for nt in (1, min(2, numba.config.NUMBA_NUM_THREADS)):
        numba.set_num_threads(nt)
        p = FEMPart(X, cells, "tetra", ROOT)
        st = new_state(X)
        p.initialize(st)
        f = np.zeros_like(X)
        for n in range(1, 6):
            st.u[:] = 0.004 * n * np.sin(3 * X)
            f.fill(0.0)
            p.add_forces(st, f)
        out.append((f.copy(), p.stress.copy()))
    assert np.array_equal(out[0][0], out[1][0]) and np.array_equal(out[0][1], out[1][1])


def test_mass_scaling_reaches_target_dt():
    from spgfem.mass_scaling import added_mass_for_dt

    X, cells, _ = jittered_box("tetra", div=(4, 4, 4), size=(1, 1, 1), jitter=0.05)
    p = FEMPart(X, cells, "tetra", ELASTIC)
    dt0 = p.stable_dt()
    target = 1.5 * dt0
    m_before = p.rho * p.vol
    added, rep = added_mass_for_dt(target, X.shape[0], fem_parts=[p])
    assert p.stable_dt() == pytest.approx(target, rel=1e-12)
    assert rep["elements_affected"] == int(np.count_nonzero(p.dt_el / p.dt_scale < target))
    assert rep["total_added"] == pytest.approx(added.sum()) and 0 < rep["fraction"] < 1.25
    assert rep["max_factor"] == pytest.approx(2.25, rel=1e-9)
    dm = m_before * np.maximum(0.0, (target / (p.dt_el / p.dt_scale)) ** 2 - 1)
    assert added.sum() == pytest.approx(dm.sum(), rel=1e-12)
    added_again, _ = added_mass_for_dt(target, X.shape[0], fem_parts=[p])  # idempotent
    assert np.array_equal(added_again, added) and p.stable_dt() == pytest.approx(target, rel=1e-12)
    # the scaled system is stable at the target step: 2/ω_max ≥ target with the added mass
    import scipy.sparse as sp
    import scipy.sparse.linalg as sla

    K, nd = stiffness(X, cells, "tetra", 1e6, 0.3)
    m = np.zeros(K.shape[0])
    for c in range(3):
        m[nd[c]] = p.mass_loc + added[p.node_ids]
    Mi = sp.diags(1 / np.sqrt(m))
    w2 = sla.eigsh(Mi @ K @ Mi, k=1, which="LA")[0][0]
    assert 2 / np.sqrt(w2) >= target
    # per-node (SPG) form
    added2, rep2 = added_mass_for_dt(2.0, 5, nodal=[(np.arange(5), np.array([1.0, 2.0, 4.0, 1.0, np.inf]),
                                                    np.ones(5))])
    assert np.allclose(added2, [3.0, 0.0, 0.0, 3.0, 0.0]) and rep2["elements_affected"] == 2
    with pytest.raises(UserError, match="target_dt"):
        added_mass_for_dt(-1.0, 5)


def test_hexahedral_part_erodes_by_element():
    """Hexahedra (8 points per element): an element erodes when any of its points meets the criterion."""
    X, cells, _ = box_mesh((0.04, 0.01, 0.01), (4, 1, 1), cell_type="hexahedron")
    p = FEMPart(X, cells, "hexahedron", dict(ROOT, erosion={"FAIL": 0.02}), name="bar")
    assert p.nq == 8 and p.stress.shape == (32, 6)
    st = new_state(X)
    p.initialize(st)
    f = np.zeros_like(X)
    for n in range(1, 101):
        st.u[:, 0] = 0.05 * n / 100 * X[:, 0] ** 2 / 0.04   # strain grows along x: 0 … 5 %
        st.dt = 1e-7
        f.fill(0.0)
        p.add_forces(st, f)
        p.post_step(st)
    epp = p.hist[:, 0].reshape(4, 8)
    assert 0 < p.n_eroded < p.n_el
    assert np.all(p.active == (p.pt_flags.reshape(4, 8) == 0).all(axis=1))
    assert epp[p.active].max() < 0.02 and np.all(epp[~p.active].max(axis=1) >= 0.02)


def test_finite_uniaxial_strain_gives_logarithmic_strain():
    """Large deformation: stretching a block to λ = 1.5 (lateral motion zero) in 200 steps gives the
    hypoelastic Jaumann result σ_xx = (K + 4G/3) ln λ, σ_yy = (K − 2G/3) ln λ (midpoint rule: Σ Δλ/λ_mid
    → ln λ with O(Δλ²) error), and the force on the x = L face = σ_xx × (unchanged) area."""
    X, cells, faces = box_mesh((1.0, 0.5, 0.5), (4, 2, 2), cell_type="tetra")
    p = FEMPart(X, cells, "tetra", ELASTIC)
    st = new_state(X)
    p.initialize(st)
    f = np.zeros_like(X)
    n = 200
    for k in range(1, n + 1):
        st.u[:, 0] = 0.5 * k / n * X[:, 0]
        f.fill(0.0)
        p.add_forces(st, f)
    K, G = 1e6 / (3 * 0.4), 1e6 / 2.6
    lnl = np.log(1.5)
    assert np.allclose(p.stress[:, 0], (K + 4 * G / 3) * lnl, rtol=2e-6)
    assert np.allclose(p.stress[:, 1], (K - 2 * G / 3) * lnl, rtol=2e-6)
    assert np.abs(p.stress[:, 3:]).max() < 1e-9 * p.stress[:, 0].max()
    right = np.unique(faces["xmax"][1])
    assert -f[right, 0].sum() == pytest.approx(p.stress[0, 0] * 0.25, rel=1e-10)


def test_plastic_kinematic_stem_erodes_at_FS():
    stem = {"model": "plastic_kinematic", "RO": 202.64, "E": 280e6, "PR": 0.3, "SIGY": 12e6, "ETAN": 0.65e6,
            "BETA": 1.0, "FS": 0.04}
    p, st, f = _pulled_bar(stem)
    assert p.n_eroded == p.n_el and np.all(p.eroded_reason == 1)
    q, _, _ = _pulled_bar(dict(stem, FS=0.0))
    assert q.n_eroded == 0 and q.element_eps_p().min() > 0.04
