"""Bond failure of SPG parts (SPG.md §5): STRETCH and IDAM 1 (FS), permanence, symmetry, rebuilt
rows that still reproduce linear fields, free particles."""
from __future__ import annotations

import numpy as np
import pytest

import materials
from materials.elastic import ELASTIC
from spgfem.providers import State
from spgfem.spg import SPGOptions, SPGPart
from spgfem.spg.particles import lattice_hex_mesh

CARD = {"model": "elastic", "RO": 1800.0, "E": 1.0e7, "PR": 0.3}


def make(opts, n=6, card=CARD):
    X, cells = lattice_hex_mesh(n, n, n, 1.0, 1.0, 1.0)
    part = SPGPart(X, np.arange(X.shape[0]), cells, "hexahedron", card, opts)
    st = State(X=X, u=np.zeros_like(X), v=np.zeros_like(X), mass=np.zeros(X.shape[0]), dt=1e-6)
    part.initialize(st)
    return X, part, st


def assert_rows_reproduce(part, rows, X):
    S, Gx, Gy, Gz = part.matrices()
    rows = np.asarray(rows)
    one = np.ones(part.n)
    assert np.abs((S @ one)[rows] - 1).max() < 1e-12
    assert np.abs((S @ X)[rows] - X[rows]).max() < 1e-12
    for k, G in enumerate((Gx, Gy, Gz)):
        assert np.abs((G @ one)[rows]).max() < 1e-10
        assert np.abs((G @ X)[rows] - np.eye(3)[k]).max() < 1e-10


def test_stretch_frees_a_pulled_particle_permanently():
    X, part, st = make(SPGOptions(stretch=1.5))
    h = 0.2
    st.u[0] = [-2 * h, -2 * h, -2 * h]  # corner particle pulled far out
    f = np.zeros_like(X)
    part.add_forces(st, f)
    part.post_step(st)
    ops = part.ops
    assert part.free[0] == 1 and part.damage()[0] == 1.0
    assert np.all(ops.alive == ops.alive[ops.tpos])               # symmetric
    hist = part.history()
    assert hist["free_particles"] == 1.0 and hist["broken_bond_fraction"] > 0.0
    others = np.arange(1, part.n)
    assert_rows_reproduce(part, others, X)
    S = part.matrices()[0]
    assert np.abs(S[:, [0]].toarray()[1:]).max() == 0.0            # nobody sees particle 0
    # back in place: the bonds stay broken, the free particle feels no internal force
    st.u[0] = 0.0
    f.fill(0.0)
    part.add_forces(st, f)
    part.post_step(st)
    assert part.free[0] == 1 and np.all(f[0] == 0.0)
    assert np.all(part.damage()[others][part.damage()[others] > 0] < 1.0)


def test_crack_plane_splits_block_and_rows_still_reproduce():
    X, part, st = make(SPGOptions())
    ops = part.ops
    rows = ops.row_of()
    cols = ops.indices
    cross = np.flatnonzero((X[rows, 0] < 0.5) != (X[cols, 0] < 0.5))
    part.break_entries(cross)
    assert part.free.sum() == 0
    S = part.matrices()[0].toarray()
    left = X[:, 0] < 0.5
    assert np.abs(S[np.ix_(left, ~left)]).max() == 0.0 and np.abs(S[np.ix_(~left, left)]).max() == 0.0
    assert_rows_reproduce(part, np.arange(part.n), X)
    # rigid separation of the halves costs no energy
    st.u[~left, 0] = 0.1
    f = np.zeros_like(X)
    part.add_forces(st, f)
    assert np.abs(f).max() < 1e-9


def _eps_model():
    name = "test_elastic_with_eps_p"
    try:
        return materials.get(name)
    except materials.MaterialCardError:
        pass
    from materials.registry import MaterialModel

    return materials.register(MaterialModel(
        name=name, kernel=ELASTIC.kernel, history=("eps_p",), validate=ELASTIC.validate, pack=ELASTIC.pack,
        density=ELASTIC.density, bulk_modulus=ELASTIC.bulk_modulus, shear_modulus=ELASTIC.shear_modulus,
        description="test only: elastic with an (externally set) eps_p history column"))


