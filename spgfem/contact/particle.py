"""Particle–particle penalty contact (LS-DYNA SPG inter-part contact and ISC self-contact).

Every particle I of a contact group is a sphere of radius r_I = ½ V_I^{1/3} (V_I its volume, m³).
Two particles of DIFFERENT groups, or of the same group when that group has ``self_contact`` and the
pair is not (or no longer) bonded, interact when they overlap:

    δ = r_I + r_J − |x_I − x_J| > 0,     n = (x_I − x_J)/|x_I − x_J|   (force on I along +n)
    k_IJ = α · min(E_I, E_J) · (r_I + r_J)          α = ``stiffness_factor`` ∈ [0.01, 0.1] (spec)

(a cube of side ℓ = r_I + r_J compressed by δ carries E ℓ δ, so α scales the material's own
stiffness; E of the softer part). Normal force, VDC damping with the reduced mass
m = m_I m_J/(m_I + m_J), and Coulomb friction μ = FD + (FS − FD)e^{−DC|v_t|} with the elastic
predictor / return on the cone: :func:`spgfem.contact.friction.penalty_friction` (f on I, −f on J).

Search: a cell list (cells of size 2 r_max + margin) built in numba every ``rebuild_every`` steps, or
earlier when a particle has moved more than half the ``margin`` since the last build; it stores the
candidate pairs with |x_I − x_J| < r_I + r_J + margin. Tangential spring states are carried across
rebuilds by pair key. Bonded pairs: ``bonded`` of a group is a sorted int64 array of pair keys
min(I, J)·n_nodes + max(I, J) in GLOBAL ids, or a callable returning it (called at every rebuild,
e.g. :func:`spg_bonded_keys` of an SPG part, so that broken bonds start to contact).
Energy kind "contact".

Known behaviour (measured): sphere contact between particle lattices is geometrically ROUGH. A
40 mm SPG cube (h = 10 mm, elastic 10 MPa) sliding down a fixed SPG slab at 30° through this
contact (α = 0.1, spheres ½V^{1/3}: the spheres of facing lattice sites touch, so a sliding
particle rises over one sphere and drops between two) accelerates at 2.17 m/s² with μ = 0 and
VDC = 0 (energy balance 8e-16: the lost energy goes into the block's vibration), 2.13 with
VDC = 20 %, 1.68 with μ = 0.3 — against g sin α = 4.90 and g(sin α − 0.3 cos α) = 2.36 for a
smooth interface: an apparent friction coefficient of about 0.32 from the lattice alone. Contact
spheres much smaller than the spacing make it worse (a sphere can drop between the spheres of the
facing surface). Use :class:`RigidTool` (smooth SDF) where the interface is meant to be smooth.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
from numba import njit, prange

from spgfem.errors import UserError
from spgfem.providers import ForceProvider, State
from spgfem.setops import unique_sorted

from .friction import penalty_friction


@dataclass
class ParticleGroup:
    """Particles of one part: global ``node_ids``, ``volume`` V_I (m³, scalar or per node), Young's
    modulus E (Pa) of the part's material; ``self_contact`` (ISC) with ``bonded`` pair keys (array
    or callable) telling which pairs are still bonded (never contact)."""

    name: str
    node_ids: np.ndarray
    volume: float | np.ndarray
    youngs_modulus: float
    self_contact: bool = False
    bonded: np.ndarray | Callable[[], np.ndarray] | None = None


def spg_bonded_keys(part, n_nodes: int) -> Callable[[], np.ndarray]:
    """Callable giving the sorted global pair keys of the alive bonds of an SPG part (its current
    neighbour pattern minus broken bonds)."""

    def keys():
        ops = part.ops
        rows = ops.row_of()
        cols = ops.indices.astype(np.int64)
        ok = (ops.alive != 0) & (rows != cols)
        gi = part.node_ids[rows[ok]]
        gj = part.node_ids[cols[ok]]
        return unique_sorted(np.minimum(gi, gj) * n_nodes + np.maximum(gi, gj))

    return keys


def group_from_spg(part, n_nodes: int, self_contact: bool = False, name: str | None = None) -> ParticleGroup:
    """Particle group of an SPG part: V = initial particle volumes, E from its K and G."""
    K, G = float(part.K_bulk), float(part.G_shear)
    E = 9 * K * G / (3 * K + G)
    return ParticleGroup(name or part.name, part.node_ids, part.V_init, E, self_contact,
                         spg_bonded_keys(part, n_nodes) if self_contact else None)


@njit(cache=True)
def _is_bonded(keys, key):
    n = keys.shape[0]
    if n == 0:
        return False
    lo = 0
    hi = n
    while lo < hi:
        mid = (lo + hi) >> 1
        if keys[mid] < key:
            lo = mid + 1
        else:
            hi = mid
    return lo < n and keys[lo] == key


@njit(cache=True)
def _cell_of(x, lo, inv, dims):
    cx = min(max(int((x[0] - lo[0]) * inv), 0), dims[0] - 1)
    cy = min(max(int((x[1] - lo[1]) * inv), 0), dims[1] - 1)
    cz = min(max(int((x[2] - lo[2]) * inv), 0), dims[2] - 1)
    return cx, cy, cz


@njit(cache=True)
def build_cells(x, lo, inv, dims):
    """Counting sort of the particles into cells: (cell_start (n_cells + 1), order)."""
    n = x.shape[0]
    ncell = dims[0] * dims[1] * dims[2]
    count = np.zeros(ncell + 1, dtype=np.int64)
    cid = np.empty(n, dtype=np.int64)
    for i in range(n):
        cx, cy, cz = _cell_of(x[i], lo, inv, dims)
        c = (cz * dims[1] + cy) * dims[0] + cx
        cid[i] = c
        count[c + 1] += 1
    for c in range(ncell):
        count[c + 1] += count[c]
    fill = count[:-1].copy()
    order = np.empty(n, dtype=np.int64)
    for i in range(n):
        c = cid[i]
        order[fill[c]] = i
        fill[c] += 1
    return count, order


@njit(parallel=True, cache=True)
def candidate_pairs(x, r, grp, gid, selfc, bonded, n_nodes, start, order, lo, inv, dims, margin, count_only, rowptr,
                    pi, pj):
    """Pairs (a < b, local indices) with |x_a − x_b| < r_a + r_b + margin that may contact.
    Pass 1 (count_only) writes counts into rowptr[a + 1]; pass 2 fills pi, pj from rowptr."""
    n = x.shape[0]
    for a in prange(n):
        cx, cy, cz = _cell_of(x[a], lo, inv, dims)
        cnt = 0
        pos = 0 if count_only else rowptr[a]
        for dz in range(-1, 2):
            z = cz + dz
            if z < 0 or z >= dims[2]:
                continue
            for dy in range(-1, 2):
                y = cy + dy
                if y < 0 or y >= dims[1]:
                    continue
                for dx in range(-1, 2):
                    xx = cx + dx
                    if xx < 0 or xx >= dims[0]:
                        continue
                    c = (z * dims[1] + y) * dims[0] + xx
                    for p in range(start[c], start[c + 1]):
                        b = order[p]
                        if b <= a:
                            continue
                        if grp[a] == grp[b]:
                            if selfc[grp[a]] == 0:
                                continue
                            ga = gid[a]
                            gb = gid[b]
                            key = min(ga, gb) * n_nodes + max(ga, gb)
                            if _is_bonded(bonded, key):
                                continue
                        d0 = x[a, 0] - x[b, 0]
                        d1 = x[a, 1] - x[b, 1]
                        d2 = x[a, 2] - x[b, 2]
                        lim = r[a] + r[b] + margin
                        if d0 * d0 + d1 * d1 + d2 * d2 < lim * lim:
                            if count_only:
                                cnt += 1
                            else:
                                pi[pos] = a
                                pj[pos] = b
                                pos += 1
        if count_only:
            rowptr[a + 1] = cnt


@njit(cache=True)
def gather_positions(ids, X, u, out):
    for q in range(ids.shape[0]):
        i = ids[q]
        for k in range(3):
            out[q, k] = X[i, k] + u[i, k]


@njit(cache=True)
def max_move_sq(ids, X, u, x_build):
    m = 0.0
    for q in range(ids.shape[0]):
        i = ids[q]
        s = 0.0
        for k in range(3):
            d = X[i, k] + u[i, k] - x_build[q, k]
            s += d * d
        if s > m:
            m = s
    return m


@njit(parallel=True, cache=True)
def pair_force_kernel(pi, pj, ids, X, u, v, r, E, mass, grp, coef, alpha, dt, ft, fp, active):
    """Force on particle pi of each candidate pair (fp), −fp on pj; ft tangential states."""
    for p in prange(pi.shape[0]):
        a = pi[p]
        b = pj[p]
        ia = ids[a]
        ib = ids[b]
        d0 = X[ia, 0] + u[ia, 0] - X[ib, 0] - u[ib, 0]
        d1 = X[ia, 1] + u[ia, 1] - X[ib, 1] - u[ib, 1]
        d2 = X[ia, 2] + u[ia, 2] - X[ib, 2] - u[ib, 2]
        dist = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        delta = r[a] + r[b] - dist
        if delta <= 0.0 or dist == 0.0:
            active[p] = 0
            ft[p, 0] = 0.0
            ft[p, 1] = 0.0
            ft[p, 2] = 0.0
            fp[p, 0] = 0.0
            fp[p, 1] = 0.0
            fp[p, 2] = 0.0
            continue
        active[p] = 1
        k = alpha * min(E[a], E[b]) * (r[a] + r[b])
        ma = mass[ia]
        mb = mass[ib]
        mr = ma * mb / (ma + mb)
        c = coef[grp[a], grp[b], 3] / 100.0 * 2.0 * math.sqrt(k * mr)
        penalty_friction(delta, d0 / dist, d1 / dist, d2 / dist, v[ia, 0] - v[ib, 0], v[ia, 1] - v[ib, 1],
                         v[ia, 2] - v[ib, 2], k, c, coef[grp[a], grp[b], 0], coef[grp[a], grp[b], 1],
                         coef[grp[a], grp[b], 2], dt, ft[p], fp[p])


@njit(cache=True)
def scatter_pairs(pi, pj, ids, fp, f):
    for p in range(pi.shape[0]):
        a = ids[pi[p]]
        b = ids[pj[p]]
        for k in range(3):
            f[a, k] += fp[p, k]
            f[b, k] -= fp[p, k]


class ParticleContact(ForceProvider):
    """Penalty contact between particle groups and broken-bond self-contact (module docstring).

    groups : list of :class:`ParticleGroup` (node ids disjoint); stiffness_factor α ∈ [0.01, 0.1];
    fs, fd, dc, vdc : default friction / damping coefficients; ``pair_coefficients``:
    {(group_a, group_b): dict(fs=, fd=, dc=, vdc=)} per pair of group names (symmetric);
    rebuild_every : steps between neighbour searches; margin : search margin (m, default ½ r_min).
    """

    energy_kind = "contact"
    forces_on_own_nodes = True   # add_forces writes rows of nodes() only

    def __init__(self, groups, stiffness_factor: float = 0.05, fs: float = 0.0, fd: float | None = None,
                 dc: float = 0.0, vdc: float = 0.0, pair_coefficients: dict | None = None,
                 rebuild_every: int = 10, margin: float | None = None, name: str = "particle_contact"):
        if isinstance(groups, ParticleGroup):
            groups = [groups]
        if not groups:
            raise UserError(f"{name}: no particle groups")
        if not (0.01 <= stiffness_factor <= 0.1):
            raise UserError(f"{name}: stiffness_factor = {stiffness_factor!r} is outside the allowed range "
                            "[0.01, 0.1] (× E of the softer part)")
        if rebuild_every < 1:
            raise UserError(f"{name}: rebuild_every = {rebuild_every!r} must be ≥ 1")
        self.name = name
        self.alpha = float(stiffness_factor)
        self.rebuild_every = int(rebuild_every)
        self.groups = list(groups)
        names = [g.name for g in groups]
        if len(set(names)) != len(names):
            raise UserError(f"{name}: duplicate group names {names}")
        ids, V, E, grp = [], [], [], []
        for j, g in enumerate(groups):
            gi = np.asarray(g.node_ids, np.int64).ravel()
            if gi.size == 0:
                raise UserError(f"{name}: group {g.name!r} has no particles")
            gv = np.broadcast_to(np.asarray(g.volume, float), gi.shape).copy()
            if not np.all(gv > 0) or not np.all(np.isfinite(gv)):
                raise UserError(f"{name}: group {g.name!r}: volume min = {gv.min():g} m^3 must be in (0, inf)")
            if not (g.youngs_modulus > 0 and math.isfinite(g.youngs_modulus)):
                raise UserError(f"{name}: group {g.name!r}: youngs_modulus = {g.youngs_modulus!r} must be in (0, inf) Pa")
            ids.append(gi)
            V.append(gv)
            E.append(np.full(gi.size, float(g.youngs_modulus)))
            grp.append(np.full(gi.size, j, np.int64))
        self.ids = np.ascontiguousarray(np.concatenate(ids))
        if np.unique(self.ids).size != self.ids.size:
            raise UserError(f"{name}: a particle belongs to two groups (node ids must be disjoint)")
        self.r = np.ascontiguousarray(0.5 * np.concatenate(V) ** (1.0 / 3.0))
        self.E = np.ascontiguousarray(np.concatenate(E))
        self.grp = np.ascontiguousarray(np.concatenate(grp))
        self.selfc = np.array([1 if g.self_contact else 0 for g in groups], np.int64)
        ng = len(groups)
        base = {"fs": fs, "fd": fs if fd is None else fd, "dc": dc, "vdc": vdc}
        self.coef = np.zeros((ng, ng, 4))
        self.coef[:, :] = [base["fs"], base["fd"], base["dc"], base["vdc"]]
        for key, val in (pair_coefficients or {}).items():
            a, b = key
            if a not in names or b not in names:
                raise UserError(f"{name}: pair_coefficients key {key!r} names an unknown group (groups: {names})")
            c = dict(base, **val)
            if "fd" not in val:
                c["fd"] = c["fs"]
            unknown = set(val) - set(base)
            if unknown:
                raise UserError(f"{name}: pair_coefficients {key!r}: unknown field(s) {sorted(unknown)}")
            row = [c["fs"], c["fd"], c["dc"], c["vdc"]]
            self.coef[names.index(a), names.index(b)] = row
            self.coef[names.index(b), names.index(a)] = row
        for j, (fname, lo, hi) in enumerate((("FS", 0, 10), ("FD", 0, 10), ("DC", 0, 1e6), ("VDC", 0, 100))):
            bad = (self.coef[:, :, j] < lo) | (self.coef[:, :, j] > hi)
            if bad.any():
                raise UserError(f"{name}: {fname} = {self.coef[:, :, j][bad][0]!r} is outside the allowed "
                                f"range [{lo:g}, {hi:g}]")
        self.margin = 0.5 * float(self.r.min()) if margin is None else float(margin)
        if not (self.margin > 0):
            raise UserError(f"{name}: margin = {margin!r} must be > 0 (m)")
        n = self.ids.size
        self.x = np.zeros((n, 3))
        self.x_build = np.zeros((n, 3))
        self.pi = np.empty(0, np.int64)
        self.pj = np.empty(0, np.int64)
        self.ft = np.zeros((0, 3))
        self.fp = np.zeros((0, 3))
        self.active = np.zeros(0, np.uint8)
        self.n_nodes = 0
        self.builds = 0
        self._since = 0
        self._mass = None

    # ------------------------------------------------------------------ search
    def _bonded_keys(self) -> np.ndarray:
        keys = []
        for g in self.groups:
            if g.self_contact and g.bonded is not None:
                k = g.bonded() if callable(g.bonded) else g.bonded
                keys.append(np.asarray(k, np.int64).ravel())
        return unique_sorted(np.concatenate(keys)) if keys else np.empty(0, np.int64)

    def rebuild(self, state: State) -> None:
        """Neighbour search on the current positions; carries the tangential states by pair key."""
        gather_positions(self.ids, state.X, state.u, self.x)
        x = self.x
        lo = x.min(axis=0) - 1e-12
        hi = x.max(axis=0) + 1e-12
        size = 2.0 * float(self.r.max()) + self.margin
        dims = np.maximum(np.ceil((hi - lo) / size).astype(np.int64), 1)
        while int(np.prod(dims)) > 8 * x.shape[0] + 64:  # very sparse sets: coarser cells
            size *= 2.0
            dims = np.maximum(np.ceil((hi - lo) / size).astype(np.int64), 1)
        inv = 1.0 / size
        start, order = build_cells(x, lo, inv, dims)
        bonded = self._bonded_keys()
        rowptr = np.zeros(x.shape[0] + 1, np.int64)
        dummy = np.empty(0, np.int64)
        args = (x, self.r, self.grp, self.ids, self.selfc, bonded, np.int64(self.n_nodes), start, order, lo,
                inv, dims, self.margin)
        candidate_pairs(*args, True, rowptr, dummy, dummy)
        np.cumsum(rowptr, out=rowptr)
        m = int(rowptr[-1])
        pi = np.empty(m, np.int64)
        pj = np.empty(m, np.int64)
        candidate_pairs(*args, False, rowptr, pi, pj)
        ft = np.zeros((m, 3))
        if self.pi.size and m:
            nn = self.n_nodes
            old = self.ids[self.pi] * nn + self.ids[self.pj]
            new = self.ids[pi] * nn + self.ids[pj]
            srt = np.argsort(old)
            pos = np.clip(np.searchsorted(old[srt], new), 0, old.size - 1)
            hit = old[srt][pos] == new
            ft[hit] = self.ft[srt[pos[hit]]]
        self.pi, self.pj, self.ft = pi, pj, ft
        self.fp = np.zeros((m, 3))
        self.active = np.zeros(m, np.uint8)
        self.x_build[:] = x
        self.builds += 1
        self._since = 0

    def brute_force_pairs(self, state: State) -> set[tuple[int, int]]:
        """Reference search O(n²) (tests): the same candidate pairs as :meth:`rebuild` (global ids)."""
        gather_positions(self.ids, state.X, state.u, self.x)
        bonded = set(self._bonded_keys().tolist())
        out = set()
        n = self.ids.size
        for a in range(n):
            d = np.linalg.norm(self.x[a + 1:] - self.x[a], axis=1)
            for b in np.flatnonzero(d < self.r[a] + self.r[a + 1:] + self.margin) + a + 1:
                if self.grp[a] == self.grp[b]:
                    if not self.selfc[self.grp[a]]:
                        continue
                    ga, gb = int(self.ids[a]), int(self.ids[b])
                    if min(ga, gb) * self.n_nodes + max(ga, gb) in bonded:
                        continue
                out.add((int(self.ids[a]), int(self.ids[b])))
        return out

    def pairs(self) -> set[tuple[int, int]]:
        return {(int(self.ids[a]), int(self.ids[b])) for a, b in zip(self.pi, self.pj)}

    # ------------------------------------------------------------------ provider
    def nodes(self):
        return self.ids

    def initialize(self, state: State) -> None:
        self.n_nodes = state.n_nodes
        if self.ids.max() >= state.n_nodes:
            raise UserError(f"{self.name}: particle id {int(self.ids.max())} outside the model")
        if np.any(state.mass[self.ids] <= 0):
            bad = int(self.ids[np.flatnonzero(state.mass[self.ids] <= 0)[0]])
            raise UserError(f"{self.name}: particle {bad} has no mass (belongs to no part)")
        self.rebuild(state)

    N_CONTACTS = 6
    """Simultaneous contacts assumed per particle in the time-step bound (a particle facing a
    packed surface touches about 4–9 particles of it; our choice, documented)."""

    def stable_dt(self, state: State) -> float:
        """2√(m_I / (N_c k_I)) over the particles, k_I = α E_I (r_I + r_max) the stiffest pair spring
        of particle I and N_c = :attr:`N_CONTACTS` simultaneous contacts."""
        m = state.mass[self.ids]
        k = self.N_CONTACTS * self.alpha * self.E * (self.r + self.r.max())
        return float(2.0 * np.sqrt(m / k).min())

    def add_forces(self, state: State, f: np.ndarray) -> None:
        if self._since >= self.rebuild_every or \
                max_move_sq(self.ids, state.X, state.u, self.x_build) > (0.5 * self.margin) ** 2:
            self.rebuild(state)
        self._since += 1
        pair_force_kernel(self.pi, self.pj, self.ids, state.X, state.u, state.v, self.r, self.E, state.mass,
                          self.grp, self.coef, self.alpha, float(state.dt), self.ft, self.fp, self.active)
        scatter_pairs(self.pi, self.pj, self.ids, self.fp, f)

    def history(self):
        return {"contact_pairs": float(np.count_nonzero(self.active)), "candidate_pairs": float(self.pi.size),
                "searches": float(self.builds)}

    def state_dict(self):
        return {"pi": self.pi.copy(), "pj": self.pj.copy(), "ft": self.ft.copy(), "x_build": self.x_build.copy()}

    def load_state_dict(self, data):
        self.pi = np.array(data["pi"], np.int64)
        self.pj = np.array(data["pj"], np.int64)
        self.ft = np.array(data["ft"], float)
        self.x_build[:] = data["x_build"]
        self.fp = np.zeros((self.pi.size, 3))
        self.active = np.zeros(self.pi.size, np.uint8)
        self._since = 0
