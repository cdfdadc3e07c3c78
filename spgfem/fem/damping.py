"""Rayleigh stiffness damping of an FEM solid part (LS-DYNA *DAMPING_PART_STIFFNESS).

``StiffnessDamping(part, beta)`` is a force provider that follows its :class:`~spgfem.fem.FEMPart`
in the provider list. For a linear part its force is −C v with C = β K (K the part's elastic
stiffness); for any part, at each quadrature point, the damping stress

    σ_d = β C_el : ε̇,   C_el : ε̇ = (K − 2G/3) tr(ε̇) I + 2G ε̇,   ε̇ = Δε / Δt      (Pa)

is turned into nodal forces as the part turns its stress (f_a = −Σ_q w_q det J σ_d·∇N_a at x_n),
with Δε the part's strain increment of the step (midpoint kinematics, v_{n−½}) and K, G the part's
elastic bulk and shear moduli (Pa). β is in seconds; it is LS-DYNA's v950 BETA (COEF < 0 on the
card; the v960+ COEF > 0 form is proprietary, see :func:`beta_from_critical_fraction`).

A mode of angular frequency ω is damped at the fraction ζ = β ω / 2 of critical, so the damping acts
on the high modes (the element-scale ringing released when roots fail) and leaves slow, rigid and
quasi-static motion nearly alone. It is not added to the part's stress (output, failure and erosion
see the material's stress only), and its work is booked as ``damping`` by the integrator, not as
internal energy: E_damp = ∫ Σ_q w_q det J σ_d : ε̇ dt, which grows over a run (one step's share
can be slightly negative: the force uses v_{n−½}, the work is booked with (v_{n−½} + v_{n+½})/2).

Stable step: a mode with ω = 2/Δt_e damped at ζ = β/Δt_e is stable for Δt ≤ Δt_e(√(1 + ζ²) − ζ)
= √(Δt_e² + β²) − β (central difference with the lagged velocity: ω²Δt² + 4ζωΔt ≤ 4), which
increases with Δt_e; :meth:`StiffnessDamping.stable_dt` reports it for the part's smallest element
step. Mass scaling to a step Δt* under damping must therefore lift the elements to the undamped
step √(Δt*² + 2Δt*β) (:func:`undamped_step_for`), which the shear driver does.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from spgfem.errors import ModelError, UserError
from spgfem.providers import ForceProvider, State

from . import kernels
from .part import FEMPart


def damped_stable_dt(dt_undamped: float, beta: float) -> float:
    """√(Δt² + β²) − β (s): the stable step of the highest mode (ω = 2/Δt) under stiffness damping β."""
    return math.sqrt(dt_undamped * dt_undamped + beta * beta) - beta if math.isfinite(dt_undamped) else dt_undamped


def undamped_step_for(dt_damped: float, beta: float) -> float:
    """√(Δt² + 2Δtβ) (s): the undamped element step whose damped step (:func:`damped_stable_dt`) is
    ``dt_damped`` — the step to mass-scale a damped part to."""
    return math.sqrt(dt_damped * dt_damped + 2.0 * dt_damped * beta)


def beta_from_critical_fraction(coef: float, dt_crit: float) -> float:
    """β = COEF · Δt* (s): COEF is the fraction of critical damping at ω* = 2/Δt*, the highest
    frequency an element with critical step Δt* has (ζ = βω/2). Our reading of LS-DYNA's COEF > 0
    ("approximately the fraction of critical damping in the high-frequency domain"); LS-DYNA's own
    formulation is not published, so the same COEF need not give the same damping there."""
    if not (coef >= 0.0 and math.isfinite(coef)):
        raise UserError(f"stiffness damping COEF = {coef!r} must be in [0, inf)")
    if not (dt_crit > 0.0 and math.isfinite(dt_crit)):
        raise UserError(f"critical step = {dt_crit!r} s must be in (0, inf)")
    return float(coef) * float(dt_crit)


@njit(parallel=True, cache=True)
def damping_stress(deps, scale, lam, two_g, out):
    """out = scale · (λ tr Δε I + 2G Δε) per point (Voigt, tensor shear), scale = β/Δt (1/s·s)."""
    for i in prange(deps.shape[0]):
        tr = deps[i, 0] + deps[i, 1] + deps[i, 2]
        p = lam * tr
        out[i, 0] = scale * (p + two_g * deps[i, 0])
        out[i, 1] = scale * (p + two_g * deps[i, 1])
        out[i, 2] = scale * (p + two_g * deps[i, 2])
        out[i, 3] = scale * two_g * deps[i, 3]
        out[i, 4] = scale * two_g * deps[i, 4]
        out[i, 5] = scale * two_g * deps[i, 5]


class StiffnessDamping(ForceProvider):
    """Stiffness-proportional damping β K of one FEM part (module docstring); β in s (≥ 0)."""

    energy_kind = "damping"
    forces_on_own_nodes = True   # writes rows of the part's nodes only

    def __init__(self, part: FEMPart, beta: float, name: str | None = None):
        if not isinstance(part, FEMPart):
            raise ModelError(f"stiffness damping: {part!r} is not an FEMPart")
        if not (beta >= 0.0 and math.isfinite(beta)):
            raise UserError(f"stiffness damping of part {part.name!r}: beta = {beta!r} s must be in [0, inf)")
        self.part = part
        self.beta = float(beta)
        self.name = name or f"{part.name}.stiffness_damping"
        self.lam = part.K - 2.0 * part.G / 3.0
        self.two_g = 2.0 * part.G
        npt = part.stress.shape[0]
        self.sigma = np.zeros((npt, 6))
        self.fe = np.zeros_like(part.fe)
        self._fe_flat = self.fe.reshape(-1, 3)
        self._dt_el = np.zeros(part.n_el)
        self._vol = np.zeros(part.n_el)
        self._detmin = np.zeros(part.n_el)
        self._xe = np.zeros_like(part._xe)

    def nodes(self) -> np.ndarray:
        return self.part.node_ids

    def stable_dt(self, state: State | None = None) -> float:
        return damped_stable_dt(self.part.stable_dt(state), self.beta)

    def add_forces(self, state: State, f: np.ndarray) -> None:
        part = self.part
        if part.evaluated_step != state.step:
            raise ModelError(f"{self.name}: its part {part.name!r} has not been evaluated at step {state.step} "
                             f"(last at {part.evaluated_step}); the damping provider reads the part's strain "
                             "increments of the step and must follow its part in the provider list")
        if self.beta == 0.0:
            return
        damping_stress(part.deps, self.beta / part.evaluated_dt, self.lam, self.two_g, self.sigma)
        if part.is_tet:   # the cofactors and det J at x_n that the part's force used
            kernels.tet_forces_from_cofactors(part.cof, part.det_cur, self.sigma, part.active, part.c_wave,
                                              part.dt_scale, self.fe, self._dt_el, self._vol, self._detmin)
        else:
            kernels.internal_forces(part.X, state.u, part.cells, part.dN, part.wq, self.sigma, part.active,
                                    part.c_wave, part.dt_scale, self.fe, self._dt_el, self._vol, self._detmin,
                                    self._xe)
        kernels.gather_nodal_flat(self._fe_flat, part.csr_ptr, part.csr_ent, part.node_ids, f)
