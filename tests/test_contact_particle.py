"""Particle–particle contact: cell-list search vs brute force, head-on collision, bonded pairs, SPG ISC."""
import numpy as np
import pytest

from spgfem.contact import ParticleContact, ParticleGroup, particle_group_from_spg
from spgfem.errors import UserError
from spgfem.integrator import Simulation, new_state
from spgfem.providers import ForceProvider, State


class PointMasses(ForceProvider):
    energy_kind = "internal"

    def __init__(self, m):
        self.m = np.asarray(m, float)
        self.name = "points"

    def add_mass(self, mass):
        mass += self.m


def _state(X, m=1.0):
    st = new_state(np.asarray(X, float))
    st.mass[:] = m
    return st


def test_cell_list_matches_brute_force():
    rng = np.random.default_rng(3)
    n = 600
    X = rng.uniform(0, 0.03, (n, 3))
    V = rng.uniform(0.5, 1.5, n) * 1e-3 ** 3 * 8  # radii ≈ 1 mm
    groups = [ParticleGroup("a", np.arange(0, 200), V[:200], 1e6),
              ParticleGroup("b", np.arange(200, 400), V[200:400], 2e6, self_contact=True),
              ParticleGroup("c", np.arange(400, n), V[400:], 1e6, self_contact=True)]
    # group c: pairs with keys listed are still bonded
    ids_c = np.arange(400, n)
    pairs_c = np.array([(i, j) for i in ids_c[:50] for j in ids_c[:50] if i < j])
    groups[2].bonded = np.unique(pairs_c[:, 0] * n + pairs_c[:, 1])
    pc = ParticleContact(groups, margin=2e-3)
    st = _state(X)
    pc.initialize(st)
    assert pc.pairs() == pc.brute_force_pairs(st)
    assert len(pc.pairs()) > 100
    assert not any((i in ids_c[:50] and j in ids_c[:50]) for i, j in pc.pairs())
    assert not any(i < 200 and j < 200 for i, j in pc.pairs())  # no self contact in group a


def _collision(tssfac):
    r = 0.005
    V = (2 * r) ** 3
    X = np.array([[0.0, 0.0, 0.0], [0.03, 0.0, 0.0]])
    pc = ParticleContact([ParticleGroup("a", [0], V, 1e7), ParticleGroup("b", [1], V, 1e7)],
                         stiffness_factor=0.05, rebuild_every=5)
    st = new_state(X)
    st.v[0, 0] = 1.0
    sim = Simulation(st, [PointMasses([0.01, 0.01]), pc], tssfac=tssfac)
    sim.run(end_time=0.04)
    return st, sim, pc


def test_head_on_collision_exchanges_velocities_and_conserves_energy():
    """Two equal spheres, VDC = 0, no friction: an elastic collision of equal masses exchanges the
    velocities; momentum is exact; the kinetic energy after the contact converges to the initial
    one at second order in Δt (measured: loss 5.0 % at TSSFAC 0.9 — about 3 steps in contact —,
    0.25 % at 0.2, 0.015 % at 0.05)."""
    st, sim, pc = _collision(0.05)
    np.testing.assert_allclose(st.v[:, 0], [0.0, 1.0], atol=2e-4)
    assert 0.01 * st.v[:, 0].sum() == pytest.approx(0.01, rel=1e-12)
    loss = 1 - 0.5 * 0.01 * (st.v ** 2).sum() / 0.005
    assert 0 <= loss < 5e-4
    assert sim.energies.balance_error() < 1e-9
    assert pc.history()["contact_pairs"] == 0  # separated again
    st2, _, _ = _collision(0.2)
    loss2 = 1 - 0.5 * 0.01 * (st2.v ** 2).sum() / 0.005
    assert loss2 / loss > 10  # (0.2/0.05)^2 = 16 for second order


