"""Explicit central-difference integrator over force providers (lumped mass, or lumped + selective).

With f_n = Σ_k f_k(u_n, v_{n−½}) the force on the nodes at t_n (each provider ADDS its part),
mass-proportional damping α (1/s, 0 = off) and Δt_{n} = (Δt_{n−½} + Δt_{n+½}) / 2:

    v_{n+½} = [ (1 − αΔt_{n}/2) v_{n−½} + Δt_{n} f_n / m ] / (1 + αΔt_{n}/2)
    v_{n+½} ← constraints (fixed, SPC, prescribed velocity)
    u_{n+1} = u_n + Δt_{n+½} v_{n+½}

With selective mass scaling (``selective_mass``, IMSCL = 1) the mass matrix is D + M_s (D lumped,
M_s the constant non-diagonal added matrix of :class:`spgfem.mass_scaling.SelectiveMassScaling`):
f_n / m becomes (D + M_s)⁻¹ f_n on the nodes M_s couples, and every energy term below uses vᵀ(D + M_s)v.

Stable step: Δt = TSSFAC · min_k Δt_crit,k (providers return their critical estimate without TSSFAC).
A user time step above that bound is refused unless ``allow_unstable_dt=True``.

Energy accounting (J) follows the exact discrete balance of the update (see :func:`step_energies`):
with v̄ = (v_{n−½} + v_{n+½})/2 the work of provider k in step n is W_k += Δt_n f_k,n · v̄, booked
by the provider's ``energy_kind`` (internal: E_int −= W, external/contact/boundary: += W);
constraint reactions do W_constraint += m (v_{n+½} − v_free) · v̄; damping dissipates
E_damp += αΔt_n m v̄_free · v̄; the kinetic energy is ½ m |v_{n+½}|². Balance error:

    e = |E_kin + E_int + E_damp + E_contact_dissipated − E_kin,0 − W_ext − W_constraint| / max(|W_ext| + |W_constraint|, E_kin + |E_int|, tiny)

The time loop stays in Python; one step is a handful of kernel calls with no allocation (all buffers
are created by :meth:`Simulation.__init__`). Non-finite forces or velocities stop the run with
:class:`spgfem.errors.SimulationError` naming the step, the node and the quantity, after the
``on_failure`` callback has saved the last good state.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np
from numba import njit, prange

from .errors import ModelError, SimulationError, UserError
from .interrupts import DeferredInterrupts
from .providers import Constraint, ForceProvider, State, first_nonfinite


def next_scheduled_time(t: float, interval: float) -> float:
    """The first k·interval after t (s): the fixed callback schedule, which a resumed run continues."""
    return (math.floor(t / interval * (1 + 1e-12)) + 1) * interval


@njit(parallel=True, cache=True)
def velocity_update(v, f, inv_mass, dt_avg, alpha, active):
    """In-place central-difference velocity update with mass-proportional damping.

    Nodes without mass (``active`` false) keep their velocity (they belong to no provider).
    """
    c1 = 1.0 - 0.5 * alpha * dt_avg
    c2 = 1.0 / (1.0 + 0.5 * alpha * dt_avg)
    for i in prange(v.shape[0]):
        if not active[i]:
            continue
        for k in range(3):
            v[i, k] = (c1 * v[i, k] + dt_avg * f[i, k] * inv_mass[i]) * c2


@njit(parallel=True, cache=True)
def diagonal_acc(f, inv_mass, acc):
    """acc = f / m node by node (the rows of the selective-mass nodes are overwritten afterwards)."""
    for i in prange(f.shape[0]):
        for k in range(3):
            acc[i, k] = f[i, k] * inv_mass[i]


@njit(parallel=True, cache=True)
def mean_pair(a, b, out):
    """out = (a + b) / 2."""
    for i in prange(a.shape[0]):
        for k in range(3):
            out[i, k] = 0.5 * (a[i, k] + b[i, k])


@njit(cache=True)
def weighted_sq(v, mass, active):
    s = 0.0
    for i in range(v.shape[0]):
        if active[i]:
            s += mass[i] * (v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1] + v[i, 2] * v[i, 2])
    return s


@njit(cache=True)
def grouped_kinetic_energy(v, mass, group, out):
    """out[g] = ½ Σ_{I: group[I] = g} m_I |v_I|² (J); nodes with group −1 count nowhere. Serial: one
    pass over the nodes, each group's sum its own entry."""
    for g in range(out.shape[0]):
        out[g] = 0.0
    for i in range(v.shape[0]):
        g = group[i]
        if g >= 0:
            out[g] += 0.5 * mass[i] * (v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1] + v[i, 2] * v[i, 2])


