"""Rigid tools as force providers: SDF node-to-surface penalty contact with Coulomb friction.

A rigid tool is a closed surface given by its signed distance field φ on a grid in the tool's
BODY frame (:class:`spgfem.contact.sdf.SDFGrid`), moving as a rigid body with a prescribed motion:

  x_world = c(t) + R(t)(p − p₀),   c(t) = p₀ + d(t),   d(t) = ∫₀ᵗ v_c(s) ds,   R(t) = exp(t [ω]×)

p body-frame point, p₀ the tool's reference point (centre of rotation, = c(0)), v_c the translation
velocity (constant, or a piecewise-linear table (t_i, v_i) integrated exactly, held at the last value
after the table), ω a constant angular velocity (rad/s; Rodrigues' formula). A node at x maps to
p = p₀ + Rᵀ(x − c), its gap is g = φ(p) and the world normal n = R ∇φ/|∇φ|; the tool surface
velocity there is v_tool = v_c + ω × (x − c).

Penalty (LS-DYNA *CONTACT, SOFT = 1, SLSFAC = 0.1, SOFSCL = 0.1), per contact node i:

  k_i = max(SLSFAC·SFS·K_i·V_i^{1/3}, 0.5·SOFSCL·m_i/Δt²)     (SOFT = 0: the first term only)

K_i the bulk modulus (Pa) of the node's material, V_i its volume (m³), m_i its lumped mass (kg), Δt
the step of the first force evaluation (frozen afterwards, as LS-DYNA's SOFT = 1 uses the initial
step). m_i is the current mass: mass added during the run (dynamic mass scaling) raises the soft
term, never lowers k (:meth:`RigidTool.mass_changed`). Normal force, VDC damping and friction
μ = FD + (FS − FD)e^{−DC|v_t|} with the elastic predictor / return on the friction cone: :mod:`spgfem.contact.friction`. Coefficients (FS, FD, DC,
VDC, SFS) are given per node group = per (part, tool) pair (:class:`ContactGroup`).

Outputs: the tool's reaction (the force ON the tool, R = −Σ_i f_i, N) and its moment about c(t)
(M = Σ_i (x_i − c) × (−f_i), N·m) every output step through :meth:`RigidTool.history` — this is the
measured blade force; the tool's displacement d(t); the number of nodes in contact; the maximum
penetration. The integrator books the work of the contact forces on the nodes as energy kind
"contact" (the tool's prescribed motion is external); :meth:`RigidTool.energies` adds the friction
dissipation (Σ −f_t·v_t Δt over sliding steps) and the elastic penalty energy Σ ½ k_i g_i².
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from spgfem.errors import SimulationError, UserError
from spgfem.providers import ForceProvider, State

from .friction import penalty_friction
from .sdf import FAR, SDFGrid, sdf_point


@dataclass
class ContactGroup:
    """Contact nodes of one part against one tool, with the coefficients of that pair.

    node_ids : global node ids (SPG particles, FEM surface nodes); bulk_modulus : K of the nodes'
    material, Pa (scalar or per node); volume : nodal volume V_i, m³ (scalar or per node);
    fs, fd : static / dynamic friction coefficients (FD defaults to FS); dc : exponential decay
    coefficient DC, s/m; vdc : viscous damping, % of critical [0, 100]; sfs : penalty scale SFS;
    sst : contact thickness of the nodes (LS-DYNA SST), m (scalar or per node, ≥ 0): a node touches
    the tool when its distance to the surface is below SST/2 — a particle of diameter SST instead of
    a point, so that a tool thinner than the particle spacing cannot slip between particles.
    """

    name: str
    node_ids: np.ndarray
    bulk_modulus: float | np.ndarray
    volume: float | np.ndarray
    fs: float = 0.0
    fd: float | None = None
    dc: float = 0.0
    vdc: float = 0.0
    sfs: float = 1.0
    sst: float | np.ndarray = 0.0

    def validated(self):
        ids = np.asarray(self.node_ids, dtype=np.int64).ravel()
        n = ids.size
        if n == 0:
            raise UserError(f"contact group {self.name!r}: node_ids is empty")
        if np.unique(ids).size != n:
            raise UserError(f"contact group {self.name!r}: node_ids has duplicates")
        K = np.broadcast_to(np.asarray(self.bulk_modulus, dtype=float), (n,)).copy()
        V = np.broadcast_to(np.asarray(self.volume, dtype=float), (n,)).copy()
        if not np.all(K > 0) or not np.all(np.isfinite(K)):
            raise UserError(f"contact group {self.name!r}: bulk_modulus min = {K.min():g} Pa must be in (0, inf)")
        if not np.all(V > 0) or not np.all(np.isfinite(V)):
            raise UserError(f"contact group {self.name!r}: volume min = {V.min():g} m^3 must be in (0, inf)")
        sst = np.broadcast_to(np.asarray(self.sst, dtype=float), (n,)).copy()
        if not np.all(sst >= 0) or not np.all(np.isfinite(sst)):
            raise UserError(f"contact group {self.name!r}: SST min = {sst.min():g} m must be in [0, inf)")
        fd = self.fs if self.fd is None else self.fd
        for fname, val, lo, hi in (("FS", self.fs, 0.0, 10.0), ("FD", fd, 0.0, 10.0),
                                   ("DC", self.dc, 0.0, 1e6), ("VDC", self.vdc, 0.0, 100.0),
                                   ("SFS", self.sfs, 1e-6, 1e6)):
            if not (lo <= float(val) <= hi):
                raise UserError(f"contact group {self.name!r}: {fname} = {val!r} is outside the allowed "
                                f"range [{lo:g}, {hi:g}]")
        return ids, K, V, float(self.fs), float(fd), float(self.dc), float(self.vdc), float(self.sfs), sst


def group_from_spg(part, name: str | None = None, **coefficients) -> ContactGroup:
    """All particles of an :class:`spgfem.spg.SPGPart` as a contact group (K from its card,
    V = the initial particle volumes)."""
    return ContactGroup(name or part.name, part.node_ids, part.K_bulk, part.V_init, **coefficients)


_FACES = {
    "tetra": ((0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 3)),
    "hexahedron": ((0, 1, 2, 3), (4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7)),
}


def surface_nodes(cells: np.ndarray, cell_type: str) -> np.ndarray:
    """Global ids of the nodes on the boundary of a solid mesh (faces used by one cell only)."""
    if cell_type not in _FACES:
        raise UserError(f"surface_nodes: cell type {cell_type!r} not one of {', '.join(_FACES)}")
    cells = np.asarray(cells, np.int64)
    faces = np.vstack([np.sort(cells[:, list(f)], axis=1) for f in _FACES[cell_type]])
    uniq, counts = np.unique(faces, axis=0, return_counts=True)
    return np.unique(uniq[counts == 1])


def group_from_model(model, part: str, surface_only: bool | None = None, name: str | None = None,
                     **coefficients) -> ContactGroup:
    """Contact group of a part of a :class:`spgfem.model.Model`: K from the part's material card,
    V_i = the nodal volume of the part (Σ V_e / n_e); all nodes of an SPG part, the surface nodes of
    an FEM part (``surface_only`` overrides)."""
    import materials

    if part not in model.parts:
        raise UserError(f"contact group: part {part!r} not in the model (parts: {sorted(model.parts)})")
    p = model.parts[part]
    surface = (p.kind == "fem") if surface_only is None else bool(surface_only)
    ids = surface_nodes(p.cells, p.cell_type) if surface else p.node_ids
    K = float(materials.get(p.material["model"]).bulk_modulus(p.material))
    V = model.nodal_volume(part)[ids]
    return ContactGroup(name or part, ids, K, V, **coefficients)


def rotation_matrix(omega, t: float) -> np.ndarray:
    """R = exp(t [ω]×) by Rodrigues' formula (ω rad/s, t s)."""
    w = np.asarray(omega, float) * t
    th = float(np.linalg.norm(w))
    if th == 0.0:
        return np.eye(3)
    a = w / th
    Kx = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(th) * Kx + (1 - math.cos(th)) * Kx @ Kx