def test_idam1_mean_plastic_strain_criterion():
    _eps_model()
    card = dict(CARD, model="test_elastic_with_eps_p")
    X, part, st = make(SPGOptions(bond_failure=1, fs=0.3), card=card)
    eps = np.zeros(part.n)
    eps[X[:, 0] > 0.5] = 0.5      # mean with an unplastified neighbour = 0.25 < FS: intact
    eps[X[:, 0] > 0.7] = 0.7      # mean of 0.5 and 0.7 = 0.6 ≥ FS: broken; 0 and 0.7 → 0.35 ≥ FS
    part.hist[:, 0] = eps
    f = np.zeros_like(X)
    part.add_forces(st, f)
    part.post_step(st)
    ops = part.ops
    rows = ops.row_of()
    cols = ops.indices
    mean = 0.5 * (eps[rows] + eps[cols])
    off = rows != cols
    assert np.all(ops.alive[off & (mean >= 0.3)] == 0)
    assert np.all(ops.alive[off & (mean < 0.3)] == 1)
    assert_rows_reproduce(part, np.flatnonzero(part.free == 0), X)
    assert part.point_fields()["eps_p"][1].max() == 0.7


def _strain_breaks(opts, n, length, eps):
    """The part after one bond check of a jittered n³ lattice of side ``length`` with the particles'
    ε̄p = eps (a number or an array)."""
    card = dict(CARD, model="test_elastic_with_eps_p")
    X, cells = lattice_hex_mesh(n, n, n, length, length, length, jitter=0.25, seed=3)
    part = SPGPart(X, np.arange(X.shape[0]), cells, "hexahedron", card, opts)
    st = State(X=X, u=np.zeros_like(X), v=np.zeros_like(X), mass=np.zeros(X.shape[0]), dt=1e-6)
    part.initialize(st)
    part.hist[:, 0] = eps
    f = np.zeros_like(X)
    part.add_forces(st, f)
    part.post_step(st)
    return part


def test_length_scaled_fs_breaks_a_pair_at_its_plastic_displacement():
    """fs_length = L: a pair (N, J) breaks when ½(ε̄p_N h_N + ε̄p_J h_J) ≥ FS·L, h = V⁰^{1/3}, on a
    jittered lattice (every particle its own h) with a strain that differs per particle (so the
    per-particle products are tested, not a mean strain times a mean size); the particles'
    bond_fs() is FS·L/h; a lattice twice the size with L doubled breaks the same bonds (only h/L
    matters); unscaled, the same strains break nothing."""
    _eps_model()
    fs, L = 0.3, 0.15
    h_big = np.percentile(np.cbrt(_strain_breaks(SPGOptions(fs=fs), 6, 1.0, 0.0).V_init), 85)
    rng = np.random.default_rng(7)
    eps = fs * L / h_big * rng.uniform(0.8, 1.3, 216)   # the larger, more strained pairs break
    part = _strain_breaks(SPGOptions(fs=fs, fs_length=L), 6, 1.0, eps)
    h = np.cbrt(part.V_init)
    np.testing.assert_allclose(part.bond_fs(), fs * L / h, rtol=1e-13)
    ops = part.ops
    rows, cols = ops.row_of(), ops.indices
    off = (rows != cols) & (part.free[rows] == 0) & (part.free[cols] == 0)
    disp = 0.5 * (eps[rows] * h[rows] + eps[cols] * h[cols])
    mean_times_mean = 0.25 * (eps[rows] + eps[cols]) * (h[rows] + h[cols])
    assert np.any(off & ((disp >= fs * L) != (mean_times_mean >= fs * L)))   # the two readings differ here
    # a small band around the threshold is left out: the kernel compares the rounded products
    broken, kept = off & (disp >= fs * L * (1 + 1e-12)), off & (disp < fs * L * (1 - 1e-12))
    assert broken.sum() > 0.05 * off.sum() and kept.sum() > 0.5 * off.sum()
    assert np.all(ops.alive[broken] == 0) and np.all(ops.alive[kept] == 1)
    plain = _strain_breaks(SPGOptions(fs=fs), 6, 1.0, eps)   # unscaled: eps < FS, nothing breaks
    assert eps.max() < fs and np.all(plain.ops.alive == 1)
    big = _strain_breaks(SPGOptions(fs=fs, fs_length=2 * L), 6, 2.0, eps)
    np.testing.assert_array_equal(big.ops.alive, ops.alive)


