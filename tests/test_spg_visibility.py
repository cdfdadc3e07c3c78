"""Visibility criterion for rigid tools in SPG parts (spgfem.spg.visibility): the entries whose
segment passes through the tool die, symmetrically, the rebuilt rows still reproduce linear fields,
a reference update tests the moved tool again, and a checkpoint restores the same pattern."""
from __future__ import annotations

import numpy as np

from spgfem.contact import ContactGroup, RigidTool
from spgfem.contact.sdf import box_sdf
from spgfem.providers import State
from spgfem.spg import SPGOptions, SPGPart
from spgfem.spg.particles import lattice_hex_mesh

CARD = {"model": "elastic", "RO": 1800.0, "E": 1.0e7, "PR": 0.3}
LOWER = np.array([0.2, 0.535, 0.55])   # a 30 mm plate between the particle planes y = 0.5 and 0.6
UPPER = np.array([0.8, 0.565, 1.3])


def make(velocity=(0.0, 0.0, 0.0), n=11, interval=1000):
    X, cells = lattice_hex_mesh(n, n, n, 1.0, 1.0, 1.0)
    part = SPGPart(X, np.arange(X.shape[0]), cells, "hexahedron", CARD,
                   SPGOptions(kernel_update="updated", update_interval=interval))
    st = State(X=X, u=np.zeros_like(X), v=np.zeros_like(X), mass=np.ones(X.shape[0]), dt=1e-3)
    part.initialize(st)
    tool = RigidTool(box_sdf(LOWER, UPPER, 0.01), [ContactGroup("all", np.arange(X.shape[0]), 1e7,
                                                                np.full(X.shape[0], 1e-3))],
                     velocity=velocity)
    return X, part, st, tool


def clip_length(a, b, lo, hi):
    """Length of the segment a → b inside the box [lo, hi] (Liang–Barsky)."""
    t0, t1 = 0.0, 1.0
    d = b - a
    for k in range(3):
        if d[k] == 0.0:
            if a[k] < lo[k] or a[k] > hi[k]:
                return 0.0
            continue
        ta, tb = sorted(((lo[k] - a[k]) / d[k], (hi[k] - a[k]) / d[k]))
        t0, t1 = max(t0, ta), min(t1, tb)
        if t0 > t1:
            return 0.0
    return (t1 - t0) * float(np.linalg.norm(d))


def entries(part):
    ops = part.ops
    rows = np.repeat(np.arange(ops.n), np.diff(ops.indptr))
    off = rows != ops.indices
    return rows[off], ops.indices[off].astype(np.int64), np.flatnonzero(off)


def test_entries_through_the_tool_die_symmetrically_and_rows_still_reproduce():
    X, part, st, tool = make()
    part.set_occluders([tool])
    ops = part.ops
    assert part.occluded_entries > 0
    assert np.all(ops.alive == ops.alive[ops.tpos])
    rows, cols, ent = entries(part)
    dead = ops.alive[ent] == 0
    inside = np.array([clip_length(X[i], X[j], LOWER, UPPER) for i, j in zip(rows, cols)])
    shrunk = np.array([clip_length(X[i], X[j], LOWER + 0.01, UPPER - 0.01) for i, j in zip(rows, cols)])
    grown = np.array([clip_length(X[i], X[j], LOWER - 0.01, UPPER + 0.01) for i, j in zip(rows, cols)])
    assert np.all(dead[shrunk > 0.0])             # every segment through the plate's core is cut
    assert np.all(grown[dead] > 0.0)              # nothing away from the plate is cut
    assert dead.sum() == part.occluded_entries
    hist = part.history()
    assert hist["occluded_entries"] == part.occluded_entries
    assert part.free.sum() == 0 and hist["broken_bond_fraction"] == 0.0   # occluded is not broken
    part.set_occluders([tool])                        # again: nothing new dies, nothing is recounted
    assert part.occluded_entries == dead.sum() and part.history() == hist
    # segments that cross the plate are exactly the y = 0.5 ↔ 0.6 pairs under it (x, z inside)
    assert np.all(inside[dead] > 0.0)
    live = np.flatnonzero(part.free == 0)
    S, Gx, Gy, Gz = part.matrices()
    one = np.ones(part.n)
    assert np.abs((S @ one)[live] - 1).max() < 1e-12
    for k, G in enumerate((Gx, Gy, Gz)):
        assert np.abs((G @ X)[live] - np.eye(3)[k]).max() < 1e-10
    # the two faces no longer see each other: no entry links y = 0.5 to y = 0.6 under the plate
    under = lambda p: (X[p, 0] > 0.25) & (X[p, 0] < 0.75) & (X[p, 2] > 0.6)
    a = rows[(ops.alive[ent] != 0)]
    b = cols[(ops.alive[ent] != 0)]
    across = under(a) & under(b) & (np.isclose(X[a, 1], 0.5) & np.isclose(X[b, 1], 0.6))
    assert not across.any()


def test_tool_within_reach_that_no_segment_crosses_kills_nothing(monkeypatch):
    from spgfem.spg import visibility

    X, part, st, _ = make()
    up = np.array([0.0, 0.0, 0.47])             # the plate from z = 1.02: within the supports' reach
    tool = RigidTool(box_sdf(LOWER + up, UPPER + up, 0.01), [ContactGroup("all", np.arange(X.shape[0]), 1e7,
                                                                          np.full(X.shape[0], 1e-3))])
    calls = []
    kernel = visibility.occlude_kernel
    monkeypatch.setattr(visibility, "occlude_kernel", lambda *a: calls.append(a[4].size) or kernel(*a))
    nnz_alive = int(np.count_nonzero(part.ops.alive))
    part.set_occluders([tool])
    assert calls and calls[0] > 0, "the rows near the plate were traced"
    assert part.occluded_entries == 0 and int(np.count_nonzero(part.ops.alive)) == nnz_alive