class Motion:
    """Prescribed translation velocity of a tool: constant (3,) or a table ``(times, velocities)``
    with times strictly increasing from 0 (s) and velocities (m, 3) (m/s), piecewise linear,
    constant after the last time; d(t) = ∫₀ᵗ v is exact for the piecewise-linear v."""

    def __init__(self, velocity):
        if isinstance(velocity, tuple) and len(velocity) == 2 and np.ndim(velocity[0]) == 1 \
                and np.ndim(velocity[1]) == 2:
            t = np.asarray(velocity[0], float)
            v = np.asarray(velocity[1], float)
            if v.shape != (t.size, 3) or t.size < 1:
                raise UserError(f"tool velocity table: velocities must have shape ({t.size}, 3), got {v.shape}")
            if t[0] != 0.0 or np.any(np.diff(t) <= 0):
                raise UserError("tool velocity table: times must start at 0 and increase strictly (s)")
        else:
            v = np.asarray(velocity, float).reshape(1, 3)
            t = np.zeros(1)
        if not np.all(np.isfinite(v)):
            raise UserError("tool velocity: non-finite values")
        self.t = t
        self.v = v
        # displacement at the table times
        seg = 0.5 * (v[1:] + v[:-1]) * np.diff(t)[:, None]
        self.d = np.vstack([np.zeros((1, 3)), np.cumsum(seg, axis=0)])

    def velocity(self, t: float) -> np.ndarray:
        if t <= self.t[0]:
            return self.v[0].copy()
        if t >= self.t[-1]:
            return self.v[-1].copy()
        return np.array([np.interp(t, self.t, self.v[:, k]) for k in range(3)])

    def displacement(self, t: float) -> np.ndarray:
        if t <= 0.0:
            return self.v[0] * t
        if t >= self.t[-1]:
            return self.d[-1] + self.v[-1] * (t - self.t[-1])
        i = int(np.searchsorted(self.t, t, side="right") - 1)
        tau = t - self.t[i]
        vt = self.velocity(t)
        return self.d[i] + 0.5 * (self.v[i] + vt) * tau