def test_bookkeeping_after_breaks_matches_a_full_rebuild():
    """After bonds break (and a particle goes free): the compact row and column records equal the
    CSR values (zero for the broken entries), F_prev on the rebuilt rows equals a full refresh, the mark kernel's count is
    the number of marked entries, and the lazily merged broken keys survive a checkpoint."""
    from spgfem.spg import bonds, kernels

    X, part, st = make(SPGOptions(stretch=1.5))
    rng = np.random.default_rng(3)
    st.u[:] = rng.normal(0.0, 0.01, X.shape)
    st.u[0] = [-0.4, -0.4, -0.4]                   # a corner pulled far out: it goes free
    f = np.zeros_like(X)
    part.add_forces(st, f)
    ops = part.ops
    n_marked = bonds.mark_broken_kernel(ops.indptr, ops.indices, ops.alive, part.X_ref, X + part.d,
                                        np.zeros(part.n), False, 0.0, True, 1.5, part._newly,
                                        np.full(part.n, np.nan), part._row_marks)
    assert n_marked == int(part._newly.sum()) > 0
    part._newly[:] = 0                                     # the kernel's contract: all zero on entry
    part._row_marks[:] = 0
    part.post_step(st)
    assert part.free[0] == 1 and part._pending_keys          # keys not merged yet
    ops = part.ops
    assert_compact_matches(ops)
    F_full = np.empty_like(part.F_prev)
    kernels.deformation_gradient_kernel(ops.indptr, ops.indices, reference_values(ops), part.d, F_full)
    assert np.array_equal(part.F_prev, F_full)
    keys = part.broken_keys                                 # merges
    assert not part._pending_keys and keys.size > 0 and np.all(np.diff(keys) > 0)
    data = part.state_dict()
    _, part2, _ = make(SPGOptions(stretch=1.5))
    part2.load_state_dict(data)
    assert np.array_equal(part2.broken_keys, keys) and np.array_equal(part2.ops.alive, part.ops.alive)
    assert_compact_matches(part2.ops)


def reference_values(ops):
    """(nnz, 4) records S, Gx, Gy, Gz of every entry of the symmetric pattern, evaluated there (the
    one-sided zeros included) by the reference form of the row build, with the bonds' alive mask."""
    from spgfem.spg import rk

    ref = rk.shape_functions(ops.X, ops.a, ops.sphere, ops.indptr, ops.indices, ops.alive)
    return np.ascontiguousarray(np.column_stack(ref[:4]))


def assert_compact_matches(ops):
    """The compact row records hold the same matrices S, Gx, Gy, Gz as the reference build over the
    full pattern (every nonzero value, exactly), the column records their transposes, and
    ``full_values`` spreads them onto the pattern."""
    import scipy.sparse as sp

    shape = (ops.n, ops.n)
    assert ops.nnz_compact <= ops.nnz and np.any(ops.alive == 0)    # broken entries: zero records
    ref = reference_values(ops)
    assert np.array_equal(ops.full_values(), ref)
    for k in range(4):
        A = sp.csr_matrix((ref[:, k], ops.indices, ops.indptr), shape=shape)
        R = sp.csr_matrix((ops.SGr[:, k], ops.sind, ops.sptr), shape=shape)
        C = sp.csr_matrix((ops.SGc[:, k], ops.find, ops.fptr), shape=shape)
        assert (A != R).nnz == 0 and (A.T.tocsr() != C).nnz == 0
    rows = np.repeat(np.arange(ops.n), np.diff(ops.sptr))
    # sind / find are sorted subsequences of the symmetric rows, cinv the transposed positions
    assert np.all(ops.find[ops.cinv] == rows)
    assert np.all((ops.fptr[ops.sind] <= ops.cinv) & (ops.cinv < ops.fptr[ops.sind.astype(np.int64) + 1]))
    # spos: each row record's entry in the symmetric row, in order
    assert np.array_equal(ops.indices[ops.spos], ops.sind)
    assert np.all((ops.indptr[rows] <= ops.spos) & (ops.spos < ops.indptr[rows + 1]))
    assert np.all(np.diff(ops.spos) > 0)