def test_overlap_force_value_and_third_law():
    r = 0.005
    V = (2 * r) ** 3
    d = 0.009
    X = np.array([[0.0, 0.0, 0.0], [d, 0.0, 0.0]])
    E = 2e6
    pc = ParticleContact([ParticleGroup("a", [0], V, 5e6), ParticleGroup("b", [1], V, E)], stiffness_factor=0.1)
    st = _state(X, 0.01)
    st.dt = 1e-4
    pc.initialize(st)
    f = np.zeros((2, 3))
    pc.add_forces(st, f)
    k = 0.1 * E * 2 * r  # softer part's E, l = r_i + r_j
    np.testing.assert_allclose(f[0], [-k * (2 * r - d), 0, 0], rtol=1e-12)
    np.testing.assert_allclose(f[1], -f[0], rtol=1e-12)


def test_bonded_pairs_do_not_contact_until_broken():
    r = 0.005
    V = (2 * r) ** 3
    X = np.array([[0.0, 0.0, 0.0], [0.009, 0.0, 0.0]])
    keys = np.array([0 * 2 + 1])
    g = ParticleGroup("soil", [0, 1], V, 1e6, self_contact=True, bonded=lambda: keys)
    pc = ParticleContact([g], rebuild_every=1)
    st = _state(X, 0.01)
    st.dt = 1e-4
    pc.initialize(st)
    f = np.zeros((2, 3))
    pc.add_forces(st, f)
    assert not f.any()
    keys = np.empty(0, np.int64)  # the bond breaks
    pc.add_forces(st, f)
    assert f[0, 0] < 0 and f[1, 0] > 0


def test_spg_self_contact_only_across_broken_bonds():
    from spgfem.model import Model, box_mesh
    from spgfem.spg import SPGPart

    X, cells, _ = box_mesh((0.03, 0.03, 0.03), (3, 3, 3))
    m = Model.from_arrays(X, {"s": dict(kind="spg", cell_type="hexahedron", cells=cells,
                                        material={"model": "elastic", "RO": 1000.0, "E": 1e6, "PR": 0.3})})
    p = m.parts["s"]
    spg = SPGPart(m.X, p.node_ids, p.cells, "hexahedron", p.material)
    pc = ParticleContact([particle_group_from_spg(spg, m.n_nodes, self_contact=True)], margin=1e-4)
    st = new_state(m.X)
    st.mass[:] = 1.0
    pc.initialize(st)
    assert pc.pi.size == 0  # every near pair is bonded
    ops = spg.ops
    rows = ops.row_of()
    ent = np.flatnonzero((rows == 21) & (ops.indices == 22))  # break the bond of two interior particles
    spg.break_entries(ent)
    pc.rebuild(st)
    assert pc.pairs() == {(21, 22)}


def test_validation():
    with pytest.raises(UserError, match="stiffness_factor"):
        ParticleContact([ParticleGroup("a", [0], 1e-6, 1e6)], stiffness_factor=0.5)
    with pytest.raises(UserError, match="two groups"):
        ParticleContact([ParticleGroup("a", [0, 1], 1e-6, 1e6), ParticleGroup("b", [1], 1e-6, 1e6)])
    with pytest.raises(UserError, match="unknown group"):
        ParticleContact([ParticleGroup("a", [0], 1e-6, 1e6)], pair_coefficients={("a", "z"): {"fs": 0.3}})
    with pytest.raises(UserError, match="youngs_modulus"):
        ParticleContact([ParticleGroup("a", [0], 1e-6, -1.0)])


