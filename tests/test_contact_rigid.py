"""Rigid tool contact: friction kernel, penalty stiffness, reaction and moment, motion, validation,
and the E0 verification cases (punch, friction cone)."""
import numpy as np
import pytest

from spgfem.contact import ContactGroup, Motion, RigidTool, box_sdf, penalty_friction, rotation_matrix, sphere_sdf
from spgfem.errors import UserError
from spgfem.integrator import Simulation, new_state
from spgfem.providers import ForceProvider
from verification import harness


class PointMasses(ForceProvider):
    """Lumped masses without internal force (a test body)."""

    energy_kind = "internal"

    def __init__(self, m):
        self.m = np.asarray(m, float)
        self.name = "points"

    def add_mass(self, mass):
        mass += self.m


def test_friction_kernel_stick_slide_decay_and_no_tension():
    ft = np.zeros(3)
    out = np.zeros(3)
    # sticking: small tangential motion -> elastic predictor k dt v_t
    fn, d = penalty_friction(1e-3, 0, 0, 1, 1e-3, 0, 0, 1e4, 0.0, 0.5, 0.5, 0.0, 1e-3, ft, out)
    assert fn == pytest.approx(10.0)
    np.testing.assert_allclose(out, [-1e4 * 1e-3 * 1e-3, 0, 10.0])
    assert d == 0.0
    # sliding: the force is returned to the cone mu*fn, opposite to the slip velocity
    ft[:] = 0
    fn, d = penalty_friction(1e-3, 0, 0, 1, 0, 2.0, 0, 1e4, 0.0, 0.5, 0.5, 0.0, 1e-3, ft, out)
    np.testing.assert_allclose(out, [0, -5.0, 10.0])
    assert d == pytest.approx(5.0 * 2.0 * 1e-3)
    # exponential decay mu = FD + (FS - FD) exp(-DC v)
    ft[:] = 0
    penalty_friction(1e-3, 0, 0, 1, 0, 2.0, 0, 1e4, 0.0, 0.6, 0.2, 0.5, 1e-3, ft, out)
    assert -out[1] == pytest.approx(10.0 * (0.2 + 0.4 * np.exp(-1.0)))
    # separating fast with damping: no tensile normal force
    ft[:] = 0
    fn, _ = penalty_friction(1e-6, 0, 0, 1, 0, 0, 5.0, 1e4, 100.0, 0.5, 0.5, 0.0, 1e-3, ft, out)
    assert fn == 0.0 and not out.any()
    # damping adds -c v_n when approaching
    ft[:] = 0
    fn, _ = penalty_friction(1e-3, 0, 0, 1, 0, 0, -0.1, 1e4, 100.0, 0.5, 0.5, 0.0, 1e-3, ft, out)
    assert fn == pytest.approx(10.0 + 10.0)


def test_old_tangential_force_is_turned_into_new_tangent_plane():
    ft = np.array([3.0, 0.0, 0.0])
    out = np.zeros(3)
    n = np.array([1.0, 0.0, 1.0]) / np.sqrt(2)
    penalty_friction(1.0, *n, 0, 0, 0, 1e3, 0.0, 10.0, 10.0, 0.0, 1e-3, ft, out)
    assert np.linalg.norm(ft) == pytest.approx(3.0)
    assert abs(ft @ n) < 1e-12


def _one_node_against_sphere(offset, sfs=1.0, soft=1, K=1e6, V=1e-6, m=2.0, omega=None, fs=0.0):
    X = np.array([[0.0, 0.0, 0.5]])  # outside the tool at the start check
    st = new_state(X)
    sdf = sphere_sdf((0.0, 0.0, 0.0), 0.1, 0.01)
    grp = ContactGroup("node", [0], K, V, fs=fs, sfs=sfs)
    tool = RigidTool(sdf, [grp], velocity=(0, 0, 0), center=(0, 0, 0), soft=soft, angular_velocity=omega)
    sim = Simulation(st, [PointMasses([m]), tool], dt=1e-3, allow_unstable_dt=True)
    st.u[0] = np.asarray(offset) - X[0]  # moved to the test position after the start check
    return st, sim, tool


def test_penalty_stiffness_formula_and_force_direction():
    K, V, m, dt = 1e6, 1e-6, 2.0, 1e-3
    for soft, sfs in ((1, 1.0), (0, 1.0), (1, 1e3)):
        st, sim, tool = _one_node_against_sphere(np.zeros(3) + [0.0, 0.0, 0.098], sfs=sfs, soft=soft)
        sim.step()
        k_bulk = 0.1 * sfs * K * V ** (1 / 3)
        k_ref = max(k_bulk, 0.5 * 0.1 * m / dt ** 2) if soft == 1 else k_bulk
        assert tool.k[0] == pytest.approx(k_ref)
        f = sim.f_k[1][0]
        np.testing.assert_allclose(f, [0, 0, k_ref * 0.002], rtol=1e-9)
        h = tool.history()
        assert h["force_z"] == pytest.approx(-k_ref * 0.002)
        assert h["contact_nodes"] == 1 and h["max_penetration"] == pytest.approx(0.002, rel=1e-9)


