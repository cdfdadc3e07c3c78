"""Visibility criterion for rigid tools that cut through an SPG part (our option, not LS-DYNA's).

A neighbour entry (N, J) of the operator pattern is *occluded* when the straight segment between the
particles' reference positions X_N, X_J passes through a rigid tool: φ(p) < 0 for some p on the
segment, φ the tool's signed distance field in its body frame (:mod:`spgfem.contact.sdf`). Occluded
entries are dead in the pattern built at that time (the RK rows are built without them, exactly as
for a broken bond); unlike broken bonds they are not permanent — each reference update tests the
geometry again. This is the visibility criterion of meshfree crack modelling (Belytschko, Krongauz,
Fleming, Organ & Liu 1996), with the tool as the opaque surface: the soil on the two faces of a
blade does not interact through the blade.

Why (measured, see ``ShearConfig.tool_visibility``): without it, at each reference update the
neighbour search reconnects the particles on the two faces of the 5 mm blade (support half-widths of 8–18 mm),
so the soil the blade parts is coupled across the steel.

The test marches along the segment by sphere tracing — each step advances by the current φ (a lower
bound of the distance to the surface), at least ``min_step`` — and stops at the first φ < 0. A
point outside the SDF grid is outside the tool (φ = FAR). The test is symmetric in (N, J) (the same
segment is marched from either end; sphere tracing from N and from J visits different points, so
``min_step`` must be below the tool's thinnest feature for the two answers to agree — the caller
makes the result symmetric with :func:`symmetrise_dead_kernel`).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from spgfem.contact.sdf import FAR, sdf_point


@njit(cache=True)
def _segment_blocked(a, b, origin, upper, spacing, values, grad, min_step, nb):
    """True when the body-frame segment a → b meets φ < 0: clipped to the grid box (outside it
    φ > 0), then sphere-traced from a with steps max(φ, min_step)."""
    t0 = 0.0
    t1 = 1.0
    for k in range(3):
        d = b[k] - a[k]
        if d == 0.0:
            if a[k] < origin[k] or a[k] > upper[k]:
                return False
            continue
        ta = (origin[k] - a[k]) / d
        tb = (upper[k] - a[k]) / d
        if ta > tb:
            ta, tb = tb, ta
        t0 = max(t0, ta)
        t1 = min(t1, tb)
        if t0 > t1:
            return False
    L = math.sqrt((b[0] - a[0]) ** 2 + (b[1] - a[1]) ** 2 + (b[2] - a[2]) ** 2)
    if L == 0.0:
        return False
    s = t0 * L
    s_end = t1 * L
    while s <= s_end:
        t = s / L
        phi = sdf_point(a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]), a[2] + t * (b[2] - a[2]),
                        origin, spacing, values, grad, nb)
        if phi < 0.0:
            return True
        if phi >= FAR:  # round-off on the box face
            phi = min_step
        s += max(phi, min_step)
    return False


@njit(parallel=True, cache=True)
def occlude_kernel(indptr, indices, alive, body, rows, origin, upper, spacing, values, grad, min_step, work,
                   per_row):
    """alive[p] = 0 for the alive off-diagonal entries p = (N, J) of the rows ``rows`` whose segment
    passes through the tool (``body`` (n, 3): the particles in the tool's body frame); adds the count
    of each row to ``per_row`` and returns the total. Each row writes its own entries.
    ``work`` (len(rows), 3): scratch per row."""
    total = 0
    for q in prange(rows.shape[0]):
        i = rows[q]
        cnt = 0
        for p in range(indptr[i], indptr[i + 1]):
            j = indices[p]
            if j == i or alive[p] == 0:
                continue
            if _segment_blocked(body[i], body[j], origin, upper, spacing, values, grad, min_step, work[q]):
                alive[p] = 0
                cnt += 1
        per_row[i] += cnt
        total += cnt
    return total


@njit(parallel=True, cache=True)
def symmetrise_dead_kernel(indptr, tpos, alive, rows, per_row):
    """An entry of a row in ``rows`` dies when its transpose is dead; adds the deaths to ``per_row``
    (each row writes its own entries; the transpose of an entry a tested row killed lies in a tested
    row, since both ends of a segment through the tool are within reach of it)."""
    for q in prange(rows.shape[0]):
        i = rows[q]
        cnt = 0
        for p in range(indptr[i], indptr[i + 1]):
            if alive[p] != 0 and alive[tpos[p]] == 0:
                alive[p] = 0
                cnt += 1
        per_row[i] += cnt


def occlude(ops, tool, t: float, min_step: float | None = None) -> np.ndarray:
    """Kill the entries of ``ops`` (an :class:`~spgfem.spg.operators.SPGOperators`) whose segment
    between the positions the pattern was built on (``ops.X``) passes through ``tool`` (a
    :class:`~spgfem.contact.rigid.RigidTool`: ``sdf``, ``p0``, ``pose(t)``) at time ``t``; returns
    the number of entries it killed in each row (int64, length ``ops.n``).

    A particle whose centre lies inside the tool (a contact penetration deeper than its SST/2, or
    point contact) is lifted to ``min_step`` outside the surface along the SDF normal before its
    segments are traced: it lies on the face it touches, and only its segments to the other side
    of the tool are cut. (Traced from inside, every segment of such a particle would be cut and the
    particle freed for good by the free cascade — found in review, 2026-12-23.)

    Only the rows of particles within one support diagonal of the SDF grid box are tested (a
    segment that meets the tool has both ends there); the dead set is made symmetric.
    ``min_step`` (m, > 0) defaults to half the SDF grid step: a sliver of the tool thinner than it
    may be stepped over (measured on the blade's SDF: the deepest missed penetration of 1 M random
    segments around its edge was 64 µm)."""
    R, c = tool.pose(t)
    s = tool.sdf
    if min_step is None:
        min_step = 0.5 * float(s.spacing.min())
    if not (min_step > 0.0 and math.isfinite(min_step)):
        raise ValueError(f"visibility: min_step = {min_step!r} must be in (0, inf) m")
    per_row = np.zeros(ops.n, dtype=np.int64)
    body = np.ascontiguousarray((ops.X - c) @ R + tool.p0)
    reach = float(np.sqrt((ops.a ** 2).sum(axis=1)).max())
    lo = s.origin - reach
    hi = s.upper + reach
    rows = np.flatnonzero(np.all((body >= lo) & (body <= hi), axis=1)).astype(np.int64)
    if rows.size == 0:
        return per_row
    phi, nrm = s.query(body[rows])
    inside = phi < 0.0
    if inside.any():
        k = rows[inside]
        body[k] += (min_step - phi[inside])[:, None] * nrm[inside]
    work = np.empty((rows.size, 3))
    killed = occlude_kernel(ops.indptr, ops.indices, ops.alive, body, rows, s.origin,
                            np.ascontiguousarray(s.upper), s.spacing, s.values, s.grad,
                            float(min_step), work, per_row)
    if killed:
        symmetrise_dead_kernel(ops.indptr, ops.tpos, ops.alive, rows, per_row)
    return per_row
