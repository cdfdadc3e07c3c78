"""Unit tests of the SPG core (spgfem.spg): options, particles, neighbours, RK operators, provider."""
from __future__ import annotations

import numpy as np
import pytest

from spgfem.errors import ModelError, UserError
from spgfem.providers import State
from spgfem.spg import SPGOptions, SPGPart
from spgfem.spg import particles, rk
from spgfem.spg.operators import SPGOperators, support_sizes
from spgfem.spg.particles import lattice_hex_mesh

CARD = {"model": "elastic", "RO": 1800.0, "E": 1.0e7, "PR": 0.3}


def block(n=6, jitter=0.0, seed=0):
    return lattice_hex_mesh(n, n, n, 1.0, 1.0, 1.0, jitter=jitter, seed=seed)


def hex_to_tets(cells):
    """Split each VTK hexahedron into 6 tetrahedra along the 0–6 diagonal (positive volumes)."""
    t = [(0, 1, 2, 6), (0, 2, 3, 6), (0, 3, 7, 6), (0, 7, 4, 6), (0, 4, 5, 6), (0, 5, 1, 6)]
    return np.concatenate([cells[:, list(q)] for q in t], axis=0)


def state_for(X, dt=1e-6):
    n = X.shape[0]
    return State(X=X, u=np.zeros((n, 3)), v=np.zeros((n, 3)), mass=np.zeros(n), dt=dt)


# ----------------------------------------------------------------------------- options
def test_options_defaults_and_from_dict():
    o = SPGOptions.from_dict({"dilation": 1.6, "kernel_shape": "cubic_sphere"})
    assert o.dilation == 1.6 and not o.box and o.update_interval == 15 and o.fs == 1e10


@pytest.mark.parametrize("bad, words", [
    ({"dilation": 0.9}, ["dilation", "0.9", "[1, 2]"]),
    ({"dilation": 2.5}, ["dilation", "2.5", "[1, 2]"]),
    ({"dilaton": 1.5}, ["dilaton", "dilation"]),
    ({"kernel_shape": "quintic"}, ["kernel_shape", "cubic_box"]),
    ({"kernel_update": "eulerian"}, ["eulerian", "not implemented"]),
    ({"update_interval": 0}, ["update_interval", "0"]),
    ({"stretch": 0.5}, ["stretch", "0.5"]),
    ({"stabilization_eta": -1}, ["stabilization_eta", "-1"]),
    ({"bond_failure": 2}, ["bond_failure", "2"]),
    ({"volume_fail": 1.0}, ["volume_fail", "1", "[0, 1)"]),
    ({"volume_fail": -0.1}, ["volume_fail", "-0.1", "[0, 1)"]),
    ({"fs_length": -1e-3}, ["fs_length", "-0.001", "[0, 1]"]),
    ({"fs_length": "3 mm"}, ["fs_length", "'3 mm'", "not a number"]),
])
def test_options_errors_name_field_value_range(bad, words):
    with pytest.raises(UserError) as e:
        SPGOptions.from_dict(bad)
    for w in words:
        assert w in str(e.value)


# ----------------------------------------------------------------------------- particles
@pytest.mark.parametrize("jitter", [0.0, 0.2])
def test_nodal_volumes_hex_and_tet_sum_to_block_volume(jitter):
    X, cells = block(5, jitter, seed=3)
    V, h = particles.nodal_volumes_and_spacing(X, cells, "hexahedron")
    assert V.sum() == pytest.approx(1.0, rel=1e-12)
    Vt, ht = particles.nodal_volumes_and_spacing(X, hex_to_tets(cells), "tetra")
    assert Vt.sum() == pytest.approx(1.0, rel=1e-12)
    if jitter == 0.0:
        assert np.allclose(h, 0.25) and np.allclose(ht, 0.25)
        assert V[0] == pytest.approx(0.25 ** 3 / 8)  # corner: one cell, 1/8 of it


def test_boundary_area_vectors_divergence_theorem():
    X, cells = block(5, 0.2, seed=1)
    tets = hex_to_tets(cells)
    A = particles.boundary_area_vectors(X, tets, "tetra")
    assert np.abs(A.sum(axis=0)).max() < 1e-13                       # ∮ n dA = 0
    # ∮ x ⊗ n dA = V I, exact for flat triangles with the area lumped equally to the corners
    assert np.allclose(X.T @ A, np.eye(3), atol=1e-12)