def test_a_particle_inside_the_tool_keeps_its_bonds_on_its_own_side():
    # the plate's lower face 2 mm below the particle plane z = 0.6: those particles penetrate it
    X, part, st, _ = make()
    lo, hi = np.array([0.2, 0.45, 0.598]), np.array([0.8, 0.65, 1.3])
    tool = RigidTool(box_sdf(lo, hi, 0.01), [ContactGroup("all", np.arange(X.shape[0]), 1e7,
                                                          np.full(X.shape[0], 1e-3))])
    part.set_occluders([tool])
    assert part.free.sum() == 0, "a penetrating particle is not cut from everything (and freed)"
    inside = np.flatnonzero(np.all((X > lo) & (X < hi), axis=1) & np.isclose(X[:, 2], 0.6))
    assert inside.size > 0
    rows, cols, ent = entries(part)
    alive = part.ops.alive[ent] != 0
    below = X[cols, 2] < 0.598
    for i in inside:                                  # its bonds to the soil under the plate stay
        sel = (rows == i) & below
        assert sel.any() and alive[sel].all()


def test_rotated_tool_matches_dense_sampling():
    X, part, st, _ = make()
    tool = RigidTool(box_sdf(LOWER, UPPER, 0.01), [ContactGroup("all", np.arange(X.shape[0]), 1e7,
                                                                np.full(X.shape[0], 1e-3))],
                     velocity=(0.0, 0.0, -0.1), angular_velocity=(0.0, 0.0, np.pi / 6),
                     center=(0.5, 0.55, 0.9))
    part._t_pattern = 1.0                             # the plate turned 30° about z and moved down 0.1 m
    part.set_occluders([tool])
    R, c = tool.pose(1.0)
    rows, cols, ent = entries(part)
    tt = np.linspace(0.0, 1.0, 201)
    phi_min = np.empty(rows.size)
    for q, (i, j) in enumerate(zip(rows, cols)):
        pts = X[i] + tt[:, None] * (X[j] - X[i])
        phi_min[q] = tool.sdf.query((pts - c) @ R + tool.p0)[0].min()
    dead = part.ops.alive[ent] == 0
    assert dead.any()
    assert np.all(dead[phi_min < -0.01])              # every segment through the plate's core is cut
    assert np.all(phi_min[dead] < 0.01)               # nothing away from it


def test_lagrangian_pattern_with_an_occluder_is_refused():
    import pytest

    from spgfem.errors import UserError

    X, cells = lattice_hex_mesh(4, 4, 4, 1.0, 1.0, 1.0)
    part = SPGPart(X, np.arange(X.shape[0]), cells, "hexahedron", CARD, SPGOptions(kernel_update="lagrangian"))
    tool = RigidTool(box_sdf(LOWER, UPPER, 0.01), [ContactGroup("all", np.arange(X.shape[0]), 1e7,
                                                                np.full(X.shape[0], 1e-3))])
    with pytest.raises(UserError, match="kernel_update = 'updated'"):
        part.set_occluders([tool])


def test_reference_update_tests_the_moved_tool_and_a_checkpoint_restores_the_pattern():
    # the plate moves down 0.3 m in 1 s; reference update at step 1 (t = 1 s)
    X, part, st, tool = make(velocity=(0.0, 0.0, -0.3), interval=1)
    part.set_occluders([tool])
    dead0 = int(part.ops.alive.size - np.count_nonzero(part.ops.alive))
    st.t = 1.0
    f = np.zeros_like(X)
    part.add_forces(st, f)                            # the positions of the update are those of t = 1 s
    st.t = 1.5                                        # the integrator advances the time before post_step
    part.post_step(st)                                # reference update: the pose of t = 1 s
    dead1 = int(part.ops.alive.size - np.count_nonzero(part.ops.alive))
    assert dead1 > dead0                              # the plate now reaches z = 0.25
    assert dead1 == part.occluded_entries
    R, c = tool.pose(1.0)
    rows, cols, ent = entries(part)
    lo, hi = LOWER + (c - tool.p0), UPPER + (c - tool.p0)
    shrunk = np.array([clip_length(X[i], X[j], lo + 0.01, hi - 0.01) for i, j in zip(rows, cols)])
    assert np.all(part.ops.alive[ent][shrunk > 0.0] == 0)
    # a particle freed after the pattern was built (here: by hand) keeps the run's own counts on restore
    part._make_free(np.array([int(np.flatnonzero(part._occluded_rows)[0])]))
    state = part.state_dict()
    hist = part.history()
    X2, part2, st2, tool2 = make(velocity=(0.0, 0.0, -0.3), interval=1)
    part2.set_occluders([tool2])
    part2.load_state_dict(state)
    assert np.array_equal(part2.ops.alive, part.ops.alive)
    assert np.array_equal(part2.ops.SGr, part.ops.SGr) and np.array_equal(part2.ops.SGc, part.ops.SGc)
    assert part2.history() == hist
    assert np.array_equal(part2.damage(), part.damage())
