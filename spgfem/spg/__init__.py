"""Smoothed Particle Galerkin soil core (SPG.md): particles from a mesh, linked-cell neighbour
search, RK shape functions (S, G as CSR records of the nonzero entries), direct nodal integration
with the displacement-smoothing stabilisation, VCI, Lagrangian/updated reference, bond failure, and
the SPG force provider.

Where each equation of SPG.md lives
-----------------------------------
=====================================================  =============================================
SPG.md                                                 code
=====================================================  =============================================
§1 V_I = Σ V_e/n_e, m_I = ρV_I, h_{I,k}, a = DX·h       :func:`particles.nodal_volumes_and_spacing`,
                                                       :func:`operators.support_sizes`
§2 cubic B-spline φ(z), box / sphere supports           :func:`rk.cubic`, :func:`rk._weight`
§2 M, Ψ_J = Hᵀ(0) M⁻¹ H φ, ∂Ψ (exact), κ₁(M) bound       :func:`rk._build_row`, :data:`rk.COND_MAX`
§2 the symmetric pattern (+ tpos transpose positions)  :func:`rk.neighbour_search`, :class:`SPGOperators`
§2 S_NJ, G^k_NJ: compact row/column records            :mod:`rk` ("Compact operators"), ``SPGOperators.SGr/SGc``,
                                                       :func:`rk.compact_shape_functions`
§3 ∇u = G d, g = Gᵀ(σV), f_s = (I−S)ᵀW(I−S)d, W        :mod:`kernels` (strain/pk1/force kernels),
                                                       :meth:`SPGOperators.stiffness` (assembled K)
§3 VCI ξ_J, boundary area vectors n_b A_b              :meth:`SPGOperators.vci_xi`,
                                                       :func:`particles.boundary_area_vectors`
§4 F = I + G d, L = ΔH F_mid⁻¹ (Jaumann), P = JσF⁻ᵀ     :func:`kernels.strain_kernel`, :func:`kernels.pk1_kernel`
§4 updated reference every ``update_interval`` steps   :meth:`SPGPart.update_reference`
§5 IDAM 1 (mean ε̄p ≥ FS), STRETCH, free particles      :mod:`bonds`, :meth:`SPGPart.break_entries`
(ours) length-scaled FS: ½(ε̄p_N h_N + ε̄p_J h_J) ≥ FS·L  :meth:`SPGPart.check_bonds`, ``SPGOptions.fs_length``
§5 a damaged particle with κ₁ > 1e4 becomes free        :data:`rk.COND_FREE`, :meth:`SPGPart._free_cascade`
(ours) visibility: no entry through a rigid tool        :mod:`visibility`, :meth:`SPGPart.set_occluders`
§6 Δt = β ℓ/(c√(1+η)) (measured factor, see A6)         :meth:`SPGPart.stable_dt`
§7 option names                                         :class:`SPGOptions`
=====================================================  =============================================
Node order matters for speed (3.5× between random and lattice order): see
:func:`particles.locality_order`.
"""
import os as _os

# The SPG kernels are short parallel regions called every step. With numba's OpenMP layer the
# default (spinning) wait policy collapses on a shared, oversubscribed machine: a 100k-particle
# copy took 4–15 ms instead of 0.2 ms (measured, load ≈ 3 on 2 cores). PASSIVE fixes that; it is
# only a default (an explicit OMP_WAIT_POLICY wins) and must be set before the first parallel call.
_os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

from .operators import SPGOperators, support_sizes
from .options import SPGOptions
from .part import SPGPart

__all__ = ["SPGOperators", "SPGOptions", "SPGPart", "support_sizes"]