@njit(parallel=True, cache=True)
def tool_contact_kernel(ids, X, u, v, R, c, p0, vc, omega, origin, spacing, values, grad, half_sst,
                        k, cdamp, fs, fd, dc, dt, ft, fc, gap, diss, nrm_b):
    """Per contact node (each iteration writes its own rows): gap g = φ − SST/2, force fc on the
    node, tangential state ft, friction dissipation; nodes outside the tool get zero force and a
    reset spring.
    ``nrm_b`` (n, 3) is a work buffer (body-frame normals)."""
    for q in prange(ids.shape[0]):
        i = ids[q]
        x0 = X[i, 0] + u[i, 0]
        x1 = X[i, 1] + u[i, 1]
        x2 = X[i, 2] + u[i, 2]
        r0 = x0 - c[0]
        r1 = x1 - c[1]
        r2 = x2 - c[2]
        # body frame p = p0 + R^T r
        b0 = p0[0] + R[0, 0] * r0 + R[1, 0] * r1 + R[2, 0] * r2
        b1 = p0[1] + R[0, 1] * r0 + R[1, 1] * r1 + R[2, 1] * r2
        b2 = p0[2] + R[0, 2] * r0 + R[1, 2] * r1 + R[2, 2] * r2
        g = sdf_point(b0, b1, b2, origin, spacing, values, grad, nrm_b[q]) - half_sst[q]
        gap[q] = g
        diss[q] = 0.0
        if g >= 0.0:
            ft[q, 0] = 0.0
            ft[q, 1] = 0.0
            ft[q, 2] = 0.0
            fc[q, 0] = 0.0
            fc[q, 1] = 0.0
            fc[q, 2] = 0.0
            continue
        nb = nrm_b[q]
        n0 = R[0, 0] * nb[0] + R[0, 1] * nb[1] + R[0, 2] * nb[2]
        n1 = R[1, 0] * nb[0] + R[1, 1] * nb[1] + R[1, 2] * nb[2]
        n2 = R[2, 0] * nb[0] + R[2, 1] * nb[1] + R[2, 2] * nb[2]
        # tool surface velocity v_c + ω × r
        w0 = vc[0] + omega[1] * r2 - omega[2] * r1
        w1 = vc[1] + omega[2] * r0 - omega[0] * r2
        w2 = vc[2] + omega[0] * r1 - omega[1] * r0
        fn, d = penalty_friction(-g, n0, n1, n2, v[i, 0] - w0, v[i, 1] - w1, v[i, 2] - w2,
                                 k[q], cdamp[q], fs[q], fd[q], dc[q], dt, ft[q], fc[q])
        diss[q] = d