@njit(cache=True)
def step_energies(v_minus, v_free, v_plus, mass, dt_avg, alpha):
    """(kinetic energy ½ m |v_{n+½}|², constraint work, damping dissipation) of one step.

    Exact discrete balance of the central-difference update (per node):
    ½m(|v₊|² − |v₋|²) = Δt_n f·v̄ − αΔt_n m v̄_free·v̄ + m(v₊ − v_free)·v̄, with v̄ = (v₊ + v₋)/2
    and v̄_free = (v_free + v₋)/2, so the three terms are booked as provider work, damping and
    constraint work respectively.
    """
    ke = 0.0
    wc = 0.0
    dd = 0.0
    for i in range(v_plus.shape[0]):
        m = mass[i]
        if m <= 0.0:
            continue
        for k in range(3):
            vp = v_plus[i, k]
            vm = v_minus[i, k]
            vbar = 0.5 * (vp + vm)
            ke += 0.5 * m * vp * vp
            wc += m * (vp - v_free[i, k]) * vbar
            dd += alpha * dt_avg * m * 0.5 * (v_free[i, k] + vm) * vbar
    return ke, wc, dd


@njit(cache=True)
def mid_dot(f, v_minus, v_plus):
    """Σ f · (v₋ + v₊)/2."""
    s = 0.0
    for i in range(f.shape[0]):
        for k in range(3):
            if f[i, k] != 0.0:
                s += f[i, k] * 0.5 * (v_minus[i, k] + v_plus[i, k])
    return s


@njit(cache=True)
def mid_dot_rows(f, v_minus, v_plus, rows):
    """Σ f · (v₋ + v₊)/2 over the rows ``rows`` (ascending) only: for an ``f`` that is zero off them,
    the float of :func:`mid_dot` (the same nonzero terms, added in the same order)."""
    s = 0.0
    for r in range(rows.shape[0]):
        i = rows[r]
        for k in range(3):
            if f[i, k] != 0.0:
                s += f[i, k] * 0.5 * (v_minus[i, k] + v_plus[i, k])
    return s


@njit(parallel=True, cache=True)
def clear(a):
    """a ← 0 (2-D, in parallel)."""
    for i in prange(a.shape[0]):
        for k in range(a.shape[1]):
            a[i, k] = 0.0


@njit(parallel=True, cache=True)
def clear_rows(a, rows):
    """a[rows] ← 0 (``rows`` unique)."""
    for r in prange(rows.shape[0]):
        i = rows[r]
        for k in range(a.shape[1]):
            a[i, k] = 0.0


@njit(parallel=True, cache=True)
def add_into(f, fk):
    """f += fk (2-D, in parallel)."""
    for i in prange(f.shape[0]):
        for k in range(f.shape[1]):
            f[i, k] += fk[i, k]


@njit(parallel=True, cache=True)
def add_rows(f, fk, rows):
    """f[rows] += fk[rows] (``rows`` unique): :func:`add_into` for an ``fk`` that is zero off them
    (adding a zero leaves a float unchanged, so f gets the same bits)."""
    for r in prange(rows.shape[0]):
        i = rows[r]
        for k in range(f.shape[1]):
            f[i, k] += fk[i, k]


@njit(parallel=True, cache=True)
def advance_positions(u, v, dt):
    """u += Δt v (in parallel; the same float as numpy's u += dt * v)."""
    for i in prange(u.shape[0]):
        for k in range(3):
            u[i, k] += dt * v[i, k]


@njit(cache=True)
def first_force_off_rows(fk, inside):
    """First row i with ``inside[i]`` false and a nonzero fk[i], or −1."""
    for i in range(fk.shape[0]):
        if not inside[i]:
            for k in range(fk.shape[1]):
                if fk[i, k] != 0.0:
                    return i
    return -1


FULL_PASS_FRACTION = 0.5
"""A provider whose rows (:func:`force_rows`) cover more than this fraction of the nodes gets the
contiguous full-array passes: indexed passes over most of the array gain nothing."""


