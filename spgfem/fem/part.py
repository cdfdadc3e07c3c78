"""The FEM solid part (stem, branching roots) as a force provider.

``FEMPart(X, cells, cell_type, card, options=FEMOptions(), name="root", cell_tags=None)``
or ``FEMPart(X, part, name=...)`` with a :class:`spgfem.model.Part` of kind ``"fem"``.

* X: the GLOBAL reference coordinates (n_nodes, 3), m; cells in GLOBAL node ids, VTK order:
  ``"tetra"`` (n_el, 4) linear tetrahedra (scikit-fem ``ElementTetP1``, 1 quadrature point) or
  ``"hexahedron"`` (n_el, 8) trilinear hexahedra (``ElementHex1``, 2×2×2 Gauss points, full
  integration: no hourglass modes, but it locks in near-incompressible plastic flow — prefer tets
  for the roots, as the primary paper does).
* card: a material card (``card["model"]`` any registered model with ``fem_ok``), validated here.
* Formulation (documented in :mod:`spgfem.fem.kernels`): updated Lagrangian, midpoint (Hughes–Winget)
  kinematics Δε = sym ΔL, Ω = skew ΔL at x_{n−½}, Jaumann rotation inside the material kernel, internal
  force f_int = Σ_q w_q det J σ·∇N at x_n. The part ADDS −f_int into the global f.
* Mass: lumped from scikit-fem's consistent mass matrix (row sum, checked positive), added into the
  global mass; a node shared with an SPG part receives both masses.
* ``stable_dt``: min over active elements of ℓ_e/c (see kernels), without TSSFAC; it lags one step
  (computed from the configuration of the last force evaluation), as LS-DYNA does.
* Erosion (:mod:`materials.erosion`, after *MAT_ADD_EROSION, plus the model's own FS/EPSMAX/DAMLEV):
  checked in ``post_step``; an eroded element stops contributing force and time-step bound, its nodes
  keep their mass (and any SPG role). ``history()['eroded_elements']`` counts them; the cell field
  ``eroded`` flags them in the VTU.

``add_forces`` ADVANCES the material state (stress, history) from u_{n−1} to u_n: call it once per
step, as the integrator does.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

import materials
from spgfem.errors import ModelError, SimulationError, UserError
from spgfem.providers import ForceProvider, State, first_nonfinite_row

from . import kernels
from .elements import NODES_PER_CELL, reference_element, volumes_and_lumped_mass

INVERTED_REASON = 11
"""Erosion reason code of an element removed because it inverted (``on_inversion = "erode"``)."""

_INVERSION = ("error", "erode")


@dataclass
class FEMOptions:
    """Options of an FEM solid part.

    on_inversion : ``"error"`` (default: an element whose det J ≤ 0 stops the run with
        :class:`SimulationError` listing the element ids, like LS-DYNA's negative-volume error) or
        ``"erode"`` (the element is eroded with reason code 11, like ERODE = 1 in *CONTROL_TIMESTEP).
    """

    on_inversion: str = "error"

    def validate(self) -> "FEMOptions":
        if self.on_inversion not in _INVERSION:
            raise UserError(f"fem.on_inversion = {self.on_inversion!r} is not one of {', '.join(_INVERSION)}")
        return self

    @classmethod
    def from_dict(cls, d: dict | None) -> "FEMOptions":
        d = dict(d or {})
        known = set(cls.__dataclass_fields__)
        unknown = set(d) - known
        if unknown:
            raise UserError(f"fem options: unknown field(s) {sorted(unknown)} (known: {', '.join(sorted(known))})")
        return cls(**d).validate()

    def to_dict(self) -> dict:
        return asdict(self)


def _ids(idx, limit: int = 10) -> str:
    idx = np.asarray(idx)
    s = ", ".join(str(int(i)) for i in idx[:limit])
    return s + (f", … ({idx.size} in all)" if idx.size > limit else "")


def validated_fem_card(card, where: str) -> tuple[object, dict]:
    """(model, validated card) of a card an FEM part may use; :class:`ModelError` otherwise."""
    if not isinstance(card, dict) or "model" not in card:
        raise ModelError(f"{where}: material card must be a table with a 'model' field naming the model")
    try:
        model = materials.get(str(card["model"]))
    except materials.MaterialCardError as exc:
        raise ModelError(f"{where}: {exc}") from None
    if not model.fem_ok:
        fem_models = [n for n in materials.names() if materials.get(n).fem_ok]
        raise ModelError(f"{where}: material model {model.name!r} cannot be used by an FEM part "
                         f"(FEM models: {', '.join(fem_models)})")
    try:
        vcard = model.validate(dict(card))
    except materials.MaterialCardError as exc:
        raise ModelError(f"{where}: {exc}") from None
    vcard["model"] = model.name
    return model, vcard


class FEMPart(ForceProvider):
    """Explicit FEM solid part (module docstring)."""

    energy_kind = "internal"
    forces_on_own_nodes = True   # add_forces writes rows of nodes() only

    def __init__(self, X, cells, cell_type=None, card=None, options: FEMOptions | dict | None = None,
                 name: str = "fem", cell_tags=None):
        # --- the FEMPart(X, part, name=...) form
        if hasattr(cells, "cells") and hasattr(cells, "material"):
            part = cells
            if getattr(part, "kind", "fem") != "fem":
                raise ModelError(f"fem part {name!r}: part {part.name!r} is of kind {part.kind!r}, not 'fem'")
            cells, cell_type, card = part.cells, part.cell_type, part.material
            cell_tags = part.cell_tags if cell_tags is None else cell_tags
            if options is None and getattr(part, "options", None):
                options = {k: v for k, v in part.options.items()}
        self.name = name
        self.part_name = name
        if options is None:
            options = FEMOptions()
        elif isinstance(options, dict):
            options = FEMOptions.from_dict(options)
        self.options = options.validate()

        X = np.ascontiguousarray(X, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != 3:
            raise ModelError(f"fem part {name!r}: X must have shape (n_nodes, 3), got {X.shape}")
        if cell_type not in NODES_PER_CELL:
            raise ModelError(f"fem part {name!r}: cell type {cell_type!r} is not supported "
                             f"(allowed: {', '.join(NODES_PER_CELL)})")
        cells = np.ascontiguousarray(cells, dtype=np.int64)
        nn = NODES_PER_CELL[cell_type]
        if cells.ndim != 2 or cells.shape[0] == 0 or cells.shape[1] != nn:
            raise ModelError(f"fem part {name!r}: {cell_type} cells must have shape (n_cells ≥ 1, {nn}), "
                             f"got {cells.shape}")
        if cells.min() < 0 or cells.max() >= X.shape[0]:
            raise ModelError(f"fem part {name!r}: cell node ids outside [0, {X.shape[0] - 1}]")
        if cell_tags is not None:
            cell_tags = np.asarray(cell_tags)
            if cell_tags.shape != (cells.shape[0],):
                raise ModelError(f"fem part {name!r}: cell_tags must have shape ({cells.shape[0]},), "
                                 f"got {cell_tags.shape}")
        self.cell_tags = cell_tags
        self.cell_type = cell_type
        self.cells = cells
        self.node_ids = np.unique(cells)
        self.cells_loc = np.ascontiguousarray(np.searchsorted(self.node_ids, cells), dtype=np.int64)
        self.X = X

        # --- material
        self.model, self.card = validated_fem_card(card, f"fem part {name!r}")
        self.params = np.ascontiguousarray(self.model.pack(self.card), dtype=np.float64)
        self.kernel = self.model.kernel
        self.rho = float(self.model.density(self.card))
        if not (self.rho > 0.0 and math.isfinite(self.rho)):
            raise ModelError(f"fem part {name!r}: density RO = {self.rho:g} kg/m^3 must be in (0, inf)")
        self.K = float(self.model.bulk_modulus(self.card))
        self.G = float(self.model.shear_modulus(self.card))
        self.c_wave = math.sqrt((self.K + 4.0 * self.G / 3.0) / self.rho)
        self.eps_col = self.model.history.index("eps_p") if "eps_p" in self.model.history else -1
        from materials import erosion

        try:
            self.erosion_params = erosion.erosion_params(self.card)
        except materials.MaterialCardError as exc:
            raise ModelError(f"fem part {name!r}: {exc}") from None
        self.erosion_on = erosion.erosion_active(self.erosion_params)
        ep = self.erosion_params
        self.need_strain = bool(self.erosion_on and (np.isfinite(ep[erosion.P_MXEPS]) or np.isfinite(ep[erosion.P_MNEPS])
                                                     or np.isfinite(ep[erosion.P_EFFEPS])))

        # --- reference element (scikit-fem), buffers
        self.ref = reference_element(cell_type)
        self.is_tet = cell_type == "tetra"
        self.dN = self.ref.dNdxi
        self.wq = self.ref.weights
        ne = cells.shape[0]
        nq = self.ref.n_qp
        npt = ne * nq
        nloc = self.node_ids.size
        self.n_el, self.nq, self.nn = ne, nq, nn
        self.stress = np.zeros((npt, 6))
        self.hist = np.zeros((npt, self.model.n_hist))
        self.strain = np.zeros((npt, 6))
        self.deps = np.zeros((npt, 6))
        self.dspin = np.zeros((npt, 3))
        self.diag = np.zeros((npt, materials.N_DIAG))
        self.pt_flags = np.zeros(npt, dtype=np.int64)
        self.active = np.ones(ne, dtype=np.bool_)
        self.eroded_reason = np.zeros(ne, dtype=np.int64)
        self.fe = np.zeros((ne, nn, 3))
        self._fe_flat = self.fe.reshape(ne * nn, 3)
        self.dt_el = np.zeros(ne)
        self.dt_scale = np.ones(ne)
        self.dt_pt = np.zeros(npt)
        self.vol = np.zeros(ne)
        self.detmin = np.zeros(ne)
        self.detmid = np.ones(ne)
        self.u_prev = np.zeros((nloc, 3))          # generic path (hexahedra): u_{n−1} per local node
        self.E_prev = np.zeros((ne if cell_type == "tetra" else 0, 9))  # tets: edges at x_{n−1}
        self.cof = np.zeros_like(self.E_prev)
        self.det_cur = np.zeros(self.E_prev.shape[0])
        self._xe = np.zeros((ne, nn, 3))
        self._du = np.zeros((ne, nn, 3))
        self._initialized = False
        self._dt_last = 0.0
        self.steps = 0
        self.evaluated_step = -1   # state.step of the last add_forces and the step Δt of its
        self.evaluated_dt = 0.0    # strain increments (read by spgfem.fem.damping)
        # CSR node -> (element, local node) entries, for the scatter-free reduction
        flat = self.cells_loc.ravel()
        order = np.argsort(flat, kind="stable")
        self.csr_ent = np.ascontiguousarray(order, dtype=np.int64)
        self.csr_ptr = np.zeros(nloc + 1, dtype=np.int64)
        np.cumsum(np.bincount(flat, minlength=nloc), out=self.csr_ptr[1:])

        # --- reference geometry: inverted cells, volumes, time step, lumped mass
        u0 = np.zeros_like(X)
        kernels.internal_forces(X, u0, cells, self.dN, self.wq, self.stress, self.active, self.c_wave,
                                self.dt_scale, self.fe, self.dt_el, self.vol, self.detmin, self._xe)
        bad = np.flatnonzero(~(self.detmin > 0.0))
        if bad.size:
            raise ModelError(f"fem part {name!r}: {bad.size} inverted or degenerate {cell_type} cell(s) "
                             f"(det J ≤ 0), cell ids {_ids(bad)}")
        self.V0 = self.vol.copy()
        vol_sk, self.mass_loc = volumes_and_lumped_mass(X[self.node_ids], self.cells_loc, cell_type, self.rho)
        self.V0_skfem = vol_sk
        self._dt_crit = float(kernels.min_value(self.dt_el))

    # ------------------------------------------------------------------ provider interface
    def nodes(self) -> np.ndarray:
        return self.node_ids

    def add_mass(self, mass: np.ndarray) -> None:
        mass[self.node_ids] += self.mass_loc

    def detached_nodes(self) -> np.ndarray:
        """Nodes whose every element eroded (they keep their mass but no force of this part)."""
        if self.active.all():
            return np.empty(0, dtype=np.int64)
        held = np.zeros(self.node_ids.size, dtype=bool)
        held[self.cells_loc[self.active].ravel()] = True
        return self.node_ids[~held]

    def initialize(self, state: State) -> None:
        """The state's current displacement is the stress-free start of this part's kinematics."""
        if self.is_tet:
            kernels.tet_edges(self.X, state.u, self.cells, self.E_prev)
        else:
            kernels.copy_local(state.u, self.node_ids, self.u_prev)
        self._initialized = True

    def stable_dt(self, state: State | None = None) -> float:
        return self._dt_crit

    def add_forces(self, state: State, f: np.ndarray) -> None:
        if not self._initialized:
            self.initialize(state)
        self.evaluated_step = state.step
        tet = self.is_tet
        dt = self._dt_last if self._dt_last > 0.0 else (state.dt if state.dt > 0.0 else self._dt_crit)
        self.evaluated_dt = dt
        if tet:  # one gather per step: edges at x_{n-1} kept per element (kernels.tet_step_kinematics)
            kernels.tet_step_kinematics(self.X, state.u, self.cells, self.active, self.E_prev, self.cof,
                                        self.det_cur, self.deps, self.dspin, self.strain, self.need_strain,
                                        self.detmid)
            self.kernel(self.stress, self.hist, self.deps, self.dspin, dt, self.params, self.diag)
            kernels.tet_forces_from_cofactors(self.cof, self.det_cur, self.stress, self.active, self.c_wave,
                                              self.dt_scale, self.fe, self.dt_el, self.vol, self.detmin)
        else:
            kernels.strain_increments(self.X, state.u, self.u_prev, self.cells, self.cells_loc, self.dN,
                                      self.active, self.deps, self.dspin, self.strain, self._xe, self._du)
            self.kernel(self.stress, self.hist, self.deps, self.dspin, dt, self.params, self.diag)
            kernels.internal_forces(self.X, state.u, self.cells, self.dN, self.wq, self.stress, self.active,
                                    self.c_wave, self.dt_scale, self.fe, self.dt_el, self.vol, self.detmin,
                                    self._xe)
        if kernels.min_active(self.detmin, self.active) <= 0.0 or (
                tet and kernels.min_active(self.detmid, self.active) <= 0.0):
            self._inverted(state)
        kernels.gather_nodal_flat(self._fe_flat, self.csr_ptr, self.csr_ent, self.node_ids, f)
        if not tet:
            kernels.copy_local(state.u, self.node_ids, self.u_prev)
        self._dt_crit = float(kernels.min_value(self.dt_el))
        self.steps += 1

    def _inverted(self, state: State) -> None:
        bad = np.flatnonzero(self.active & ~((self.detmin > 0.0) & (self.detmid > 0.0)))
        if self.options.on_inversion == "error":
            raise SimulationError(f"fem part {self.name!r}: {bad.size} element(s) inverted (det J ≤ 0), "
                                  f"cell ids {_ids(bad)}", step=state.step, entity=f"{self.name} element",
                                  index=int(bad[0]), quantity="det J")
        self.active[bad] = False
        self.eroded_reason[bad] = INVERTED_REASON
        self.fe[bad] = 0.0
        self.dt_el[bad] = np.inf

    def set_mass_scaling(self, factor: np.ndarray) -> None:
        """Element step factors √((m_e + Δm_e)/m_e) ≥ 1 of added (scaled) mass; the added mass itself
        goes to the integrator (``Simulation(added_mass=...)``), see :mod:`spgfem.mass_scaling`."""
        factor = np.asarray(factor, dtype=np.float64)
        if factor.shape != (self.n_el,) or not np.all(np.isfinite(factor)) or factor.min() < 1.0:
            raise UserError(f"fem part {self.name!r}: mass-scaling factors must be {self.n_el} finite values ≥ 1")
        self.dt_el *= factor / self.dt_scale
        self.dt_scale[:] = factor
        self._dt_crit = float(kernels.min_active(self.dt_el, self.active))

    def post_step(self, state: State) -> None:
        self._dt_last = state.dt
        if self.erosion_on:
            from materials.erosion import erosion_check

            if self.nq == 1:
                dtp = self.dt_el
            else:
                self.dt_pt.reshape(self.n_el, self.nq)[:] = self.dt_el[:, None]
                dtp = self.dt_pt
            n_new = erosion_check(self.stress, self.hist, self.strain, dtp, self.erosion_params, self.pt_flags)
            if n_new:
                kernels.element_flags_from_points(self.pt_flags, self.nq, self.active, self.eroded_reason)
                self._dt_crit = float(kernels.min_active(self.dt_el, self.active))

    def check_finite(self):
        r = first_nonfinite_row(self.stress)
        if r >= 0:
            return ("stress", int(r // self.nq), f"{self.name} element")
        return None

    # ------------------------------------------------------------------ derived fields
    @property
    def n_eroded(self) -> int:
        return int(self.n_el - np.count_nonzero(self.active))

    def element_mean(self, a: np.ndarray) -> np.ndarray:
        """Mean over each element's quadrature points of a per-point array (n_el·n_qp, ...)."""
        return a.reshape((self.n_el, self.nq) + a.shape[1:]).mean(axis=1)

    def element_stress(self) -> np.ndarray:
        return self.element_mean(self.stress)

    def element_eps_p(self) -> np.ndarray:
        if self.eps_col < 0:
            return np.zeros(self.n_el)
        return self.element_mean(self.hist[:, self.eps_col])

    def nodal_average(self, values: np.ndarray) -> np.ndarray:
        """Volume-weighted average of element values (n_el, k) at the part's nodes over active elements."""
        values = np.ascontiguousarray(values, dtype=np.float64).reshape(self.n_el, -1)
        return kernels.nodal_average(values, self.vol, self.active, self.csr_ptr, self.csr_ent, self.nn)

    def point_fields(self):
        s = self.nodal_average(self.element_stress())
        ep = self.nodal_average(self.element_eps_p())[:, 0]
        return {"stress": (self.node_ids, s), "eps_p": (self.node_ids, ep)}

    def cell_fields(self):
        s = self.element_stress()
        p = -(s[:, 0] + s[:, 1] + s[:, 2]) / 3.0
        dev = s.copy()
        dev[:, :3] += p[:, None]
        vm = np.sqrt(1.5 * (dev[:, 0] ** 2 + dev[:, 1] ** 2 + dev[:, 2] ** 2)
                     + 3.0 * (dev[:, 3] ** 2 + dev[:, 4] ** 2 + dev[:, 5] ** 2))
        out = {"eroded": (~self.active).astype(np.float64), "erosion_reason": self.eroded_reason.astype(np.float64),
               "eps_p": self.element_eps_p(), "cell_von_mises": vm, "cell_pressure": p,
               "cell_volume": self.vol.copy()}
        for k, c in enumerate(("xx", "yy", "zz", "xy", "yz", "zx")):
            out[f"cell_stress_{c}"] = s[:, k].copy()
        if self.cell_tags is not None:
            out["cell_tag"] = self.cell_tags.astype(np.float64)
        return out

    def history(self):
        return {"eroded_elements": float(self.n_eroded),
                "unconverged_returns": float(materials.count_unconverged(self.diag)),
                "dt_crit": float(self._dt_crit)}

    def state_dict(self):
        return {"stress": self.stress.copy(), "hist": self.hist.copy(), "strain": self.strain.copy(),
                "active": self.active.copy(), "eroded_reason": self.eroded_reason.copy(),
                "pt_flags": self.pt_flags.copy(), "u_prev": self.u_prev.copy(), "E_prev": self.E_prev.copy(),
                "scalars": np.array([float(self._initialized), self._dt_last, self._dt_crit, float(self.steps)]),
                "dt_scale": self.dt_scale.copy()}

    def load_state_dict(self, data):
        for key in ("stress", "hist", "strain", "u_prev", "E_prev"):
            arr = np.asarray(data[key], dtype=np.float64)
            if arr.shape != getattr(self, key).shape:
                raise UserError(f"fem part {self.name!r}: checkpoint {key} has shape {arr.shape}, "
                                f"expected {getattr(self, key).shape}")
            getattr(self, key)[...] = arr
        self.active[:] = np.asarray(data["active"], dtype=np.bool_)
        self.eroded_reason[:] = np.asarray(data["eroded_reason"], dtype=np.int64)
        self.pt_flags[:] = np.asarray(data["pt_flags"], dtype=np.int64)
        sc = np.asarray(data["scalars"], dtype=np.float64)
        self._initialized = bool(sc[0])
        self._dt_last = float(sc[1])
        self._dt_crit = float(sc[2])
        self.steps = int(sc[3])
        if "dt_scale" in data:  # mass-scaling factors, raised during a run by DynamicMassScaling
            ds = np.asarray(data["dt_scale"], dtype=np.float64)
            if ds.shape != self.dt_scale.shape:
                raise UserError(f"fem part {self.name!r}: checkpoint dt_scale has shape {ds.shape}, "
                                f"expected {self.dt_scale.shape}")
            self.dt_el *= ds / self.dt_scale
            self.dt_scale[:] = ds