def test_soft_term_follows_mass_added_during_the_run():
    """SOFT = 1: when the integrator adds mass to the node (dynamic mass scaling), the soft term
    0.5·SOFSCL·m/Δt₀² follows it, Δt₀ staying the first step; the stiffness never drops; SOFT = 0
    keeps the bulk-modulus term."""
    K, V, m, dt = 1e6, 1e-6, 2.0, 1e-3

    class GrowOnce:  # the DynamicMassScaling interface: update() adds mass, returns (ids, dm) or None
        def __init__(self, factor):
            self.factor, self.done = factor, False

        def update(self, mass, u, step):
            if self.done or step < 1:
                return None
            self.done = True
            dm = (self.factor - 1.0) * mass[[0]]
            mass[[0]] += dm
            return np.array([0]), dm

    for soft in (1, 0):
        X = np.array([[0.0, 0.0, 0.5]])
        st = new_state(X)
        tool = RigidTool(sphere_sdf((0.0, 0.0, 0.0), 0.1, 0.01), [ContactGroup("node", [0], K, V)],
                         center=(0, 0, 0), soft=soft)
        sim = Simulation(st, [PointMasses([m]), tool], dt=dt, allow_unstable_dt=True, dynamic_mass=GrowOnce(10.0))
        st.u[0] = [0.0, 0.0, 0.098 - 0.5]
        sim.step()
        k0 = float(tool.k[0])
        sim.step()                                  # the mass grows tenfold in this step
        assert st.mass[0] == pytest.approx(10.0 * m)
        k_bulk = 0.1 * K * V ** (1 / 3)
        expect = max(k_bulk, 0.5 * 0.1 * 10.0 * m / dt ** 2) if soft == 1 else k_bulk
        assert tool.k[0] == pytest.approx(expect) and tool.k[0] >= k0
        if soft == 1:
            assert tool.k[0] == pytest.approx(10.0 * k0)   # the soft term governed at 2 kg already
            st.mass[0] = m                          # never lowered
            tool.mass_changed(st, np.array([0]))
            assert tool.k[0] == pytest.approx(10.0 * k0)


def test_reaction_moment_about_center():
    st, sim, tool = _one_node_against_sphere(np.array([0.06, 0.0, 0.07]))
    sim.step()
    x = st.X[0] + st.u[0]
    f_node = sim.f_k[1][0]
    F = np.array([tool.history()[k] for k in ("force_x", "force_y", "force_z")])
    M = np.array([tool.history()[k] for k in ("moment_x", "moment_y", "moment_z")])
    np.testing.assert_allclose(F, -f_node, rtol=1e-12)
    np.testing.assert_allclose(M, np.cross(x, -f_node), rtol=1e-9, atol=1e-14)
    # the force is along the sphere's outward normal at the node
    np.testing.assert_allclose(f_node / np.linalg.norm(f_node), x / np.linalg.norm(x), atol=1e-3)


def test_rotating_tool_drags_node_by_friction():
    """A node on a sphere spinning about z (ω × r along +y at (R, 0, 0)) slides on the cone: the
    friction force is μ f_n along the surface velocity, and the tool's reaction moment about its
    centre is −R μ f_n about z."""
    st, sim, tool = _one_node_against_sphere(np.array([0.0998, 0.0, 0.0]), fs=0.5, omega=(0, 0, 1000.0))
    sim.step()
    f = sim.f_k[1][0]
    fn = tool.k[0] * 2e-4
    np.testing.assert_allclose(f, [fn, 0.5 * fn, 0.0], rtol=1e-6, atol=1e-12)
    h = tool.history()
    assert h["moment_z"] == pytest.approx(-0.0998 * 0.5 * fn, rel=1e-6)
    assert tool.energies()["friction_dissipation"] > 0
    # the reaction's friction part (the rest is the normal force's) and the normal force's magnitude
    np.testing.assert_allclose([h["friction_force_x"], h["friction_force_y"], h["friction_force_z"]],
                               [0.0, -0.5 * fn, 0.0], rtol=1e-6, atol=1e-12)
    assert h["force_x"] - h["friction_force_x"] == pytest.approx(-fn, rel=1e-6)
    assert h["normal_force_sum"] == pytest.approx(fn, rel=1e-6)