def force_rows(provider: ForceProvider, n_nodes: int) -> np.ndarray | None:
    """The sorted rows of the global force array on which ``provider`` writes (its :meth:`nodes`),
    when its class declares ``forces_on_own_nodes`` and they are at most :data:`FULL_PASS_FRACTION`
    of the nodes; None: the integrator clears, sums and books its force over the whole array.

    Why: every step the integrator clears each provider's force array, adds it into the total and
    takes its work f·v̄; over the whole array that was three passes over 118 104 nodes for each of
    the 13 providers of the site II case, serial, 17 ms of a 0.23 s step (measured 2026-12-25
    with ``spgfem bench shear_profile``), though the stubble's nine parts and the two tools hold
    98 k node rows together. Over their rows only the results are the same bits."""
    if not getattr(provider, "forces_on_own_nodes", False):
        return None
    rows = np.unique(np.asarray(provider.nodes(), dtype=np.int64))
    if rows.size and (rows[0] < 0 or rows[-1] >= n_nodes):
        bad = int(rows[0] if rows[0] < 0 else rows[-1])
        raise ModelError(f"provider {provider.name!r}: node id {bad} outside the model (n_nodes = {n_nodes})")
    if rows.size > FULL_PASS_FRACTION * n_nodes:
        return None
    return rows


@dataclass
class Energies:
    """Energy accounts (J). ``kinetic`` is the snapshot ½ vᵀM v of the last step; its selective-mass
    share ½ vᵀM_s v is evaluated when it is read (:attr:`kinetic`), not every step: the kinetic
    energy is only read for outputs and stop criteria, and the sweep over the stubble elements cost
    6–8 ms of a 0.2 s site II step (measured 2026-12-24). The value read is the same float;
    ``kinetic_selective`` keeps that share (J) once it has been read."""
    kinetic_stored: float = 0.0     # the lumped share until the pending share is added on a read
    internal: float = 0.0
    external_work: float = 0.0
    constraint_work: float = 0.0
    contact: float = 0.0
    boundary: float = 0.0
    damping: float = 0.0
    provider: dict = field(default_factory=dict)
    kinetic0: float = 0.0
    internal0: float = 0.0
    added_mass_energy: float = 0.0   # ½Δm|v|² of mass added during the run (DynamicMassScaling)
    kinetic_selective: float = 0.0   # ½ vᵀM_s v of the snapshot, part of ``kinetic`` (read it after it)
    kinetic_pending: Callable[[], float] | None = field(default=None, repr=False, compare=False)

    @property
    def kinetic(self) -> float:
        if self.kinetic_pending is not None:
            self.kinetic_selective = self.kinetic_pending()
            self.kinetic_stored += self.kinetic_selective
            self.kinetic_pending = None
        return self.kinetic_stored

    @kinetic.setter
    def kinetic(self, value: float) -> None:
        self.kinetic_stored = float(value)
        self.kinetic_selective = 0.0
        self.kinetic_pending = None

    def balance_error(self) -> float:
        total_in = self.external_work + self.constraint_work + self.added_mass_energy
        stored = self.kinetic + self.internal + self.damping - self.contact - self.boundary
        ref = max(abs(total_in), self.kinetic + abs(self.internal), 1e-30)
        return abs(stored - self.kinetic0 - self.internal0 - total_in) / ref