def test_mesh_errors_name_the_entity():
    X, cells = block(3)
    bad = cells.copy()
    bad[0] = bad[0][[4, 5, 6, 7, 0, 1, 2, 3]]  # inverted cell
    with pytest.raises(ModelError, match="cell 0"):
        particles.nodal_volumes_and_spacing(X, bad, "hexahedron")
    with pytest.raises(ModelError, match="cell_type"):
        particles.nodal_volumes_and_spacing(X, cells, "wedge")
    X2 = np.vstack([X, [[5.0, 5.0, 5.0]]])
    with pytest.raises(ModelError, match="particle 27 belongs to no cell"):
        particles.nodal_volumes_and_spacing(X2, cells, "hexahedron")


# ----------------------------------------------------------------------------- neighbours
def _brute_pattern(X, a, sphere):
    """Reference pattern, O(n²): (N, J) when X_N is in J's support or X_J in N's, self included."""
    ad = np.abs(X[:, None, :] - X[None, :, :])
    if sphere:
        r = np.sqrt((ad ** 2).sum(axis=2))
        ref = r < np.maximum(a[:, None, 0], a[None, :, 0])
    else:
        ref = np.all(ad < a[:, None, :], axis=2) | np.all(ad < a[None, :, :], axis=2)
    np.fill_diagonal(ref, True)
    return ref


def _assert_search_matches_brute_force(X, a, sphere):
    """The CSR of rk.neighbour_search is the brute-force pattern, tpos its transpose, rows sorted."""
    n = X.shape[0]
    ip, ind, tp = rk.neighbour_search(X, a, sphere)
    got = np.zeros((n, n), dtype=bool)
    rows = np.repeat(np.arange(n), np.diff(ip))
    got[rows, ind] = True
    assert np.array_equal(got, _brute_pattern(X, a, sphere))
    assert np.all(ind[tp] == rows) and np.all(tp[tp] == np.arange(ind.size))
    assert all(np.all(np.diff(ind[ip[i]:ip[i + 1]]) > 0) for i in range(n))


@pytest.mark.parametrize("sphere", [False, True])
def test_neighbour_search_matches_brute_force(sphere):
    rng = np.random.default_rng(4)
    X = rng.uniform(0.0, 1.0, size=(400, 3))
    a = rng.uniform(0.05, 0.2, size=(400, 3))
    if sphere:
        a[:, 1] = a[:, 2] = a[:, 0]
    _assert_search_matches_brute_force(X, a, sphere)


@pytest.mark.parametrize("sphere", [False, True])
def test_neighbour_search_graded_supports_match_brute_force(sphere):
    """Supports over two decades and a dense cluster (a graded mesh around a root): the particles sit
    on several grid levels and the large supports reach into the cluster."""
    rng = np.random.default_rng(11)
    X = np.vstack([rng.uniform(0.0, 1.0, size=(300, 3)), 0.5 + rng.normal(0.0, 0.02, size=(300, 3))])
    n = X.shape[0]
    a = np.exp(rng.uniform(np.log(0.003), np.log(0.3), size=(n, 3)))
    if sphere:
        a[:, 1] = a[:, 2] = a[:, 0]
    assert rk._levels(X, a.max(axis=1))[1].size >= 5
    _assert_search_matches_brute_force(X, a, sphere)


def test_one_pass_gather_with_a_row_hint_gives_the_same_pattern():
    """The one-pass gather (room from a previous search's row lengths) returns the pattern of the
    two-pass search: with the exact hint, after the particles moved, and with a hint far too small
    (the rows overflow their room and the search falls back to counting)."""
    rng = np.random.default_rng(12)
    X = np.vstack([rng.uniform(0.0, 1.0, size=(300, 3)), 0.5 + rng.normal(0.0, 0.03, size=(300, 3))])
    a = np.exp(rng.uniform(np.log(0.01), np.log(0.25), size=(X.shape[0], 3)))
    ref = rk.neighbour_search(X, a, False, return_counts=True)
    for X2, hint in ((X, ref[3]), (X + rng.normal(0.0, 0.004, X.shape), ref[3]), (X, np.zeros_like(ref[3]))):
        want = rk.neighbour_search(X2, a, False, return_counts=True)
        got = rk.neighbour_search(X2, a, False, row_hint=hint, return_counts=True)
        for w, g in zip(want, got):
            assert np.array_equal(w, g)


