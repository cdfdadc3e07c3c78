"""Boundaries: Lysmer–Kuhlemeyer dashpots, gravity, geostatic initial stress, dynamic relaxation."""
import numpy as np
import pytest

from spgfem.boundaries import (G_EARTH, Gravity, NonReflecting, apply_geostatic, column_damping,
                               dynamic_relaxation, geostatic_stress, k0_default)
from spgfem.errors import UserError
from spgfem.integrator import Simulation, new_state
from verification import harness


def test_dashpot_tractions_on_a_unit_square():
    X = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    conn = np.array([[0, 1, 2, 3]])
    rho, K, G = 1000.0, 2e6, 1e6
    nrb = NonReflecting(X, "quad", conn, rho, K, G, inside_point=(0.5, 0.5, -1.0))
    assert nrb.A.sum() == pytest.approx(1.0)
    np.testing.assert_allclose(nrb.n, np.tile([0, 0, 1.0], (4, 1)))
    st = new_state(X)
    st.v[:] = [0.3, 0.0, -0.2]
    f = np.zeros((4, 3))
    nrb.add_forces(st, f)
    cp, cs = np.sqrt((K + 4 * G / 3) / rho), np.sqrt(G / rho)
    np.testing.assert_allclose(f.sum(axis=0), [-rho * cs * 0.3, 0.0, rho * cp * 0.2], rtol=1e-12)
    # normals follow inside_point, not the node order
    nrb2 = NonReflecting(X, "quad", conn[:, ::-1], rho, K, G, inside_point=(0.5, 0.5, -1.0))
    np.testing.assert_allclose(nrb2.n, nrb.n)
    with pytest.raises(UserError, match="rho"):
        NonReflecting(X, "quad", conn, -1.0, K, G)


def test_nonreflecting_verification_case(tmp_path):
    rows = harness.run_case("E0_nonreflecting", out_dir=tmp_path, quick=True)
    bad = [(r.quantity, r.measured, r.reference, r.note) for r in rows if r.status != "passed"]
    assert not bad, bad


def test_geostatic_formula():
    s = geostatic_stress(np.array([1.0, 0.5, 0.0, 1.5]), 1.0, 2000.0, nu=0.25)
    sv = -2000.0 * G_EARTH * np.array([0.0, 0.5, 1.0, 0.0])
    np.testing.assert_allclose(s[:, 2], sv)
    np.testing.assert_allclose(s[:, 0], sv / 3.0)
    np.testing.assert_allclose(s[:, 1], sv / 3.0)
    assert not s[:, 3:].any()
    assert k0_default(0.3) == pytest.approx(0.3 / 0.7)
    with pytest.raises(UserError, match="nu"):
        k0_default(0.6)
    with pytest.raises(UserError, match="K0"):
        geostatic_stress(np.zeros(2), 1.0, 2000.0, K0=-1.0)


def _column(geostatic, integration="dni"):
    from spgfem.model import Model, box_mesh
    from spgfem.providers import FixedComponents
    from spgfem.spg import SPGOptions, SPGPart

    W, H = 0.1, 0.2
    X, cells, faces = box_mesh((W, W, H), (3, 3, 6))
    card = {"model": "elastic", "RO": 2000.0, "E": 1e6, "PR": 0.3}
    m = Model.from_arrays(X, {"soil": dict(kind="spg", cell_type="hexahedron", cells=cells, material=card)},
                          face_sets=faces)
    p = m.parts["soil"]
    spg = SPGPart(m.X, p.node_ids, p.cells, "hexahedron", p.material, options=SPGOptions(integration=integration))
    if geostatic:
        apply_geostatic(spg, m.X, H)
    ns = m.node_sets
    cons = [FixedComponents(ns["zmin"], (0, 1, 2)), FixedComponents(np.union1d(ns["xmin"], ns["xmax"]), (0,)),
            FixedComponents(np.union1d(ns["ymin"], ns["ymax"]), (1,))]
    st = new_state(m.X)
    grav = Gravity()
    sim = Simulation(st, [spg, grav], cons)
    return m, spg, st, sim, grav, H


def test_gravity_weight_and_geostatic_start_is_near_rest():
    """With the geostatic stress the column under gravity barely moves; from zero stress it falls
    into its own weight (measured ratio of the largest velocities ≈ 0.045)."""
    m, spg, st, sim, grav, H = _column(True)
    assert grav.weight()[2] == pytest.approx(-st.mass.sum() * G_EARTH)
    sim.run(n_steps=300)
    v_geo = np.abs(st.v).max()
    _, _, st0, sim0, _, _ = _column(False)
    sim0.run(n_steps=300)
    assert v_geo < 0.1 * np.abs(st0.v).max()


def test_dynamic_relaxation_reaches_geostatic_state():
    """Released from zero stress, the damped column settles to σ_zz = −ρ g depth, σ_xx = K₀ σ_zz
    and the top settlement ρ g H² / (2M) of a laterally constrained column."""
    m, spg, st, sim, grav, H = _column(False)
    c = np.sqrt((spg.K_bulk + 4 * spg.G_shear / 3) / spg.rho)
    rep = dynamic_relaxation(sim, column_damping(H, c), ratio=1e-6, max_steps=5000)
    assert rep.converged and rep.ratio <= 1e-6 and rep.steps < 5000
    assert sim.damping == 0.0 and not st.v.any()
    z = m.X[spg.node_ids, 2]
    mid = np.isclose(z, H / 2)
    sv = -spg.rho * G_EARTH * H / 2
    assert spg.stress[mid, 2].mean() == pytest.approx(sv, rel=0.01)
    assert spg.stress[mid, 0].mean() == pytest.approx(0.3 / 0.7 * sv, rel=0.01)
    top = m.node_sets["zmax"]
    settle = -spg.rho * G_EARTH * H ** 2 / (2 * (spg.K_bulk + 4 * spg.G_shear / 3))
    assert st.u[top, 2].mean() == pytest.approx(settle, rel=0.01)
    assert sim.energies.balance_error() < 1e-9


def test_dynamic_relaxation_reports_non_convergence():
    m, spg, st, sim, grav, H = _column(False)
    rep = dynamic_relaxation(sim, 1.0, ratio=1e-8, max_steps=50)
    assert not rep.converged and rep.steps == 50
    with pytest.raises(UserError, match="damping"):
        dynamic_relaxation(sim, 0.0)