class Simulation:
    """Central-difference explicit dynamics over force providers and constraints.

    Parameters
    ----------
    state : global :class:`State` (X, u, v, mass); ``state.mass`` is assembled here from the providers
        (plus ``added_mass`` when given, e.g. mass scaling).
    providers : force providers (SPG parts, FEM parts, tools, loads, dampers).
    constraints : kinematic constraints applied to v_{n+½}.
    tssfac : time-step scale factor TSSFAC on the critical step (LS-DYNA *CONTROL_TIMESTEP), (0, 1].
    dt : fixed user time step (s); refused above the stable bound unless ``allow_unstable_dt``.
    damping : mass-proportional damping α (1/s).
    dt_update_interval : recompute the stable time step every this many steps.
    selective_mass : :class:`spgfem.mass_scaling.SelectiveMassScaling` (IMSCL = 1): added mass in the
        elements' deformation modes only; the mass matrix becomes D + M_s and each step solves for
        the acceleration on its nodes (energies use the full matrix). Elements touching a
        constrained node are moved to conventional (lumped) scaling first.
    dynamic_mass : :class:`spgfem.mass_scaling.DynamicMassScaling`: lumped mass added during the
        run to FEM elements whose step fell below the target (fixed-step, mass-scaled runs).
    """

    def __init__(self, state: State, providers: Sequence[ForceProvider],
                 constraints: Sequence[Constraint] = (), *, tssfac: float = 0.9,
                 dt: float | None = None, allow_unstable_dt: bool = False, damping: float = 0.0,
                 dt_update_interval: int = 1, added_mass: np.ndarray | None = None,
                 check_interval: int = 1, selective_mass=None, dynamic_mass=None):
        if not (0.0 < tssfac <= 1.0):
            raise UserError(f"tssfac = {tssfac:g} is outside the allowed range (0, 1]")
        if damping < 0 or not math.isfinite(damping):
            raise UserError(f"damping = {damping:g} is outside the allowed range [0, inf)")
        if dt is not None and not (dt > 0 and math.isfinite(dt)):
            raise UserError(f"dt = {dt!r} must be a positive finite time step in s")
        if dt_update_interval < 1:
            raise UserError(f"dt_update_interval = {dt_update_interval} must be ≥ 1")
        self.state = state
        self.providers = list(providers)
        self.constraints = list(constraints)
        self.tssfac = float(tssfac)
        self.user_dt = dt
        self.allow_unstable_dt = allow_unstable_dt
        self.damping = float(damping)
        self.dt_update_interval = int(dt_update_interval)
        self.check_interval = max(1, int(check_interval))
        n = state.n_nodes
        state.mass[:] = 0.0
        for p in self.providers:
            p.add_mass(state.mass)
        self.physical_mass = state.mass.copy()   # before any added mass: kinetic_energy_physical
        if added_mass is not None:
            state.mass += added_mass
        self.selective_mass = selective_mass
        self.dynamic_mass = dynamic_mass
        if selective_mass is not None:
            cons_nodes = []
            for c in self.constraints:
                ids = getattr(c, "node_ids", None)
                if ids is None:
                    raise UserError(f"selective mass scaling: constraint {c.name!r} has no node_ids, so the "
                                    "coupled nodes cannot be kept free of it")
                cons_nodes.append(np.asarray(ids, dtype=np.int64).ravel())
            if cons_nodes:
                selective_mass.lump_constrained(np.concatenate(cons_nodes))
            state.mass += selective_mass.lumped
            selective_mass.factorize(state.mass)
        self.active = state.mass > 0.0
        self.ke_group_names, self.ke_group = kinetic_energy_groups(self.providers, n, self.active)
        self._ke_by_group = np.zeros(len(self.ke_group_names))
        self.inv_mass = np.zeros(n)
        self.inv_mass[self.active] = 1.0 / state.mass[self.active]
        for p in self.providers:
            p.initialize(state)
        self.f = np.zeros((n, 3))
        self.f_k = [np.zeros((n, 3)) for _ in self.providers]
        self.force_rows = [force_rows(p, n) for p in self.providers]
        self._force_rows_checked = False
        self.v_free = np.zeros((n, 3))
        if selective_mass is not None:
            self.acc = np.zeros((n, 3))
            self._unit = np.ones(n)    # velocity_update with the acceleration (D + M_s)⁻¹ f for f / m
            self._vbar = np.zeros((n, 3))
            self._vbar_free = np.zeros((n, 3))
        self.u_prev = state.u.copy()
        self.v_prev = state.v.copy()
        self.energies = Energies(provider={p.name: 0.0 for p in self.providers})
        self.dt_prev = 0.0
        self.dt = self._stable_dt()
        self.energies.kinetic0 = 0.5 * weighted_sq(state.v, state.mass, self.active)
        selective0 = 0.0
        if selective_mass is not None:
            selective0 = 0.5 * selective_mass.quadratic(state.v, state.v)
            self.energies.kinetic0 += selective0
        self.energies.kinetic = self.energies.kinetic0
        self.energies.kinetic_selective = selective0
        self.wall_time = 0.0
        self._run_t0 = None
        self.steps_done = 0
        self._t_end = math.inf

    # ------------------------------------------------------------------
    def critical_dt(self) -> float:
        """min_k Δt_crit,k over the providers (s), without TSSFAC."""
        dts = [p.stable_dt(self.state) for p in self.providers]
        return float(min(dts)) if dts else math.inf

    def _stable_dt(self) -> float:
        if self.user_dt is not None and self.allow_unstable_dt:
            # the caller accepted an unchecked dt (e.g. mass scaling, which bounds the step node by
            # node): skip the providers' critical steps, a pass over every bond (SPG) each step
            return float(self.user_dt)
        crit = self.critical_dt()
        bound = self.tssfac * crit
        if self.user_dt is not None:
            if self.user_dt > bound and not self.allow_unstable_dt:
                raise UserError(f"dt = {self.user_dt:.4g} s is above the stable bound TSSFAC·Δt_crit = "
                                f"{bound:.4g} s; lower it or pass allow_unstable_dt=True")
            return float(self.user_dt)
        if not math.isfinite(bound) or bound <= 0:
            raise UserError(f"no finite stable time step (critical step {crit!r}): give dt explicitly")
        return bound

    # ------------------------------------------------------------------
    def step(self) -> None:
        st = self.state
        dt_prev = self.dt_prev
        if st.step % self.dt_update_interval == 0:
            self.dt = self._stable_dt()
        dt = self.dt
        if st.t + dt > self._t_end:  # land exactly on the requested end time
            dt = max(self._t_end - st.t, 1e-12 * dt)
        dt_avg = 0.5 * (dt_prev + dt) if dt_prev > 0 else 0.5 * dt
        st.dt = dt
        self.u_prev[:] = st.u
        self.v_prev[:] = st.v
        f = self.f
        clear(f)
        for k, p in enumerate(self.providers):
            fk = self.f_k[k]
            rows = self.force_rows[k]
            if rows is None:
                clear(fk)
            else:
                clear_rows(fk, rows)
            try:
                p.add_forces(st, fk)
            except SimulationError as exc:  # a provider's own check (e.g. a node through a tool)
                if exc.saved is not None or self.on_failure is None:
                    raise
                try:  # the state is still the last good one: nothing of this step was applied
                    saved = self.on_failure(self)
                except Exception as err:  # pragma: no cover - saving must not hide the failure
                    saved = f"(saving failed: {err})"
                raise SimulationError(str(exc), saved=saved) from None
            if rows is None:
                add_into(f, fk)
            else:
                if not self._force_rows_checked:
                    self._check_force_rows(k)
                add_rows(f, fk, rows)
        self._force_rows_checked = True
        if st.step % self.check_interval == 0:
            bad = first_nonfinite(f)
            if bad >= 0:
                self._fail("non-finite force", bad // 3, "force", bad % 3)
        sms = self.selective_mass
        if self.dynamic_mass is not None:
            grown = self.dynamic_mass.update(st.mass, st.u, st.step)
            if grown is not None:
                ids, dm = grown
                vi = st.v[ids]   # einsum, not np.dot (no OpenBLAS threads: see detached_kinetic_energy)
                self.energies.added_mass_energy += 0.5 * float(np.einsum("i,ij,ij->", dm, vi, vi))
                self.inv_mass[ids] = 1.0 / st.mass[ids]
                if sms is not None:
                    sms.update_diagonal(st.mass)
                for p in self.providers:
                    p.mass_changed(st, ids)
        if sms is None:
            velocity_update(st.v, f, self.inv_mass, dt_avg, self.damping, self.active)
        else:
            diagonal_acc(f, self.inv_mass, self.acc)
            sms.solve(f, self.acc)
            velocity_update(st.v, self.acc, self._unit, dt_avg, self.damping, self.active)
        self.v_free[:] = st.v
        if self.constraints:
            t_half = st.t + 0.5 * dt
            for c in self.constraints:
                c.apply(st, st.v, t_half)
        ke, wc, dd = step_energies(self.v_prev, self.v_free, st.v, st.mass, dt_avg, self.damping)
        E = self.energies
        E.kinetic = ke
        if sms is not None:
            # the added matrix's share: ½ v₊ᵀM_s v₊ (when read: st.v is this step's until the next
            # step) and αΔt v̄_freeᵀ M_s v̄ (no constrained node is coupled, so the constraint work
            # needs no share)
            E.kinetic_pending = self._selective_kinetic
            if self.damping > 0.0:
                mean_pair(st.v, self.v_prev, self._vbar)
                mean_pair(self.v_free, self.v_prev, self._vbar_free)
                dd += self.damping * dt_avg * sms.quadratic(self._vbar_free, self._vbar)
        E.constraint_work += wc
        E.damping += dd
        for k, p in enumerate(self.providers):
            rows = self.force_rows[k]
            if rows is None:
                w = dt_avg * mid_dot(self.f_k[k], self.v_prev, st.v)
            else:
                w = dt_avg * mid_dot_rows(self.f_k[k], self.v_prev, st.v, rows)
            E.provider[p.name] += w
            kind = p.energy_kind
            if kind == "internal":
                E.internal -= w
            elif kind == "external":
                E.external_work += w
            elif kind == "contact":
                E.contact += w
            elif kind == "boundary":
                E.boundary += w
            elif kind == "damping":
                E.damping -= w
        advance_positions(st.u, st.v, dt)   # u_{n+1} = u_n + Δt v_{n+½}
        st.t += dt
        st.step += 1
        self.dt_prev = dt
        self.dt_last = dt  # the step actually taken (the last one may be shortened to land on end_time)
        for p in self.providers:
            p.post_step(st)
        if st.step % self.check_interval == 0:
            bad = first_nonfinite(st.v)
            if bad >= 0:
                self._fail("non-finite velocity", bad // 3, "velocity", bad % 3)
            for p in self.providers:
                info = p.check_finite()
                if info is not None:
                    q, idx, what = info
                    self._fail(f"non-finite {q} in {p.name}", idx, q, None, entity=what)
        self.steps_done += 1

    def _check_force_rows(self, k: int) -> None:
        """At the first step: provider k, which claims ``forces_on_own_nodes``, wrote no force off
        its rows (else its force would be lost from the sum)."""
        p = self.providers[k]
        inside = np.zeros(self.state.n_nodes, dtype=np.bool_)
        inside[self.force_rows[k]] = True
        i = int(first_force_off_rows(self.f_k[k], inside))
        if i >= 0:
            raise ModelError(f"provider {p.name!r} ({type(p).__name__}) added a force on node {i}, which is not "
                             "among its nodes(), though its class declares forces_on_own_nodes = True: "
                             "extend nodes() or set forces_on_own_nodes = False")

    def _selective_kinetic(self) -> float:
        """½ vᵀM_s v of the current velocities (J): the selective-mass share of the kinetic energy."""
        v = self.state.v
        return 0.5 * self.selective_mass.quadratic(v, v)

    def _fail(self, message: str, node: int, quantity: str, comp: int | None, entity: str = "node"):
        st = self.state
        # restore the last good state (before this step) so that it can be written
        failed_step = st.step
        st.u[:] = self.u_prev
        st.v[:] = self.v_prev
        saved = None
        if self.on_failure is not None:
            try:
                saved = self.on_failure(self)
            except Exception as exc:  # pragma: no cover - saving must not hide the failure
                saved = f"(saving failed: {exc})"
        q = quantity + ("" if comp is None else f"[{'xyz'[comp]}]")
        raise SimulationError(message, step=failed_step, entity=entity, index=int(node), quantity=q,
                              saved=saved)

    on_failure: Callable[["Simulation"], str | None] | None = None

    # ------------------------------------------------------------------
    def run(self, end_time: float | None = None, n_steps: int | None = None,
            callback: Callable[["Simulation"], None] | None = None, callback_interval: float | None = None,
            callback_every: int | None = None, progress: Callable[["Simulation"], None] | None = None,
            stop: Callable[["Simulation"], bool] | None = None) -> "Simulation":
        """Advance until ``end_time`` (s) or for ``n_steps`` steps, whichever comes first.

        ``callback(sim)`` runs at t = 0, then every ``callback_interval`` seconds of simulated time
        (or every ``callback_every`` steps) and at the end — the output writer hooks in here.
        ``stop(sim) -> bool`` ends the run early (e.g. a kinetic-energy bound).
        Ctrl-C, SIGTERM and SIGHUP stop the run at the end of the step in progress
        (:class:`spgfem.interrupts.DeferredInterrupts`): the callback runs once more (partial
        outputs) and :class:`spgfem.interrupts.Interrupted`, a KeyboardInterrupt, is raised, so the
        state a driver then checkpoints is a whole step's.
        """
        if end_time is None and n_steps is None:
            raise UserError("run: give end_time or n_steps")
        st = self.state
        t_end = math.inf if end_time is None else float(end_time)
        step_end = math.inf if n_steps is None else st.step + int(n_steps)
        # callbacks on the fixed schedule k·interval (a resumed run continues the same schedule)
        next_cb = None
        if callback_interval:
            next_cb = next_scheduled_time(st.t, callback_interval)
        self._t_end = t_end
        t0 = time.perf_counter()
        self._run_t0 = t0
        last_cb_step = st.step
        with DeferredInterrupts() as interrupts:
            try:
                if callback is not None and st.step == 0:
                    callback(self)
                interrupts.raise_pending()
                while st.t < t_end * (1 - 1e-12) and st.step < step_end:
                    self.step()
                    if progress is not None:
                        progress(self)
                    due = False
                    if callback is not None:
                        if callback_interval and st.t >= next_cb * (1 - 1e-12):
                            due = True
                            while next_cb <= st.t * (1 + 1e-12):
                                next_cb += callback_interval
                        elif callback_every and st.step % callback_every == 0:
                            due = True
                        if due:
                            last_cb_step = st.step   # set first: a callback interrupted itself is not run again
                            callback(self)
                    interrupts.raise_pending()
                    if stop is not None and stop(self):
                        break
            except KeyboardInterrupt:
                self.wall_time += time.perf_counter() - t0
                self._run_t0 = None
                if callback is not None and last_cb_step != st.step:
                    callback(self)
                raise
            finally:
                if self._run_t0 is not None:
                    self.wall_time += time.perf_counter() - t0
                    self._run_t0 = None
            if callback is not None and last_cb_step != st.step:
                callback(self)
        return self

    def wall_time_now(self) -> float:
        """Integrator wall time so far (s), including the ``run`` in progress: what a checkpoint
        written from a callback stores, so that a resumed run continues the count (``wall_time``
        itself is only updated when ``run`` returns)."""
        t0 = self._run_t0
        return self.wall_time + (time.perf_counter() - t0 if t0 is not None else 0.0)

    def detached_kinetic_energy(self) -> float:
        """½ Σ m v² (J, lumped mass) over the nodes that no ``"internal"`` provider holds any more —
        free SPG particles and nodes of eroded elements that no other part holds: debris, which a
        quasi-static reading may want apart from the kinetic energy of the loaded body."""
        n = self.state.mass.size
        held = np.zeros(n, dtype=np.int64)
        seen = np.zeros(n, dtype=bool)
        any_detached = False
        for p in self.providers:
            if p.energy_kind != "internal":
                continue
            ids = p.nodes()
            det = p.detached_nodes()
            seen[ids] = True
            held[ids] += 1
            if det.size:
                held[det] -= 1
                any_detached = True
        if not any_detached:
            return 0.0
        # a numba sum, not np.dot: OpenBLAS's threads, woken by a dot product, spin and take a core
        # from the numba kernels (measured: soil only, energies every 0.5 mm, 25 → 36 s)
        return 0.5 * weighted_sq(self.state.v, self.state.mass, seen & (held == 0))

    def physical_kinetic_energy(self) -> float:
        """½ Σ m_I |v_I|² (J) with the nodes' physical masses (the providers' own, before mass
        scaling): the kinetic energy of the body as built. ``kinetic_energy`` − this −
        ``kinetic_energy_selective`` is the share of the lumped added mass (static and dynamic mass
        scaling, the selective matrix's lumped-back elements)."""
        return 0.5 * weighted_sq(self.state.v, self.physical_mass, self.active)

    def kinetic_energy_by_part(self) -> dict[str, float]:
        """½ Σ m_I |v_I|² (J) with the lumped mass (physical and added) over the nodes of each part
        (:func:`kinetic_energy_groups`, fixed at the start of the run: the nodes that one
        ``"internal"`` provider holds alone; ``shared_nodes``, those that two or more hold — the
        co-nodes of soil and roots, root junctions, stem–root nodes; ``other_nodes``, nodes with mass
        that no part holds). The groups and ``kinetic_energy_selective`` (the selective matrix's
        element deformation modes, not split) sum to ``kinetic_energy``. Cf. the per-part kinetic
        energy of LS-DYNA's MATSUM, which shares a node among its parts instead of keeping the shared
        nodes apart."""
        grouped_kinetic_energy(self.state.v, self.state.mass, self.ke_group, self._ke_by_group)
        return dict(zip(self.ke_group_names, self._ke_by_group.tolist()))

    def history_row(self) -> dict:
        """Scalars for the CSV history at the current state. The kinetic energy is split by mass:
        ``kinetic_energy`` = ``kinetic_energy_physical`` (the providers' masses) + the lumped added
        mass's share + ``kinetic_energy_selective`` (½ vᵀM_s v, IMSCL = 1); and its lumped part by
        where it moves (:meth:`kinetic_energy_by_part`): ``<part>.kinetic_energy`` for each part and
        ``kinetic_energy_shared_nodes``."""
        E = self.energies
        ke = E.kinetic
        row = {"step": self.state.step, "time": self.state.t, "dt": self.dt,
               "kinetic_energy": ke, "internal_energy": E.internal,
               "external_work": E.external_work, "constraint_work": E.constraint_work,
               "contact_energy": E.contact, "boundary_energy": E.boundary,
               "damping_energy": E.damping, "energy_balance_error": E.balance_error(),
               "kinetic_energy_detached": self.detached_kinetic_energy(),
               "kinetic_energy_physical": self.physical_kinetic_energy(),
               "kinetic_energy_selective": E.kinetic_selective}
        by_part = self.kinetic_energy_by_part()
        for p in self.providers:
            if p.name in by_part:
                row[f"{p.name}.kinetic_energy"] = by_part[p.name]
        for g in (SHARED_NODES, OTHER_NODES):
            if g in by_part:
                row[f"kinetic_energy_{g}"] = by_part[g]
        for p in self.providers:
            for k, v in p.history().items():
                row[f"{p.name}.{k}"] = v
            for k, v in p.energies().items():
                row[f"{p.name}.{k}"] = v
        return row


SHARED_NODES = "shared_nodes"
"""Group of :func:`kinetic_energy_groups` for the nodes that two or more parts hold."""
OTHER_NODES = "other_nodes"
"""Group of :func:`kinetic_energy_groups` for the nodes with mass that no part holds."""


def kinetic_energy_groups(providers, n_nodes: int, has_mass: np.ndarray) -> tuple[list[str], np.ndarray]:
    """(group names, node → group index, −1 for none) for :meth:`Simulation.kinetic_energy_by_part`:
    one group per ``"internal"`` provider (a part: SPG soil, FEM stem or root level) with the nodes it
    holds alone — those of its ``nodes()`` and those it gives mass (``add_mass``) —,
    :data:`SHARED_NODES` for the nodes that two or more of them hold and :data:`OTHER_NODES` for the
    nodes of ``has_mass`` that none holds (each left out when empty). Tools, contacts and
    boundaries are not parts."""
    parts = [p for p in providers if p.energy_kind == "internal"]
    holders = np.zeros(n_nodes, dtype=np.int64)
    owner = np.full(n_nodes, -1, dtype=np.int64)
    own_mass = np.zeros(n_nodes)
    for k, p in enumerate(parts):
        own_mass[:] = 0.0
        p.add_mass(own_mass)
        held = np.zeros(n_nodes, dtype=bool)
        held[np.asarray(p.nodes(), dtype=np.int64)] = True
        held |= own_mass != 0.0
        holders[held] += 1
        owner[held] = k
    names = [p.name for p in parts]
    group = np.where(holders == 1, owner, -1)
    for extra, sel in ((SHARED_NODES, holders > 1), (OTHER_NODES, (holders == 0) & has_mass)):
        if sel.any():
            group[sel] = len(names)
            names.append(extra)
    return names, group


def new_state(X: np.ndarray) -> State:
    """A zero state (u = v = 0) on reference coordinates X."""
    X = np.ascontiguousarray(X, dtype=np.float64)
    n = X.shape[0]
    return State(X=X, u=np.zeros((n, 3)), v=np.zeros((n, 3)), mass=np.zeros(n))