# ----------------------------------------------------------------------------- RK operators
@pytest.mark.parametrize("sphere", [False, True])
@pytest.mark.parametrize("dil", [1.2, 1.5, 2.0])
def test_reproducing_conditions_jittered(sphere, dil):
    X, cells = block(6, 0.2, seed=9)
    _, h = particles.nodal_volumes_and_spacing(X, cells, "hexahedron")
    ops = SPGOperators(X, support_sizes(h, dil, sphere), sphere)
    S, Gx, Gy, Gz = ops.matrices()
    one = np.ones(ops.n)
    assert np.abs(S @ one - 1).max() < 1e-12
    assert np.abs(S @ X - X).max() < 1e-12
    for k, G in enumerate((Gx, Gy, Gz)):
        assert np.abs(G @ one).max() < 1e-10
        assert np.abs(G @ X - np.eye(3)[k]).max() < 1e-10


def test_gradient_matches_finite_difference_of_shape_function():
    """∂Ψ_J/∂X at particle N vs central differences of Ψ_J evaluated at X_N ± ε e_k (the
    evaluation point moved, the particle set fixed: an extra particle-free evaluation row)."""
    X, cells = block(5, 0.15, seed=2)
    _, h = particles.nodal_volumes_and_spacing(X, cells, "hexahedron")
    a = support_sizes(h, 1.5, False)
    ops = SPGOperators(X, a, False)
    N = 62  # an interior particle
    nb = ops.indices[ops.indptr[N]:ops.indptr[N + 1]].astype(np.int64)
    eps = 1e-6
    R = ops.full_values()
    for k, G in enumerate((R[:, 1], R[:, 2], R[:, 3])):
        vals = []
        for sgn in (1.0, -1.0):
            # evaluation point = a ghost particle at X_N ± ε e_k with N's support, neighbours nb
            Xg = np.vstack([X[nb], X[N] + sgn * eps * np.eye(3)[k]])
            ag = np.vstack([a[nb], a[N]])
            m = len(nb)
            ind = np.arange(m, dtype=np.int32)
            Sg, _, _, _, cond = rk.shape_functions(Xg, ag, False, ip_row(m), ind, rows=np.array([m]))
            assert cond[m] < rk.COND_MAX
            vals.append(Sg[:m])
        fd = (vals[0] - vals[1]) / (2 * eps)
        assert np.abs(fd - G[ops.indptr[N]:ops.indptr[N + 1]]).max() < 1e-6 * np.abs(fd).max()


def ip_row(m):
    """CSR indptr where only the last row (index m) has the m entries 0..m-1."""
    return np.concatenate([np.zeros(m + 1, dtype=np.int64), [m]]).astype(np.int64)


def test_too_few_neighbours_names_the_particle():
    X, cells = block(4)
    with pytest.raises(ModelError, match=r"particle 0 has an ill-conditioned moment matrix"):
        SPGPart(X, np.arange(X.shape[0]), cells, "hexahedron", CARD, SPGOptions(dilation=1.0))


def test_non_positive_density_refused():
    X, cells = block(3)
    with pytest.raises(UserError, match="density"):
        SPGPart(X, np.arange(X.shape[0]), cells, "hexahedron", {"model": "elastic", "RO": 0.0, "E": 1e6, "PR": 0.3})


def test_fs_without_plastic_strain_refused():
    X, cells = block(3)
    with pytest.raises(UserError, match="effective plastic strain"):
        SPGPart(X, np.arange(X.shape[0]), cells, "hexahedron", CARD, SPGOptions(fs=0.1))