def test_mark_kernel_row_skip_is_exact_for_the_plastic_strain_criterion():
    """Without STRETCH the kernel skips rows with ½(ε̄p_N + max ε̄p) < FS: the marks equal a brute
    force over every entry, for strains below, around and above FS; nothing is marked when no
    particle can reach FS, and the caller's clearing leaves the buffer all zero."""
    from spgfem.spg import bonds

    X, part, st = make(SPGOptions())
    ops = part.ops
    rows = np.repeat(np.arange(part.n), np.diff(ops.indptr))
    cols = ops.indices
    rng = np.random.default_rng(11)
    for scale in (0.1, 0.3, 0.6):
        eps = rng.uniform(0.0, scale, part.n)
        eps[rng.integers(part.n)] = 0.55
        newly = np.zeros(ops.nnz, dtype=np.uint8)
        n = bonds.mark_broken_kernel(ops.indptr, ops.indices, ops.alive, part.X_ref, X, eps, True, 0.3, False, 1e10,
                                     newly, np.full(part.n, np.nan), np.zeros(part.n, np.int64))
        brute = (rows != cols) & (ops.alive != 0) & (0.5 * (eps[rows] + eps[cols]) >= 0.3)
        assert n == int(brute.sum()) and np.array_equal(newly.astype(bool), brute)
    eps = np.full(part.n, 0.29)
    newly = np.zeros(ops.nnz, dtype=np.uint8)
    assert bonds.mark_broken_kernel(ops.indptr, ops.indices, ops.alive, part.X_ref, X, eps, True, 0.3, False, 1e10,
                                    newly, np.full(part.n, np.nan), np.zeros(part.n, np.int64)) == 0 and not newly.any()


def test_incremental_bond_scan_finds_every_pair_a_full_scan_finds():
    """The eps_seen skip (scan only rows whose ε̄p changed since their last scan): over a sequence of
    steps in which random particles gain plastic strain, the pairs broken equal those of a full
    scan of every alive entry, step by step, with the bonds broken as the part breaks them (both
    directions)."""
    from spgfem.spg import bonds

    X, part, st = make(SPGOptions())
    ops = part.ops
    rows = np.repeat(np.arange(part.n), np.diff(ops.indptr))
    cols = ops.indices
    rng = np.random.default_rng(5)
    eps = np.zeros(part.n)
    seen = np.full(part.n, np.nan)
    alive = ops.alive.copy()
    newly = np.zeros(ops.nnz, dtype=np.uint8)
    marks = np.zeros(part.n, dtype=np.int64)
    n_broken = 0
    for step in range(40):
        grow = rng.random(part.n) < 0.1                  # a tenth of the particles yield a little
        eps[grow] += rng.uniform(0.0, 0.08, int(grow.sum()))
        brute = (rows != cols) & (alive != 0) & (0.5 * (eps[rows] + eps[cols]) >= 0.3)
        n_marked = bonds.mark_broken_kernel(ops.indptr, ops.indices, alive, part.X_ref, X, eps, True, 0.3, False,
                                            1e10, newly, seen, marks)
        marked = np.flatnonzero(newly)
        assert np.array_equal(marks, np.bincount(rows[marked], minlength=part.n))
        ent = np.empty(n_marked, dtype=np.int64)
        assert bonds.collect_marked_kernel(ops.indptr, marks, newly, ent) == n_marked == marked.size
        assert np.array_equal(ent, marked) and not newly.any() and not marks.any()   # collected, cleared
        found = np.zeros(ops.nnz, dtype=bool)
        found[ent] = True
        found[ops.tpos[ent]] = True                     # the part breaks both directions
        assert np.array_equal(found, brute), step
        alive[found] = 0
        n_broken += int(found.sum())
        assert np.array_equal(seen, eps)
    assert n_broken > 50                                 # the sequence did break bonds


def test_alive_mask_of_a_new_pattern_matches_the_pair_keys():
    """The per-particle broken-partner lookup of a rebuilt pattern marks exactly the entries whose
    pair key is broken or that touch a free particle (the diagonal stays alive)."""
    from spgfem.spg import bonds

    X, part, st = make(SPGOptions())
    ops = part.ops
    n = part.n
    rows = np.repeat(np.arange(n), np.diff(ops.indptr))
    cols = ops.indices.astype(np.int64)
    rng = np.random.default_rng(2)
    off = np.flatnonzero(rows != cols)
    keys = np.unique(bonds.pair_keys(rows[off], cols[off], n)[rng.random(off.size) < 0.05])
    free = (rng.random(n) < 0.03).astype(np.uint8)
    bptr, bcol = bonds.broken_partners(keys, n)
    alive = np.full(ops.nnz, 7, dtype=np.uint8)
    bonds.alive_mask_kernel(ops.indptr, ops.indices, free, bptr, bcol, alive)
    dead = (np.isin(bonds.pair_keys(rows, cols, n), keys) | (free[rows] != 0) | (free[cols] != 0)) & (rows != cols)
    assert np.array_equal(alive, (~dead).astype(np.uint8))
    assert keys.size > 10 and free.sum() > 0
    ent = part._row_entries(np.array([0, 5, 17]))
    assert np.array_equal(ent, np.flatnonzero(np.isin(rows, [0, 5, 17]) & (rows != cols)))


