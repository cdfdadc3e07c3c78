"""Shared-node coupling of FEM and SPG parts: interface detection, refusal of non-conforming overlap,
both masses and both forces on shared nodes; the fast C verification cases."""
from __future__ import annotations

import numpy as np
import pytest

from spgfem.errors import ModelError
from spgfem.fem.coupling import check_interfaces
from spgfem.model import Model, box_mesh, tet_volumes

ELASTIC = {"model": "elastic", "RO": 1000.0, "E": 1e6, "PR": 0.3}
SOIL = {"model": "elastic", "RO": 2000.0, "E": 5e6, "PR": 0.3}


pytestmark = pytest.mark.usefixtures("one_thread")


def split_block(div=(6, 3, 3)):
    X, cells, _ = box_mesh((1.0, 0.5, 0.5), div, cell_type="tetra")
    xc = X[cells].mean(axis=1)[:, 0]
    return X, cells[xc < 0.5], cells[xc >= 0.5]


def test_conforming_interface_returns_shared_nodes():
    X, cl, cr = split_block()
    model = Model.from_arrays(X, {"soil": dict(kind="spg", cell_type="tetra", cells=cl, material=SOIL),
                                  "root": dict(kind="fem", cell_type="tetra", cells=cr, material=ELASTIC)})
    out = check_interfaces(model)
    shared = out[("soil", "root")]
    assert np.array_equal(shared, np.flatnonzero(np.isclose(X[:, 0], 0.5)))
    assert shared.size == 16


def test_duplicated_interface_nodes_are_refused():
    """Two meshes that touch at x = 0.5 with their own (coincident) nodes: not fragmented."""
    X, cl, cr = split_block()
    n = X.shape[0]
    X2 = np.vstack([X, X])
    cr2 = cr + n  # the FEM part on a copy of the nodes
    model = Model.from_arrays(X2, {"soil": dict(kind="spg", cell_type="tetra", cells=cl, material=SOIL),
                                   "root": dict(kind="fem", cell_type="tetra", cells=cr2, material=ELASTIC)},
                              allow_free_nodes=True)
    with pytest.raises(ModelError, match=r"'soil' and 'root': 16 node\(s\) coincide within tol = .* m but are "
                                         r"different nodes"):
        check_interfaces(model)


def test_overlap_without_shared_nodes_is_refused():
    """A root mesh placed inside the soil block without sharing nodes (non-conforming)."""
    X, cells, _ = box_mesh((1.0, 0.5, 0.5), (6, 3, 3), cell_type="tetra")
    Xr, cr, _ = box_mesh((0.2, 0.1, 0.1), (2, 1, 1), origin=(0.41, 0.21, 0.22), cell_type="tetra")
    n = X.shape[0]
    model = Model.from_arrays(np.vstack([X, Xr]),
                              {"soil": dict(kind="spg", cell_type="tetra", cells=cells, material=SOIL),
                               "root": dict(kind="fem", cell_type="tetra", cells=cr + n, material=ELASTIC)})
    with pytest.raises(ModelError, match=r"'root' and 'soil' overlap without sharing nodes: 12 node\(s\) of 'root'"):
        check_interfaces(model)
    # the same root moved clear of the block is accepted, with no shared nodes
    model = Model.from_arrays(np.vstack([X, Xr + [2.0, 0, 0]]),
                              {"soil": dict(kind="spg", cell_type="tetra", cells=cells, material=SOIL),
                               "root": dict(kind="fem", cell_type="tetra", cells=cr + n, material=ELASTIC)})
    assert check_interfaces(model)[("soil", "root")].size == 0
    with pytest.raises(ModelError, match="tol"):
        check_interfaces(model, tol=-1.0)