# ----------------------------------------------------------------------------- provider
def test_part_subset_of_global_nodes_and_mass():
    X, cells = block(5, 0.1, seed=5)
    # embed in a larger global array with unrelated nodes around
    Xg = np.vstack([np.full((3, 3), 9.0), X])
    ids = np.arange(3, 3 + X.shape[0])
    part = SPGPart(Xg, ids, cells + 3, "hexahedron", CARD)
    m = np.zeros(Xg.shape[0])
    part.add_mass(m)
    assert m[:3].sum() == 0.0 and m.sum() == pytest.approx(1800.0, rel=1e-12)
    st = state_for(Xg)
    part.initialize(st)
    rng = np.random.default_rng(0)
    st.u[3:] = 1e-10 * rng.standard_normal(X.shape)
    f = np.zeros_like(Xg)
    part.add_forces(st, f)
    K = part.stiffness()
    Kd = (K @ st.u[3:].ravel()).reshape(-1, 3)
    assert np.all(f[:3] == 0.0)
    assert np.abs(f[3:] + Kd).max() < 1e-7 * np.abs(Kd).max()   # small-strain limit of the step


def test_linear_field_zero_stabilisation_and_interior_equilibrium():
    X, cells = block(7, 0.1, seed=6)
    part = SPGPart(X, np.arange(X.shape[0]), cells, "hexahedron", CARD)
    st = state_for(X)
    part.initialize(st)
    A = 1e-9 * np.array([[1.0, 0.3, 0.0], [0.3, -0.5, 0.2], [0.0, 0.2, 0.7]])
    st.u[:] = X @ A.T
    f = np.zeros_like(X)
    part.add_forces(st, f)
    assert np.abs(part.Pw[:, 9:]).max() < 1e-12 * np.abs(part.W).max() * 1e-9
    sig = part.stress
    assert np.allclose(sig, sig[0], rtol=1e-6, atol=1e-12 * np.abs(sig).max())
    # net force of a constant stress state vanishes (Σ_J ∇Ψ_J = 0)
    assert np.abs(f.sum(axis=0)).max() < 1e-12 * np.abs(f).max()


def test_rigid_rotation_is_stress_free():
    """90° about z in 90 steps (Lagrangian F, midpoint rate, Jaumann): zero stress."""
    X, cells = block(5, 0.1, seed=7)
    part = SPGPart(X, np.arange(X.shape[0]), cells, "hexahedron", CARD)
    st = state_for(X)
    part.initialize(st)
    f = np.zeros_like(X)
    c = X.mean(axis=0)
    for k in range(1, 91):
        th = np.deg2rad(k)
        R = np.array([[np.cos(th), -np.sin(th), 0], [np.sin(th), np.cos(th), 0], [0, 0, 1]])
        st.u[:] = (X - c) @ R.T + c - X
        f.fill(0.0)
        part.add_forces(st, f)
    assert np.abs(part.stress).max() < 1e-8 * 1e7
    assert np.abs(f).max() < 1e-8


def test_stable_dt_positive_and_scales_with_spacing():
    X, cells = block(5)
    X2, cells2 = lattice_hex_mesh(9, 9, 9, 1.0, 1.0, 1.0)
    p1 = SPGPart(X, np.arange(X.shape[0]), cells, "hexahedron", CARD)
    p2 = SPGPart(X2, np.arange(X2.shape[0]), cells2, "hexahedron", CARD)
    assert p1.stable_dt(state_for(X)) == pytest.approx(2 * p2.stable_dt(state_for(X2)), rel=1e-12)


def test_check_finite_names_particle():
    X, cells = block(3)
    ids = np.arange(X.shape[0]) + 0
    part = SPGPart(X, ids, cells, "hexahedron", CARD)
    assert part.check_finite() is None
    part.stress[5, 2] = np.nan
    q, idx, what = part.check_finite()
    assert q == "stress" and idx == 5 and "particle 5" in what


def test_state_dict_round_trip_continues_identically():
    X, cells = block(5, 0.1, seed=8)
    rng = np.random.default_rng(3)
    v = 1e-3 * rng.standard_normal(X.shape)
    opts = SPGOptions(kernel_update="updated", update_interval=3)

    def advance(part, st, k):
        f = np.zeros_like(X)
        for _ in range(k):
            st.u += st.dt * v
            f.fill(0.0)
            part.add_forces(st, f)
            part.post_step(st)
        return f

    p1 = SPGPart(X, np.arange(X.shape[0]), cells, "hexahedron", CARD, opts)
    s1 = state_for(X, dt=1e-3)
    p1.initialize(s1)
    advance(p1, s1, 4)
    saved = {k: v_.copy() for k, v_ in p1.state_dict().items()}
    u_saved = s1.u.copy()
    f1 = advance(p1, s1, 5)
    p2 = SPGPart(X, np.arange(X.shape[0]), cells, "hexahedron", CARD, opts)
    p2.load_state_dict(saved)
    s2 = state_for(X, dt=1e-3)
    s2.u[:] = u_saved
    f2 = advance(p2, s2, 5)
    assert np.abs(f1 - f2).max() <= 1e-12 * np.abs(f1).max()