@pytest.mark.parametrize("seed", [0, 1])
def test_broken_partners_counting_sort_matches_the_sort(seed):
    """Sorted keys go straight to the counting sort, shuffled ones are sorted first; both give the
    partners of each particle in ascending order, both directions listed, a repeated key twice."""
    from spgfem.spg import bonds

    n = 300
    rng = np.random.default_rng(seed)
    i = rng.integers(0, n, 4000)
    j = rng.integers(0, n, 4000)
    keys = np.unique(bonds.pair_keys(i[i != j], j[i != j], n))
    bptr, bcol = bonds.broken_partners(keys, n)
    shuffled = keys.copy()
    rng.shuffle(shuffled)
    bptr2, bcol2 = bonds.broken_partners(shuffled, n)
    assert np.array_equal(bptr, bptr2) and np.array_equal(bcol, bcol2)
    lo, hi = np.divmod(keys, n)
    for r in (0, 17, 150, n - 1):
        expect = np.sort(np.concatenate([hi[lo == r], lo[hi == r]]))
        assert np.array_equal(bcol[bptr[r]:bptr[r + 1]], expect)
    assert bptr[-1] == 2 * keys.size and bcol.dtype == np.int64
    e_ptr, e_col = bonds.broken_partners(np.zeros(0, dtype=np.int64), n)
    assert e_ptr.shape == (n + 1,) and not e_ptr.any() and e_col.size == 0
    twice = np.concatenate([keys, keys[:50]])
    rng.shuffle(twice)
    t_ptr, t_col = bonds.broken_partners(twice, n)
    lo2, hi2 = np.divmod(twice, n)
    for r in range(n):
        expect = np.sort(np.concatenate([hi2[lo2 == r], lo2[hi2 == r]]))
        assert np.array_equal(t_col[t_ptr[r]:t_ptr[r + 1]], expect)


def _one_sided(dilation):
    """The centre particle of a 7³ lattice keeps only its bonds in the plane x = x_i and one to the
    (+h, +h, +h) corner, which at dilation 1.44 lies near the edge of its support: the moment
    matrix is then ill-conditioned but not singular (κ₁ ≈ 1.4e4)."""
    X, cells = lattice_hex_mesh(7, 7, 7, 1.0, 1.0, 1.0)
    part = SPGPart(X, np.arange(X.shape[0]), cells, "hexahedron", CARD, SPGOptions(stretch=1.5, dilation=dilation))
    st = State(X=X, u=np.zeros_like(X), v=np.zeros_like(X), mass=np.zeros(X.shape[0]), dt=1e-6)
    part.initialize(st)
    i = int(np.argmin(np.linalg.norm(X - 0.5, axis=1)))
    ops = part.ops
    ent = np.arange(ops.indptr[i], ops.indptr[i + 1])
    d = X[ops.indices[ent]] - X[i]
    h = 1.0 / 6.0
    keep = (np.abs(d[:, 0]) < 1e-9) | (np.linalg.norm(d - h, axis=1) < 1e-9)
    part.break_entries(ent[~keep])
    return part, i


def test_a_damaged_particle_with_an_ill_conditioned_moment_matrix_becomes_free(monkeypatch):
    """κ₁ > COND_FREE frees a particle that lost bonds (its gradients would be amplified ~κ₁: the
    kick measured at site II, see rk.COND_FREE); the construction limit COND_MAX alone keeps it."""
    from spgfem.spg import rk

    monkeypatch.setattr(rk, "COND_FREE", rk.COND_MAX)   # the rule before 2026-12-18
    part, i = _one_sided(1.44)
    kappa = float(part.ops.cond[i])
    assert part.free[i] == 0 and 1.0e3 < kappa < rk.COND_MAX
    monkeypatch.setattr(rk, "COND_FREE", 2.0 * kappa)
    part, i = _one_sided(1.44)
    assert part.free[i] == 0
    monkeypatch.setattr(rk, "COND_FREE", 0.5 * kappa)
    part, i = _one_sided(1.44)
    assert part.free[i] == 1 and part.free.sum() == 1