@njit(cache=True)
def scatter_reaction(ids, X, u, c, fc, f, out):
    """f[ids] += fc; out = (R_x, R_y, R_z, M_x, M_y, M_z) the reaction on the tool and its moment
    about c."""
    for j in range(6):
        out[j] = 0.0
    for q in range(ids.shape[0]):
        i = ids[q]
        a0 = fc[q, 0]
        a1 = fc[q, 1]
        a2 = fc[q, 2]
        if a0 == 0.0 and a1 == 0.0 and a2 == 0.0:
            continue
        f[i, 0] += a0
        f[i, 1] += a1
        f[i, 2] += a2
        r0 = X[i, 0] + u[i, 0] - c[0]
        r1 = X[i, 1] + u[i, 1] - c[1]
        r2 = X[i, 2] + u[i, 2] - c[2]
        out[0] -= a0
        out[1] -= a1
        out[2] -= a2
        out[3] -= r1 * a2 - r2 * a1
        out[4] -= r2 * a0 - r0 * a2
        out[5] -= r0 * a1 - r1 * a0


@njit(cache=True)
def accumulate_part_reaction(part_of, fc, dt, reaction, impulse):
    """reaction[p] = −Σ_{q: part_of[q] = p} fc[q] (the force on the tool carried by part p, N) and
    impulse[p] += reaction[p]·dt; fc is zero off contact, so only touching nodes add."""
    for p in range(reaction.shape[0]):
        for j in range(3):
            reaction[p, j] = 0.0
    for q in range(part_of.shape[0]):
        a0 = fc[q, 0]
        a1 = fc[q, 1]
        a2 = fc[q, 2]
        if a0 == 0.0 and a1 == 0.0 and a2 == 0.0:
            continue
        p = part_of[q]
        reaction[p, 0] -= a0
        reaction[p, 1] -= a1
        reaction[p, 2] -= a2
    for p in range(reaction.shape[0]):
        for j in range(3):
            impulse[p, j] += reaction[p, j] * dt