def test_updated_reference_matches_lagrangian_in_small_elastic_motion():
    from spgfem.integrator import Simulation, new_state

    X, cells = block(6, 0.1, seed=10)
    v0 = 1e-4 * np.sin(np.pi * X)  # smooth initial velocity, no net momentum
    v0 -= v0.mean(axis=0)
    out = []
    for opts in (SPGOptions(), SPGOptions(kernel_update="updated", update_interval=5, carry_stabilization=True),
                 SPGOptions(kernel_update="updated", update_interval=1, carry_stabilization=True),
                 SPGOptions(stabilization_eta=0.0), SPGOptions(stabilization_eta=0.0, kernel_update="updated",
                                                               update_interval=5),
                 SPGOptions(kernel_update="updated", update_interval=5)):
        part = SPGPart(X, np.arange(X.shape[0]), cells, "hexahedron", CARD, opts)
        st = new_state(X)
        st.v[:] = v0
        sim = Simulation(st, [part], [], tssfac=0.9)
        sim.run(n_steps=60)
        out.append(st.u.copy())
        assert sim.energies.balance_error() < 1e-6
    # measured 3.4e-6 (η default, stabilisation force carried over resets) and 4.9e-6 (η = 0)
    for a, b in ((0, 1), (0, 2), (3, 4)):
        assert np.abs(out[a] - out[b]).max() < 1e-4 * np.abs(out[a]).max()
    # default (the stabilisation acts on the displacement since the last reset, SPG.md §4): the
    # penalty is weaker between resets — measured 2.5 % from the Lagrangian run (interval 5)
    diff = np.abs(out[0] - out[5]).max() / np.abs(out[0]).max()
    assert 1e-3 < diff < 0.05


def test_tet_mesh_part_reproduces_and_passes_linear_patch():
    X, cells = block(6, 0.15, seed=12)
    tets = hex_to_tets(cells)
    part = SPGPart(X, np.arange(X.shape[0]), tets, "tetra", CARD, SPGOptions(integration="vci"))
    S, Gx, Gy, Gz = part.matrices()
    assert np.abs(S @ X - X).max() < 1e-12
    for k, G in enumerate((Gx, Gy, Gz)):
        assert np.abs(G @ X - np.eye(3)[k]).max() < 1e-10
    # VCI: Σ_N V_N ∇̂Ψ_J(X_N) equals the boundary term Σ_b Ψ_J(X_b) A_b for every J
    A = particles.boundary_area_vectors(X, tets, "tetra")
    colA = S.T @ A
    lhs = np.stack([G.T @ part.V0 for G in (Gx, Gy, Gz)], axis=1) + part.xi * (S.T @ part.V0)[:, None]
    assert np.abs(lhs - colA).max() < 1e-12 * np.abs(colA).max()


def test_locality_order_is_a_permutation_that_restores_bandwidth():
    X, cells = block(8)
    rnd = np.random.default_rng(1).permutation(X.shape[0])
    inv = np.empty_like(rnd)
    inv[rnd] = np.arange(X.shape[0])
    cr = inv[cells]
    perm = particles.locality_order(X.shape[0], cr)
    assert np.array_equal(np.sort(perm), np.arange(X.shape[0]))
    inv2 = np.empty_like(perm)
    inv2[perm] = np.arange(X.shape[0])
    co = inv2[cr]
    bw = lambda c: int(np.max(c.max(axis=1) - c.min(axis=1)))  # noqa: E731
    assert bw(co) < 0.4 * bw(cr)   # measured 169 vs 508 (lattice order: 73)