def test_an_intact_particle_is_not_freed_by_conditioning_below_the_construction_limit():
    from spgfem.spg import rk

    X, part, st = make(SPGOptions(stretch=1.5))
    i, j = 40, 100
    ops = part.ops
    e = np.arange(ops.indptr[j], ops.indptr[j + 1])
    part.break_entries(e[ops.indices[e] != j][:1])         # j loses one bond
    ops.cond[[i, j]] = 10 * rk.COND_FREE
    part._free_cascade(np.array([i, j]))
    assert part.free[i] == 0 and part.free[j] == 1


def test_a_collapsed_particle_becomes_free_and_the_others_still_reproduce():
    """volume_fail (SPGPart.check_volumes): the volume det F·V⁰ of the last force evaluation is
    compared with the initial one — V⁰ carries the compression of earlier reference intervals, so
    a particle squeezed over several of them fails too. Only that particle is freed; its stress is
    zeroed, nobody sees it, the others' rebuilt rows still reproduce linear fields."""
    X, part, st = make(SPGOptions(volume_fail=0.1))
    i = 86                                         # interior particle of the 6³ lattice
    part.V0[i] = 0.099 * part.V_init[i]            # compressed earlier, J = 1 now
    part.V0[i + 1] = 0.101 * part.V_init[i + 1]    # just above the limit
    f = np.zeros_like(X)
    part.add_forces(st, f)
    part.stress[i] = 1.0e5
    part._row_changed[:] = 0
    part.post_step(st)
    assert part.free[i] == 1 and part.free.sum() == 1 and part.volume_failed == 1
    assert np.all(part.stress[i] == 0.0) and part.history()["volume_failed_particles"] == 1.0
    assert part.W[i] == 0.0 and np.array_equal(part.F_prev[i], np.eye(3).ravel()) and part.Jdet[i] == 1.0
    ops = part.ops
    assert part._row_changed[ops.indices[ops.indptr[i]:ops.indptr[i + 1]]].all()   # rows flagged for the steps
    S = part.matrices()[0]
    assert np.abs(S[:, [i]].toarray()[np.arange(part.n) != i]).max() == 0.0
    assert_rows_reproduce(part, np.flatnonzero(part.free == 0), X)
    # restored from its state, the count and the free flag survive
    X2, other, _ = make(SPGOptions(volume_fail=0.1))
    other.load_state_dict(part.state_dict())
    assert other.volume_failed == 1 and other.free[i] == 1


@pytest.mark.parametrize("scale, freed", [(0.5, 0), (0.45, 216)])
def test_volume_fail_threshold_under_uniform_compression(scale, freed):
    """A homogeneous compression x = c + s (X − c) gives det F = s³ at every particle (linear
    fields are reproduced): with volume_fail = 0.1, s = 0.5 (J 0.125) frees nobody, s = 0.45
    (J 0.091) frees all; volume_fail = 0 (the SPGOptions default) switches the rule off."""
    X, part, st = make(SPGOptions(volume_fail=0.1))
    st.u[:] = (scale - 1.0) * (X - X.mean(axis=0))
    part.add_forces(st, np.zeros_like(X))
    assert np.allclose(part.Jdet, scale ** 3, rtol=1e-9)
    part.post_step(st)
    assert int(part.free.sum()) == freed == part.volume_failed
    X, off, st = make(SPGOptions())                # the SPGOptions default: off
    st.u[:] = (scale - 1.0) * (X - X.mean(axis=0))
    off.add_forces(st, np.zeros_like(X))
    off.post_step(st)
    assert off.free.sum() == 0