class RigidTool(ForceProvider):
    """A rigid tool (SDF in its body frame) in penalty contact with node groups; see the module
    docstring for the equations.

    Parameters
    ----------
    sdf : :class:`SDFGrid` in the body frame (at t = 0 body and world frames coincide).
    groups : list of :class:`ContactGroup` (one per (part, tool) pair; node ids disjoint).
    velocity : translation velocity (3,) m/s, or a table ``(times (m,), velocities (m, 3))``.
    angular_velocity : constant ω (3,) rad/s about ``center`` (default: no rotation).
    center : reference point p₀ (m) of the moment and of the rotation; default the grid centre.
    slsfac, sofscl, soft : LS-DYNA SLSFAC (0.1), SOFSCL (0.1), SOFT (1 = max of both terms, 0 = bulk
    modulus term only).
    force_parts : optional ``{name: global node ids}`` that splits the reaction force by the part
    the touching node belongs to (e.g. soil / stem / roots of a root–soil composite, whose shared
    nodes are in one contact group); the first name that holds a node wins, nodes in none count
    as ``"other"``. :meth:`mean_part_reaction` gives the split, summing to the reaction force.
    max_depth_fraction : pass-through guard — the run stops with :class:`SimulationError` when a node
    penetrates deeper than this fraction of the tool's inner depth D = −min φ (half the thickness of a
    thin blade): beyond D the nearest surface is the far face and the penalty would push the node
    THROUGH the tool. Checked every step, so it catches a node that moves less than
    (1 − max_depth_fraction)·D per step; None disables the guard.
    """

    energy_kind = "contact"
    forces_on_own_nodes = True   # add_forces writes rows of nodes() only

    def __init__(self, sdf: SDFGrid, groups, velocity=(0.0, 0.0, 0.0), angular_velocity=None,
                 center=None, slsfac: float = 0.1, sofscl: float = 0.1, soft: int = 1, name: str = "tool",
                 max_depth_fraction: float | None = 0.9, force_parts: dict | None = None):
        if not isinstance(sdf, SDFGrid):
            raise UserError(f"tool {name!r}: sdf must be an SDFGrid, got {type(sdf).__name__}")
        if isinstance(groups, ContactGroup):
            groups = [groups]
        if not groups:
            raise UserError(f"tool {name!r}: no contact groups")
        if not (0.0 < slsfac <= 10.0):
            raise UserError(f"tool {name!r}: SLSFAC = {slsfac!r} is outside the allowed range (0, 10]")
        if not (0.0 < sofscl <= 10.0):
            raise UserError(f"tool {name!r}: SOFSCL = {sofscl!r} is outside the allowed range (0, 10]")
        if soft not in (0, 1):
            raise UserError(f"tool {name!r}: SOFT = {soft!r} must be 0 or 1")
        self.name = name
        self.sdf = sdf
        self.motion = Motion(velocity)
        self.omega = np.zeros(3) if angular_velocity is None else np.asarray(angular_velocity, float).reshape(3)
        if not np.all(np.isfinite(self.omega)):
            raise UserError(f"tool {name!r}: angular_velocity must be finite (rad/s)")
        self.p0 = (0.5 * (sdf.origin + sdf.upper) if center is None
                   else np.asarray(center, float).reshape(3)).copy()
        self.slsfac, self.sofscl, self.soft = float(slsfac), float(sofscl), int(soft)
        if max_depth_fraction is not None and not (0.0 < max_depth_fraction <= 1.0):
            raise UserError(f"tool {name!r}: max_depth_fraction = {max_depth_fraction!r} is outside the allowed "
                            "range (0, 1] (or None)")
        self.depth = float(-sdf.values.min())
        self.depth_limit = np.inf if max_depth_fraction is None else max_depth_fraction * self.depth
        parts = [g.validated() for g in groups]
        self.group_names = [g.name for g in groups]
        self.ids = np.ascontiguousarray(np.concatenate([p[0] for p in parts]))
        if np.unique(self.ids).size != self.ids.size:
            raise UserError(f"tool {name!r}: a node belongs to two contact groups (ids must be disjoint)")
        self.group_of = np.concatenate([np.full(p[0].size, j, np.int64) for j, p in enumerate(parts)])
        self.K = np.concatenate([p[1] for p in parts])
        self.V = np.concatenate([p[2] for p in parts])
        cols = [np.concatenate([np.full(p[0].size, p[j]) for p in parts]) for j in range(3, 8)]
        self.fs, self.fd, self.dc, self.vdc, self.sfs = (np.ascontiguousarray(a) for a in cols)
        zeta = self.vdc / 100.0
        self._vdc_factor = np.sqrt(1.0 + zeta * zeta) - zeta   # damped step / undamped (stable_dt)
        self.half_sst = np.ascontiguousarray(0.5 * np.concatenate([p[8] for p in parts]))
        if self.half_sst.max() > 0.0:
            # the field must reach SST/2 outside the tool: on the grid's boundary (beyond it φ = FAR)
            v = sdf.values
            edge = min(v[0].min(), v[-1].min(), v[:, 0].min(), v[:, -1].min(), v[:, :, 0].min(), v[:, :, -1].min())
            if edge <= self.half_sst.max():
                raise UserError(f"tool {name!r}: SST/2 = {self.half_sst.max():.4g} m is not below the distance "
                                f"field's reach outside the tool ({edge:.4g} m on the grid boundary): enlarge the "
                                "SDF grid padding / narrow band, or lower SST")
        n = self.ids.size
        self.k = np.zeros(n)
        self.k_bulk = self.slsfac * self.sfs * self.K * self.V ** (1.0 / 3.0)
        self.cdamp = np.zeros(n)
        self.m = np.zeros(n)
        self.ft = np.zeros((n, 3))
        self.fc = np.zeros((n, 3))
        self.gap = np.full(n, FAR)
        self.diss = np.zeros(n)
        self._centre_gap = np.zeros(n)
        self._nb = np.zeros((n, 3))
        self.reaction = np.zeros(6)
        self.impulse = np.zeros(6)        # Σ reaction·Δt since the last mean_reaction(reset=True)
        self.impulse_time = 0.0           # Σ Δt over the same steps
        self.friction_work = 0.0
        self._set_force_parts(force_parts)
        self.dt_k = 0.0
        self._R = np.eye(3)
        self._c = self.p0.copy()

    def _set_force_parts(self, force_parts) -> None:
        names = [] if force_parts is None else [str(k) for k in force_parts]
        if "other" in names:
            raise UserError(f"tool {self.name!r}: force_parts may not use the reserved name 'other'")
        part_of = np.full(self.ids.size, -1, np.int64)
        for p, name in enumerate(names):
            ids = np.asarray(force_parts[name], np.int64).ravel()
            free = np.flatnonzero(np.isin(self.ids, ids) & (part_of < 0))
            part_of[free] = p
        if (part_of < 0).any() or not names:
            part_of[part_of < 0] = len(names)
            names.append("other")
        self.part_names = names
        self.part_of = np.ascontiguousarray(part_of)
        self.part_reaction = np.zeros((len(names), 3))
        self.part_impulse = np.zeros((len(names), 3))

    # -------------------------------------------------------------- kinematics
    def pose(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(R(t), c(t)) of the tool."""
        return rotation_matrix(self.omega, t), self.p0 + self.motion.displacement(t)

    def nodes(self) -> np.ndarray:
        return self.ids

    def initialize(self, state: State) -> None:
        if self.ids.max() >= state.n_nodes:
            raise UserError(f"tool {self.name!r}: contact node id {int(self.ids.max())} outside the model "
                            f"(n_nodes = {state.n_nodes})")
        self.m[:] = state.mass[self.ids]
        if np.any(self.m <= 0):
            bad = int(self.ids[np.flatnonzero(self.m <= 0)[0]])
            raise UserError(f"tool {self.name!r}: contact node {bad} has no mass (belongs to no part)")
        R, c = self.pose(state.t)
        x = state.X[self.ids] + state.u[self.ids]
        phi, _ = self.sdf.query((x - c) @ R + self.p0)
        phi = phi - self.half_sst
        tol = 1e-9 * float(self.sdf.spacing.min())  # round-off of a node placed on the surface
        if np.any(phi < -tol):
            j = int(np.argmin(phi))
            raise UserError(f"tool {self.name!r} starts inside the body: node {int(self.ids[j])} "
                            f"(group {self.group_names[self.group_of[j]]!r}) penetrates {-phi[j]:.4g} m "
                            "at t = 0; move the tool away before the run")

    def _set_stiffness(self, dt: float) -> None:
        self.dt_k = dt
        k = self.k_bulk.copy()
        if self.soft == 1:
            k = np.maximum(k, 0.5 * self.sofscl * self.m / dt ** 2)
        self.k[:] = k
        self.cdamp[:] = self.vdc / 100.0 * 2.0 * np.sqrt(self.k * self.m)

    def stable_dt(self, state: State) -> float:
        """2√(m_i / k_i) (√(1 + ζ_i²) − ζ_i) with k_i the SLSFAC (bulk-modulus) term, the only term
        not already scaled to the step (the SOFSCL term gives ω Δt = √(0.5·SOFSCL) ≈ 0.22), and
        ζ_i = VDC_i/100 the contact damping, which acts on the lagged velocity and so lowers the step
        (a damped oscillator's step 2/ω·(√(1 + ζ²) − ζ))."""
        m = state.mass[self.ids]
        ok = m > 0
        if not ok.any():
            return math.inf
        return float(self.node_steps(m)[ok].min())

    def node_steps(self, mass: np.ndarray) -> np.ndarray:
        """The contact nodes' critical steps (s) for their masses ``mass`` (kg, one per ``ids``):
        2√(m_i / k_i)(√(1 + ζ_i²) − ζ_i), as :meth:`stable_dt` (which takes their minimum); the
        shear driver's mass scaling lifts them to its step."""
        return 2.0 * np.sqrt(mass / self.k_bulk) * self._vdc_factor

    def mass_changed(self, state: State, ids: np.ndarray) -> None:
        """SOFT = 1: the soft term 0.5·SOFSCL·m_i/Δt₀² follows the nodal mass added during the run
        (dynamic mass scaling; Δt₀ stays the first step); k never drops. Our reading, the LS-DYNA
        manual does not say whether m_i is updated: the term keeps ω·Δt₀ = √(0.5·SOFSCL) for any
        mass, while a frozen one lets a node that became heavy press through the tool (site I,
        default mesh: a co-node at 23 g moving at 1 m/s against 6.5·10³ N/m, 1.8 mm deep).
        Before the first force evaluation only m_i is updated (:meth:`_set_stiffness` uses it)."""
        m_now = state.mass[self.ids]
        grew = np.flatnonzero(m_now != self.m)
        if grew.size == 0:
            return
        self.m[grew] = m_now[grew]
        if self.dt_k == 0.0:
            return
        if self.soft == 1:
            self.k[grew] = np.maximum(self.k[grew], 0.5 * self.sofscl * self.m[grew] / self.dt_k ** 2)
        self.cdamp[grew] = self.vdc[grew] / 100.0 * 2.0 * np.sqrt(self.k[grew] * self.m[grew])

    def add_forces(self, state: State, f: np.ndarray) -> None:
        dt = float(state.dt)
        if self.dt_k == 0.0:
            if dt <= 0:
                raise UserError(f"tool {self.name!r}: the contact stiffness needs the time step (state.dt = {dt})")
            self._set_stiffness(dt)
        t = state.t
        R, c = self.pose(t)
        self._R, self._c = R, c
        vc = self.motion.velocity(t - 0.5 * dt)
        s = self.sdf
        tool_contact_kernel(self.ids, state.X, state.u, state.v, R, c, self.p0, vc, self.omega,
                            s.origin, s.spacing, s.values, s.grad, self.half_sst, self.k, self.cdamp, self.fs,
                            self.fd, self.dc, dt, self.ft, self.fc, self.gap, self.diss, self._nb)
        scatter_reaction(self.ids, state.X, state.u, c, self.fc, f, self.reaction)
        accumulate_part_reaction(self.part_of, self.fc, dt, self.part_reaction, self.part_impulse)
        self.impulse += self.reaction * dt
        self.impulse_time += dt
        self.friction_work += float(self.diss.sum())
        # the pass-through guard looks at the node centre (the gap without SST/2)
        np.add(self.gap, self.half_sst, out=self._centre_gap)
        gmin = float(self._centre_gap.min())
        if -gmin > self.depth_limit:
            j = int(np.argmin(self._centre_gap))
            raise SimulationError(f"tool {self.name!r}: a node penetrated {-gmin:.4g} m, beyond "
                                  f"{self.depth_limit / self.depth:.0%} of the tool's inner depth {self.depth:.4g} m "
                                  "(it would pass through the tool); raise SFS/SOFSCL, refine the time step "
                                  "or lower the tool speed", step=state.step, entity="node",
                                  index=int(self.ids[j]), quantity="penetration")

    # -------------------------------------------------------------- outputs
    def contact_mask(self) -> np.ndarray:
        return self.gap < 0.0

    def history(self) -> dict[str, float]:
        """The reaction (force_*, moment_*), its friction part ``friction_force_*`` = −Σ_i f_t,i (N;
        the rest, force − friction_force, is the normal pressure's), the sum of the normal contact
        force magnitudes ``normal_force_sum`` = Σ_i |f_n,i| (N: what squeezes the tool, which opposite
        faces cancel in the reaction), the displacement, contact nodes and deepest penetration; all
        at the last step (the shear record's force is the interval mean, :meth:`mean_reaction`)."""
        d = self._c - self.p0
        inside = self.gap < 0
        pen = self.gap[inside]
        ft = self.ft[inside]
        friction = -ft.sum(axis=0)
        normal_sum = float(np.sqrt(((self.fc[inside] - ft) ** 2).sum(axis=1)).sum())
        out = {"force_x": self.reaction[0], "force_y": self.reaction[1], "force_z": self.reaction[2],
               "moment_x": self.reaction[3], "moment_y": self.reaction[4], "moment_z": self.reaction[5],
               "friction_force_x": friction[0], "friction_force_y": friction[1], "friction_force_z": friction[2],
               "normal_force_sum": normal_sum,
               "disp_x": d[0], "disp_y": d[1], "disp_z": d[2],
               "contact_nodes": float(pen.size),
               "max_penetration": float(-pen.min()) if pen.size else 0.0}
        return {k: float(v) for k, v in out.items()}

    def mean_reaction(self, reset: bool = True) -> np.ndarray:
        """Time average of the reaction (R, M) over the steps since the last reset, (6,) N and N·m:
        a box filter over the output interval (the step-to-step contact force of an explicit run is
        noisy; a load cell averages it). The current reaction when no step was taken since."""
        out = self.impulse / self.impulse_time if self.impulse_time > 0 else self.reaction.copy()
        if reset:
            self.impulse[:] = 0.0
            self.impulse_time = 0.0
        return out

    def mean_part_reaction(self, reset: bool = True) -> dict[str, np.ndarray]:
        """Time average of the reaction force (3,) N carried by each of ``force_parts`` over the
        same interval as :meth:`mean_reaction` (call this first: ``mean_reaction(reset=True)``
        restarts the shared interval clock). The parts sum to ``mean_reaction()[:3]``."""
        T = self.impulse_time
        out = {n: (self.part_impulse[p] / T if T > 0 else self.part_reaction[p]).copy()
               for p, n in enumerate(self.part_names)}
        if reset:
            self.part_impulse[:] = 0.0
        return out

    def group_reaction(self) -> dict[str, np.ndarray]:
        """Reaction force on the tool per contact group (N) — e.g. soil vs stubble share."""
        out = {}
        for j, gname in enumerate(self.group_names):
            out[gname] = -self.fc[self.group_of == j].sum(axis=0)
        return out

    def energies(self) -> dict[str, float]:
        inside = self.gap < 0
        pe = 0.5 * float(np.sum(self.k[inside] * self.gap[inside] ** 2))
        return {"friction_dissipation": float(self.friction_work), "penalty_energy": pe}

    def point_fields(self):
        return {f"{self.name}_gap": (self.ids, np.where(self.gap < FAR, self.gap, np.nan)),
                f"{self.name}_contact_force": (self.ids, self.fc.copy())}

    def state_dict(self):
        return {"ft": self.ft.copy(), "k": self.k.copy(), "dt_k": np.array([self.dt_k]),
                "friction_work": np.array([self.friction_work]), "impulse": self.impulse.copy(),
                "impulse_time": np.array([self.impulse_time]), "part_impulse": self.part_impulse.copy()}

    def load_state_dict(self, data):
        self.ft[:] = data["ft"]
        self.k[:] = data["k"]
        self.dt_k = float(np.asarray(data["dt_k"])[0])
        self.friction_work = float(np.asarray(data["friction_work"])[0])
        if "impulse" in data:
            self.impulse[:] = data["impulse"]
            self.impulse_time = float(np.asarray(data["impulse_time"])[0])
        if "part_impulse" in data and np.shape(data["part_impulse"]) == self.part_impulse.shape:
            self.part_impulse[:] = data["part_impulse"]
        if self.dt_k > 0:
            self.cdamp[:] = self.vdc / 100.0 * 2.0 * np.sqrt(self.k * self.m) if self.m.any() else 0.0