def test_time_step_above_the_spg_bound_is_refused_unless_overridden():
    from spgfem.integrator import Simulation, new_state

    X, cells = block(4)
    part = SPGPart(X, np.arange(X.shape[0]), cells, "hexahedron", CARD)
    crit = part.stable_dt(new_state(X))
    with pytest.raises(UserError, match="stable bound"):
        Simulation(new_state(X), [part], [], tssfac=0.9, dt=crit)
    sim = Simulation(new_state(X), [part], [], tssfac=0.9, dt=crit, allow_unstable_dt=True)
    assert sim.dt == crit


def test_matrices_kept_across_a_reference_update_stay_unchanged():
    """The operators' value buffers are reused by the next reference update; a matrix taken before
    it (verification A5 keeps one across a run) must not change, and the update must not grow the
    memory it reports when the pattern fits the buffers."""
    X, cells = block(6, 0.1, seed=3)
    part = SPGPart(X, np.arange(X.shape[0]), cells, "hexahedron", CARD, SPGOptions(kernel_update="updated"))
    st = state_for(X)
    part.initialize(st)
    S, Gx, _, _ = part.matrices()
    S0, Gx0 = S.copy(), Gx.copy()
    buffers = dict(part.ops.value_buffers.buffers)
    st.u[:] = 0.02 * np.random.default_rng(2).standard_normal(X.shape)
    part.add_forces(st, np.zeros_like(X))
    part.update_reference()
    for name in ("indices", "spos", "SGr", "SGc"):
        assert part.ops.value_buffers[name] is buffers[name]  # written over, not reallocated
    assert (S != S0).nnz == 0 and (Gx != Gx0).nnz == 0
    assert not np.array_equal(part.ops.full_values()[:, 1], Gx0.data) or part.ops.nnz != Gx0.nnz


def test_forces_do_not_depend_on_thread_count():
    import numba

    X, cells = block(7, 0.1, seed=13)
    rng = np.random.default_rng(5)
    u = 1e-4 * rng.standard_normal(X.shape)
    out = []
    n0 = numba.get_num_threads()
    for nt in sorted({1, n0}):
        numba.set_num_threads(nt)
        try:
            part = SPGPart(X, np.arange(X.shape[0]), cells, "hexahedron", CARD, SPGOptions(integration="vci"))
            st = state_for(X)
            part.initialize(st)
            st.u[:] = u
            f = np.zeros_like(X)
            part.add_forces(st, f)
            out.append(f)
        finally:
            numba.set_num_threads(n0)
    for f in out[1:]:
        assert np.array_equal(f, out[0])   # gathers: bitwise identical


@pytest.mark.parametrize("volume_fail", [0.0, 0.1])
def test_updated_reference_survives_an_inverted_cell_and_frees_isolated_particles(volume_fail):
    """Cells only give the spacing in the updated reference: a crushed/inverted cell must not stop
    the run; a particle whose rebuilt moment matrix is singular becomes free. The pushed particle
    itself is inverted (det F = −2.3): kept with volume_fail = 0, freed by the default rule."""
    X, cells = block(5)
    part = SPGPart(X, np.arange(X.shape[0]), cells, "hexahedron", CARD,
                   SPGOptions(kernel_update="updated", update_interval=1, volume_fail=volume_fail))
    st = state_for(X)
    part.initialize(st)
    st.u[0] = [0.3, 0.3, 0.3]     # corner particle pushed through its cell (inverts it)
    st.u[124] = [5.0, 5.0, 5.0]   # opposite corner flung far away: no neighbour left
    f = np.zeros_like(X)
    part.add_forces(st, f)
    assert part.Jdet[0] < 0
    V0 = part.V0[0]
    part.post_step(st)            # reference update
    assert part.free[124] == 1 and part.free[0] == (1 if volume_fail > 0 else 0)
    if volume_fail > 0:
        assert part.V0[0] == V0   # freed before the update: its volume stays that of its last good state
    S = part.matrices()[0]
    rows = np.flatnonzero(part.free == 0)
    assert np.abs((S @ np.ones(part.n))[rows] - 1).max() < 1e-12