# ----------------------------------------------------------------------------- point steps
def test_point_frequency_bounds_the_single_point_stiffness():
    """ω_N² = (1 + η) C V⁰_N Σ_J |∇Ψ_J(X_N)|²/m_J bounds the largest eigenvalue of M⁻¹ k_N, k_N the
    elastic stiffness V⁰_N B_Nᵀ D B_N of integration point N alone (λ, μ of the card), within the
    factor (1 + η); the bound is reached by a rank-one (scalar) field."""
    X, part, st = make(SPGOptions(), card={"model": "elastic", "RO": 1800.0, "E": 1.0e7, "PR": 0.25})
    rng = np.random.default_rng(2)
    mass = part.rho * part.V_init * rng.uniform(0.5, 2.0, part.n)
    omega = part.point_frequencies(mass)
    E, nu = 1.0e7, 0.25
    lam, mu = E * nu / ((1 + nu) * (1 - 2 * nu)), E / (2 * (1 + nu))
    assert np.isclose(part.C, lam + 2 * mu)
    S, Gx, Gy, Gz = part.matrices()
    for N in (0, 43, 86, 129):
        cols = Gx[N].indices
        g = np.stack([Gx[N, cols].toarray().ravel(), Gy[N, cols].toarray().ravel(), Gz[N, cols].toarray().ravel()], 1)
        nJ = cols.size
        k = np.zeros((3 * nJ, 3 * nJ))
        for a in range(nJ):
            for b in range(nJ):
                blk = lam * np.outer(g[a], g[b]) + mu * (np.dot(g[a], g[b]) * np.eye(3) + np.outer(g[b], g[a]))
                k[3 * a:3 * a + 3, 3 * b:3 * b + 3] = part.V0[N] * blk
        minv = np.repeat(1.0 / np.sqrt(mass[cols]), 3)
        w2 = np.linalg.eigvalsh(minv[:, None] * k * minv[None, :]).max()
        w2_bound = omega[N] ** 2 / (1.0 + part.options.stabilization_eta)
        assert w2 <= w2_bound * (1 + 1e-12) and w2 >= 0.3 * w2_bound
        scalar = part.V0[N] * part.C * (g ** 2).sum(1) / mass[cols]
        assert np.isclose(scalar.sum(), w2_bound)


def test_raise_point_steps_lifts_the_light_particle_and_its_points_only():
    """A particle with 1/1000 of its mass: its own indicator ω_J and those of the points around it
    exceed the limit; afterwards every indicator is at most the target, only that particle and
    particles of its points gained mass, and nothing is checked again until a row changes."""
    X, part, st = make(SPGOptions())
    mass = part.rho * part.V_init.copy()
    j = 86
    w_point, w_diag = part.point_frequencies(mass), part.particle_frequencies(mass)
    limit = 2.0 / (1.2 * max(w_point.max(), w_diag.max()))    # every indicator of the uniform lattice passes
    mass[j] *= 1e-3
    before = mass.copy()
    ids, dm = part.raise_point_steps(mass, limit, 1.1 * limit)
    w_target = 2.0 / (1.1 * limit)
    assert part.point_frequencies(mass).max() <= w_target * (1 + 1e-9)
    assert part.particle_frequencies(mass).max() <= w_target * (1 + 1e-9)
    assert np.array_equal(np.flatnonzero(mass != before), ids) and np.allclose(mass[ids] - before[ids], dm)
    ops = part.ops
    near = ops.indices[ops.indptr[j]:ops.indptr[j + 1]]
    assert j in ids and np.isin(ids, near).all() and part.particles_raised >= 1
    assert not part._row_changed.any() and not part._any_row_changed
    assert part.raise_point_steps(mass, limit, 1.1 * limit) is None   # no row changed since
    e = np.arange(ops.indptr[j], ops.indptr[j + 1])
    part.break_entries(e[ops.indices[e] != j][:1])                     # rows change: checked again
    assert part._any_row_changed
    part.raise_point_steps(mass, limit, 1.1 * limit)
    assert not part._any_row_changed and part.point_frequencies(mass).max() <= w_target * (1 + 1e-9)


