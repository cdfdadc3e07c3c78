"""The SPG soil part as a force provider (SPG.md §1–§6).

``SPGPart(X, node_ids, cells, cell_type, card, options=SPGOptions(...), name="soil")``

* X: the GLOBAL reference coordinates (n_nodes, 3), m; node_ids: the part's global node ids
  (int64, sorted, unique); cells: the part's cells in GLOBAL node ids ((n_cells, 4) tetra or
  (n_cells, 8) hexahedron, VTK order); card: a material card (``card["model"]`` names any model of
  :mod:`materials` with ``spg_ok``).
* Particles: V_I, m_I = ρ V_I, h_{I,k}, a_{I,k} (SPG.md §1); operators S, G (SPG.md §2).
* ``add_forces`` ADDS −(g + f_s) for the current displacement (SPG.md §3, Lagrangian F, Jaumann
  rate, SPG.md §4) and ADVANCES the material state: it must be called once per step.
* ``post_step``: collapsed particles freed (``volume_fail``, :meth:`SPGPart.check_volumes`), bond
  failure (SPG.md §5), updated reference every ``update_interval`` steps (``kernel_update="updated"``).
* ``stable_dt`` = β min_N ℓ_N / (c_N √(1 + η)), ℓ_N the smallest current bonded distance,
  c = √(C/ρ), C = K + 4G/3 (SPG.md §6), β = ``DT_FACTOR`` = 0.9; the integrator multiplies by
  TSSFAC. SPG.md §6's plain ℓ/c was MEASURED above the true bound 2/ω_max of M⁻¹K on regular
  blocks (9³, lumped mass): ω_max·ℓ/c /2 = 1.008 (box, dilation 1.5), 1.077 (sphere 1.5),
  1.05 (box/sphere 1.1–1.2), and the stabilisation raises ω_max (η = 10, dilation 2: 1.53);
  β/√(1+η) keeps every measured case below the bound (verification A6).
"""
from __future__ import annotations

import numpy as np

import materials
from spgfem.errors import ModelError, UserError
from spgfem.providers import ForceProvider, State, first_nonfinite_row
from spgfem.setops import union_sorted, unique_sorted

from . import bonds, kernels, particles, visibility
from .operators import SPGOperators, support_sizes
from .options import SPGOptions

EPS_P_NAMES = ("eps_p", "epsp", "effective_plastic_strain", "plastic_strain", "ep")
"""History column names recognised as the effective plastic strain (bond failure IDAM 1)."""

DT_FACTOR = 0.9
"""β of the stable time-step estimate (see the module docstring and verification A6)."""

OFF = 1.0e10  # FS / STRETCH value meaning "off" (LS-DYNA default)