def test_motion_table_integrates_exactly():
    t = np.array([0.0, 1.0, 3.0])
    v = np.array([[0, 0, 0], [0, 0, -2.0], [0, 0, -2.0]])
    mo = Motion((t, v))
    assert mo.displacement(0.5)[2] == pytest.approx(-0.25)
    assert mo.displacement(1.0)[2] == pytest.approx(-1.0)
    assert mo.displacement(4.0)[2] == pytest.approx(-1.0 - 4.0 - 2.0)
    assert mo.velocity(0.25)[2] == pytest.approx(-0.5)
    assert Motion((0.1, 0.0, 0.0)).displacement(2.0)[0] == pytest.approx(0.2)
    R = rotation_matrix((0, 0, np.pi / 2), 1.0)
    np.testing.assert_allclose(R @ [1, 0, 0], [0, 1, 0], atol=1e-12)


def test_tool_validation():
    sdf = box_sdf((0, 0, 0), (1, 1, 1), 0.1)
    with pytest.raises(UserError, match="VDC"):
        RigidTool(sdf, [ContactGroup("g", [0], 1e6, 1e-6, vdc=150.0)])
    with pytest.raises(UserError, match="bulk_modulus"):
        RigidTool(sdf, [ContactGroup("g", [0], -1.0, 1e-6)])
    with pytest.raises(UserError, match="two contact groups"):
        RigidTool(sdf, [ContactGroup("a", [0, 1], 1e6, 1e-6), ContactGroup("b", [1], 1e6, 1e-6)])
    with pytest.raises(UserError, match="SLSFAC"):
        RigidTool(sdf, [ContactGroup("g", [0], 1e6, 1e-6)], slsfac=0.0)
    st = new_state(np.array([[0.5, 0.5, 0.5]]))
    tool = RigidTool(sdf, [ContactGroup("g", [0], 1e6, 1e-6)])
    with pytest.raises(UserError, match="starts inside"):
        Simulation(st, [PointMasses([1.0]), tool], dt=1e-3, allow_unstable_dt=True)


@pytest.mark.parametrize("case", ["E0_punch", "E0_friction"])
def test_verification_cases(case, tmp_path):
    rows = harness.run_case(case, out_dir=tmp_path, quick=True)
    bad = [(r.quantity, r.measured, r.reference, r.note) for r in rows if r.status != "passed"]
    assert not bad, bad


def test_surface_nodes_and_group_from_model():
    from spgfem.contact import group_from_model, surface_nodes
    from spgfem.model import Model, box_mesh

    X, cells, faces = box_mesh((1, 1, 1), (3, 3, 3), cell_type="tetra")
    s = surface_nodes(cells, "tetra")
    assert s.size == 4 ** 3 - 2 ** 3
    Xh, ch, _ = box_mesh((1, 1, 1), (3, 3, 3))
    assert surface_nodes(ch, "hexahedron").size == 56
    m = Model.from_arrays(Xh, {"s": dict(kind="spg", cell_type="hexahedron", cells=ch,
                                         material={"model": "elastic", "RO": 1000.0, "K": 2e6, "G": 1e6})})
    g = group_from_model(m, "s", fs=0.3)
    assert g.node_ids.size == 64 and g.bulk_modulus == 2e6
    assert np.sum(g.volume) == pytest.approx(1.0)
    with pytest.raises(UserError, match="not in the model"):
        group_from_model(m, "nope")


def test_tool_checkpoint_roundtrip():
    """Restoring the tool's state dict (tangential springs, stiffness) reproduces the next force."""
    def make():
        st, sim, tool = _one_node_against_sphere(np.array([0.0998, 0.0, 0.0]), fs=0.5, omega=(0, 0, 10.0))
        return st, sim, tool

    st, sim, tool = make()
    sim.run(n_steps=3)
    saved = tool.state_dict()
    u, v, t, step = st.u.copy(), st.v.copy(), st.t, st.step
    sim.step()
    f_ref = sim.f_k[1].copy()
    st2, sim2, tool2 = make()
    st2.u[:], st2.v[:], st2.t, st2.step = u, v, t, step
    tool2.load_state_dict(saved)
    sim2.dt_prev = sim.dt
    sim2.step()
    np.testing.assert_allclose(sim2.f_k[1], f_ref, rtol=1e-12)