def test_shared_nodes_get_both_masses_and_both_forces():
    from spgfem.fem import FEMPart
    from spgfem.integrator import new_state
    from spgfem.spg import SPGOptions, SPGPart

    X, cl, cr = split_block()
    spg = SPGPart(X, np.unique(cl), cl, "tetra", SOIL, SPGOptions(), name="soil")
    fem = FEMPart(X, cr, "tetra", ELASTIC, name="root")
    shared = np.intersect1d(spg.node_ids, fem.node_ids)
    m_s = np.zeros(X.shape[0])
    m_f = np.zeros(X.shape[0])
    m = np.zeros(X.shape[0])
    spg.add_mass(m_s)
    fem.add_mass(m_f)
    spg.add_mass(m)
    fem.add_mass(m)
    assert np.all(m_s[shared] > 0) and np.all(m_f[shared] > 0)
    assert np.allclose(m, m_s + m_f)
    st = new_state(X)
    spg.initialize(st)
    fem.initialize(st)
    st.u[:] = 1e-4 * np.sin(4 * X)
    st.dt = 1e-5
    f_s = np.zeros_like(X)
    f_f = np.zeros_like(X)
    f = np.zeros_like(X)
    spg.add_forces(st, f_s)
    fem.add_forces(st, f_f)
    spg2 = SPGPart(X, np.unique(cl), cl, "tetra", SOIL, SPGOptions(), name="soil")
    fem2 = FEMPart(X, cr, "tetra", ELASTIC, name="root")
    st2 = new_state(X)
    spg2.initialize(st2)
    fem2.initialize(st2)
    st2.u[:] = st.u
    st2.dt = st.dt
    spg2.add_forces(st2, f)
    fem2.add_forces(st2, f)
    assert np.abs(f_s[shared]).min() > 0 and np.abs(f_f[shared]).min() > 0
    assert np.allclose(f, f_s + f_f, rtol=1e-14, atol=0)


@pytest.mark.parametrize("case", ["C1_rigid_rotation", "C2_root_tension", "C4_coupled_consistency",
                                  "C5_interface_wave"])
def test_verification_case(case, tmp_path):
    from verification.harness import run_case

    rows = run_case(case, out_dir=tmp_path, quick=True)
    assert rows and all(r.status == "passed" for r in rows), [(r.quantity, r.measured, r.reference, r.note)
                                                              for r in rows]


def test_fem_and_spg_parts_write_vtu_and_history(tmp_path):
    """End to end through the lead's outputs: eroded flag in the VTU cells, eroded count in the CSV."""
    import meshio

    from spgfem.fem import FEMPart
    from spgfem.integrator import Simulation, new_state
    from spgfem.output import RunOutput, read_history
    from spgfem.providers import FixedComponents, PrescribedVelocity
    from spgfem.spg import SPGOptions, SPGPart

    X, cl, cr = split_block((4, 2, 2))
    root = dict(model="isotropic_plastic", RO=264.98, G=223.85e6, SIGY=14.3e6, ETAN=0.65e6, BULK=485e6,
                erosion={"MXEPS": 2e-4})
    model = Model.from_arrays(X, {"soil": dict(kind="spg", cell_type="tetra", cells=cl, material=SOIL),
                                  "root": dict(kind="fem", cell_type="tetra", cells=cr, material=root)})
    check_interfaces(model)
    spg = SPGPart(model.X, model.parts["soil"].node_ids, cl, "tetra", model.parts["soil"].material, SPGOptions(),
                  name="soil")
    fem = FEMPart(model.X, model.parts["root"], name="root")
    st = new_state(model.X)
    left = np.flatnonzero(np.isclose(X[:, 0], 0.0))
    right = np.flatnonzero(np.isclose(X[:, 0], 1.0))
    sim = Simulation(st, [spg, fem], [FixedComponents(left), PrescribedVelocity(right, (10.0, None, None))])
    out = RunOutput(tmp_path, model, [spg, fem])
    sim.run(n_steps=60, callback=out.write_step, callback_every=20)
    out.finish(sim)
    assert fem.n_eroded > 0
    h = read_history(tmp_path / "history.csv")
    assert h["root.eroded_elements"][-1] == fem.n_eroded
    last = sorted(tmp_path.glob("*.vtu"))[-1]
    mesh = meshio.read(last)
    eroded = np.concatenate([np.asarray(a).ravel() for a in mesh.cell_data["eroded"]])
    assert eroded.sum() == fem.n_eroded