class SPGPart(ForceProvider):
    energy_kind = "internal"
    forces_on_own_nodes = True   # add_forces writes rows of nodes() only

    def __init__(self, X, node_ids, cells, cell_type, card, options: SPGOptions | None = None,
                 name: str = "soil"):
        self.name = name
        self.options = options if options is not None else SPGOptions()
        if isinstance(self.options, dict):
            self.options = SPGOptions.from_dict(self.options)
        self.options.validate()
        X = np.asarray(X, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != 3:
            raise ModelError(f"spg part {name!r}: X must have shape (n_nodes, 3), got {X.shape}")
        node_ids = np.asarray(node_ids)
        if node_ids.ndim != 1 or node_ids.size == 0:
            raise ModelError(f"spg part {name!r}: node_ids is empty")
        node_ids = node_ids.astype(np.int64)
        if np.any(np.diff(node_ids) <= 0):
            raise ModelError(f"spg part {name!r}: node_ids must be sorted and unique")
        if node_ids[0] < 0 or node_ids[-1] >= X.shape[0]:
            raise ModelError(f"spg part {name!r}: node id {int(node_ids[-1] if node_ids[-1] >= X.shape[0] else node_ids[0])} "
                             f"outside [0, {X.shape[0] - 1}]")
        self.node_ids = node_ids
        self.n = node_ids.size
        cells = np.asarray(cells, dtype=np.int64)
        loc = np.searchsorted(node_ids, cells)
        loc = np.clip(loc, 0, self.n - 1)
        if cells.size and not np.all(node_ids[loc] == cells):
            bad = cells[node_ids[loc] != cells][0]
            raise ModelError(f"spg part {name!r}: cell node {int(bad)} is not one of the part's nodes")
        self.cells = loc
        self.cell_type = cell_type

        # ---------------- material
        if not isinstance(card, dict) or "model" not in card:
            raise UserError(f"spg part {name!r}: material card needs a 'model' field")
        self.model = materials.get(card["model"])
        if not self.model.spg_ok:
            raise UserError(f"spg part {name!r}: material model {card['model']!r} cannot be used by SPG parts")
        self.card = card
        self.rho = float(self.model.density(card))
        if not (self.rho > 0.0 and np.isfinite(self.rho)):
            raise UserError(f"spg part {name!r}: density RO = {self.rho:g} kg/m^3 must be in (0, inf)")
        self.C = float(self.model.wave_modulus(card))
        self.K_bulk = float(self.model.bulk_modulus(card))
        self.G_shear = float(self.model.shear_modulus(card))
        if not (self.C > 0.0 and np.isfinite(self.C)):
            raise UserError(f"spg part {name!r}: P-wave modulus K + 4G/3 = {self.C:g} Pa must be in (0, inf)")
        self.params = np.ascontiguousarray(self.model.pack(card), dtype=np.float64)
        self.kernel = self.model.kernel
        self.n_hist = self.model.n_hist
        self.eps_col = next((self.model.history.index(h) for h in EPS_P_NAMES if h in self.model.history), -1)
        opt = self.options
        self.use_fs = opt.bond_failure == 1 and opt.fs < OFF
        self.use_stretch = opt.stretch < OFF
        if self.use_fs and self.eps_col < 0:
            raise UserError(f"spg part {name!r}: bond_failure = 1 with fs = {opt.fs:g} needs an effective "
                            f"plastic strain history variable, which model {card['model']!r} does not have "
                            f"(history: {list(self.model.history)})")

        # ---------------- particles
        self.X0 = np.ascontiguousarray(X[node_ids])
        self.V0, self.h = particles.nodal_volumes_and_spacing(self.X0, self.cells, cell_type)
        self.V_init = self.V0.copy()
        self.h0 = self.h.copy()
        # length-scaled FS (SPGOptions.fs_length): the bond criterion sees ε̄p_N · h_N / L_ref
        self._fs_strain_scale = (np.cbrt(self.V_init) / opt.fs_length
                                 if self.use_fs and opt.fs_length > 0.0 else None)
        self._eps_bond = np.zeros(self.n)   # the strains the bond check compares (no per-step allocation)
        self.sphere = opt.kernel_shape == "cubic_sphere"
        self.X_ref = self.X0.copy()
        self.free = np.zeros(self.n, dtype=np.uint8)
        self.occluders: list = []         # rigid tools the visibility criterion applies to (set_occluders)
        self._t_eval = 0.0                # time of the last force evaluation (the positions X_ref + d)
        self._t_pattern = 0.0             # time the current neighbour pattern was built at
        self._occluded_rows = None        # per row: entries the visibility criterion killed in the pattern
        self._broken_keys = np.empty(0, dtype=np.int64)  # sorted pair keys of the merged broken bonds
        self._pending_keys: list[np.ndarray] = []          # keys broken since the last merge
        self._build_operators(check=True)

        # ---------------- state and buffers (allocated once)
        n = self.n
        self.stress = np.zeros((n, 6))
        self.hist = np.zeros((n, max(self.n_hist, 0)))
        init = self.model.extras.get("init_history") if self.model.extras else None
        if callable(init):
            init(self.hist, card)
        self.d = np.zeros((n, 3))          # u − u_ref at the last force evaluation
        self.u_ref = np.zeros((n, 3))
        self.F = np.zeros((n, 9))
        self.F[:, [0, 4, 8]] = 1.0
        self.F_prev = self.F.copy()
        self.Jdet = np.ones(n)
        self.deps = np.zeros((n, 6))
        self.dspin = np.zeros((n, 3))
        self.Pw = np.zeros((n, 12))       # [P (9), w (3)] per particle
        self.fs_acc = np.zeros((n, 3))     # stabilisation force carried over reference resets
        self.f_int = np.zeros((n, 3))
        self.diag = np.zeros((n, materials.N_DIAG))
        self._ell = np.empty(n)
        self._xcur = np.empty((n, 3))
        self._collapsed = np.empty(n, dtype=np.int64)
        self.volume_failed = 0             # particles freed by check_volumes so far
        self.points_raised = 0             # integration points whose step raise_point_steps restored
        self.particles_raised = 0          # particles whose own step it restored
        self.step = 0

    # ------------------------------------------------------------------------------ operators
    def _build_operators(self, check: bool) -> None:
        opt = self.options
        # the old operators go before the new ones are built (peak memory); their value buffers are
        # handed over and written over by the new ones (SPGOperators: no fresh pages per update)
        old = getattr(self, "ops", None)
        recycled = [old.value_buffers] if old is not None else None
        row_hint = old.gather_counts if old is not None else None   # the one-pass neighbour gather
        del old
        self.ops = None
        # The support sizes stay those of the initial mesh (h⁰) after reference updates: the cells
        # move with the particles, so spacing from the current cells would give a particle flung
        # far away a support that still reaches its old neighbours (tested). Our choice; SPG.md §4
        # does not say how LS-DYNA sizes the supports after an update.
        self.a = support_sizes(self.h, opt.dilation, self.sphere)
        n = self.n
        free = self.free
        keys = self._merged_broken_keys()

        def mask(ops):
            if keys.size or free.any():
                bptr, bcol = bonds.broken_partners(keys, n)
                bonds.alive_mask_kernel(ops.indptr, ops.indices, free, bptr, bcol, ops.alive)
            self._occluded_rows = self._occlude(ops)

        self.ops = SPGOperators(self.X_ref, self.a, self.sphere, alive_fn=mask, check=False,
                                value_buffers=recycled, row_hint=row_hint)
        if check:
            self.ops.check(self.node_ids)
        else:
            self._free_cascade(np.arange(self.n, dtype=np.int64))
        self.hN = self.h.max(axis=1)
        self._update_weights()
        self._newly = np.zeros(self.ops.nnz, dtype=np.uint8)
        self._row_marks = np.zeros(self.n, dtype=np.int64)
        self._eps_seen = np.full(self.n, np.nan)  # a new pattern: the next bond check scans every row
        self._row_changed = np.ones(self.n, dtype=np.uint8)  # rows raise_point_steps has not seen
        self._any_row_changed = True

    def _update_weights(self) -> None:
        """W_N = V_N η C / h_N² (N/m), zero for free particles; VCI vectors ξ."""
        opt = self.options
        self.W = self.V0 * opt.stabilization_eta * self.C / self.hN ** 2
        self.W[self.free != 0] = 0.0
        self.use_vci = opt.integration == "vci"
        if self.use_vci:
            A = particles.boundary_area_vectors(self.X_ref, self.cells, self.cell_type)
            self.A_boundary = A
            self.xi = self.ops.vci_xi(self.V0, A)
        else:
            self.xi = np.zeros((self.n, 3))

    def _merged_broken_keys(self) -> np.ndarray:
        """The sorted keys of all broken bonds (the pending ones merged in once, not per break)."""
        if self._pending_keys:
            self._broken_keys = union_sorted(self._broken_keys, np.concatenate(self._pending_keys))
            self._pending_keys.clear()
        return self._broken_keys

    @property
    def broken_keys(self) -> np.ndarray:
        """Sorted pair keys min·n + max of every broken bond (:func:`bonds.pair_keys`)."""
        return self._merged_broken_keys()

    def _free_cascade(self, candidates: np.ndarray) -> list[np.ndarray]:
        """Make particles with a singular moment matrix (κ₁ > COND_MAX, or > COND_FREE after losing a
        bond) free, breaking their remaining bonds, and rebuild the neighbours' rows until no new
        free particle appears; returns the rebuilt rows."""
        from .rk import COND_FREE, COND_MAX

        ops = self.ops
        cand = np.asarray(candidates, dtype=np.int64)
        rebuilt = []
        while True:
            c = ops.cond[cand]
            live = self.free[cand] == 0
            bad = ~(c <= COND_MAX) & live
            weak = live & ~bad & (c > COND_FREE)
            if weak.any():  # ill-conditioned: free only the particles that lost a bond
                dmg = np.zeros(int(weak.sum()), dtype=np.uint8)
                bonds.damaged_rows_kernel(ops.indptr, ops.indices, ops.alive, cand[weak], dmg)
                bad[np.flatnonzero(weak)[dmg != 0]] = True
            bad = cand[bad]
            if bad.size == 0:
                return rebuilt
            nb = self._make_free(bad)
            rebuilt += [bad, nb]
            cand = nb

    def _make_free(self, bad: np.ndarray) -> np.ndarray:
        """Free the particles ``bad`` (sorted, distinct): every bond of theirs dies in both directions,
        their stress is zeroed (mass and velocity are kept), and their rows and their neighbours' rows
        are rebuilt; returns the neighbours."""
        ops = self.ops
        self.free[bad] = 1
        ent = self._row_entries(bad)
        ops.alive[ent] = 0
        ops.alive[ops.tpos[ent]] = 0
        nb = unique_sorted(ops.indices[ent].astype(np.int64))
        if hasattr(self, "stress"):
            self.stress[bad] = 0.0
            # a free row has no gradient: F = I from the next evaluation on; set it now, so that a
            # reference update in the same step (V⁰ ← det F · V⁰) keeps the volume it had
            self.F[bad] = 0.0
            self.F[np.ix_(bad, [0, 4, 8])] = 1.0
            self.F_prev[bad] = self.F[bad]
            self.Jdet[bad] = 1.0
        ops.rebuild_rows(np.concatenate([bad, nb]))
        ops.cond[bad] = np.inf  # stays free
        return nb

    def _row_entries(self, rows: np.ndarray) -> np.ndarray:
        """The off-diagonal CSR entries of ``rows`` (sorted, distinct rows), ascending when the rows are."""
        ops = self.ops
        start = ops.indptr[rows]
        length = ops.indptr[rows + 1] - start
        ent = np.repeat(start - np.concatenate([[0], np.cumsum(length)[:-1]]), length) + np.arange(int(length.sum()))
        own = np.repeat(rows, length)
        return ent[ops.indices[ent] != own]

    def set_occluders(self, tools) -> None:
        """Apply the visibility criterion (:mod:`spgfem.spg.visibility`) for these rigid tools
        (replacing any set before): a neighbour entry whose segment passes through a tool is dead
        in every pattern built from now on, at each reference update — hence only with
        ``kernel_update = "updated"``. The current pattern is tested at once, with the positions
        and the time it was built at, and its changed rows are rebuilt."""
        tools = list(tools)
        for tool in tools:
            if not (hasattr(tool, "sdf") and hasattr(tool, "pose") and hasattr(tool, "p0")):
                raise ModelError(f"spg part {self.name!r}: occluder {tool!r} is not a rigid tool "
                                 "(needs sdf, p0 and pose(t))")
        if tools and self.options.kernel_update != "updated":
            raise UserError(f"spg part {self.name!r}: the visibility criterion needs kernel_update = 'updated' "
                            f"(got {self.options.kernel_update!r}: a Lagrangian pattern is never tested again "
                            "as the tool moves)")
        self.occluders = tools
        new = self._occlude(self.ops)      # entries already dead are not counted again
        if new is None:
            return
        self._occluded_rows = new if self._occluded_rows is None else self._occluded_rows + new
        rows = np.flatnonzero(new)
        if rows.size:
            self._rows_changed(rows)

    def _occlude(self, ops):
        """Per-row counts of the entries the occluders kill in ``ops`` (None without occluders)."""
        if not self.occluders:
            return None
        per_row = visibility.occlude(ops, self.occluders[0], self._t_pattern)
        for tool in self.occluders[1:]:
            per_row += visibility.occlude(ops, tool, self._t_pattern)
        return per_row

    @property
    def occluded_entries(self) -> int:
        """Entries the visibility criterion killed in the current pattern (both directions)."""
        return 0 if self._occluded_rows is None else int(self._occluded_rows.sum())

    # ------------------------------------------------------------------------------ provider
    def nodes(self) -> np.ndarray:
        return self.node_ids

    def add_mass(self, mass: np.ndarray) -> None:
        mass[self.node_ids] += self.rho * self.V_init

    def detached_nodes(self) -> np.ndarray:
        """The free particles (all bonds broken, no internal force; :meth:`_free_cascade`)."""
        return self.node_ids[self.free != 0]

    def initialize(self, state: State) -> None:
        kernels.gather_kernel(self.node_ids, state.u, self.u_ref, self.d)
        self._refresh_F_prev()

    def _refresh_F_prev(self, rows: np.ndarray | None = None) -> None:
        """F_prev = I + G d of the last evaluation (after an operator change; only ``rows`` if given:
        the rows whose G changed)."""
        ops = self.ops
        if rows is None:
            kernels.deformation_gradient_kernel(ops.sptr, ops.sind, ops.SGr, self.d, self.F_prev)
        else:
            kernels.deformation_gradient_rows_kernel(np.asarray(rows, dtype=np.int64), ops.sptr, ops.sind,
                                                     ops.SGr, self.d, self.F_prev)

    def stable_dt(self, state: State | None = None) -> float:
        if state is not None:
            kernels.gather_kernel(self.node_ids, state.u, self.u_ref, self._xcur)
            np.add(self.X_ref, self._xcur, out=self._xcur)
        else:
            np.add(self.X_ref, self.d, out=self._xcur)
        kernels.min_bond_length_kernel(self.ops.indptr, self.ops.indices, self.ops.alive, self._xcur, self._ell)
        c = np.sqrt(self.C / self.rho)
        return float(DT_FACTOR * np.min(self._ell) / (c * np.sqrt(1.0 + self.options.stabilization_eta)))

    def add_forces(self, state: State, f: np.ndarray) -> None:
        ops = self.ops
        kernels.gather_kernel(self.node_ids, state.u, self.u_ref, self.d)
        kernels.strain_kernel(ops.sptr, ops.sind, ops.SGr, self.d, self.F_prev, self.W, self.F, self.deps,
                              self.dspin, self.Pw)
        self.kernel(self.stress, self.hist, self.deps, self.dspin, float(state.dt), self.params, self.diag)
        kernels.pk1_kernel(self.F, self.stress, self.V0, self.Pw, self.Jdet, self.F_prev)
        kernels.force_kernel(ops.fptr, ops.find, ops.SGc, self.Pw, self.xi, self.use_vci, self.fs_acc,
                             self.node_ids, f, self.f_int)
        self._t_eval = float(state.t)

    def post_step(self, state: State) -> None:
        self.step += 1
        opt = self.options
        if opt.volume_fail > 0.0:
            self.check_volumes()
        if self.use_fs or self.use_stretch:
            self.check_bonds(state)
        if opt.kernel_update == "updated" and self.step % opt.update_interval == 0:
            self.update_reference()

    # ------------------------------------------------------------------------------ large deformation
    def update_reference(self) -> None:
        """Reset the reference to the configuration of the last force evaluation (SPG.md §4):
        X_ref ← X_ref + d, u_ref ← u_ref + d, V⁰ ← det F · V⁰, rebuild neighbours and operators
        (broken bonds stay broken, free particles stay free), F ← I; the accumulated stress is kept.
        A particle whose new moment matrix is ill-conditioned (κ₁ > COND_MAX, or > COND_FREE when it has
        lost a bond) becomes free.

        The stabilisation acts on the displacement since the last reset (SPG.md §4): its force
        (I − S)ᵀ W (I − S) d is dropped at the reset (the penalty energy it stored is lost, never
        created). ``options.carry_stabilization = True`` instead keeps it as a constant nodal force
        ``fs_acc``. Measured: on a 6³ jittered block, 60 small-strain steps, η = 0.05, carrying it
        keeps the displacement within 5e-6 of the Lagrangian run, dropping it differs by 2.5 %
        (interval 5) / 3.4 % (interval 1); but in the blade shear (soil only, coarse, SST = V^{1/3},
        100 mm stroke) the carried forces — fixed vectors that neither rotate nor follow the cut —
        did work on the separating soil: internal energy −27.8 J and kinetic energy 39.8 J at the
        end of the stroke (energy created), against internal +7.06 J, kinetic 0.35 J with η = 0
        and +7.20 J, 0.36 J Lagrangian. Hence the default follows the spec.

        Consequence (measured 2026-12-15): dropped at every update, the stabilisation is a rate
        term. In a steady deformation d grows as v·t between updates, so its mean force is that of a
        viscosity (I − S)ᵀ W (I − S) · update_interval·Δt/2 on the non-smooth part of the velocity:
        proportional to the simulated loading rate and to the update interval. It matters where the
        displacement field is rough at the particle scale — roots pushed through soil (composite
        box, seed 1: rooted F_max 121.8 N at 0.15 m/s, 107.6 N at 0.075 m/s, 120.3 N at 0.075 m/s
        with the interval doubled, 91.7 / 89.9 N at 0.15 / 0.075 m/s with η = 0;
        :mod:`spgfem.lab.composite_box`) — and little in soil-only cutting (the energies above).
        """
        if self.options.carry_stabilization:
            S = self.ops.matrix(0)
            w = self.Pw[:, 9:12]
            self.fs_acc += w - S.T @ w
        self.V0 = self.V0 * self.Jdet
        self.X_ref = self.X_ref + self.d
        self.u_ref += self.d
        self.d[:] = 0.0
        self._t_pattern = self._t_eval
        self._build_operators(check=False)
        self.F[:] = 0.0
        self.F[:, [0, 4, 8]] = 1.0
        self.F_prev[:] = self.F
        self.Jdet[:] = 1.0

    # ------------------------------------------------------------------------------ failure
    def check_volumes(self) -> int:
        """Free the bonded particles whose volume V = det F · V⁰ at the last force evaluation fell to
        ≤ ``volume_fail`` · V_init (their initial volume); returns how many were freed.

        Why (measured, site II, default mesh, 0.25 m/s, 2026-12-18): near the end of the stroke
        five root-size particles (V_init 4e-11–9e-10 m³) between the blade and the roots went from
        J = 0.15 to −0.13 in four steps (volumetric strain rate ~800 /s); inverted, they kept
        producing internal forces — 44 546 moved 19 mm in one step, a bonded neighbour (63 900) got
        144 N and 28 m/s and the run stopped on the blade's penetration guard (step 7 682). A
        particle compressed that far is no longer soil (a loam's solids fill about half its volume)
        and its stable step (ℓ ∝ V^{1/3}) has fallen well below the run's step. Freed, it keeps its
        mass and momentum and interacts through contact only, like a particle whose bonds all broke
        (SPG.md §5). The LS-DYNA counterpart for solid elements is *CONTROL_SOLID PSFAIL (erode on
        a negative Jacobian); we stop before the sign change, because the blow-up starts there.
        Default 0.1: the bonded particles of the 0.5 m/s site II run's last step (3 913) and of the
        0.25 m/s run at step 7 661 have V/V_init ≥ 0.26 (9 and 4 of 107 000 below 0.5), so the rule
        touches only collapsing particles."""
        n_bad = bonds.collapsed_particles_kernel(self.V0, self.Jdet, self.V_init, self.free,
                                                 float(self.options.volume_fail), self._collapsed)
        if n_bad == 0:
            return 0
        bad = self._collapsed[:n_bad].copy()
        nb = self._make_free(bad)
        rebuilt = self._free_cascade(nb)
        self._update_weights()
        rows = unique_sorted(np.concatenate([bad, nb] + rebuilt))
        self._refresh_F_prev(rows)
        self._row_changed[rows] = 1
        self._any_row_changed = True
        self.volume_failed += n_bad
        return n_bad

    def raise_point_steps(self, mass: np.ndarray, limit: float, target: float):
        """Dynamic mass scaling after operator changes: the particles whose operator entries changed
        since the last call (all after a reference update or a restore; after bond failure or a
        freed particle, the rebuilt rows and their neighbours) are checked with two step
        indicators, and masses are raised where a step 2/ω is below ``limit`` (s) until it is
        ``target`` (s); C₁ = (1 + η) C, the elastic P-wave modulus with the stabilisation:

        * particle J: ω_J = √(C₁ Σ_N V⁰_N |∇Ψ_J(X_N)|² / m_J) (:func:`kernels.diagonal_frequency_kernel`):
          J alone against its points — exact for a light particle among heavy ones; m_J is scaled;
        * integration point N: ω_N = √(C₁ V⁰_N Σ_J |∇Ψ_J(X_N)|² / m_J) (:func:`kernels.point_frequency_kernel`):
          the point's rank-one stiffness against the full masses of its particles — a large point
          with a steep gradient towards a small particle; the largest terms are cut
          (:func:`kernels.point_mass_fill_kernel`).

        Neither is a bound of the assembled system (its collective modes are covered by the set-up
        scaling, which uses ℓ/c): both catch what an operator change does to a few particles.
        ``mass`` is the global lumped diagonal, raised in place. Returns (global node ids, added kg
        per id) or None.

        Why (measured, site II, default mesh, 0.25 m/s, 2026-12-18): the set-up scaling gives each
        particle its own ℓ/c step. After the reference update at step 7 665 a coarse particle (V⁰
        4.3e-7 m³, 818 neighbours) got |∇Ψ_J| = 176 /m towards a root-size particle J of 0.17 g
        (7.8 /m before): its ω_N·Δt rose from 0.47 to 3.34 and J's ω_J·Δt to 2.35 (central
        differences need < 2); the point's stress changed sign every step and J left at 33 m/s two
        steps later. At set-up the largest ω_N·Δt of that run is 1.45 and the largest ω_J·Δt 1.56,
        medians 0.20 and 0.24: in the far field both lie well below the true frequency, which the
        ℓ/c scaling bounds. With the rule the bonded particles of steps 7 661–7 830 stay below
        1.2 m/s (20 points raised, 0.06 kg).
        """
        if not self._any_row_changed:
            return None
        rows = np.flatnonzero(self._row_changed)
        self._row_changed[:] = 0
        self._any_row_changed = False
        ops = self.ops
        w_limit = 2.0 / limit
        w_target = 2.0 / target
        added = None
        # particles: every particle in a changed row
        if rows.size == self.n:
            cols = rows
        else:
            kernels.mark_neighbours_kernel(rows, ops.indptr, ops.indices, self._row_changed)
            cols = np.flatnonzero(self._row_changed)
            self._row_changed[cols] = 0
        omega = self.particle_frequencies(mass, cols)
        fast = omega > w_limit
        if fast.any():
            added = np.zeros(mass.shape[0])
            g = self.node_ids[cols[fast]]
            m_new = mass[g] * (omega[fast] / w_target) ** 2
            added[g] = m_new - mass[g]
            mass[g] = m_new
            self.particles_raised += int(fast.sum())
        # integration points of the changed rows, with the masses just raised
        omega = self.point_frequencies(mass, rows)
        fast = omega > w_limit
        if fast.any():
            bad = rows[fast][np.argsort(-omega[fast], kind="stable")]  # the worst first
            if added is None:
                added = np.zeros(mass.shape[0])
            kernels.point_mass_fill_kernel(bad, w_target, ops.sptr, ops.sind, ops.SGr, self.V0,
                                           self.indicator_modulus, self.node_ids, mass, added)
            self.points_raised += int(bad.size)
        if added is None:
            return None
        ids = np.flatnonzero(added)
        return ids, added[ids]

    @property
    def indicator_modulus(self) -> float:
        """C₁ = (1 + η) C (Pa): the elastic P-wave modulus with the stabilisation, of the step indicators."""
        return (1.0 + self.options.stabilization_eta) * self.C

    def particle_frequencies(self, mass: np.ndarray, cols: np.ndarray | None = None) -> np.ndarray:
        """ω_J (rad/s) of the particles ``cols`` (local ids; all when None) against the global
        lumped masses ``mass`` (:func:`kernels.diagonal_frequency_kernel`)."""
        cols = np.arange(self.n, dtype=np.int64) if cols is None else cols
        ops = self.ops
        out = np.empty(cols.size)
        kernels.diagonal_frequency_kernel(cols, ops.fptr, ops.find, ops.SGc, self.V0,
                                          self.indicator_modulus, self.free, self.node_ids, mass, out)
        return out

    def point_frequencies(self, mass: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        """ω_N (rad/s) of the integration points ``rows`` (local ids; all when None) against the
        global lumped masses ``mass`` (:func:`kernels.point_frequency_kernel`)."""
        rows = np.arange(self.n, dtype=np.int64) if rows is None else rows
        ops = self.ops
        out = np.empty(rows.size)
        kernels.point_frequency_kernel(rows, ops.sptr, ops.sind, ops.SGr, self.V0, self.indicator_modulus,
                                       self.free, self.node_ids, mass, out)
        return out

    def check_bonds(self, state: State) -> int:
        """Apply the bond criteria to the configuration of the last force evaluation; returns the
        number of marked (directed) entries — a pair found from one side only counts once, both
        directions break.

        With ``fs_length`` = L the IDAM 1 kernel is given ε̄p_N·h_N/L (h_N = V⁰_N^{1/3}, the initial
        nodal volume's), so a pair breaks when ½(ε̄p_N h_N + ε̄p_J h_J) ≥ FS·L: FS is the critical
        strain at spacing L and FS·L/h elsewhere — the same plastic displacement across a particle
        at every resolution (an energy per area of the failed band when the stress is at yield).
        Boundary particles have a fraction of an interior volume and so a larger threshold: about
        2^{1/3} = 1.26 × on a face, 4^{1/3} = 1.59 × on an edge, 2 × at a corner of a hexahedral
        block; these ratios do not change with refinement."""
        ops = self.ops
        np.add(self.X_ref, self.d, out=self._xcur)
        eps = self._eps_bond           # read by the kernel only with IDAM 1 (use_fs)
        if self.use_fs:
            if self._fs_strain_scale is None:
                np.copyto(eps, self.hist[:, self.eps_col])
            else:
                np.multiply(self.hist[:, self.eps_col], self._fs_strain_scale, out=eps)
        n_new = bonds.mark_broken_kernel(ops.indptr, ops.indices, ops.alive, self.X_ref, self._xcur,
                                         eps, self.use_fs, float(self.options.fs),
                                         self.use_stretch, float(self.options.stretch), self._newly,
                                         self._eps_seen, self._row_marks)
        if n_new == 0:  # the usual step: no pass over the entries to find none
            return 0
        ent = np.empty(n_new, dtype=np.int64)
        if bonds.collect_marked_kernel(ops.indptr, self._row_marks, self._newly, ent) != n_new:
            raise RuntimeError("spg bond check: the marked entries do not match the mark count")
        self.break_entries(ent)
        return int(ent.size)

    def break_entries(self, ent: np.ndarray) -> None:
        """Break the bonds at CSR entries ``ent`` (both directions), rebuild the affected rows,
        free the particles left with a singular moment matrix."""
        ops = self.ops
        ent = np.asarray(ent, dtype=np.int64)
        rows = np.searchsorted(ops.indptr, ent, side="right") - 1
        cols = ops.indices[ent].astype(np.int64)
        keep = rows != cols
        ent, rows, cols = ent[keep], rows[keep], cols[keep]
        ops.alive[ent] = 0
        ops.alive[ops.tpos[ent]] = 0
        self._pending_keys.append(bonds.pair_keys(rows, cols, self.n))
        self._rows_changed(unique_sorted(np.concatenate([rows, cols])))

    def _rows_changed(self, affected: np.ndarray) -> None:
        """After entries of the rows ``affected`` died: rebuild them, free the particles left with a
        singular moment matrix (and rebuild their neighbours), refresh F_prev of every rebuilt row
        and flag them for :meth:`raise_point_steps`."""
        self.ops.rebuild_rows(affected)
        rebuilt = self._free_cascade(affected)
        self._update_weights()
        rows = unique_sorted(np.concatenate([affected] + rebuilt)) if rebuilt else affected
        self._refresh_F_prev(rows)
        self._row_changed[rows] = 1
        self._any_row_changed = True

    # ------------------------------------------------------------------------------ outputs
    def _alive_counts(self):
        cnt = np.empty(self.n, dtype=np.int64)
        bonds.bond_counts_kernel(self.ops.indptr, self.ops.indices, self.ops.alive, cnt)
        return cnt, np.diff(self.ops.indptr) - 1

    def damage(self) -> np.ndarray:
        """Broken-bond fraction per particle (LS-DYNA's SPG "damage"): dead / all off-diagonal
        entries of the particle's row in the current neighbour pattern; entries cut by the visibility
        criterion (:meth:`set_occluders`) count as neither."""
        cnt, tot = self._alive_counts()
        if self._occluded_rows is not None:
            cnt = cnt + self._occluded_rows
        return np.clip(1.0 - cnt / np.maximum(tot, 1), 0.0, 1.0)

    def bond_fs(self) -> np.ndarray:
        """The critical effective plastic strain of each particle (n,): FS, or with
        ``fs_length`` = L_ref the length-scaled FS·L_ref/h_N, h_N = V⁰_N^{1/3} (a uniform pair
        breaks at this strain; a mixed pair at ½(ε̄p_N h_N + ε̄p_J h_J) ≥ FS·L_ref). inf when
        IDAM 1 is off."""
        if not self.use_fs:
            return np.full(self.n, np.inf)
        if self._fs_strain_scale is None:
            return np.full(self.n, float(self.options.fs))
        return float(self.options.fs) / self._fs_strain_scale

    def eps_p(self) -> np.ndarray:
        return self.hist[:, self.eps_col].copy() if self.eps_col >= 0 else np.zeros(self.n)

    def point_fields(self):
        ids = self.node_ids
        return {
            "stress": (ids, self.stress.copy()),
            "eps_p": (ids, self.eps_p()),
            "damage": (ids, self.damage()),
            "volume": (ids, self.V0 * self.Jdet),
            "free_particle": (ids, self.free.astype(np.float64)),
        }

    def history(self):
        """Scalars for the CSV history (the integrator prefixes them with the part name):
        broken-bond fraction of the current pattern, number of free particles, number of particles
        whose plastic return did not converge in the last step; with occluders (:meth:`set_occluders`)
        also the entries the visibility criterion killed in the current pattern, which the broken-bond
        fraction leaves out."""
        cnt, tot = self._alive_counts()
        total = max(int(tot.sum()), 1)
        out = {
            "broken_bond_fraction": float((total - int(cnt.sum()) - self.occluded_entries) / total),
            "free_particles": float(np.count_nonzero(self.free)),
            "volume_failed_particles": float(self.volume_failed),
            "plastic_return_failures": float(materials.registry.count_unconverged(self.diag)),
        }
        if self.occluders:
            out["occluded_entries"] = float(self.occluded_entries)
        return out

    def check_finite(self):
        for qty, arr in (("stress", self.stress), ("deformation gradient", self.F), ("internal force", self.f_int)):
            i = first_nonfinite_row(arr)
            if i >= 0:
                return (qty, int(self.node_ids[i]), f"spg part {self.name!r}: non-finite {qty} at particle "
                                                      f"{int(self.node_ids[i])}")
        return None

    def state_dict(self):
        return {
            "stress": self.stress.copy(), "hist": self.hist.copy(), "d": self.d.copy(),
            "u_ref": self.u_ref.copy(), "X_ref": self.X_ref.copy(), "V0": self.V0.copy(),
            "free": self.free.copy(), "broken_keys": self._merged_broken_keys().copy(), "fs_acc": self.fs_acc.copy(),
            "step": np.array([self.step], dtype=np.int64),
            "t_pattern": np.array([self._t_pattern, self._t_eval]),
            "volume_failed": np.array([self.volume_failed], dtype=np.int64),
            "points_raised": np.array([self.points_raised, self.particles_raised], dtype=np.int64),
            **({} if self._occluded_rows is None else {"occluded_rows": self._occluded_rows.copy()}),
        }

    def load_state_dict(self, data):
        self.stress[:] = data["stress"]
        self.hist[:] = data["hist"]
        self.d[:] = data["d"]
        self.fs_acc[:] = data["fs_acc"]
        self.u_ref[:] = data["u_ref"]
        self.V0 = np.array(data["V0"], dtype=np.float64)
        self.free = np.array(data["free"], dtype=np.uint8)
        self._broken_keys = np.array(data["broken_keys"], dtype=np.int64)
        self._pending_keys.clear()
        self.step = int(np.asarray(data["step"])[0])
        if "t_pattern" in data:
            self._t_pattern, self._t_eval = (float(v) for v in np.asarray(data["t_pattern"]))
        self.volume_failed = int(np.asarray(data["volume_failed"])[0]) if "volume_failed" in data else 0
        raised = np.asarray(data["points_raised"]) if "points_raised" in data else np.zeros(2, dtype=np.int64)
        self.points_raised, self.particles_raised = int(raised[0]), int(raised[1])
        X_ref = np.array(data["X_ref"], dtype=np.float64)
        self.X_ref = self.X0 if np.array_equal(X_ref, self.X0) else X_ref
        self._build_operators(check=False)
        if self._occluded_rows is not None and "occluded_rows" in data:
            # the rebuilt pattern equals the saved one, but entries freed or broken after it was
            # built were occluded first: keep the run's own count
            self._occluded_rows = np.array(data["occluded_rows"], dtype=np.int64)
        self._refresh_F_prev()

    # ------------------------------------------------------------------------------ verification
    def matrices(self):
        """(S, Gx, Gy, Gz) as scipy CSR (local particle numbering = order of node_ids)."""
        return self.ops.matrices()

    def stiffness(self, with_stabilization: bool = True):
        """Assembled linear elastic stiffness (3n × 3n, local DOFs 3I + i) of the part, using the
        card's elastic moduli; VCI test gradients when ``integration = "vci"``."""
        return self.ops.stiffness(self.V0, self.K_bulk, self.G_shear,
                                  W=self.W if with_stabilization else None,
                                  xi=self.xi if self.use_vci else None)

    def lumped_mass(self) -> np.ndarray:
        return self.rho * self.V_init

    def operator_bytes_per_particle(self) -> float:
        return self.ops.operator_bytes() / self.n