@pytest.mark.parametrize("sphere", [False, True])
def test_neighbour_search_edge_cases(sphere):
    """One particle; duplicate positions; some zero supports; supports over more than 2^12 (the level
    cap); all-zero supports are refused."""
    rng = np.random.default_rng(5)
    ip, ind, tp = rk.neighbour_search(np.zeros((1, 3)), np.full((1, 3), 0.1), sphere)
    assert ip.tolist() == [0, 1] and ind.tolist() == [0] and tp.tolist() == [0]
    X = rng.uniform(0.0, 1.0, size=(200, 3))
    X[100:120] = X[:20]                                          # duplicates
    a = np.exp(rng.uniform(np.log(1e-5), np.log(0.3), size=(200, 3)))
    a[::17] = 0.0                                                # zero supports
    if sphere:
        a[:, 1] = a[:, 2] = a[:, 0]
    _assert_search_matches_brute_force(X, a, sphere)
    with pytest.raises(ModelError, match="not all zero"):
        rk.neighbour_search(X, np.zeros_like(a), sphere)


@pytest.mark.parametrize("integration", ["dni", "vci"])
def test_compact_sweeps_give_the_bits_of_the_full_pattern(integration):
    """The strain and force sweeps over the compact structures (rk, "Compact operators") give the
    same bits as the same sweeps over every entry of the symmetric pattern, zeros included, on a
    graded block whose one-sided pairs are structural zeros."""
    from spgfem.spg import kernels

    X, cells = block(7, 0.2, seed=21)
    X = X.copy()
    X[:, 0] = X[:, 0] ** 2                                   # graded spacing along x
    part = SPGPart(X, np.arange(X.shape[0]), cells, "hexahedron", CARD, SPGOptions(integration=integration))
    st = state_for(X)
    part.initialize(st)
    ops = part.ops
    assert 0 < ops.nnz_compact < ops.nnz                      # there are one-sided zero entries
    st.u[:] = 1e-3 * np.random.default_rng(4).standard_normal(X.shape)
    f = np.zeros_like(X)
    part.add_forces(st, f)
    # the same sweeps over the full pattern: row records of every entry, column records via tpos
    vals = np.ascontiguousarray(np.column_stack(rk.shape_functions(ops.X, ops.a, ops.sphere, ops.indptr,
                                                                   ops.indices, ops.alive)[:4]))
    assert np.array_equal(vals, ops.full_values())
    n = part.n
    F, deps, dspin, Pw = np.empty((n, 9)), np.empty((n, 6)), np.empty((n, 3)), np.empty((n, 12))
    F_prev = np.zeros((n, 9))
    F_prev[:, [0, 4, 8]] = 1.0
    kernels.strain_kernel(ops.indptr, ops.indices, vals, part.d, F_prev, part.W, F, deps, dspin, Pw)
    assert np.array_equal(F, part.F) and np.array_equal(Pw[:, 9:], part.Pw[:, 9:])
    f_full, f_loc = np.zeros_like(X), np.empty((n, 3))
    kernels.force_kernel(ops.indptr, ops.indices, np.ascontiguousarray(vals[ops.tpos]), part.Pw, part.xi,
                         part.use_vci, part.fs_acc, part.node_ids, f_full, f_loc)
    assert np.array_equal(f_full, f)


@pytest.mark.parametrize("n, m", [(1, 0), (7, 5), (60, 500), (2000, 30000)])
def test_blocked_transpose_equals_the_serial_transpose(n, m):
    """rk._transpose_pattern (parallel over row blocks) gives scipy's transpose with sorted rows, and
    the positions it records place every entry (i, j) at i in row j, in row order."""
    import scipy.sparse as sps

    rng = np.random.default_rng(n)
    A = sps.csr_matrix((np.ones(m), (rng.integers(0, n, m), rng.integers(0, n, m))), shape=(n, n))
    A.sum_duplicates()
    A.sort_indices()
    ip, ind = A.indptr.astype(np.int64), A.indices.astype(np.int32)
    tptr, tind, pos = np.zeros(n + 1, dtype=np.int64), np.empty(ind.size, dtype=np.int32), np.empty(ind.size, dtype=np.int32)
    rk._transpose_pattern(ip, ind, tptr, tind, pos)
    B = A.T.tocsr()
    B.sort_indices()
    assert np.array_equal(tptr, B.indptr) and np.array_equal(tind, B.indices)
    rows = np.repeat(np.arange(n), np.diff(ip))
    assert np.array_equal(tind[pos], rows) and np.unique(pos).size == ind.size
    assert np.all((tptr[ind] <= pos) & (pos < tptr[ind.astype(np.int64) + 1]))