def _gmsh_soil_root(fragment: bool):
    """Soil box 40 mm with a root cylinder (r = 3 mm) through it, meshed by gmsh (size 5 mm):
    fragmented (conformal, shared interface nodes) or meshed as two independent models."""
    import gmsh

    def mesh_volumes():
        tags, coords, _ = gmsh.model.mesh.getNodes()
        X = coords.reshape(-1, 3)
        order = np.argsort(tags)
        out = {}
        for dim, tag in gmsh.model.getEntities(3):
            et, _, en = gmsh.model.mesh.getElements(3, tag)
            conn = en[list(et).index(4)].reshape(-1, 4)
            out[tag] = order[np.searchsorted(tags[order], conn)]
        return X, out

    gmsh.initialize(interruptible=False)
    gmsh.option.setNumber("General.Terminal", 0)
    gmsh.option.setNumber("Mesh.MeshSizeMax", 5e-3)
    try:
        occ = gmsh.model.occ
        if fragment:
            box = occ.addBox(0, 0, 0, 0.04, 0.04, 0.04)
            cyl = occ.addCylinder(0.02, 0.02, -0.01, 0, 0, 0.06, 0.003)
            out, _ = occ.fragment([(3, box)], [(3, cyl)])
            occ.synchronize()
            gmsh.model.mesh.generate(3)
            X, vols = mesh_volumes()
            # the root volumes are the pieces whose centre of mass lies on the cylinder axis
            soil, root = [], []
            for tag, conn in vols.items():
                c = np.asarray(occ.getCenterOfMass(3, tag))
                (root if np.hypot(c[0] - 0.02, c[1] - 0.02) < 1e-6 and occ.getMass(3, tag) < 2e-6 else soil).append(conn)
            return X, np.vstack(soil), np.vstack(root)
        occ.addBox(0, 0, 0, 0.04, 0.04, 0.04)
        occ.synchronize()
        gmsh.model.mesh.generate(3)
        Xs, vs = mesh_volumes()
        gmsh.model.remove()
        gmsh.model.add("root")
        occ.addCylinder(0.02, 0.02, -0.01, 0, 0, 0.06, 0.003)
        occ.synchronize()
        gmsh.model.mesh.generate(3)
        Xr, vr = mesh_volumes()
        n = Xs.shape[0]
        return np.vstack([Xs, Xr]), np.vstack(list(vs.values())), np.vstack(list(vr.values())) + n
    finally:
        gmsh.finalize()


def _orient(X, T):
    T = T.copy()
    flip = tet_volumes(X, T) < 0
    T[flip] = T[flip][:, [0, 2, 1, 3]]
    return T


def test_gmsh_fragment_interface_is_accepted_and_unfragmented_overlap_refused():
    for fragment in (True, False):
        X, soil, root = _gmsh_soil_root(fragment)
        used = np.unique(np.concatenate([soil.ravel(), root.ravel()]))
        remap = np.full(X.shape[0], -1)
        remap[used] = np.arange(used.size)
        X = X[used]
        soil, root = _orient(X, remap[soil]), _orient(X, remap[root])
        model = Model.from_arrays(X, {"soil": dict(kind="spg", cell_type="tetra", cells=soil, material=SOIL),
                                      "root": dict(kind="fem", cell_type="tetra", cells=root, material=ELASTIC)})
        if fragment:
            shared = check_interfaces(model)[("soil", "root")]
            # the shared nodes are exactly the soil nodes on the cylinder surface r = 3 mm
            r = np.hypot(X[:, 0] - 0.02, X[:, 1] - 0.02)
            on_surface = np.intersect1d(model.parts["soil"].node_ids, np.flatnonzero(np.abs(r - 0.003) < 1e-7))
            assert shared.size > 20 and np.array_equal(shared, on_surface)
        else:
            with pytest.raises(ModelError, match="overlap without sharing nodes|coincide within tol"):
                check_interfaces(model)


def test_detached_kinetic_energy_counts_debris_only():
    """kinetic_energy_detached: free SPG particles and nodes whose every element eroded, unless
    another part still holds them (a shared node of an eroded element stays held by the soil)."""
    from spgfem.fem import FEMPart
    from spgfem.integrator import Simulation, new_state
    from spgfem.spg import SPGOptions, SPGPart

    X, cl, cr = split_block()
    spg = SPGPart(X, np.unique(cl), cl, "tetra", SOIL, SPGOptions(), name="soil")
    fem = FEMPart(X, cr, "tetra", ELASTIC, name="root")
    st = new_state(X)
    sim = Simulation(st, [spg, fem], [])
    rng = np.random.default_rng(1)
    st.v[:] = rng.normal(size=X.shape)
    ke = 0.5 * st.mass * np.einsum("ij,ij->i", st.v, st.v)
    assert sim.history_row()["kinetic_energy_detached"] == 0.0
    shared = np.intersect1d(spg.node_ids, fem.node_ids)
    fem_only = np.setdiff1d(fem.node_ids, shared)
    loc = np.flatnonzero(~np.isin(spg.node_ids, shared))[[0, 2]]
    freed = spg.node_ids[loc]
    spg.free[loc] = 1
    fem.active[:] = False                      # every root element eroded
    expected = ke[freed].sum() + ke[fem_only].sum()
    assert sim.history_row()["kinetic_energy_detached"] == pytest.approx(expected, rel=1e-12)
    assert np.array_equal(np.sort(fem.detached_nodes()), fem.node_ids)
    spg.free[np.searchsorted(spg.node_ids, shared[0])] = 1   # a shared node the soil lets go as well
    assert sim.history_row()["kinetic_energy_detached"] == pytest.approx(expected + ke[shared[0]], rel=1e-12)