def test_spg_block_resting_on_spg_block_carries_its_weight():
    """An SPG block resting on another (fixed base) through particle contact, under gravity, after
    dynamic relaxation (to E_kin/E_int ≤ 1e-14): the contact forces on the upper block balance its
    weight, the lateral
    contact force vanishes by symmetry, and the energy balance holds."""
    from spgfem.boundaries import Gravity, column_damping, dynamic_relaxation
    from spgfem.model import Model, box_mesh
    from spgfem.providers import FixedComponents
    from spgfem.spg import SPGPart

    W, Hb, n = 0.06, 0.06, 3
    h = W / n
    Xa, ca, _ = box_mesh((W, W, Hb), (n, n, n))
    r_face = 0.5 * (h ** 3 / 2) ** (1 / 3)  # particles inside a face carry half a cell volume
    gap = 2 * r_face * (1 - 1e-4)
    Xb, cb, _ = box_mesh((W, W, Hb), (n, n, n), origin=(0.0, 0.0, Hb + gap))
    X = np.vstack([Xa, Xb])
    nb = Xa.shape[0]
    card = {"model": "elastic", "RO": 2000.0, "E": 1e6, "PR": 0.3}
    m = Model.from_arrays(X, {"lower": dict(kind="spg", cell_type="hexahedron", cells=ca, material=card),
                              "upper": dict(kind="spg", cell_type="hexahedron", cells=cb + nb, material=card)})
    parts = [SPGPart(m.X, m.parts[k].node_ids, m.parts[k].cells, "hexahedron", m.parts[k].material, name=k)
             for k in ("lower", "upper")]
    pc = ParticleContact([particle_group_from_spg(p, m.n_nodes) for p in parts], stiffness_factor=0.1)
    st = new_state(m.X)
    base = np.flatnonzero(np.isclose(m.X[:, 2], 0.0))
    sim = Simulation(st, parts + [pc, Gravity()], [FixedComponents(base)])
    c = np.sqrt((parts[0].K_bulk + 4 * parts[0].G_shear / 3) / 2000.0)
    rep = dynamic_relaxation(sim, column_damping(2 * Hb, c), ratio=1e-14, max_steps=20000)
    assert rep.converged
    sim.step()  # one undamped step from rest: the contact force of the settled state
    up = parts[1].node_ids
    fc = sim.f_k[2][up].sum(axis=0)
    weight = st.mass[up].sum() * 9.80665
    # the residual imbalance scales with √(E_kin/E_int) of the relaxation: 3.2e-4 at a ratio of 1e-8
    assert fc[2] == pytest.approx(weight, rel=1e-5)
    assert abs(fc[0]) < 1e-9 * weight and abs(fc[1]) < 1e-9 * weight
    assert pc.history()["contact_pairs"] == (n - 1) ** 2
    assert sim.energies.balance_error() < 1e-9


def test_pair_friction_coefficients_and_sliding_force():
    """Overlapping pair with a fast tangential relative velocity: the tangential force is on the cone,
    μ f_n, opposite to the slip, with the coefficients of that pair of groups; equal and opposite."""
    r = 0.005
    V = (2 * r) ** 3
    X = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0095], [0.1, 0.0, 0.0], [0.1, 0.0, 0.0095]])
    groups = [ParticleGroup("a", [0], V, 1e6), ParticleGroup("b", [1], V, 1e6),
              ParticleGroup("c", [2], V, 1e6), ParticleGroup("d", [3], V, 1e6)]
    pc = ParticleContact(groups, fs=0.1, pair_coefficients={("b", "a"): {"fs": 0.4}})
    st = _state(X, 0.01)
    st.dt = 1e-4
    st.v[1, 0] = 20.0  # b slides over a in +x (k Δt v_t > μ f_n: beyond the elastic predictor)
    st.v[3, 0] = 20.0  # d slides over c in +x
    pc.initialize(st)
    f = np.zeros((4, 3))
    pc.add_forces(st, f)
    k = 0.05 * 1e6 * 2 * r
    fn = k * (2 * r - 0.0095)
    np.testing.assert_allclose(f[1], [-0.4 * fn, 0, fn], rtol=1e-12)
    np.testing.assert_allclose(f[0], -f[1], rtol=1e-12)
    np.testing.assert_allclose(f[3], [-0.1 * fn, 0, fn], rtol=1e-12)  # the default coefficient
