"""Selective mass scaling: added mass that lifts small elements/particles to a target time step.

The critical step of an element scales with the square root of its mass (Δt ∝ ℓ √(ρ/M) = ℓ √(m/(V M))),
so an element (or SPG particle) whose critical step Δt_e is below the target Δt* reaches it when its
mass becomes m_e (Δt*/Δt_e)² (LS-DYNA *CONTROL_TIMESTEP DT2MS):

    Δm_e = m_e · max(0, (Δt*/Δt_e)² − 1)                         (kg)

For an FEM element the added mass is lumped equally onto its n_e nodes (Δm_e / n_e each); every node
of the element then carries at least (m_e + Δm_e)/n_e, so the element-by-element bound gives the
element the step Δt* (the FEM part is told the factor √((m_e + Δm_e)/m_e) so that its ``stable_dt``
reports the scaled step). For SPG particles (per-node critical steps) Δm_I goes to the node itself.
Δt* is the critical step BEFORE TSSFAC (the integrator multiplies by TSSFAC as usual).

Returns the global added-mass array (pass it to ``Simulation(..., added_mass=...)``) and a report:
``target_dt``, ``total_added`` (kg), ``total_mass`` (kg, of the scaled parts), ``fraction`` (added /
total), ``elements_affected`` (elements + particles with Δm > 0), ``max_factor`` (largest mass factor).
Mass scaling changes the dynamics: keep ``fraction`` small (quasi-static runs; the driver reports it).
"""
from __future__ import annotations

import math
from typing import Iterable, Sequence

import numpy as np

from .errors import UserError


def element_added_mass(target_dt: float, dt_el: np.ndarray, m_el: np.ndarray) -> np.ndarray:
    """Δm_e = m_e max(0, (Δt*/Δt_e)² − 1) per element (kg); inf/0-mass entries get 0."""
    dt_el = np.asarray(dt_el, dtype=np.float64)
    m_el = np.asarray(m_el, dtype=np.float64)
    fac = np.zeros_like(dt_el)
    ok = np.isfinite(dt_el) & (dt_el > 0.0)
    fac[ok] = np.maximum(0.0, (target_dt / dt_el[ok]) ** 2 - 1.0)
    return m_el * fac


def added_mass_for_dt(target_dt: float, n_nodes: int, fem_parts: Iterable = (),
                      nodal: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]] = (),
                      apply: bool = True) -> tuple[np.ndarray, dict]:
    """Added nodal mass (n_nodes,) kg and a report dict (module docstring).

    fem_parts : :class:`spgfem.fem.FEMPart` objects (their current per-element steps ``dt_el``, element
        masses ρV_e and global cells are used; eroded elements are skipped). With ``apply`` the parts'
        ``stable_dt`` is told the element factor √((m_e + Δm_e)/m_e).
    nodal : ``(node_ids, dt_node, mass_node)`` triples for parts with per-node critical steps (SPG):
        Δm_I = m_I max(0, (Δt*/Δt_I)² − 1) on node I.
    """
    if not (isinstance(target_dt, (int, float)) and math.isfinite(target_dt) and target_dt > 0):
        raise UserError(f"mass scaling target_dt = {target_dt!r} must be a positive time step in s")
    if int(n_nodes) <= 0:
        raise UserError(f"mass scaling n_nodes = {n_nodes!r} must be ≥ 1")
    added = np.zeros(int(n_nodes))
    total = 0.0
    affected = 0
    max_factor = 1.0
    for part in fem_parts:
        m_el = part.rho * part.vol
        # unscaled element steps (a previous call's factor removed), so repeated calls do not compound
        dt_el = np.where(part.active, part.dt_el / part.dt_scale, np.inf)
        dm = element_added_mass(target_dt, dt_el, m_el)
        nn = part.cells.shape[1]
        np.add.at(added, part.cells.ravel(), np.repeat(dm / nn, nn))
        total += float(m_el.sum())
        affected += int(np.count_nonzero(dm > 0))
        if dm.size:
            max_factor = max(max_factor, float(np.max((m_el + dm) / m_el)))
        if apply:
            part.set_mass_scaling(np.sqrt((m_el + dm) / m_el))
    for ids, dt_node, m_node in nodal:
        ids = np.asarray(ids, dtype=np.int64)
        m_node = np.asarray(m_node, dtype=np.float64)
        if ids.shape != m_node.shape or ids.shape != np.shape(dt_node):
            raise UserError("mass scaling: node_ids, dt_node and mass_node must have the same shape")
        dm = element_added_mass(target_dt, dt_node, m_node)
        added[ids] += dm
        total += float(m_node.sum())
        affected += int(np.count_nonzero(dm > 0))
        if dm.size:
            max_factor = max(max_factor, float(np.max((m_node + dm) / np.where(m_node > 0, m_node, np.inf))))
    tot_add = float(added.sum())
    report = {"target_dt": float(target_dt), "total_added": tot_add, "total_mass": total,
              "fraction": tot_add / total if total > 0 else 0.0, "elements_affected": affected,
              "max_factor": max_factor}
    return added, report