@pytest.mark.parametrize("dynamic", [False, True])
def test_dynamic_point_mass_keeps_an_explicit_run_with_a_light_particle_stable(dynamic):
    """Every particle but one carries 999 times its mass as added mass and the run takes the step of
    the heavy lattice: the light particle's integration points are then ~30 times too fast. Without
    the point rule the explicit run diverges; with it (DynamicMassScaling, SPG part only) the
    masses of the light particle's points are raised at the first step, the run stays bounded and
    its energy balances."""
    from spgfem.integrator import Simulation, new_state
    from spgfem.mass_scaling import DynamicMassScaling

    X, cells = lattice_hex_mesh(6, 6, 6, 1.0, 1.0, 1.0)
    part = SPGPart(X, np.arange(X.shape[0]), cells, "hexahedron", CARD, SPGOptions())
    light = 86
    added = 999.0 * part.rho * part.V_init
    added[light] = 0.0
    target = part.stable_dt() * np.sqrt(1000.0) / 0.9
    dyn = DynamicMassScaling(target, [], spg_parts=[part]) if dynamic else None
    st = new_state(X)
    st.v[:] = np.random.default_rng(0).normal(0.0, 1e-3, X.shape)
    sim = Simulation(st, [part], dt=0.9 * target, allow_unstable_dt=True, added_mass=added, dynamic_mass=dyn)
    from spgfem.errors import SimulationError

    try:
        sim.run(n_steps=300)
        vmax = np.abs(st.v).max()
    except SimulationError:                    # the integrator's non-finite check: diverged
        assert not dynamic
        vmax = np.inf
    if dynamic:
        assert vmax < 1e-2 and dyn.spg_events == 1 and dyn.summary()["dynamic_spg_particles"] >= 1
        assert st.mass[light] > 10.0 * part.rho * part.V_init[light]
        assert sim.energies.balance_error() < 1e-6
    else:
        assert not np.isfinite(vmax) or vmax > 1.0


def test_point_mass_fill_reaches_the_target_exactly_and_leaves_small_terms():
    """The water filling ends at ω_N = ω_target to round-off; only particles whose term exceeded the
    level τ gain mass."""
    from spgfem.spg import kernels

    X, part, st = make(SPGOptions())
    ops = part.ops
    mass = part.rho * part.V_init.copy()
    N = 86
    w0 = part.point_frequencies(mass)[N]
    before = mass.copy()
    added = np.zeros_like(mass)
    kernels.point_mass_fill_kernel(np.array([N]), 0.5 * w0, ops.sptr, ops.sind, ops.SGr, part.V0,
                                   part.indicator_modulus, part.node_ids, mass, added)
    assert abs(part.point_frequencies(mass)[N] / (0.5 * w0) - 1.0) < 1e-12
    row = ops.indices[ops.indptr[N]:ops.indptr[N + 1]]
    G = ops.full_values()[ops.indptr[N]:ops.indptr[N + 1], 1:]
    g2 = (G ** 2).sum(axis=1)
    grown = mass[row] > before[row]
    tau = g2[grown] / mass[row][grown]
    assert np.allclose(tau, tau[0], rtol=1e-12)                       # capped terms sit at one level
    assert np.all(g2[~grown] / before[row][~grown] <= tau[0] * (1 + 1e-12))
    assert np.array_equal(np.flatnonzero(mass != before), np.sort(row[grown]))
    assert np.allclose(added[row[grown]], mass[row[grown]] - before[row[grown]])


def test_raise_point_steps_uses_global_node_ids():
    """A part whose nodes are not the first of the model: masses are read and raised at the global
    ids (node_ids), the other nodes' masses stay, and the result is that of the same part alone."""
    X, cells = lattice_hex_mesh(6, 6, 6, 1.0, 1.0, 1.0)
    off = 7
    Xg = np.vstack([np.full((off, 3), 5.0), X])
    alone = SPGPart(X, np.arange(X.shape[0]), cells, "hexahedron", CARD, SPGOptions())
    shifted = SPGPart(Xg, np.arange(X.shape[0]) + off, cells + off, "hexahedron", CARD, SPGOptions())
    m = alone.rho * alone.V_init.copy()
    m[86] *= 1e-3
    mg = np.concatenate([np.full(off, 3.0), m])
    w = max(alone.point_frequencies(alone.rho * alone.V_init).max(), alone.particle_frequencies(alone.rho * alone.V_init).max())
    limit = 2.0 / (1.2 * w)
    ids_a, dm_a = alone.raise_point_steps(m, limit, 1.1 * limit)
    ids_g, dm_g = shifted.raise_point_steps(mg, limit, 1.1 * limit)
    assert np.array_equal(ids_g, ids_a + off) and np.allclose(dm_g, dm_a, rtol=1e-12)
    assert np.all(mg[:off] == 3.0) and np.allclose(mg[off:], m, rtol=1e-12)