def test_pass_through_guard():
    """A node driven deeper than 90 % of a thin slab's half thickness stops the run."""
    from spgfem.errors import SimulationError

    sdf = box_sdf((-0.1, -0.1, -0.0025), (0.1, 0.1, 0.0025), 0.0005)  # 5 mm thick plate
    X = np.array([[0.0, 0.0, 0.01]])
    st = new_state(X)
    tool = RigidTool(sdf, [ContactGroup("n", [0], 1e6, 1e-9)], center=(0, 0, 0))
    assert tool.depth == pytest.approx(0.0025)
    sim = Simulation(st, [PointMasses([1.0]), tool], dt=1e-3, allow_unstable_dt=True)
    st.u[0] = [0.0, 0.0, -0.0096]  # 2.1 mm below the top face: allowed
    sim.step()
    st.u[0] = [0.0, 0.0, -0.0099]  # 2.4 mm deep > 0.9 * 2.5 mm (still above the mid-plane)
    with pytest.raises(SimulationError, match="pass through"):
        sim.step()
    with pytest.raises(UserError, match="max_depth_fraction"):
        RigidTool(sdf, [ContactGroup("n", [0], 1e6, 1e-9)], max_depth_fraction=2.0)


def test_reaction_split_by_force_parts_sums_to_the_reaction():
    """Three nodes pressed into a slab, labelled by ``force_parts`` (first name wins, unlisted nodes
    are "other"): each part's mean force is its nodes' share, and the parts sum to the mean
    reaction over the same interval."""
    X = np.array([[0.0, 0.0, 0.2], [0.05, 0.0, 0.2], [-0.05, 0.0, 0.2]])
    st = new_state(X)
    slab = box_sdf((-0.2, -0.2, -0.1), (0.2, 0.2, 0.0), 0.01)
    grp = ContactGroup("nodes", [0, 1, 2], 1e6, 1e-6)
    tool = RigidTool(slab, [grp], center=(0, 0, 0), force_parts={"a": [0, 1], "b": [1, 2]})
    assert tool.part_names == ["a", "b"] and tool.part_of.tolist() == [0, 0, 1]
    sim = Simulation(st, [PointMasses([1.0, 1.0, 1.0]), tool], dt=1e-3, allow_unstable_dt=True)
    st.u[:, 2] = np.array([-0.001, -0.002, -0.003]) - 0.2
    sim.run(n_steps=4)
    parts = tool.mean_part_reaction(reset=False)
    total = tool.mean_reaction(reset=False)[:3]
    np.testing.assert_allclose(parts["a"] + parts["b"], total, rtol=1e-12)
    # the slab pushes the nodes up (+z), so the force on the slab points down
    assert parts["b"][2] < 0 and parts["a"][2] < 0 and total[2] < parts["a"][2]
    # each part's share is that of its nodes: compare with a tool that holds only node 2
    st2 = new_state(X[[2]])
    tool2 = RigidTool(slab, [ContactGroup("n", [0], 1e6, 1e-6)], center=(0, 0, 0))
    assert tool2.part_names == ["other"]
    sim2 = Simulation(st2, [PointMasses([1.0]), tool2], dt=1e-3, allow_unstable_dt=True)
    st2.u[0, 2] = -0.003 - 0.2
    sim2.run(n_steps=4)
    np.testing.assert_allclose(parts["b"], tool2.mean_part_reaction()["other"], rtol=1e-12)
    tool3 = RigidTool(slab, [grp], center=(0, 0, 0), force_parts={"a": [0]})
    assert tool3.part_names == ["a", "other"] and tool3.part_of.tolist() == [0, 1, 1]
    with pytest.raises(UserError, match="reserved name 'other'"):
        RigidTool(slab, [grp], force_parts={"other": [0]})
    # the interval sums survive a checkpoint
    saved = tool.state_dict()
    tool3 = RigidTool(slab, [grp], center=(0, 0, 0), force_parts={"a": [0, 1], "b": [1, 2]})
    tool3.load_state_dict(saved)
    np.testing.assert_allclose(tool3.part_impulse, tool.part_impulse, rtol=0)


def test_contact_damping_lowers_the_contact_step():
    """stable_dt = 2√(m/k)(√(1 + ζ²) − ζ) with ζ = VDC/100 (the damping acts on the lagged velocity)."""
    sdf = box_sdf((0, 0, 0), (1, 1, 1), 0.1)
    st = new_state(np.array([[0.5, 0.5, 1.5], [0.5, 0.5, 1.6]]))
    st.mass[:] = [1.0, 4.0]
    free = RigidTool(sdf, [ContactGroup("g", [0, 1], 1e6, 1e-6)])
    damped = RigidTool(sdf, [ContactGroup("a", [0], 1e6, 1e-6, vdc=20.0), ContactGroup("b", [1], 1e6, 1e-6)])
    undamped = free.stable_dt(st)
    k = free.k_bulk
    assert undamped == pytest.approx(2 * np.sqrt(1.0 / k[0]))
    z = 0.2
    assert damped.stable_dt(st) == pytest.approx(min(undamped * (np.sqrt(1 + z * z) - z), 2 * np.sqrt(4.0 / k[1])))
